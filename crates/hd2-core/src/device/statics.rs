//! Statics (allocation-free): motor torques for a handle wrench plus internal squeezes, and
//! the handle wrench motor torques produce. Both read the elimination of the last
//! [`update`](super::update) in a [`DeviceData`].

use super::update::{DeviceData, require_valid};
use crate::error::{Error, Result};
use crate::lie::Wrench;
use crate::linalg::{RANK_TOL, apply_qt};

/// What the statics calls report besides their result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Statics {
    /// The part of the requested wrench the device cannot render (for the HD²: the moment about
    /// the handle axis, which only spins the handle idly). Zero for [`wrench`].
    pub dropped: Wrench,
}

/// Errors at a parallel singularity ([`DeviceData::parallel_singular`]): the passive joints move
/// the handle with the motors held, so no motor torque holds a wrench there (and none is
/// determined by the torques).
fn refuse_parallel(data: &DeviceData) -> Result<()> {
    if data.parallel_singular() {
        return Err(Error::Singular {
            what: "passive Jacobian J_p (a parallel singularity: the passive joints move the handle with the motors held, so no torque holds it)",
            rank: data.jp_qr.rank,
            expected: data.jp.ncols(),
        });
    }
    Ok(())
}

/// Motor torques (active order) that render the handle wrench `w` (`[m; f]` at `{W}`'s
/// origin, world axes) plus internal squeezes `squeeze[i]` along the internal wrenches
/// `n_i`: `τ = N Dᵀ B_cᵀ w + Σ squeeze_i c_iᵀ` — the minimum-norm solution of the virtual-work
/// equation `τ · θ̇_a = w_c · (B_cᵀ J_T θ̇_a)` for every admissible `θ̇_a`, plus torques that do
/// no work on any admissible motion. The idle component of `w` is reported in [`Statics`].
/// Precondition: [`update`](super::update) ran at the configuration of interest. Allocation-free.
///
/// Errors ([`Error::Singular`], with `tau` zeroed) where fewer admissible rates remain than
/// controlled directions (the class is serial: a controlled direction is lost, and [`wrench`]
/// refuses there too), and at a parallel singularity (the class parallel).
pub fn torques(
    data: &mut DeviceData,
    w: &Wrench,
    squeeze: &[f64],
    tau: &mut [f64],
) -> Result<Statics> {
    require_valid(data)?;
    let na = data.ja.ncols();
    if tau.len() != na {
        return Err(Error::WrongLength {
            what: "torque output",
            expected: na,
            got: tau.len(),
        });
    }
    let ni = data.internal_wrench_count();
    if squeeze.len() > ni {
        return Err(Error::WrongLength {
            what: "squeeze (one per internal wrench)",
            expected: ni,
            got: squeeze.len(),
        });
    }
    let wv = w.to_vector();
    if !wv.iter().chain(squeeze).all(|x| x.is_finite()) {
        return Err(Error::NotFinite {
            what: "wrench or squeeze",
        });
    }
    if let Err(e) = refuse_parallel(data) {
        tau.fill(0.0);
        return Err(e);
    }
    let (nc, nd) = (6 - data.idle_qr.rank, data.admissible_dim());
    // Fewer admissible rates than controlled directions (a U-joint locked with the forearm
    // along the handle): a direction is lost and no torque renders a wrench along it — the
    // same configurations where `wrench` refuses, so both refuse.
    if nd < nc.min(data.generic_controlled) {
        tau.fill(0.0);
        return Err(Error::Singular {
            what: "controlled device Jacobian D (a controlled direction is lost: no torque renders a wrench along it)",
            rank: nd,
            expected: nc,
        });
    }
    // w_c = B_cᵀ w, dropped = w − B_c w_c.
    let mut kept = nalgebra::Vector6::zeros();
    for r in 0..nc {
        let c = data.idle_qr.rank + r;
        let wc: f64 = (0..6).map(|i| data.q_out[(i, c)] * wv[i]).sum();
        data.rhs[(r, 0)] = wc;
        for i in 0..6 {
            kept[i] += data.q_out[(i, c)] * wc;
        }
    }
    // y = Dᵀ w_c (nd), τ = N y + Σ s_i c_iᵀ.
    tau.fill(0.0);
    for c in 0..nd {
        let mut y = 0.0;
        for r in 0..nc {
            y += data.d[(r, c)] * data.rhs[(r, 0)];
        }
        for (g, t) in tau.iter_mut().enumerate() {
            *t += data.q_active[(g, data.ct_qr.rank + c)] * y;
        }
    }
    for (i, s) in squeeze.iter().enumerate() {
        for (g, t) in tau.iter_mut().enumerate() {
            *t += s * data.qt_ja[(data.jp_qr.rank + i, g)];
        }
    }
    // Finite inputs near f64's range (a 1e308 wrench) can overflow on the way: an error, not
    // inf/NaN torques.
    if !tau.iter().chain(kept.iter()).all(|x| x.is_finite()) {
        tau.fill(0.0);
        return Err(Error::NotFinite {
            what: "motor torques (the wrench or squeeze is too large: they overflow f64)",
        });
    }
    Ok(Statics {
        dropped: Wrench::from_vector(&(wv - kept)),
    })
}

