//! Numerical trouble is a status, invalid input an error.

use super::*;

/// Scalar `x⁺ = x + u` with a choice of pathology.
struct Scalar {
    n: usize,
    nan_step: bool,
    nan_jacobian: bool,
    /// The step returns NaN once `x` exceeds this.
    cliff: f64,
}

impl Problem<1, 1> for Scalar {
    fn horizon(&self) -> usize {
        self.n
    }
    fn step(&self, _k: usize, x: &Vector1<f64>, u: &Vector1<f64>) -> Vector1<f64> {
        if self.nan_step || x[0] > self.cliff {
            Vector1::new(f64::NAN)
        } else {
            x + u
        }
    }
    fn step_linearized(
        &self,
        k: usize,
        x: &Vector1<f64>,
        u: &Vector1<f64>,
    ) -> (Vector1<f64>, SMatrix<f64, 1, 1>, Vector1<f64>) {
        let a = if self.nan_jacobian { f64::NAN } else { 1.0 };
        (
            self.step(k, x, u),
            SMatrix::<f64, 1, 1>::new(a),
            Vector1::new(1.0),
        )
    }
    fn running_cost(&self, _k: usize, _x: &Vector1<f64>, u: &Vector1<f64>) -> f64 {
        0.01 * u[0] * u[0]
    }
    fn running_expansion(
        &self,
        k: usize,
        x: &Vector1<f64>,
        u: &Vector1<f64>,
    ) -> RunningExpansion<1, 1> {
        RunningExpansion {
            l: self.running_cost(k, x, u),
            lx: Vector1::zeros(),
            lu: Vector1::new(0.02 * u[0]),
            lxx: SMatrix::zeros(),
            luu: SMatrix::<f64, 1, 1>::new(0.02),
            lux: SMatrix::zeros(),
        }
    }
    fn terminal_cost(&self, x: &Vector1<f64>) -> f64 {
        0.5 * (x[0] - 3.0).powi(2)
    }
    fn terminal_expansion(&self, x: &Vector1<f64>) -> TerminalExpansion<1> {
        TerminalExpansion {
            l: self.terminal_cost(x),
            lx: Vector1::new(x[0] - 3.0),
            lxx: SMatrix::<f64, 1, 1>::new(1.0),
        }
    }
    fn control_bounds(&self, _k: usize) -> (Vector1<f64>, Vector1<f64>) {
        (Vector1::new(-10.0), Vector1::new(10.0))
    }
}

#[test]
fn non_finite_dynamics_are_a_status_not_a_panic() {
    let opts = IlqrOptions::default();
    let x0 = Vector1::zeros();
    let u0 = vec![Vector1::zeros(); 10];
    let nan_step = Scalar {
        n: 10,
        nan_step: true,
        nan_jacobian: false,
        cliff: f64::INFINITY,
    };
    let sol = solve_allocating(&nan_step, &x0, &u0, &opts).unwrap();
    assert_eq!(sol.status, Status::NonFinite);
    assert_eq!(sol.iterations, 0);
    assert!(cost_gradient(&nan_step, &x0, &u0).is_err());

    let nan_jac = Scalar {
        n: 10,
        nan_step: false,
        nan_jacobian: true,
        cliff: f64::INFINITY,
    };
    let sol = solve_allocating(&nan_jac, &x0, &u0, &opts).unwrap();
    assert_eq!(sol.status, Status::NonFinite);
    assert!(
        sol.gains.iter().all(|g| g[(0, 0)] == 0.0),
        "no NaN gains handed out"
    );
    assert!(sol.u.iter().all(|u| u[0] == 0.0));

    // Dynamics that blow up past x = 1.5 while the cost pulls x to 3: the line search
    // must reject the blown-up steps and still return a finite, improved trajectory.
    let cliff = Scalar {
        n: 10,
        nan_step: false,
        nan_jacobian: false,
        cliff: 1.5,
    };
    let sol = solve_allocating(&cliff, &x0, &u0, &opts).unwrap();
    println!(
        "cliff: {:?} after {} iterations, cost {:.4}",
        sol.status, sol.iterations, sol.cost
    );
    assert!(sol.cost.is_finite() && sol.cost < sol.cost_history[0]);
    assert!(sol.x.iter().all(|x| x[0].is_finite() && x[0] <= 1.5 + 10.0));
    assert!(sol.u.iter().all(|u| u[0].is_finite()));
    for w in sol.cost_history.windows(2) {
        assert!(w[1] <= w[0]);
    }
}

