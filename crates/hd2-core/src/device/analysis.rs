//! Analysis at one configuration (allocating): every matrix of the elimination, the paper's
//! three singularity measures and the physical ones, the mobility report and the class.

use nalgebra::DMatrix;

pub use super::classify::{Classification, SINGULAR_TOLERANCE};
use super::classify::{PassiveMotion, classify, columns_deficient, direction_lost};
use super::model::{DependentTwist, DeviceModel, NamedTwist};
use super::update::{DeviceData, compute_system_jacobian, update};
use crate::error::Result;
use crate::lie::Se3;
use crate::serialize::{Pose, Rows};

/// The one rank rule of the passive Jacobian `J_p` and of the mobility counts: a pivoted-QR
/// diagonal `|R_kk|` (a singular value, for the counts) is nonzero above this times the largest.
/// The per-cycle update decides `rank J_p` by it, and the statics, the classification, the
/// workspace sweep and the mobility report all take that decision, so no configuration is
/// "idle" for one and regular for another (there once was such a band beside the U-joint lock).
pub const RANK_TOLERANCE: f64 = crate::linalg::RANK_TOL;

/// A null passive motion of `J_p` (motors locked) that moves the controlled handle twist by more
/// than this per unit rate (dimensionless: v rows over the length scale) makes the configuration
/// a parallel singularity ([`crate::device::DeviceData::passive_handle_motion`]).
pub const PARALLEL_TOLERANCE: f64 = 1e-3;

/// The loop counts as closed when every arm's view of the handle frame is within this of arm
/// 0's (rad, and m; max norm of [`Se3::difference`](crate::lie::Se3::difference)). Past it,
/// velocity and static quantities (which assume closure) describe no physical configuration:
/// the CLI and Python warn (`hd2.OpenLoopWarning`), the sensitivity refuses.
pub const CLOSURE_TOLERANCE: f64 = 1e-9;

/// Singular values (descending), all dimensionless: `v` rows divided by the length scale.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SingularValues {
    /// Of `J_a` (the paper's first test).
    pub active: Vec<f64>,
    /// Of `J_p` (the paper's second test).
    pub passive: Vec<f64>,
    /// Of `S` (the paper's third test; never adds information: `rank S ≤ min(rank J_a, rank J_p)`).
    pub passive_rate_map: Vec<f64>,
    /// Of the controlled device Jacobian `D = B_cᵀ W J_T N` (the physical measure).
    pub device: Vec<f64>,
    /// Of each arm's own 6 × n Jacobian in `{W}` (serial measure).
    pub arms: Vec<Vec<f64>>,
}

/// Mobility by rank (Grübler's count is only an upper bound).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Mobility {
    /// Total joints of all arms.
    pub joints: usize,
    /// `6 (N − 1)`.
    pub loop_equations: usize,
    /// Rank of the full loop Jacobian `[J_a, J_p]` (no elimination).
    pub rank: usize,
    /// `joints − rank`: dimension of the motion of the closed chain.
    pub mobility: usize,
    /// Passive motions with the motors locked (`dim null J_p` before elimination).
    pub idle: usize,
    /// `mobility − idle`: handle DOF the motors control.
    pub controlled: usize,
    /// Number of active joints.
    pub active: usize,
    /// `active − controlled`: actuation redundancy.
    pub redundancy: usize,
}

/// The conditioning of one configuration, as [`Analysis`] reports it (`condition`,
/// `manipulability`, the extreme device singular values, `classification`), computed without
/// allocation ([`Servo::conditioning`](super::Servo::conditioning)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Conditioning {
    /// Smallest singular value of the scaled controlled device Jacobian `D` (dimensionless;
    /// 0 when a controlled direction is lost).
    pub sigma_min: f64,
    /// Largest singular value of `D`.
    pub sigma_max: f64,
    /// `σ_max / σ_min` (∞ at a serial or parallel singularity).
    pub condition: f64,
    /// Product of the singular values of `D` (0 when singular).
    pub manipulability: f64,
    /// The configuration's class.
    pub classification: Classification,
}

/// Preallocated memory for [`Conditioning`]: one matrix and the singular values.
#[derive(Clone, Debug)]
pub(crate) struct ConditioningWork {
    matrix: DMatrix<f64>,
    sv: Vec<f64>,
}

