//! `hd2 simulate`: the closed chain's free motion under held motor torques, gravity and (when
//! asked) the servo's gravity compensation, integrated by RK4 with the loop held
//! ([`hd2_core::device::Simulator`]), written as MCAP (the mechanism, as `hd2 track` writes it,
//! plus `/simulation`: energy, closure, torques) and a summary.

use std::path::PathBuf;
use std::sync::atomic::Ordering;

use clap::Args;
use hd2_core::device::{DeviceData, DeviceModel, SimulationOptions, Simulator, forward_dynamics};
use hd2_core::track::StepRecord;
use hd2_io::mcap_log::{Level, TrackLog};
use nalgebra::Vector3;
use serde::Serialize;
use serde_json::json;

use crate::outdir::OutDir;

/// `hd2 simulate`'s arguments.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Device file (TOML) whose arms have bodies (`[[arms.links]]` masses, or URDF
    /// `<inertial>`s); default: the built-in HD² preset, which has none (so it is refused).
    #[arg(long, value_name = "FILE")]
    device: Option<PathBuf>,
    /// Duration in seconds.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    duration: f64,
    /// Step in seconds (RK4, fixed).
    #[arg(long, default_value_t = 1e-3, allow_negative_numbers = true)]
    dt: f64,
    /// Gravity in world axes, "x,y,z" (m/s²); "0,0,0" for none.
    #[arg(long, default_value = "0,0,-9.80665", allow_hyphen_values = true)]
    gravity: String,
    /// Add the gravity compensation of the servo (recomputed each step, held over it).
    #[arg(long)]
    compensate_gravity: bool,
    /// Start from these motor values (active order, "q1,…"; rad, or m), the device assembled
    /// from them starting at home; default: the home configuration.
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    active: Option<String>,
    /// Motor torques held throughout, one per motor in active order, "t1,t2,…" (N·m, or N for
    /// a prismatic motor); default zero.
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    torques: Option<String>,
    /// Output folder.
    #[arg(long, default_value = "out/simulate", value_name = "DIR")]
    out: PathBuf,
    /// Replace a previous run of another subcommand in --out.
    #[arg(long)]
    force: bool,
    /// No table.
    #[arg(long)]
    quiet: bool,
    /// Print the summary record (the `summary.json` written) on stdout instead of the table.
    #[arg(long)]
    json: bool,
}

/// Steps a run may take (a log of every step: about 1 kB each).
const MAX_STEPS: f64 = 1e7;

/// What `summary.json` holds.
#[derive(Debug, Serialize)]
struct Summary {
    device: String,
    steps: usize,
    dt: f64,
    duration: f64,
    gravity: [f64; 3],
    compensate_gravity: bool,
    /// The handle point's distance from its start at the end, and its largest (m).
    final_drift_m: f64,
    max_drift_m: f64,
    /// The largest change of the total energy (J) and the start's kinetic energy (J).
    max_energy_change_j: f64,
    start_kinetic_j: f64,
    final_kinetic_j: f64,
    /// The largest loop-closure residual after a step (rad, m).
    max_closure: f64,
    interrupted: bool,
    wall_time_s: f64,
}

/// One `/simulation` message.
#[derive(Serialize)]
struct StepMessage<'a> {
    kinetic: f64,
    potential: f64,
    energy: f64,
    closure: f64,
    drift: f64,
    torques: &'a [f64],
}

fn step_schema() -> serde_json::Value {
    json!({
        "title": "hd2.SimulationStep",
        "type": "object",
        "properties": {
            "kinetic": {"type": "number", "description": "kinetic energy (J)"},
            "potential": {"type": "number", "description": "potential energy (J)"},
            "energy": {"type": "number", "description": "kinetic + potential (J)"},
            "closure": {"type": "number", "description": "loop-closure residual (rad, m)"},
            "drift": {"type": "number", "description": "handle point's distance from its start (m)"},
            "torques": {"type": "array", "items": {"type": "number"}, "description": "motor torques applied (active order)"}
        }
    })
}

struct Plan {
    device: DeviceModel,
    start: Vec<f64>,
    options: SimulationOptions,
    steps: usize,
    torques: Vec<f64>,
}

