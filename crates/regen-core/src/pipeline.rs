//! The one pipeline both experiments run: plan (from one or more starts, through the
//! smoothing homotopy) → execute on a plant (open loop or tracking the plan's gains) →
//! observe every sample → settle. The experiments add only their own metrics.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use nalgebra::SVector;

use crate::error::{RegenError, Result};
use crate::ilqr::{IlqrOptions, IterationInfo, Problem, Workspace};
use crate::integrator::Rk4;
use crate::metrics::settling_index;
use crate::models::EnergyFlows;
use crate::ocp::{Bounds, HomotopySolution, solve_homotopy_observed};
use crate::setup::SettlingBands;
use crate::simulate::{Trajectory, control_at, simulate, simulate_policy};

/// A plant whose samples can be observed; `qddot` feeds the settling test.
pub trait Observe<const NX: usize, const NU: usize> {
    type Observation;
    fn observation(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> Self::Observation;
    fn qddot(o: &Self::Observation) -> f64;
}

/// Plan from each of `starts` (the same start twice is solved once) and keep the lowest
/// finite cost; `iterations` counts every solve. `observer` sees every iteration of every
/// solve and may stop them.
pub fn plan_best<P, F, const NX: usize, const NU: usize>(
    make: F,
    schedule: &[f64],
    x0: &SVector<f64, NX>,
    starts: &[Vec<SVector<f64, NU>>],
    options: &IlqrOptions,
    workspace: &mut Workspace<NX, NU>,
    observer: &mut dyn FnMut(&IterationInfo) -> bool,
) -> Result<HomotopySolution<NX, NU>>
where
    P: Problem<NX, NU>,
    F: Fn(f64) -> P,
{
    let mut best: Option<HomotopySolution<NX, NU>> = None;
    let mut iterations = 0;
    for u_init in starts {
        let hs =
            solve_homotopy_observed(&make, schedule, x0, u_init, options, workspace, observer)?;
        iterations += hs.iterations;
        let better = best.as_ref().is_none_or(|b| {
            !b.solution.cost.is_finite()
                || (hs.solution.cost.is_finite() && hs.solution.cost < b.solution.cost)
        });
        if better {
            best = Some(hs);
        }
    }
    let mut best =
        best.ok_or_else(|| RegenError::InvalidInput("at least one start is needed".into()))?;
    best.iterations = iterations;
    Ok(best)
}

/// Run a plan on `plant`: its controls open loop, or `u = clamp(u* + K (x − x*))`.
pub fn execute<M, const NX: usize, const NU: usize, const NQ: usize>(
    plant: &M,
    rk4: &Rk4,
    x0: &SVector<f64, NX>,
    plan: &crate::ilqr::Solution<NX, NU>,
    bounds: &Bounds<NU>,
    tracking: bool,
) -> Result<Trajectory<NX, NU, NQ>>
where
    M: EnergyFlows<NX, NU, NQ>,
{
    if tracking {
        simulate_policy(plant, rk4, x0, plan.u.len(), |k, xk| {
            bounds.clamp(&(plan.u[k] + plan.gains[k] * (xk - plan.x[k])))
        })
    } else {
        simulate(plant, rk4, x0, &plan.u)
    }
}

/// Every sample's observation (the hold is still engaged at the last sample) and the
/// settling index (`None`: still moving at the end).
pub fn observe<M, const NX: usize, const NU: usize, const NQ: usize>(
    plant: &M,
    traj: &Trajectory<NX, NU, NQ>,
    bands: &SettlingBands,
) -> (Vec<M::Observation>, Option<usize>)
where
    M: Observe<NX, NU>,
{
    let obs: Vec<M::Observation> = traj
        .states
        .iter()
        .enumerate()
        .map(|(k, x)| plant.observation(x, &control_at(&traj.controls, k)))
        .collect();
    let qdot: Vec<f64> = traj.states.iter().map(|x| x[1]).collect();
    let qddot: Vec<f64> = obs.iter().map(M::qddot).collect();
    let settle = settling_index(
        &qdot,
        &qddot,
        bands.settle_velocity,
        bands.settle_acceleration,
    );
    (obs, settle)
}

/// Shared between the caller and the workers of a long run: work items done, and a stop
/// request the workers honour between items (a movement, a case, a command).
#[derive(Debug, Default)]
pub struct RunControl {
    pub movements_done: AtomicUsize,
    pub cancel: AtomicBool,
}

impl RunControl {
    /// `Err(Cancelled)` once a stop was asked for.
    pub fn check(control: Option<&RunControl>) -> Result<()> {
        if control.is_some_and(|c| c.cancel.load(Ordering::Relaxed)) {
            Err(RegenError::Cancelled)
        } else {
            Ok(())
        }
    }

    /// Count one finished item.
    pub fn done(control: Option<&RunControl>) {
        if let Some(c) = control {
            c.movements_done.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// A rayon pool of `threads` threads (0 = all cores), capped at [`MAX_THREADS`].
pub fn pool(threads: usize) -> Result<rayon::ThreadPool> {
    if threads > MAX_THREADS {
        return Err(RegenError::InvalidInput(format!(
            "threads = {threads}: at most {MAX_THREADS} worker threads"
        )));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| RegenError::InvalidInput(format!("cannot start {threads} threads: {e}")))
}

/// The most worker threads a run may ask for.
pub const MAX_THREADS: usize = 1024;

impl Observe<6, 3> for crate::models::maccepa::Maccepa {
    type Observation = crate::models::maccepa::Observation;
    fn observation(&self, x: &SVector<f64, 6>, u: &SVector<f64, 3>) -> Self::Observation {
        self.observe(x, u)
    }
    fn qddot(o: &Self::Observation) -> f64 {
        o.qddot
    }
}

impl Observe<2, 3> for crate::models::pendulum::Pendulum {
    type Observation = crate::models::pendulum::Observation;
    fn observation(&self, x: &SVector<f64, 2>, u: &SVector<f64, 3>) -> Self::Observation {
        self.observe(x, u)
    }
    fn qddot(o: &Self::Observation) -> f64 {
        o.qddot
    }
}
