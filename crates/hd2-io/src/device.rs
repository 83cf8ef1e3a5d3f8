//! The device file (TOML): arms from DH tables or URDF, base poses, handle attachments, an
//! optional nominal handle pose. `examples/hd2.toml` documents every key.
//!
//! Unknown keys, missing keys and wrong types are errors that name the file, the line and the
//! key; so are semantic errors (an arm with both `dh` and `urdf`, an unknown `kind`, ...).

use std::path::{Path, PathBuf};

use hd2_core::arm::{ArmModel, DhConvention, DhRow, JointKind};
use hd2_core::device::{DeviceArm, DeviceModel};
use hd2_core::lie::{Se3, So3};
use nalgebra::Vector3;
use serde::Deserialize;
use toml::Spanned;

use crate::urdf::arm_from_urdf;

/// A device file that could not be read; the message names file, line and key.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {message}")]
pub struct DeviceFileError {
    /// The file (or `<text>`).
    pub file: String,
    /// Line (1-based) and what is wrong.
    pub message: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSpec {
    name: Option<String>,
    length_scale: Option<f64>,
    arms: Vec<Spanned<ArmSpec>>,
    nominal: Option<Spanned<NominalSpec>>,
    home: Option<Spanned<Vec<Vec<f64>>>>,
    seed: Option<Spanned<Vec<Vec<f64>>>>,
    notes: Option<Vec<String>>,
    track: Option<TrackSpec>,
    /// The handle's own body, in the handle frame (arm 0's view): it moves with arm 0's last
    /// joint, so it joins that joint's body.
    handle_body: Option<Spanned<HandleBodySpec>>,
}

/// The handle's mass, centre (m, handle frame) and inertia about the centre (handle axes).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct HandleBodySpec {
    #[serde(default)]
    mass: f64,
    #[serde(default)]
    com: [f64; 3],
    inertia: Option<InertiaSpec>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseSpec {
    #[serde(default)]
    xyz: [f64; 3],
    /// URDF convention: `Rz(yaw) Ry(pitch) Rx(roll)`.
    rpy: Option<[f64; 3]>,
    /// The rotation matrix itself, rows first (exact: what `device_to_toml` writes).
    rotation: Option<[[f64; 3]; 3]>,
}

/// One joint of a generic chain (`chain = [...]`): what [`hd2_core::arm::Joint`] holds.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ChainJointSpec {
    name: String,
    #[serde(default = "revolute")]
    kind: String,
    #[serde(default = "yes")]
    active: bool,
    #[serde(default)]
    offset: f64,
    limits: Option<[f64; 2]>,
    placement: Option<PoseSpec>,
    #[serde(default = "z_axis")]
    axis: [f64; 3],
    /// A universal joint's two axes (default z, then y), in the joint frame.
    axes: Option<[[f64; 3]; 2]>,
    mimic: Option<MimicSpec>,
    /// The motor's largest effort (N·m, N) and speed (rad/s, m/s), when known.
    effort: Option<f64>,
    velocity: Option<f64>,
}

fn z_axis() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

/// The arm a generic joint `chain` describes (compound kinds expanded), with its `tip`.
/// Errors name the chain joint and the key.
fn chain_arm(name: &str, chain: &[ChainJointSpec], tip: Se3) -> Result<ArmModel, String> {
    chain_arm_expanded(name, chain, tip).map(|(arm, _)| arm)
}

/// [`chain_arm`] and, per chain entry, the index of the last joint it expanded to.
fn chain_arm_expanded(
    name: &str,
    chain: &[ChainJointSpec],
    tip: Se3,
) -> Result<(ArmModel, Vec<usize>), String> {
    let mut last = Vec::with_capacity(chain.len());
    let mut joints = Vec::with_capacity(chain.len());
    let mut mimic = Vec::with_capacity(chain.len());
    let mut actuators = Vec::with_capacity(chain.len());
    for (i, j) in chain.iter().enumerate() {
        let placement = pose(j.placement.as_ref())
            .map_err(|e| format!("chain joint {i}: key `placement`: {e}"))?;
        if let Some(expanded) = compound_joint(j, placement)
            .map_err(|e| format!("chain joint {i} ('{}'): {e}", j.name))?
        {
            mimic.extend(expanded.iter().map(|_| None));
            actuators.extend(
                expanded
                    .iter()
                    .map(|_| hd2_core::arm::ActuatorLimits::default()),
            );
            joints.extend(expanded);
            last.push(joints.len() - 1);
            continue;
        }
        if j.axes.is_some() {
            return Err(format!(
                "chain joint {i} ('{}'): key `axes` belongs to a universal joint (a {} joint has one `axis`)",
                j.name, j.kind
            ));
        }
        let kind: JointKind = j
            .kind
            .parse()
            .map_err(|e| format!("chain joint {i}: key `kind`: {e} (or universal, cylindrical)"))?;
        joints.push(hd2_core::arm::Joint {
            name: j.name.clone(),
            kind,
            active: j.active,
            offset: j.offset,
            limits: j.limits,
            placement,
            axis: Vector3::from(j.axis),
        });
        mimic.push(j.mimic.as_ref().map(|m| hd2_core::arm::Mimic {
            master: m.joint.clone(),
            multiplier: m.multiplier,
            offset: m.offset,
        }));
        actuators.push(hd2_core::arm::ActuatorLimits {
            effort: j.effort,
            velocity: j.velocity,
        });
        last.push(joints.len() - 1);
    }
    let arm = ArmModel::with_mimic(name, joints, tip, mimic)
        .and_then(|a| a.with_actuator_limits(actuators))
        .map_err(|e| e.to_string())?;
    Ok((arm, last))
}

