//! Device files (issue 4): examples/hd2.toml equals the preset; URDF arms; every bad file
//! gives an error with the file, the line and the key.

use std::path::Path;

use hd2::device::DeviceModel;
use hd2::io::device::{device_from_toml_file, device_from_toml_str};
use hd2::io::urdf::arm_to_urdf;
use hd2::lie::{Se3, So3};

fn example() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/hd2.toml"))
        .unwrap()
}

#[test]
fn example_file_is_the_preset() {
    let file =
        device_from_toml_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/hd2.toml"))
            .unwrap();
    let preset = DeviceModel::hd2().unwrap();
    assert_eq!(file.name(), "HD2 reference");
    assert_eq!(file.length_scale(), preset.length_scale());
    assert_eq!(file.active_names(), preset.active_names());
    assert_eq!(file.passive_names(), preset.passive_names());
    let (qf, qp) = (file.home().unwrap(), preset.home().unwrap());
    for (a, b) in qf.iter().zip(qp) {
        assert!((a - b).abs() < 1e-12);
    }
    for k in 0..2 {
        let (hf, hp) = (
            file.handle_pose(k, &qf[file.arm_range(k)]).unwrap(),
            preset.handle_pose(k, &qp[preset.arm_range(k)]).unwrap(),
        );
        assert!((hf.to_matrix() - hp.to_matrix()).amax() < 1e-14);
        // The documented example is the one DH table (`Hd2Dimensions::dh_rows`), row by row.
        let (jf, jp) = (file.arms()[k].arm.joints(), preset.arms()[k].arm.joints());
        assert_eq!(jf.len(), jp.len());
        for (a, b) in jf.iter().zip(jp) {
            assert_eq!((&a.name, a.kind, a.active), (&b.name, b.kind, b.active));
            assert!((a.placement.to_matrix() - b.placement.to_matrix()).amax() < 1e-15);
            assert!((a.offset - b.offset).abs() < 1e-15);
        }
    }
}

