//! One reach plan from a given start state, traced iteration by iteration with both
//! bound-constrained steps (`step_qp = "stage"` and `"horizon"`), each from the set-up's
//! first cold start: for a movement where the two methods end apart.
//!
//! `cargo run --release -p regen-core --example step_trace COND TARGET X0 [MODE]`
//! (X0: six comma-separated numbers, as `sweep_check` writes them in brackets; MODE the
//! solver's `second_order`, off or newton, default off).

use regen_core::condition::Condition;
use regen_core::ilqr::{self, IlqrOptions, IterationInfo, SecondOrder, StepQp, Workspace};
use regen_core::models::maccepa::State;
use regen_core::reach::ReachSetup;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cond = Condition::from_name(&args[1]).unwrap();
    let target: f64 = args[2].parse().unwrap();
    let x: Vec<f64> = args[3]
        .trim_matches(|c| c == '[' || c == ']')
        .split(',')
        .map(|v| v.trim().parse().unwrap())
        .collect();
    let x0 = State::from_column_slice(&x);
    let mode = match args.get(4).map_or("off", |s| s.as_str()) {
        "newton" => SecondOrder::Newton,
        _ => SecondOrder::Off,
    };
    let setup = ReachSetup::default();
    let problem = setup.problem(cond, target, 0.0).unwrap();
    let u0 = setup.initial_controls(cond, target).unwrap();
    for step_qp in [StepQp::Stage, StepQp::Horizon] {
        let opts = IlqrOptions {
            step_qp,
            second_order: if step_qp == StepQp::Stage {
                SecondOrder::Off
            } else {
                mode
            },
            ..setup.solver.ilqr.clone()
        };
        println!("{}:", step_qp.name());
        let mut observer = |i: &IterationInfo| {
            println!(
                "  {:3} J={:.13} a={:.3} mu={:.1e} expected={:.3e} actual={:.3e} pg={:.2e} second={}",
                i.iteration,
                i.cost,
                i.step,
                i.regularization,
                i.expected_reduction,
                i.actual_reduction,
                i.projected_gradient,
                i.second_order_steps
            );
            true
        };
        let mut ws = Workspace::new(u0.len());
        let s = ilqr::solve_observed(&problem, &x0, &u0, &opts, &mut ws, &mut observer).unwrap();
        println!(
            "  -> {} after {} iterations, J = {:.13}, projected gradient {:.2e}",
            s.status.name(),
            s.iterations,
            s.cost,
            s.projected_gradient_norm
        );
    }
}
