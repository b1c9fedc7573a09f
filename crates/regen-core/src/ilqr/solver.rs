//! The iLQR iteration: backward pass (Q-function, box-QP, gains), forward pass with a
//! backtracking line search, Levenberg–Marquardt regularisation on `Quu` with Tassa's
//! adaptive schedule (`iLQG.m`, `regType = 1`), and an exact adjoint gradient for the
//! stopping test.

use std::fmt;

use nalgebra::{SMatrix, SVector};

use super::boxqp::{BoxQpOptions, box_qp};
use super::{Problem, RunningExpansion, TerminalExpansion};
use crate::error::{RegenError, Result, check_finite, check_non_negative, check_positive};

/// Options of [`solve`]; the defaults follow `iLQG.m` except where noted. This `Default`
/// is the one place of the solver's defaults (set-up files name only what they change).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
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
            max_iterations: 300,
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
            return Err(RegenError::InvalidInput(
                "line_search_steps must not be empty".into(),
            ));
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
            Status::LineSearchFailed => {
                "line search failed: no step lowered the cost even at maximum regularisation"
            }
            Status::NonFinite => {
                "non-finite values in the rollout, the linearisation or the backward pass"
            }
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
/// If the warm start itself blows up (`NonFinite`, no iteration), the states after the
/// blow-up are NaN.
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
    /// Jacobians along the candidate `x_new`, `u_new` (swapped in when it is accepted).
    fx_new: Vec<SMatrix<f64, NX, NX>>,
    fu_new: Vec<SMatrix<f64, NX, NU>>,
    running: Vec<RunningExpansion<NX, NU>>,
    terminal: TerminalExpansion<NX>,
    k_ff: Vec<SVector<f64, NU>>,
    gains: Vec<SMatrix<f64, NU, NX>>,
    lo: Vec<SVector<f64, NU>>,
    hi: Vec<SVector<f64, NU>>,
    grad: Vec<SVector<f64, NU>>,
    /// `Problem::control_breakpoints`, per step.
    breakpoints: Vec<[Option<f64>; NU]>,
    /// Whether any step has a breakpoint inside its box (else the kink logic is skipped).
    any_breakpoint: bool,
    /// Components of the current `u_k` that sit exactly on a breakpoint with room to move
    /// off it (`lo < hi`): the backward pass weighs both sides of these.
    on_kink: Vec<[bool; NU]>,
    /// At steps with a component on its kink: `∂x_{k+1}/∂u_k`, the cost expansion and the
    /// gradient with right-sided derivatives in those components (the plain ones are
    /// left-sided).
    fu_right: Vec<SMatrix<f64, NX, NU>>,
    running_right: Vec<RunningExpansion<NX, NU>>,
    grad_right: Vec<SVector<f64, NU>>,
    /// The box of the last backward pass: the bounds narrowed to the side of each
    /// breakpoint that the step stays on. The forward pass clamps into it, so a step that
    /// would cross a kink stops on it.
    step_lo: Vec<SVector<f64, NU>>,
    step_hi: Vec<SVector<f64, NU>>,
}

/// The Q-function's expansion at one step: `Q(δx, δu) ≈ qxᵀδx + quᵀδu + ½[δx; δu]ᵀ[qxx quxᵀ; qux quu][δx; δu]`.
struct QTerms<const NX: usize, const NU: usize> {
    qx: SVector<f64, NX>,
    qu: SVector<f64, NU>,
    qxx: SMatrix<f64, NX, NX>,
    qux: SMatrix<f64, NU, NX>,
    quu: SMatrix<f64, NU, NU>,
}

impl<const NX: usize, const NU: usize> QTerms<NX, NU> {
    #[inline]
    fn new(
        e: &RunningExpansion<NX, NU>,
        fx: &SMatrix<f64, NX, NX>,
        fu: &SMatrix<f64, NX, NU>,
        vx: &SVector<f64, NX>,
        vxx: &SMatrix<f64, NX, NX>,
    ) -> Self {
        let fu_vxx = fu.tr_mul(vxx);
        Self {
            qx: e.lx + fx.tr_mul(vx),
            qu: e.lu + fu.tr_mul(vx),
            qxx: e.lxx + fx.tr_mul(&(vxx * fx)),
            qux: e.lux + fu_vxx * fx,
            quu: symmetrize(&(e.luu + fu_vxx * fu)),
        }
    }
}

