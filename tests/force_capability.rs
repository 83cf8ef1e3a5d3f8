//! Force capability (issue 26 item 4) against a reference that shares none of its algebra: the
//! largest force along a direction `d` is `1 / min_s max_g |τ_g(d, s)| / limit_g`, with `τ(d, s)`
//! the statics' torques for the unit force `d` plus the squeeze `s` (`hd2::device::torques`),
//! minimised over `s` by ternary search (the objective is convex in `s`).

use hd2::device::{DeviceData, DeviceModel, force_capability, torques, update};
use hd2::lie::Wrench;
use nalgebra::Vector3;

fn reach(data: &mut DeviceData, d: &Vector3<f64>, limits: &[f64], squeeze: bool) -> f64 {
    let mut tau = vec![0.0; limits.len()];
    let mut load = |s: f64| {
        let sq = [s];
        let sq: &[f64] = if squeeze { &sq } else { &[] };
        torques(data, &Wrench::new(Vector3::zeros(), *d), sq, &mut tau).unwrap();
        tau.iter()
            .zip(limits)
            .map(|(t, l)| t.abs() / l)
            .fold(0.0, f64::max)
    };
    if !squeeze {
        return 1.0 / load(0.0);
    }
    let (mut lo, mut hi) = (-1e3, 1e3);
    for _ in 0..300 {
        let (a, b) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
        if load(a) < load(b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    1.0 / load(0.5 * (lo + hi))
}

#[test]
fn the_force_polytope_bounds_every_direction_and_its_extremes_are_reached() {
    let dev = DeviceModel::hd2().unwrap();
    let home = dev.home().unwrap().to_vec();
    let mut configs = vec![home.clone()];
    let a0 = dev.active_values(&home).unwrap();
    for (i, d) in [(0usize, 0.1), (4, -0.12)] {
        let mut a = a0.clone();
        a[i] += d;
        let lenient = hd2::device::AssemblyOptions {
            max_floated_motion: f64::INFINITY,
            ..Default::default()
        };
        configs.push(dev.assemble(&a, Some(&home), &lenient).unwrap().q);
    }
    let limits = [0.3, 0.25, 0.2, 0.3, 0.28, 0.18];
    let mut data = DeviceData::new(&dev);
    let mut state = 12345u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    };
    for (ci, q) in configs.iter().enumerate() {
        let fc = force_capability(&dev, &mut data, q, Some(&limits)).unwrap();
        assert!(fc.squeeze, "the HD² has one internal wrench");
        assert!(fc.isotropic > 0.0 && fc.isotropic <= fc.max);
        update(&dev, &mut data, q).unwrap();
        let at = |data: &mut DeviceData, d: &Vector3<f64>| reach(data, d, &limits, true);
        let r_iso = at(&mut data, &fc.isotropic_direction);
        assert!(
            (r_iso - fc.isotropic).abs() < 1e-8 * fc.isotropic,
            "config {ci}: weakest direction reaches {r_iso}, isotropic {}",
            fc.isotropic
        );
        let r_max = at(&mut data, &fc.max_direction);
        assert!(
            (r_max - fc.max).abs() < 1e-8 * fc.max,
            "config {ci}: farthest vertex reaches {r_max}, max {}",
            fc.max
        );
        for _ in 0..200 {
            let d = Vector3::new(next(), next(), next()).normalize();
            let r = at(&mut data, &d);
            assert!(
                r >= fc.isotropic * (1.0 - 1e-9) && r <= fc.max * (1.0 + 1e-9),
                "config {ci}: {r}"
            );
        }
        // The squeeze helps: without it every direction reaches less or as much.
        let d = fc.max_direction;
        assert!(reach(&mut data, &d, &limits, false) <= r_max * (1.0 + 1e-12));
    }
}

#[test]
fn force_capability_needs_limits() {
    let dev = DeviceModel::hd2().unwrap();
    let home = dev.home().unwrap().to_vec();
    let mut data = DeviceData::new(&dev);
    let e = force_capability(&dev, &mut data, &home, None).unwrap_err();
    assert!(e.to_string().contains("has no effort limit"), "{e}");
    let e = force_capability(&dev, &mut data, &home, Some(&[1.0; 5])).unwrap_err();
    assert!(e.to_string().contains("torque limits"), "{e}");
    let e = force_capability(
        &dev,
        &mut data,
        &home,
        Some(&[1.0, 1.0, -1.0, 1.0, 1.0, 1.0]),
    )
    .unwrap_err();
    assert!(e.to_string().contains("A.q3"), "{e}");
}
