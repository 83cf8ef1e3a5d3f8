//! The immutable device model: arms, bases, handle attachments, and the structural analysis
//! (dependent twists, index maps) done once at construction.

use crate::arm::{ArmModel, JointKind};
use crate::error::{Error, Result};
use crate::lie::{Se3, Twist};

/// One arm of a device: the serial arm, where its base is, and how its tip holds the handle.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceArm {
    /// The serial arm (its name names the arm in reports).
    pub arm: ArmModel,
    /// `world_from_base`.
    pub base: Se3,
    /// `tip_from_handle`: the handle frame seen from the arm's tip frame (identity when the
    /// tip frame *is* the handle frame, as for the HD² preset).
    pub handle: Se3,
}

/// A pair of passive joints of different arms whose twists coincide (`sign = +1`) or are
/// opposite (`sign = −1`). Mutually dependent joints form a group (one line shared by several
/// arms, one idle motion); in each group one joint — of the group's last arm — is eliminated
/// (frozen: the gauge), and `eliminated` marks the pair that names it.
#[derive(Clone, Debug, PartialEq)]
pub struct DependentTwist {
    /// Arm index of the first joint (the group's first arm).
    pub first_arm: usize,
    /// Joint index (within its arm) of the first joint.
    pub first_joint: usize,
    /// Arm index of the second joint.
    pub second_arm: usize,
    /// Joint index (within its arm) of the second joint.
    pub second_joint: usize,
    /// `+1` when the twists are equal, `−1` when opposite.
    pub sign: f64,
    /// `true` when the second joint is the one eliminated.
    pub eliminated: bool,
}

/// A dependent twist named by its joints' `arm.joint` labels: the form every report
/// serialises (`first`, `second`, `sign`, `eliminated`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct NamedTwist {
    /// Label of the first joint.
    pub first: String,
    /// Label of the second joint.
    pub second: String,
    /// `+1` equal, `−1` opposite.
    pub sign: f64,
    /// `true` when the second joint is the eliminated one.
    pub eliminated: bool,
}

impl NamedTwist {
    /// Names `d` from per-arm, per-joint labels.
    ///
    /// # Panics
    /// When `labels` does not cover `d`'s joints (they come from the same model).
    #[must_use]
    pub fn new(d: &DependentTwist, labels: &[Vec<String>]) -> Self {
        Self {
            first: labels[d.first_arm][d.first_joint].clone(),
            second: labels[d.second_arm][d.second_joint].clone(),
            sign: d.sign,
            eliminated: d.eliminated,
        }
    }
}

/// An in-parallel device: `N ≥ 2` arms holding one handle. See the [module docs](super).
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceModel {
    pub(crate) name: String,
    pub(crate) arms: Vec<DeviceArm>,
    pub(crate) length_scale: f64,
    pub(crate) dependent: Vec<DependentTwist>,
    /// `(arm, joint)` of each active joint, in active order.
    pub(crate) active: Vec<(usize, usize)>,
    /// `(arm, joint)` of each kept passive joint, in passive order.
    pub(crate) passive: Vec<(usize, usize)>,
    /// Offset of each arm's joints in the concatenated joint vector.
    pub(crate) q_offsets: Vec<usize>,
    /// Some arm has a spherical joint (Newton steps then go through the group update).
    pub(crate) has_spherical: bool,
    pub(crate) home: Option<Vec<f64>>,
    /// Controlled handle directions at home (the mobility by rank there): the count a
    /// configuration must keep to be regular. `None` without a home.
    pub(crate) generic_controlled: Option<usize>,
    /// The largest (dimensionless) singular value of the controlled device Jacobian at home:
    /// the scale a lost direction is judged against. `None` without a home.
    pub(crate) generic_sigma_max: Option<f64>,
    /// The motor-to-handle gain at home, `‖D‖_F` of the controlled device Jacobian: a
    /// configuration with a million times more is a parallel singularity. `None` without a home.
    pub(crate) generic_gain: Option<f64>,
    /// The handle directions the device controls at home ([`Task`]); `None` without a home.
    pub(crate) task: Option<Task>,
    pub(crate) path: PathDefaults,
    pub(crate) notes: Vec<String>,
}

