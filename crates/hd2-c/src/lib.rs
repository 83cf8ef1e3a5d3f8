//! The C ABI of hd2: what a C or C++ haptics stack (a CHAI3D device class, an S-function, a
//! ROS 2 controller) calls each servo cycle.
//!
//! Two opaque handles — [`hd2_device`] (a device model: the HD² preset, a device file, or
//! device-file text) and [`hd2_servo`] (the per-cycle state of [`Servo`]) — and plain functions
//! on them. The header `include/hd2.h` is generated from this file by cbindgen (a test checks
//! the committed header is current); `scripts/install-c PREFIX` installs the shared and static
//! libraries, the header, `hd2.pc` and a CMake package (`find_package(hd2)`).
//!
//! Contract of every function:
//! - it returns an [`hd2_status`] (or a count/length where documented); on a failure the
//!   message is [`hd2_last_error`]'s, per thread;
//! - no Rust panic crosses the boundary: one is caught, reported as
//!   [`hd2_status::HD2_ERROR_PANIC`], and the handle it happened in refuses every later call
//!   (its state cannot be trusted);
//! - pointers to arrays must be aligned for `double` and hold the documented count; outputs
//!   are written only through raw copies, so they may even alias the inputs;
//! - [`hd2_servo_step`] allocates nothing on success (the core's per-cycle path; an error
//!   allocates its message), as the workspace's `no_alloc` test checks through this ABI.
//!
//! Matrices cross the boundary **row-major** (C's `double m[4][4]`, numpy's default): the
//! handle pose as 16 values `m[r][c]`, the device Jacobian as 6 rows of `cols` values.
#![allow(non_camel_case_types)] // the C names are the API
#![warn(missing_docs)]

use std::cell::RefCell;
use std::ffi::{CStr, CString, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use hd2_core::Error;
use hd2_core::device::{AssemblyOptions, Classification, DeviceModel, Servo, ServoStep};
use hd2_core::lie::Wrench;
use nalgebra::Vector6;

/// What a call did: `HD2_OK`, or why it failed (the message: [`hd2_last_error`]).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum hd2_status {
    /// Success.
    HD2_OK = 0,
    /// A pointer that must not be NULL was NULL, or a string was not UTF-8 with one NUL.
    HD2_ERROR_NULL = 1,
    /// An argument is out of range: a NaN or infinite value, a wrong count, an unknown name,
    /// a misaligned or overlapping array, or a handle poisoned by an earlier panic.
    HD2_ERROR_INVALID = 2,
    /// A device file could not be read or is not a valid device.
    HD2_ERROR_FILE = 3,
    /// The configuration is outside the device's reach (no assembly at these motor angles).
    HD2_ERROR_UNREACHABLE = 4,
    /// The closed-chain FK did not converge (the servo keeps its last good configuration).
    HD2_ERROR_NOT_CONVERGED = 5,
    /// The configuration is singular: the statics cannot hold the handle (parallel
    /// singularity), so no torques are given.
    HD2_ERROR_SINGULAR = 6,
    /// The redundant motor would have to move more than the servo's limit for the loop to
    /// close: inconsistent encoder readings, or a jump onto another assembly branch.
    HD2_ERROR_FLOATED_MOTOR = 7,
    /// The quantity asked for needs a successful [`hd2_servo_step`] first (none has run, or
    /// the last one failed).
    HD2_ERROR_NO_STEP = 8,
    /// An internal error (a Rust panic, caught): a bug to report. The handle is unusable.
    HD2_ERROR_PANIC = 9,
}

/// The class of a configuration (as `hd2 analyze` reports it).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum hd2_class {
    /// Every controlled direction can be produced and the motors hold the handle.
    HD2_CLASS_REGULAR = 0,
    /// A controlled handle direction is lost (an arm stretched).
    HD2_CLASS_SERIAL = 1,
    /// Passive joints move the handle with the motors held.
    HD2_CLASS_PARALLEL = 2,
    /// Passive joints can move with the motors held, but only idly (the handle stays put).
    HD2_CLASS_IDLE = 3,
}

