//! The per-cycle device update (FK of all arms, twist Jacobians in `{W}`, passive-joint
//! elimination, admissible basis, `J_T`, `J_T N`), allocation-free, into a [`DeviceData`].

use nalgebra::{DMatrix, Matrix6xX, Vector3};

pub use super::data::DeviceData;
use super::model::DeviceModel;
use crate::arm::{JacobianFrame, compute_jacobian, forward_kinematics};
use crate::error::{Error, Result};
use crate::linalg::{abs_max, apply_qt, form_q_columns, solve_r};

pub(crate) use crate::linalg::RANK_TOL;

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
    update_elimination_head(model, data);
    Ok(())
}

/// [`update_head`] after the kinematics: `J_a`, `J_p`, the QR of `J_p` and `Qᵀ J_a` from the
/// arm Jacobians already in `data` (as a converged Newton step leaves them).
pub(crate) fn update_elimination_head(model: &DeviceModel, data: &mut DeviceData) {
    let nk = model.arms.len();
    let (m, na, np) = (data.ja.nrows(), data.ja.ncols(), data.jp.ncols());
    // J_a and J_p (Eq. 16), block row b ↔ loop 0–(b+1).
    scatter_loop_columns(&mut data.ja, &model.active, &data.jw, -1.0, nk);
    scatter_loop_columns(&mut data.jp, &model.passive, &data.jw, 1.0, nk);
    // Rank-revealing QR of J_p: rank, left null space (internal wrenches), S.
    data.jp_qr
        .a
        .as_mut_slice()
        .copy_from_slice(data.jp.as_slice());
    data.jp_qr.factor(m, np, RANK_TOL);
    data.qt_ja
        .as_mut_slice()
        .copy_from_slice(data.ja.as_slice());
    apply_qt(&data.jp_qr.a, m, np, &data.jp_qr.beta, &mut data.qt_ja, na);
}

/// The rest of [`update`] after [`update_head`]: internal wrenches, `S`, the admissible basis,
/// `J_T`, `J_T N`, the controlled basis and `D`.
pub(crate) fn update_tail(model: &DeviceModel, data: &mut DeviceData) {
    update_admissible(model, data);
    update_controlled(model, data);
    data.valid = true;
}

/// [`update`] up to the admissible rates only: everything but the controlled basis `B_c` and
/// `D`, which stay stale (so `data` is marked not valid and the statics refuse it). What an
/// integrator's intermediate stage needs (`S`, `N`, `J_T`, `J_T N`); bit-identical to the
/// same quantities of a full [`update`].
pub(crate) fn update_for_rates(
    model: &DeviceModel,
    data: &mut DeviceData,
    q: &[f64],
) -> Result<()> {
    data.check(model)?;
    update_head(model, data, q)?;
    update_admissible(model, data);
    Ok(())
}

