//! The execution modes (MODEL.md §7.3): how a reaching movement's plan meets the plant.
//! Open loop (the paper), tracked with iLQR's gains, or by model-predictive control that
//! re-plans from the measured state every few steps (warm-started, a few iterations each:
//! real-time iteration). The executed
//! plant may differ from the planning model (`[execution.plant]`, `plant_scale`, `damper`,
//! `damper_scale`) and feel external torque pulses (`[execution.disturbance]`); the
//! controller sees the state through a sensor with seeded noise and an optional one-step
//! delay. The planner never knows of any of these.

use std::time::Instant;

use nalgebra::{SMatrix, SVector, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::costs::ReachProblem;
use crate::error::{RegenError, Result};
use crate::ilqr::{self, Policy, Solution, Start, Status, Workspace};
use crate::integrator::Rk4;
use crate::models::maccepa::{Maccepa, State, flow};
use crate::ocp::Ocp;
use crate::setup::{DamperSetup, ExecutionMode, MpcWarmStart, Pulse, ReachSetup};
use crate::simulate::{Trajectory, simulate_policy};

/// Where a movement sits in a run: its seeded streams depend on this alone, not on the
/// number of threads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MovementId {
    pub trial: usize,
    pub movement: usize,
}

/// What a stream of a movement is for.
#[derive(Debug, Clone, Copy)]
enum Purpose {
    Noise = 0,
    Pulses = 1,
}

/// The movement's ChaCha8 stream for `purpose`, from `[execution] seed`.
fn stream(seed: u64, id: MovementId, purpose: Purpose) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // 31 bits of trial, 31 of movement, 2 of purpose (both far above MAX_MOVEMENTS).
    rng.set_stream(((id.trial as u64) << 33) | ((id.movement as u64) << 2) | purpose as u64);
    rng
}

/// Re-planning work of one movement (all zero unless `mode = "mpc"`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReplanStats {
    pub replans: usize,
    /// Mean and worst wall time of a re-plan, ms.
    pub ms_mean: f64,
    pub ms_max: f64,
    pub iterations_mean: f64,
    /// Re-plans that ended in a failure (line search or regularisation limit, non-finite);
    /// stopping at `[execution.mpc] max_iterations` is the design, not a failure.
    pub failures: usize,
}

/// The plant a movement runs on: the executed model and this movement's torque pulses.
#[derive(Debug, Clone)]
pub struct ExecutedPlant {
    pub model: Maccepa,
    pub rk4: Rk4,
    /// Pulses within the movement (given and drawn), times in s from its start.
    pub pulses: Vec<Pulse>,
}

impl ExecutedPlant {
    /// The executed plant of movement `id`: the planning problem's exact model with the
    /// `[execution]` changes, its integrator, and the movement's pulses.
    pub fn new(setup: &ReachSetup, exact: &ReachProblem, id: MovementId) -> Result<Self> {
        let e = &setup.execution;
        // `[execution.plant]` and the executed damper's gear ratio (through its drivetrain;
        // without either, exactly the planning model's parameters).
        // The exact loss laws (the planner's model may smooth the storage threshold).
        let mut model = Maccepa::new(setup.execution_plant(), exact.model.damper)?
            .with_losses(setup.exact_losses(&setup.execution_circuit()));
        if let Some(c) = e.circuit(&setup.damper.circuit) {
            let damper = DamperSetup {
                circuit: c,
                ..setup.damper
            };
            model.damper = damper.module()?.smoothed(0.0);
        }
        Ok(Self {
            model,
            rk4: exact.rk4,
            pulses: movement_pulses(setup, id),
        })
    }

    /// The mean pulse torque over `[t0, t1]`, N·m.
    fn mean_torque(&self, t0: f64, t1: f64) -> f64 {
        self.pulses
            .iter()
            .map(|p| {
                let overlap = (t1.min(p.start + p.duration) - t0.max(p.start)).max(0.0);
                p.torque * overlap
            })
            .sum::<f64>()
            / (t1 - t0)
    }

    fn touches(&self, t0: f64, t1: f64) -> bool {
        self.pulses
            .iter()
            .any(|p| p.torque != 0.0 && p.start < t1 && p.start + p.duration > t0)
    }

