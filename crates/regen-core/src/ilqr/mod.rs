//! Control-limited iLQR (Li & Todorov 2004; Tassa, Mansard & Todorov 2014).
//!
//! A [`Problem`] supplies discrete dynamics `x_{k+1} = f_k(x_k, u_k)` with their
//! Jacobians, a running cost with its second-order expansion, a terminal cost and box
//! bounds on the controls. [`solve`] minimises
//! `J(u) = Σ_k l_k(x_k, u_k) + φ(x_N)` over the controls from a fixed `x0`.
//!
//! The backward pass is Gauss–Newton (iLQR) by default: a problem needs Jacobians only.
//! A problem that also provides the Hessians of its nonlinear state components
//! ([`Problem::second_order_outputs`], [`Problem::step_linearized_second`]) can have the
//! dynamics' second-order terms `λ·f_xx`, `λ·f_ux`, `λ·f_uu` added (`λ` the trajectory's
//! adjoint: a stagewise Newton pass), from the start or once the iteration is in its tail
//! ([`SecondOrder`]; off by default, see its documentation).
//!
//! A solve starts from controls ([`solve`]) or from a feedback policy played closed loop
//! ([`solve_policy`]); [`solve_realtime`] is either as an MPC re-plan (real-time iteration)
//! makes it, returning the step of its last permitted iteration without linearising along
//! it.

mod backward;
mod boxqp;
mod horizon;
mod kink;
mod options;
mod solver;
#[cfg(test)]
mod tests;

use nalgebra::{SMatrix, SVector};

pub use boxqp::{BoxQpOptions, BoxQpSolution, BoxQpStatus, box_qp};
pub use options::{IlqrOptions, MAX_ITERATIONS, SecondOrder, Status, StepQp};
pub(crate) use solver::solve_with;
pub use solver::{
    IterationInfo, Policy, Solution, Start, Workspace, cost_gradient, policy_start, solve,
    solve_allocating, solve_observed, solve_policy, solve_realtime,
};

/// Second-order expansion of a running cost at (x, u).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunningExpansion<const NX: usize, const NU: usize> {
    pub l: f64,
    pub lx: SVector<f64, NX>,
    pub lu: SVector<f64, NU>,
    pub lxx: SMatrix<f64, NX, NX>,
    pub luu: SMatrix<f64, NU, NU>,
    pub lux: SMatrix<f64, NU, NX>,
}

impl<const NX: usize, const NU: usize> RunningExpansion<NX, NU> {
    pub fn zeros() -> Self {
        Self {
            l: 0.0,
            lx: SVector::zeros(),
            lu: SVector::zeros(),
            lxx: SMatrix::zeros(),
            luu: SMatrix::zeros(),
            lux: SMatrix::zeros(),
        }
    }
}

/// The Hessian of one component `i` of `x_{k+1} = f_k(x_k, u_k)` in `(x_k, u_k)`, by
/// blocks: `xx = ∂²f_i/∂x²`, `ux = ∂²f_i/∂u∂x`, `uu = ∂²f_i/∂u²`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepHessian<const NX: usize, const NU: usize> {
    pub xx: SMatrix<f64, NX, NX>,
    pub ux: SMatrix<f64, NU, NX>,
    pub uu: SMatrix<f64, NU, NU>,
}

impl<const NX: usize, const NU: usize> StepHessian<NX, NU> {
    pub fn zeros() -> Self {
        Self {
            xx: SMatrix::zeros(),
            ux: SMatrix::zeros(),
            uu: SMatrix::zeros(),
        }
    }
}

/// Second-order expansion of the terminal cost at x.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerminalExpansion<const NX: usize> {
    pub l: f64,
    pub lx: SVector<f64, NX>,
    pub lxx: SMatrix<f64, NX, NX>,
}

impl<const NX: usize> TerminalExpansion<NX> {
    pub fn zeros() -> Self {
        Self {
            l: 0.0,
            lx: SVector::zeros(),
            lxx: SMatrix::zeros(),
        }
    }
}

