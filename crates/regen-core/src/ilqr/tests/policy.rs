//! `solve_policy`: a solve started from a feedback policy played closed loop.

use super::*;

/// A converged pendulum swing-up from rest, and a start state off its trajectory.
fn swing_up() -> (Pendulum, Solution<2, 1>, Vector2<f64>) {
    let p = pendulum();
    let sol = solve_allocating(
        &p,
        &Vector2::zeros(),
        &vec![Vector1::zeros(); p.n],
        &IlqrOptions::default(),
    )
    .unwrap();
    assert!(sol.status.is_converged());
    (p, sol, Vector2::new(0.05, -0.3))
}

fn policy_of<const NX: usize, const NU: usize>(sol: &Solution<NX, NU>) -> Policy<'_, NX, NU> {
    Policy {
        u: &sol.u,
        x: &sol.x,
        gains: &sol.gains,
    }
}

/// `u_k = clamp(u[k] + gains[k] (x_k − x[k]))` played from `x0`: the controls and the cost.
fn closed_loop(
    p: &Pendulum,
    policy: &Policy<'_, 2, 1>,
    x0: &Vector2<f64>,
) -> (Vec<Vector1<f64>>, f64) {
    let mut x = *x0;
    let u: Vec<_> = (0..p.n)
        .map(|k| {
            let (lo, hi) = p.control_bounds(k);
            let u = clamp(
                &(policy.u[k] + policy.gains[k] * (x - policy.x[k])),
                &lo,
                &hi,
            );
            x = p.step(k, &x, &u);
            u
        })
        .collect();
    let cost = total_cost(p, x0, &u);
    (u, cost)
}

#[test]
fn an_lq_optimal_policy_is_optimal_from_every_start() {
    // Without active bounds the optimal LQ policy is affine in the state: played from
    // another start it is that start's optimum, which its controls alone are not.
    let p = coupled_4x2();
    let x0 = SVector::from([1.0, -0.5, 0.3, 0.0]);
    let sol = solve_allocating(
        &p,
        &x0,
        &vec![SVector::zeros(); p.n],
        &IlqrOptions::default(),
    )
    .unwrap();
    let other = SVector::from([-0.4, 0.8, 0.0, 0.6]);
    let (u_opt, _) = riccati(&p, &other);
    let j_opt = total_cost(&p, &other, &u_opt);
    let mut ws = Workspace::new(p.n);
    let from_policy = solve_policy(
        &p,
        &other,
        &policy_of(&sol),
        &IlqrOptions::default(),
        &mut ws,
    )
    .unwrap();
    let from_controls = solve(&p, &other, &sol.u, &IlqrOptions::default(), &mut ws).unwrap();
    let start = from_policy.cost_history[0];
    println!(
        "J* = {j_opt:.12e}; start from the policy {start:.12e}, from its controls {:.12e}",
        from_controls.cost_history[0]
    );
    assert!((start - j_opt).abs() <= 1e-12 * j_opt, "{start} vs {j_opt}");
    assert!(from_controls.cost_history[0] > j_opt * 1.5);
    assert_eq!(from_policy.status, Status::Converged);
    assert_eq!(from_policy.iterations, 0, "nothing left to do");
    let u_err = from_policy
        .u
        .iter()
        .zip(&u_opt)
        .map(|(a, b)| (a - b).amax())
        .fold(0.0, f64::max);
    assert!(u_err < 1e-10, "{u_err}");
}

#[test]
fn a_policy_played_from_its_own_start_is_its_controls() {
    let (p, sol, _) = swing_up();
    let opts = IlqrOptions::default();
    let mut ws = Workspace::new(p.n);
    // Fewer iterations than it takes, so that the solves have something to do.
    let rough = IlqrOptions {
        max_iterations: 3,
        ..opts.clone()
    };
    let start = solve(
        &p,
        &Vector2::zeros(),
        &vec![Vector1::zeros(); p.n],
        &rough,
        &mut ws,
    )
    .unwrap();
    for s in [&sol, &start] {
        let a = solve_policy(&p, &Vector2::zeros(), &policy_of(s), &opts, &mut ws).unwrap();
        let b = solve(&p, &Vector2::zeros(), &s.u, &opts, &mut ws).unwrap();
        assert_eq!(a, b, "bit for bit");
    }
    // N + 1 reference states (a solution's) or N: the last one is not used.
    let a = solve_policy(
        &p,
        &Vector2::zeros(),
        &Policy {
            x: &sol.x[..p.n],
            ..policy_of(&sol)
        },
        &opts,
        &mut ws,
    )
    .unwrap();
    assert_eq!(
        a,
        solve(&p, &Vector2::zeros(), &sol.u, &opts, &mut ws).unwrap()
    );
}

