//! The per-cycle device update (FK of all arms, twist Jacobians in `{W}`, passive-joint
//! elimination, admissible basis, `J_T`, `J_T N`) and statics, all allocation-free.

use nalgebra::{DMatrix, Matrix6xX, Vector3};

use super::model::DeviceModel;
use crate::arm::{ArmData, JacobianFrame, compute_jacobian, forward_kinematics};
use crate::error::{Error, Result};
use crate::lie::Se3;
use crate::linalg::{apply_qt, form_q_columns, qr_col_piv, solve_r};

pub(crate) use crate::linalg::RANK_TOL;

/// Preallocated working memory for one [`DeviceModel`]; [`update`] fills it. Accessors
/// document the layout of each matrix (rows and columns in the [orders](super#model-frames-and-orders)).
#[derive(Clone, Debug)]
pub struct DeviceData {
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
    /// Pivoted Householder QR of `J_p` (R and the reflectors), its `β`, its column permutation.
    pub(super) jp_qr: DMatrix<f64>,
    /// See `jp_qr`.
    pub(super) jp_beta: Vec<f64>,
    /// See `jp_qr`.
    pub(super) jp_perm: Vec<usize>,
    /// Numerical rank of `J_p`.
    pub(super) rank_p: usize,
    /// The QR's full `Q` (6(N−1) × 6(N−1)); columns past `rank_p` are the internal wrenches.
    pub(super) q_loop: DMatrix<f64>,
    /// `Qᵀ J_a`; rows past `rank_p` are the compatibility rows.
    pub(super) qt_ja: DMatrix<f64>,
    /// `S = J_p⁺ J_a` (Eq. 18 as a left inverse), n_passive × n_active.
    pub(super) s: DMatrix<f64>,
    /// Pivoted QR of `Cᵀ` (the compatibility rows as columns), its `β`, permutation, rank.
    pub(super) ct_qr: DMatrix<f64>,
    /// See `ct_qr`.
    pub(super) ct_beta: Vec<f64>,
    /// See `ct_qr`.
    pub(super) ct_perm: Vec<usize>,
    /// Rank of `C`.
    pub(super) rank_c: usize,
    /// Full `Q` of `Cᵀ`'s QR (n_active × n_active); columns past `rank_c` are `N`.
    pub(super) q_active: DMatrix<f64>,
    /// Per arm: `J_t` (Eq. 21) through that arm, 6 × n_active.
    pub(super) jt: Vec<DMatrix<f64>>,
    /// `J_T N` through arm 0 (first `admissible_dim` columns used).
    pub(super) jtn: DMatrix<f64>,
    /// Pivoted QR of the idle twists (the dependent joints' columns), its `β`, permutation, rank.
    pub(super) idle_qr: DMatrix<f64>,
    /// See `idle_qr`.
    pub(super) idle_beta: Vec<f64>,
    /// See `idle_qr`.
    pub(super) idle_perm: Vec<usize>,
    /// Number of independent idle twists.
    pub(super) rank_idle: usize,
    /// Full 6 × 6 `Q` of the idle QR; columns past `rank_idle` are the controlled basis `B_c`.
    pub(super) q_out: DMatrix<f64>,
    /// `D = B_cᵀ J_T N` (n_controlled × admissible_dim used).
    pub(super) d: DMatrix<f64>,
    /// Pivoted QR of `D` for the statics, its `β`, permutation.
    pub(super) d_qr: DMatrix<f64>,
    /// See `d_qr`.
    pub(super) d_beta: Vec<f64>,
    /// See `d_qr`.
    pub(super) d_perm: Vec<usize>,
    /// Statics right-hand side and solution columns.
    pub(super) rhs: DMatrix<f64>,
    /// See `rhs`.
    pub(super) sol: DMatrix<f64>,
    /// Statics work column (n_active).
    pub(super) tau_buf: DMatrix<f64>,
    /// `true` after a successful [`update`]; the statics refuse stale data.
    pub(super) valid: bool,
    /// The floated actives chosen by [`DeviceData::choose_floated`] (capacity: one per loop
    /// equation, the most there can be), and how many.
    pub(super) floated: Vec<usize>,
    /// See `floated`.
    pub(super) n_floated: usize,
    /// Newton buffers of assembly: the step matrix (6(N−1) × (n_passive + n_active) at most),
    /// the error, the step, and the QR's `β` and permutation.
    pub(super) newton_a: DMatrix<f64>,
    /// See `newton_a`.
    pub(super) newton_e: DMatrix<f64>,
    /// See `newton_a`.
    pub(super) newton_x: DMatrix<f64>,
    /// See `newton_a`.
    pub(super) newton_beta: Vec<f64>,
    /// See `newton_a`.
    pub(super) newton_perm: Vec<usize>,
}

