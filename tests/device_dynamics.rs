//! Closed-chain dynamics (issue 26 item 3) against independent computations that never use
//! the elimination's `S` or `N`: the gravity torques as the derivative of the potential energy
//! along motions that assembly (loop closure alone) produces from changed motor readings, the
//! idle torque as the potential's derivative along the eliminated joint's turn with the motors
//! held, and the mass matrix as the kinetic energy of every body from finite differences of its
//! frames along assembled motions.

use hd2::device::{AssemblyOptions, DeviceData, DeviceModel, gravity_torques, mass_matrix, update};
use nalgebra::{DVector, Vector3};

#[path = "common/alloc_count.rs"]
mod alloc_count;

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

#[path = "common/bodies.rs"]
mod bodies;
use bodies::{Stream, hd2_with_bodies};

/// Potential energy `V = −Σ m gᵀ c` of every body, in the world.
fn potential(dev: &DeviceModel, q: &[f64], g: &Vector3<f64>) -> f64 {
    let mut v = 0.0;
    for (k, da) in dev.arms().iter().enumerate() {
        let frames = da.arm.frames(&q[dev.arm_range(k)]).unwrap();
        for i in 0..da.arm.joint_count() {
            let b = da.arm.inertia(i);
            let c = da
                .base
                .transform_point(&frames[i + 1].transform_point(b.com()));
            v -= b.mass() * g.dot(&c);
        }
    }
    v
}

/// Kinetic energy of every body (and rotor) moving from `minus` to `plus` in `2h`: each body's
/// twist in its own frame is `log(T₋⁻¹ T₊) / 2h`.
fn kinetic(dev: &DeviceModel, minus: &[f64], plus: &[f64], h: f64) -> f64 {
    let mut e = 0.0;
    for (k, da) in dev.arms().iter().enumerate() {
        let range = dev.arm_range(k);
        let (fm, fp) = (
            da.arm.frames(&minus[range.clone()]).unwrap(),
            da.arm.frames(&plus[range.clone()]).unwrap(),
        );
        for i in 0..da.arm.joint_count() {
            let t = (fm[i + 1].inverse() * fp[i + 1]).log().to_vector() / (2.0 * h);
            e += 0.5 * t.dot(&(da.arm.inertia(i).matrix() * t));
        }
        for (i, a) in da.arm.armature().iter().enumerate() {
            let (c, m, _) = da.arm.coupling(i);
            let rate = (plus[range.start + c] - minus[range.start + c]) / (2.0 * h);
            e += 0.5 * a * (m * rate).powi(2);
        }
    }
    e
}

/// The device assembled from the motors `a + step · rate`, starting at `q`.
fn assembled(
    dev: &DeviceModel,
    q: &[f64],
    a: &[f64],
    rate: &[f64],
    step: f64,
) -> hd2::device::DeviceState {
    let t: Vec<f64> = a.iter().zip(rate).map(|(x, y)| x + step * y).collect();
    dev.assemble(&t, Some(q), &AssemblyOptions::default())
        .unwrap()
}

/// Closed configurations: home and a few assembled from moved motors.
fn configurations(dev: &DeviceModel) -> Vec<Vec<f64>> {
    let home = dev.home().unwrap().to_vec();
    let base = dev.active_values(&home).unwrap();
    let mut out = vec![home.clone()];
    let mut r = Stream(99);
    for _ in 0..4 {
        let a: Vec<f64> = base.iter().map(|x| x + 0.15 * r.next()).collect();
        let lenient = AssemblyOptions {
            max_floated_motion: f64::INFINITY,
            ..AssemblyOptions::default()
        };
        out.push(dev.assemble(&a, Some(&home), &lenient).unwrap().q);
    }
    out
}

