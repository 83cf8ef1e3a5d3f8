//! The fuzz targets' bodies (issue 14), shared by `fuzz/fuzz_targets/*.rs` (cargo fuzz, run by
//! `./scripts/fuzz`) and the corpus replay in `tests/fuzz_corpus.rs`: each takes arbitrary
//! bytes, and whatever they are it must return (an error is fine) — never panic, hang or abort.
//! What parses is exercised a little further, so the fuzzer also reaches the code behind it.

use std::path::Path;

/// A device file (TOML): read, then described and analysed at home when it has one. URDF
/// references read nothing (the fuzzer must not touch the disk).
pub fn device_toml(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let mut no_files = |p: &Path| {
        Err(std::io::Error::new(
            std::io::ErrorKind::NotFound,
            format!("{}: no files while fuzzing", p.display()),
        ))
    };
    if let Ok(dev) =
        hd2_io::device::device_from_toml_with(text, "fuzz.toml", Path::new("."), &mut no_files)
    {
        let _ = dev.info();
        if let Some(home) = dev.home() {
            let _ = dev.analyze(home);
        }
    }
}

/// A URDF between the links `base` and `tip` (the names `Arm.to_urdf()` writes), and the
/// pre-pass alone; an arm that loads runs its FK and Jacobian at zero.
pub fn urdf(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let _ = hd2_io::urdf::kinematic_core(text);
    if let Ok(arm) = hd2_io::urdf::arm_from_urdf(text, "base", "tip", None) {
        let q = vec![0.0; arm.dof()];
        let _ = arm.forward(&q);
        let _ = arm.jacobian_at(&q, hd2_core::arm::JacobianFrame::Aligned);
    }
}

/// One arm's TOML (`Arm.to_toml`, what an arm pickles as): an arm that loads runs its FK and
/// Jacobian at zero and at a non-zero configuration (spherical joints' group paths included),
/// and writing it back reads back to the same model.
pub fn arm_toml(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(arm) = hd2_io::device::arm_from_toml(text) {
        for x in [0.0, 2.5] {
            let q = vec![x; arm.dof()];
            let _ = arm.forward(&q);
            let _ = arm.jacobian_at(&q, hd2_core::arm::JacobianFrame::Body);
            let mut n = q.clone();
            arm.normalize(&mut n);
            arm.integrate(&mut n, &q);
        }
        let back = hd2_io::device::arm_from_toml(&hd2_io::device::arm_to_toml(&arm))
            .expect("an arm's own TOML reads back");
        assert!(back == arm, "arm_to_toml round trip changed the model");
    }
}

/// A CSV trajectory (`t,x,y,z[,ax,ay,az]`); one that loads is sampled at its ends and middle.
pub fn csv_trajectory(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(tr) = hd2_io::trajectory::trajectory_from_csv_str(text, "fuzz.csv") {
        let d = tr.duration();
        for t in [0.0, 0.5 * d, d] {
            let _ = tr.desired(t);
        }
    }
}

/// The CLI's list-option parsers (`hd2_cli::options`), the first byte choosing which.
pub fn cli_options(data: &[u8]) {
    let Some((&which, rest)) = data.split_first() else {
        return;
    };
    let Ok(s) = std::str::from_utf8(rest) else {
        return;
    };
    use hd2_cli::options::*;
    match which % 4 {
        0 => {
            if let Ok(v) = parse_list(s, "--active") {
                assert!(
                    v.iter().all(|x| x.is_finite()),
                    "parse_list let a non-finite value through"
                );
            }
        }
        1 => {
            if let Ok(v) = parse3(s, "--point", 3) {
                assert_eq!(v.len(), 3);
            }
        }
        2 => {
            let _ = parse_design_values(Some(s), hd2_core::design::DesignParameter::L2);
        }
        _ => {
            let _ = parse_tol(s);
        }
    }
}