impl<const NX: usize, const NU: usize> QTerms<NX, NU> {
    /// The terms with another side's `e`, `fu` at a kink: only `qu`, `qux`, `quu` depend
    /// on them, so `qx` and the costly `qxx = lxx + fxᵀ Vxx fx` are kept (same values).
    #[inline]
    fn side(
        &self,
        e: &RunningExpansion<NX, NU>,
        fx: &SMatrix<f64, NX, NX>,
        fu: &SMatrix<f64, NX, NU>,
        vx: &SVector<f64, NX>,
        vxx: &SMatrix<f64, NX, NX>,
    ) -> Self {
        let fu_vxx = fu.tr_mul(vxx);
        Self {
            qx: self.qx,
            qu: e.lu + fu.tr_mul(vx),
            qxx: self.qxx,
            qux: e.lux + fu_vxx * fx,
            quu: symmetrize(&(e.luu + fu_vxx * fu)),
        }
    }
}

/// Outcome of one backward pass.
enum Backward {
    /// Expected reduction terms `[Σ kᵀQu, ½ Σ kᵀQuu k]`.
    Done([f64; 2]),
    NotPositiveDefinite,
    NonFinite,
}

/// Clamp into the box, and put a control that lies within round-off of a bound onto it.
///
/// A full step to a bound computes `u + (lo − u)`, which can land an ulp inside; the
/// control would then count as free, its projected gradient would stay large, and no
/// measurable cost change could ever move it the last ulp, stalling the line search.
#[inline]
fn clamp<const N: usize>(
    u: &SVector<f64, N>,
    lo: &SVector<f64, N>,
    hi: &SVector<f64, N>,
) -> SVector<f64, N> {
    SVector::from_fn(|i, _| {
        let v = u[i].max(lo[i]).min(hi[i]);
        let tol = 4.0 * f64::EPSILON * v.abs();
        if v - lo[i] <= tol {
            lo[i]
        } else if hi[i] - v <= tol {
            hi[i]
        } else {
            v
        }
    })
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
            fx_new: Vec::new(),
            fu_new: Vec::new(),
            running: Vec::new(),
            terminal: TerminalExpansion::zeros(),
            k_ff: Vec::new(),
            gains: Vec::new(),
            lo: Vec::new(),
            hi: Vec::new(),
            grad: Vec::new(),
            breakpoints: Vec::new(),
            any_breakpoint: false,
            on_kink: Vec::new(),
            fu_right: Vec::new(),
            running_right: Vec::new(),
            grad_right: Vec::new(),
            step_lo: Vec::new(),
            step_hi: Vec::new(),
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
        self.fx_new.resize(n, SMatrix::zeros());
        self.fu_new.resize(n, SMatrix::zeros());
        self.running.resize(n, RunningExpansion::zeros());
        self.k_ff.resize(n, zu);
        self.gains.resize(n, SMatrix::zeros());
        self.lo.resize(n, zu);
        self.hi.resize(n, zu);
        self.grad.resize(n, zu);
        self.breakpoints.resize(n, [None; NU]);
        self.on_kink.resize(n, [false; NU]);
        self.fu_right.resize(n, SMatrix::zeros());
        self.running_right.resize(n, RunningExpansion::zeros());
        self.grad_right.resize(n, zu);
        self.step_lo.resize(n, zu);
        self.step_hi.resize(n, zu);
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
        if cost.is_finite() {
            cost
        } else {
            f64::INFINITY
        }
    }

    /// [`Workspace::rollout`] by `step_linearized`, keeping the Jacobians in `fx`, `fu`
    /// (the trajectory is `step_linearized`'s states, which are `step`'s).
    fn rollout_linearized<P: Problem<NX, NU> + ?Sized>(
        &mut self,
        problem: &P,
        x0: &SVector<f64, NX>,
    ) -> f64 {
        let n = self.u.len();
        self.x[0] = *x0;
        let mut cost = 0.0;
        for k in 0..n {
            cost += problem.running_cost(k, &self.x[k], &self.u[k]);
            let (next, fx, fu) = problem.step_linearized(k, &self.x[k], &self.u[k]);
            if !(cost.is_finite() && all_finite(&next)) {
                self.x[k + 1..].fill(SVector::repeat(f64::NAN));
                return f64::INFINITY;
            }
            self.x[k + 1] = next;
            self.fx[k] = fx;
            self.fu[k] = fu;
        }
        cost += problem.terminal_cost(&self.x[n]);
        if cost.is_finite() {
            cost
        } else {
            f64::INFINITY
        }
    }

    /// Closed-loop rollout `û = clamp(u + α k + K (x̂ − x))` into `x_new`, `u_new`;
    /// the cost, or `+∞` on a blow-up.
    ///
    /// With `jacobians`, the rollout is made by `step_linearized` and its Jacobians are kept
    /// in `fx_new`, `fu_new`: an accepted candidate is then linearised without a second
    /// pass over the trajectory (the full step usually is accepted, and the Jacobians of
    /// the structured models cost much less than a second evaluation of their states).
    fn forward_pass<P: Problem<NX, NU> + ?Sized>(
        &mut self,
        problem: &P,
        x0: &SVector<f64, NX>,
        alpha: f64,
        jacobians: bool,
    ) -> f64 {
        let n = self.u.len();
        self.x_new[0] = *x0;
        let mut cost = 0.0;
        for k in 0..n {
            let du = self.k_ff[k] * alpha + self.gains[k] * (self.x_new[k] - self.x[k]);
            let u = clamp(&(self.u[k] + du), &self.step_lo[k], &self.step_hi[k]);
            self.u_new[k] = u;
            cost += problem.running_cost(k, &self.x_new[k], &u);
            let next = if jacobians {
                let (next, fx, fu) = problem.step_linearized(k, &self.x_new[k], &u);
                self.fx_new[k] = fx;
                self.fu_new[k] = fu;
                next
            } else {
                problem.step(k, &self.x_new[k], &u)
            };
            if !(cost.is_finite() && all_finite(&next)) {
                return f64::INFINITY;
            }
            self.x_new[k + 1] = next;
        }
        cost += problem.terminal_cost(&self.x_new[n]);
        if cost.is_finite() {
            cost
        } else {
            f64::INFINITY
        }
    }

    /// Whether the candidate `u_new` puts a component onto a breakpoint that it was not on.
    fn candidate_stopped_on_kink(&self) -> bool {
        self.any_breakpoint
            && (0..self.u.len()).any(|k| {
                (0..NU).any(|i| {
                    let b = self.breakpoints[k][i];
                    b == Some(self.u_new[k][i]) && b != Some(self.u[k][i])
                })
            })
    }

    /// Cost expansions along the current trajectory (the Jacobians come with the rollout).
    fn expand<P: Problem<NX, NU> + ?Sized>(&mut self, problem: &P) {
        let n = self.u.len();
        for k in 0..n {
            self.running[k] = problem.running_expansion(k, &self.x[k], &self.u[k]);
        }
        self.terminal = problem.terminal_expansion(&self.x[n]);
        self.linearize_kinks(problem);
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
        self.linearize_kinks(problem);
    }

    /// Find the components on their kinks and add the right-sided derivatives there.
    fn linearize_kinks<P: Problem<NX, NU> + ?Sized>(&mut self, problem: &P) {
        if !self.any_breakpoint {
            return;
        }
        for k in 0..self.u.len() {
            let (u, lo, hi) = (&self.u[k], &self.lo[k], &self.hi[k]);
            let on: [bool; NU] =
                std::array::from_fn(|i| lo[i] < hi[i] && self.breakpoints[k][i] == Some(u[i]));
            self.on_kink[k] = on;
            if on.iter().any(|&o| o) {
                let (fu, e) =
                    problem.linearize_side(k, &self.x[k], u, on, &self.fu[k], &self.running[k]);
                self.fu_right[k] = fu;
                self.running_right[k] = e;
            }
        }
    }

    /// Adjoint recursion for `∂J/∂u_k` into `self.grad`:
    /// `λ_N = ∇φ`, `g_k = l_u + f_uᵀ λ_{k+1}`, `λ_k = l_x + f_xᵀ λ_{k+1}`.
    fn adjoint_gradient(&mut self) {
        let mut lambda = self.terminal.lx;
        for k in (0..self.u.len()).rev() {
            let e = &self.running[k];
            self.grad[k] = e.lu + self.fu[k].tr_mul(&lambda);
            if self.any_breakpoint && self.on_kink[k].iter().any(|&o| o) {
                self.grad_right[k] = self.running_right[k].lu + self.fu_right[k].tr_mul(&lambda);
            }
            lambda = e.lx + self.fx[k].tr_mul(&lambda);
        }
    }

    /// Inf-norm of the gradient with the components that the bounds block removed;
    /// NaN if any component is not finite.
    ///
    /// A component on its kink is blocked like one on a bound when neither side descends
    /// (left derivative ≤ 0 ≤ right derivative); otherwise it counts with the steeper
    /// descending side's slope.
    fn projected_gradient_norm(&self) -> f64 {
        let mut norm: f64 = 0.0;
        for k in 0..self.u.len() {
            let (g, u, lo, hi) = (&self.grad[k], &self.u[k], &self.lo[k], &self.hi[k]);
            for i in 0..NU {
                if !g[i].is_finite() {
                    return f64::NAN;
                }
                if self.any_breakpoint && self.on_kink[k][i] {
                    let gr = self.grad_right[k][i];
                    if !gr.is_finite() {
                        return f64::NAN;
                    }
                    let left = if u[i] > lo[i] && g[i] > 0.0 {
                        g[i]
                    } else {
                        0.0
                    };
                    let right = if u[i] < hi[i] && gr < 0.0 { -gr } else { 0.0 };
                    norm = norm.max(left).max(right);
                    continue;
                }
                let blocked = lo[i] == hi[i]
                    || (u[i] == lo[i] && g[i] > 0.0)
                    || (u[i] == hi[i] && g[i] < 0.0);
                if !blocked {
                    norm = norm.max(g[i].abs());
                }
            }
        }
        norm
    }

    /// Step `k`'s box narrowed to one side of each breakpoint: the side `u_k` lies on, and
    /// for a component on its kink the right side where `right[i]`, else the left.
    fn side_box(&self, k: usize, right: &[bool; NU]) -> (SVector<f64, NU>, SVector<f64, NU>) {
        let (mut lo, mut hi) = (self.lo[k], self.hi[k]);
        if self.any_breakpoint {
            for i in 0..NU {
                if let Some(b) = self.breakpoints[k][i].filter(|&b| lo[i] <= b && b <= hi[i]) {
                    let u = self.u[k][i];
                    if u < b || (u == b && !right[i]) {
                        hi[i] = b;
                    } else {
                        lo[i] = b;
                    }
                }
            }
        }
        (lo, hi)
    }

    /// The box of the all-left side choice (what a step off every kink keeps to).
    #[inline]
    fn narrowed_box(&self, k: usize) -> (SVector<f64, NU>, SVector<f64, NU>) {
        self.side_box(k, &[false; NU])
    }

    /// Cost expansion and `∂x_{k+1}/∂u_k` at step `k` with the components `right[i]` (on
    /// their kinks) taken from the right-sided linearisation.
    fn side_expansion(
        &self,
        k: usize,
        right: &[bool; NU],
    ) -> (RunningExpansion<NX, NU>, SMatrix<f64, NX, NU>) {
        let (mut e, mut fu) = (self.running[k], self.fu[k]);
        let r = &self.running_right[k];
        for i in (0..NU).filter(|&i| right[i]) {
            e.lu[i] = r.lu[i];
            e.lux.set_row(i, &r.lux.row(i));
            e.luu.set_row(i, &r.luu.row(i));
            e.luu.set_column(i, &r.luu.column(i));
            fu.set_column(i, &self.fu_right[k].column(i));
        }
        (e, fu)
    }

    /// Riccati-like sweep producing `k_ff`, `gains` and the expected reduction.
    fn backward_pass(&mut self, mu: f64, qp_options: &BoxQpOptions) -> Backward {
        let mut vx = self.terminal.lx;
        let mut vxx = symmetrize(&self.terminal.lxx);
        let mut dv = [0.0; 2];
        let eye = SMatrix::<f64, NU, NU>::identity();
        for k in (0..self.u.len()).rev() {
            let (fx, fu, e) = (&self.fx[k], &self.fu[k], &self.running[k]);
            let (step_lo, step_hi) = self.narrowed_box(k);
            let mut q = QTerms::new(e, fx, fu, &vx, &vxx);
            let quu_reg = q.quu + eye * mu;
            // Steps keep u + k inside the bounds (and on this side of the breakpoints).
            let mut qp = box_qp(
                &quu_reg,
                &q.qu,
                &(step_lo - self.u[k]),
                &(step_hi - self.u[k]),
                &self.k_ff[k],
                qp_options,
            );
            if !qp.status.is_success() {
                return if all_finite(&quu_reg) {
                    Backward::NotPositiveDefinite
                } else {
                    Backward::NonFinite
                };
            }
            self.step_lo[k] = step_lo;
            self.step_hi[k] = step_hi;
            if self.any_breakpoint && self.on_kink[k].iter().any(|&o| o) {
                // On a kink the local model is piecewise quadratic: minimise it on every
                // combination of sides (the one above is all-left) and keep the lowest.
                // Both one-sided models agree where the component stays on the kink, so
                // staying there is a candidate of each.
                let mut best = qp.x.dot(&q.qu) + 0.5 * qp.x.dot(&(quu_reg * qp.x));
                for sides in 1..(1usize << NU) {
                    let right: [bool; NU] = std::array::from_fn(|i| sides >> i & 1 == 1);
                    if (0..NU).any(|i| right[i] && !self.on_kink[k][i]) {
                        continue;
                    }
                    let (lo_c, hi_c) = self.side_box(k, &right);
                    let (e_c, fu_c) = self.side_expansion(k, &right);
                    let q_c = q.side(&e_c, fx, &fu_c, &vx, &vxx);
                    let quu_reg_c = q_c.quu + eye * mu;
                    let qp_c = box_qp(
                        &quu_reg_c,
                        &q_c.qu,
                        &(lo_c - self.u[k]),
                        &(hi_c - self.u[k]),
                        &self.k_ff[k],
                        qp_options,
                    );
                    if !qp_c.status.is_success() {
                        return if all_finite(&quu_reg_c) {
                            Backward::NotPositiveDefinite
                        } else {
                            Backward::NonFinite
                        };
                    }
                    let value = qp_c.x.dot(&q_c.qu) + 0.5 * qp_c.x.dot(&(quu_reg_c * qp_c.x));
                    if value < best {
                        best = value;
                        (q, qp) = (q_c, qp_c);
                        self.step_lo[k] = lo_c;
                        self.step_hi[k] = hi_c;
                    }
                }
            }
            let QTerms {
                qx,
                qu,
                qxx,
                qux,
                quu,
            } = q;
            let kk = qp.x;
            let gain = -qp.solve_free(&qux);

            dv[0] += kk.dot(&qu);
            dv[1] += 0.5 * kk.dot(&(quu * kk));
            // Tassa's update with the unregularised Quu.
            let quu_k = quu * kk;
            vx = qx + gain.tr_mul(&quu_k) + gain.tr_mul(&qu) + qux.tr_mul(&kk);
            vxx = symmetrize(
                &(qxx + gain.tr_mul(&(quu * gain)) + gain.tr_mul(&qux) + qux.tr_mul(&gain)),
            );
            if !(all_finite(&kk) && all_finite(&gain) && all_finite(&vx) && all_finite(&vxx)) {
                return Backward::NonFinite;
            }
            self.k_ff[k] = kk;
            self.gains[k] = gain;
        }
        if dv[0].is_finite() && dv[1].is_finite() {
            Backward::Done(dv)
        } else {
            Backward::NonFinite
        }
    }

    fn solution(
        &self,
        status: Status,
        cost: f64,
        cost_history: Vec<f64>,
        iterations: usize,
        grad: f64,
        mu: f64,
    ) -> Solution<NX, NU> {
        let failed_pass = matches!(status, Status::NonFinite | Status::RegularizationLimit);
        let n = self.u.len();
        Solution {
            status,
            x: self.x.clone(),
            u: self.u.clone(),
            k_ff: if failed_pass {
                vec![SVector::zeros(); n]
            } else {
                self.k_ff.clone()
            },
            gains: if failed_pass {
                vec![SMatrix::zeros(); n]
            } else {
                self.gains.clone()
            },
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
        return Err(RegenError::InvalidInput(
            "the horizon must be at least one interval".into(),
        ));
    }
    if u_init.len() != n {
        return Err(RegenError::InvalidInput(format!(
            "{} controls given for a horizon of {n} intervals",
            u_init.len()
        )));
    }
    if !all_finite(x0) {
        return Err(RegenError::InvalidInput(format!(
            "x0 is not finite: {:?}",
            x0.as_slice()
        )));
    }
    if let Some(k) = u_init.iter().position(|u| !all_finite(u)) {
        return Err(RegenError::InvalidInput(format!(
            "control {k} is not finite: {:?}",
            u_init[k].as_slice()
        )));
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
        ws.step_lo[k] = lo;
        ws.step_hi[k] = hi;
        ws.u[k] = if clamp_to_bounds {
            clamp(&u_init[k], &lo, &hi)
        } else {
            u_init[k]
        };
        ws.breakpoints[k] = problem.control_breakpoints(k);
        for i in 0..NU {
            if let Some(b) = ws.breakpoints[k][i] {
                if !b.is_finite() {
                    return Err(RegenError::InvalidInput(format!(
                        "breakpoint at step {k}, component {i} is not finite: {b}"
                    )));
                }
                // A breakpoint outside the box, or of a fixed component, is never met.
                if !(lo[i] <= b && b <= hi[i] && lo[i] < hi[i]) {
                    ws.breakpoints[k][i] = None;
                }
            }
        }
    }
    ws.any_breakpoint = ws.breakpoints.iter().any(|b| b.iter().any(Option::is_some));
    ws.on_kink.fill([false; NU]);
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
        *mu = if *mu > options.mu_min {
            *mu * *dmu
        } else {
            0.0
        };
    };

    let mut cost = ws.rollout_linearized(problem, x0);
    let mut history = Vec::with_capacity(options.max_iterations + 1);
    history.push(cost);
    if !cost.is_finite() {
        return Ok(ws.solution(Status::NonFinite, cost, history, 0, f64::NAN, mu));
    }

    let mut iterations = 0;
    let mut grad_norm = f64::NAN;
    let mut relinearize = true;
    // Whether `fx`, `fu` already hold the Jacobians along the current trajectory.
    let mut have_jacobians = true;
    let mut cost_converged = false;
    let status = 'outer: loop {
        if relinearize {
            if have_jacobians {
                ws.expand(problem);
            } else {
                ws.linearize(problem);
            }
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
        // Only the first (full) step is rolled out with its Jacobians: it is the one that
        // is usually accepted, while the shorter ones tend to come in runs of rejections.
        let mut jacobians = true;
        let mut candidate_jacobians = false;
        for &alpha in &options.line_search_steps {
            let new_cost = ws.forward_pass(problem, x0, alpha, jacobians);
            candidate_jacobians = jacobians;
            jacobians = false;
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
                accepted = Some((new_cost, alpha));
                break;
            }
        }

        match accepted {
            Some((new_cost, alpha)) => {
                decrease(&mut mu, &mut dmu);
                // A step cut short (on a kink, or by the line search) makes little progress
                // by construction; only a later full step tells whether the cost converged.
                let truncated =
                    ws.candidate_stopped_on_kink() || alpha < options.line_search_steps[0];
                std::mem::swap(&mut ws.x, &mut ws.x_new);
                std::mem::swap(&mut ws.u, &mut ws.u_new);
                have_jacobians = candidate_jacobians;
                if have_jacobians {
                    std::mem::swap(&mut ws.fx, &mut ws.fx_new);
                    std::mem::swap(&mut ws.fu, &mut ws.fu_new);
                }
                let old = cost;
                cost = new_cost;
                history.push(cost);
                relinearize = true;
                cost_converged = !truncated && old - cost <= options.tol_cost_rel * old.abs();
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
        return Err(RegenError::NonFinite(
            "the rollout of the given controls".into(),
        ));
    }
    ws.linearize(problem);
    ws.adjoint_gradient();
    if !ws.grad.iter().all(all_finite) {
        return Err(RegenError::NonFinite("the adjoint gradient".into()));
    }
    Ok((cost, ws.grad))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector1, Vector2};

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

    fn check_matches_riccati<const NX: usize, const NU: usize>(
        p: &Lq<NX, NU>,
        x0: SVector<f64, NX>,
    ) {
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

    fn total_cost<P: Problem<2, 1>>(p: &P, x0: &Vector2<f64>, u: &[Vector1<f64>]) -> f64 {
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
        let col = (p.step(0, &xk, &(uk.add_scalar(h))) - p.step(0, &xk, &(uk.add_scalar(-h))))
            / (2.0 * h);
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

    // ---------------------------------------------------------------- kinks

    /// `x⁺ = x + u`, `l = s·c·|u − b| + ½ r (u − a)²` per step (`s = ±1`: a convex or a
    /// concave kink at `b`), bounds `[−2, 2]`. The steps decouple, so the optimum is known:
    /// for `s = 1`, `u* = b` when `r·|a − b| ≤ c`, else `a ∓ c/r` on `a`'s side.
    struct KinkToy {
        n: usize,
        a: f64,
        b: f64,
        c: f64,
        r: f64,
        sign: f64,
        declared: bool,
    }

    impl KinkToy {
        /// `∂l/∂u`, left-sided at `u = b` unless `right`.
        fn slope(&self, u: f64, right: bool) -> f64 {
            let side = if u > self.b || (u == self.b && right) {
                1.0
            } else {
                -1.0
            };
            self.sign * self.c * side + self.r * (u - self.a)
        }
    }

    impl Problem<1, 1> for KinkToy {
        fn horizon(&self) -> usize {
            self.n
        }
        fn step(&self, _k: usize, x: &Vector1<f64>, u: &Vector1<f64>) -> Vector1<f64> {
            x + u
        }
        fn step_linearized(
            &self,
            k: usize,
            x: &Vector1<f64>,
            u: &Vector1<f64>,
        ) -> (Vector1<f64>, SMatrix<f64, 1, 1>, Vector1<f64>) {
            (
                self.step(k, x, u),
                SMatrix::<f64, 1, 1>::new(1.0),
                Vector1::new(1.0),
            )
        }
        fn running_cost(&self, _k: usize, _x: &Vector1<f64>, u: &Vector1<f64>) -> f64 {
            self.sign * self.c * (u[0] - self.b).abs() + 0.5 * self.r * (u[0] - self.a).powi(2)
        }
        fn running_expansion(
            &self,
            k: usize,
            x: &Vector1<f64>,
            u: &Vector1<f64>,
        ) -> RunningExpansion<1, 1> {
            self.running_expansion_side(k, x, u, [false])
        }
        fn running_expansion_side(
            &self,
            k: usize,
            x: &Vector1<f64>,
            u: &Vector1<f64>,
            right: [bool; 1],
        ) -> RunningExpansion<1, 1> {
            RunningExpansion {
                l: self.running_cost(k, x, u),
                lx: Vector1::zeros(),
                lu: Vector1::new(self.slope(u[0], right[0])),
                lxx: SMatrix::zeros(),
                luu: SMatrix::<f64, 1, 1>::new(self.r),
                lux: SMatrix::zeros(),
            }
        }
        fn terminal_cost(&self, _x: &Vector1<f64>) -> f64 {
            0.0
        }
        fn terminal_expansion(&self, _x: &Vector1<f64>) -> TerminalExpansion<1> {
            TerminalExpansion::zeros()
        }
        fn control_bounds(&self, _k: usize) -> (Vector1<f64>, Vector1<f64>) {
            (Vector1::new(-2.0), Vector1::new(2.0))
        }
        fn control_breakpoints(&self, _k: usize) -> [Option<f64>; 1] {
            [self.declared.then_some(self.b)]
        }
    }

    fn kink_toy(c: f64, sign: f64, declared: bool) -> KinkToy {
        KinkToy {
            n: 10,
            a: 0.8,
            b: 0.5,
            c,
            r: 1.0,
            sign,
            declared,
        }
    }

    /// Starts on both sides of the kink and on it.
    fn kink_starts(p: &KinkToy) -> Vec<Vec<Vector1<f64>>> {
        [
            vec![Vector1::new(0.0); p.n],
            vec![Vector1::new(1.5); p.n],
            vec![Vector1::new(p.b); p.n],
        ]
        .into()
    }

    #[test]
    fn an_optimum_on_a_kink_is_reached_exactly_in_a_few_iterations() {
        // r·|a − b| = 0.3 < c = 0.5: the optimum is the kink itself.
        let p = kink_toy(0.5, 1.0, true);
        for u0 in kink_starts(&p) {
            let sol =
                solve_allocating(&p, &Vector1::zeros(), &u0, &IlqrOptions::default()).unwrap();
            println!(
                "on the kink from {}: {:?} in {} iterations, |g| = {:e}",
                u0[0][0], sol.status, sol.iterations, sol.projected_gradient_norm
            );
            assert_eq!(sol.status, Status::Converged);
            assert!(sol.iterations <= 3, "{} iterations", sol.iterations);
            assert!(sol.u.iter().all(|u| u[0] == p.b), "{:?}", sol.u);
            assert!(
                sol.projected_gradient_norm == 0.0,
                "{}",
                sol.projected_gradient_norm
            );
            assert!(
                sol.gains.iter().all(|g| g[(0, 0)] == 0.0),
                "a control held on its kink has no feedback"
            );
        }
        // The same problem without the breakpoint declared: the one-sided Newton steps
        // overshoot the kink and never settle on it.
        let blind = kink_toy(0.5, 1.0, false);
        let sol = solve_allocating(
            &blind,
            &Vector1::zeros(),
            &vec![Vector1::new(0.0); blind.n],
            &IlqrOptions::default(),
        )
        .unwrap();
        println!(
            "undeclared: {:?} in {} iterations, |g| = {:e}",
            sol.status, sol.iterations, sol.projected_gradient_norm
        );
        assert!(sol.u.iter().any(|u| u[0] != blind.b));
    }

    #[test]
    fn an_optimum_off_the_kink_is_reached_across_it() {
        // c = 0.1 < r·|a − b|: u* = a − c/r = 0.7, beyond the kink from u = 0.
        let p = kink_toy(0.1, 1.0, true);
        for u0 in kink_starts(&p) {
            let sol =
                solve_allocating(&p, &Vector1::zeros(), &u0, &IlqrOptions::default()).unwrap();
            println!(
                "off the kink from {}: {:?} in {} iterations",
                u0[0][0], sol.status, sol.iterations
            );
            assert_eq!(sol.status, Status::Converged);
            assert!(sol.iterations <= 4, "{} iterations", sol.iterations);
            assert!(
                sol.u.iter().all(|u| (u[0] - 0.7).abs() < 1e-12),
                "{:?}",
                sol.u
            );
            assert!(sol.projected_gradient_norm < 1e-12);
        }
        // A concave kink (a local maximum of l in u): started on it, both sides descend and
        // the solver takes the better one, u = a + c = 0.9 (l = −0.005) over a − c = 0.7 (0.02).
        let p = kink_toy(0.1, -1.0, true);
        let sol = solve_allocating(
            &p,
            &Vector1::zeros(),
            &vec![Vector1::new(p.b); p.n],
            &IlqrOptions::default(),
        )
        .unwrap();
        assert_eq!(sol.status, Status::Converged);
        assert!(
            sol.u.iter().all(|u| (u[0] - 0.9).abs() < 1e-12),
            "{:?}",
            sol.u
        );
    }

    // ---------------------------------------------------------------- failures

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
}