/// The handle wrench (`[m; f]` at `{W}`'s origin, world axes, controlled components only) and
/// the internal squeezes that motor torques `tau` (active order) produce: the inverse of
/// [`torques`]. Errors at a configuration where `D` is singular (the wrench is not determined).
/// Allocation-free; `squeeze` receives one value per internal wrench (extra entries are zeroed).
pub fn wrench(data: &mut DeviceData, tau: &[f64], squeeze: &mut [f64]) -> Result<Wrench> {
    require_valid(data)?;
    let na = data.ja.ncols();
    if tau.len() != na {
        return Err(Error::WrongLength {
            what: "torques",
            expected: na,
            got: tau.len(),
        });
    }
    if !tau.iter().all(|x| x.is_finite()) {
        return Err(Error::NotFinite { what: "torques" });
    }
    refuse_parallel(data)?;
    let (nc, nd) = (6 - data.idle_qr.rank, data.admissible_dim());
    // Nᵀ τ = Dᵀ w_c, solved by QR of Dᵀ (nd × nc) padded with zeros to the buffer's na × 6.
    for r in 0..nc {
        for c in 0..nd {
            data.d_qr.a[(c, r)] = data.d[(r, c)];
        }
    }
    let rank = data.d_qr.factor(nd, nc, RANK_TOL);
    if rank < nc {
        return Err(Error::Singular {
            what: "controlled device Jacobian D (the wrench is not determined)",
            rank,
            expected: nc,
        });
    }
    data.tau_buf.fill(0.0);
    for c in 0..nd {
        data.tau_buf[(c, 0)] = (0..na)
            .map(|g| data.q_active[(g, data.ct_qr.rank + c)] * tau[g])
            .sum();
    }
    apply_qt(&data.d_qr.a, nd, nc, &data.d_qr.beta, &mut data.tau_buf, 1);
    let mut wc = [0.0; 6];
    for j in (0..nc).rev() {
        let mut s = data.tau_buf[(j, 0)];
        for l in j + 1..nc {
            s -= data.d_qr.a[(j, l)] * wc[data.d_qr.perm[l]];
        }
        wc[data.d_qr.perm[j]] = s / data.d_qr.a[(j, j)];
    }
    let mut w = nalgebra::Vector6::zeros();
    for (r, x) in wc.iter().enumerate().take(nc) {
        for i in 0..6 {
            w[i] += data.q_out[(i, data.idle_qr.rank + r)] * x;
        }
    }
    // Squeezes: least squares Cᵀ s = τ through the QR of Cᵀ from update().
    squeeze.fill(0.0);
    for (g, t) in tau.iter().enumerate() {
        data.tau_buf[(g, 0)] = *t;
    }
    let m = data.ja.nrows();
    apply_qt(
        &data.ct_qr.a,
        na,
        m - data.jp_qr.rank,
        &data.ct_qr.beta,
        &mut data.tau_buf,
        1,
    );
    let mut x = data.sol.view_mut((0, 0), (m, 1));
    x.fill(0.0);
    for j in (0..data.ct_qr.rank).rev() {
        let mut s = data.tau_buf[(j, 0)];
        for l in j + 1..data.ct_qr.rank {
            s -= data.ct_qr.a[(j, l)] * x[(data.ct_qr.perm[l], 0)];
        }
        x[(data.ct_qr.perm[j], 0)] = s / data.ct_qr.a[(j, j)];
    }
    let ni = data.internal_wrench_count();
    for (i, sq) in squeeze.iter_mut().enumerate().take(ni) {
        *sq = data.sol[(i, 0)];
    }
    if !w.iter().chain(squeeze.iter()).all(|x| x.is_finite()) {
        squeeze.fill(0.0);
        return Err(Error::NotFinite {
            what: "handle wrench (the torques are too large: it overflows f64)",
        });
    }
    Ok(Wrench::from_vector(&w))
}
