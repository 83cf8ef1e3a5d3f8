//! Spherical, universal and cylindrical joints against closed forms built here with
//! nalgebra's own rotations (`Rotation3::from_scaled_axis`, `UnitQuaternion::scaled_axis`),
//! never against hd2: forward kinematics, the Jacobian by central differences on the group,
//! the group step and the re-chart, the coordinate rates integrated over a half turn and more,
//! the URDF export as three revolutes, and the device-file kinds with their errors.

use hd2_core::arm::{ArmModel, DhConvention, DhRow, JacobianFrame, Joint, JointKind};
use hd2_core::lie::Se3;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

fn rot(phi: &Vector3<f64>) -> Matrix3<f64> {
    Rotation3::from_scaled_axis(*phi).into_inner()
}

fn joint(name: &str, kind: JointKind, active: bool, at: [f64; 3], axis: [f64; 3]) -> Joint {
    Joint {
        name: name.into(),
        kind,
        active,
        offset: 0.0,
        limits: None,
        placement: Se3::from_translation(Vector3::from(at)),
        axis: Vector3::from(axis),
    }
}

/// A revolute about z at the base, a spherical joint 0.3 m along x, a prismatic along the
/// moved z, and a tip 0.1 m further along x.
fn arm() -> ArmModel {
    ArmModel::new(
        "rsp",
        vec![
            joint(
                "r",
                JointKind::Revolute,
                true,
                [0.0, 0.0, 0.0],
                [0.0, 0.0, 1.0],
            ),
            joint(
                "s",
                JointKind::Spherical,
                false,
                [0.3, 0.0, 0.0],
                [0.0, 0.0, 1.0],
            ),
            joint(
                "p",
                JointKind::Prismatic,
                true,
                [0.0, 0.0, 0.2],
                [0.0, 0.0, 1.0],
            ),
        ],
        Se3::from_translation(Vector3::new(0.1, 0.0, 0.0)),
    )
    .unwrap()
}

/// The closed form of `arm()`: `Rz(q0) Tx(0.3) exp(φ) Tz(0.2 + q4) Tx(0.1)`, with φ = q[1..4].
fn closed_form(q: &[f64]) -> (Matrix3<f64>, Vector3<f64>) {
    let rz = rot(&Vector3::new(0.0, 0.0, q[0]));
    let rs = rot(&Vector3::new(q[1], q[2], q[3]));
    let r = rz * rs;
    let p = rz * Vector3::new(0.3, 0.0, 0.0) + r * Vector3::new(0.1, 0.0, 0.2 + q[4]);
    (r, p)
}

const CONFIGS: [[f64; 5]; 5] = [
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [0.4, 0.3, -0.7, 1.1, 0.05],
    [-1.2, 0.0, std::f64::consts::FRAC_PI_2, 0.0, -0.02], // a 3-R x-y-z chart's lock
    [2.0, 3.0, 0.5, -0.4, 0.1],                           // |φ| > π (another chart of it)
    [0.7, 0.0, 0.0, std::f64::consts::PI - 1e-9, 0.0],    // |φ| at π
];

#[test]
fn spherical_joint_layout_names_and_dof() {
    let a = arm();
    assert_eq!(a.dof(), 5, "nq = nv = 1 + 3 + 1");
    assert_eq!(a.joint_count(), 3);
    assert_eq!(a.coordinate_names(), ["r", "s.x", "s.y", "s.z", "p"]);
    assert!(a.is_spherical_start(1) && !a.is_spherical_start(2));
    assert_eq!(JointKind::Spherical.dof(), 3);
}

#[test]
fn forward_kinematics_matches_the_closed_form() {
    let a = arm();
    for q in CONFIGS {
        let t = a.forward(&q).unwrap();
        let (r, p) = closed_form(&q);
        assert!((t.rotation().matrix() - r).amax() < 1e-14, "R at {q:?}");
        assert!((t.translation() - p).amax() < 1e-14, "p at {q:?}");
    }
}

