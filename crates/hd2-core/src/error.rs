//! The one error type of `hd2-core`.

/// Everything in `hd2-core` that can fail on user input returns this error.
///
/// Variants carry structured fields so that callers (the CLI, the Python bindings) can build
/// their own messages; `Display` already names the offending quantity and the violated
/// condition.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An input holds NaN or an infinity.
    #[error("{what} contains a non-finite value (NaN or infinity)")]
    NotFinite {
        /// What was being read, e.g. `"rotation matrix"`.
        what: &'static str,
    },
    /// A rotation matrix is not orthonormal within the tolerance.
    #[error(
        "{what} is not orthonormal: max |RᵀR − I| = {deviation:.3e} exceeds the tolerance {tolerance:.1e}"
    )]
    NotOrthonormal {
        /// What was being read.
        what: &'static str,
        /// Largest absolute entry of `RᵀR − I`.
        deviation: f64,
        /// The tolerance that was applied.
        tolerance: f64,
    },
    /// An orthonormal matrix with determinant −1 (a reflection) was given as a rotation.
    #[error("{what} is a reflection, not a rotation: det = {det:.6}")]
    NotProperRotation {
        /// What was being read.
        what: &'static str,
        /// Its determinant.
        det: f64,
    },
    /// A 4×4 matrix does not have the last row of its kind.
    #[error("{what} has last row {row:?}, expected {expected:?}")]
    BadLastRow {
        /// What was being read, e.g. `"homogeneous transform"` or `"se(3) matrix"`.
        what: &'static str,
        /// The row found.
        row: [f64; 4],
        /// The row required: `[0, 0, 0, 1]` for SE(3), `[0, 0, 0, 0]` for se(3).
        expected: [f64; 4],
    },
    /// A 3×3 block that must be skew-symmetric is not.
    #[error(
        "{what} is not skew-symmetric: max |W + Wᵀ| = {deviation:.3e} exceeds the tolerance {tolerance:.1e}"
    )]
    NotSkewSymmetric {
        /// What was being read.
        what: &'static str,
        /// Largest absolute entry of `W + Wᵀ`.
        deviation: f64,
        /// The tolerance that was applied.
        tolerance: f64,
    },
    /// A vector argument has the wrong length.
    #[error("{what}: expected {expected} values, got {got}")]
    WrongLength {
        /// What was being read, e.g. `"joint vector q"`.
        what: &'static str,
        /// The length the model requires.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// One entry of a per-joint input is NaN or infinite.
    #[error("{what}: value {value} for joint {index} ('{joint}') is not finite")]
    NotFiniteJoint {
        /// What was being read, e.g. `"joint vector q"`.
        what: &'static str,
        /// Index of the joint (0-based).
        index: usize,
        /// Name of the joint.
        joint: String,
        /// The offending value.
        value: f64,
    },
    /// A model description is inconsistent; `reason` says where and why.
    #[error("invalid model: {reason}")]
    InvalidModel {
        /// Names the element (row, joint, link) and the violated condition.
        reason: String,
    },
    /// A matrix that must have full rank does not, at this configuration.
    #[error("singular configuration: {what} has rank {rank}, needs {expected}")]
    Singular {
        /// Which matrix.
        what: &'static str,
        /// Its numerical rank.
        rank: usize,
        /// The rank required.
        expected: usize,
    },
    /// An iterative solver stopped before meeting its tolerance.
    #[error("{what} did not converge: residual {residual:.3e} after {iterations} iterations")]
    NotConverged {
        /// Which solve (e.g. `"assembly"`, `"inverse kinematics of arm 'B'"`).
        what: String,
        /// Iterations run.
        iterations: usize,
        /// Final residual (rad and length-scaled metres, max norm).
        residual: f64,
    },
    /// Assembly from motor readings had to move the floated motors further than the readings'
    /// consistency allows ([`crate::device::AssemblyOptions::max_floated_motion`]).
    #[error(
        "assembly would move motor '{joint}' by {largest:.4}, and the motors by {moved:.4} in all \
         (the smallest correction of the readings that closes the loop; rad, or m over the length \
         scale), more than the {limit} the motor readings allow \
         (AssemblyOptions::max_floated_motion): the readings are inconsistent, or the start lies on \
         another assembly branch — give a guess near the solution, or allow the move"
    )]
    FloatedMotorMoved {
        /// The label (`A.q1`) of the motor that would move furthest.
        joint: String,
        /// How far that motor would move (rad, or m divided by the length scale).
        largest: f64,
        /// The whole correction's size: the weighted 2-norm of every floated motor's move (the
        /// quantity compared with the limit).
        moved: f64,
        /// The tolerance it exceeds.
        limit: f64,
    },
    /// A requested pose is outside the reach of an arm.
    #[error("unreachable pose: {reason}")]
    Unreachable {
        /// Which arm and why.
        reason: String,
    },
    /// A solution violates a joint limit.
    #[error("joint '{joint}' at {value:.6} violates its limits [{lower}, {upper}]")]
    LimitViolation {
        /// `arm.joint`.
        joint: String,
        /// The value found.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// An argument outside its domain (e.g. a negative tolerance); `reason` names it.
    #[error("invalid argument: {reason}")]
    InvalidArgument {
        /// Which argument, its value and what it must be.
        reason: String,
    },
    /// A workflow plan's argument is bad (a sweep's threshold, its axes, its size): `argument`
    /// is the plan's own name for it, so a frontend can name its flag or keyword beside it;
    /// `reason` names it too, and is the whole message.
    #[error("{reason}")]
    PlanArgument {
        /// The plan's name for the argument: `"threshold"`, `"axes"`, `"size"`, …
        argument: &'static str,
        /// Its value and what it must be.
        reason: String,
    },
    /// A name (parameter, key) that the model does not know.
    #[error("unknown {what} '{name}' (known: {known})")]
    UnknownName {
        /// What kind of name, e.g. `"design parameter"`.
        what: &'static str,
        /// The name given.
        name: String,
        /// A short list of the names (or patterns) that exist.
        known: String,
    },
    /// A direction vector has zero length, so it defines no axis.
    #[error("{what} has zero length and defines no direction")]
    ZeroVector {
        /// What was being read, e.g. `"rotation axis"`.
        what: &'static str,
    },
}

