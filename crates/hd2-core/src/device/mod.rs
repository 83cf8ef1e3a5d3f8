//! In-parallel devices: several serial arms whose tips hold one common handle (paper
//! Section 4, generalised to `N ≥ 2` arms and any number of idle motions).
//!
//! # Model, frames and orders
//!
//! Each arm `k` has a base pose `world_from_base[k]` and a constant `tip_from_handle[k]`, so
//! that its view of the handle frame is `H_k = world_from_base[k] · base_from_tip[k](q_k) ·
//! tip_from_handle[k]`. The loop is closed when every `H_k` equals `H_0` (full SE(3): the
//! handle is one rigid body). `{W}` is the paper's Eq. 11 frame: origin at `H_0`'s origin,
//! world axes; every twist below is expressed there (see
//! [`JacobianFrame::AlignedAt`](crate::arm::JacobianFrame::AlignedAt)).
//!
//! *Active* vector order: arm by arm, active joints in joint order. *Passive* order: arm by
//! arm, passive joints in joint order, minus the eliminated dependent ones.
//!
//! # Passive-joint elimination (Eq. 14–21), done right
//!
//! The loop equations `J^0 θ̇^0 = J^k θ̇^k` (`k = 1 … N−1`, Eq. 14) stack into
//! `J_p θ̇_p = J_a θ̇_a` (Eq. 16) with `J_a = [J_a^0, −J_a^k]`, `J_p = [−J_p^0, J_p^k]`
//! (6(N−1) rows). A passive joint whose twist equals or opposes another arm's at every
//! configuration (for the HD², `$6^B = ±$6^A`, the handle axis) is *dependent*: it only spins
//! the handle idly. Each group of joints on one shared line is one idle motion, so exactly
//! one joint per group — the group's last arm's — is frozen (Eq. 17: the gauge); with two
//! arms that is the paper's `θ6^B`.
//!
//! - `S = J_p⁺ J_a` (Eq. 18) is only a **left** inverse: exact when `J_a θ̇_a ∈ range(J_p)`.
//! - The left null space `n` of `J_p` (unit wrenches reciprocal to every passive joint: with
//!   `L6 = 0`, a force along the handle — the internal squeeze) gives the compatibility rows
//!   `c = nᵀ J_a`; admissible active rates satisfy `c θ̇_a = 0` (the condition the paper omits).
//! - `N` is an orthonormal basis of admissible rates; `J_T` (Eq. 21) maps active rates to the
//!   handle twist through any arm; only `J_T N` (the *device Jacobian*) is physical, and it is
//!   the same through every arm.
//! - The controlled outputs are the handle twist components orthogonal to the idle twists
//!   (for the HD²: `v` and the two `ω` components normal to the handle).
//!
//! The per-cycle [`update`] does all this in a preallocated [`DeviceData`] with a
//! rank-revealing QR and never allocates; [`DeviceModel::analyze`] adds SVD-based measures.

pub(crate) mod analysis;
mod capability;
pub(crate) mod classify;
mod data;
mod dynamics;
mod home;
mod model;
mod modes;
mod position;
mod preset;
mod sensitivity;
mod servo;
mod simulate;
mod statics;
mod update;

pub use analysis::{
    Analysis, CLOSURE_TOLERANCE, Classification, Conditioning, DeviceInfo, Mobility,
    PARALLEL_TOLERANCE, RANK_TOLERANCE, SINGULAR_TOLERANCE, SingularValues,
};
pub use capability::{ForceCapability, force_capability};
pub use dynamics::{ApparentInertia, GravityHold, apparent_inertia, gravity_torques, mass_matrix};
pub use model::{
    DependentTwist, DeviceArm, DeviceModel, MAX_ARMS, MAX_DEVICE_JOINTS, NamedTwist, PathDefaults,
    Task, handle_axis,
};
pub use modes::{AssemblyMode, AssemblyModes, ModeSearch};
pub(crate) use position::fit_limits;
pub use position::{AssemblyOptions, DeviceState, handle_rotation};
pub use preset::Hd2Dimensions;
pub use sensitivity::{
    MeasureSensitivity, Sensitivity, SensitivityRecord, SensitivityReport, ToleranceContribution,
    ToleranceSpec, is_length_parameter,
};
pub use servo::{Servo, ServoStep};
pub use simulate::{Motion, SimulationOptions, Simulator, forward_dynamics};
pub use statics::{Statics, torques, wrench};
pub(crate) use update::update_for_rates;
pub use update::{DeviceData, compute_system_jacobian, update};
