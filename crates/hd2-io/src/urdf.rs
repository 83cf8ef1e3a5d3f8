//! URDF ⇄ [`ArmModel`].
//!
//! **Reading** (`arm_from_urdf`): the chain from `base_link` down to `tip_link`. Fixed joints are
//! folded into the next movable joint's placement (trailing ones into the tip transform);
//! `continuous` is a revolute joint without limits; origins (`xyz`, `rpy` = `Rz(y) Ry(p) Rx(r)`),
//! axes and limits are honoured; a `<mimic>` joint follows its master (`q = m·q_master +
//! offset`, [`ArmModel::with_mimic`]: no entry of its own in `q`, its Jacobian column folded
//! into the master's). Links, joints, limits, mimic relations and the links' `<inertial>` are
//! read ([`kinematic_core`]): materials, textures, visuals, collisions, transmissions, sensors
//! and gazebo tags are ignored. Each movable joint's body inertia
//! ([`ArmModel::with_inertias`]) is its child link's `<inertial>` plus those of every link
//! rigidly fixed to it (the fixed joints after it on the chain, and fixed-joint subtrees hanging
//! off those links), moved into the joint frame, as Pinocchio merges fixed bodies (a non-finite
//! entry or a negative mass is an error naming the link; unphysical principal moments are kept
//! as written, as Pinocchio keeps them: [`Inertia::from_urdf_as_written`]); links before
//! the first movable joint belong to the fixed base, and subtrees behind movable joints that are
//! not on the chain are not part of the arm. Floating and planar joints, links that are missing or
//! have two parents, loops, and a tip that is not below the base are errors naming the joint
//! or link. Every joint is active unless `active` names a subset (a mimic joint takes its
//! master's role).
//!
//! **Writing** (`arm_to_urdf`): one link per joint frame, each joint's constant offset folded
//! into its origin (URDF has no joint offsets), so reading the text back gives the same forward
//! kinematics and Jacobians as functions of `q`. Numbers are written with Rust's shortest
//! round-trip formatting, so nothing is lost to printing.

use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;

use hd2_core::arm::{ArmModel, Joint, JointKind, Mimic};
use hd2_core::lie::{Inertia, Se3, So3};
use nalgebra::Vector3;

/// What can go wrong reading a URDF.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum UrdfError {
    /// The text is not a valid URDF document.
    #[error("URDF parse error: {0}")]
    Parse(String),
    /// A link named as base or tip, or referenced by a joint, does not exist.
    #[error("URDF: link '{link}' {context} does not exist")]
    MissingLink {
        /// The missing link.
        link: String,
        /// Where it was referenced.
        context: String,
    },
    /// A link is the child of two joints, or its own ancestor (a cycle anywhere in the file).
    #[error(
        "URDF: link '{link}' closes a loop (it has more than one parent joint, or is its own ancestor)"
    )]
    Loop {
        /// The offending link.
        link: String,
    },
    /// The tip is not a descendant of the base.
    #[error("URDF: tip link '{tip}' is not below base link '{base}'")]
    NotDescendant {
        /// Requested tip.
        tip: String,
        /// Requested base.
        base: String,
    },
    /// A joint type hd2 does not model.
    #[error(
        "URDF: joint '{joint}' has unsupported type {kind} (only revolute, continuous, prismatic and fixed)"
    )]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its type.
        kind: String,
    },
    /// `active` names a joint that is not a movable joint of the chain.
    #[error("URDF: active joint '{joint}' is not a movable joint between the base and the tip")]
    UnknownActive {
        /// The name given.
        joint: String,
    },
    /// Two links or two joints share a name, or `active` names a joint twice.
    #[error("URDF: {what} '{name}' appears twice")]
    Duplicate {
        /// `"link"`, `"joint"` or `"active joint"`.
        what: &'static str,
        /// The repeated name.
        name: String,
    },
    /// A joint's `<limit>` is not an ordered pair of numbers.
    #[error(
        "URDF: joint '{joint}' has limits [{lower}, {upper}] (lower must not exceed upper, both numbers)"
    )]
    BadLimits {
        /// The joint.
        joint: String,
        /// `lower` as read.
        lower: f64,
        /// `upper` as read.
        upper: f64,
    },
    /// The chain was read but does not make a valid model (e.g. a zero axis).
    #[error("URDF: {0}")]
    Model(#[from] hd2_core::Error),
}

