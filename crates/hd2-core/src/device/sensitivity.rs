//! Design sensitivities of a device at a configuration: how the handle moves when a geometric
//! parameter changes and the motors hold their angles (the passives adjust, and the coupled
//! actives take the smallest correction, so the loop stays closed exactly as in assembly).

use nalgebra::{DMatrix, Vector3, Vector6};

use super::model::DeviceModel;
use super::position::floated_solve;
use super::update::{DeviceData, loop_sign, update};
use crate::arm::{ArmModel, parameter_jacobian};
use crate::error::{Error, Result};
use crate::lie::{Se3, Twist};

/// Handle-twist sensitivities: `matrix` is 6 × parameters, column `j` the twist `[ω; v]` of the
/// handle (world axes, `v` of the handle point) per unit change of parameter `names[j]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Sensitivity {
    /// `"<arm>.row<i>.<alpha|a|d|theta>"` and `"<arm>.base.<x|y|z|rx|ry|rz>"` (a base translation
    /// along, or a small rotation about, a world axis through the base origin).
    pub names: Vec<String>,
    /// The twists, one column per parameter.
    pub matrix: DMatrix<f64>,
    /// The active (index in active order) most coupled to the loop (the largest `|c_k|`; at a
    /// symmetric configuration two can tie; with several internal wrenches the first of
    /// [`DeviceData::choose_floated`](super::DeviceData::choose_floated)'s choice). Every coupled
    /// active floats in the solve, by its share of the smallest correction, as in assembly (so
    /// a tie changes nothing but this name).
    pub floated: Option<usize>,
}

impl Sensitivity {
    /// First-order worst-case bound of the handle point error (m) and orientation error (rad)
    /// for parameter tolerances `±tolerances[j]`: `Σ |v_j| tol_j`, `Σ |ω_j| tol_j`.
    pub fn tolerance_bound(&self, tolerances: &[f64]) -> Result<(f64, f64)> {
        let (mut pos, mut rot) = (0.0, 0.0);
        for (p, o) in self.contributions(tolerances)? {
            pos += p;
            rot += o;
        }
        Ok((pos, rot))
    }

    /// Each parameter's term of [`Sensitivity::tolerance_bound`]: `(|v_j| t_j, |ω_j| t_j)`, the
    /// handle point (m) and orientation (rad) error its tolerance alone can cause (first order).
    pub fn contributions(&self, tolerances: &[f64]) -> Result<Vec<(f64, f64)>> {
        if tolerances.len() != self.names.len() {
            return Err(Error::WrongLength {
                what: "tolerances (one per parameter)",
                expected: self.names.len(),
                got: tolerances.len(),
            });
        }
        if let Some(j) = tolerances.iter().position(|t| !t.is_finite() || *t < 0.0) {
            return Err(Error::InvalidArgument {
                reason: format!(
                    "tolerance of '{}' must be finite and non-negative, got {}",
                    self.names[j],
                    crate::Num(tolerances[j])
                ),
            });
        }
        Ok(tolerances
            .iter()
            .enumerate()
            .map(|(j, t)| {
                let c = self.matrix.column(j);
                (
                    Vector3::new(c[3], c[4], c[5]).norm() * t,
                    Vector3::new(c[0], c[1], c[2]).norm() * t,
                )
            })
            .collect())
    }
}

/// The design sensitivities at one configuration as one record (Python's `Sensitivity`):
/// the named matrix and, when measured, the device measures and their derivatives by name
/// (structural parameters have none and are listed instead).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SensitivityRecord {
    /// Parameter names (the columns of `matrix`).
    pub names: Vec<String>,
    /// 6 × P handle twists per unit parameter change, as rows.
    #[serde(serialize_with = "crate::serialize::rows")]
    pub matrix: DMatrix<f64>,
    /// The most coupled active's name (every coupled active floats; see [`Sensitivity::floated`]).
    pub floated: Option<String>,
    /// Device `σ_min` (with measures).
    pub sigma_min: Option<f64>,
    /// Device condition number (with measures).
    pub condition: Option<f64>,
    /// `∂σ_min/∂p` of each non-structural parameter, in parameter order.
    #[serde(serialize_with = "named_values")]
    pub d_sigma_min: Vec<(String, f64)>,
    /// `∂κ/∂p`, as `d_sigma_min`.
    #[serde(serialize_with = "named_values")]
    pub d_condition: Vec<(String, f64)>,
    /// Parameters whose change makes another mechanism (no derivative).
    pub structural: Vec<String>,
}