impl DeviceData {
    /// Allocates every buffer [`update`] and the statics need for `model`.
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
            arms: model.arms.iter().map(|a| ArmData::new(&a.arm)).collect(),
            handles: vec![Se3::identity(); model.arms.len()],
            jw: model
                .arms
                .iter()
                .map(|a| Matrix6xX::zeros(a.arm.dof()))
                .collect(),
            ja: DMatrix::zeros(m, na),
            jp: DMatrix::zeros(m, np),
            jp_qr: DMatrix::zeros(m, np),
            jp_beta: vec![0.0; m.min(np).max(1)],
            jp_perm: vec![0; np.max(1)],
            rank_p: 0,
            q_loop: DMatrix::zeros(m, m),
            qt_ja: DMatrix::zeros(m, na),
            s: DMatrix::zeros(np, na),
            ct_qr: DMatrix::zeros(na, m),
            ct_beta: vec![0.0; na.min(m).max(1)],
            ct_perm: vec![0; m.max(1)],
            rank_c: 0,
            q_active: DMatrix::zeros(na, na),
            jt: model.arms.iter().map(|_| DMatrix::zeros(6, na)).collect(),
            jtn: DMatrix::zeros(6, na),
            idle_qr: DMatrix::zeros(6, ne),
            idle_beta: vec![0.0; ne],
            idle_perm: vec![0; ne],
            rank_idle: 0,
            q_out: DMatrix::zeros(6, 6),
            d: DMatrix::zeros(6, na),
            d_qr: DMatrix::zeros(na, 6),
            d_beta: vec![0.0; na.clamp(1, 6)],
            d_perm: vec![0; 6],
            rhs: DMatrix::zeros(na.max(6).max(m), 1),
            sol: DMatrix::zeros(na.max(6).max(m), 1),
            tau_buf: DMatrix::zeros(na, 1),
            valid: false,
            floated: vec![0; m],
            n_floated: 0,
            newton_a: DMatrix::zeros(m, np + na),
            newton_e: DMatrix::zeros(m, 1),
            newton_x: DMatrix::zeros(np + na, 1),
            newton_beta: vec![0.0; m.min(np + na).max(1)],
            newton_perm: vec![0; (np + na).max(1)],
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
        let ja_scale = self.ja.amax();
        self.n_floated = 0;
        for i in 0..self.internal_wrench_count() {
            let row = self.rank_p + i;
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

    /// The floated actives (indices in active order) of the last
    /// [`DeviceData::choose_floated`].
    #[must_use]
    pub fn floated_actives(&self) -> &[usize] {
        &self.floated[..self.n_floated]
    }

    /// Arm `k`'s view of the handle frame `H_k` in the world.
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
    #[must_use]
    pub fn arm_data(&self, k: usize) -> &ArmData {
        &self.arms[k]
    }

    /// Arm `k`'s twist Jacobian in `{W}` (6 × n_k, `[ω; v]`, `v` of the body point at
    /// `{W}`'s origin).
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
        self.rank_p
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
        self.ja.nrows() - self.rank_p
    }