impl ConditioningWork {
    /// Room for any configuration of `model` (`D` has at most 6 rows and `n_active` columns).
    pub(crate) fn new(model: &DeviceModel) -> Self {
        let side = model.active_joints().len().max(6);
        Self {
            matrix: DMatrix::zeros(side, 6),
            sv: vec![0.0; side],
        }
    }
}

/// Everything the device analysis reports at one configuration.
///
/// It serialises (serde) to the one key list that `hd2 analyze --json`, Python's
/// `Analysis.to_dict()` and every other writer share: `device`, `arms` (per arm `name`, `q`,
/// `tip_pose` 4 × 4, `jacobian` 6 × n), `active_names`, `passive_names`, every matrix below as
/// a list of rows, `singular_values`, `condition` (`null` in JSON when infinite),
/// `manipulability`, `classification`, `serial_arms`, `dependent_twists` (`first`, `second` as
/// `arm.joint` labels, `sign`, `eliminated`), `closure_residual` and `mobility`.
#[derive(Clone, Debug)]
pub struct Analysis {
    /// The device's name.
    pub device: String,
    /// Per arm, its name.
    pub arm_names: Vec<String>,
    /// Per arm, per joint: the `arm.joint` label.
    pub joint_labels: Vec<Vec<String>>,
    /// Active joint labels, in active order.
    pub active_names: Vec<String>,
    /// Kept passive joint labels, in passive order.
    pub passive_names: Vec<String>,
    /// Per-arm joint vectors.
    pub q: Vec<Vec<f64>>,
    /// Per arm: `world_from_tip`.
    pub tip_poses: Vec<Se3>,
    /// Per arm: its 6 × n twist Jacobian in `{W}`.
    pub arm_jacobians: Vec<DMatrix<f64>>,
    /// `J_p` (Eq. 16).
    pub passive_jacobian: DMatrix<f64>,
    /// `J_a` (Eq. 16).
    pub active_jacobian: DMatrix<f64>,
    /// `S = J_p⁺ J_a`: the update's pivoted-QR least-squares solution where `J_p` has full
    /// column rank (unique), the SVD minimum-norm one where it is rank-deficient.
    pub passive_rate_map: DMatrix<f64>,
    /// Internal wrenches `n_i` as columns (unit norm).
    pub internal_wrench: DMatrix<f64>,
    /// Compatibility rows `c_i = n_iᵀ J_a`.
    pub compatibility: DMatrix<f64>,
    /// Orthonormal basis `N` of admissible active rates (columns).
    pub admissible_basis: DMatrix<f64>,
    /// `J_T` through arm 0 (Eq. 21).
    pub system_jacobian: DMatrix<f64>,
    /// `J_T` through the last arm.
    pub system_jacobian_b: DMatrix<f64>,
    /// `J_T N`.
    pub device_jacobian: DMatrix<f64>,
    /// `J_ω`: rows 1–3 of `J_T N` (Eq. 22), handle angular velocity per admissible rate.
    pub omega_jacobian: DMatrix<f64>,
    /// `J_v`: rows 4–6 of `J_T N` (Eq. 22), handle-point velocity per admissible rate.
    pub velocity_jacobian: DMatrix<f64>,
    /// Orthonormal basis of controlled twist directions (columns).
    pub controlled_basis: DMatrix<f64>,
    /// Singular values of every matrix above that the tests use.
    pub singular_values: SingularValues,
    /// `σ_max / σ_min` of the controlled device Jacobian (∞ when singular).
    pub condition: f64,
    /// Product of the device singular values (Yoshikawa's manipulability, dimensionless).
    pub manipulability: f64,
    /// The configuration's class.
    pub classification: Classification,
    /// Arms whose own 6 × n Jacobian is singular here (reported for information: an arm's
    /// wrist can be singular while the device is only in an idle configuration).
    pub serial_arms: Vec<usize>,
    /// Every pair of passive twists of different arms that coincide here (equal or opposite),
    /// the structural ones included.
    pub dependent_twists: Vec<DependentTwist>,
    /// Max over arms of `‖[log(R_k R_0ᵀ); p_k − p_0]‖_∞` (rad, m).
    pub closure_residual: f64,
    /// Mobility by rank.
    pub mobility: Mobility,
}

fn scale_rows(m: &DMatrix<f64>, l: f64) -> DMatrix<f64> {
    let mut out = m.clone();
    for r in 0..out.nrows() {
        if r % 6 >= 3 {
            out.row_mut(r).scale_mut(1.0 / l);
        }
    }
    out
}

