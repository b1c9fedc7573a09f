//! The second-order terms on the reaching problem: the default plan's tail, the same
//! optimum in every mode, and what the problem and its model report.

use crate::condition::Condition;
use crate::ilqr::{self, IlqrOptions, Problem, SecondOrder, Status, StepHessian, Workspace};
use crate::reach::ReachSetup;

/// The default VSVD plan from rest to π/3 (`bounds.u1[1]`) per mode: status, iterations,
/// cost, and the number of second-order passes.
fn plan(mode: SecondOrder, tight: bool) -> (Status, usize, f64, usize) {
    let setup = ReachSetup::default();
    let target = setup.bounds.u1[1];
    let problem = setup.problem(Condition::Vsvd, target, 0.0).unwrap();
    let u0 = setup.initial_controls(Condition::Vsvd, target).unwrap();
    let mut o = IlqrOptions {
        second_order: mode,
        ..setup.solver.ilqr.clone()
    };
    if tight {
        o.tol_cost_rel = 0.0;
        o.tol_grad = 1e-12;
        o.max_iterations = 200;
    }
    let mut passes = 0;
    let s = ilqr::solve_observed(
        &problem,
        &setup.x0(),
        &u0,
        &o,
        &mut Workspace::new(problem.horizon()),
        &mut |i| {
            passes += usize::from(i.second_order_steps > 0);
            true
        },
    )
    .unwrap();
    (s.status, s.iterations, s.cost, passes)
}

#[test]
fn the_default_plan_ends_in_newton_steps_at_the_same_optimum() {
    // The tight Gauss–Newton optimum; Off is the default and stops 3.0e-9 above it (the
    // linear tail's last decrease fell below tol_cost_rel). In the tail mode iterations 14,
    // 17 and 19 are second-order (each after a full step that gained < 1e-5) and it stops
    // on the optimum; Always's first pass meets an indefinite Quu at step 11, so every
    // pass keeps its terms at steps 0–10 only: one more iteration than Off, as close.
    let (_, _, best, _) = plan(SecondOrder::Off, true);
    let gap = |j: f64| (j - best) / best;
    let (status, iterations, off, passes) = plan(SecondOrder::Off, false);
    assert_eq!((status, iterations, passes), (Status::Converged, 22, 0));
    assert!((2e-9..4e-9).contains(&gap(off)), "{}", gap(off));
    let (status, iterations, tail, passes) = plan(SecondOrder::Tail, false);
    assert_eq!((status, iterations, passes), (Status::Converged, 19, 3));
    assert!(gap(tail).abs() < 1e-12, "{}", gap(tail));
    let (status, iterations, always, passes) = plan(SecondOrder::Always, false);
    assert_eq!((status, iterations, passes), (Status::Converged, 23, 23));
    assert!((0.0..5e-9).contains(&gap(always)), "{}", gap(always));
}

#[test]
fn the_reaching_problem_reports_its_model_s_second_order_outputs() {
    let setup = ReachSetup::default();
    let problem = setup.problem(Condition::Vsvd, 0.7, 0.0).unwrap();
    assert_eq!(
        problem.second_order_outputs(),
        [true, true, false, false, false, false]
    );
    let x = crate::models::maccepa::State::from([0.3, 1.2, 0.8, 0.6, 2.0, -1.0]);
    let u = nalgebra::Vector3::new(0.9, 0.7, 0.4);
    let mut from_problem = [StepHessian::zeros(); 2];
    let got = problem.step_linearized_second(3, &x, &u, &mut from_problem);
    let mut from_model = [StepHessian::zeros(); 2];
    let want = problem
        .rk4
        .step_linearized_second(&problem.model, &x, &u, &mut from_model);
    assert_eq!(got, want);
    assert_eq!(got, problem.step_linearized(3, &x, &u));
    assert_eq!(from_problem, from_model);
    assert!(
        from_problem
            .iter()
            .all(|h| h.xx.amax() > 0.0 && h.uu.amax() > 0.0)
    );
}