/// What one successful [`hd2_servo_step`] reports besides the pose and torques.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct hd2_step_info {
    /// Newton iterations of the warm-started closed-chain FK (0–3 between 1 kHz cycles).
    pub iterations: u32,
    /// Max over arms of the closure error left (rad, m).
    pub closure_residual: f64,
    /// How far the floated motors moved from their readings, as the 2-norm of the moves (rad;
    /// the encoders' inconsistency, shared by the smallest correction; 0 if none floats).
    pub floated_motion: f64,
    /// The part of the wrench the device cannot render, `[m; f]` (the HD²: the moment about
    /// the handle axis).
    pub dropped: [f64; 6],
}

/// The conditioning of the last step's configuration (equal to `hd2 analyze`'s).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct hd2_conditioning {
    /// Smallest singular value of the scaled controlled device Jacobian (0 when a direction
    /// is lost).
    pub sigma_min: f64,
    /// Largest singular value of it.
    pub sigma_max: f64,
    /// `sigma_max / sigma_min` (infinite at a serial or parallel singularity).
    pub condition: f64,
    /// Product of its singular values (0 when singular).
    pub manipulability: f64,
    /// The configuration's class.
    pub classification: hd2_class,
}

/// A device model (opaque): create with [`hd2_device_preset`], [`hd2_device_from_file`] or
/// [`hd2_device_from_toml`]; free with [`hd2_device_free`]. Immutable: any thread may read it.
pub struct hd2_device {
    model: DeviceModel,
}

/// A servo loop's state for one device (opaque): create with [`hd2_servo_new`], free with
/// [`hd2_servo_free`]. One thread at a time (it is the controller's own state).
pub struct hd2_servo {
    servo: Servo,
    /// The last good step, for [`hd2_servo_last_step`].
    last: Option<ServoStep>,
    /// A copy of this cycle's angles (the caller's array is read once, by a raw copy).
    angles: Vec<f64>,
    /// Set when a panic was caught inside a call on this servo.
    poisoned: bool,
}

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

/// A failure on its way out: the status and the message.
struct Failure(hd2_status, String);

type Outcome<T = ()> = Result<T, Failure>;

fn fail<T>(status: hd2_status, message: impl Into<String>) -> Outcome<T> {
    Err(Failure(status, message.into()))
}

fn status_of(e: &Error) -> hd2_status {
    match e {
        Error::Unreachable { .. } => hd2_status::HD2_ERROR_UNREACHABLE,
        Error::NotConverged { .. } => hd2_status::HD2_ERROR_NOT_CONVERGED,
        Error::Singular { .. } => hd2_status::HD2_ERROR_SINGULAR,
        Error::FloatedMotorMoved { .. } => hd2_status::HD2_ERROR_FLOATED_MOTOR,
        _ => hd2_status::HD2_ERROR_INVALID,
    }
}

fn core(e: Error) -> Failure {
    Failure(status_of(&e), e.to_string())
}

fn set_last_error(message: &str) {
    // A message never holds a NUL from hd2, but a file name could: cut there.
    let bytes: Vec<u8> = message.bytes().take_while(|&b| b != 0).collect();
    let c = CString::new(bytes).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = c);
}

/// Runs `f`, catching a panic; records the message of a failure. `poison` is called when a
/// panic was caught (to mark the handle).
fn guard(f: impl FnOnce() -> Outcome, poison: impl FnOnce()) -> hd2_status {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => hd2_status::HD2_OK,
        Ok(Err(Failure(status, message))) => {
            set_last_error(&message);
            status
        }
        Err(payload) => {
            poison();
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| (*s).to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown".into());
            set_last_error(&format!(
                "internal error (a bug, please report it): {what}; this handle can no longer \
                 be used"
            ));
            hd2_status::HD2_ERROR_PANIC
        }
    }
}

fn nonnull<T>(p: *const T, what: &str) -> Outcome<*const T> {
    if p.is_null() {
        fail(hd2_status::HD2_ERROR_NULL, format!("{what}: NULL pointer"))
    } else if !p.is_aligned() {
        fail(
            hd2_status::HD2_ERROR_INVALID,
            format!("{what}: pointer not aligned for its type"),
        )
    } else {
        Ok(p)
    }
}

/// # Safety
/// `p`, when not NULL, points to a NUL-terminated string.
unsafe fn text<'a>(p: *const c_char, what: &str) -> Outcome<&'a str> {
    let p = nonnull(p, what)?;
    // SAFETY: non-NULL and NUL-terminated by the caller's contract.
    let s = unsafe { CStr::from_ptr(p) };
    s.to_str().or_else(|_| {
        fail(
            hd2_status::HD2_ERROR_NULL,
            format!("{what}: not valid UTF-8"),
        )
    })
}

