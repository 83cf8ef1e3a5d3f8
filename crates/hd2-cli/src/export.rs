//! `hd2 export`: the whole device as one model file — MJCF for MuJoCo, URDF for Pinocchio, RViz
//! and ros2_control (`hd2_io::export`).

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, ValueEnum};

/// The model formats.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Format {
    /// URDF: every arm at its base, the handle, `<hd2_closure>` welds, `<transmission>`s.
    Urdf,
    /// MuJoCo MJCF: the same tree, the closure as `weld` equalities, a motor per active joint,
    /// the home as keyframe `home`.
    Mjcf,
}

/// `hd2 export`'s arguments.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// Device file (TOML); default: the built-in HD² preset.
    #[arg(long, value_name = "FILE")]
    device: Option<PathBuf>,
    /// The model format.
    #[arg(long, value_enum, default_value = "urdf")]
    format: Format,
    /// Write the model to FILE (atomically) instead of printing it.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
}

/// Writes or prints the model.
pub fn run(a: &ExportArgs) -> anyhow::Result<u8> {
    let dev = crate::device::load(a.device.as_deref())?;
    let text = match a.format {
        Format::Urdf => hd2_io::export::device_to_urdf(&dev),
        Format::Mjcf => hd2_io::export::device_to_mjcf(&dev)
            .map_err(|e| crate::bad_argument(format!("--format mjcf: {e}")))?,
    };
    match &a.out {
        Some(p) => {
            crate::write_file(p, &text).with_context(|| format!("writing {}", p.display()))?;
            eprintln!("hd2: wrote {}", p.display());
        }
        None => print!("{text}"),
    }
    Ok(0)
}
