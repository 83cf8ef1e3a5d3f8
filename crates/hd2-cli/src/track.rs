//! `hd2 track`: the paper's Section 5.1 simulation, written as MCAP, SVG and PNG plots and a summary.

use std::io::IsTerminal;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use clap::Args;
use hd2_core::device::DeviceModel;
use hd2_core::track::{
    Controller, Integrator, Keep, Simulation, StepRecord, TrackEnd, TrackHolding, TrackObserver,
    TrackOptions, TrackPlan, TrackResult, TrackRun, TrackWarning, Trajectory, TrajectoryKind,
};
use hd2_io::mcap_log::{Level, TrackLog};
use serde_json::Value;

use crate::outdir::OutDir;
use crate::plot::{COLORS, Panel, Series, Style, render};

#[derive(Debug, Args)]
pub struct TrackArgs {
    /// Device file (TOML); default: the built-in HD² preset.
    #[arg(long, value_name = "FILE")]
    device: Option<PathBuf>,
    /// "paper" (the paper's path), "circle" (a circle about the nominal point, in the plane
    /// the device moves in), "hold" (the nominal point), or a CSV file (t,x,y,z[,ax,ay,az]: the
    /// first row's axis sets the start pose's handle axis; the controller tracks the point, so
    /// later rows' axes are not used);
    /// default: the device file's `track.trajectory`, else paper.
    #[arg(long, value_name = "PATH")]
    trajectory: Option<String>,
    /// Duration in seconds (paper: default 2π, the path repeats; hold: default 1).
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Path scale, metres per paper unit (the circle's radius); default: the device file's
    /// `track.scale`, else 0.05.
    #[arg(long, allow_negative_numbers = true)]
    scale: Option<f64>,
    /// Control law: admissible or paper (Eq. 23 taken literally).
    #[arg(long, default_value_t = Controller::Admissible)]
    controller: Controller,
    /// Integrator: rk4 or euler.
    #[arg(long, default_value_t = Integrator::Rk4)]
    integrator: Integrator,
    /// Step in seconds.
    #[arg(long, default_value_t = 1e-3, allow_negative_numbers = true)]
    dt: f64,
    /// Position gain K (1/s).
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    gain: f64,
    /// Newton projection onto the closure manifold each step (default: on for admissible).
    #[arg(long, overrides_with = "no_project")]
    project: bool,
    /// No projection (default for the paper controller).
    #[arg(long)]
    no_project: bool,
    /// Output folder.
    #[arg(long, default_value = "out/track", value_name = "DIR")]
    out: PathBuf,
    /// Replace a previous run of another subcommand in --out (its files are removed; without
    /// this the run refuses, exit 2, and names them).
    #[arg(long)]
    force: bool,
    /// Run both controllers and plot them on the same axes.
    #[arg(long)]
    compare: bool,
    /// Serve the run live over the Foxglove WebSocket protocol on ADDR (default
    /// 127.0.0.1:8765; port 0 picks a free one) — `/tf`, `/scene`, `/joints` at 30 Hz — with
    /// the simulation paced to real time so it can be watched.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::live::DEFAULT_ADDR)]
    live: Option<String>,
    /// Also write each run as a ROS 2 bag file (`track_ros2.mcap`: CDR `/tf`, `/joint_states`,
    /// `/robot_description`), for `ros2 bag play` and RViz.
    #[arg(long)]
    ros2: bool,
    /// No progress bar and no table.
    #[arg(long)]
    quiet: bool,
    /// Print the summary record (the `summary.json` written) on stdout instead of the table.
    #[arg(long)]
    json: bool,
    /// Memory (GiB) the records may take; default: 80 % of what this machine has available.
    #[arg(long, value_name = "GIB", allow_negative_numbers = true)]
    max_memory: Option<f64>,
}

struct Plan {
    device: DeviceModel,
    trajectory: Trajectory,
    runs: Vec<(String, TrackOptions)>,
    out: PathBuf,
    /// `--force`: replace another subcommand's run in `out`.
    force: bool,
    /// `--ros2`: a ROS 2 companion file per run.
    ros2: bool,
    /// `--live ADDR`.
    live: Option<String>,
    quiet: bool,
    json: bool,
}

/// Records a run keeps for its figures (every `⌈steps / FIGURE_RECORDS⌉`-th, and the last): the
/// default run (6 284 records) keeps all of them; a longer one is decimated for the figures
/// only, while `track.mcap` and `summary.json` cover every step.
const FIGURE_RECORDS: usize = 20_000;

/// The run of `options` along `trajectory`, planned, keeping the figures' records; a refusal
/// names the flag.
fn track_plan<'m>(
    device: &'m DeviceModel,
    trajectory: &Trajectory,
    options: TrackOptions,
) -> anyhow::Result<TrackPlan<'m>> {
    TrackPlan::new(
        device,
        trajectory.clone(),
        options,
        Keep::AtMost(FIGURE_RECORDS),
    )
    .map_err(|e| {
        crate::plan_error(
            e,
            &[
                ("dt", "--dt"),
                ("gain", "--gain"),
                ("duration", "--duration"),
            ],
            "reduce --duration or increase --dt",
        )
    })
}

