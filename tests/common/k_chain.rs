//! The same arm in the `k` crate (an independent Rust kinematics library), built from
//! hd2's generic joint form; used by the cross-check test and the speed comparison.

use hd2::arm::{ArmModel, JointKind};
use hd2::lie::Se3;
use k::nalgebra as kn;

fn isometry(t: &Se3) -> kn::Isometry3<f64> {
    let [w, x, y, z] = t.rotation().to_quaternion();
    let p = t.translation();
    kn::Isometry3::from_parts(
        kn::Translation3::new(p.x, p.y, p.z),
        kn::UnitQuaternion::from_quaternion(kn::Quaternion::new(w, x, y, z)),
    )
}

/// Builds the chain; set `q + offset` as k's joint positions (k has no offsets).
pub fn to_k(arm: &ArmModel) -> k::SerialChain<f64> {
    let mut nodes: Vec<k::Node<f64>> = arm
        .joints()
        .iter()
        .map(|j| {
            let axis = kn::Unit::new_normalize(kn::Vector3::new(j.axis.x, j.axis.y, j.axis.z));
            let joint_type = match j.kind {
                JointKind::Revolute => k::JointType::Rotational { axis },
                JointKind::Prismatic => k::JointType::Linear { axis },
                JointKind::Spherical => panic!("the k crate has no spherical joint"),
            };
            k::NodeBuilder::new()
                .name(&j.name)
                .origin(isometry(&j.placement))
                .joint_type(joint_type)
                .into_node()
        })
        .collect();
    nodes.push(
        k::NodeBuilder::new()
            .name("tip")
            .origin(isometry(arm.tip()))
            .joint_type(k::JointType::Fixed)
            .into_node(),
    );
    for w in nodes.windows(2) {
        w[1].set_parent(&w[0]);
    }
    k::SerialChain::new_unchecked(k::Chain::from_root(nodes[0].clone()))
}

/// k's positions for hd2's `q`.
pub fn k_positions(arm: &ArmModel, q: &[f64]) -> Vec<f64> {
    arm.joints()
        .iter()
        .zip(q)
        .map(|(j, qi)| qi + j.offset)
        .collect()
}
