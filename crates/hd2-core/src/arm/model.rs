//! The immutable arm model and its preallocated data.

use nalgebra::{Matrix6xX, Vector3};

use crate::error::{Error, Result};
use crate::lie::{Inertia, Se3, So3};

/// Revolute (rotation about the axis), prismatic (translation along it) or spherical (any
/// rotation about the joint origin).
///
/// # Layout of a spherical joint's coordinates (nq = nv = 3)
///
/// A spherical joint owns three consecutive entries of `q`, named `<joint>.x`, `<joint>.y`,
/// `<joint>.z`: the rotation vector `φ` (exponential coordinates, rad) of the joint's motion
/// `exp([φ]×)` in the joint's own frame. Its three Jacobian columns are the rates of its
/// **local angular velocity** `ω` (`Ṙ = R [ω]×`, Pinocchio's `JointModelSpherical` velocity):
/// column `c` is the twist of the unit rotation about the moved frame's axis `c` through the
/// centre. Those three axes are orthonormal at every configuration, so a spherical joint's
/// columns never lose rank: it has no chart singularity (no gimbal lock), unlike three
/// revolutes. Steps in `ω` are applied on the group, `φ ← log(exp(φ) exp(δω))`
/// ([`ArmModel::integrate`]), and solutions are re-charted to `|φ| ≤ π`
/// ([`ArmModel::normalize`]); a trajectory's joint rates are `φ̇ = J_r⁻¹(φ) ω`
/// ([`ArmModel::coordinate_rates`]). A spherical joint is passive, has no limits, no offset
/// and no mimic relation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum JointKind {
    /// Rotation about the joint axis; the variable is an angle in radians.
    Revolute,
    /// Translation along the joint axis; the variable is a length in metres.
    Prismatic,
    /// Rotation about the joint origin with three coordinates (see the layout above); the
    /// joint's `axis` is not used.
    Spherical,
}

crate::names::named_enum!(JointKind, "joint kind", {
    Revolute => "revolute",
    Prismatic => "prismatic",
    Spherical => "spherical",
});

impl JointKind {
    /// Coordinates (entries of `q`) and rates (Jacobian columns) of one joint of this kind: 1,
    /// or 3 for a spherical joint.
    #[must_use]
    pub fn dof(self) -> usize {
        match self {
            Self::Revolute | Self::Prismatic => 1,
            Self::Spherical => 3,
        }
    }
}

/// The names of a spherical joint's three coordinates.
pub(crate) fn spherical_coordinate_names(joint: &str) -> [String; 3] {
    ["x", "y", "z"].map(|a| format!("{joint}.{a}"))
}

/// One joint of an arm, in the [generic form](super#the-generic-joint-form).
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Unique name within the arm.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// `true` for a motor-driven joint, `false` for a passive one.
    pub active: bool,
    /// Constant added to the joint variable (the paper's `θ_i,ini`; a `d` offset when
    /// prismatic).
    pub offset: f64,
    /// Optional `[lower, upper]` bounds on the joint variable `q`.
    pub limits: Option<[f64; 2]>,
    /// `joint[i−1]_from_joint[i]` at zero motion (the first joint's is relative to the base).
    pub placement: Se3,
    /// Unit joint axis in this joint's own frame.
    pub axis: Vector3<f64>,
}

/// A URDF `<mimic>` relation: the joint's variable is `multiplier · q_master + offset`, where
/// `master` names the coordinate it follows — an independent joint of the chain, or a joint
/// outside it (then `master` is a coordinate of its own, driven through its mimic joints only).
#[derive(Clone, Debug, PartialEq)]
pub struct Mimic {
    /// The joint (coordinate) this one follows.
    pub master: String,
    /// `m` in `q = m · q_master + offset`.
    pub multiplier: f64,
    /// The constant term (rad or m).
    pub offset: f64,
}

/// A DH row `(α, a, d, θ)` with the joint's kind and role. In the modified convention the
/// row's `alpha` and `a` are `α_{i−1}`, `a_{i−1}`.
#[derive(Clone, Debug, PartialEq)]
pub struct DhRow {
    /// Link twist α (rad).
    pub alpha: f64,
    /// Link length a (m).
    pub a: f64,
    /// Link offset d (m); the constant offset of a prismatic joint.
    pub d: f64,
    /// Joint angle θ (rad); the constant offset of a revolute joint.
    pub theta: f64,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Motor-driven or passive.
    pub active: bool,
    /// Optional bounds on the joint variable.
    pub limits: Option<[f64; 2]>,
    /// Optional name (default `joint{i}`, 1-based).
    pub name: Option<String>,
}

