//! Whole-device model files (issue 24 item 4): one tree with every arm at its base, the handle,
//! and the loop closure, for MuJoCo (MJCF, closure as `weld` equality constraints) and for
//! URDF consumers (Pinocchio, RViz, ros2_control: closure as a documented `<hd2_closure>`
//! element, motors as `<transmission>`s).
//!
//! Names: links and bodies `<arm>/<joint>_link` (the MCAP logs' `/tf` frames), joints
//! `<arm>.<joint>` (hd2's labels, so a `sensor_msgs/JointState` from hd2 names them as the
//! model does). The handle is `handle`, a child of the first arm's tip; every other arm's tip
//! carries `<arm>/handle`, which the closure welds to `handle`.
//!
//! What the device file does not give is not invented: a link's `<inertial>` (and in the MJCF a
//! joint's rotor `armature`) only where the arm has one — a massless MJCF body carries MuJoCo's
//! lower bounds on mass and inertia; actuator limits (`effort`, `velocity` on a
//! joint of the device file) where it gives them — else the MJCF motor is unbounded and the
//! URDF's required `effort`/`velocity` are 0, "not given". The XML is written
//! by hand, as the per-arm URDF is: a few fixed element shapes with every text escaped.

use std::fmt::Write as _;

use hd2_core::arm::{ArmModel, JointKind};
use hd2_core::device::DeviceModel;
use hd2_core::lie::{Se3, So3};
use nalgebra::Vector3;

use crate::urdf::{ChainNotes, escape, origin_tag, write_chain};

/// The whole device as one URDF document (see the [module docs](self)). Revolute joints are
/// `revolute`, so Pinocchio's `nq` is the number of joints (12 on the HD²); the closure of arm
/// `k > 0` is `<hd2_closure name="<arm>.closure" link1="handle" link2="<arm>/handle"
/// type="weld"/>` (the two frames coincide), which URDF parsers ignore; each motor has a
/// `transmission_interface/SimpleTransmission` with an effort interface and reduction 1 (hd2's
/// torques are joint torques).
#[must_use]
pub fn device_to_urdf(model: &DeviceModel) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<?xml version=\"1.0\"?>\n<robot name=\"{}\">\n  <link name=\"world\"/>",
        escape(model.name())
    );
    let mut notes = ChainNotes::default();
    for (k, a) in model.arms().iter().enumerate() {
        let name = a.arm.name();
        let _ = writeln!(
            s,
            "  <joint name=\"{}.base_joint\" type=\"fixed\">\n    <parent link=\"world\"/>\n    <child link=\"{}/base\"/>\n    {}\n  </joint>",
            escape(name),
            escape(name),
            origin_tag(&a.base)
        );
        notes.extend(write_chain(
            &mut s,
            &a.arm,
            &format!("{name}/"),
            &format!("{name}."),
        ));
        let handle = handle_name(model, k);
        let _ = writeln!(
            s,
            "  <link name=\"{}\"/>\n  <joint name=\"{}.handle_joint\" type=\"fixed\">\n    <parent link=\"{}/tip\"/>\n    <child link=\"{}\"/>\n    {}\n  </joint>",
            escape(&handle),
            escape(name),
            escape(name),
            escape(&handle),
            origin_tag(&a.handle)
        );
    }
    for k in 1..model.arms().len() {
        let name = model.arms()[k].arm.name();
        let _ = writeln!(
            s,
            "  <hd2_closure name=\"{}.closure\" link1=\"handle\" link2=\"{}\" type=\"weld\"/>",
            escape(name),
            escape(&handle_name(model, k))
        );
    }
    for label in motor_joints(model) {
        let _ = writeln!(
            s,
            "  <transmission name=\"{0}_transmission\">\n    <type>transmission_interface/SimpleTransmission</type>\n    <joint name=\"{0}\">\n      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>\n    </joint>\n    <actuator name=\"{0}_motor\">\n      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>\n      <mechanicalReduction>1</mechanicalReduction>\n    </actuator>\n  </transmission>",
            escape(&label)
        );
    }
    notes.write(&mut s);
    s.push_str("</robot>\n");
    s
}

/// The handle frame's link or body on arm `k`: `handle` on the first arm, `<arm>/handle` on
/// the others.
fn handle_name(model: &DeviceModel, k: usize) -> String {
    if k == 0 {
        "handle".into()
    } else {
        format!("{}/handle", model.arms()[k].arm.name())
    }
}