/// An optimal-control problem over `N = horizon()` control intervals.
///
/// `Sync` so that many independent solves (each with its own [`Workspace`]) can share
/// one problem across threads; a single solve never spawns threads.
pub trait Problem<const NX: usize, const NU: usize>: Sync {
    /// N control intervals.
    fn horizon(&self) -> usize;
    fn step(&self, k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> SVector<f64, NX>;
    /// x_{k+1} and its Jacobians ∂x_{k+1}/∂x_k (NX×NX), ∂x_{k+1}/∂u_k (NX×NU).
    /// x_{k+1} must be `step`'s: [`solve`] rolls its trajectories out with this method.
    fn step_linearized(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>);
    fn running_cost(&self, k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64;
    fn running_expansion(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> RunningExpansion<NX, NU>;
    fn terminal_cost(&self, x: &SVector<f64, NX>) -> f64;
    fn terminal_expansion(&self, x: &SVector<f64, NX>) -> TerminalExpansion<NX>;
    /// Box bounds on u_k; lo == hi fixes a component.
    fn control_bounds(&self, k: usize) -> (SVector<f64, NU>, SVector<f64, NU>);

    /// Known kinks of u_k: `Some(b)` in component `i` when the dynamics or the running cost
    /// are continuous in `u_i` but only piecewise smooth, with one-sided derivatives that
    /// differ at `u_i = b`. At `u_i = b`, `step_linearized` and `running_expansion` must
    /// give the left-sided derivatives (of the branch `u_i ≤ b`), and the `_side` methods
    /// the right-sided ones. [`solve`] treats a breakpoint like a bound that it may cross
    /// only after stopping on it: see the solver's documentation. Default: none.
    ///
    /// Kinks are taken to be separable: the one-sided derivatives in `u_i` depend only on
    /// the side of `u_i` (with two components on their kinks at once, mixed second
    /// derivatives `l_{u_i u_j}` come from the expansion with both right-sided).
    fn control_breakpoints(&self, _k: usize) -> [Option<f64>; NU] {
        [None; NU]
    }

    /// `step_linearized` with the derivatives in the components with `right[i]` taken from
    /// the right, at a control on those breakpoints. Only `∂x_{k+1}/∂u_k`'s columns `i`
    /// with `right[i]` are used. A problem without breakpoints needs no override.
    fn step_linearized_side(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        _right: [bool; NU],
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        self.step_linearized(k, x, u)
    }

    /// The right-sided `∂x_{k+1}/∂u_k` and cost expansion at a control on breakpoints
    /// (`step_linearized_side`'s `fu` and `running_expansion_side`), given the left-sided
    /// ones at the same point (`step_linearized`'s `fu`, `running_expansion`'s `e`): a
    /// problem may rescale those instead of linearising again. Only the parts named in the
    /// `_side` methods are used. Default: the `_side` methods.
    fn linearize_side(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        right: [bool; NU],
        _fu: &SMatrix<f64, NX, NU>,
        _e: &RunningExpansion<NX, NU>,
    ) -> (SMatrix<f64, NX, NU>, RunningExpansion<NX, NU>) {
        (
            self.step_linearized_side(k, x, u, right).2,
            self.running_expansion_side(k, x, u, right),
        )
    }

    /// Whether `running_cost` and `terminal_cost` are never negative (for any state and
    /// control, NaN aside). The line search then stops rolling out a candidate at the
    /// first step where its cost so far already fails the acceptance test, which a cost
    /// that can only grow cannot pass later: the same decisions, bit for bit, in less
    /// time. Default: false.
    fn costs_non_negative(&self) -> bool {
        false
    }

    /// The components `i` of `x_{k+1}` that depend nonlinearly on `(x_k, u_k)` and whose
    /// Hessians [`Problem::step_linearized_second`] provides; every other component must be
    /// affine in `(x_k, u_k)` (its second derivatives are taken to be zero). The same for
    /// every `k`. Default: none, and the solver stays Gauss–Newton whatever
    /// [`IlqrOptions::second_order`] asks for.
    fn second_order_outputs(&self) -> [bool; NX] {
        [false; NX]
    }

    /// `step_linearized` (the same state and Jacobians) and, in `hessians`, the Hessians of
    /// the components flagged by [`Problem::second_order_outputs`], in increasing order
    /// (`hessians.len()` is their number). At a breakpoint the second derivatives are
    /// left-sided, like the Jacobians. Default: `step_linearized`, with `hessians` untouched
    /// (there are none to fill without an override of `second_order_outputs`).
    fn step_linearized_second(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        _hessians: &mut [StepHessian<NX, NU>],
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        self.step_linearized(k, x, u)
    }

    /// `running_expansion` with right-sided derivatives in the components with `right[i]`
    /// (`lu[i]`, row and column `i` of `luu`, row `i` of `lux` are used).
    fn running_expansion_side(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        _right: [bool; NU],
    ) -> RunningExpansion<NX, NU> {
        self.running_expansion(k, x, u)
    }
}
