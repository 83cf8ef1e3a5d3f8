//! Force capability (issue 26 item 4): which handle forces the motors' torque limits can
//! render at a configuration — the force polytope, its largest inscribed sphere (the largest
//! force the device renders in every direction) and its farthest vertex.

use nalgebra::{Matrix3, Vector3};

use super::model::DeviceModel;
use super::statics::torques;
use super::update::{DeviceData, update};
use crate::error::{Error, Result};
use crate::lie::Wrench;

/// What [`force_capability`] finds at one configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct ForceCapability {
    /// The largest force (N) the device renders in every direction at the handle point, with
    /// no moment: the force polytope's inscribed radius about the origin.
    pub isotropic: f64,
    /// The weakest direction (unit, world axes): a force `isotropic` along it puts a motor at
    /// its limit.
    pub isotropic_direction: Vector3<f64>,
    /// The motor (active index) whose limit bounds [`ForceCapability::isotropic`].
    pub limiting_motor: usize,
    /// The largest force (N) the device renders in any direction: the polytope's farthest
    /// vertex.
    pub max: f64,
    /// That vertex's direction (unit, world axes).
    pub max_direction: Vector3<f64>,
    /// `true` when the internal squeeze was used (exact with one internal wrench, as on the
    /// HD²: redundant motors share the load); `false` when the device has none, or several, in
    /// which case the polytope is that of the minimum-norm torques — a lower bound.
    pub squeeze: bool,
}

/// The force polytope of the device at the closed configuration `q`: every handle force `f`
/// (no moment, at the handle point, world axes) for which motor torques `τ` with
/// `|τ_g| ≤ limits[g]` exist, `τ = T f + c s` (`T f` the minimum-norm torques of
/// [`torques`], `c` the internal wrench's torques, `s` its squeeze). With one internal
/// wrench `s` is eliminated exactly (Fourier–Motzkin: every lower bound on `s` below every
/// upper bound), so the polytope is `{f : A f ≤ b}`; its inscribed radius is
/// `min_k b_k / ‖A_k‖` and its farthest vertex is found among the intersections of three
/// faces. `limits` (N·m, or N for a prismatic motor; active order) default to the motors'
/// effort limits from the device file or URDF.
///
/// Errors: a missing, non-finite or non-positive limit (naming the motor); those of
/// [`torques`] (a lost controlled direction, a parallel singularity); a configuration where
/// a force along some world axis is outside the controlled directions (a planar device).
pub fn force_capability(
    model: &DeviceModel,
    data: &mut DeviceData,
    q: &[f64],
    limits: Option<&[f64]>,
) -> Result<ForceCapability> {
    let na = model.active_joints().len();
    let limits: Vec<f64> =
        match limits {
            Some(l) => {
                if l.len() != na {
                    return Err(Error::WrongLength {
                        what: "torque limits (one per motor)",
                        expected: na,
                        got: l.len(),
                    });
                }
                l.to_vec()
            }
            None => model
                .active_joints()
                .iter()
                .map(|&(k, j)| {
                    model.arms[k].arm.actuator_limits(j).effort.ok_or_else(|| {
                        Error::InvalidArgument {
                            reason: format!(
                                "force capability: motor '{}' has no effort limit (give it in the \
                             device file or the URDF's <limit effort>, or pass the limits)",
                                model.joint_label(k, j)
                            ),
                        }
                    })
                })
                .collect::<Result<_>>()?,
        };
    if let Some(g) = limits.iter().position(|t| !(t.is_finite() && *t > 0.0)) {
        let (k, j) = model.active_joints()[g];
        return Err(Error::InvalidArgument {
            reason: format!(
                "torque limit of motor '{}' must be a positive number, got {}",
                model.joint_label(k, j),
                crate::Num(limits[g])
            ),
        });
    }
    update(model, data, q)?;
    // T: the minimum-norm torques per unit force along each world axis.
    let mut t = vec![Vector3::zeros(); na];
    let mut col = vec![0.0; na];
    for axis in 0..3 {
        let w = Wrench::new(Vector3::zeros(), Vector3::ith(axis, 1.0));
        let st = torques(data, &w, &[], &mut col)?;
        if st.dropped.to_vector().amax() > 1e-9 {
            return Err(Error::InvalidArgument {
                reason: format!(
                    "force capability: a force along world {} is outside the directions the \
                     device controls here (it needs three controlled translations)",
                    ["x", "y", "z"][axis]
                ),
            });
        }
        for (ti, c) in t.iter_mut().zip(&col) {
            ti[axis] = *c;
        }
    }
    // The faces A f ≤ b, each with the motor that makes it.
    let mut faces: Vec<(Vector3<f64>, f64, usize)> = Vec::new();
    let squeeze = data.internal_wrench_count() == 1;
    let mut c = vec![0.0; na];
    if squeeze {
        torques(data, &Wrench::default(), &[1.0], &mut c)?;
    }
    let c_scale = c.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    // Bounds on s from motor g: s ≥ (lo_a · f + lo_b), s ≤ (hi_a · f + hi_b).
    let mut lower = Vec::new();
    let mut upper = Vec::new();
    for g in 0..na {
        let cg = c[g];
        if !squeeze || cg.abs() <= 1e-12 * c_scale {
            faces.push((t[g], limits[g], g));
            faces.push((-t[g], limits[g], g));
        } else {
            // −τ ≤ T f + c s ≤ τ.
            let a = -t[g] / cg;
            let (lo_b, hi_b) = if cg > 0.0 {
                (-limits[g] / cg, limits[g] / cg)
            } else {
                (limits[g] / cg, -limits[g] / cg)
            };
            lower.push((a, lo_b, g));
            upper.push((a, hi_b, g));
        }
    }
    // Every lower bound below every upper bound: (a_l − a_u) · f ≤ b_u − b_l.
    for &(al, bl, gl) in &lower {
        for &(au, bu, gu) in &upper {
            if gl != gu {
                faces.push((al - au, bu - bl, gl));
            }
        }
    }
    // The inscribed radius: the nearest face.
    let mut iso = (f64::INFINITY, Vector3::x(), 0);
    for (a, b, g) in &faces {
        let n = a.norm();
        if n > 0.0 && b / n < iso.0 {
            iso = (b / n, a / n, *g);
        }
    }
    // The farthest vertex: intersections of three faces inside every face.
    let scale = faces.iter().fold(0.0f64, |s, (a, _, _)| s.max(a.norm()));
    let mut far = (0.0, Vector3::x());
    for i in 0..faces.len() {
        for j in i + 1..faces.len() {
            for k in j + 1..faces.len() {
                let m = Matrix3::from_rows(&[
                    faces[i].0.transpose(),
                    faces[j].0.transpose(),
                    faces[k].0.transpose(),
                ]);
                if m.determinant().abs() <= 1e-12 * scale.powi(3) {
                    continue;
                }
                let Some(inv) = m.try_inverse() else { continue };
                let f = inv * Vector3::new(faces[i].1, faces[j].1, faces[k].1);
                let inside = faces
                    .iter()
                    .all(|(a, b, _)| a.dot(&f) <= b + 1e-9 * b.abs().max(1.0));
                if inside && f.norm() > far.0 {
                    far = (f.norm(), f / f.norm());
                }
            }
        }
    }
    if !iso.0.is_finite() || far.0 == 0.0 {
        return Err(Error::InvalidArgument {
            reason: "force capability: the torque limits bound no force here".into(),
        });
    }
    Ok(ForceCapability {
        isotropic: iso.0,
        isotropic_direction: iso.1,
        limiting_motor: iso.2,
        max: far.0,
        max_direction: far.1,
        squeeze,
    })
}