/// An arm from a generic joint chain given as data with the device file's `chain` keys (per
/// joint `name`, `kind`, `active`, `offset`, `limits`, `placement`, `axis`, `axes`, `mimic`;
/// see `examples/hd2.toml`): what `hd2.Arm.from_chain` calls. `tip` is `joint[n]_from_tip`.
/// Errors name the joint and the key (unknown keys included).
pub fn arm_from_chain(name: &str, chain: toml::Value, tip: Se3) -> Result<ArmModel, String> {
    let chain: Vec<ChainJointSpec> = chain
        .try_into()
        .map_err(|e: toml::de::Error| format!("chain: {}", e.message()))?;
    chain_arm(name, &chain, tip)
}

/// The joints a compound chain joint stands for, or `None` for a single one. A universal joint
/// (`kind = "universal"`, `axes = [a1, a2]`, default z then y) is two passive-or-active
/// revolutes `<name>.1`, `<name>.2` about intersecting axes at its origin; a cylindrical joint
/// (`kind = "cylindrical"`) is a revolute `<name>.r` about `axis` and a prismatic `<name>.p`
/// along it. Both are exact (their charts have no singularity: the two axes are independent at
/// every configuration). Limits, offsets and couplings are given on the joints written out.
fn compound_joint(
    j: &ChainJointSpec,
    placement: Se3,
) -> Result<Option<Vec<hd2_core::arm::Joint>>, String> {
    let kind = j.kind.as_str();
    if kind != "universal" && kind != "cylindrical" {
        return Ok(None);
    }
    if j.limits.is_some()
        || j.offset != 0.0
        || j.mimic.is_some()
        || j.effort.is_some()
        || j.velocity.is_some()
    {
        return Err(format!(
            "a {kind} joint takes no `limits`, `offset`, `mimic`, `effort` or `velocity`: write its joints out as revolute/prismatic ones to give them"
        ));
    }
    let revolute =
        |name: String, kind: JointKind, placement: Se3, axis: [f64; 3]| hd2_core::arm::Joint {
            name,
            kind,
            active: j.active,
            offset: 0.0,
            limits: None,
            placement,
            axis: Vector3::from(axis),
        };
    Ok(Some(if kind == "universal" {
        let [a1, a2] = j.axes.unwrap_or([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]);
        let (u, v) = (Vector3::from(a1), Vector3::from(a2));
        let (cross, scale) = (u.cross(&v).norm(), 1e-9 * u.norm() * v.norm());
        if cross.is_nan() || cross <= scale {
            return Err(format!(
                "a universal joint's two `axes` must not be parallel, got {a1:?} and {a2:?}"
            ));
        }
        vec![
            revolute(format!("{}.1", j.name), JointKind::Revolute, placement, a1),
            revolute(
                format!("{}.2", j.name),
                JointKind::Revolute,
                Se3::identity(),
                a2,
            ),
        ]
    } else {
        if j.axes.is_some() {
            return Err(
                "key `axes` belongs to a universal joint (a cylindrical joint has one `axis`)"
                    .into(),
            );
        }
        vec![
            revolute(
                format!("{}.r", j.name),
                JointKind::Revolute,
                placement,
                j.axis,
            ),
            revolute(
                format!("{}.p", j.name),
                JointKind::Prismatic,
                Se3::identity(),
                j.axis,
            ),
        ]
    }))
}

/// `track = { trajectory = "circle", scale = 0.02 }`: the device's trajectory defaults.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TrackSpec {
    trajectory: Option<String>,
    scale: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NominalSpec {
    point: [f64; 3],
    axis: [f64; 3],
    #[serde(default)]
    spin: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JointSpec {
    alpha: f64,
    a: f64,
    d: f64,
    theta: f64,
    #[serde(default = "revolute")]
    kind: String,
    #[serde(default = "yes")]
    active: bool,
    limits: Option<[f64; 2]>,
    name: Option<String>,
    mimic: Option<MimicSpec>,
    /// The motor's largest effort and speed, when known (as for chain joints).
    effort: Option<f64>,
    velocity: Option<f64>,
}

/// A coupling: this joint follows `joint` of the same arm, `q = multiplier · q_joint + offset`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MimicSpec {
    joint: String,
    #[serde(default = "one")]
    multiplier: f64,
    #[serde(default)]
    offset: f64,
}

fn one() -> f64 {
    1.0
}