impl DhRow {
    /// A cylindrical joint's row `(α, a, d, θ)` as the two DH rows it is, exactly: a revolute
    /// `(0, 0, d, θ)` (the angle adds to θ) then a prismatic `(α, a, 0, 0)` (the length adds to
    /// d), both about the row's z axis — `Rz(θ + q₁) Tz(d + q₂) Tx(a) Rx(α)` in the standard
    /// convention, `Rx(α) Tx(a) Rz(θ + q₁) Tz(d + q₂)`'s equal in the modified one (there the
    /// first row carries α and a: `(α, a, d, θ)` revolute, then `(0, 0, 0, 0)` prismatic). Named
    /// `<name>.r` and `<name>.p`; both `active` as given.
    #[must_use]
    pub fn cylindrical(
        row: (f64, f64, f64, f64),
        convention: DhConvention,
        active: bool,
        name: &str,
    ) -> [Self; 2] {
        let (alpha, a, d, theta) = row;
        let make = |alpha, a, d, theta, kind, suffix: &str| Self {
            alpha,
            a,
            d,
            theta,
            kind,
            active,
            limits: None,
            name: Some(format!("{name}.{suffix}")),
        };
        match convention {
            DhConvention::Standard => [
                make(0.0, 0.0, d, theta, JointKind::Revolute, "r"),
                make(alpha, a, 0.0, 0.0, JointKind::Prismatic, "p"),
            ],
            DhConvention::Modified => [
                make(alpha, a, d, theta, JointKind::Revolute, "r"),
                make(0.0, 0.0, 0.0, 0.0, JointKind::Prismatic, "p"),
            ],
        }
    }

    /// An active revolute row without limits or name.
    #[must_use]
    pub fn revolute(alpha: f64, a: f64, d: f64, theta: f64) -> Self {
        Self {
            alpha,
            a,
            d,
            theta,
            kind: JointKind::Revolute,
            active: true,
            limits: None,
            name: None,
        }
    }
}

/// Which DH convention a table uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DhConvention {
    /// `A_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)` (Denavit–Hartenberg; Robotics Toolbox `DHRobot`).
    Standard,
    /// `A_i = Rx(α_{i−1}) Tx(a_{i−1}) Rz(θ_i) Tz(d_i)` (Craig; Robotics Toolbox `mDH`).
    Modified,
}

crate::names::named_enum!(DhConvention, "DH convention", {
    Standard => "standard",
    Modified => "modified",
});

/// A motor's limits as a device file or URDF gives them: the largest effort (N·m; N for a
/// prismatic joint) and speed (rad/s; m/s). Either may be unknown (`None`); hd2 invents none.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ActuatorLimits {
    /// The largest effort (> 0).
    pub effort: Option<f64>,
    /// The largest speed (> 0).
    pub velocity: Option<f64>,
}

/// An immutable serial arm. Build it once; run the algorithms on an [`ArmData`].
#[derive(Clone, Debug, PartialEq)]
pub struct ArmModel {
    name: String,
    joints: Vec<Joint>,
    tip: Se3,
    /// Per joint: the axis is exactly +z (DH arms), which takes a cheaper path.
    axis_is_z: Vec<bool>,
    /// The DH table the arm was built from, if any (for parameter sensitivities).
    dh: Option<DhDescription>,
    /// Per joint: `(coordinate, multiplier, offset)`, its variable `m · q[c] + b` (an
    /// independent joint is `(its coordinate, 1, 0)`).
    coupling: Vec<(usize, f64, f64)>,
    /// The coordinates' names (the entries of `q`), in order of first use along the chain.
    coordinates: Vec<String>,
    /// Per coordinate: the joint that carries its kind, role and limits (the master itself
    /// when it is in the chain, else the first joint that mimics it).
    coordinate_joint: Vec<usize>,
    /// The `<mimic>` relations as given, per joint.
    mimic: Vec<Option<Mimic>>,
    /// Per coordinate: the first of a spherical joint's three.
    spherical_start: Vec<bool>,
    /// Joint `i` is column `i` (no mimic and no spherical joint).
    direct_columns: bool,
    /// Per joint: its actuator limits as given (all unknown by default).
    actuators: Vec<ActuatorLimits>,
    /// Per joint: the inertia of the body it moves, in its joint frame (massless by default).
    inertias: Vec<Inertia>,
    /// Per joint: the rotor inertia reflected through its gear, `J_rotor · G²` (0 by default).
    armature: Vec<f64>,
}

/// The DH table an arm was built from: rows, convention and the extra tip transform.
#[derive(Clone, Debug, PartialEq)]
pub struct DhDescription {
    /// The rows as given.
    pub rows: Vec<DhRow>,
    /// Their convention.
    pub convention: DhConvention,
    /// The extra constant transform after the last row.
    pub extra_tip: Se3,
}

