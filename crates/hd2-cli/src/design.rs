//! `hd2 design`: score variants of the HD² family (named dimensions) by their workspace, in
//! parallel; write the table, a trade-off plot and the best design's device file.
//! (Past one machine, the Python API `hd2.design.explore` runs the same evaluation on Dask.)

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::Args;
use hd2_core::device::{DeviceModel, Hd2Dimensions};
use hd2_core::workspace::{Grid, summarize, sweep};
use nalgebra::Vector3;
use rayon::prelude::*;
use serde_json::json;

use crate::plot::{COLORS, Panel, Series, render};

#[derive(Debug, Args)]
pub struct DesignArgs {
    /// Upper-arm lengths L2 to try (m): comma-separated values, or "lo:hi" with --samples.
    #[arg(long)]
    l2: Option<String>,
    /// Forearm lengths L3 (m), as --l2.
    #[arg(long)]
    l3: Option<String>,
    /// Half handle lengths L7 (m), as --l2.
    #[arg(long)]
    l7: Option<String>,
    /// Arm spacings (m), as --l2.
    #[arg(long)]
    spacing: Option<String>,
    /// Random designs instead of the grid: each parameter uniform over its "lo:hi" range (or
    /// drawn from its listed values).
    #[arg(long)]
    samples: Option<usize>,
    /// Seed of --samples (the same seed gives the same designs).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Half extent of the scored box around each design's nominal point (m).
    #[arg(long, default_value_t = 0.16)]
    half_extent: f64,
    /// Grid spacing of the workspace sweep (m).
    #[arg(long, default_value_t = 0.04)]
    resolution: f64,
    /// Condition number below which a pose counts as well conditioned.
    #[arg(long, default_value_t = 20.0)]
    threshold: f64,
    /// Output folder.
    #[arg(long, default_value = "out/design", value_name = "DIR")]
    out: PathBuf,
    /// No table on stdout.
    #[arg(long)]
    quiet: bool,
}

/// A parameter's values: a list, or a range for random sampling.
#[derive(Debug, Clone, PartialEq)]
enum Spec {
    Values(Vec<f64>),
    Range(f64, f64),
}

fn length(t: &str, name: &str) -> anyhow::Result<f64> {
    let v: f64 = t
        .trim()
        .parse()
        .with_context(|| format!("--{name}: '{t}' is not a number"))?;
    if !(v.is_finite() && v > 0.0) {
        bail!("--{name}: {v} is not a positive length");
    }
    Ok(v)
}

fn spec(s: &Option<String>, name: &str, default: f64) -> anyhow::Result<Spec> {
    match s {
        None => Ok(Spec::Values(vec![default])),
        Some(s) => {
            if let Some((lo, hi)) = s.split_once(':') {
                let (lo, hi) = (length(lo, name)?, length(hi, name)?);
                if hi <= lo {
                    bail!("--{name}: range {lo}:{hi} is empty or inverted");
                }
                return Ok(Spec::Range(lo, hi));
            }
            Ok(Spec::Values(
                s.split(',')
                    .map(|t| length(t, name))
                    .collect::<anyhow::Result<_>>()?,
            ))
        }
    }
}

/// SplitMix64: a small, well-mixed generator, enough to spread design samples reproducibly.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn draw(&mut self, s: &Spec) -> f64 {
        match s {
            Spec::Range(lo, hi) => lo + (hi - lo) * self.unit(),
            Spec::Values(v) => v[(self.next() % v.len() as u64) as usize],
        }
    }
}

/// Every combination of the listed values (no ranges).
fn grid_designs(specs: &[Spec; 4], d: Hd2Dimensions) -> anyhow::Result<Vec<Hd2Dimensions>> {
    let mut lists = Vec::new();
    for (sp, name) in specs.iter().zip(["l2", "l3", "l7", "spacing"]) {
        match sp {
            Spec::Values(v) => lists.push(v.clone()),
            Spec::Range(..) => bail!("--{name}: a range lo:hi needs --samples N"),
        }
    }
    let mut out = Vec::new();
    for &a in &lists[0] {
        for &b in &lists[1] {
            for &c in &lists[2] {
                for &s in &lists[3] {
                    out.push(Hd2Dimensions {
                        l2: a,
                        l3: b,
                        l7: c,
                        spacing: s,
                        ..d
                    });
                }
            }
        }
    }
    Ok(out)
}

/// Pareto front of (reachable, well-conditioned) volume, by decreasing reachable volume.
fn pareto(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut p: Vec<(f64, f64)> = points.to_vec();
    p.sort_by(|a, b| b.0.total_cmp(&a.0).then(b.1.total_cmp(&a.1)));
    let mut front: Vec<(f64, f64)> = Vec::new();
    for q in p {
        if front.last().is_none_or(|f| q.1 > f.1) {
            front.push(q);
        }
    }
    front
}

struct Scored {
    dims: Hd2Dimensions,
    feasible: bool,
    reachable: f64,
    well: f64,
    min_cond: f64,
    median_cond: f64,
}

fn score(dims: Hd2Dimensions, half: f64, res: f64, threshold: f64) -> Scored {
    let fail = Scored {
        dims,
        feasible: false,
        reachable: 0.0,
        well: 0.0,
        min_cond: f64::NAN,
        median_cond: f64::NAN,
    };
    let Ok(dev) = DeviceModel::hd2_with(&dims) else {
        return fail;
    };
    let Ok(Some(h)) = dev.home_handle() else {
        return fail;
    };
    let c = *h.translation();
    let Ok(grid) = Grid::new(c - Vector3::repeat(half), c + Vector3::repeat(half), res) else {
        return fail;
    };
    let poses = sweep(&dev, &grid, &[h.rotation().rotate(&Vector3::z())], &|_| {});
    let s = summarize(&grid, 1, &poses, threshold);
    Scored {
        dims,
        feasible: true,
        reachable: s.reachable_volume,
        well: s.well_conditioned_volume,
        min_cond: s.min_condition,
        median_cond: s.median_condition,
    }
}

