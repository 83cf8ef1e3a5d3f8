//! Desired handle paths.

use std::f64::consts::PI;

use nalgebra::Vector3;

use crate::device::DeviceModel;
use crate::error::{Error, Result};

/// The built-in trajectories by name, as the CLI (`--trajectory paper|hold`) and Python
/// (`trajectory="paper"`) take them; a CSV file or an array of samples is the third way.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrajectoryKind {
    /// The paper's path ([`Trajectory::Paper`]), centred on the home handle point.
    Paper,
    /// Hold the home handle point ([`Trajectory::Hold`]).
    Hold,
    /// A circle about the home handle point ([`Trajectory::Circle`]), in the plane the device
    /// moves in (a planar device) or normal to its home handle axis.
    Circle,
}

crate::names::named_enum!(TrajectoryKind, "trajectory", {
    Paper => "paper",
    Hold => "hold",
    Circle => "circle",
});

/// A desired path of the handle point (world frame), with its velocity.
#[derive(Clone, Debug, PartialEq)]
pub enum Trajectory {
    /// The paper's path `x = R sin t, y = R cos t, z = cos 2t`, `t ∈ [0, 2π]`, in paper units
    /// scaled by `scale` (m per unit) and centred on `centre`:
    /// `x_d(t) = centre + scale · (R sin t, R cos t, cos 2t)`.
    Paper {
        /// Metres per paper unit (default 0.05: the paper's unit cannot be metres for 0.21 m links).
        scale: f64,
        /// `R` in paper units (default 1).
        radius: f64,
        /// Centre of the path (default: the device's nominal handle point).
        centre: Vector3<f64>,
        /// Duration (s; default 2π).
        duration: f64,
    },
    /// Samples `(t_i, x_i)`, linearly interpolated (velocity: the segment's slope), with an
    /// optional handle axis used for the start pose.
    Samples {
        /// Strictly increasing times (s), starting anywhere.
        t: Vec<f64>,
        /// Points (m).
        x: Vec<Vector3<f64>>,
        /// Optional handle axes (unit vectors) at the samples.
        axis: Option<Vec<Vector3<f64>>>,
    },
    /// A circle `x_d(t) = centre + radius (sin t · e1 + cos t · e2)`, `t ∈ [0, duration]`
    /// (the paper path's horizontal part, in any plane).
    Circle {
        /// Radius (m).
        radius: f64,
        /// Centre (m).
        centre: Vector3<f64>,
        /// First in-plane unit direction.
        e1: Vector3<f64>,
        /// Second in-plane unit direction, orthogonal to `e1`.
        e2: Vector3<f64>,
        /// Duration (s; default 2π: one turn).
        duration: f64,
    },
    /// Hold a constant point for `duration` seconds.
    Hold {
        /// The point (m).
        point: Vector3<f64>,
        /// Duration (s).
        duration: f64,
    },
}

impl Trajectory {
    /// The paper's path with the default scale (0.05 m per unit), `R = 1`, `t ∈ [0, 2π]`.
    #[must_use]
    pub fn paper(centre: Vector3<f64>) -> Self {
        Self::Paper {
            scale: 0.05,
            radius: 1.0,
            centre,
            duration: 2.0 * PI,
        }
    }

