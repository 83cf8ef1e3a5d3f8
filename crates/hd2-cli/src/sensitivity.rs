//! `hd2 sensitivity`: design sensitivities at one configuration (handle twist and device
//! measures per geometric parameter, the first-order tolerance bound and its main
//! contributors), or with `--workspace` the tolerance bound over a grid of handle points.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use hd2_core::device::{DeviceModel, SensitivityReport, ToleranceSpec, is_length_parameter};
use hd2_core::workspace::{Directions, TolerancePlan};
use nalgebra::Vector3;

use crate::plot::render_heatmaps;
use crate::workspace::{grid_from, parse3, xy_slices};

#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("config").args(["joints", "active", "point"])))]
pub struct SensitivityArgs {
    /// Device file (TOML); default: the built-in HD² preset.
    #[arg(long, value_name = "FILE")]
    device: Option<PathBuf>,
    /// Every joint, arm by arm: "qA1,...;qB1,..." (rad). Default: the home configuration.
    #[arg(long, value_name = "Q", allow_hyphen_values = true)]
    joints: Option<String>,
    /// The active joints in active order: the device is assembled from them.
    #[arg(long, value_name = "Q", allow_hyphen_values = true)]
    active: Option<String>,
    /// Handle point "x,y,z" (m): the configuration by inverse kinematics (with --axis).
    #[arg(long, allow_hyphen_values = true)]
    point: Option<String>,
    /// Handle axis "ax,ay,az" for --point and --workspace; default: the home handle axis.
    #[arg(long, allow_hyphen_values = true)]
    axis: Option<String>,
    /// Default tolerance of lengths (a, d, base x/y/z), metres.
    #[arg(long, default_value_t = 1e-4, allow_negative_numbers = true)]
    tol_length: f64,
    /// Default tolerance of angles (α, θ, base rotations), radians.
    #[arg(long, default_value_t = 1e-3, allow_negative_numbers = true)]
    tol_angle: f64,
    /// Override "NAME=VALUE" (NAME may use `*`, e.g. "A.row1.*=5e-5"); repeatable.
    #[arg(long = "tol", value_name = "NAME=VALUE", allow_hyphen_values = true)]
    tol: Vec<String>,
    /// The tolerance bound over a workspace grid instead of one configuration.
    #[arg(long)]
    workspace: bool,
    /// Grid box for --workspace, "xmin,ymin,zmin,xmax,ymax,zmax" (m); default ±0.12 m around home.
    #[arg(long, allow_hyphen_values = true)]
    bounds: Option<String>,
    /// Grid spacing for --workspace (m).
    #[arg(long, default_value_t = 0.03, allow_negative_numbers = true)]
    resolution: f64,
    /// Memory (GiB) the --workspace sweep may take; default: 80 % of what this machine has
    /// available.
    #[arg(long, value_name = "GIB", allow_negative_numbers = true)]
    max_memory: Option<f64>,
    /// Rows printed, largest position contribution first.
    #[arg(long, default_value_t = 10)]
    top: usize,
    /// Output folder.
    #[arg(long, default_value = "out/sensitivity", value_name = "DIR")]
    out: PathBuf,
    /// Replace a previous run of another subcommand in --out (its files are removed; without
    /// this the run refuses, exit 2, and names them).
    #[arg(long)]
    force: bool,
    /// Print nothing.
    #[arg(long)]
    quiet: bool,
    /// Print the summary record (the `summary.json` written) on stdout instead of the table.
    #[arg(long)]
    json: bool,
}

/// One `--tol NAME=VALUE` override (the name may be a `*` pattern; checked by the core).
pub fn parse_tol(t: &str) -> anyhow::Result<(String, f64)> {
    let (name, value) = t
        .split_once('=')
        .with_context(|| format!("--tol '{t}': expected NAME=VALUE"))?;
    let v: f64 = value
        .trim()
        .parse()
        .with_context(|| format!("--tol '{t}': '{value}' is not a number"))?;
    Ok((name.trim().to_string(), v))
}