    /// The `i`-th unit internal wrench `n_i` (a column of 6(N−1) entries; block `k−1` is the
    /// wrench of loop `0–k`), sign chosen so that its largest entry is positive. Errors when
    /// `i` is not below [`DeviceData::internal_wrench_count`].
    pub fn internal_wrench(&self, i: usize) -> Result<nalgebra::DVectorView<'_, f64>> {
        self.check_internal(i)?;
        Ok(self.q_loop.column(self.rank_p + i))
    }

    /// The compatibility row `c_i = n_iᵀ J_a` (admissible rates satisfy `c θ̇_a = 0`). Errors
    /// when `i` is not below [`DeviceData::internal_wrench_count`].
    pub fn compatibility(&self, i: usize) -> Result<nalgebra::RowDVector<f64>> {
        self.check_internal(i)?;
        Ok(self.qt_ja.row(self.rank_p + i).into_owned())
    }

    /// Every internal wrench as a column: 6(N−1) × [`DeviceData::internal_wrench_count`].
    #[must_use]
    pub fn internal_wrenches(&self) -> nalgebra::DMatrixView<'_, f64> {
        self.q_loop
            .columns(self.rank_p, self.internal_wrench_count())
    }

    /// Every compatibility row `c_i`: [`DeviceData::internal_wrench_count`] × n_active.
    #[must_use]
    pub fn compatibilities(&self) -> nalgebra::DMatrixView<'_, f64> {
        self.qt_ja.rows(self.rank_p, self.internal_wrench_count())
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
        self.ja.ncols() - self.rank_c
    }

    /// Orthonormal basis `N` of admissible active rates (n_active × admissible_dim).
    #[must_use]
    pub fn admissible_basis(&self) -> nalgebra::DMatrixView<'_, f64> {
        let na = self.ja.ncols();
        self.q_active.view((0, self.rank_c), (na, na - self.rank_c))
    }

    /// `J_T` (Eq. 21) through arm `k`: 6 × n_active, maps active rates to the handle twist in
    /// `{W}` with the passives from `S`. Only its restriction to admissible rates is physical.
    /// [`update`] fills arm 0's; [`compute_system_jacobian`] fills any other arm's.
    #[must_use]
    pub fn system_jacobian(&self, k: usize) -> &DMatrix<f64> {
        &self.jt[k]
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
        self.q_out.columns(self.rank_idle, 6 - self.rank_idle)
    }

    /// The controlled device Jacobian `D = B_cᵀ J_T N` (n_controlled × admissible_dim).
    #[must_use]
    pub fn controlled_jacobian(&self) -> nalgebra::DMatrixView<'_, f64> {
        self.d
            .view((0, 0), (6 - self.rank_idle, self.admissible_dim()))
    }
}

/// Sign of arm `k`'s passive-side columns in loop block `b` (loop 0–(b+1)) of
/// `J_p θ̇_p = J_a θ̇_a`: `−1` for arm 0, `+1` for arm `b + 1`, `0` otherwise (actives: the opposite).
#[inline]
pub(crate) fn loop_sign(k: usize, b: usize) -> f64 {
    if k == 0 {
        -1.0
    } else if k == b + 1 {
        1.0
    } else {
        0.0
    }
}

/// FK of every arm, each arm's handle frame, and each arm's twist Jacobian in `{W}`.
pub(crate) fn update_kinematics(
    model: &DeviceModel,
    data: &mut DeviceData,
    q: &[f64],
) -> Result<()> {
    update_fk(model, data, q)?;
    update_jacobians(model, data)
}

/// FK of every arm and each arm's handle frame (no Jacobians): what a Newton step with a kept
/// factorisation needs.
pub(crate) fn update_fk(model: &DeviceModel, data: &mut DeviceData, q: &[f64]) -> Result<()> {
    model.check_q(q)?;
    if data.arms.len() != model.arms.len()
        || data.ja.ncols() != model.active.len()
        || data.jp.ncols() != model.passive.len()
    {
        return Err(Error::WrongLength {
            what: "device data (built for another model)",
            expected: model.active.len(),
            got: data.ja.ncols(),
        });
    }
    data.valid = false;
    for k in 0..model.arms.len() {
        let a = &model.arms[k];
        forward_kinematics(&a.arm, &mut data.arms[k], &q[model.arm_range(k)])?;
        data.handles[k] = a.base * *data.arms[k].tip() * a.handle;
    }
    Ok(())
}

/// Each arm's twist Jacobian in `{W}` from the FK already in `data` ([`update_fk`]).
pub(crate) fn update_jacobians(model: &DeviceModel, data: &mut DeviceData) -> Result<()> {
    // {W}: origin at H_0, world axes.
    let p_w = *data.handles[0].translation();
    for k in 0..model.arms.len() {
        let a = &model.arms[k];
        let local = a.base.inverse().transform_point(&p_w);
        let j = compute_jacobian(&a.arm, &mut data.arms[k], JacobianFrame::AlignedAt(local))?;
        let r = a.base.rotation().matrix();
        if *r == nalgebra::Matrix3::identity() {
            // Base axes are world axes (both HD² arms): nothing to rotate.
            data.jw[k].copy_from(j);
            continue;
        }
        for c in 0..j.ncols() {
            let w: Vector3<f64> = r * j.fixed_view::<3, 1>(0, c);
            let v: Vector3<f64> = r * j.fixed_view::<3, 1>(3, c);
            data.jw[k].fixed_view_mut::<3, 1>(0, c).copy_from(&w);
            data.jw[k].fixed_view_mut::<3, 1>(3, c).copy_from(&v);
        }
    }
    Ok(())
}