#[test]
fn gravity_torques_are_the_potential_gradient_along_assembled_motions() {
    let h = 1e-5;
    for (seed, on_axis) in [(1, true), (2, false), (3, true)] {
        let dev = hd2_with_bodies(seed, on_axis);
        let mut data = DeviceData::new(&dev);
        for (ci, q) in configurations(&dev).iter().enumerate() {
            // Gravity along −z, and tilted (the arms' bases are turned differently).
            for g in [
                Vector3::new(0.0, 0.0, -9.80665),
                Vector3::new(2.0, -3.0, -8.5),
            ] {
                let mut tau = vec![0.0; 6];
                let hold = gravity_torques(&dev, &mut data, q, &g, &mut tau).unwrap();
                let a = dev.active_values(q).unwrap();
                let mut r = Stream(seed * 100 + ci as u64);
                for _ in 0..3 {
                    // Any motor change: assembly takes its compatible part.
                    let d: Vec<f64> = (0..6).map(|_| r.next()).collect();
                    let moved = |s: f64| {
                        let t: Vec<f64> = a.iter().zip(&d).map(|(x, y)| x + s * h * y).collect();
                        dev.assemble(&t, Some(q), &AssemblyOptions::default())
                            .unwrap()
                            .q
                    };
                    let (qp, qm) = (moved(1.0), moved(-1.0));
                    let dv = potential(&dev, &qp, &g) - potential(&dev, &qm, &g);
                    let (ap, am) = (
                        dev.active_values(&qp).unwrap(),
                        dev.active_values(&qm).unwrap(),
                    );
                    let work: f64 = tau
                        .iter()
                        .zip(ap.iter().zip(&am))
                        .map(|(t, (p, m))| t * (p - m))
                        .sum();
                    let scale = tau.iter().map(|t| t.abs()).fold(0.0, f64::max) * 2.0 * h;
                    assert!(
                        (dv - work).abs() < 1e-6 * scale,
                        "seed {seed} config {ci}: dV {dv:e} vs τ·Δθ {work:e}"
                    );
                }
                // The idle motion: the eliminated joint (B.q6) turned with the motors held.
                let e = dev
                    .dependent_twists()
                    .iter()
                    .find(|t| t.eliminated)
                    .unwrap();
                let ie = dev.arm_range(e.second_arm).start + e.second_joint;
                let turned = |s: f64| {
                    let mut g0 = q.clone();
                    g0[ie] += s * h;
                    dev.assemble(&a, Some(&g0), &AssemblyOptions::default())
                        .unwrap()
                        .q
                };
                let (qp, qm) = (turned(1.0), turned(-1.0));
                assert!(
                    (qp[ie] - q[ie] - h).abs() < 1e-15,
                    "the eliminated joint is the gauge"
                );
                let didle = (potential(&dev, &qp, &g) - potential(&dev, &qm, &g)) / (2.0 * h);
                assert!(
                    (didle - hold.idle).abs() < 1e-7 * (1.0 + didle.abs()),
                    "seed {seed} config {ci}: idle {} vs dV/dφ {didle:e}",
                    hold.idle
                );
                if on_axis {
                    assert!(hold.idle.abs() < 1e-12, "on-axis bodies: {:e}", hold.idle);
                } else {
                    assert!(hold.idle.abs() > 1e-4, "off-axis bodies: {:e}", hold.idle);
                }
            }
        }
    }
}

#[test]
fn mass_matrix_is_the_kinetic_energy_along_assembled_motions() {
    let h = 1e-6;
    let dev = hd2_with_bodies(5, false);
    let mut data = DeviceData::new(&dev);
    for (ci, q) in configurations(&dev).iter().enumerate() {
        let ma = mass_matrix(&dev, &mut data, q).unwrap();
        assert_eq!(ma.shape(), (5, 5));
        assert!((&ma - ma.transpose()).amax() == 0.0);
        assert!(ma.clone().cholesky().is_some(), "M_a is positive definite");
        update(&dev, &mut data, q).unwrap();
        let n = data.admissible_basis().into_owned();
        let a = dev.active_values(q).unwrap();
        let mut r = Stream(40 + ci as u64);
        for _ in 0..4 {
            let u = DVector::from_iterator(5, (0..5).map(|_| r.next()));
            let rate = &n * &u;
            let moved = |s: f64| assembled(&dev, q, &a, rate.as_slice(), s * h).q;
            let e = kinetic(&dev, &moved(-1.0), &moved(1.0), h);
            let predicted = 0.5 * (u.transpose() * &ma * &u)[(0, 0)];
            assert!(
                (e - predicted).abs() < 1e-6 * predicted,
                "config {ci}: kinetic energy {e:e} vs ½ uᵀ M_a u {predicted:e}"
            );
        }
    }
}

