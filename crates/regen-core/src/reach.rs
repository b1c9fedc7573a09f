//! The consecutive-reaching experiment (docs/MODEL.md §5, paper §V): MACCEPA-VD reaches a
//! sequence of targets; each movement is planned by iLQR from where the previous one
//! ended and executed on the plant (open loop as the paper, or closed loop: `execution.rs`).

use std::sync::atomic::Ordering;
use std::time::Instant;

use nalgebra::{Matrix3x6, Vector3};
use rayon::prelude::*;

use crate::condition::Condition;
use crate::costs::energy::POWER_SCALE;
use crate::costs::{EnergyTerms, ReachCost, ReachProblem};
use crate::error::{RegenError, Result};
use crate::execution::{ExecutedPlant, MovementId, Sensor, execute_movement};
use crate::ilqr::{self, IterationInfo, Policy, Status, Workspace};
use crate::integrator::Rk4;
use crate::metrics::{Arrival, entered_to_stay, overshoot};
use crate::models::maccepa::{Maccepa, Observation, State, flow};
use crate::ocp::{Bounds, HomotopySolution, Ocp, solve_homotopy_observed};
pub use crate::pipeline::RunControl;
use crate::pipeline::{observe, plan_best, pool};
use crate::simulate::Trajectory;

use crate::setup::Setup;
pub use crate::setup::{ExecutionMode, ReachSetup};

/// A start state, a target and, optionally, what to start the planner from.
#[derive(Debug, Clone)]
pub struct PlanRequest {
    pub x0: State,
    pub target: f64,
    /// `None` starts from the condition's fixed-impedance strategy (and `starts.extra`).
    pub warm_start: Option<WarmStart>,
}

/// What a plan starts from instead of the condition's cold starts (an earlier plan).
#[derive(Debug, Clone)]
pub enum WarmStart {
    /// N controls, played open loop (clamped to the condition's bounds).
    Controls(Vec<Vector3<f64>>),
    /// An earlier plan's feedback law `u = clamp(u*_k + K_k (x_k − x*_k))` played closed
    /// loop from `x0` (N controls, N or N + 1 states, N gains), or its controls open loop
    /// where those cost less: [`ilqr::policy_start`], as MPC's `warm_start = "policy"`.
    Policy {
        u: Vec<Vector3<f64>>,
        x: Vec<State>,
        gains: Vec<Matrix3x6<f64>>,
    },
}

impl ReachSetup {
    fn bounds(&self, condition: Condition, target: f64) -> Result<Bounds<3>> {
        let (lo, hi) = (self.bounds.lo(), self.bounds.hi());
        let mut b = Bounds::new(lo.into(), hi.into())?;
        if !condition.varies_stiffness() {
            b = b.fix(0, target.clamp(lo[0], hi[0])).fix(1, self.fixed.u2);
        }
        if !condition.varies_damping() {
            b = b.fix(2, self.fixed.u3);
        }
        Ok(b)
    }

    /// The movement's optimal control problem with the damper smoothed by `eps`.
    pub fn problem(
        &self,
        condition: Condition,
        target: f64,
        eps: f64,
    ) -> Result<Ocp<Maccepa, ReachCost, 3>> {
        self.problem_steps(condition, target, eps, self.task.steps)
    }

    /// [`ReachSetup::problem`] over `steps` control intervals (a re-plan's horizon: the
    /// rest of the movement, or a receding window), with the same cost and bounds.
    pub fn problem_steps(
        &self,
        condition: Condition,
        target: f64,
        eps: f64,
        steps: usize,
    ) -> Result<Ocp<Maccepa, ReachCost, 3>> {
        if steps == 0 {
            return Err(RegenError::InvalidInput(
                "a problem needs at least one step".into(),
            ));
        }
        // The plant with the damper's drivetrain at its gear ratio (MODEL.md §4.7).
        let plant = Maccepa::new(self.planning_plant(), self.damper.module()?.smoothed(eps))?
            .with_losses(self.planning_losses(&self.damper.circuit));
        Ok(Ocp {
            model: plant,
            cost: ReachCost {
                target,
                weights: self.weights.running(),
                u3_ref: self.weights.u3_ref,
                terminal_weight: self.weights.terminal,
                terminal_rest: self.weights.terminal_rest,
                energy: EnergyTerms {
                    w_rege: self.weights.w_rege,
                    w_pos: self.weights.w_pos,
                    w_el: self.weights.w_el,
                    smoothing: eps * POWER_SCALE,
                    convex_reward: false,
                },
                plant,
            },
            rk4: Rk4::new(self.task.dt, self.task.substeps)?,
            horizon: steps,
            bounds: self.bounds(condition, target)?,
        })
    }

