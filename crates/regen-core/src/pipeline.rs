//! The one pipeline both experiments run: plan (from one or more starts, through the
//! smoothing homotopy) → execute on a plant (the pendulum open loop with `simulate`, a
//! reaching movement in any execution mode with `execution::execute_movement`) → observe every
//! sample → settle. The experiments add only their own metrics.

use nalgebra::SVector;

pub use crate::control::RunControl;
use crate::error::{RegenError, Result};
use crate::ilqr::{IlqrOptions, IterationInfo, Problem, Status, Workspace};
use crate::metrics::settling_index;
use crate::ocp::{HomotopySolution, solve_homotopy_observed};
use crate::setup::SettlingBands;
use crate::simulate::{Trajectory, control_at};

/// A plant whose samples can be observed; `qddot` feeds the settling test.
pub trait Observe<const NX: usize, const NU: usize> {
    type Observation;
    fn observation(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> Self::Observation;
    fn qddot(o: &Self::Observation) -> f64;
}

/// Plan from each of `starts` and keep the lowest finite cost (the first of equal ones);
/// `iterations` counts every solve. `observer` sees every iteration of every solve; when
/// it returns `false` the plan stops there, returning that solve ([`Status::Stopped`]),
/// and the starts after it are not tried.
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
        if hs.solution.status == Status::Stopped {
            best = Some(hs);
            break;
        }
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

#[cfg(test)]
mod tests {
    use nalgebra::{SMatrix, Vector1, Vector2, Vector3, Vector6};

    use std::sync::atomic::Ordering;

    use super::*;
    use crate::damping::{DampingModule, Scheme, SwitchOver};
    use crate::ilqr::{RunningExpansion, Status, TerminalExpansion};
    use crate::models::Dynamics;
    use crate::models::maccepa::Maccepa;
    use crate::models::pendulum::Pendulum;
    use crate::setup::{PendulumSetup, ReachSetup, Setup};

    /// One step `x⁺ = x + u` with the running cost `¼(u² − 1)² + s·u`: two minima near
    /// u = ±1, the left one lower for `s > 0`, equal for `s = 0` (exactly: the cost is then
    /// even in u, and the solve from −1 mirrors the one from +1 bit for bit). The step is
    /// NaN for |u| > 5.
    struct DoubleWell {
        s: f64,
    }