/// The elements of a `<joint>` that kinematics reads; everything else (dynamics, calibration,
/// safety controllers, transmissions, gazebo tags, sensors, materials, visuals, collisions,
/// inertials, meshes) is ignored, as urdfdom ignores what it does not model.
const JOINT_PARTS: [&str; 6] = ["origin", "parent", "child", "axis", "limit", "mimic"];

/// The elements of a link's `<inertial>` that the dynamics reads.
const INERTIAL_PARTS: [&str; 3] = ["origin", "mass", "inertia"];

/// The most XML nodes read from one URDF document (a 69-robot corpus needs under 100 000).
pub const URDF_NODES_LIMIT: u32 = 2_000_000;

/// The kinematic core of a URDF document, as URDF text: the robot's name, its links (names and
/// their `<inertial>`'s `origin`, `mass` and `inertia`) and its joints with only their
/// `origin`, `parent`, `child`, `axis`, `limit` and `mimic` elements. Parsed with roxmltree, so any well-formed
/// file that urdfdom or Pinocchio loads gets this far whatever else it holds (a `<texture/>`
/// without a file name, a `<gazebo>` block); urdf-rs then reads the core.
///
/// Bounded: a DTD is accepted (some exporters write `<!DOCTYPE robot>`), but a document that
/// declares XML entities is refused, so no entity is ever expanded (a few kilobytes of nested or
/// repeated entities expand to gigabytes); at most [`URDF_NODES_LIMIT`] nodes are parsed.
pub fn kinematic_core(text: &str) -> Result<String, UrdfError> {
    Ok(kinematic_core_parts(text)?.0)
}

/// What hd2's own export records in top-level `<hd2 …/>` elements (urdfdom, Pinocchio and
/// urdf-rs ignore them): the spherical joints written as three revolutes (`merge_spherical`),
/// the passive joints, and the revolute joints without limits (written with hd2's chart
/// `[−π, π]` as URDF's `revolute` requires a range).
#[derive(Default)]
struct Hd2Notes {
    spherical: Vec<String>,
    passive: Option<Vec<String>>,
    unbounded: Vec<String>,
}