/// Singular values of `m`, descending (nalgebra's SVD; empty for an empty matrix).
pub(crate) fn singular_values(m: &DMatrix<f64>) -> Vec<f64> {
    if m.nrows() == 0 || m.ncols() == 0 {
        return Vec::new();
    }
    let mut s: Vec<f64> = m
        .clone()
        .svd(false, false)
        .singular_values
        .iter()
        .copied()
        .collect();
    s.sort_by(|a, b| b.total_cmp(a));
    s
}

impl DeviceModel {
    /// Full analysis at the concatenated joint vector `q` (see [`Analysis`]).
    pub fn analyze(&self, q: &[f64]) -> Result<Analysis> {
        self.analyze_with(&mut DeviceData::new(self), q)
    }

    /// [`DeviceModel::analyze`] in a caller's preallocated data (checked against the model);
    /// the report itself still allocates its matrices.
    pub fn analyze_with(&self, data: &mut DeviceData, q: &[f64]) -> Result<Analysis> {
        update(self, data, q)?;
        for k in 1..self.arms.len() {
            compute_system_jacobian(self, data, k)?;
        }
        let l = self.length_scale;
        let nk = self.arms.len();
        let (ja, jp) = (data.ja.clone(), data.jp.clone());
        let s_map = self.reported_rate_map(data);
        let device = data.device_jacobian().into_owned();
        let controlled_basis = data.controlled_basis().into_owned();
        let mob = self.mobility_by_rank(data);
        // Scaled controlled device Jacobian D (n_controlled × n_admissible), its min(rows,
        // cols) singular values, so a lost controlled direction shows as a zero. And the one
        // controlled-rank rule: fewer admissible rates than the device's generic controlled
        // count (a passive rank loss that takes a compatibility row with it, e.g. a U-joint
        // locked with the forearm along the handle) is a lost direction too, shown as zeros up
        // to that count (the mobility by rank and an independent null-space count agree).
        let mut dev_sv = self.device_singular_values(data);
        let (nc, nd) = (controlled_basis.ncols(), device.ncols());
        dev_sv.resize(nc.min(nd).max(self.controlled_expected(nc)), 0.0);
        let arm_jacobians: Vec<DMatrix<f64>> = (0..nk)
            .map(|k| DMatrix::from_column_slice(6, self.arms[k].arm.dof(), data.jw[k].as_slice()))
            .collect();
        let arm_sv: Vec<Vec<f64>> = arm_jacobians
            .iter()
            .map(|j| singular_values(&scale_rows(j, l)))
            .collect();
        let (dmax, dmin) = (
            dev_sv.first().copied().unwrap_or(0.0),
            dev_sv.last().copied().unwrap_or(0.0),
        );
        let passive = self.passive_motion(data);
        let classification = classify(passive, self.direction_lost(&dev_sv));
        // A singular configuration's conditioning is infinite, whatever D's singular values
        // (at a parallel singularity D is finite but the handle moves with the motors held).
        let singular = matches!(
            classification,
            Classification::Parallel | Classification::Serial
        );
        let condition = if dmin > 0.0 && !singular {
            dmax / dmin
        } else {
            f64::INFINITY
        };
        let manipulability = if singular {
            0.0
        } else {
            dev_sv.iter().product()
        };
        // Serial arms: an arm whose own Jacobian loses rank (relative to its largest σ).
        let serial_arms: Vec<usize> = arm_sv
            .iter()
            .enumerate()
            .filter(|(k, s)| {
                let full = s.len().min(self.arms[*k].arm.dof()).min(6);
                columns_deficient(&s[..full], full)
            })
            .map(|(k, _)| k)
            .collect();
        let sv = SingularValues {
            active: singular_values(&scale_rows(&ja, l)),
            passive: singular_values(&scale_rows(&jp, l)),
            passive_rate_map: singular_values(&s_map),
            device: dev_sv,
            arms: arm_sv,
        };
        Ok(Analysis {
            device: self.name.clone(),
            arm_names: self.arms.iter().map(|a| a.arm.name().to_string()).collect(),
            joint_labels: self.joint_labels(),
            active_names: self.active_names(),
            passive_names: self.passive_names(),
            q: self.split_q(q)?,
            tip_poses: (0..nk)
                .map(|k| self.arms[k].base * *data.arms[k].tip())
                .collect(),
            arm_jacobians,
            passive_jacobian: jp,
            active_jacobian: ja,
            passive_rate_map: s_map,
            internal_wrench: data.internal_wrenches().into_owned(),
            compatibility: data.compatibilities().into_owned(),
            admissible_basis: data.admissible_basis().into_owned(),
            system_jacobian: data.jt[0].clone(),
            system_jacobian_b: data.jt[nk - 1].clone(),
            omega_jacobian: device.rows(0, 3).into_owned(),
            velocity_jacobian: device.rows(3, 3).into_owned(),
            device_jacobian: device,
            controlled_basis,
            singular_values: sv,
            condition,
            manipulability,
            classification,
            serial_arms,
            dependent_twists: self.dependent_twists_at(data),
            closure_residual: data.closure_residual(),
            mobility: mob,
        })
    }

