//! Numbers in error messages are written as a reader can take them in (#25 minor): 1e300 and
//! 1e-300 as such, counts past the limits in scientific form — never 300 digits, a row of
//! zeros or a saturated `18446744073709551615`.

use std::process::Command;

fn stderr_of(args: &[&str]) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let mut all = args.to_vec();
    all.extend(["--quiet", "--out", out.to_str().unwrap()]);
    let o = Command::new(env!("CARGO_BIN_EXE_hd2"))
        .args(&all)
        .output()
        .expect("run hd2");
    assert_eq!(o.status.code(), Some(2), "{args:?} should be a usage error");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn huge_and_tiny_arguments_are_printed_readably() {
    for (args, needle) in [
        (&["track", "--duration", "1e300"][..], "1.000e303 steps"),
        (&["track", "--dt", "1e-300"][..], "e300 steps"),
        (&["track", "--duration", "1e-300"][..], "1e-300"),
        (&["servo", "--duration", "1e300"][..], "e303 cycles"),
        // The audit of every `got {…}` message (they printed 301 digits or a row of zeros).
        (&["track", "--scale", "-1e300"][..], "got -1e300"),
        (&["track", "--gain", "-1e300"][..], "got -1e300"),
        (&["track", "--dt=-1e-300"][..], "got -1e-300"),
        (&["workspace", "--tilt", "1e300"][..], "got 1e300"),
        (&["workspace", "--resolution=-1e-300"][..], "-1e-300"),
        (&["sensitivity", "--tol-length", "-1e300"][..], "got -1e300"),
    ] {
        let e = stderr_of(args);
        assert!(e.contains(needle), "{args:?}: {e}");
        assert!(
            e.len() < 300,
            "{args:?}: a short message, got {} bytes: {e}",
            e.len()
        );
        assert!(
            !e.contains("18446744073709551615") && !e.contains("0000000000"),
            "{e}"
        );
    }
}