/// Copies `n` doubles from the caller's `src` into `dst` (checked: non-NULL, aligned).
///
/// # Safety
/// `src`, when not NULL, points to `dst.len()` readable doubles.
unsafe fn read_doubles(src: *const f64, dst: &mut [f64], what: &str) -> Outcome {
    let src = nonnull(src, what)?;
    // SAFETY: `src` holds `dst.len()` doubles (the caller's contract); `dst` is ours, so the
    // two cannot overlap.
    unsafe { std::ptr::copy_nonoverlapping(src, dst.as_mut_ptr(), dst.len()) };
    Ok(())
}

/// Copies `src` to the caller's `dst`.
///
/// # Safety
/// `dst` is non-NULL, aligned and holds `src.len()` writable doubles.
unsafe fn write_doubles(dst: *mut f64, src: &[f64]) {
    // SAFETY: the caller's contract; `src` is ours.
    unsafe { std::ptr::copy_nonoverlapping(src.as_ptr(), dst, src.len()) };
}

/// Writes a new boxed handle to `out`.
///
/// # Safety
/// `out` is non-NULL (checked before) and writable.
unsafe fn hand_out<T>(out: *mut *mut T, value: T) {
    // SAFETY: the caller's contract.
    unsafe { *out = Box::into_raw(Box::new(value)) };
}

/// Checks `out` (a handle's out pointer) and sets `*out = NULL` before anything can fail, so a
/// failed constructor never leaves the caller a stale pointer.
///
/// # Safety
/// `out`, when not NULL, is writable.
unsafe fn out_handle<T>(out: *mut *mut T) -> Outcome {
    nonnull(out.cast_const(), "out")?;
    // SAFETY: non-NULL and aligned (checked), writable by the contract.
    unsafe { *out = std::ptr::null_mut() };
    Ok(())
}

/// The message of the last failed call on this thread (empty if none failed): a
/// NUL-terminated UTF-8 string owned by hd2, valid until the next failing call on this thread.
#[unsafe(no_mangle)]
pub extern "C" fn hd2_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}

/// The status's name (`"HD2_ERROR_SINGULAR"`, …): a static string.
#[unsafe(no_mangle)]
pub extern "C" fn hd2_status_name(status: hd2_status) -> *const c_char {
    let s: &'static CStr = match status {
        hd2_status::HD2_OK => c"HD2_OK",
        hd2_status::HD2_ERROR_NULL => c"HD2_ERROR_NULL",
        hd2_status::HD2_ERROR_INVALID => c"HD2_ERROR_INVALID",
        hd2_status::HD2_ERROR_FILE => c"HD2_ERROR_FILE",
        hd2_status::HD2_ERROR_UNREACHABLE => c"HD2_ERROR_UNREACHABLE",
        hd2_status::HD2_ERROR_NOT_CONVERGED => c"HD2_ERROR_NOT_CONVERGED",
        hd2_status::HD2_ERROR_SINGULAR => c"HD2_ERROR_SINGULAR",
        hd2_status::HD2_ERROR_FLOATED_MOTOR => c"HD2_ERROR_FLOATED_MOTOR",
        hd2_status::HD2_ERROR_NO_STEP => c"HD2_ERROR_NO_STEP",
        hd2_status::HD2_ERROR_PANIC => c"HD2_ERROR_PANIC",
    };
    s.as_ptr()
}

/// The library's version (`"0.1.0"`): a static string.
#[unsafe(no_mangle)]
pub extern "C" fn hd2_version() -> *const c_char {
    static VERSION: &CStr = {
        match CStr::from_bytes_with_nul(concat!(env!("CARGO_PKG_VERSION"), "\0").as_bytes()) {
            Ok(v) => v,
            Err(_) => c"unknown",
        }
    };
    VERSION.as_ptr()
}

/// A built-in device by name: `"hd2"` (the Quanser HD² preset, with its home). `*out` is the
/// new device, or NULL on failure.
///
/// # Safety
/// `name` is NULL or a NUL-terminated string; `out` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_device_preset(
    name: *const c_char,
    out: *mut *mut hd2_device,
) -> hd2_status {
    guard(
        || {
            // SAFETY: the function's contract.
            unsafe { out_handle(out)? };
            let name = unsafe { text(name, "name")? };
            let model = match name {
                "hd2" => DeviceModel::hd2().map_err(core)?,
                other => {
                    return fail(
                        hd2_status::HD2_ERROR_INVALID,
                        format!("unknown preset '{other}': the presets are 'hd2'"),
                    );
                }
            };
            unsafe { hand_out(out, hd2_device { model }) };
            Ok(())
        },
        || {},
    )
}

