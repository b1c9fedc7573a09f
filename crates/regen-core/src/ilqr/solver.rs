//! The iLQR iteration: backward pass (Q-function, box-QP, gains), forward pass with a
//! backtracking line search, Levenberg–Marquardt regularisation on `Quu` with Tassa's
//! adaptive schedule (`iLQG.m`, `regType = 1`), and an exact adjoint gradient for the
//! stopping test.

use std::fmt;

use nalgebra::{SMatrix, SVector};

use super::boxqp::{BoxQpOptions, box_qp};
use super::{Problem, RunningExpansion, TerminalExpansion};
use crate::error::{RegenError, Result, check_finite, check_non_negative, check_positive};

/// Options of [`solve`]; the defaults follow `iLQG.m` except where noted.
#[derive(Debug, Clone, PartialEq)]
pub struct IlqrOptions {
    /// Forward passes (accepted or not) before giving up.
    pub max_iterations: usize,
    /// Converged when an accepted step lowers the cost by less than this, relative to it.
    pub tol_cost_rel: f64,
    /// Converged when the projected gradient `∂J/∂u` has an inf-norm below this.
    pub tol_grad: f64,
    /// Initial regularisation `μ` of `Quu`. Tassa starts at 1; we start unregularised,
    /// because `μ` is not scale-free and a Gauss–Newton backward pass on a convex cost
    /// needs none: linear-quadratic problems then converge in one step.
    pub mu_init: f64,
    /// Below this, a decrease sets `μ` to zero; an increase starts from at least this.
    pub mu_min: f64,
    /// Give up (`RegularizationLimit` / `LineSearchFailed`) once `μ` exceeds this.
    pub mu_max: f64,
    /// Base factor of the adaptive schedule (`lambdaFactor`).
    pub mu_factor: f64,
    /// Step sizes tried in order by the line search (`10^linspace(0, -3, 11)`).
    pub line_search_steps: Vec<f64>,
    /// A step is accepted when actual / expected reduction exceeds this (`zMin`). Tassa
    /// uses 0; a small positive value keeps round-off-level "decreases" from counting.
    pub min_reduction_ratio: f64,
    /// Options of the per-step box QP.
    pub box_qp: BoxQpOptions,
}

impl Default for IlqrOptions {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            tol_cost_rel: 1e-9,
            tol_grad: 1e-6,
            mu_init: 0.0,
            mu_min: 1e-6,
            mu_max: 1e10,
            mu_factor: 1.6,
            line_search_steps: (0..11).map(|i| 10f64.powf(-0.3 * i as f64)).collect(),
            min_reduction_ratio: 1e-4,
            box_qp: BoxQpOptions::default(),
        }
    }
}

impl IlqrOptions {
    pub fn validate(&self) -> Result<()> {
        check_non_negative("tol_cost_rel", self.tol_cost_rel)?;
        check_non_negative("tol_grad", self.tol_grad)?;
        check_non_negative("mu_init", self.mu_init)?;
        check_positive("mu_min", self.mu_min)?;
        check_finite("mu_max", self.mu_max)?;
        if self.mu_max <= self.mu_min {
            return Err(RegenError::InvalidParameter {
                name: "mu_max".into(),
                value: self.mu_max,
                reason: format!("must exceed mu_min = {}", self.mu_min),
            });
        }
        if !(self.mu_factor > 1.0 && self.mu_factor.is_finite()) {
            return Err(RegenError::InvalidParameter {
                name: "mu_factor".into(),
                value: self.mu_factor,
                reason: "must be finite and > 1".into(),
            });
        }
        if self.line_search_steps.is_empty() {
            return Err(RegenError::InvalidInput("line_search_steps must not be empty".into()));
        }
        for &a in &self.line_search_steps {
            if !(a > 0.0 && a <= 1.0) {
                return Err(RegenError::InvalidParameter {
                    name: "line_search_steps".into(),
                    value: a,
                    reason: "every step must lie in (0, 1]".into(),
                });
            }
        }
        check_finite("min_reduction_ratio", self.min_reduction_ratio)
    }
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// The relative cost change, the projected gradient or the predicted reduction is
    /// below its tolerance.
    Converged,
    /// `max_iterations` forward passes were made without converging.
    IterationLimit,
    /// No step size lowered the cost, even with `μ` raised to `mu_max`.
    LineSearchFailed,
    /// The initial rollout, or a linearisation / backward pass, produced NaN or infinity.
    NonFinite,
    /// `Quu + μI` stayed indefinite up to `μ = mu_max`.
    RegularizationLimit,
}

