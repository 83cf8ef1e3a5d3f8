//! Cross-check against an independent library: the `k` crate's forward kinematics and its
//! world-aligned Jacobian at the end link (rows `[v; ω]`, i.e. hd2's `Aligned` with the
//! blocks swapped, Pinocchio's LOCAL_WORLD_ALIGNED order).

mod common;

use common::k_chain::{k_positions, to_k};
use common::strategies as gen_;
use hd2::arm::JacobianFrame;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn fk_and_jacobian_match_k((arm, q) in gen_::arm_and_q()) {
        let chain = to_k(&arm);
        chain.set_joint_positions_unchecked(&k_positions(&arm, &q));
        chain.update_transforms();
        let theirs = chain.end_transform().to_homogeneous();
        let ours = arm.forward(&q).unwrap().to_matrix();
        for r in 0..4 {
            for c in 0..4 {
                prop_assert!((theirs[(r, c)] - ours[(r, c)]).abs() < 1e-12, "FK differs at ({r},{c})");
            }
        }
        let jk = k::jacobian(&chain);
        let j = arm.jacobian_at(&q, JacobianFrame::Aligned).unwrap();
        prop_assert_eq!(jk.ncols(), arm.dof());
        for c in 0..arm.dof() {
            for r in 0..3 {
                prop_assert!((jk[(r, c)] - j[(r + 3, c)]).abs() < 1e-12, "v differs");
                prop_assert!((jk[(r + 3, c)] - j[(r, c)]).abs() < 1e-12, "ω differs");
            }
        }
    }
}
