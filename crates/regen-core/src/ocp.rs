//! Optimal control problems: a model discretised by RK4, a stage cost and box bounds,
//! assembled into an [`ilqr::Problem`](crate::ilqr::Problem); and the smoothing homotopy
//! that carries a solution across the hybrid damper's kink at `u_r` (docs/MODEL.md §3).

use nalgebra::{SMatrix, SVector};

use crate::error::{RegenError, Result};
use crate::ilqr::{
    self, IlqrOptions, IterationInfo, Problem, RunningExpansion, Solution, Status, StepHessian,
    TerminalExpansion, Workspace,
};
use crate::integrator::Rk4;
use crate::models::Dynamics;
use crate::simulate::Trajectory;

/// A running cost `l(x, u)` (per unit time) and a terminal cost `φ(x)`, with analytic
/// second-order expansions.
pub trait StageCost<const NX: usize, const NU: usize>: Sync {
    fn running(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64;
    fn running_expansion(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> RunningExpansion<NX, NU>;
    fn terminal(&self, _x: &SVector<f64, NX>) -> f64 {
        0.0
    }
    fn terminal_expansion(&self, x: &SVector<f64, NX>) -> TerminalExpansion<NX> {
        TerminalExpansion {
            l: self.terminal(x),
            lx: SVector::zeros(),
            lxx: SMatrix::zeros(),
        }
    }
    /// Whether `running` and `terminal` are never negative ([`Problem::costs_non_negative`]).
    /// Default: false.
    fn non_negative(&self) -> bool {
        false
    }
    /// Controls at which `l` has a kink in `u_i` (as [`Dynamics::control_breakpoints`];
    /// at the kink `running_expansion` is left-sided). Default: none.
    fn control_breakpoints(&self) -> [Option<f64>; NU] {
        [None; NU]
    }
    /// `running_expansion` with right-sided derivatives in the components with `right[i]`.
    fn running_expansion_side(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        _right: [bool; NU],
    ) -> RunningExpansion<NX, NU> {
        self.running_expansion(x, u)
    }
}

/// Box bounds on the controls; `lo == hi` fixes a component.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds<const NU: usize> {
    pub lo: SVector<f64, NU>,
    pub hi: SVector<f64, NU>,
}

impl<const NU: usize> Bounds<NU> {
    pub fn new(lo: SVector<f64, NU>, hi: SVector<f64, NU>) -> Result<Self> {
        for i in 0..NU {
            if !(lo[i].is_finite() && hi[i].is_finite() && lo[i] <= hi[i]) {
                return Err(RegenError::InvalidInput(format!(
                    "control bound {i}: [{}, {}] must be finite with lo <= hi",
                    lo[i], hi[i]
                )));
            }
        }
        Ok(Self { lo, hi })
    }

    /// The same bounds with component `i` fixed at `value`.
    pub fn fix(mut self, i: usize, value: f64) -> Self {
        self.lo[i] = value;
        self.hi[i] = value;
        self
    }

