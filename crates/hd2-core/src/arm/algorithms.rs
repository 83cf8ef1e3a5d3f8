//! Allocation-free forward kinematics and twist-assembled Jacobians (paper Eq. 4–9).

use nalgebra::{Matrix6xX, Vector3};

use super::model::{ArmData, ArmModel, JointKind};
use crate::error::{Error, Result};
use crate::lie::{Se3, So3};

/// The frame a Jacobian's twists are expressed in. Every variant has `[ω; v]` rows
/// (see the [conventions](crate::lie#conventions)); they differ only in `v` and in axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JacobianFrame {
    /// Paper Eq. 4, `T = Ȧ A⁻¹`: base axes, and `v` is the velocity of the body point at the
    /// **base origin**: column `i` is `Ad(base_from_joint[i]) s_i`.
    Spatial,
    /// The paper's `{W}` (Eq. 11) at the tip origin: base axes, `v = ṗ_tip`, i.e. the
    /// geometric Jacobian `[ω; ṗ]` (Pinocchio's `LOCAL_WORLD_ALIGNED`, rows swapped):
    /// `v = v_spatial + ω × p_tip`.
    Aligned,
    /// Base axes, `v` the velocity of the body point at the given point (base coordinates):
    /// `v = v_spatial + ω × point`.
    AlignedAt(Vector3<f64>),
    /// Tip axes and tip origin (Pinocchio's `LOCAL`): `J_body = Ad(base_from_tip⁻¹) J_spatial`.
    Body,
}

/// Fills `data` with every joint frame and the tip pose at `q` (allocation-free).
///
/// Errors: `q` of the wrong length or with NaN/inf entries.
pub fn forward_kinematics(model: &ArmModel, data: &mut ArmData, q: &[f64]) -> Result<()> {
    model.check_q(q)?;
    check_data(model, data)?;
    let mut current = Se3::identity();
    data.frames[0] = current;
    for (i, joint) in model.joints().iter().enumerate() {
        let pre = current * joint.placement;
        let (c, m, b) = model.coupling(i);
        let x = q[c] * m + b + joint.offset;
        current = match joint.kind {
            JointKind::Revolute if model.axis_is_z(i) => {
                // R · Rz(x): rotate the first two columns; the translation is unchanged.
                let (s, c) = x.sin_cos();
                let r = pre.rotation().matrix();
                let mut m = *r;
                let (c0, c1) = (r.column(0).into_owned(), r.column(1).into_owned());
                m.set_column(0, &(c0 * c + c1 * s));
                m.set_column(1, &(c1 * c - c0 * s));
                Se3::new(So3::from_matrix_unchecked(m), *pre.translation())
            }
            JointKind::Revolute => {
                let rot = So3::exp(&(joint.axis * x));
                Se3::new(*pre.rotation() * rot, *pre.translation())
            }
            JointKind::Prismatic => {
                let t = pre.translation() + pre.rotation().rotate(&joint.axis) * x;
                Se3::new(*pre.rotation(), t)
            }
            JointKind::Spherical => {
                // Three coordinates from c: the rotation vector of the joint's motion.
                let phi = Vector3::new(q[c], q[c + 1], q[c + 2]);
                Se3::new(*pre.rotation() * So3::exp(&phi), *pre.translation())
            }
        };
        data.frames[i + 1] = current;
    }
    data.tip = current * *model.tip();
    Ok(())
}

fn check_data(model: &ArmModel, data: &ArmData) -> Result<()> {
    if data.frames.len() != model.joint_count() + 1 || data.jacobian.ncols() != model.dof() {
        return Err(Error::WrongLength {
            what: "arm data (built for another model)",
            expected: model.dof(),
            got: data.jacobian.ncols(),
        });
    }
    Ok(())
}

