//! Through the C ABI, a servo cycle allocates nothing: `hd2_servo_step` (FK + torques), the
//! CHAI3D split (`hd2_servo_step` with no wrench, then `hd2_servo_render`), and the per-cycle
//! reads (`hd2_servo_last_step`, `hd2_servo_conditioning`, `hd2_servo_device_jacobian`).

#[path = "../../../tests/common/alloc_count.rs"]
mod alloc_count;

use alloc_count::{Counting, allocations_during};
use hd2_c::*;
use std::ffi::CString;
use std::ptr::{null, null_mut};

#[global_allocator]
static ALLOC: Counting = Counting;

#[test]
fn a_servo_cycle_through_the_abi_does_not_allocate() {
    let name = CString::new("hd2").unwrap();
    let (mut dev, mut s) = (null_mut(), null_mut());
    // SAFETY: live handles and buffers of the stated sizes.
    unsafe {
        assert_eq!(
            hd2_device_preset(name.as_ptr(), &mut dev),
            hd2_status::HD2_OK
        );
        let mut home = [0.0; 6];
        assert_eq!(
            hd2_device_home_active(dev, home.as_mut_ptr()),
            hd2_status::HD2_OK
        );
        assert_eq!(hd2_servo_new(dev, null(), &mut s), hd2_status::HD2_OK);
        let (mut pose, mut tau, mut j) = ([0.0; 16], [0.0; 6], [0.0; 36]);
        let w = [0.0, 0.01, 0.0, 0.5, -1.0, 2.0];
        let none = [0.0; 6];
        let mut info = std::mem::zeroed::<hd2_step_info>();
        let mut c = std::mem::zeroed::<hd2_conditioning>();
        let mut cols = 0;
        let mut a = home;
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
        let n = allocations_during(|| {
            for k in 0..200 {
                let d = (k as f64 * 0.05).sin() * 2e-3;
                a[0] = home[0] + d;
                a[2] = home[2] - d;
                a[4] = home[4] + 0.5 * d;
                let ok = hd2_status::HD2_OK;
                if k % 2 == 0 {
                    assert_eq!(
                        hd2_servo_step(
                            s,
                            a.as_ptr(),
                            w.as_ptr(),
                            pose.as_mut_ptr(),
                            tau.as_mut_ptr()
                        ),
                        ok
                    );
                } else {
                    assert_eq!(
                        hd2_servo_step(
                            s,
                            a.as_ptr(),
                            none.as_ptr(),
                            pose.as_mut_ptr(),
                            tau.as_mut_ptr()
                        ),
                        ok
                    );
                    assert_eq!(
                        hd2_servo_render(s, w.as_ptr(), tau.as_mut_ptr(), null_mut()),
                        ok
                    );
                }
                assert_eq!(hd2_servo_last_step(s, &mut info), ok);
                assert_eq!(hd2_servo_conditioning(s, &mut c), ok);
                assert_eq!(
                    hd2_servo_device_jacobian(s, j.as_mut_ptr(), 36, &mut cols),
                    ok
                );
            }
        });
        assert_eq!(n, 0, "{n} allocations in 200 cycles through the C ABI");
        hd2_servo_free(s);
        hd2_device_free(dev);
    }
}