#[test]
fn urdf_arms_resolve_relative_to_the_file() {
    let dir = std::env::temp_dir().join(format!("hd2-device-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let preset = DeviceModel::hd2().unwrap();
    std::fs::write(dir.join("a.urdf"), arm_to_urdf(&preset.arms()[0].arm)).unwrap();
    let text = example().replacen(
        "dh = \"standard\"",
        "urdf = \"a.urdf\"\nbase_link = \"base\"\ntip_link = \"tip\"\nactive = [\"q1\", \"q2\", \"q3\"]\n#",
        1,
    );
    // Drop A's joints table (it is the first `joints = [` … `]`).
    let start = text.find("joints = [").unwrap();
    let end = start + text[start..].find("]\n# tip").unwrap() + 2;
    let text = format!("{}{}", &text[..start], &text[end..]);
    let path = dir.join("dev.toml");
    std::fs::write(&path, &text).unwrap();
    let dev = device_from_toml_file(&path).unwrap();
    assert_eq!(dev.active_names(), preset.active_names());
    let q = preset.home().unwrap();
    let (a, b) = (
        dev.handle_pose(0, &q[0..6]).unwrap(),
        preset.handle_pose(0, &q[0..6]).unwrap(),
    );
    assert!((a.to_matrix() - b.to_matrix()).amax() < 1e-12);
}

fn error_of(text: &str) -> String {
    device_from_toml_str(text, "dev.toml", Path::new("."))
        .map(|_| ())
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_files_name_file_line_and_key() {
    let good = example();
    let cases: Vec<(String, &[&str])> = vec![
        (
            good.replace(
                "length_scale = 0.215",
                "length_scale = 0.215\ncolour = \"red\"",
            ),
            &["dev.toml", "line 8", "unknown field `colour`"],
        ),
        (
            good.replace("name = \"A\"  ", "nome = \"A\"  "),
            &["dev.toml", "line 17", "nome"],
        ),
        (
            good.replace("length_scale = 0.215", "length_scale = \"big\""),
            &["line 7", "key `length_scale`", "invalid type"],
        ),
        (
            good.replace("dh = \"standard\"", "dh = \"craig\""),
            &["line 16", "arm 'A'", "key `dh`", "craig"],
        ),
        (
            good.replacen(
                "active = true,  name = \"q1\"",
                "kind = \"ball\", name = \"q1\"",
                1,
            ),
            &["line 28", "arm 'A' joint 0", "key `kind`", "ball"],
        ),
        (
            good.replacen("a = 0.215, d = 0.0,", "a = 0.215,", 1),
            &["line 29", "missing field `d`"],
        ),
        (
            good.replacen(
                "dh = \"standard\"",
                "dh = \"standard\"\nurdf = \"x.urdf\"",
                1,
            ),
            &["arm 'A'", "not both"],
        ),
        (
            good.replace("[0.20, -0.15, -0.05]", "[2.0, -0.15, -0.05]"),
            &["line 13", "key `nominal`", "unreachable"],
        ),
        (
            good.replace("name = \"B\"", "name = \"A\""),
            &["duplicate arm name"],
        ),
        ("arms = []".to_string(), &["at least 2 arms"]),
        ("name = 3".to_string(), &["line 1"]),
    ];
    for (text, needles) in cases {
        let msg = error_of(&text);
        for n in needles {
            assert!(msg.contains(n), "'{msg}' should contain '{n}'");
        }
    }
    let missing = device_from_toml_file(Path::new("/nonexistent/dev.toml"))
        .unwrap_err()
        .to_string();
    assert!(missing.contains("/nonexistent/dev.toml") && missing.contains("cannot read"));
}

/// The HD² family writer: default dimensions read back as the preset; other dimensions as
/// `hd2_with`.
#[test]
fn hd2_family_files_round_trip() {
    use hd2::device::Hd2Dimensions;
    use hd2::io::device::hd2_device_toml;
    for dims in [
        Hd2Dimensions::default(),
        Hd2Dimensions {
            l2: 0.2,
            l3: 0.18,
            l7: 0.04,
            spacing: 0.26,
            ..Default::default()
        },
    ] {
        let text = hd2_device_toml("variant", &dims);
        let file = device_from_toml_str(&text, "variant.toml", Path::new(".")).unwrap();
        let direct = DeviceModel::hd2_with(&dims).unwrap();
        assert_eq!(file.name(), "variant");
        let (qf, qd) = (file.home().unwrap(), direct.home().unwrap());
        for k in 0..2 {
            let (a, b) = (
                file.handle_pose(k, &qf[file.arm_range(k)]).unwrap(),
                direct.handle_pose(k, &qd[direct.arm_range(k)]).unwrap(),
            );
            assert!((a.to_matrix() - b.to_matrix()).amax() < 1e-12);
        }
    }
}

/// Issue 25, critical: bounded readers. A URDF that declares entities (a "billion laughs" of a
/// few hundred bytes) is refused before any expansion, from a device file and directly; so is a
/// device with thousands of arms (refused before its data is allocated), a FIFO or `/dev/zero` as
/// a URDF, and an oversized device file.
#[test]
fn readers_are_bounded() {
    use std::time::Instant;
    let dir = std::env::temp_dir().join(format!("hd2-bounded-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut laughs =
        String::from("<?xml version=\"1.0\"?>\n<!DOCTYPE robot [\n<!ENTITY l0 \"ha\">\n");
    for i in 1..10 {
        let p = i - 1;
        laughs.push_str(&format!(
            "<!ENTITY l{i} \"&l{p};&l{p};&l{p};&l{p};&l{p};&l{p};&l{p};&l{p};&l{p};&l{p};\">\n"
        ));
    }
    laughs.push_str("]>\n<robot name=\"&l9;\"><link name=\"base\"/></robot>\n");
    let t = Instant::now();
    let e = hd2::io::urdf::arm_from_urdf(&laughs, "base", "tip", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("declares XML entities"), "{e}");
    assert!(t.elapsed().as_secs_f64() < 1.0);
    std::fs::write(dir.join("laughs.urdf"), &laughs).unwrap();
    let with_urdf = |urdf: &str| {
        let text = example().replacen(
            "dh = \"standard\"",
            &format!("urdf = \"{urdf}\"\nbase_link = \"base\"\ntip_link = \"tip\"\n#"),
            1,
        );
        let start = text.find("joints = [").unwrap();
        let end = start + text[start..].find("]\n# tip").unwrap() + 2;
        let path = dir.join("dev.toml");
        std::fs::write(&path, format!("{}{}", &text[..start], &text[end..])).unwrap();
        device_from_toml_file(&path)
            .map(|_| ())
            .unwrap_err()
            .to_string()
    };
    let e = with_urdf("laughs.urdf");
    assert!(
        e.contains("declares XML entities") && e.contains("arm 'A'"),
        "{e}"
    );
    let e = with_urdf("/dev/zero");
    assert!(e.contains("not a regular file"), "{e}");
    // A DTD without entities is still read (some exporters write one).
    let plain = arm_to_urdf(&DeviceModel::hd2().unwrap().arms()[0].arm).replacen(
        "<robot",
        "<!DOCTYPE robot>\n<robot",
        1,
    );
    assert!(hd2::io::urdf::arm_from_urdf(&plain, "base", "tip", None).is_ok());
    // Thousands of arms: refused at once, naming the limit.
    let arm = example();
    let b = arm.find("[[arms]]\nname = \"B\"").unwrap();
    let block = arm[b..].to_string();
    let mut many = arm.clone();
    for i in 0..2000 {
        many.push_str(&block.replacen("name = \"B\"", &format!("name = \"C{i}\""), 1));
    }
    let t = Instant::now();
    let e = error_of(&many);
    assert!(e.contains("at most 32"), "{e}");
    assert!(t.elapsed().as_secs_f64() < 5.0, "{:?}", t.elapsed());
    // An oversized device file is refused by size, without parsing.
    let big = dir.join("big.toml");
    std::fs::write(&big, format!("{}\n#{}\n", example(), "x".repeat(2 << 20))).unwrap();
    let e = device_from_toml_file(&big)
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(e.contains("at most 1048576 bytes"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 22 item 3: a device file may give where the nominal pose's IK starts (`seed`) or the
/// home itself (`home`); loading never depends on q = 0 being near the nominal pose, and a
/// failure names the arm and suggests the key.
#[test]
fn home_and_seed_keys() {
    let preset = DeviceModel::hd2().unwrap();
    let home = preset.home().unwrap().to_vec();
    let rows = |q: &[f64]| format!("[{:?}, {:?}]", &q[0..6], &q[6..12]);
    let with = |extra: &str| format!("{extra}\n{}", example());
    // A seed near the nominal pose: the same home as the preset's (to round-off).
    let seeded: Vec<f64> = home.iter().map(|x| x + 0.05).collect();
    let dev = device_from_toml_str(
        &with(&format!("seed = {}", rows(&seeded))),
        "dev.toml",
        Path::new("."),
    )
    .unwrap();
    let got = dev.home().unwrap();
    assert!(
        got.iter().zip(&home).all(|(a, b)| (a - b).abs() < 1e-9),
        "{got:?}"
    );
    // The home itself, closed: taken as it is.
    let dev = device_from_toml_str(
        &with(&format!("home = {}", rows(&home))).replace("nominal = {", "# nominal = {"),
        "dev.toml",
        Path::new("."),
    )
    .unwrap();
    assert_eq!(dev.home().unwrap(), home.as_slice());
    assert_eq!(dev.generic_controlled(), Some(5));
    // A home that does not close the loop, wrong shapes, both keys, a seed without a nominal.
    let mut open = home.clone();
    open[1] += 0.2;
    let no_nominal =
        |extra: String| error_of(&with(&extra).replace("nominal = {", "# nominal = {"));
    let e = no_nominal(format!("home = {}", rows(&open)));
    assert!(e.contains("key `home`") && e.contains("not closed"), "{e}");
    let e = error_of(&with("seed = [[0.0, 0.0]]"));
    assert!(
        e.contains("key `seed`") && e.contains("one joint vector per arm"),
        "{e}"
    );
    let e = error_of(&with(
        "seed = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]",
    ));
    assert!(e.contains("arm 'A' has 6 joints, got 3"), "{e}");
    let e = error_of(&with(&format!(
        "seed = {}\nhome = {}",
        rows(&home),
        rows(&home)
    )));
    assert!(e.contains("not both"), "{e}");
    let e = no_nominal(format!("seed = {}", rows(&home)));
    assert!(e.contains("give `nominal` too"), "{e}");
    // An IK failure names the arm and, without a seed, suggests one.
    let far = example().replace(
        "point = [0.20, -0.15, -0.05]",
        "point = [2.0, -0.15, -0.05]",
    );
    let e = error_of(&far);
    assert!(
        e.contains("key `nominal`") && e.contains("arm 'A'") && e.contains("seed = "),
        "{e}"
    );
}

/// Issue 22 item 5: a coupling in the device file (`mimic`), so a parallelogram leg is one DH
/// arm. Planar 3R legs (unit links) with q3 = −q2 + 0.1 keep the last link at the first one's
/// angle plus 0.1: the tip is `(cos q1 + cos(q1 + q2) + cos(q1 + 0.1), …)` at angle q1 + 0.1.
#[test]
fn couplings_in_the_device_file() {
    let leg = |name: &str, y: f64| {
        format!(
            "[[arms]]\nname = \"{name}\"\nbase = {{ xyz = [0.0, {y}, 0.0] }}\njoints = [\n  \
             {{ alpha = 0.0, a = 1.0, d = 0.0, theta = 0.0, name = \"q1\" }},\n  \
             {{ alpha = 0.0, a = 1.0, d = 0.0, theta = 0.0, active = false, name = \"q2\" }},\n  \
             {{ alpha = 0.0, a = 1.0, d = 0.0, theta = 0.0, active = false, name = \"q3\", \
             mimic = {{ joint = \"q2\", multiplier = -1.0, offset = 0.1 }} }},\n]\n"
        )
    };
    let text = format!(
        "name = \"parallelogram legs\"\n{}{}",
        leg("A", 0.0),
        leg("B", 2.0)
    );
    let dev = device_from_toml_str(&text, "legs.toml", Path::new(".")).unwrap();
    let arm = &dev.arms()[0].arm;
    assert_eq!(
        arm.dof(),
        2,
        "the coupled joint has no coordinate of its own"
    );
    for (q1, q2) in [(0.3, -0.7), (-1.1, 2.0), (0.0, 0.0)] {
        let t = arm.forward(&[q1, q2]).unwrap();
        let want = nalgebra::Vector3::new(
            q1.cos() + (q1 + q2).cos() + (q1 + 0.1).cos(),
            q1.sin() + (q1 + q2).sin() + (q1 + 0.1).sin(),
            0.0,
        );
        assert!((t.translation() - want).amax() < 1e-14, "{q1} {q2}");
        let angle = t.rotation().matrix()[(1, 0)].atan2(t.rotation().matrix()[(0, 0)]);
        assert!((angle - (q1 + 0.1)).abs() < 1e-14);
    }
    // The DH table is kept (sensitivities name its rows) and a bad master is named.
    assert!(arm.dh().is_some());
    let bad = text.replacen("joint = \"q2\"", "joint = \"q9\"", 1);
    let e = device_from_toml_str(&bad, "legs.toml", Path::new("."))
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("no joint named 'q9'") && e.contains("arm 'A'"),
        "{e}"
    );
    let e = error_of(&text.replacen("multiplier = -1.0", "multiplier = -1.0, scale = 2.0", 1));
    assert!(e.contains("scale"), "{e}");
}

/// Issue 22 item 2: `device_to_toml` round-trips, the same model bit for bit (`==`): the preset
/// (DH arms, notes, home), a device with an arm from URDF (written as a generic chain), a
/// device of coupled legs without a home, and a base with an arbitrary rotation.
#[test]
fn devices_round_trip_through_toml_bit_for_bit() {
    use hd2::io::device::device_to_toml;
    let preset = DeviceModel::hd2().unwrap();
    let back = |dev: &DeviceModel| {
        let text = device_to_toml(dev);
        device_from_toml_str(&text, "written.toml", Path::new("."))
            .unwrap_or_else(|e| panic!("{e}\n{text}"))
    };
    assert!(back(&preset) == preset, "the preset");
    assert_eq!(device_to_toml(&back(&preset)), device_to_toml(&preset));
    // Arm A from URDF (no DH table: a chain), B rotated about a tilted axis.
    let urdf = arm_to_urdf(&preset.arms()[0].arm);
    let from_urdf =
        hd2::io::urdf::arm_from_urdf(&urdf, "base", "tip", Some(&["q1", "q2", "q3"])).unwrap();
    assert!(from_urdf.dh().is_none());
    let mut arms = preset.arms().to_vec();
    arms[0].arm = from_urdf;
    arms[1].base = Se3::new(
        So3::from_axis_angle(&nalgebra::Vector3::new(0.3, -0.2, 1.0), 0.7).unwrap(),
        nalgebra::Vector3::new(0.01, -0.3, 0.02),
    );
    let mixed = DeviceModel::new("mixed", arms, None).unwrap();
    let text = device_to_toml(&mixed);
    assert!(
        text.contains("chain") && text.contains("rotation"),
        "{text}"
    );
    assert!(back(&mixed) == mixed, "a URDF arm and a rotated base");
    // Coupled legs, no home.
    let leg = |name: &str, y: f64| {
        format!(
            "[[arms]]\nname = \"{name}\"\nbase = {{ xyz = [0.0, {y}, 0.0], rpy = [0.1, 0.2, 0.3] }}\n\
             joints = [\n  {{ alpha = 0.0, a = 1.0, d = 0.0, theta = 0.0, name = \"q1\" }},\n  \
             {{ alpha = 0.0, a = 1.0, d = 0.0, theta = 0.0, active = false, name = \"q2\" }},\n  \
             {{ alpha = 0.0, a = 1.0, d = 0.0, theta = 0.0, active = false, name = \"q3\", \
             mimic = {{ joint = \"q2\", multiplier = -1.0, offset = 0.1 }} }},\n]\n"
        )
    };
    let legs = device_from_toml_str(
        &format!("{}{}", leg("A", 0.0), leg("B", 2.0)),
        "l.toml",
        Path::new("."),
    )
    .unwrap();
    assert!(back(&legs) == legs, "couplings");
}

#[test]
fn links_give_dh_and_chain_arms_their_inertias() {
    use hd2::arm::{ArmData, gravity_torques, mass_matrix};
    use hd2::io::device::{arm_from_toml, arm_to_toml};
    use nalgebra::Vector3;
    // Issue 26: a planar 2R arm (standard DH, a = 0.3 and 0.2), each link a uniform rod of mass
    // m_k given in its DH frame {k} at the far end, so its centre is at (−a_k/2, 0, 0) there (the
    // Robotics Toolbox convention), I_zz = m a²/12 about it. Closed forms with gravity along −y
    // (derived by hand): g₁ = (m₁ a₁/2 + m₂ a₁) g cos q₁ + m₂ (a₂/2) g cos(q₁ + q₂),
    // g₂ = m₂ (a₂/2) g cos(q₁ + q₂); M₂₂ = m₂ a₂²/4 + I₂ + J G² (rotor 2e-6 through a 10:1 gear).
    let text = r#"
name = "2R"
dh = "standard"
joints = [ { alpha = 0.0, a = 0.3, d = 0.0, theta = 0.0 }, { alpha = 0.0, a = 0.2, d = 0.0, theta = 0.0 } ]
[[links]]
mass = 0.6
com = [-0.15, 0.0, 0.0]
inertia = { ixx = 1e-5, iyy = 0.0045, izz = 0.0045 }
[[links]]
mass = 0.4
com = [-0.1, 0.0, 0.0]
inertia = { ixx = 1e-5, iyy = 0.0013333333333333333, izz = 0.0013333333333333333 }
rotor_inertia = 2e-6
gear_ratio = 10.0
"#;
    let arm = arm_from_toml(text).unwrap();
    let (m1, m2, a1, a2, g) = (0.6, 0.4, 0.3, 0.2, 9.81);
    let mut data = ArmData::new(&arm);
    for (q1, q2) in [(0.0, 0.0), (0.7, -1.1), (-2.0, 2.5)] {
        let tau = gravity_torques(&arm, &mut data, &[q1, q2], &Vector3::new(0.0, -g, 0.0)).unwrap();
        let g2 = m2 * a2 / 2.0 * g * (q1 + q2).cos();
        let g1 = (m1 * a1 / 2.0 + m2 * a1) * g * q1.cos() + g2;
        assert!(
            (tau[0] - g1).abs() < 1e-14 && (tau[1] - g2).abs() < 1e-14,
            "{tau} vs {g1} {g2}"
        );
        let m = mass_matrix(&arm, &mut data, &[q1, q2]).unwrap();
        let m22 = m2 * a2 * a2 / 4.0 + m2 * a2 * a2 / 12.0 + 2e-6 * 100.0;
        assert!((m[(1, 1)] - m22).abs() < 1e-15, "{} vs {m22}", m[(1, 1)]);
    }
    // Written (joint frames) and read back: the same model, bit for bit.
    let back = arm_from_toml(&arm_to_toml(&arm)).unwrap();
    assert_eq!(back, arm);
    assert!(arm_to_toml(&arm).contains("frame = \"joint\""));
    // A chain arm's links are in its joint frames.
    let chain = arm_from_toml(
        r#"
name = "A"
chain = [ { name = "j1", axis = [0.0, 0.0, 1.0] } ]
tip = { xyz = [0.1, 0.0, 0.0] }
[[links]]
mass = 2.0
com = [0.05, 0.0, 0.0]
"#,
    )
    .unwrap();
    assert_eq!(chain.inertia(0).mass(), 2.0);
    assert_eq!(chain.inertia(0).com().x, 0.05);
    // Errors name the line and the key.
    for (bad, needle) in [
        (
            text.replacen("[[links]]\nmass = 0.4", "[[nope]]\nmass = 0.4", 1),
            "unknown field",
        ),
        (
            text.replace("gear_ratio = 10.0", "gear_ratio = -1.0"),
            "gear_ratio",
        ),
        (text.replace("mass = 0.6", "mass = -0.6"), "mass"),
        (
            text.replace("mass = 0.6", "mass = 0.6\nframe = \"world\""),
            "frame",
        ),
        (
            text.replace("iyy = 0.0045, izz = 0.0045", "iyy = 0.0045, izz = 0.01"),
            "triangle",
        ),
    ] {
        let e = arm_from_toml(&bad).unwrap_err().to_string();
        assert!(e.contains(needle), "{needle}: {e}");
    }
    let one = text.rsplit_once("[[links]]").unwrap().0;
    let e = arm_from_toml(one).unwrap_err().to_string();
    assert!(e.contains("1 tables for 2 joints"), "{e}");
}