/// `[(name, value)]` as a map in the given order.
fn named_values<S: serde::Serializer>(
    v: &[(String, f64)],
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut m = s.serialize_map(Some(v.len()))?;
    for (k, x) in v {
        m.serialize_entry(k, x)?;
    }
    m.end()
}

impl SensitivityRecord {
    /// The record of `s`, with the measures `ms` when given.
    #[must_use]
    pub fn new(model: &DeviceModel, s: &Sensitivity, ms: Option<&MeasureSensitivity>) -> Self {
        let named = |v: &[Option<f64>], names: &[String]| -> Vec<(String, f64)> {
            names
                .iter()
                .zip(v)
                .filter_map(|(n, x)| x.map(|x| (n.clone(), x)))
                .collect()
        };
        Self {
            names: s.names.clone(),
            matrix: s.matrix.clone(),
            floated: s.floated.map(|g| model.active_names()[g].clone()),
            sigma_min: ms.map(|m| m.sigma_min),
            condition: ms.map(|m| m.condition),
            d_sigma_min: ms.map_or_else(Vec::new, |m| named(&m.d_sigma_min, &m.names)),
            d_condition: ms.map_or_else(Vec::new, |m| named(&m.d_condition, &m.names)),
            structural: ms.map_or_else(Vec::new, |m| {
                m.structural().iter().map(|n| (*n).to_string()).collect()
            }),
        }
    }
}

/// One parameter's share of the tolerance bound (a row of `top_contributors`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ToleranceContribution {
    /// The parameter's name.
    pub parameter: String,
    /// Its tolerance (m or rad).
    pub tolerance: f64,
    /// Handle point error from this tolerance alone (m).
    pub position_m: f64,
    /// Handle orientation error from this tolerance alone (rad).
    pub orientation_rad: f64,
    /// `∂σ_min/∂p` (`None` for a structural parameter).
    pub d_sigma_min: Option<f64>,
    /// `∂κ/∂p` (`None` for a structural parameter).
    pub d_condition: Option<f64>,
}

/// The sensitivity analysis at one configuration as `hd2 sensitivity` reports it
/// (`summary.json`): measures, the tolerance bound and its largest contributors.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SensitivityReport {
    /// The device's name.
    pub device: String,
    /// The configuration (concatenated joint vector).
    pub q: Vec<f64>,
    /// The most coupled active's name (every coupled active floats; see [`Sensitivity::floated`]).
    pub floated_active: Option<String>,
    /// Device `σ_min` at `q`.
    pub sigma_min: f64,
    /// Device condition number at `q`.
    pub condition: f64,
    /// First-order worst-case handle point error (m).
    pub position_bound_m: f64,
    /// First-order worst-case handle orientation error (rad).
    pub orientation_bound_rad: f64,
    /// Parameters whose change alters the mechanism.
    pub structural_parameters: Vec<String>,
    /// The `top` largest contributors to the position bound, largest first.
    pub top_contributors: Vec<ToleranceContribution>,
    /// Number of parameters.
    pub parameters: usize,
}

impl SensitivityReport {
    /// Builds the report from the exact sensitivities `s`, the measure derivatives `ms` (both
    /// at `q`) and one tolerance per parameter; `top` contributors by position error.
    pub fn new(
        model: &DeviceModel,
        q: &[f64],
        s: &Sensitivity,
        ms: &MeasureSensitivity,
        tolerances: &[f64],
        top: usize,
    ) -> Result<Self> {
        let contributions = s.contributions(tolerances)?;
        let (pos, rot) = s.tolerance_bound(tolerances)?;
        let mut order: Vec<usize> = (0..contributions.len()).collect();
        order.sort_by(|&a, &b| contributions[b].0.total_cmp(&contributions[a].0));
        let top_contributors = order
            .into_iter()
            .take(top)
            .map(|c| ToleranceContribution {
                parameter: s.names[c].clone(),
                tolerance: tolerances[c],
                position_m: contributions[c].0,
                orientation_rad: contributions[c].1,
                d_sigma_min: ms.d_sigma_min[c],
                d_condition: ms.d_condition[c],
            })
            .collect();
        Ok(Self {
            device: model.name().to_string(),
            q: q.to_vec(),
            floated_active: s.floated.map(|g| model.active_names()[g].clone()),
            sigma_min: ms.sigma_min,
            condition: ms.condition,
            position_bound_m: pos,
            orientation_bound_rad: rot,
            structural_parameters: ms.structural().iter().map(|n| (*n).to_string()).collect(),
            top_contributors,
            parameters: s.names.len(),
        })
    }
}

