//! DH parameter sensitivities of a serial arm (robot calibration's identification Jacobian):
//! the tip twist produced by a change of each `α_i, a_i, d_i, θ_i`, exact from the twist
//! machinery.

use nalgebra::{Matrix6xX, Vector3};

use super::model::{ArmModel, DhConvention, JointKind};
use crate::error::{Error, Result};
use crate::lie::{Se3, So3, Twist};

/// The 6 × 4n matrix of tip twists per unit change of each DH parameter, columns
/// `[α_0, a_0, d_0, θ_0, α_1, …]` (row order as in the table), in the aligned frame at the tip
/// (`[ω; ṗ_tip]`, base axes — the frame of [`JacobianFrame::Aligned`](super::JacobianFrame)).
///
/// Each DH row is a product of elementary transforms `exp(s p)` (`Rz(θ)`: `s = [z; 0]`,
/// `Tz(d)`: `[0; z]`, `Tx(a)`: `[0; x]`, `Rx(α)`: `[x; 0]`); a change `δp` moves the tip by the
/// spatial twist `Ad(T_prefix) s δp`, `T_prefix` the product up to and including that factor
/// (`Ad(exp(s p)) s = s`), which is then shifted to the tip point.
///
/// Identity: column `j` equals the derivative of [`ArmModel::forward`] with respect to the
/// parameter (the tests check it by central differences). Errors for arms not built from DH.
pub fn parameter_jacobian(arm: &ArmModel, q: &[f64]) -> Result<(Vec<String>, Matrix6xX<f64>)> {
    arm.check_q(q)?;
    let dh = arm.dh().ok_or_else(|| Error::InvalidModel {
        reason: format!(
            "arm '{}' was not built from a DH table: no DH parameters to differentiate",
            arm.name()
        ),
    })?;
    let n = dh.rows.len();
    let mut spatial = vec![Twist::zero(); 4 * n];
    let mut t = Se3::identity();
    let (x, z) = (Vector3::x(), Vector3::z());
    let rot = |axis: Vector3<f64>| Twist::new(axis, Vector3::zeros());
    let lin = |axis: Vector3<f64>| Twist::new(Vector3::zeros(), axis);
    for (i, r) in dh.rows.iter().enumerate() {
        // Row i is joint i; its variable is m · q[c] + b (a coupled row follows its master).
        let (c, m, b) = arm.coupling(i);
        let var = || m * q[c] + b;
        let (theta, d) = match r.kind {
            JointKind::Revolute => (r.theta + var(), r.d),
            JointKind::Prismatic => (r.theta, r.d + var()),
            JointKind::Spherical => (r.theta, r.d),
        };
        let ball = (r.kind == JointKind::Spherical).then(|| {
            Se3::new(
                So3::exp(&Vector3::new(q[c], q[c + 1], q[c + 2])),
                Vector3::zeros(),
            )
        });
        if dh.convention == DhConvention::Standard
            && let Some(b) = ball
        {
            t = t * b;
        }
        // Factors in order with (column, unit twist); columns: 4i + {0: α, 1: a, 2: d, 3: θ}.
        let factors: [(usize, Twist, Se3); 4] = match dh.convention {
            DhConvention::Standard => [
                (3, rot(z), Se3::new(So3::rz(theta), Vector3::zeros())),
                (2, lin(z), Se3::from_translation(z * d)),
                (1, lin(x), Se3::from_translation(x * r.a)),
                (0, rot(x), Se3::new(So3::rx(r.alpha), Vector3::zeros())),
            ],
            DhConvention::Modified => [
                (0, rot(x), Se3::new(So3::rx(r.alpha), Vector3::zeros())),
                (1, lin(x), Se3::from_translation(x * r.a)),
                (3, rot(z), Se3::new(So3::rz(theta), Vector3::zeros())),
                (2, lin(z), Se3::from_translation(z * d)),
            ],
        };
        for (col, s, f) in factors {
            t = t * f;
            spatial[4 * i + col] = t.act_twist(&s);
        }
        if dh.convention == DhConvention::Modified
            && let Some(b) = ball
        {
            t = t * b;
        }
    }
    let tip = t * dh.extra_tip;
    let p = tip.translation();
    let mut out = Matrix6xX::zeros(4 * n);
    for (c, s) in spatial.iter().enumerate() {
        let v = s.linear + s.angular.cross(p);
        out.fixed_view_mut::<3, 1>(0, c).copy_from(&s.angular);
        out.fixed_view_mut::<3, 1>(3, c).copy_from(&v);
    }
    let names = (0..n)
        .flat_map(|i| ["alpha", "a", "d", "theta"].map(|k| format!("row{i}.{k}")))
        .collect();
    Ok((names, out))
}
