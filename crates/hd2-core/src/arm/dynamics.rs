//! Allocation-free rigid-body dynamics of one serial arm: inverse dynamics by the recursive
//! Newton–Euler algorithm ([`rnea`]), the joint-space mass matrix by the composite-rigid-body
//! algorithm ([`mass_matrix`]) and the gravity torques ([`gravity_torques`]).
//!
//! # Conventions
//!
//! Everything is computed in the arm's **base frame** with spatial vectors at its origin, in
//! the twist order `[ω; v]` and wrench order `[m; f]` of the [Lie-group core](crate::lie): the
//! joint columns are the spatial Jacobian's ([`super::JacobianFrame::Spatial`], paper Eq. 6–9:
//! `[z_i; p_i × z_i]` for a revolute joint), body `i` is the body joint `i` moves (its
//! [`ArmModel::inertia`], in the joint frame), and gravity is a vector in base coordinates
//! (`[0, 0, −9.81]` m/s² for a base with z up: Pinocchio's `model.gravity`). The equation of
//! motion is
//!
//! ```text
//! τ = M(q) q̈ + C(q, q̇) q̇ + g(q)
//! ```
//!
//! in the arm's coordinates `q` (a mimic joint's body moves with its master coordinate, so its
//! torque is folded into the master's times its multiplier: `τ_c = Σ_{i → c} m_i τ_i`, and
//! `M = Cᵀ M_joints C` with `C` the coupling matrix). A spherical joint's rates are its local
//! angular velocity, as in the kinematics ([`super::JointKind`]), so `q̇`, `q̈` and `τ` of its
//! three coordinates are `ω`, `ω̇` and the moment about its centre in the moved frame's axes.
//!
//! Identities (tested): `rnea(q, 0, q̈, 0) = M(q) q̈`; `rnea(q, 0, 0, g) = g(q)`;
//! `C(q, q̇) q̇ = Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q` (the Lagrangian's); the gravity torques are `∂V/∂q` of the potential energy
//! `V = −Σ m_k gᵀ c_k`; and Pinocchio's `rnea`, `crba` and `computeGeneralizedGravity` on the
//! arm's URDF export agree to 1e-12.

use nalgebra::{DMatrix, DVector, Matrix6, Vector3, Vector6};

use super::algorithms::forward_kinematics;
use super::model::{ArmData, ArmModel, Joint, JointKind};
use crate::error::{Error, Result};
use crate::lie::Se3;

/// Standard gravity (m/s²), pointing along −z of a base with z up: `[0, 0, −STANDARD_GRAVITY]`
/// is the default gravity vector of the frontends (Pinocchio's, MuJoCo's).
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// The dynamics buffers inside an [`ArmData`], sized for its model when it is built.
#[derive(Clone, Debug)]
pub(crate) struct DynamicsBuffers {
    /// Per joint: the body's spatial inertia in the base frame, at the base origin.
    inertia: Vec<Matrix6<f64>>,
    /// Per joint: the wrench its body needs (Newton–Euler's forward pass).
    force: Vec<Vector6<f64>>,
    /// Per joint rate (one per revolute or prismatic joint, three per spherical): its spatial
    /// column, the coordinate it moves and the multiplier.
    columns: Vec<Vector6<f64>>,
    column_coordinate: Vec<usize>,
    column_multiplier: Vec<f64>,
    /// Per joint: its first column.
    first_column: Vec<usize>,
    /// The composite inertia of the bodies from the current joint to the tip (scratch of the
    /// mass matrix).
    composite: Matrix6<f64>,
    pub(crate) tau: DVector<f64>,
    pub(crate) mass: DMatrix<f64>,
}

impl DynamicsBuffers {
    pub(crate) fn new(model: &ArmModel) -> Self {
        let n = model.joint_count();
        let mut first_column = Vec::with_capacity(n + 1);
        let (mut column_coordinate, mut column_multiplier) = (Vec::new(), Vec::new());
        for (i, j) in model.joints().iter().enumerate() {
            first_column.push(column_coordinate.len());
            let (c, m, _) = model.coupling(i);
            for a in 0..j.kind.dof() {
                column_coordinate.push(c + a);
                column_multiplier.push(m);
            }
        }
        first_column.push(column_coordinate.len());
        let cols = column_coordinate.len();
        Self {
            inertia: vec![Matrix6::zeros(); n],
            force: vec![Vector6::zeros(); n],
            columns: vec![Vector6::zeros(); cols],
            column_coordinate,
            column_multiplier,
            first_column,
            composite: Matrix6::zeros(),
            tau: DVector::zeros(model.dof()),
            mass: DMatrix::zeros(model.dof(), model.dof()),
        }
    }
}