pub fn run(args: DesignArgs) -> anyhow::Result<ExitCode> {
    let d = Hd2Dimensions::default();
    if args.l2.is_none() && args.l3.is_none() && args.l7.is_none() && args.spacing.is_none() {
        bail!("give at least one of --l2, --l3, --l7, --spacing (comma-separated values to try)");
    }
    let specs = [
        spec(&args.l2, "l2", d.l2)?,
        spec(&args.l3, "l3", d.l3)?,
        spec(&args.l7, "l7", d.l7)?,
        spec(&args.spacing, "spacing", d.spacing)?,
    ];
    if !(args.half_extent > 0.0
        && args.resolution > 0.0
        && args.resolution.is_finite()
        && args.half_extent.is_finite())
    {
        bail!("--half-extent and --resolution must be positive");
    }
    if !(args.threshold.is_finite() && args.threshold > 1.0) {
        bail!("--threshold must be a condition number above 1");
    }
    let variants = match args.samples {
        None => grid_designs(&specs, d)?,
        Some(0) => bail!("--samples must be at least 1"),
        Some(n) => {
            let mut rng = SplitMix(args.seed);
            (0..n)
                .map(|_| Hd2Dimensions {
                    l2: rng.draw(&specs[0]),
                    l3: rng.draw(&specs[1]),
                    l7: rng.draw(&specs[2]),
                    spacing: rng.draw(&specs[3]),
                    ..d
                })
                .collect()
        }
    };
    if variants.len() > 10_000 {
        bail!(
            "{} designs: narrow the parameter lists (at most 10 000)",
            variants.len()
        );
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let scored: Vec<Scored> = variants
        .into_par_iter()
        .map(|v| score(v, args.half_extent, args.resolution, args.threshold))
        .collect();
    let columns = [
        "l2",
        "l3",
        "l7",
        "spacing",
        "feasible",
        "reachable_volume",
        "well_conditioned_volume",
        "min_condition",
        "median_condition",
    ];
    let rows: Vec<Vec<f64>> = scored
        .iter()
        .map(|s| {
            vec![
                s.dims.l2,
                s.dims.l3,
                s.dims.l7,
                s.dims.spacing,
                f64::from(u8::from(s.feasible)),
                s.reachable,
                s.well,
                s.min_cond,
                s.median_cond,
            ]
        })
        .collect();
    hd2_io::table::write_csv(&args.out.join("designs.csv"), &columns, &rows)?;
    let best = scored
        .iter()
        .filter(|s| s.feasible)
        .max_by(|a, b| a.well.total_cmp(&b.well))
        .context("no design reached its nominal pose")?;
    crate::write_file(
        args.out.join("best.toml"),
        hd2_io::device::hd2_device_toml("HD2 best design", &best.dims),
    )?;
    let feasible: Vec<&Scored> = scored.iter().filter(|s| s.feasible).collect();
    let points: Vec<(f64, f64)> = feasible.iter().map(|s| (s.reachable, s.well)).collect();
    let front = pareto(&points);
    let series = |name: String, pts: &[(f64, f64)], color, markers| Series {
        name,
        x: pts.iter().map(|p| p.0).collect(),
        y: pts.iter().map(|p| p.1).collect(),
        color,
        dashed: false,
        markers,
    };
    let panel = Panel {
        title: "designs: well-conditioned vs reachable volume".into(),
        x_label: "reachable volume (m³)".into(),
        y_label: format!("volume with condition < {} (m³)", args.threshold),
        log_y: false,
        series: vec![
            series(
                format!("{} feasible designs", points.len()),
                &points,
                COLORS[0],
                true,
            ),
            series(
                format!("Pareto front ({} designs)", front.len()),
                &front,
                COLORS[3],
                false,
            ),
            series(
                format!(
                    "best: L2 {:.3} L3 {:.3} L7 {:.3} s {:.3}",
                    best.dims.l2, best.dims.l3, best.dims.l7, best.dims.spacing
                ),
                &[(best.reachable, best.well)],
                COLORS[1],
                true,
            ),
        ],
    };
    crate::plot::save(
        &args.out.join("tradeoff.svg"),
        &render("Design trade-off", &[panel]),
    )?;
    let summary = json!({
        "designs": scored.len(), "feasible": feasible.len(), "pareto_front": front.len(),
        "sampled": args.samples.is_some(), "seed": args.samples.map(|_| args.seed),
        "best": {"l2": best.dims.l2, "l3": best.dims.l3, "l7": best.dims.l7, "spacing": best.dims.spacing,
                 "reachable_volume_m3": best.reachable, "well_conditioned_volume_m3": best.well,
                 "min_condition": best.min_cond, "median_condition": best.median_cond},
    });
    crate::write_file(
        args.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    if !args.quiet {
        println!(
            "{:>7} {:>7} {:>7} {:>8} {:>12} {:>12} {:>9}",
            "L2", "L3", "L7", "spacing", "reach m³", "well m³", "median κ"
        );
        for s in &scored {
            println!(
                "{:>7.3} {:>7.3} {:>7.3} {:>8.3} {:>12.5} {:>12.5} {:>9.2}",
                s.dims.l2, s.dims.l3, s.dims.l7, s.dims.spacing, s.reachable, s.well, s.median_cond
            );
        }
        println!(
            "best (largest well-conditioned volume): L2 {} L3 {} L7 {} spacing {} → {}",
            best.dims.l2,
            best.dims.l3,
            best.dims.l7,
            best.dims.spacing,
            args.out.join("best.toml").display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
