//! The grid of handle points and the cone of handle axes a sweep visits.

use nalgebra::Vector3;

use crate::error::{Error, Result};

/// The most grid points along one axis (1e9: far past any sweep this machine can hold, and
/// small enough that the counts never overflow).
pub const MAX_POINTS_PER_AXIS: f64 = 1e9;

/// A regular grid of points, inclusive of both bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Lower corner (m).
    pub min: Vector3<f64>,
    /// Upper corner (m).
    pub max: Vector3<f64>,
    /// Spacing (m).
    pub resolution: f64,
}

impl Grid {
    /// Validates the bounds (finite, `max > min` on every axis) and the resolution (> 0).
    pub fn new(min: Vector3<f64>, max: Vector3<f64>, resolution: f64) -> Result<Self> {
        let bad = |reason: String| Err(Error::InvalidModel { reason });
        if !(min.iter().chain(max.iter()).all(|v| v.is_finite())) {
            return bad("workspace bounds must be finite".into());
        }
        for (i, axis) in ["x", "y", "z"].iter().enumerate() {
            if max[i] <= min[i] {
                return bad(format!(
                    "workspace bounds: {axis} max ({}) must exceed min ({})",
                    max[i], min[i]
                ));
            }
        }
        if !(resolution.is_finite() && resolution > 0.0) {
            return bad(format!(
                "workspace resolution must be positive, got {}",
                crate::Num(resolution)
            ));
        }
        // Points per axis, counted in floating point first: a resolution far below the box
        // (1e-20 m) would overflow the integer count and wrap to an empty grid.
        for (i, axis) in ["x", "y", "z"].iter().enumerate() {
            let count = ((max[i] - min[i]) / resolution).floor() + 1.0;
            if !(count.is_finite() && count <= MAX_POINTS_PER_AXIS) {
                return bad(format!(
                    "workspace resolution {resolution:e} m gives {count:.3e} points along {axis} (at most {MAX_POINTS_PER_AXIS:.0e}): coarsen it"
                ));
            }
        }
        Ok(Self {
            min,
            max,
            resolution,
        })
    }

    /// Points per axis.
    #[must_use]
    pub fn dims(&self) -> [usize; 3] {
        let n =
            |i: usize| ((self.max[i] - self.min[i]) / self.resolution + 1e-9).floor() as usize + 1;
        [n(0), n(1), n(2)]
    }

    /// Total points.
    #[must_use]
    pub fn len(&self) -> usize {
        let [a, b, c] = self.dims();
        a.saturating_mul(b).saturating_mul(c)
    }

    /// Total points as a float, exact below 2⁵³ and never saturated: what a message states
    /// when [`len`](Self::len) (which saturates at `usize::MAX`) is too large to hold.
    #[must_use]
    pub fn count(&self) -> f64 {
        (0..3)
            .map(|i| ((self.max[i] - self.min[i]) / self.resolution + 1e-9).floor() + 1.0)
            .product()
    }

    /// Never empty once validated.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Point `i` (x fastest, then y, then z).
    #[must_use]
    pub fn point(&self, i: usize) -> Vector3<f64> {
        let [nx, ny, _] = self.dims();
        let (ix, iy, iz) = (i % nx, (i / nx) % ny, i / (nx * ny));
        self.min + Vector3::new(ix as f64, iy as f64, iz as f64) * self.resolution
    }

    /// Volume of one cell (m³).
    #[must_use]
    pub fn cell_volume(&self) -> f64 {
        self.resolution.powi(3)
    }

    /// The grid heights (z indices) of heat-map slices: all of them up to four, else four
    /// spread evenly from bottom to top.
    #[must_use]
    pub fn slice_heights(&self) -> Vec<usize> {
        let nz = self.dims()[2];
        if nz <= 4 {
            (0..nz).collect()
        } else {
            (0..4).map(|k| k * (nz - 1) / 3).collect()
        }
    }
}

/// Handle-axis directions: `count` directions spread (Fibonacci lattice) over the cone of
/// half-angle `tilt` around `axis` (`tilt = 0` or `count = 1`: the axis alone). More than
/// [`MAX_POSES`](super::MAX_POSES) directions (a sweep's limit at a single point), or a list
/// the allocator refuses, is an error, not an abort.
pub fn cone_directions(axis: &Vector3<f64>, tilt: f64, count: usize) -> Result<Vec<Vector3<f64>>> {
    let Some(a) = crate::lie::unit_direction(axis) else {
        return Err(Error::ZeroVector {
            what: "workspace handle axis",
        });
    };
    if !(tilt.is_finite() && (0.0..=std::f64::consts::PI).contains(&tilt)) || count == 0 {
        return Err(Error::InvalidModel {
            reason: format!(
                "cone: tilt must be in [0, π] and count ≥ 1, got {}, {count}",
                crate::Num(tilt)
            ),
        });
    }
    if count == 1 || tilt == 0.0 {
        return Ok(vec![a]);
    }
    if count > super::MAX_POSES {
        return Err(Error::InvalidArgument {
            reason: format!(
                "cone: {count} handle axes, more than a sweep's {} poses",
                super::MAX_POSES
            ),
        });
    }
    let r = crate::device::handle_rotation(&a, 0.0)?;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let cos_t = tilt.cos();
    let mut out = Vec::new();
    out.try_reserve_exact(count)
        .map_err(|_| Error::InvalidArgument {
            reason: format!("cone: cannot allocate {count} handle axes"),
        })?;
    out.extend((0..count).map(|k| {
        // Uniform in solid angle over the cap: cos θ from 1 down to cos(tilt).
        let z = 1.0 - (1.0 - cos_t) * k as f64 / (count - 1) as f64;
        let s = (1.0 - z * z).max(0.0).sqrt();
        let phi = golden * k as f64;
        r.rotate(&Vector3::new(s * phi.cos(), s * phi.sin(), z))
    }));
    Ok(out)
}
