//! The one singularity classifier, shared by [`DeviceModel::analyze`](super::DeviceModel::analyze)
//! and the workspace evaluator: what counts as a lost direction, and which class a
//! configuration is.

/// Relative threshold below which a (dimensionless) singular value of the controlled device
/// Jacobian `D` counts as zero (a lost controlled direction: class serial), judged against the
/// device's own scale (the largest singular value at home; 1 without a home), so a uniform
/// collapse of every direction is a loss too. Its inverse bounds the motor-to-handle gain
/// relative to home (beyond it: a parallel singularity).
pub const SINGULAR_TOLERANCE: f64 = 1e-6;

/// What kind of configuration this is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Classification {
    /// Every controlled direction can be produced and the actives hold the handle.
    Regular,
    /// The device loses a controlled handle direction: `D` singular (an arm stretched), or
    /// fewer admissible rates than the device's generic controlled count (a U-joint locked with
    /// the forearm along the handle: `J_p`'s null motion is idle, but it takes a compatibility
    /// row and so a controlled direction with it).
    Serial,
    /// Passive joints can move the handle with the motors locked (uncontrolled motion).
    Parallel,
    /// Passive joints can move with the motors locked, but only idly: the handle stays put.
    IdlePassiveMotion,
}

crate::names::named_enum!(Classification, "classification", {
    Regular => "regular",
    Serial => "serial",
    Parallel => "parallel",
    IdlePassiveMotion => "idle",
});

/// What the passive joints can do with the motors locked (the null space of `J_p`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum PassiveMotion {
    /// `J_p` has full column rank: the motors hold every passive joint.
    None,
    /// Passives can move, but only idly (the controlled handle twist stays zero).
    Idle,
    /// Passives can move the handle: an uncontrolled motion.
    MovesHandle,
}

/// The one rule for a lost direction of a map with the singular values `sv` (descending,
/// dimensionless): none at all, or the smallest at or below [`SINGULAR_TOLERANCE`] times
/// `reference`, the device's own scale (its largest at home). Judged by scale, not by ratio: a
/// uniform collapse of every singular value (all legs of a delta stretched) is a lost direction
/// although σ_min / σ_max stays finite, and a pose near a parallel singularity, where σ_max
/// grows without bound, has lost nothing (its unbounded gain is the parallel test's,
/// [`DeviceData::parallel_singular`](super::DeviceData::parallel_singular)).
#[must_use]
pub(crate) fn direction_lost(sv: &[f64], reference: f64) -> bool {
    match sv.last() {
        Some(&min) => min.is_nan() || min <= SINGULAR_TOLERANCE * reference.max(1e-300),
        None => true,
    }
}

/// Whether a matrix with `cols` columns and the singular values `sv` (descending) loses a
/// column: fewer values than columns, or one at or below [`SINGULAR_TOLERANCE`] times the
/// largest. A matrix with no columns loses none.
#[must_use]
pub(crate) fn columns_deficient(sv: &[f64], cols: usize) -> bool {
    let top = sv.first().copied().unwrap_or(0.0);
    cols > 0 && (sv.len() < cols || sv.iter().any(|&x| x <= SINGULAR_TOLERANCE * top))
}

/// The class of a configuration: a passive motion that moves the handle is a parallel
/// singularity; else a lost controlled direction is a serial one; else an idle passive motion
/// is idle; else regular.
#[must_use]
pub(crate) fn classify(passive: PassiveMotion, device_direction_lost: bool) -> Classification {
    match (passive, device_direction_lost) {
        (PassiveMotion::MovesHandle, _) => Classification::Parallel,
        (_, true) => Classification::Serial,
        (PassiveMotion::Idle, false) => Classification::IdlePassiveMotion,
        (PassiveMotion::None, false) => Classification::Regular,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rules_by_hand() {
        assert!(direction_lost(&[], 1.0) && direction_lost(&[0.0, 0.0], 1.0));
        assert!(direction_lost(&[1.0, 1e-7], 1.0) && !direction_lost(&[1.0, 1e-5], 1.0));
        // A uniform collapse: every value 1e-16 of the device's scale, ratio 2 (issue 22).
        assert!(direction_lost(&[4e-16, 3e-16, 2e-16], 3.0));
        assert!(!direction_lost(&[4e-16, 3e-16, 2e-16], 1e-15));
        assert!(!direction_lost(&[0.5, 0.2], 3.0) && direction_lost(&[0.5, 2e-6], 3.0));
        // Near a parallel singularity σ_max grows as 1/distance: nothing is lost (issue 25).
        assert!(!direction_lost(&[4e7, 2.7, 0.33], 3.0) && direction_lost(&[0.0, 0.0], 3.0));
        assert!(columns_deficient(&[1.0, 0.5], 3) && columns_deficient(&[1.0, 1e-9], 2));
        assert!(!columns_deficient(&[1.0, 0.5], 2) && !columns_deficient(&[], 0));
        assert_eq!(
            classify(PassiveMotion::MovesHandle, false),
            Classification::Parallel
        );
        assert_eq!(classify(PassiveMotion::Idle, true), Classification::Serial);
        assert_eq!(
            classify(PassiveMotion::Idle, false),
            Classification::IdlePassiveMotion
        );
        assert_eq!(
            classify(PassiveMotion::None, false),
            Classification::Regular
        );
    }
}