/// The joints the motors drive, as `<arm>.<joint>` (active order).
fn motor_joints(model: &DeviceModel) -> Vec<String> {
    model
        .active_joints()
        .iter()
        .map(|&(k, c)| {
            let arm = &model.arms()[k].arm;
            format!("{}.{}", arm.name(), arm.coordinate_joint(c).name)
        })
        .collect()
}

fn pos_quat(t: &Se3) -> String {
    let p = t.translation();
    let [w, x, y, z] = t.rotation().to_quaternion();
    format!(
        "pos=\"{:?} {:?} {:?}\" quat=\"{w:?} {x:?} {y:?} {z:?}\"",
        p.x, p.y, p.z
    )
}

/// The joint frame's placement in its parent body, the joint's constant offset included (so the
/// MuJoCo joint's value is hd2's joint variable, as in the URDF).
fn body_placement(j: &hd2_core::arm::Joint) -> Se3 {
    let motion = match j.kind {
        JointKind::Revolute => Se3::new(So3::exp(&(j.axis * j.offset)), Vector3::zeros()),
        JointKind::Prismatic | JointKind::Spherical => Se3::from_translation(j.axis * j.offset),
    };
    j.placement * motion
}

/// A body's `<inertial>` (centre, mass, full inertia about the centre in the body's axes), or
/// nothing for a massless body (MuJoCo's `boundmass`/`boundinertia` then apply).
fn inertial_tag(b: &hd2_core::lie::Inertia, indent: &str) -> String {
    if b.is_zero() {
        return String::new();
    }
    let (c, [xx, xy, xz, yy, yz, zz]) = (b.com(), b.urdf_entries());
    format!(
        "\n{indent}  <inertial pos=\"{:?} {:?} {:?}\" mass=\"{:?}\" fullinertia=\"{xx:?} {yy:?} {zz:?} {xy:?} {xz:?} {yz:?}\"/>",
        c.x,
        c.y,
        c.z,
        b.mass(),
    )
}

fn geoms(link: usize, visuals: &[crate::visual::LinkVisual]) -> String {
    let mut s = String::new();
    for v in visuals.iter().filter(|v| v.link == link) {
        let (kind, size) = match v.shape {
            crate::visual::Shape::Cylinder { radius, length } => {
                ("cylinder", format!("{radius:?} {:?}", 0.5 * length))
            }
            crate::visual::Shape::Sphere { radius } => ("sphere", format!("{radius:?}")),
        };
        let _ = write!(
            s,
            "<geom type=\"{kind}\" size=\"{size}\" {}/>",
            pos_quat(&v.origin)
        );
    }
    s
}

/// Why a device cannot be written as MJCF.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// A mimic joint follows a coordinate that no joint of its arm carries alone (a master
    /// outside the chain): MJCF needs a joint for every coordinate.
    #[error(
        "arm '{arm}': joint '{joint}' follows a coordinate no joint of the arm carries (a mimic master outside the chain); MJCF needs a joint for it"
    )]
    MimicMasterOutside {
        /// The arm.
        arm: String,
        /// The mimic joint.
        joint: String,
    },
    /// A body's inertia is not a rigid body's (a URDF's moments break the triangle inequality,
    /// or one is negative): MuJoCo refuses it, and hd2 does not change it.
    #[error(
        "arm '{arm}': the body of joint '{joint}' has an inertia no rigid body has (principal moments negative or breaking the triangle inequality); MuJoCo refuses it — correct the URDF's <inertial>"
    )]
    UnphysicalInertia {
        /// The arm.
        arm: String,
        /// The joint whose body it is.
        joint: String,
    },
}

/// For every joint of `arm`: `Some((carrier, multiplier, offset))` when it follows another
/// joint `carrier` (`value = multiplier · value_carrier + offset`), `None` when it carries its
/// coordinate itself.
/// A mimic joint's `(carrier joint, multiplier, offset)`; `None` for a joint that carries its
/// own coordinate.
type Follows = Option<(usize, f64, f64)>;