impl DeviceModel {
    /// Sensitivities of the handle pose at the (closed) configuration `q` to every DH parameter
    /// of every DH-built arm and to each arm's base pose. The loop equations with a parameter
    /// twist `g_k` on arm `k` read `J_p δθ_p − J_a[:, f] δθ_f = g_0 − g_k`, solved as assembly
    /// solves a closure step: the floated actives `f` (every coupled one) by the smallest
    /// weighted `δθ_f`, the passives by QR; the handle twist is arm 0's `J^0 δθ^0 + g_0`.
    pub fn sensitivity(&self, q: &[f64]) -> Result<Sensitivity> {
        self.sensitivity_with(&mut DeviceData::new(self), q)
    }

    /// [`DeviceModel::sensitivity`] in a caller's preallocated data (checked against the model).
    pub fn sensitivity_with(&self, data: &mut DeviceData, q: &[f64]) -> Result<Sensitivity> {
        update(self, data, q)?;
        let p_w = *data.handles[0].translation();
        let nk = self.arms.len();
        // Parameter twists g (6 × params) per arm, in {W}.
        let mut names = Vec::new();
        let mut cols: Vec<(usize, Vector6<f64>)> = Vec::new();
        for (k, a) in self.arms.iter().enumerate() {
            let r = a.base.rotation();
            if a.arm.dh().is_some() {
                let (pn, pj) = parameter_jacobian(&a.arm, &q[self.arm_range(k)])?;
                let tip = a.base * *data.arms[k].tip();
                for (c, n) in pn.iter().enumerate() {
                    let w = r.rotate(&Vector3::new(pj[(0, c)], pj[(1, c)], pj[(2, c)]));
                    let v = r.rotate(&Vector3::new(pj[(3, c)], pj[(4, c)], pj[(5, c)]))
                        + w.cross(&(p_w - tip.translation()));
                    names.push(format!("{}.{n}", a.arm.name()));
                    cols.push((k, Vector6::new(w.x, w.y, w.z, v.x, v.y, v.z)));
                }
            }
            let o = a.base.translation();
            for (i, axis) in ["x", "y", "z"].iter().enumerate() {
                let e = Vector3::ith(i, 1.0);
                names.push(format!("{}.base.{axis}", a.arm.name()));
                cols.push((k, Vector6::new(0.0, 0.0, 0.0, e.x, e.y, e.z)));
                let v = e.cross(&(p_w - o));
                names.push(format!("{}.base.r{axis}", a.arm.name()));
                cols.push((k, Vector6::new(e.x, e.y, e.z, v.x, v.y, v.z)));
            }
        }
        // Reorder so each arm's base columns read x, y, z, rx, ry, rz.
        let mut order: Vec<usize> = (0..names.len()).collect();
        order.sort_by_key(|&i| {
            let n = &names[i];
            let (k, _) = cols[i];
            let rank = if let Some(b) = n.split(".base.").nth(1) {
                1000 + ["x", "y", "z", "rx", "ry", "rz"]
                    .iter()
                    .position(|s| *s == b)
                    .unwrap_or(0)
            } else {
                i
            };
            (k, rank)
        });
        let names: Vec<String> = order.iter().map(|&i| names[i].clone()).collect();
        let cols: Vec<(usize, Vector6<f64>)> = order.iter().map(|&i| cols[i]).collect();
        // The floated actives, as in assembly: every coupled active shares the closure by its
        // smallest weighted move (the most coupled first).
        let floated_all = data.choose_coupled().to_vec();
        let floated = floated_all.first().copied();
        let np = self.passive.len();
        let nf = floated_all.len();
        let m = self.loop_equations();
        self.floated_weights(data);
        data.newton_t[2 * nf..3 * nf].fill(0.0);
        let mut x = DMatrix::zeros(np + nf, cols.len());
        for (c, (k, g)) in cols.iter().enumerate() {
            data.newton.a.view_mut((0, 0), (m, np)).copy_from(&data.jp);
            for (i, &f) in floated_all.iter().enumerate() {
                for r in 0..m {
                    data.newton_b[(r, i)] = -data.ja[(r, f)];
                }
            }
            for r in 0..m {
                data.newton_b[(r, nf)] = 0.0;
            }
            for blk in 0..nk - 1 {
                // g_0 − g_k in block (k − 1): + for arm 0, − for arm blk + 1.
                let sign = -loop_sign(*k, blk);
                for r in 0..6 {
                    data.newton_b[(6 * blk + r, nf)] += sign * g[r];
                }
            }
            floated_solve(data, m, np);
            x.column_mut(c)
                .copy_from(&data.newton_x.view((0, 0), (np + nf, 1)));
        }
        // Handle twist through arm 0.
        let mut out = DMatrix::zeros(6, cols.len());
        for (c, (k, g)) in cols.iter().enumerate() {
            let mut t = if *k == 0 { *g } else { Vector6::zeros() };
            for (row, &(pk, j)) in self.passive.iter().enumerate() {
                if pk == 0 {
                    t += data.jw[0].column(j) * x[(row, c)];
                }
            }
            for (i, &f) in floated_all.iter().enumerate() {
                let (fk, fj) = self.active[f];
                if fk == 0 {
                    t += data.jw[0].column(fj) * x[(np + i, c)];
                }
            }
            out.column_mut(c).copy_from(&t);
        }
        Ok(Sensitivity {
            names,
            matrix: out,
            floated,
        })
    }
}

