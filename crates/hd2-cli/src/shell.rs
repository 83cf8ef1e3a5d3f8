//! `hd2 completions SHELL` and `hd2 man`: shell completion scripts and manual pages generated
//! from the one clap definition of the command line (clap_complete, clap_mangen), so they
//! never drift from `--help`.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, CommandFactory};

/// `hd2 completions`'s arguments.
#[derive(Debug, Args)]
pub struct CompletionsArgs {
    /// The shell to complete for. Install, e.g.: `hd2 completions bash >
    /// ~/.local/share/bash-completion/completions/hd2`, `hd2 completions zsh > ~/.zfunc/_hd2`,
    /// `hd2 completions fish > ~/.config/fish/completions/hd2.fish`.
    #[arg(value_enum)]
    shell: clap_complete::Shell,
}

/// `hd2 man`'s arguments.
#[derive(Debug, Args)]
pub struct ManArgs {
    /// Write `hd2.1` and one page per subcommand (`hd2-track.1`, …) into DIR (created if
    /// missing) instead of printing `hd2.1` on stdout. View one with `man -l DIR/hd2.1`.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

/// Prints the completion script for the shell.
pub fn completions(a: &CompletionsArgs) -> anyhow::Result<u8> {
    let mut cmd = crate::Cli::command();
    clap_complete::generate(a.shell, &mut cmd, "hd2", &mut std::io::stdout());
    Ok(0)
}

fn page(cmd: clap::Command, title: &str) -> anyhow::Result<Vec<u8>> {
    let mut out = Vec::new();
    clap_mangen::Man::new(cmd)
        .title(title)
        .render(&mut out)
        .context("rendering a manual page")?;
    Ok(out)
}

/// Prints `hd2.1`, or writes every page into `--out`.
pub fn man(a: &ManArgs) -> anyhow::Result<u8> {
    let cmd = crate::Cli::command();
    let Some(dir) = &a.out else {
        use std::io::Write;
        std::io::stdout().write_all(&page(cmd, "hd2")?)?;
        return Ok(0);
    };
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut written = vec![("hd2.1".to_string(), page(cmd.clone(), "hd2")?)];
    for sub in cmd.get_subcommands() {
        let name = format!("hd2-{}", sub.get_name());
        // The page's title and synopsis name the subcommand as it is typed.
        let sub = sub.clone().bin_name(format!("hd2 {}", sub.get_name()));
        written.push((format!("{name}.1"), page(sub, &name)?));
    }
    for (file, text) in &written {
        let path = dir.join(file);
        crate::write_file(&path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    eprintln!(
        "hd2: wrote {} manual pages into {}",
        written.len(),
        dir.display()
    );
    Ok(0)
}