/// The `--trajectory` argument: a preset name (`paper`, `circle`, `hold`, with `--scale` and
/// `--duration`), a CSV file, or (`None`) the device's own default trajectory.
pub(crate) fn trajectory_arg(
    device: &DeviceModel,
    arg: Option<&str>,
    scale: Option<f64>,
    duration: Option<f64>,
) -> anyhow::Result<Trajectory> {
    let Some(arg) = arg else {
        return Trajectory::preset(device, None, scale, duration).map_err(|e| {
            crate::bad_argument(format!(
                "the device's default trajectory / --scale / --duration: {e}"
            ))
        });
    };
    Ok(match arg.parse::<TrajectoryKind>() {
        Ok(kind) => Trajectory::preset(device, Some(kind), scale, duration).map_err(|e| {
            crate::bad_argument(format!("--trajectory {kind} / --scale / --duration: {e}"))
        })?,
        Err(_) => {
            if scale.is_some() {
                crate::bail_arg!("--scale applies to the built-in trajectories, not to a CSV file");
            }
            if duration.is_some() {
                crate::bail_arg!(
                    "--duration applies to the paper and hold trajectories, not to a CSV file"
                );
            }
            hd2_io::trajectory::trajectory_from_csv(Path::new(arg))?
        }
    })
}

fn plan(args: TrackArgs) -> anyhow::Result<Plan> {
    let device = crate::device::load(args.device.as_deref())?;
    let trajectory = trajectory_arg(
        &device,
        args.trajectory.as_deref(),
        args.scale,
        args.duration,
    )?;
    let project = if args.project {
        Some(true)
    } else if args.no_project {
        Some(false)
    } else {
        None
    };
    let base = TrackOptions {
        controller: args.controller,
        integrator: args.integrator,
        dt: args.dt,
        gain: args.gain,
        project,
        ..TrackOptions::default()
    };
    let name = |c: Controller| c.to_string();
    let mut runs = vec![(name(base.controller), base)];
    if args.compare {
        let other = if base.controller == Controller::Admissible {
            Controller::Paper
        } else {
            Controller::Admissible
        };
        runs.push((
            name(other),
            TrackOptions {
                controller: other,
                project: None,
                ..base
            },
        ));
    }
    // Every run is planned now, before `--out` is touched: bad options, a duration below one
    // step, too many steps, an unreachable start pose leave the previous run's files (and no
    // header-only `track.mcap.partial`). The MCAP log streams every record to disk, the
    // summary accumulates over all of them, and the figures need no more than FIGURE_RECORDS
    // points a run, so memory is flat in the run's length; what grows is the log.
    let mut estimate = None;
    for (_, options) in &runs {
        let p = track_plan(&device, &trajectory, *options)?;
        estimate.get_or_insert(p.estimate(TrackHolding::Log));
    }
    if let Some(e) = estimate {
        crate::check_budget(&e.times(runs.len() as u128), args.max_memory, &args.out)?;
    }
    Ok(Plan {
        device,
        trajectory,
        runs,
        out: args.out,
        force: args.force,
        ros2: args.ros2,
        live: args.live,
        quiet: args.quiet || args.json,
        json: args.json,
    })
}