impl Status {
    pub fn message(self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::IterationLimit => "iteration limit reached before convergence",
            Status::LineSearchFailed => "line search failed: no step lowered the cost even at maximum regularisation",
            Status::NonFinite => "non-finite values in the rollout, the linearisation or the backward pass",
            Status::RegularizationLimit => "Quu stayed indefinite up to the maximum regularisation",
        }
    }

    pub fn is_converged(self) -> bool {
        self == Status::Converged
    }
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.message())
    }
}

/// Result of [`solve`]. `x` and `u` are the last accepted trajectory (the warm start if no
/// step was accepted). `gains` are the feedback gains of the last backward pass, made
/// on that trajectory whenever the status is `Converged` or `IterationLimit`, so
/// `u_k + K_k (x − x_k)` is a local tracking law; `k_ff` is that pass's feed-forward
/// correction (≈ 0 at convergence). Both are zero when the last backward pass failed.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution<const NX: usize, const NU: usize> {
    pub status: Status,
    /// N + 1 states, `x[0] = x0`.
    pub x: Vec<SVector<f64, NX>>,
    /// N controls, within the bounds.
    pub u: Vec<SVector<f64, NU>>,
    pub k_ff: Vec<SVector<f64, NU>>,
    pub gains: Vec<SMatrix<f64, NU, NX>>,
    pub cost: f64,
    /// The initial cost, then the cost after each accepted step (non-increasing).
    pub cost_history: Vec<f64>,
    /// Forward passes made (accepted or rejected).
    pub iterations: usize,
    /// Inf-norm of the projected `∂J/∂u` at the returned trajectory (NaN if never computed).
    pub projected_gradient_norm: f64,
    /// `μ` at the end.
    pub regularization: f64,
}

/// Buffers of one solve, sized to the horizon once and reused by later solves of the
/// same horizon, so the iteration itself never allocates.
#[derive(Debug, Clone)]
pub struct Workspace<const NX: usize, const NU: usize> {
    x: Vec<SVector<f64, NX>>,
    u: Vec<SVector<f64, NU>>,
    x_new: Vec<SVector<f64, NX>>,
    u_new: Vec<SVector<f64, NU>>,
    fx: Vec<SMatrix<f64, NX, NX>>,
    fu: Vec<SMatrix<f64, NX, NU>>,
    running: Vec<RunningExpansion<NX, NU>>,
    terminal: TerminalExpansion<NX>,
    k_ff: Vec<SVector<f64, NU>>,
    gains: Vec<SMatrix<f64, NU, NX>>,
    lo: Vec<SVector<f64, NU>>,
    hi: Vec<SVector<f64, NU>>,
    grad: Vec<SVector<f64, NU>>,
}

/// Outcome of one backward pass.
enum Backward {
    /// Expected reduction terms `[Σ kᵀQu, ½ Σ kᵀQuu k]`.
    Done([f64; 2]),
    NotPositiveDefinite,
    NonFinite,
}

#[inline]
fn clamp<const N: usize>(u: &SVector<f64, N>, lo: &SVector<f64, N>, hi: &SVector<f64, N>) -> SVector<f64, N> {
    SVector::from_fn(|i, _| u[i].max(lo[i]).min(hi[i]))
}

#[inline]
fn all_finite<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> bool {
    m.iter().all(|v| v.is_finite())
}

#[inline]
fn symmetrize<const N: usize>(m: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (m + m.transpose()) * 0.5
}

