//! The `hd2` command line, as a library: the cargo binary (`src/main.rs`) and the `hd2`
//! command that `pip install` puts on the PATH (through the Python module) both call
//! [`main_from`], so they are one CLI. It only maps `run`'s result to an exit code and prints
//! the error chain; arguments become a validated plan before any work starts.

#![forbid(unsafe_code)]

mod analyze;
mod assemble;
mod design;
mod device;
mod export;
mod info;
mod live;
mod numfmt;
mod outdir;
mod plot;
mod sensitivity;
mod servo;
mod shell;
mod simulate;
mod track;
mod workspace;

/// The output folder's bookkeeping (`.hd2-run`), public for the `manifest` fuzz target and its
/// corpus replay: whatever the manifest holds, a run never removes a file it did not write.
pub mod run_folder {
    pub use crate::outdir::{MANIFEST, OutDir};
}

/// The CLI's list-option parsers, public for the fuzz targets (`fuzz/`) and their corpus replay
/// in the tests: each returns a clear error for bad text, never panics.
pub mod options {
    pub use crate::analyze::parse_list;
    pub use crate::design::spec as parse_design_values;
    pub use crate::sensitivity::parse_tol;
    pub use crate::workspace::parse3;
}

use std::ffi::OsString;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::{Args, Parser, Subcommand};

/// Kinematics of in-parallel haptic devices (the Quanser HD² and its kin).
#[derive(Debug, Parser)]
#[command(name = "hd2", version, about, long_about = None, arg_required_else_help = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The device, its assumptions and its mobility report.
    Info(InfoArgs),
    /// Jacobians, elimination, singular values and class at one configuration.
    Analyze(analyze::AnalyzeArgs),
    /// Closed-chain forward kinematics from motor values; `--all`: every assembly mode.
    Assemble(assemble::AssembleArgs),
    /// Trajectory tracking (paper Section 5.1): MCAP log, SVG and PNG figures, summary.
    Track(track::TrackArgs),
    /// Workspace sweep: reachability, conditioning and singularity class over a grid.
    Workspace(workspace::WorkspaceArgs),
    /// Design sensitivities: handle pose and measures per geometric parameter, tolerance bounds.
    Sensitivity(sensitivity::SensitivityArgs),
    /// Design exploration of the HD² family: score variants of named dimensions.
    Design(design::DesignArgs),
    /// Haptic servo loop at a fixed rate (default 1 kHz) against a simulated device: a virtual
    /// wall and a spring rendered as motor torques; compute per cycle, misses, jitter.
    Servo(servo::ServoArgs),
    /// Free motion of the closed chain (RK4, the loop held) under held motor torques, gravity
    /// and optionally the servo's gravity compensation, written as MCAP and a summary.
    Simulate(simulate::SimulateArgs),
    /// The whole device as one model file: URDF (Pinocchio, RViz) or MJCF (MuJoCo).
    Export(export::ExportArgs),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    Completions(shell::CompletionsArgs),
    /// Print the manual page (`hd2.1`), or write every page with `--out DIR`.
    Man(shell::ManArgs),
}

/// `hd2 info`'s arguments.
#[derive(Debug, Args)]
struct InfoArgs {
    /// Device file (TOML, see examples/hd2.toml); default: the built-in HD² preset.
    #[arg(long, value_name = "FILE")]
    device: Option<PathBuf>,
    /// Print the report as JSON (the core's `DeviceInfo`, as Python's `Device.info()`).
    #[arg(long)]
    json: bool,
}

/// An error in the command line's own arguments — a list option that does not parse, a value
/// out of its range, a size the arguments make too large: exit status 2, as clap's usage
/// errors. Errors of the run itself (a device file, a non-converging solve, I/O) exit with 1.
#[derive(Debug)]
pub(crate) struct BadArgument(pub(crate) String);

