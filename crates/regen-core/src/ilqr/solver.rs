//! The iLQR iteration: rollouts, the forward pass with a backtracking line search,
//! Levenberg–Marquardt regularisation on `Quu` with Tassa's adaptive schedule
//! (`iLQG.m`, `regType = 1`), an exact adjoint gradient for the stopping test, and the
//! [`solve`] driver. The backward pass is in `backward.rs`, the kink bookkeeping in
//! `kink.rs`.

use nalgebra::{SMatrix, SVector};

use super::backward::Backward;
use super::horizon::HorizonQp;
use super::options::{IlqrOptions, SecondOrder, Status, StepQp};
use super::{Problem, RunningExpansion, StepHessian, TerminalExpansion};
use crate::error::{RegenError, Result};

/// Result of [`solve`]. `x` and `u` are the last accepted trajectory (the warm start if no
/// step was accepted). `gains` are the feedback gains of the last backward pass, made
/// on that trajectory whenever the status is `Converged`, `IterationLimit` or `Stopped`, so
/// `u_k + K_k (x − x_k)` is a local tracking law (but for [`solve_realtime`] at its
/// iteration limit: there they were made at the iterate before); `k_ff` is that pass's
/// feed-forward correction (≈ 0 at convergence). Both are zero when the last backward pass
/// failed.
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
    /// Inf-norm of the projected `∂J/∂u` at the returned trajectory (NaN if never computed
    /// there, as by [`solve_realtime`] at its iteration limit).
    pub projected_gradient_norm: f64,
    /// `μ` at the end.
    pub regularization: f64,
}

/// What [`solve_observed`] tells its observer after each iteration (one forward pass with
/// its line search, whether a step was accepted or not).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterationInfo {
    /// The iteration's number: 1 for the first, counting rejected ones too (as
    /// [`Solution::iterations`] does).
    pub iteration: usize,
    /// The cost after the iteration: the new one after an accepted step (the latest entry
    /// of [`Solution::cost_history`]), else unchanged.
    pub cost: f64,
    /// `μ` after the iteration's update (lowered after an accepted step, raised after a
    /// rejection; above `mu_max` when the solve then ends in `LineSearchFailed`).
    pub regularization: f64,
    /// The accepted line-search step size `α`; 0 when no step was accepted.
    pub step: f64,
    /// The reduction the backward pass's quadratic model predicted for `step`,
    /// `−α (Σ kᵀQu + α ½ Σ kᵀQuu k)`; 0 when no step was accepted.
    pub expected_reduction: f64,
    /// The cost before the iteration minus `cost`; 0 when no step was accepted.
    pub actual_reduction: f64,
    /// Inf-norm of the projected `∂J/∂u` at the trajectory after the iteration (NaN when
    /// it is not finite, and the solve then ends in `NonFinite`).
    pub projected_gradient: f64,
    /// At how many steps (the first ones) the iteration's backward pass had the dynamics'
    /// second-order terms ([`IlqrOptions::second_order`]); 0 for a Gauss–Newton pass.
    pub second_order_steps: usize,
}

/// A feedback policy to start a solve from (an earlier [`Solution`], shifted): the first
/// rollout plays `u_k = clamp(u[k] + gains[k]·(x_k − x[k]))` from the solve's `x0`, so a
/// start state off the policy's own trajectory gets the policy's first-order correction
/// instead of its controls open loop. With `x0 = x[0]` it is the warm start `u` exactly.
#[derive(Debug, Clone, Copy)]
pub struct Policy<'a, const NX: usize, const NU: usize> {
    /// N controls.
    pub u: &'a [SVector<f64, NU>],
    /// The reference states `x[0..N]` the gains act on (N + 1 may be given, as a
    /// solution's, the last is not used).
    pub x: &'a [SVector<f64, NX>],
    /// N feedback gains.
    pub gains: &'a [SMatrix<f64, NU, NX>],
}

