//! The bound-constrained step of the planner side by side in one run: the per-stage box
//! QP (`step_qp = "stage"`, Gauss–Newton: the planner before the whole-horizon step) and the
//! whole-horizon one (`"horizon"`), each Gauss–Newton (`second_order = "off"`) and Newton
//! where convex (`"newton"`), on single reach plans from rest.
//!
//! `cargo run --release -p regen-core --example step_compare [REPEATS [STEPS...]]`
//! (default 5 repeats; STEPS: horizons for the default VSVD plan, default 75 only, its
//! duration kept). Prints per plan and method: iterations, cost, the relative difference
//! to the per-stage Gauss–Newton plan's cost, the median time per solve and per
//! iteration and step (the repeats take the methods in turn).

use std::f64::consts::{FRAC_PI_3, FRAC_PI_4, FRAC_PI_6};
use std::time::Instant;

use regen_core::condition::Condition;
use regen_core::ilqr::{self, IlqrOptions, Problem, SecondOrder, StepQp, Workspace};
use regen_core::reach::ReachSetup;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let repeats: usize = args.get(1).map_or(5, |s| s.parse().unwrap());
    let horizons: Vec<usize> = if args.len() > 2 {
        args[2..].iter().map(|s| s.parse().unwrap()).collect()
    } else {
        vec![75]
    };
    let methods = [
        ("stage GN", StepQp::Stage, SecondOrder::Off),
        ("stage tail", StepQp::Stage, SecondOrder::Tail),
        ("horizon GN", StepQp::Horizon, SecondOrder::Off),
        ("horizon newton", StepQp::Horizon, SecondOrder::Newton),
    ];
    let mut plans = vec![];
    for &steps in &horizons {
        plans.push((Condition::Vsvd, FRAC_PI_3, steps));
    }
    if horizons == [75] {
        plans.extend([
            (Condition::Vsvd, FRAC_PI_6, 75),
            (Condition::Vsvd, -FRAC_PI_4, 75),
            (Condition::Vsfd, FRAC_PI_3, 75),
            (Condition::Fsvd, FRAC_PI_3, 75),
        ]);
    }
    println!(
        "plan\tsteps\tmethod\titerations\tstatus\tcost\trel_to_stage_gn\tms_per_solve\tus_per_iter_step"
    );
    for (cond, target, steps) in plans {
        let mut setup = ReachSetup::default();
        let duration = setup.task.steps as f64 * setup.task.dt;
        setup.task.steps = steps;
        setup.task.dt = duration / steps as f64;
        let problem = setup.problem(cond, target, 0.0).unwrap();
        let x0 = setup.x0();
        let u0 = setup.initial_controls(cond, target).unwrap();
        let n = problem.horizon();
        let options: Vec<IlqrOptions> = methods
            .iter()
            .map(|&(_, step_qp, second_order)| IlqrOptions {
                step_qp,
                second_order,
                ..setup.solver.ilqr.clone()
            })
            .collect();
        // The repeats take the methods in turn, so a change of the machine's load falls on
        // every method alike.
        let mut ws = Workspace::new(n);
        let mut times = vec![Vec::new(); methods.len()];
        let mut last = vec![None; methods.len()];
        for _ in 0..repeats {
            for (m, opts) in options.iter().enumerate() {
                let t = Instant::now();
                let s = ilqr::solve(&problem, &x0, &u0, opts, &mut ws).unwrap();
                times[m].push(t.elapsed().as_secs_f64());
                last[m] = Some(s);
            }
        }
        let base = last[0].as_ref().unwrap().cost;
        for (m, (name, _, _)) in methods.iter().enumerate() {
            times[m].sort_by(f64::total_cmp);
            let t = times[m][times[m].len() / 2];
            let s = last[m].as_ref().unwrap();
            println!(
                "{} {:.4}\t{n}\t{name}\t{}\t{}\t{:.13}\t{:+.2e}\t{:.3}\t{:.2}",
                cond.name(),
                target,
                s.iterations,
                s.status.name(),
                s.cost,
                (s.cost - base) / base,
                t * 1e3,
                t * 1e6 / (s.iterations.max(1) * n) as f64
            );
        }
    }
}
