//! `hd2 servo`: the haptic servo loop at a fixed rate against a simulated device
//! (`hd2_core::haptic::run_servo`), with its timing report, MCAP log and latency figure.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use hd2_core::haptic::{HapticScene, ServoLoopOptions, ServoRun, Wait, run_servo_with};
use hd2_core::track::StepRecord;
use hd2_io::mcap_log::{Level, TrackLog};
use nalgebra::Vector3;
use serde_json::json;

use crate::outdir::OutDir;
use crate::plot::{COLORS, Panel, Series, Style, render};
use std::io::IsTerminal;

#[derive(Debug, Args)]
pub struct ServoArgs {
    /// Device file (TOML); default: the built-in HD² preset.
    #[arg(long, value_name = "FILE")]
    device: Option<PathBuf>,
    /// The simulated device's handle path: "paper", "circle", "hold", or a CSV file
    /// (t,x,y,z[,ax,ay,az]: the first row's axis sets the handle axis, later rows' are not used);
    /// it repeats over the run. Default: the device file's
    /// `track.trajectory`, else paper.
    #[arg(long, value_name = "PATH")]
    trajectory: Option<String>,
    /// Path scale, metres per paper unit (the circle's radius); default: the device file's
    /// `track.scale`, else 0.05.
    #[arg(long, allow_negative_numbers = true)]
    scale: Option<f64>,
    /// Cycle rate (Hz).
    #[arg(long, default_value_t = 1000.0, allow_negative_numbers = true)]
    rate: f64,
    /// Run length (s).
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    duration: f64,
    /// How to wait for each deadline: spin (busy-wait: least jitter, one core used), hybrid
    /// (sleep, then spin the last 200 µs) or sleep.
    #[arg(long, default_value_t = Wait::Spin)]
    wait: Wait,
    /// Run the cycles back to back and report the highest sustainable rate.
    #[arg(long)]
    unthrottled: bool,
    /// The wall: a horizontal plane this far along z from the path's centre (m; the handle
    /// is pushed up out of it).
    #[arg(long, default_value_t = -0.025, allow_negative_numbers = true)]
    wall_offset: f64,
    /// Wall stiffness (N/m).
    #[arg(long, default_value_t = 2000.0, allow_negative_numbers = true)]
    wall_stiffness: f64,
    /// Stiffness of the spring to the path's centre (N/m).
    #[arg(long, default_value_t = 50.0, allow_negative_numbers = true)]
    spring_stiffness: f64,
    /// Internal squeeze along the handle added to every cycle's torques (N).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    squeeze: f64,
    /// Output folder.
    #[arg(long, default_value = "out/servo", value_name = "DIR")]
    out: PathBuf,
    /// Replace a previous run of another subcommand in --out (its files are removed; without
    /// this the run refuses, exit 2, and names them).
    #[arg(long)]
    force: bool,
    /// Serve the running loop live over the Foxglove WebSocket protocol on ADDR (default
    /// 127.0.0.1:8765; port 0 picks a free one): `/tf`, `/scene` and `/joints` at 30 Hz,
    /// sent by threads of their own, so the loop never waits for a viewer.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::live::DEFAULT_ADDR)]
    live: Option<String>,
    /// Also write the run as a ROS 2 bag file (`servo_ros2.mcap`: CDR `/tf`, `/joint_states`,
    /// `/robot_description`), for `ros2 bag play` and RViz.
    #[arg(long)]
    ros2: bool,
    /// No table.
    #[arg(long)]
    quiet: bool,
    /// Print the summary record (the `summary.json` written) on stdout instead of the table.
    #[arg(long)]
    json: bool,
}

/// The JSON schema of `/servo`: one message per cycle.
fn servo_schema() -> serde_json::Value {
    let n = json!({"type": "number"});
    let v3 = json!({"type": "object", "properties": {"x": n, "y": n, "z": n}});
    json!({"type": "object", "title": "hd2.ServoCycle",
        "description": "Per-cycle timing of the haptic servo loop (µs), the rendered force (N) and the motor torques (N·m).",
        "properties": {
            "compute_us": n, "lateness_us": n, "missed": {"type": "boolean"},
            "iterations": {"type": "integer"}, "in_contact": {"type": "boolean"},
            "force": v3, "torques": {"type": "array", "items": n}}})
}