/// Runs the per-cycle update at the concatenated joint vector `q` (arm by arm). Allocation-free.
///
/// Afterwards `data` holds every quantity of the [module docs](super) (`J_T` through arm 0
/// only; see [`compute_system_jacobian`]); the loop need not be closed (use
/// [`DeviceModel::assemble`] first), but the quantities are only meaningful near closure.
/// Errors: `q` of the wrong length or non-finite, or `data` made for another model.
pub fn update(model: &DeviceModel, data: &mut DeviceData, q: &[f64]) -> Result<()> {
    data.check(model)?;
    update_head(model, data, q)?;
    update_tail(model, data);
    Ok(())
}

/// The first part of [`update`]: kinematics, `J_a`, `J_p`, the pivoted QR of `J_p` and
/// `Qᵀ J_a` (its rows past the rank are the compatibility rows, up to sign) — what choosing
/// the floated actives of an assembly needs.
pub(crate) fn update_head(model: &DeviceModel, data: &mut DeviceData, q: &[f64]) -> Result<()> {
    update_kinematics(model, data, q)?;
    let nk = model.arms.len();
    let (m, na, np) = (data.ja.nrows(), data.ja.ncols(), data.jp.ncols());
    // J_a and J_p (Eq. 16), block row b ↔ loop 0–(b+1).
    data.ja.fill(0.0);
    data.jp.fill(0.0);
    for (g, &(k, j)) in model.active.iter().enumerate() {
        for b in 0..nk - 1 {
            let sign = -loop_sign(k, b);
            if sign == 0.0 {
                continue;
            }
            data.ja
                .fixed_view_mut::<6, 1>(6 * b, g)
                .copy_from(&(data.jw[k].column(j) * sign));
        }
    }
    for (g, &(k, j)) in model.passive.iter().enumerate() {
        for b in 0..nk - 1 {
            let sign = loop_sign(k, b);
            if sign == 0.0 {
                continue;
            }
            data.jp
                .fixed_view_mut::<6, 1>(6 * b, g)
                .copy_from(&(data.jw[k].column(j) * sign));
        }
    }
    // Rank-revealing QR of J_p: rank, left null space (internal wrenches), S.
    data.jp_qr.copy_from(&data.jp);
    data.rank_p = qr_col_piv(
        &mut data.jp_qr,
        m,
        np,
        &mut data.jp_beta,
        &mut data.jp_perm,
        RANK_TOL,
    );
    data.qt_ja.copy_from(&data.ja);
    apply_qt(&data.jp_qr, m, np, &data.jp_beta, &mut data.qt_ja, na);
    Ok(())
}