/// Assembles the Jacobian in `frame` from the joint frames of the last
/// [`forward_kinematics`] (precondition: it ran on this `data` with the `q` of interest).
/// Column `i` is the unit twist of joint `i` (for a mimic joint, its twist times its multiplier
/// is added to its master's column instead) (paper Eq. 6–9: the joint's twist matrix
/// transported by the similarity transform of the frames before it, then unskewed):
/// revolute `[z_i; p_i × z_i]`, prismatic `[0; z_i]` in the spatial frame, with `z_i` the
/// joint axis and `p_i` the joint origin in the base frame; a spherical joint has three
/// columns `[r_c; p_i × r_c]`, `r_c` the moved joint frame's axes (its rates are the local
/// angular velocity, see [`JointKind`]). Allocation-free.
///
/// Identity: `J_spatial = Ad(base_from_tip) J_body`, and `J q̇` is the twist of the tip
/// obtained by differentiating [`forward_kinematics`] along `q̇`.
pub fn compute_jacobian<'d>(
    model: &ArmModel,
    data: &'d mut ArmData,
    frame: JacobianFrame,
) -> Result<&'d Matrix6xX<f64>> {
    check_data(model, data)?;
    // Reference point for `v` (None: the base origin) and whether to rotate into tip axes.
    let (point, body) = match frame {
        JacobianFrame::Spatial => (None, false),
        JacobianFrame::Aligned => (Some(*data.tip.translation()), false),
        JacobianFrame::AlignedAt(p) => (Some(p), false),
        JacobianFrame::Body => (Some(*data.tip.translation()), true),
    };
    let tip_rot_t = data.tip.rotation().matrix().transpose();
    let folded = !model.direct_columns();
    if folded {
        data.jacobian.fill(0.0);
    }
    for (i, joint) in model.joints().iter().enumerate() {
        let f = &data.frames[i + 1];
        if joint.kind == JointKind::Spherical {
            // Local angular velocity: column c is the rotation about the moved frame's axis c
            // through the centre (orthonormal columns: no chart singularity).
            let (c0, _, _) = model.coupling(i);
            let lever = match point {
                Some(p) => p - f.translation(),
                None => -f.translation(),
            };
            let r = f.rotation().matrix();
            for a in 0..3 {
                let z: Vector3<f64> = r.column(a).into_owned();
                let (mut w, mut v) = (z, z.cross(&lever));
                if body {
                    w = tip_rot_t * w;
                    v = tip_rot_t * v;
                }
                let mut col = data.jacobian.column_mut(c0 + a);
                col.fixed_rows_mut::<3>(0).copy_from(&w);
                col.fixed_rows_mut::<3>(3).copy_from(&v);
            }
            continue;
        }
        let z = f.rotation().rotate(&joint.axis);
        let (mut w, mut v) = match joint.kind {
            JointKind::Revolute => {
                let lever = match point {
                    Some(p) => p - f.translation(),
                    None => -f.translation(),
                };
                // v of the body point at `point`: ω × (point − p_i).
                (z, z.cross(&lever))
            }
            JointKind::Prismatic => (Vector3::zeros(), z),
            JointKind::Spherical => unreachable!("handled above"),
        };
        if body {
            w = tip_rot_t * w;
            v = tip_rot_t * v;
        }
        if folded {
            // q_i = m q_c + b: the joint's twist enters its coordinate's column times m.
            let (c, m, _) = model.coupling(i);
            let mut col = data.jacobian.column_mut(c);
            let (top, bottom) = (
                col.fixed_rows::<3>(0) + w * m,
                col.fixed_rows::<3>(3) + v * m,
            );
            col.fixed_rows_mut::<3>(0).copy_from(&top);
            col.fixed_rows_mut::<3>(3).copy_from(&bottom);
        } else {
            let mut col = data.jacobian.column_mut(i);
            col.fixed_rows_mut::<3>(0).copy_from(&w);
            col.fixed_rows_mut::<3>(3).copy_from(&v);
        }
    }
    Ok(&data.jacobian)
}

/// [`forward_kinematics`] then [`compute_jacobian`]: the 6×n Jacobian at `q` in `frame`.
///
/// ```
/// use hd2_core::arm::{jacobian, ArmData, ArmModel, DhConvention, DhRow, JacobianFrame};
/// let rows = [DhRow::revolute(0.0, 1.0, 0.0, 0.0), DhRow::revolute(0.0, 1.0, 0.0, 0.0)];
/// let arm = ArmModel::from_dh("2R", &rows, DhConvention::Standard, None).unwrap();
/// let mut data = ArmData::new(&arm);
/// // Stretched along x: both joints move the tip along +y, at speeds 2 and 1.
/// let j = jacobian(&arm, &mut data, &[0.0, 0.0], JacobianFrame::Aligned).unwrap();
/// assert!((j[(4, 0)] - 2.0).abs() < 1e-15 && (j[(4, 1)] - 1.0).abs() < 1e-15);
/// ```
pub fn jacobian<'d>(
    model: &ArmModel,
    data: &'d mut ArmData,
    q: &[f64],
    frame: JacobianFrame,
) -> Result<&'d Matrix6xX<f64>> {
    forward_kinematics(model, data, q)?;
    compute_jacobian(model, data, frame)
}
