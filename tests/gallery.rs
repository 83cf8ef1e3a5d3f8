//! The gallery devices (`examples/*.toml`) against each device's own closed form: a planar
//! five-bar (circle intersection, distance-constraint Jacobian), a Falcon-type delta (Stamper's
//! inverse kinematics, its implicit Jacobian, all legs stretched) and a 6-UPS Gough–Stewart
//! platform (leg lengths, the inverse Jacobian of the unit leg lines, Dietmaier's 40 real
//! postures, a parallel singularity found on the closed form). Never against hd2 itself.

use std::f64::consts::PI;

use hd2_core::device::{
    AssemblyOptions, Classification, DeviceData, DeviceModel, ModeSearch, update,
};
use hd2_core::lie::{Se3, So3};
use nalgebra::{DMatrix, Matrix2, Matrix3, Matrix6, Vector2, Vector3};

fn load(name: &str) -> DeviceModel {
    let path = format!("{}/examples/{name}", env!("CARGO_MANIFEST_DIR"));
    hd2_io::device::device_from_toml_file(std::path::Path::new(&path)).expect(name)
}

/// Rows 3..6 (handle-point velocity) and 0..3 (angular velocity) of `J_T` through arm 0:
/// the motor-rate-to-handle-twist map (every rate is admissible on these devices).
fn motor_jacobian(dev: &DeviceModel, q: &[f64]) -> DMatrix<f64> {
    let mut data = DeviceData::new(dev);
    update(dev, &mut data, q).unwrap();
    assert_eq!(data.admissible_dim(), dev.active_joints().len());
    data.system_jacobian(0).clone()
}

fn assert_close(what: &str, got: f64, want: f64, tol: f64) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got:.17e}, closed form {want:.17e} (|Δ| = {:.2e} > {tol:.0e})",
        (got - want).abs()
    );
}

// ---------------------------------------------------------------- five-bar

const FB_A: [f64; 2] = [-0.04, 0.04];
const FB_L1: f64 = 0.10;
const FB_L2: f64 = 0.14;

fn fb_elbow(i: usize, th: f64) -> Vector2<f64> {
    Vector2::new(FB_A[i] + FB_L1 * th.cos(), FB_L1 * th.sin())
}

/// Both circle intersections (radius l2 about each elbow), the pen-away-from-base one first.
fn fb_forward(th: [f64; 2]) -> [Vector2<f64>; 2] {
    let (e1, e2) = (fb_elbow(0, th[0]), fb_elbow(1, th[1]));
    let d = e2 - e1;
    let g = d.norm() / 2.0;
    let h = (FB_L2 * FB_L2 - g * g).sqrt();
    let m = (e1 + e2) / 2.0;
    let n = Vector2::new(-d.y, d.x) / d.norm();
    let (p, q) = (m + n * h, m - n * h);
    if p.y >= q.y { [p, q] } else { [q, p] }
}

/// `A dp = B dθ` from `|p − e_i(θ_i)|² = l2²`: `J = A⁻¹ B`.
fn fb_jacobian(th: [f64; 2], p: Vector2<f64>) -> Matrix2<f64> {
    let mut a = Matrix2::zeros();
    let mut b = Matrix2::zeros();
    for i in 0..2 {
        let r = p - fb_elbow(i, th[i]);
        let de = Vector2::new(-FB_L1 * th[i].sin(), FB_L1 * th[i].cos());
        a[(i, 0)] = r.x;
        a[(i, 1)] = r.y;
        b[(i, i)] = r.dot(&de);
    }
    a.try_inverse().unwrap() * b
}

