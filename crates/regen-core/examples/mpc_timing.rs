//! Timing of MPC re-plans against the open-loop plan (VSVD, packaged set-up, one thread).
//!
//! `cargo run --release -p regen-core --example mpc_timing [repeats]`
//!
//! Prints: the open-loop plan of a movement (0 → 0.6 rad); one warm-started re-plan at the
//! default settings (the remaining 74 steps, `[execution.mpc] max_iterations`, from the
//! state one step after a push), with the cost it reaches and how far that is above the
//! re-plan's own optimum; and a whole MPC movement (74 re-plans) with a 0.05 N·m, 50 ms
//! push at 0.7 s. Medians and worst over `repeats` (default 30).

use std::time::Instant;

use regen_core::condition::Condition;
use regen_core::execution::MovementId;
use regen_core::ilqr::{self, Workspace};
use regen_core::reach::{ExecutionMode, ReachSetup, run_movement};
use regen_core::setup::Pulse;

fn stats(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], *v.last().unwrap())
}

fn main() {
    let repeats: usize = std::env::args()
        .nth(1)
        .map_or(30, |a| a.parse().expect("repeats"));
    let mut setup = ReachSetup::default();
    let (cond, target, x0) = (Condition::Vsvd, 0.6, setup.x0());
    let mut ws = Workspace::new(setup.task.steps);

    let mut plan_ms = Vec::new();
    let mut plan = None;
    for _ in 0..repeats {
        let t = Instant::now();
        let p = setup.plan(cond, &x0, target, &mut ws).unwrap();
        plan_ms.push(t.elapsed().as_secs_f64() * 1e3);
        plan = Some(p);
    }
    let plan = plan.unwrap();
    let (med, max) = stats(plan_ms);
    println!(
        "open-loop plan (75 steps, {} iterations): median {med:.2} ms, worst {max:.2} ms",
        plan.iterations
    );

    // A re-plan from one step off the plan: x1 pushed by 0.1 rad/s.
    let n = setup.task.steps;
    let mut x1 = plan.solution.x[1];
    x1[1] += 0.1;
    let warm: Vec<_> = plan.solution.u[1..].to_vec();
    let problem = setup.problem_steps(cond, target, 0.0, n - 1).unwrap();
    let mut options = setup.solver.ilqr.clone();
    options.max_iterations = setup.execution.mpc.max_iterations;
    let mut replan_ms = Vec::new();
    let (mut its, mut cost) = (0, f64::NAN);
    for _ in 0..repeats.max(100) {
        let t = Instant::now();
        let s = ilqr::solve(&problem, &x1, &warm, &options, &mut ws).unwrap();
        replan_ms.push(t.elapsed().as_secs_f64() * 1e3);
        (its, cost) = (s.iterations, s.cost);
    }
    let (med, max) = stats(replan_ms);
    // The re-plan's own optimum, for the cost its iterations reach.
    let tight = ilqr::IlqrOptions {
        tol_cost_rel: 0.0,
        ..setup.solver.ilqr.clone()
    };
    let best = ilqr::solve(&problem, &x1, &warm, &tight, &mut ws)
        .unwrap()
        .cost;
    println!(
        "warm-started re-plan ({} steps, {its} iterations): median {med:.3} ms, worst {max:.3} ms; \
         cost {cost:.12} ({:.2e} above the re-plan's optimum {best:.12})",
        n - 1,
        (cost - best) / best
    );

    setup.execution.mode = ExecutionMode::Mpc;
    setup.execution.disturbance.pulses = vec![Pulse {
        start: 0.7,
        duration: 0.05,
        torque: 0.05,
    }];
    let mut movement_ms = Vec::new();
    let mut last = None;
    for _ in 0..repeats {
        let t = Instant::now();
        let m = run_movement(&setup, cond, &x0, target, MovementId::default(), &mut ws).unwrap();
        movement_ms.push(t.elapsed().as_secs_f64() * 1e3);
        last = Some(m);
    }
    let m = last.unwrap();
    let (med, max) = stats(movement_ms);
    println!(
        "MPC movement ({} re-plans, {:.2} iterations each, {} failures; re-plan mean {:.3} ms, worst {:.3} ms): \
         median {med:.1} ms, worst {max:.1} ms (real time: {:.0} ms)",
        m.replans,
        m.replan_iterations_mean,
        m.replan_failures,
        m.replan_ms_mean,
        m.replan_ms_max,
        setup.duration() * 1e3
    );
}