fn check_se3(t: &Se3, what: impl Fn() -> String) -> Result<()> {
    let finite = t
        .translation()
        .iter()
        .chain(t.rotation().matrix().iter())
        .all(|x| x.is_finite());
    if finite {
        Ok(())
    } else {
        Err(Error::InvalidModel {
            reason: format!("{} is not finite", what()),
        })
    }
}

fn check_finite(x: f64, what: impl Fn() -> String) -> Result<()> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(Error::InvalidModel {
            reason: format!("{} is {x}", what()),
        })
    }
}

/// Resolves mimic relations into per-joint couplings and the coordinate list.
#[allow(clippy::type_complexity)]
fn couple(
    joints: &[Joint],
    mimic: &[Option<Mimic>],
) -> Result<(Vec<(usize, f64, f64)>, Vec<String>, Vec<usize>)> {
    let mut names: Vec<String> = Vec::new();
    let mut carrier: Vec<Option<usize>> = Vec::new();
    let mut first_user: Vec<usize> = Vec::new();
    let mut coupling = Vec::with_capacity(joints.len());
    for (i, (j, m)) in joints.iter().zip(mimic).enumerate() {
        if j.kind == JointKind::Spherical {
            let label = format!("joint {i} ('{}')", j.name);
            if m.is_some() {
                return Err(Error::InvalidModel {
                    reason: format!("{label}: a spherical joint cannot mimic another joint"),
                });
            }
            let c = names.len();
            for n in spherical_coordinate_names(&j.name) {
                if names.contains(&n) {
                    return Err(Error::InvalidModel {
                        reason: format!(
                            "{label}: its coordinate name '{n}' is already taken by another joint"
                        ),
                    });
                }
                names.push(n);
                carrier.push(Some(i));
                first_user.push(i);
            }
            coupling.push((c, 1.0, 0.0));
            continue;
        }
        let (key, mult, off) = match m {
            None => (j.name.as_str(), 1.0, 0.0),
            Some(m) => {
                let label = format!("joint {i} ('{}')", j.name);
                if m.master == j.name {
                    return Err(Error::InvalidModel {
                        reason: format!("{label} mimics itself"),
                    });
                }
                check_finite(m.multiplier, || format!("{label} mimic multiplier"))?;
                check_finite(m.offset, || format!("{label} mimic offset"))?;
                if let Some(k) = joints.iter().position(|o| o.name == m.master)
                    && joints[k].kind == JointKind::Spherical
                {
                    return Err(Error::InvalidModel {
                        reason: format!(
                            "{label} mimics '{}', a spherical joint (a joint follows one coordinate: revolute or prismatic)",
                            m.master
                        ),
                    });
                }
                if let Some(k) = joints.iter().position(|o| o.name == m.master)
                    && mimic[k].is_some()
                {
                    return Err(Error::InvalidModel {
                        reason: format!(
                            "{label} mimics '{}', itself a mimic joint (chained mimic relations are not supported)",
                            m.master
                        ),
                    });
                }
                (m.master.as_str(), m.multiplier, m.offset)
            }
        };
        let c = match names.iter().position(|n| n == key) {
            Some(c) if carrier[c].is_some_and(|k| joints[k].kind == JointKind::Spherical) => {
                return Err(Error::InvalidModel {
                    reason: format!(
                        "joint {i} ('{}'): '{key}' is a spherical joint's coordinate (rename the joint, or couple it to a revolute or prismatic joint)",
                        j.name
                    ),
                });
            }
            Some(c) => c,
            None => {
                names.push(key.to_string());
                carrier.push(None);
                first_user.push(i);
                names.len() - 1
            }
        };
        if m.is_none() {
            carrier[c] = Some(i);
        }
        coupling.push((c, mult, off));
    }
    let carriers = carrier
        .iter()
        .zip(&first_user)
        .map(|(c, f)| c.unwrap_or(*f))
        .collect();
    Ok((coupling, names, carriers))
}

impl ArmModel {
    /// Builds an arm from joints in the generic form and a constant `tip` transform
    /// (`joint[n]_from_tip`). Validates everything: finite placements, offsets and axes,
    /// non-zero axes (normalised here), ordered non-NaN limits, unique non-empty names.
    pub fn new(name: impl Into<String>, joints: Vec<Joint>, tip: Se3) -> Result<Self> {
        let n = joints.len();
        Self::with_mimic(name, joints, tip, vec![None; n])
    }