#[test]
fn five_bar_forward_kinematics_and_jacobian_match_the_circle_construction() {
    let dev = load("five_bar.toml");
    let home = dev.active_values(dev.home().unwrap()).unwrap();
    let mut checked = 0;
    for i in -3..=3 {
        for j in -3..=3 {
            let th = [home[0] + 0.08 * f64::from(i), home[1] + 0.08 * f64::from(j)];
            let st = dev
                .assemble(&th, None, &AssemblyOptions::default())
                .unwrap();
            let want = fb_forward(th)[0];
            let p = st.handle_pose.translation();
            assert_close("pen x", p.x, want.x, 1e-13);
            assert_close("pen y", p.y, want.y, 1e-13);
            assert_close("pen z", p.z, 0.0, 1e-15);
            let jt = motor_jacobian(&dev, &st.q);
            let jc = fb_jacobian(th, want);
            for r in 0..2 {
                for c in 0..2 {
                    assert_close("J_v", jt[(3 + r, c)], jc[(r, c)], 1e-12);
                }
                // Out of plane: no z velocity, no tilt.
                assert_close("v_z", jt[(5, r)], 0.0, 1e-15);
                assert_close("ω_x", jt[(0, r)], 0.0, 1e-15);
                assert_close("ω_y", jt[(1, r)], 0.0, 1e-15);
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 49);
}

#[test]
fn five_bar_has_both_circle_intersections_as_its_assembly_modes() {
    let dev = load("five_bar.toml");
    let th = [2.2, 0.9];
    let modes = dev.assemble_all(&th, &ModeSearch::default()).unwrap();
    let want = fb_forward(th);
    assert_eq!(modes.modes.len(), 2, "two circle intersections");
    for w in want {
        let hit = modes.modes.iter().any(|m| {
            let p = m.state.handle_pose.translation();
            (p.x - w.x).abs() < 1e-12 && (p.y - w.y).abs() < 1e-12
        });
        assert!(hit, "intersection {w:?} not among the modes");
    }
    for m in &modes.modes {
        assert!(m.state.closure_residual < 1e-12);
        assert_eq!(
            dev.active_values(&m.state.q).unwrap(),
            th.to_vec(),
            "motors held"
        );
    }
}

// ---------------------------------------------------------------- delta (Falcon, Stamper)

const DA: f64 = 0.060;
const DB: f64 = 0.1025;
const DC: f64 = 0.014;
const DD: f64 = 0.01125;
const DE: f64 = 0.01125;
const DF: f64 = -0.025;
const DR: f64 = 0.037233758;
const DS: f64 = -0.027330909;

fn delta_phi() -> [f64; 3] {
    let o = PI / 12.0;
    [PI / 2.0 + o, -PI / 6.0 + o, -5.0 * PI / 6.0 + o]
}

/// `p` in leg `i`'s frame, relative to its base: `Rz(φ)ᵀ p − (r, s, 0)`.
fn delta_leg_point(i: usize, p: &Vector3<f64>) -> Vector3<f64> {
    let ph = delta_phi()[i];
    Vector3::new(
        ph.cos() * p.x + ph.sin() * p.y - DR,
        -ph.sin() * p.x + ph.cos() * p.y - DS,
        p.z,
    )
}

/// Stamper's inverse kinematics of leg `i`: `(θ1, θ2, θ3)`.
fn delta_ik(i: usize, p: &Vector3<f64>) -> [f64; 3] {
    let l = delta_leg_point(i, p);
    let (pu, pv, pw) = (l.x, l.y, l.z);
    let t3 = ((pv + DF) / DB).acos();
    let rho = DB * t3.sin() + DD + DE;
    let k = pw * pw + (pu + DC) * (pu + DC) + DA * DA - rho * rho;
    let l0 = k - 2.0 * DA * (pu + DC);
    let l1 = -4.0 * DA * pw;
    let l2 = k + 2.0 * DA * (pu + DC);
    let t = -((l1 * l1 - 4.0 * l2 * l0).sqrt() + l1) / (2.0 * l2);
    let t1 = 2.0 * t.atan();
    let t2 = (-(DA * t1.cos() - DC - pu) / rho).acos();
    [t1, t2, t3]
}

/// `A dp + B dθ = 0` from `G_i = (u + c − a cos θ1)² + (w − a sin θ1)² − ρ(v)² = 0`:
/// `J = −A⁻¹ B` (world frame).
fn delta_jacobian(p: &Vector3<f64>, th: [f64; 3]) -> Matrix3<f64> {
    let mut a = Matrix3::zeros();
    let mut b = Matrix3::zeros();
    for i in 0..3 {
        let l = delta_leg_point(i, p);
        let (pu, pv, pw) = (l.x, l.y, l.z);
        let s3 = (1.0 - ((pv + DF) / DB).powi(2)).sqrt();
        let rho = DB * s3 + DD + DE;
        let drho = -(pv + DF) / (DB * s3);
        let (du, dw) = (pu + DC - DA * th[i].cos(), pw - DA * th[i].sin());
        let g_leg = Vector3::new(2.0 * du, -2.0 * rho * drho, 2.0 * dw);
        let ph = delta_phi()[i];
        // ∂(leg point)/∂p = Rz(φ)ᵀ.
        let g = Vector3::new(
            g_leg.x * ph.cos() - g_leg.y * ph.sin(),
            g_leg.x * ph.sin() + g_leg.y * ph.cos(),
            g_leg.z,
        );
        a.set_row(i, &g.transpose());
        b[(i, i)] = 2.0 * du * DA * th[i].sin() - 2.0 * dw * DA * th[i].cos();
    }
    -a.try_inverse().unwrap() * b
}

#[test]
fn delta_inverse_forward_and_jacobian_match_stampers_closed_form() {
    let dev = load("delta.toml");
    let mut checked = 0;
    for &(x, y, z) in &[
        (0.0, 0.0, 0.11),
        (0.02, -0.01, 0.12),
        (-0.03, 0.02, 0.10),
        (0.01, 0.03, 0.14),
        (-0.02, -0.025, 0.09),
    ] {
        let p = Vector3::new(x, y, z);
        let th: Vec<[f64; 3]> = (0..3).map(|i| delta_ik(i, &p)).collect();
        let motors: Vec<f64> = th.iter().map(|t| t[0]).collect();
        // Inverse kinematics of the handle pose (the platform keeps the world's orientation).
        let st = dev
            .inverse_pose(&Se3::new(So3::identity(), p), None)
            .unwrap();
        let got = dev.active_values(&st.q).unwrap();
        for i in 0..3 {
            assert_close("motor θ1", got[i], motors[i], 1e-11);
            let q = &st.q[dev.arm_range(i)];
            assert_close("knee θ2 − θ1", q[1], th[i][1] - th[i][0], 1e-11);
            assert_close("parallelogram θ3", q[2], th[i][2], 1e-11);
        }
        // Forward kinematics: assembled from Stamper's motor angles, the platform is at p.
        let fk = dev
            .assemble(&motors, None, &AssemblyOptions::default())
            .unwrap();
        let t = fk.handle_pose.translation();
        for r in 0..3 {
            assert_close("platform point", t[r], p[r], 1e-12);
        }
        assert!(
            fk.handle_pose.rotation().log().norm() < 1e-12,
            "platform turned"
        );
        let jt = motor_jacobian(&dev, &fk.q);
        let jc = delta_jacobian(&p, [motors[0], motors[1], motors[2]]);
        for r in 0..3 {
            for c in 0..3 {
                assert_close("J_v", jt[(3 + r, c)], jc[(r, c)], 1e-11);
                assert_close("J_ω (no rotation)", jt[(r, c)], 0.0, 1e-12);
            }
        }
        checked += 1;
    }
    assert_eq!(checked, 5);
}

#[test]
fn delta_with_every_leg_stretched_is_serial_as_the_closed_form_says() {
    let dev = load("delta.toml");
    // On the axis, knee straight (θ2 = θ1) in every leg: (u + c, w) = (a + ρ)(cos θ1, sin θ1).
    let pv = -DS;
    let t3 = ((pv + DF) / DB).acos();
    let rho = DB * t3.sin() + DD + DE;
    let uc = -DR + DC;
    let z = ((DA + rho).powi(2) - uc * uc).sqrt();
    let t1 = z.atan2(uc);
    let p = Vector3::new(0.0, 0.0, z);
    // The closed form: B = 0 (∂G/∂θ1 vanishes in every leg), so no motor rate moves the
    // platform — three lost directions.
    for i in 0..3 {
        let l = delta_leg_point(i, &p);
        let db = (l.x + DC) * t1.sin() - l.z * t1.cos();
        assert!(db.abs() < 1e-15, "leg {i} not stretched: {db:e}");
    }
    let q: Vec<f64> = (0..3).flat_map(|_| [t1, 0.0, t3, -t1]).collect();
    let a = dev.analyze(&q).unwrap();
    assert!(
        a.closure_residual < 1e-13,
        "closure {:e}",
        a.closure_residual
    );
    assert_eq!(a.classification, Classification::Serial);
    let smax = dev
        .analyze(dev.home().unwrap())
        .unwrap()
        .singular_values
        .device[0];
    for s in &a.singular_values.device {
        assert!(*s <= 1e-6 * smax, "σ = {s:e} with every leg stretched");
    }
}

// ---------------------------------------------------------------- Gough–Stewart (Dietmaier)

const GS_B: [[f64; 3]; 6] = [
    [0.0, 0.0, 0.0],
    [1.107915, 0.0, 0.0],
    [0.549094, 0.756063, 0.0],
    [0.735077, -0.223935, 0.525991],
    [0.514188, -0.526063, -0.368418],
    [0.590473, 0.094733, -0.205018],
];
const GS_P: [[f64; 3]; 6] = [
    [0.0, 0.0, 0.0],
    [0.542805, 0.0, 0.0],
    [0.956919, -0.528915, 0.0],
    [0.665885, -0.353482, 1.402538],
    [0.478359, 1.158742, 0.107672],
    [-0.137087, -0.235121, 0.353913],
];
const GS_L: [f64; 6] = [1.0, 0.645275, 1.086284, 1.503439, 1.281933, 0.771071];

fn gs_legs(pose: &Se3) -> [Vector3<f64>; 6] {
    std::array::from_fn(|i| pose.transform_point(&Vector3::from(GS_P[i])) - Vector3::from(GS_B[i]))
}

/// The inverse Jacobian: `l̇ = J_inv [ω; v]`, rows `[(R P_i) × n_i ; n_i]`.
fn gs_inverse_jacobian(pose: &Se3) -> Matrix6<f64> {
    let legs = gs_legs(pose);
    let mut m = Matrix6::zeros();
    for i in 0..6 {
        let n = legs[i].normalize();
        let r = pose.rotation().rotate(&Vector3::from(GS_P[i]));
        let w = r.cross(&n);
        m.fixed_view_mut::<1, 3>(i, 0).copy_from(&w.transpose());
        m.fixed_view_mut::<1, 3>(i, 3).copy_from(&n.transpose());
    }
    m
}

fn gs_pose(rot: [f64; 3], t: [f64; 3]) -> Se3 {
    Se3::new(So3::exp(&Vector3::from(rot)), Vector3::from(t))
}

#[test]
fn gough_stewart_inverse_kinematics_and_jacobian_match_the_leg_lines() {
    let dev = load("gough_stewart.toml");
    let home = dev.home_handle().unwrap().unwrap();
    for k in 0..6 {
        let f = f64::from(k);
        let d = gs_pose(
            [0.03 * f, -0.02 * f, 0.025 * f],
            [0.01 * f, 0.02 * f, -0.015 * f],
        );
        let pose = home * d;
        let st = dev.inverse_pose(&pose, None).unwrap();
        let lengths = dev.active_values(&st.q).unwrap();
        let legs = gs_legs(&pose);
        for i in 0..6 {
            assert_close("leg length", lengths[i], legs[i].norm(), 1e-12);
        }
        let jt = motor_jacobian(&dev, &st.q);
        let inv = gs_inverse_jacobian(&pose);
        // J_T maps leg rates to the platform twist [ω; v of its origin]: J_inv J_T = I.
        let prod = inv * jt;
        let err = (prod - DMatrix::<f64>::identity(6, 6)).abs().max();
        assert!(err < 1e-10, "J_inv J_T − I: {err:e} at pose {k}");
    }
}

#[test]
fn gough_stewart_finds_all_forty_real_postures_in_one_call() {
    let dev = load("gough_stewart.toml");
    let modes = dev.assemble_all(&GS_L, &ModeSearch::default()).unwrap();
    assert_eq!(
        modes.modes.len(),
        40,
        "Dietmaier's platform has 40 real postures"
    );
    let home = dev.home_handle().unwrap().unwrap();
    let mut home_found = false;
    for (k, m) in modes.modes.iter().enumerate() {
        let pose = m.state.handle_pose;
        // Each posture: the closed-form leg lengths are the given ones.
        for (i, leg) in gs_legs(&pose).iter().enumerate() {
            assert_close("posture leg length", leg.norm(), GS_L[i], 1e-11);
        }
        // Pairwise distinct platform poses.
        for other in &modes.modes[..k] {
            let d = other.state.handle_pose.difference(&pose);
            assert!(d.amax() > 1e-6, "postures {k} and another coincide");
        }
        // The published ground-truth posture (home) is one of them.
        if home.difference(&pose).amax() < 1e-9 {
            home_found = true;
        }
    }
    assert!(home_found, "the home posture is missing");
    // A third of the default starts already finds all 40 (0.7 s on one core: BENCHMARKS.md).
    let quick = ModeSearch {
        starts: 1000,
        ..ModeSearch::default()
    };
    assert_eq!(dev.assemble_all(&GS_L, &quick).unwrap().modes.len(), 40);
    // Stable order: by handle x.
    for w in modes.modes.windows(2) {
        assert!(w[0].state.handle_pose.translation().x <= w[1].state.handle_pose.translation().x);
    }
}

#[test]
fn gough_stewart_parallel_singularity_found_on_the_closed_form_is_parallel() {
    let dev = load("gough_stewart.toml");
    let home = dev.home_handle().unwrap().unwrap();
    // Turn the platform about the world z axis (about its origin) until det J_inv changes sign.
    let pose_at = |s: f64| Se3::new(So3::rz(s) * *home.rotation(), *home.translation());
    let det = |s: f64| gs_inverse_jacobian(&pose_at(s)).determinant();
    let (mut lo, mut hi) = (0.0, f64::NAN);
    for k in 1..=400 {
        let s = f64::from(k) * 0.005;
        if det(s).signum() != det(lo).signum() {
            hi = s;
            break;
        }
        lo = s;
    }
    assert!(hi.is_finite(), "no sign change of det J_inv within 2 rad");
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if det(mid).signum() == det(lo).signum() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let pose = pose_at(lo);
    let sv = gs_inverse_jacobian(&pose).singular_values();
    let (smin, smax) = (sv.min(), sv.max());
    assert!(smin < 1e-12 * smax, "closed form not singular: {smin:e}");
    let st = dev.inverse_pose(&pose, None).unwrap();
    let a = dev.analyze(&st.q).unwrap();
    assert_eq!(
        a.classification,
        Classification::Parallel,
        "J_inv rank 5 (σ_min/σ_max = {:e}): a parallel singularity",
        smin / smax
    );
    // And a regular pose beside it stays regular.
    let st = dev.inverse_pose(&pose_at(lo - 0.05), None).unwrap();
    assert_eq!(
        dev.analyze(&st.q).unwrap().classification,
        Classification::Regular
    );
}

/// The five-bar's two singularities, found on the closed form and classified as its
/// independent counts say: a straight elbow (`B` loses rank: a motor rate that moves nothing,
/// serial) and collinear distal links (`A` loses rank: the pen moves with the motors held,
/// parallel).
#[test]
fn five_bar_singularities_are_classified_as_the_closed_form_counts_say() {
    let dev = load("five_bar.toml");
    // Serial: L's elbow straight, the pen at distance l1 + l2 from motor 1 on a ray at 80°.
    let th1 = 80f64.to_radians();
    let p = Vector2::new(FB_A[0], 0.0) + Vector2::new(th1.cos(), th1.sin()) * (FB_L1 + FB_L2);
    // Motor 2 for that pen: the elbow-out branch of arm R.
    let d = p - Vector2::new(FB_A[1], 0.0);
    let c = (FB_L1 * FB_L1 + d.norm_squared() - FB_L2 * FB_L2) / (2.0 * FB_L1 * d.norm());
    let th2 = d.y.atan2(d.x) - c.acos();
    let e2 = fb_elbow(1, th2);
    let ph2 = (p.y - e2.y).atan2(p.x - e2.x);
    let q = vec![th1, 0.0, th2, ph2 - th2, th1 - ph2];
    let jc = fb_jacobian([th1, th2], p);
    assert!(
        jc.column(0).amax() < 1e-12,
        "closed form: motor 1 moves nothing"
    );
    let a = dev.analyze(&q).unwrap();
    assert!(a.closure_residual < 1e-13, "{}", a.closure_residual);
    assert_eq!(
        a.classification,
        Classification::Serial,
        "straight elbow: σ {:?}, serial arms {:?}, mobility {:?}",
        a.singular_values.device,
        a.serial_arms,
        a.mobility
    );
    // Parallel: the distal links collinear. With equal distal links that means the elbows
    // coincide (the pen between them would need them 2·l2 apart, beyond this device's reach):
    // the pen then turns about the common elbow with both motors held.
    let a2 = Vector2::new(FB_A[1], 0.0);
    let gap = |t: f64| (fb_elbow(0, t) - a2).norm() - FB_L1;
    let (mut lo, mut hi) = (0.0, PI);
    assert!(gap(lo).signum() != gap(hi).signum());
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if gap(mid).signum() == gap(lo).signum() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let th1 = 0.5 * (lo + hi);
    let e1 = fb_elbow(0, th1);
    let th2 = (e1.y).atan2(e1.x - FB_A[1]);
    let e2 = fb_elbow(1, th2);
    assert!((e1 - e2).amax() < 1e-15, "elbows coincide");
    let psi = 90f64.to_radians();
    let p = e1 + Vector2::new(psi.cos(), psi.sin()) * FB_L2;
    let (ph1, ph2) = (psi, psi);
    let q = vec![th1, ph1 - th1, th2, ph2 - th2, ph1 - ph2];
    let a_rows = nalgebra::Matrix2::new(p.x - e1.x, p.y - e1.y, p.x - e2.x, p.y - e2.y);
    assert!(
        a_rows.determinant().abs() < 1e-12 * FB_L2 * FB_L2,
        "closed form: A singular"
    );
    let a = dev.analyze(&q).unwrap();
    assert!(a.closure_residual < 1e-12, "{}", a.closure_residual);
    assert_eq!(
        a.classification,
        Classification::Parallel,
        "collinear distal links"
    );
}

/// A spherical joint's chart never shows as a device singularity (issue 22, item 7): turn the
/// platform a quarter turn about leg 1's own y axis through its platform point, so leg 1 stays
/// put and its spherical joint turns exactly `Ry(π/2)` in the leg frame — where a 3-R x-y-z
/// chart locks. The independent count (the leg lines' inverse Jacobian, full rank) says
/// regular, and so does hd2 with `kind = "spherical"`; the same legs written as three revolutes
/// lose a direction of that chart there (shown for contrast).
#[test]
fn gough_stewart_spherical_chart_lock_is_not_a_device_singularity() {
    let dev = load("gough_stewart.toml");
    let home = dev.home_handle().unwrap().unwrap();
    // Leg 1 runs from B1 = 0 to the platform point P1 = 0, i.e. to the platform origin; its
    // frame is Rz(u1) Ry(u2) with Rz(u1) Ry(u2) e_x along the leg, so its y axis is Rz(u1) e_y.
    let n = gs_legs(&home)[0].normalize();
    let u1 = n.y.atan2(n.x);
    let axis = Vector3::new(-u1.sin(), u1.cos(), 0.0);
    let turn = So3::exp(&(axis * (PI / 2.0)));
    let p1 = *home.translation();
    let pose = Se3::new(turn * *home.rotation(), p1);
    let inv = gs_inverse_jacobian(&pose);
    let sv = inv.singular_values();
    assert!(
        sv.min() > 1e-3 * sv.max(),
        "the closed form is regular: {sv:?}"
    );
    let st = dev.inverse_pose(&pose, None).unwrap();
    for (i, leg) in gs_legs(&pose).iter().enumerate() {
        let l = dev.active_values(&st.q).unwrap()[i];
        assert_close("leg length at the lock", l, leg.norm(), 1e-12);
    }
    // Leg 1's spherical joint: exactly the quarter turn about its own y axis.
    let phi = Vector3::new(st.q[3], st.q[4], st.q[5]);
    assert!(
        (phi - Vector3::new(0.0, PI / 2.0, 0.0)).amax() < 1e-9,
        "{phi:?}"
    );
    let a = dev.analyze(&st.q).unwrap();
    assert_eq!(a.classification, Classification::Regular);
    let jt = motor_jacobian(&dev, &st.q);
    let err = (inv * jt - DMatrix::<f64>::identity(6, 6)).abs().max();
    assert!(err < 1e-9, "J_inv J_T − I at the lock: {err:e}");

    // The same platform with each spherical joint as three revolutes about x, y, z.
    let path = format!("{}/examples/gough_stewart.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap().replace(
        r#"{ name = "s", kind = "spherical", active = false },"#,
        r#"{ name = "s1", active = false, axis = [1.0, 0.0, 0.0] },
  { name = "s2", active = false, axis = [0.0, 1.0, 0.0] },
  { name = "s3", active = false, axis = [0.0, 0.0, 1.0] },"#,
    );
    let three =
        hd2_io::device::device_from_toml_str(&text, "3r.toml", std::path::Path::new(".")).unwrap();
    let st3 = three.inverse_pose(&pose, Some(&st.q)).unwrap();
    assert!(
        (st3.q[4].abs() - PI / 2.0).abs() < 1e-6,
        "s2 at the lock: {}",
        st3.q[4]
    );
    assert_ne!(
        three.analyze(&st3.q).unwrap().classification,
        Classification::Regular,
        "three revolutes lose a direction at their chart's lock"
    );
}
