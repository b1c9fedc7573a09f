//! The consecutive-reaching set-up (`experiments/reach.toml`; docs/MODEL.md §4–§5).

use serde::{Deserialize, Serialize};

use super::{SettlingBands, Setup, SolverSetup, check, check_count, config, within};
use crate::damping::{DampingModule, MotorCircuit, Scheme, SwitchOver};
use crate::error::Result;
use crate::models::maccepa::MaccepaParams;
use crate::targets::TargetSpec;

/// The most control intervals of one movement (a 20 ms step gives over half an hour).
pub const MAX_STEPS: usize = 100_000;
/// The most RK4 sub-steps per control interval.
pub const MAX_SUBSTEPS: usize = 1_000;
/// The most movements of one run (trials × targets per trial); a run keeps ~30 kB per
/// movement of 75 steps in memory, so this bounds a run to a few GB.
pub const MAX_MOVEMENTS: usize = 100_000;

/// Everything that defines a consecutive-reaching run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReachSetup {
    /// MACCEPA-VD's geometry and dynamics.
    pub plant: MaccepaParams,
    pub damper: DamperSetup,
    pub task: ReachTask,
    pub bounds: ReachBounds,
    /// Commands of the channels a condition does not vary.
    pub fixed: FixedCommands,
    pub weights: ReachWeights,
    pub targets: TargetSetup,
    pub metrics: SettlingBands,
    pub solver: SolverSetup,
    pub execution: ExecutionSetup,
}

/// The damping module of the reaching plant, from its motor circuit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DamperSetup {
    pub scheme: DamperScheme,
    /// Hybrid switch-over command (a number in (0, 1), or `"linear"`).
    pub u_r: SwitchOver,
    pub circuit: MotorCircuit,
}

/// Switching schemes a reaching damper may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DamperScheme {
    Hybrid,
    Dynamic,
    Regenerative,
}

impl DamperSetup {
    /// The damping module this set-up describes.
    pub fn module(&self) -> Result<DampingModule> {
        let scheme = match self.scheme {
            DamperScheme::Hybrid => Scheme::Hybrid,
            DamperScheme::Dynamic => Scheme::Dynamic,
            DamperScheme::Regenerative => Scheme::Regenerative,
        };
        DampingModule::from_circuit(&self.circuit, scheme, self.u_r)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReachTask {
    /// Control interval (zero-order hold), s.
    pub dt: f64,
    /// RK4 steps per control interval.
    pub substeps: usize,
    /// Control intervals per movement.
    pub steps: usize,
    /// Start state `(q, q̇, θ1, θ2, θ̇1, θ̇2)` of every trial.
    pub x0: [f64; 6],
}

/// Box bounds `[lo, hi]` of the three commands.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReachBounds {
    pub u1: [f64; 2],
    pub u2: [f64; 2],
    pub u3: [f64; 2],
}

impl ReachBounds {
    pub fn lo(&self) -> [f64; 3] {
        [self.u1[0], self.u2[0], self.u3[0]]
    }
    pub fn hi(&self) -> [f64; 3] {
        [self.u1[1], self.u2[1], self.u3[1]]
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FixedCommands {
    /// Pretension command when stiffness is fixed, rad.
    pub u2: f64,
    /// Damping command when damping is fixed.
    pub u3: f64,
}

/// `J = Σ dt·[w1 (q−q*)² + w2 F_s² + w3 (u3 − u3_ref)² + w4 uᵀu] + terminal·(q_N − q*)²`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReachWeights {
    pub w1: f64,
    pub w2: f64,
    pub w3: f64,
    pub w4: f64,
    pub u3_ref: f64,
    pub terminal: f64,
}

impl ReachWeights {
    pub fn running(&self) -> [f64; 4] {
        [self.w1, self.w2, self.w3, self.w4]
    }
}

/// How targets are drawn: per trial, `per_trial` targets `~ U[lo, hi]`, each at least
/// `s_min` from the previous one, from one seeded stream per trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetSetup {
    pub trials: usize,
    pub per_trial: usize,
    pub lo: f64,
    pub hi: f64,
    pub s_min: f64,
    pub seed: u64,
}

impl TargetSetup {
    pub fn spec(&self, start: f64) -> TargetSpec {
        TargetSpec {
            lo: self.lo,
            hi: self.hi,
            min_step: self.s_min,
            start,
        }
    }
}

/// How plans are executed. The paper: open loop on the planning model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExecutionSetup {
    /// Track each plan with iLQR's gains, `u = clamp(u* + K (x − x*))`.
    pub feedback: bool,
    /// Fields of `[plant]` that differ on the plant the movements run on (model error).
    #[serde(default, skip_serializing_if = "PlantOverrides::is_empty")]
    pub plant: PlantOverrides,
}

/// Plant fields that differ from the planning model's; unset ones keep its values.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantOverrides {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub b_lever: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c_lever: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r_drum: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kappa: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beta: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau_ext: Option<f64>,
}