    /// The controls the planner starts from: the fixed-impedance strategy.
    pub fn initial_controls(&self, condition: Condition, target: f64) -> Result<Vec<Vector3<f64>>> {
        Ok(self.cold_starts(condition, target)?.swap_remove(0))
    }

    /// Every start of a cold-started plan: the fixed-impedance strategy, then
    /// `starts.extra` (clamped to the condition's bounds, repeats dropped).
    pub fn cold_starts(&self, condition: Condition, target: f64) -> Result<Vec<Vec<Vector3<f64>>>> {
        let b = self.bounds(condition, target)?;
        let mut commands = vec![b.clamp(&Vector3::new(target, self.fixed.u2, self.fixed.u3))];
        for &[u2, u3] in &self.starts.extra {
            let u = b.clamp(&Vector3::new(target, u2, u3));
            if !commands.contains(&u) {
                commands.push(u);
            }
        }
        Ok(commands
            .into_iter()
            .map(|u| vec![u; self.task.steps])
            .collect())
    }

    /// Plan one movement from `x`.
    pub fn plan(
        &self,
        condition: Condition,
        x: &State,
        target: f64,
        workspace: &mut Workspace<6, 3>,
    ) -> Result<HomotopySolution<6, 3>> {
        let request = PlanRequest {
            x0: *x,
            target,
            warm_start: None,
        };
        self.plan_observed(condition, &request, workspace, &mut |_| true)
    }

    /// Plan one movement; `observer` sees every iteration and may stop the solve.
    pub fn plan_observed(
        &self,
        condition: Condition,
        request: &PlanRequest,
        workspace: &mut Workspace<6, 3>,
        observer: &mut dyn FnMut(&IterationInfo) -> bool,
    ) -> Result<HomotopySolution<6, 3>> {
        check_target(self, request.target)?;
        let exact = self.problem(condition, request.target, 0.0)?;
        self.plan_on(condition, &exact, request, workspace, observer)
    }

    /// Plan one movement whose exact problem (`problem(condition, target, 0)`) is `exact`;
    /// only the smoothing stages of the homotopy (if any) build problems of their own.
    fn plan_on(
        &self,
        condition: Condition,
        exact: &ReachProblem,
        request: &PlanRequest,
        workspace: &mut Workspace<6, 3>,
        observer: &mut dyn FnMut(&IterationInfo) -> bool,
    ) -> Result<HomotopySolution<6, 3>> {
        let (x, target) = (&request.x0, request.target);
        if x.iter().any(|v| !v.is_finite()) {
            return Err(RegenError::NonFinite("start state x0".into()));
        }
        // With fixed damping the damper's kink is never visited, and without the positive
        // servo power no term is smoothed: one exact solve suffices.
        let schedule: &[f64] =
            if condition.varies_damping() || self.weights.w_pos > 0.0 || self.weights.w_el > 0.0 {
                &self.solver.smoothing
            } else {
                &[0.0]
            };
        let build = |eps: f64| {
            if eps == 0.0 {
                exact.clone()
            } else {
                self.problem(condition, target, eps)
                    .expect("the exact problem built, so this one does")
            }
        };
        let starts = match &request.warm_start {
            None => self.cold_starts(condition, target)?,
            Some(WarmStart::Controls(u)) => {
                self.check_warm_controls(u)?;
                vec![u.iter().map(|v| exact.bounds.clamp(v)).collect()]
            }
            Some(WarmStart::Policy { u, x: xs, gains }) => {
                self.check_warm_controls(u)?;
                let policy = Policy { u, x: xs, gains };
                // Played on the homotopy's first problem, the one it starts to solve.
                let first = build(schedule.first().copied().unwrap_or(0.0));
                vec![ilqr::policy_start(&first, x, &policy, workspace)?]
            }
        };
        let mut best = plan_best(
            build,
            schedule,
            x,
            &starts,
            &self.solver.ilqr,
            workspace,
            observer,
        )?;
        // The regeneration reward's exact Hessian is indefinite where u3 varies (MODEL.md
        // §7.5). It leads the planner along negative curvature to lower plans (those that
        // pump energy) but can crawl; a plan left at the iteration limit is polished from
        // where it stopped with the Hessian's positive semidefinite part, kept if lower.
        if exact.cost.energy.w_rege > 0.0
            && condition.varies_damping()
            && best.solution.status == Status::IterationLimit
        {
            let mut convex = exact.clone();
            convex.cost.energy.convex_reward = true;
            let polish = solve_homotopy_observed(
                |_| convex.clone(),
                &[0.0],
                x,
                &best.solution.u,
                &self.solver.ilqr,
                workspace,
                observer,
            )?;
            best.iterations += polish.iterations;
            best.stage_costs.push(polish.solution.cost);
            if polish.solution.cost < best.solution.cost {
                best.solution = polish.solution;
            }
        }
        Ok(best)
    }

