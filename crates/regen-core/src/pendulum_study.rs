//! The pendulum study (docs/MODEL.md §3, paper §IV): reaching `q*` with an ideal VIA under
//! five damping cases, each planned by iLQR and executed open loop.

use nalgebra::{Vector2, Vector3};
use rayon::prelude::*;

use crate::costs::PendulumCost;
use crate::damping::{DampingModule, Scheme};
use crate::error::{RegenError, Result};
use crate::ilqr::{Status, Workspace};
use crate::integrator::Rk4;
use crate::models::pendulum::{Pendulum, flow};
use crate::ocp::{Bounds, Ocp};
use crate::pipeline::{RunControl, observe, plan_best, pool};
use crate::setup::Setup;
use crate::simulate::{Trajectory, simulate};

/// The five cases of the study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PendulumCase {
    Hybrid,
    Dynamic,
    Regenerative,
    /// `d = d2_bar` fixed (the hybrid peak of regeneration); `u3` not optimised.
    FixedDamping,
    /// `k` and `d` fixed for a damping ratio of one, realised by the hybrid module.
    CriticallyDamped,
}

impl PendulumCase {
    pub const ALL: [PendulumCase; 5] = [
        Self::Hybrid,
        Self::Dynamic,
        Self::Regenerative,
        Self::FixedDamping,
        Self::CriticallyDamped,
    ];

    pub fn name(&self) -> &'static str {
        match self {
            Self::Hybrid => "hybrid",
            Self::Dynamic => "dynamic",
            Self::Regenerative => "regenerative",
            Self::FixedDamping => "fixed",
            Self::CriticallyDamped => "critical",
        }
    }

    pub fn from_name(name: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|c| c.name() == name)
            .ok_or_else(|| RegenError::InvalidInput(format!("unknown pendulum case `{name}` (hybrid, dynamic, regenerative, fixed, critical)")))
    }
}

pub use crate::setup::PendulumSetup;
pub use crate::setup::pendulum_horizon_steps as horizon_steps;

/// The outcome of one case.
#[derive(Debug, Clone)]
pub struct CaseOutcome {
    pub case: PendulumCase,
    pub status: Status,
    pub iterations: usize,
    /// Cost of the executed controls on the exact problem.
    pub cost: f64,
    pub cost_history: Vec<f64>,
    pub projected_gradient: f64,
    pub trajectory: Trajectory<2, 3, 4>,
    pub qddot: Vec<f64>,
    pub stiffness: Vec<f64>,
    pub damping: Vec<f64>,
    pub p_rege: Vec<f64>,
    /// `E = ∫ k(u1 − q) q̇ dt`, the actuator's signed work on the link.
    pub energy: f64,
    pub energy_rege: f64,
    pub energy_net: f64,
    pub eta: f64,
    pub final_error: f64,
    /// Peak excursion beyond the target, rad (0 if it never passes it).
    pub peak_overshoot: f64,
    /// Whether the movement settled before `tf` (if not, `settling_time` is `tf`).
    pub settled: bool,
    /// Seconds until `|q̇|` and `|q̈|` stay within their settling bands (`tf` if never).
    pub settling_time: f64,
}

impl PendulumSetup {
    /// The damping module of a case.
    pub fn damper_for(&self, case: PendulumCase) -> Result<DampingModule> {
        let scheme = match case {
            PendulumCase::Hybrid => Scheme::Hybrid,
            PendulumCase::Dynamic => Scheme::Dynamic,
            PendulumCase::Regenerative => Scheme::Regenerative,
            PendulumCase::FixedDamping => Scheme::Fixed {
                d: self.damper.d2_bar,
            },
            PendulumCase::CriticallyDamped => Scheme::Fixed {
                d: self.critical.damping,
            },
        };
        self.damper.module(scheme)
    }

    fn bounds(&self, case: PendulumCase) -> Result<Bounds<3>> {
        let (u1, b2, b3) = (self.task.u1, self.bounds.u2, self.bounds.u3);
        let b = Bounds::new(
            Vector3::new(u1, b2[0], b3[0]),
            Vector3::new(u1, b2[1], b3[1]),
        )?;
        Ok(match case {
            PendulumCase::Hybrid | PendulumCase::Dynamic | PendulumCase::Regenerative => b,
            PendulumCase::FixedDamping => b.fix(2, b3[0]),
            PendulumCase::CriticallyDamped => b
                .fix(1, self.critical.stiffness / self.plant.k_max)
                .fix(2, b3[0]),
        })
    }