impl PlantOverrides {
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// `model` with these fields replaced; `None` when nothing differs.
    pub fn apply(&self, model: &MaccepaParams) -> Option<MaccepaParams> {
        if self.is_empty() {
            return None;
        }
        let m = *model;
        Some(MaccepaParams {
            b_lever: self.b_lever.unwrap_or(m.b_lever),
            c_lever: self.c_lever.unwrap_or(m.c_lever),
            r_drum: self.r_drum.unwrap_or(m.r_drum),
            kappa: self.kappa.unwrap_or(m.kappa),
            inertia: self.inertia.unwrap_or(m.inertia),
            friction: self.friction.unwrap_or(m.friction),
            beta: self.beta.unwrap_or(m.beta),
            tau_ext: self.tau_ext.unwrap_or(m.tau_ext),
        })
    }
}

impl ReachSetup {
    /// Movement duration, s.
    pub fn duration(&self) -> f64 {
        self.task.steps as f64 * self.task.dt
    }

    /// The start state of every trial.
    pub fn x0(&self) -> crate::models::maccepa::State {
        self.task.x0.into()
    }

    /// The plant the movements run on.
    pub fn execution_plant(&self) -> MaccepaParams {
        self.execution
            .plant
            .apply(&self.plant)
            .unwrap_or(self.plant)
    }
}

impl Setup for ReachSetup {
    const NAME: &'static str = "reach";
    const DEFAULTS: &'static str =
        include_str!("../../../../python/regendamp/experiments/reach.toml");

    fn validate(&self) -> Result<()> {
        self.plant.validate().map_err(|e| within("plant", e))?;
        self.execution
            .plant
            .apply(&self.plant)
            .map_or(Ok(()), |p| p.validate())
            .map_err(|e| within("execution.plant", e))?;
        self.damper
            .circuit
            .validate()
            .map_err(|e| within("damper.circuit", e))?;
        self.damper.module().map_err(|e| within("damper", e))?;
        let t = &self.task;
        check("task.dt", t.dt, |v| v > 0.0 && v <= 10.0, "in (0, 10] s")?;
        check_count("task.substeps", t.substeps, 1, MAX_SUBSTEPS)?;
        check_count("task.steps", t.steps, 1, MAX_STEPS)?;
        check(
            "task.dt / task.substeps",
            t.dt / t.substeps as f64,
            |h| h >= 1e-9,
            ">= 1e-9 s",
        )?;
        for (i, v) in t.x0.iter().enumerate() {
            check(&format!("task.x0[{i}]"), *v, |_| true, "")?;
        }
        for (name, b) in [
            ("bounds.u1", self.bounds.u1),
            ("bounds.u2", self.bounds.u2),
            ("bounds.u3", self.bounds.u3),
        ] {
            check(name, b[0], |_| true, "")?;
            check(name, b[1], |_| true, "")?;
            if b[0] > b[1] {
                return Err(config(
                    name,
                    &format!("[{}, {}] must have lo <= hi", b[0], b[1]),
                ));
            }
        }
        check(
            "bounds.u3",
            self.bounds.u3[0],
            |v| v >= 0.0,
            ">= 0 (a duty cycle)",
        )?;
        check(
            "bounds.u3",
            self.bounds.u3[1],
            |v| v <= 1.0,
            "<= 1 (a duty cycle)",
        )?;
        let (lo, hi) = (self.bounds.lo(), self.bounds.hi());
        for (name, v, i) in [
            ("fixed.u2", self.fixed.u2, 1),
            ("fixed.u3", self.fixed.u3, 2),
        ] {
            check(
                name,
                v,
                |v| (lo[i]..=hi[i]).contains(&v),
                &format!("in [{}, {}]", lo[i], hi[i]),
            )?;
        }
        let w = &self.weights;
        for (name, v) in [
            ("weights.w1", w.w1),
            ("weights.w2", w.w2),
            ("weights.w3", w.w3),
            ("weights.w4", w.w4),
            ("weights.terminal", w.terminal),
        ] {
            check(name, v, |v| v >= 0.0, ">= 0")?;
        }
        check("weights.u3_ref", w.u3_ref, |_| true, "")?;
        let g = &self.targets;
        check_count("targets.trials", g.trials, 1, MAX_MOVEMENTS)?;
        check_count("targets.per_trial", g.per_trial, 1, MAX_MOVEMENTS)?;
        if g.trials * g.per_trial > MAX_MOVEMENTS {
            return Err(config(
                "targets",
                &format!(
                    "trials × per_trial = {} movements is more than one run may hold ({MAX_MOVEMENTS}); split it over seeds",
                    g.trials * g.per_trial
                ),
            ));
        }
        // A target outside the equilibrium command's range cannot be held at rest.
        check(
            "targets.lo",
            g.lo,
            |v| v >= lo[0],
            &format!(">= bounds.u1[0] = {}", lo[0]),
        )?;
        check(
            "targets.hi",
            g.hi,
            |v| v <= hi[0] && v > g.lo,
            &format!("in (targets.lo, bounds.u1[1] = {}]", hi[0]),
        )?;
        g.spec(t.x0[0])
            .validate()
            .map_err(|e| within("targets", e))?;
        self.metrics.validate()?;
        self.solver.validate()
    }
}