/// The motion cross product `a ×ₘ b` of twists `[ω; v]`: `[ω_a × ω_b; ω_a × v_b + v_a × ω_b]`
/// (`ad(a) b`, the Lie bracket).
#[inline]
fn cross_motion(a: &Vector6<f64>, b: &Vector6<f64>) -> Vector6<f64> {
    let (wa, va) = (a.fixed_rows::<3>(0), a.fixed_rows::<3>(3));
    let (wb, vb) = (b.fixed_rows::<3>(0), b.fixed_rows::<3>(3));
    let top = wa.cross(&wb);
    let bottom = wa.cross(&vb) + va.cross(&wb);
    Vector6::new(top.x, top.y, top.z, bottom.x, bottom.y, bottom.z)
}

/// The force cross product `a ×* f` of a twist `[ω; v]` and a wrench `[m; f]`:
/// `[ω × m + v × f; ω × f]` (`−ad(a)ᵀ f`). Identity: `(a ×ₘ b)·f + b·(a ×* f) = 0`.
#[inline]
fn cross_force(a: &Vector6<f64>, f: &Vector6<f64>) -> Vector6<f64> {
    let (w, v) = (a.fixed_rows::<3>(0), a.fixed_rows::<3>(3));
    let (m, force) = (f.fixed_rows::<3>(0), f.fixed_rows::<3>(3));
    let top = w.cross(&m) + v.cross(&force);
    let bottom = w.cross(&force);
    Vector6::new(top.x, top.y, top.z, bottom.x, bottom.y, bottom.z)
}

fn check_rates(model: &ArmModel, x: &[f64], what: &'static str) -> Result<()> {
    if x.len() != model.dof() {
        return Err(Error::WrongLength {
            what,
            expected: model.dof(),
            got: x.len(),
        });
    }
    if let Some(k) = x.iter().position(|v| !v.is_finite()) {
        return Err(Error::InvalidArgument {
            reason: format!(
                "{what}: entry {k} ('{}') is {}, not a finite number",
                model.coordinate_names()[k],
                crate::Num(x[k])
            ),
        });
    }
    Ok(())
}

fn check_gravity(g: &Vector3<f64>) -> Result<()> {
    if g.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(Error::InvalidArgument {
            reason: format!(
                "gravity [{}, {}, {}] is not a finite vector (m/s²)",
                crate::Num(g.x),
                crate::Num(g.y),
                crate::Num(g.z)
            ),
        })
    }
}

fn check_buffers(model: &ArmModel, data: &ArmData) -> Result<()> {
    if data.dynamics.inertia.len() != model.joint_count() || data.dynamics.tau.len() != model.dof()
    {
        return Err(Error::WrongLength {
            what: "arm data (built for another model)",
            expected: model.dof(),
            got: data.dynamics.tau.len(),
        });
    }
    Ok(())
}

/// Column `a` of a joint moved to `base_from_joint`, as a spatial twist at the base origin:
/// `[z; p × z]` (revolute, and a spherical joint's moved axis `a`), `[0; z]` (prismatic).
fn joint_column(joint: &Joint, base_from_joint: &Se3, a: usize) -> Vector6<f64> {
    let (r, p) = (
        base_from_joint.rotation().matrix(),
        base_from_joint.translation(),
    );
    let (w, v) = match joint.kind {
        JointKind::Revolute => {
            let z = r * joint.axis;
            (z, p.cross(&z))
        }
        JointKind::Prismatic => (Vector3::zeros(), r * joint.axis),
        JointKind::Spherical => {
            let z: Vector3<f64> = r.column(a).into_owned();
            (z, p.cross(&z))
        }
    };
    Vector6::new(w.x, w.y, w.z, v.x, v.y, v.z)
}

/// After [`forward_kinematics`]: every body's base-frame inertia and every joint column.
fn prepare(model: &ArmModel, data: &mut ArmData) {
    let b = &mut data.dynamics;
    for (i, joint) in model.joints().iter().enumerate() {
        let f = &data.frames[i + 1];
        b.inertia[i] = model.inertia(i).transformed(f).matrix();
        let k0 = b.first_column[i];
        for k in k0..b.first_column[i + 1] {
            b.columns[k] = joint_column(joint, f, k - k0);
        }
    }
}