    /// One control interval `k` from `x` under `u`: the state and the energies. An interval
    /// a pulse touches is integrated sub-step by sub-step, each with the pulse's mean
    /// torque over it (so a pulse's impulse is exact whatever its timing); the others are
    /// the planner's RK4 step.
    pub fn step(
        &self,
        k: usize,
        x: &State,
        u: &Vector3<f64>,
    ) -> (State, SVector<f64, { flow::COUNT }>) {
        let dt = self.rk4.dt;
        let t0 = k as f64 * dt;
        if !self.touches(t0, t0 + dt) {
            return self.rk4.step_with_energy(&self.model, x, u);
        }
        let h = self.rk4.h();
        let one = Rk4 { dt: h, substeps: 1 };
        let (mut x, mut e) = (*x, SVector::<f64, { flow::COUNT }>::zeros());
        for s in 0..self.rk4.substeps {
            let ts = t0 + s as f64 * h;
            let mut m = self.model;
            m.params.tau_ext += self.mean_torque(ts, ts + h);
            let (xn, de) = one.step_with_energy(&m, &x, u);
            x = xn;
            e += de;
        }
        (x, e)
    }
}

/// Movement `id`'s pulses: the given ones, then `random_pulses` drawn from its stream.
pub fn movement_pulses(setup: &ReachSetup, id: MovementId) -> Vec<Pulse> {
    let d = &setup.execution.disturbance;
    let mut out = d.pulses.clone();
    if d.random_pulses > 0 {
        let mut rng = stream(setup.execution.seed, id, Purpose::Pulses);
        let t = setup.duration();
        for _ in 0..d.random_pulses {
            let duration = rng.random_range(d.random_duration[0]..=d.random_duration[1]);
            let start = rng.random_range(0.0..=(t - duration).max(0.0));
            let magnitude = rng.random_range(d.random_torque[0]..=d.random_torque[1]);
            let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            out.push(Pulse {
                start,
                duration,
                torque: sign * magnitude,
            });
        }
    }
    out
}

/// What the controller sees: `q`, `q̇` with seeded Gaussian noise, and, with `delay`, the
/// previous step's measurement carried one step forward by the planning model under the
/// control applied since (a one-step predictor; exact on the planning model without noise).
#[derive(Debug, Clone)]
pub struct Sensor {
    rng: ChaCha8Rng,
    noise: [f64; 2],
    delay: bool,
    previous: Option<State>,
}

impl Sensor {
    pub fn new(setup: &ReachSetup, id: MovementId) -> Self {
        let e = &setup.execution;
        Self {
            rng: stream(e.seed, id, Purpose::Noise),
            noise: [e.noise_q, e.noise_qdot],
            delay: e.delay,
            previous: None,
        }
    }

    /// Measure `x` now (one noise draw per channel and step, whether or not it is used).
    fn measure(&mut self, x: &State) -> State {
        let mut y = *x;
        for (i, s) in self.noise.iter().enumerate() {
            let z: f64 = self.rng.sample(StandardNormal);
            if *s > 0.0 {
                y[i] += s * z;
            }
        }
        y
    }

    /// The controller's estimate of the state at step `k` (`x` is the true one,
    /// `u_prev` the control applied over the previous interval).
    pub fn estimate(
        &mut self,
        x: &State,
        u_prev: Option<&Vector3<f64>>,
        model: &Maccepa,
        rk4: &Rk4,
    ) -> State {
        let y = self.measure(x);
        if !self.delay {
            return y;
        }
        let seen = self.previous.replace(y);
        match (seen, u_prev) {
            (Some(old), Some(u)) => rk4.step(model, &old, u),
            // At the movement's start no older measurement exists: the current one.
            _ => y,
        }
    }
}

/// What executing a movement gave.
#[derive(Debug, Clone)]
pub struct Execution {
    pub trajectory: Trajectory<6, 3, { flow::COUNT }>,
    pub replans: ReplanStats,
}

