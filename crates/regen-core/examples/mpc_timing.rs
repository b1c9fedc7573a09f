//! Timing of MPC re-plans against the open-loop plan (VSVD, packaged set-up, one thread).
//!
//! `cargo run --release -p regen-core --example mpc_timing [repeats]`
//!
//! Prints: the open-loop plan of a movement (0 → 0.6 rad); one warm-started re-plan at the
//! default settings (the remaining 74 steps, `[execution.mpc] max_iterations`, from the
//! state one step after a push), with the cost it reaches and how far that is above the
//! re-plan's own optimum, started both ways (`[execution.mpc] warm_start`: the plan's
//! controls, open loop, and its feedback law from the pushed state), alternating, each by
//! `ilqr::solve_realtime` as MPC re-plans; and a
//! whole MPC movement (74 re-plans) with a 0.05 N·m, 50 ms push at 0.7 s, both ways.
//! Medians and worst over `repeats` (default 30; the re-plans at least 100).

use std::time::Instant;

use regen_core::condition::Condition;
use regen_core::execution::MovementId;
use regen_core::ilqr::{self, Policy, Start, Workspace};
use regen_core::reach::{ExecutionMode, ReachSetup, run_movement};
use regen_core::setup::MpcWarmStart;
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
    let policy = Policy {
        u: &warm,
        x: &plan.solution.x[1..],
        gains: &plan.solution.gains[1..],
    };
    // [controls, policy]: times, iterations, cost.
    let mut replan_ms = [Vec::new(), Vec::new()];
    let mut result = [(0, f64::NAN, f64::NAN); 2];
    for _ in 0..repeats.max(100) {
        for (way, ms) in replan_ms.iter_mut().enumerate() {
            let t = Instant::now();
            // As MPC re-plans: a real-time iteration from either start.
            let start = if way == 0 {
                Start::Controls(&warm)
            } else {
                Start::Policy(&policy)
            };
            let s = ilqr::solve_realtime(&problem, &x1, start, &options, &mut ws).unwrap();
            ms.push(t.elapsed().as_secs_f64() * 1e3);
            result[way] = (s.iterations, s.cost_history[0], s.cost);
        }
    }
    // The re-plan's own optimum, for the cost its iterations reach.
    let tight = ilqr::IlqrOptions {
        tol_cost_rel: 0.0,
        ..setup.solver.ilqr.clone()
    };
    let best = ilqr::solve(&problem, &x1, &warm, &tight, &mut ws)
        .unwrap()
        .cost;
    let mut medians = [0.0; 2];
    for (way, ms) in replan_ms.into_iter().enumerate() {
        let (med, max) = stats(ms);
        medians[way] = med;
        let (its, start, cost) = result[way];
        println!(
            "warm-started re-plan from its {} ({} steps, {its} iterations): median {med:.3} ms, \
             worst {max:.3} ms; cost {start:.6} at the start, {cost:.12} at the end ({:+.2e} \
             against the re-plan's optimum {best:.12})",
            ["controls", "policy"][way],
            n - 1,
            (cost - best) / best
        );
    }
    println!(
        "policy / controls: {:.2} of the median time",
        medians[1] / medians[0]
    );

    setup.execution.mode = ExecutionMode::Mpc;
    setup.execution.disturbance.pulses = vec![Pulse {
        start: 0.7,
        duration: 0.05,
        torque: 0.05,
    }];
    for warm_start in [MpcWarmStart::Controls, MpcWarmStart::Policy] {
        setup.execution.mpc.warm_start = warm_start;
        let mut movement_ms = Vec::new();
        let mut last = None;
        for _ in 0..repeats {
            let t = Instant::now();
            let m =
                run_movement(&setup, cond, &x0, target, MovementId::default(), &mut ws).unwrap();
            movement_ms.push(t.elapsed().as_secs_f64() * 1e3);
            last = Some(m);
        }
        let m = last.unwrap();
        let (med, max) = stats(movement_ms);
        println!(
            "MPC movement, warm start {warm_start:?} ({} re-plans, {:.2} iterations each, {} failures; \
             re-plan mean {:.3} ms, worst {:.3} ms; final error {:.3e} rad, J of the plan {:.6}): \
             median {med:.1} ms, worst {max:.1} ms (real time: {:.0} ms)",
            m.replans,
            m.replan_iterations_mean,
            m.replan_failures,
            m.replan_ms_mean,
            m.replan_ms_max,
            (m.trajectory.states.last().unwrap()[0] - target).abs(),
            m.cost,
            setup.duration() * 1e3
        );
    }
}
