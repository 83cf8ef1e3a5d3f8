//! Fuzz target `servo_step`: the body is shared with the corpus replay (tests/common/fuzz_targets.rs).
#![no_main]

#[path = "../../tests/common/fuzz_targets.rs"]
#[allow(dead_code)] // each target uses one body
mod targets;

libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::servo_step(data));
