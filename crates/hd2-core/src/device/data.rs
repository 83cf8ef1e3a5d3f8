//! The device's preallocated data (as Pinocchio's `Data`): named, documented buffers that
//! [`update`](super::update) fills, their accessors, the check against the model, and the
//! elimination's choice of floated actives.

use nalgebra::{DMatrix, Matrix6xX};

use super::model::DeviceModel;
use crate::arm::ArmData;
use crate::error::{Error, Result};
use crate::lie::Se3;
use crate::linalg::{PivotedQr, RANK_TOL};

/// Preallocated working memory for one [`DeviceModel`]; [`update`](super::update) fills it. Accessors
/// document the layout of each matrix (rows and columns in the [orders](super#model-frames-and-orders)).
#[derive(Clone, Debug)]
pub struct DeviceData {
    /// The model's generic controlled count (0 without a home): the statics refuse below it.
    pub(super) generic_controlled: usize,
    /// The model's motor-to-handle gain at home (`‖D‖_F`; 0: no home, no gain check).
    pub(super) generic_gain: f64,
    /// Per arm: joint frames and tip pose in its base (serial FK data).
    pub(super) arms: Vec<ArmData>,
    /// Per arm: its view `H_k` of the handle frame, world.
    pub(super) handles: Vec<Se3>,
    /// Per arm: its 6 × n_k twist Jacobian in `{W}`.
    pub(super) jw: Vec<Matrix6xX<f64>>,
    /// `J_a` (Eq. 16), 6(N−1) × n_active.
    pub(super) ja: DMatrix<f64>,
    /// `J_p` (Eq. 16), 6(N−1) × n_passive.
    pub(super) jp: DMatrix<f64>,
    /// Pivoted Householder QR of `J_p`; its rank is the numerical rank of `J_p`.
    pub(super) jp_qr: PivotedQr,
    /// The QR's full `Q` (6(N−1) × 6(N−1)); columns past the rank of `J_p` are the internal wrenches.
    pub(super) q_loop: DMatrix<f64>,
    /// `Qᵀ J_a`; rows past the rank of `J_p` are the compatibility rows.
    pub(super) qt_ja: DMatrix<f64>,
    /// `S = J_p⁺ J_a` (Eq. 18 as a left inverse), n_passive × n_active.
    pub(super) s: DMatrix<f64>,
    /// Pivoted QR of `Cᵀ` (the compatibility rows as columns); its rank is the rank of `C`.
    pub(super) ct_qr: PivotedQr,
    /// Full `Q` of `Cᵀ`'s QR (n_active × n_active); columns past the rank of `C` are `N`.
    pub(super) q_active: DMatrix<f64>,
    /// Per arm: `J_t` (Eq. 21) through that arm, 6 × n_active.
    pub(super) jt: Vec<DMatrix<f64>>,
    /// `J_T N` through arm 0 (first `admissible_dim` columns used).
    pub(super) jtn: DMatrix<f64>,
    /// Pivoted QR of the idle twists (the dependent joints' columns); its rank is the number of
    /// independent idle twists.
    pub(super) idle_qr: PivotedQr,
    /// Full 6 × 6 `Q` of the idle QR; columns past the idle rank are the controlled basis `B_c`.
    pub(super) q_out: DMatrix<f64>,
    /// `D = B_cᵀ J_T N` (n_controlled × admissible_dim used).
    pub(super) d: DMatrix<f64>,
    /// Pivoted QR of `Dᵀ` for the statics.
    pub(super) d_qr: PivotedQr,
    /// Statics right-hand side and solution columns.
    pub(super) rhs: DMatrix<f64>,
    /// See `rhs`.
    pub(super) sol: DMatrix<f64>,
    /// Statics work column (n_active).
    pub(super) tau_buf: DMatrix<f64>,
    /// `true` after a successful [`update`](super::update); the statics refuse stale data.
    pub(super) valid: bool,
    /// The floated actives chosen by [`DeviceData::choose_floated`] or
    /// [`DeviceData::choose_coupled`] (capacity: every active), and how many.
    pub(super) floated: Vec<usize>,
    /// See `floated`.
    pub(super) n_floated: usize,
    /// Newton buffers of assembly: the step matrix (6(N−1) × (n_passive + n_active) at most)
    /// and its pivoted QR, the error and the step.
    pub(super) newton: PivotedQr,
    /// See `newton`.
    pub(super) newton_e: DMatrix<f64>,
    /// See `newton`.
    pub(super) newton_x: DMatrix<f64>,
    /// Assembly's floated-active columns and right-hand side after `Qᵀ` of `J_p`'s QR
    /// (6(N−1) × (n_active + 1)).
    pub(super) newton_b: DMatrix<f64>,
    /// The QR of the (weighted) compatibility rows' transpose, `n_active × 6(N−1)` at most: the
    /// minimum-norm share of the readings' inconsistency.
    pub(super) newton_c: PivotedQr,
    /// The floated actives' readings (their values at the start of the closure), their
    /// weights, their moves so far, then work entries (4 × n_active + 6(N−1) in all).
    pub(super) newton_t: Vec<f64>,
    /// A step in the rates of every joint (concatenated), for the group update of spherical
    /// joints (empty for a device without one).
    pub(super) newton_dv: Vec<f64>,
    /// Every joint's gravity torque (n_joints), for the device's gravity compensation.
    pub(super) gravity_q: Vec<f64>,
    /// Assembly's start, kept for its retry from the passives alone (n_joints).
    pub(super) retry_q: Vec<f64>,
    /// A null direction of `J_p` in the QR's column order (n_passive), see `passive_motion`.
    pub(super) null_x: Vec<f64>,
    /// How far the passives move the handle with the motors locked (0 when `J_p` has full
    /// column rank): see [`DeviceData::passive_handle_motion`].
    pub(super) passive_motion: f64,
}