/// Buffers of one solve, sized to the horizon once and reused by later solves of the
/// same horizon, so the iteration itself never allocates.
#[derive(Debug, Clone)]
pub struct Workspace<const NX: usize, const NU: usize> {
    pub(super) x: Vec<SVector<f64, NX>>,
    pub(super) u: Vec<SVector<f64, NU>>,
    pub(super) x_new: Vec<SVector<f64, NX>>,
    pub(super) u_new: Vec<SVector<f64, NU>>,
    pub(super) fx: Vec<SMatrix<f64, NX, NX>>,
    pub(super) fu: Vec<SMatrix<f64, NX, NU>>,
    /// Jacobians along the candidate `x_new`, `u_new` (swapped in when it is accepted).
    pub(super) fx_new: Vec<SMatrix<f64, NX, NX>>,
    pub(super) fu_new: Vec<SMatrix<f64, NX, NU>>,
    pub(super) running: Vec<RunningExpansion<NX, NU>>,
    pub(super) terminal: TerminalExpansion<NX>,
    pub(super) k_ff: Vec<SVector<f64, NU>>,
    pub(super) gains: Vec<SMatrix<f64, NU, NX>>,
    pub(super) lo: Vec<SVector<f64, NU>>,
    pub(super) hi: Vec<SVector<f64, NU>>,
    pub(super) grad: Vec<SVector<f64, NU>>,
    /// `Problem::control_breakpoints`, per step.
    pub(super) breakpoints: Vec<[Option<f64>; NU]>,
    /// Whether any step has a breakpoint inside its box (else the kink logic is skipped).
    pub(super) any_breakpoint: bool,
    /// Components of the current `u_k` that sit exactly on a breakpoint with room to move
    /// off it (`lo < hi`): the backward pass weighs both sides of these.
    pub(super) on_kink: Vec<[bool; NU]>,
    /// At steps with a component on its kink: `∂x_{k+1}/∂u_k`, the cost expansion and the
    /// gradient with right-sided derivatives in those components (the plain ones are
    /// left-sided).
    pub(super) fu_right: Vec<SMatrix<f64, NX, NU>>,
    pub(super) running_right: Vec<RunningExpansion<NX, NU>>,
    pub(super) grad_right: Vec<SVector<f64, NU>>,
    /// The box of the last backward pass: the bounds narrowed to the side of each
    /// breakpoint that the step stays on. The forward pass clamps into it, so a step that
    /// would cross a kink stops on it.
    pub(super) step_lo: Vec<SVector<f64, NU>>,
    pub(super) step_hi: Vec<SVector<f64, NU>>,
    /// Whether the last backward pass's step stops a component on an interior breakpoint
    /// that it is not on: the step is cut short there, so its predicted reduction is no
    /// evidence of convergence.
    pub(super) step_meets_kink: bool,
    /// Whether the last backward pass's step is not its QP's solution (a whole-horizon QP
    /// that projected Newton ended short of it): like a step cut short, no evidence of
    /// convergence.
    pub(super) step_inexact: bool,
    /// `Problem::second_order_outputs`, and how many components it flags (`m`).
    pub(super) second_outputs: [bool; NX],
    pub(super) second_count: usize,
    /// Per step `k`, the Hessians of the flagged components of `x_{k+1}` at
    /// `hess[k·m .. (k+1)·m]`, along the current trajectory; `hess_new` along the candidate.
    pub(super) hess: Vec<StepHessian<NX, NU>>,
    pub(super) hess_new: Vec<StepHessian<NX, NU>>,
    /// The steps `k < second_until` get second-order terms in a second-order pass (and
    /// Hessians in the rollouts that compute them): `N` at the start of a solve, shortened
    /// to the step where a second-order pass met an indefinite `Quu`.
    pub(super) second_until: usize,
    /// `λ_{k+1}`, the adjoint of the current trajectory after step `k` (by
    /// `adjoint_gradient`).
    pub(super) costate: Vec<SVector<f64, NX>>,
    /// The buffers of the whole-horizon box QP (`horizon.rs`).
    pub(super) hqp: HorizonQp<NX, NU>,
}

