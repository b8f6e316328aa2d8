//! `shieldsim check --scenario`: a scenario as the simulator understood it, its tasks and the
//! plan from a sampled start.

use std::io::Write;
use std::sync::Arc;

use super::scenario;

pub(crate) fn check_scenario(out: &mut impl Write, name: &str, seed: u64) -> anyhow::Result<()> {
    let sc = Arc::new(scenario(name)?);
    writeln!(out, "scenario: {}", sc.name)?;
    writeln!(out, "spec:     {}", sc.spec)?;
    writeln!(out, "horizon:  {} steps (spec horizon {})", sc.horizon, sc.spec.horizon())?;
    writeln!(
        out,
        "agent:    u_max {} d_max {} ({} disturbance)",
        sc.u_max, sc.d_max, sc.disturbance
    )?;
    let c = &sc.shield;
    writeln!(
        out,
        "shield:   gamma {:?} k_slack {:?} margin {} qp_margin {:?}",
        c.gamma,
        c.k_slack,
        shield::Short(c.margin),
        c.qp_margin
    )?;
    match sc.limitations.as_slice() {
        [] => writeln!(
            out,
            "guarantee: proven (exact shield: no episode from an accepted start violates the task)"
        )?,
        ls => {
            writeln!(out, "guarantee: best-effort (the exact shield's proof does not cover:)")?;
            for l in ls {
                writeln!(out, "  - {l}")?;
            }
        }
    }
    for t in &sc.targets {
        let (shape, motion) = (t.region.shape, t.motion);
        writeln!(out, "target:   {} {shape}, v_max {}, {motion}", t.region.name, t.region.v_max)?;
        if let Some(e) = &t.region.envelope {
            writeln!(out, "          its centre stays {e}")?;
        }
    }
    let mut env = sim::Env::new(Arc::clone(&sc), shield::Mode::Exact)?;
    for (k, task) in env.shield().tasks().iter().enumerate() {
        writeln!(out, "task {k}:   {}  =>  {:?}", task.text, task.kind)?;
    }
    env.reset(seed, 0, 0)?;
    let x = env.agent();
    let b = shield::Short(env.shield().barrier(x));
    writeln!(out, "start:    ({:.3}, {:.3}), barrier {b}", x.x, x.y)?;
    writeln!(out, "plan:")?;
    for e in env.shield().plan() {
        let region = &sc.targets[e.region()].region.name;
        let alts: Vec<&str> =
            e.regions.iter().map(|&r| sc.targets[r].region.name.as_str()).collect();
        writeln!(
            out,
            "  visit {region:<10} window [{}, {}]{}{}  (task {}, alternatives {})",
            e.release,
            e.deadline,
            if e.hold > 0 { format!(", hold {}", e.hold) } else { String::new() },
            if e.depart_at_deadline { ", leave at the deadline" } else { "" },
            e.task,
            alts.join("|")
        )?;
    }
    Ok(())
}