impl DeviceData {
    /// Allocates every buffer [`update`](super::update) and the statics need for `model`.
    #[must_use]
    pub fn new(model: &DeviceModel) -> Self {
        let m = model.loop_equations();
        let na = model.active.len();
        let np = model.passive.len();
        let ne = model
            .dependent
            .iter()
            .filter(|d| d.eliminated)
            .count()
            .max(1);
        Self {
            generic_controlled: model.generic_controlled.unwrap_or(0),
            generic_gain: model.generic_gain.unwrap_or(0.0),
            arms: model.arms.iter().map(|a| ArmData::new(&a.arm)).collect(),
            handles: vec![Se3::identity(); model.arms.len()],
            jw: model
                .arms
                .iter()
                .map(|a| Matrix6xX::zeros(a.arm.dof()))
                .collect(),
            ja: DMatrix::zeros(m, na),
            jp: DMatrix::zeros(m, np),
            jp_qr: PivotedQr::new(m, np),
            q_loop: DMatrix::zeros(m, m),
            qt_ja: DMatrix::zeros(m, na),
            s: DMatrix::zeros(np, na),
            ct_qr: PivotedQr::new(na, m),
            q_active: DMatrix::zeros(na, na),
            jt: model.arms.iter().map(|_| DMatrix::zeros(6, na)).collect(),
            jtn: DMatrix::zeros(6, na),
            // Room for a point task's ignored directions too (up to 6).
            idle_qr: PivotedQr::with_room(6, ne.max(6), ne.max(6), ne.max(6)),
            q_out: DMatrix::zeros(6, 6),
            d: DMatrix::zeros(6, na),
            d_qr: PivotedQr::with_room(na, 6, na.clamp(1, 6), 6),
            rhs: DMatrix::zeros(na.max(6).max(m), 1),
            sol: DMatrix::zeros(na.max(6).max(m), 1),
            tau_buf: DMatrix::zeros(na, 1),
            valid: false,
            floated: vec![0; na.max(m)],
            n_floated: 0,
            newton: PivotedQr::new(m, np + na),
            newton_e: DMatrix::zeros(m, 1),
            newton_x: DMatrix::zeros(np + na, 1),
            newton_b: DMatrix::zeros(m, na + 1),
            newton_c: PivotedQr::new(na, m),
            newton_t: vec![0.0; 4 * na + m],
            newton_dv: vec![
                0.0;
                if model.has_spherical {
                    model.joint_count()
                } else {
                    0
                }
            ],
            retry_q: vec![0.0; model.joint_count()],
            gravity_q: vec![0.0; model.joint_count()],
            null_x: vec![0.0; np.max(1)],
            passive_motion: 0.0,
        }
    }

    /// Checks that this data was made for `model` (as Pinocchio's `checkData`): one arm data of
    /// each arm's size, and loop matrices of the model's loop, active and passive counts. Every
    /// algorithm that takes a caller's data runs this first.
    pub fn check(&self, model: &DeviceModel) -> Result<()> {
        let arms_fit = self.arms.len() == model.arms().len()
            && self
                .jw
                .iter()
                .zip(model.arms())
                .all(|(j, a)| j.ncols() == a.arm.dof());
        let loops_fit = self.ja.nrows() == model.loop_equations()
            && self.ja.ncols() == model.active_joints().len()
            && self.jp.ncols() == model.passive_joints().len();
        if arms_fit && loops_fit {
            Ok(())
        } else {
            Err(Error::InvalidArgument {
                reason: format!(
                    "device data was made for another model than '{}' (make it with DeviceData::new)",
                    model.name()
                ),
            })
        }
    }