/// Inverse dynamics by the recursive Newton–Euler algorithm: the joint torques (forces on a
/// prismatic joint) `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)` that move the arm with rates `v` and
/// accelerations `a` at `q`, under `gravity` (a vector in base coordinates, m/s²; zero for
/// none). Returns the torques, kept in `data` (allocation-free; runs
/// [`forward_kinematics`] first, so `data`'s frames are those at `q`).
///
/// Forward pass (spatial, base frame): `v_i = v_{i−1} + S_i q̇_i`,
/// `a_i = a_{i−1} + S_i q̈_i + v_i ×ₘ S_i q̇_i` from `a_0 = [0; −g]` (gravity as an upward
/// acceleration of the base), `f_i = I_i a_i + v_i ×* I_i v_i`; backward pass:
/// `τ_i = S_iᵀ Σ_{k ≥ i} f_k`, folded onto the coordinates; plus the rotor inertias
/// (`armature`) times `q̈`.
///
/// Errors: `q`, `v` or `a` of the wrong length or not finite, gravity not finite, `data` built
/// for another model.
pub fn rnea<'d>(
    model: &ArmModel,
    data: &'d mut ArmData,
    q: &[f64],
    v: &[f64],
    a: &[f64],
    gravity: &Vector3<f64>,
) -> Result<&'d DVector<f64>> {
    check_rates(model, v, "joint rates v")?;
    check_rates(model, a, "joint accelerations a")?;
    check_gravity(gravity)?;
    check_buffers(model, data)?;
    forward_kinematics(model, data, q)?;
    prepare(model, data);
    newton_euler(model, data, v, a, gravity);
    Ok(&data.dynamics.tau)
}

/// The gravity torques `g(q)` (what holds the arm still against `gravity`): [`rnea`] with
/// `v = a = 0`, without their arithmetic. Identity: `g(q) = ∂V/∂q` (what the motors must supply against the potential),
/// `V(q) = −Σ_k m_k gravityᵀ c_k(q)`.
pub fn gravity_torques<'d>(
    model: &ArmModel,
    data: &'d mut ArmData,
    q: &[f64],
    gravity: &Vector3<f64>,
) -> Result<&'d DVector<f64>> {
    check_gravity(gravity)?;
    check_buffers(model, data)?;
    forward_kinematics(model, data, q)?;
    // With v = a = 0 the Newton–Euler pass reduces to the weights: body k's wrench at the base
    // origin is `w_k = [c_k × m_k g; m_k g]` (c_k its centre in the base frame), and
    // `τ_i = −S_iᵀ Σ_{k ≥ i} w_k`; no 6×6 inertia is needed.
    let b = &mut data.dynamics;
    let n = model.joint_count();
    b.tau.fill(0.0);
    let mut total = Vector6::zeros();
    for i in (0..n).rev() {
        let f = &data.frames[i + 1];
        let body = model.inertia(i);
        if body.mass() != 0.0 {
            let c = f.transform_point(body.com());
            let w = gravity * body.mass();
            let m = c.cross(&w);
            total += Vector6::new(m.x, m.y, m.z, w.x, w.y, w.z);
        }
        let (joint, k0) = (&model.joints()[i], b.first_column[i]);
        for k in k0..b.first_column[i + 1] {
            let (c, m) = (b.column_coordinate[k], b.column_multiplier[k]);
            b.tau[c] -= m * joint_column(joint, f, k - k0).dot(&total);
        }
    }
    Ok(&data.dynamics.tau)
}

/// The tip's spatial acceleration at zero joint acceleration, `J̇(q, q̇) q̇` (base frame,
/// spatial at the base origin, `[ω̇; v̇]`): what a loop-closure constraint `J q̈ + J̇ q̇ = …` needs
/// besides the Jacobian. It is Newton–Euler's forward pass without inertia:
/// `Σ_i v_i ×ₘ S_i q̇_i`, `v_i` the spatial velocity of body `i` (each column turns with its
/// body). Allocation-free; runs [`forward_kinematics`] first.
///
/// Identity (tested): `J̇ q̇ = d/dt (J(q) q̇)` at constant `q̇`, i.e. the central difference of
/// the [spatial Jacobian](super::JacobianFrame::Spatial) along `q̇` (coordinate rates of a
/// spherical joint mapped by [`ArmModel::coordinate_rates`]) times `q̇`.
///
/// Errors: `q` or `v` of the wrong length or not finite, `data` built for another model.
pub fn bias_acceleration(
    model: &ArmModel,
    data: &mut ArmData,
    q: &[f64],
    v: &[f64],
) -> Result<Vector6<f64>> {
    check_rates(model, v, "joint rates v")?;
    check_buffers(model, data)?;
    forward_kinematics(model, data, q)?;
    let b = &mut data.dynamics;
    let (mut vel, mut acc) = (Vector6::zeros(), Vector6::zeros());
    for (i, joint) in model.joints().iter().enumerate() {
        let f = &data.frames[i + 1];
        let mut vj = Vector6::zeros();
        let k0 = b.first_column[i];
        for k in k0..b.first_column[i + 1] {
            b.columns[k] = joint_column(joint, f, k - k0);
            let (c, m) = (b.column_coordinate[k], b.column_multiplier[k]);
            vj += b.columns[k] * (m * v[c]);
        }
        vel += vj;
        acc += cross_motion(&vel, &vj);
    }
    Ok(acc)
}