    /// The case's optimal control problem with the damper smoothed by `eps`.
    pub fn problem(&self, case: PendulumCase, eps: f64) -> Result<Ocp<Pendulum, PendulumCost, 3>> {
        self.validate()?;
        let damper = self.damper_for(case)?.smoothed(eps);
        Ok(Ocp {
            model: Pendulum::new(self.plant, damper)?,
            cost: PendulumCost {
                target: self.task.target,
                weights: self.weights.running(),
                damper,
                terminal_weight: self.weights.terminal,
            },
            rk4: Rk4::new(self.task.dt, self.task.substeps)?,
            horizon: horizon_steps(self.task.tf, self.task.dt)?,
            bounds: self.bounds(case)?,
        })
    }

    /// Plan the case by iLQR (from every start in `initial.u3`, the best kept), execute
    /// the controls open loop on the exact plant and measure the movement.
    pub fn run(&self, case: PendulumCase) -> Result<CaseOutcome> {
        let exact = self.problem(case, 0.0)?;
        let bounds = exact.bounds;
        let n = exact.horizon;
        let t = &self.task;
        let x0 = Vector2::new(t.q0, 0.0);
        // Only the hybrid scheme has a kink; the others are solved once, exactly.
        let schedule: &[f64] = if case == PendulumCase::Hybrid {
            &self.solver.smoothing
        } else {
            &[0.0]
        };
        // Starts that differ only in a fixed control are the same start.
        let u3_starts: Vec<f64> = if bounds.lo[2] == bounds.hi[2] {
            vec![bounds.lo[2]]
        } else {
            self.initial.u3.clone()
        };
        let starts: Vec<Vec<Vector3<f64>>> = u3_starts
            .iter()
            .map(|&u3| vec![bounds.clamp(&Vector3::new(t.u1, self.initial.u2, u3)); n])
            .collect();
        let mut ws = Workspace::new(n);
        let hs = plan_best(
            |eps| self.problem(case, eps).expect("validated above"),
            schedule,
            &x0,
            &starts,
            &self.solver.ilqr,
            &mut ws,
            &mut |_| true,
        )?;
        let iterations = hs.iterations;
        let sol = hs.solution;
        let traj = simulate(&exact.model, &exact.rk4, &x0, &sol.u)?;
        let cost = exact.trajectory_cost(&traj);
        let (obs, settle) = observe(&exact.model, &traj, &self.metrics);
        let side = (t.target - t.q0).signum();
        let peak_overshoot = traj
            .states
            .iter()
            .map(|x| (x[0] - t.target) * side)
            .fold(0.0_f64, f64::max);
        let e = traj.total_energy();
        let (energy, energy_rege) = (e[flow::ACTUATOR], e[flow::REGE]);
        Ok(CaseOutcome {
            case,
            status: sol.status,
            iterations,
            cost,
            cost_history: sol.cost_history.clone(),
            projected_gradient: sol.projected_gradient_norm,
            final_error: (traj.final_state()[0] - t.target).abs(),
            qddot: obs.iter().map(|o| o.qddot).collect(),
            stiffness: obs.iter().map(|o| o.stiffness).collect(),
            damping: obs.iter().map(|o| o.damping).collect(),
            p_rege: obs.iter().map(|o| o.p_rege).collect(),
            energy,
            energy_rege,
            energy_net: energy - energy_rege,
            eta: if energy != 0.0 {
                energy_rege / energy
            } else {
                f64::NAN
            },
            peak_overshoot,
            settled: settle.is_some_and(|k| k < n),
            settling_time: settle.map_or(t.tf, |k| k as f64 * t.dt),
            trajectory: traj,
        })
    }
}

/// Run many (study, case) pairs in parallel on `threads` threads (0 = all cores).
/// Each run is independent and deterministic, so results do not depend on `threads`.
pub fn run_many(
    items: &[(PendulumSetup, PendulumCase)],
    threads: usize,
) -> Result<Vec<Result<CaseOutcome>>> {
    run_many_controlled(items, threads, None)
}

/// [`run_many`] with progress and a stop request: cases not yet started when a stop is
/// asked for yield `Err(Cancelled)`.
pub fn run_many_controlled(
    items: &[(PendulumSetup, PendulumCase)],
    threads: usize,
    control: Option<&RunControl>,
) -> Result<Vec<Result<CaseOutcome>>> {
    Ok(pool(threads)?.install(|| {
        items
            .par_iter()
            .map(|(study, case)| {
                RunControl::check(control)?;
                let outcome = study.run(*case);
                RunControl::done(control);
                outcome
            })
            .collect()
    }))
}