/// The device's own defaults for the built-in trajectories (a device file's
/// `track = { trajectory = "circle", scale = 0.02 }`): a path that fits its workspace.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PathDefaults {
    /// Preset name (`paper`, `circle`, `hold`); `None`: the paper's path.
    pub trajectory: Option<String>,
    /// Metres per paper unit (the circle's radius); `None`: 0.05.
    pub scale: Option<f64>,
}

/// The handle directions a device controls (at home): what its inverse kinematics and tracking
/// solve for. The translation directions are the range of the velocity rows of the device
/// Jacobian; a device that controls only those (a translational delta, a planar five-bar)
/// takes a handle *point* as its task, its orientation following the mechanism.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Task {
    /// Controlled handle directions in all (the mobility by rank at home).
    pub controlled: usize,
    /// How many of them are translations of the handle point (the rank of `J_v`).
    pub translations: usize,
    /// Unit normal of the plane the point moves in when `translations == 2`; the line's
    /// direction when 1; zero otherwise.
    pub normal: nalgebra::Vector3<f64>,
    /// `false` when home is a parallel singularity (the passives move the handle with the
    /// motors held), where the counts are not the device's generic ones: such a device is never
    /// taken for a point task.
    pub generic: bool,
}

impl Task {
    /// `true` when the task is the handle point alone (every controlled direction is a
    /// translation): inverse kinematics then takes a point, not a pose.
    #[must_use]
    pub fn point_only(&self) -> bool {
        self.generic && self.controlled == self.translations
    }

    /// The twist directions `[ω; v]` a point task ignores, as unit 6-vectors: the three
    /// rotations, then the translations off the task's plane or line (the first
    /// `6 − translations` entries are meaningful).
    #[must_use]
    pub fn ignored_directions(&self) -> [[f64; 6]; 6] {
        let mut out = [[0.0; 6]; 6];
        for (i, o) in out.iter_mut().enumerate().take(3) {
            o[i] = 1.0;
        }
        let n = self.normal;
        let helper = if n.x.abs() < 0.9 {
            nalgebra::Vector3::x()
        } else {
            nalgebra::Vector3::y()
        };
        let a = helper.cross(&n).normalize();
        let b = n.cross(&a);
        // Fixed arrays, no allocation: the per-cycle update calls this for a point task.
        let z = nalgebra::Vector3::zeros();
        let (off, count) = match self.translations {
            2 => ([n, z, z], 1),
            1 => ([a, b, z], 2),
            0 => (
                [
                    nalgebra::Vector3::x(),
                    nalgebra::Vector3::y(),
                    nalgebra::Vector3::z(),
                ],
                3,
            ),
            _ => ([z, z, z], 0),
        };
        for (k, v) in off.iter().take(count).enumerate() {
            out[3 + k][3..6].copy_from_slice(v.as_slice());
        }
        out
    }

    /// The projector onto the translations the device cannot make (`n nᵀ` for a planar
    /// device; zero for 3 translations).
    #[must_use]
    pub fn uncontrolled_projector(&self) -> nalgebra::Matrix3<f64> {
        match self.translations {
            2 => self.normal * self.normal.transpose(),
            1 => nalgebra::Matrix3::identity() - self.normal * self.normal.transpose(),
            0 => nalgebra::Matrix3::identity(),
            _ => nalgebra::Matrix3::zeros(),
        }
    }

    /// What the device controls, in words: "full pose (6 directions)", "position and 2
    /// rotations (5 directions)", "position (3 directions)", "position in the plane normal to
    /// [0, 0, 1] (2 directions)".
    #[must_use]
    pub fn describe(&self) -> String {
        let n = |v: &nalgebra::Vector3<f64>| {
            let r = |x: f64| {
                if x.abs() < 5e-13 {
                    0.0
                } else {
                    (x * 1e12).round() / 1e12
                }
            };
            format!("[{}, {}, {}]", r(v.x), r(v.y), r(v.z))
        };
        let position = match self.translations {
            3 => "position".to_string(),
            2 => format!("position in the plane normal to {}", n(&self.normal)),
            1 => format!("position along {}", n(&self.normal)),
            _ => "no position".to_string(),
        };
        let rotations = self.controlled - self.translations.min(self.controlled);
        let what = match (self.controlled, rotations) {
            (6, 3) => "full pose".to_string(),
            (_, 0) => position,
            (_, 1) => format!("{position} and 1 rotation"),
            (_, r) => format!("{position} and {r} rotations"),
        };
        format!("{what} ({} directions)", self.controlled)
    }
}