    /// `S` as reported: with `J_p` of full column rank the least-squares solution is unique
    /// and the update's pivoted-QR one is the accurate one (an SVD pseudo-inverse of the
    /// unscaled `J_p` was measured 1e-7 off at some poses); at a rank loss, the minimum-norm
    /// one by SVD.
    fn reported_rate_map(&self, data: &DeviceData) -> DMatrix<f64> {
        let (ja, jp) = (&data.ja, &data.jp);
        if data.jp_qr.rank == jp.ncols() {
            return data.s.clone();
        }
        let svd = jp.clone().svd(true, true);
        let smax = svd.singular_values.iter().copied().fold(0.0, f64::max);
        let pinv = svd
            .pseudo_inverse(1e-10 * smax.max(f64::MIN_POSITIVE))
            .unwrap_or_else(|_| DMatrix::zeros(jp.ncols(), jp.nrows()));
        &pinv * ja
    }

    /// The controlled directions a regular configuration has, at most `nc` (the structural
    /// controlled rows): the generic count from home, or 0 (no check) without a home.
    pub(crate) fn controlled_expected(&self, nc: usize) -> usize {
        self.generic_controlled.unwrap_or(0).min(nc)
    }

    /// Mobility by rank of the loop equations, from the update's own rank decisions (the one
    /// [`RANK_TOLERANCE`] rule): with `n` spanning the left null space of `J_p`,
    /// `rank [J_a, J_p] = rank J_p + rank (nᵀ J_a)` exactly, and an eliminated dependent twist is
    /// a copy of a kept column (it adds no rank, one idle motion). So the counts agree with the
    /// statics and the classification at every configuration; `controlled` is the number of
    /// admissible motor rates.
    pub(crate) fn mobility_by_rank(&self, data: &DeviceData) -> Mobility {
        let eliminated = self.dependent.iter().filter(|d| d.eliminated).count();
        let np = data.passive_jacobian().ncols();
        let rank = data.passive_rank() + data.compatibility_rank();
        let joints = self.joint_count();
        let mobility = joints - rank;
        let idle = eliminated + np - data.passive_rank();
        let controlled = mobility.saturating_sub(idle);
        Mobility {
            joints,
            loop_equations: self.loop_equations(),
            rank,
            mobility,
            idle,
            controlled,
            active: self.active.len(),
            redundancy: self.active.len().saturating_sub(controlled),
        }
    }

    /// What the passives can do with the motors locked: move the controlled handle, or nearly
    /// ([`DeviceData::parallel_singular`]: the statics' own decision, so a configuration the
    /// classifier calls parallel is one the statics refuse); else nothing (`J_p` of full column
    /// rank by the update's [`RANK_TOLERANCE`] rule), or only idle motion.
    fn passive_motion(&self, data: &DeviceData) -> PassiveMotion {
        if data.parallel_singular() {
            PassiveMotion::MovesHandle
        } else if data.passive_rank() == data.passive_jacobian().ncols() {
            PassiveMotion::None
        } else {
            PassiveMotion::Idle
        }
    }

    /// The singular values (descending, dimensionless: v rows over the length scale) of the
    /// controlled device Jacobian `D = B_cᵀ J_T N` of `data`.
    pub(crate) fn device_singular_values(&self, data: &DeviceData) -> Vec<f64> {
        let d = data.controlled_basis().transpose()
            * scale_rows(&data.device_jacobian().into_owned(), self.length_scale);
        singular_values(&d)
    }