/// Base-pose coordinates, in the order of [`DeviceModel::parameter_names`].
const BASE_KEYS: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];
/// DH keys of a row, in column order.
const DH_KEYS: [&str; 4] = ["alpha", "a", "d", "theta"];

/// `true` for a parameter measured in metres (`a`, `d`, base translations), `false` for an
/// angle (`α`, `θ`, base rotations).
#[must_use]
pub fn is_length_parameter(name: &str) -> bool {
    name.ends_with(".a")
        || name.ends_with(".d")
        || name.ends_with(".base.x")
        || name.ends_with(".base.y")
        || name.ends_with(".base.z")
}

/// `*` matches any run of characters; everything else literally.
fn glob_match(pattern: &str, name: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    if parts.len() == 1 {
        return pattern == name;
    }
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if !name.starts_with(first) || name.len() < first.len() + last.len() {
        return false;
    }
    let mut rest = &name[first.len()..name.len() - last.len()];
    if !name.ends_with(last) {
        return false;
    }
    for mid in &parts[1..parts.len() - 1] {
        match rest.find(mid) {
            Some(i) => rest = &rest[i + mid.len()..],
            None => return false,
        }
    }
    true
}

/// Parameter tolerances `±t` for a tolerance analysis: one default for lengths (m), one for
/// angles (rad), and overrides by exact name or `*` pattern (`"A.row1.*"`, `"*.base.*"`),
/// applied in order (later ones win).
#[derive(Clone, Debug, PartialEq)]
pub struct ToleranceSpec {
    /// Default tolerance of every length parameter (m).
    pub length: f64,
    /// Default tolerance of every angle parameter (rad).
    pub angle: f64,
    /// `(name or pattern, tolerance)`.
    pub overrides: Vec<(String, f64)>,
}

impl Default for ToleranceSpec {
    /// 0.1 mm on lengths and 1 mrad on angles, a machined-part default.
    fn default() -> Self {
        Self {
            length: 1e-4,
            angle: 1e-3,
            overrides: Vec::new(),
        }
    }
}

impl ToleranceSpec {
    /// One tolerance per name. Errors: a negative or non-finite tolerance, and an override
    /// that matches no parameter ([`Error::UnknownName`]).
    pub fn resolve(&self, names: &[String]) -> Result<Vec<f64>> {
        let check = |what: &str, t: f64| {
            if t.is_finite() && t >= 0.0 {
                Ok(())
            } else {
                Err(Error::InvalidArgument {
                    reason: format!(
                        "tolerance {what} must be finite and non-negative, got {}",
                        crate::Num(t)
                    ),
                })
            }
        };
        check("for lengths", self.length)?;
        check("for angles", self.angle)?;
        for (name, t) in &self.overrides {
            check(&format!("of '{name}'"), *t)?;
        }
        let mut out: Vec<f64> = names
            .iter()
            .map(|n| {
                if is_length_parameter(n) {
                    self.length
                } else {
                    self.angle
                }
            })
            .collect();
        for (pattern, t) in &self.overrides {
            let mut hit = false;
            for (i, n) in names.iter().enumerate() {
                if glob_match(pattern, n) {
                    out[i] = *t;
                    hit = true;
                }
            }
            if !hit {
                return Err(Error::UnknownName {
                    what: "parameter (tolerance override)",
                    name: pattern.clone(),
                    known: known_hint(names),
                });
            }
        }
        Ok(out)
    }
}

