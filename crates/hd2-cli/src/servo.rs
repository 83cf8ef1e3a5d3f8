//! `hd2 servo`: the haptic servo loop at a fixed rate against a simulated device
//! (`hd2_core::haptic::run_servo`), with its timing report, MCAP log and latency figure.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use hd2_core::haptic::{HapticScene, ServoLoopOptions, Wait, run_servo_logged};
use hd2_core::track::StepRecord;
use hd2_io::mcap_log::{DurableFile, Level, TrackLog};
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

/// One `/servo` message (the schema's fields, serialised without building a JSON tree).
#[derive(serde::Serialize)]
struct ServoMessage<'a> {
    compute_us: f64,
    lateness_us: f64,
    missed: bool,
    iterations: usize,
    in_contact: bool,
    force: Xyz,
    torques: &'a [f64],
}

/// A vector as `{x, y, z}`.
#[derive(serde::Serialize)]
struct Xyz {
    x: f64,
    y: f64,
    z: f64,
}

/// The longest wall time between two checkpoints of the servo log (s): with the loop's
/// hand-off ([`hd2_core::haptic::HANDOFF_SECONDS`]), a kill loses at most ~0.75 s of cycles.
const CHECKPOINT_SECONDS: f64 = 0.5;

/// What the servo log's files take on disk, at most (bytes): measured on the HD² (zstd chunks)
/// at ~108 B a cycle for `/servo` and ~910 B for each step of the mechanism (`/tf`, `/joints`,
/// `/metrics`, the poses; written every `every`-th cycle), ~150 KB of header (URDFs, scene);
/// the ROS 2 file ~750 B a mechanism step. The estimate takes 150 B, 1 500 B, 1 MB and 1 000 B,
/// so a run that starts has room to finish.
fn log_bytes(cycles: u128, every: u128, ros2: bool) -> u128 {
    let steps = cycles / every.max(1) + 1;
    let ros2_each = if ros2 { 1000 } else { 0 };
    (1 << 20) + cycles * 150 + steps * (1500 + ros2_each)
}

/// Every how many cycles the mechanism is logged: at most 250 Hz, what a 3D panel can show.
fn mechanism_every(rate_hz: f64) -> usize {
    (rate_hz / 250.0).ceil().max(1.0) as usize
}

/// The servo log streamed from the loop's logging thread: every cycle on `/servo`, the mechanism
/// on `/tf` (as `hd2 track`, from the logged joint vectors) at most at 250 Hz, the simulated
/// device's point as `/handle/desired`; checkpointed every [`CHECKPOINT_SECONDS`].
struct ServoMcap<'a> {
    log: Option<TrackLog<DurableFile>>,
    dev: &'a hd2_core::device::DeviceModel,
    /// Every `every`-th cycle goes on `/tf`.
    every: usize,
    last_checkpoint: std::time::Instant,
    /// The last cycle seen and its joint vector (written on `/tf` at the end if it was not).
    last: Option<(usize, hd2_core::haptic::ServoCycle)>,
    last_q: Vec<f64>,
}

impl ServoMcap<'_> {
    fn step(
        &mut self,
        index: usize,
        c: &hd2_core::haptic::ServoCycle,
        q: &[f64],
    ) -> Result<(), hd2_io::mcap_log::LogError> {
        let rec = StepRecord {
            index,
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
        let log = self.log.as_mut().expect("an open log");
        log.write_step(self.dev, &rec, q)
    }

    /// Ends the log: the last cycle on `/tf`, a warning when interrupted or when cycles went
    /// unlogged, the error that ended the run, the footer; renamed into place.
    fn finish(
        mut self,
        report: &hd2_core::haptic::ServoReport,
        failure: Option<&str>,
    ) -> anyhow::Result<()> {
        let t = self.last.as_ref().map_or(0.0, |(_, c)| c.t);
        if let Some((i, c)) = self.last.take()
            && !i.is_multiple_of(self.every)
        {
            let q = std::mem::take(&mut self.last_q);
            self.step(i, &c, &q)?;
        }
        let mut log = self.log.take().expect("an open log");
        if report.unlogged_cycles > 0 {
            let msg = format!(
                "{} cycles are not in this log: the disk fell behind the loop",
                report.unlogged_cycles
            );
            log.write_log(t, Level::Warning, &msg)?;
        }
        if report.interrupted {
            log.write_log(t, Level::Warning, "interrupted by the user")?;
        }
        if let Some(e) = failure {
            log.write_log(t, Level::Error, &format!("the run failed: {e}"))?;
        }
        log.finish()?;
        Ok(())
    }
}

