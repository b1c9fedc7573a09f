//! `solve_realtime`: a re-plan that returns the step of its last permitted iteration
//! without linearising along it.

use std::sync::atomic::Ordering;

use super::*;

fn opts(max_iterations: usize) -> IlqrOptions {
    IlqrOptions {
        max_iterations,
        ..IlqrOptions::default()
    }
}

#[test]
fn at_its_limit_it_returns_the_same_step_without_a_last_pass() {
    let p = pendulum();
    let (x0, u0) = (Vector2::zeros(), vec![Vector1::zeros(); p.n]);
    let mut ws = Workspace::new(p.n);
    for max in [1, 2, 3] {
        let full = solve(&p, &x0, &u0, &opts(max), &mut ws).unwrap();
        let rt = solve_realtime(&p, &x0, Start::Controls(&u0), &opts(max), &mut ws).unwrap();
        assert_eq!(full.status, Status::IterationLimit, "{max}");
        assert_eq!(rt.status, Status::IterationLimit);
        assert_eq!(
            (&rt.u, &rt.x, rt.cost, &rt.cost_history, rt.iterations),
            (
                &full.u,
                &full.x,
                full.cost,
                &full.cost_history,
                full.iterations
            )
        );
        assert_eq!(rt.regularization, full.regularization);
        // No gradient at the returned trajectory, and the gains of the pass before: those
        // a solve one iteration shorter makes at its own last iterate.
        assert!(rt.projected_gradient_norm.is_nan() && full.projected_gradient_norm.is_finite());
        let before = solve(&p, &x0, &u0, &opts(max - 1), &mut ws).unwrap();
        assert_eq!((&rt.gains, &rt.k_ff), (&before.gains, &before.k_ff));
        assert_ne!(rt.gains, full.gains);
    }
}

#[test]
fn before_its_limit_it_is_the_plain_solve() {
    let p = pendulum();
    let (x0, u0) = (Vector2::zeros(), vec![Vector1::zeros(); p.n]);
    let mut ws = Workspace::new(p.n);
    let full = solve(&p, &x0, &u0, &IlqrOptions::default(), &mut ws).unwrap();
    assert!(full.status.is_converged() && full.iterations < 300);
    let rt = solve_realtime(
        &p,
        &x0,
        Start::Controls(&u0),
        &IlqrOptions::default(),
        &mut ws,
    );
    assert_eq!(rt.unwrap(), full);
    // And from a policy, as `solve_policy`.
    let x1 = Vector2::new(0.05, -0.3);
    let policy = Policy {
        u: &full.u,
        x: &full.x,
        gains: &full.gains,
    };
    for max in [2, 300] {
        let a = solve_policy(&p, &x1, &policy, &opts(max), &mut ws).unwrap();
        let b = solve_realtime(&p, &x1, Start::Policy(&policy), &opts(max), &mut ws).unwrap();
        assert_eq!(
            (&a.u, a.cost, a.iterations),
            (&b.u, b.cost, b.iterations),
            "{max}"
        );
        assert_eq!(a == b, max == 300, "{max}");
    }
}

#[test]
fn its_last_step_is_rolled_out_without_jacobians() {
    // The packaged reach problem's re-plan of `examples/mpc_timing` (3 iterations; its
    // first step is accepted whole): the returned step has no Jacobians, and nothing is
    // linearised along it after.
    let setup = crate::reach::ReachSetup::default();
    let cond = crate::condition::Condition::Vsvd;
    let n = setup.task.steps;
    let mut ws = Workspace::new(n);
    let plan = setup
        .plan(cond, &setup.x0(), 0.6, &mut ws)
        .unwrap()
        .solution;
    let mut x1 = plan.x[1];
    x1[1] += 0.1;
    let warm = plan.u[1..].to_vec();
    let exact = setup.problem_steps(cond, 0.6, 0.0, n - 1).unwrap();
    let count = |realtime: bool, max: usize| {
        let p = Counted::new(exact.clone(), true);
        let mut ws = Workspace::new(n - 1);
        let sol = if realtime {
            solve_realtime(&p, &x1, Start::Controls(&warm), &opts(max), &mut ws)
        } else {
            solve(&p, &x1, &warm, &opts(max), &mut ws)
        }
        .unwrap();
        (sol, p.linearized.load(Ordering::Relaxed))
    };
    // One full step accepted: the plain solve rolls it out with its Jacobians, the
    // real-time one without (the start's rollout has them in both).
    let (full, lin_full) = count(false, 1);
    let (rt, lin_rt) = count(true, 1);
    assert_eq!((full.cost_history.len(), rt.u), (2, full.u));
    assert_eq!((lin_full, lin_rt), (2 * (n - 1), n - 1));
    // Three: the same controls, a rollout of Jacobians fewer (the last step, a partial one,
    // was rolled out without them either way, and was linearised after it by `solve`).
    let (full, lin_full) = count(false, 3);
    let (rt, lin_rt) = count(true, 3);
    assert_eq!(rt.u, full.u);
    assert_eq!(lin_full - lin_rt, n - 1);
}