fn revolute() -> String {
    "revolute".into()
}
fn yes() -> bool {
    true
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ArmSpec {
    name: String,
    base: Option<PoseSpec>,
    handle: Option<PoseSpec>,
    dh: Option<String>,
    joints: Option<Vec<Spanned<JointSpec>>>,
    chain: Option<Vec<ChainJointSpec>>,
    tip: Option<PoseSpec>,
    urdf: Option<String>,
    base_link: Option<String>,
    tip_link: Option<String>,
    active: Option<Vec<String>>,
    /// Inertial parameters, one table per DH row or chain joint (`[[arms.links]]`).
    links: Option<Vec<Spanned<LinkSpec>>>,
}

/// A link's inertial parameters (`[[arms.links]]`): the body a row or chain joint moves.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LinkSpec {
    #[serde(default)]
    mass: f64,
    /// Centre of mass (m), in the link frame.
    #[serde(default)]
    com: [f64; 3],
    /// Rotational inertia about the centre of mass, link axes (kg·m²).
    inertia: Option<InertiaSpec>,
    /// `"link"` (default: DH frame {i} of the row, or a chain joint's own frame) or `"joint"`
    /// (hd2's joint frame, what `arm_to_toml` writes).
    frame: Option<String>,
    /// The motor rotor's inertia (kg·m²) and its gear ratio (rotor turns per joint turn).
    #[serde(default)]
    rotor_inertia: f64,
    gear_ratio: Option<f64>,
}

/// URDF's six inertia entries; off-diagonal ones default to 0.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct InertiaSpec {
    ixx: f64,
    iyy: f64,
    izz: f64,
    #[serde(default)]
    ixy: f64,
    #[serde(default)]
    ixz: f64,
    #[serde(default)]
    iyz: f64,
}

/// `model` with the inertias and rotor inertias of `links`: entry `k` is the body after joint
/// `last[k]` (a compound row or chain joint expands to several joints; its body is the last
/// one's). Errors name the entry's line and the key.
fn apply_links(
    model: ArmModel,
    links: &[Spanned<LinkSpec>],
    last: &[usize],
    text: &str,
) -> Result<ArmModel, String> {
    if links.len() != last.len() {
        return Err(format!(
            "key `links`: {} tables for {} joints (give one `[[arms.links]]` per DH row or chain joint, in order; a massless link is an empty table)",
            links.len(),
            last.len()
        ));
    }
    let n = model.joint_count();
    let mut inertias = vec![hd2_core::lie::Inertia::zero(); n];
    let mut armature = vec![0.0; n];
    for (k, (l, &i)) in links.iter().zip(last).enumerate() {
        let line = line_of(text, l.span().start);
        let spec = l.get_ref();
        let at = |m: String| format!("line {line}: link {k}: {m}");
        let six = spec
            .inertia
            .as_ref()
            .map_or([0.0; 6], |t| [t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz]);
        let frame = match spec.frame.as_deref() {
            None | Some("link") => model.dh_link_frame(i).unwrap_or_default(),
            Some("joint") => Se3::identity(),
            Some(other) => {
                return Err(at(format!(
                    "key `frame`: '{other}' is not \"link\" or \"joint\""
                )));
            }
        };
        let inertia = hd2_core::lie::Inertia::from_urdf(
            spec.mass,
            &Se3::from_translation(Vector3::from(spec.com)),
            six,
            "inertial parameters",
        )
        .map_err(|e| at(e.to_string()))?;
        inertias[i] = inertia.transformed(&frame);
        let ratio = spec.gear_ratio.unwrap_or(1.0);
        if !(ratio.is_finite() && ratio > 0.0) {
            return Err(at(format!(
                "key `gear_ratio`: {} is not a positive number",
                hd2_core::Num(ratio)
            )));
        }
        if spec.rotor_inertia != 0.0 && (k > 0 && last[k - 1] + 1 != i || k == 0 && i != 0) {
            return Err(at("key `rotor_inertia`: a compound row (cylindrical, universal) has several joints; give its joints as rows to put a rotor on one".into()));
        }
        armature[i] = spec.rotor_inertia * ratio * ratio;
    }
    model
        .with_inertias(inertias)
        .and_then(|m| m.with_armature(armature))
        .map_err(|e| e.to_string())
}

/// Joins the handle's body (given in the handle frame) to the body of arm 0's last joint, the
/// one the handle is fixed to: `Ī` moved by `joint_n_from_handle = tip · tip_from_handle` and
/// combined by the parallel-axis theorem, so every dynamics function carries the handle.
fn add_handle_body(arms: &mut [DeviceArm], hb: &HandleBodySpec) -> Result<(), String> {
    let Some(first) = arms.first_mut() else {
        return Err("the device has no arm to hold the handle".into());
    };
    let n = first.arm.joint_count();
    if n == 0 {
        return Err(format!(
            "arm '{}' has no joint to carry the handle",
            first.arm.name()
        ));
    }
    let six = hb
        .inertia
        .as_ref()
        .map_or([0.0; 6], |t| [t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz]);
    let body = hd2_core::lie::Inertia::from_urdf(
        hb.mass,
        &Se3::from_translation(Vector3::from(hb.com)),
        six,
        "the handle's inertial parameters",
    )
    .map_err(|e| e.to_string())?;
    let in_joint = body.transformed(&(*first.arm.tip() * first.handle));
    let mut inertias = first.arm.inertias().to_vec();
    inertias[n - 1] = inertias[n - 1].combined(&in_joint);
    first.arm = first
        .arm
        .clone()
        .with_inertias(inertias)
        .map_err(|e| e.to_string())?;
    Ok(())
}

fn pose(p: Option<&PoseSpec>) -> Result<Se3, String> {
    let Some(p) = p else {
        return Ok(Se3::identity());
    };
    let rotation = match (p.rotation, p.rpy) {
        (Some(_), Some(_)) => return Err("give `rpy` or `rotation`, not both".into()),
        (Some(r), None) => So3::from_matrix(nalgebra::Matrix3::from_fn(|i, j| r[i][j]))
            .map_err(|e| format!("key `rotation`: {e}"))?,
        (None, rpy) => {
            let [r, p, y] = rpy.unwrap_or_default();
            So3::from_rpy(r, p, y)
        }
    };
    Ok(Se3::new(rotation, Vector3::from(p.xyz)))
}