struct Run {
    name: String,
    result: TrackResult,
}

/// The CLI's view of a run: every record into the MCAP log (from the live frames), the
/// progress bar, warnings on stderr and in `/log`, and Ctrl-C as a stop.
struct Observer<'a> {
    log: TrackLog<hd2_io::mcap_log::DurableFile>,
    /// The live view, its wall-clock start, the run's start time and the next send.
    live: Option<LiveView<'a>>,
    model: &'a DeviceModel,
    bar: indicatif::ProgressBar,
    stop: &'a AtomicBool,
    error: Option<hd2_io::mcap_log::LogError>,
}

/// A tracking run shown live, paced to real time.
struct LiveView<'a> {
    live: &'a crate::live::Live,
    path: &'a [nalgebra::Vector3<f64>],
    wall0: std::time::Instant,
    t0: f64,
    next_state: std::time::Instant,
    next_scene: std::time::Instant,
}

impl LiveView<'_> {
    /// Waits until the wall clock reaches the record's time, and sends the view when due.
    fn show(&mut self, model: &DeviceModel, q: &[f64], t: f64) {
        let due = self.wall0 + std::time::Duration::from_secs_f64((t - self.t0).max(0.0));
        let now = std::time::Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        let now = std::time::Instant::now();
        if now >= self.next_scene {
            self.live.send_scene(model, self.path, t);
            self.next_scene = now + std::time::Duration::from_secs(1);
        }
        if now >= self.next_state {
            self.live.send_state(model, q, t);
            self.next_state = now + std::time::Duration::from_secs_f64(1.0 / crate::live::LIVE_HZ);
        }
    }
}

impl TrackObserver for Observer<'_> {
    fn on_record(&mut self, sim: &Simulation<'_>, rec: &StepRecord) -> ControlFlow<()> {
        if let Some(v) = &mut self.live {
            v.show(self.model, sim.q(), rec.t);
        }
        let written = self
            .log
            .write_live_step(self.model, rec, sim.q(), sim.data())
            .and_then(|()| {
                if self.stop.load(Ordering::Relaxed) {
                    let msg = format!("interrupted by the user at t = {:.4} s", rec.t);
                    self.log.write_log(rec.t, Level::Warning, &msg)?;
                    return Ok(false);
                }
                Ok(true)
            });
        if rec.index.is_multiple_of(64) {
            self.bar.set_position(rec.index as u64);
        }
        match written {
            Ok(true) => ControlFlow::Continue(()),
            Ok(false) => ControlFlow::Break(()),
            Err(e) => {
                self.error = Some(e);
                ControlFlow::Break(())
            }
        }
    }

    fn on_warning(&mut self, w: &TrackWarning) {
        self.bar
            .println(format!("hd2: warning at t = {:.4} s: {}", w.t, w.message));
        if let Err(e) = self.log.write_log(w.t, Level::Warning, &w.message) {
            self.error.get_or_insert(e);
        }
    }
}

/// The desired path sampled for the 3D scene: 2000 points over the trajectory's span.
pub(crate) fn desired_path(trajectory: &Trajectory) -> Vec<nalgebra::Vector3<f64>> {
    let (t0, d) = (trajectory.start(), trajectory.duration());
    (0..=2000)
        .map(|i| trajectory.desired(t0 + d * f64::from(i) / 2000.0).0)
        .collect()
}