    /// [`ArmModel::new`] with mimic relations, one entry per joint (`None`: independent). A
    /// mimic joint has no entry of its own in `q`; its Jacobian column is folded into its
    /// master's: `J[:, c] = Σ_{i → c} m_i · s_i` (the chain rule of `q_i = m_i q_c + b_i`).
    /// Errors: a master that is itself a mimic joint, a joint that mimics itself, non-finite
    /// multipliers or offsets, or a list of the wrong length.
    pub fn with_mimic(
        name: impl Into<String>,
        mut joints: Vec<Joint>,
        tip: Se3,
        mimic: Vec<Option<Mimic>>,
    ) -> Result<Self> {
        // An arm longer than a whole device may be is refused before anything is built (a
        // 40 000-joint URDF chain loaded, its Jacobians 40 000 columns wide).
        if joints.len() > crate::device::MAX_DEVICE_JOINTS {
            return Err(Error::InvalidModel {
                reason: format!(
                    "an arm may have at most {} joints (a device's limit), got {}",
                    crate::device::MAX_DEVICE_JOINTS,
                    joints.len()
                ),
            });
        }
        if mimic.len() != joints.len() {
            return Err(Error::WrongLength {
                what: "mimic relations (one per joint)",
                expected: joints.len(),
                got: mimic.len(),
            });
        }
        let mut seen = std::collections::HashSet::new();
        for (i, j) in joints.iter_mut().enumerate() {
            if j.name.is_empty() {
                j.name = format!("joint{}", i + 1);
            }
            let label = format!("joint {i} ('{}')", j.name);
            if !seen.insert(j.name.clone()) {
                return Err(Error::InvalidModel {
                    reason: format!("{label}: duplicate joint name"),
                });
            }
            check_se3(&j.placement, || format!("{label} placement"))?;
            check_finite(j.offset, || format!("{label} offset"))?;
            for x in j.axis.iter() {
                check_finite(*x, || format!("{label} axis component"))?;
            }
            // An axis already unit to a few ulps is kept bit for bit, so a model written out
            // (`device_to_toml`, `arm_to_toml`) and read back is the same model: dividing a
            // normalised vector by its norm again can move its last bits (fuzz target arm_toml).
            if (j.axis.norm() - 1.0).abs() > 4.0 * f64::EPSILON {
                j.axis =
                    crate::lie::unit_direction(&j.axis).ok_or_else(|| Error::InvalidModel {
                        reason: format!("{label}: joint axis has zero length"),
                    })?;
            }
            if j.kind == JointKind::Spherical {
                // Its axis is not used: one canonical value, so equal models compare equal.
                j.axis = Vector3::z();
                let why = if j.active {
                    Some("cannot be active (a motor drives one revolute or prismatic coordinate)")
                } else if j.limits.is_some() {
                    Some("cannot have limits (bounds on a rotation vector are not a cone limit)")
                } else if j.offset != 0.0 {
                    Some("cannot have an offset (put the constant rotation in its placement)")
                } else {
                    None
                };
                if let Some(why) = why {
                    return Err(Error::InvalidModel {
                        reason: format!("{label}: a spherical joint {why}"),
                    });
                }
            }
            if let Some([lo, hi]) = j.limits
                && (lo.is_nan() || hi.is_nan() || lo > hi)
            {
                return Err(Error::InvalidModel {
                    reason: format!("{label}: limits [{lo}, {hi}] are not an ordered pair"),
                });
            }
        }
        check_se3(&tip, || "tip transform".to_string())?;
        let axis_is_z = joints.iter().map(|j| j.axis == Vector3::z()).collect();
        let (coupling, coordinates, coordinate_joint) = couple(&joints, &mimic)?;
        let mut spherical_start = vec![false; coordinates.len()];
        for (i, j) in joints.iter().enumerate() {
            if j.kind == JointKind::Spherical {
                spherical_start[coupling[i].0] = true;
            }
        }
        let direct_columns = mimic.iter().all(Option::is_none)
            && joints.iter().all(|j| j.kind != JointKind::Spherical);
        Ok(Self {
            spherical_start,
            direct_columns,
            dh: None,
            name: name.into(),
            joints,
            tip,
            axis_is_z,
            coupling,
            coordinates,
            coordinate_joint,
            actuators: vec![ActuatorLimits::default(); mimic.len()],
            inertias: vec![Inertia::zero(); mimic.len()],
            armature: vec![0.0; mimic.len()],
            mimic,
        })
    }

    /// The same arm with actuator limits, one entry per joint (not used by the kinematics;
    /// written to URDF and MJCF). Errors: a list of the wrong length, or a limit that is not a
    /// positive finite number.
    pub fn with_actuator_limits(mut self, limits: Vec<ActuatorLimits>) -> Result<Self> {
        if limits.len() != self.joints.len() {
            return Err(Error::WrongLength {
                what: "actuator limits (one per joint)",
                expected: self.joints.len(),
                got: limits.len(),
            });
        }
        for (j, l) in self.joints.iter().zip(&limits) {
            for (what, v) in [("effort", l.effort), ("velocity", l.velocity)] {
                if let Some(v) = v
                    && !(v.is_finite() && v > 0.0)
                {
                    return Err(Error::InvalidModel {
                        reason: format!(
                            "joint '{}': {what} limit {v} is not a positive number",
                            j.name
                        ),
                    });
                }
            }
        }
        self.actuators = limits;
        Ok(self)
    }