/// Execute a movement from `x0` on `plant`, whose plan on `exact` (from `x0`) is `plan`,
/// in `[execution] mode`; `sensor` is the movement's, `workspace` serves MPC's re-plans.
pub fn execute_movement(
    setup: &ReachSetup,
    exact: &ReachProblem,
    plant: &ExecutedPlant,
    sensor: Sensor,
    x0: &State,
    plan: &Solution<6, 3>,
    workspace: &mut Workspace<6, 3>,
) -> Result<Execution> {
    if let Some(k) = plan.u.iter().position(|u| u.iter().any(|v| !v.is_finite())) {
        return Err(RegenError::NonFinite(format!("control at step {k}")));
    }
    let n = plan.u.len();
    let step = |k: usize, x: &State, u: &Vector3<f64>| plant.step(k, x, u);
    let (trajectory, replans) = match setup.execution.mode {
        ExecutionMode::Open => (
            simulate_policy(x0, n, exact.rk4.dt, |k, _, _| Ok(plan.u[k]), step)?,
            ReplanStats::default(),
        ),
        ExecutionMode::Gains => {
            let mut tracking = GainTracking {
                exact,
                plan,
                sensor,
            };
            let traj = simulate_policy(
                x0,
                n,
                exact.rk4.dt,
                |k, x, previous| Ok(tracking.control(k, x, previous)),
                step,
            )?;
            (traj, ReplanStats::default())
        }
        ExecutionMode::Mpc => {
            let mut mpc = Mpc::new(setup, exact, plan, sensor, workspace);
            let traj = simulate_policy(
                x0,
                n,
                exact.rk4.dt,
                |k, x, previous| mpc.control(k, x, previous),
                step,
            )?;
            (traj, mpc.stats())
        }
    };
    Ok(Execution {
        trajectory,
        replans,
    })
}

/// `u = clamp(u* + K (x̂ − x*))`: the plan tracked with its iLQR gains.
struct GainTracking<'a> {
    exact: &'a ReachProblem,
    plan: &'a Solution<6, 3>,
    sensor: Sensor,
}

impl GainTracking<'_> {
    fn control(&mut self, k: usize, x: &State, previous: Option<&Vector3<f64>>) -> Vector3<f64> {
        let (exact, plan) = (self.exact, self.plan);
        let xh = self.sensor.estimate(x, previous, &exact.model, &exact.rk4);
        exact
            .bounds
            .clamp(&(plan.u[k] + plan.gains[k] * (xh - plan.x[k])))
    }
}

/// Re-planning from the measured state every `replan_every` steps over the rest of the
/// movement (or a receding window), warm-started by the previous solution shifted (its
/// feedback law from the measured state, or its controls: `warm_start`), with
/// `max_iterations` iterations; between re-plans the latest solution's controls are played.
struct Mpc<'a> {
    exact: &'a ReachProblem,
    sensor: Sensor,
    workspace: &'a mut Workspace<6, 3>,
    options: crate::ilqr::IlqrOptions,
    replan_every: usize,
    horizon_steps: usize,
    warm_start: MpcWarmStart,
    steps: usize,
    /// The latest (re-)plan from `next` on: its controls `pending[next..]`, the states
    /// they were planned for `states[next..]` and its gains `gains[next..]`.
    pending: Vec<Vector3<f64>>,
    states: Vec<State>,
    gains: Vec<SMatrix<f64, 3, 6>>,
    next: usize,
    times: Vec<f64>,
    iterations: Vec<f64>,
    failures: usize,
}

/// `v[from..]`, then `fill`, `len` entries in all.
fn shifted<T: Copy>(v: &[T], from: usize, fill: T, len: usize) -> Vec<T> {
    v[from.min(v.len())..]
        .iter()
        .copied()
        .chain(std::iter::repeat(fill))
        .take(len)
        .collect()
}

/// A solution's states and gains for a policy warm start; no feedback (zero gains, zero
/// states) where they are not finite (a blown-up rollout), which leaves its controls.
fn feedback_law(sol: &Solution<6, 3>) -> (Vec<State>, Vec<SMatrix<f64, 3, 6>>) {
    let finite = |v: &[f64]| v.iter().all(|v| v.is_finite());
    if sol.x.iter().all(|x| finite(x.as_slice())) && sol.gains.iter().all(|g| finite(g.as_slice()))
    {
        (sol.x.clone(), sol.gains.clone())
    } else {
        (
            vec![State::zeros(); sol.x.len()],
            vec![SMatrix::zeros(); sol.gains.len()],
        )
    }
}

impl<'a> Mpc<'a> {
    fn new(
        setup: &ReachSetup,
        exact: &'a ReachProblem,
        plan: &Solution<6, 3>,
        sensor: Sensor,
        workspace: &'a mut Workspace<6, 3>,
    ) -> Self {
        let m = &setup.execution.mpc;
        let mut options = setup.solver.ilqr.clone();
        options.max_iterations = m.max_iterations;
        Self {
            exact,
            sensor,
            workspace,
            options,
            replan_every: m.replan_every,
            horizon_steps: m.horizon_steps,
            warm_start: m.warm_start,
            steps: plan.u.len(),
            pending: plan.u.clone(),
            states: feedback_law(plan).0,
            gains: feedback_law(plan).1,
            next: 0,
            times: Vec::new(),
            iterations: Vec::new(),
            failures: 0,
        }
    }

