//! The consecutive-reaching experiment (MODEL.md §5, paper §V): MACCEPA-VD reaches a
//! sequence of targets; each movement is planned by iLQR from where the previous one
//! ended and executed open loop on the plant.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::costs::ReachCost;
use crate::damping::{DampingModule, MotorCircuit, Scheme, SwitchOver};
use crate::error::{RegenError, Result, check_non_negative};
use crate::ilqr::{IlqrOptions, Status, Workspace};
use crate::integrator::Rk4;
use crate::metrics::{overshoot, settling_index};
use crate::models::maccepa::{Maccepa, MaccepaParams, State, flow};
use crate::ocp::{Bounds, HomotopySolution, Ocp, solve_homotopy};
use crate::simulate::{Trajectory, control_at, simulate, simulate_policy};

/// Which impedance channels the planner may vary (paper §V-C).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Condition {
    /// Fixed stiffness, fixed damping: `u1 = q*` stepped at onset, `u2`, `u3` constant.
    Fsfd,
    /// Fixed stiffness, variable damping: only `u3` optimised.
    Fsvd,
    /// Variable stiffness, fixed damping: `u1`, `u2` optimised.
    Vsfd,
    /// Variable stiffness and damping: all three optimised.
    Vsvd,
}

impl Condition {
    pub const ALL: [Condition; 4] = [Self::Fsfd, Self::Fsvd, Self::Vsfd, Self::Vsvd];

    pub fn name(&self) -> &'static str {
        match self {
            Self::Fsfd => "FSFD",
            Self::Fsvd => "FSVD",
            Self::Vsfd => "VSFD",
            Self::Vsvd => "VSVD",
        }
    }

    pub fn from_name(name: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|c| c.name().eq_ignore_ascii_case(name))
            .ok_or_else(|| {
                RegenError::InvalidInput(format!(
                    "unknown condition `{name}` (FSFD, FSVD, VSFD, VSVD)"
                ))
            })
    }

    fn varies_stiffness(&self) -> bool {
        matches!(self, Self::Vsfd | Self::Vsvd)
    }

    fn varies_damping(&self) -> bool {
        matches!(self, Self::Fsvd | Self::Vsvd)
    }
}

/// The experiment's set-up (see `experiments/reach.toml`).
#[derive(Debug, Clone, PartialEq)]
pub struct ReachSetup {
    pub plant: MaccepaParams,
    pub damper: DampingModule,
    pub dt: f64,
    pub substeps: usize,
    /// Control intervals per movement (the paper: 1.5 s at 50 Hz = 75).
    pub steps: usize,
    pub x0: State,
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    /// Pretension command when stiffness is fixed (the paper: π/6).
    pub fixed_u2: f64,
    /// Damping command when damping is fixed (the paper: 0.5).
    pub fixed_u3: f64,
    pub weights: [f64; 4],
    pub u3_ref: f64,
    pub terminal_weight: f64,
    pub settle_velocity: f64,
    pub settle_acceleration: f64,
    pub solver: IlqrOptions,
    pub smoothing: Vec<f64>,
    /// How plans are executed (the paper: open loop on the planning model).
    pub execution: Execution,
}

/// How a planned movement is executed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Execution {
    /// The plant the plans run on; `None` = the planning model itself. A different plant
    /// (a heavier link, a weaker spring, …) measures how the strategies stand model error.
    pub plant: Option<MaccepaParams>,
    /// Track the plan with iLQR's feedback gains, `u = clamp(u* + K (x − x*))`, instead of
    /// playing the controls open loop. With the planning model as plant both are the same.
    pub feedback: bool,
}

impl Default for ReachSetup {
    /// The paper's set-up (MODEL.md §4–§5): MACCEPA-VD with the hybrid damper of the
    /// paper's hardware (`n_d = 40`, `u_r = 0.5`), 75 steps of 0.02 s with 5 RK4
    /// sub-steps, from rest at the fixed-stiffness set point, the paper's bounds
    /// `u1 ∈ [−π/3, π/3]`, `u2 ∈ [0, π/3]`, `u3 ∈ [0, 1]`, weights `(1000, 1, 500, 1e-6)`,
    /// settling bands of 1 % / 1.5 %, default solver options and no smoothing homotopy.
    fn default() -> Self {
        use std::f64::consts::{FRAC_PI_3, FRAC_PI_6};
        let damper = DampingModule::from_circuit(
            &MotorCircuit::paper_hardware(40.0),
            Scheme::Hybrid,
            SwitchOver::At(0.5),
        )
        .expect("the paper's circuit is valid");
        Self {
            plant: MaccepaParams::default(),
            damper,
            dt: 0.02,
            substeps: 5,
            steps: 75,
            x0: State::from([0.0, 0.0, 0.0, FRAC_PI_6, 0.0, 0.0]),
            lo: [-FRAC_PI_3, 0.0, 0.0],
            hi: [FRAC_PI_3, FRAC_PI_3, 1.0],
            fixed_u2: FRAC_PI_6,
            fixed_u3: 0.5,
            weights: [1000.0, 1.0, 500.0, 1e-6],
            u3_ref: 0.5,
            terminal_weight: 0.0,
            settle_velocity: 0.01,
            settle_acceleration: 0.015,
            solver: IlqrOptions::default(),
            smoothing: vec![0.0],
            execution: Execution {
                plant: None,
                feedback: false,
            },
        }
    }
}