    /// A built-in trajectory on `model`, centred on its home handle point: the paper's path
    /// at `scale` m per paper unit for `duration` s (default 2π), or a hold of the point for
    /// `duration` s (default 1). This is the one place that chooses and validates them for the
    /// CLI and Python.
    ///
    /// `kind` and `scale` default to the device's own ([`DeviceModel::path_defaults`]: a
    /// device file's `track = { trajectory = …, scale = … }`), then to the paper's path at
    /// 0.05 m per unit. A circle's radius is `scale` (one paper unit), its plane the one a
    /// planar device moves in, else the plane normal to the home handle axis.
    pub fn preset(
        model: &DeviceModel,
        kind: Option<TrajectoryKind>,
        scale: Option<f64>,
        duration: Option<f64>,
    ) -> Result<Self> {
        let invalid = |reason: String| Err(Error::InvalidArgument { reason });
        let defaults = model.path_defaults();
        let kind = match (kind, &defaults.trajectory) {
            (Some(k), _) => k,
            (None, Some(name)) => name.parse()?,
            (None, None) => TrajectoryKind::Paper,
        };
        if let Some(sc) = scale
            && !(sc.is_finite() && sc > 0.0)
        {
            return invalid(format!("scale must be positive, got {}", crate::Num(sc)));
        }
        let scale = scale.or(defaults.scale).unwrap_or(0.05);
        if let Some(d) = duration
            && !(d.is_finite() && d > 0.0)
        {
            return invalid(format!(
                "duration must be a positive number of seconds, got {}",
                crate::Num(d)
            ));
        }
        let home = model.home_handle()?.ok_or_else(|| Error::InvalidModel {
            reason: "the device has no home configuration to centre the trajectory on \
                     (give `nominal` in the device file)"
                .into(),
        })?;
        let centre = *home.translation();
        Ok(match kind {
            TrajectoryKind::Paper => {
                if !(scale.is_finite() && scale > 0.0) {
                    return invalid(format!("scale must be positive, got {}", crate::Num(scale)));
                }
                Self::Paper {
                    scale,
                    radius: 1.0,
                    centre,
                    duration: duration.unwrap_or(2.0 * PI),
                }
            }
            TrajectoryKind::Circle => {
                if !(scale.is_finite() && scale > 0.0) {
                    return invalid(format!("scale must be positive, got {}", crate::Num(scale)));
                }
                let task = model.task();
                let normal = match task {
                    Some(t) if t.translations == 2 => t.normal,
                    _ => crate::device::handle_axis(&home),
                };
                let helper = if normal.y.abs() < 0.9 {
                    Vector3::y()
                } else {
                    Vector3::z()
                };
                let e1 = helper.cross(&normal).normalize();
                let e2 = normal.cross(&e1);
                Self::Circle {
                    radius: scale,
                    centre,
                    e1,
                    e2,
                    duration: duration.unwrap_or(2.0 * PI),
                }
            }
            TrajectoryKind::Hold => Self::Hold {
                point: centre,
                duration: duration.unwrap_or(1.0),
            },
        })
    }

    /// Checks the invariants every constructor establishes, for a trajectory built directly
    /// from its variants: finite parameters, positive duration, and for samples what
    /// [`Trajectory::from_samples`] requires. The simulation calls it before it starts.
    pub fn validate(&self) -> Result<()> {
        let bad = |reason: String| {
            Err(Error::InvalidArgument {
                reason: format!("trajectory: {reason}"),
            })
        };
        match self {
            Self::Paper {
                scale,
                radius,
                centre,
                duration,
            } => {
                if !(scale.is_finite()
                    && radius.is_finite()
                    && centre.iter().all(|c| c.is_finite()))
                {
                    return bad("the paper path's scale, radius and centre must be finite".into());
                }
                if !(duration.is_finite() && *duration > 0.0) {
                    return bad(format!("duration must be positive, got {duration:?}"));
                }
            }
            Self::Circle {
                radius,
                centre,
                e1,
                e2,
                duration,
            } => {
                let finite = |v: &Vector3<f64>| v.iter().all(|c| c.is_finite());
                if !(radius.is_finite() && finite(centre) && finite(e1) && finite(e2)) {
                    return bad("the circle's radius, centre and plane must be finite".into());
                }
                if (e1.norm() - 1.0).abs() > 1e-9
                    || (e2.norm() - 1.0).abs() > 1e-9
                    || e1.dot(e2).abs() > 1e-9
                {
                    return bad("the circle's e1 and e2 must be orthonormal".into());
                }
                if !(duration.is_finite() && *duration > 0.0) {
                    return bad(format!("duration must be positive, got {duration:?}"));
                }
            }
            Self::Hold { point, duration } => {
                if !point.iter().all(|c| c.is_finite()) {
                    return bad("the hold point must be finite".into());
                }
                if !(duration.is_finite() && *duration > 0.0) {
                    return bad(format!("duration must be positive, got {duration:?}"));
                }
            }
            Self::Samples { t, x, axis } => {
                Self::from_samples(t.clone(), x.clone(), axis.clone())?;
            }
        }
        Ok(())
    }