/// [`update_tail`]'s first part: internal wrenches, `S`, `N`, `J_T`, `J_T N`.
fn update_admissible(model: &DeviceModel, data: &mut DeviceData) {
    let (m, na, np) = (data.ja.nrows(), data.ja.ncols(), data.jp.ncols());
    form_q_columns(
        &data.jp_qr.a,
        m,
        np,
        &data.jp_qr.beta,
        &mut data.q_loop,
        data.jp_qr.rank,
    );
    solve_r(
        &data.jp_qr.a,
        np,
        &data.jp_qr.perm,
        data.jp_qr.rank,
        &data.qt_ja,
        &mut data.s,
        na,
    );
    // Sign convention for each internal wrench: its largest entry is positive (the first of
    // equal magnitudes, as `iamax`).
    let ldq = data.q_loop.nrows();
    for i in data.jp_qr.rank..m {
        let col = &mut data.q_loop.as_mut_slice()[i * ldq..i * ldq + m];
        let mut big = 0;
        for (r, x) in col.iter().enumerate().skip(1) {
            if x.abs() > col[big].abs() {
                big = r;
            }
        }
        if col[big] < 0.0 {
            col.iter_mut().for_each(|x| *x = -*x);
            let ldt = data.qt_ja.nrows();
            let t = data.qt_ja.as_mut_slice();
            for g in 0..na {
                t[g * ldt + i] = -t[g * ldt + i];
            }
        }
    }
    // Admissible basis N = null(C), C = rows past rank(J_p) of Qᵀ J_a (= nᵀ J_a).
    let mc = m - data.jp_qr.rank;
    {
        let (ldt, ldc) = (data.qt_ja.nrows(), data.ct_qr.a.nrows());
        let t = data.qt_ja.as_slice();
        let c = data.ct_qr.a.as_mut_slice();
        for i in 0..mc {
            for g in 0..na {
                c[i * ldc + g] = t[g * ldt + data.jp_qr.rank + i];
            }
        }
    }
    // Absolute rank tolerance for C, relative to the size of J_a (C may vanish entirely).
    let ja_scale = abs_max(data.ja.as_slice()).max(f64::MIN_POSITIVE);
    let rank_c_rel = data.ct_qr.factor(na, mc, RANK_TOL);
    data.ct_qr.rank = (0..rank_c_rel)
        .take_while(|&k| data.ct_qr.a[(k, k)].abs() > RANK_TOL * ja_scale)
        .count();
    form_q_columns(
        &data.ct_qr.a,
        na,
        mc,
        &data.ct_qr.beta,
        &mut data.q_active,
        data.ct_qr.rank,
    );
    // J_T through arm 0, then the device Jacobian J_T N.
    fill_system_jacobian(model, data, 0);
    let nd = na - data.ct_qr.rank;
    if mc == 1 {
        // One compatibility row (the HD²): Q = H = I − β v vᵀ is one reflector, so
        // J_T N = (J_T H)[:, rank..] = J_T[:, c] − β (J_T v) v_c — 12 multiply-adds a column
        // instead of the product's 6·na.
        let jt = data.jt[0].as_slice();
        let v = data.ct_qr.a.as_slice();
        let b = data.ct_qr.beta[0];
        let mut w = [0.0; 6];
        for (g, jg) in jt.chunks_exact(6).take(na).enumerate() {
            let vg = if g == 0 { 1.0 } else { v[g] };
            for r in 0..6 {
                w[r] += jg[r] * vg;
            }
        }
        let out = data.jtn.as_mut_slice();
        for (c, o) in (data.ct_qr.rank..na).zip(out.chunks_exact_mut(6)) {
            let bv = b * if c == 0 { 1.0 } else { v[c] };
            let jc = &jt[6 * c..6 * c + 6];
            for r in 0..6 {
                o[r] = jc[r] - bv * w[r];
            }
        }
    } else {
        // J_T N with slices: column c = Σ_g J_T[:, g] N[g, c] (g in order).
        let jt = data.jt[0].as_slice();
        let nq = data.q_active.as_slice();
        let out = data.jtn.as_mut_slice();
        let ncols = nq.chunks_exact(na).skip(data.ct_qr.rank);
        for (o, ncol) in out.chunks_exact_mut(6).zip(ncols).take(nd) {
            let mut col = [0.0; 6];
            for (jg, &w) in jt.chunks_exact(6).zip(ncol) {
                for r in 0..6 {
                    col[r] += jg[r] * w;
                }
            }
            o.copy_from_slice(&col);
        }
    }
}

/// [`update_tail`]'s second part: the controlled basis `B_c` and `D = B_cᵀ J_T N`.
fn update_controlled(model: &DeviceModel, data: &mut DeviceData) {
    let nd = data.admissible_dim();
    // Controlled directions: complement of the idle twists (one per eliminated joint) — or, for
    // a device whose task is a point (a delta, a five-bar), of every direction the task ignores
    // (the handle's rotations, and the translations off its plane or line), so `D` is the
    // point's Jacobian and a straight elbow that only turns the handle is a lost direction.
    let mut n_idle = 0;
    let ldi = data.idle_qr.a.nrows();
    if let Some(t) = model.task.filter(super::Task::point_only) {
        for col in t.ignored_directions().iter().take(6 - t.translations) {
            data.idle_qr.a.as_mut_slice()[n_idle * ldi..n_idle * ldi + 6].copy_from_slice(col);
            n_idle += 1;
        }
    } else {
        for d in model.dependent.iter().filter(|d| d.eliminated) {
            let src = &data.jw[d.first_arm].as_slice()[6 * d.first_joint..6 * d.first_joint + 6];
            data.idle_qr.a.as_mut_slice()[n_idle * ldi..n_idle * ldi + 6].copy_from_slice(src);
            n_idle += 1;
        }
    }
    data.idle_qr.factor(6, n_idle, RANK_TOL);
    form_q_columns(
        &data.idle_qr.a,
        6,
        n_idle,
        &data.idle_qr.beta,
        &mut data.q_out,
        data.idle_qr.rank,
    );
    let nc = 6 - data.idle_qr.rank;
    data.passive_motion = if data.jp_qr.rank < data.jp.ncols() {
        passive_handle_motion(model, data)
    } else {
        0.0
    };
    if n_idle == 1 {
        // One idle twist (the HD²'s handle spin): B_c is columns rank.. of one reflector
        // H = I − β v vᵀ (symmetric), so D = rows rank.. of H (J_T N):
        // D[r, c] = (J_T N)[k, c] − β v_k (vᵀ (J_T N)[:, c]), k = rank + r.
        let v = data.idle_qr.a.as_slice();
        let b = data.idle_qr.beta[0];
        let vk = |k: usize| if k == 0 { 1.0 } else { v[k] };
        let jtn = data.jtn.as_slice();
        let ld = data.d.nrows();
        let d = data.d.as_mut_slice();
        for c in 0..nd {
            let jc: &[f64; 6] = jtn[c * 6..c * 6 + 6].try_into().expect("six rows");
            let mut dot = 0.0;
            for (i, x) in jc.iter().enumerate() {
                dot += vk(i) * x;
            }
            let bd = b * dot;
            for r in 0..nc {
                let k = data.idle_qr.rank + r;
                d[c * ld + r] = jc[k] - bd * vk(k);
            }
        }
    } else {
        // D = B_cᵀ (J_T N) with slices (each entry summed in row order, as `Iterator::sum`).
        let b = data.q_out.as_slice();
        let jtn = data.jtn.as_slice();
        let ld = data.d.nrows();
        let d = data.d.as_mut_slice();
        for c in 0..nd {
            let jc: &[f64; 6] = jtn[c * 6..c * 6 + 6].try_into().expect("six rows");
            for r in 0..nc {
                let k = (data.idle_qr.rank + r) * 6;
                let br: &[f64; 6] = b[k..k + 6].try_into().expect("six rows");
                let mut acc = -0.0;
                for i in 0..6 {
                    acc += br[i] * jc[i];
                }
                d[c * ld + r] = acc;
            }
        }
    }
}

