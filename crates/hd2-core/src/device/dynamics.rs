//! Closed-chain dynamics of a device from its arms' tree dynamics, by projection on the
//! admissible motions (issue 26 item 3): the motor torques that hold the device against
//! gravity, and the mass matrix on the admissible coordinates.
//!
//! The admissible motions are `q̇ = W u`: motor rates `θ̇_a = N u`, passive rates
//! `θ̇_p = S N u` (Eq. 18), each eliminated joint (the gauge of a dependent pair: the HD²'s
//! `B.q6`) at rest — the same motions the kinematics closes the loop along. Projecting each
//! arm's joint-space quantities on `W` is the step the paper takes for velocities.

use nalgebra::{DMatrix, Vector3};

use super::model::DeviceModel;
use super::update::{DeviceData, update};
use crate::arm::gravity_torques as arm_gravity;
use crate::arm::mass_matrix as arm_mass_matrix;
use crate::error::{Error, Result};
use crate::linalg::{apply_qt, solve_r};

/// What [`gravity_torques`] reports besides the torques.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GravityHold {
    /// The gravity torque along the device's idle motion (N·m per rad of the eliminated joint,
    /// the largest in magnitude when there are several): what the hand must hold, because no
    /// motor acts on that motion. For the HD² it is gravity's moment about the handle axis on
    /// the bodies the handle spin turns — zero when their centres of mass lie on that axis.
    pub idle: f64,
}

/// The motor torques (active order) that hold the device still against `gravity` (world
/// axes, m/s²) at the configuration `q` (concatenated, closed): the minimum-norm solution
/// `τ = N Nᵀ (g_a + Sᵀ g_p)` of the virtual-work equation `τ · θ̇_a = g · q̇` for every
/// admissible motion `q̇ = W u`, `g` each arm's gravity torques (`∂V/∂q`, with gravity turned
/// into the arm's base frame). Torques along the internal wrenches (a squeeze) do no work and
/// may be added. Runs [`update`] at `q`; allocation-free.
///
/// Errors: wrong lengths or NaN; [`Error::Singular`] where the passives can move with the
/// motors held (a parallel singularity: no torque holds that motion).
pub fn gravity_torques(
    model: &DeviceModel,
    data: &mut DeviceData,
    q: &[f64],
    gravity: &Vector3<f64>,
    tau: &mut [f64],
) -> Result<GravityHold> {
    let na = model.active_joints().len();
    if tau.len() != na {
        return Err(Error::WrongLength {
            what: "torque output",
            expected: na,
            got: tau.len(),
        });
    }
    if !gravity.iter().all(|x| x.is_finite()) {
        return Err(Error::NotFinite { what: "gravity" });
    }
    update(model, data, q)?;
    gravity_at_update(model, data, q, gravity, tau)
}