/// [`kinematic_core`] and, from the same parse, what hd2's own export noted ([`Hd2Notes`]).
fn kinematic_core_parts(text: &str) -> Result<(String, Hd2Notes), UrdfError> {
    if text.contains("<!ENTITY") {
        return Err(UrdfError::Parse(
            "the document declares XML entities (<!ENTITY …>); hd2 expands none — expand them \
             first (e.g. xmllint --noent, or xacro)"
                .into(),
        ));
    }
    let options = roxmltree::ParsingOptions {
        allow_dtd: true,
        nodes_limit: URDF_NODES_LIMIT,
        ..Default::default()
    };
    let doc = roxmltree::Document::parse_with_options(text, options)
        .map_err(|e| UrdfError::Parse(e.to_string()))?;
    let robot = doc.root_element();
    if robot.tag_name().name() != "robot" {
        return Err(UrdfError::Parse(format!(
            "the root element is <{}>, not <robot>",
            robot.tag_name().name()
        )));
    }
    let attrs = |n: roxmltree::Node<'_, '_>| -> String {
        n.attributes()
            .filter(|a| a.namespace().is_none())
            .map(|a| format!(" {}=\"{}\"", a.name(), escape(a.value())))
            .collect()
    };
    let mut out = format!("<robot{}>\n", attrs(robot));
    let mut notes = Hd2Notes::default();
    let words = |v: &str| v.split_whitespace().map(str::to_string).collect::<Vec<_>>();
    for child in robot.children().filter(roxmltree::Node::is_element) {
        match child.tag_name().name() {
            "hd2" => {
                if let Some(v) = child.attribute("spherical_joints") {
                    notes.spherical.extend(words(v));
                }
                if let Some(v) = child.attribute("passive_joints") {
                    notes.passive.get_or_insert_with(Vec::new).extend(words(v));
                }
                if let Some(v) = child.attribute("unbounded_joints") {
                    notes.unbounded.extend(words(v));
                }
            }
            "link" => {
                // A link's <inertial> (origin, mass, inertia) is kept for the dynamics.
                let inertial = child
                    .children()
                    .find(|n| n.is_element() && n.tag_name().name() == "inertial");
                match inertial {
                    None => {
                        let _ = writeln!(out, "  <link{}/>", attrs(child));
                    }
                    Some(inertial) => {
                        let _ = writeln!(out, "  <link{}>\n    <inertial>", attrs(child));
                        for part in inertial.children().filter(roxmltree::Node::is_element) {
                            if INERTIAL_PARTS.contains(&part.tag_name().name()) {
                                let _ = writeln!(
                                    out,
                                    "      <{}{}/>",
                                    part.tag_name().name(),
                                    attrs(part)
                                );
                            }
                        }
                        out.push_str("    </inertial>\n  </link>\n");
                    }
                }
            }
            "joint" => {
                let _ = writeln!(out, "  <joint{}>", attrs(child));
                for part in child.children().filter(roxmltree::Node::is_element) {
                    if JOINT_PARTS.contains(&part.tag_name().name()) {
                        let _ = writeln!(out, "    <{}{}/>", part.tag_name().name(), attrs(part));
                    }
                }
                out.push_str("  </joint>\n");
            }
            _ => {}
        }
    }
    out.push_str("</robot>\n");
    Ok((out, notes))
}

fn pose(xyz: &[f64; 3], rpy: &[f64; 3]) -> Se3 {
    Se3::new(So3::from_rpy(rpy[0], rpy[1], rpy[2]), Vector3::from(*xyz))
}