    /// A warm start's controls: one per interval of the horizon, finite.
    fn check_warm_controls(&self, u: &[Vector3<f64>]) -> Result<()> {
        if u.len() != self.task.steps {
            return Err(RegenError::InvalidInput(format!(
                "warm start has {} controls; the horizon has task.steps = {}",
                u.len(),
                self.task.steps
            )));
        }
        if u.iter().any(|v| v.iter().any(|c| !c.is_finite())) {
            return Err(RegenError::NonFinite("warm start".into()));
        }
        Ok(())
    }

    /// Plan many movements in parallel (`threads`, 0 = all cores); results in order.
    pub fn plan_many(
        &self,
        condition: Condition,
        requests: &[PlanRequest],
        threads: usize,
    ) -> Result<Vec<Result<HomotopySolution<6, 3>>>> {
        self.validate()?;
        let steps = self.task.steps;
        Ok(pool(threads)?.install(|| {
            requests
                .par_iter()
                .map_init(
                    || Workspace::new(steps),
                    |ws, r| self.plan_observed(condition, r, ws, &mut |_| true),
                )
                .collect()
        }))
    }
}

/// A target must be one the joint can hold: within the equilibrium command's bounds.
fn check_target(setup: &ReachSetup, target: f64) -> Result<()> {
    let [lo, hi] = setup.bounds.u1;
    if !target.is_finite() {
        return Err(RegenError::NonFinite("target".into()));
    }
    if !(lo..=hi).contains(&target) {
        return Err(RegenError::InvalidParameter {
            name: "target".into(),
            value: target,
            reason: format!("must lie within bounds.u1 = [{lo}, {hi}] (where the joint can rest)"),
        });
    }
    Ok(())
}

/// One executed movement and its metrics.
#[derive(Debug, Clone)]
pub struct Movement {
    pub target: f64,
    pub q_start: f64,
    pub settling_time: f64,
    /// Whether the movement entered its settling band before its last sample (if not,
    /// `settling_time` is the movement's duration: a censored value).
    pub settled: bool,
    /// `Σ (q − q*)² dt` from first reaching the target until settling, rad²·s.
    pub overshoot: f64,
    /// The band around the target, `max(band_rel·|q* − q_0|, band_abs)`, rad.
    pub arrival_band: f64,
    /// The first sample time from which on `|q − q*| ≤ arrival_band` to the end, s (the
    /// movement's duration if it never arrived: censored, as `settling_time`).
    pub arrival_time: f64,
    /// Whether it entered the band to stay before its last sample.
    pub arrived: bool,
    /// `overshoot` for a movement that arrived, NaN for one that never did, rad²·s.
    pub overshoot_arrived: f64,
    pub e_in: f64,
    pub e_in_pos: f64,
    pub e_rege: f64,
    /// The loss terms' books (MODEL.md §9), J; zero for a term that is off.
    pub losses: LossEnergies,
    /// `Σ_{k<N} F_s(x_k)² dt`, N²·s, and `Σ_{k<N} τ_s(x_k)² dt`, N²·m²·s: the spring force
    /// and torque the servos hold, in the quadrature of the paper's consumption proxy
    /// `w2·F_s²` (the running cost's, at each interval's start). Losses that grow with the
    /// servos' torque (copper, gears) grow with these; the mechanical E_in_pos does not see them.
    pub spring_force_sq: f64,
    pub spring_torque_sq: f64,
    pub final_error: f64,
    /// The joint's and the servos' speeds at the movement's end (what it hands the next
    /// movement), rad/s, and the last command jump `|u1_{N−1} − u1_{N−2}|`, rad (0 for a
    /// one-step movement).
    pub qdot_end: f64,
    pub theta1dot_end: f64,
    pub theta2dot_end: f64,
    pub du1_end: f64,
    /// The planning problem's cost of the executed states and controls (on the plant the
    /// movement ran on, which is the planning model unless `[execution]` changes it).
    pub cost: f64,
    /// Iterations and status of the movement's first (full, open-loop) plan.
    pub iterations: usize,
    pub status: Status,
    /// Wall time of the first plan, ms (not deterministic, as the `replan_ms_*`).
    pub solve_ms: f64,
    /// How the plan was executed.
    pub mode: ExecutionMode,
    /// Re-plans made (`mpc` only), their mean and worst wall time (ms), mean iterations,
    /// and how many ended in a failure status (not counting the iteration cap).
    pub replans: usize,
    pub replan_ms_mean: f64,
    pub replan_ms_max: f64,
    pub replan_iterations_mean: f64,
    pub replan_failures: usize,
    pub trajectory: Trajectory<6, 3, { flow::COUNT }>,
    pub qddot: Vec<f64>,
    pub damping: Vec<f64>,
    pub p_rege: Vec<f64>,
    pub p_in1: Vec<f64>,
    pub p_in2: Vec<f64>,
}