/// [`gravity_torques`] where `data` already holds the [`update`] at `q` (the servo's cycle).
pub(crate) fn gravity_at_update(
    model: &DeviceModel,
    data: &mut DeviceData,
    q: &[f64],
    gravity: &Vector3<f64>,
    tau: &mut [f64],
) -> Result<GravityHold> {
    tau.fill(0.0);
    let np = model.passive_joints().len();
    let rank = data.jp_qr.rank;
    if rank < np {
        return Err(Error::Singular {
            what: "passive Jacobian J_p (gravity compensation: the passives move with the motors held)",
            rank,
            expected: np,
        });
    }
    // Each arm's gravity torques, in its own base frame.
    for (k, a) in model.arms.iter().enumerate() {
        let range = model.arm_range(k);
        let g_base = a.base.rotation().inverse().rotate(gravity);
        let g = arm_gravity(&a.arm, &mut data.arms[k], &q[range.clone()], &g_base)?;
        data.gravity_q[range].copy_from_slice(g.as_slice());
    }
    let at = |(k, j): (usize, usize)| model.q_offsets[k] + j;
    // h = g_a + Sᵀ g_p, then τ = N (Nᵀ h).
    let nd = data.admissible_dim();
    let first = data.ct_qr.rank;
    for (g, t) in tau.iter_mut().enumerate() {
        let mut h = data.gravity_q[at(model.active[g])];
        for (r, &p) in model.passive.iter().enumerate() {
            h += data.s[(r, g)] * data.gravity_q[at(p)];
        }
        data.tau_buf[(g, 0)] = h;
        *t = 0.0;
    }
    for c in 0..nd {
        let y: f64 = (0..tau.len())
            .map(|g| data.q_active[(g, first + c)] * data.tau_buf[(g, 0)])
            .sum();
        for (g, t) in tau.iter_mut().enumerate() {
            *t += data.q_active[(g, first + c)] * y;
        }
    }
    // The idle motions: each eliminated joint turning by one, the passives closing the loop
    // (θ̇_p = −J_p⁺ L_e, L_e its loop column), the motors held.
    let m = model.loop_equations();
    let mut idle: f64 = 0.0;
    for d in model.dependent.iter().filter(|d| d.eliminated) {
        let (k, j) = (d.second_arm, d.second_joint);
        let col = &data.jw[k].as_slice()[6 * j..6 * j + 6];
        for b in 0..m / 6 {
            let sign = super::update::loop_sign(k, b);
            for (r, c) in col.iter().enumerate() {
                data.rhs[(6 * b + r, 0)] = sign * c;
            }
        }
        apply_qt(&data.jp_qr.a, m, np, &data.jp_qr.beta, &mut data.rhs, 1);
        solve_r(
            &data.jp_qr.a,
            np,
            &data.jp_qr.perm,
            rank,
            &data.rhs,
            &mut data.sol,
            1,
        );
        let mut f = data.gravity_q[model.q_offsets[k] + j];
        for (r, &p) in model.passive.iter().enumerate() {
            f -= data.gravity_q[at(p)] * data.sol[(r, 0)];
        }
        if f.abs() > idle.abs() || f.is_nan() {
            idle = f;
        }
    }
    if !tau.iter().all(|x| x.is_finite()) || !idle.is_finite() {
        tau.fill(0.0);
        return Err(Error::NotFinite {
            what: "gravity torques (the masses or gravity overflow f64)",
        });
    }
    Ok(GravityHold { idle })
}

/// The mass matrix of the closed chain on the admissible coordinates `u` (`θ̇_a = N u`, see
/// [`DeviceData::admissible_basis`]): `M_a = Wᵀ M W` with `M` the arms' joint-space mass
/// matrices side by side and `W` the admissible motions of every joint (module docs), so that
/// `½ uᵀ M_a u` is the kinetic energy of every body (rotor inertias included) when the device
/// moves along `W u`. Runs [`update`] at `q`. Allocates the result.
///
/// Errors: wrong lengths or NaN; [`Error::Singular`] at a parallel singularity (`J_p`
/// rank-deficient: the passives move with the motors held, and `W` misses that motion).
pub fn mass_matrix(model: &DeviceModel, data: &mut DeviceData, q: &[f64]) -> Result<DMatrix<f64>> {
    update(model, data, q)?;
    let np = model.passive_joints().len();
    if data.jp_qr.rank < np {
        return Err(Error::Singular {
            what: "passive Jacobian J_p (closed-chain mass matrix: the passives move with the motors held)",
            rank: data.jp_qr.rank,
            expected: np,
        });
    }
    let w = admissible_motions(model, data);
    let mut out = DMatrix::zeros(w.ncols(), w.ncols());
    for (k, a) in model.arms.iter().enumerate() {
        let range = model.arm_range(k);
        let mk = arm_mass_matrix(&a.arm, &mut data.arms[k], &q[range.clone()])?;
        let wk = w.rows(range.start, range.len());
        out += wk.transpose() * mk * wk;
    }
    Ok((&out + out.transpose()) * 0.5)
}

/// `W` (joint_count × admissible_dim): every joint's rate per admissible coordinate, from the
/// last [`update`] (`N`'s columns on the actives, `S N` on the passives, zero elsewhere).
pub(crate) fn admissible_motions(model: &DeviceModel, data: &DeviceData) -> DMatrix<f64> {
    let n = data.admissible_basis().into_owned();
    let mut w = DMatrix::zeros(model.joint_count(), n.ncols());
    let sn = &data.s * &n;
    for (g, &(k, j)) in model.active.iter().enumerate() {
        w.row_mut(model.q_offsets[k] + j).copy_from(&n.row(g));
    }
    for (r, &(k, j)) in model.passive.iter().enumerate() {
        w.row_mut(model.q_offsets[k] + j).copy_from(&sn.row(r));
    }
    w
}