/// Reads the chain `base_link → tip_link` of a URDF document as an arm named after the robot.
/// `active`: names of the active joints (`None`: all movable joints are active).
pub fn arm_from_urdf(
    text: &str,
    base_link: &str,
    tip_link: &str,
    active: Option<&[&str]>,
) -> Result<ArmModel, UrdfError> {
    let (core, notes) = kinematic_core_parts(text)?;
    let robot = urdf_rs::read_from_string(&core).map_err(|e| UrdfError::Parse(e.to_string()))?;
    let mut links: HashSet<&str> = HashSet::new();
    for l in &robot.links {
        if !links.insert(l.name.as_str()) {
            return Err(UrdfError::Duplicate {
                what: "link",
                name: l.name.clone(),
            });
        }
    }
    let mut joint_names: HashSet<&str> = HashSet::new();
    for j in &robot.joints {
        if !joint_names.insert(j.name.as_str()) {
            return Err(UrdfError::Duplicate {
                what: "joint",
                name: j.name.clone(),
            });
        }
    }
    if let Some(names) = active {
        let mut seen = HashSet::new();
        if let Some(twice) = names.iter().find(|n| !seen.insert(**n)) {
            return Err(UrdfError::Duplicate {
                what: "active joint",
                name: (*twice).into(),
            });
        }
    }
    for (link, context) in [(base_link, "(the base)"), (tip_link, "(the tip)")] {
        if !links.contains(link) {
            return Err(UrdfError::MissingLink {
                link: link.into(),
                context: context.into(),
            });
        }
    }
    let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    for j in &robot.joints {
        for (link, role) in [(&j.parent.link, "parent"), (&j.child.link, "child")] {
            if !links.contains(link.as_str()) {
                return Err(UrdfError::MissingLink {
                    link: link.clone(),
                    context: format!("(the {role} of joint '{}')", j.name),
                });
            }
        }
        if parent_joint.insert(j.child.link.as_str(), j).is_some() {
            return Err(UrdfError::Loop {
                link: j.child.link.clone(),
            });
        }
    }
    // URDF is a tree: no link may be its own ancestor, on the chosen chain or anywhere else in
    // the file (each walk up stops at a link already known to reach a root: linear time).
    let mut reaches_root: HashMap<&str, bool> = HashMap::new();
    for start in &links {
        let mut path = Vec::new();
        let mut l: &str = start;
        loop {
            match reaches_root.get(l) {
                Some(true) => break,
                Some(false) => return Err(UrdfError::Loop { link: l.into() }),
                None => {}
            }
            reaches_root.insert(l, false);
            path.push(l);
            match parent_joint.get(l) {
                Some(j) => l = j.parent.link.as_str(),
                None => break,
            }
        }
        for p in path {
            reaches_root.insert(p, true);
        }
    }
    // Walk up from the tip to the base.
    let mut chain = Vec::new();
    let mut link = tip_link;
    let mut visited = HashSet::new();
    while link != base_link {
        if !visited.insert(link) {
            return Err(UrdfError::Loop { link: link.into() });
        }
        match parent_joint.get(link) {
            Some(j) => {
                chain.push(*j);
                link = j.parent.link.as_str();
            }
            None => {
                return Err(UrdfError::NotDescendant {
                    tip: tip_link.into(),
                    base: base_link.into(),
                });
            }
        }
    }
    chain.reverse();

    let mut joints = Vec::new();
    let mut actuators: HashMap<String, hd2_core::arm::ActuatorLimits> = HashMap::new();
    let mut mimics = Vec::new();
    let mut carry = Se3::identity();
    // Per link on the arm: the movable joint whose body it is part of (None: the base) and the
    // link frame in that joint's frame.
    let mut on_body: HashMap<&str, (Option<usize>, Se3)> = HashMap::new();
    on_body.insert(base_link, (None, Se3::identity()));
    for j in chain {
        let origin = pose(&j.origin.xyz, &j.origin.rpy);
        let kind = match j.joint_type {
            urdf_rs::JointType::Fixed => {
                carry = carry * origin;
                let body = joints.len().checked_sub(1);
                on_body.insert(j.child.link.as_str(), (body, carry));
                continue;
            }
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => JointKind::Revolute,
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            ref other => {
                return Err(UrdfError::UnsupportedJoint {
                    joint: j.name.clone(),
                    kind: format!("{other:?}").to_lowercase(),
                });
            }
        };
        let limits = match j.joint_type {
            urdf_rs::JointType::Continuous => None,
            _ => {
                let (lo, hi) = (j.limit.lower, j.limit.upper);
                if lo.is_nan() || hi.is_nan() || lo > hi {
                    return Err(UrdfError::BadLimits {
                        joint: j.name.clone(),
                        lower: lo,
                        upper: hi,
                    });
                }
                // An omitted <limit> reads as [0, 0] (URDF < 1.2) or [−inf, inf] (1.2): both
                // mean "no limits"; so does an infinite bound.
                (lo.is_finite() && hi.is_finite() && lo < hi).then_some([lo, hi])
            }
        };
        let mimic = j.mimic.as_ref().map(|m| Mimic {
            master: m.joint.clone(),
            multiplier: m.multiplier.unwrap_or(1.0),
            offset: m.offset.unwrap_or(0.0),
        });
        // A mimic joint takes the role of the coordinate it follows.
        let role = mimic.as_ref().map_or(j.name.clone(), |m| m.master.clone());
        mimics.push(mimic);
        let positive = |v: f64| (v.is_finite() && v > 0.0).then_some(v);
        actuators.insert(
            j.name.clone(),
            hd2_core::arm::ActuatorLimits {
                effort: positive(j.limit.effort),
                velocity: positive(j.limit.velocity),
            },
        );
        joints.push(Joint {
            name: j.name.clone(),
            kind,
            active: active.is_none_or(|names| names.contains(&role.as_str())),
            offset: 0.0,
            limits,
            placement: carry * origin,
            axis: Vector3::from(*j.axis.xyz),
        });
        on_body.insert(
            j.child.link.as_str(),
            (Some(joints.len() - 1), Se3::identity()),
        );
        carry = Se3::identity();
    }
    let mut inertias = body_inertias(&robot, on_body, joints.len())?;
    if let Some(names) = active
        && let Some(bad) = names.iter().find(|n| {
            !joints.iter().any(|j| j.name == **n)
                && !mimics.iter().flatten().any(|m| m.master == **n)
        })
    {
        return Err(UrdfError::UnknownActive {
            joint: (*bad).into(),
        });
    }
    for j in &mut joints {
        if notes.unbounded.contains(&j.name) {
            j.limits = None;
        }
        // With no actives named, the passive joints hd2's export listed are passive and every
        // other joint active (without the element: every joint is active).
        if let (None, Some(passive)) = (active, &notes.passive) {
            j.active = !passive.contains(&j.name);
        }
    }
    merge_spherical(&notes.spherical, &mut joints, &mut mimics, &mut inertias)?;
    // URDF's effort and velocity (0, "not given", reads as unknown), by joint name.
    let limits = joints
        .iter()
        .map(|j| actuators.get(&j.name).copied().unwrap_or_default())
        .collect();
    Ok(ArmModel::with_mimic(robot.name, joints, carry, mimics)?
        .with_actuator_limits(limits)?
        .with_inertias(inertias)?)
}