/// Writes the run as MCAP: the mechanism on `/tf` and the handle (as `hd2 track`, from the
/// logged joint vectors), the simulated device's point as `/handle/desired`, and `/servo`.
fn write_mcap(
    (path, ros2): (&std::path::Path, Option<&std::path::Path>),
    dev: &hd2_core::device::DeviceModel,
    run: &ServoRun,
    desired_path: &[Vector3<f64>],
) -> anyhow::Result<()> {
    let mut meta = std::collections::BTreeMap::new();
    meta.insert("rate_hz".into(), run.report.options.rate_hz.to_string());
    meta.insert("wait".into(), run.report.options.wait.to_string());
    let mut log = TrackLog::create(path, dev, meta, 250)?;
    if let Some(p) = ros2 {
        log.add_ros2(p, dev)?;
    }
    log.add_json_topic("/servo", "hd2.ServoCycle", &servo_schema())?;
    log.write_scene(dev, 0.0, desired_path)?;
    let (nq, na) = (dev.joint_count(), dev.active_joints().len());
    // Every cycle on /servo; the mechanism at most at 250 Hz (what a 3D panel can show).
    let every = (run.report.options.rate_hz / 250.0).ceil().max(1.0) as usize;
    for (i, c) in run.cycles.iter().enumerate() {
        let tau = &run.torques[i * na..(i + 1) * na];
        log.write_json(
            "/servo",
            c.t,
            &json!({
                "compute_us": c.compute_ns as f64 / 1e3,
                "lateness_us": c.lateness_ns as f64 / 1e3,
                "missed": c.missed,
                "iterations": c.iterations,
                "in_contact": c.in_contact,
                "force": {"x": c.force.x, "y": c.force.y, "z": c.force.z},
                "torques": tau,
            }),
        )?;
        if i % every == 0 || i + 1 == run.cycles.len() {
            let rec = StepRecord {
                index: i,
                t: c.t,
                x: c.x,
                x_desired: c.x_device,
                axis: Vector3::z(),
                tracking_error: (c.x - c.x_device).norm(),
                closure_error_midpoint: f64::NAN,
                closure_error_axis_angle: f64::NAN,
                closure_error_attachment: f64::NAN,
                sigma_min: f64::NAN,
                sigma_max: f64::NAN,
                condition: f64::NAN,
            };
            log.write_step(dev, &rec, &run.q[i * nq..(i + 1) * nq])?;
        }
    }
    if run.report.interrupted {
        let t = run.cycles.last().map_or(0.0, |c| c.t);
        log.write_log(t, Level::Warning, "interrupted by the user")?;
    }
    log.finish()?;
    Ok(())
}

