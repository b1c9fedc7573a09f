//! The solver's tests: linear-quadratic problems against an independent Riccati
//! recursion and a pendulum swing-up here, kinks and failures in the submodules (kept in
//! `ilqr/` so that they reach private items such as `clamp`).

use nalgebra::{Matrix2, SMatrix, SVector, Vector1, Vector2};

use super::solver::{clamp, reduction_ratio};
use super::*;
use crate::error::RegenError;

mod failures;
mod kinks;
mod observer;
mod policy;
mod realtime;
mod second_order;

// ---------------------------------------------------------------- linear-quadratic

/// `x⁺ = A x + B u`, cost `½xᵀQx + ½uᵀRu + uᵀSx`, terminal `½xᵀQf x`.
struct Lq<const NX: usize, const NU: usize> {
    a: SMatrix<f64, NX, NX>,
    b: SMatrix<f64, NX, NU>,
    q: SMatrix<f64, NX, NX>,
    r: SMatrix<f64, NU, NU>,
    s: SMatrix<f64, NU, NX>,
    qf: SMatrix<f64, NX, NX>,
    n: usize,
    lo: SVector<f64, NU>,
    hi: SVector<f64, NU>,
}

impl<const NX: usize, const NU: usize> Problem<NX, NU> for Lq<NX, NU> {
    fn horizon(&self) -> usize {
        self.n
    }
    fn step(&self, _k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> SVector<f64, NX> {
        self.a * x + self.b * u
    }
    fn step_linearized(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        (self.step(k, x, u), self.a, self.b)
    }
    fn running_cost(&self, _k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        0.5 * x.dot(&(self.q * x)) + 0.5 * u.dot(&(self.r * u)) + u.dot(&(self.s * x))
    }
    fn running_expansion(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> RunningExpansion<NX, NU> {
        RunningExpansion {
            l: self.running_cost(k, x, u),
            lx: self.q * x + self.s.transpose() * u,
            lu: self.r * u + self.s * x,
            lxx: self.q,
            luu: self.r,
            lux: self.s,
        }
    }
    fn terminal_cost(&self, x: &SVector<f64, NX>) -> f64 {
        0.5 * x.dot(&(self.qf * x))
    }
    fn terminal_expansion(&self, x: &SVector<f64, NX>) -> TerminalExpansion<NX> {
        TerminalExpansion {
            l: self.terminal_cost(x),
            lx: self.qf * x,
            lxx: self.qf,
        }
    }
    fn control_bounds(&self, _k: usize) -> (SVector<f64, NU>, SVector<f64, NU>) {
        (self.lo, self.hi)
    }
}

/// Finite-horizon discrete Riccati recursion, independent of the solver:
/// the optimal `u_k = −K_k x_k`, rolled out from `x0`, and the gains `K_k`.
fn riccati<const NX: usize, const NU: usize>(
    p: &Lq<NX, NU>,
    x0: &SVector<f64, NX>,
) -> (Vec<SVector<f64, NU>>, Vec<SMatrix<f64, NU, NX>>) {
    let mut pk = p.qf;
    let mut gains = vec![SMatrix::<f64, NU, NX>::zeros(); p.n];
    for k in (0..p.n).rev() {
        let h = p.r + p.b.transpose() * pk * p.b;
        let g = p.s + p.b.transpose() * pk * p.a;
        let kk = h.try_inverse().unwrap() * g;
        pk = p.q + p.a.transpose() * pk * p.a - g.transpose() * kk;
        pk = (pk + pk.transpose()) * 0.5;
        gains[k] = kk;
    }
    let mut x = *x0;
    let mut u = Vec::new();
    for k in 0..p.n {
        let uk = -gains[k] * x;
        x = p.a * x + p.b * uk;
        u.push(uk);
    }
    (u, gains)
}

fn double_integrator() -> Lq<2, 1> {
    let dt = 0.1;
    Lq {
        a: Matrix2::new(1.0, dt, 0.0, 1.0),
        b: Vector2::new(0.5 * dt * dt, dt),
        q: Matrix2::from_diagonal(&Vector2::new(1.0, 0.1)) * dt,
        r: SMatrix::<f64, 1, 1>::new(0.01 * dt),
        s: SMatrix::<f64, 1, 2>::zeros(),
        qf: Matrix2::from_diagonal(&Vector2::new(100.0, 10.0)),
        n: 50,
        lo: Vector1::new(f64::NEG_INFINITY),
        hi: Vector1::new(f64::INFINITY),
    }
}

fn coupled_4x2() -> Lq<4, 2> {
    let a = SMatrix::<f64, 4, 4>::new(
        1.0, 0.1, 0.02, 0.0, //
        -0.05, 0.98, 0.0, 0.03, //
        0.0, 0.01, 1.01, 0.1, //
        0.02, 0.0, -0.1, 0.97,
    );
    let b = SMatrix::<f64, 4, 2>::new(0.0, 0.01, 0.1, 0.0, 0.0, 0.05, 0.02, 0.1);
    let q = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::from([1.0, 0.5, 2.0, 0.1]));
    let r = SMatrix::<f64, 2, 2>::new(0.2, 0.05, 0.05, 0.1);
    let s = SMatrix::<f64, 2, 4>::new(0.01, 0.0, -0.02, 0.0, 0.0, 0.03, 0.0, 0.01);
    Lq {
        a,
        b,
        q,
        r,
        s,
        qf: q * 10.0,
        n: 50,
        lo: SVector::repeat(-100.0),
        hi: SVector::repeat(100.0),
    }
}

fn check_matches_riccati<const NX: usize, const NU: usize>(p: &Lq<NX, NU>, x0: SVector<f64, NX>) {
    let (u_lqr, k_lqr) = riccati(p, &x0);
    let sol = solve_allocating(
        p,
        &x0,
        &vec![SVector::zeros(); p.n],
        &IlqrOptions::default(),
    )
    .unwrap();
    assert_eq!(sol.status, Status::Converged, "{sol:?}");
    assert!(sol.iterations <= 2, "took {} iterations", sol.iterations);
    let u_err = sol
        .u
        .iter()
        .zip(&u_lqr)
        .map(|(a, b)| (a - b).amax())
        .fold(0.0, f64::max);
    let u_scale = u_lqr.iter().map(|u| u.amax()).fold(0.0, f64::max);
    assert!(
        u_err < 1e-8 * u_scale.max(1.0),
        "controls differ from Riccati by {u_err}"
    );
    // At the optimum the feedback gains are the LQR gains.
    let k_err = sol
        .gains
        .iter()
        .zip(&k_lqr)
        .map(|(a, b)| (a + b).amax())
        .fold(0.0, f64::max);
    assert!(k_err < 1e-8, "gains differ from Riccati by {k_err}");
    assert!(sol.projected_gradient_norm < 1e-9);
    println!(
        "LQ {NX}x{NU}: {} iterations, cost {:.6e}",
        sol.iterations, sol.cost
    );
}

#[test]
fn linear_quadratic_matches_riccati() {
    check_matches_riccati(&double_integrator(), Vector2::new(1.0, -0.5));
    check_matches_riccati(&coupled_4x2(), SVector::from([1.0, -1.0, 0.5, 2.0]));
}

#[test]
fn fixed_control_component_stays_fixed() {
    let mut p = coupled_4x2();
    p.lo[1] = 0.3;
    p.hi[1] = 0.3;
    let x0 = SVector::from([1.0, -1.0, 0.5, 2.0]);
    let sol = solve_allocating(
        &p,
        &x0,
        &vec![SVector::from([0.0, -5.0]); p.n],
        &IlqrOptions::default(),
    )
    .unwrap();
    assert_eq!(sol.status, Status::Converged);
    assert!(sol.u.iter().all(|u| u[1] == 0.3));
    assert!(sol.gains.iter().all(|g| g.row(1).iter().all(|&v| v == 0.0)));
    // The free component is stationary.
    let (_, grad) = cost_gradient(&p, &x0, &sol.u).unwrap();
    assert!(grad.iter().all(|g| g[0].abs() < 1e-8), "{grad:?}");
    assert!(
        grad.iter().any(|g| g[1].abs() > 1e-3),
        "the fixed input should be pushing against its bound"
    );
}

// ---------------------------------------------------------------- pendulum

/// Torque-limited pendulum swing-up, `θ̈ = u − a sin θ − b θ̇`, RK4 with exact Jacobians.
/// The running cost `c (1 + cos θ)` is non-convex, which exercises the regularisation.
struct Pendulum {
    dt: f64,
    n: usize,
    u_max: f64,
}

const A: f64 = 9.81;
const B: f64 = 0.1;
const R: f64 = 0.1;
const C: f64 = 0.5;
const W: f64 = 100.0;

impl Pendulum {
    fn f(x: &Vector2<f64>, u: f64) -> Vector2<f64> {
        Vector2::new(x[1], u - A * x[0].sin() - B * x[1])
    }
    fn fx(x: &Vector2<f64>) -> Matrix2<f64> {
        Matrix2::new(0.0, 1.0, -A * x[0].cos(), -B)
    }
}

impl Problem<2, 1> for Pendulum {
    fn horizon(&self) -> usize {
        self.n
    }
    fn step(&self, k: usize, x: &Vector2<f64>, u: &Vector1<f64>) -> Vector2<f64> {
        self.step_linearized(k, x, u).0
    }
    fn step_linearized(
        &self,
        _k: usize,
        x: &Vector2<f64>,
        u: &Vector1<f64>,
    ) -> (Vector2<f64>, Matrix2<f64>, Vector2<f64>) {
        let (h, u) = (self.dt, u[0]);
        let eye = Matrix2::identity();
        let fu = Vector2::new(0.0, 1.0);
        let k1 = Self::f(x, u);
        let (j1x, j1u) = (Self::fx(x), fu);
        let x2 = x + k1 * (0.5 * h);
        let k2 = Self::f(&x2, u);
        let (j2x, j2u) = (
            Self::fx(&x2) * (eye + j1x * (0.5 * h)),
            Self::fx(&x2) * j1u * (0.5 * h) + fu,
        );
        let x3 = x + k2 * (0.5 * h);
        let k3 = Self::f(&x3, u);
        let (j3x, j3u) = (
            Self::fx(&x3) * (eye + j2x * (0.5 * h)),
            Self::fx(&x3) * j2u * (0.5 * h) + fu,
        );
        let x4 = x + k3 * h;
        let k4 = Self::f(&x4, u);
        let (j4x, j4u) = (
            Self::fx(&x4) * (eye + j3x * h),
            Self::fx(&x4) * j3u * h + fu,
        );
        let next = x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        let ax = eye + (j1x + j2x * 2.0 + j3x * 2.0 + j4x) * (h / 6.0);
        let bu = (j1u + j2u * 2.0 + j3u * 2.0 + j4u) * (h / 6.0);
        (next, ax, bu)
    }
    fn running_cost(&self, _k: usize, x: &Vector2<f64>, u: &Vector1<f64>) -> f64 {
        self.dt * (0.5 * R * u[0] * u[0] + C * (1.0 + x[0].cos()))
    }
    fn running_expansion(
        &self,
        k: usize,
        x: &Vector2<f64>,
        u: &Vector1<f64>,
    ) -> RunningExpansion<2, 1> {
        RunningExpansion {
            l: self.running_cost(k, x, u),
            lx: Vector2::new(-self.dt * C * x[0].sin(), 0.0),
            lu: Vector1::new(self.dt * R * u[0]),
            lxx: Matrix2::new(-self.dt * C * x[0].cos(), 0.0, 0.0, 0.0),
            luu: SMatrix::<f64, 1, 1>::new(self.dt * R),
            lux: SMatrix::<f64, 1, 2>::zeros(),
        }
    }
    fn terminal_cost(&self, x: &Vector2<f64>) -> f64 {
        0.5 * W * ((x[0] - std::f64::consts::PI).powi(2) + x[1] * x[1])
    }
    fn terminal_expansion(&self, x: &Vector2<f64>) -> TerminalExpansion<2> {
        TerminalExpansion {
            l: self.terminal_cost(x),
            lx: Vector2::new(W * (x[0] - std::f64::consts::PI), W * x[1]),
            lxx: Matrix2::identity() * W,
        }
    }
    fn control_bounds(&self, _k: usize) -> (Vector1<f64>, Vector1<f64>) {
        (Vector1::new(-self.u_max), Vector1::new(self.u_max))
    }
}

fn pendulum() -> Pendulum {
    Pendulum {
        dt: 0.05,
        n: 100,
        u_max: 2.5,
    }
}

fn total_cost<P: Problem<NX, NU>, const NX: usize, const NU: usize>(
    p: &P,
    x0: &SVector<f64, NX>,
    u: &[SVector<f64, NU>],
) -> f64 {
    let mut x = *x0;
    let mut j = 0.0;
    for (k, uk) in u.iter().enumerate() {
        j += p.running_cost(k, &x, uk);
        x = p.step(k, &x, uk);
    }
    j + p.terminal_cost(&x)
}

#[test]
fn pendulum_swing_up_is_monotone_feasible_and_stationary() {
    let p = pendulum();
    let x0 = Vector2::zeros();
    let start = std::time::Instant::now();
    let sol = solve_allocating(
        &p,
        &x0,
        &vec![Vector1::zeros(); p.n],
        &IlqrOptions::default(),
    )
    .unwrap();
    let elapsed = start.elapsed();
    println!(
        "pendulum: {:?} after {} iterations ({} accepted) in {elapsed:?}; cost {:.6} → {:.6}, |g|∞ = {:.2e}, μ = {:.1e}, θ_N = {:.4}",
        sol.status,
        sol.iterations,
        sol.cost_history.len() - 1,
        sol.cost_history[0],
        sol.cost,
        sol.projected_gradient_norm,
        sol.regularization,
        sol.x[p.n][0]
    );
    assert_eq!(sol.status, Status::Converged, "{}", sol.status);
    for w in sol.cost_history.windows(2) {
        assert!(w[1] <= w[0], "cost rose: {} → {}", w[0], w[1]);
    }
    assert!(
        sol.cost < 0.1 * sol.cost_history[0],
        "no swing-up: {}",
        sol.cost
    );
    assert!(sol.u.iter().all(|u| u[0] >= -p.u_max && u[0] <= p.u_max));
    assert!(
        sol.u.iter().any(|u| u[0].abs() == p.u_max),
        "expected active torque limits"
    );
    assert!(
        sol.projected_gradient_norm < 1e-5,
        "{}",
        sol.projected_gradient_norm
    );
    // The reported trajectory is the rollout of the reported controls.
    assert_eq!(total_cost(&p, &x0, &sol.u), sol.cost);
    // Stationarity, checked independently of the solver's internals.
    let (j, grad) = cost_gradient(&p, &x0, &sol.u).unwrap();
    assert_eq!(j, sol.cost);
    for (uk, gk) in sol.u.iter().zip(&grad) {
        let g = gk[0];
        let blocked = (uk[0] == -p.u_max && g > 0.0) || (uk[0] == p.u_max && g < 0.0);
        assert!(blocked || g.abs() < 1e-5, "u = {}, g = {g}", uk[0]);
    }
}

#[test]
fn cost_gradient_matches_finite_differences() {
    let p = pendulum();
    let x0 = Vector2::new(0.3, -0.2);
    let u: Vec<Vector1<f64>> = (0..p.n)
        .map(|k| Vector1::new(1.5 * (0.1 * k as f64).sin()))
        .collect();
    let (j, grad) = cost_gradient(&p, &x0, &u).unwrap();
    assert_eq!(j, total_cost(&p, &x0, &u));
    let scale = grad.iter().map(|g| g[0].abs()).fold(0.0, f64::max);
    assert!(scale > 1e-3);
    let h = 1e-6;
    for k in 0..p.n {
        let (mut up, mut dn) = (u.clone(), u.clone());
        up[k][0] += h;
        dn[k][0] -= h;
        let fd = (total_cost(&p, &x0, &up) - total_cost(&p, &x0, &dn)) / (2.0 * h);
        assert!(
            (fd - grad[k][0]).abs() <= 1e-6 * scale,
            "k = {k}: adjoint {} vs fd {fd}",
            grad[k][0]
        );
    }
    // And the Jacobians of the test's RK4 are right, so the check above is meaningful.
    let (xk, uk) = (Vector2::new(0.7, 1.1), Vector1::new(0.4));
    let (_, ax, bu) = p.step_linearized(0, &xk, &uk);
    for i in 0..2 {
        let e = Vector2::from_fn(|r, _| if r == i { h } else { 0.0 });
        let col = (p.step(0, &(xk + e), &uk) - p.step(0, &(xk - e), &uk)) / (2.0 * h);
        assert!((col - ax.column(i)).amax() < 1e-8);
    }
    let col =
        (p.step(0, &xk, &(uk.add_scalar(h))) - p.step(0, &xk, &(uk.add_scalar(-h)))) / (2.0 * h);
    assert!((col - bu).amax() < 1e-8);
}

#[test]
fn warm_start_from_the_solution_converges_at_once() {
    let p = pendulum();
    let x0 = Vector2::zeros();
    let opts = IlqrOptions::default();
    let mut ws = Workspace::new(p.n);
    let first = solve(&p, &x0, &vec![Vector1::zeros(); p.n], &opts, &mut ws).unwrap();
    assert!(first.status.is_converged());
    let again = solve(&p, &x0, &first.u, &opts, &mut ws).unwrap();
    println!(
        "warm start: {:?} after {} iterations, |g|∞ = {:.2e}",
        again.status, again.iterations, again.projected_gradient_norm
    );
    assert!(again.status.is_converged());
    assert!(again.iterations <= 2, "{} iterations", again.iterations);
    assert!(again.cost <= first.cost);
    assert!((again.cost - first.cost).abs() <= 1e-9 * first.cost);
}

#[test]
fn solves_are_deterministic_and_workspaces_reusable() {
    let p = pendulum();
    let x0 = Vector2::zeros();
    let u0 = vec![Vector1::new(0.1); p.n];
    let opts = IlqrOptions::default();
    let a = solve_allocating(&p, &x0, &u0, &opts).unwrap();
    // A workspace sized for another horizon and dirtied by another solve.
    let short = Pendulum {
        n: 37,
        ..pendulum()
    };
    let mut ws = Workspace::new(5);
    solve(&short, &x0, &vec![Vector1::new(-0.3); 37], &opts, &mut ws).unwrap();
    assert_eq!(ws.horizon(), 37);
    let b = solve(&p, &x0, &u0, &opts, &mut ws).unwrap();
    assert_eq!(a, b, "a solve must not depend on the workspace's history");
    let c = solve(&p, &x0, &u0, &opts, &mut ws).unwrap();
    assert_eq!(a, c);
}

/// A problem with its costs declared never negative or not, counting its steps (all of
/// them, and those with Jacobians).
struct Counted<P> {
    p: P,
    non_negative: bool,
    steps: std::sync::atomic::AtomicUsize,
    linearized: std::sync::atomic::AtomicUsize,
}

impl<P> Counted<P> {
    fn new(p: P, non_negative: bool) -> Self {
        Self {
            p,
            non_negative,
            steps: 0.into(),
            linearized: 0.into(),
        }
    }
    fn count(&self) {
        self.steps
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }
}

impl<P: Problem<NX, NU>, const NX: usize, const NU: usize> Problem<NX, NU> for Counted<P> {
    fn horizon(&self) -> usize {
        self.p.horizon()
    }
    fn step(&self, k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> SVector<f64, NX> {
        self.count();
        self.p.step(k, x, u)
    }
    fn step_linearized(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        self.count();
        self.linearized
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.p.step_linearized(k, x, u)
    }
    fn running_cost(&self, k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        self.p.running_cost(k, x, u)
    }
    fn running_expansion(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> RunningExpansion<NX, NU> {
        self.p.running_expansion(k, x, u)
    }
    fn terminal_cost(&self, x: &SVector<f64, NX>) -> f64 {
        self.p.terminal_cost(x)
    }
    fn terminal_expansion(&self, x: &SVector<f64, NX>) -> TerminalExpansion<NX> {
        self.p.terminal_expansion(x)
    }
    fn control_bounds(&self, k: usize) -> (SVector<f64, NU>, SVector<f64, NU>) {
        self.p.control_bounds(k)
    }
    fn costs_non_negative(&self) -> bool {
        self.non_negative
    }
}

#[test]
fn never_negative_costs_end_hopeless_candidates_early_with_the_same_result() {
    // The packaged reach problem (VSFD: no kink in the box), from rest to π/3: its costs
    // are never negative, and its first full steps are rejected.
    let setup = crate::reach::ReachSetup::default();
    let condition = crate::condition::Condition::Vsfd;
    let exact = setup.problem(condition, setup.bounds.u1[1], 0.0).unwrap();
    assert!(exact.costs_non_negative());
    let start = setup
        .initial_controls(condition, setup.bounds.u1[1])
        .unwrap();
    let run = |non_negative| {
        let p = Counted::new(exact.clone(), non_negative);
        let sol = solve_allocating(&p, &setup.x0(), &start, &setup.solver.ilqr).unwrap();
        (sol, p.steps.into_inner())
    };
    let (full, full_steps) = run(false);
    let (early, early_steps) = run(true);
    println!(
        "steps: {full_steps} rolled out in full, {early_steps} ending hopeless candidates early"
    );
    assert_eq!(early, full, "bit for bit");
    assert!(full.status.is_converged());
    assert!(early_steps < full_steps);
}

/// A problem with every running cost lowered by `shift` (a constant: the same minimiser),
/// leaving `costs_non_negative` at its default.
struct Shifted<P> {
    p: P,
    shift: f64,
}

impl<P: Problem<NX, NU>, const NX: usize, const NU: usize> Problem<NX, NU> for Shifted<P> {
    fn horizon(&self) -> usize {
        self.p.horizon()
    }
    fn step(&self, k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> SVector<f64, NX> {
        self.p.step(k, x, u)
    }
    fn step_linearized(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        self.p.step_linearized(k, x, u)
    }
    fn running_cost(&self, k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        self.p.running_cost(k, x, u) - self.shift
    }
    fn running_expansion(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> RunningExpansion<NX, NU> {
        RunningExpansion {
            l: self.running_cost(k, x, u),
            ..self.p.running_expansion(k, x, u)
        }
    }
    fn terminal_cost(&self, x: &SVector<f64, NX>) -> f64 {
        self.p.terminal_cost(x)
    }
    fn terminal_expansion(&self, x: &SVector<f64, NX>) -> TerminalExpansion<NX> {
        self.p.terminal_expansion(x)
    }
    fn control_bounds(&self, k: usize) -> (SVector<f64, NU>, SVector<f64, NU>) {
        self.p.control_bounds(k)
    }
}

#[test]
fn costs_that_may_be_negative_are_rolled_out_whole() {
    // Lowered by a constant, the swing-up's costs go negative: a candidate's cost so far
    // is then no bound on its total, and giving up early would reject good steps.
    let p = pendulum();
    let shifted = Shifted {
        p: pendulum(),
        shift: 1.0,
    };
    assert!(!shifted.costs_non_negative(), "the default");
    let x0 = Vector2::zeros();
    let start = vec![Vector1::zeros(); p.n];
    let opts = IlqrOptions::default();
    let plain = solve_allocating(&p, &x0, &start, &opts).unwrap();
    let low = solve_allocating(&shifted, &x0, &start, &opts).unwrap();
    assert!(low.status.is_converged(), "{:?}", low.status);
    let shift = p.n as f64 * shifted.shift;
    assert!(
        (low.cost + shift - plain.cost).abs() <= 1e-6 * plain.cost,
        "{} vs {}",
        low.cost + shift,
        plain.cost
    );
    // (The controls differ in the swing-up's flat directions, by ~6e-3: a looser stop.)
}

#[test]
fn the_reduction_ratio_is_actual_over_predicted_or_its_sign() {
    assert_eq!(reduction_ratio(3.0, 2.0, 4.0), 0.25);
    assert_eq!(reduction_ratio(3.0, 5.0, 4.0), -0.5);
    // A model that predicts no reduction (or an increase): the sign of the actual one.
    for expected in [0.0, -1.0] {
        assert_eq!(reduction_ratio(3.0, 2.0, expected), 1.0);
        assert_eq!(reduction_ratio(3.0, 5.0, expected), -1.0);
        assert_eq!(reduction_ratio(3.0, 3.0, expected), 0.0);
    }
}
