//! The pendulum study's set-up (`experiments/pendulum.toml`; docs/MODEL.md §3).

use serde::{Deserialize, Serialize};

use super::{SettlingBands, Setup, SolverSetup, check, check_count, check_weights, config, within};
use crate::damping::{DampingModule, Scheme, SwitchOver};
use crate::error::Result;
use crate::models::pendulum::PendulumParams;

/// The most control intervals of one pendulum movement.
pub const MAX_STEPS: usize = 100_000;
/// The most points of the η sweep (w4 × tf).
pub const MAX_SWEEP_POINTS: usize = 10_000;

/// Everything that defines the pendulum study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumSetup {
    pub plant: PendulumParams,
    pub damper: PendulumDamper,
    pub task: PendulumTask,
    pub weights: PendulumWeights,
    pub bounds: PendulumBounds,
    /// The planner's starting controls.
    pub initial: PendulumInitial,
    /// The critically damped comparison case.
    pub critical: PendulumCritical,
    pub metrics: SettlingBands,
    pub solver: SolverSetup,
    /// The grid of `regendamp pendulum --sweep-w4`.
    pub sweep: PendulumSweep,
}

/// The module given by its bounds only, as in the paper's §IV.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumDamper {
    pub d2_bar: f64,
    pub d3_bar: f64,
    pub alpha: f64,
    pub u_r: SwitchOver,
}

impl PendulumDamper {
    pub fn module(&self, scheme: Scheme) -> Result<DampingModule> {
        DampingModule::from_bounds(self.d2_bar, self.d3_bar, self.alpha, scheme, self.u_r)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumTask {
    pub q0: f64,
    pub target: f64,
    /// The fixed equilibrium command (the paper: the target).
    pub u1: f64,
    /// Horizon, s (a whole number of control intervals).
    pub tf: f64,
    pub dt: f64,
    pub substeps: usize,
}

/// `J = Σ dt·[w1 (q−q*)² + w2 (u1−q*)² + w3 u2² − w4 P_rege] + terminal·(q_N − q*)²`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumWeights {
    pub w1: f64,
    pub w2: f64,
    pub w3: f64,
    pub w4: f64,
    pub terminal: f64,
}

impl PendulumWeights {
    pub fn running(&self) -> [f64; 4] {
        [self.w1, self.w2, self.w3, self.w4]
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumBounds {
    pub u2: [f64; 2],
    pub u3: [f64; 2],
}

/// Starting controls: `u2`, and one solve from each constant `u3` (the best is kept).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumInitial {
    pub u2: f64,
    pub u3: Vec<f64>,
}

/// `ζ = d / (2√(k m l²)) = 1`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumCritical {
    pub stiffness: f64,
    pub damping: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumSweep {
    pub w4: Vec<f64>,
    pub tf: Vec<f64>,
}

/// The longest pendulum horizon, s.
pub const MAX_TF: f64 = 1000.0;

/// Number of control intervals for a horizon `tf` at `dt` (must divide evenly).
pub fn horizon_steps(tf: f64, dt: f64) -> Result<usize> {
    steps_of("task.tf", tf, dt)
}

/// [`horizon_steps`] of a horizon in the field `field` (`task.tf`, `sweep.tf`).
fn steps_of(field: &str, tf: f64, dt: f64) -> Result<usize> {
    check(
        field,
        tf,
        |v| v > 0.0 && v <= MAX_TF,
        &format!("in (0, {MAX_TF}] s"),
    )?;
    check("task.dt", dt, |v| v > 0.0, "> 0 s")?;
    let n = (tf / dt).round();
    if n > MAX_STEPS as f64 {
        return Err(config(
            field,
            &format!("{tf} s is {n} control intervals of {dt} s; at most {MAX_STEPS} fit"),
        ));
    }
    if (n * dt - tf).abs() > 1e-9 * tf.max(1.0) || n < 1.0 {
        return Err(config(
            field,
            &format!("{tf} s must be a whole number of control intervals dt = {dt}"),
        ));
    }
    Ok(n as usize)
}

impl Setup for PendulumSetup {
    const NAME: &'static str = "pendulum";
    const DEFAULTS: &'static str = super::packaged::PENDULUM;

    fn validate(&self) -> Result<()> {
        self.plant.validate().map_err(|e| within("plant", e))?;
        self.damper
            .module(Scheme::Hybrid)
            .map_err(|e| within("damper", e))?;
        let t = &self.task;
        for (name, v) in [("task.q0", t.q0), ("task.target", t.target)] {
            check(name, v, |_| true, "")?;
        }
        let half_pi = std::f64::consts::FRAC_PI_2;
        check("task.u1", t.u1, |v| v.abs() <= half_pi, "within ±π/2")?;
        let n = horizon_steps(t.tf, t.dt)?;
        check_count("task.substeps", t.substeps, 1, 1_000)?;
        let max = super::reach::MAX_INTEGRATION_STEPS;
        if n.saturating_mul(t.substeps) > max {
            return Err(config(
                "task.tf × task.substeps",
                &format!(
                    "{} integration steps per case; at most {max}",
                    n * t.substeps
                ),
            ));
        }
        check(
            "task.dt / task.substeps",
            t.dt / t.substeps as f64,
            |h| h >= 1e-9,
            ">= 1e-9 s",
        )?;
        let w = &self.weights;
        check_weights(w.running(), w.terminal)?;
        for (name, b) in [("bounds.u2", self.bounds.u2), ("bounds.u3", self.bounds.u3)] {
            check(name, b[0], |v| v >= 0.0, ">= 0")?;
            check(name, b[1], |v| v <= 1.0 && v >= b[0], "<= 1, with lo <= hi")?;
        }
        // (The starts would be clamped to the bounds: a start outside them is not what runs.)
        let within = |b: [f64; 2]| move |v: f64| (b[0]..=b[1]).contains(&v);
        let [u2, u3] = [self.bounds.u2, self.bounds.u3];
        let (in_u2, in_u3) = (
            format!("within bounds.u2 = {u2:?}"),
            format!("within bounds.u3 = {u3:?}"),
        );
        check("initial.u2", self.initial.u2, within(u2), &in_u2)?;
        if self.initial.u3.is_empty() || self.initial.u3.len() > 16 {
            return Err(config("initial.u3", "must hold 1 to 16 starting commands"));
        }
        for &u in &self.initial.u3 {
            check("initial.u3", u, within(u3), &in_u3)?;
        }
        let c = &self.critical;
        check(
            "critical.stiffness",
            c.stiffness,
            |v| v > 0.0 && v <= self.plant.k_max,
            &format!("in (0, plant.k_max = {}]", self.plant.k_max),
        )?;
        let d_max = self.damper.module(Scheme::Hybrid)?.hybrid_max_damping();
        check(
            "critical.damping",
            c.damping,
            |v| v > 0.0 && v <= d_max,
            &format!("in (0, {d_max}] (what the module can give)"),
        )?;
        self.metrics.validate()?;
        self.solver.validate()?;
        let s = &self.sweep;
        if s.w4.is_empty() || s.tf.is_empty() || s.w4.len() * s.tf.len() > MAX_SWEEP_POINTS {
            return Err(config(
                "sweep",
                &format!(
                    "w4 and tf must each hold at least one value and at most {MAX_SWEEP_POINTS} points together"
                ),
            ));
        }
        for &w4 in &s.w4 {
            check("sweep.w4", w4, |v| v >= 0.0, ">= 0")?;
        }
        for &tf in &s.tf {
            steps_of("sweep.tf", tf, t.dt)?;
        }
        // Last: the physics needs every field in range.
        super::feasible::pendulum_moves(self)
    }
}
