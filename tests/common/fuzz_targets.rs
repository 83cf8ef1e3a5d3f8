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
