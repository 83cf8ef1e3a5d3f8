//! `hd2-core`: the kinematics of in-parallel haptic devices, after Lee, Narayanan, Mendel,
//! Krovi and Karam, "Kinematics Analysis of In-Parallel 5 DOF Haptic Device" (the Quanser HD²).
//!
//! This crate holds the math only: no I/O, no Python, no command line. Layers, as in
//! Pinocchio: [`lie`] holds the value types (SO(3), SE(3), twists, wrenches); later modules
//! hold immutable models, their preallocated data and the algorithms over both ([`arm`],
//! [`device`]); [`track`] runs the paper's tracking simulation, [`workspace`] the sweeps and
//! [`design`] the design exploration. Every result is a typed value that serialises (serde) to
//! the one key list the CLI's JSON files, Python's dicts and the logs' metadata share; enum
//! names are defined once ([`names`]).
//!
//! # Conventions
//! Twists are `[ω; v]`, wrenches `[m; f]`; see [`lie`'s conventions](lie#conventions).
//!
//! # Paper symbols
//!
//! | Paper | Meaning | Code | Eq. |
//! |---|---|---|---|
//! | `ω̂`, `[ω]×` | skew-symmetric matrix of a vector | [`lie::skew`] | 2 |
//! | unskew | its inverse | [`lie::unskew`], [`lie::try_unskew`] | 3 |
//! | `$`, `ξ = [ω; v]` | twist | [`lie::Twist`] | 2–3 |
//! | `ξ̂` | 4×4 twist matrix | [`lie::Twist::hat`], [`lie::Twist::vee`] | 2–3 |
//! | `e^{θ ξ̂}` | exponential of a twist | [`lie::Se3::exp`], [`lie::So3::exp`] | 1 |
//! | `A`, `ⁱA_j` | homogeneous transform | [`lie::Se3`] | 1 |
//! | `A ξ̂ A⁻¹` | similarity transform of a twist | [`lie::Se3::adjoint`], [`lie::Se3::act_twist`] | 5 |
//! | `[m; f]` | wrench | [`lie::Wrench`] | — |
//! | `Ad*` | co-adjoint (wrench transport) | [`lie::Se3::coadjoint`], [`lie::Se3::act_wrench`] | — |
//! | `ad(ξ)` | Lie bracket matrix | [`lie::Twist::ad`], [`lie::Twist::bracket`] | — |
//! | `J_l`, `J_r` | Jacobians of exp | [`lie::Se3::left_jacobian`], [`lie::Se3::right_jacobian`] | — |
//! | `α_i, a_i, d_i, θ_i` | DH row | [`arm::DhRow`], [`arm::DhConvention`] | Table 1 |
//! | `θ_i,ini` | joint offset | [`arm::Joint::offset`] | Table 1 |
//! | `A_i`, `ⁱ⁻¹A_i` | link transform | [`arm::Joint::placement`] and the joint motion | 1 |
//! | `⁰A_i` | joint frame in the base | [`arm::ArmData::frames`] | 4–9 |
//! | `⁰A₆` (`= ⁰A₇`) | tip pose | [`arm::ArmData::tip`], [`arm::ArmModel::forward`] | 10 |
//! | `$_i` | joint twist (column `i`) | [`arm::compute_jacobian`] | 6–9 |
//! | `J` in `{W}` | aligned Jacobian `[ω; ṗ]` | [`arm::JacobianFrame::Aligned`] | 11 |
//! | `T = Ȧ A⁻¹` | spatial Jacobian | [`arm::JacobianFrame::Spatial`] | 4 |
//! | `{W}` | handle point of arm A, world axes | [`device`] (module docs) | 11 |
//! | `J^A, J^B` in `{W}` | arm twist Jacobians | [`device::DeviceData::arm_jacobian`] | 12–14 |
//! | `$6^B = ±$6^A` | dependent twists | [`device::DependentTwist`], [`device::DeviceModel::dependent_twists`] | 15, 17 |
//! | `J_p` | passive Jacobian | [`device::DeviceData::passive_jacobian`] | 16 |
//! | `J_a` | active Jacobian | [`device::DeviceData::active_jacobian`] | 16 |
//! | `S` (`J_p⁻¹ J_a`, read as `J_p⁺ J_a`) | passive rate map | [`device::DeviceData::passive_rate_map`] | 18 |
//! | — (omitted by the paper) | internal wrench `n`, compatibility `c = nᵀ J_a` | [`device::DeviceData::internal_wrench`], [`device::DeviceData::compatibility`] | — |
//! | — | admissible basis `N` | [`device::DeviceData::admissible_basis`] | — |
//! | `J_T` | system Jacobian through an arm | [`device::DeviceData::system_jacobian`], [`device::compute_system_jacobian`] | 19–21 |
//! | `J_T N` | device Jacobian | [`device::DeviceData::device_jacobian`] | — |
//! | `J_ω`, `J_v` | rows 1–3, 4–6 of the device Jacobian | [`device::Analysis::omega_jacobian`], [`device::Analysis::velocity_jacobian`] | 22 |
//! | `τ = Jᵀ F` | statics | [`device::torques`], [`device::wrench`] | — |
//! | `x = R sin t, y = R cos t, z = cos 2t` | the paper's path | [`track::Trajectory::Paper`] | §5.1 |
//! | `θ̇_a = J_v⁺ ẋ` | Eq. 23 taken literally | [`track::Controller::Paper`] | 23 |
//! | — | the admissible law `N (J_v N)⁺ (ẋ_d + K e)` | [`track::Controller::Admissible`] | — |
//! | constraint error | loop-closure errors from both arms | [`track::StepRecord`] | Fig. 8 |
//! | — | the one run loop and its observer | [`track::TrackPlan`], [`track::TrackObserver`], [`track::TrackSummary`] | §5.1 |
//! | "workspace" (promised, not shown) | poses × measures, the sweep and its summary | [`workspace::SweepPlan`], [`workspace::SweepObserver`], [`workspace::Evaluator`], [`workspace::PoseMeasures`], [`workspace::WorkspaceSummary`] | §1 |
//! | "design sensitivities" (promised) | handle twist per DH / base parameter | [`arm::parameter_jacobian`], [`device::DeviceModel::sensitivity`] | §1 |
//! | — | `∂σ_min/∂p`, `∂κ/∂p` | [`device::DeviceModel::measure_sensitivity`] | — |
//! | — | first-order tolerance bound `Σ ‖v_j‖ t_j` | [`device::Sensitivity::tolerance_bound`], [`device::Sensitivity::contributions`], [`device::SensitivityReport`], [`workspace::TolerancePlan`] | — |
//! | "symbolic equations" (Maple, §1) | closed forms of FK, twists, `J^A`, `J^B`, closure, `c`; the `$6` identity; factored `det J_a` and serial / wrist-lock conditions; LaTeX and generated Rust / C / Python | Python `hd2.symbolic` (`Model.forward`, `jacobian`, `closure`, `compatibility`, `dependency`, `singularities`, `code`) | 4–21 |
//! | — (the paper has no dynamics) | link mass `m`, centre `c`, inertia `Ī` about `c`; the 6×6 spatial inertia on `[ω; v]` | [`lie::Inertia`], [`arm::ArmModel::with_inertias`], [`arm::ArmModel::with_armature`] (rotor `J G²`) | — |
//! | — | `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)` of one arm: RNEA, CRBA, gravity torques | [`arm::rnea`], [`arm::mass_matrix`], [`arm::gravity_torques`] | — |
//! | — | the closed chain's admissible motions `W = [N; S N]`, gravity hold `τ = N Nᵀ (g_a + Sᵀ g_p)` and its idle torque, `M_a = Wᵀ M W` | [`device::gravity_torques`], [`device::GravityHold`], [`device::mass_matrix`], [`device::Servo::set_gravity`] | — |
//! | — | apparent inertia `Λ = (D M_a⁻¹ Dᵀ)⁻¹` on the controlled directions, the handle mobility | [`device::apparent_inertia`], [`device::ApparentInertia`] | — |
//! | — | `J̇ q̇` of one arm (the bias acceleration); the loop's `J_c q̈ = γ`, forward dynamics on `null(J_c)` (idle motions kept), RK4 with projection | [`arm::bias_acceleration`], [`device::forward_dynamics`], [`device::Motion`], [`device::Simulator`], [`device::SimulationOptions`] | — |
//! | — | force polytope of the torque limits: inscribed radius (isotropic force), farthest vertex | [`device::force_capability`], [`device::ForceCapability`] | — |
//! | — | maps of the apparent mass and the force capability over a grid | [`workspace::DynamicsPlan`], [`workspace::DynamicsAt`], [`workspace::DynamicsSummary`] | — |
//! | `L1 … L7`, spacing (design) | design parameters, space, score, Pareto front | [`design::DesignParameter`], [`design::DesignSpace`], [`design::score`], [`design::pareto_front`] | — |
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod arm;
pub mod budget;
pub mod design;
pub mod device;
pub mod error;
pub mod haptic;
pub mod lie;
mod linalg;
pub mod names;
pub mod record;
mod serialize;
pub mod track;
pub mod workspace;

pub use error::{Error, Num, Result};