/// The bare key written just before the value at `offset` (`key = value`), if any.
fn key_before(text: &str, offset: usize) -> Option<String> {
    let start = text[..offset.min(text.len())]
        .rfind('\n')
        .map_or(0, |i| i + 1);
    let before = text[start..offset.min(text.len())].trim_end();
    let before = before.strip_suffix('=')?.trim_end();
    let key: String = before
        .chars()
        .rev()
        .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == '-')
        .collect();
    (!key.is_empty()).then(|| key.chars().rev().collect())
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())]
        .bytes()
        .filter(|&b| b == b'\n')
        .count()
        + 1
}

/// One arm of a device file (or of `arm_from_toml`): a DH table, a URDF file or a generic
/// chain. `err` prefixes the arm's line and name; `fail` only the file.
fn build_arm(
    a: &ArmSpec,
    text: &str,
    base_dir: &Path,
    read_urdf: &mut dyn FnMut(&Path) -> std::io::Result<String>,
    err: &dyn Fn(String) -> DeviceFileError,
    fail: &dyn Fn(String) -> DeviceFileError,
) -> Result<ArmModel, DeviceFileError> {
    let given = [a.joints.is_some(), a.urdf.is_some(), a.chain.is_some()];
    if given.iter().filter(|&&g| g).count() > 1 {
        return Err(err(
            "give one of `joints` (a DH table), `urdf` or `chain` (generic joints), not both"
                .into(),
        ));
    }
    if let Some(chain) = &a.chain {
        if a.dh.is_some() || a.base_link.is_some() || a.tip_link.is_some() || a.active.is_some() {
            return Err(err("`dh`, `base_link`, `tip_link` and `active` do not belong to a `chain` arm (each chain joint sets `active`)".into()));
        }
        let tip = pose(a.tip.as_ref()).map_err(|e| err(format!("key `tip`: {e}")))?;
        let (arm, last) = chain_arm_expanded(&a.name, chain, tip).map_err(err)?;
        return match &a.links {
            Some(links) => apply_links(arm, links, &last, text).map_err(err),
            None => Ok(arm),
        };
    }
    let model = match (&a.joints, &a.urdf) {
        (Some(_), Some(_)) => unreachable!("checked above"),
        (None, None) => {
            return Err(err(
                "missing key `joints` (a DH table), `urdf` or `chain`".into()
            ));
        }
        (Some(joints), None) => {
            if a.base_link.is_some() || a.tip_link.is_some() || a.active.is_some() {
                return Err(err("`base_link`, `tip_link` and `active` belong to `urdf` arms; DH joints set `active` per joint".into()));
            }
            let convention: DhConvention =
                a.dh.as_deref()
                    .unwrap_or("standard")
                    .parse()
                    .map_err(|e| err(format!("key `dh`: {e}")))?;
            let mut rows = Vec::new();
            let mut last = Vec::new();
            let mut mimic = Vec::new();
            let mut actuators = Vec::new();
            for (i, j) in joints.iter().enumerate() {
                let jl = line_of(text, j.span().start);
                let js = j.get_ref();
                if js.kind == "cylindrical" || js.kind == "universal" {
                    let at = |m: String| {
                        fail(format!(
                            "line {jl}: arm '{}' joint {i}: key `kind`: {m}",
                            a.name
                        ))
                    };
                    if js.kind == "universal" {
                        return Err(at("a universal joint is two DH rows: revolute (α = ±π/2, a = 0, d, θ) then revolute (the row's α, a, d = 0); or write the arm as a `chain` with kind = \"universal\"".into()));
                    }
                    if js.limits.is_some()
                        || js.mimic.is_some()
                        || js.effort.is_some()
                        || js.velocity.is_some()
                    {
                        return Err(at("a cylindrical row takes no `limits`, `mimic`, `effort` or `velocity`: write its two rows (revolute, then prismatic) to give them".into()));
                    }
                    let name = js
                        .name
                        .clone()
                        .unwrap_or_else(|| format!("joint{}", rows.len() + 1));
                    let pair = DhRow::cylindrical(
                        (js.alpha, js.a, js.d, js.theta),
                        convention,
                        js.active,
                        &name,
                    );
                    rows.extend(pair);
                    last.push(rows.len() - 1);
                    mimic.extend([None, None]);
                    actuators.extend([hd2_core::arm::ActuatorLimits::default(); 2]);
                    continue;
                }
                let kind: JointKind = js.kind.parse().map_err(|e| {
                    fail(format!(
                        "line {jl}: arm '{}' joint {i}: key `kind`: {e}",
                        a.name
                    ))
                })?;
                rows.push(DhRow {
                    alpha: js.alpha,
                    a: js.a,
                    d: js.d,
                    theta: js.theta,
                    kind,
                    active: js.active,
                    limits: js.limits,
                    name: js.name.clone(),
                });
                last.push(rows.len() - 1);
                actuators.push(hd2_core::arm::ActuatorLimits {
                    effort: js.effort,
                    velocity: js.velocity,
                });
                mimic.push(js.mimic.as_ref().map(|m| hd2_core::arm::Mimic {
                    master: m.joint.clone(),
                    multiplier: m.multiplier,
                    offset: m.offset,
                }));
            }
            let tip = a
                .tip
                .as_ref()
                .map(|t| pose(Some(t)).map_err(|e| err(format!("key `tip`: {e}"))))
                .transpose()?;
            let arm = ArmModel::from_dh(a.name.clone(), &rows, convention, tip)
                .map_err(|e| err(e.to_string()))?;
            if let Some(m) = mimic.iter().flatten().find(|m| {
                !rows.iter().enumerate().any(|(i, r)| {
                    r.name.clone().unwrap_or_else(|| format!("joint{}", i + 1)) == m.master
                })
            }) {
                return Err(err(format!(
                    "key `mimic`: no joint named '{}' in this arm (name the joint it follows)",
                    m.master
                )));
            }
            let arm = if mimic.iter().any(Option::is_some) {
                arm.with_couplings(mimic).map_err(|e| err(e.to_string()))?
            } else {
                arm
            };
            let arm = arm
                .with_actuator_limits(actuators)
                .map_err(|e| err(e.to_string()))?;
            match &a.links {
                Some(links) => apply_links(arm, links, &last, text).map_err(err)?,
                None => arm,
            }
        }
        (None, Some(path)) => {
            if a.dh.is_some() || a.tip.is_some() {
                return Err(err(
                    "`dh` and `tip` belong to DH arms, not `urdf` arms".into()
                ));
            }
            if a.links.is_some() {
                return Err(err("`links` belongs to DH and chain arms: a `urdf` arm's inertias are its links' <inertial> elements".into()));
            }
            let (Some(base_link), Some(tip_link)) = (&a.base_link, &a.tip_link) else {
                return Err(err("a `urdf` arm needs `base_link` and `tip_link`".into()));
            };
            let full: PathBuf = base_dir.join(path);
            let urdf = read_urdf(&full)
                .map_err(|e| err(format!("key `urdf`: cannot read '{}': {e}", full.display())))?;
            let names: Option<Vec<&str>> = a
                .active
                .as_ref()
                .map(|v| v.iter().map(String::as_str).collect());
            let m = arm_from_urdf(&urdf, base_link, tip_link, names.as_deref())
                .map_err(|e| err(e.to_string()))?;
            // Name the arm as the file says, not as the URDF robot (keeping its actuator
            // limits and inertias).
            m.renamed(a.name.clone())
        }
    };
    Ok(model)
}