impl<const NX: usize, const NU: usize> Workspace<NX, NU> {
    pub fn new(horizon: usize) -> Self {
        let mut ws = Self {
            x: Vec::new(),
            u: Vec::new(),
            x_new: Vec::new(),
            u_new: Vec::new(),
            fx: Vec::new(),
            fu: Vec::new(),
            running: Vec::new(),
            terminal: TerminalExpansion::zeros(),
            k_ff: Vec::new(),
            gains: Vec::new(),
            lo: Vec::new(),
            hi: Vec::new(),
            grad: Vec::new(),
        };
        ws.resize(horizon);
        ws
    }

    /// The horizon the buffers are sized for.
    pub fn horizon(&self) -> usize {
        self.u.len()
    }

    /// Resize every buffer to `n` intervals (a no-op when already that size).
    fn resize(&mut self, n: usize) {
        if self.u.len() == n && self.x.len() == n + 1 {
            return;
        }
        let (zx, zu) = (SVector::<f64, NX>::zeros(), SVector::<f64, NU>::zeros());
        self.x.resize(n + 1, zx);
        self.x_new.resize(n + 1, zx);
        self.u.resize(n, zu);
        self.u_new.resize(n, zu);
        self.fx.resize(n, SMatrix::zeros());
        self.fu.resize(n, SMatrix::zeros());
        self.running.resize(n, RunningExpansion::zeros());
        self.k_ff.resize(n, zu);
        self.gains.resize(n, SMatrix::zeros());
        self.lo.resize(n, zu);
        self.hi.resize(n, zu);
        self.grad.resize(n, zu);
    }

    /// Roll `self.u` out from `x0` into `self.x`; the cost, or `+∞` on a blow-up
    /// (the states after it are then NaN).
    fn rollout<P: Problem<NX, NU> + ?Sized>(&mut self, problem: &P, x0: &SVector<f64, NX>) -> f64 {
        let n = self.u.len();
        self.x[0] = *x0;
        let mut cost = 0.0;
        for k in 0..n {
            cost += problem.running_cost(k, &self.x[k], &self.u[k]);
            let next = problem.step(k, &self.x[k], &self.u[k]);
            if !(cost.is_finite() && all_finite(&next)) {
                self.x[k + 1..].fill(SVector::repeat(f64::NAN));
                return f64::INFINITY;
            }
            self.x[k + 1] = next;
        }
        cost += problem.terminal_cost(&self.x[n]);
        if cost.is_finite() { cost } else { f64::INFINITY }
    }

    /// Closed-loop rollout `û = clamp(u + α k + K (x̂ − x))` into `x_new`, `u_new`;
    /// the cost, or `+∞` on a blow-up.
    fn forward_pass<P: Problem<NX, NU> + ?Sized>(&mut self, problem: &P, x0: &SVector<f64, NX>, alpha: f64) -> f64 {
        let n = self.u.len();
        self.x_new[0] = *x0;
        let mut cost = 0.0;
        for k in 0..n {
            let du = self.k_ff[k] * alpha + self.gains[k] * (self.x_new[k] - self.x[k]);
            let u = clamp(&(self.u[k] + du), &self.lo[k], &self.hi[k]);
            self.u_new[k] = u;
            cost += problem.running_cost(k, &self.x_new[k], &u);
            let next = problem.step(k, &self.x_new[k], &u);
            if !(cost.is_finite() && all_finite(&next)) {
                return f64::INFINITY;
            }
            self.x_new[k + 1] = next;
        }
        cost += problem.terminal_cost(&self.x_new[n]);
        if cost.is_finite() { cost } else { f64::INFINITY }
    }

    /// Dynamics Jacobians and cost expansions along the current trajectory.
    fn linearize<P: Problem<NX, NU> + ?Sized>(&mut self, problem: &P) {
        let n = self.u.len();
        for k in 0..n {
            let (_, fx, fu) = problem.step_linearized(k, &self.x[k], &self.u[k]);
            self.fx[k] = fx;
            self.fu[k] = fu;
            self.running[k] = problem.running_expansion(k, &self.x[k], &self.u[k]);
        }
        self.terminal = problem.terminal_expansion(&self.x[n]);
    }