fn newton_euler(
    model: &ArmModel,
    data: &mut ArmData,
    v: &[f64],
    a: &[f64],
    gravity: &Vector3<f64>,
) {
    let b = &mut data.dynamics;
    let n = model.joint_count();
    let mut vel = Vector6::zeros();
    let mut acc = Vector6::new(0.0, 0.0, 0.0, -gravity.x, -gravity.y, -gravity.z);
    for i in 0..n {
        let (mut vj, mut aj) = (Vector6::zeros(), Vector6::zeros());
        for k in b.first_column[i]..b.first_column[i + 1] {
            let (c, m) = (b.column_coordinate[k], b.column_multiplier[k]);
            vj += b.columns[k] * (m * v[c]);
            aj += b.columns[k] * (m * a[c]);
        }
        vel += vj;
        acc += aj + cross_motion(&vel, &vj);
        let iv = b.inertia[i] * vel;
        b.force[i] = b.inertia[i] * acc + cross_force(&vel, &iv);
    }
    b.tau.fill(0.0);
    let mut total = Vector6::zeros();
    for i in (0..n).rev() {
        total += b.force[i];
        for k in b.first_column[i]..b.first_column[i + 1] {
            let (c, m) = (b.column_coordinate[k], b.column_multiplier[k]);
            b.tau[c] += m * b.columns[k].dot(&total);
        }
    }
    for (i, arm) in model.armature().iter().enumerate() {
        if *arm != 0.0 {
            let (c, m, _) = model.coupling(i);
            b.tau[c] += arm * m * m * a[c];
        }
    }
}

/// The joint-space mass matrix `M(q)` (symmetric positive semi-definite; definite when every
/// coordinate moves some mass or rotor) by the composite-rigid-body algorithm: with `I^c_i` the
/// inertia of the bodies from joint `i` to the tip, `M_jk = S_jᵀ I^c_{max(j,k)} S_k`, folded
/// onto the coordinates, plus the rotor inertias on the diagonal. Kept in `data`
/// (allocation-free; runs [`forward_kinematics`] first).
///
/// Identities: `M q̈ = rnea(q, 0, q̈, 0)`; `½ q̇ᵀ M q̇` is the arm's kinetic energy.
pub fn mass_matrix<'d>(
    model: &ArmModel,
    data: &'d mut ArmData,
    q: &[f64],
) -> Result<&'d DMatrix<f64>> {
    check_buffers(model, data)?;
    forward_kinematics(model, data, q)?;
    prepare(model, data);
    let b = &mut data.dynamics;
    b.mass.fill(0.0);
    b.composite.fill(0.0);
    for i in (0..model.joint_count()).rev() {
        b.composite += b.inertia[i];
        for k in b.first_column[i]..b.first_column[i + 1] {
            let f = b.composite * b.columns[k];
            let (ck, mk) = (b.column_coordinate[k], b.column_multiplier[k]);
            // Every column up to k (joints before i, and joint i's own up to k).
            for l in 0..=k {
                let (cl, ml) = (b.column_coordinate[l], b.column_multiplier[l]);
                let x = mk * ml * b.columns[l].dot(&f);
                b.mass[(cl, ck)] += x;
                if l != k {
                    b.mass[(ck, cl)] += x;
                }
            }
        }
    }
    for (i, arm) in model.armature().iter().enumerate() {
        if *arm != 0.0 {
            let (c, m, _) = model.coupling(i);
            b.mass[(c, c)] += arm * m * m;
        }
    }
    Ok(&b.mass)
}