/// Every movable joint's body inertia, in its joint frame, from the links `on_body` assigns
/// (the chain's) and the fixed-joint subtrees hanging off them.
fn body_inertias<'r>(
    robot: &'r urdf_rs::Robot,
    mut on_body: HashMap<&'r str, (Option<usize>, Se3)>,
    joints: usize,
) -> Result<Vec<Inertia>, UrdfError> {
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    for j in &robot.joints {
        if matches!(j.joint_type, urdf_rs::JointType::Fixed) {
            children.entry(j.parent.link.as_str()).or_default().push(j);
        }
    }
    let mut queue: Vec<&str> = on_body.keys().copied().collect();
    while let Some(link) = queue.pop() {
        let (body, frame) = on_body[link];
        for j in children.get(link).into_iter().flatten() {
            let child = j.child.link.as_str();
            if !on_body.contains_key(child) {
                let origin = pose(&j.origin.xyz, &j.origin.rpy);
                on_body.insert(child, (body, frame * origin));
                queue.push(child);
            }
        }
    }
    let mut out = vec![Inertia::zero(); joints];
    for l in &robot.links {
        let Some(&(Some(body), frame)) = on_body.get(l.name.as_str()) else {
            continue;
        };
        let i = &l.inertial;
        let six = [
            i.inertia.ixx,
            i.inertia.ixy,
            i.inertia.ixz,
            i.inertia.iyy,
            i.inertia.iyz,
            i.inertia.izz,
        ];
        let what = format!("link '{}' <inertial>", l.name);
        let inertial = Inertia::from_urdf_as_written(
            i.mass.value,
            &pose(&i.origin.xyz, &i.origin.rpy),
            six,
            &what,
        )?;
        if !inertial.is_zero() {
            out[body] = out[body].combined(&inertial.transformed(&frame));
        }
    }
    Ok(out)
}

