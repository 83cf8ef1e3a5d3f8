//! `hd2 workspace`: sweep handle poses, write the table (CSV, NPY), a Foxglove point cloud,
//! heat-map slices of the condition number and a summary.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use hd2_core::workspace::{
    COLUMNS, Grid, MAX_POSES, OrientationSummary, PoseMeasures, check_threshold, class_code,
    cone_directions, run_sweep,
};
use nalgebra::Vector3;

use crate::plot::{Slice, render_heatmaps};

#[derive(Debug, Args)]
pub struct WorkspaceArgs {
    /// Device file (TOML); default: the built-in HD² preset.
    #[arg(long, value_name = "FILE")]
    device: Option<PathBuf>,
    /// Box "xmin,ymin,zmin,xmax,ymax,zmax" (m); default: ±0.16 m around the home handle point.
    #[arg(long, allow_hyphen_values = true)]
    bounds: Option<String>,
    /// Grid spacing (m).
    #[arg(long, default_value_t = 0.02, allow_negative_numbers = true)]
    resolution: f64,
    /// Handle axis "ax,ay,az"; default: the home handle axis.
    #[arg(long, allow_hyphen_values = true)]
    axis: Option<String>,
    /// Cone half-angle (degrees) of handle axes around --axis.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    tilt: f64,
    /// Number of axes in the cone (with --tilt > 0).
    #[arg(long, default_value_t = 1)]
    directions: usize,
    /// Condition number below which a pose counts as well conditioned.
    #[arg(long, default_value_t = 20.0)]
    threshold: f64,
    /// Output folder.
    #[arg(long, default_value = "out/workspace", value_name = "DIR")]
    out: PathBuf,
    /// Orientation workspace at this point "x,y,z" (m) instead of a grid: which axes of the
    /// cone (--tilt, --directions) are reachable there.
    #[arg(long, allow_hyphen_values = true)]
    point: Option<String>,
    /// Allow sweeps above 1e8 poses.
    #[arg(long)]
    force: bool,
    /// Memory (GiB) the sweep may take; default: 80 % of what this machine has available.
    #[arg(long, value_name = "GIB", allow_negative_numbers = true)]
    max_memory: Option<f64>,
    /// No progress bar and no table.
    #[arg(long)]
    quiet: bool,
    /// Print the summary record (the `summary.json` written) on stdout instead of the table.
    #[arg(long)]
    json: bool,
}

/// Exactly `n` comma-separated numbers (`--point`, `--axis`, `--lo`, …), `what` naming the flag.
pub fn parse3(s: &str, what: &str, n: usize) -> anyhow::Result<Vec<f64>> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .map_err(|_| crate::bad_argument(format!("{what}: '{t}' is not a number")))
        })
        .collect::<anyhow::Result<_>>()?;
    if v.len() != n {
        crate::bail_arg!(
            "{what}: expected {n} comma-separated numbers, got {}",
            v.len()
        );
    }
    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
        crate::bail_arg!("{what}: {x} is not a finite number");
    }
    Ok(v)
}

/// x-y heat-map slices at up to four heights; `value(i)` is the value at grid point `i`.
pub(crate) fn xy_slices(grid: &Grid, value: impl Fn(usize) -> f64) -> Vec<Slice> {
    let [nx, ny, nz] = grid.dims();
    let picks: Vec<usize> = if nz <= 4 {
        (0..nz).collect()
    } else {
        (0..4).map(|k| k * (nz - 1) / 3).collect()
    };
    picks
        .iter()
        .map(|&iz| Slice {
            title: format!("z = {:.3} m", grid.min.z + iz as f64 * grid.resolution),
            nx,
            ny,
            x0: grid.min.x,
            y0: grid.min.y,
            step: grid.resolution,
            values: (0..ny * nx).map(|k| value(iz * nx * ny + k)).collect(),
        })
        .collect()
}

/// The grid from `--bounds` (default: ±`half` m around the home handle point) and
/// `--resolution`.
pub(crate) fn grid_from(
    dev: &hd2_core::device::DeviceModel,
    bounds: Option<&str>,
    resolution: f64,
    half: f64,
) -> anyhow::Result<Grid> {
    let (lo, hi) = match bounds {
        Some(b) => {
            let v = parse3(b, "--bounds", 6)?;
            (
                Vector3::new(v[0], v[1], v[2]),
                Vector3::new(v[3], v[4], v[5]),
            )
        }
        None => {
            let c = *dev
                .home_handle()?
                .context(
                    "--bounds: the device has no home configuration to centre the default box on",
                )?
                .translation();
            (c - Vector3::repeat(half), c + Vector3::repeat(half))
        }
    };
    Grid::new(lo, hi, resolution)
        .map_err(|e| crate::bad_argument(format!("--bounds/--resolution: {e}")))
}

fn row(p: &PoseMeasures) -> Vec<f64> {
    p.row().to_vec()
}

