//! `hd2 analyze`: the device analysis at one configuration, as a table or JSON.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use hd2_core::device::{AssemblyOptions, DeviceModel};

#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("config").required(true).args(["joints", "active"])))]
pub struct AnalyzeArgs {
    /// Device file (TOML); default: the built-in HD² preset.
    #[arg(long, value_name = "FILE")]
    device: Option<PathBuf>,
    /// Every joint, arm by arm: "qA1,qA2,...;qB1,..." (rad; the loop should be closed).
    #[arg(long, value_name = "Q", allow_hyphen_values = true)]
    joints: Option<String>,
    /// The active joints in active order, "q1,...": the device is assembled from them.
    #[arg(long, value_name = "Q", allow_hyphen_values = true)]
    active: Option<String>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// A comma-separated list of finite numbers (`--active`, `--joints`), `what` naming the flag.
pub fn parse_list(s: &str, what: &str) -> anyhow::Result<Vec<f64>> {
    s.split(',')
        .map(|t| {
            let t = t.trim();
            let x: f64 = t
                .parse()
                .map_err(|_| crate::bad_argument(format!("{what}: '{t}' is not a number")))?;
            if !x.is_finite() {
                crate::bail_arg!("{what}: '{t}' is not finite");
            }
            Ok(x)
        })
        .collect()
}

/// A vector for people: five significant digits, rounding noise of a zero shown as `0`.
fn fmt(v: &[f64]) -> String {
    crate::numfmt::human_all(v, 5).join("  ")
}

/// The joint vector from `--joints` (every joint, arm by arm) or `--active` (assembled);
/// `None` for both: the device's home configuration.
pub(crate) fn configuration(
    dev: &DeviceModel,
    joints: Option<&str>,
    active: Option<&str>,
) -> anyhow::Result<Vec<f64>> {
    if joints.is_none() && active.is_none() {
        return Ok(dev
            .home()
            .context("the device has no home configuration: give --joints or --active")?
            .to_vec());
    }
    if let Some(j) = joints {
        let parts: Vec<&str> = j.split(';').collect();
        if parts.len() != dev.arms().len() {
            crate::bail_arg!(
                "--joints: expected {} ';'-separated arms, got {}",
                dev.arms().len(),
                parts.len()
            );
        }
        let per_arm: Vec<Vec<f64>> = parts
            .iter()
            .enumerate()
            .map(|(k, p)| {
                parse_list(
                    p,
                    &format!("--joints arm {k} ('{}')", dev.arms()[k].arm.name()),
                )
            })
            .collect::<anyhow::Result<_>>()?;
        dev.concat_q(&per_arm)
            .map_err(|e| crate::bad_argument(format!("--joints: {e}")))
    } else {
        let a = parse_list(active.unwrap_or_default(), "--active")?;
        let na = dev.active_joints().len();
        if a.len() != na {
            crate::bail_arg!("--active: expected {na} values, got {}", a.len());
        }
        let st = dev
            .assemble(&a, None, &AssemblyOptions::default())
            .context("--active: assembling the device")?;
        let size = st.floated.iter().map(|(_, m)| m * m).sum::<f64>().sqrt();
        if size > 1e-9 {
            let moves: Vec<String> = st
                .floated
                .iter()
                .map(|(g, m)| format!("{} {m:.3e}", dev.active_names()[*g]))
                .collect();
            eprintln!(
                "hd2: note: the actives were not compatible; the smallest correction that closes \
                 the loop ({size:.3e} rad in all) moved {}",
                moves.join(", ")
            );
        }
        Ok(st.q)
    }
}

pub fn run(args: AnalyzeArgs) -> anyhow::Result<u8> {
    let dev = crate::device::load(args.device.as_deref())?;
    let q = configuration(&dev, args.joints.as_deref(), args.active.as_deref())?;
    let a = dev.analyze(&q)?;
    if a.closure_residual > hd2_core::device::CLOSURE_TOLERANCE {
        eprintln!(
            "hd2: warning: the loop is not closed (residual {:.3e}); the analysis assumes closure",
            a.closure_residual
        );
    }
    let measures = Measures::at(&dev, &q);
    if args.json {
        let mut v = serde_json::to_value(&a)?;
        if let serde_json::Value::Object(map) = &mut v {
            measures.insert_into(map);
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(0);
    }
    let sv = &a.singular_values;
    println!(
        "device: {}   class: {}   closure residual: {}",
        dev.name(),
        a.classification.as_str(),
        crate::numfmt::human(a.closure_residual, 3)
    );
    for (k, arm) in dev.arms().iter().enumerate() {
        println!("arm {:<3} q = {}", arm.arm.name(), fmt(&a.q[k]));
    }
    let m = a.mobility;
    println!(
        "mobility {}  controlled {}  idle {}  redundancy {}",
        m.mobility, m.controlled, m.idle, m.redundancy
    );
    println!(
        "singular values (dimensionless, v rows / {} m):",
        dev.length_scale()
    );
    println!("  paper test 1, J_a: {}", fmt(&sv.active));
    println!("  paper test 2, J_p: {}", fmt(&sv.passive));
    println!("  paper test 3, S:   {}", fmt(&sv.passive_rate_map));
    println!(
        "  device J_T N:      {}   (condition {:.3})",
        fmt(&sv.device),
        a.condition
    );
    for (k, s) in sv.arms.iter().enumerate() {
        println!("  arm {} serial:      {}", dev.arms()[k].arm.name(), fmt(s));
    }
    println!("internal wrench n:   {}", fmt(a.internal_wrench.as_slice()));
    println!(
        "compatibility c:     {}",
        fmt(a.compatibility.transpose().as_slice())
    );
    measures.print(&dev);
    Ok(0)
}

/// The dynamics measures `analyze` adds when the device carries what they need (issue 26
/// item 4): the apparent mass at the handle (the arms' bodies) and the force capability (every
/// motor's effort limit). Either may be an error at this configuration (printed as a note).
struct Measures {
    inertia: Option<Result<hd2_core::device::ApparentInertia, String>>,
    force: Option<Result<hd2_core::device::ForceCapability, String>>,
}

impl Measures {
    fn at(dev: &hd2_core::device::DeviceModel, q: &[f64]) -> Self {
        let mut data = hd2_core::device::DeviceData::new(dev);
        let bodies = dev.arms().iter().any(|a| a.arm.has_inertia());
        let limits = dev
            .active_joints()
            .iter()
            .all(|&(k, j)| dev.arms()[k].arm.actuator_limits(j).effort.is_some());
        Self {
            inertia: bodies.then(|| {
                hd2_core::device::apparent_inertia(dev, &mut data, q).map_err(|e| e.to_string())
            }),
            force: limits.then(|| {
                hd2_core::device::force_capability(dev, &mut data, q, None)
                    .map_err(|e| e.to_string())
            }),
        }
    }

    fn insert_into(&self, map: &mut serde_json::Map<String, serde_json::Value>) {
        if let Some(Ok(ai)) = &self.inertia {
            map.insert(
                "apparent_mass_kg".into(),
                serde_json::json!({ "min": ai.mass_min, "max": finite_or_null(ai.mass_max) }),
            );
        }
        if let Some(Ok(fc)) = &self.force {
            map.insert(
                "force_capability_n".into(),
                serde_json::json!({
                    "isotropic": fc.isotropic,
                    "isotropic_direction": fc.isotropic_direction.as_slice(),
                    "max": fc.max,
                    "max_direction": fc.max_direction.as_slice(),
                    "squeeze": fc.squeeze,
                }),
            );
        }
    }

    fn print(&self, dev: &hd2_core::device::DeviceModel) {
        match &self.inertia {
            Some(Ok(ai)) => println!(
                "apparent mass at the handle: {} to {} kg",
                crate::numfmt::human(ai.mass_min, 4),
                crate::numfmt::human(ai.mass_max, 4)
            ),
            Some(Err(e)) => eprintln!("hd2: note: apparent inertia: {e}"),
            None => {}
        }
        match &self.force {
            Some(Ok(fc)) => {
                let (k, j) = dev.active_joints()[fc.limiting_motor];
                println!(
                    "force capability: {} N in every direction (limited by {}), up to {} N",
                    crate::numfmt::human(fc.isotropic, 4),
                    dev.joint_label(k, j),
                    crate::numfmt::human(fc.max, 4)
                );
            }
            Some(Err(e)) => eprintln!("hd2: note: force capability: {e}"),
            None => {}
        }
    }
}

fn finite_or_null(x: f64) -> serde_json::Value {
    if x.is_finite() {
        serde_json::json!(x)
    } else {
        serde_json::Value::Null
    }
}