/// The spherical joints hd2's own export wrote as three continuous joints (`<name>.x/.y/.z`
/// about x, y, z at one origin), listed in its `<hd2 spherical_joints="…"/>` element: each
/// triple is read back as one spherical joint, so `arm_to_urdf` → `arm_from_urdf` is the same
/// model (and a pickled arm unpickles with its spherical joints). A URDF without the element
/// keeps its revolutes. Errors when a listed joint is not such a triple.
fn merge_spherical(
    listed: &[String],
    joints: &mut Vec<Joint>,
    mimics: &mut Vec<Option<Mimic>>,
    inertias: &mut Vec<Inertia>,
) -> Result<(), UrdfError> {
    for name in listed {
        let bad = |why: &str| {
            UrdfError::Parse(format!(
                "<hd2 spherical_joints>: '{name}' is not a spherical joint written by hd2 ({why})"
            ))
        };
        let i = joints
            .iter()
            .position(|j| j.name == format!("{name}.x"))
            .ok_or_else(|| bad("no joint '.x' in the chain"))?;
        if i + 3 > joints.len() {
            return Err(bad("fewer than three joints"));
        }
        for (a, j) in joints[i..i + 3].iter().enumerate() {
            let suffix = [".x", ".y", ".z"][a];
            let ok = j.name == format!("{name}{suffix}")
                && j.kind == JointKind::Revolute
                && !j.active
                && j.limits.is_none()
                && (j.axis - Vector3::ith(a, 1.0)).amax() < 1e-12
                && (a == 0 || j.placement.difference(&Se3::identity()).amax() < 1e-12)
                && mimics[i + a].is_none()
                && (a == 2 || inertias[i + a].is_zero());
            if !ok {
                return Err(bad(
                    "three passive continuous joints about x, y, z at one origin, in order, with massless links between them",
                ));
            }
        }
        let placement = joints[i].placement;
        joints.splice(
            i..i + 3,
            [Joint {
                name: name.clone(),
                kind: JointKind::Spherical,
                active: false,
                offset: 0.0,
                limits: None,
                placement,
                axis: Vector3::z(),
            }],
        );
        mimics.splice(i..i + 3, [None]);
        let body = inertias[i + 2];
        inertias.splice(i..i + 3, [body]);
    }
    Ok(())
}

/// `s` with XML's five special characters escaped.
pub(crate) fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

/// A URDF `<origin xyz rpy>` of `t`.
pub(crate) fn origin_tag(t: &Se3) -> String {
    let p = t.translation();
    let [r, pi, y] = t.rotation().to_rpy();
    format!(
        "<origin xyz=\"{:?} {:?} {:?}\" rpy=\"{r:?} {pi:?} {y:?}\"/>",
        p.x, p.y, p.z
    )
}

/// Writes `arm` as a URDF document: links `base`, `<joint>_link` per joint, and `tip`, joined
/// by the arm's joints and a fixed joint `tip_joint`. Load it in RViz, Foxglove or Pinocchio,
/// or read it back with [`arm_from_urdf`]`(text, "base", "tip", …)`. Same as
/// [`arm_to_urdf_with_prefix`] with no prefix.
#[must_use]
pub fn arm_to_urdf(arm: &ArmModel) -> String {
    arm_to_urdf_with_prefix(arm, "")
}

/// The `<limit>` of a joint with the position range `range` (`None`: a revolute joint without
/// limits, written with hd2's chart `[−π, π]` and listed as unbounded; a prismatic one,
/// ±1e9 m) and the actuator limits `a` from the device file. URDF requires `effort` and
/// `velocity`: an unknown one is written as 0, meaning "not given" (never a placeholder value;
/// the import reads 0 back as unknown).
fn limit_tag(kind: JointKind, range: Option<[f64; 2]>, a: hd2_core::arm::ActuatorLimits) -> String {
    let [lo, hi] = range.unwrap_or(match kind {
        JointKind::Prismatic => [-1e9, 1e9],
        _ => [-std::f64::consts::PI, std::f64::consts::PI],
    });
    let (effort, velocity) = (a.effort.unwrap_or(0.0), a.velocity.unwrap_or(0.0));
    format!(
        "<limit lower=\"{lo:?}\" upper=\"{hi:?}\" effort=\"{effort:?}\" velocity=\"{velocity:?}\"/>"
    )
}

/// A URDF `<inertial>`: the centre of mass as its origin (axes of the link), the mass, and the
/// rotational inertia about the centre (shortest round-trip digits: read back exactly).
fn inertial_tag(i: &Inertia) -> String {
    let (c, [xx, xy, xz, yy, yz, zz]) = (i.com(), i.urdf_entries());
    format!(
        "    <inertial>\n      <origin xyz=\"{:?} {:?} {:?}\" rpy=\"0 0 0\"/>\n      <mass value=\"{:?}\"/>\n      <inertia ixx=\"{xx:?}\" ixy=\"{xy:?}\" ixz=\"{xz:?}\" iyy=\"{yy:?}\" iyz=\"{yz:?}\" izz=\"{zz:?}\"/>\n    </inertial>\n",
        c.x,
        c.y,
        c.z,
        i.mass(),
    )
}

