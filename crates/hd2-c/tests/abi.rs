//! The C ABI's contract, called as C calls it (raw pointers): every failure is a status with
//! a message naming the problem, never a crash; handles come back NULL from a failed
//! constructor; the fail-safe torques; the row-major layouts against the Rust servo.

use std::ffi::{CStr, CString};
use std::ptr::{null, null_mut};

use hd2_c::*;
use hd2_core::device::{DeviceModel, Servo};
use hd2_core::lie::Wrench;
use nalgebra::Vector6;

fn last_error() -> String {
    // SAFETY: hd2_last_error returns a NUL-terminated string owned by this thread.
    unsafe { CStr::from_ptr(hd2_last_error()) }
        .to_string_lossy()
        .into_owned()
}

fn preset() -> *mut hd2_device {
    let mut d = null_mut();
    let name = CString::new("hd2").unwrap();
    // SAFETY: valid string and out pointer.
    assert_eq!(
        unsafe { hd2_device_preset(name.as_ptr(), &mut d) },
        hd2_status::HD2_OK
    );
    d
}

#[test]
fn constructors_report_and_leave_null() {
    let mut d: *mut hd2_device = std::ptr::dangling_mut(); // a stale value the call must clear
    let bad = CString::new("phantom").unwrap();
    // SAFETY: valid pointers throughout (NULL where the test says so).
    unsafe {
        assert_eq!(
            hd2_device_preset(bad.as_ptr(), &mut d),
            hd2_status::HD2_ERROR_INVALID
        );
        assert!(d.is_null());
        assert!(
            last_error().contains("unknown preset 'phantom'"),
            "{}",
            last_error()
        );
        assert_eq!(
            hd2_device_preset(null(), &mut d),
            hd2_status::HD2_ERROR_NULL
        );
        assert!(last_error().contains("name: NULL"));
        assert_eq!(
            hd2_device_preset(bad.as_ptr(), null_mut()),
            hd2_status::HD2_ERROR_NULL
        );
        let missing = CString::new("/nonexistent/device.toml").unwrap();
        assert_eq!(
            hd2_device_from_file(missing.as_ptr(), &mut d),
            hd2_status::HD2_ERROR_FILE
        );
        assert!(d.is_null() && last_error().contains("/nonexistent/device.toml"));
        let text = CString::new("[device]\nname = 'x'\n[[arm]]\nname = 3\n").unwrap();
        assert_eq!(
            hd2_device_from_toml(text.as_ptr(), null(), &mut d),
            hd2_status::HD2_ERROR_FILE
        );
        assert!(!last_error().is_empty());
        let mut s = null_mut();
        assert_eq!(
            hd2_servo_new(null(), null(), &mut s),
            hd2_status::HD2_ERROR_NULL
        );
        assert!(s.is_null() && last_error().contains("device: NULL"));
        // A start with a NaN joint.
        let dev = preset();
        let mut start = vec![0.0; hd2_device_joint_count(dev)];
        start[3] = f64::NAN;
        assert_eq!(
            hd2_servo_new(dev, start.as_ptr(), &mut s),
            hd2_status::HD2_ERROR_INVALID
        );
        assert!(s.is_null());
        hd2_device_free(dev);
        hd2_device_free(null_mut());
        hd2_servo_free(null_mut());
        assert_eq!(hd2_device_active_count(null()), 0);
        assert_eq!(hd2_servo_active_count(null()), 0);
    }
}

#[test]
fn device_queries() {
    let dev = preset();
    let model = DeviceModel::hd2().unwrap();
    // SAFETY: a live device, buffers of the stated sizes.
    unsafe {
        assert_eq!(hd2_device_active_count(dev), 6);
        assert_eq!(hd2_device_joint_count(dev), model.joint_count());
        let mut buf = [0 as std::ffi::c_char; 4];
        let n = hd2_device_active_name(dev, 3, buf.as_mut_ptr(), buf.len());
        assert_eq!(n, "B.q1".len());
        assert_eq!(CStr::from_ptr(buf.as_ptr()).to_str().unwrap(), "B.q"); // truncated, NUL-ended
        assert_eq!(
            hd2_device_active_name(dev, 6, buf.as_mut_ptr(), buf.len()),
            0
        );
        let full = hd2_device_name(dev, null_mut(), 0);
        assert_eq!(full, model.name().len());
        let mut home = [0.0; 6];
        assert_eq!(
            hd2_device_home_active(dev, home.as_mut_ptr()),
            hd2_status::HD2_OK
        );
        assert_eq!(
            home.to_vec(),
            model.active_values(model.home().unwrap()).unwrap()
        );
        assert_eq!(
            CStr::from_ptr(hd2_status_name(hd2_status::HD2_ERROR_SINGULAR))
                .to_str()
                .unwrap(),
            "HD2_ERROR_SINGULAR"
        );
        assert_eq!(
            CStr::from_ptr(hd2_version()).to_str().unwrap(),
            env!("CARGO_PKG_VERSION")
        );
        hd2_device_free(dev);
    }
}