    /// Adjoint recursion for `∂J/∂u_k` into `self.grad`:
    /// `λ_N = ∇φ`, `g_k = l_u + f_uᵀ λ_{k+1}`, `λ_k = l_x + f_xᵀ λ_{k+1}`.
    fn adjoint_gradient(&mut self) {
        let mut lambda = self.terminal.lx;
        for k in (0..self.u.len()).rev() {
            let e = &self.running[k];
            self.grad[k] = e.lu + self.fu[k].tr_mul(&lambda);
            lambda = e.lx + self.fx[k].tr_mul(&lambda);
        }
    }

    /// Inf-norm of the gradient with the components that the bounds block removed;
    /// NaN if any component is not finite.
    fn projected_gradient_norm(&self) -> f64 {
        let mut norm: f64 = 0.0;
        for k in 0..self.u.len() {
            let (g, u, lo, hi) = (&self.grad[k], &self.u[k], &self.lo[k], &self.hi[k]);
            for i in 0..NU {
                if !g[i].is_finite() {
                    return f64::NAN;
                }
                let blocked = lo[i] == hi[i] || (u[i] == lo[i] && g[i] > 0.0) || (u[i] == hi[i] && g[i] < 0.0);
                if !blocked {
                    norm = norm.max(g[i].abs());
                }
            }
        }
        norm
    }

    /// Riccati-like sweep producing `k_ff`, `gains` and the expected reduction.
    fn backward_pass(&mut self, mu: f64, qp_options: &BoxQpOptions) -> Backward {
        let mut vx = self.terminal.lx;
        let mut vxx = symmetrize(&self.terminal.lxx);
        let mut dv = [0.0; 2];
        let eye = SMatrix::<f64, NU, NU>::identity();
        for k in (0..self.u.len()).rev() {
            let (fx, fu, e) = (&self.fx[k], &self.fu[k], &self.running[k]);
            let fu_vxx = fu.tr_mul(&vxx);
            let qx = e.lx + fx.tr_mul(&vx);
            let qu = e.lu + fu.tr_mul(&vx);
            let qxx = e.lxx + fx.tr_mul(&(vxx * fx));
            let qux = e.lux + fu_vxx * fx;
            let quu = symmetrize(&(e.luu + fu_vxx * fu));
            let quu_reg = quu + eye * mu;

            // Steps keep u + k inside the bounds.
            let lower = self.lo[k] - self.u[k];
            let upper = self.hi[k] - self.u[k];
            let qp = box_qp(&quu_reg, &qu, &lower, &upper, &self.k_ff[k], qp_options);
            if !qp.status.is_success() {
                return if all_finite(&quu_reg) { Backward::NotPositiveDefinite } else { Backward::NonFinite };
            }
            let kk = qp.x;
            let gain = -qp.solve_free(&qux);

            dv[0] += kk.dot(&qu);
            dv[1] += 0.5 * kk.dot(&(quu * kk));
            // Tassa's update with the unregularised Quu.
            let quu_k = quu * kk;
            vx = qx + gain.tr_mul(&quu_k) + gain.tr_mul(&qu) + qux.tr_mul(&kk);
            vxx = symmetrize(&(qxx + gain.tr_mul(&(quu * gain)) + gain.tr_mul(&qux) + qux.tr_mul(&gain)));
            if !(all_finite(&kk) && all_finite(&gain) && all_finite(&vx) && all_finite(&vxx)) {
                return Backward::NonFinite;
            }
            self.k_ff[k] = kk;
            self.gains[k] = gain;
        }
        if dv[0].is_finite() && dv[1].is_finite() { Backward::Done(dv) } else { Backward::NonFinite }
    }

