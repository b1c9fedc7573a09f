//! The pendulum study (MODEL.md §3, paper §IV): reaching `q*` with an ideal VIA under
//! five damping cases, each planned by iLQR and executed open loop.

use nalgebra::{Vector2, Vector3};
use rayon::prelude::*;

use crate::costs::PendulumCost;
use crate::damping::{DampingModule, Scheme, SwitchOver};
use crate::error::{RegenError, Result, check_positive};
use crate::ilqr::{IlqrOptions, Status, Workspace};
use crate::integrator::Rk4;
use crate::metrics::settling_index;
use crate::models::pendulum::{Pendulum, PendulumParams, flow};
use crate::ocp::{Bounds, HomotopySolution, Ocp, solve_homotopy};
use crate::simulate::{Trajectory, control_at, simulate};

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

/// Everything that defines the study; defaults are the paper's (see `experiments/pendulum.toml`).
#[derive(Debug, Clone, PartialEq)]
pub struct PendulumStudy {
    pub plant: PendulumParams,
    pub d2_bar: f64,
    pub d3_bar: f64,
    pub alpha: f64,
    pub switch_over: SwitchOver,
    pub q0: f64,
    pub target: f64,
    /// The fixed equilibrium command `u1` (the paper: `q*`).
    pub u1: f64,
    pub tf: f64,
    pub dt: f64,
    pub substeps: usize,
    pub weights: [f64; 4],
    pub terminal_weight: f64,
    pub u2_bounds: (f64, f64),
    pub u3_bounds: (f64, f64),
    pub u2_init: f64,
    /// Damping commands the planner starts from (constant over the horizon), one solve each;
    /// the lowest cost wins. The problem is non-convex (when to switch between braking
    /// modes), so several starts find better optima than one.
    pub u3_starts: Vec<f64>,
    pub critical_stiffness: f64,
    pub critical_damping: f64,
    pub settle_velocity: f64,
    pub settle_acceleration: f64,
    pub solver: IlqrOptions,
    pub smoothing: Vec<f64>,
}

impl Default for PendulumStudy {
    fn default() -> Self {
        let third = std::f64::consts::FRAC_PI_3;
        Self {
            plant: PendulumParams::default(),
            d2_bar: 25.0,
            d3_bar: 50.0,
            alpha: 0.5,
            switch_over: SwitchOver::At(0.5),
            q0: 0.0,
            target: third,
            u1: third,
            tf: 1.0,
            dt: 0.02,
            substeps: 4,
            weights: [1000.0, 1.0, 1.0, 0.01],
            terminal_weight: 0.0,
            u2_bounds: (0.0, 1.0),
            u3_bounds: (0.0, 1.0),
            u2_init: 0.5,
            u3_starts: vec![0.5, 0.0, 1.0],
            critical_stiffness: 100.0,
            critical_damping: 20.0,
            settle_velocity: 0.01,
            settle_acceleration: 0.015,
            solver: IlqrOptions::default(),
            // The solver treats the kink at u_r exactly (a breakpoint): no homotopy needed.
            smoothing: vec![0.0],
        }
    }
}

/// Number of control intervals for a horizon `tf` at `dt` (must divide evenly).
pub fn horizon_steps(tf: f64, dt: f64) -> Result<usize> {
    check_positive("tf", tf)?;
    check_positive("dt", dt)?;
    let n = (tf / dt).round();
    if (n * dt - tf).abs() > 1e-9 * tf.max(1.0) || n < 1.0 {
        return Err(RegenError::InvalidParameter {
            name: "tf".into(),
            value: tf,
            reason: format!("must be a whole number of control intervals dt = {dt}"),
        });
    }
    Ok(n as usize)
}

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
    pub overshoot: f64,
    /// Seconds until `|q̇|` and `|q̈|` stay within their settling bands (`tf` if never).
    pub settling_time: f64,
}

impl PendulumStudy {
    pub fn validate(&self) -> Result<()> {
        self.plant.validate()?;
        horizon_steps(self.tf, self.dt)?;
        Rk4::new(self.dt, self.substeps)?;
        for (name, w) in ["w1", "w2", "w3", "w4"].iter().zip(self.weights) {
            crate::error::check_non_negative(name, w)?;
        }
        crate::error::check_non_negative("terminal_weight", self.terminal_weight)?;
        check_positive("critical_stiffness", self.critical_stiffness)?;
        crate::error::check_non_negative("critical_damping", self.critical_damping)?;
        if self.critical_stiffness > self.plant.k_max {
            return Err(RegenError::InvalidParameter {
                name: "critical_stiffness".into(),
                value: self.critical_stiffness,
                reason: format!("exceeds k_max = {}", self.plant.k_max),
            });
        }
        Ok(())
    }

    fn damper(&self, case: PendulumCase) -> Result<DampingModule> {
        let scheme = match case {
            PendulumCase::Hybrid => Scheme::Hybrid,
            PendulumCase::Dynamic => Scheme::Dynamic,
            PendulumCase::Regenerative => Scheme::Regenerative,
            PendulumCase::FixedDamping => Scheme::Fixed { d: self.d2_bar },
            PendulumCase::CriticallyDamped => Scheme::Fixed {
                d: self.critical_damping,
            },
        };
        DampingModule::from_bounds(
            self.d2_bar,
            self.d3_bar,
            self.alpha,
            scheme,
            self.switch_over,
        )
    }