#[test]
fn invalid_input_is_an_error() {
    let p = double_integrator();
    let opts = IlqrOptions::default();
    let x0 = Vector2::new(1.0, 0.0);
    let short = vec![Vector1::zeros(); p.n - 1];
    assert!(matches!(
        solve_allocating(&p, &x0, &short, &opts),
        Err(RegenError::InvalidInput(_))
    ));
    assert!(cost_gradient(&p, &x0, &short).is_err());
    let good = vec![Vector1::zeros(); p.n];
    assert!(solve_allocating(&p, &Vector2::new(f64::NAN, 0.0), &good, &opts).is_err());
    let mut bad_u = good.clone();
    bad_u[7][0] = f64::INFINITY;
    assert!(solve_allocating(&p, &x0, &bad_u, &opts).is_err());
    let mut bad_bounds = double_integrator();
    bad_bounds.lo[0] = 1.0;
    bad_bounds.hi[0] = -1.0;
    assert!(solve_allocating(&bad_bounds, &x0, &good, &opts).is_err());
    let bad_opts = IlqrOptions {
        mu_factor: 1.0,
        ..IlqrOptions::default()
    };
    assert!(solve_allocating(&p, &x0, &good, &bad_opts).is_err());
    let bad_opts = IlqrOptions {
        line_search_steps: vec![],
        ..IlqrOptions::default()
    };
    assert!(solve_allocating(&p, &x0, &good, &bad_opts).is_err());
    let empty = Lq {
        n: 0,
        ..double_integrator()
    };
    assert!(solve_allocating(&empty, &x0, &[], &opts).is_err());
}

#[test]
fn warm_start_is_clamped_and_status_has_a_message() {
    let mut p = double_integrator();
    p.lo[0] = -0.5;
    p.hi[0] = 0.5;
    let sol = solve_allocating(
        &p,
        &Vector2::new(1.0, 0.0),
        &vec![Vector1::new(7.0); p.n],
        &IlqrOptions::default(),
    )
    .unwrap();
    assert!(sol.u.iter().all(|u| u[0].abs() <= 0.5));
    assert!(sol.status.is_converged(), "{}", sol.status);
    assert_eq!(
        Status::LineSearchFailed.to_string(),
        Status::LineSearchFailed.message()
    );
    let one = IlqrOptions {
        max_iterations: 0,
        ..IlqrOptions::default()
    };
    let sol = solve_allocating(
        &p,
        &Vector2::new(1.0, 0.0),
        &vec![Vector1::new(7.0); p.n],
        &one,
    )
    .unwrap();
    assert_eq!(sol.status, Status::IterationLimit);
    assert!(
        sol.u.iter().all(|u| u[0] == 0.5),
        "the clamped warm start comes back"
    );
}

#[test]
fn a_control_within_round_off_of_a_bound_counts_as_clamped() {
    let (lo, hi) = (Vector1::new(-1.0), Vector1::new(1.0));
    // -1 + 1 ulp: what `u + (lo − u)` can give.
    assert_eq!(clamp(&Vector1::new((-1.0f64).next_up()), &lo, &hi)[0], -1.0);
    assert_eq!(clamp(&Vector1::new(1.0f64.next_down()), &lo, &hi)[0], 1.0);
    assert_eq!(clamp(&Vector1::new(-0.9999999), &lo, &hi)[0], -0.9999999);
    // Without the snap this swing-up stalled an ulp off the bound at k = 66, with a
    // projected gradient of 7e-3, and ended in `LineSearchFailed`.
    let p = Pendulum {
        dt: 0.05,
        n: 200,
        u_max: 1.0,
    };
    let sol = solve_allocating(
        &p,
        &Vector2::zeros(),
        &vec![Vector1::zeros(); p.n],
        &IlqrOptions::default(),
    )
    .unwrap();
    assert_eq!(sol.status, Status::Converged);
    assert!(
        sol.projected_gradient_norm < 1e-6,
        "{}",
        sol.projected_gradient_norm
    );
}
