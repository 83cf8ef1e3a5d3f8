//! Simple visuals of an arm, shared by the URDF writer (`<visual>` elements) and the MCAP
//! scene (`foxglove.SceneUpdate` entities), so Foxglove's URDF layer and the logged scene draw
//! the same mechanism.
//!
//! Link `0` is the arm's base, link `j` (1 ≤ j ≤ n) the child of joint `j`, link `n + 1` the
//! tip. Each link except the tip gets a cylinder from its origin to the next joint's origin
//! (to the tip for the last joint); each joint's link also gets a sphere at the joint. The
//! geometry does not depend on `q`: the next joint's origin in link `j` is the constant
//! placement of joint `j + 1`.

use hd2_core::arm::ArmModel;
use hd2_core::lie::{Se3, So3};
use nalgebra::Vector3;

/// A visual's shape (metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A cylinder along the visual frame's z axis, centred on its origin.
    Cylinder {
        /// Radius.
        radius: f64,
        /// Length.
        length: f64,
    },
    /// A sphere centred on the visual frame's origin.
    Sphere {
        /// Radius.
        radius: f64,
    },
}

/// One visual attached to a link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkVisual {
    /// The link: 0 base, `j` the child of joint `j`, `n + 1` the tip.
    pub link: usize,
    /// `link_from_visual`.
    pub origin: Se3,
    /// What is drawn.
    pub shape: Shape,
}

/// The names of an arm's `n + 2` links — `base`, `<joint>_link` for every joint, `tip` — each
/// after `prefix` (the MCAP logs use `"<arm>/"` so two arms' links never collide and the TF
/// frame of every link is named after it).
#[must_use]
pub fn link_names(arm: &ArmModel, prefix: &str) -> Vec<String> {
    std::iter::once(format!("{prefix}base"))
        .chain(
            arm.joints()
                .iter()
                .map(|j| format!("{prefix}{}_link", j.name)),
        )
        .chain(std::iter::once(format!("{prefix}tip")))
        .collect()
}

/// The rotation taking the z axis onto the unit vector `d` (the shortest one).
pub(crate) fn z_onto(d: &Vector3<f64>) -> So3 {
    let z = Vector3::z();
    let axis = z.cross(d);
    let s = axis.norm();
    if s < 1e-12 {
        return if d.z > 0.0 {
            So3::identity()
        } else {
            So3::rx(std::f64::consts::PI)
        };
    }
    So3::exp(&(axis / s * s.atan2(z.dot(d))))
}

/// The segment of link `j`: from its origin to the next joint (or the tip) in its frame.
fn segments(arm: &ArmModel) -> Vec<Vector3<f64>> {
    let joints = arm.joints();
    (0..=joints.len())
        .map(|j| match joints.get(j) {
            Some(next) => *next.placement.translation(),
            None => *arm.tip().translation(),
        })
        .collect()
}

/// The radius the visuals use: 2.5 % of the arm's reach (the summed segment lengths), so a
/// desk-top device and an industrial arm both look like themselves.
#[must_use]
pub fn link_radius(arm: &ArmModel) -> f64 {
    let reach: f64 = segments(arm).iter().map(Vector3::norm).sum();
    (0.025 * reach).max(1e-3)
}

/// Cylinders along every link and spheres at every joint (see the module docs).
#[must_use]
pub fn arm_visuals(arm: &ArmModel) -> Vec<LinkVisual> {
    let r = link_radius(arm);
    let mut out = Vec::new();
    for (j, d) in segments(arm).into_iter().enumerate() {
        if j > 0 {
            out.push(LinkVisual {
                link: j,
                origin: Se3::identity(),
                shape: Shape::Sphere { radius: 1.6 * r },
            });
        }
        let length = d.norm();
        if length > 1e-9 {
            out.push(LinkVisual {
                link: j,
                origin: Se3::new(z_onto(&(d / length)), d / 2.0),
                shape: Shape::Cylinder { radius: r, length },
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cylinders_span_each_segment() {
        let arm = hd2_core::device::DeviceModel::hd2().unwrap().arms()[0]
            .arm
            .clone();
        let vis = arm_visuals(&arm);
        let segs = segments(&arm);
        for v in &vis {
            if let Shape::Cylinder { length, .. } = v.shape {
                // The cylinder's two end points are the link origin and the next joint.
                let a = v
                    .origin
                    .transform_point(&Vector3::new(0.0, 0.0, -length / 2.0));
                let b = v
                    .origin
                    .transform_point(&Vector3::new(0.0, 0.0, length / 2.0));
                assert!(a.norm() < 1e-12);
                assert!((b - segs[v.link]).norm() < 1e-12);
            }
        }
        assert!(vis.iter().any(|v| matches!(v.shape, Shape::Sphere { .. })));
        assert_eq!(link_names(&arm, "A/").len(), arm.dof() + 2);
    }

    #[test]
    fn z_onto_handles_both_poles() {
        for d in [
            Vector3::z(),
            -Vector3::z(),
            Vector3::x(),
            Vector3::new(1.0, 2.0, -3.0).normalize(),
        ] {
            assert!((z_onto(&d).rotate(&Vector3::z()) - d).norm() < 1e-12);
        }
    }
}