/// A device from a device file (TOML, as `hd2 --device`; relative URDF paths resolve beside
/// it). `*out` is the new device, or NULL on failure (`HD2_ERROR_FILE`, message naming the
/// file and the problem).
///
/// # Safety
/// `path` is NULL or a NUL-terminated string; `out` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_device_from_file(
    path: *const c_char,
    out: *mut *mut hd2_device,
) -> hd2_status {
    guard(
        || {
            // SAFETY: the function's contract.
            unsafe { out_handle(out)? };
            let path = unsafe { text(path, "path")? };
            let model = hd2_io::device::device_from_toml_file(Path::new(path))
                .map_err(|e| Failure(hd2_status::HD2_ERROR_FILE, e.to_string()))?;
            unsafe { hand_out(out, hd2_device { model }) };
            Ok(())
        },
        || {},
    )
}

/// A device from device-file text (TOML); `base_dir` resolves relative URDF paths (NULL: the
/// current directory). `*out` is the new device, or NULL on failure.
///
/// # Safety
/// `toml` is NULL or a NUL-terminated string; `base_dir` likewise; `out` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_device_from_toml(
    toml: *const c_char,
    base_dir: *const c_char,
    out: *mut *mut hd2_device,
) -> hd2_status {
    guard(
        || {
            // SAFETY: the function's contract.
            unsafe { out_handle(out)? };
            let toml = unsafe { text(toml, "toml")? };
            let base = if base_dir.is_null() {
                "."
            } else {
                unsafe { text(base_dir, "base_dir")? }
            };
            let model = hd2_io::device::device_from_toml_str(toml, "<toml text>", Path::new(base))
                .map_err(|e| Failure(hd2_status::HD2_ERROR_FILE, e.to_string()))?;
            unsafe { hand_out(out, hd2_device { model }) };
            Ok(())
        },
        || {},
    )
}

/// Frees a device (NULL is ignored). Servos made from it stay valid (each holds its own copy).
///
/// # Safety
/// `device` is NULL or a pointer from an `hd2_device_*` constructor, not freed before.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_device_free(device: *mut hd2_device) {
    if !device.is_null() {
        // SAFETY: made by `Box::into_raw` in a constructor, freed once (the contract).
        drop(unsafe { Box::from_raw(device) });
    }
}

/// # Safety
/// `device` is NULL or a live device.
unsafe fn device_ref<'a>(device: *const hd2_device) -> Outcome<&'a hd2_device> {
    let p = nonnull(device, "device")?;
    // SAFETY: a live device (the contract).
    Ok(unsafe { &*p })
}

/// Number of motors (active joints); 0 for NULL.
///
/// # Safety
/// `device` is NULL or a live device.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_device_active_count(device: *const hd2_device) -> usize {
    // SAFETY: the contract.
    unsafe { device_ref(device) }.map_or(0, |d| d.model.active_joints().len())
}

/// Number of joints of all arms (the length of a configuration); 0 for NULL.
///
/// # Safety
/// `device` is NULL or a live device.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_device_joint_count(device: *const hd2_device) -> usize {
    // SAFETY: the contract.
    unsafe { device_ref(device) }.map_or(0, |d| d.model.joint_count())
}

/// Copies `src` (and a NUL) into `buf` of `len` bytes, truncated if needed (snprintf-style);
/// returns `src`'s length.
///
/// # Safety
/// `buf` is NULL (with any `len`) or holds `len` writable bytes.
unsafe fn copy_name(src: &str, buf: *mut c_char, len: usize) -> usize {
    if !buf.is_null() && len > 0 {
        let n = src.len().min(len - 1);
        // SAFETY: `buf` holds `len > n` bytes (the contract); `src` is ours.
        unsafe {
            std::ptr::copy_nonoverlapping(src.as_ptr().cast::<c_char>(), buf, n);
            *buf.add(n) = 0;
        }
    }
    src.len()
}