/// The servo cycle (`Servo::step`, every frontend's hot path) over a sequence of steps the bytes
/// describe: each step a mode byte and twelve 16-bit values, six motor offsets from home and a
/// wrench, scaled from a micro-radian jitter to ±3 rad jumps and from mN to 1e300 N, with NaN or
/// ±∞ injected where the mode says. Whatever the readings, a good step gives a finite pose and
/// finite torques, a failed one leaves the torques zero (never the last cycle's), and the
/// servo's configuration stays finite.
pub fn servo_step(data: &[u8]) {
    use hd2_core::device::{DeviceModel, Servo};
    use hd2_core::lie::Wrench;
    use nalgebra::Vector3;
    thread_local! {
        static DEVICE: (DeviceModel, Vec<f64>) = {
            let dev = DeviceModel::hd2().expect("the preset");
            let home = dev.active_values(dev.home().expect("a home")).expect("home actives");
            (dev, home)
        };
    }
    DEVICE.with(|(dev, home)| {
        let Ok(mut servo) = Servo::new(dev.clone(), None) else {
            return;
        };
        for step in data.chunks_exact(25).take(64) {
            let mode = step[0];
            let v: Vec<f64> = step[1..]
                .chunks_exact(2)
                .map(|b| f64::from(i16::from_le_bytes([b[0], b[1]])) / 32768.0)
                .collect();
            let span = [1e-6, 1e-3, 0.1, 3.0][usize::from(mode & 3)];
            let mut angles: Vec<f64> = home.iter().zip(&v).map(|(h, x)| h + span * x).collect();
            let force = [1e-3, 10.0, 1e6, 1e300][usize::from((mode >> 2) & 3)];
            let mut w = [0.0; 6];
            for (k, x) in v[6..].iter().enumerate() {
                w[k] = force * x;
            }
            let special = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e308];
            if mode & 0x10 != 0 {
                angles[usize::from(mode >> 5) % 6] = special[usize::from(mode >> 5) % 4];
            }
            if mode & 0x80 != 0 && mode & 0x40 != 0 {
                w[usize::from(mode >> 4) % 6] = special[usize::from(mode) % 4];
            }
            let wrench = Wrench::new(
                Vector3::new(w[0], w[1], w[2]),
                Vector3::new(w[3], w[4], w[5]),
            );
            match servo.step(&angles, &wrench) {
                Ok(s) => {
                    let m = s.handle_pose.to_matrix();
                    assert!(
                        m.iter().all(|x| x.is_finite()),
                        "a good step's pose is finite"
                    );
                    assert!(
                        servo.torques().iter().all(|t| t.is_finite()),
                        "a good step's torques are finite: {:?}",
                        servo.torques()
                    );
                }
                Err(_) => assert!(
                    servo.torques().iter().all(|&t| t == 0.0),
                    "a failed step leaves zero torques, not {:?}",
                    servo.torques()
                ),
            }
            assert!(
                servo.q().iter().all(|x| x.is_finite()),
                "the configuration stays finite"
            );
        }
    });
}

/// The output folder's manifest (`.hd2-run`): the bytes are the manifest of a folder that holds
/// the user's files under output names and others, a link and a hard link to a file outside, and
/// a temporary-looking file; opening the folder for a run (with or without `--force`, the first
/// byte says) may refuse, but it never removes, changes or writes through any of them.
pub fn manifest(data: &[u8]) {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static RUN: AtomicUsize = AtomicUsize::new(0);
    let root = std::env::temp_dir().join(format!(
        "hd2-fuzz-manifest-{}-{}",
        std::process::id(),
        RUN.fetch_add(1, Ordering::Relaxed)
    ));
    let out = root.join("out");
    std::fs::create_dir_all(&out).expect("a scratch folder");
    let victim = root.join("victim.txt");
    std::fs::write(&victim, "keep").expect("victim");
    let user = [
        ("notes.txt", "mine"),
        ("summary.json", "my summary"),
        ("track.mcap", "my log"),
        ("workspace.csv", "my table"),
    ];
    for (name, text) in user {
        std::fs::write(out.join(name), text).expect("a user file");
    }
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(&victim, out.join("latency.svg")).expect("a link");
        std::fs::hard_link(&victim, out.join("tracking.svg")).expect("a hard link");
    }
    std::fs::write(out.join(hd2_cli::run_folder::MANIFEST), data).expect("the manifest");
    let force = data.first().is_some_and(|b| b & 1 == 1);
    drop(hd2_cli::run_folder::OutDir::open(&out, "track", force));
    for (name, text) in user {
        assert_eq!(
            std::fs::read_to_string(out.join(name)).ok().as_deref(),
            Some(text),
            "{name} was removed or changed"
        );
    }
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
    #[cfg(unix)]
    {
        let meta = std::fs::symlink_metadata(out.join("latency.svg")).expect("the link stays");
        assert!(meta.file_type().is_symlink());
        assert!(out.join("tracking.svg").exists(), "the hard link stays");
    }
    let _ = std::fs::remove_dir_all(&root);
}