    /// Samples, validated: at least two, finite, strictly increasing times, matching lengths.
    pub fn from_samples(
        t: Vec<f64>,
        x: Vec<Vector3<f64>>,
        axis: Option<Vec<Vector3<f64>>>,
    ) -> Result<Self> {
        let bad = |reason: String| {
            Err(Error::InvalidModel {
                reason: format!("trajectory samples: {reason}"),
            })
        };
        if t.len() < 2 {
            return bad(format!("need at least 2 samples, got {}", t.len()));
        }
        if x.len() != t.len() || axis.as_ref().is_some_and(|a| a.len() != t.len()) {
            return bad("t, x (and axis) must have the same number of rows".into());
        }
        for (i, (ti, xi)) in t.iter().zip(&x).enumerate() {
            if !ti.is_finite() || !xi.iter().all(|v| v.is_finite()) {
                return bad(format!("row {i} is not finite"));
            }
            if i > 0 && *ti <= t[i - 1] {
                return bad(format!(
                    "time must increase strictly: row {i} has t = {ti} after {}",
                    t[i - 1]
                ));
            }
        }
        if let Some(a) = &axis
            && let Some(i) = a
                .iter()
                .position(|v| crate::lie::unit_direction(v).is_none())
        {
            return bad(format!("axis of row {i} is not a finite non-zero vector"));
        }
        Ok(Self::Samples {
            t,
            x,
            axis: axis.map(|a| {
                a.into_iter()
                    .map(|v| crate::lie::unit_direction(&v).unwrap_or(v))
                    .collect()
            }),
        })
    }

    /// Start time (0 for samples with no rows: see [`Trajectory::validate`]).
    #[must_use]
    pub fn start(&self) -> f64 {
        match self {
            Self::Samples { t, .. } => t.first().copied().unwrap_or(0.0),
            _ => 0.0,
        }
    }

    /// Duration (s; 0 for samples with fewer than two rows).
    #[must_use]
    pub fn duration(&self) -> f64 {
        match self {
            Self::Paper { duration, .. }
            | Self::Hold { duration, .. }
            | Self::Circle { duration, .. } => *duration,
            Self::Samples { t, .. } => match (t.first(), t.last()) {
                (Some(a), Some(b)) => b - a,
                _ => 0.0,
            },
        }
    }

    /// Metres per paper unit (the paper path's scale; 1 otherwise), for the start offset.
    #[must_use]
    pub fn unit(&self) -> f64 {
        match self {
            Self::Paper { scale, .. } => *scale,
            _ => 1.0,
        }
    }

    /// Handle axis at the start, if the trajectory prescribes one.
    #[must_use]
    pub fn start_axis(&self) -> Option<Vector3<f64>> {
        match self {
            Self::Samples { axis: Some(a), .. } => a.first().copied(),
            _ => None,
        }
    }

    /// Desired point and velocity at time `t` (clamped to the trajectory's span).
    ///
    /// # Panics
    /// For `Samples` with no rows or with `x` shorter than `t`, which no constructor makes
    /// ([`Trajectory::validate`] rejects them, and the simulation validates before it runs).
    #[must_use]
    pub fn desired(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        match self {
            Self::Paper {
                scale,
                radius,
                centre,
                ..
            } => {
                let (s, c) = t.sin_cos();
                let (s2, c2) = (2.0 * t).sin_cos();
                let p = centre + Vector3::new(radius * s, radius * c, c2) * *scale;
                let v = Vector3::new(radius * c, -radius * s, -2.0 * s2) * *scale;
                (p, v)
            }
            Self::Circle {
                radius,
                centre,
                e1,
                e2,
                ..
            } => {
                let (s, c) = t.sin_cos();
                (
                    centre + (e1 * s + e2 * c) * *radius,
                    (e1 * c - e2 * s) * *radius,
                )
            }
            Self::Hold { point, .. } => (*point, Vector3::zeros()),
            Self::Samples { t: ts, x, .. } => {
                let n = ts.len();
                if t <= ts[0] {
                    return (x[0], Vector3::zeros());
                }
                if t >= ts[n - 1] {
                    return (x[n - 1], Vector3::zeros());
                }
                let i = ts.partition_point(|&ti| ti <= t) - 1;
                let h = ts[i + 1] - ts[i];
                let v = (x[i + 1] - x[i]) / h;
                (x[i] + v * (t - ts[i]), v)
            }
        }
    }