impl std::fmt::Display for BadArgument {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadArgument {}

/// Returns early with a [`BadArgument`] (exit status 2) built like `format!`.
macro_rules! bail_arg {
    ($($t:tt)*) => {
        return Err(anyhow::Error::new($crate::BadArgument(format!($($t)*))))
    };
}
pub(crate) use bail_arg;

/// A [`BadArgument`] built like `format!` (for `map_err` and `ok_or_else`).
pub(crate) fn bad_argument(msg: String) -> anyhow::Error {
    anyhow::Error::new(BadArgument(msg))
}

/// A plan's refusal as a [`BadArgument`] naming this command's flags: `flags` maps the
/// plan's argument names to the flags that set them (`("threshold", "--threshold")`), and
/// `size_hint` is said after a size refusal ("reduce --directions … or pass --force"). Any
/// other error is the run's own (exit 1).
pub(crate) fn plan_error(
    e: hd2_core::Error,
    flags: &[(&str, &str)],
    size_hint: &str,
) -> anyhow::Error {
    match e {
        hd2_core::Error::PlanArgument { argument, reason } => {
            let flag = flags
                .iter()
                .find(|(a, _)| *a == argument)
                .map_or(argument, |(_, f)| f);
            if argument == "size" {
                bad_argument(format!("{reason}; {size_hint}"))
            } else {
                bad_argument(format!("{flag}: {reason}"))
            }
        }
        e => e.into(),
    }
}

/// A budget refusal ([`hd2_io::memory::check_estimate`]) as a [`BadArgument`]: the run is too
/// large for this machine's memory or disk, which the arguments decide.
pub(crate) fn check_budget(
    estimate: &hd2_core::budget::Estimate,
    max_memory: Option<f64>,
    out: &std::path::Path,
) -> anyhow::Result<()> {
    let limit = hd2_io::memory::limit_from_gib(max_memory).map_err(bad_argument)?;
    hd2_io::memory::check_estimate(estimate, limit, "--max-memory", Some(out)).map_err(bad_argument)
}

/// The progress bar's layout.
const PROGRESS: &str = "{msg} [{wide_bar}] {pos}/{len}  {elapsed_precise} elapsed, ETA {eta}";

/// A progress bar on stderr of `len` steps: what it does, a bar, the count, the elapsed time
/// and an estimate of the time left.
pub(crate) fn progress_bar(len: u64, message: &str) -> indicatif::ProgressBar {
    let style = indicatif::ProgressStyle::with_template(PROGRESS)
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> ");
    let bar = indicatif::ProgressBar::new(len).with_style(style);
    bar.set_message(message.to_string());
    bar
}

/// Writes a whole output file atomically (a temporary sibling renamed into place), so an
/// interrupted run never leaves a half-written SVG, PNG, JSON or TOML under the final name.
pub(crate) fn write_file(
    path: impl AsRef<std::path::Path>,
    contents: impl AsRef<[u8]>,
) -> std::io::Result<()> {
    hd2_io::table::atomic_write(path.as_ref(), contents.as_ref())
}

/// Writes a run's summary record to `path` (atomically) and, with `json`, prints the same
/// record on stdout: the one writer of every `summary.json` and every `--json`.
pub(crate) fn write_summary(
    path: &std::path::Path,
    record: &impl serde::Serialize,
    json: bool,
) -> anyhow::Result<()> {
    use anyhow::Context;
    let text = serde_json::to_string_pretty(record)? + "\n";
    write_file(path, &text).with_context(|| format!("writing {}", path.display()))?;
    if json {
        print!("{text}");
    }
    Ok(())
}

fn run(cli: Cli) -> anyhow::Result<u8> {
    match cli.command {
        // Unreachable from the command line (`arg_required_else_help`: a bare `hd2` prints the
        // help on stderr and exits 2, a usage error); kept as the same usage error.
        None => Err(bad_argument(
            "a subcommand is required (see `hd2 --help`)".into(),
        )),
        Some(Command::Info(d)) => info::run(&device::load(d.device.as_deref())?, d.json),
        Some(Command::Analyze(a)) => analyze::run(a),
        Some(Command::Assemble(a)) => assemble::run(a),
        Some(Command::Track(t)) => track::run(t),
        Some(Command::Workspace(w)) => workspace::run(w),
        Some(Command::Sensitivity(s)) => sensitivity::run(s),
        Some(Command::Design(d)) => design::run(d),
        Some(Command::Servo(s)) => servo::run(s),
        Some(Command::Simulate(s)) => simulate::run(s),
        Some(Command::Export(e)) => export::run(&e),
        Some(Command::Completions(c)) => shell::completions(&c),
        Some(Command::Man(m)) => shell::man(&m),
    }
}

/// A closed stdout (`hd2 info | head -1`) ends the process quietly with status 0, as other
/// Unix tools do, instead of the panic `println!` raises on a broken pipe. Every other panic
/// keeps the default report.
fn quiet_on_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if message.contains("failed printing to stdout") && message.contains("Broken pipe") {
            std::process::exit(0);
        }
        default(info);
    }));
}