    /// Joint `i`'s actuator limits (unknown ones `None`; an index past the joints: none known).
    #[must_use]
    pub fn actuator_limits(&self, i: usize) -> ActuatorLimits {
        self.actuators.get(i).copied().unwrap_or_default()
    }

    /// The same arm with the joints coupled by `mimic` (one entry per joint, as in
    /// [`ArmModel::with_mimic`]), keeping its DH description: a parallelogram leg is one DH arm
    /// whose coupled joint follows another (`q = m · q_master + b`).
    pub fn with_couplings(self, mimic: Vec<Option<Mimic>>) -> Result<Self> {
        let (dh, actuators) = (self.dh.clone(), self.actuators.clone());
        let (inertias, armature) = (self.inertias.clone(), self.armature.clone());
        let mut arm = Self::with_mimic(self.name, self.joints, self.tip, mimic)?;
        arm.dh = dh;
        arm.actuators = actuators;
        arm.inertias = inertias;
        arm.armature = armature;
        Ok(arm)
    }

    /// The same arm under another name (everything else kept: DH table, couplings, actuator
    /// limits, inertias).
    #[must_use]
    pub fn renamed(mut self, name: impl Into<String>) -> Self {
        self.name = name.into();
        self
    }

    /// The same arm with inertial parameters: per joint, the inertia of the body the joint
    /// moves (its child link and everything rigidly fixed to it) in the joint's frame
    /// (`base_from_joint[i + 1]` of [`crate::arm::forward_kinematics`]; URDF's child link frame).
    /// The dynamics ([`crate::arm::rnea`], [`crate::arm::mass_matrix`]) read them; the
    /// kinematics does not. Errors: a list of the wrong length.
    pub fn with_inertias(mut self, inertias: Vec<Inertia>) -> Result<Self> {
        if inertias.len() != self.joints.len() {
            return Err(Error::WrongLength {
                what: "inertias (one per joint)",
                expected: self.joints.len(),
                got: inertias.len(),
            });
        }
        self.inertias = inertias;
        Ok(self)
    }

    /// The same arm with motor rotor inertias: per joint, `J_rotor · G²` (kg·m²; kg for a
    /// prismatic joint), the rotor's inertia reflected through a gear of ratio `G` (rotor turns
    /// per joint turn). It adds to the mass matrix's diagonal as Pinocchio's `armature` does
    /// (times `m²` on a mimic joint's master coordinate). Errors: a list of the wrong length, a
    /// negative or non-finite entry, or one on a spherical joint.
    pub fn with_armature(mut self, armature: Vec<f64>) -> Result<Self> {
        if armature.len() != self.joints.len() {
            return Err(Error::WrongLength {
                what: "rotor inertias (one per joint)",
                expected: self.joints.len(),
                got: armature.len(),
            });
        }
        for (j, a) in self.joints.iter().zip(&armature) {
            if !(a.is_finite() && *a >= 0.0) || (*a != 0.0 && j.kind == JointKind::Spherical) {
                return Err(Error::InvalidModel {
                    reason: format!(
                        "joint '{}': rotor inertia {} is not a finite number ≥ 0 on a revolute or prismatic joint",
                        j.name,
                        crate::Num(*a)
                    ),
                });
            }
        }
        self.armature = armature;
        Ok(self)
    }

    /// Joint `i`'s body inertia, in its joint frame (see [`ArmModel::with_inertias`]).
    #[must_use]
    pub fn inertia(&self, i: usize) -> &Inertia {
        &self.inertias[i]
    }

    /// Every joint's body inertia, in order.
    #[must_use]
    pub fn inertias(&self) -> &[Inertia] {
        &self.inertias
    }

    /// Every joint's reflected rotor inertia `J_rotor · G²` (see [`ArmModel::with_armature`]).
    #[must_use]
    pub fn armature(&self) -> &[f64] {
        &self.armature
    }

    /// `true` when some body has mass or inertia, or some joint a rotor inertia: the arm has
    /// dynamics to compute (a massless arm's mass matrix is zero).
    #[must_use]
    pub fn has_inertia(&self) -> bool {
        self.inertias.iter().any(|i| !i.is_zero()) || self.armature.iter().any(|a| *a != 0.0)
    }