fn simulate(
    plan: &Plan,
    name: &str,
    options: TrackOptions,
    (mcap_path, ros2_path): (&Path, Option<&Path>),
    stop: &AtomicBool,
    live: Option<&crate::live::Live>,
) -> anyhow::Result<Run> {
    let dev = &plan.device;
    let mut log = TrackLog::create(mcap_path, dev, options.metadata(), 250)?;
    if let Some(p) = ros2_path {
        log.add_ros2(p, dev)?;
    }
    log.set_desired_axes(&plan.trajectory);
    log.write_scene(
        dev,
        plan.trajectory.start(),
        &desired_path(&plan.trajectory),
    )?;
    let bar = if plan.quiet || !std::io::stderr().is_terminal() {
        indicatif::ProgressBar::hidden()
    } else {
        let steps = plan.trajectory.duration() / options.dt;
        crate::progress_bar(steps.round() as u64, name)
    };
    let path = desired_path(&plan.trajectory);
    let now = std::time::Instant::now();
    let mut observer = Observer {
        log,
        live: live.map(|live| LiveView {
            live,
            path: &path,
            wall0: now,
            t0: plan.trajectory.start(),
            next_state: now,
            next_scene: now,
        }),
        model: dev,
        bar,
        stop,
        error: None,
    };
    let TrackRun { result, end } =
        track_plan(dev, &plan.trajectory, options)?.run(&mut observer)?;
    let Observer {
        mut log,
        bar,
        error,
        ..
    } = observer;
    bar.finish_and_clear();
    if let Some(e) = error {
        log.abandon();
        return Err(anyhow::Error::new(e).context(format!("{name} run: writing its log")));
    }
    if let TrackEnd::Failed(e) = end {
        let t = result.records.last().map_or(0.0, |r| r.t);
        log.write_log(t, Level::Error, &e.to_string())?;
        log.finish()?;
        return Err(anyhow::Error::new(e).context(format!(
            "{name} run stopped (log up to there in {})",
            mcap_path.display()
        )));
    }
    log.finish()?;
    Ok(Run {
        name: name.to_string(),
        result,
    })
}

/// Column `name` of the tracking records, read by the records' one schema
/// ([`hd2_core::record::column`]), floored at `floor` when given (log axes take no zeros).
fn column(r: &[StepRecord], name: &str, floor: Option<f64>) -> anyhow::Result<Vec<f64>> {
    let v = hd2_core::record::column(r, name)?;
    Ok(match floor {
        Some(f) => v.into_iter().map(|x| x.max(f)).collect(),
        None => v,
    })
}

/// An axis label: `what` and the unit of column `name` from the schema (`closure error (m)`).
fn label(what: &str, name: &str) -> anyhow::Result<String> {
    let (_, c) = hd2_core::record::find_column::<StepRecord>(name)?;
    Ok(format!("{what} ({})", c.unit))
}