/// The handle axis of a handle frame: its z axis in the world, `R e_z`.
#[must_use]
pub fn handle_axis(handle: &Se3) -> nalgebra::Vector3<f64> {
    handle.rotation().rotate(&nalgebra::Vector3::z())
}

/// Tolerance for "equal or opposite" unit twists.
const DEPENDENT_TOL: f64 = 1e-9;

/// A one-coordinate joint's unit twist in its own frame (`None` for a spherical joint).
fn unit_twist(kind: JointKind, axis: &nalgebra::Vector3<f64>) -> Option<Twist> {
    match kind {
        JointKind::Revolute => Some(Twist::new(*axis, nalgebra::Vector3::zeros())),
        JointKind::Prismatic => Some(Twist::new(nalgebra::Vector3::zeros(), *axis)),
        JointKind::Spherical => None,
    }
}

impl DeviceModel {
    /// Builds a device and finds its dependent joint twists.
    ///
    /// A joint's twist seen from the handle is constant at every configuration exactly when no
    /// movable joint follows it, so the structural test compares each arm's **last** joint
    /// (when passive), expressed in the handle frame, across arms: equal *or opposite*
    /// (never assuming the sign). Each group sharing one line loses one joint: the last arm's.
    ///
    /// `length_scale` (m) makes singular values dimensionless; default: the longest link.
    pub fn new(
        name: impl Into<String>,
        arms: Vec<DeviceArm>,
        length_scale: Option<f64>,
    ) -> Result<Self> {
        validate_arms(&arms)?;
        let length_scale = resolve_length_scale(&arms, length_scale)?;
        let dependent = structural_dependent_twists(&arms);
        let (active, passive, q_offsets) = joint_orders(&arms, &dependent);
        if active.is_empty() {
            return Err(Error::InvalidModel {
                reason: "the device has no active joint".into(),
            });
        }
        Ok(Self {
            name: name.into(),
            has_spherical: arms.iter().any(|a| a.arm.has_spherical()),
            arms,
            length_scale,
            dependent,
            active,
            passive,
            q_offsets,
            home: None,
            generic_controlled: None,
            generic_sigma_max: None,
            generic_gain: None,
            task: None,
            path: PathDefaults::default(),
            notes: Vec::new(),
        })
    }

    /// The controlled directions a regular configuration has: the mobility by rank at home,
    /// `None` for a device without a home.
    #[must_use]
    pub fn generic_controlled(&self) -> Option<usize> {
        self.generic_controlled
    }

    /// The handle directions the device controls at home (`None` without a home).
    #[must_use]
    pub fn task(&self) -> Option<Task> {
        self.task
    }

    /// Sets the device's trajectory defaults ([`PathDefaults`]).
    #[must_use]
    pub fn with_path_defaults(mut self, path: PathDefaults) -> Self {
        self.path = path;
        self
    }

    /// Arm `k`'s attachment point in the world (the origin of its last joint frame) from its
    /// joint frames `frames` (as [`ArmData::frames`](crate::arm::ArmData::frames) holds them).
    #[must_use]
    pub fn attachment(&self, k: usize, frames: &[Se3]) -> nalgebra::Vector3<f64> {
        let last = frames.last().map_or(Se3::identity(), |f| *f);
        self.arms[k].base.transform_point(last.translation())
    }

    /// The handle's length at the closed configuration `q`: the distance between the first two
    /// arms' attachment points ([`DeviceModel::attachment`]); 0 for a one-arm device. The
    /// tracking summary's `handle_length` and the Foxglove scene's handle use it.
    pub fn handle_length(&self, q: &[f64]) -> Result<f64> {
        self.check_q(q)?;
        if self.arms.len() < 2 {
            return Ok(0.0);
        }
        let point = |k: usize| -> Result<nalgebra::Vector3<f64>> {
            let frames = self.arms[k].arm.frames(&q[self.arm_range(k)])?;
            Ok(self.attachment(k, &frames))
        };
        Ok((point(1)? - point(0)?).norm())
    }

    /// The device's trajectory defaults.
    #[must_use]
    pub fn path_defaults(&self) -> &PathDefaults {
        &self.path
    }

    /// Adds human-readable notes (assumptions) shown by `info`.
    #[must_use]
    pub fn with_notes(mut self, notes: Vec<String>) -> Self {
        self.notes = notes;
        self
    }