/// The device's name into `buf` (`len` bytes, NUL-terminated, truncated if short). Returns
/// the name's full length (as `snprintf`), 0 for a NULL device.
///
/// # Safety
/// `device` is NULL or a live device; `buf` is NULL or holds `len` writable bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_device_name(
    device: *const hd2_device,
    buf: *mut c_char,
    len: usize,
) -> usize {
    // SAFETY: the contract.
    match unsafe { device_ref(device) } {
        Ok(d) => unsafe { copy_name(d.model.name(), buf, len) },
        Err(_) => 0,
    }
}

/// The name of motor `index` (active order, e.g. `"A.q1"`) into `buf` as
/// [`hd2_device_name`]. Returns the full length, 0 for a NULL device or an index past the
/// motors.
///
/// # Safety
/// `device` is NULL or a live device; `buf` is NULL or holds `len` writable bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_device_active_name(
    device: *const hd2_device,
    index: usize,
    buf: *mut c_char,
    len: usize,
) -> usize {
    // SAFETY: the contract.
    let Ok(d) = (unsafe { device_ref(device) }) else {
        return 0;
    };
    match d.model.active_joints().get(index) {
        Some(&(k, j)) => unsafe { copy_name(&d.model.joint_label(k, j), buf, len) },
        None => 0,
    }
}

/// The motor angles of the device's home configuration (active order) into `out`
/// ([`hd2_device_active_count`] values). `HD2_ERROR_INVALID` when the device has no home.
///
/// # Safety
/// `device` is NULL or a live device; `out` is NULL or holds the count of writable doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_device_home_active(
    device: *const hd2_device,
    out: *mut f64,
) -> hd2_status {
    guard(
        || {
            // SAFETY: the contract.
            let d = unsafe { device_ref(device)? };
            nonnull(out.cast_const(), "out")?;
            let Some(home) = d.model.home() else {
                return fail(
                    hd2_status::HD2_ERROR_INVALID,
                    format!("device '{}' has no home configuration", d.model.name()),
                );
            };
            let active = d.model.active_values(home).map_err(core)?;
            unsafe { write_doubles(out, &active) };
            Ok(())
        },
        || {},
    )
}

/// A servo for `device` (copied: the device may be freed afterwards), starting from `start`
/// — a configuration of [`hd2_device_joint_count`] values near the first cycle's, arm by arm —
/// or, when `start` is NULL, from the device's home (zeros without one). `*out` is the new
/// servo, or NULL on failure. Defaults: no squeeze, the floated motors may move 0.05 rad.
///
/// # Safety
/// `device` is NULL or a live device; `start` is NULL or holds the joint count of doubles;
/// `out` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_servo_new(
    device: *const hd2_device,
    start: *const f64,
    out: *mut *mut hd2_servo,
) -> hd2_status {
    guard(
        || {
            // SAFETY: the function's contract.
            unsafe { out_handle(out)? };
            let d = unsafe { device_ref(device)? };
            let model = d.model.clone();
            let q = if start.is_null() {
                None
            } else {
                let mut q = vec![0.0; model.joint_count()];
                unsafe { read_doubles(start, &mut q, "start")? };
                Some(q)
            };
            let na = model.active_joints().len();
            let mut servo = Servo::new(model, q.as_deref()).map_err(core)?;
            servo.set_options(AssemblyOptions {
                max_floated_motion: 0.05,
                ..*servo.options()
            });
            let s = hd2_servo {
                servo,
                last: None,
                angles: vec![0.0; na],
                poisoned: false,
            };
            unsafe { hand_out(out, s) };
            Ok(())
        },
        || {},
    )
}

/// Frees a servo (NULL is ignored).
///
/// # Safety
/// `servo` is NULL or a pointer from [`hd2_servo_new`], not freed before.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_servo_free(servo: *mut hd2_servo) {
    if !servo.is_null() {
        // SAFETY: made by `Box::into_raw` in `hd2_servo_new`, freed once (the contract).
        drop(unsafe { Box::from_raw(servo) });
    }
}