fn spec(args: &SensitivityArgs) -> anyhow::Result<ToleranceSpec> {
    let mut overrides = Vec::new();
    for t in &args.tol {
        overrides.push(parse_tol(t)?);
    }
    Ok(ToleranceSpec {
        length: args.tol_length,
        angle: args.tol_angle,
        overrides,
    })
}

fn axis_of(dev: &DeviceModel, axis: Option<&str>) -> anyhow::Result<Vector3<f64>> {
    Ok(match axis {
        Some(a) => crate::workspace::axis_arg(a)?,
        None => dev.home_axis()?.unwrap_or_else(Vector3::z),
    })
}

pub fn run(args: SensitivityArgs) -> anyhow::Result<u8> {
    let dev = crate::device::load(args.device.as_deref())?;
    let names = dev.parameter_names();
    let tol = spec(&args)?
        .resolve(&names)
        .map_err(|e| crate::bad_argument(format!("tolerances: {e}")))?;
    if args.top == 0 {
        crate::bail_arg!("--top must be at least 1");
    }
    if args.workspace {
        return over_workspace(&dev, &args, &tol);
    }
    // Everything is validated and computed before `--out` is touched: a bad argument leaves
    // the previous run's files as they were.
    let q = if let Some(p) = &args.point {
        let v = parse3(p, "--point", 3)?;
        let axis = axis_of(&dev, args.axis.as_deref())?;
        dev.inverse(&Vector3::new(v[0], v[1], v[2]), &axis, 0.0, dev.home())
            .context("--point: inverse kinematics")?
            .q
    } else {
        crate::analyze::configuration(&dev, args.joints.as_deref(), args.active.as_deref())?
    };
    let closure = dev.analyze(&q)?.closure_residual;
    if closure > hd2_core::device::CLOSURE_TOLERANCE {
        crate::bail_arg!(
            "the loop is not closed at this configuration (residual {closure:.3e}): give --active or --point, or a closed --joints"
        );
    }
    let s = dev.sensitivity(&q)?;
    let ms = dev
        .measure_sensitivity(&q, 1e-5)
        .context("derivatives of the device measures")?;
    let report = SensitivityReport::new(&dev, &q, &s, &ms, &tol, args.top)?;
    let contributions = s.contributions(&tol)?;
    // The table: one row per parameter.
    let mut csv = String::from(
        "parameter,unit,wx,wy,wz,vx,vy,vz,d_sigma_min,d_condition,tolerance,position_contribution,orientation_contribution\n",
    );
    for (c, n) in names.iter().enumerate() {
        let m = s.matrix.column(c);
        let (pc, oc) = contributions[c];
        let unit = if is_length_parameter(n) { "m" } else { "rad" };
        let opt = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:?}"));
        csv.push_str(&format!(
            "{n},{unit},{:?},{:?},{:?},{:?},{:?},{:?},{},{},{:?},{pc:?},{oc:?}\n",
            m[0],
            m[1],
            m[2],
            m[3],
            m[4],
            m[5],
            opt(ms.d_sigma_min[c]),
            opt(ms.d_condition[c]),
            tol[c]
        ));
    }
    let mut out = crate::outdir::OutDir::open(&args.out, "sensitivity", args.force)?;
    hd2_io::table::atomic_write(&out.file("sensitivity.csv")?, csv.as_bytes())?;
    crate::write_summary(&out.file("summary.json")?, &report, args.json)?;
    if !(args.quiet || args.json) {
        let r = &report;
        println!(
            "device {}: σ_min {:.4}, condition {:.3}; {} parameters",
            r.device, r.sigma_min, r.condition, r.parameters
        );
        println!(
            "first-order tolerance bound: handle point {:.3} mm, orientation {:.3} mrad",
            r.position_bound_m * 1e3,
            r.orientation_bound_rad * 1e3
        );
        println!(
            "{:<16} {:>10} {:>11} {:>11} {:>12} {:>12}",
            "parameter", "tolerance", "Δp (mm)", "Δθ (mrad)", "∂σ_min/∂p", "∂κ/∂p"
        );
        // Each derivative column for people: five digits, the noise of a zero derivative
        // (below 1e-9 of the column's largest: finite differences) as 0; the CSV keeps every
        // digit.
        let column = |f: &dyn Fn(&hd2_core::device::ToleranceContribution) -> Option<f64>| {
            let v: Vec<f64> = r.top_contributors.iter().filter_map(f).collect();
            let mut shown = crate::numfmt::human_all_above(&v, 5, 1e-9).into_iter();
            r.top_contributors
                .iter()
                .map(|t| match f(t) {
                    Some(_) => shown.next().unwrap_or_default(),
                    None => "structural".into(),
                })
                .collect::<Vec<String>>()
        };
        let (ds, dk) = (column(&|t| t.d_sigma_min), column(&|t| t.d_condition));
        for (i, t) in r.top_contributors.iter().enumerate() {
            println!(
                "{:<16} {:>10} {:>11.4} {:>11.4} {:>12} {:>12}",
                t.parameter,
                crate::numfmt::human(t.tolerance, 3),
                t.position_m * 1e3,
                t.orientation_rad * 1e3,
                ds[i],
                dk[i]
            );
        }
        if !r.structural_parameters.is_empty() {
            println!(
                "structural (a change makes another mechanism; no measure derivative): {}",
                r.structural_parameters.join(", ")
            );
        }
        println!("{}", out.wrote_line());
    }
    Ok(0)
}