/// Validates every argument (exit 2) and that the device can be simulated from its home (exit
/// 1, naming why) before anything is written.
fn plan(a: &SimulateArgs) -> anyhow::Result<Plan> {
    if !(a.dt.is_finite() && a.dt > 0.0) {
        crate::bail_arg!("--dt: {} s must be finite and positive", a.dt);
    }
    if !(a.duration.is_finite() && a.duration >= 0.0) {
        crate::bail_arg!(
            "--duration: {} s must be finite and not negative",
            a.duration
        );
    }
    let steps = (a.duration / a.dt).round();
    if steps > MAX_STEPS {
        crate::bail_arg!(
            "--duration / --dt = {steps:.0} steps, more than {MAX_STEPS:.0}: lengthen --dt or shorten --duration"
        );
    }
    // The log takes ~0.9 kB a step (measured: 830 kB for 1 001 steps); memory is flat.
    crate::check_budget(
        &hd2_core::budget::Estimate {
            memory: hd2_core::budget::Need {
                what: "the simulation log's chunk index",
                count: steps as u128,
                each: 8,
            },
            files: hd2_core::budget::Need {
                what: "the simulation log",
                count: steps as u128 + 1,
                each: 1000,
            },
        },
        None,
        &a.out,
    )?;
    let g = crate::workspace::parse3(&a.gravity, "--gravity", 3)?;
    if g.iter().any(|x| !x.is_finite() || x.abs() > 1e6) {
        crate::bail_arg!("--gravity: each component must be finite and within ±1e6 m/s²");
    }
    let device = crate::device::load(a.device.as_deref())?;
    let na = device.active_joints().len();
    let torques = match &a.torques {
        None => vec![0.0; na],
        Some(s) => {
            let t = crate::analyze::parse_list(s, "--torques")?;
            if t.len() != na {
                crate::bail_arg!(
                    "--torques: the device has {na} motors ({}), got {} values",
                    device.active_names().join(", "),
                    t.len()
                );
            }
            if t.iter().any(|x| x.abs() > 1e6) {
                crate::bail_arg!("--torques: each must be within ±1e6");
            }
            t
        }
    };
    let Some(home) = device.home().map(<[f64]>::to_vec) else {
        anyhow::bail!(
            "device '{}' has no home configuration to start from (give one in the device file)",
            device.name()
        );
    };
    let start = match &a.active {
        None => home,
        Some(s) => {
            let m = crate::analyze::parse_list(s, "--active")?;
            if m.len() != na {
                crate::bail_arg!(
                    "--active: the device has {na} motors ({}), got {} values",
                    device.active_names().join(", "),
                    m.len()
                );
            }
            device
                .assemble(
                    &m,
                    Some(&home),
                    &hd2_core::device::AssemblyOptions::default(),
                )
                .map_err(|e| anyhow::anyhow!("--active: the device does not assemble there: {e}"))?
                .q
        }
    };
    let options = SimulationOptions {
        dt: a.dt,
        gravity: Vector3::new(g[0], g[1], g[2]),
        compensate_gravity: a.compensate_gravity,
    };
    // The dynamics at the start: a device without bodies is refused here, before --out.
    let zero = vec![0.0; start.len()];
    forward_dynamics(
        &device,
        &mut DeviceData::new(&device),
        &start,
        &zero,
        &torques,
        &options.gravity,
    )
    .map_err(|e| {
        anyhow::anyhow!(
            "{e}; hd2 simulate needs the arms' bodies: give each arm [[arms.links]] with masses in the device file (docs/devices.md)"
        )
    })?;
    Ok(Plan {
        device,
        start,
        options,
        steps: steps as usize,
        torques,
    })
}