/// Shorthand for `Result<T, hd2_core::Error>`.
pub type Result<T> = core::result::Result<T, Error>;

/// A number as a message shows it (issue 25: `1e300` printed as 301 digits, `1e-300` as a row
/// of zeros): Rust's shortest round-trip digits, plain for `1e-4 ≤ |x| < 1e15` (and 0), in
/// scientific form beyond (`1e300`, `-2.5e-300`); NaN and ±∞ as `NaN`, `inf`, `-inf`.
/// `format!("got {}", Num(x))`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Num(pub f64);

impl core::fmt::Display for Num {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let x = self.0;
        if x == 0.0 || !x.is_finite() || (1e-4..1e15).contains(&x.abs()) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Num;

    #[test]
    fn numbers_in_messages_are_short_and_exact() {
        for (x, s) in [
            (1e300, "1e300"),
            (-1e-300, "-1e-300"),
            (2.5e-7, "2.5e-7"),
            (0.05, "0.05"),
            (-3.0, "-3"),
            (123_456.789, "123456.789"),
            (1e15, "1e15"),
            (0.0, "0"),
            (f64::NAN, "NaN"),
            (f64::NEG_INFINITY, "-inf"),
            (f64::MIN_POSITIVE / 4.0, "5.562684646268003e-309"),
        ] {
            assert_eq!(Num(x).to_string(), s);
            // Shortest round-trip digits: the text reads back to the same number.
            if x.is_finite() {
                assert_eq!(s.parse::<f64>().unwrap(), x);
            }
        }
    }
}