#[test]
fn gravity_compensation_checks_its_inputs_and_does_not_allocate() {
    let dev = hd2_with_bodies(8, true);
    let mut data = DeviceData::new(&dev);
    let q = dev.home().unwrap().to_vec();
    let g = Vector3::new(0.0, 0.0, -9.80665);
    let mut tau = vec![0.0; 6];
    assert!(gravity_torques(&dev, &mut data, &q, &g, &mut tau[..5]).is_err());
    assert!(
        gravity_torques(
            &dev,
            &mut data,
            &q,
            &Vector3::new(f64::NAN, 0.0, 0.0),
            &mut tau
        )
        .is_err()
    );
    let mut bad = q.clone();
    bad[3] = f64::NAN;
    assert!(gravity_torques(&dev, &mut data, &bad, &g, &mut tau).is_err());
    gravity_torques(&dev, &mut data, &q, &g, &mut tau).unwrap();
    let n = alloc_count::allocations_during(|| {
        for _ in 0..100 {
            gravity_torques(&dev, &mut data, &q, &g, &mut tau).unwrap();
        }
    });
    assert_eq!(n, 0, "allocations in 100 calls");
    // No bodies, no torques.
    let bare = DeviceModel::hd2().unwrap();
    let mut bd = DeviceData::new(&bare);
    let hold = gravity_torques(&bare, &mut bd, &q, &g, &mut tau).unwrap();
    assert!(tau.iter().all(|t| *t == 0.0) && hold.idle == 0.0);
}

/// Issue 26 item 4: a servo with gravity compensation adds, each cycle, the torques that hold
/// the device against gravity at the cycle's configuration to the rendered wrench's; `render`
/// (the split cycle) gives the same; the idle torque is reported; allocation-free.
#[test]
fn servo_adds_gravity_compensation() {
    use hd2::device::{Servo, torques};
    use hd2::lie::Wrench;
    let dev = hd2_with_bodies(11, false);
    let g = Vector3::new(0.0, 0.0, -9.80665);
    let home = dev.home().unwrap().to_vec();
    let mut plain = Servo::new(dev.clone(), None).unwrap();
    let mut comp = Servo::new(dev.clone(), None).unwrap();
    comp.set_gravity(Some(g)).unwrap();
    assert!(
        comp.set_gravity(Some(Vector3::new(f64::INFINITY, 0.0, 0.0)))
            .is_err()
    );
    assert_eq!(comp.gravity(), Some(g));
    let w = Wrench::new(Vector3::new(0.01, 0.0, 0.0), Vector3::new(0.5, -1.0, 0.3));
    let base = dev.active_values(&home).unwrap();
    let mut data = DeviceData::new(&dev);
    for i in 0..20 {
        let a: Vec<f64> = base
            .iter()
            .enumerate()
            .map(|(g, x)| x + 0.002 * i as f64 * (g as f64 - 2.5))
            .collect();
        let sp = plain.step(&a, &w).unwrap();
        let sc = comp.step(&a, &w).unwrap();
        assert_eq!(plain.q(), comp.q());
        let mut tg = vec![0.0; 6];
        let hold = gravity_torques(&dev, &mut data, comp.q(), &g, &mut tg).unwrap();
        for ((c, p), t) in comp.torques().iter().zip(plain.torques()).zip(&tg) {
            let want = p + t;
            assert!((c - want).abs() < 1e-12 * (1.0 + want.abs()), "cycle {i}");
        }
        assert!((sc.gravity_idle - hold.idle).abs() < 1e-12 * (1.0 + hold.idle.abs()));
        assert!(sc.gravity_idle.abs() > 1e-6 && sp.gravity_idle == 0.0);
        // The statics part is the plain servo's torques (same configuration, same wrench).
        let mut ts = vec![0.0; 6];
        update(&dev, &mut data, comp.q()).unwrap();
        torques(&mut data, &w, &[], &mut ts).unwrap();
        assert!(
            ts.iter()
                .zip(plain.torques())
                .all(|(a, b)| (a - b).abs() < 1e-12)
        );
        let stepped = comp.torques().to_vec();
        comp.render(&w).unwrap();
        assert_eq!(comp.torques(), stepped.as_slice(), "render = step");
    }
    let a = base.clone();
    let n = alloc_count::allocations_during(|| {
        for _ in 0..100 {
            comp.step(&a, &w).unwrap();
        }
    });
    assert_eq!(n, 0, "allocations in 100 compensated cycles");
    // A failed cycle outputs zero torques, compensation included.
    let mut bad = a.clone();
    bad[0] = f64::NAN;
    assert!(comp.step(&bad, &w).is_err());
    assert!(comp.torques().iter().all(|t| *t == 0.0));
}