    /// The device's name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The arms, in order (arm 0 is the paper's A).
    #[must_use]
    pub fn arms(&self) -> &[DeviceArm] {
        &self.arms
    }

    /// Length (m) that makes singular values dimensionless (`v` rows are divided by it).
    #[must_use]
    pub fn length_scale(&self) -> f64 {
        self.length_scale
    }

    /// The structural dependent twists; `eliminated` marks the frozen joints (one per idle motion).
    #[must_use]
    pub fn dependent_twists(&self) -> &[DependentTwist] {
        &self.dependent
    }

    /// `(arm, joint)` of each active joint, in active order.
    #[must_use]
    pub fn active_joints(&self) -> &[(usize, usize)] {
        &self.active
    }

    /// `(arm, joint)` of each kept passive joint, in passive order.
    #[must_use]
    pub fn passive_joints(&self) -> &[(usize, usize)] {
        &self.passive
    }

    /// Total number of joints (the length of the concatenated joint vector).
    #[must_use]
    pub fn joint_count(&self) -> usize {
        self.arms.iter().map(|a| a.arm.dof()).sum()
    }

    /// Number of loop equations, `6 (N − 1)`.
    #[must_use]
    pub fn loop_equations(&self) -> usize {
        6 * (self.arms.len() - 1)
    }

    /// The home configuration, if any.
    #[must_use]
    pub fn home(&self) -> Option<&[f64]> {
        self.home.as_deref()
    }

    /// Notes on the model's assumptions.
    #[must_use]
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// Arm `k`, or an error naming the index when there is no such arm.
    pub fn arm(&self, k: usize) -> Result<&DeviceArm> {
        self.arms.get(k).ok_or_else(|| Error::InvalidArgument {
            reason: format!(
                "arm index {k} is out of range: the device has {} arms",
                self.arms.len()
            ),
        })
    }

    /// Where arm `k`'s joints sit in the concatenated joint vector.
    ///
    /// # Panics
    /// When `k` is not an arm index (an index, like a slice's; [`DeviceModel::arm`] checks).
    #[must_use]
    pub fn arm_range(&self, k: usize) -> std::ops::Range<usize> {
        self.q_offsets[k]..self.q_offsets[k] + self.arms[k].arm.dof()
    }

    /// Splits a concatenated joint vector into per-arm vectors.
    pub fn split_q(&self, q: &[f64]) -> Result<Vec<Vec<f64>>> {
        self.check_q(q)?;
        Ok((0..self.arms.len())
            .map(|k| q[self.arm_range(k)].to_vec())
            .collect())
    }

    /// Concatenates per-arm joint vectors, checking each arm's length.
    pub fn concat_q(&self, per_arm: &[Vec<f64>]) -> Result<Vec<f64>> {
        if per_arm.len() != self.arms.len() {
            return Err(Error::WrongLength {
                what: "per-arm joint vectors",
                expected: self.arms.len(),
                got: per_arm.len(),
            });
        }
        let mut out = Vec::with_capacity(self.joint_count());
        for (k, qk) in per_arm.iter().enumerate() {
            self.arms[k].arm.check_q(qk)?;
            out.extend_from_slice(qk);
        }
        Ok(out)
    }

    /// Checks a concatenated joint vector's length and finiteness.
    pub fn check_q(&self, q: &[f64]) -> Result<()> {
        if q.len() != self.joint_count() {
            return Err(Error::WrongLength {
                what: "device joint vector",
                expected: self.joint_count(),
                got: q.len(),
            });
        }
        for k in 0..self.arms.len() {
            self.arms[k].arm.check_q(&q[self.arm_range(k)])?;
        }
        Ok(())
    }

    /// The active joints' values, in active order, picked from a concatenated joint vector
    /// (checked as [`check_q`](Self::check_q) does): what [`assemble`](Self::assemble) takes.
    pub fn active_values(&self, q: &[f64]) -> Result<Vec<f64>> {
        self.check_q(q)?;
        Ok(self
            .active
            .iter()
            .map(|&(k, j)| q[self.q_offsets[k] + j])
            .collect())
    }

    /// The kept passive joints' values, in passive order (see [`active_values`](Self::active_values)).
    pub fn passive_values(&self, q: &[f64]) -> Result<Vec<f64>> {
        self.check_q(q)?;
        Ok(self
            .passive
            .iter()
            .map(|&(k, j)| q[self.q_offsets[k] + j])
            .collect())
    }