/// Clamp into the box, and put a control that lies within round-off of a bound onto it.
///
/// A full step to a bound computes `u + (lo − u)`, which can land an ulp inside; the
/// control would then count as free, its projected gradient would stay large, and no
/// measurable cost change could ever move it the last ulp, stalling the line search.
#[inline]
pub(super) fn clamp<const N: usize>(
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
pub(super) fn all_finite<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> bool {
    m.iter().all(|v| v.is_finite())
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
            step_meets_kink: false,
            step_inexact: false,
            second_outputs: [false; NX],
            second_count: 0,
            hess: Vec::new(),
            hess_new: Vec::new(),
            second_until: 0,
            costate: Vec::new(),
            hqp: HorizonQp::default(),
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
        self.costate.resize(n, SVector::zeros());
        self.hqp.resize(n);
    }

    /// Load the problem's second-order outputs and size the Hessian buffers for them (a
    /// no-op when already that size).
    fn load_second_order<P: Problem<NX, NU> + ?Sized>(&mut self, problem: &P) {
        self.second_outputs = problem.second_order_outputs();
        self.second_count = self.second_outputs.iter().filter(|&&o| o).count();
        let len = self.u.len() * self.second_count;
        if self.hess.len() != len {
            self.hess.resize(len, StepHessian::zeros());
            self.hess_new.resize(len, StepHessian::zeros());
        }
        self.second_until = self.u.len();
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
    /// With `second`, the Hessians of the second-order outputs go to `hess` (at the steps
    /// `k < second_until`). With `feedback`, each control is first replaced by the loaded
    /// policy's `clamp(u_k + gains_k·(x_k − x_new_k))` (`load_policy`).
    fn rollout_linearized<P: Problem<NX, NU> + ?Sized>(
        &mut self,
        problem: &P,
        x0: &SVector<f64, NX>,
        second: bool,
        feedback: bool,
    ) -> f64 {
        let n = self.u.len();
        let m = self.second_count;
        self.x[0] = *x0;
        let mut cost = 0.0;
        for k in 0..n {
            if feedback {
                let du = self.gains[k] * (self.x[k] - self.x_new[k]);
                self.u[k] = clamp(&(self.u[k] + du), &self.lo[k], &self.hi[k]);
            }
            cost += problem.running_cost(k, &self.x[k], &self.u[k]);
            let (next, fx, fu) = if second && k < self.second_until {
                let h = &mut self.hess[k * m..(k + 1) * m];
                problem.step_linearized_second(k, &self.x[k], &self.u[k], h)
            } else {
                problem.step_linearized(k, &self.x[k], &self.u[k])
            };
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
    /// With `give_up_early` (the problem's costs are never negative, so the cost so far
    /// only grows), the rollout stops with `+∞` at the first step where the cost so far
    /// fails `accepts`: the whole candidate would fail it too, and is rejected alike.
    ///
    /// With `jacobians`, the rollout is made by `step_linearized` and its Jacobians are kept
    /// in `fx_new`, `fu_new`: an accepted candidate is then linearised without a second
    /// pass over the trajectory (the full step usually is accepted, and the Jacobians of
    /// the structured models cost much less than a second evaluation of their states).
    /// With `second` too, by `step_linearized_second`, keeping the Hessians in `hess_new`.
    fn forward_pass<P: Problem<NX, NU> + ?Sized>(
        &mut self,
        problem: &P,
        x0: &SVector<f64, NX>,
        alpha: f64,
        jacobians: bool,
        second: bool,
        give_up_early: bool,
        accepts: &dyn Fn(f64) -> bool,
    ) -> f64 {
        let n = self.u.len();
        let m = self.second_count;
        self.x_new[0] = *x0;
        let mut cost = 0.0;
        for k in 0..n {
            let du = self.k_ff[k] * alpha + self.gains[k] * (self.x_new[k] - self.x[k]);
            let u = clamp(&(self.u[k] + du), &self.step_lo[k], &self.step_hi[k]);
            self.u_new[k] = u;
            cost += problem.running_cost(k, &self.x_new[k], &u);
            if give_up_early && !accepts(cost) {
                return f64::INFINITY;
            }
            let next = if jacobians {
                let (next, fx, fu) = if second && k < self.second_until {
                    let h = &mut self.hess_new[k * m..(k + 1) * m];
                    problem.step_linearized_second(k, &self.x_new[k], &u, h)
                } else {
                    problem.step_linearized(k, &self.x_new[k], &u)
                };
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

    /// The start of a policy solve (`load_policy` done): the policy played closed loop,
    /// by [`Workspace::rollout_linearized`], unless its controls open loop cost less (a
    /// deviation too large for its linear feedback); then those, linearised. The cost.
    fn rollout_policy<P: Problem<NX, NU> + ?Sized>(
        &mut self,
        problem: &P,
        x0: &SVector<f64, NX>,
        second: bool,
    ) -> f64 {
        let open = self.rollout(problem, x0);
        // `u_new` is free until the first forward pass: it keeps the open-loop controls.
        self.u_new.copy_from_slice(&self.u);
        let closed = self.rollout_linearized(problem, x0, second, true);
        if closed <= open {
            return closed;
        }
        self.u.copy_from_slice(&self.u_new);
        self.rollout_linearized(problem, x0, second, false)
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

    /// Dynamics Jacobians (with `second`, and the Hessians into `hess`) and cost expansions
    /// along the current trajectory.
    fn linearize<P: Problem<NX, NU> + ?Sized>(&mut self, problem: &P, second: bool) {
        let n = self.u.len();
        let m = self.second_count;
        for k in 0..n {
            let (_, fx, fu) = if second && k < self.second_until {
                let h = &mut self.hess[k * m..(k + 1) * m];
                problem.step_linearized_second(k, &self.x[k], &self.u[k], h)
            } else {
                problem.step_linearized(k, &self.x[k], &self.u[k])
            };
            self.fx[k] = fx;
            self.fu[k] = fu;
            self.running[k] = problem.running_expansion(k, &self.x[k], &self.u[k]);
        }
        self.terminal = problem.terminal_expansion(&self.x[n]);
        self.linearize_kinks(problem);
    }

    /// Adjoint recursion for `∂J/∂u_k` into `self.grad`:
    /// `λ_N = ∇φ`, `g_k = l_u + f_uᵀ λ_{k+1}`, `λ_k = l_x + f_xᵀ λ_{k+1}`.
    fn adjoint_gradient(&mut self) {
        let mut lambda = self.terminal.lx;
        for k in (0..self.u.len()).rev() {
            let e = &self.running[k];
            self.costate[k] = lambda;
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
                    let Some((left, right)) = self.kink_slopes(k, i) else {
                        return f64::NAN;
                    };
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

impl<const NX: usize, const NU: usize> Workspace<NX, NU> {
    /// Check a policy against the horizon and load its reference states into `x_new` and
    /// its gains into `gains` (its controls are the warm start `prepare` loads).
    fn load_policy(&mut self, policy: &Policy<'_, NX, NU>) -> Result<()> {
        let n = self.u.len();
        if !(policy.x.len() == n || policy.x.len() == n + 1) || policy.gains.len() != n {
            return Err(RegenError::InvalidInput(format!(
                "a policy for a horizon of {n} intervals needs {n} (or {}) reference states \
                 and {n} gains, not {} and {}",
                n + 1,
                policy.x.len(),
                policy.gains.len()
            )));
        }
        if let Some(k) = policy.x[..n].iter().position(|x| !all_finite(x)) {
            return Err(RegenError::InvalidInput(format!(
                "the policy's reference state {k} is not finite"
            )));
        }
        if let Some(k) = policy.gains.iter().position(|g| !all_finite(g)) {
            return Err(RegenError::InvalidInput(format!(
                "the policy's gain {k} is not finite"
            )));
        }
        self.x_new[..n].copy_from_slice(&policy.x[..n]);
        self.gains.copy_from_slice(policy.gains);
        Ok(())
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
        ws.load_breakpoints(problem, k)?;
    }
    ws.reset_kinks();
    ws.load_second_order(problem);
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
    // A no-op observer: the generic is compiled for it, so the calls vanish.
    solve_with(
        problem,
        x0,
        u_init,
        options,
        ws,
        &mut |_: &IterationInfo| true,
    )
}

/// [`solve`], calling `observer` after each iteration (accepted or rejected) with what the
/// solver knows then. When it returns `false` the solve stops after that iteration with
/// [`Status::Stopped`] and returns the current iterate, with the gains of a backward pass
/// on it (as at convergence), unless the solve ends there anyway: converged, at the
/// iteration limit, or failed, with that status. The observer cannot change the
/// iterates: with one that never returns `false` the result is [`solve`]'s, bit for bit.
pub fn solve_observed<P: Problem<NX, NU> + ?Sized, const NX: usize, const NU: usize>(
    problem: &P,
    x0: &SVector<f64, NX>,
    u_init: &[SVector<f64, NU>],
    options: &IlqrOptions,
    ws: &mut Workspace<NX, NU>,
    observer: &mut dyn FnMut(&IterationInfo) -> bool,
) -> Result<Solution<NX, NU>> {
    solve_with(problem, x0, u_init, options, ws, observer)
}

/// [`solve`] started from a feedback policy (see [`Policy`]) instead of open-loop
/// controls: the warm start of a re-plan from a state off the previous plan (MPC).
pub fn solve_policy<P: Problem<NX, NU> + ?Sized, const NX: usize, const NU: usize>(
    problem: &P,
    x0: &SVector<f64, NX>,
    policy: &Policy<'_, NX, NU>,
    options: &IlqrOptions,
    ws: &mut Workspace<NX, NU>,
) -> Result<Solution<NX, NU>> {
    solve_from(
        problem,
        x0,
        Start::Policy(policy),
        options,
        AtLimit::Relinearize,
        ws,
        &mut |_: &IterationInfo| true,
    )
}

/// The controls a [`solve_policy`] starts from: `policy` played closed loop from `x0` on
/// `problem` (clamped to its bounds), or its controls open loop where those cost less.
/// [`solve`] from them makes [`solve_policy`]'s iterates, so a caller that plans by other
/// means (a homotopy, several starts) can start from a policy too.
pub fn policy_start<P: Problem<NX, NU> + ?Sized, const NX: usize, const NU: usize>(
    problem: &P,
    x0: &SVector<f64, NX>,
    policy: &Policy<'_, NX, NU>,
    ws: &mut Workspace<NX, NU>,
) -> Result<Vec<SVector<f64, NU>>> {
    prepare(problem, x0, policy.u, ws, true)?;
    ws.load_policy(policy)?;
    ws.rollout_policy(problem, x0, false);
    Ok(ws.u.clone())
}

/// A real-time-iteration re-plan (MPC): [`solve`] or [`solve_policy`] by `start`, except
/// that a solve whose last permitted iteration (`max_iterations`) accepts a step returns
/// that step at once, with [`Status::IterationLimit`], instead of linearising along it and
/// making one more backward pass. Its `u`, `x`, cost and iterations are those of the other
/// entry points, bit for bit; its `gains` and `k_ff` are the last backward pass's, made at
/// the iterate before (the feedback of the last LQ subproblem solved, as in real-time
/// iteration schemes), and its `projected_gradient_norm` is NaN (not computed at the
/// returned trajectory). That pass would only have given gains and one more convergence
/// test: a re-plan that plays its controls, or starts the next from its feedback law,
/// saves a linearised rollout and a backward pass.
pub fn solve_realtime<P: Problem<NX, NU> + ?Sized, const NX: usize, const NU: usize>(
    problem: &P,
    x0: &SVector<f64, NX>,
    start: Start<'_, '_, NX, NU>,
    options: &IlqrOptions,
    ws: &mut Workspace<NX, NU>,
) -> Result<Solution<NX, NU>> {
    solve_from(
        problem,
        x0,
        start,
        options,
        AtLimit::Return,
        ws,
        &mut |_: &IterationInfo| true,
    )
}

/// The solve loop behind [`solve`] and [`solve_observed`], generic in the observer so
/// that [`solve`]'s no-op one costs nothing.
pub(crate) fn solve_with<P, O, const NX: usize, const NU: usize>(
    problem: &P,
    x0: &SVector<f64, NX>,
    u_init: &[SVector<f64, NU>],
    options: &IlqrOptions,
    ws: &mut Workspace<NX, NU>,
    observer: &mut O,
) -> Result<Solution<NX, NU>>
where
    P: Problem<NX, NU> + ?Sized,
    O: FnMut(&IterationInfo) -> bool + ?Sized,
{
    solve_from(
        problem,
        x0,
        Start::Controls(u_init),
        options,
        AtLimit::Relinearize,
        ws,
        observer,
    )
}

/// What a solve starts from.
#[derive(Debug, Clone, Copy)]
pub enum Start<'a, 'p, const NX: usize, const NU: usize> {
    /// Controls, played open loop.
    Controls(&'a [SVector<f64, NU>]),
    /// A feedback policy, played closed loop from `x0`.
    Policy(&'a Policy<'p, NX, NU>),
}

/// What a solve does after a step accepted by its last permitted iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AtLimit {
    /// Linearise along it and make a backward pass (gains on the returned trajectory).
    Relinearize,
    /// Return it ([`solve_realtime`]).
    Return,
}

fn solve_from<P, O, const NX: usize, const NU: usize>(
    problem: &P,
    x0: &SVector<f64, NX>,
    start: Start<'_, '_, NX, NU>,
    options: &IlqrOptions,
    at_limit: AtLimit,
    ws: &mut Workspace<NX, NU>,
    observer: &mut O,
) -> Result<Solution<NX, NU>>
where
    P: Problem<NX, NU> + ?Sized,
    O: FnMut(&IterationInfo) -> bool + ?Sized,
{
    options.validate()?;
    let u_init = match &start {
        Start::Controls(u) => u,
        Start::Policy(p) => p.u,
    };
    prepare(problem, x0, u_init, ws, true)?;
    let feedback = matches!(start, Start::Policy(_));
    if let Start::Policy(policy) = start {
        ws.load_policy(policy)?;
    }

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

    // Whether the problem has second-order terms to add, and whether the next backward
    // pass should add them (`SecondOrder::Always` from the first pass on).
    let has_second = ws.second_count > 0 && options.second_order != SecondOrder::Off;
    // (`want_second` with `second_until = 0` makes Gauss–Newton passes.)
    let every_pass = matches!(
        options.second_order,
        SecondOrder::Always | SecondOrder::Newton
    );
    let mut want_second = has_second && every_pass;
    let mut cost = if feedback {
        ws.rollout_policy(problem, x0, want_second)
    } else {
        ws.rollout_linearized(problem, x0, want_second, false)
    };
    let mut history = Vec::with_capacity(options.max_iterations + 1);
    history.push(cost);
    if !cost.is_finite() {
        return Ok(ws.solution(Status::NonFinite, cost, history, 0, f64::NAN, mu));
    }

    let mut iterations = 0;
    let mut grad_norm = f64::NAN;
    let mut relinearize = true;
    // Whether `fx`, `fu` (and `hess`) already hold the Jacobians (Hessians) along the
    // current trajectory.
    let mut have_jacobians = true;
    let mut have_hessians = want_second;
    let mut cost_converged = false;
    // An accepted iteration is reported once the gradient at its trajectory is known.
    let mut pending: Option<IterationInfo> = None;
    // Whether the last iteration accepted a full step (true before the first).
    let mut full_last = true;
    let give_up_early = problem.costs_non_negative();
    // The observer asked to stop.
    let mut stop = false;
    let status = 'outer: loop {
        if relinearize {
            if have_jacobians && (have_hessians || !want_second) {
                ws.expand(problem);
            } else {
                ws.linearize(problem, want_second);
                have_hessians = want_second;
            }
            ws.adjoint_gradient();
            grad_norm = ws.projected_gradient_norm();
            relinearize = false;
            if let Some(info) = pending.take() {
                stop = !observer(&IterationInfo {
                    projected_gradient: grad_norm,
                    ..info
                });
            }
            if !grad_norm.is_finite() {
                break Status::NonFinite;
            }
        }

        // Backward pass, raising μ until Quu + μI is positive definite. A failure (Quu
        // indefinite, or not finite) at a step with second-order terms shortens them to
        // the steps before it, for this pass and the rest of the solve (with `Newton`:
        // drops them, for this pass only), and the pass is made again at the same μ: only
        // a Gauss–Newton failure raises μ.
        let mut until = if want_second && have_hessians {
            ws.second_until
        } else {
            0
        };
        ws.step_inexact = false;
        let dv = loop {
            let pass = match options.step_qp {
                StepQp::Horizon => ws.horizon_pass(mu, &options.box_qp, until),
                StepQp::Stage => ws.backward_pass(mu, &options.box_qp, until),
            };
            match pass {
                Backward::Done(dv) => break dv,
                Backward::NonFinite(k) | Backward::NotPositiveDefinite(k) if k < until => {
                    if options.second_order == SecondOrder::Newton {
                        until = 0;
                    } else {
                        until = k;
                        ws.second_until = k;
                    }
                }
                Backward::NonFinite(_) => break 'outer Status::NonFinite,
                Backward::NotPositiveDefinite(_) => {
                    increase(&mut mu, &mut dmu);
                    if mu > options.mu_max {
                        break 'outer Status::RegularizationLimit;
                    }
                }
            }
        };

        // Stop here, after the pass, so the gains belong to the returned trajectory.
        if cost_converged || grad_norm <= options.tol_grad {
            let fixed = iterations == 0
                && (0..problem.horizon()).all(|k| {
                    let (lo, hi) = problem.control_bounds(k);
                    lo == hi
                });
            break if fixed {
                Status::NothingToOptimise
            } else {
                Status::Converged
            };
        }
        // An (almost) unregularised model that predicts no relative progress, unless a
        // kink cuts its step short (a later step, from the kink, may make progress).
        if mu <= options.mu_min
            && !ws.step_meets_kink
            && !ws.step_inexact
            && -(dv[0] + dv[1]) <= options.tol_cost_rel * cost.abs()
        {
            break Status::Converged;
        }
        // After the convergence tests: a solve that ends here anyway keeps its status.
        if stop {
            break Status::Stopped;
        }
        if iterations >= options.max_iterations {
            break Status::IterationLimit;
        }
        iterations += 1;

        // Whether the full step, if accepted, is likely to make the next pass a second-order
        // one: then its rollout computes the Hessians too.
        let second_next = has_second
            && ws.second_until > 0
            && match options.second_order {
                SecondOrder::Always | SecondOrder::Newton => true,
                _ => {
                    mu <= options.mu_min
                        && -(dv[0] + dv[1]) <= options.second_order_below * cost.abs()
                }
            };
        let mu_pass = mu;
        let mut accepted = None;
        // Only the first (full) step is rolled out with its Jacobians, and only when the
        // last iteration took a full step: it is then usually accepted, while after a
        // shorter step the full one tends to be rejected again (and the Jacobians of an
        // accepted candidate without them are made once, by `linearize`).
        // A real-time solve's last step is returned as it is: no Jacobians along it.
        let last = at_limit == AtLimit::Return && iterations >= options.max_iterations;
        let mut jacobians = full_last && !last;
        let mut candidate_jacobians = false;
        for &alpha in &options.line_search_steps {
            let expected = -alpha * (dv[0] + alpha * dv[1]);
            let accepts = |new_cost: f64| {
                reduction_ratio(cost, new_cost, expected) > options.min_reduction_ratio
            };
            let new_cost = ws.forward_pass(
                problem,
                x0,
                alpha,
                jacobians,
                second_next,
                give_up_early,
                &accepts,
            );
            candidate_jacobians = jacobians;
            jacobians = false;
            if !new_cost.is_finite() {
                continue;
            }
            if accepts(new_cost) {
                accepted = Some((new_cost, alpha, expected));
                break;
            }
        }

        match accepted {
            Some((new_cost, alpha, expected)) => {
                decrease(&mut mu, &mut dmu);
                let full = alpha == options.line_search_steps[0];
                full_last = full;
                let stopped_on_kink = ws.candidate_stopped_on_kink();
                // A step cut short (on a kink, or by the line search) makes little progress
                // by construction; only a later full step tells whether the cost converged.
                let truncated = stopped_on_kink || !full || ws.step_inexact;
                std::mem::swap(&mut ws.x, &mut ws.x_new);
                std::mem::swap(&mut ws.u, &mut ws.u_new);
                have_jacobians = candidate_jacobians;
                have_hessians = candidate_jacobians && second_next;
                if have_jacobians {
                    std::mem::swap(&mut ws.fx, &mut ws.fx_new);
                    std::mem::swap(&mut ws.fu, &mut ws.fu_new);
                }
                if have_hessians {
                    std::mem::swap(&mut ws.hess, &mut ws.hess_new);
                }
                let old = cost;
                cost = new_cost;
                history.push(cost);
                if last {
                    grad_norm = f64::NAN;
                    break Status::IterationLimit;
                }
                relinearize = true;
                cost_converged = !truncated && old - cost <= options.tol_cost_rel * old.abs();
                want_second = has_second
                    && match options.second_order {
                        SecondOrder::Always | SecondOrder::Newton => true,
                        _ => {
                            !truncated
                                && mu_pass <= options.mu_min
                                && old - cost <= options.second_order_below * old.abs()
                        }
                    };
                pending = Some(IterationInfo {
                    iteration: iterations,
                    cost,
                    regularization: mu,
                    step: alpha,
                    expected_reduction: expected,
                    actual_reduction: old - cost,
                    projected_gradient: f64::NAN,
                    second_order_steps: until,
                });
            }
            None => {
                increase(&mut mu, &mut dmu);
                // The next pass is regularised: a tail pass would not be second-order.
                want_second = has_second && every_pass;
                stop = !observer(&IterationInfo {
                    iteration: iterations,
                    cost,
                    regularization: mu,
                    step: 0.0,
                    expected_reduction: 0.0,
                    actual_reduction: 0.0,
                    projected_gradient: grad_norm,
                    second_order_steps: until,
                });
                if mu > options.mu_max {
                    break Status::LineSearchFailed;
                }
            }
        }
    };
    Ok(ws.solution(status, cost, history, iterations, grad_norm, mu))
}

/// Actual over predicted reduction of a candidate, `(cost − new_cost) / expected`, or its
/// sign when the model predicts none (`expected ≤ 0`). Monotone: never larger for a larger
/// `new_cost`.
#[inline]
pub(super) fn reduction_ratio(cost: f64, new_cost: f64, expected: f64) -> f64 {
    let dcost = cost - new_cost;
    if expected > 0.0 {
        dcost / expected
    } else if dcost > 0.0 {
        1.0
    } else if dcost < 0.0 {
        -1.0
    } else {
        0.0
    }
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
    ws.linearize(problem, false);
    ws.adjoint_gradient();
    if !ws.grad.iter().all(all_finite) {
        return Err(RegenError::NonFinite("the adjoint gradient".into()));
    }
    Ok((cost, ws.grad))
}