/// Issue 26 item 4: the apparent inertia `Λ` is the kinetic energy per handle twist along
/// assembled motions (`½ t_cᵀ Λ t_c`, the handle twist from differences of the handle pose, the
/// energy from the bodies' frames), the mobility's force block bounds the apparent mass along
/// every direction by its extremes, and a device without bodies is an error.
#[test]
fn apparent_inertia_is_the_kinetic_energy_per_handle_twist() {
    use hd2::device::apparent_inertia;
    let h = 1e-6;
    let dev = hd2_with_bodies(21, false);
    let mut data = DeviceData::new(&dev);
    for (ci, q) in configurations(&dev).iter().enumerate() {
        let ai = apparent_inertia(&dev, &mut data, q).unwrap();
        assert_eq!(ai.matrix.shape(), (5, 5));
        assert!(ai.mass_min > 0.0 && ai.mass_min <= ai.mass_max && ai.mass_max.is_finite());
        update(&dev, &mut data, q).unwrap();
        let n = data.admissible_basis().into_owned();
        let a = dev.active_values(q).unwrap();
        let mut r = Stream(60 + ci as u64);
        for _ in 0..4 {
            let u = DVector::from_iterator(5, (0..5).map(|_| r.next()));
            let rate = &n * &u;
            let moved = |s: f64| assembled(&dev, q, &a, rate.as_slice(), s * h);
            let (p, m) = (moved(1.0), moved(-1.0));
            let e = kinetic(&dev, &m.q, &p.q, h);
            let (hp, hm) = (p.handle_pose, m.handle_pose);
            let w = (*hp.rotation() * hm.rotation().inverse()).log() / (2.0 * h);
            let v = (hp.translation() - hm.translation()) / (2.0 * h);
            let t = DVector::from_vec(vec![w.x, w.y, w.z, v.x, v.y, v.z]);
            let tc = ai.basis.transpose() * t;
            let predicted = 0.5 * (tc.transpose() * &ai.matrix * &tc)[(0, 0)];
            assert!(
                (e - predicted).abs() < 1e-6 * predicted,
                "config {ci}: kinetic energy {e:e} vs ½ t_cᵀ Λ t_c {predicted:e}"
            );
        }
        for _ in 0..20 {
            let d = Vector3::new(r.next(), r.next(), r.next()).normalize();
            let block = ai.mobility.fixed_view::<3, 3>(3, 3).into_owned();
            let mass = 1.0 / d.dot(&(block * d));
            assert!(mass >= ai.mass_min * (1.0 - 1e-12) && mass <= ai.mass_max * (1.0 + 1e-12));
        }
    }
    let bare = DeviceModel::hd2().unwrap();
    let mut bd = DeviceData::new(&bare);
    let e = apparent_inertia(&bare, &mut bd, bare.home().unwrap()).unwrap_err();
    assert!(e.to_string().contains("moves no mass"), "{e}");
}