    /// The handle axis the trajectory prescribes at `t`: for samples with axes, the
    /// great-circle interpolation between the two samples around `t` (clamped to the span as
    /// [`Trajectory::desired`]); `None` for a trajectory without axes. A unit vector.
    #[must_use]
    pub fn desired_axis(&self, t: f64) -> Option<Vector3<f64>> {
        let Self::Samples {
            t: ts,
            axis: Some(a),
            ..
        } = self
        else {
            return None;
        };
        let n = ts.len().min(a.len());
        if n == 0 {
            return None;
        }
        if t <= ts[0] {
            return Some(a[0].normalize());
        }
        if t >= ts[n - 1] {
            return Some(a[n - 1].normalize());
        }
        let i = ts.partition_point(|&ti| ti <= t) - 1;
        let s = (t - ts[i]) / (ts[i + 1] - ts[i]);
        let (u, w) = (a[i].normalize(), a[i + 1].normalize());
        let k = u.cross(&w);
        let sin = k.norm();
        if sin < 1e-12 {
            // Parallel (or opposite: no one great circle; the nearer sample's axis).
            return Some(if u.dot(&w) > 0.0 || s < 0.5 { u } else { w });
        }
        let angle = sin.atan2(u.dot(&w));
        Some(crate::lie::So3::exp(&(k / sin * (s * angle))).rotate(&u))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_velocity_is_the_derivative() {
        let traj = Trajectory::paper(Vector3::new(0.2, -0.15, -0.05));
        for t in [0.0, 0.7, 2.0, 5.5] {
            let h = 1e-6;
            let (p1, _) = traj.desired(t + h);
            let (p0, _) = traj.desired(t - h);
            let (_, v) = traj.desired(t);
            assert!(((p1 - p0) / (2.0 * h) - v).amax() < 1e-9);
        }
        // By hand at t = 0: (0, R, 1) units from the centre.
        let (p, _) = traj.desired(0.0);
        assert!((p - Vector3::new(0.2, -0.10, 0.0)).amax() < 1e-15);
    }

    #[test]
    fn desired_axes_follow_the_great_circle() {
        let t = vec![0.0, 1.0, 2.0];
        let x = vec![Vector3::zeros(); 3];
        let axes = vec![Vector3::z(), Vector3::x(), Vector3::x()];
        let traj = Trajectory::from_samples(t, x, Some(axes)).unwrap();
        let h = std::f64::consts::FRAC_1_SQRT_2;
        // Half way from z to x: 45° on the great circle, by hand.
        let a = traj.desired_axis(0.5).unwrap();
        assert!((a - Vector3::new(h, 0.0, h)).amax() < 1e-15, "{a}");
        assert_eq!(traj.desired_axis(-1.0), Some(Vector3::z()));
        assert_eq!(traj.desired_axis(1.5), Some(Vector3::x()));
        assert_eq!(traj.desired_axis(9.0), Some(Vector3::x()));
        assert_eq!(Trajectory::paper(Vector3::zeros()).desired_axis(0.3), None);
    }

    #[test]
    fn samples_interpolate_and_validate() {
        let traj =
            Trajectory::from_samples(vec![0.0, 1.0], vec![Vector3::zeros(), Vector3::x()], None)
                .unwrap();
        let (p, v) = traj.desired(0.25);
        assert_eq!((p, v), (Vector3::x() * 0.25, Vector3::x()));
        assert!(Trajectory::from_samples(vec![0.0, 0.0], vec![Vector3::zeros(); 2], None).is_err());
        assert!(Trajectory::from_samples(vec![0.0], vec![Vector3::zeros()], None).is_err());
        assert!(
            Trajectory::from_samples(vec![0.0, f64::NAN], vec![Vector3::zeros(); 2], None).is_err()
        );
    }
}
