//! `hd2 workspace`: sweep handle poses, write the table (CSV, NPY), a Foxglove point cloud,
//! heat-map slices of the condition number and a summary.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use hd2_core::record::Record;
use hd2_core::workspace::{
    Directions, Grid, Keeping, OrientationPlan, PoseMeasures, SweepObserver, SweepPlan,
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
    /// Allow sweeps above 1e8 poses, and replace a previous run of another subcommand in --out
    /// (its files are removed; without this the run refuses, exit 2, and names them).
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
    /// Also map dynamics measures over the grid along --axis: "apparent-mass" (needs the arms'
    /// bodies), "force" (the force capability: needs a torque limit per motor) or both,
    /// comma-separated. Writes dynamics.csv/.npy/.json, heat-map slices and dynamics.mcap (a
    /// Foxglove point cloud of the measures).
    #[arg(long, value_name = "LIST")]
    measures: Option<String>,
    /// Motor torque limits for `--measures force`, one per motor in active order "t1,…" (N·m,
    /// or N); default: the motors' effort limits from the device file.
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    torque_limits: Option<String>,
}

/// `--measures`: which dynamics measures.
fn measures_arg(s: &str) -> anyhow::Result<hd2_core::workspace::DynamicsMeasures> {
    let mut m = hd2_core::workspace::DynamicsMeasures::default();
    for t in s.split(',').map(str::trim) {
        match t {
            "apparent-mass" => m.apparent_mass = true,
            "force" => m.force = true,
            other => {
                crate::bail_arg!("--measures: '{other}' is not a measure (apparent-mass, force)")
            }
        }
    }
    Ok(m)
}