    /// Chooses the actives that float to make given actives compatible (assembly, design
    /// sensitivities): for each compatibility row in turn, the active most coupled to it
    /// (largest `|c_g|`; near-ties within 1e-4 relative go to the lower index, so the choice is
    /// stable on symmetric devices) among those not chosen yet, when that coupling exceeds the
    /// rank tolerance times `max |J_a|`. One per internal wrench at most, with no other cap.
    /// Reads the QR of the last update's head; allocation-free. See
    /// [`DeviceData::floated_actives`].
    pub fn choose_floated(&mut self) -> &[usize] {
        let ja_scale = crate::linalg::abs_max(self.ja.as_slice());
        self.n_floated = 0;
        for i in 0..self.internal_wrench_count() {
            let row = self.jp_qr.rank + i;
            let mut best: Option<(usize, f64)> = None;
            for g in 0..self.ja.ncols() {
                if self.floated[..self.n_floated].contains(&g) {
                    continue;
                }
                let v = self.qt_ja[(row, g)].abs();
                if best.is_none_or(|(_, b)| v > b * (1.0 + 1e-4)) {
                    best = Some((g, v));
                }
            }
            if let Some((g, v)) = best
                && v > RANK_TOL * ja_scale
                && self.n_floated < self.floated.len()
            {
                self.floated[self.n_floated] = g;
                self.n_floated += 1;
            }
        }
        self.floated_actives()
    }

    /// Chooses the actives that share the readings' inconsistency in assembly and the servo:
    /// every active coupled to a compatibility row (some `|c_g|` above the rank tolerance
    /// times `max |J_a|`), the most coupled one first (the first of
    /// [`DeviceData::choose_floated`]), then the others in active order. The closure moves
    /// them by the smallest (weighted) change that makes the readings compatible, so which
    /// motor "floats" is no longer a choice that can depend on the path. Reads the QR of the
    /// last update's head; allocation-free.
    pub fn choose_coupled(&mut self) -> &[usize] {
        let ja_scale = crate::linalg::abs_max(self.ja.as_slice());
        let first = self.choose_floated().first().copied();
        let rows = self.jp_qr.rank..self.ja.nrows();
        self.n_floated = usize::from(first.is_some());
        for g in 0..self.ja.ncols() {
            if Some(g) == first {
                continue;
            }
            let coupling = rows
                .clone()
                .fold(0.0f64, |a, r| a.max(self.qt_ja[(r, g)].abs()));
            if coupling > RANK_TOL * ja_scale {
                self.floated[self.n_floated] = g;
                self.n_floated += 1;
            }
        }
        self.floated_actives()
    }

    /// The floated actives (indices in active order) of the last
    /// [`DeviceData::choose_floated`] or [`DeviceData::choose_coupled`].
    #[must_use]
    pub fn floated_actives(&self) -> &[usize] {
        &self.floated[..self.n_floated]
    }

    /// Arm `k`'s view of the handle frame `H_k` in the world.
    ///
    /// # Panics
    /// When `k` is not an arm index (an index, like a slice's; see
    /// [`DeviceModel::arm`](super::DeviceModel::arm) to check one).
    #[must_use]
    pub fn handle_pose(&self, k: usize) -> &Se3 {
        &self.handles[k]
    }

    /// Max over arms `k ≥ 1` of `‖[log(R_k R_0ᵀ); p_k − p_0]‖_∞` (rad, m): how far the loop is
    /// from closed at the last update.
    #[must_use]
    pub fn closure_residual(&self) -> f64 {
        (1..self.handles.len())
            .map(|k| self.handles[0].difference(&self.handles[k]).amax())
            .fold(0.0, f64::max)
    }

    /// Arm `k`'s serial data (joint frames in its base, tip pose in its base).
    ///
    /// # Panics
    /// When `k` is not an arm index (an index, like a slice's; see
    /// [`DeviceModel::arm`](super::DeviceModel::arm) to check one).
    #[must_use]
    pub fn arm_data(&self, k: usize) -> &ArmData {
        &self.arms[k]
    }

