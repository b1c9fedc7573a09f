//! What a solve is asked to do ([`IlqrOptions`]) and how it ended ([`Status`]).

use std::fmt;

use super::boxqp::BoxQpOptions;
use crate::error::{RegenError, Result, check_finite, check_non_negative, check_positive};

/// Options of [`solve`](super::solve); the defaults follow `iLQG.m` except where noted.
/// This `Default` is the one place of the solver's defaults (set-up files name only what
/// they change, in `[solver.ilqr]`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IlqrOptions {
    /// Forward passes (accepted or not) before giving up. 300, the experiments' value
    /// (so their TOML files need not repeat it); converged plans take far fewer.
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
    /// How the bound-constrained step is solved: one box QP over the whole horizon, or one
    /// per time step inside the backward pass ([`StepQp`]).
    pub step_qp: StepQp,
    /// Options of the box QP's projected-Newton iteration (per step, or over the horizon).
    pub box_qp: BoxQpOptions,
    /// When the backward pass adds the dynamics' second-order terms, for a problem that
    /// provides them ([`Problem::second_order_outputs`](super::Problem::second_order_outputs)).
    /// Off by default: on the reaching problems they cost more than they save
    /// (docs/MODEL.md §6.3).
    pub second_order: SecondOrder,
    /// [`SecondOrder::Tail`]: the pass after an accepted, unregularised full step that lowered
    /// the cost by less than this (relative) is a DDP pass.
    pub second_order_below: f64,
}

string_choice! {
    /// When the backward pass adds the second-order terms of the dynamics,
    /// `Σ_i λ_{k+1}[i]·∇²f_{k,i}` with `λ` the adjoint of the current trajectory: a pass with
    /// them on every step takes, unconstrained, the exact Newton step of `J(u)`. A pass whose
    /// `Quu` is not positive definite at a step with them keeps them at the earlier steps only,
    /// for the rest of the solve, and is made again at the same `μ`.
    pub enum SecondOrder {
        /// Never: Gauss–Newton (iLQR) passes only, the solver's iterates before the option.
        Off = "off",
        /// In the tail: after an accepted full step with `μ ≤ mu_min` (not cut short by a kink)
        /// that lowered the cost by less than `second_order_below`, relative. Until then the
        /// iterates are those of `Off`.
        Tail = "tail",
        /// In every pass.
        Always = "always",
        /// Tried in every pass on every step; a pass where they leave `Quu` indefinite is
        /// made again Gauss–Newton (at the same `μ`), that pass only: Newton where the model
        /// is convex, Gauss–Newton where it is not.
        Newton = "newton",
    }
}