/// [`DeviceData::passive_handle_motion`] at a rank-deficient `J_p` (only there: a regular
/// configuration pays nothing). For each column `j` past the rank of the pivoted QR
/// `J_p P = Q [R₁₁ R₁₂; 0 ≈0]`, the null direction `x = [−R₁₁⁻¹ R₁₂ e_j; e_j]` (in pivoted
/// order; `J_p P x = 0` to the rank tolerance), arm 0's handle twist `Σ_c J_w^0[:, joint(c)] x_c`
/// over its passive columns (v rows over the length scale), projected on the controlled basis,
/// per unit `|x|`. Allocation-free.
fn passive_handle_motion(model: &DeviceModel, data: &mut DeviceData) -> f64 {
    let (np, r) = (data.jp.ncols(), data.jp_qr.rank);
    let ld = data.jp_qr.a.nrows();
    let rq = data.jp_qr.a.as_slice();
    let l = model.length_scale;
    let nc = 6 - data.idle_qr.rank;
    let mut worst: f64 = 0.0;
    for j in r..np {
        let x = &mut data.null_x[..np];
        x.fill(0.0);
        x[j] = 1.0;
        for i in (0..r).rev() {
            let mut acc = rq[j * ld + i];
            for k in i + 1..r {
                acc += rq[k * ld + i] * x[k];
            }
            x[i] = -acc / rq[i * ld + i];
        }
        let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        let mut t = [0.0; 6];
        for (pos, &xv) in x.iter().enumerate() {
            let (k, joint) = model.passive[data.jp_qr.perm[pos]];
            if k == 0 && xv != 0.0 {
                let col = &data.jw[0].as_slice()[6 * joint..6 * joint + 6];
                for i in 0..6 {
                    t[i] += col[i] * xv;
                }
            }
        }
        for v in &mut t[3..] {
            *v /= l;
        }
        let b = data.q_out.as_slice();
        for c in 0..nc {
            let bc = &b[(data.idle_qr.rank + c) * 6..(data.idle_qr.rank + c) * 6 + 6];
            let moved = (0..6).map(|i| bc[i] * t[i]).sum::<f64>().abs() / norm;
            // NaN (a degenerate factor) counts as moving: never call it regular.
            if moved.is_nan() || moved > worst {
                worst = if moved.is_nan() { f64::INFINITY } else { moved };
            }
        }
    }
    worst
}