impl hd2_core::haptic::ServoLog for ServoMcap<'_> {
    fn write(&mut self, chunk: &hd2_core::haptic::ServoChunk) -> Result<(), String> {
        let (nq, na) = (self.dev.joint_count(), self.dev.active_joints().len());
        let every = self.every;
        for (k, c) in chunk.cycles.iter().enumerate() {
            let i = chunk.first + k;
            let tau = &chunk.torques[k * na..(k + 1) * na];
            let q = &chunk.q[k * nq..(k + 1) * nq];
            let msg = ServoMessage {
                compute_us: c.compute_ns as f64 / 1e3,
                lateness_us: c.lateness_ns as f64 / 1e3,
                missed: c.missed,
                iterations: c.iterations,
                in_contact: c.in_contact,
                force: Xyz {
                    x: c.force.x,
                    y: c.force.y,
                    z: c.force.z,
                },
                torques: tau,
            };
            let log = self.log.as_mut().expect("an open log");
            log.write_json("/servo", c.t, &msg)
                .map_err(|e| e.to_string())?;
            if i.is_multiple_of(every) {
                self.step(i, c, q).map_err(|e| e.to_string())?;
            }
            self.last = Some((i, *c));
            self.last_q.clear();
            self.last_q.extend_from_slice(q);
        }
        if self.last_checkpoint.elapsed().as_secs_f64() >= CHECKPOINT_SECONDS {
            self.log
                .as_mut()
                .expect("an open log")
                .flush()
                .map_err(|e| e.to_string())?;
            self.last_checkpoint = std::time::Instant::now();
        }
        Ok(())
    }
}

/// Opens the servo log (and its ROS 2 companion) with the scene and the `/servo` channel.
fn open_log<'a>(
    (path, ros2): (&std::path::Path, Option<&std::path::Path>),
    dev: &'a hd2_core::device::DeviceModel,
    options: &ServoLoopOptions,
    desired_path: &[Vector3<f64>],
) -> anyhow::Result<ServoMcap<'a>> {
    let mut meta = std::collections::BTreeMap::new();
    meta.insert("rate_hz".into(), options.rate_hz.to_string());
    meta.insert("wait".into(), options.wait.to_string());
    // Checkpointed by wall time (ServoMcap::write), not by step count.
    let mut log = TrackLog::create(path, dev, meta, usize::MAX)?;
    if let Some(p) = ros2 {
        log.add_ros2(p, dev)?;
    }
    log.add_json_topic("/servo", "hd2.ServoCycle", &servo_schema())?;
    log.write_scene(dev, 0.0, desired_path)?;
    log.flush()?;
    Ok(ServoMcap {
        log: Some(log),
        dev,
        // Every cycle on /servo; the mechanism at most at 250 Hz.
        every: mechanism_every(options.rate_hz),
        last_checkpoint: std::time::Instant::now(),
        last: None,
        last_q: Vec::with_capacity(dev.joint_count()),
    })
}