    /// Arm `k`'s twist Jacobian in `{W}` (6 × n_k, `[ω; v]`, `v` of the body point at
    /// `{W}`'s origin).
    ///
    /// # Panics
    /// When `k` is not an arm index (an index, like a slice's; see
    /// [`DeviceModel::arm`](super::DeviceModel::arm) to check one).
    #[must_use]
    pub fn arm_jacobian(&self, k: usize) -> &Matrix6xX<f64> {
        &self.jw[k]
    }

    /// `J_a = [J_a^0, −J_a^k]` (Eq. 16): 6(N−1) × n_active.
    #[must_use]
    pub fn active_jacobian(&self) -> &DMatrix<f64> {
        &self.ja
    }

    /// `J_p = [−J_p^0, J_p^k]` without eliminated joints (Eq. 16): 6(N−1) × n_passive.
    #[must_use]
    pub fn passive_jacobian(&self) -> &DMatrix<f64> {
        &self.jp
    }

    /// Numerical rank of `J_p`.
    #[must_use]
    pub fn passive_rank(&self) -> usize {
        self.jp_qr.rank
    }

    /// Rank of the compatibility rows `C = nᵀ J_a` (the update's pivoted QR, [`RANK_TOLERANCE`](super::RANK_TOLERANCE) times
    /// the size of `J_a`): the admissible rates are `n_active −` this.
    #[must_use]
    pub fn compatibility_rank(&self) -> usize {
        self.ct_qr.rank
    }

    /// How far the passive joints can move the handle with the motors locked: over the null
    /// directions `z` of `J_p` (the pivoted QR's columns past its rank, `z = P [−R₁₁⁻¹ R₁₂ e_j; e_j]`),
    /// the largest controlled component of arm 0's handle twist `Σ J_p^A z` (v rows over the length
    /// scale) per unit `|z|`. Zero when `J_p` has full column rank ([`DeviceData::passive_rank`]).
    /// Above [`PARALLEL_TOLERANCE`](super::PARALLEL_TOLERANCE) the configuration is a parallel
    /// singularity: the handle can move with the motors held, so no torque holds it, and the
    /// statics refuse.
    #[must_use]
    pub fn passive_handle_motion(&self) -> f64 {
        self.passive_motion
    }

    /// The motor-to-handle gain of the last update: `‖D‖_F`, the Frobenius norm of the
    /// controlled device Jacobian (`σ_max ≤ ‖D‖_F ≤ √rank · σ_max`).
    #[must_use]
    pub fn device_gain(&self) -> f64 {
        let (nc, nd) = (6 - self.idle_qr.rank, self.admissible_dim());
        let ld = self.d.nrows();
        let d = self.d.as_slice();
        (0..nd)
            .flat_map(|c| d[c * ld..c * ld + nc].iter())
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt()
    }

    /// Whether the configuration of the last update is a parallel singularity, by one rule that
    /// the statics, [`DeviceModel::analyze`](super::DeviceModel::analyze) and the workspace sweep
    /// share: the passives move the handle with the motors held
    /// ([`DeviceData::passive_handle_motion`] above [`PARALLEL_TOLERANCE`](super::PARALLEL_TOLERANCE)),
    /// or nearly — the motor-to-handle gain ([`DeviceData::device_gain`]) at least
    /// 1 / [`SINGULAR_TOLERANCE`](super::SINGULAR_TOLERANCE) times the device's gain at home (no
    /// such check for a device without a home).
    #[must_use]
    pub fn parallel_singular(&self) -> bool {
        let gain = self.device_gain();
        self.passive_motion > super::PARALLEL_TOLERANCE
            || (self.generic_gain > 0.0
                && (gain.is_nan() || gain * super::SINGULAR_TOLERANCE >= self.generic_gain))
    }

    /// `S = J_p⁺ J_a` (Eq. 18 read as a left inverse): n_passive × n_active. At a rank-deficient
    /// `J_p` this is the basic (not minimum-norm) solution; [`DeviceModel::analyze`] gives
    /// the SVD one.
    #[must_use]
    pub fn passive_rate_map(&self) -> &DMatrix<f64> {
        &self.s
    }

    /// Number of independent internal wrenches (left null space of `J_p`): `6(N−1) − rank J_p`.
    #[must_use]
    pub fn internal_wrench_count(&self) -> usize {
        self.ja.nrows() - self.jp_qr.rank
    }