    /// For an arm built from a DH table: joint `i`'s frame from its DH link frame `{i}`, the
    /// frame a DH table's link inertias are given in (Robotics Toolbox, Corke; Craig's frame
    /// `{i}` in the modified convention, where it is the joint frame itself). In the standard
    /// convention DH frame `{i}` is joint frame `i` moved on by the row's constant part:
    /// `Tz(d) Tx(a) Rx(α)` (a revolute row), `Rz(θ) Tx(a) Rx(α)` (a prismatic one), with the
    /// row's constant `θ`/`d` as the joint offset. `None` for a non-DH arm or a row past the end.
    #[must_use]
    pub fn dh_link_frame(&self, i: usize) -> Option<Se3> {
        let dh = self.dh.as_ref()?;
        let r = dh.rows.get(i)?;
        Some(match dh.convention {
            DhConvention::Modified => Se3::identity(),
            DhConvention::Standard => {
                let rest = Se3::new(So3::rx(r.alpha), Vector3::new(r.a, 0.0, 0.0));
                let constant = match r.kind {
                    JointKind::Revolute => Se3::from_translation(Vector3::new(0.0, 0.0, r.d)),
                    JointKind::Prismatic => Se3::new(So3::rz(r.theta), Vector3::zeros()),
                    JointKind::Spherical => Se3::new(So3::rz(r.theta), Vector3::new(0.0, 0.0, r.d)),
                };
                constant * rest
            }
        })
    }

    /// Builds an arm from a DH table (see the [module docs](super) for how each convention maps
    /// to joint frames) and an optional extra constant `tip` transform after the last row.
    ///
    /// ```
    /// use hd2_core::arm::{ArmModel, DhConvention, DhRow};
    /// // A planar 2R arm with unit links: at q = 0 the tip is at x = 2.
    /// let rows = [DhRow::revolute(0.0, 1.0, 0.0, 0.0), DhRow::revolute(0.0, 1.0, 0.0, 0.0)];
    /// let arm = ArmModel::from_dh("2R", &rows, DhConvention::Standard, None).unwrap();
    /// let tip = arm.forward(&[0.0, std::f64::consts::FRAC_PI_2]).unwrap();
    /// assert!((tip.translation() - nalgebra::Vector3::new(1.0, 1.0, 0.0)).amax() < 1e-15);
    /// ```
    pub fn from_dh(
        name: impl Into<String>,
        rows: &[DhRow],
        convention: DhConvention,
        tip: Option<Se3>,
    ) -> Result<Self> {
        for (i, r) in rows.iter().enumerate() {
            for (key, v) in [
                ("alpha", r.alpha),
                ("a", r.a),
                ("d", r.d),
                ("theta", r.theta),
            ] {
                check_finite(v, || format!("DH row {i} {key}"))?;
            }
        }
        let rz = |t: f64| Se3::new(So3::rz(t), Vector3::zeros());
        let tz = |d: f64| Se3::from_translation(Vector3::new(0.0, 0.0, d));
        let tx = |a: f64| Se3::from_translation(Vector3::new(a, 0.0, 0.0));
        let rx = |t: f64| Se3::new(So3::rx(t), Vector3::zeros());
        // The constant part of a row that is not the joint's own motion along/about z.
        // A spherical row keeps θ and d constant; its motion exp(φ) takes the place of the
        // Rz/Tz motion (at DH frame {i−1} in the standard convention, after Rz(θ) Tz(d) in the
        // modified one).
        let z_constant = |r: &DhRow| match r.kind {
            JointKind::Revolute => tz(r.d),
            JointKind::Prismatic => rz(r.theta),
            JointKind::Spherical => rz(r.theta) * tz(r.d),
        };
        let offset = |r: &DhRow| match r.kind {
            JointKind::Revolute => r.theta,
            JointKind::Prismatic => r.d,
            JointKind::Spherical => 0.0,
        };
        let mut joints = Vec::with_capacity(rows.len());
        let mut carry = Se3::identity();
        for (i, r) in rows.iter().enumerate() {
            let placement = match convention {
                DhConvention::Standard => carry,
                DhConvention::Modified => rx(r.alpha) * tx(r.a) * z_constant(r),
            };
            joints.push(Joint {
                name: r.name.clone().unwrap_or_else(|| format!("joint{}", i + 1)),
                kind: r.kind,
                active: r.active,
                offset: offset(r),
                limits: r.limits,
                placement,
                axis: Vector3::z(),
            });
            if convention == DhConvention::Standard {
                carry = z_constant(r) * tx(r.a) * rx(r.alpha);
            }
        }
        let extra = tip.unwrap_or_default();
        let tip = match convention {
            DhConvention::Standard => carry * extra,
            DhConvention::Modified => extra,
        };
        let mut model = Self::new(name, joints, tip)?;
        model.dh = Some(DhDescription {
            rows: rows.to_vec(),
            convention,
            extra_tip: extra,
        });
        Ok(model)
    }

    /// The DH table this arm was built from (`None` for URDF or generic arms).
    #[must_use]
    pub fn dh(&self) -> Option<&DhDescription> {
        self.dh.as_ref()
    }