string_choice! {
    /// How the backward pass solves the step under the control bounds.
    pub enum StepQp {
        /// One box QP over every control of the horizon at once, on the Riccati structure
        /// (projected Newton whose inner iterations are Riccati sweeps; `horizon.rs`): the
        /// quadratic model's own minimiser under the bounds, so a full step is one the model
        /// predicts.
        Horizon = "horizon",
        /// One box QP per time step, for the value function of the tail (Tassa, Mansard &
        /// Todorov 2014): cheaper per pass, but the clamped steps together may raise the
        /// model, and the line search then shortens them.
        Stage = "stage",
    }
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
            step_qp: StepQp::Stage,
            box_qp: BoxQpOptions::default(),
            second_order: SecondOrder::Off,
            second_order_below: 1e-5,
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
        if self.mu_init > self.mu_max {
            // (the first regularised pass would give up at once)
            return Err(RegenError::InvalidParameter {
                name: "mu_init".into(),
                value: self.mu_init,
                reason: format!("must not exceed mu_max = {}", self.mu_max),
            });
        }
        if !(self.mu_factor > 1.0 && self.mu_factor.is_finite()) {
            return Err(RegenError::InvalidParameter {
                name: "mu_factor".into(),
                value: self.mu_factor,
                reason: "must be finite and > 1".into(),
            });
        }
        // Bounds that keep one solve's time and memory finite (the workspace holds
        // `max_iterations + 1` costs; each iteration tries every line-search step).
        if self.max_iterations > MAX_ITERATIONS {
            return Err(RegenError::InvalidParameter {
                name: "max_iterations".into(),
                value: self.max_iterations as f64,
                reason: format!("must be at most {MAX_ITERATIONS}"),
            });
        }
        if self.line_search_steps.is_empty() || self.line_search_steps.len() > MAX_LINE_SEARCH_STEPS
        {
            return Err(RegenError::InvalidInput(format!(
                "line_search_steps must hold 1 to {MAX_LINE_SEARCH_STEPS} steps"
            )));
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
        check_non_negative("min_reduction_ratio", self.min_reduction_ratio)?;
        check_non_negative("second_order_below", self.second_order_below)?;
        let q = &self.box_qp;
        if q.max_iterations == 0 || q.max_iterations > MAX_BOX_QP_ITERATIONS {
            return Err(RegenError::InvalidParameter {
                name: "box_qp.max_iterations".into(),
                value: q.max_iterations as f64,
                reason: format!("must lie in [1, {MAX_BOX_QP_ITERATIONS}]"),
            });
        }
        check_non_negative("box_qp.min_grad", q.min_grad)?;
        check_non_negative("box_qp.min_rel_improve", q.min_rel_improve)?;
        if !(q.armijo > 0.0 && q.armijo < 1.0) {
            return Err(RegenError::InvalidParameter {
                name: "box_qp.armijo".into(),
                value: q.armijo,
                reason: "must lie in (0, 1)".into(),
            });
        }
        check_positive("box_qp.min_step", q.min_step)?;
        if !(q.step_dec > 0.0 && q.step_dec < 1.0) || q.min_step >= 1.0 {
            return Err(RegenError::InvalidParameter {
                name: "box_qp.step_dec".into(),
                value: q.step_dec,
                reason: "must lie in (0, 1), with box_qp.min_step < 1".into(),
            });
        }
        Ok(())
    }
}

/// The most iLQR iterations one solve may be given.
pub const MAX_ITERATIONS: usize = 100_000;
/// The most step sizes the line search may try per iteration.
pub const MAX_LINE_SEARCH_STEPS: usize = 64;
/// The most projected-Newton iterations per box QP.
pub const MAX_BOX_QP_ITERATIONS: usize = 10_000;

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
    /// The observer of [`solve_observed`](super::solve_observed) returned `false`.
    Stopped,
    /// Every control is fixed by its bounds (`lo == hi`): the start is the only
    /// admissible sequence, so there was nothing to optimise.
    NothingToOptimise,
}

impl Status {
    /// Every status, in declaration order.
    pub const ALL: [Status; 7] = [
        Status::Converged,
        Status::IterationLimit,
        Status::LineSearchFailed,
        Status::NonFinite,
        Status::RegularizationLimit,
        Status::Stopped,
        Status::NothingToOptimise,
    ];

    /// The status's name in result files (`converged`, `iteration_limit`, …).
    pub fn name(self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::IterationLimit => "iteration_limit",
            Status::LineSearchFailed => "line_search_failed",
            Status::NonFinite => "non_finite",
            Status::RegularizationLimit => "regularization_limit",
            Status::Stopped => "stopped",
            Status::NothingToOptimise => "nothing_to_optimise",
        }
    }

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
            Status::Stopped => "stopped by the caller's callback",
            Status::NothingToOptimise => {
                "every control is fixed by its bounds: nothing to optimise"
            }
        }
    }

    pub fn is_converged(self) -> bool {
        self == Status::Converged
    }

    /// A plan to trust: converged, or the only admissible one.
    pub fn is_success(self) -> bool {
        matches!(self, Status::Converged | Status::NothingToOptimise)
    }
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.message())
    }
}