fn followers(arm: &ArmModel) -> Result<Vec<Follows>, ExportError> {
    let n = arm.joints().len();
    let carrier = |c: usize| (0..n).find(|&i| arm.mimic(i).is_none() && arm.coupling(i).0 == c);
    (0..n)
        .map(|i| {
            if arm.mimic(i).is_none() {
                return Ok(None);
            }
            let (c, m, b) = arm.coupling(i);
            let Some(k) = carrier(c) else {
                return Err(ExportError::MimicMasterOutside {
                    arm: arm.name().into(),
                    joint: arm.joints()[i].name.clone(),
                });
            };
            // The carrier's value is `m0 q + b0` (1, 0 for a plain joint).
            let (_, m0, b0) = arm.coupling(k);
            Ok(Some((k, m / m0, b - m * b0 / m0)))
        })
        .collect()
}

/// The whole device as a MuJoCo MJCF document (see the [module docs](self)): one body tree per
/// arm from the world, `hinge`, `slide` and `ball` joints for revolute, prismatic and spherical
/// ones (ranges where the device file gives limits), the closure of every arm `k > 0` as a
/// `weld` of `<arm>/handle` to `handle` (relative pose identity), mimic joints as `joint`
/// equalities, a `motor` per active joint, visual geoms without collision, and the home (when
/// the device has one) as keyframe `home`. Joint values map from hd2's coordinates by
/// [`mjcf_qpos`].
pub fn device_to_mjcf(model: &DeviceModel) -> Result<String, ExportError> {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<mujoco model=\"{}\">\n  <!-- Written by hd2 from the device model. Bodies carry the inertias the device gives\n       (<inertial>, rotor inertias as joint armature); a body without one carries MuJoCo's lower\n       bounds on mass and inertia (boundmass, boundinertia); gravity is off (set\n       option/gravity to simulate it); a motor is bounded only by an effort limit the file gives. -->\n  <compiler angle=\"radian\" inertiafromgeom=\"false\" boundmass=\"1e-6\" boundinertia=\"1e-12\"/>\n  <option gravity=\"0 0 0\"/>\n  <default>\n    <geom contype=\"0\" conaffinity=\"0\" rgba=\"0.6 0.62 0.68 1\"/>\n  </default>\n  <worldbody>",
        escape(model.name())
    );
    let mut equalities = String::new();
    for (k, a) in model.arms().iter().enumerate() {
        let arm = &a.arm;
        let name = arm.name();
        let follow = followers(arm)?;
        let visuals = crate::visual::arm_visuals(arm);
        let links = crate::visual::link_names(arm, &format!("{name}/"));
        let mut indent = "    ".to_string();
        let _ = writeln!(
            s,
            "{indent}<body name=\"{}\" {}>{}",
            escape(&links[0]),
            pos_quat(&a.base),
            geoms(0, &visuals)
        );
        for (i, j) in arm.joints().iter().enumerate() {
            indent.push_str("  ");
            let jname = format!("{name}.{}", j.name);
            let kind = match j.kind {
                JointKind::Revolute => "hinge",
                JointKind::Prismatic => "slide",
                JointKind::Spherical => "ball",
            };
            let axis = if j.kind == JointKind::Spherical {
                String::new()
            } else {
                format!(" axis=\"{:?} {:?} {:?}\"", j.axis.x, j.axis.y, j.axis.z)
            };
            let range = match j.limits {
                Some([lo, hi]) if j.kind != JointKind::Spherical => {
                    format!(" limited=\"true\" range=\"{lo:?} {hi:?}\"")
                }
                _ => String::new(),
            };
            let body = arm.inertia(i);
            if !body.is_physical() {
                return Err(ExportError::UnphysicalInertia {
                    arm: name.to_string(),
                    joint: j.name.clone(),
                });
            }
            let armature = match arm.armature()[i] {
                0.0 => String::new(),
                a => format!(" armature=\"{a:?}\""),
            };
            let _ = writeln!(
                s,
                "{indent}<body name=\"{}\" {}>\n{indent}  <joint name=\"{}\" type=\"{kind}\"{axis}{range}{armature}/>{}{}",
                escape(&links[i + 1]),
                pos_quat(&body_placement(j)),
                escape(&jname),
                inertial_tag(body, &indent),
                geoms(i + 1, &visuals)
            );
            if let Some((carrier, m, b)) = follow[i] {
                let _ = writeln!(
                    equalities,
                    "    <joint name=\"{}.mimic\" joint1=\"{}\" joint2=\"{}\" polycoef=\"{b:?} {m:?} 0 0 0\"/>",
                    escape(&jname),
                    escape(&jname),
                    escape(&format!("{name}.{}", arm.joints()[carrier].name))
                );
            }
        }
        let n = arm.joints().len();
        indent.push_str("  ");
        let _ = writeln!(
            s,
            "{indent}<body name=\"{}\" {}>{}\n{indent}  <body name=\"{}\" {}><site name=\"{}\"/></body>\n{indent}</body>",
            escape(&links[n + 1]),
            pos_quat(arm.tip()),
            geoms(n + 1, &visuals),
            escape(&handle_name(model, k)),
            pos_quat(&a.handle),
            escape(&handle_name(model, k)),
        );
        for _ in 0..=n {
            indent.truncate(indent.len() - 2);
            let _ = writeln!(s, "{indent}</body>");
        }
    }
    s.push_str("  </worldbody>\n  <equality>\n");
    for k in 1..model.arms().len() {
        let _ = writeln!(
            s,
            "    <weld name=\"{}.closure\" body1=\"handle\" body2=\"{}\" relpose=\"0 0 0 1 0 0 0\"/>",
            escape(model.arms()[k].arm.name()),
            escape(&handle_name(model, k))
        );
    }
    s.push_str(&equalities);
    s.push_str("  </equality>\n  <actuator>\n");
    for (label, &(k, c)) in motor_joints(model).iter().zip(model.active_joints()) {
        // The device file's effort limit, when it gives one, bounds the motor (gear 1: the
        // control is the joint torque); otherwise the motor is unbounded.
        let arm = &model.arms()[k].arm;
        let name = &arm.coordinate_joint(c).name;
        let i = arm
            .joints()
            .iter()
            .position(|j| &j.name == name)
            .unwrap_or(0);
        let range = arm.actuator_limits(i).effort.map_or(String::new(), |e| {
            format!(" ctrllimited=\"true\" ctrlrange=\"{:?} {e:?}\"", -e)
        });
        let _ = writeln!(
            s,
            "    <motor name=\"{0}\" joint=\"{0}\" gear=\"1\"{range}/>",
            escape(label)
        );
    }
    s.push_str("  </actuator>\n");
    if let Some(home) = model.home() {
        let qpos = mjcf_qpos(model, home)?;
        let text: Vec<String> = qpos.iter().map(|x| format!("{x:?}")).collect();
        let _ = writeln!(
            s,
            "  <keyframe>\n    <key name=\"home\" qpos=\"{}\"/>\n  </keyframe>",
            text.join(" ")
        );
    }
    s.push_str("</mujoco>\n");
    Ok(s)
}