fn toml_floats(v: &[f64]) -> toml::Value {
    toml::Value::Array(v.iter().map(|&x| toml::Value::Float(x)).collect())
}

/// A pose as `xyz` plus the rotation matrix itself (exact: no angles).
fn toml_pose(t: &Se3) -> toml::Value {
    let m = t.rotation().matrix();
    let mut p = toml::Table::new();
    p.insert("xyz".into(), toml_floats(t.translation().as_slice()));
    let rows = (0..3).map(|i| toml_floats(&[m[(i, 0)], m[(i, 1)], m[(i, 2)]]));
    p.insert("rotation".into(), toml::Value::Array(rows.collect()));
    toml::Value::Table(p)
}

fn toml_mimic(m: &hd2_core::arm::Mimic) -> toml::Value {
    let mut t = toml::Table::new();
    t.insert("joint".into(), toml::Value::String(m.master.clone()));
    t.insert("multiplier".into(), toml::Value::Float(m.multiplier));
    t.insert("offset".into(), toml::Value::Float(m.offset));
    toml::Value::Table(t)
}

/// One arm as a device file's arm table without `base` and `handle`: its DH table or its
/// generic joint chain, and its tip (see [`device_to_toml`]).
fn arm_table(arm: &ArmModel) -> toml::Table {
    use toml::{Table, Value};
    let (floats, pose, mimic) = (toml_floats, toml_pose, toml_mimic);
    let limits = |t: &mut Table, l: Option<[f64; 2]>| {
        if let Some(l) = l {
            t.insert("limits".into(), floats(&l));
        }
    };
    let actuator = |t: &mut Table, i: usize| {
        let a = arm.actuator_limits(i);
        for (key, v) in [("effort", a.effort), ("velocity", a.velocity)] {
            if let Some(v) = v {
                t.insert(key.into(), Value::Float(v));
            }
        }
    };
    let mut t = Table::new();
    t.insert("name".into(), Value::String(arm.name().to_string()));
    if let Some(dh) = arm.dh() {
        t.insert("dh".into(), Value::String(dh.convention.as_str().into()));
        let rows = dh.rows.iter().enumerate().map(|(i, r)| {
            let mut j = Table::new();
            for (key, v) in [
                ("alpha", r.alpha),
                ("a", r.a),
                ("d", r.d),
                ("theta", r.theta),
            ] {
                j.insert(key.into(), Value::Float(v));
            }
            j.insert("kind".into(), Value::String(r.kind.as_str().into()));
            j.insert("active".into(), Value::Boolean(r.active));
            limits(&mut j, r.limits);
            actuator(&mut j, i);
            if let Some(n) = &r.name {
                j.insert("name".into(), Value::String(n.clone()));
            }
            if let Some(m) = arm.mimic(i) {
                j.insert("mimic".into(), mimic(m));
            }
            Value::Table(j)
        });
        t.insert("joints".into(), Value::Array(rows.collect()));
        t.insert("tip".into(), pose(&dh.extra_tip));
    } else {
        let chain = arm.joints().iter().enumerate().map(|(i, jt)| {
            let mut j = Table::new();
            j.insert("name".into(), Value::String(jt.name.clone()));
            j.insert("kind".into(), Value::String(jt.kind.as_str().into()));
            j.insert("active".into(), Value::Boolean(jt.active));
            j.insert("offset".into(), Value::Float(jt.offset));
            limits(&mut j, jt.limits);
            actuator(&mut j, i);
            j.insert("placement".into(), pose(&jt.placement));
            j.insert("axis".into(), floats(jt.axis.as_slice()));
            if let Some(m) = arm.mimic(i) {
                j.insert("mimic".into(), mimic(m));
            }
            Value::Table(j)
        });
        t.insert("chain".into(), Value::Array(chain.collect()));
        t.insert("tip".into(), pose(arm.tip()));
    }
    if arm.has_inertia() {
        // In hd2's joint frames (`frame = "joint"`): read back bit for bit.
        let links = (0..arm.joint_count()).map(|i| {
            let (b, mut l) = (arm.inertia(i), Table::new());
            l.insert("frame".into(), Value::String("joint".into()));
            l.insert("mass".into(), Value::Float(b.mass()));
            l.insert("com".into(), floats(b.com().as_slice()));
            let mut it = Table::new();
            let keys = ["ixx", "ixy", "ixz", "iyy", "iyz", "izz"];
            for (key, v) in keys.into_iter().zip(b.urdf_entries()) {
                it.insert(key.into(), Value::Float(v));
            }
            l.insert("inertia".into(), Value::Table(it));
            if arm.armature()[i] != 0.0 {
                l.insert("rotor_inertia".into(), Value::Float(arm.armature()[i]));
            }
            Value::Table(l)
        });
        t.insert("links".into(), Value::Array(links.collect()));
    }
    t
}