/// Runs the simulation into `--out`.
pub fn run(a: SimulateArgs) -> anyhow::Result<u8> {
    let plan = plan(&a)?;
    let dev = &plan.device;
    let zero = vec![0.0; plan.start.len()];
    let mut sim = Simulator::new(dev, &plan.start, &zero, plan.options)?;
    let mut out = OutDir::open(&a.out, "simulate", a.force)?;
    let mut meta = std::collections::BTreeMap::new();
    meta.insert("dt".into(), plan.options.dt.to_string());
    meta.insert("gravity".into(), a.gravity.clone());
    meta.insert(
        "compensate_gravity".into(),
        plan.options.compensate_gravity.to_string(),
    );
    let mut log = TrackLog::create(&out.file("simulate.mcap")?, dev, meta, 250)?;
    log.add_json_topic("/simulation", "hd2.SimulationStep", &step_schema())?;
    log.write_scene(dev, 0.0, &[])?;
    let clock = std::time::Instant::now();
    let x0 = *sim.handle().translation();
    let (k0, p0) = sim.energy()?;
    let mut summary = Summary {
        device: dev.name().to_string(),
        steps: 0,
        dt: plan.options.dt,
        duration: 0.0,
        gravity: [
            plan.options.gravity.x,
            plan.options.gravity.y,
            plan.options.gravity.z,
        ],
        compensate_gravity: plan.options.compensate_gravity,
        final_drift_m: 0.0,
        max_drift_m: 0.0,
        max_energy_change_j: 0.0,
        start_kinetic_j: k0,
        final_kinetic_j: k0,
        max_closure: sim.closure(),
        interrupted: false,
        wall_time_s: 0.0,
    };
    let stop = crate::stop_flag();
    let mut failure = None;
    for i in 0..=plan.steps {
        if i > 0 {
            if stop.load(Ordering::Relaxed) {
                summary.interrupted = true;
                log.write_log(sim.time(), Level::Warning, "interrupted by the user")?;
                break;
            }
            if let Err(e) = sim.step(&plan.torques) {
                failure = Some(format!("step {i} (t = {:.6} s): {e}", sim.time()));
                break;
            }
            summary.steps = i;
        }
        let (k, p) = sim.energy()?;
        let x = *sim.handle().translation();
        let drift = (x - x0).norm();
        let handles = sim.handles();
        let (mut gap, mut angle): (f64, f64) = (0.0, 0.0);
        for h in &handles[1..] {
            gap = gap.max((h.translation() - x).norm());
            let (a0, ak) = (
                handles[0].rotation().matrix().column(2).into_owned(),
                h.rotation().matrix().column(2).into_owned(),
            );
            angle = angle.max(a0.cross(&ak).norm().atan2(a0.dot(&ak)));
        }
        let rec = StepRecord {
            index: i,
            t: sim.time(),
            x,
            // `/handle/desired` is the start: a held device keeps the two together.
            x_desired: x0,
            axis: sim.handle().rotation().matrix().column(2).into_owned(),
            tracking_error: drift,
            closure_error_midpoint: gap,
            closure_error_axis_angle: angle,
            closure_error_attachment: f64::NAN,
            sigma_min: f64::NAN,
            sigma_max: f64::NAN,
            condition: f64::NAN,
        };
        log.write_live_step(dev, &rec, sim.q(), sim.data())?;
        let msg = StepMessage {
            kinetic: k,
            potential: p,
            energy: k + p,
            closure: sim.closure(),
            drift,
            torques: if i == 0 {
                &plan.torques
            } else {
                sim.applied_torques()
            },
        };
        log.write_json("/simulation", sim.time(), &msg)?;
        summary.final_drift_m = drift;
        summary.max_drift_m = summary.max_drift_m.max(drift);
        summary.max_energy_change_j = summary.max_energy_change_j.max((k + p - k0 - p0).abs());
        summary.final_kinetic_j = k;
        summary.max_closure = summary.max_closure.max(sim.closure());
    }
    summary.duration = sim.time();
    summary.wall_time_s = clock.elapsed().as_secs_f64();
    if let Some(e) = &failure {
        log.write_log(sim.time(), Level::Error, &format!("the run failed: {e}"))?;
    }
    log.finish()?;
    crate::write_summary(&out.file("summary.json")?, &summary, a.json)?;
    if let Some(e) = failure {
        anyhow::bail!("the simulation failed at {e}; the files hold the run up to there");
    }
    if !(a.quiet || a.json) {
        println!(
            "simulated {:.4} s in {} steps of {} s ({:.3} s wall)",
            summary.duration, summary.steps, summary.dt, summary.wall_time_s
        );
        println!(
            "handle drift: final {:.3e} m, largest {:.3e} m",
            summary.final_drift_m, summary.max_drift_m
        );
        println!(
            "energy: kinetic {:.6} → {:.6} J, largest change of the total {:.3e} J; closure ≤ {:.1e}",
            summary.start_kinetic_j,
            summary.final_kinetic_j,
            summary.max_energy_change_j,
            summary.max_closure
        );
        println!("{}", out.wrote_line());
    }
    if summary.interrupted {
        eprintln!("hd2: interrupted; the files hold the run up to the interruption");
        return Ok(130);
    }
    Ok(0)
}
