//! The Rust side of `scripts/bench-c`: the same loop as `benches/c/step_timing.c` on the Rust
//! `Servo` (pose read row-major and torques copied, as the C side receives them); prints the
//! best round's ns per cycle. Arguments: cycles per round (200 000), rounds (5).

use std::hint::black_box;
use std::time::Instant;

use hd2_core::device::{DeviceModel, Servo};
use hd2_core::lie::Wrench;
use nalgebra::Vector6;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(200_000);
    let rounds: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(5);
    let dev = DeviceModel::hd2().expect("the HD² preset");
    let home = dev
        .active_values(dev.home().expect("a home"))
        .expect("home motors");
    let mut servo = Servo::new(dev, None).expect("a servo");
    let sweep = [1.0, 0.0, -1.0, 0.0, 0.5, 0.0];
    let (mut angles, mut pose, mut tau) = ([0.0; 6], [0.0; 16], [0.0; 6]);
    let mut best = f64::INFINITY;
    for _ in 0..rounds {
        let t0 = Instant::now();
        for k in 0..n {
            let d = 2e-3 * ((k % 20) as f64 - 10.0) / 10.0;
            let s = (k % 4 + 1) as f64;
            for i in 0..6 {
                angles[i] = home[i] + d * sweep[i];
            }
            let w = Wrench::from_vector(&Vector6::new(0.0, 0.01 * s, 0.0, 0.5 * s, -1.0, 2.0));
            let st = servo.step(black_box(&angles), &w).expect("a servo cycle");
            let m = st.handle_pose.to_matrix();
            for (i, p) in pose.iter_mut().enumerate() {
                *p = m[(i / 4, i % 4)];
            }
            tau.copy_from_slice(servo.torques());
            black_box((&pose, &tau));
        }
        best = best.min(t0.elapsed().as_secs_f64() * 1e9 / n as f64);
    }
    println!("rust {best:.1} ns per cycle (pose {:.17})", pose[3]);
}