/// One arm as TOML text (the keys of a device file's arm, without `base` and `handle`) that
/// [`arm_from_toml`] reads back to the same model, bit for bit: how `hd2.Arm` pickles (a DH
/// arm keeps its table, a spherical joint its kind).
#[must_use]
pub fn arm_to_toml(arm: &ArmModel) -> String {
    toml::to_string(&arm_table(arm)).unwrap_or_default()
}

/// Reads an arm written by [`arm_to_toml`] (or any device file arm table with `joints` or
/// `chain`; `base`, `handle` and `urdf` do not belong here). Errors name the line and key.
pub fn arm_from_toml(text: &str) -> Result<ArmModel, DeviceFileError> {
    let fail = |message: String| DeviceFileError {
        file: "<arm>".to_string(),
        message,
    };
    let spec: ArmSpec = toml::from_str(text).map_err(|e| {
        let line = e.span().map_or(0, |s| line_of(text, s.start));
        fail(format!("line {line}: {}", e.message()))
    })?;
    if spec.base.is_some() || spec.handle.is_some() || spec.urdf.is_some() {
        return Err(fail(format!(
            "arm '{}': `base`, `handle` and `urdf` belong to a device file, not to one arm",
            spec.name
        )));
    }
    let err = |m: String| fail(format!("arm '{}': {m}", spec.name));
    let mut no_urdf =
        |_: &Path| -> std::io::Result<String> { Err(std::io::Error::other("no URDF here")) };
    build_arm(&spec, text, Path::new("."), &mut no_urdf, &err, &fail)
}

/// Reads a device from TOML text. `file` names it in messages; `base_dir` resolves relative
/// `urdf` paths, which are read from disk.
pub fn device_from_toml_str(
    text: &str,
    file: &str,
    base_dir: &Path,
) -> Result<DeviceModel, DeviceFileError> {
    device_from_toml_with(text, file, base_dir, &mut |p| read_urdf_file(p))
}

/// The largest device file read (the HD²'s is 4 KB; arms from URDF are separate files).
pub const DEVICE_FILE_LIMIT: u64 = 1 << 20;

/// The largest URDF file read (example-robot-data's largest is well under a megabyte).
pub const URDF_FILE_LIMIT: u64 = 16 << 20;

/// Reads a URDF file: a regular file (links followed) of at most [`URDF_FILE_LIMIT`] bytes; a
/// FIFO or device (`/dev/zero`) is refused at once.
pub fn read_urdf_file(path: &Path) -> std::io::Result<String> {
    crate::files::read_regular_text(path, URDF_FILE_LIMIT, true, "URDF file")
}