/// The latency figure: a histogram of the compute per cycle (log counts) and the compute and
/// start lateness over time.
fn latency_figure(run: &ServoRun) -> crate::plot::Figure {
    let us: Vec<f64> = run
        .cycles
        .iter()
        .map(|c| c.compute_ns as f64 / 1e3)
        .collect();
    // Bins up to three times the p99 (a rare slow cycle would squash the rest); the cycles
    // beyond are counted in the legend.
    let s = &run.report;
    let hi = (3.0 * s.compute_us.p99).min(s.compute_us.max).max(1e-3);
    let bins = 60usize;
    let width = hi / bins as f64;
    let mut counts = vec![0usize; bins];
    let mut beyond = 0usize;
    for &u in &us {
        if u > hi {
            beyond += 1;
        } else {
            counts[((u / width) as usize).min(bins - 1)] += 1;
        }
    }
    // A step outline of the histogram (empty bins at 0: on the log axis's bottom edge, a
    // decade below a count of one).
    let (mut hx, mut hy) = (Vec::new(), Vec::new());
    for (b, &n) in counts.iter().enumerate() {
        let y = n as f64;
        hx.extend([b as f64 * width, (b + 1) as f64 * width]);
        hy.extend([y, y]);
    }
    let t: Vec<f64> = run.cycles.iter().map(|c| c.t).collect();
    let late: Vec<f64> = run
        .cycles
        .iter()
        .map(|c| (c.lateness_ns as f64 / 1e3).max(1e-3))
        .collect();
    let panels = [
        Panel {
            title: "compute per cycle".into(),
            x_label: "compute (µs)".into(),
            y_label: "cycles".into(),
            log_y: true,
            equal_aspect: false,
            series: vec![
                Series::line(
                    format!(
                        "p50 {:.2}, p99 {:.2}, max {:.1} µs ({beyond} cycles > {hi:.1} µs)",
                        s.compute_us.p50, s.compute_us.p99, s.compute_us.max
                    ),
                    hx,
                    hy,
                    COLORS[0],
                )
                .styled(Style::Line {
                    width: 2.0,
                    dashed: false,
                }),
            ],
        },
        Panel {
            title: "per cycle over time".into(),
            x_label: "t (s)".into(),
            y_label: "µs".into(),
            log_y: true,
            equal_aspect: false,
            series: vec![
                Series::line(
                    "compute",
                    t.clone(),
                    us.iter().map(|u| u.max(1e-3)).collect(),
                    COLORS[1],
                )
                .styled(Style::Markers),
                Series::line(
                    format!("start lateness (p99 {:.1} µs)", s.lateness_us.p99),
                    t,
                    late,
                    COLORS[2],
                )
                .styled(Style::Markers),
            ],
        },
    ];
    render(
        &format!(
            "hd2 servo: {} at {:.0} Hz ({}), {} deadline misses",
            s.device,
            s.options.rate_hz,
            if s.options.unthrottled {
                "unthrottled".to_string()
            } else {
                s.options.wait.to_string()
            },
            s.deadline_misses
        ),
        &panels,
    )
}