    /// The arm's name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Number of coordinates, the length of `q` and the Jacobian's columns: the joints, less
    /// the mimic ones (equal to [`ArmModel::joint_count`] for an arm without mimic joints).
    #[must_use]
    pub fn dof(&self) -> usize {
        self.coordinates.len()
    }

    /// Number of joints (and of joint frames after the base).
    #[must_use]
    pub fn joint_count(&self) -> usize {
        self.joints.len()
    }

    /// `true` when some joint mimics another (then `q` is shorter than the joint list).
    #[must_use]
    pub fn has_mimic(&self) -> bool {
        self.mimic.iter().any(Option::is_some)
    }

    /// `true` when joint `i` is column `i` of the Jacobian and entry `i` of `q` (no mimic and
    /// no spherical joint).
    #[must_use]
    pub fn direct_columns(&self) -> bool {
        self.direct_columns
    }

    /// `true` when the arm has a spherical joint (then `q` has three entries for it).
    #[must_use]
    pub fn has_spherical(&self) -> bool {
        self.spherical_start.iter().any(|&s| s)
    }

    /// `true` when coordinate `c` is the first (`.x`) of a spherical joint's three.
    #[must_use]
    pub fn is_spherical_start(&self, c: usize) -> bool {
        self.spherical_start.get(c).copied().unwrap_or(false)
    }

    /// Applies a step `dv` in the rates (the Jacobian's columns) to `q`, in place:
    /// `q ← q + dv` for revolute and prismatic coordinates, and on the group for a spherical
    /// joint, `φ ← log(exp(φ) exp(δω))` (so `|φ| ≤ π` afterwards; see [`JointKind`]).
    /// Identity: the tip moves by `J dv` to first order. Allocation-free; slices of the
    /// arm's length (checked by the caller).
    pub fn integrate(&self, q: &mut [f64], dv: &[f64]) {
        let mut c = 0;
        while c < q.len().min(dv.len()) {
            if self.spherical_start[c] && c + 3 <= q.len() {
                let phi = Vector3::new(q[c], q[c + 1], q[c + 2]);
                let d = Vector3::new(dv[c], dv[c + 1], dv[c + 2]);
                let next = (So3::exp(&phi) * So3::exp(&d)).log();
                q[c..c + 3].copy_from_slice(next.as_slice());
                c += 3;
            } else {
                q[c] += dv[c];
                c += 1;
            }
        }
    }

    /// Puts coordinate `c` of `q` (the arm's joint vector) in its canonical chart, in place: a
    /// revolute angle wrapped into (−π, π], a spherical joint's rotation vector (when `c` is
    /// its first coordinate) re-charted to `|φ| ≤ π` (the same rotation); a prismatic
    /// coordinate, and a spherical joint's second and third, unchanged.
    pub fn normalize_coordinate(&self, q: &mut [f64], c: usize) {
        if self.spherical_start[c] {
            let phi = Vector3::new(q[c], q[c + 1], q[c + 2]);
            if phi.norm() > std::f64::consts::PI {
                let next = So3::exp(&phi).log();
                q[c..c + 3].copy_from_slice(next.as_slice());
            }
        } else if self.coordinate_joint(c).kind == JointKind::Revolute {
            q[c] = super::ik::wrap(q[c]);
        }
    }

    /// [`ArmModel::normalize_coordinate`] for every coordinate of `q`.
    pub fn normalize(&self, q: &mut [f64]) {
        for c in 0..q.len().min(self.dof()) {
            self.normalize_coordinate(q, c);
        }
    }

    /// The coordinates' time derivative from the rates `v` (the Jacobian's columns), in
    /// place: unchanged for revolute and prismatic coordinates, `φ̇ = J_r⁻¹(φ) ω` for a
    /// spherical joint (`d/dt exp(φ) = exp(φ) [J_r(φ) φ̇]×`), so a trajectory of `q`
    /// integrates to the motion the rates describe. Finite while `|φ| < 2π` (re-charted
    /// solutions have `|φ| ≤ π`).
    pub fn coordinate_rates(&self, q: &[f64], v: &mut [f64]) {
        for c in 0..q.len().min(v.len()) {
            if self.spherical_start[c] && c + 3 <= q.len() {
                let phi = Vector3::new(q[c], q[c + 1], q[c + 2]);
                let w = Vector3::new(v[c], v[c + 1], v[c + 2]);
                let d = So3::right_jacobian_inverse(&phi) * w;
                v[c..c + 3].copy_from_slice(d.as_slice());
            }
        }
    }

    /// The mimic relation of joint `i`, if any.
    #[must_use]
    pub fn mimic(&self, i: usize) -> Option<&Mimic> {
        self.mimic.get(i).and_then(Option::as_ref)
    }