/// The rest of [`update`] after [`update_head`]: internal wrenches, `S`, the admissible basis,
/// `J_T`, `J_T N`, the controlled basis and `D`.
pub(crate) fn update_tail(model: &DeviceModel, data: &mut DeviceData) {
    let (m, na, np) = (data.ja.nrows(), data.ja.ncols(), data.jp.ncols());
    form_q_columns(
        &data.jp_qr,
        m,
        np,
        &data.jp_beta,
        &mut data.q_loop,
        data.rank_p,
    );
    solve_r(
        &data.jp_qr,
        np,
        &data.jp_perm,
        data.rank_p,
        &data.qt_ja,
        &mut data.s,
        na,
    );
    // Sign convention for each internal wrench: its largest entry is positive.
    for i in data.rank_p..m {
        let col = data.q_loop.column(i);
        if col[col.iamax()] < 0.0 {
            data.q_loop.column_mut(i).neg_mut();
            data.qt_ja.row_mut(i).neg_mut();
        }
    }
    // Admissible basis N = null(C), C = rows rank_p.. of Qᵀ J_a (= nᵀ J_a).
    let mc = m - data.rank_p;
    for i in 0..mc {
        for g in 0..na {
            data.ct_qr[(g, i)] = data.qt_ja[(data.rank_p + i, g)];
        }
    }
    // Absolute rank tolerance for C, relative to the size of J_a (C may vanish entirely).
    let ja_scale = data.ja.amax().max(f64::MIN_POSITIVE);
    let rank_c_rel = qr_col_piv(
        &mut data.ct_qr,
        na,
        mc,
        &mut data.ct_beta,
        &mut data.ct_perm,
        RANK_TOL,
    );
    data.rank_c = (0..rank_c_rel)
        .take_while(|&k| data.ct_qr[(k, k)].abs() > RANK_TOL * ja_scale)
        .count();
    form_q_columns(
        &data.ct_qr,
        na,
        mc,
        &data.ct_beta,
        &mut data.q_active,
        data.rank_c,
    );
    // J_T through arm 0, then the device Jacobian J_T N.
    fill_system_jacobian(model, data, 0);
    let nd = na - data.rank_c;
    {
        // J_T N with slices: column c = Σ_g J_T[:, g] N[g, c].
        let jt = data.jt[0].as_slice();
        let nq = data.q_active.as_slice();
        let out = data.jtn.as_mut_slice();
        for c in 0..nd {
            let mut col = [0.0; 6];
            let ncol = &nq[(data.rank_c + c) * na..(data.rank_c + c + 1) * na];
            for (g, &w) in ncol.iter().enumerate() {
                let jg = &jt[g * 6..g * 6 + 6];
                for r in 0..6 {
                    col[r] += jg[r] * w;
                }
            }
            out[c * 6..c * 6 + 6].copy_from_slice(&col);
        }
    }
    // Controlled directions: complement of the idle twists (one per eliminated joint).
    let mut n_idle = 0;
    for d in model.dependent.iter().filter(|d| d.eliminated) {
        for r in 0..6 {
            data.idle_qr[(r, n_idle)] = data.jw[d.first_arm][(r, d.first_joint)];
        }
        n_idle += 1;
    }
    data.rank_idle = qr_col_piv(
        &mut data.idle_qr,
        6,
        n_idle,
        &mut data.idle_beta,
        &mut data.idle_perm,
        RANK_TOL,
    );
    form_q_columns(
        &data.idle_qr,
        6,
        n_idle,
        &data.idle_beta,
        &mut data.q_out,
        data.rank_idle,
    );
    let nc = 6 - data.rank_idle;
    {
        // D = B_cᵀ (J_T N) with slices.
        let b = data.q_out.as_slice();
        let jtn = data.jtn.as_slice();
        let ld = data.d.nrows();
        let d = data.d.as_mut_slice();
        for c in 0..nd {
            let jc = &jtn[c * 6..c * 6 + 6];
            for r in 0..nc {
                let br = &b[(data.rank_idle + r) * 6..(data.rank_idle + r) * 6 + 6];
                d[c * ld + r] = br.iter().zip(jc).map(|(x, y)| x * y).sum();
            }
        }
    }
    data.valid = true;
}

/// `J_T` through arm `k`: `E_k + Σ_passive J^k[:, j] S[row, :]`.
fn fill_system_jacobian(model: &DeviceModel, data: &mut DeviceData, k: usize) {
    let na = data.ja.ncols();
    let jt = &mut data.jt[k];
    jt.fill(0.0);
    for (g, &(ak, j)) in model.active.iter().enumerate() {
        if ak == k {
            jt.fixed_view_mut::<6, 1>(0, g)
                .copy_from(&data.jw[k].column(j));
        }
    }
    for (row, &(pk, j)) in model.passive.iter().enumerate() {
        if pk != k {
            continue;
        }
        let col = data.jw[k].column(j).into_owned();
        for g in 0..na {
            let sg = data.s[(row, g)];
            let mut out = jt.fixed_view_mut::<6, 1>(0, g);
            out += col * sg;
        }
    }
}

/// Fills and returns `J_T` (Eq. 21) through arm `k` from the last [`update`]. On admissible
/// rates it equals arm 0's; off them it does not. Allocation-free.
pub fn compute_system_jacobian<'d>(
    model: &DeviceModel,
    data: &'d mut DeviceData,
    k: usize,
) -> Result<&'d DMatrix<f64>> {
    require_valid(data)?;
    if k >= model.arms.len() {
        return Err(Error::WrongLength {
            what: "arm index",
            expected: model.arms.len(),
            got: k,
        });
    }
    fill_system_jacobian(model, data, k);
    Ok(&data.jt[k])
}

/// Errors when `data` holds no valid [`update`] (never run, or the last one failed).
pub(crate) fn require_valid(data: &DeviceData) -> Result<()> {
    if data.valid {
        Ok(())
    } else {
        Err(Error::InvalidModel {
            reason: "device data is stale: run update() first".into(),
        })
    }
}