/// The dynamics maps of `--measures`: the table, the summary, a heat map per measure and the
/// point cloud.
fn write_dynamics(
    dev: &hd2_core::device::DeviceModel,
    plan: &hd2_core::workspace::DynamicsPlan<'_>,
    report: &hd2_core::workspace::DynamicsReport,
    measures: hd2_core::workspace::DynamicsMeasures,
    out: &mut crate::outdir::OutDir,
) -> anyhow::Result<()> {
    let rows = &report.rows;
    hd2_io::table::write_records(
        &out.file("dynamics.csv")?,
        Some(&out.file("dynamics.npy")?),
        rows,
    )?;
    let grid = plan.grid();
    if measures.apparent_mass {
        let slices = xy_slices(grid, |i| rows[i].mass_max);
        out.figure(
            "apparent_mass_slices",
            &render_heatmaps(
                "Largest translational apparent mass at the handle (kg; grey: unreachable or undefined)",
                "kg (log)",
                &slices,
            ),
        )?;
    }
    if measures.force {
        let slices = xy_slices(grid, |i| rows[i].isotropic_force);
        out.figure(
            "force_capability_slices",
            &render_heatmaps(
                "Largest force rendered in every direction (N; grey: unreachable or undefined)",
                "N (log)",
                &slices,
            ),
        )?;
    }
    let cloud: Vec<[f64; 7]> = rows
        .iter()
        .filter(|r| r.reachable)
        .map(|r| {
            [
                r.point.x,
                r.point.y,
                r.point.z,
                r.mass_min,
                r.mass_max,
                r.isotropic_force,
                r.max_force,
            ]
        })
        .collect();
    hd2_io::mcap_log::write_point_cloud_fields(
        &out.file("dynamics.mcap")?,
        dev,
        &[
            "x",
            "y",
            "z",
            "apparent_mass_min",
            "apparent_mass_max",
            "isotropic_force",
            "max_force",
        ],
        &cloud,
    )?;
    crate::write_summary(&out.file("dynamics.json")?, &report.summary, false)?;
    Ok(())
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

/// x-y heat-map slices at [`Grid::slice_heights`]; `value(i)` is the value at grid point `i`.
pub(crate) fn xy_slices(grid: &Grid, value: impl Fn(usize) -> f64) -> Vec<Slice> {
    let [nx, ny, _] = grid.dims();
    grid.slice_heights()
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

/// `--axis x,y,z`: three finite numbers, not all zero (a direction; any length).
pub(crate) fn axis_arg(a: &str) -> anyhow::Result<Vector3<f64>> {
    let v = parse3(a, "--axis", 3)?;
    let axis = Vector3::new(v[0], v[1], v[2]);
    if axis.norm() == 0.0 {
        crate::bail_arg!("--axis: {a} has zero length and defines no direction");
    }
    Ok(axis)
}

/// The flags that set a workspace plan's arguments.
const FLAGS: [(&str, &str); 2] = [
    ("threshold", "--threshold"),
    ("axes", "--axis/--tilt/--directions"),
];

/// The size hint of a refused plan.
const SIZE_HINT: &str = "reduce --directions or coarsen --resolution, or pass --force";

/// What `hd2 workspace` does with each slab of the plan: the CSV and NPY rows and the progress
/// bar; it replays the NPY written so far for the core's exact medians.
struct Tables {
    csv: hd2_io::table::CsvStream,
    npy: hd2_io::table::NpyStream,
    bar: indicatif::ProgressBar,
    stop: &'static std::sync::atomic::AtomicBool,
}

impl SweepObserver for Tables {
    type Error = anyhow::Error;

    fn progress(&self, done: usize) {
        self.bar.set_position(done as u64);
    }

    fn stopped(&self) -> bool {
        self.stop.load(std::sync::atomic::Ordering::Relaxed)
    }

    fn poses(&mut self, poses: &[PoseMeasures]) -> anyhow::Result<()> {
        for p in poses {
            let r = p.row();
            self.csv.row(&r)?;
            self.npy.row(&r)?;
        }
        Ok(())
    }

    fn replays(&self) -> bool {
        true
    }

    fn replay(&mut self, visit: &mut dyn FnMut(&PoseMeasures)) -> anyhow::Result<()> {
        let mut bad = None;
        self.npy
            .for_each_row(&mut |r| match PoseMeasures::from_row(r) {
                Ok(p) => visit(&p),
                Err(e) => bad = Some(e),
            })?;
        bad.map_or(Ok(()), |e| Err(e.into()))
    }
}

pub fn run(args: WorkspaceArgs) -> anyhow::Result<u8> {
    let dev = crate::device::load(args.device.as_deref())?;
    let grid = grid_from(&dev, args.bounds.as_deref(), args.resolution, 0.16)?;
    let axis = match &args.axis {
        Some(a) => axis_arg(a)?,
        None => dev.home_axis()?.unwrap_or_else(Vector3::z),
    };
    // Said in the user's units (the core checks the cone again, in radians).
    if !(args.tilt.is_finite() && (0.0..=180.0).contains(&args.tilt)) {
        crate::bail_arg!(
            "--tilt must be in [0, 180] degrees, got {}",
            hd2_core::Num(args.tilt)
        );
    }
    if args.directions == 0 {
        crate::bail_arg!("--directions must be at least 1 (the number of handle axes in the cone)");
    }
    let cone = Directions::Cone {
        axis,
        tilt: args.tilt.to_radians(),
        count: if args.tilt > 0.0 { args.directions } else { 1 },
    };
    if let Some(p) = &args.point {
        if args.measures.is_some() {
            crate::bail_arg!("--measures maps a grid; it does not apply with --point");
        }
        let v = parse3(p, "--point", 3)?;
        return orientation(&dev, Vector3::new(v[0], v[1], v[2]), &cone, &args);
    }
    if args.torque_limits.is_some() && args.measures.is_none() {
        crate::bail_arg!("--torque-limits goes with --measures force");
    }
    let dynamics = match &args.measures {
        None => None,
        Some(m) => {
            let measures = measures_arg(m)?;
            let limits = args
                .torque_limits
                .as_deref()
                .map(|t| crate::analyze::parse_list(t, "--torque-limits"))
                .transpose()?;
            let plan = hd2_core::workspace::DynamicsPlan::new(
                &dev,
                grid,
                &axis,
                measures,
                limits.as_deref(),
            )
            .map_err(|e| {
                crate::plan_error(
                    e,
                    &[
                        ("measures", "--measures"),
                        ("limits", "--torque-limits"),
                        ("axes", "--axis"),
                    ],
                    SIZE_HINT,
                )
            })?;
            crate::check_budget(&plan.estimate(), args.max_memory, &args.out)?;
            Some((plan, measures))
        }
    };
    let plan = SweepPlan::new(&dev, grid, &cone, args.threshold, args.force)
        .map_err(|e| crate::plan_error(e, &FLAGS, SIZE_HINT))?
        .with_maps();
    crate::check_budget(
        &plan.estimate(Keeping::Streamed),
        args.max_memory,
        &args.out,
    )?;
    let mut out = crate::outdir::OutDir::open(&args.out, "workspace", args.force)?;
    let total = plan.poses();
    let bar = if args.quiet || args.json || !std::io::stderr().is_terminal() {
        indicatif::ProgressBar::hidden()
    } else {
        crate::progress_bar(total as u64, "workspace")
    };
    let mut tables = Tables {
        csv: hd2_io::table::CsvStream::create(&out.file("workspace.csv")?, &PoseMeasures::names())?,
        npy: hd2_io::table::NpyStream::create(
            &out.file("workspace.npy")?,
            total,
            PoseMeasures::COLUMNS.len(),
        )?,
        bar,
        stop: crate::stop_flag(),
    };
    let report = plan.run(&mut tables)?;
    tables.bar.finish_and_clear();
    let Some(report) = report else {
        drop(tables);
        eprintln!("hd2: interrupted; the sweep's tables were discarded (nothing written)");
        return Ok(130);
    };
    tables.csv.commit()?;
    tables.npy.commit()?;
    let maps = report.maps.expect("the plan was made with maps");
    hd2_io::mcap_log::write_point_cloud(&out.file("workspace.mcap")?, &dev, &maps.cloud)?;
    if maps.cloud_stride > 1 && !(args.quiet || args.json) {
        println!(
            "point cloud: every {}th pose's point ({} points; the tables hold all)",
            maps.cloud_stride,
            maps.cloud.len()
        );
    }
    // Heat maps: best condition over the directions (and over each cell's block of points),
    // x-y slices at up to four heights.
    let slices: Vec<Slice> = maps
        .slices
        .into_iter()
        .map(|c| Slice {
            title: format!("z = {:.3} m", c.z),
            nx: c.nx,
            ny: c.ny,
            x0: c.x0,
            y0: c.y0,
            step: c.step,
            values: c.values,
        })
        .collect();
    out.figure(
        "condition_slices",
        &render_heatmaps(
            "Condition number of the device Jacobian (grey: unreachable)",
            "condition (log)",
            &slices,
        ),
    )?;
    let s = &report.summary;
    crate::write_summary(&out.file("summary.json")?, s, args.json)?;
    let dynamics_summary = match &dynamics {
        None => None,
        Some((plan, measures)) => {
            let Some(d) = plan.run(crate::stop_flag()) else {
                eprintln!(
                    "hd2: interrupted during the dynamics maps; the workspace files are complete, the dynamics ones were not written"
                );
                return Ok(130);
            };
            write_dynamics(&dev, plan, &d, *measures, &mut out)?;
            Some(d.summary)
        }
    };
    if !(args.quiet || args.json) {
        println!(
            "poses {} ({} points × {} axes), reachable {}",
            s.poses,
            grid.len(),
            plan.directions().len(),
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
        if let Some(d) = &dynamics_summary {
            let show = |x: Option<f64>| x.map_or("—".to_string(), |v| format!("{v:.4}"));
            println!(
                "apparent mass (kg): smallest {} … largest {} (median of the largest {})",
                show(d.apparent_mass_min_kg.min),
                show(d.apparent_mass_max_kg.max),
                show(d.apparent_mass_max_kg.median)
            );
            println!(
                "isotropic force (N): min {} median {} max {}",
                show(d.isotropic_force_n.min),
                show(d.isotropic_force_n.median),
                show(d.isotropic_force_n.max)
            );
        }
        println!("{}", out.wrote_line());
    }
    Ok(0)
}

/// `--point`: the orientation workspace at one point.
fn orientation(
    dev: &hd2_core::device::DeviceModel,
    point: Vector3<f64>,
    cone: &Directions,
    args: &WorkspaceArgs,
) -> anyhow::Result<u8> {
    let plan = OrientationPlan::new(dev, point, cone, args.force)
        .map_err(|e| crate::plan_error(e, &[("point", "--point"), FLAGS[1]], SIZE_HINT))?;
    crate::check_budget(&plan.estimate(), args.max_memory, &args.out)?;
    let mut out = crate::outdir::OutDir::open(&args.out, "workspace", args.force)?;
    let Some((poses, summary)) = plan.run(crate::stop_flag()) else {
        eprintln!("hd2: interrupted; nothing written");
        return Ok(130);
    };
    hd2_io::table::write_records(
        &out.file("orientation.csv")?,
        Some(&out.file("orientation.npy")?),
        &poses,
    )?;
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
