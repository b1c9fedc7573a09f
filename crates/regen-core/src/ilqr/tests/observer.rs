//! The per-iteration observer of `solve_observed` and `solve_homotopy_observed`.

use super::*;
use crate::ocp::{solve_homotopy, solve_homotopy_observed};

/// Solve the pendulum swing-up from rest, recording what the observer sees; it returns
/// `keep_going(info)`.
fn observed(keep_going: impl Fn(&IterationInfo) -> bool) -> (Solution<2, 1>, Vec<IterationInfo>) {
    let p = pendulum();
    let mut seen = Vec::new();
    let mut ws = Workspace::new(p.n);
    let sol = solve_observed(
        &p,
        &Vector2::zeros(),
        &vec![Vector1::zeros(); p.n],
        &IlqrOptions::default(),
        &mut ws,
        &mut |info| {
            seen.push(*info);
            keep_going(info)
        },
    )
    .unwrap();
    (sol, seen)
}

#[test]
fn the_observer_sees_every_iteration_and_the_cost_history() {
    let (sol, seen) = observed(|_| true);
    let plain = solve_allocating(
        &pendulum(),
        &Vector2::zeros(),
        &vec![Vector1::zeros(); pendulum().n],
        &IlqrOptions::default(),
    )
    .unwrap();
    assert_eq!(sol, plain, "observing must not change the solve");
    assert_eq!(sol.status, Status::Converged);
    assert!(sol.iterations > 2, "{} iterations", sol.iterations);
    // Strictly increasing: every iteration once, in order.
    let numbers: Vec<usize> = seen.iter().map(|i| i.iteration).collect();
    assert_eq!(numbers, (1..=sol.iterations).collect::<Vec<_>>());
    // The accepted iterations' costs are the history after the initial cost; a rejected
    // one reports step 0 and the unchanged cost.
    let accepted: Vec<f64> = seen
        .iter()
        .filter(|i| i.step > 0.0)
        .map(|i| i.cost)
        .collect();
    assert_eq!(accepted, sol.cost_history[1..]);
    let mut cost = sol.cost_history[0];
    for info in &seen {
        if info.step > 0.0 {
            assert_eq!(info.actual_reduction, cost - info.cost);
            assert!(info.expected_reduction > 0.0, "{info:?}");
        } else {
            assert_eq!((info.cost, info.actual_reduction), (cost, 0.0));
        }
        cost = info.cost;
        assert!(info.projected_gradient.is_finite() && info.regularization >= 0.0);
    }
    let last = seen.last().unwrap();
    assert_eq!(last.projected_gradient, sol.projected_gradient_norm);
    assert_eq!(last.cost, sol.cost);
}

#[test]
fn returning_false_stops_the_solve_with_its_status() {
    let (sol, seen) = observed(|info| info.iteration < 2);
    assert_eq!(sol.status, Status::Stopped);
    assert_eq!(sol.iterations, 2);
    assert_eq!(seen.len(), 2);
    assert_eq!(sol.cost, seen[1].cost);
    assert_eq!(sol.cost, *sol.cost_history.last().unwrap());
    assert!(sol.status.message().contains("callback"), "{}", sol.status);
    assert!(!sol.status.is_converged());
    // The same iterate, gains and all, as a solve limited to two iterations.
    let p = pendulum();
    let limited = solve_allocating(
        &p,
        &Vector2::zeros(),
        &vec![Vector1::zeros(); p.n],
        &IlqrOptions {
            max_iterations: 2,
            ..IlqrOptions::default()
        },
    )
    .unwrap();
    assert_eq!(limited.status, Status::IterationLimit);
    assert_eq!(
        Solution {
            status: Status::Stopped,
            ..limited
        },
        sol
    );
}

#[test]
fn the_homotopy_passes_its_observer_to_every_stage() {
    let p = pendulum();
    let (x0, u0) = (Vector2::zeros(), vec![Vector1::zeros(); p.n]);
    let opts = IlqrOptions::default();
    let schedule = [1.0, 0.0];
    let mut ws = Workspace::new(p.n);
    // Stages that differ in their torque limit, so that the second has work to do.
    let build = |eps: f64| Pendulum {
        u_max: 2.5 + eps,
        ..pendulum()
    };
    let plain = solve_homotopy(build, &schedule, &x0, &u0, &opts, &mut ws).unwrap();
    let mut numbers = Vec::new();
    let observed =
        solve_homotopy_observed(build, &schedule, &x0, &u0, &opts, &mut ws, &mut |info| {
            numbers.push(info.iteration);
            true
        })
        .unwrap();
    assert_eq!(observed.solution, plain.solution);
    assert_eq!(observed.stage_costs, plain.stage_costs);
    assert_eq!(numbers.len(), plain.iterations);
    // The second stage counts from 1 again.
    assert_eq!(
        numbers.iter().filter(|&&i| i == 1).count(),
        2,
        "{numbers:?}"
    );

    let stopped =
        solve_homotopy_observed(build, &schedule, &x0, &u0, &opts, &mut ws, &mut |info| {
            info.iteration < 2
        })
        .unwrap();
    assert_eq!(stopped.solution.status, Status::Stopped);
    assert_eq!(
        stopped.stage_costs.len(),
        1,
        "the homotopy stops with its stage"
    );
    assert_eq!(stopped.iterations, 2);
}