    fn solution(&self, status: Status, cost: f64, cost_history: Vec<f64>, iterations: usize, grad: f64, mu: f64) -> Solution<NX, NU> {
        let failed_pass = matches!(status, Status::NonFinite | Status::RegularizationLimit);
        let n = self.u.len();
        Solution {
            status,
            x: self.x.clone(),
            u: self.u.clone(),
            k_ff: if failed_pass { vec![SVector::zeros(); n] } else { self.k_ff.clone() },
            gains: if failed_pass { vec![SMatrix::zeros(); n] } else { self.gains.clone() },
            cost,
            cost_history,
            iterations,
            projected_gradient_norm: grad,
            regularization: mu,
        }
    }
}

/// Validate the inputs and load horizon, bounds and the clamped warm start into `ws`.
fn prepare<P: Problem<NX, NU> + ?Sized, const NX: usize, const NU: usize>(
    problem: &P,
    x0: &SVector<f64, NX>,
    u_init: &[SVector<f64, NU>],
    ws: &mut Workspace<NX, NU>,
    clamp_to_bounds: bool,
) -> Result<()> {
    let n = problem.horizon();
    if n == 0 {
        return Err(RegenError::InvalidInput("the horizon must be at least one interval".into()));
    }
    if u_init.len() != n {
        return Err(RegenError::InvalidInput(format!("{} controls given for a horizon of {n} intervals", u_init.len())));
    }
    if !all_finite(x0) {
        return Err(RegenError::InvalidInput(format!("x0 is not finite: {:?}", x0.as_slice())));
    }
    if let Some(k) = u_init.iter().position(|u| !all_finite(u)) {
        return Err(RegenError::InvalidInput(format!("control {k} is not finite: {:?}", u_init[k].as_slice())));
    }
    ws.resize(n);
    for k in 0..n {
        let (lo, hi) = problem.control_bounds(k);
        for i in 0..NU {
            if !(lo[i] <= hi[i] && lo[i] < f64::INFINITY && hi[i] > f64::NEG_INFINITY) {
                return Err(RegenError::InvalidInput(format!(
                    "control bounds at step {k}, component {i} are empty or invalid: [{}, {}]",
                    lo[i], hi[i]
                )));
            }
        }
        ws.lo[k] = lo;
        ws.hi[k] = hi;
        ws.u[k] = if clamp_to_bounds { clamp(&u_init[k], &lo, &hi) } else { u_init[k] };
    }
    ws.k_ff.fill(SVector::zeros());
    ws.gains.fill(SMatrix::zeros());
    Ok(())
}