pub fn run(args: ServoArgs) -> anyhow::Result<u8> {
    let dev = crate::device::load(args.device.as_deref())?;
    use hd2_core::haptic::{MAX_RATE_HZ, MIN_RATE_HZ};
    if !(args.rate.is_finite() && (MIN_RATE_HZ..=MAX_RATE_HZ).contains(&args.rate)) {
        crate::bail_arg!(
            "--rate must be in [{MIN_RATE_HZ:e}, {MAX_RATE_HZ:e}] Hz, got {:e}",
            args.rate
        );
    }
    if !(args.duration.is_finite() && args.duration > 0.0) {
        crate::bail_arg!(
            "--duration must be a positive number of seconds, got {:?}",
            args.duration
        );
    }
    if args.duration * args.rate > 1e7 {
        crate::bail_arg!(
            "{:.3e} cycles: at most 1e7 (shorten --duration)",
            args.duration * args.rate
        );
    }
    let trajectory =
        crate::track::trajectory_arg(&dev, args.trajectory.as_deref(), args.scale, None)?;
    let centre = *dev
        .home_handle()?
        .context("the device has no home configuration to centre the scene on")?
        .translation();
    if !(args.wall_offset.is_finite() && args.wall_offset.abs() <= 1e3) {
        crate::bail_arg!(
            "--wall-offset must be a distance in [-1e3, 1e3] m from the path's centre, got {:e}",
            args.wall_offset
        );
    }
    let scene = HapticScene {
        wall_point: centre + Vector3::new(0.0, 0.0, args.wall_offset),
        wall_normal: Vector3::z(),
        wall_stiffness: args.wall_stiffness,
        spring_anchor: centre,
        spring_stiffness: args.spring_stiffness,
    }
    .validated()
    .map_err(|e| {
        crate::bad_argument(format!(
            "--wall-offset / --wall-stiffness / --spring-stiffness: {e}"
        ))
    })?;
    let options = ServoLoopOptions {
        rate_hz: args.rate,
        duration: args.duration,
        wait: args.wait,
        unthrottled: args.unthrottled,
        squeeze: args.squeeze,
    };
    let mut out = OutDir::open(&args.out, "servo", args.force)?;
    let stop = crate::stop_flag();
    // The bar is drawn by a thread of its own from a counter the loop stores into (one
    // relaxed store a cycle), so drawing never delays a cycle.
    let cycles = (args.duration * args.rate).round().max(1.0);
    let bar = if args.quiet || args.json || !std::io::stderr().is_terminal() {
        indicatif::ProgressBar::hidden()
    } else {
        crate::progress_bar(cycles as u64, "servo")
    };
    let live = args
        .live
        .as_deref()
        .map(crate::live::Live::start)
        .transpose()?;
    let path = crate::track::desired_path(&trajectory);
    let monitor = hd2_core::haptic::ServoMonitor::new(dev.joint_count());
    let finished = std::sync::atomic::AtomicBool::new(false);
    let run = std::thread::scope(|scope| {
        scope.spawn(|| {
            while !finished.load(std::sync::atomic::Ordering::Relaxed) {
                let done = monitor.cycles.load(std::sync::atomic::Ordering::Relaxed);
                bar.set_position(done as u64);
                std::thread::sleep(std::time::Duration::from_millis(100));
            }
        });
        if let Some(live) = &live {
            scope.spawn(|| live.stream(&dev, &path, &|| monitor.latest(), &finished));
        }
        let run = run_servo_with(&dev, &trajectory, scene, options, stop, Some(&monitor));
        finished.store(true, std::sync::atomic::Ordering::Relaxed);
        run
    });
    let clients = live.as_ref().map(crate::live::Live::clients);
    if let Some(live) = live {
        live.stop();
    }
    let run = run?;
    if let Some(n) = clients {
        eprintln!("hd2: live view closed ({n} client(s) connected at the end)");
    }
    bar.finish_and_clear();
    crate::write_summary(&out.file("summary.json")?, &run.report, args.json)?;
    let mcap = out.file("servo.mcap")?;
    let ros2 = if args.ros2 {
        Some(out.file("servo_ros2.mcap")?)
    } else {
        None
    };
    write_mcap(
        (&mcap, ros2.as_deref()),
        &dev,
        &run,
        &crate::track::desired_path(&trajectory),
    )?;
    out.figure("latency", &latency_figure(&run))?;
    if !(args.quiet || args.json) {
        let s = &run.report;
        println!("{:<34} {}", "cycles", s.cycles);
        println!(
            "{:<34} {:.0} Hz ({})",
            "rate",
            s.options.rate_hz,
            if s.options.unthrottled {
                "unthrottled".to_string()
            } else {
                format!("wait: {}", s.options.wait)
            }
        );
        println!(
            "{:<34} p50 {:.2}  p99 {:.2}  max {:.2}  mean {:.2}",
            "compute per cycle (µs)",
            s.compute_us.p50,
            s.compute_us.p99,
            s.compute_us.max,
            s.compute_us.mean
        );
        if !s.options.unthrottled {
            println!(
                "{:<34} p50 {:.1}  p99 {:.1}  max {:.1}",
                "start lateness, jitter (µs)",
                s.lateness_us.p50,
                s.lateness_us.p99,
                s.lateness_us.max
            );
            println!("{:<34} {}", "deadline misses", s.deadline_misses);
        }
        println!("{:<34} {:.0} Hz", "achieved rate", s.achieved_rate_hz);
        println!("{:<34} {:.0} Hz", "sustainable rate", s.sustainable_rate_hz);
        println!("{:<34} {}", "max Newton iterations", s.max_iterations);
        println!(
            "{:<34} {} m",
            "max FK error vs the device",
            crate::numfmt::human(s.max_pose_error, 2)
        );
        println!(
            "{:<34} {} cycles, max force {:.2} N",
            "wall contact", s.contact_cycles, s.max_force
        );
        println!("{}", out.wrote_line());
    }
    if run.report.interrupted {
        eprintln!("hd2: interrupted; the files hold the run up to the interruption");
        return Ok(130);
    }
    Ok(0)
}
