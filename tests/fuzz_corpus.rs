//! The fuzz corpus replayed (issue 14): every input `cargo fuzz` kept or found for the targets
//! in `fuzz/` (device files, one arm's TOML, URDFs, CSV trajectories, the CLI's list options)
//! runs through the same target body on the stable toolchain, in seconds. An input that once
//! made a target panic stays in the corpus, so this is also each finding's regression test.

#[path = "common/fuzz_targets.rs"]
mod fuzz_targets;

use std::path::Path;

fn replay(target: &str, body: fn(&[u8])) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz")
        .join("corpus")
        .join(target);
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        let path = entry.unwrap().path();
        let data = std::fs::read(&path).unwrap();
        let run = std::panic::catch_unwind(|| body(&data));
        assert!(run.is_ok(), "{target}: {} panics", path.display());
        n += 1;
    }
    assert!(n > 0, "{target}: empty corpus");
}

#[test]
fn device_toml_corpus() {
    replay("device_toml", fuzz_targets::device_toml);
}

#[test]
fn arm_toml_corpus() {
    replay("arm_toml", fuzz_targets::arm_toml);
}

#[test]
fn urdf_corpus() {
    replay("urdf", fuzz_targets::urdf);
}

#[test]
fn csv_trajectory_corpus() {
    replay("csv_trajectory", fuzz_targets::csv_trajectory);
}

#[test]
fn cli_options_corpus() {
    replay("cli_options", fuzz_targets::cli_options);
}

#[test]
fn servo_step_corpus() {
    replay("servo_step", fuzz_targets::servo_step);
}

#[test]
fn manifest_corpus() {
    replay("manifest", fuzz_targets::manifest);
}