/// A movement's energies of the loss terms (MODEL.md §9), J.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LossEnergies {
    /// The servos' supply energy `∫ Σ P_el,i dt` (what a driver that does not regenerate
    /// draws: `∫ Σ max(P_el,i, 0) dt`).
    pub e_el: f64,
    pub e_servo_copper: f64,
    pub e_servo_gear: f64,
    pub e_servo_driver: f64,
    pub e_damper_gear: f64,
    pub e_coulomb: f64,
    pub e_rectifier: f64,
    pub e_charging: f64,
}

impl LossEnergies {
    fn of(e: &nalgebra::SVector<f64, { flow::COUNT }>) -> Self {
        Self {
            e_el: e[flow::P_EL],
            e_servo_copper: e[flow::P_SERVO_COPPER],
            e_servo_gear: e[flow::P_SERVO_GEAR],
            e_servo_driver: e[flow::P_SERVO_DRIVER],
            e_damper_gear: e[flow::P_DAMPER_GEAR],
            e_coulomb: e[flow::P_COULOMB],
            e_rectifier: e[flow::P_RECTIFIER],
            e_charging: e[flow::P_CHARGING],
        }
    }
}

/// Plan and execute one movement from `x` to `target` (movement `id` of its run, which
/// picks its noise and random pulses).
pub fn run_movement(
    setup: &ReachSetup,
    condition: Condition,
    x: &State,
    target: f64,
    id: MovementId,
    workspace: &mut Workspace<6, 3>,
) -> Result<Movement> {
    check_target(setup, target)?;
    // The movement's exact problem and the plant it runs on, built once.
    let exact = setup.problem(condition, target, 0.0)?;
    let plant = ExecutedPlant::new(setup, &exact, id)?;
    let request = PlanRequest {
        x0: *x,
        target,
        warm_start: None,
    };
    let started = Instant::now();
    let plan = setup.plan_on(condition, &exact, &request, workspace, &mut |_| true)?;
    let solve_ms = started.elapsed().as_secs_f64() * 1e3;
    let sensor = Sensor::new(setup, id);
    let run = execute_movement(setup, &exact, &plant, sensor, x, &plan.solution, workspace)?;
    let (traj, rs) = (run.trajectory, run.replans);
    let cost = exact.trajectory_cost(&traj);
    // Observed on the plant the movement ran on (without its pulses).
    let (obs, settle) = observe(&plant.model, &traj, &setup.metrics.settling());
    let q: Vec<f64> = traj.states.iter().map(|x| x[0]).collect();
    let settle_k = settle.unwrap_or(q.len());
    let m = &setup.metrics;
    let arrival = Arrival::of(&q, target, m.band_rel, m.band_abs);
    let overshoot = overshoot(&q, target, settle_k, setup.task.dt);
    let end = traj.final_state();
    let du1_end = match traj.controls.as_slice() {
        [.., a, b] => (b[0] - a[0]).abs(),
        _ => 0.0,
    };
    let e = traj.total_energy();
    Ok(Movement {
        target,
        q_start: x[0],
        settling_time: settle.map_or(setup.duration(), |k| k as f64 * setup.task.dt),
        // Entering the band only at the last sample is no evidence that it stays there.
        settled: entered_to_stay(settle, q.len()),
        overshoot,
        arrival_band: arrival.band,
        arrival_time: arrival.time(setup.task.dt, setup.duration()),
        arrived: arrival.arrived,
        overshoot_arrived: arrival.overshoot(overshoot),
        e_in: e[flow::P_IN1] + e[flow::P_IN2],
        e_in_pos: e[flow::P_IN_POS],
        e_rege: e[flow::P_REGE],
        losses: LossEnergies::of(&e),
        spring_force_sq: held_square(&obs, setup.task.dt, |o| o.spring_force),
        spring_torque_sq: held_square(&obs, setup.task.dt, |o| o.spring_torque),
        final_error: (end[0] - target).abs(),
        qdot_end: end[1],
        theta1dot_end: end[4],
        theta2dot_end: end[5],
        du1_end,
        cost,
        iterations: plan.iterations,
        status: plan.solution.status,
        solve_ms,
        mode: setup.execution.mode,
        replans: rs.replans,
        replan_ms_mean: rs.ms_mean,
        replan_ms_max: rs.ms_max,
        replan_iterations_mean: rs.iterations_mean,
        replan_failures: rs.failures,
        damping: obs.iter().map(|o| o.damping).collect(),
        p_rege: obs.iter().map(|o| o.p_rege).collect(),
        p_in1: obs.iter().map(|o| o.p_in1).collect(),
        p_in2: obs.iter().map(|o| o.p_in2).collect(),
        qddot: obs.iter().map(|o| o.qddot).collect(),
        trajectory: traj,
    })
}

