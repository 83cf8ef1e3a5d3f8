//! URDF import/export (issue 3): round trip on random arms to 1e-12, a hand-written URDF with
//! fixed joints against its hand-computed pose, and every rejected input.

mod common;

use std::f64::consts::FRAC_PI_2;

use common::strategies as gen_;
use hd2::arm::{JacobianFrame, JointKind};
use hd2::io::urdf::{UrdfError, arm_from_urdf, arm_to_urdf};
use nalgebra::Vector3;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn export_then_import_keeps_the_kinematics((arm, q) in gen_::arm_and_q()) {
        let text = arm_to_urdf(&arm);
        let back = arm_from_urdf(&text, "base", "tip", None).unwrap();
        prop_assert_eq!(back.dof(), arm.dof());
        let (a, b) = (arm.forward(&q).unwrap(), back.forward(&q).unwrap());
        prop_assert!((a.to_matrix() - b.to_matrix()).amax() < 1e-12);
        for frame in [JacobianFrame::Spatial, JacobianFrame::Aligned, JacobianFrame::Body] {
            let (ja, jb) = (arm.jacobian_at(&q, frame).unwrap(), back.jacobian_at(&q, frame).unwrap());
            prop_assert!((ja - jb).amax() < 1e-12, "{:?}", frame);
        }
        for (ja, jb) in arm.joints().iter().zip(back.joints()) {
            prop_assert_eq!(ja.kind, jb.kind);
            prop_assert_eq!(&ja.name, &jb.name);
        }
    }
}

const TWO_LINK: &str = r#"<?xml version="1.0"?>
<robot name="two_link">
  <link name="world"/>
  <link name="base"/>
  <link name="upper"/>
  <link name="mount"/>
  <link name="slider"/>
  <link name="tool"/>
  <link name="elsewhere"/>
  <joint name="world_to_base" type="fixed">
    <parent link="world"/><child link="base"/>
    <origin xyz="0 0 1" rpy="0 0 0"/>
  </joint>
  <joint name="shoulder" type="continuous">
    <parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/>
    <axis xyz="0 0 2"/>
  </joint>
  <joint name="mount_fixed" type="fixed">
    <parent link="upper"/><child link="mount"/>
    <origin xyz="1 0 0" rpy="0 0 1.5707963267948966"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="mount"/><child link="slider"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.4" effort="1" velocity="1"/>
  </joint>
  <joint name="tool_fixed" type="fixed">
    <parent link="slider"/><child link="tool"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
  </joint>
  <joint name="other" type="revolute">
    <parent link="base"/><child link="elsewhere"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>
"#;

/// By hand: the shoulder at z = 0.5 above `base` (the world→base offset is not part of the
/// chain from `base`), rotating about z; the mount 1 m along the upper arm, turned 90° about z;
/// the slide along the mount's x (= the upper arm's y); the tool 0.25 above.
#[test]
fn fixed_joints_fold_and_limits_read() {
    let arm = arm_from_urdf(TWO_LINK, "base", "tool", None).unwrap();
    assert_eq!(arm.dof(), 2);
    assert_eq!(arm.joints()[0].name, "shoulder");
    assert_eq!(arm.joints()[0].limits, None);
    assert_eq!(arm.joints()[1].kind, JointKind::Prismatic);
    assert_eq!(arm.joints()[1].limits, Some([-0.1, 0.4]));
    assert_eq!(arm.joints()[0].axis, Vector3::z(), "axis normalised");
    let (q1, s) = (FRAC_PI_2, 0.3);
    let tip = arm.forward(&[q1, s]).unwrap();
    // Upper arm along +y after a quarter turn; the mount at (0, 1, 0.5); slide along −x.
    let expected = Vector3::new(-s, 1.0, 0.75);
    assert!(
        (tip.translation() - expected).amax() < 1e-15,
        "{}",
        tip.translation()
    );
    // From the world link the fixed world→base offset is included.
    let from_world = arm_from_urdf(TWO_LINK, "world", "tool", None).unwrap();
    let t = from_world.forward(&[q1, s]).unwrap();
    assert!((t.translation() - expected - Vector3::z()).amax() < 1e-15);
    // Active subset by name.
    let partial = arm_from_urdf(TWO_LINK, "base", "tool", Some(&["slide"])).unwrap();
    assert_eq!(partial.active_indices().collect::<Vec<_>>(), vec![1]);
}