    /// Human-readable names `arm.joint` of the active joints, in active order.
    #[must_use]
    pub fn active_names(&self) -> Vec<String> {
        self.active
            .iter()
            .map(|&(k, j)| self.joint_label(k, j))
            .collect()
    }

    /// Human-readable names of the kept passive joints, in passive order.
    #[must_use]
    pub fn passive_names(&self) -> Vec<String> {
        self.passive
            .iter()
            .map(|&(k, j)| self.joint_label(k, j))
            .collect()
    }

    /// `"<arm>.<joint>"`.
    #[must_use]
    pub fn joint_label(&self, arm: usize, joint: usize) -> String {
        format!(
            "{}.{}",
            self.arms[arm].arm.name(),
            self.arms[arm].arm.coordinate_names()[joint]
        )
    }

    /// The handle frame (arm 0's view) at the home configuration, if there is one.
    pub fn home_handle(&self) -> Result<Option<Se3>> {
        match &self.home {
            Some(h) => Ok(Some(self.handle_pose(0, &h[self.arm_range(0)])?)),
            None => Ok(None),
        }
    }

    /// Every joint's `arm.joint` label, per arm in joint order (the columns of a concatenated
    /// joint vector, split by arm): the one naming of joints of every report and log.
    #[must_use]
    pub fn joint_labels(&self) -> Vec<Vec<String>> {
        (0..self.arms.len())
            .map(|k| {
                (0..self.arms[k].arm.dof())
                    .map(|j| self.joint_label(k, j))
                    .collect()
            })
            .collect()
    }

    /// The handle axis (arm 0's handle z axis, world) at the home configuration, if there is
    /// one: the default axis of sweeps, trajectories and tolerance maps. Every frontend takes
    /// it from here.
    pub fn home_axis(&self) -> Result<Option<nalgebra::Vector3<f64>>> {
        Ok(self.home_handle()?.map(|h| handle_axis(&h)))
    }

    /// Arm `k`'s view of the handle frame at its joint vector: `H_k` (allocating).
    pub fn handle_pose(&self, k: usize, qk: &[f64]) -> Result<Se3> {
        let a = self.arm(k)?;
        Ok(a.base * a.arm.forward(qk)? * a.handle)
    }
}

/// Checks the arms of a new device: at least two, unique names, joints, finite poses.
/// The most arms a device may have. Memory of a device's preallocated data grows with the
/// square of its size (6·(arms − 1) loop rows by all joints); this bound keeps it under a few
/// megabytes and refuses a file with thousands of arms before anything is allocated.
pub const MAX_ARMS: usize = 32;

/// The most joints a device may have over all its arms (a 6-UPS Gough–Stewart platform has 36).
pub const MAX_DEVICE_JOINTS: usize = 512;

fn validate_arms(arms: &[DeviceArm]) -> Result<()> {
    if arms.len() < 2 {
        return Err(Error::InvalidModel {
            reason: format!("a device needs at least 2 arms, got {}", arms.len()),
        });
    }
    if arms.len() > MAX_ARMS {
        return Err(Error::InvalidModel {
            reason: format!(
                "a device may have at most {MAX_ARMS} arms, got {}",
                arms.len()
            ),
        });
    }
    let joints: usize = arms.iter().map(|a| a.arm.dof()).sum();
    if joints > MAX_DEVICE_JOINTS {
        return Err(Error::InvalidModel {
            reason: format!(
                "a device may have at most {MAX_DEVICE_JOINTS} joints over all its arms, got {joints}"
            ),
        });
    }
    let mut names = std::collections::HashSet::new();
    for (k, a) in arms.iter().enumerate() {
        if !names.insert(a.arm.name().to_string()) {
            return Err(Error::InvalidModel {
                reason: format!("arm {k}: duplicate arm name '{}'", a.arm.name()),
            });
        }
        if a.arm.dof() == 0 {
            return Err(Error::InvalidModel {
                reason: format!("arm {k} ('{}') has no joints", a.arm.name()),
            });
        }
        for (what, t) in [("base", &a.base), ("handle", &a.handle)] {
            let finite = t
                .translation()
                .iter()
                .chain(t.rotation().matrix().iter())
                .all(|x| x.is_finite());
            if !finite {
                return Err(Error::InvalidModel {
                    reason: format!("arm {k} ('{}'): {what} pose is not finite", a.arm.name()),
                });
            }
        }
    }
    Ok(())
}