/// The inertia a hand feels at the handle ([`apparent_inertia`]).
#[derive(Clone, Debug, PartialEq)]
pub struct ApparentInertia {
    /// `Λ = (D M_a⁻¹ Dᵀ)⁻¹` (n_controlled × n_controlled) in the controlled basis: the
    /// operational-space inertia on the controlled handle directions (`D` the controlled device
    /// Jacobian, [`DeviceData::controlled_jacobian`]); `½ t_cᵀ Λ t_c` is the kinetic energy
    /// when the handle moves with controlled twist `t_c = B_cᵀ t`.
    pub matrix: DMatrix<f64>,
    /// The controlled basis `B_c` (6 × n_controlled, orthonormal columns in `[ω; v]`).
    pub basis: DMatrix<f64>,
    /// The handle's mobility `B_c Λ⁻¹ B_cᵀ` (6 × 6): its twist acceleration `[α; a]` per wrench
    /// `[m; f]` at the handle point (world axes), from rest, with the motors free and the idle
    /// motion held.
    pub mobility: DMatrix<f64>,
    /// The smallest translational apparent mass (kg): `1 / λ_max` of the mobility's force
    /// block — what a hand pushing along the easiest direction feels.
    pub mass_min: f64,
    /// The largest (kg; `∞` along a direction the device cannot translate the handle).
    pub mass_max: f64,
}

/// The handle's apparent inertia at the closed configuration `q` ([`ApparentInertia`]), from
/// the closed chain's mass matrix ([`mass_matrix`]) and the controlled device Jacobian `D`.
/// Allocates the result.
///
/// Errors: those of [`mass_matrix`]; [`Error::Singular`] when `M_a` is not positive definite
/// (an admissible motion moves no mass: bodies missing) or `D M_a⁻¹ Dᵀ` is (a controlled
/// direction is lost, where the hand would feel an infinite inertia).
pub fn apparent_inertia(
    model: &DeviceModel,
    data: &mut DeviceData,
    q: &[f64],
) -> Result<ApparentInertia> {
    let ma = mass_matrix(model, data, q)?;
    let nd = ma.nrows();
    let Some(chol) = ma.clone().cholesky() else {
        return Err(Error::Singular {
            what: "closed-chain mass matrix M_a (an admissible motion moves no mass: give the arms' bodies)",
            rank: numerical_rank(&ma),
            expected: nd,
        });
    };
    let d = data.controlled_jacobian().into_owned();
    let nc = d.nrows();
    let x = chol.solve(&d.transpose());
    let inv = &d * x;
    let inv = (&inv + inv.transpose()) * 0.5;
    let Some(lc) = inv.clone().cholesky() else {
        return Err(Error::Singular {
            what: "D M_a⁻¹ Dᵀ (a controlled direction is lost: the hand would feel an infinite inertia)",
            rank: numerical_rank(&inv),
            expected: nc,
        });
    };
    let lambda = lc.inverse();
    let lambda = (&lambda + lambda.transpose()) * 0.5;
    let basis = data.controlled_basis().into_owned();
    let mobility = &basis * &inv * basis.transpose();
    let block = mobility.fixed_view::<3, 3>(3, 3).into_owned();
    let block = (block + block.transpose()) * 0.5;
    let eig = nalgebra::SymmetricEigen::new(block).eigenvalues;
    let (lo, hi) = eig
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(l, h), &e| (l.min(e), h.max(e)));
    let scale = hi.max(f64::MIN_POSITIVE);
    Ok(ApparentInertia {
        matrix: lambda,
        basis,
        mobility,
        mass_min: 1.0 / scale,
        mass_max: if lo > 1e-12 * scale {
            1.0 / lo
        } else {
            f64::INFINITY
        },
    })
}

/// The rank of a symmetric positive semi-definite matrix at 1e-12 of its largest eigenvalue.
fn numerical_rank(m: &DMatrix<f64>) -> usize {
    let e = nalgebra::SymmetricEigen::new(m.clone()).eigenvalues;
    let top = e.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    e.iter().filter(|x| **x > 1e-12 * top && top > 0.0).count()
}