/// Runs `f` on a live, unpoisoned servo; a panic poisons it.
///
/// # Safety
/// `servo` is NULL or a live servo used by this thread only.
unsafe fn with_servo(
    servo: *mut hd2_servo,
    f: impl FnOnce(&mut hd2_servo) -> Outcome,
) -> hd2_status {
    let p = match nonnull(servo.cast_const(), "servo") {
        Ok(p) => p.cast_mut(),
        Err(Failure(status, message)) => {
            set_last_error(&message);
            return status;
        }
    };
    guard(
        || {
            // SAFETY: a live servo, this thread's alone (the contract).
            let s = unsafe { &mut *p };
            if s.poisoned {
                return fail(
                    hd2_status::HD2_ERROR_INVALID,
                    "this servo was poisoned by an earlier internal error: free it and make a \
                     new one",
                );
            }
            f(s)
        },
        // SAFETY: as above; the closure above was unwound, so no reference is live.
        || unsafe { (*p).poisoned = true },
    )
}

/// [`with_servo`] for an entry point that writes motor torques: on any failure (a NULL or bad
/// argument, a failed computation, a caught panic) `torques_out` is zeroed before returning, so
/// a controller that sends the array anyway never pushes with a stale cycle's torques.
///
/// # Safety
/// As [`with_servo`]; `torques_out` is NULL or holds [`hd2_servo_active_count`] doubles.
unsafe fn with_servo_torques(
    servo: *mut hd2_servo,
    torques_out: *mut f64,
    f: impl FnOnce(&mut hd2_servo) -> Outcome,
) -> hd2_status {
    // SAFETY: the contract.
    let na = unsafe { hd2_servo_active_count(servo) };
    // SAFETY: the contract.
    let status = unsafe { with_servo(servo, f) };
    if status != hd2_status::HD2_OK && !torques_out.is_null() && torques_out.is_aligned() {
        // SAFETY: aligned, non-NULL, `na` doubles (the contract; 0 for a NULL servo).
        unsafe { std::ptr::write_bytes(torques_out, 0, na) };
    }
    status
}

/// Number of motors of the servo's device (the length of `angles` and `torques_out`); 0 for
/// NULL.
///
/// # Safety
/// `servo` is NULL or a live servo.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_servo_active_count(servo: *const hd2_servo) -> usize {
    match nonnull(servo, "servo") {
        // SAFETY: a live servo (the contract).
        Ok(p) => unsafe { &*p }.angles.len(),
        Err(_) => 0,
    }
}

/// Sets the internal squeezes: `n` values (N) along the device's internal wrenches, added to
/// every step's torques (fewer than the internal-wrench count leave the rest zero; `n = 0`
/// clears them). `HD2_ERROR_INVALID` for a non-finite value or more values than loop
/// equations.
///
/// # Safety
/// `servo` is NULL or a live servo; `squeeze` holds `n` doubles (may be NULL when `n = 0`).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_servo_set_squeeze(
    servo: *mut hd2_servo,
    squeeze: *const f64,
    n: usize,
) -> hd2_status {
    // SAFETY: the contract.
    unsafe {
        with_servo(servo, |s| {
            let mut v = vec![0.0; n];
            if n > 0 {
                read_doubles(squeeze, &mut v, "squeeze")?;
            }
            s.servo.set_squeeze(&v).map_err(core)
        })
    }
}

/// Sets how far (rad; m over the length scale for a prismatic motor; the 2-norm of the moves)
/// the floated motors may move from their readings before a step fails with
/// `HD2_ERROR_FLOATED_MOTOR` (default 0.05). `HD2_ERROR_INVALID` for a negative or NaN limit.
///
/// # Safety
/// `servo` is NULL or a live servo.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_servo_set_max_floated_motion(
    servo: *mut hd2_servo,
    limit: f64,
) -> hd2_status {
    // SAFETY: the contract.
    unsafe {
        with_servo(servo, |s| {
            if limit.is_nan() || limit < 0.0 {
                return fail(
                    hd2_status::HD2_ERROR_INVALID,
                    format!(
                        "max_floated_motion: must be a non-negative number, got {}",
                        hd2_core::Num(limit)
                    ),
                );
            }
            let options = AssemblyOptions {
                max_floated_motion: limit,
                ..*s.servo.options()
            };
            s.servo.set_options(options);
            Ok(())
        })
    }
}

/// Whether the element ranges `[a, a + na)` and `[b, b + nb)` of doubles meet.
fn overlap(a: *const f64, na: usize, b: *const f64, nb: usize) -> bool {
    let (a, b) = (a as usize, b as usize);
    let size = std::mem::size_of::<f64>();
    a < b + nb * size && b < a + na * size
}