impl ReachSetup {
    pub fn validate(&self) -> Result<()> {
        self.plant.validate()?;
        if let Some(p) = &self.execution.plant {
            p.validate()?;
        }
        Rk4::new(self.dt, self.substeps)?;
        if self.steps == 0 {
            return Err(RegenError::InvalidParameter {
                name: "steps".into(),
                value: 0.0,
                reason: "must be >= 1".into(),
            });
        }
        if self.x0.iter().any(|v| !v.is_finite()) {
            return Err(RegenError::NonFinite("initial state x0".into()));
        }
        Bounds::new(self.lo.into(), self.hi.into())?;
        for (name, w) in ["w1", "w2", "w3", "w4"].iter().zip(self.weights) {
            check_non_negative(name, w)?;
        }
        check_non_negative("terminal_weight", self.terminal_weight)?;
        for (name, v, i) in [
            ("fixed_u2", self.fixed_u2, 1),
            ("fixed_u3", self.fixed_u3, 2),
        ] {
            crate::error::check_range(name, v, self.lo[i], self.hi[i])?;
        }
        Ok(())
    }

    pub fn duration(&self) -> f64 {
        self.steps as f64 * self.dt
    }

    fn bounds(&self, condition: Condition, target: f64) -> Result<Bounds<3>> {
        let mut b = Bounds::new(self.lo.into(), self.hi.into())?;
        if !condition.varies_stiffness() {
            b = b
                .fix(0, target.clamp(self.lo[0], self.hi[0]))
                .fix(1, self.fixed_u2);
        }
        if !condition.varies_damping() {
            b = b.fix(2, self.fixed_u3);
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
        let plant = Maccepa::new(self.plant, self.damper.smoothed(eps))?;
        Ok(Ocp {
            model: plant,
            cost: ReachCost {
                target,
                weights: self.weights,
                u3_ref: self.u3_ref,
                terminal_weight: self.terminal_weight,
                plant,
            },
            rk4: Rk4::new(self.dt, self.substeps)?,
            horizon: self.steps,
            bounds: self.bounds(condition, target)?,
        })
    }

    /// The controls the planner starts from: the fixed-impedance strategy.
    pub fn initial_controls(&self, condition: Condition, target: f64) -> Result<Vec<Vector3<f64>>> {
        let b = self.bounds(condition, target)?;
        Ok(vec![
            b.clamp(&Vector3::new(
                target,
                self.fixed_u2,
                self.fixed_u3
            ));
            self.steps
        ])
    }

    /// Plan one movement from `x`.
    pub fn plan(
        &self,
        condition: Condition,
        x: &State,
        target: f64,
        workspace: &mut Workspace<6, 3>,
    ) -> Result<HomotopySolution<6, 3>> {
        if !target.is_finite() {
            return Err(RegenError::NonFinite("target".into()));
        }
        // Building the exact problem validates the set-up, so the smoothed ones below build too.
        self.problem(condition, target, 0.0)?;
        let u_init = self.initial_controls(condition, target)?;
        // With fixed damping the kink is never visited: one exact solve suffices.
        let schedule: &[f64] = if condition.varies_damping() {
            &self.smoothing
        } else {
            &[0.0]
        };
        solve_homotopy(
            |eps| {
                self.problem(condition, target, eps)
                    .expect("the exact problem built, so this one does")
            },
            schedule,
            x,
            &u_init,
            &self.solver,
            workspace,
        )
    }
}

/// One executed movement and its metrics.
#[derive(Debug, Clone)]
pub struct Movement {
    pub target: f64,
    pub q_start: f64,
    pub settling_time: f64,
    /// `Σ (q − q*)² dt` from first reaching the target until settling, rad²·s.
    pub overshoot: f64,
    pub e_in: f64,
    pub e_in_pos: f64,
    pub e_rege: f64,
    pub final_error: f64,
    /// The planning problem's cost of the executed states and controls (on the plant the
    /// movement ran on, which is the planning model unless `Execution::plant` is set).
    pub cost: f64,
    pub iterations: usize,
    pub status: Status,
    /// Wall time of the planning, ms (the only field that is not deterministic).
    pub solve_ms: f64,
    pub trajectory: Trajectory<6, 3, 7>,
    pub qddot: Vec<f64>,
    pub damping: Vec<f64>,
    pub p_rege: Vec<f64>,
    pub p_in1: Vec<f64>,
    pub p_in2: Vec<f64>,
}

/// Plan and execute one movement from `x` to `target`.
pub fn run_movement(
    setup: &ReachSetup,
    condition: Condition,
    x: &State,
    target: f64,
    workspace: &mut Workspace<6, 3>,
) -> Result<Movement> {
    let started = Instant::now();
    let plan = setup.plan(condition, x, target, workspace)?;
    let solve_ms = started.elapsed().as_secs_f64() * 1e3;
    let exact = setup.problem(condition, target, 0.0)?;
    let plant = match setup.execution.plant {
        Some(p) => Maccepa::new(p, exact.model.damper)?,
        None => exact.model,
    };
    let sol = &plan.solution;
    let traj = if setup.execution.feedback {
        let bounds = exact.bounds;
        simulate_policy(&plant, &exact.rk4, x, sol.u.len(), |k, xk| {
            bounds.clamp(&(sol.u[k] + sol.gains[k] * (xk - sol.x[k])))
        })?
    } else {
        simulate(&plant, &exact.rk4, x, &sol.u)?
    };
    let cost = exact.trajectory_cost(&traj);
    let u = &traj.controls;
    let obs: Vec<_> = traj
        .states
        .iter()
        .enumerate()
        .map(|(k, x)| plant.observe(x, &control_at(u, k)))
        .collect();
    let q: Vec<f64> = traj.states.iter().map(|x| x[0]).collect();
    let qdot: Vec<f64> = traj.states.iter().map(|x| x[1]).collect();
    let qddot: Vec<f64> = obs.iter().map(|o| o.qddot).collect();
    let settle = settling_index(
        &qdot,
        &qddot,
        setup.settle_velocity,
        setup.settle_acceleration,
    );
    let settle_k = settle.unwrap_or(q.len());
    let e = traj.total_energy();
    Ok(Movement {
        target,
        q_start: x[0],
        settling_time: settle.map_or(setup.duration(), |k| k as f64 * setup.dt),
        overshoot: overshoot(&q, target, settle_k, setup.dt),
        e_in: e[flow::P_IN1] + e[flow::P_IN2],
        e_in_pos: e[flow::P_IN_POS],
        e_rege: e[flow::P_REGE],
        final_error: (traj.final_state()[0] - target).abs(),
        cost,
        iterations: plan.iterations,
        status: plan.solution.status,
        solve_ms,
        damping: obs.iter().map(|o| o.damping).collect(),
        p_rege: obs.iter().map(|o| o.p_rege).collect(),
        p_in1: obs.iter().map(|o| o.p_in1).collect(),
        p_in2: obs.iter().map(|o| o.p_in2).collect(),
        qddot,
        trajectory: traj,
    })
}

/// Shared between the caller and the workers: movements done, and a stop request.
#[derive(Debug, Default)]
pub struct RunControl {
    pub movements_done: AtomicUsize,
    pub cancel: AtomicBool,
}

/// One trial: consecutive movements through `targets`, each starting where the last ended.
pub fn run_trial(
    setup: &ReachSetup,
    condition: Condition,
    targets: &[f64],
    control: Option<&RunControl>,
) -> Result<Vec<Movement>> {
    setup.validate()?;
    let mut ws = Workspace::new(setup.steps);
    let mut x = setup.x0;
    let mut out = Vec::with_capacity(targets.len());
    for &target in targets {
        if !target.is_finite() {
            return Err(RegenError::NonFinite("target".into()));
        }
        if control.is_some_and(|c| c.cancel.load(Ordering::Relaxed)) {
            return Err(RegenError::Cancelled);
        }
        let m = run_movement(setup, condition, &x, target, &mut ws)?;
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
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| RegenError::InvalidInput(format!("cannot start {threads} threads: {e}")))?;
    Ok(pool.install(|| {
        targets
            .par_iter()
            .map(|t| run_trial(setup, condition, t, control))
            .collect()
    }))
}
