//! `hd2-golden CASE/FILE GOT [WANT]`: compares an output file with its golden (by default
//! `tests/golden/CASE/FILE`) under `tests/golden/policy.toml`, as the Rust golden test does.
//! Prints one line per difference; exit 0 when there is none, 1 when there are, 2 on a usage
//! or read error. `HD2_GOLDEN_EXACT=1` compares bit for bit. The Python suite calls it, so that
//! Rust and Python share one comparator.

use std::process::ExitCode;

use hd2_golden::{Mode, Policy, golden_dir};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if !(2..=3).contains(&args.len()) {
        eprintln!("usage: hd2-golden CASE/FILE GOT [WANT]");
        return ExitCode::from(2);
    }
    let want_path = args
        .get(2)
        .cloned()
        .map(Into::into)
        .unwrap_or_else(|| golden_dir().join(&args[0]));
    let read = |p: &std::path::Path| {
        std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))
    };
    let run = || -> Result<Vec<hd2_golden::Difference>, String> {
        let policy = Policy::load()?;
        Ok(policy.compare(
            &args[0],
            &read(args[1].as_ref())?,
            &read(&want_path)?,
            Mode::from_env(),
        ))
    };
    match run() {
        Ok(d) if d.is_empty() => ExitCode::SUCCESS,
        Ok(d) => {
            for x in &d {
                println!("{x}");
            }
            ExitCode::from(1)
        }
        Err(e) => {
            eprintln!("hd2-golden: {e}");
            ExitCode::from(2)
        }
    }
}