    /// [`DeviceModel::analyze`]'s `condition`, `manipulability`, device σ's and
    /// `classification` at `data`'s last update, with no allocation (one-sided Jacobi on the
    /// scaled `D = B_cᵀ diag(1, 1/l) J_T N` in `work`): what a controller reads each cycle
    /// ([`Servo::conditioning`](super::Servo::conditioning)). The same rules as `analyze`:
    /// fewer admissible rates than the generic controlled count is a lost direction (σ_min = 0),
    /// and a singular class has condition ∞ and manipulability 0.
    pub(crate) fn conditioning_with(
        &self,
        data: &DeviceData,
        work: &mut ConditioningWork,
    ) -> Conditioning {
        let l = self.length_scale;
        let (b, jtn) = (data.controlled_basis(), data.device_jacobian());
        let (nc, nd) = (b.ncols(), jtn.ncols());
        let scale = |r: usize| if r % 6 >= 3 { 1.0 / l } else { 1.0 };
        let tall = nd <= nc;
        let (m, n) = if tall { (nc, nd) } else { (nd, nc) };
        for c in 0..n {
            for r in 0..m {
                let (i, j) = if tall { (r, c) } else { (c, r) };
                work.matrix[(r, c)] = (0..6).map(|k| b[(k, i)] * jtn[(k, j)] * scale(k)).sum();
            }
        }
        let sv = &mut work.sv;
        if n > 0 {
            crate::linalg::singular_values_jacobi(&mut work.matrix, m, n, sv);
        }
        let len = n.max(self.controlled_expected(nc));
        sv[n..len].fill(0.0);
        let sv = &sv[..len];
        let (dmax, dmin) = (
            sv.first().copied().unwrap_or(0.0),
            sv.last().copied().unwrap_or(0.0),
        );
        let classification = classify(self.passive_motion(data), self.direction_lost(sv));
        let singular = matches!(
            classification,
            Classification::Parallel | Classification::Serial
        );
        Conditioning {
            sigma_min: dmin,
            sigma_max: dmax,
            condition: if dmin > 0.0 && !singular {
                dmax / dmin
            } else {
                f64::INFINITY
            },
            manipulability: if singular { 0.0 } else { sv.iter().product() },
            classification,
        }
    }

    /// The one rule for a lost controlled direction (class serial), against the device's scale.
    pub(crate) fn direction_lost(&self, sv: &[f64]) -> bool {
        direction_lost(sv, self.generic_sigma_max.unwrap_or(1.0))
    }

    /// Every pair of passive twists of different arms that coincide at the data's
    /// configuration (equal or opposite), the structural ones included.
    fn dependent_twists_at(&self, data: &DeviceData) -> Vec<DependentTwist> {
        let nk = self.arms.len();
        let mut dependent = Vec::new();
        for ka in 0..nk {
            for kb in ka + 1..nk {
                let (arm_a, arm_b) = (&self.arms[ka].arm, &self.arms[kb].arm);
                for (ja_i, jna) in (0..arm_a.dof()).map(|c| (c, arm_a.coordinate_joint(c))) {
                    for (jb_i, jnb) in (0..arm_b.dof()).map(|c| (c, arm_b.coordinate_joint(c))) {
                        if jna.active || jnb.active {
                            continue;
                        }
                        let (a, b) = (data.jw[ka].column(ja_i), data.jw[kb].column(jb_i));
                        let tol = 1e-9 * (1.0 + a.amax());
                        let sign = if (a - b).amax() < tol {
                            1.0
                        } else if (a + b).amax() < tol {
                            -1.0
                        } else {
                            continue;
                        };
                        let eliminated = self
                            .dependent
                            .iter()
                            .any(|d| d.eliminated && d.second_arm == kb && d.second_joint == jb_i);
                        dependent.push(DependentTwist {
                            first_arm: ka,
                            first_joint: ja_i,
                            second_arm: kb,
                            second_joint: jb_i,
                            sign,
                            eliminated,
                        });
                    }
                }
            }
        }
        dependent
    }
}

