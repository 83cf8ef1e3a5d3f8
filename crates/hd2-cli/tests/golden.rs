//! Golden outputs: what every subcommand writes on the HD² preset keeps its *behaviour* while
//! the code under it changes.
//!
//! These files are a *regression* record, not a proof of correctness: the correctness of each
//! number is established by the independent tests (finite differences, both arms' closure,
//! the `k` cross-check). Each field compares by its rule in `tests/golden/policy.toml`, through
//! the one comparator (`hd2-golden`) that the Python suite uses too: counts and classes exactly,
//! physical magnitudes to 1e-9 relative, and quantities that are zero in exact arithmetic
//! (closure residuals, converged errors) against a floor, never for equality — so a change that
//! makes an answer more accurate passes, and one that changes the physics fails.
//!
//! `HD2_BLESS=1 cargo test -p hd2-cli --test golden` prints which fields moved, and by how much,
//! then rewrites `tests/golden/`; do that only for a change that is meant to alter an output, and
//! say why in the commit. `HD2_GOLDEN_EXACT=1` compares bit for bit (pure refactors).

use std::path::{Path, PathBuf};
use std::process::Command;

use hd2_golden::{Mode, Policy, golden_dir, moved};

const HOME_ACTIVES: &str = "-0.46364760900080615,0.5631535531380787,-0.31467508191433424,0.46364760900080615,0.5631535531380782,-0.31467508191433424";

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hd2-golden-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

fn hd2(args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_hd2"))
        .args(args)
        .output()
        .expect("run hd2");
    assert!(
        o.status.success(),
        "hd2 {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).expect("utf-8 stdout")
}

/// Compares (or, with `HD2_BLESS=1`, records) one output file of one case.
fn check(case: &str, file: &str, got: &str, errors: &mut Vec<String>) {
    let path = golden_dir().join(case).join(file);
    let label = format!("{case}/{file}");
    if std::env::var_os("HD2_BLESS").is_some() {
        if let Ok(old) = std::fs::read_to_string(&path) {
            for d in moved(&label, &old, got) {
                eprintln!("moved: {d}");
            }
        }
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, got).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (record with HD2_BLESS=1)", path.display()));
    let policy = Policy::load().unwrap_or_else(|e| panic!("{e}"));
    errors.extend(
        policy
            .compare(&label, got, &want, Mode::from_env())
            .iter()
            .map(ToString::to_string),
    );
}

fn run_case(case: &str, args: &[&str], files: &[&str]) {
    let out = scratch(case);
    let mut full: Vec<&str> = args.to_vec();
    let out_s = out.display().to_string();
    if !files.is_empty() {
        full.extend(["--out", &out_s, "--quiet"]);
    }
    let stdout = hd2(&full);
    let mut errors = Vec::new();
    if files.is_empty() {
        let name = if args.contains(&"--json") {
            "stdout.json"
        } else {
            "stdout.txt"
        };
        check(case, name, &stdout, &mut errors);
    }
    for f in files {
        let got =
            std::fs::read_to_string(out.join(f)).unwrap_or_else(|e| panic!("{case}: {f}: {e}"));
        check(case, f, &got, &mut errors);
    }
    let _ = std::fs::remove_dir_all(&out);
    assert!(
        errors.is_empty(),
        "{case}: {} differences from tests/golden:\n{}",
        errors.len(),
        errors[..errors.len().min(40)].join("\n")
    );
}

#[test]
fn info() {
    run_case("info", &["info"], &[]);
}

/// Recorded with the typed `DeviceInfo` (issue 10); its numbers are those of `info`'s text.
#[test]
fn info_json() {
    run_case("info_json", &["info", "--json"], &[]);
}

#[test]
fn analyze_json() {
    run_case(
        "analyze",
        &["analyze", "--active", HOME_ACTIVES, "--json"],
        &[],
    );
}

#[test]
fn track_compare() {
    run_case("track", &["track", "--compare"], &["summary.json"]);
}

#[test]
fn workspace() {
    run_case(
        "workspace",
        &["workspace", "--resolution", "0.04"],
        &["summary.json", "workspace.csv"],
    );
}

#[test]
fn sensitivity() {
    run_case(
        "sensitivity",
        &["sensitivity"],
        &["summary.json", "sensitivity.csv"],
    );
}

#[test]
fn design_grid() {
    run_case(
        "design",
        &["design", "--l2", "0.19,0.215,0.24", "--l7", "0.04,0.05"],
        &["summary.json", "designs.csv"],
    );
}

/// The policy tests behaviour: the same device from its file passes the preset's goldens, and the
/// same file with both upper arms a micrometre longer (L2 = 0.215001 m) fails them.
#[test]
fn a_link_a_micrometre_off_fails_the_goldens() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/hd2.toml");
    let text = std::fs::read_to_string(&file).expect("examples/hd2.toml");
    let out = scratch("micrometre");
    let off = out.join("hd2_l2_off.toml");
    let changed = text.replace("a = 0.215,", "a = 0.215001,");
    assert_eq!(changed.matches("0.215001").count(), 2, "both arms' L2 rows");
    std::fs::write(&off, changed).unwrap();
    let policy = Policy::load().unwrap();
    let want = std::fs::read_to_string(golden_dir().join("analyze/stdout.json")).unwrap();
    let analyze = |device: &Path| {
        hd2(&[
            "analyze",
            "--device",
            &device.display().to_string(),
            "--active",
            HOME_ACTIVES,
            "--json",
        ])
    };
    let same = policy.compare("analyze/stdout.json", &analyze(&file), &want, Mode::Policy);
    assert!(same.is_empty(), "the example file is the preset: {same:?}");
    let moved = policy.compare("analyze/stdout.json", &analyze(&off), &want, Mode::Policy);
    assert!(
        moved.iter().any(|d| d.field.contains("tip_pose")) && moved.len() > 10,
        "a 1e-6 m change of L2 must fail the goldens: {moved:?}"
    );
    let _ = std::fs::remove_dir_all(&out);
}