    fn bounds(&self, case: PendulumCase) -> Result<Bounds<3>> {
        let b = Bounds::new(
            Vector3::new(self.u1, self.u2_bounds.0, self.u3_bounds.0),
            Vector3::new(self.u1, self.u2_bounds.1, self.u3_bounds.1),
        )?;
        Ok(match case {
            PendulumCase::Hybrid | PendulumCase::Dynamic | PendulumCase::Regenerative => b,
            PendulumCase::FixedDamping => b.fix(2, self.u3_bounds.0),
            PendulumCase::CriticallyDamped => b
                .fix(1, self.critical_stiffness / self.plant.k_max)
                .fix(2, self.u3_bounds.0),
        })
    }

    /// The case's optimal control problem with the damper smoothed by `eps`.
    pub fn problem(&self, case: PendulumCase, eps: f64) -> Result<Ocp<Pendulum, PendulumCost, 3>> {
        self.validate()?;
        let damper = self.damper(case)?.smoothed(eps);
        Ok(Ocp {
            model: Pendulum::new(self.plant, damper)?,
            cost: PendulumCost {
                target: self.target,
                weights: self.weights,
                damper,
                terminal_weight: self.terminal_weight,
            },
            rk4: Rk4::new(self.dt, self.substeps)?,
            horizon: horizon_steps(self.tf, self.dt)?,
            bounds: self.bounds(case)?,
        })
    }

    /// Plan the case by iLQR (through the smoothing homotopy where the damper has a kink),
    /// execute the controls open loop on the exact plant and measure the movement.
    pub fn run(&self, case: PendulumCase) -> Result<CaseOutcome> {
        let exact = self.problem(case, 0.0)?;
        let bounds = exact.bounds;
        let n = exact.horizon;
        let x0 = Vector2::new(self.q0, 0.0);
        // Only the hybrid scheme has a kink; the others are solved once, exactly.
        let schedule: &[f64] = if case == PendulumCase::Hybrid {
            &self.smoothing
        } else {
            &[0.0]
        };
        // Starts that differ only in a fixed control are the same start.
        let starts: Vec<f64> = if bounds.lo[2] == bounds.hi[2] {
            vec![bounds.lo[2]]
        } else {
            self.u3_starts.clone()
        };
        if starts.is_empty() {
            return Err(RegenError::InvalidInput(
                "u3_starts must hold at least one start".into(),
            ));
        }
        let mut ws = Workspace::new(n);
        let mut best: Option<HomotopySolution<2, 3>> = None;
        let mut iterations = 0;
        for &u3 in &starts {
            let u_init = vec![bounds.clamp(&Vector3::new(self.u1, self.u2_init, u3)); n];
            let hs = solve_homotopy(
                |eps| self.problem(case, eps).expect("validated above"),
                schedule,
                &x0,
                &u_init,
                &self.solver,
                &mut ws,
            )?;
            iterations += hs.iterations;
            let better = best.as_ref().is_none_or(|b| {
                !b.solution.cost.is_finite()
                    || (hs.solution.cost.is_finite() && hs.solution.cost < b.solution.cost)
            });
            if better {
                best = Some(hs);
            }
        }
        let hs = best.expect("at least one start");
        let sol = hs.solution;
        let traj = simulate(&exact.model, &exact.rk4, &x0, &sol.u)?;
        let cost = exact.trajectory_cost(&traj);
        let obs: Vec<_> = traj
            .states
            .iter()
            .enumerate()
            .map(|(k, x)| exact.model.observe(x, &control_at(&sol.u, k)))
            .collect();
        let qdot: Vec<f64> = traj.states.iter().map(|x| x[1]).collect();
        let qddot: Vec<f64> = obs.iter().map(|o| o.qddot).collect();
        let settling = settling_index(
            &qdot,
            &qddot,
            self.settle_velocity,
            self.settle_acceleration,
        )
        .map_or(self.tf, |k| k as f64 * self.dt);
        let side = (self.target - self.q0).signum();
        let overshoot = traj
            .states
            .iter()
            .map(|x| (x[0] - self.target) * side)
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
            final_error: (traj.final_state()[0] - self.target).abs(),
            qddot,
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
            overshoot,
            settling_time: settling,
            trajectory: traj,
        })
    }
}

/// Run many (study, case) pairs in parallel on `threads` threads (0 = all cores).
/// Each run is independent and deterministic, so results do not depend on `threads`.
pub fn run_many(
    items: &[(PendulumStudy, PendulumCase)],
    threads: usize,
) -> Result<Vec<Result<CaseOutcome>>> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| RegenError::InvalidInput(format!("cannot start {threads} threads: {e}")))?;
    Ok(pool.install(|| {
        items
            .par_iter()
            .map(|(study, case)| study.run(*case))
            .collect()
    }))
}