#[test]
fn jacobian_columns_are_local_angular_velocity_by_central_differences() {
    let a = arm();
    let h = 1e-6;
    for q in CONFIGS {
        let j = a.jacobian_at(&q, JacobianFrame::Aligned).unwrap();
        for c in 0..5 {
            // The motion of column c, built from the closed form: scalar joints move their
            // coordinate; the spherical joint turns about its own moved axis c − 1.
            let moved = |e: f64| {
                let mut qq = q;
                if (1..4).contains(&c) {
                    let mut d = Vector3::zeros();
                    d[c - 1] = e;
                    let ball = Rotation3::from_scaled_axis(Vector3::new(q[1], q[2], q[3]))
                        * Rotation3::from_scaled_axis(d);
                    let phi = UnitQuaternion::from_rotation_matrix(&ball).scaled_axis();
                    qq[1..4].copy_from_slice(phi.as_slice());
                } else {
                    qq[c] += e;
                }
                closed_form(&qq)
            };
            let ((rp, pp), (rm, pm), (r0, _)) = (moved(h), moved(-h), moved(0.0));
            let dr = (rp - rm) / (2.0 * h) * r0.transpose();
            let w = Vector3::new(dr[(2, 1)], dr[(0, 2)], dr[(1, 0)]);
            let v = (pp - pm) / (2.0 * h);
            let col = j.column(c);
            let err = (col.fixed_rows::<3>(0) - w)
                .amax()
                .max((col.fixed_rows::<3>(3) - v).amax());
            assert!(err < 1e-8, "column {c} at {q:?}: {err:e}");
        }
        // No chart singularity: the three spherical columns' rotations are orthonormal.
        let b = j.fixed_view::<3, 3>(0, 1).into_owned();
        assert!(
            (b.transpose() * b - Matrix3::identity()).amax() < 1e-14,
            "at {q:?}"
        );
    }
}

#[test]
fn group_step_and_rechart_are_the_rotations_they_claim() {
    let a = arm();
    let steps = [
        [0.1, -0.2, 0.3],
        [2.5, 0.0, 0.0],
        [0.0, -3.0, 1.0],
        [1e-12, 0.0, -1e-12],
    ];
    for q in CONFIGS {
        for d in steps {
            let mut qq = q;
            let dv = [0.25, d[0], d[1], d[2], -0.01];
            a.integrate(&mut qq, &dv);
            let want = rot(&Vector3::new(q[1], q[2], q[3])) * rot(&Vector3::from(d));
            let got = rot(&Vector3::new(qq[1], qq[2], qq[3]));
            assert!((got - want).amax() < 1e-14, "exp(φ) exp(δ) at {q:?}, {d:?}");
            assert!(Vector3::new(qq[1], qq[2], qq[3]).norm() <= std::f64::consts::PI + 1e-15);
            assert!((qq[0] - q[0] - 0.25).abs() < 1e-15 && (qq[4] - q[4] + 0.01).abs() < 1e-15);
        }
        let mut n = q;
        n[0] += 4.0 * std::f64::consts::PI;
        a.normalize(&mut n);
        assert!((n[0] - q[0]).abs() < 1e-12, "revolute wrapped");
        let (before, after) = (
            rot(&Vector3::new(q[1], q[2], q[3])),
            rot(&Vector3::new(n[1], n[2], n[3])),
        );
        assert!(
            (before - after).amax() < 1e-14
                && Vector3::new(n[1], n[2], n[3]).norm() <= std::f64::consts::PI + 1e-15
        );
    }
}