    impl Problem<1, 1> for DoubleWell {
        fn horizon(&self) -> usize {
            1
        }
        fn step(&self, _k: usize, x: &Vector1<f64>, u: &Vector1<f64>) -> Vector1<f64> {
            if u[0].abs() > 5.0 {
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
        ) -> (Vector1<f64>, SMatrix<f64, 1, 1>, SMatrix<f64, 1, 1>) {
            (self.step(k, x, u), SMatrix::identity(), SMatrix::identity())
        }
        fn running_cost(&self, _k: usize, _x: &Vector1<f64>, u: &Vector1<f64>) -> f64 {
            0.25 * (u[0] * u[0] - 1.0).powi(2) + self.s * u[0]
        }
        fn running_expansion(
            &self,
            k: usize,
            x: &Vector1<f64>,
            u: &Vector1<f64>,
        ) -> RunningExpansion<1, 1> {
            let v = u[0];
            RunningExpansion {
                l: self.running_cost(k, x, u),
                lx: Vector1::zeros(),
                lu: Vector1::new(v * (v * v - 1.0) + self.s),
                lxx: SMatrix::zeros(),
                luu: SMatrix::<f64, 1, 1>::new(3.0 * v * v - 1.0),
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
            (Vector1::new(-10.0), Vector1::new(10.0))
        }
    }

    fn best(s: f64, starts: &[f64]) -> Result<HomotopySolution<1, 1>> {
        let starts: Vec<Vec<Vector1<f64>>> =
            starts.iter().map(|&u| vec![Vector1::new(u)]).collect();
        plan_best(
            |_| DoubleWell { s },
            &[],
            &Vector1::zeros(),
            &starts,
            &IlqrOptions::default(),
            &mut Workspace::new(1),
            &mut |_| true,
        )
    }

    #[test]
    fn plan_best_keeps_the_lowest_finite_cost_and_counts_every_solve() {
        let (right, left) = (best(0.1, &[1.0]).unwrap(), best(0.1, &[-1.0]).unwrap());
        let (r, l) = (&right.solution, &left.solution);
        assert!(r.u[0][0] > 0.9 && l.u[0][0] < -1.0, "{:?} {:?}", r.u, l.u);
        assert!(l.cost < r.cost && r.iterations > 0 && l.iterations > 0);
        for order in [[1.0, -1.0], [-1.0, 1.0]] {
            let b = best(0.1, &order).unwrap();
            assert_eq!((b.solution.u[0], b.solution.cost), (l.u[0], l.cost));
            assert_eq!(b.iterations, r.iterations + l.iterations);
        }
        // Equal costs: the first start's solution is kept.
        let tie = [best(0.0, &[1.0]).unwrap(), best(0.0, &[-1.0]).unwrap()];
        assert_eq!(tie[0].solution.cost, tie[1].solution.cost);
        assert_eq!(tie[0].solution.u[0][0], -tie[1].solution.u[0][0]);
        assert_eq!(
            best(0.0, &[1.0, -1.0]).unwrap().solution.u,
            tie[0].solution.u
        );
        assert_eq!(
            best(0.0, &[-1.0, 1.0]).unwrap().solution.u,
            tie[1].solution.u
        );
    }

    #[test]
    fn plan_best_prefers_any_finite_cost_and_needs_a_start() {
        let blown = best(0.1, &[6.0]).unwrap();
        assert_eq!(blown.solution.status, Status::NonFinite);
        assert!(!blown.solution.cost.is_finite());
        let right = best(0.1, &[1.0]).unwrap().solution;
        for order in [[6.0, 1.0], [1.0, 6.0]] {
            let b = best(0.1, &order).unwrap().solution;
            assert_eq!(
                (b.u, b.cost, b.status),
                (right.u.clone(), right.cost, right.status)
            );
        }
        assert!(matches!(best(0.1, &[]), Err(RegenError::InvalidInput(_))));
    }

    fn pendulum() -> Pendulum {
        let damper =
            DampingModule::from_bounds(0.02, 0.05, 0.6, Scheme::Hybrid, SwitchOver::At(0.3))
                .unwrap();
        Pendulum::new(PendulumSetup::packaged().plant, damper).unwrap()
    }

    #[test]
    fn the_observed_acceleration_is_the_models() {
        let p = pendulum();
        let (x, u) = (Vector2::new(0.2, -0.7), Vector3::new(0.9, 0.4, 0.5));
        let o = p.observation(&x, &u);
        assert_eq!(Pendulum::qddot(&o), p.derivative(&x, &u)[1]);
        assert!(Pendulum::qddot(&o).abs() > 1.0);
        let m = Maccepa::new(ReachSetup::packaged().plant, pendulum().damper).unwrap();
        let (x, u) = (
            Vector6::new(0.1, 0.5, 0.6, 0.2, 0.0, 0.0),
            Vector3::new(0.6, 0.2, 0.5),
        );
        let o = m.observation(&x, &u);
        assert_eq!(Maccepa::qddot(&o), m.joint_acceleration(&x, &u));
        assert!(Maccepa::qddot(&o).abs() > 1.0);
    }

    #[test]
    fn observe_sees_every_sample_and_settles_on_velocity_and_acceleration() {
        // q ≡ 0; q̇ = 1 only at sample 0; the spring pulls (q̈ ≠ 0) only at sample 1, where
        // u1 = 0.5 ≠ q; the last sample holds the last control (u1 = q: q̈ = 0). Quiet on
        // both from sample 2: velocity alone would say 1.
        let p = pendulum();
        let traj: Trajectory<2, 3, 4> = Trajectory {
            states: vec![
                Vector2::new(0.0, 1.0),
                Vector2::zeros(),
                Vector2::zeros(),
                Vector2::zeros(),
            ],
            controls: vec![
                Vector3::new(0.0, 0.5, 0.5),
                Vector3::new(0.5, 0.5, 0.5),
                Vector3::new(0.0, 0.5, 0.5),
            ],
            energies: vec![SVector::zeros(); 4],
            dt: 0.01,
        };
        let bands = SettlingBands {
            settle_velocity: 0.01,
            settle_acceleration: 0.015,
        };
        let (obs, settle) = observe(&p, &traj, &bands);
        assert_eq!(obs.len(), 4);
        for (k, o) in obs.iter().enumerate() {
            let u = traj.controls[k.min(2)];
            assert_eq!(o.qddot, p.derivative(&traj.states[k], &u)[1]);
        }
        assert!(obs[1].qddot.abs() > 10.0 * obs[0].qddot.abs());
        assert_eq!(settle, Some(2));
        // Still moving at the last sample: not settled.
        let mut moving = traj.clone();
        moving.states[3] = Vector2::new(0.0, 1.0);
        assert_eq!(observe(&p, &moving, &bands).1, None);
    }

    #[test]
    fn run_control_counts_and_cancels() {
        let c = RunControl::default();
        assert!(RunControl::check(Some(&c)).is_ok() && RunControl::check(None).is_ok());
        RunControl::done(Some(&c));
        RunControl::done(Some(&c));
        RunControl::done(None);
        assert_eq!(c.movements_done.load(Ordering::Relaxed), 2);
        c.cancel.store(true, Ordering::Relaxed);
        assert!(matches!(
            RunControl::check(Some(&c)),
            Err(RegenError::Cancelled)
        ));
    }

    #[test]
    fn pools_are_capped_at_max_threads() {
        assert_eq!(pool(3).unwrap().current_num_threads(), 3);
        assert_eq!(
            pool(MAX_THREADS).unwrap().current_num_threads(),
            MAX_THREADS
        );
        let err = pool(MAX_THREADS + 1).err().unwrap();
        assert!(matches!(err, RegenError::InvalidInput(_)), "{err:?}");
        assert_eq!(
            pool(0).unwrap().current_num_threads(),
            std::thread::available_parallelism().unwrap().get()
        );
    }
}