fn write_plots(dev: &DeviceModel, runs: &[Run], out: &mut OutDir) -> anyhow::Result<()> {
    let mut save = |name: &str, fig: crate::plot::Figure| -> anyhow::Result<()> {
        out.figure(name.trim_end_matches(".svg"), &fig)
    };
    // Fig. 5: desired vs actual, three projections at equal aspect. The actual paths are
    // thick and drawn first, the desired path thin, dashed and on top, so all stay visible
    // where they coincide.
    let proj = [("x", "y"), ("x", "z"), ("y", "z")];
    let widths = [5.0, 2.5, 1.8];
    let actual_colors = [COLORS[5], COLORS[3], COLORS[2]];
    let free = None;
    let panels: Vec<Panel> = proj
        .iter()
        .map(|&(a, b)| -> anyhow::Result<Panel> {
            let r0 = &runs[0].result.records;
            let mut series = vec![
                Series::line(
                    "desired",
                    column(r0, &format!("{a}d"), free)?,
                    column(r0, &format!("{b}d"), free)?,
                    COLORS[6],
                )
                .styled(Style::Line {
                    width: 1.4,
                    dashed: true,
                }),
            ];
            for (k, run) in runs.iter().enumerate() {
                let r = &run.result.records;
                series.push(
                    Series::line(
                        format!("actual ({})", run.name),
                        column(r, a, free)?,
                        column(r, b, free)?,
                        actual_colors[k % 3],
                    )
                    .styled(Style::Line {
                        width: widths[k % 3],
                        dashed: false,
                    }),
                );
            }
            Ok(Panel {
                title: format!("{a}–{b}"),
                x_label: label(a, a)?,
                y_label: label(b, b)?,
                log_y: false,
                equal_aspect: true,
                series,
            })
        })
        .collect::<anyhow::Result<_>>()?;
    save(
        "fig5_trajectory.svg",
        render("Fig. 5: desired and actual handle path", &panels),
    )?;
    // Fig. 6: every joint angle (first run).
    let r0 = &runs[0].result;
    let t = column(&r0.records, "t", free)?;
    let names: Vec<String> = dev.joint_labels().concat();
    let mut panels = Vec::new();
    for (k, a) in dev.arms().iter().enumerate() {
        let range = dev.arm_range(k);
        let series = range
            .clone()
            .enumerate()
            .map(|(c, i)| {
                Series::line(
                    names[i].clone(),
                    t.clone(),
                    (0..r0.records.len()).map(|n| r0.q_at(n)[i]).collect(),
                    COLORS[c % COLORS.len()],
                )
                .styled(Style::Line {
                    width: 2.0,
                    dashed: !a.arm.coordinate_joint(c).active,
                })
            })
            .collect();
        panels.push(Panel {
            title: format!("arm {} ({})", a.arm.name(), runs[0].name),
            x_label: label("t", "t")?,
            y_label: "joint angle (rad)".into(),
            log_y: false,
            equal_aspect: false,
            series,
        });
    }
    save(
        "fig6_joints.svg",
        render("Fig. 6: joint angles (dashed: passive)", &panels),
    )?;
    // Fig. 8: closure errors on log axes, lengths and angles on separate panels.
    let floor = Some(1e-17);
    let style = |k: usize| Style::Line {
        width: if k == 0 { 3.0 } else { 2.0 },
        dashed: k > 0,
    };
    let (mut metres, mut radians) = (Vec::new(), Vec::new());
    for (k, run) in runs.iter().enumerate() {
        let r = &run.result.records;
        let tt = column(r, "t", free)?;
        metres.push(
            Series::line(
                format!("mid-point, {}", run.name),
                tt.clone(),
                column(r, "closure_error_midpoint", floor)?,
                COLORS[0],
            )
            .styled(style(k)),
        );
        metres.push(
            Series::line(
                format!("attachment, {}", run.name),
                tt.clone(),
                column(r, "closure_error_attachment", floor)?,
                COLORS[1],
            )
            .styled(style(k)),
        );
        radians.push(
            Series::line(
                format!("axis angle, {}", run.name),
                tt,
                column(r, "closure_error_axis_angle", floor)?,
                COLORS[2],
            )
            .styled(style(k)),
        );
    }
    let panels = [
        Panel {
            title: "positions, from both arms' FK".into(),
            x_label: label("t", "t")?,
            y_label: label("closure error", "closure_error_midpoint")?,
            log_y: true,
            equal_aspect: false,
            series: metres,
        },
        Panel {
            title: "handle axes".into(),
            x_label: label("t", "t")?,
            y_label: label("closure error", "closure_error_axis_angle")?,
            log_y: true,
            equal_aspect: false,
            series: radians,
        },
    ];
    save(
        "fig8_closure.svg",
        render("Fig. 8: loop-closure error", &panels),
    )?;
    // Tracking error over time.
    let series = runs
        .iter()
        .enumerate()
        .map(|(k, run)| -> anyhow::Result<Series> {
            let r = &run.result.records;
            Ok(Series::line(
                run.name.clone(),
                column(r, "t", free)?,
                column(r, "tracking_error", floor)?,
                COLORS[k],
            )
            .styled(style(k)))
        })
        .collect::<anyhow::Result<_>>()?;
    let p = Panel {
        title: "|desired − actual| of arm A's handle point".into(),
        x_label: label("t", "t")?,
        y_label: label("tracking error", "tracking_error")?,
        log_y: true,
        equal_aspect: false,
        series,
    };
    save("tracking_error.svg", render("Tracking error", &[p]))?;
    Ok(())
}

