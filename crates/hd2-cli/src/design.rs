//! `hd2 design`: score variants of the HD² family (named dimensions) by their workspace, in
//! parallel; write the table, a trade-off plot and the best design's device file.
//! (Past one machine, the Python API `hd2.design.explore` runs the same evaluation on Dask.)

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use hd2_core::design::{
    DesignParameter, DesignPlan, DesignScore, DesignSpace, ParameterSpec, Sampling, ScoreOptions,
};
use hd2_core::device::Hd2Dimensions;

use crate::plot::{COLORS, Panel, Series, Style, render};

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
    /// Memory (GiB) the designs' sweeps may take; default: 80 % of what this machine has
    /// available.
    #[arg(long, value_name = "GIB", allow_negative_numbers = true)]
    max_memory: Option<f64>,
    /// Output folder.
    #[arg(long, default_value = "out/design", value_name = "DIR")]
    out: PathBuf,
    /// Replace a previous run of another subcommand in --out (its files are removed; without
    /// this the run refuses, exit 2, and names them).
    #[arg(long)]
    force: bool,
    /// No table on stdout.
    #[arg(long)]
    quiet: bool,
    /// Print the summary record (the `summary.json` written) on stdout instead of the table.
    #[arg(long)]
    json: bool,
}

/// `--l2` etc.: "v1,v2,…" values or "lo:hi" a range; `None` when the flag is absent.
pub fn spec(
    s: Option<&str>,
    p: DesignParameter,
) -> anyhow::Result<Option<(DesignParameter, ParameterSpec)>> {
    let Some(s) = s else { return Ok(None) };
    let number = |t: &str| -> anyhow::Result<f64> {
        t.trim()
            .parse()
            .map_err(|_| crate::bad_argument(format!("--{p}: '{t}' is not a number")))
    };
    let spec = match s.split_once(':') {
        Some((lo, hi)) => ParameterSpec::Range {
            lo: number(lo)?,
            hi: number(hi)?,
        },
        None => ParameterSpec::Values(s.split(',').map(number).collect::<anyhow::Result<_>>()?),
    };
    Ok(Some((p, spec)))
}