#[test]
fn step_matches_the_rust_servo_and_fails_safe() {
    let dev = preset();
    let model = DeviceModel::hd2().unwrap();
    let home = model.active_values(model.home().unwrap()).unwrap();
    let mut rust = Servo::new(model, None).unwrap();
    let mut s = null_mut();
    // SAFETY: live handles, buffers of the stated sizes; the misaligned and overlapping ones are
    // what the test checks are refused.
    unsafe {
        assert_eq!(hd2_servo_new(dev, null(), &mut s), hd2_status::HD2_OK);
        hd2_device_free(dev); // the servo holds its own copy
        let (mut pose, mut tau) = ([7.0; 16], [7.0; 6]);
        let mut info = std::mem::zeroed::<hd2_step_info>();
        assert_eq!(
            hd2_servo_last_step(s, &mut info),
            hd2_status::HD2_ERROR_NO_STEP
        );
        let mut c = std::mem::zeroed::<hd2_conditioning>();
        assert_eq!(
            hd2_servo_conditioning(s, &mut c),
            hd2_status::HD2_ERROR_NO_STEP
        );
        let zero = [0.0; 6];
        assert_eq!(
            hd2_servo_render(s, zero.as_ptr(), tau.as_mut_ptr(), null_mut()),
            hd2_status::HD2_ERROR_NO_STEP
        );
        assert_eq!(tau, [0.0; 6]);
        for k in 0..10 {
            let mut a = home.clone();
            a[0] += 1e-3 * k as f64;
            a[2] -= 1e-3 * k as f64;
            let w = [0.0, 0.01, 0.0, 1.0, -0.5 * k as f64, 2.0];
            assert_eq!(
                hd2_servo_step(
                    s,
                    a.as_ptr(),
                    w.as_ptr(),
                    pose.as_mut_ptr(),
                    tau.as_mut_ptr()
                ),
                hd2_status::HD2_OK
            );
            let r = rust
                .step(&a, &Wrench::from_vector(&Vector6::from_column_slice(&w)))
                .unwrap();
            let m = r.handle_pose.to_matrix();
            for i in 0..16 {
                assert_eq!(pose[i], m[(i / 4, i % 4)], "pose entry {i} (row-major)");
            }
            assert_eq!(&tau[..], rust.torques());
            assert_eq!(hd2_servo_last_step(s, &mut info), hd2_status::HD2_OK);
            assert_eq!(info.iterations as usize, r.iterations);
            assert_eq!(
                info.dropped.to_vec(),
                r.dropped.to_vector().as_slice().to_vec()
            );
        }
        // The device Jacobian, row-major, and a short buffer.
        let mut j = [0.0; 36];
        let mut cols = 0;
        assert_eq!(
            hd2_servo_device_jacobian(s, j.as_mut_ptr(), 6, &mut cols),
            hd2_status::HD2_ERROR_INVALID
        );
        assert_eq!(cols, 5);
        assert!(last_error().contains("6 × 5 = 30"));
        assert_eq!(
            hd2_servo_device_jacobian(s, j.as_mut_ptr(), 36, &mut cols),
            hd2_status::HD2_OK
        );
        let dj = rust.device_jacobian();
        for r in 0..6 {
            for c in 0..5 {
                assert_eq!(j[r * 5 + c], dj[(r, c)]);
            }
        }
        assert_eq!(hd2_servo_conditioning(s, &mut c), hd2_status::HD2_OK);
        let rc = rust.conditioning().unwrap();
        assert_eq!(
            (c.condition, c.sigma_min, c.classification),
            (rc.condition, rc.sigma_min, hd2_class::HD2_CLASS_REGULAR)
        );
        let mut q = vec![0.0; rust.q().len()];
        assert_eq!(hd2_servo_joints(s, q.as_mut_ptr()), hd2_status::HD2_OK);
        assert_eq!(q, rust.q());
        // Render at the last configuration = a step with that wrench at the same angles.
        let w = [0.02, 0.0, 0.0, -1.0, 0.0, 3.0];
        let mut dropped = [9.0; 6];
        assert_eq!(
            hd2_servo_render(s, w.as_ptr(), tau.as_mut_ptr(), dropped.as_mut_ptr()),
            hd2_status::HD2_OK
        );
        let d = rust
            .render(&Wrench::from_vector(&Vector6::from_column_slice(&w)))
            .unwrap();
        assert_eq!(&tau[..], rust.torques());
        assert_eq!(dropped.to_vec(), d.to_vector().as_slice().to_vec());

        // Failures: torques zeroed, pose untouched, a message; the servo recovers.
        let before = pose;
        let mut bad = home.clone();
        bad[1] = f64::INFINITY;
        assert_eq!(
            hd2_servo_step(
                s,
                bad.as_ptr(),
                w.as_ptr(),
                pose.as_mut_ptr(),
                tau.as_mut_ptr()
            ),
            hd2_status::HD2_ERROR_INVALID
        );
        assert_eq!((tau, pose), ([0.0; 6], before));
        assert!(last_error().contains("not finite"), "{}", last_error());
        assert_eq!(
            hd2_servo_last_step(s, &mut info),
            hd2_status::HD2_ERROR_NO_STEP
        );
        tau = [1.0; 6];
        assert_eq!(
            hd2_servo_step(s, null(), w.as_ptr(), pose.as_mut_ptr(), tau.as_mut_ptr()),
            hd2_status::HD2_ERROR_NULL
        );
        assert_eq!(tau, [0.0; 6]);
        assert!(last_error().contains("angles: NULL"));
        let nan_w = [0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0];
        assert_eq!(
            hd2_servo_step(
                s,
                home.as_ptr(),
                nan_w.as_ptr(),
                pose.as_mut_ptr(),
                tau.as_mut_ptr()
            ),
            hd2_status::HD2_ERROR_INVALID
        );
        // One buffer for both outputs: refused, not written through twice.
        let mut shared = [0.0; 22];
        assert_eq!(
            hd2_servo_step(
                s,
                home.as_ptr(),
                w.as_ptr(),
                shared.as_mut_ptr(),
                shared.as_mut_ptr().add(10)
            ),
            hd2_status::HD2_ERROR_INVALID
        );
        assert!(last_error().contains("overlap"));
        // A misaligned array.
        let mut bytes = [0u8; 8 * 8];
        let odd = bytes.as_mut_ptr().add(1).cast::<f64>();
        assert_eq!(
            hd2_servo_step(s, home.as_ptr(), w.as_ptr(), pose.as_mut_ptr(), odd),
            hd2_status::HD2_ERROR_INVALID
        );
        assert!(last_error().contains("torques_out: pointer not aligned"));
        // Far from any assembly: a kinematic status, then recovery.
        let mut wild = home.clone();
        wild[0] += 3.0;
        wild[3] -= 3.0;
        let st = hd2_servo_step(
            s,
            wild.as_ptr(),
            w.as_ptr(),
            pose.as_mut_ptr(),
            tau.as_mut_ptr(),
        );
        if st != hd2_status::HD2_OK {
            assert!(
                matches!(
                    st,
                    hd2_status::HD2_ERROR_NOT_CONVERGED
                        | hd2_status::HD2_ERROR_UNREACHABLE
                        | hd2_status::HD2_ERROR_FLOATED_MOTOR
                ),
                "{st:?}"
            );
            assert_eq!(tau, [0.0; 6]);
        }
        assert_eq!(
            hd2_servo_step(
                s,
                home.as_ptr(),
                w.as_ptr(),
                pose.as_mut_ptr(),
                tau.as_mut_ptr()
            ),
            hd2_status::HD2_OK
        );
        // Settings.
        assert_eq!(
            hd2_servo_set_max_floated_motion(s, -1.0),
            hd2_status::HD2_ERROR_INVALID
        );
        assert_eq!(hd2_servo_set_max_floated_motion(s, 0.1), hd2_status::HD2_OK);
        let sq = [1.5];
        assert_eq!(hd2_servo_set_squeeze(s, sq.as_ptr(), 1), hd2_status::HD2_OK);
        let too_many = [0.0; 7];
        assert_eq!(
            hd2_servo_set_squeeze(s, too_many.as_ptr(), 7),
            hd2_status::HD2_ERROR_INVALID
        );
        assert_eq!(hd2_servo_set_squeeze(s, null(), 0), hd2_status::HD2_OK);
        assert_eq!(
            hd2_servo_set_squeeze(null_mut(), sq.as_ptr(), 1),
            hd2_status::HD2_ERROR_NULL
        );
        hd2_servo_free(s);
    }
}