#[test]
fn coordinate_rates_integrate_to_the_constant_body_rotation() {
    // A constant local angular velocity ω for T: R(T) = R0 exp(ω T), through |φ| = π.
    let a = arm();
    let w = Vector3::new(0.3, -1.1, 0.8);
    let (t_end, n) = (4.0, 4000);
    let dt = t_end / f64::from(n);
    let mut q = [0.0, 0.2, -0.1, 0.4, 0.0];
    let r0 = rot(&Vector3::new(q[1], q[2], q[3]));
    let rates = |q: &[f64; 5]| {
        let mut v = [0.0, w.x, w.y, w.z, 0.0];
        a.coordinate_rates(q, &mut v);
        v
    };
    let mut crossed = false;
    for _ in 0..n {
        let k1 = rates(&q);
        let stage = |k: &[f64; 5], h: f64| {
            let mut s = q;
            s.iter_mut().zip(k).for_each(|(x, k)| *x += h * k);
            s
        };
        let k2 = rates(&stage(&k1, 0.5 * dt));
        let k3 = rates(&stage(&k2, 0.5 * dt));
        let k4 = rates(&stage(&k3, dt));
        for i in 0..5 {
            q[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        crossed |= Vector3::new(q[1], q[2], q[3]).norm() > 3.0;
        a.normalize(&mut q);
    }
    assert!(crossed, "the test should pass near |φ| = π");
    let want = r0 * rot(&(w * t_end));
    let got = rot(&Vector3::new(q[1], q[2], q[3]));
    assert!((got - want).amax() < 1e-10, "{:e}", (got - want).amax());
}

#[test]
fn spherical_arm_inverse_kinematics_reaches_a_pose_at_the_three_revolute_lock() {
    // The pose of CONFIGS[2] (a 3-R chart's lock) from q = 0: Newton on the group.
    let a = arm();
    let target = a.forward(&CONFIGS[2]).unwrap();
    let mut ik = hd2_core::arm::ArmIk::new(&a);
    let mut q = [0.0; 5];
    let (res, _) = ik
        .solve(&a, &target, &mut q, 0.3, usize::MAX, false)
        .unwrap();
    assert!(res < 1e-13, "residual {res:e}");
    let (r, p) = closed_form(&q);
    assert!((r - target.rotation().matrix()).amax() < 1e-12);
    assert!((p - target.translation()).amax() < 1e-12);
}

#[test]
fn spherical_joint_refuses_what_it_cannot_be() {
    let bad = |j: Joint, why: &str| {
        let e = ArmModel::new("x", vec![j], Se3::identity())
            .unwrap_err()
            .to_string();
        assert!(e.contains(why), "{e}");
    };
    let s = joint("s", JointKind::Spherical, false, [0.0; 3], [0.0, 0.0, 1.0]);
    bad(
        Joint {
            active: true,
            ..s.clone()
        },
        "cannot be active",
    );
    bad(
        Joint {
            limits: Some([-1.0, 1.0]),
            ..s.clone()
        },
        "cannot have limits",
    );
    bad(
        Joint {
            offset: 0.2,
            ..s.clone()
        },
        "cannot have an offset",
    );
    let m = ArmModel::with_mimic(
        "x",
        vec![
            s.clone(),
            joint("r", JointKind::Revolute, false, [0.0; 3], [1.0, 0.0, 0.0]),
        ],
        Se3::identity(),
        vec![
            None,
            Some(hd2_core::arm::Mimic {
                master: "s".into(),
                multiplier: 1.0,
                offset: 0.0,
            }),
        ],
    )
    .unwrap_err()
    .to_string();
    assert!(m.contains("a spherical joint"), "{m}");
    let clash = ArmModel::new(
        "x",
        vec![
            s,
            joint("s.y", JointKind::Revolute, false, [0.0; 3], [1.0, 0.0, 0.0]),
        ],
        Se3::identity(),
    )
    .unwrap_err()
    .to_string();
    assert!(clash.contains("spherical joint's coordinate"), "{clash}");
}

#[test]
fn dh_spherical_row_is_the_ball_at_the_rows_joint() {
    // Standard DH: A = exp(φ) Rz(θ) Tz(d) Tx(a) Rx(α) for the spherical row.
    let rows = [
        DhRow::revolute(0.3, 0.2, 0.1, 0.4),
        DhRow {
            kind: JointKind::Spherical,
            active: false,
            ..DhRow::revolute(-0.5, 0.25, 0.05, 0.3)
        },
    ];
    let arm = ArmModel::from_dh("d", &rows, DhConvention::Standard, None).unwrap();
    assert_eq!(arm.dof(), 4);
    let q = [0.6, 0.4, -0.9, 0.2];
    let row = |theta: f64, d: f64, a: f64, alpha: f64, ball: Matrix3<f64>| {
        let r = ball * rot(&Vector3::new(0.0, 0.0, theta));
        let p = ball * Vector3::new(0.0, 0.0, d) + r * Vector3::new(a, 0.0, 0.0);
        (r * rot(&Vector3::new(alpha, 0.0, 0.0)), p)
    };
    let (r1, p1) = row(0.4 + q[0], 0.1, 0.2, 0.3, Matrix3::identity());
    let (r2, p2) = row(0.3, 0.05, 0.25, -0.5, rot(&Vector3::new(q[1], q[2], q[3])));
    let (r, p) = (r1 * r2, p1 + r1 * p2);
    let t = arm.forward(&q).unwrap();
    assert!((t.rotation().matrix() - r).amax() < 1e-14);
    assert!((t.translation() - p).amax() < 1e-14);
    // Its parameter sensitivities still match central differences of the closed form.
    let (_, pj) = hd2_core::arm::parameter_jacobian(&arm, &q).unwrap();
    let h = 1e-6;
    let theta_col = pj.column(7); // row 1's θ
    let dp = (row(
        0.3 + h,
        0.05,
        0.25,
        -0.5,
        rot(&Vector3::new(q[1], q[2], q[3])),
    )
    .1 - row(
        0.3 - h,
        0.05,
        0.25,
        -0.5,
        rot(&Vector3::new(q[1], q[2], q[3])),
    )
    .1) / (2.0 * h);
    assert!((theta_col.fixed_rows::<3>(3) - r1 * dp).amax() < 1e-8);
}

#[test]
fn urdf_export_writes_a_spherical_joint_as_three_revolutes() {
    // Rx(a) Ry(b) Rz(c) of the exported chain equals exp(φ) of the spherical joint.
    let a = arm();
    let urdf = hd2_io::urdf::arm_to_urdf(&a);
    assert!(
        urdf.contains("name=\"s.x\"") && urdf.contains("name=\"s.z\""),
        "{urdf}"
    );
    // Another reader (here: hd2's without hd2's own annotation) sees three revolutes.
    let plain: String = urdf
        .lines()
        .filter(|l| !l.contains("spherical_joints"))
        .map(|l| format!("{l}\n"))
        .collect();
    let back = hd2_io::urdf::arm_from_urdf(&plain, "base", "tip", None).unwrap();
    assert_eq!(back.dof(), 5);
    assert_eq!(back.joint_count(), 5);
    let (ea, eb, ec) = (0.4, -1.0, 0.7);
    let ball = Rotation3::from_axis_angle(&Vector3::x_axis(), ea)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), eb)
        * Rotation3::from_axis_angle(&Vector3::z_axis(), ec);
    let phi = UnitQuaternion::from_rotation_matrix(&ball).scaled_axis();
    let q_ball = [0.3, phi.x, phi.y, phi.z, 0.04];
    let q_euler = [0.3, ea, eb, ec, 0.04];
    let (t1, t2) = (a.forward(&q_ball).unwrap(), back.forward(&q_euler).unwrap());
    assert!(t1.difference(&t2).amax() < 1e-14);
}