fn visual_tag(v: &crate::visual::LinkVisual) -> String {
    let geometry = match v.shape {
        crate::visual::Shape::Cylinder { radius, length } => {
            format!("<cylinder radius=\"{radius:?}\" length=\"{length:?}\"/>")
        }
        crate::visual::Shape::Sphere { radius } => format!("<sphere radius=\"{radius:?}\"/>"),
    };
    format!(
        "    <visual>\n      {}\n      <geometry>{geometry}</geometry>\n    </visual>\n",
        origin_tag(&v.origin)
    )
}

/// Writes `arm` as URDF with every link name after `prefix` (the MCAP logs use `"<arm>/"`, the
/// names of their `/tf` frames). Every revolute joint is `revolute` (one coordinate, as in hd2:
/// Pinocchio's `nq` is the number of joints) with the model's limits, or hd2's chart `[−π, π]`
/// when it has none (listed in `<hd2 unbounded_joints="…"/>`, so the import gives no limits
/// back); see `limit_tag` for effort and velocity. Every link has simple visuals (cylinders along
/// the links, spheres at the joints: [`crate::visual`]). Passive joints are listed in a
/// top-level `<hd2 passive_joints="…"/>` element, which urdfdom, Pinocchio and urdf-rs ignore
/// and [`arm_from_urdf`] reads back.
#[must_use]
pub fn arm_to_urdf_with_prefix(arm: &ArmModel, prefix: &str) -> String {
    let mut s = String::new();
    let name = if arm.name().is_empty() {
        "arm"
    } else {
        arm.name()
    };
    let _ = writeln!(
        s,
        "<?xml version=\"1.0\"?>\n<robot name=\"{}\">",
        escape(name)
    );
    let notes = write_chain(&mut s, arm, prefix, "");
    notes.write(&mut s);
    s.push_str("</robot>\n");
    s
}

/// What [`write_chain`] wrote that the `<hd2 …/>` elements record (joint names as written).
#[derive(Default)]
pub(crate) struct ChainNotes {
    pub(crate) passive: Vec<String>,
    pub(crate) spherical: Vec<String>,
    pub(crate) unbounded: Vec<String>,
}

impl ChainNotes {
    pub(crate) fn extend(&mut self, other: ChainNotes) {
        self.passive.extend(other.passive);
        self.spherical.extend(other.spherical);
        self.unbounded.extend(other.unbounded);
    }

    pub(crate) fn write(&self, s: &mut String) {
        for (key, names) in [
            ("passive_joints", &self.passive),
            ("spherical_joints", &self.spherical),
            ("unbounded_joints", &self.unbounded),
        ] {
            if !names.is_empty() {
                let _ = writeln!(s, "  <hd2 {key}=\"{}\"/>", escape(&names.join(" ")));
            }
        }
    }
}

