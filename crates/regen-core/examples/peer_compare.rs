//! Our side of a side-by-side timing against a compiled box-iLQR on the same kind of
//! problem: the packaged reach set-up with one RK4 step per interval (`task.substeps = 1`),
//! the linear damper (`damper.u_r = "linear"`), `[solver.ilqr] tol_cost_rel = TOL`, one
//! thread; 20 trials × 25 consecutive targets (the set-up's own draw), each movement planned
//! from rest-or-where-the-last-plan-ended with the fixed-impedance start, only the solves
//! timed.
//!
//! `cargo run --release -p regen-core --example peer_compare [COND [TOL [REPEATS [MODE [SUB [STEP_QP]]]]]]`
//! (COND: FSVD, VSFD or VSVD; default VSVD, 1e-6, 3: the time is the median of the
//! repeats; MODE: the solver's `second_order`, off, tail, always or newton, default off;
//! SUB: RK4 sub-steps per interval, default 1; STEP_QP: stage or horizon, default stage).
//! Prints the mean iterations, the mean time per solve and the total. With
//! `PEER_TARGETS=FILE` it also writes the 500 targets there, one a line, trial-major (the
//! reference planner's `TARGETS`).

use std::time::Instant;

use regen_core::condition::Condition;
use regen_core::damping::SwitchOver;
use regen_core::ilqr::{SecondOrder, StepQp, Workspace};
use regen_core::reach::ReachSetup;
use regen_core::targets::draw_targets;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cond = Condition::from_name(args.get(1).map_or("VSVD", |s| s.as_str())).unwrap();
    let tol: f64 = args.get(2).map_or(1e-6, |s| s.parse().unwrap());
    let repeats: usize = args.get(3).map_or(3, |s| s.parse().unwrap());
    let mut setup = ReachSetup::default();
    setup.task.substeps = args.get(5).map_or(1, |s| s.parse().unwrap());
    setup.damper.u_r = SwitchOver::Linear;
    setup.solver.ilqr.tol_cost_rel = tol;
    setup.solver.ilqr.second_order = match args.get(4).map_or("off", |s| s.as_str()) {
        "tail" => SecondOrder::Tail,
        "always" => SecondOrder::Always,
        "newton" => SecondOrder::Newton,
        _ => SecondOrder::Off,
    };
    setup.solver.ilqr.step_qp = match args.get(6).map_or("stage", |s| s.as_str()) {
        "horizon" => StepQp::Horizon,
        _ => StepQp::Stage,
    };
    let t = &setup.targets;
    let targets = draw_targets(&t.spec(setup.task.x0[0]), t.seed, t.trials, t.per_trial).unwrap();
    if let Ok(file) = std::env::var("PEER_TARGETS") {
        let lines: Vec<String> = targets
            .iter()
            .flatten()
            .map(|q| format!("{q:.17e}"))
            .collect();
        std::fs::write(file, lines.join("\n") + "\n").unwrap();
    }
    let mut ws = Workspace::new(setup.task.steps);
    let mut runs = Vec::new();
    let (mut iterations, mut solves, mut cost) = (0, 0, 0.0);
    for _ in 0..repeats {
        let (mut total, mut its, mut n, mut j) = (0.0, 0, 0, 0.0);
        for trial in &targets {
            let mut x = setup.x0();
            for &q in trial {
                let started = Instant::now();
                let plan = setup.plan(cond, &x, q, &mut ws).unwrap();
                total += started.elapsed().as_secs_f64();
                its += plan.iterations;
                n += 1;
                j += plan.solution.cost;
                x = *plan.solution.x.last().unwrap();
            }
        }
        runs.push(total);
        (iterations, solves, cost) = (its, n, j);
    }
    runs.sort_by(f64::total_cmp);
    let total = runs[runs.len() / 2];
    println!(
        "{} substeps={} u_r=linear tol={tol:e} second_order={:?} step_qp={:?}: {solves} solves, mean iters={:.1}, mean solve={:.3} ms, \
         per-iter={:.1} us, total={:.3} s (median of {repeats}), mean J={:.4}",
        cond.name(),
        setup.task.substeps,
        setup.solver.ilqr.second_order,
        setup.solver.ilqr.step_qp,
        iterations as f64 / solves as f64,
        total / solves as f64 * 1e3,
        total / iterations as f64 * 1e6,
        total,
        cost / solves as f64
    );
}