    /// The `i`-th unit internal wrench `n_i` (a column of 6(N−1) entries; block `k−1` is the
    /// wrench of loop `0–k`), sign chosen so that its largest entry is positive. Errors when
    /// `i` is not below [`DeviceData::internal_wrench_count`].
    pub fn internal_wrench(&self, i: usize) -> Result<nalgebra::DVectorView<'_, f64>> {
        self.check_internal(i)?;
        Ok(self.q_loop.column(self.jp_qr.rank + i))
    }

    /// The compatibility row `c_i = n_iᵀ J_a` (admissible rates satisfy `c θ̇_a = 0`). Errors
    /// when `i` is not below [`DeviceData::internal_wrench_count`].
    pub fn compatibility(&self, i: usize) -> Result<nalgebra::RowDVector<f64>> {
        self.check_internal(i)?;
        Ok(self.qt_ja.row(self.jp_qr.rank + i).into_owned())
    }

    /// Every internal wrench as a column: 6(N−1) × [`DeviceData::internal_wrench_count`].
    #[must_use]
    pub fn internal_wrenches(&self) -> nalgebra::DMatrixView<'_, f64> {
        self.q_loop
            .columns(self.jp_qr.rank, self.internal_wrench_count())
    }

    /// Every compatibility row `c_i`: [`DeviceData::internal_wrench_count`] × n_active.
    #[must_use]
    pub fn compatibilities(&self) -> nalgebra::DMatrixView<'_, f64> {
        self.qt_ja
            .rows(self.jp_qr.rank, self.internal_wrench_count())
    }

    fn check_internal(&self, i: usize) -> Result<()> {
        let n = self.internal_wrench_count();
        if i < n {
            Ok(())
        } else {
            Err(Error::InvalidArgument {
                reason: format!(
                    "internal wrench {i} does not exist: there are {n} at this configuration"
                ),
            })
        }
    }

    /// Dimension of the admissible active rates: `n_active − rank C`.
    #[must_use]
    pub fn admissible_dim(&self) -> usize {
        self.ja.ncols() - self.ct_qr.rank
    }

    /// Orthonormal basis `N` of admissible active rates (n_active × admissible_dim).
    #[must_use]
    pub fn admissible_basis(&self) -> nalgebra::DMatrixView<'_, f64> {
        let na = self.ja.ncols();
        self.q_active
            .view((0, self.ct_qr.rank), (na, na - self.ct_qr.rank))
    }

    /// `J_T` (Eq. 21) through arm `k`: 6 × n_active, maps active rates to the handle twist in
    /// `{W}` with the passives from `S`. Only its restriction to admissible rates is physical.
    /// [`update`](super::update) fills arm 0's; [`compute_system_jacobian`](super::compute_system_jacobian) fills any other arm's.
    ///
    /// # Panics
    /// When `k` is not an arm index (an index, like a slice's; see
    /// [`DeviceModel::arm`](super::DeviceModel::arm) to check one).
    #[must_use]
    pub fn system_jacobian(&self, k: usize) -> &DMatrix<f64> {
        &self.jt[k]
    }

    /// [`DeviceData::device_jacobian`]'s entries, column-major (6 per column).
    pub(crate) fn device_jacobian_slice(&self) -> &[f64] {
        &self.jtn.as_slice()[..6 * self.admissible_dim()]
    }

    /// [`DeviceData::admissible_basis`]'s entries, column-major (n_active per column).
    pub(crate) fn admissible_basis_slice(&self) -> &[f64] {
        let na = self.ja.ncols();
        &self.q_active.as_slice()[self.ct_qr.rank * na..]
    }

    /// The device Jacobian `J_T N` (through arm 0): 6 × admissible_dim.
    #[must_use]
    pub fn device_jacobian(&self) -> nalgebra::DMatrixView<'_, f64> {
        self.jtn.columns(0, self.admissible_dim())
    }

    /// Orthonormal basis (6 × n_controlled, columns) of the controlled twist directions: the
    /// complement of the idle (dependent-joint) twists.
    #[must_use]
    pub fn controlled_basis(&self) -> nalgebra::DMatrixView<'_, f64> {
        self.q_out.columns(self.idle_qr.rank, 6 - self.idle_qr.rank)
    }

    /// [`DeviceData::controlled_basis`]'s entries, column-major (6 per column).
    pub(crate) fn controlled_basis_slice(&self) -> &[f64] {
        &self.q_out.as_slice()[6 * self.idle_qr.rank..]
    }

    /// The controlled device Jacobian `D = B_cᵀ J_T N` (n_controlled × admissible_dim).
    #[must_use]
    pub fn controlled_jacobian(&self) -> nalgebra::DMatrixView<'_, f64> {
        self.d
            .view((0, 0), (6 - self.idle_qr.rank, self.admissible_dim()))
    }
}