fn known_hint(names: &[String]) -> String {
    let mut s: Vec<&str> = names.iter().take(6).map(String::as_str).collect();
    if names.len() > 6 {
        s.push("…");
    }
    format!(
        "{}; {} in all, `*` matches any run",
        s.join(", "),
        names.len()
    )
}

/// Derivatives of the device measures with respect to the geometric parameters at one
/// configuration, with the motors held and the loop kept closed (as [`Sensitivity`]).
#[derive(Clone, Debug, PartialEq)]
pub struct MeasureSensitivity {
    /// Parameter names, as [`DeviceModel::parameter_names`].
    pub names: Vec<String>,
    /// Device `σ_min` (dimensionless) at the configuration.
    pub sigma_min: f64,
    /// Condition number `σ_max / σ_min` at the configuration.
    pub condition: f64,
    /// `∂σ_min/∂p` per parameter (per metre or per radian); `None` where a change of the
    /// parameter changes the mechanism itself (a dependent twist appears or disappears, e.g.
    /// `a` or `α` of the last row moving a joint-6 axis off the handle axis): the measure is
    /// not differentiable there.
    pub d_sigma_min: Vec<Option<f64>>,
    /// `∂κ/∂p`, as `d_sigma_min`.
    pub d_condition: Vec<Option<f64>>,
    /// Central-difference step: `step` rad for angles, `step · length_scale` m for lengths.
    pub step: f64,
}

impl MeasureSensitivity {
    /// The parameters whose change alters the mechanism (no derivative).
    #[must_use]
    pub fn structural(&self) -> Vec<&str> {
        self.names
            .iter()
            .zip(&self.d_sigma_min)
            .filter(|(_, d)| d.is_none())
            .map(|(n, _)| n.as_str())
            .collect()
    }
}

/// `(σ_min, κ)` of the controlled device Jacobian at a closed `q`.
fn device_measures(model: &DeviceModel, q: &[f64]) -> Result<(f64, f64)> {
    let a = model.analyze(q)?;
    let sv = &a.singular_values.device;
    Ok((sv.last().copied().unwrap_or(0.0), a.condition))
}

impl DeviceModel {
    /// Every geometric parameter, arm by arm: `"<arm>.row<i>.<alpha|a|d|theta>"` for each DH row
    /// of a DH-built arm, then `"<arm>.base.<x|y|z|rx|ry|rz>"` — the columns of
    /// [`DeviceModel::sensitivity`].
    #[must_use]
    pub fn parameter_names(&self) -> Vec<String> {
        let mut out = Vec::new();
        for a in &self.arms {
            let name = a.arm.name();
            if let Some(dh) = a.arm.dh() {
                for i in 0..dh.rows.len() {
                    out.extend(DH_KEYS.iter().map(|k| format!("{name}.row{i}.{k}")));
                }
            }
            out.extend(BASE_KEYS.iter().map(|k| format!("{name}.base.{k}")));
        }
        out
    }