/// `Σ_{k<N} f(o_k)² dt` over a movement's samples but the last (the held intervals').
fn held_square(obs: &[Observation], dt: f64, f: impl Fn(&Observation) -> f64) -> f64 {
    let held = &obs[..obs.len().saturating_sub(1)];
    held.iter().map(|o| f(o).powi(2)).sum::<f64>() * dt
}

/// One trial (number `trial` of its run): consecutive movements through `targets`, each
/// starting where the last ended.
pub fn run_trial(
    setup: &ReachSetup,
    condition: Condition,
    trial: usize,
    targets: &[f64],
    control: Option<&RunControl>,
) -> Result<Vec<Movement>> {
    setup.validate()?;
    let mut ws = Workspace::new(setup.task.steps);
    let mut x = State::from(setup.task.x0);
    let mut out = Vec::with_capacity(targets.len());
    for (movement, &target) in targets.iter().enumerate() {
        check_target(setup, target)?;
        if control.is_some_and(|c| c.cancel.load(Ordering::Relaxed)) {
            return Err(RegenError::Cancelled);
        }
        let id = MovementId { trial, movement };
        let m = run_movement(setup, condition, &x, target, id, &mut ws)
            .map_err(|e| e.at(&format!("trial {trial}, movement {movement}")))?;
        x = m.trajectory.final_state();
        out.push(m);
        if let Some(c) = control {
            c.movements_done.fetch_add(1, Ordering::Relaxed);
        }
    }
    Ok(out)
}

/// Trials in parallel on `threads` threads (0 = all cores). Every trial is independent and
/// deterministic, so the results do not depend on `threads`. A cancelled trial yields
/// `Err(Cancelled)`; finished ones are returned whole.
pub fn run_trials(
    setup: &ReachSetup,
    condition: Condition,
    targets: &[Vec<f64>],
    threads: usize,
    control: Option<&RunControl>,
) -> Result<Vec<Result<Vec<Movement>>>> {
    setup.validate()?;
    for t in targets {
        for &q in t {
            check_target(setup, q)?;
        }
    }
    Ok(pool(threads)?.install(|| {
        targets
            .par_iter()
            .enumerate()
            .map(|(i, t)| run_trial(setup, condition, i, t, control))
            .collect()
    }))
}