pub fn run(args: TrackArgs) -> anyhow::Result<u8> {
    let plan = plan(args)?;
    let mut out = OutDir::open(&plan.out, "track", plan.force)?;
    let stop = crate::stop_flag();
    let live = plan
        .live
        .as_deref()
        .map(crate::live::Live::start)
        .transpose()?;
    let mut runs = Vec::new();
    for (i, (name, options)) in plan.runs.iter().enumerate() {
        let stem = if i == 0 {
            "track".to_string()
        } else {
            format!("track_{name}")
        };
        let mcap = out.file(&format!("{stem}.mcap"))?;
        let ros2 = if plan.ros2 {
            Some(out.file(&format!("{stem}_ros2.mcap"))?)
        } else {
            None
        };
        let run = simulate(
            &plan,
            name,
            *options,
            (&mcap, ros2.as_deref()),
            stop,
            live.as_ref(),
        )?;
        let interrupted = run.result.interrupted;
        runs.push(run);
        if interrupted {
            break;
        }
    }
    if let Some(live) = live {
        live.stop();
    }
    let summary = Value::Object(
        runs.iter()
            .map(|r| Ok((r.name.clone(), serde_json::to_value(r.result.summarize())?)))
            .collect::<serde_json::Result<_>>()?,
    );
    crate::write_summary(&out.file("summary.json")?, &summary, plan.json)?;
    write_plots(&plan.device, &runs, &mut out)?;
    if !(plan.quiet || plan.json) {
        println!(
            "{:<34} {}",
            "",
            runs.iter()
                .map(|r| format!("{:>14}", r.name))
                .collect::<String>()
        );
        let row = |label: &str, f: &dyn Fn(&Run) -> String| {
            println!(
                "{label:<34} {}",
                runs.iter()
                    .map(|r| format!("{:>14}", f(r)))
                    .collect::<String>()
            );
        };
        let s: Vec<_> = runs.iter().map(|r| r.result.summarize()).collect();
        let idx = |r: &Run| runs.iter().position(|x| std::ptr::eq(x, r)).unwrap();
        row("steps", &|r| s[idx(r)].steps.to_string());
        row("max tracking error (m)", &|r| {
            crate::numfmt::human(s[idx(r)].max_tracking_error, 4)
        });
        row("final tracking error (m)", &|r| {
            crate::numfmt::human(s[idx(r)].final_tracking_error, 4)
        });
        row("max closure error, mid-point (m)", &|r| {
            crate::numfmt::human(s[idx(r)].max_closure_error_midpoint, 4)
        });
        row("max closure error, axis (rad)", &|r| {
            crate::numfmt::human(s[idx(r)].max_closure_error_axis_angle, 4)
        });
        row("max closure error, attachment (m)", &|r| {
            crate::numfmt::human(s[idx(r)].max_closure_error_attachment, 4)
        });
        row("condition (min)", &|r| {
            format!("{:.3}", s[idx(r)].min_condition)
        });
        row("wall time (s)", &|r| {
            format!("{:.3}", s[idx(r)].wall_time_s)
        });
        row("steps per second", &|r| {
            format!("{:.0}", s[idx(r)].steps_per_second)
        });
        for (r, sm) in runs.iter().zip(&s) {
            println!("{}: {}", r.name, sm.verdict);
        }
        println!("{}", out.wrote_line());
    }
    if runs.iter().any(|r| r.result.interrupted) {
        eprintln!("hd2: interrupted; the files hold the run up to the interruption");
        return Ok(130);
    }
    Ok(0)
}