/// [`device_from_toml_str`] with the URDF files read by `read_urdf` (given the resolved
/// path): Python records them so a pickled device carries its URDFs and unpickles anywhere.
pub fn device_from_toml_with(
    text: &str,
    file: &str,
    base_dir: &Path,
    read_urdf: &mut dyn FnMut(&Path) -> std::io::Result<String>,
) -> Result<DeviceModel, DeviceFileError> {
    let fail = |message: String| DeviceFileError {
        file: file.to_string(),
        message,
    };
    let spec: FileSpec = toml::from_str(text).map_err(|e| {
        let Some(span) = e.span() else {
            return fail(e.message().to_string());
        };
        let line = line_of(text, span.start);
        // Type errors do not name the key: read it off the source, left of the value's `=`.
        let key = if e.message().contains('`') {
            None
        } else {
            key_before(text, span.start)
        };
        match key {
            Some(k) => fail(format!("line {line}: key `{k}`: {}", e.message())),
            None => fail(format!("line {line}: {}", e.message())),
        }
    })?;
    if spec.arms.len() > hd2_core::device::MAX_ARMS {
        return Err(fail(format!(
            "{} arms; a device may have at most {}",
            spec.arms.len(),
            hd2_core::device::MAX_ARMS
        )));
    }
    let mut arms = Vec::new();
    for arm in &spec.arms {
        let at = line_of(text, arm.span().start);
        let a = arm.get_ref();
        let err = |m: String| fail(format!("line {at}: arm '{}': {m}", a.name));
        let model = build_arm(a, text, base_dir, read_urdf, &err, &fail)?;
        arms.push(DeviceArm {
            arm: model,
            base: pose(a.base.as_ref()).map_err(|e| err(format!("key `base`: {e}")))?,
            handle: pose(a.handle.as_ref()).map_err(|e| err(format!("key `handle`: {e}")))?,
        });
    }
    if let Some(hb) = &spec.handle_body {
        let at = line_of(text, hb.span().start);
        let err = |m: String| fail(format!("line {at}: key `handle_body`: {m}"));
        add_handle_body(&mut arms, hb.get_ref()).map_err(err)?;
    }
    let name = spec.name.clone().unwrap_or_else(|| "device".into());
    let mut device =
        DeviceModel::new(name, arms, spec.length_scale).map_err(|e| fail(e.to_string()))?;
    if let Some(t) = &spec.track {
        if let Some(name) = &t.trajectory {
            name.parse::<hd2_core::track::TrajectoryKind>()
                .map_err(|e| fail(format!("key `track`: {e}")))?;
        }
        if let Some(sc) = t.scale
            && !(sc.is_finite() && sc > 0.0)
        {
            return Err(fail(format!(
                "key `track`: scale must be a positive number of metres, got {}",
                hd2_core::Num(sc)
            )));
        }
        device = device.with_path_defaults(hd2_core::device::PathDefaults {
            trajectory: t.trajectory.clone(),
            scale: t.scale,
        });
    }
    if let Some(notes) = &spec.notes {
        device = device.with_notes(notes.clone());
    }
    // `home` / `seed`: one joint vector per arm, in the arms' joint order.
    let per_arm = |key: &str, v: &Spanned<Vec<Vec<f64>>>| -> Result<Vec<f64>, DeviceFileError> {
        let at = line_of(text, v.span().start);
        let rows = v.get_ref();
        if rows.len() != device.arms().len() {
            return Err(fail(format!(
                "line {at}: key `{key}`: one joint vector per arm: {} arms, got {}",
                device.arms().len(),
                rows.len()
            )));
        }
        let mut q = Vec::with_capacity(device.joint_count());
        for (a, row) in device.arms().iter().zip(rows) {
            if row.len() != a.arm.dof() {
                return Err(fail(format!(
                    "line {at}: key `{key}`: arm '{}' has {} joints, got {} values",
                    a.arm.name(),
                    a.arm.dof(),
                    row.len()
                )));
            }
            if let Some(x) = row.iter().find(|x| !x.is_finite()) {
                return Err(fail(format!(
                    "line {at}: key `{key}`: arm '{}': {x} is not finite",
                    a.arm.name()
                )));
            }
            q.extend_from_slice(row);
        }
        Ok(q)
    };
    match (&spec.nominal, &spec.home, &spec.seed) {
        (_, Some(h), Some(_)) => {
            let at = line_of(text, h.span().start);
            return Err(fail(format!(
                "line {at}: give `home` or `seed`, not both (with `nominal`, `home` is the \
                 start of its inverse kinematics too)"
            )));
        }
        (None, None, Some(s)) => {
            let at = line_of(text, s.span().start);
            return Err(fail(format!(
                "line {at}: key `seed`: a seed starts the inverse kinematics of `nominal`; give \
                 `nominal` too, or give the configuration itself as `home`"
            )));
        }
        (None, Some(h), None) => {
            let at = line_of(text, h.span().start);
            let q = per_arm("home", h)?;
            let mut data = hd2_core::device::DeviceData::new(&device);
            hd2_core::device::update(&device, &mut data, &q)
                .map_err(|e| fail(format!("line {at}: key `home`: {e}")))?;
            let residual = data.closure_residual();
            if residual.is_nan() || residual > hd2_core::device::CLOSURE_TOLERANCE {
                return Err(fail(format!(
                    "line {at}: key `home`: the loop is not closed there (the arms' handle frames \
                     differ by {residual:.3e}); give a closed configuration, or give `nominal` \
                     too (then `home` only starts its inverse kinematics)"
                )));
            }
            device = device.with_home(q).map_err(|e| fail(e.to_string()))?;
        }
        (Some(nominal), h, s) => {
            let at = line_of(text, nominal.span().start);
            let n = nominal.get_ref();
            let start = match (h, s) {
                (Some(v), _) => Some(per_arm("home", v)?),
                (_, Some(v)) => Some(per_arm("seed", v)?),
                _ => None,
            };
            let state = device
                .inverse(
                    &Vector3::from(n.point),
                    &Vector3::from(n.axis),
                    n.spin,
                    start.as_deref(),
                )
                .map_err(|e| {
                    let hint = if start.is_none() {
                        "; the inverse kinematics started from q = 0 (every joint variable zero): \
                         give `seed = [[…], …]`, one joint vector per arm near the nominal pose"
                    } else {
                        "; the inverse kinematics started from the given joint vectors: move \
                         them nearer the nominal pose"
                    };
                    fail(format!("line {at}: key `nominal`: {e}{hint}"))
                })?;
            device = device.with_home(state.q).map_err(|e| fail(e.to_string()))?;
        }
        (None, None, None) => {}
    }
    Ok(device)
}

