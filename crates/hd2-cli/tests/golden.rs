//! Golden outputs: the numbers every subcommand writes on the HD² preset stay the same while
//! the code under them is restructured (issue 10: one typed result model, workflows in the core).
//!
//! These files are a *regression* record, not a proof of correctness: the correctness of each
//! number is established by the independent tests (finite differences, both arms' closure,
//! the `k` cross-check). This test only says that a refactor changed nothing.
//!
//! `HD2_BLESS=1 cargo test -p hd2-cli --test golden` rewrites `tests/golden/` from the current
//! binary; do that only for a change that is meant to alter an output, and say why in the commit.
//!
//! Numbers compare to 1e-12 relative (plus 1e-15 absolute), so that a reordering of floating-point
//! operations is not a failure but any real change is. Keys that measure the machine
//! (`wall_time_s`, `steps_per_second`, `poses_per_second`) are ignored.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

const HOME_ACTIVES: &str = "-0.46364760900080615,0.5631535531380787,-0.31467508191433424,0.46364760900080615,0.5631535531380782,-0.31467508191433424";

/// Keys whose values depend on the machine, not on the computation.
const VOLATILE: [&str; 3] = ["wall_time_s", "steps_per_second", "poses_per_second"];

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/golden")
}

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

fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-15 + 1e-12 * a.abs().max(b.abs())
}

fn compare_json(path: &str, got: &Value, want: &Value, errors: &mut Vec<String>) {
    match (got, want) {
        (Value::Number(g), Value::Number(w)) => {
            let (g, w) = (g.as_f64().unwrap(), w.as_f64().unwrap());
            if !close(g, w) {
                errors.push(format!("{path}: {g:e} != golden {w:e}"));
            }
        }
        (Value::Array(g), Value::Array(w)) => {
            if g.len() != w.len() {
                errors.push(format!("{path}: length {} != golden {}", g.len(), w.len()));
                return;
            }
            for (i, (g, w)) in g.iter().zip(w).enumerate() {
                compare_json(&format!("{path}[{i}]"), g, w, errors);
            }
        }
        (Value::Object(g), Value::Object(w)) => {
            for (k, wv) in w {
                if VOLATILE.contains(&k.as_str()) {
                    continue;
                }
                match g.get(k) {
                    Some(gv) => compare_json(&format!("{path}.{k}"), gv, wv, errors),
                    None => errors.push(format!("{path}.{k}: missing")),
                }
            }
            for k in g.keys() {
                if !w.contains_key(k) && !VOLATILE.contains(&k.as_str()) {
                    errors.push(format!("{path}.{k}: not in the golden file"));
                }
            }
        }
        (g, w) if g == w => {}
        (g, w) => errors.push(format!("{path}: {g} != golden {w}")),
    }
}

/// CSV: same header, same number of rows, every cell equal (numbers to the tolerance).
fn compare_csv(path: &str, got: &str, want: &str, errors: &mut Vec<String>) {
    let (g, w): (Vec<&str>, Vec<&str>) = (got.lines().collect(), want.lines().collect());
    if g.len() != w.len() {
        errors.push(format!("{path}: {} lines != golden {}", g.len(), w.len()));
        return;
    }
    for (i, (gl, wl)) in g.iter().zip(&w).enumerate() {
        let (gc, wc): (Vec<&str>, Vec<&str>) = (gl.split(',').collect(), wl.split(',').collect());
        if gc.len() != wc.len() {
            errors.push(format!(
                "{path}:{}: {} cells != golden {}",
                i + 1,
                gc.len(),
                wc.len()
            ));
            continue;
        }
        for (j, (a, b)) in gc.iter().zip(&wc).enumerate() {
            let same = match (a.parse::<f64>(), b.parse::<f64>()) {
                (Ok(x), Ok(y)) => close(x, y) || (x.is_nan() && y.is_nan()),
                _ => a == b,
            };
            if !same {
                errors.push(format!("{path}:{}:{}: {a} != golden {b}", i + 1, j + 1));
            }
        }
    }
}

/// Compares (or, with `HD2_BLESS=1`, records) one output file of one case.
fn check(case: &str, file: &str, got: &str, errors: &mut Vec<String>) {
    let path = golden_dir().join(case).join(file);
    if std::env::var_os("HD2_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, got).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (record with HD2_BLESS=1)", path.display()));
    let label = format!("{case}/{file}");
    if file.ends_with(".json") {
        let g: Value = serde_json::from_str(got).expect("output is JSON");
        let w: Value = serde_json::from_str(&want).expect("golden is JSON");
        compare_json(&label, &g, &w, errors);
    } else if file.ends_with(".csv") {
        compare_csv(&label, got, &want, errors);
    } else if got != want {
        errors.push(format!(
            "{label}: text differs:\n--- got\n{got}\n--- golden\n{want}"
        ));
    }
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