    pub fn clamp(&self, u: &SVector<f64, NU>) -> SVector<f64, NU> {
        u.zip_zip_map(&self.lo, &self.hi, |v, l, h| v.clamp(l, h))
    }
}

/// `min Σ_k dt·l(x_k, u_k) + φ(x_N)` subject to `x_{k+1} = RK4(x_k, u_k)` and bounds.
#[derive(Debug, Clone)]
pub struct Ocp<M, C, const NU: usize> {
    pub model: M,
    pub cost: C,
    pub rk4: Rk4,
    pub horizon: usize,
    pub bounds: Bounds<NU>,
}

impl<M, C, const NX: usize, const NU: usize> Problem<NX, NU> for Ocp<M, C, NU>
where
    M: Dynamics<NX, NU>,
    C: StageCost<NX, NU>,
{
    fn horizon(&self) -> usize {
        self.horizon
    }

    #[inline]
    fn step(&self, _k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> SVector<f64, NX> {
        self.rk4.step(&self.model, x, u)
    }

    #[inline]
    fn step_linearized(
        &self,
        _k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        self.rk4.step_linearized(&self.model, x, u)
    }

    /// The model's ([`Dynamics::second_order_outputs`]).
    fn second_order_outputs(&self) -> [bool; NX] {
        self.model.second_order_outputs()
    }

    #[inline]
    fn step_linearized_second(
        &self,
        _k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        hessians: &mut [StepHessian<NX, NU>],
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        self.rk4.step_linearized_second(&self.model, x, u, hessians)
    }

    #[inline]
    fn running_cost(&self, _k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        self.rk4.dt * self.cost.running(x, u)
    }

    #[inline]
    fn running_expansion(
        &self,
        _k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> RunningExpansion<NX, NU> {
        self.scaled(self.cost.running_expansion(x, u))
    }

    fn terminal_cost(&self, x: &SVector<f64, NX>) -> f64 {
        self.cost.terminal(x)
    }

    /// The cost's own answer: `dt > 0` scales the running cost.
    fn costs_non_negative(&self) -> bool {
        self.cost.non_negative()
    }

    fn terminal_expansion(&self, x: &SVector<f64, NX>) -> TerminalExpansion<NX> {
        self.cost.terminal_expansion(x)
    }

    fn control_bounds(&self, _k: usize) -> (SVector<f64, NU>, SVector<f64, NU>) {
        (self.bounds.lo, self.bounds.hi)
    }

    /// The kinks of the model and of the cost (the hybrid damper's `u_r` in `u3`, where
    /// either `d(u3)` or `P_rege(u3)` has one). A component may have one breakpoint only:
    /// where both have one, they must agree (they come from the same damper).
    fn control_breakpoints(&self, _k: usize) -> [Option<f64>; NU] {
        let (m, c) = (
            self.model.control_breakpoints(),
            self.cost.control_breakpoints(),
        );
        std::array::from_fn(|i| {
            debug_assert!(
                m[i].is_none() || c[i].is_none() || m[i] == c[i],
                "two breakpoints in u{i}"
            );
            m[i].or(c[i])
        })
    }

    #[inline]
    fn step_linearized_side(
        &self,
        _k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        right: [bool; NU],
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        self.rk4.step_linearized_side(&self.model, x, u, right)
    }

    /// `∂x⁺/∂u` from the model's [`Dynamics::rk4_jacobian_u_side`] (which may rescale the
    /// left-sided one); the cost's expansion is recomputed only where the cost itself has a
    /// kink in a right-sided component (elsewhere its left expansion is the right one).
    #[inline]
    fn linearize_side(
        &self,
        _k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        right: [bool; NU],
        fu: &SMatrix<f64, NX, NU>,
        e: &RunningExpansion<NX, NU>,
    ) -> (SMatrix<f64, NX, NU>, RunningExpansion<NX, NU>) {
        let fu_right = self.model.rk4_jacobian_u_side(&self.rk4, x, u, right, fu);
        let cost_kinks = self.cost.control_breakpoints();
        let e_right = if (0..NU).any(|i| right[i] && cost_kinks[i].is_some()) {
            self.scaled(self.cost.running_expansion_side(x, u, right))
        } else {
            *e
        };
        (fu_right, e_right)
    }

    #[inline]
    fn running_expansion_side(
        &self,
        _k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        right: [bool; NU],
    ) -> RunningExpansion<NX, NU> {
        self.scaled(self.cost.running_expansion_side(x, u, right))
    }
}

impl<M, C, const NU: usize> Ocp<M, C, NU> {
    /// A per-unit-time expansion times `dt`.
    #[inline]
    fn scaled<const NX: usize>(&self, e: RunningExpansion<NX, NU>) -> RunningExpansion<NX, NU> {
        let dt = self.rk4.dt;
        RunningExpansion {
            l: e.l * dt,
            lx: e.lx * dt,
            lu: e.lu * dt,
            lxx: e.lxx * dt,
            luu: e.luu * dt,
            lux: e.lux * dt,
        }
    }
}

impl<M, C, const NU: usize> Ocp<M, C, NU> {
    /// The problem's cost of an executed trajectory (`x_0 … x_N`, `u_0 … u_{N−1}`), e.g.
    /// of a plan played on the plant; the same sum as the solver's.
    pub fn trajectory_cost<const NX: usize, const NQ: usize>(
        &self,
        traj: &Trajectory<NX, NU, NQ>,
    ) -> f64
    where
        Self: Problem<NX, NU>,
    {
        traj.controls
            .iter()
            .enumerate()
            .map(|(k, u)| self.running_cost(k, &traj.states[k], u))
            .sum::<f64>()
            + self.terminal_cost(&traj.final_state())
    }
}

/// The outcome of a homotopy: the exact problem's solution and the work spent on the way.
#[derive(Debug, Clone)]
pub struct HomotopySolution<const NX: usize, const NU: usize> {
    /// Solution of the last (exact) stage.
    pub solution: Solution<NX, NU>,
    /// Iterations summed over all stages.
    pub iterations: usize,
    /// Final cost of each stage, in order.
    pub stage_costs: Vec<f64>,
}

/// Solve a sequence of problems `build(ε)` for `ε` in `schedule`, each warm-started from
/// the previous solution. The schedule should end at 0 (the exact problem).
///
/// Why: the hybrid module's `P_rege` (and, with `u_r ≠ d2/d3`, its `d`) has a kink at
/// `u_r` where the optimum sits; one-sided derivatives stall a Newton-type method there,
/// while the smoothed problems lead it to the kink.
pub fn solve_homotopy<P, F, const NX: usize, const NU: usize>(
    build: F,
    schedule: &[f64],
    x0: &SVector<f64, NX>,
    u_init: &[SVector<f64, NU>],
    options: &IlqrOptions,
    workspace: &mut Workspace<NX, NU>,
) -> Result<HomotopySolution<NX, NU>>
where
    P: Problem<NX, NU>,
    F: Fn(f64) -> P,
{
    // A no-op observer, compiled away as in `ilqr::solve`.
    homotopy_with(
        build,
        schedule,
        x0,
        u_init,
        options,
        workspace,
        &mut |_: &IterationInfo| true,
    )
}

/// [`solve_homotopy`] with `observer` passed to every stage's
/// [`ilqr::solve_observed`]: its iteration numbers start again at 1 with each stage.
/// When it returns `false`, that stage ends in [`Status::Stopped`] and the homotopy stops
/// there, returning that stage's solution (not the exact problem's unless it was the last).
pub fn solve_homotopy_observed<P, F, const NX: usize, const NU: usize>(
    build: F,
    schedule: &[f64],
    x0: &SVector<f64, NX>,
    u_init: &[SVector<f64, NU>],
    options: &IlqrOptions,
    workspace: &mut Workspace<NX, NU>,
    observer: &mut dyn FnMut(&IterationInfo) -> bool,
) -> Result<HomotopySolution<NX, NU>>
where
    P: Problem<NX, NU>,
    F: Fn(f64) -> P,
{
    homotopy_with(build, schedule, x0, u_init, options, workspace, observer)
}

fn homotopy_with<P, F, O, const NX: usize, const NU: usize>(
    build: F,
    schedule: &[f64],
    x0: &SVector<f64, NX>,
    u_init: &[SVector<f64, NU>],
    options: &IlqrOptions,
    workspace: &mut Workspace<NX, NU>,
    observer: &mut O,
) -> Result<HomotopySolution<NX, NU>>
where
    P: Problem<NX, NU>,
    F: Fn(f64) -> P,
    O: FnMut(&IterationInfo) -> bool + ?Sized,
{
    let schedule: &[f64] = if schedule.is_empty() {
        &[0.0]
    } else {
        schedule
    };
    let mut u = u_init.to_vec();
    let mut iterations = 0;
    let mut stage_costs = Vec::with_capacity(schedule.len());
    let mut last = None;
    for &eps in schedule {
        let problem = build(eps);
        let sol = ilqr::solve_with(&problem, x0, &u, options, workspace, observer)?;
        iterations += sol.iterations;
        stage_costs.push(sol.cost);
        // A stopped stage ends the homotopy too: the caller asked to stop.
        let failed = matches!(sol.status, Status::NonFinite | Status::Stopped);
        u.clone_from(&sol.u);
        last = Some(sol);
        if failed {
            break;
        }
    }
    let solution = last.expect("the schedule has at least one stage");
    Ok(HomotopySolution {
        solution,
        iterations,
        stage_costs,
    })
}