pub fn run(args: WorkspaceArgs) -> anyhow::Result<u8> {
    let dev = crate::device::load(args.device.as_deref())?;
    let grid = grid_from(&dev, args.bounds.as_deref(), args.resolution, 0.16)?;
    let axis = match &args.axis {
        Some(a) => {
            let v = parse3(a, "--axis", 3)?;
            Vector3::new(v[0], v[1], v[2])
        }
        None => dev.home_axis()?.unwrap_or_else(Vector3::z),
    };
    check_threshold(args.threshold).context("--threshold")?;
    let dirs = cone_directions(
        &axis,
        args.tilt.to_radians(),
        if args.tilt > 0.0 { args.directions } else { 1 },
    )
    .context("--axis/--tilt/--directions")?;
    if let Some(p) = &args.point {
        let v = parse3(p, "--point", 3)?;
        let mut out = crate::outdir::OutDir::open(&args.out)?;
        return orientation(
            &dev,
            Vector3::new(v[0], v[1], v[2]),
            &axis,
            &dirs,
            &args,
            &mut out,
        );
    }
    let total = grid.len().saturating_mul(dirs.len());
    if total > MAX_POSES && !args.force {
        crate::bail_arg!(
            "the sweep has {total} poses (> {MAX_POSES}); coarsen --resolution or pass --force"
        );
    }
    // Per pose: its measures, its table row (CSV and NPY are built from it) and a cloud point,
    // × 1.25 for the rest (measured: ~500 B a pose; 28 MB at the default 4 913 poses, 45 MB at
    // 10×, 235 MB at 100×).
    let per_pose = (std::mem::size_of::<PoseMeasures>() + 8 * (2 * COLUMNS.len() + 6)) * 5 / 4;
    if let Err(e) = hd2_io::memory::check(
        "the sweep's poses (poses × bytes per pose)",
        total as u128,
        per_pose as u128,
        hd2_io::memory::limit_from_gib(args.max_memory).map_err(crate::bad_argument)?,
    ) {
        crate::bail_arg!("{e}");
    }
    let mut out = crate::outdir::OutDir::open(&args.out)?;
    let bar = if args.quiet || args.json || !std::io::stderr().is_terminal() {
        indicatif::ProgressBar::hidden()
    } else {
        crate::progress_bar(total as u64, "workspace")
    };
    let (poses, summary) = run_sweep(&dev, &grid, &dirs, args.threshold, args.force, &|n| {
        bar.set_position(n as u64)
    })
    .context("--threshold")?;
    bar.finish_and_clear();
    // Table.
    let rows: Vec<Vec<f64>> = poses.iter().map(row).collect();
    hd2_io::table::write_csv(&out.file("workspace.csv")?, &COLUMNS, &rows)?;
    hd2_io::table::write_npy(&out.file("workspace.npy")?, &rows, COLUMNS.len())?;
    // Point cloud of reachable poses.
    let cloud: Vec<[f64; 6]> = poses
        .iter()
        .filter(|p| p.reachable)
        .map(|p| {
            [
                p.point.x,
                p.point.y,
                p.point.z,
                p.condition,
                p.sigma_min,
                class_code(p.class),
            ]
        })
        .collect();
    hd2_io::mcap_log::write_point_cloud(&out.file("workspace.mcap")?, &dev, &cloud)?;
    // Heat maps: best condition over the directions, x-y slices at up to four heights.

    let nd = dirs.len();
    let slices = xy_slices(&grid, |i| {
        poses[i * nd..(i + 1) * nd]
            .iter()
            .filter(|p| p.reachable)
            .map(|p| p.condition)
            .fold(f64::NAN, f64::min)
    });
    out.figure(
        "condition_slices",
        &render_heatmaps(
            "Condition number of the device Jacobian (grey: unreachable)",
            "condition (log)",
            &slices,
        ),
    )?;
    let s = &summary;
    crate::write_summary(&out.file("summary.json")?, s, args.json)?;
    if !(args.quiet || args.json) {
        println!(
            "poses {} ({} points × {} axes), reachable {}",
            s.poses,
            grid.len(),
            nd,
            s.reachable_poses
        );
        println!(
            "reachable volume {:.6} m³, dexterous {:.6} m³, condition < {} {:.6} m³",
            s.reachable_volume, s.dexterous_volume, s.threshold, s.well_conditioned_volume
        );
        println!(
            "σ_min min {:.4} median {:.4}; condition min {:.3} median {:.3}",
            s.min_sigma_min, s.median_sigma_min, s.min_condition, s.median_condition
        );
        println!(
            "classes: regular {}, serial {}, parallel {}, idle {}",
            s.class_counts[0], s.class_counts[1], s.class_counts[2], s.class_counts[3]
        );
        println!("{:.3} s, {:.0} poses/s", s.wall_time_s, s.poses_per_second);
        println!("{}", out.wrote_line());
    }
    Ok(0)
}

/// `--point`: the orientation workspace at one point.
fn orientation(
    dev: &hd2_core::device::DeviceModel,
    point: Vector3<f64>,
    axis: &Vector3<f64>,
    dirs: &[Vector3<f64>],
    args: &WorkspaceArgs,
    out: &mut crate::outdir::OutDir,
) -> anyhow::Result<u8> {
    let poses = hd2_core::workspace::orientation_sweep(dev, &point, dirs);
    let rows: Vec<Vec<f64>> = poses.iter().map(row).collect();
    hd2_io::table::write_csv(&out.file("orientation.csv")?, &COLUMNS, &rows)?;
    hd2_io::table::write_npy(&out.file("orientation.npy")?, &rows, COLUMNS.len())?;
    let summary = OrientationSummary::new(&point, axis, &poses);
    crate::write_summary(&out.file("orientation.json")?, &summary, args.json)?;
    if !(args.quiet || args.json) {
        println!(
            "orientation workspace at {:?}: {} of {} axes reachable; largest reachable tilt {:.1}°",
            point.as_slice(),
            summary.reachable,
            summary.directions,
            summary.max_reachable_tilt_deg
        );
    }
    Ok(0)
}