/// Fills `J_a` (`flip = −1`) or `J_p` (`flip = 1`) of Eq. 16 from the arm Jacobians in `{W}`:
/// joint `(k, j)`'s column enters block row `b` times `flip · loop_sign(k, b)`.
fn scatter_loop_columns(
    dst: &mut DMatrix<f64>,
    joints: &[(usize, usize)],
    jw: &[Matrix6xX<f64>],
    flip: f64,
    nk: usize,
) {
    let ld = dst.nrows();
    debug_assert_eq!(ld, 6 * (nk - 1));
    let out = dst.as_mut_slice();
    out.fill(0.0);
    for (col, &(k, j)) in out.chunks_exact_mut(ld).zip(joints) {
        let src: &[f64; 6] = jw[k].as_slice()[6 * j..6 * j + 6]
            .try_into()
            .expect("six rows");
        for (b, o) in col.chunks_exact_mut(6).enumerate() {
            let sign = flip * loop_sign(k, b);
            if sign != 0.0 {
                for (o, s) in o.iter_mut().zip(src) {
                    *o = s * sign;
                }
            }
        }
    }
}

/// `J_T` through arm `k`: `E_k + Σ_passive J^k[:, j] S[row, :]`.
fn fill_system_jacobian(model: &DeviceModel, data: &mut DeviceData, k: usize) {
    let na = data.ja.ncols();
    let ls = data.s.nrows();
    let jw = data.jw[k].as_slice();
    let s = data.s.as_slice();
    let jt = data.jt[k].as_mut_slice();
    jt.fill(0.0);
    for (g, &(ak, j)) in model.active.iter().enumerate() {
        if ak == k {
            jt[6 * g..6 * g + 6].copy_from_slice(&jw[6 * j..6 * j + 6]);
        }
    }
    // Column g accumulates its passive terms in passive order, in registers.
    for (g, out) in jt.chunks_exact_mut(6).enumerate().take(na) {
        let out: &mut [f64; 6] = out.try_into().expect("six rows");
        let mut acc = *out;
        let sg_row = &s[g * ls..g * ls + ls];
        for (&(pk, j), &sg) in model.passive.iter().zip(sg_row) {
            if pk != k {
                continue;
            }
            let col: &[f64; 6] = jw[6 * j..6 * j + 6].try_into().expect("six rows");
            for r in 0..6 {
                acc[r] += col[r] * sg;
            }
        }
        *out = acc;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The one-reflector forms of `J_T N` and `D` (one compatibility row, one idle twist: the
    /// HD²) equal the explicit products with the formed bases `N` and `B_c` to round-off.
    #[test]
    fn one_reflector_forms_equal_the_products_with_the_bases() {
        let dev = DeviceModel::hd2().unwrap();
        let home = dev.home().unwrap().to_vec();
        let mut data = DeviceData::new(&dev);
        for i in 0..50 {
            let q: Vec<f64> = home
                .iter()
                .enumerate()
                .map(|(j, x)| x + 0.2 * ((i * 5 + j * 11) as f64).sin())
                .collect();
            update(&dev, &mut data, &q).unwrap();
            assert_eq!((data.ct_qr.rank, data.idle_qr.rank), (1, 1));
            let jtn = data.system_jacobian(0) * data.admissible_basis();
            let scale = data.system_jacobian(0).amax();
            let e = (&jtn - data.device_jacobian()).amax();
            assert!(
                e <= 1e-15 * scale.max(1.0),
                "J_T N off by {e:e} (scale {scale:e})"
            );
            let d = data.controlled_basis().transpose() * data.device_jacobian();
            let e = (&d - data.controlled_jacobian()).amax();
            assert!(e <= 1e-15 * scale.max(1.0), "D off by {e:e}");
        }
    }

    #[test]
    fn the_rates_update_is_the_full_update_without_the_controlled_part() {
        let dev = DeviceModel::hd2().unwrap();
        let home = dev.home().unwrap().to_vec();
        let (mut full, mut part) = (DeviceData::new(&dev), DeviceData::new(&dev));
        let bits = |m: &[f64]| m.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for i in 0..20 {
            let q: Vec<f64> = home
                .iter()
                .enumerate()
                .map(|(j, x)| x + 0.05 * ((i * 7 + j * 3) as f64).sin())
                .collect();
            update(&dev, &mut full, &q).unwrap();
            update_for_rates(&dev, &mut part, &q).unwrap();
            assert_eq!(bits(full.s.as_slice()), bits(part.s.as_slice()));
            assert_eq!(
                bits(full.admissible_basis_slice()),
                bits(part.admissible_basis_slice())
            );
            assert_eq!(bits(full.jt[0].as_slice()), bits(part.jt[0].as_slice()));
            assert_eq!(
                bits(full.device_jacobian_slice()),
                bits(part.device_jacobian_slice())
            );
            // B_c and D are not computed: the data is not valid for the statics.
            assert!(full.valid && !part.valid);
            assert!(require_valid(&part).is_err());
        }
    }
}
