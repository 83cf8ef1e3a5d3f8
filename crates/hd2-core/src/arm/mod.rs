//! Serial arms: an immutable [`ArmModel`], its preallocated [`ArmData`], and the algorithms
//! over both ([`forward_kinematics`], [`compute_jacobian`]), as in Pinocchio's
//! `Model`/`Data` split, and the arm's rigid-body dynamics ([`rnea`], [`mass_matrix`],
//! [`gravity_torques`]). The algorithms never allocate.
//!
//! # The generic joint form
//!
//! Every arm, whatever it was built from (standard DH, modified DH, URDF), is stored as a list
//! of joints, each with a fixed `placement`, a unit `axis` and a `kind`. Joint frames are
//!
//! ```text
//! base_from_joint[i] = base_from_joint[i−1] · placement[i] · motion[i](q[i] + offset[i])
//! base_from_tip      = base_from_joint[n] · tip
//! ```
//!
//! with `motion = exp([axis; 0] θ)` for a revolute joint and a translation `axis · d` for a
//! prismatic one. This is Pinocchio's `oMi = oMparent · jointPlacement · jointMotion(q)`
//! (`data.oMi`, universe first); `base_from_joint[0]` is the base itself.
//!
//! - **Standard DH** rows `(α, a, d, θ)`, `A_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)`: the motion
//!   is the `Rz`/`Tz` part of row `i`; the rest of row `i` becomes the placement of joint
//!   `i + 1` (or the tip). Joint frame `i` is DH frame `{i−1}` moved by joint `i`; the tip
//!   frame is DH frame `{n}` (times the optional extra `tip`).
//! - **Modified DH** rows `(α_{i−1}, a_{i−1}, d_i, θ_i)`,
//!   `A_i = Rx(α_{i−1}) Tx(a_{i−1}) Rz(θ_i) Tz(d_i)`: joint frame `i` is Craig's frame `{i}`.
//! - In a row, the joint variable adds to `θ` (revolute) or to `d` (prismatic); the row's own
//!   value is the joint's constant `offset` (the paper's `θ_i,ini`).
//!
//! Limits, when present, bound the joint variable `q` (not `q + offset`). Forward kinematics
//! ignores them; inverse kinematics honours them.

mod algorithms;
mod dynamics;
pub(crate) mod ik;
mod model;
mod sensitivity;

pub use algorithms::{JacobianFrame, compute_jacobian, forward_kinematics, jacobian};
pub use dynamics::{STANDARD_GRAVITY, bias_acceleration, gravity_torques, mass_matrix, rnea};
pub use ik::ArmIk;
pub use model::{
    ActuatorLimits, ArmData, ArmModel, DhConvention, DhDescription, DhRow, Joint, JointKind, Mimic,
};
pub use sensitivity::parameter_jacobian;
