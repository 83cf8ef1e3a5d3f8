//! The `hd2` binary: info, analyze (table and JSON), and clear errors with exit codes.

use std::process::{Command, Output};

use serde_json::Value;

fn hd2(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hd2"))
        .args(args)
        .output()
        .expect("run hd2")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const HOME_ACTIVES: &str = "-0.46364760900080615,0.5631535531380787,-0.31467508191433424,0.46364760900080615,0.5631535531380782,-0.31467508191433424";

#[test]
fn version_and_help() {
    let o = hd2(&["--version"]);
    assert!(o.status.success() && stdout(&o).contains(env!("CARGO_PKG_VERSION")));
    let o = hd2(&["--help"]);
    assert!(stdout(&o).contains("info") && stdout(&o).contains("analyze"));
    // A bare `hd2` is a usage error (issue 24): the help on stderr, nothing on stdout, exit 2.
    let o = hd2(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(o.stdout.is_empty(), "{}", stdout(&o));
    assert!(
        stderr(&o).contains("Usage") && stderr(&o).contains("workspace"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn info_states_assumptions_and_mobility() {
    let o = hd2(&["info"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    for needle in [
        "HD2 reference",
        "controlled DOF 5  idle DOF 1  active joints 6  actuation redundancy 1",
        "joints 12  loop equations 6  rank 6  mobility 6",
        "A.q6 = +B.q6  (eliminated: the gauge)",
        "L2 = 0.215 m",
        "L6 = 0 m",
        "L7 = 0.05 m",
        "Arm B's base at (0, −0.3, 0) m",
    ] {
        assert!(s.contains(needle), "missing '{needle}' in\n{s}");
    }
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/hd2.toml");
    let o = hd2(&["info", "--device", file]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("controlled DOF 5"));
}

#[test]
fn analyze_json_has_every_key_with_the_right_shapes() {
    let o = hd2(&["analyze", "--active", HOME_ACTIVES, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_str(&stdout(&o)).unwrap();
    let shape = |key: &str| {
        let rows = v[key].as_array().unwrap_or_else(|| panic!("{key}"));
        (rows.len(), rows[0].as_array().unwrap().len())
    };
    assert_eq!(shape("passive_jacobian"), (6, 5));
    assert_eq!(shape("active_jacobian"), (6, 6));
    assert_eq!(shape("passive_rate_map"), (5, 6));
    assert_eq!(shape("internal_wrench"), (6, 1));
    assert_eq!(shape("compatibility"), (1, 6));
    assert_eq!(shape("admissible_basis"), (6, 5));
    assert_eq!(shape("system_jacobian"), (6, 6));
    assert_eq!(shape("system_jacobian_b"), (6, 6));
    assert_eq!(shape("device_jacobian"), (6, 5));
    assert_eq!(shape("omega_jacobian"), (3, 5));
    assert_eq!(shape("velocity_jacobian"), (3, 5));
    let arms = v["arms"].as_array().unwrap();
    assert_eq!(arms.len(), 2);
    assert_eq!(arms[0]["name"], "A");
    assert_eq!(arms[0]["q"].as_array().unwrap().len(), 6);
    assert_eq!(arms[0]["tip_pose"].as_array().unwrap().len(), 4);
    assert_eq!(arms[1]["jacobian"].as_array().unwrap().len(), 6);
    for k in ["active", "passive", "passive_rate_map", "device", "arms"] {
        assert!(v["singular_values"][k].is_array(), "{k}");
    }
    assert_eq!(v["classification"], "regular");
    assert_eq!(v["dependent_twists"][0]["first"], "A.q6");
    assert!(v["closure_residual"].as_f64().unwrap() < 1e-12);
    // c · N = 0 in the JSON numbers too.
    let c: Vec<f64> = v["compatibility"][0]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let n = v["admissible_basis"].as_array().unwrap();
    assert_eq!(n[0].as_array().unwrap().len(), 5);
    for col in n[0].as_array().unwrap().iter().enumerate().map(|(i, _)| i) {
        let dot: f64 = n
            .iter()
            .zip(&c)
            .map(|(row, ci)| ci * row[col].as_f64().unwrap())
            .sum();
        assert!(dot.abs() < 1e-12);
    }
}

#[test]
fn analyze_table_and_joints() {
    // The full joint vector from the JSON of an assembly, fed back through --joints.
    let o = hd2(&["analyze", "--active", HOME_ACTIVES, "--json"]);
    let v: Value = serde_json::from_str(&stdout(&o)).unwrap();
    let arm = |k: usize| {
        v["arms"][k]["q"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap().to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    let joints = format!("{};{}", arm(0), arm(1));
    let o = hd2(&["analyze", "--joints", &joints]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(
        s.contains("class: regular")
            && s.contains("paper test 2, J_p")
            && s.contains("device J_T N"),
        "{s}"
    );
    // An open loop is analysed with a warning.
    let o = hd2(&["analyze", "--joints", "0,0,0,0,0,0;0,0,0,0,0,0"]);
    assert!(o.status.success());
    assert!(stderr(&o).contains("loop is not closed"));
}

#[test]
fn bad_arguments_fail_fast_with_a_message() {
    let cases: [(&[&str], &str); 6] = [
        (&["analyze"], "required arguments"),
        (
            &["analyze", "--joints", "1,2;3"],
            "expected 6 values, got 2",
        ),
        (
            &["analyze", "--joints", "0,0,0,0,0,0"],
            "expected 2 ';'-separated arms",
        ),
        (
            &["analyze", "--active", "1,x,3,4,5,6"],
            "'x' is not a number",
        ),
        (
            &["analyze", "--active", "1,2,3"],
            "expected 6 values, got 3",
        ),
        (&["info", "--device", "/nonexistent.toml"], "cannot read"),
    ];
    for (args, needle) in cases {
        let o = hd2(args);
        assert!(!o.status.success(), "{args:?} should fail");
        // Exit codes (issue 14): 2 for a bad argument value, 1 for a failed run (a file).
        let expected = if args.contains(&"--device") { 1 } else { 2 };
        assert_eq!(o.status.code(), Some(expected), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(needle),
            "{args:?}: '{}' should contain '{needle}'",
            stderr(&o)
        );
    }
}

/// `--json` on every subcommand prints exactly the summary record it writes (one writer).
#[test]
fn json_on_every_subcommand_is_its_summary() {
    let dir = std::env::temp_dir().join(format!("hd2-cli-json-{}", std::process::id()));
    let cases: [(&[&str], &str); 5] = [
        (
            &["track", "--trajectory", "hold", "--duration", "0.05"],
            "summary.json",
        ),
        (&["workspace", "--resolution", "0.08"], "summary.json"),
        (&["sensitivity"], "summary.json"),
        (
            &["design", "--l2", "0.2,0.215", "--resolution", "0.08"],
            "summary.json",
        ),
        (
            &[
                "workspace",
                "--point",
                "0.2,-0.15,-0.05",
                "--tilt",
                "20",
                "--directions",
                "4",
            ],
            "orientation.json",
        ),
    ];
    for (i, (args, file)) in cases.iter().enumerate() {
        let out = dir.join(i.to_string());
        let out_s = out.display().to_string();
        let mut full: Vec<&str> = args.to_vec();
        full.extend(["--json", "--out", &out_s]);
        let o = hd2(&full);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        let printed: Value = serde_json::from_str(&stdout(&o))
            .unwrap_or_else(|e| panic!("{args:?}: stdout is not JSON ({e}): {}", stdout(&o)));
        let written: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join(file)).unwrap()).unwrap();
        assert_eq!(printed, written, "{args:?}");
        assert!(printed.is_object());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 14's hang: a path that stays at one point made the figures' tick loop spin (and
/// allocate) forever after the simulation. It must finish, and the figures must be written.
#[test]
fn a_constant_trajectory_finishes_with_its_figures() {
    let dir = std::env::temp_dir().join(format!("hd2-cli-const-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("const.csv");
    std::fs::write(&csv, "t,x,y,z\n0,0.2,-0.15,-0.05\n0.5,0.2,-0.15,-0.05\n").unwrap();
    let out = dir.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_hd2"))
        .args(["track", "--quiet", "--trajectory"])
        .arg(&csv)
        .arg("--out")
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if std::time::Instant::now() > deadline {
            child.kill().unwrap();
            panic!("hd2 track on a constant path did not finish in 120 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    assert!(status.success());
    for f in ["fig5_trajectory.svg", "fig8_closure.svg", "summary.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `hd2 info | head -1`: a closed stdout ends the process quietly with status 0, not a panic
/// (exit 101) on the broken pipe.
#[test]
fn a_closed_pipe_ends_quietly() {
    // A pipe whose reading end is closed before the child starts: its first write fails.
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let o = Command::new(env!("CARGO_BIN_EXE_hd2"))
        .arg("info")
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(o.status.code(), Some(0), "{err}");
}

/// Issue 14: `--point nan,0,0` exited 0 with a NaN row; `--resolution 1e-20` exited 0 with an
/// empty sweep. Both are errors naming the flag.
#[test]
fn non_finite_points_and_absurd_resolutions_are_errors() {
    let dir = std::env::temp_dir().join(format!("hd2-cli-bad-{}", std::process::id()));
    let out = dir.display().to_string();
    for (args, needle) in [
        (&["workspace", "--point", "nan,0,0"][..], "--point"),
        (&["workspace", "--bounds", "0,0,0,inf,1,1"][..], "--bounds"),
        (&["workspace", "--resolution", "1e-20"][..], "coarsen"),
        (
            &["design", "--l2", "0.2", "--resolution", "1e-20"][..],
            "resolution",
        ),
    ] {
        let mut full = args.to_vec();
        full.extend(["--quiet", "--out", &out]);
        let o = hd2(&full);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert_eq!(o.status.code(), Some(2), "{args:?}: a bad argument exits 2");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 25, critical: no write follows a link, and the manifest deletes nothing it cannot prove
/// the previous run wrote. Each case is one of the reproducers, run on the binary.
#[test]
fn a_run_writes_and_removes_only_its_own_files() {
    let tmp = tempfile::tempdir().unwrap();
    let victim = tmp.path().join("v.txt");
    let keep = |what: &str| {
        assert_eq!(
            std::fs::read_to_string(&victim).unwrap(),
            "keep\n",
            "{what}"
        );
    };
    std::fs::write(&victim, "keep\n").unwrap();
    let run = |out: &std::path::Path| {
        hd2(&[
            "track",
            "--duration",
            "0.01",
            "--quiet",
            "--out",
            &out.display().to_string(),
        ])
    };
    // A link at the manifest.
    let out = tmp.path().join("manifest_link");
    std::fs::create_dir(&out).unwrap();
    std::os::unix::fs::symlink(&victim, out.join(".hd2-run")).unwrap();
    let o = run(&out);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("symbolic link"), "{}", stderr(&o));
    keep("a link at .hd2-run");
    // A link and a hard link planted at the log's temporary name.
    for (name, hard) in [("partial_link", false), ("partial_hard", true)] {
        let out = tmp.path().join(name);
        std::fs::create_dir(&out).unwrap();
        let partial = out.join("track.mcap.partial");
        if hard {
            std::fs::hard_link(&victim, &partial).unwrap();
        } else {
            std::os::unix::fs::symlink(&victim, &partial).unwrap();
        }
        let o = run(&out);
        assert!(!o.status.success(), "{name}: {}", stdout(&o));
        assert!(
            stderr(&o).contains("never writes through"),
            "{name}: {}",
            stderr(&o)
        );
        keep(name);
        assert!(!out.join("track.mcap").exists(), "{name}");
    }
    // A hand-written manifest naming a user's file.
    let out = tmp.path().join("crafted");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine\n").unwrap();
    std::fs::write(out.join(".hd2-run"), "notes.txt\n").unwrap();
    let o = run(&out);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("notes.txt"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine\n"
    );
    // A first run never overwrites a user's file with an output's name.
    let out = tmp.path().join("first");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("summary.json"), "my notes\n").unwrap();
    let o = run(&out);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("summary.json")).unwrap(),
        "my notes\n"
    );
    // A re-run removes the previous run's files, says so, and a file saved over one is kept.
    let out = tmp.path().join("rerun");
    assert!(run(&out).status.success());
    let o = run(&out);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("removing the previous run's files"),
        "{}",
        stderr(&o)
    );
    std::fs::remove_file(out.join("summary.json")).unwrap();
    std::fs::write(out.join("summary.json"), "edited\n").unwrap();
    let o = run(&out);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("summary.json")).unwrap(),
        "edited\n"
    );
}

/// Issue 24 item 7: completion scripts and manual pages from the clap definition.
#[test]
fn completions_and_manual_pages() {
    for (shell, marker) in [
        ("bash", "complete -F _hd2"),
        ("zsh", "#compdef hd2"),
        ("fish", "complete -c hd2"),
    ] {
        let o = hd2(&["completions", shell]);
        assert!(o.status.success(), "{shell}: {}", stderr(&o));
        let text = stdout(&o);
        assert!(text.contains(marker), "{shell}: {text}");
        for sub in ["track", "workspace", "servo", "max-memory"] {
            assert!(text.contains(sub), "{shell} completes {sub}");
        }
    }
    let o = hd2(&["completions", "tcsh"]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "an unknown shell is a usage error"
    );
    let o = hd2(&["man"]);
    assert!(o.status.success());
    let page = stdout(&o);
    assert!(
        page.contains(".TH hd2 1") && page.contains("workspace"),
        "{page}"
    );
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("man1");
    let o = hd2(&["man", "--out", &dir.display().to_string()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let track = std::fs::read_to_string(dir.join("hd2-track.1")).unwrap();
    assert!(
        track.contains(".TH hd2-track 1") && track.contains("\\-\\-duration"),
        "{track}"
    );
    for sub in [
        "info",
        "analyze",
        "assemble",
        "workspace",
        "sensitivity",
        "design",
        "servo",
        "simulate",
    ] {
        assert!(dir.join(format!("hd2-{sub}.1")).is_file(), "hd2-{sub}.1");
    }
}

/// Issue 24 item 7: a run never silently deletes another subcommand's run; it names the
/// files and needs --force.
#[test]
fn another_subcommands_run_needs_force() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("shared");
    let out_s = out.display().to_string();
    let track = hd2(&["track", "--duration", "0.01", "--quiet", "--out", &out_s]);
    assert!(track.status.success(), "{}", stderr(&track));
    let servo = |force: bool| {
        let mut args = vec![
            "servo",
            "--duration",
            "0.01",
            "--unthrottled",
            "--out",
            &out_s,
        ];
        if force {
            args.push("--force");
        }
        hd2(&args)
    };
    let o = servo(false);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("holds a `hd2 track` run") && stderr(&o).contains("track.mcap"),
        "{}",
        stderr(&o)
    );
    assert!(out.join("track.mcap").is_file(), "nothing removed");
    let o = servo(true);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("removing the previous run's files"),
        "{}",
        stderr(&o)
    );
    assert!(!out.join("track.mcap").exists());
}

/// Issue 24 item 7: tables meant for people print plain decimals where they read well, no
/// `e0`/`e1` exponents, no `0.0000e0` or `-0.0000`, and the noise of a zero as 0.
#[test]
fn tables_print_numbers_for_people() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s").display().to_string();
    let outputs = [
        hd2(&["analyze", "--active", HOME_ACTIVES]),
        hd2(&["sensitivity", "--out", &out, "--top", "60"]),
        hd2(&["info"]),
    ];
    for o in &outputs {
        assert!(o.status.success(), "{}", stderr(o));
        let text = stdout(o);
        for word in text.split_whitespace() {
            let w = word.trim_end_matches([',', ';', ')']);
            assert!(
                !(w.ends_with("e0") || w.ends_with("e1") || w.ends_with("e2")),
                "{w} in\n{text}"
            );
            assert!(
                !w.starts_with("-0.0000") && w != "0.0000e0",
                "{w} in\n{text}"
            );
        }
    }
    let sens = stdout(&outputs[1]);
    // (Issue 25: every coupled motor now shares a parameter's effect on the readings, so the
    // mirror-symmetric home gives mirror-symmetric rows: B.row5.d is −A.row5.d.)
    assert!(
        sens.contains("-74.140") && sens.contains(" 74.140"),
        "{sens}"
    );
    // Zero derivatives (B.row5.theta turns B's last joint about the handle axis, the device's
    // free spin: no measure changes) are shown as 0, not as finite-difference noise.
    let spin = sens
        .lines()
        .find(|l| l.starts_with("B.row5.theta"))
        .unwrap();
    assert!(
        spin.split_whitespace().rev().take(2).all(|w| w == "0"),
        "{spin}"
    );
}

/// Issue 24 item 4: `hd2 export` prints or writes the whole-device model files (their loading
/// in MuJoCo and Pinocchio is tests/python/test_export.py).
#[test]
fn export_writes_the_whole_device() {
    let o = hd2(&["export", "--format", "mjcf"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mjcf = stdout(&o);
    assert!(
        mjcf.starts_with("<mujoco model=\"HD2 reference\">"),
        "{mjcf}"
    );
    assert_eq!(mjcf.matches("<weld ").count(), 1);
    assert_eq!(mjcf.matches("<motor ").count(), 6);
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("delta.urdf");
    let delta = format!("{}/../../examples/delta.toml", env!("CARGO_MANIFEST_DIR"));
    let o = hd2(&[
        "export",
        "--device",
        &delta,
        "--out",
        &path.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let urdf = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        urdf.matches("<hd2_closure ").count(),
        2,
        "three legs, two closures"
    );
    assert_eq!(urdf.matches("<transmission ").count(), 3);
    assert!(
        urdf.contains("<mimic joint=\"leg1.par1\""),
        "mimic masters are prefixed"
    );
    let o = hd2(&["export", "--format", "sdf"]);
    assert_eq!(o.status.code(), Some(2));
}

/// Issue 26 item 4: `hd2 analyze` adds the apparent mass and the force capability when the
/// device file gives bodies and effort limits (the preset gives neither, so its output and
/// golden are unchanged); the numbers are the core's (`tests/device_dynamics.rs`,
/// `tests/force_capability.rs` check those against independent computations).
#[test]
fn analyze_reports_the_dynamics_measures_of_a_device_with_bodies_and_limits() {
    let base = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/hd2.toml"
    ))
    .unwrap();
    // Effort limits on every motor, and a body on every link of both arms.
    let mut text = base.replace("active = true,  name", "active = true, effort = 0.3, name");
    let links = "\n[[arms.links]]\nmass = 0.05\ncom = [0.01, 0.0, 0.0]\ninertia = { ixx = 1e-5, iyy = 2e-5, izz = 2e-5 }\n"
        .repeat(6);
    // Each [[arms]] table's links follow it: insert before the second [[arms]] and at the end.
    let second = text
        .match_indices("\n[[arms]]")
        .nth(1)
        .map(|(i, _)| i)
        .unwrap();
    text.insert_str(second, &links);
    text.push_str(&links);
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("heavy.toml");
    std::fs::write(&path, &text).unwrap();
    let p = path.to_str().unwrap();
    let o = hd2(&["analyze", "--device", p, "--active", HOME_ACTIVES]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("apparent mass at the handle:") && out.contains(" kg"),
        "{out}"
    );
    assert!(
        out.contains("force capability:") && out.contains("in every direction (limited by"),
        "{out}"
    );
    let o = hd2(&["analyze", "--device", p, "--active", HOME_ACTIVES, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let (lo, hi) = (
        v["apparent_mass_kg"]["min"].as_f64().unwrap(),
        v["apparent_mass_kg"]["max"].as_f64().unwrap(),
    );
    assert!(0.0 < lo && lo <= hi, "{lo} {hi}");
    let iso = v["force_capability_n"]["isotropic"].as_f64().unwrap();
    assert!(0.0 < iso && iso <= v["force_capability_n"]["max"].as_f64().unwrap());
    // The preset: neither key.
    let o = hd2(&["analyze", "--active", HOME_ACTIVES, "--json"]);
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(v.get("apparent_mass_kg").is_none() && v.get("force_capability_n").is_none());
}
