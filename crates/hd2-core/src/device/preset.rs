//! The built-in Quanser HD² preset.

use std::f64::consts::FRAC_PI_2;

use nalgebra::Vector3;

use super::model::{DeviceArm, DeviceModel};
use crate::arm::{ArmModel, DhConvention, DhRow};
use crate::error::Result;
use crate::lie::Se3;

/// Dimensions of the HD² preset. The paper gives none; every value is an assumption, stated
/// here and by `hd2 info`. Serialises as `{l1, l2, l3, l6, l7, spacing}`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Hd2Dimensions {
    /// `L1` = `d1`: shoulder height above the base frame (m). Assumed 0: the base frame sits at
    /// the shoulder.
    pub l1: f64,
    /// `L2` = `a2`: upper arm (m). PHANToM 1.5: 0.215 m (Çavuşoğlu, Feygin and Tendick, "A
    /// Critical Study of the Mechanical and Electrical Properties of the PHANToM Haptic
    /// Interface", Presence 11(6), 2002); other measurements give 0.2096 m.
    pub l2: f64,
    /// `L3` = `d4`: forearm to the U-joint centre (m). PHANToM 1.5: 0.170 m (same source; other
    /// measurements give 0.1695 m).
    pub l3: f64,
    /// `L6` = `a5`: offset of the handle axis from the U-joint centre (m). Assumed 0 (the
    /// U-joint axes meet the handle axis).
    pub l6: f64,
    /// `L7` = `|d6|`: from each attachment to the handle mid-point (m); the handle is `2 L7`
    /// long. Assumed 0.05 m.
    pub l7: f64,
    /// Distance between the two bases along −y (arm B sits at `(0, −spacing, 0)`). Assumed 0.30 m.
    pub spacing: f64,
}

impl Default for Hd2Dimensions {
    fn default() -> Self {
        Self {
            l1: 0.0,
            l2: 0.215,
            l3: 0.170,
            l6: 0.0,
            l7: 0.05,
            spacing: 0.30,
        }
    }
}

impl Hd2Dimensions {
    /// Nominal handle mid-point, well inside the workspace: centred between the arms,
    /// 0.20 m forward and 0.05 m below the shoulders, the handle along +y.
    #[must_use]
    pub fn nominal_point(&self) -> Vector3<f64> {
        Vector3::new(0.20, -0.5 * self.spacing, self.l1 - 0.05)
    }

    /// Nominal handle axis (+y, from B's attachment towards A's).
    #[must_use]
    pub fn nominal_axis(&self) -> Vector3<f64> {
        Vector3::y()
    }

    /// One arm of Table 1 (standard-DH reading; offsets `(0, 0, 0, π/2, −π/2, 0)`; joints 1–3
    /// active) with `d6 = d6_sign · L7`.
    pub fn arm(&self, name: &str, d6_sign: f64) -> Result<ArmModel> {
        ArmModel::from_dh(name, &self.dh_rows(d6_sign), DhConvention::Standard, None)
    }

    /// The paper's Table 1 with these dimensions, read as standard DH (the one copy of the
    /// table: the preset, the device-file writer and `examples/hd2.toml`'s test use it):
    /// `α = (π/2, 0, π/2, −π/2, π/2, 0)`, `a = (0, L2, 0, 0, L6, 0)`,
    /// `d = (L1, 0, 0, L3, 0, ±L7)`, `θ_ini = (0, 0, 0, π/2, −π/2, 0)`; joints 1–3 active,
    /// named `q1` … `q6`. `d6_sign` is −1 for arm A, +1 for arm B.
    #[must_use]
    pub fn dh_rows(&self, d6_sign: f64) -> Vec<DhRow> {
        let alpha = [FRAC_PI_2, 0.0, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, 0.0];
        let a = [0.0, self.l2, 0.0, 0.0, self.l6, 0.0];
        let d = [self.l1, 0.0, 0.0, self.l3, 0.0, d6_sign * self.l7];
        let theta = [0.0, 0.0, 0.0, FRAC_PI_2, -FRAC_PI_2, 0.0];
        (0..6)
            .map(|i| DhRow {
                active: i < 3,
                name: Some(format!("q{}", i + 1)),
                ..DhRow::revolute(alpha[i], a[i], d[i], theta[i])
            })
            .collect()
    }

    /// The assumptions, one sentence each (for `hd2 info`).
    #[must_use]
    pub fn notes(&self) -> Vec<String> {
        vec![
            "Table 1 read as standard DH: A_i = Rz(θ_i + θ_i,ini) Tz(d_i) Tx(a_i) Rx(α_i), θ_ini = (0, 0, 0, π/2, −π/2, 0); joints 1–3 active.".into(),
            format!("L1 = {} m (assumed: base frame at the shoulder).", self.l1),
            format!("L2 = {} m, L3 = {} m (PHANToM 1.5, Çavuşoğlu, Feygin & Tendick, Presence 2002; others measure 0.2096/0.1695 m).", self.l2, self.l3),
            format!("L6 = {} m (assumed: U-joint axes meet the handle axis).", self.l6),
            format!("L7 = {} m (assumed; handle length 2·L7), frame {{6}} of each arm at the handle mid-point.", self.l7),
            format!("Arm B's base at (0, −{}, 0) m, axes as arm A's (assumed spacing).", self.spacing),
            "Arm B uses d6 = +L7 so that $6^B = +$6^A (a verbatim copy of Table 1 gives $6^B = −$6^A); θ6^B is the eliminated gauge.".into(),
            "The paper's PHANToM encoder for joint 3 reads q2 + q3; these joint variables are the relative DH ones.".into(),
            "No joint limits are modelled.".into(),
        ]
    }
}

impl DeviceModel {
    /// The Quanser HD² preset with the default [`Hd2Dimensions`]: arm A at the world origin
    /// (`d6 = −L7`), arm B beside it along −y (`d6 = +L7`), both tip frames at the handle
    /// mid-point, home at the nominal handle pose.
    pub fn hd2() -> Result<Self> {
        Self::hd2_with(&Hd2Dimensions::default())
    }

    /// The HD² preset with given dimensions.
    pub fn hd2_with(dims: &Hd2Dimensions) -> Result<Self> {
        let a = DeviceArm {
            arm: dims.arm("A", -1.0)?,
            base: Se3::identity(),
            handle: Se3::identity(),
        };
        let b = DeviceArm {
            arm: dims.arm("B", 1.0)?,
            base: Se3::from_translation(Vector3::new(0.0, -dims.spacing, 0.0)),
            handle: Se3::identity(),
        };
        let model = Self::new("HD2 reference", vec![a, b], Some(dims.l2))?.with_notes(dims.notes());
        let home = model.inverse(&dims.nominal_point(), &dims.nominal_axis(), 0.0, None)?;
        model.with_home(home.q)
    }
}