/// The serialised form of [`Analysis`] (see its docs for the key list).
#[derive(serde::Serialize)]
struct AnalysisWire<'a> {
    device: &'a str,
    arms: Vec<ArmWire<'a>>,
    active_names: &'a [String],
    passive_names: &'a [String],
    passive_jacobian: Rows<'a>,
    active_jacobian: Rows<'a>,
    passive_rate_map: Rows<'a>,
    internal_wrench: Rows<'a>,
    compatibility: Rows<'a>,
    admissible_basis: Rows<'a>,
    system_jacobian: Rows<'a>,
    system_jacobian_b: Rows<'a>,
    device_jacobian: Rows<'a>,
    omega_jacobian: Rows<'a>,
    velocity_jacobian: Rows<'a>,
    controlled_basis: Rows<'a>,
    singular_values: &'a SingularValues,
    condition: f64,
    manipulability: f64,
    classification: Classification,
    serial_arms: &'a [usize],
    dependent_twists: Vec<NamedTwist>,
    closure_residual: f64,
    mobility: Mobility,
}

#[derive(serde::Serialize)]
struct ArmWire<'a> {
    name: &'a str,
    q: &'a [f64],
    tip_pose: Pose<'a>,
    jacobian: Rows<'a>,
}

impl serde::Serialize for Analysis {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let arms = (0..self.arm_names.len())
            .map(|k| ArmWire {
                name: &self.arm_names[k],
                q: &self.q[k],
                tip_pose: Pose(&self.tip_poses[k]),
                jacobian: Rows(&self.arm_jacobians[k]),
            })
            .collect();
        let dependent_twists = self
            .dependent_twists
            .iter()
            .map(|d| NamedTwist::new(d, &self.joint_labels))
            .collect();
        AnalysisWire {
            device: &self.device,
            arms,
            active_names: &self.active_names,
            passive_names: &self.passive_names,
            passive_jacobian: Rows(&self.passive_jacobian),
            active_jacobian: Rows(&self.active_jacobian),
            passive_rate_map: Rows(&self.passive_rate_map),
            internal_wrench: Rows(&self.internal_wrench),
            compatibility: Rows(&self.compatibility),
            admissible_basis: Rows(&self.admissible_basis),
            system_jacobian: Rows(&self.system_jacobian),
            system_jacobian_b: Rows(&self.system_jacobian_b),
            device_jacobian: Rows(&self.device_jacobian),
            omega_jacobian: Rows(&self.omega_jacobian),
            velocity_jacobian: Rows(&self.velocity_jacobian),
            controlled_basis: Rows(&self.controlled_basis),
            singular_values: &self.singular_values,
            condition: self.condition,
            manipulability: self.manipulability,
            classification: self.classification,
            serial_arms: &self.serial_arms,
            dependent_twists,
            closure_residual: self.closure_residual,
            mobility: self.mobility,
        }
        .serialize(s)
    }
}

/// What `hd2 info` reports and Python's `Device.info()` returns: the model's names, orders,
/// structural dependent twists and assumptions, and the home analysis's mobility.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct DeviceInfo {
    /// The device's name.
    pub name: String,
    /// The arms' names.
    pub arms: Vec<String>,
    /// Length scale (m) of the dimensionless singular values.
    pub length_scale: f64,
    /// Active joint labels, in active order.
    pub active_names: Vec<String>,
    /// Kept passive joint labels, in passive order.
    pub passive_names: Vec<String>,
    /// The structural dependent twists (equal or opposite at every configuration).
    pub dependent_twists: Vec<NamedTwist>,
    /// The model's stated assumptions.
    pub notes: Vec<String>,
    /// Per-arm home configuration, if the model has one.
    pub home: Option<Vec<Vec<f64>>>,
    /// Mobility by rank at home, if there is a home.
    pub mobility: Option<Mobility>,
    /// What the device controls at home ([`Task::describe`](super::Task::describe)), if there
    /// is a home: "position and 2 rotations (5 directions)" for the HD².
    pub task: Option<String>,
}

impl DeviceModel {
    /// The model's [`DeviceInfo`] (analyses the home configuration for the mobility).
    pub fn info(&self) -> Result<DeviceInfo> {
        let labels = self.joint_labels();
        let (home, mobility) = match self.home() {
            Some(h) => (Some(self.split_q(h)?), Some(self.analyze(h)?.mobility)),
            None => (None, None),
        };
        Ok(DeviceInfo {
            name: self.name.clone(),
            arms: self.arms.iter().map(|a| a.arm.name().to_string()).collect(),
            length_scale: self.length_scale,
            active_names: self.active_names(),
            passive_names: self.passive_names(),
            dependent_twists: self
                .dependent
                .iter()
                .map(|d| NamedTwist::new(d, &labels))
                .collect(),
            notes: self.notes.clone(),
            home,
            mobility,
            task: self.task.map(|t| t.describe()),
        })
    }
}