/// Minimise the problem's cost from `x0`, warm-started at `u_init` (clamped to the
/// bounds). `Err` only for invalid input; numerical trouble ends in a [`Status`].
/// Deterministic: identical inputs give bit-identical results.
pub fn solve<P: Problem<NX, NU> + ?Sized, const NX: usize, const NU: usize>(
    problem: &P,
    x0: &SVector<f64, NX>,
    u_init: &[SVector<f64, NU>],
    options: &IlqrOptions,
    ws: &mut Workspace<NX, NU>,
) -> Result<Solution<NX, NU>> {
    options.validate()?;
    prepare(problem, x0, u_init, ws, true)?;

    let mut mu = options.mu_init;
    let mut dmu = 1.0;
    let f = options.mu_factor;
    let increase = |mu: &mut f64, dmu: &mut f64| {
        *dmu = (*dmu * f).max(f);
        *mu = (*mu * *dmu).max(options.mu_min);
    };
    let decrease = |mu: &mut f64, dmu: &mut f64| {
        *dmu = (*dmu / f).min(1.0 / f);
        *mu = if *mu > options.mu_min { *mu * *dmu } else { 0.0 };
    };

    let mut cost = ws.rollout(problem, x0);
    let mut history = Vec::with_capacity(options.max_iterations + 1);
    history.push(cost);
    if !cost.is_finite() {
        return Ok(ws.solution(Status::NonFinite, cost, history, 0, f64::NAN, mu));
    }

    let mut iterations = 0;
    let mut grad_norm = f64::NAN;
    let mut relinearize = true;
    let mut cost_converged = false;
    let status = 'outer: loop {
        if relinearize {
            ws.linearize(problem);
            ws.adjoint_gradient();
            grad_norm = ws.projected_gradient_norm();
            relinearize = false;
            if !grad_norm.is_finite() {
                break Status::NonFinite;
            }
        }

        // Backward pass, raising μ until Quu + μI is positive definite.
        let dv = loop {
            match ws.backward_pass(mu, &options.box_qp) {
                Backward::Done(dv) => break dv,
                Backward::NonFinite => break 'outer Status::NonFinite,
                Backward::NotPositiveDefinite => {
                    increase(&mut mu, &mut dmu);
                    if mu > options.mu_max {
                        break 'outer Status::RegularizationLimit;
                    }
                }
            }
        };

        // Stop here, after the pass, so the gains belong to the returned trajectory.
        if cost_converged || grad_norm <= options.tol_grad {
            break Status::Converged;
        }
        // An (almost) unregularised model that predicts no relative progress.
        if mu <= options.mu_min && -(dv[0] + dv[1]) <= options.tol_cost_rel * cost.abs() {
            break Status::Converged;
        }
        if iterations >= options.max_iterations {
            break Status::IterationLimit;
        }
        iterations += 1;

        let mut accepted = None;
        for &alpha in &options.line_search_steps {
            let new_cost = ws.forward_pass(problem, x0, alpha);
            if !new_cost.is_finite() {
                continue;
            }
            let dcost = cost - new_cost;
            let expected = -alpha * (dv[0] + alpha * dv[1]);
            let z = if expected > 0.0 {
                dcost / expected
            } else if dcost > 0.0 {
                1.0
            } else if dcost < 0.0 {
                -1.0
            } else {
                0.0
            };
            if z > options.min_reduction_ratio {
                accepted = Some(new_cost);
                break;
            }
        }

        match accepted {
            Some(new_cost) => {
                decrease(&mut mu, &mut dmu);
                std::mem::swap(&mut ws.x, &mut ws.x_new);
                std::mem::swap(&mut ws.u, &mut ws.u_new);
                let old = cost;
                cost = new_cost;
                history.push(cost);
                relinearize = true;
                cost_converged = old - cost <= options.tol_cost_rel * old.abs();
            }
            None => {
                increase(&mut mu, &mut dmu);
                if mu > options.mu_max {
                    break Status::LineSearchFailed;
                }
            }
        }
    };
    Ok(ws.solution(status, cost, history, iterations, grad_norm, mu))
}

/// [`solve`] with a workspace allocated for this one call.
pub fn solve_allocating<P: Problem<NX, NU> + ?Sized, const NX: usize, const NU: usize>(
    problem: &P,
    x0: &SVector<f64, NX>,
    u_init: &[SVector<f64, NU>],
    options: &IlqrOptions,
) -> Result<Solution<NX, NU>> {
    let mut ws = Workspace::new(problem.horizon());
    solve(problem, x0, u_init, options, &mut ws)
}

/// The cost `J(u)` from `x0` and its exact gradient `∂J/∂u_k` (adjoint recursion along the
/// rollout). `u` is used as given, not clamped. `Err` on invalid input or a non-finite
/// rollout.
pub fn cost_gradient<P: Problem<NX, NU> + ?Sized, const NX: usize, const NU: usize>(
    problem: &P,
    x0: &SVector<f64, NX>,
    u: &[SVector<f64, NU>],
) -> Result<(f64, Vec<SVector<f64, NU>>)> {
    let mut ws = Workspace::new(problem.horizon());
    prepare(problem, x0, u, &mut ws, false)?;
    let cost = ws.rollout(problem, x0);
    if !cost.is_finite() {
        return Err(RegenError::NonFinite("the rollout of the given controls".into()));
    }
    ws.linearize(problem);
    ws.adjoint_gradient();
    if !ws.grad.iter().all(all_finite) {
        return Err(RegenError::NonFinite("the adjoint gradient".into()));
    }
    Ok((cost, ws.grad))
}
