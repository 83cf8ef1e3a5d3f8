//! `hd2 assemble`: closed-chain forward kinematics from motor values — the nearest assembly
//! mode from home, or (`--all`) every mode the multi-start search finds.

use std::path::PathBuf;

use clap::Args;
use hd2_core::device::{AssemblyOptions, DeviceModel, DeviceState, ModeSearch};

/// `hd2 assemble`'s arguments.
#[derive(Debug, Args)]
pub struct AssembleArgs {
    /// Device file (TOML); default: the built-in HD² preset.
    #[arg(long, value_name = "FILE")]
    device: Option<PathBuf>,
    /// The motor values in active order, "q1,..." (rad, or m for a prismatic motor).
    #[arg(long, value_name = "Q", allow_hyphen_values = true)]
    active: String,
    /// Every assembly mode (multi-start Newton, one per distinct handle pose), not only the
    /// one reached from home.
    #[arg(long)]
    all: bool,
    /// Starting configurations of `--all`.
    #[arg(long, default_value_t = ModeSearch::default().starts)]
    starts: usize,
    /// Seed of `--all`'s random starts.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(serde::Serialize)]
struct ModeRecord {
    q: Vec<Vec<f64>>,
    point: [f64; 3],
    rotation: [[f64; 3]; 3],
    closure_residual: f64,
    classification: String,
    hits: usize,
}

fn record(
    dev: &DeviceModel,
    st: &DeviceState,
    class: &str,
    hits: usize,
) -> anyhow::Result<ModeRecord> {
    let p = st.handle_pose.translation();
    let r = st.handle_pose.rotation().matrix();
    Ok(ModeRecord {
        q: dev.split_q(&st.q)?,
        point: [p.x, p.y, p.z],
        rotation: std::array::from_fn(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]),
        closure_residual: st.closure_residual,
        classification: class.to_string(),
        hits,
    })
}

/// Runs `hd2 assemble`.
pub fn run(args: AssembleArgs) -> anyhow::Result<u8> {
    let dev = crate::device::load(args.device.as_deref())?;
    let active = crate::analyze::parse_list(&args.active, "--active")?;
    let n = dev.active_joints().len();
    if active.len() != n {
        crate::bail_arg!(
            "--active: the device has {n} motors ({}), got {} values",
            dev.active_names().join(", "),
            active.len()
        );
    }
    if args.starts == 0 || args.starts > 10_000_000 {
        crate::bail_arg!("--starts must be in 1..=1e7, got {}", args.starts);
    }
    let (records, starts, converged) = if args.all {
        let search = ModeSearch {
            starts: args.starts,
            seed: args.seed,
            ..ModeSearch::default()
        };
        let found = dev.assemble_all(&active, &search)?;
        let recs = found
            .modes
            .iter()
            .map(|m| record(&dev, &m.state, m.classification.as_str(), m.hits))
            .collect::<anyhow::Result<Vec<_>>>()?;
        (recs, found.starts, found.converged)
    } else {
        let st = dev.assemble(&active, None, &AssemblyOptions::default())?;
        let class = dev.analyze(&st.q)?.classification;
        (vec![record(&dev, &st, class.as_str(), 1)?], 1, 1)
    };
    if args.json {
        let out = serde_json::json!({
            "device": dev.name(),
            "active": active,
            "starts": starts,
            "converged": converged,
            "modes": records,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(0);
    }
    println!(
        "device: {}   motors: {}",
        dev.name(),
        dev.active_names().join(", ")
    );
    if args.all {
        println!(
            "{} assembly modes ({converged} of {starts} starts closed the loop; seed {})",
            records.len(),
            args.seed
        );
    }
    println!(
        "{:>4}  {:>10} {:>10} {:>10}  {:>10}  {:<9} {:>5}",
        "mode", "x", "y", "z", "closure", "class", "hits"
    );
    for (i, r) in records.iter().enumerate() {
        println!(
            "{:>4}  {:>10.6} {:>10.6} {:>10.6}  {:>10}  {:<9} {:>5}",
            i + 1,
            r.point[0],
            r.point[1],
            r.point[2],
            crate::numfmt::human(r.closure_residual, 2),
            r.classification,
            r.hits
        );
    }
    Ok(0)
}