/// Reads a device file from disk (relative `urdf` paths resolve against its folder).
pub fn device_from_toml_file(path: &Path) -> Result<DeviceModel, DeviceFileError> {
    let text = crate::files::read_regular_text(path, DEVICE_FILE_LIMIT, true, "device file")
        .map_err(|e| DeviceFileError {
            file: path.display().to_string(),
            message: format!("cannot read: {e}"),
        })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    device_from_toml_str(&text, &path.display().to_string(), dir)
}

/// A device file for the HD² preset family with dimensions `dims` (the layout of
/// `examples/hd2.toml`), e.g. the best design of `hd2 design`.
#[must_use]
pub fn hd2_device_toml(name: &str, dims: &hd2_core::device::Hd2Dimensions) -> String {
    let arm = |arm: &str, base_y: f64, d6_sign: f64| {
        let mut s = format!(
            "[[arms]]\nname = \"{arm}\"\nbase = {{ xyz = [0.0, {base_y:?}, 0.0], rpy = [0.0, 0.0, 0.0] }}\ndh = \"standard\"\njoints = [\n"
        );
        for (i, r) in dims.dh_rows(d6_sign).iter().enumerate() {
            s.push_str(&format!(
                "  {{ alpha = {:?}, a = {:?}, d = {:?}, theta = {:?}, active = {}, name = \"{}\" }},\n",
                r.alpha,
                r.a,
                r.d,
                r.theta,
                r.active,
                r.name.clone().unwrap_or_else(|| format!("q{}", i + 1))
            ));
        }
        s.push_str("]\n\n");
        s
    };
    let p = dims.nominal_point();
    let name = name.replace('"', "'");
    format!(
        "# HD² family device written by hd2 (standard-DH reading of Table 1).\n# L1 = {}, L2 = {}, L3 = {}, L6 = {}, L7 = {}, spacing = {} (m)\n\nname = \"{name}\"\nlength_scale = {:?}\nnominal = {{ point = [{:?}, {:?}, {:?}], axis = [0.0, 1.0, 0.0], spin = 0.0 }}\n\n{}{}",
        dims.l1,
        dims.l2,
        dims.l3,
        dims.l6,
        dims.l7,
        dims.spacing,
        dims.l2,
        p.x,
        p.y,
        p.z,
        arm("A", 0.0, -1.0),
        arm("B", -dims.spacing, 1.0),
    )
}

/// A device file (TOML) for `model` that reads back ([`device_from_toml_str`]) to the same model,
/// bit for bit (`==`): the name, length scale, notes and home; each arm's base and handle poses
/// as `xyz` plus the `rotation` matrix itself (no angles, so nothing is rounded); a DH arm as
/// its table (convention, rows, couplings, extra tip), any other arm (from URDF, say) as its
/// generic joint `chain` (names, kinds, roles, offsets, limits, placements, axes, couplings)
/// and tip. Numbers are written in Rust's shortest round-trip form. What `dev.to_toml()` and a
/// pickled device built from arms or a dict use.
#[must_use]
pub fn device_to_toml(model: &DeviceModel) -> String {
    use toml::{Table, Value};
    let (floats, pose) = (toml_floats, toml_pose);
    let mut top = Table::new();
    top.insert("name".into(), Value::String(model.name().to_string()));
    top.insert("length_scale".into(), Value::Float(model.length_scale()));
    let path = model.path_defaults();
    if path.trajectory.is_some() || path.scale.is_some() {
        let mut t = Table::new();
        if let Some(k) = &path.trajectory {
            t.insert("trajectory".into(), Value::String(k.clone()));
        }
        if let Some(sc) = path.scale {
            t.insert("scale".into(), Value::Float(sc));
        }
        top.insert("track".into(), Value::Table(t));
    }
    if !model.notes().is_empty() {
        let notes = model.notes().iter().map(|n| Value::String(n.clone()));
        top.insert("notes".into(), Value::Array(notes.collect()));
    }
    if let Some(h) = model.home() {
        let rows = (0..model.arms().len()).map(|k| floats(&h[model.arm_range(k)]));
        top.insert("home".into(), Value::Array(rows.collect()));
    }
    let mut arms = Vec::new();
    for a in model.arms() {
        let mut t = arm_table(&a.arm);
        t.insert("base".into(), pose(&a.base));
        t.insert("handle".into(), pose(&a.handle));
        arms.push(Value::Table(t));
    }
    top.insert("arms".into(), Value::Array(arms));
    let body = toml::to_string(&top).unwrap_or_default();
    format!(
        "# hd2 device file written by hd2 {} (device_to_toml): it reads back to the same model,\n\
         # bit for bit. Keys: examples/hd2.toml.\n\n{body}",
        env!("CARGO_PKG_VERSION")
    )
}