fn expect_err(
    text: &str,
    base: &str,
    tip: &str,
    active: Option<&[&str]>,
    needle: &str,
) -> UrdfError {
    let err = arm_from_urdf(text, base, tip, active).unwrap_err();
    assert!(
        err.to_string().contains(needle),
        "'{err}' should mention '{needle}'"
    );
    err
}

#[test]
fn bad_urdf_is_an_error_naming_the_joint_or_link() {
    expect_err("<robot", "a", "b", None, "parse");
    expect_err(TWO_LINK, "base", "nope", None, "link 'nope' (the tip)");
    expect_err(TWO_LINK, "nope", "tool", None, "link 'nope' (the base)");
    expect_err(
        TWO_LINK,
        "upper",
        "elsewhere",
        None,
        "not below base link 'upper'",
    );
    expect_err(TWO_LINK, "tool", "base", None, "not below");
    expect_err(
        TWO_LINK,
        "base",
        "tool",
        Some(&["elbow"]),
        "active joint 'elbow'",
    );
    let floating = TWO_LINK.replace(
        r#"name="slide" type="prismatic""#,
        r#"name="slide" type="floating""#,
    );
    expect_err(
        &floating,
        "base",
        "tool",
        None,
        "joint 'slide' has unsupported type floating",
    );
    let planar = TWO_LINK.replace(
        r#"name="slide" type="prismatic""#,
        r#"name="slide" type="planar""#,
    );
    expect_err(&planar, "base", "tool", None, "unsupported type planar");
    // Mimic joints are supported (see `mimic_joints_follow_their_master`); a joint that
    // mimics itself is still an error naming it.
    let mimic = TWO_LINK.replace(
        r#"<axis xyz="1 0 0"/>
    <limit lower="-0.1""#,
        r#"<axis xyz="1 0 0"/><mimic joint="slide"/>
    <limit lower="-0.1""#,
    );
    expect_err(&mimic, "base", "tool", None, "('slide') mimics itself");
    let missing = TWO_LINK.replace(r#"<link name="mount"/>"#, "");
    expect_err(
        &missing,
        "base",
        "tool",
        None,
        "link 'mount' (the child of joint 'mount_fixed')",
    );
    let looped = TWO_LINK.replace(
        r#"<parent link="base"/><child link="elsewhere"/>"#,
        r#"<parent link="base"/><child link="slider"/>"#,
    );
    expect_err(&looped, "base", "tool", None, "link 'slider' closes a loop");
    // A cycle away from the chosen chain (c below d below c, each with one parent) is no
    // tree either: refused, naming a link of it (issue 25).
    let cycle = TWO_LINK.replace(
        "</robot>",
        r#"<link name="c"/><link name="d"/>
  <joint name="cd" type="fixed"><parent link="c"/><child link="d"/></joint>
  <joint name="dc" type="fixed"><parent link="d"/><child link="c"/></joint>
</robot>"#,
    );
    let e = expect_err(&cycle, "base", "tool", None, "closes a loop");
    assert!(
        e.to_string().contains("'c'") || e.to_string().contains("'d'"),
        "{e}"
    );
    let zero_axis = TWO_LINK.replace(r#"<axis xyz="0 0 2"/>"#, r#"<axis xyz="0 0 0"/>"#);
    expect_err(
        &zero_axis,
        "base",
        "tool",
        None,
        "joint 0 ('shoulder'): joint axis has zero length",
    );
}

/// A `<mimic>` joint has no entry of its own in `q`: the arm with `slide = 0.5·shoulder + 0.1`
/// is the plain arm at `[θ, 0.5θ + 0.1]`, and its one Jacobian column is the chain rule
/// `J[:, shoulder] + 0.5 · J[:, slide]` — checked against central differences of the FK too.
#[test]
fn mimic_joints_follow_their_master() {
    let text = TWO_LINK.replace(
        r#"<axis xyz="1 0 0"/>
    <limit lower="-0.1""#,
        r#"<axis xyz="1 0 0"/><mimic joint="shoulder" multiplier="0.5" offset="0.1"/>
    <limit lower="-0.1""#,
    );
    assert_ne!(text, TWO_LINK);
    let plain = arm_from_urdf(TWO_LINK, "base", "tool", None).unwrap();
    let arm = arm_from_urdf(&text, "base", "tool", None).unwrap();
    assert_eq!((arm.dof(), arm.joint_count(), plain.dof()), (1, 2, 2));
    assert!(arm.has_mimic() && arm.coordinate_names() == ["shoulder"]);
    for theta in [-1.3, 0.0, 0.4, 2.9] {
        let full = [theta, 0.5 * theta + 0.1];
        let (a, b) = (
            arm.forward(&[theta]).unwrap(),
            plain.forward(&full).unwrap(),
        );
        assert!((a.to_matrix() - b.to_matrix()).amax() < 1e-15);
        for frame in [
            JacobianFrame::Spatial,
            JacobianFrame::Aligned,
            JacobianFrame::Body,
        ] {
            let j = arm.jacobian_at(&[theta], frame).unwrap();
            let jp = plain.jacobian_at(&full, frame).unwrap();
            let folded = jp.column(0) + jp.column(1) * 0.5;
            assert!((j.column(0) - folded).amax() < 1e-15, "{frame:?}");
        }
        // Central differences of the tip position against the aligned Jacobian's v rows.
        let h = 1e-6;
        let p = |t: f64| *arm.forward(&[t]).unwrap().translation();
        let fd = (p(theta + h) - p(theta - h)) / (2.0 * h);
        let j = arm.jacobian_at(&[theta], JacobianFrame::Aligned).unwrap();
        assert!((j.fixed_view::<3, 1>(3, 0) - fd).amax() < 1e-8);
    }
    // Written back, the relation survives.
    let back = arm_from_urdf(&arm_to_urdf(&arm), "base", "tip", None).unwrap();
    assert_eq!(back.dof(), 1);
    let (a, b) = (arm.forward(&[0.7]).unwrap(), back.forward(&[0.7]).unwrap());
    assert!((a.to_matrix() - b.to_matrix()).amax() < 1e-12);
    // A mimic whose master is outside the chain is a coordinate of its own.
    let outside = text.replace(r#"<mimic joint="shoulder""#, r#"<mimic joint="gripper""#);
    let arm = arm_from_urdf(&outside, "base", "tool", None).unwrap();
    assert_eq!(arm.coordinate_names(), ["shoulder", "gripper"]);
    let (a, b) = (
        arm.forward(&[0.3, 2.0]).unwrap(),
        plain.forward(&[0.3, 1.1]).unwrap(),
    );
    assert!((a.to_matrix() - b.to_matrix()).amax() < 1e-15);
}

/// Everything but links, joints, limits and mimic relations is ignored: a texture without a
/// file name (which urdf-rs alone rejects), gazebo and transmission blocks, sensors.
#[test]
fn a_real_files_extras_are_ignored() {
    let noisy = TWO_LINK.replace(
        r#"<link name="world"/>"#,
        r#"<link name="world"><visual><geometry><box size="1 1 1"/></geometry>
      <material name="m"><texture/></material></visual></link>
  <material name="top"><color rgba="1 0 0 1"/><texture/></material>
  <gazebo reference="world"><sensor type="camera" name="c"/></gazebo>
  <transmission name="t"><type>transmission_interface/SimpleTransmission</type></transmission>"#,
    );
    let a = arm_from_urdf(&noisy, "base", "tool", None).unwrap();
    let b = arm_from_urdf(TWO_LINK, "base", "tool", None).unwrap();
    assert_eq!(a, b);
}

/// Issue 14's URDF defects: a file nested 15 000 elements deep (a stack overflow in the
/// recursive XML reader before the kinematic pre-pass) loads; duplicate links or joints,
/// `active` naming a joint twice, and reversed or NaN limits are errors naming them instead
/// of being accepted or read as "no limits".
#[test]
fn hostile_urdfs_fail_cleanly() {
    let deep = TWO_LINK.replace(
        "</robot>",
        &format!("{}{}</robot>", "<x>".repeat(15_000), "</x>".repeat(15_000)),
    );
    assert!(arm_from_urdf(&deep, "base", "tool", None).is_ok());
    let dup_link = TWO_LINK.replace(
        r#"<link name="tool"/>"#,
        r#"<link name="tool"/><link name="tool"/>"#,
    );
    expect_err(&dup_link, "base", "tool", None, "link 'tool' appears twice");
    let dup_joint = TWO_LINK.replace(r#"name="slide""#, r#"name="shoulder""#);
    expect_err(
        &dup_joint,
        "base",
        "tool",
        None,
        "joint 'shoulder' appears twice",
    );
    expect_err(
        TWO_LINK,
        "base",
        "tool",
        Some(&["shoulder", "shoulder"]),
        "active joint 'shoulder' appears twice",
    );
    let reversed = TWO_LINK.replace(r#"lower="-0.1""#, r#"lower="5""#);
    assert_ne!(reversed, TWO_LINK);
    expect_err(
        &reversed,
        "base",
        "tool",
        None,
        "joint 'slide' has limits [5",
    );
    let nan = TWO_LINK.replace(r#"lower="-0.1""#, r#"lower="nan""#);
    expect_err(&nan, "base", "tool", None, "joint 'slide' has limits [NaN");
}

/// Issue 25 (noticed at the last stop): an arm had no joint limit of its own — a 40 000-joint
/// URDF chain loaded (the 512-joint limit held only for a device). An arm longer than a device
/// may be is refused, naming the limit; one at the limit loads.
#[test]
fn an_arm_longer_than_a_device_may_be_is_refused() {
    let chain = |n: usize| {
        let mut s = String::from("<robot name=\"long\"><link name=\"l0\"/>");
        for i in 0..n {
            s += &format!(
                "<link name=\"l{}\"/><joint name=\"j{i}\" type=\"continuous\"><parent link=\"l{i}\"/>\
                 <child link=\"l{}\"/><origin xyz=\"0 0 0.01\"/><axis xyz=\"0 0 1\"/></joint>",
                i + 1,
                i + 1
            );
        }
        s + "</robot>"
    };
    let max = hd2::device::MAX_DEVICE_JOINTS;
    let ok = arm_from_urdf(&chain(max), "l0", &format!("l{max}"), None).unwrap();
    assert_eq!(ok.dof(), max);
    expect_err(
        &chain(max + 1),
        "l0",
        &format!("l{}", max + 1),
        None,
        "an arm may have at most 512 joints",
    );
}

#[test]
fn inertials_merge_into_the_moving_bodies() {
    // Issue 26: `<inertial>` was dropped. Body of j1 = l1 (inertial frame turned by Rz(π/2)) +
    // l1b fixed 0.2 above it; body of j2 = l2 + a sensor fixed off it; the base's own mass and a
    // movable side branch are not part of the arm. Expected values from the point-mass sums
    // Σ m_k c_k and Σ [Ī_k + m_k (|d_k|² 1 − d_k d_kᵀ)], written out here.
    let text = r#"<robot name="r">
  <link name="base_link"><inertial><mass value="10"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="l1"><inertial><origin xyz="0.1 0 0" rpy="0 0 1.5707963267948966"/><mass value="2"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03"/></inertial></link>
  <link name="l1b"><inertial><mass value="1"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <link name="side"><inertial><mass value="5"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0 0 0.05"/><mass value="0.5"/><inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.001"/></inertial></link>
  <link name="sensor"><inertial><origin xyz="0 0.1 0"/><mass value="0.2"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="j1" type="continuous"><parent link="base_link"/><child link="l1"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/></joint>
  <joint name="f1" type="fixed"><parent link="l1"/><child link="l1b"/><origin xyz="0 0 0.2"/></joint>
  <joint name="js" type="continuous"><parent link="l1"/><child link="side"/><axis xyz="0 0 1"/></joint>
  <joint name="j2" type="continuous"><parent link="l1b"/><child link="l2"/><origin xyz="0.3 0 0"/><axis xyz="1 0 0"/></joint>
  <joint name="fs" type="fixed"><parent link="l2"/><child link="sensor"/><origin xyz="0 0 0"/></joint>
</robot>"#;
    let arm = arm_from_urdf(text, "base_link", "l2", None).unwrap();
    assert!(arm.has_inertia());
    let b0 = arm.inertia(0);
    assert!((b0.mass() - 3.0).abs() < 1e-15);
    let c0 = Vector3::new(0.2 / 3.0, 0.0, 0.2 / 3.0);
    assert!((b0.com() - c0).amax() < 1e-15);
    // l1: Ī = diag(0.02, 0.01, 0.03) (turned), d = (0.1, 0, 0) − c0; l1b: diag(0.001), d = (0, 0, 0.2) − c0.
    let par = |m: f64, d: Vector3<f64>| {
        (nalgebra::Matrix3::identity() * d.norm_squared() - d * d.transpose()) * m
    };
    let expected = nalgebra::Matrix3::from_diagonal(&Vector3::new(0.02, 0.01, 0.03))
        + par(2.0, Vector3::new(0.1, 0.0, 0.0) - c0)
        + nalgebra::Matrix3::identity() * 0.001
        + par(1.0, Vector3::new(0.0, 0.0, 0.2) - c0);
    assert!(
        (b0.rotational() - expected).amax() < 1e-15,
        "{}",
        b0.rotational()
    );
    let b1 = arm.inertia(1);
    assert!((b1.mass() - 0.7).abs() < 1e-15);
    let c1 = Vector3::new(0.0, 0.02 / 0.7, 0.025 / 0.7);
    assert!((b1.com() - c1).amax() < 1e-15);
    let expected = nalgebra::Matrix3::from_diagonal(&Vector3::new(0.004, 0.004, 0.001))
        + par(0.5, Vector3::new(0.0, 0.0, 0.05) - c1)
        + par(0.2, Vector3::new(0.0, 0.1, 0.0) - c1);
    assert!((b1.rotational() - expected).amax() < 1e-15);
    // Written and read back: the same bodies, bit for bit but the symmetrisation.
    let back = arm_from_urdf(&arm_to_urdf(&arm), "base", "tip", None).unwrap();
    for i in 0..2 {
        let (a, b) = (arm.inertia(i), back.inertia(i));
        assert_eq!(a.mass(), b.mass());
        assert!(
            (a.com() - b.com()).amax() == 0.0 && (a.rotational() - b.rotational()).amax() < 1e-18
        );
    }
    // Moments that break the triangle inequality are kept as written (as Pinocchio keeps
    // them: CAD exports have them), and told apart; a negative mass names its link.
    let odd = text.replace(
        r#"ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03""#,
        r#"ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.03""#,
    );
    let odd = arm_from_urdf(&odd, "base_link", "l2", None).unwrap();
    assert!(odd.inertia(0).mass() == 3.0 && arm.inertia(0).is_physical());
    let written = hd2::lie::Inertia::from_urdf_as_written(
        2.0,
        &hd2::lie::Se3::identity(),
        [0.01, 0.0, 0.0, 0.01, 0.0, 0.03],
        "l1",
    )
    .unwrap();
    assert!(!written.is_physical());
    let bad = text.replace(r#"<mass value="0.5"/>"#, r#"<mass value="-0.5"/>"#);
    let e = arm_from_urdf(&bad, "base_link", "l2", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("link 'l2'") && e.contains("mass"), "{e}");
}