    fn control(
        &mut self,
        k: usize,
        x: &State,
        previous: Option<&Vector3<f64>>,
    ) -> Result<Vector3<f64>> {
        let exact = self.exact;
        let xh = self.sensor.estimate(x, previous, &exact.model, &exact.rk4);
        if k > 0 && k.is_multiple_of(self.replan_every) {
            self.replan(k, &xh)?;
        }
        let u = self.pending[self.next.min(self.pending.len() - 1)];
        self.next += 1;
        Ok(u)
    }

    fn replan(&mut self, k: usize, xh: &State) -> Result<()> {
        let window = if self.horizon_steps == 0 {
            self.steps - k
        } else {
            self.horizon_steps
        };
        // The shifted previous solution; a receding window beyond it repeats its last
        // control and state, without feedback.
        let from = self.next;
        let last_u = *self.pending.last().expect("a plan has a control");
        let last_x = *self.states.last().expect("a plan has a state");
        let warm = shifted(&self.pending, from, last_u, window);
        let states = shifted(&self.states, from, last_x, window);
        let gains = shifted(&self.gains, from, SMatrix::zeros(), window);
        let problem = Ocp {
            horizon: window,
            ..self.exact.clone()
        };
        let started = Instant::now();
        let policy = Policy {
            u: &warm,
            x: &states,
            gains: &gains,
        };
        let start = match self.warm_start {
            MpcWarmStart::Policy => Start::Policy(&policy),
            MpcWarmStart::Controls => Start::Controls(&warm),
        };
        // Real-time iteration: a re-plan that spends its iterations returns its last step
        // without linearising along it (MODEL.md §7.3).
        let sol = ilqr::solve_realtime(&problem, xh, start, &self.options, self.workspace)?;
        self.times.push(started.elapsed().as_secs_f64() * 1e3);
        self.iterations.push(sol.iterations as f64);
        let failed = !(sol.status.is_success() || sol.status == Status::IterationLimit);
        self.failures += usize::from(failed);
        if sol.u.iter().all(|u| u.iter().all(|v| v.is_finite())) {
            (self.states, self.gains) = feedback_law(&sol);
            self.pending = sol.u;
        } else {
            (self.pending, self.states, self.gains) = (warm, states, gains);
        }
        self.next = 0;
        Ok(())
    }

    fn stats(&self) -> ReplanStats {
        let mean = |v: &[f64]| {
            if v.is_empty() {
                0.0
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        ReplanStats {
            replans: self.times.len(),
            ms_mean: mean(&self.times),
            ms_max: self.times.iter().copied().fold(0.0, f64::max),
            iterations_mean: mean(&self.iterations),
            failures: self.failures,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_feedback_law_needs_finite_states_and_gains() {
        let sol = |x: f64, g: f64| Solution::<6, 3> {
            status: Status::Converged,
            x: vec![State::repeat(0.5), State::repeat(x)],
            u: vec![Vector3::repeat(0.1)],
            k_ff: vec![Vector3::zeros()],
            gains: vec![SMatrix::repeat(g)],
            cost: 1.0,
            cost_history: vec![1.0],
            iterations: 0,
            projected_gradient_norm: 0.0,
            regularization: 0.0,
        };
        let ok = sol(0.25, -2.0);
        assert_eq!(feedback_law(&ok), (ok.x.clone(), ok.gains.clone()));
        let none = (vec![State::zeros(); 2], vec![SMatrix::zeros()]);
        assert_eq!(feedback_law(&sol(f64::NAN, -2.0)), none);
        assert_eq!(feedback_law(&sol(0.25, f64::INFINITY)), none);
    }

    #[test]
    fn shifted_drops_the_applied_steps_and_fills_up() {
        assert_eq!(shifted(&[1, 2, 3], 1, 9, 4), vec![2, 3, 9, 9]);
        assert_eq!(shifted(&[1, 2, 3], 0, 9, 2), vec![1, 2]);
        assert_eq!(shifted(&[1, 2, 3], 5, 9, 2), vec![9, 9]);
    }
}