/// One servo cycle: the closed-chain FK from the measured motor `angles`
/// ([`hd2_servo_active_count`] values, rad — m for a prismatic motor; multi-turn readings are
/// wrapped), then the motor torques that render the handle `wrench` (6 values `[m; f]`, N·m and
/// N, at the handle origin, world axes) plus the squeeze. Writes the handle pose (16 values,
/// the 4 × 4 homogeneous `world_from_handle`, row-major) to `pose_out` and the torques (N·m;
/// N for a prismatic motor) to `torques_out`.
///
/// Allocation-free on success. **Fails safe**: on any failure `torques_out` is set to zero
/// (when it is a usable pointer) and `pose_out` is left as it was, so a loop that sends the
/// torques whatever the status sends none; the servo keeps its last good configuration and the
/// next good cycle starts from it.
///
/// # Safety
/// `servo` is NULL or a live servo used by this thread only; `angles`, `torques_out` hold the
/// active count of doubles, `wrench` 6, `pose_out` 16 (each may be NULL, which fails).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_servo_step(
    servo: *mut hd2_servo,
    angles: *const f64,
    wrench: *const f64,
    pose_out: *mut f64,
    torques_out: *mut f64,
) -> hd2_status {
    // SAFETY: the contract.
    let na = unsafe { hd2_servo_active_count(servo) };
    // SAFETY: the contract.
    unsafe {
        with_servo_torques(servo, torques_out, |s| {
            s.last = None;
            nonnull(pose_out.cast_const(), "pose_out")?;
            nonnull(torques_out.cast_const(), "torques_out")?;
            if overlap(pose_out, 16, torques_out, na) {
                return fail(
                    hd2_status::HD2_ERROR_INVALID,
                    "pose_out and torques_out overlap: pass two separate arrays",
                );
            }
            read_doubles(angles, &mut s.angles, "angles")?;
            let mut w = [0.0; 6];
            read_doubles(wrench, &mut w, "wrench")?;
            let w = Wrench::from_vector(&Vector6::from_column_slice(&w));
            let step = s.servo.step(&s.angles, &w).map_err(core)?;
            let m = step.handle_pose.to_matrix();
            let mut pose = [0.0; 16];
            for (k, p) in pose.iter_mut().enumerate() {
                *p = m[(k / 4, k % 4)];
            }
            write_doubles(pose_out, &pose);
            write_doubles(torques_out, s.servo.torques());
            s.last = Some(step);
            Ok(())
        })
    }
}

/// The torques (into `torques_out`, [`hd2_servo_active_count`] values) that render `wrench`
/// (6 values `[m; f]`) at the last good step's configuration, without another FK: the
/// `setForce` half of a cycle whose `getPosition` half was [`hd2_servo_step`] with a zero
/// wrench (CHAI3D's split). Equal, bit for bit, to `hd2_servo_step` with this wrench at the
/// same angles. `dropped_out` (6 values, or NULL) receives the part of the wrench the device
/// cannot render. Allocation-free on success; on a failure (`HD2_ERROR_NO_STEP` before a good
/// step, a non-finite wrench, singular statics) `torques_out` is zeroed.
///
/// # Safety
/// `servo` is NULL or a live servo used by this thread only; `wrench` holds 6 doubles,
/// `torques_out` the active count, `dropped_out` is NULL or holds 6.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_servo_render(
    servo: *mut hd2_servo,
    wrench: *const f64,
    torques_out: *mut f64,
    dropped_out: *mut f64,
) -> hd2_status {
    // SAFETY: the contract.
    unsafe {
        with_servo_torques(servo, torques_out, |s| {
            nonnull(torques_out.cast_const(), "torques_out")?;
            if !dropped_out.is_null() {
                nonnull(dropped_out.cast_const(), "dropped_out")?;
            }
            let mut w = [0.0; 6];
            read_doubles(wrench, &mut w, "wrench")?;
            let w = Wrench::from_vector(&Vector6::from_column_slice(&w));
            last_step(s)?;
            let dropped = s.servo.render(&w).map_err(core)?;
            write_doubles(torques_out, s.servo.torques());
            if !dropped_out.is_null() {
                write_doubles(dropped_out, dropped.to_vector().as_slice());
            }
            Ok(())
        })
    }
}

