//! Every subcommand validates its arguments before it touches `--out`: a bad argument exits 2
//! and the previous run's files are all still there, byte for byte.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output};

fn hd2(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hd2"))
        .args(args)
        .output()
        .expect("run hd2")
}

fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect()
}

/// Runs `good` into a fresh folder, then each of `bad` into the same folder: each must exit 2,
/// name its problem, and leave every file of the good run as it was.
fn check(sub: &str, good: &[&str], bad: &[(&[&str], &str)]) {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let out_s = out.to_str().unwrap();
    let mut args = vec![sub, "--quiet", "--out", out_s];
    args.extend_from_slice(good);
    let o = hd2(&args);
    assert!(
        o.status.success(),
        "{sub} {good:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let before = snapshot(&out);
    assert!(before.len() > 1, "{sub}: the good run wrote {before:?}");
    for (b, needle) in bad {
        let mut args = vec![sub, "--quiet", "--out", out_s];
        args.extend_from_slice(b);
        let o = hd2(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{sub} {b:?}: {err}");
        assert!(err.contains(needle), "{sub} {b:?}: '{needle}' not in {err}");
        let after = snapshot(&out);
        assert_eq!(
            before.keys().collect::<Vec<_>>(),
            after.keys().collect::<Vec<_>>(),
            "{sub} {b:?} changed the folder"
        );
        assert!(before == after, "{sub} {b:?} changed a file");
    }
}

#[test]
fn sensitivity_validates_before_it_touches_the_folder() {
    check(
        "sensitivity",
        &[],
        &[
            (&["--point", "abc"], "--point"),
            (&["--point", "0.2,-0.15,-0.05", "--axis", "0,0,0"], "axis"),
            (&["--joints", "0,0,0,0,0,0;0,0,0,0,0,0"], "not closed"),
            (&["--top", "0"], "--top"),
            (&["--workspace", "--resolution", "0"], "resolution"),
            (&["--tol-length", "-1"], "tol"),
            (&["--workspace", "--axis", "0,0,0"], "axis"),
            // The tolerance plan's size and its memory budget, checked before the sweep runs.
            (&["--workspace", "--resolution", "1e-4"], "limit"),
            (
                &[
                    "--workspace",
                    "--resolution",
                    "0.003",
                    "--max-memory",
                    "1e-6",
                ],
                "--max-memory",
            ),
        ],
    );
}

#[test]
fn workspace_validates_before_it_touches_the_folder() {
    check(
        "workspace",
        &["--resolution", "0.08"],
        &[
            (&["--threshold", "0.5"], "threshold"),
            (&["--resolution", "-1"], "resolution"),
            (&["--point", "abc"], "--point"),
            (&["--point", "0.2,-0.15,-0.05", "--tilt", "-5"], "tilt"),
            (&["--tilt", "181"], "tilt"),
            (&["--tilt", "10", "--directions", "0"], "directions"),
            // Issue 25: with no tilt the count was ignored and the run went ahead (exit 0); and a
            // bad tilt is said in degrees, as given.
            (&["--directions", "0"], "--directions must be at least 1"),
            (&["--tilt", "181"], "[0, 180] degrees, got 181"),
            (&["--axis", "0,0,0"], "axis"),
            // Issue 26: the dynamics maps' arguments, and what the device lacks for them.
            (&["--measures", "inertia"], "--measures: 'inertia'"),
            (&["--measures", "apparent-mass"], "bodies"),
            (
                &["--torque-limits", "1,1,1,1,1,1"],
                "--torque-limits goes with --measures",
            ),
            (&["--measures", "force"], "effort limit"),
            (
                &["--measures", "force", "--torque-limits", "1,1"],
                "--torque-limits",
            ),
            (
                &["--measures", "force", "--torque-limits", "1,1,1,1,1,-1"],
                "positive",
            ),
            (
                &["--point", "0.2,-0.15,-0.05", "--measures", "force"],
                "--point",
            ),
        ],
    );
}

#[test]
fn track_validates_before_it_touches_the_folder() {
    check(
        "track",
        &["--trajectory", "hold", "--duration", "0.01"],
        &[
            (&["--dt", "-1"], "--dt"),
            (&["--gain", "-1"], "--gain"),
            (&["--trajectory", "hold", "--duration", "-1"], "duration"),
            (&["--scale", "-1"], "scale"),
            (&["--scale", "-0.05"], "scale"),
            (&["--trajectory", "hold", "--scale", "0"], "scale"),
        ],
    );
}

#[test]
fn servo_validates_before_it_touches_the_folder() {
    check(
        "servo",
        &["--duration", "0.05"],
        &[
            (&["--rate", "1e9"], "rate"),
            (&["--wall-offset", "1e308"], "--wall-offset"),
            (&["--spring-stiffness", "1e308"], "stiffness"),
            (&["--wall-stiffness", "-1"], "stiffness"),
            (&["--duration", "-1"], "duration"),
            (&["--scale", "-1"], "scale"),
            // Found by the fifth session's campaign: a non-finite squeeze exited 1 from the loop.
            (&["--squeeze", "nan"], "--squeeze"),
            (&["--squeeze=-inf"], "--squeeze"),
        ],
    );
}

#[test]
fn simulate_validates_before_it_touches_the_folder() {
    let bodies = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/hd2_bodies.toml"
    );
    check(
        "simulate",
        &["--device", bodies, "--duration", "0.01"],
        &[
            (&["--device", bodies, "--dt", "0"], "--dt"),
            (&["--device", bodies, "--dt", "inf"], "--dt"),
            (&["--device", bodies, "--duration", "-1"], "--duration"),
            (&["--device", bodies, "--duration", "1e12"], "steps"),
            (&["--device", bodies, "--gravity", "0,0,nan"], "--gravity"),
            (&["--device", bodies, "--gravity", "1,2"], "--gravity"),
            (&["--device", bodies, "--torques", "1,2,3"], "--torques"),
            (
                &["--device", bodies, "--torques", "0,0,0,0,0,1e300"],
                "--torques",
            ),
        ],
    );
}

#[test]
fn design_validates_before_it_touches_the_folder() {
    check(
        "design",
        &["--l2", "0.21,0.215", "--resolution", "0.08"],
        &[
            (&["--l2", "0.21", "--threshold", "0.5"], "threshold"),
            (&["--l2", "0.2:0.3"], "--samples"),
            (&["--l2", "abc"], "l2"),
            (&["--l2", "0.3:0.1", "--samples", "4"], "l2"),
            (&["--spacing", "0"], "spacing"),
            // The plan's memory budget, checked before the designs are scored.
            (&["--l2", "0.21", "--max-memory", "1e-9"], "--max-memory"),
        ],
    );
}

/// Issue 25: an unreachable start pose left a header-only `track.mcap.partial` (and removed the
/// previous run's files). The start is solved before the folder is touched: exit 1, nothing
/// changed.
#[test]
fn an_unreachable_start_touches_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = hd2(&[
        "track",
        "--quiet",
        "--trajectory",
        "hold",
        "--duration",
        "0.01",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let before = snapshot(&out);
    let delta = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/delta.toml");
    let o = hd2(&[
        "track",
        "--quiet",
        "--device",
        delta,
        "--scale",
        "0.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("start pose"));
    assert!(before == snapshot(&out), "the folder changed");
}