/// The length scale: the one given (positive, finite) or the longest link.
fn resolve_length_scale(arms: &[DeviceArm], length_scale: Option<f64>) -> Result<f64> {
    Ok(match length_scale {
        Some(l) if l.is_finite() && l > 0.0 => l,
        Some(l) => {
            return Err(Error::InvalidModel {
                reason: format!("length_scale must be positive, got {}", crate::Num(l)),
            });
        }
        None => {
            let longest = arms
                .iter()
                .flat_map(|a| {
                    a.arm
                        .joints()
                        .iter()
                        .map(|j| j.placement.translation().norm())
                        .chain([a.arm.tip().translation().norm()])
                })
                .fold(0.0, f64::max);
            if longest > 0.0 { longest } else { 1.0 }
        }
    })
}

/// The structural dependent twists. A joint's twist seen from the handle is constant at every
/// configuration exactly when no movable joint follows it, so the test compares each arm's
/// **last** joint (when passive), expressed in the handle frame, across arms: equal *or
/// opposite* (never assuming the sign). Each group sharing one line loses one joint: the last
/// arm's.
fn structural_dependent_twists(arms: &[DeviceArm]) -> Vec<DependentTwist> {
    // Structural dependent twists: last joints, in the handle frame.
    let last_twist = |a: &DeviceArm| -> Option<Twist> {
        let j = a.arm.joints().last()?;
        // A mimic last joint moves with its master: its twist is not an idle motion alone.
        if j.active || a.arm.mimic(a.arm.joint_count() - 1).is_some() {
            return None;
        }
        // A spherical last joint is not compared (its three twists are not one line).
        let joint_from_handle = *a.arm.tip() * a.handle;
        Some(
            joint_from_handle
                .inverse()
                .act_twist(&unit_twist(j.kind, &j.axis)?),
        )
    };
    // Group arms whose last-joint twists coincide (±); one elimination per group.
    let twists: Vec<Option<Twist>> = arms.iter().map(last_twist).collect();
    let mut groups: Vec<Vec<(usize, f64)>> = Vec::new();
    for (l, tl) in twists.iter().enumerate() {
        let Some(sl) = tl else { continue };
        let found = groups.iter_mut().find_map(|g| {
            let sk = twists[g[0].0].expect("group roots have twists");
            if (sk - *sl).to_vector().amax() < DEPENDENT_TOL {
                Some((g, 1.0))
            } else if (sk + *sl).to_vector().amax() < DEPENDENT_TOL {
                Some((g, -1.0))
            } else {
                None
            }
        });
        match found {
            Some((g, sign)) => g.push((l, sign)),
            None => groups.push(vec![(l, 1.0)]),
        }
    }
    let mut dependent = Vec::new();
    for g in groups.iter().filter(|g| g.len() > 1) {
        let root = g[0].0;
        for (i, &(l, sign)) in g.iter().enumerate().skip(1) {
            dependent.push(DependentTwist {
                first_arm: root,
                first_joint: arms[root].arm.dof() - 1,
                second_arm: l,
                second_joint: arms[l].arm.dof() - 1,
                sign,
                eliminated: i == g.len() - 1,
            });
        }
    }
    dependent
}

/// Active order, passive order (minus the eliminated joints) and each arm's offset in the
/// concatenated joint vector.
#[allow(clippy::type_complexity)]
fn joint_orders(
    arms: &[DeviceArm],
    dependent: &[DependentTwist],
) -> (Vec<(usize, usize)>, Vec<(usize, usize)>, Vec<usize>) {
    let mut active = Vec::new();
    let mut passive = Vec::new();
    let mut q_offsets = Vec::new();
    let mut offset = 0;
    for (k, a) in arms.iter().enumerate() {
        q_offsets.push(offset);
        offset += a.arm.dof();
        for (j, joint) in (0..a.arm.dof()).map(|c| (c, a.arm.coordinate_joint(c))) {
            if joint.active {
                active.push((k, j));
            } else if !dependent
                .iter()
                .any(|d| d.eliminated && d.second_arm == k && d.second_joint == j)
            {
                passive.push((k, j));
            }
        }
    }
    (active, passive, q_offsets)
}
