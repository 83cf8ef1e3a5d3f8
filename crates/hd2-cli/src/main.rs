//! The `hd2` command line. `main` only maps [`run`]'s result to an exit code and prints the
//! error chain; argument parsing and validation happen before any work starts.

use std::process::ExitCode;

use clap::Parser;

/// Kinematics of in-parallel haptic devices (the Quanser HD² and its kin).
#[derive(Debug, Parser)]
#[command(name = "hd2", version, about, long_about = None)]
struct Cli {}

fn run(_cli: Cli) -> anyhow::Result<ExitCode> {
    // Subcommands (info, analyze, track, workspace) arrive with later issues; until then the
    // binary only answers --help and --version.
    println!(
        "hd2 {}: no subcommands yet; see `hd2 --help`.",
        env!("CARGO_PKG_VERSION")
    );
    Ok(ExitCode::SUCCESS)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("hd2: error: {err:#}");
            ExitCode::FAILURE
        }
    }
}