/// Writes the links (`<prefix>base` … `<prefix>tip`) and joints of `arm`, joint names after
/// `joint_prefix`, the last a fixed `<joint_prefix>tip_joint`; returns what the `<hd2>`
/// elements must record.
pub(crate) fn write_chain(
    s: &mut String,
    arm: &ArmModel,
    prefix: &str,
    joint_prefix: &str,
) -> ChainNotes {
    let mut notes = ChainNotes::default();
    let links = crate::visual::link_names(arm, prefix);
    let visuals = crate::visual::arm_visuals(arm);
    let link = |s: &mut String, i: usize| {
        let mut body: String = visuals
            .iter()
            .filter(|v| v.link == i)
            .map(visual_tag)
            .collect();
        // Link i (1 ≤ i ≤ n) is joint i − 1's body, in its joint frame.
        if let Some(inertia) = i.checked_sub(1).and_then(|k| arm.inertias().get(k))
            && !inertia.is_zero()
        {
            body.push_str(&inertial_tag(inertia));
        }
        if body.is_empty() {
            let _ = writeln!(s, "  <link name=\"{}\"/>", escape(&links[i]));
        } else {
            let _ = write!(
                s,
                "  <link name=\"{}\">\n{body}  </link>\n",
                escape(&links[i])
            );
        }
    };
    link(s, 0);
    for (i, j) in arm.joints().iter().enumerate() {
        let jname = format!("{joint_prefix}{}", j.name);
        if j.kind == JointKind::Spherical {
            // URDF has no spherical joint: three revolute joints `<name>.x/.y/.z` about x,
            // y, z through the centre, with two massless links between them. At zero they are
            // the joint at φ = 0; their chart (R = Rx Ry Rz) locks at `.y = ±π/2`, which is
            // the URDF's, not the device's.
            let names = [".x", ".y", ".z"].map(|a| format!("{jname}{a}"));
            let mid = [".x_link", ".y_link"].map(|a| format!("{prefix}{}{a}", j.name));
            for (a, n) in names.iter().enumerate() {
                let parent = if a == 0 { &links[i] } else { &mid[a - 1] };
                let child = if a == 2 { &links[i + 1] } else { &mid[a] };
                if a == 2 {
                    link(s, i + 1);
                } else {
                    let _ = writeln!(s, "  <link name=\"{}\"/>", escape(child));
                }
                let origin = if a == 0 { j.placement } else { Se3::identity() };
                let axis = Vector3::ith(a, 1.0);
                let _ = writeln!(
                    s,
                    "  <joint name=\"{}\" type=\"revolute\">\n    <parent link=\"{}\"/>\n    <child link=\"{}\"/>\n    {}\n    <axis xyz=\"{:?} {:?} {:?}\"/>\n    {}\n  </joint>",
                    escape(n),
                    escape(parent),
                    escape(child),
                    origin_tag(&origin),
                    axis.x,
                    axis.y,
                    axis.z,
                    limit_tag(JointKind::Revolute, None, Default::default()),
                );
                notes.unbounded.push(n.clone());
                notes.passive.push(n.clone());
            }
            notes.spherical.push(jname);
            continue;
        }
        let motion = match j.kind {
            JointKind::Revolute => Se3::new(So3::exp(&(j.axis * j.offset)), Vector3::zeros()),
            JointKind::Prismatic | JointKind::Spherical => Se3::from_translation(j.axis * j.offset),
        };
        let kind = match j.kind {
            JointKind::Revolute => "revolute",
            JointKind::Prismatic | JointKind::Spherical => "prismatic",
        };
        if j.kind == JointKind::Revolute && j.limits.is_none() {
            notes.unbounded.push(jname.clone());
        }
        if !j.active {
            notes.passive.push(jname.clone());
        }
        let limit = limit_tag(j.kind, j.limits, arm.actuator_limits(i));
        let limit = match arm.mimic(i) {
            Some(m) => format!(
                "{limit}\n    <mimic joint=\"{}\" multiplier=\"{:?}\" offset=\"{:?}\"/>",
                escape(&format!("{joint_prefix}{}", m.master)),
                m.multiplier,
                m.offset
            ),
            None => limit,
        };
        link(s, i + 1);
        let _ = writeln!(
            s,
            "  <joint name=\"{}\" type=\"{kind}\">\n    <parent link=\"{}\"/>\n    <child link=\"{}\"/>\n    {}\n    <axis xyz=\"{:?} {:?} {:?}\"/>\n    {limit}\n  </joint>",
            escape(&jname),
            escape(&links[i]),
            escape(&links[i + 1]),
            origin_tag(&(j.placement * motion)),
            j.axis.x,
            j.axis.y,
            j.axis.z,
        );
    }
    let n = arm.joints().len();
    link(s, n + 1);
    let _ = writeln!(
        s,
        "  <joint name=\"{}tip_joint\" type=\"fixed\">\n    <parent link=\"{}\"/>\n    <child link=\"{}\"/>\n    {}\n  </joint>",
        escape(joint_prefix),
        escape(&links[n]),
        escape(&links[n + 1]),
        origin_tag(arm.tip())
    );
    notes
}