/// The stop request of the current run: SIGINT, SIGTERM and SIGHUP set it in the `hd2` binary
/// ([`main_from`]); an embedding that runs [`main_embedded`] sets it with [`request_stop`].
/// Every long loop polls it; a run that finds it set ends its files and exits 130.
static STOP: AtomicBool = AtomicBool::new(false);

/// The current run's stop flag (see [`STOP`]).
pub(crate) fn stop_flag() -> &'static AtomicBool {
    &STOP
}

/// Asks the run in progress (of [`main_embedded`] or [`main_from`]) to stop as Ctrl-C does: it
/// finishes its files and returns 130.
pub fn request_stop() {
    STOP.store(true, Ordering::Relaxed);
}

/// Runs the command line on `args` (the program name first, as `std::env::args_os`) and
/// returns the exit status: 0 on success (and for `--help`), 1 when the run failed (the error
/// printed to stderr as `hd2: error: …` with its causes), 2 on a usage error or bad argument
/// value (a list that does not parse, a value out of range), 130 when
/// interrupted. For the `hd2` binary: it takes SIGINT, SIGTERM and SIGHUP for the process (once)
/// as stop requests.
pub fn main_from(args: Vec<OsString>) -> u8 {
    static HANDLER: std::sync::Once = std::sync::Once::new();
    // `termination`: SIGTERM and SIGHUP finish the files as Ctrl-C does.
    HANDLER.call_once(|| {
        let _ = ctrlc::set_handler(request_stop);
    });
    main_embedded(args)
}

/// [`main_from`] for a host process that keeps its own signal handlers (the Python module): it
/// installs none, so the host's Ctrl-C and SIGTERM behave as before and after the call; the host
/// calls [`request_stop`] to interrupt the run.
pub fn main_embedded(args: Vec<OsString>) -> u8 {
    STOP.store(false, Ordering::Relaxed);
    let code = run_args(args);
    // A stop that arrived after the main loop (figures, the log's summary, median reads) still
    // ends the run as interrupted.
    if code == 0 && STOP.load(Ordering::Relaxed) {
        eprintln!("hd2: interrupted after the run; its files are complete");
        return 130;
    }
    code
}

fn run_args(args: Vec<OsString>) -> u8 {
    quiet_on_broken_pipe();
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return u8::try_from(e.exit_code()).unwrap_or(2);
        }
    };
    match run(cli) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("hd2: error: {err:#}");
            if err.chain().any(|c| c.is::<BadArgument>()) {
                2
            } else {
                1
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_progress_bar_shows_an_eta() {
        assert!(super::PROGRESS.contains("{eta}"));
        assert!(indicatif::ProgressStyle::with_template(super::PROGRESS).is_ok());
    }
}