const DEVICE: &str = r#"
name = "kinds"
[[arms]]
name = "a"
chain = [
  { name = "c", kind = "cylindrical", axis = [0.0, 0.0, 1.0] },
  { name = "u", kind = "universal", active = false, placement = { xyz = [0.2, 0.0, 0.0] } },
  { name = "s", kind = "spherical", active = false, placement = { xyz = [0.1, 0.0, 0.0] } },
]
[[arms]]
name = "b"
base = { xyz = [0.0, 0.3, 0.0] }
chain = [
  { name = "r1" },
  { name = "r2", placement = { xyz = [0.3, 0.0, 0.0] } },
  { name = "r3", placement = { xyz = [0.0, -0.3, 0.0] }, active = false },
]
"#;

#[test]
fn device_file_kinds_expand_and_round_trip_bit_for_bit() {
    let dev = hd2_io::device::device_from_toml_str(DEVICE, "kinds.toml", std::path::Path::new("."))
        .unwrap();
    let names = dev.arms()[0].arm.coordinate_names().to_vec();
    assert_eq!(names, ["c.r", "c.p", "u.1", "u.2", "s.x", "s.y", "s.z"]);
    let kinds: Vec<_> = dev.arms()[0].arm.joints().iter().map(|j| j.kind).collect();
    use JointKind::{Prismatic as P, Revolute as R, Spherical as S};
    assert_eq!(kinds, [R, P, R, R, S]);
    // Universal: z then y at one origin; cylindrical: both about z at one origin.
    let j = dev.arms()[0].arm.joints();
    assert_eq!((j[2].axis, j[3].axis), (Vector3::z(), Vector3::y()));
    assert_eq!(j[3].placement, Se3::identity());
    assert_eq!((j[0].axis, j[1].axis), (Vector3::z(), Vector3::z()));
    let text = hd2_io::device::device_to_toml(&dev);
    let back = hd2_io::device::device_from_toml_str(&text, "kinds.toml", std::path::Path::new("."))
        .unwrap();
    assert_eq!(back, dev, "round trip");
    assert_eq!(hd2_io::device::device_to_toml(&back), text);
}

