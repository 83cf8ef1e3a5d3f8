//! The `hd2` binary: the command line of [`hd2_cli`].

#![forbid(unsafe_code)]

fn main() -> std::process::ExitCode {
    std::process::ExitCode::from(hd2_cli::main_from(std::env::args_os().collect()))
}