/// MuJoCo's `qpos` for hd2's concatenated joint vector `q` on [`device_to_mjcf`]'s model: per
/// joint in tree order, a hinge's or slide's value (`multiplier · q_c + offset` for a mimic
/// joint), a ball's unit quaternion `(w, x, y, z)` of `exp(φ)`. Errors as
/// [`device_to_mjcf`]; `q` must have one value per coordinate (checked by the caller's model:
/// a short `q` panics).
pub fn mjcf_qpos(model: &DeviceModel, q: &[f64]) -> Result<Vec<f64>, ExportError> {
    let mut out = Vec::new();
    for (k, a) in model.arms().iter().enumerate() {
        let arm = &a.arm;
        let qk = &q[model.arm_range(k)];
        followers(arm)?;
        for (i, j) in arm.joints().iter().enumerate() {
            let (c, m, b) = arm.coupling(i);
            if j.kind == JointKind::Spherical {
                let phi = Vector3::new(qk[c], qk[c + 1], qk[c + 2]);
                out.extend(So3::exp(&phi).to_quaternion());
            } else {
                out.push(m * qk[c] + b);
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn delta() -> DeviceModel {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/delta.toml");
        crate::device::device_from_toml_file(std::path::Path::new(path)).unwrap()
    }

    #[test]
    fn mjcf_is_one_tree_with_welds_and_mimic_equalities() {
        let dev = delta();
        let text = device_to_mjcf(&dev).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap();
        let count = |tag: &str| doc.descendants().filter(|n| n.has_tag_name(tag)).count();
        assert_eq!(count("weld"), 2);
        assert_eq!(count("motor"), 3);
        assert_eq!(
            count("joint"),
            3 * 5 + 3,
            "15 joints and 3 mimic equalities"
        );
        assert_eq!(count("key"), 1);
        // The mimic joint's value follows its master: par2 = −par1.
        let home = dev.home().unwrap();
        let qpos = mjcf_qpos(&dev, home).unwrap();
        assert_eq!(qpos.len(), 15);
        assert_eq!(qpos[3], -qpos[2]);
        assert_eq!(&qpos[..3], &home[..3]);
    }

    #[test]
    fn urdf_transmissions_name_the_motors() {
        let dev = DeviceModel::hd2().unwrap();
        let text = device_to_urdf(&dev);
        let doc = roxmltree::Document::parse(&text).unwrap();
        let names: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("transmission"))
            .filter_map(|t| t.children().find(|c| c.has_tag_name("joint")))
            .filter_map(|j| j.attribute("name"))
            .collect();
        assert_eq!(names, ["A.q1", "A.q2", "A.q3", "B.q1", "B.q2", "B.q3"]);
        assert!(!text.contains("continuous"));
    }

    /// Actuator limits from a device file's chain reach the URDF (and back) and bound the MJCF
    /// motor; absent ones stay absent; a non-positive one is refused, naming the joint.
    #[test]
    fn actuator_limits_from_the_file_reach_urdf_and_mjcf() {
        let chain: toml::Value = toml::from_str(
            "chain = [ { name = \"m\", active = true, effort = 1.5, velocity = 12.0 }, \
             { name = \"p\", active = false, placement = { xyz = [0.1, 0.0, 0.0] } } ]",
        )
        .unwrap();
        let arm =
            crate::device::arm_from_chain("a", chain["chain"].clone(), Se3::identity()).unwrap();
        let a = arm.actuator_limits(0);
        assert_eq!((a.effort, a.velocity), (Some(1.5), Some(12.0)));
        assert_eq!(
            arm.actuator_limits(1),
            hd2_core::arm::ActuatorLimits::default()
        );
        let urdf = crate::urdf::arm_to_urdf(&arm);
        assert!(urdf.contains("effort=\"1.5\" velocity=\"12.0\""), "{urdf}");
        assert!(
            urdf.contains("effort=\"0.0\" velocity=\"0.0\""),
            "the unknown ones: {urdf}"
        );
        let back = crate::urdf::arm_from_urdf(&urdf, "base", "tip", None).unwrap();
        assert_eq!(back.actuator_limits(0), a);
        assert_eq!(
            back.actuator_limits(1),
            hd2_core::arm::ActuatorLimits::default()
        );
        // Through a device file to MJCF: the motor with a known effort is bounded by it.
        let toml_arm = crate::device::arm_to_toml(&arm);
        assert!(toml_arm.contains("effort = 1.5") && toml_arm.contains("velocity = 12.0"));
        assert_eq!(crate::device::arm_from_toml(&toml_arm).unwrap(), arm);
        let bad: toml::Value =
            toml::from_str("chain = [ { name = \"m\", effort = -1.0 } ]").unwrap();
        let e =
            crate::device::arm_from_chain("a", bad["chain"].clone(), Se3::identity()).unwrap_err();
        assert!(
            e.contains("joint 'm': effort limit -1 is not a positive number"),
            "{e}"
        );
    }

    #[test]
    fn an_effort_limit_bounds_the_mjcf_motor() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../examples/five_bar.toml"
        ))
        .unwrap();
        let plain =
            crate::device::device_from_toml_str(&text, "five_bar", std::path::Path::new("."))
                .unwrap();
        assert!(!device_to_mjcf(&plain).unwrap().contains("ctrlrange"));
        let i = text.find("active = true").expect("a motor in the file");
        let limited = format!(
            "{}active = true, effort = 0.8{}",
            &text[..i],
            &text[i + 13..]
        );
        let dev =
            crate::device::device_from_toml_str(&limited, "five_bar", std::path::Path::new("."))
                .unwrap();
        let mjcf = device_to_mjcf(&dev).unwrap();
        assert_eq!(mjcf.matches("ctrlrange=\"-0.8 0.8\"").count(), 1, "{mjcf}");
    }
}