    /// A copy of the device with parameter `name` (see [`DeviceModel::parameter_names`])
    /// changed by `delta` (m or rad): a DH entry is added to, a base is moved by
    /// `exp(ξ δ)` with `ξ` the unit translation along, or rotation about, the world axis through
    /// the base origin. Home and notes are kept (home then serves only as a guess).
    /// Errors: unknown name, non-finite `delta`.
    pub fn with_parameter(&self, name: &str, delta: f64) -> Result<DeviceModel> {
        if !delta.is_finite() {
            return Err(Error::NotFinite {
                what: "parameter change",
            });
        }
        let unknown = || Error::UnknownName {
            what: "design parameter",
            name: name.to_string(),
            known: known_hint(&self.parameter_names()),
        };
        let k = self
            .arms
            .iter()
            .enumerate()
            .filter(|(_, a)| {
                name.strip_prefix(a.arm.name())
                    .is_some_and(|r| r.starts_with('.'))
            })
            .max_by_key(|(_, a)| a.arm.name().len())
            .map(|(k, _)| k)
            .ok_or_else(unknown)?;
        let rest = &name[self.arms[k].arm.name().len() + 1..];
        let mut arms = self.arms.clone();
        let da = &mut arms[k];
        if let Some(b) = rest.strip_prefix("base.") {
            let i = BASE_KEYS.iter().position(|s| *s == b).ok_or_else(unknown)?;
            let e = Vector3::ith(i % 3, 1.0);
            let xi = if i < 3 {
                Twist::new(Vector3::zeros(), e * delta)
            } else {
                let o = *da.base.translation();
                Twist::new(e * delta, o.cross(&e) * delta)
            };
            da.base = Se3::exp(&xi) * da.base;
        } else {
            let dh = da.arm.dh().ok_or_else(unknown)?.clone();
            let (row, key) = rest
                .strip_prefix("row")
                .and_then(|r| r.split_once('.'))
                .ok_or_else(unknown)?;
            let i: usize = row.parse().map_err(|_| unknown())?;
            let key = DH_KEYS.iter().position(|s| *s == key).ok_or_else(unknown)?;
            let mut rows = dh.rows.clone();
            let r = rows.get_mut(i).ok_or_else(unknown)?;
            match key {
                0 => r.alpha += delta,
                1 => r.a += delta,
                2 => r.d += delta,
                _ => r.theta += delta,
            }
            // Keep the arm's couplings (a parallelogram leg's mimic joints) on the new table.
            let mimic = (0..da.arm.joint_count())
                .map(|i| da.arm.mimic(i).cloned())
                .collect();
            da.arm = ArmModel::from_dh(da.arm.name(), &rows, dh.convention, Some(dh.extra_tip))?
                .with_couplings(mimic)?;
        }
        let mut model = DeviceModel::new(self.name.clone(), arms, Some(self.length_scale))?
            .with_notes(self.notes.clone());
        model.home = self.home.clone();
        model.generic_controlled = self.generic_controlled;
        model.generic_sigma_max = self.generic_sigma_max;
        model.generic_gain = self.generic_gain;
        model.task = self.task;
        model.path = self.path.clone();
        Ok(model)
    }

    /// Derivatives of the device `σ_min` and condition number with respect to every parameter
    /// at the closed configuration `q`, motors held: central differences over re-built devices
    /// `p ± h` re-assembled from `q` (Newton to 1e-12), `h = step` rad or `step · L` m
    /// (`step = 1e-5` gives ~1e-9 relative accuracy: truncation `O(h²)`, round-off `ε/h`).
    ///
    /// Identity: a `θ` offset of an active joint changes the measures exactly as moving that
    /// motor does, and translating every base together changes nothing (the tests check both).
    /// Errors: a singular configuration (`σ_min = 0`: no derivative of κ), a perturbed device
    /// that cannot be assembled.
    pub fn measure_sensitivity(&self, q: &[f64], step: f64) -> Result<MeasureSensitivity> {
        // Below 1e-8 the central difference drowns in the assemblies' 1e-13 round-off (and
        // below the parameters' ulp, e.g. 1e-300, it is exactly zero): refused, not answered.
        if !(step.is_finite() && (1e-8..0.1).contains(&step)) {
            return Err(Error::InvalidArgument {
                reason: format!(
                    "measure sensitivity step must be in [1e-8, 0.1) (relative to the length \
                     scale for lengths; smaller steps measure round-off), got {}",
                    crate::Num(step)
                ),
            });
        }
        let (sigma_min, condition) = device_measures(self, q)?;
        if !(condition.is_finite() && sigma_min > 0.0) {
            return Err(Error::Singular {
                what: "controlled device Jacobian (no derivative of the condition number)",
                rank: 0,
                expected: 1,
            });
        }
        let actives = self.active_values(q)?;
        let names = self.parameter_names();
        let options = super::AssemblyOptions::default();
        let mut d_sigma_min = Vec::with_capacity(names.len());
        let mut d_condition = Vec::with_capacity(names.len());
        for name in &names {
            let h = if is_length_parameter(name) {
                step * self.length_scale
            } else {
                step
            };
            let mut values = [(0.0, 0.0); 2];
            let mut structural = false;
            for (slot, sign) in [1.0, -1.0].into_iter().enumerate() {
                let m = self.with_parameter(name, sign * h)?;
                if m.dependent.len() != self.dependent.len() {
                    structural = true;
                    break;
                }
                let state = m.assemble(&actives, Some(q), &options)?;
                values[slot] = device_measures(&m, &state.q)?;
            }
            if structural {
                d_sigma_min.push(None);
                d_condition.push(None);
            } else {
                d_sigma_min.push(Some((values[0].0 - values[1].0) / (2.0 * h)));
                d_condition.push(Some((values[0].1 - values[1].1) / (2.0 * h)));
            }
        }
        Ok(MeasureSensitivity {
            names,
            sigma_min,
            condition,
            d_sigma_min,
            d_condition,
            step,
        })
    }
}