pub fn run(args: DesignArgs) -> anyhow::Result<u8> {
    use DesignParameter::{L2, L3, L7, Spacing};
    let specs: Vec<_> = [
        spec(args.l2.as_deref(), L2)?,
        spec(args.l3.as_deref(), L3)?,
        spec(args.l7.as_deref(), L7)?,
        spec(args.spacing.as_deref(), Spacing)?,
    ]
    .into_iter()
    .flatten()
    .collect();
    if specs.is_empty() {
        crate::bail_arg!(
            "give at least one of --l2, --l3, --l7, --spacing (comma-separated values to try)"
        );
    }
    let space = DesignSpace::new(Hd2Dimensions::default(), specs)
        .map_err(|e| crate::bad_argument(format!("--l2/--l3/--l7/--spacing: {e}")))?;
    let options = ScoreOptions {
        half_extent: args.half_extent,
        resolution: args.resolution,
        threshold: args.threshold,
    };
    let sampling = match args.samples {
        None => Sampling::Grid,
        Some(samples) => Sampling::Random {
            samples,
            seed: args.seed,
        },
    };
    // Too many designs, a range without --samples or bad options are bad input (exit 2),
    // found before --out is touched.
    let plan = DesignPlan::new(&space, sampling, options).map_err(|e| match e {
        hd2_core::Error::PlanArgument { argument, reason } => crate::bad_argument(match argument {
            "options" => format!("--half-extent / --resolution / --threshold: {reason}"),
            "samples" => format!("--samples: {reason}"),
            _ => {
                format!("the grid takes listed values (a range lo:hi needs --samples N): {reason}")
            }
        }),
        e => e.into(),
    })?;
    crate::check_budget(&plan.estimate(), args.max_memory, &args.out)?;
    let mut out = crate::outdir::OutDir::open(&args.out, "design", args.force)?;
    let bar = (!(args.quiet || args.json) && std::io::stderr().is_terminal())
        .then(|| crate::progress_bar(plan.designs().len() as u64, "scoring designs"));
    let report = plan.run(crate::stop_flag(), &|done| {
        if let Some(b) = &bar {
            b.set_position(done as u64);
        }
    });
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let Some(report) = report else {
        eprintln!("hd2: interrupted; nothing written");
        return Ok(130);
    };
    let scored = &report.scores;
    hd2_io::table::write_records(&out.file("designs.csv")?, None, scored)?;
    let summary = report
        .summary
        .context("no design reached its nominal pose")?;
    let best = &summary.best;
    crate::write_file(
        out.file("best.toml")?,
        hd2_io::device::hd2_device_toml("HD2 best design", &best.dimensions),
    )?;
    let feasible: Vec<&DesignScore> = scored.iter().filter(|s| s.feasible).collect();
    let points: Vec<(f64, f64)> = feasible
        .iter()
        .map(|s| (s.reachable_volume, s.well_conditioned_volume))
        .collect();
    let front: Vec<(f64, f64)> = report
        .front
        .iter()
        .map(|&i| {
            (
                scored[i].reachable_volume,
                scored[i].well_conditioned_volume,
            )
        })
        .collect();
    let mut front = front;
    front.sort_by(|a, b| a.0.total_cmp(&b.0)); // the front as a line, left to right
    let series = |name: String, pts: &[(f64, f64)], color, markers: bool| {
        Series::line(
            name,
            pts.iter().map(|p| p.0).collect(),
            pts.iter().map(|p| p.1).collect(),
            color,
        )
        .styled(if markers {
            Style::Markers
        } else {
            Style::Line {
                width: 2.5,
                dashed: false,
            }
        })
    };
    let d = &best.dimensions;
    let panel = Panel {
        title: "designs: well-conditioned vs reachable volume".into(),
        x_label: "reachable volume (m³)".into(),
        y_label: format!("condition < {} (m³)", args.threshold),
        log_y: false,
        equal_aspect: false,
        series: vec![
            series(
                designs(points.len(), "feasible designs"),
                &points,
                COLORS[0],
                true,
            ),
            series(
                format!("Pareto front ({})", designs(front.len(), "designs")),
                &front,
                COLORS[3],
                false,
            ),
            series(
                format!(
                    "best: L2 {:.3} L3 {:.3} L7 {:.3} s {:.3}",
                    d.l2, d.l3, d.l7, d.spacing
                ),
                &[(best.reachable_volume, best.well_conditioned_volume)],
                COLORS[1],
                true,
            ),
        ],
    };
    out.figure("tradeoff", &render("Design trade-off", &[panel]))?;
    crate::write_summary(&out.file("summary.json")?, &summary, args.json)?;
    if !(args.quiet || args.json) {
        println!(
            "{:>7} {:>7} {:>7} {:>8} {:>12} {:>12} {:>9}",
            "L2", "L3", "L7", "spacing", "reach m³", "well m³", "median κ"
        );
        for s in scored {
            let d = &s.dimensions;
            println!(
                "{:>7.3} {:>7.3} {:>7.3} {:>8.3} {:>12.5} {:>12.5} {:>9.2}",
                d.l2,
                d.l3,
                d.l7,
                d.spacing,
                s.reachable_volume,
                s.well_conditioned_volume,
                s.median_condition
            );
        }
        println!(
            "best (largest well-conditioned volume): L2 {} L3 {} L7 {} spacing {} → {}",
            d.l2,
            d.l3,
            d.l7,
            d.spacing,
            args.out.join("best.toml").display()
        );
        println!("{}", out.wrote_line());
    }
    Ok(0)
}

/// `n` and a plural noun phrase, singular for one ("1 feasible design", "3 designs").
fn designs(n: usize, plural: &str) -> String {
    if n == 1 {
        format!("1 {}", plural.strip_suffix('s').unwrap_or(plural))
    } else {
        format!("{n} {plural}")
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn counts_agree_with_their_noun() {
        assert_eq!(super::designs(1, "designs"), "1 design");
        assert_eq!(super::designs(1, "feasible designs"), "1 feasible design");
        assert_eq!(super::designs(0, "designs"), "0 designs");
        assert_eq!(super::designs(12, "designs"), "12 designs");
    }
}