/// The latency figure: a histogram of the compute per cycle (log counts) and the compute and
/// start lateness over time (each point the largest of its stretch of cycles when the run has
/// more than [`TimeEnvelope::MAX_BINS`](hd2_core::haptic::TimeEnvelope::MAX_BINS)), from the
/// statistics the loop kept (no cycle is held).
fn latency_figure(
    s: &hd2_core::haptic::ServoReport,
    stats: &hd2_core::haptic::ServoStats,
) -> crate::plot::Figure {
    // Bins up to three times the p99 (a rare slow cycle would squash the rest); the cycles
    // beyond are counted in the legend.
    let hi = (3.0 * s.compute_us.p99).min(s.compute_us.max).max(1e-3);
    let bins = 60usize;
    let width = hi / bins as f64;
    let (counts, beyond) = stats.compute.binned(hi * 1e3 * (1.0 + 1e-12), bins);
    // A step outline of the histogram (empty bins at 0: on the log axis's bottom edge, a
    // decade below a count of one).
    let (mut hx, mut hy) = (Vec::new(), Vec::new());
    for (b, &n) in counts.iter().enumerate() {
        let y = n as f64;
        hx.extend([b as f64 * width, (b + 1) as f64 * width]);
        hy.extend([y, y]);
    }
    let bins_t = stats.envelope.bins();
    let t: Vec<f64> = bins_t.iter().map(|b| b.t).collect();
    let us = |ns: u64| (ns as f64 / 1e3).max(1e-3);
    let per = stats.envelope.per_bin();
    let each = if per > 1 {
        format!(", largest of each {per} cycles")
    } else {
        String::new()
    };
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
                    format!("compute{each}"),
                    t.clone(),
                    bins_t.iter().map(|b| us(b.compute_max_ns)).collect(),
                    COLORS[1],
                )
                .styled(Style::Markers),
                Series::line(
                    format!("start lateness (p99 {:.1} µs)", s.lateness_us.p99),
                    t,
                    bins_t.iter().map(|b| us(b.lateness_max_ns)).collect(),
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
    // A squeeze is an argument value like the others: a bad one exits 2 before --out is touched
    // (it exited 1 from the loop's own check, found by the fresh campaign).
    if !(args.squeeze.is_finite() && args.squeeze.abs() <= 1e6) {
        crate::bail_arg!(
            "--squeeze must be a force in [-1e6, 1e6] N, got {}",
            hd2_core::Num(args.squeeze)
        );
    }
    let cycles = (args.duration * args.rate).round().max(1.0);
    let options = ServoLoopOptions {
        rate_hz: args.rate,
        duration: args.duration,
        wait: args.wait,
        unthrottled: args.unthrottled,
        squeeze: args.squeeze,
    };
    let mut out = OutDir::open(&args.out, "servo", args.force)?;
    // The loop's memory is fixed (the pools and histograms, a few MB); its log is not.
    let bytes = log_bytes(
        cycles as u128,
        mechanism_every(args.rate) as u128,
        args.ros2,
    );
    hd2_io::memory::check_disk(
        "the servo log (runs × bytes written each)",
        1,
        bytes,
        &args.out,
    )
    .map_err(crate::bad_argument)?;
    let stop = crate::stop_flag();
    // The bar is drawn by a thread of its own from a counter the loop stores into (one
    // relaxed store a cycle), so drawing never delays a cycle.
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
    let mcap = out.file("servo.mcap")?;
    let ros2 = if args.ros2 {
        Some(out.file("servo_ros2.mcap")?)
    } else {
        None
    };
    let mut log = open_log((&mcap, ros2.as_deref()), &dev, &options, &path)?;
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
        let run = run_servo_logged(
            &dev,
            &trajectory,
            scene,
            options,
            stop,
            Some(&monitor),
            &mut log,
        );
        finished.store(true, std::sync::atomic::Ordering::Relaxed);
        run
    });
    let clients = live.as_ref().map(crate::live::Live::clients);
    if let Some(live) = live {
        live.stop();
    }
    bar.finish_and_clear();
    let run = match run {
        Ok(r) => r,
        Err(e) => {
            if let Some(l) = log.log.take() {
                l.abandon();
            }
            return Err(e.into());
        }
    };
    if let Some(n) = clients {
        eprintln!("hd2: live view closed ({n} client(s) connected at the end)");
    }
    if let Some(e) = &run.log_error {
        if let Some(l) = log.log.take() {
            l.abandon();
        }
        anyhow::bail!("writing the servo log {} failed: {e}", mcap.display());
    }
    let failure = run.failure.as_ref().map(ToString::to_string);
    log.finish(&run.report, failure.as_deref())?;
    if let Some(e) = run.failure {
        eprintln!(
            "hd2: the run failed after {} cycles; {} holds them",
            run.report.cycles,
            mcap.display()
        );
        return Err(e.into());
    }
    crate::write_summary(&out.file("summary.json")?, &run.report, args.json)?;
    out.figure("latency", &latency_figure(&run.report, &run.stats))?;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The disk check's estimate bounds what a run writes (from above, so a run that starts can
    /// finish; and within 4× of it, so no run is refused for nothing), at the default 1 kHz
    /// (the mechanism every 4th cycle), at 100 kHz (every 400th) and with the ROS 2 file.
    #[test]
    fn the_log_estimate_bounds_the_files_written() {
        let dev = hd2_core::device::DeviceModel::hd2().unwrap();
        let c = *dev.home_handle().unwrap().unwrap().translation();
        let scene = HapticScene {
            wall_point: c - Vector3::new(0.0, 0.0, 0.025),
            wall_normal: Vector3::z(),
            wall_stiffness: 2000.0,
            spring_anchor: c,
            spring_stiffness: 50.0,
        };
        let traj = hd2_core::track::Trajectory::paper(c);
        let dir = tempfile::tempdir().unwrap();
        for (rate_hz, ros2) in [(1000.0, false), (1e5, false), (1000.0, true)] {
            let options = ServoLoopOptions {
                rate_hz,
                duration: 20_000.0 / rate_hz,
                wait: Wait::Spin,
                unthrottled: true,
                squeeze: 0.0,
            };
            let path = dir.path().join(format!("{rate_hz}-{ros2}.mcap"));
            let ros2_path = dir.path().join(format!("{rate_hz}-{ros2}_ros2.mcap"));
            let desired = crate::track::desired_path(&traj);
            let mut log = open_log(
                (&path, ros2.then_some(ros2_path.as_path())),
                &dev,
                &options,
                &desired,
            )
            .unwrap();
            let stop = std::sync::atomic::AtomicBool::new(false);
            let out = run_servo_logged(&dev, &traj, scene, options, &stop, None, &mut log).unwrap();
            assert_eq!(out.report.cycles, 20_000);
            log.finish(&out.report, None).unwrap();
            let mut written = std::fs::metadata(&path).unwrap().len();
            if ros2 {
                written += std::fs::metadata(&ros2_path).unwrap().len();
            }
            let estimate = log_bytes(20_000, mechanism_every(rate_hz) as u128, ros2);
            assert!(
                u128::from(written) <= estimate && estimate <= 4 * u128::from(written),
                "{rate_hz} Hz, ros2 {ros2}: wrote {written} B, estimated {estimate} B"
            );
        }
    }
}