/// `--workspace`: the bound at every grid point (one handle axis).
fn over_workspace(dev: &DeviceModel, args: &SensitivityArgs, tol: &[f64]) -> anyhow::Result<u8> {
    let grid = grid_from(dev, args.bounds.as_deref(), args.resolution, 0.12)?;
    let axis = axis_of(dev, args.axis.as_deref())?;
    let plan = TolerancePlan::new(dev, grid, &Directions::Axes(vec![axis]), tol).map_err(|e| {
        crate::plan_error(
            e,
            &[("tolerances", "tolerances"), ("axes", "--axis")],
            "coarsen --resolution or shrink --bounds",
        )
    })?;
    crate::check_budget(&plan.estimate(), args.max_memory, &args.out)?;
    let mut dir = crate::outdir::OutDir::open(&args.out, "sensitivity", args.force)?;
    let Some(report) = plan.run(crate::stop_flag()) else {
        eprintln!("hd2: interrupted; nothing written");
        return Ok(130);
    };
    let (grid, out, summary) = (plan.grid(), &report.bounds, &report.summary);
    let wall = summary.wall_time_s;
    hd2_io::table::write_records(
        &dir.file("tolerance.csv")?,
        Some(&dir.file("tolerance.npy")?),
        out,
    )?;
    let slices = xy_slices(grid, |i| out[i].position * 1e3);
    dir.figure(
        "tolerance_slices",
        &render_heatmaps(
            "First-order worst-case handle position error (mm) for the given tolerances (grey: unreachable)",
            "mm (log)",
            &slices,
        ),
    )?;
    crate::write_summary(&dir.file("summary.json")?, summary, args.json)?;
    if !(args.quiet || args.json) {
        let mm = |x: Option<f64>| x.map_or("-".into(), |v| format!("{:.3}", v * 1e3));
        println!(
            "tolerance bound over {} points ({} reachable), {:.2} s",
            out.len(),
            summary.reachable,
            wall
        );
        println!(
            "handle point error (mm): min {} median {} max {}",
            mm(summary.position_bound_m.min),
            mm(summary.position_bound_m.median),
            mm(summary.position_bound_m.max)
        );
        println!(
            "orientation error (mrad): min {} median {} max {}",
            mm(summary.orientation_bound_rad.min),
            mm(summary.orientation_bound_rad.median),
            mm(summary.orientation_bound_rad.max)
        );
        println!("{}", dir.wrote_line());
    }
    Ok(0)
}
