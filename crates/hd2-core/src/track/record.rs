//! The measures of one tracking step and their column schema.

use nalgebra::Vector3;

use crate::error::Result;
use crate::record::{Column, Record, check_len, col, count};

/// The measures of one step. Serialises with vectors as `[x, y, z]` (the `/metrics` topic's
/// fields).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepRecord {
    /// Step index (0: the start pose).
    pub index: usize,
    /// Time (s).
    pub t: f64,
    /// Handle point of arm 0 (m).
    #[serde(
        serialize_with = "crate::serialize::vector3",
        deserialize_with = "crate::serialize::vector3_from"
    )]
    pub x: Vector3<f64>,
    /// Desired point (m).
    #[serde(
        serialize_with = "crate::serialize::vector3",
        deserialize_with = "crate::serialize::vector3_from"
    )]
    pub x_desired: Vector3<f64>,
    /// Handle axis (arm 0's handle z axis).
    #[serde(
        serialize_with = "crate::serialize::vector3",
        deserialize_with = "crate::serialize::vector3_from"
    )]
    pub axis: Vector3<f64>,
    /// `|x_d − x|` (m).
    pub tracking_error: f64,
    /// Closure error: distance between the arms' handle points (m).
    pub closure_error_midpoint: f64,
    /// Closure error: angle between the arms' handle axes, `atan2(|a×b|, a·b)` (rad).
    pub closure_error_axis_angle: f64,
    /// Closure error: change of the distance between the arms' attachments (last joint
    /// origins) from its starting value (m).
    pub closure_error_attachment: f64,
    /// Smallest singular value of the controlled device Jacobian (dimensionless).
    pub sigma_min: f64,
    /// Largest singular value of the controlled device Jacobian (dimensionless).
    pub sigma_max: f64,
    /// `σ_max / σ_min` (∞ at a singularity).
    pub condition: f64,
}

/// The layout of a tracking run's per-step columns: Python's `TrackRun.arrays()` and the
/// MCAP `/metrics` message (each field by name; a vector field as one object).
impl Record for StepRecord {
    const NAME: &'static str = "tracking step";
    const COLUMNS: &'static [Column] = &[
        col("index", "", "index"),
        col("t", "s", "t"),
        col("x", "m", "x"),
        col("y", "m", "x"),
        col("z", "m", "x"),
        col("xd", "m", "x_desired"),
        col("yd", "m", "x_desired"),
        col("zd", "m", "x_desired"),
        col("ax", "1", "axis"),
        col("ay", "1", "axis"),
        col("az", "1", "axis"),
        col("tracking_error", "m", "tracking_error"),
        col("closure_error_midpoint", "m", "closure_error_midpoint"),
        col(
            "closure_error_axis_angle",
            "rad",
            "closure_error_axis_angle",
        ),
        col("closure_error_attachment", "m", "closure_error_attachment"),
        col("sigma_min", "1", "sigma_min"),
        col("sigma_max", "1", "sigma_max"),
        col("condition", "1", "condition"),
    ];
    type Row = [f64; 18];

    fn row(&self) -> [f64; 18] {
        [
            self.index as f64,
            self.t,
            self.x.x,
            self.x.y,
            self.x.z,
            self.x_desired.x,
            self.x_desired.y,
            self.x_desired.z,
            self.axis.x,
            self.axis.y,
            self.axis.z,
            self.tracking_error,
            self.closure_error_midpoint,
            self.closure_error_axis_angle,
            self.closure_error_attachment,
            self.sigma_min,
            self.sigma_max,
            self.condition,
        ]
    }

    fn from_row(r: &[f64]) -> Result<Self> {
        check_len::<Self>(r)?;
        Ok(Self {
            index: count::<Self>(r, 0)?,
            t: r[1],
            x: Vector3::new(r[2], r[3], r[4]),
            x_desired: Vector3::new(r[5], r[6], r[7]),
            axis: Vector3::new(r[8], r[9], r[10]),
            tracking_error: r[11],
            closure_error_midpoint: r[12],
            closure_error_axis_angle: r[13],
            closure_error_attachment: r[14],
            sigma_min: r[15],
            sigma_max: r[16],
            condition: r[17],
        })
    }
}