#[test]
fn device_file_kind_errors_name_the_joint_and_the_key() {
    let try_chain = |joint: &str| {
        let text = format!(
            "[[arms]]\nname = \"a\"\nchain = [{joint}]\n[[arms]]\nname = \"b\"\nchain = [{{ name = \"r\" }}]\n"
        );
        hd2_io::device::device_from_toml_str(&text, "kinds.toml", std::path::Path::new("."))
            .unwrap_err()
            .to_string()
    };
    let cases = [
        (r#"{ name = "s", kind = "spherical" }"#, "cannot be active"),
        (
            r#"{ name = "s", kind = "spherical", active = false, limits = [0.0, 1.0] }"#,
            "cannot have limits",
        ),
        (
            r#"{ name = "u", kind = "universal", axes = [[0.0, 0.0, 1.0], [0.0, 0.0, 2.0]] }"#,
            "must not be parallel",
        ),
        (
            r#"{ name = "u", kind = "universal", limits = [0.0, 1.0] }"#,
            "takes no `limits`",
        ),
        (
            r#"{ name = "c", kind = "cylindrical", axes = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] }"#,
            "belongs to a universal",
        ),
        (
            r#"{ name = "r", axes = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] }"#,
            "belongs to a universal",
        ),
        (r#"{ name = "r", kind = "ball" }"#, "universal, cylindrical"),
    ];
    for (joint, why) in cases {
        let e = try_chain(joint);
        assert!(e.contains(why) && e.contains("arm 'a'"), "{joint}: {e}");
    }
}

#[test]
fn urdf_round_trip_keeps_the_spherical_joint() {
    let a = arm();
    let urdf = hd2_io::urdf::arm_to_urdf(&a);
    let back = hd2_io::urdf::arm_from_urdf(&urdf, "base", "tip", Some(&["r", "p"])).unwrap();
    assert_eq!(back.coordinate_names(), a.coordinate_names());
    let kinds: Vec<_> = back.joints().iter().map(|j| j.kind).collect();
    assert_eq!(
        kinds,
        [
            JointKind::Revolute,
            JointKind::Spherical,
            JointKind::Prismatic
        ]
    );
    for q in CONFIGS {
        let (t1, t2) = (a.forward(&q).unwrap(), back.forward(&q).unwrap());
        assert!(t1.difference(&t2).amax() < 1e-14, "at {q:?}");
    }
    // A listed name that is not hd2's triple is an error naming it.
    let broken = urdf.replace("spherical_joints=\"s\"", "spherical_joints=\"r\"");
    let e = hd2_io::urdf::arm_from_urdf(&broken, "base", "tip", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("'r' is not a spherical joint"), "{e}");
}

#[test]
fn arms_round_trip_through_their_own_toml_bit_for_bit() {
    let dev = hd2_core::device::DeviceModel::hd2().unwrap();
    let dh = dev.arms()[0].arm.clone();
    let urdf =
        hd2_io::urdf::arm_from_urdf(&hd2_io::urdf::arm_to_urdf(&dh), "base", "tip", None).unwrap();
    // A non-unit axis is normalised once; written out and read back it stays those bits (the
    // fuzz target arm_toml found a last-bit change here).
    let skew = ArmModel::new(
        "skew",
        vec![joint(
            "w",
            JointKind::Revolute,
            true,
            [0.01, 0.0, 0.0],
            [1.0, -1.0, 0.0],
        )],
        Se3::identity(),
    )
    .unwrap();
    for a in [dh, arm(), urdf, skew] {
        let text = hd2_io::device::arm_to_toml(&a);
        let back = hd2_io::device::arm_from_toml(&text).unwrap();
        assert_eq!(back, a, "{text}");
        assert_eq!(hd2_io::device::arm_to_toml(&back), text);
    }
    let e = hd2_io::device::arm_from_toml("name = \"x\"\njoints = [{ alpha = 0.0 }]\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing field"), "{e}");
}

/// A cylindrical DH row is its two exact rows: the closed form `Rz(θ + q₁) Tz(d + q₂) Tx(a)
/// Rx(α)` (standard) and `Rx(α) Tx(a) Rz(θ + q₁) Tz(d + q₂)` (modified), from a device file.
#[test]
fn cylindrical_dh_row_is_its_closed_form_in_both_conventions() {
    for (conv, modified) in [("standard", false), ("modified", true)] {
        let text = format!(
            "[[arms]]\nname = \"a\"\ndh = \"{conv}\"\njoints = [\n  {{ alpha = 0.4, a = 0.2, d = 0.1, theta = 0.3, kind = \"cylindrical\", name = \"c\" }},\n  {{ alpha = 0.0, a = 0.15, d = 0.0, theta = 0.0 }},\n]\n[[arms]]\nname = \"b\"\nchain = [{{ name = \"r\" }}]\n"
        );
        let dev = hd2_io::device::device_from_toml_str(&text, "c.toml", std::path::Path::new("."))
            .unwrap();
        let arm = &dev.arms()[0].arm;
        assert_eq!(arm.coordinate_names(), ["c.r", "c.p", "joint3"]);
        let q = [0.7, 0.05, -0.4];
        let row = |alpha: f64, a: f64, d: f64, theta: f64| -> (Matrix3<f64>, Vector3<f64>) {
            let (rz, rx) = (
                rot(&Vector3::new(0.0, 0.0, theta)),
                rot(&Vector3::new(alpha, 0.0, 0.0)),
            );
            if modified {
                (
                    rx * rz,
                    rx * Vector3::new(a, 0.0, 0.0) + rx * rz * Vector3::new(0.0, 0.0, d),
                )
            } else {
                (rz * rx, rz * Vector3::new(a, 0.0, d))
            }
        };
        let (r1, p1) = row(0.4, 0.2, 0.1 + q[1], 0.3 + q[0]);
        let (r2, p2) = row(0.0, 0.15, 0.0, q[2]);
        let t = arm.forward(&q).unwrap();
        assert!((t.rotation().matrix() - r1 * r2).amax() < 1e-14, "{conv}");
        assert!((t.translation() - (p1 + r1 * p2)).amax() < 1e-14, "{conv}");
    }
    let bad = "[[arms]]\nname = \"a\"\njoints = [{ alpha = 0.0, a = 0.0, d = 0.0, theta = 0.0, kind = \"universal\" }]\n[[arms]]\nname = \"b\"\nchain = [{ name = \"r\" }]\n";
    let e = hd2_io::device::device_from_toml_str(bad, "u.toml", std::path::Path::new("."))
        .unwrap_err()
        .to_string();
    assert!(e.contains("a universal joint is two DH rows"), "{e}");
}