/// The last step's report (iterations, closure residual, floated motion, dropped wrench).
/// `HD2_ERROR_NO_STEP` when the last step failed or none has run.
///
/// # Safety
/// `servo` is NULL or a live servo; `out` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_servo_last_step(
    servo: *mut hd2_servo,
    out: *mut hd2_step_info,
) -> hd2_status {
    // SAFETY: the contract.
    unsafe {
        with_servo(servo, |s| {
            nonnull(out.cast_const(), "out")?;
            let step = last_step(s)?;
            let mut dropped = [0.0; 6];
            dropped.copy_from_slice(step.dropped.to_vector().as_slice());
            *out = hd2_step_info {
                iterations: u32::try_from(step.iterations).unwrap_or(u32::MAX),
                closure_residual: step.closure_residual,
                floated_motion: step.floated_motion,
                dropped,
            };
            Ok(())
        })
    }
}

fn last_step(s: &hd2_servo) -> Outcome<ServoStep> {
    s.last.ok_or_else(|| {
        Failure(
            hd2_status::HD2_ERROR_NO_STEP,
            "no successful step: call hd2_servo_step first (the last one failed or none ran)"
                .into(),
        )
    })
}

/// The admissible device Jacobian `J_T N` of the last step (6 rows, `*cols_out` columns: the
/// admissible motor-rate directions, 5 on the HD²) into `out` row-major; `capacity` is the
/// number of doubles `out` holds (`6 × hd2_servo_active_count` always suffices). It maps
/// admissible-rate coordinates to the handle twist `[ω; v]` in the world frame.
/// `HD2_ERROR_INVALID` when `capacity` is short (`*cols_out` still tells the size), NO_STEP
/// before a good step.
///
/// # Safety
/// `servo` is NULL or a live servo; `out` holds `capacity` writable doubles; `cols_out` is
/// NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_servo_device_jacobian(
    servo: *mut hd2_servo,
    out: *mut f64,
    capacity: usize,
    cols_out: *mut usize,
) -> hd2_status {
    // SAFETY: the contract.
    unsafe {
        with_servo(servo, |s| {
            nonnull(cols_out.cast_const(), "cols_out")?;
            last_step(s)?;
            let j = s.servo.device_jacobian();
            let cols = j.ncols();
            *cols_out = cols;
            if capacity < 6 * cols {
                return fail(
                    hd2_status::HD2_ERROR_INVALID,
                    format!(
                        "capacity {capacity}: the device Jacobian has 6 × {cols} = {} entries",
                        6 * cols
                    ),
                );
            }
            nonnull(out.cast_const(), "out")?;
            for r in 0..6 {
                for c in 0..cols {
                    *out.add(r * cols + c) = j[(r, c)];
                }
            }
            Ok(())
        })
    }
}

/// The conditioning of the last step's configuration — σ's of the controlled device Jacobian,
/// condition, manipulability and class, as `hd2 analyze` gives them — with no allocation.
/// `HD2_ERROR_NO_STEP` before a good step.
///
/// # Safety
/// `servo` is NULL or a live servo; `out` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_servo_conditioning(
    servo: *mut hd2_servo,
    out: *mut hd2_conditioning,
) -> hd2_status {
    // SAFETY: the contract.
    unsafe {
        with_servo(servo, |s| {
            nonnull(out.cast_const(), "out")?;
            last_step(s)?;
            let c = s
                .servo
                .conditioning()
                .map_err(|e| Failure(hd2_status::HD2_ERROR_NO_STEP, e.to_string()))?;
            *out = hd2_conditioning {
                sigma_min: c.sigma_min,
                sigma_max: c.sigma_max,
                condition: c.condition,
                manipulability: c.manipulability,
                classification: match c.classification {
                    Classification::Regular => hd2_class::HD2_CLASS_REGULAR,
                    Classification::Serial => hd2_class::HD2_CLASS_SERIAL,
                    Classification::Parallel => hd2_class::HD2_CLASS_PARALLEL,
                    Classification::IdlePassiveMotion => hd2_class::HD2_CLASS_IDLE,
                },
            };
            Ok(())
        })
    }
}

/// The configuration of the last good step (every joint, arm by arm:
/// [`hd2_device_joint_count`] values) into `out`.
///
/// # Safety
/// `servo` is NULL or a live servo; `out` holds the joint count of writable doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hd2_servo_joints(servo: *mut hd2_servo, out: *mut f64) -> hd2_status {
    // SAFETY: the contract.
    unsafe {
        with_servo(servo, |s| {
            nonnull(out.cast_const(), "out")?;
            write_doubles(out, s.servo.q());
            Ok(())
        })
    }
}
