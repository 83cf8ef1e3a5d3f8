//! `hd2 info`: the device, its assumptions and its mobility report.

use hd2_core::device::DeviceModel;

fn fmt_vec(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.4}")).collect();
    format!("[{}]", parts.join(", "))
}

pub fn run(dev: &DeviceModel, json: bool) -> anyhow::Result<u8> {
    if json {
        println!("{}", serde_json::to_string_pretty(&dev.info()?)?);
        return Ok(0);
    }
    println!("device: {}", dev.name());
    println!(
        "arms: {}   length scale: {} m",
        dev.arms().len(),
        dev.length_scale()
    );
    for (k, a) in dev.arms().iter().enumerate() {
        let p = a.base.translation();
        println!(
            "\narm {k} '{}': {} joints, base at {} m",
            a.arm.name(),
            a.arm.dof(),
            fmt_vec(p.as_slice())
        );
        println!(
            "  {:<6} {:<9} {:<7} {:>10}  placement xyz (m)",
            "joint", "kind", "role", "offset"
        );
        for j in a.arm.joints() {
            let t = j.placement.translation();
            println!(
                "  {:<6} {:<9} {:<7} {:>10.6}  {}",
                j.name,
                format!("{:?}", j.kind).to_lowercase(),
                if j.active { "active" } else { "passive" },
                j.offset,
                fmt_vec(t.as_slice())
            );
        }
    }
    println!("\nactive order:  {}", dev.active_names().join(", "));
    println!("passive order: {}", dev.passive_names().join(", "));
    for d in dev.dependent_twists() {
        println!(
            "dependent twists: {} = {}{}{}",
            dev.joint_label(d.first_arm, d.first_joint),
            if d.sign > 0.0 { "+" } else { "−" },
            dev.joint_label(d.second_arm, d.second_joint),
            if d.eliminated {
                "  (eliminated: the gauge)"
            } else {
                ""
            }
        );
    }
    if let Some(home) = dev.home() {
        let a = dev.analyze(home)?;
        let m = a.mobility;
        let pose = dev.handle_pose(0, &home[dev.arm_range(0)])?;
        let axis = hd2_core::device::handle_axis(&pose);
        println!(
            "\nhome handle: point {} m, axis {}",
            fmt_vec(pose.translation().as_slice()),
            fmt_vec(axis.as_slice())
        );
        println!("mobility at home (by rank):");
        println!(
            "  joints {}  loop equations {}  rank {}  mobility {}",
            m.joints, m.loop_equations, m.rank, m.mobility
        );
        println!(
            "  controlled DOF {}  idle DOF {}  active joints {}  actuation redundancy {}",
            m.controlled, m.idle, m.active, m.redundancy
        );
        println!(
            "  class {}  device condition {:.3}  closure {}",
            a.classification.as_str(),
            a.condition,
            crate::numfmt::human(a.closure_residual, 2)
        );
        if let Some(t) = dev.task() {
            println!("  task: {}", t.describe());
        }
    } else {
        println!(
            "\n(no home configuration: give `nominal` in the device file for a mobility report)"
        );
    }
    if !dev.notes().is_empty() {
        println!("\nassumptions:");
        for n in dev.notes() {
            println!("  - {n}");
        }
    }
    Ok(0)
}