#[test]
fn from_another_start_the_policy_starts_lower_than_its_controls() {
    let (p, sol, x1) = swing_up();
    let policy = policy_of(&sol);
    let (u_closed, j_closed) = closed_loop(&p, &policy, &x1);
    let j_open = total_cost(&p, &x1, &sol.u);
    assert!(j_closed < 0.5 * j_open, "{j_closed} vs {j_open}");
    let opts = IlqrOptions {
        max_iterations: 2,
        ..IlqrOptions::default()
    };
    let mut ws = Workspace::new(p.n);
    let a = solve_policy(&p, &x1, &policy, &opts, &mut ws).unwrap();
    let b = solve(&p, &x1, &sol.u, &opts, &mut ws).unwrap();
    println!(
        "from x1 = {x1:?}: start {:.6} (policy) vs {:.6} (controls), after 2 iterations {:.9} vs {:.9}",
        a.cost_history[0], b.cost_history[0], a.cost, b.cost
    );
    // The policy's rollout is the start, exactly.
    assert_eq!(a.cost_history[0], j_closed);
    assert_eq!(b.cost_history[0], j_open);
    // (Lower after a few iterations too on the reaching re-plans, `examples/mpc_timing`,
    // but not here: the swing-up from 0.05 rad is 2 iterations from neither optimum.)
    // It is the same as starting from the policy's closed-loop controls, open loop.
    assert_eq!(a, solve(&p, &x1, &u_closed, &opts, &mut ws).unwrap());
}

#[test]
fn a_policy_that_starts_higher_than_its_controls_gives_way_to_them() {
    let (p, sol, x1) = swing_up();
    // Gains of the wrong sign: the feedback drives the deviation up.
    let bad: Vec<_> = sol.gains.iter().map(|g| g * -3.0).collect();
    let policy = Policy {
        gains: &bad,
        ..policy_of(&sol)
    };
    let (_, j_closed) = closed_loop(&p, &policy, &x1);
    let j_open = total_cost(&p, &x1, &sol.u);
    assert!(j_closed > j_open, "{j_closed} vs {j_open}");
    let opts = IlqrOptions::default();
    let mut ws = Workspace::new(p.n);
    let a = solve_policy(&p, &x1, &policy, &opts, &mut ws).unwrap();
    assert_eq!(a, solve(&p, &x1, &sol.u, &opts, &mut ws).unwrap());
    // A tie goes to the policy, which is then the controls (see the test above).
}

#[test]
fn policies_are_checked_against_the_horizon_and_for_finite_values() {
    let (p, sol, x1) = swing_up();
    let opts = IlqrOptions::default();
    let mut ws = Workspace::new(p.n);
    let mut nan_x = sol.x.clone();
    nan_x[7][1] = f64::NAN;
    let mut inf_gain = sol.gains.clone();
    inf_gain[3][(0, 0)] = f64::INFINITY;
    let n = p.n;
    let cases: Vec<(Policy<'_, 2, 1>, &str)> = vec![
        (
            Policy {
                x: &sol.x[..n - 1],
                ..policy_of(&sol)
            },
            "reference states",
        ),
        (
            Policy {
                gains: &sol.gains[..n - 1],
                ..policy_of(&sol)
            },
            "gains",
        ),
        (
            Policy {
                u: &sol.u[..n - 1],
                ..policy_of(&sol)
            },
            "controls given",
        ),
        (
            Policy {
                x: &nan_x,
                ..policy_of(&sol)
            },
            "reference state 7 is not finite",
        ),
        (
            Policy {
                gains: &inf_gain,
                ..policy_of(&sol)
            },
            "gain 3 is not finite",
        ),
    ];
    for (policy, needle) in cases {
        let e = solve_policy(&p, &x1, &policy, &opts, &mut ws).unwrap_err();
        assert!(
            matches!(&e, RegenError::InvalidInput(m) if m.contains(needle)),
            "{needle}: {e}"
        );
        let e = policy_start(&p, &x1, &policy, &mut ws).unwrap_err();
        assert!(
            matches!(&e, RegenError::InvalidInput(m) if m.contains(needle)),
            "policy_start, {needle}: {e}"
        );
    }
}

#[test]
fn policy_start_is_where_solve_policy_starts() {
    let (p, sol, x1) = swing_up();
    let opts = IlqrOptions::default();
    let mut ws = Workspace::new(p.n);
    // Off the policy's trajectory: its closed-loop controls, and `solve` from them is
    // `solve_policy`, bit for bit.
    let policy = policy_of(&sol);
    let start = policy_start(&p, &x1, &policy, &mut ws).unwrap();
    assert_eq!(start, closed_loop(&p, &policy, &x1).0);
    assert_ne!(start, sol.u);
    assert_eq!(
        solve(&p, &x1, &start, &opts, &mut ws).unwrap(),
        solve_policy(&p, &x1, &policy, &opts, &mut ws).unwrap()
    );
    // A policy that would start higher gives way to its controls, there too.
    let bad: Vec<_> = sol.gains.iter().map(|g| g * -3.0).collect();
    let worse = Policy {
        gains: &bad,
        ..policy
    };
    assert_eq!(policy_start(&p, &x1, &worse, &mut ws).unwrap(), sol.u);
}