    /// The names of the coordinates (the entries of `q`).
    #[must_use]
    pub fn coordinate_names(&self) -> &[String] {
        &self.coordinates
    }

    /// The joint that carries coordinate `c`'s kind, role and limits.
    ///
    /// # Panics
    /// If `c ≥ dof()`.
    #[must_use]
    pub fn coordinate_joint(&self, c: usize) -> &Joint {
        &self.joints[self.coordinate_joint[c]]
    }

    /// Joint `i`'s `(coordinate, multiplier, offset)`: its variable is `m · q[c] + b`.
    #[must_use]
    pub fn coupling(&self, i: usize) -> (usize, f64, f64) {
        self.coupling[i]
    }

    /// The joints, in chain order.
    #[must_use]
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// `joint[n]_from_tip`.
    #[must_use]
    pub fn tip(&self) -> &Se3 {
        &self.tip
    }

    /// Indices of the active joints, in joint order.
    pub fn active_indices(&self) -> impl Iterator<Item = usize> + '_ {
        self.joints
            .iter()
            .enumerate()
            .filter(|(_, j)| j.active)
            .map(|(i, _)| i)
    }

    pub(crate) fn axis_is_z(&self, i: usize) -> bool {
        self.axis_is_z[i]
    }

    /// Checks `q`'s length and finiteness (no allocation on success).
    pub fn check_q(&self, q: &[f64]) -> Result<()> {
        if q.len() != self.coordinates.len() {
            return Err(Error::WrongLength {
                what: "joint vector q",
                expected: self.coordinates.len(),
                got: q.len(),
            });
        }
        if let Some(i) = q.iter().position(|x| !x.is_finite()) {
            return Err(Error::NotFiniteJoint {
                what: "joint vector q",
                index: i,
                joint: self.coordinates[i].clone(),
                value: q[i],
            });
        }
        Ok(())
    }

    /// Allocating convenience: `base_from_tip` at `q`.
    pub fn forward(&self, q: &[f64]) -> Result<Se3> {
        let mut data = ArmData::new(self);
        super::forward_kinematics(self, &mut data, q)?;
        Ok(*data.tip())
    }

    /// Allocating convenience: the `n + 1` frames `[base, joint 1, …, joint n]` in the base
    /// frame (the tip is [`ArmModel::forward`]).
    pub fn frames(&self, q: &[f64]) -> Result<Vec<Se3>> {
        let mut data = ArmData::new(self);
        super::forward_kinematics(self, &mut data, q)?;
        Ok(data.frames().to_vec())
    }

    /// Allocating convenience: the 6×n Jacobian at `q` in `frame`.
    pub fn jacobian_at(&self, q: &[f64], frame: super::JacobianFrame) -> Result<Matrix6xX<f64>> {
        let mut data = ArmData::new(self);
        Ok(super::jacobian(self, &mut data, q, frame)?.clone())
    }
}

/// Preallocated working memory for one [`ArmModel`]: joint frames, tip pose, Jacobian.
#[derive(Clone, Debug)]
pub struct ArmData {
    pub(crate) frames: Vec<Se3>,
    pub(crate) tip: Se3,
    pub(crate) jacobian: Matrix6xX<f64>,
    pub(crate) dynamics: super::dynamics::DynamicsBuffers,
}

impl ArmData {
    /// Allocates every buffer the algorithms need for `model`.
    #[must_use]
    pub fn new(model: &ArmModel) -> Self {
        Self {
            frames: vec![Se3::identity(); model.joint_count() + 1],
            tip: Se3::identity(),
            jacobian: Matrix6xX::zeros(model.dof()),
            dynamics: super::dynamics::DynamicsBuffers::new(model),
        }
    }

    /// `[base, joint 1, …, joint n]` in the base frame, from the last
    /// [`forward_kinematics`](super::forward_kinematics).
    #[must_use]
    pub fn frames(&self) -> &[Se3] {
        &self.frames
    }

    /// `base_from_tip` from the last [`forward_kinematics`](super::forward_kinematics).
    #[must_use]
    pub fn tip(&self) -> &Se3 {
        &self.tip
    }

    /// The Jacobian from the last [`compute_jacobian`](super::compute_jacobian), `[ω; v]` rows.
    #[must_use]
    pub fn jacobian(&self) -> &Matrix6xX<f64> {
        &self.jacobian
    }

    /// The torques from the last [`rnea`](super::rnea) or
    /// [`gravity_torques`](super::gravity_torques).
    #[must_use]
    pub fn torques(&self) -> &nalgebra::DVector<f64> {
        &self.dynamics.tau
    }

    /// The mass matrix from the last [`mass_matrix`](super::mass_matrix).
    #[must_use]
    pub fn mass_matrix(&self) -> &nalgebra::DMatrix<f64> {
        &self.dynamics.mass
    }
}
