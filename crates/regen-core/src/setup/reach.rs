//! The consecutive-reaching set-up (`experiments/reach.toml`; docs/MODEL.md §4–§5).

use serde::{Deserialize, Serialize};

use super::{SettlingBands, Setup, SolverSetup, check, check_count, check_weights, config, within};

use crate::damping::{DampingModule, MotorCircuit, Scheme, SwitchOver};
use crate::error::Result;
use crate::losses::{LossTerms, Losses};
use crate::models::maccepa::MaccepaParams;
use crate::targets::TargetSpec;

/// The most control intervals of one movement (a 20 ms step gives over half an hour).
pub const MAX_STEPS: usize = 100_000;
/// The most RK4 sub-steps per control interval.
pub const MAX_SUBSTEPS: usize = 1_000;
/// The most RK4 steps per movement (steps × substeps), which bounds one plan's time.
pub const MAX_INTEGRATION_STEPS: usize = 1_000_000;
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
    /// Further starts of every cold-started plan.
    #[serde(default)]
    pub starts: PlannerStarts,
    pub weights: ReachWeights,
    pub targets: TargetSetup,
    pub metrics: ReachMetrics,
    pub solver: SolverSetup,
    pub execution: ExecutionSetup,
    /// The hardware's optional loss terms (MODEL.md §9); absent: the paper's lossless model.
    #[serde(default, skip_serializing_if = "Losses::is_off")]
    pub losses: Losses,
}

/// The damping module of the reaching plant, from its motor circuit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DamperSetup {
    pub scheme: DamperScheme,
    /// Hybrid switch-over command (a number in (0, 1), or `"linear"`).
    pub u_r: SwitchOver,
    pub circuit: MotorCircuit,
    /// The damper motor's rotor, reflected to the joint through the gear `n_d`.
    pub drivetrain: Drivetrain,
}

/// The damper motor's rotor as the joint feels it through the gear ratio `n_d`
/// (docs/MODEL.md §4.7): inertia `n_d² J_r` and viscous friction `n_d² b_r` at the joint.
///
/// `[plant] inertia` and `friction` are what was measured at the joint with the gear at
/// `plant_includes_rotor_at` (the paper's 0.0036 kg·m² is the total at 40:1), so the plant
/// at gear ratio `n_d` has inertia `I + (n_d² − n_ref²) J_r` and friction
/// `b + (n_d² − n_ref²) b_r` ([`Drivetrain::reflect`]): at `n_d = n_ref` exactly the
/// measured values, and a change of `n_d` changes only the reflected part.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Drivetrain {
    /// Rotor inertia `J_r` at the motor shaft, kg·m².
    pub rotor_inertia: f64,
    /// Viscous friction `b_r` at the motor shaft, N·m·s/rad (dissipated mechanically,
    /// before the generator: it never reaches the circuit).
    pub rotor_friction: f64,
    /// The gear ratio `n_ref` at which `[plant] inertia` and `friction` were measured
    /// (they hold `n_ref² J_r` and `n_ref² b_r`); 0: they are the link's alone.
    pub plant_includes_rotor_at: f64,
}

impl Drivetrain {
    /// `plant`, whose inertia and friction were measured at `n_ref`, with the gear at
    /// `n_d`: inertia `I + (n_d² − n_ref²) J_r`, friction `b + (n_d² − n_ref²) b_r`; every
    /// other field as it is. At `n_d = n_ref` the factor is exactly 0, so the plant is
    /// bit for bit the measured one.
    pub fn reflect(&self, plant: &MaccepaParams, n_d: f64) -> MaccepaParams {
        let n_ref = self.plant_includes_rotor_at;
        let g = n_d * n_d - n_ref * n_ref;
        MaccepaParams {
            inertia: plant.inertia + g * self.rotor_inertia,
            friction: plant.friction + g * self.rotor_friction,
            ..*plant
        }
    }

    /// The link's own inertia and friction: `plant` with the rotor taken out (`n_d = 0`).
    pub fn link_only(&self, plant: &MaccepaParams) -> MaccepaParams {
        self.reflect(plant, 0.0)
    }

    /// The fields' ranges, and that `plant` (named `section`) leaves the link a positive
    /// inertia and a non-negative friction once the rotor is taken out.
    fn validate(&self, plant: &MaccepaParams, section: &str) -> Result<()> {
        for (name, v) in [
            ("damper.drivetrain.rotor_inertia", self.rotor_inertia),
            ("damper.drivetrain.rotor_friction", self.rotor_friction),
            (
                "damper.drivetrain.plant_includes_rotor_at",
                self.plant_includes_rotor_at,
            ),
        ] {
            check(name, v, |v| v >= 0.0, ">= 0")?;
        }
        let n_ref = self.plant_includes_rotor_at;
        let link = self.link_only(plant);
        for (field, total, own, rotor, ok, what) in [
            (
                "inertia",
                plant.inertia,
                link.inertia,
                self.rotor_inertia,
                link.inertia > 0.0,
                "> 0 kg·m²",
            ),
            (
                "friction",
                plant.friction,
                link.friction,
                self.rotor_friction,
                link.friction >= 0.0,
                ">= 0 N·m·s/rad",
            ),
        ] {
            if ok && own.is_finite() {
                continue;
            }
            let rotor_field = format!("damper.drivetrain.rotor_{field}");
            let plant_field = format!("{section}.{field}");
            // The plant's own section names the drivetrain (its rotor is what is too big);
            // an executed plant's override names itself.
            let lead = if section == "plant" {
                &rotor_field
            } else {
                &plant_field
            };
            return Err(config(
                lead,
                &format!(
                    "{plant_field} = {total} is the total at n_ref = \
                     damper.drivetrain.plant_includes_rotor_at = {n_ref}, and holds \
                     n_ref² · {rotor_field} = {} of the rotor, which leaves the link {own}; \
                     the link's own {field} must be {what}",
                    n_ref * n_ref * rotor
                ),
            ));
        }
        Ok(())
    }
}

string_choice! {
    /// Switching schemes a reaching damper may use.
    pub enum DamperScheme {
        Hybrid = "hybrid",
        Dynamic = "dynamic",
        Regenerative = "regenerative",
    }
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

/// Further constant starts `(u2, u3)` of a cold-started plan (`u1` = the target, each clamped
/// to the condition's bounds; a start that is then equal to an earlier one is dropped). Each
/// is solved through the whole homotopy after the fixed-impedance strategy (`[fixed]`), and
/// the lowest cost wins. A warm-started plan (an MPC re-plan) starts from its warm start only.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerStarts {
    pub extra: Vec<[f64; 2]>,
}

/// At most this many further starts: each multiplies a plan's time.
pub const MAX_EXTRA_STARTS: usize = 16;

/// At most this many integration steps of re-planning per MPC movement, bounded as
/// `⌈steps / replan_every⌉ × window × max_iterations × substeps` (the window: `horizon_steps`,
/// or `steps` for a shrinking horizon): about a minute of one core at most, so that no
/// single movement outlasts a Ctrl-C by more.
pub const MAX_MPC_WORK: usize = 100_000_000;

/// `J = Σ dt·[w1 (q−q*)² + w2 F_s² + w3 (u3 − u3_ref)² + w4 uᵀu − w_rege P_rege +
/// w_pos Σ max(P_in,i, 0) + w_el Σ P_el,i] + terminal·(q_N − q*)² +
/// terminal_rest·(q̇_N² + θ̇1_N² + θ̇2_N²)` (the power terms are the model's, MODEL.md §7.5
/// and §9.6; zero in the paper's cost).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReachWeights {
    pub w1: f64,
    pub w2: f64,
    pub w3: f64,
    pub w4: f64,
    pub u3_ref: f64,
    pub terminal: f64,
    /// Weight on the speeds at the horizon's end, `q̇_N² + θ̇1_N² + θ̇2_N²` (s²/rad² in the
    /// cost's units); 0 (the paper's cost) leaves the last control to `w4 uᵀu`.
    pub terminal_rest: f64,
    /// Weight of the regeneration reward `−w_rege·P_rege(u3, q̇)`.
    pub w_rege: f64,
    /// Weight of the positive servo power `max(P_in1, 0) + max(P_in2, 0)`.
    pub w_pos: f64,
    /// Weight of the servos' electrical supply power (needs `[losses.servo]`); absent: 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub w_el: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl ReachWeights {
    pub fn running(&self) -> [f64; 4] {
        [self.w1, self.w2, self.w3, self.w4]
    }
}

/// The movement metrics (docs/MODEL.md §5.4): the paper's settling bands, relative to the
/// movement's peak |q̇| and |q̈|, and the arrival band around the target,
/// `max(band_rel·|q* − q_0|, band_abs)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReachMetrics {
    /// `ε1` relative to the movement's max |q̇|.
    pub settle_velocity: f64,
    /// `ε2` relative to the movement's max |q̈|.
    pub settle_acceleration: f64,
    /// Arrival band relative to the step `|q* − q_0|`.
    pub band_rel: f64,
    /// The arrival band's floor, rad.
    pub band_abs: f64,
}

impl ReachMetrics {
    /// The paper's settling bands.
    pub fn settling(&self) -> SettlingBands {
        SettlingBands {
            settle_velocity: self.settle_velocity,
            settle_acceleration: self.settle_acceleration,
        }
    }

    fn validate(&self) -> Result<()> {
        self.settling().validate()?;
        check(
            "metrics.band_rel",
            self.band_rel,
            |v| (0.0..1.0).contains(&v),
            "in [0, 1)",
        )?;
        check("metrics.band_abs", self.band_abs, |v| v > 0.0, "> 0 rad")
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExecutionSetup {
    /// `open`: play the plan; `gains`: `u = clamp(u* + K (x̂ − x*))`; `mpc`: re-plan.
    pub mode: ExecutionMode,
    /// Seed of the measurement noise and of random disturbance pulses (one ChaCha8
    /// stream per trial, movement and purpose).
    pub seed: u64,
    /// Standard deviation of the noise on the measured `q`, rad (what the controller sees).
    pub noise_q: f64,
    /// Standard deviation of the noise on the measured `q̇`, rad/s.
    pub noise_qdot: f64,
    /// The controller sees the measurement one control step late.
    pub delay: bool,
    pub mpc: MpcSetup,
    pub disturbance: DisturbanceSetup,
    /// Fields of `[plant]` that differ on the plant the movements run on (model error).
    #[serde(default, skip_serializing_if = "PlantOverrides::is_empty")]
    pub plant: PlantOverrides,
    /// Factors on fields of `[plant]` for the executed plant (`inertia = 1.25`).
    #[serde(default, skip_serializing_if = "PlantOverrides::is_empty")]
    pub plant_scale: PlantOverrides,
    /// Fields of `[damper.circuit]` that differ on the executed plant.
    #[serde(default, skip_serializing_if = "CircuitOverrides::is_empty")]
    pub damper: CircuitOverrides,
    /// Factors on fields of `[damper.circuit]` for the executed plant (`k_t = 0.85`).
    #[serde(default, skip_serializing_if = "CircuitOverrides::is_empty")]
    pub damper_scale: CircuitOverrides,
}

string_choice! {
    /// How a movement's plan is executed.
    pub enum ExecutionMode {
        /// The plan's controls, open loop (the paper).
        Open = "open",
        /// Tracking the plan with iLQR's gains.
        Gains = "gains",
        /// Model-predictive control: re-planning from the measured state.
        Mpc = "mpc",
    }
}

impl ExecutionMode {
    pub const ALL: [ExecutionMode; 3] = [Self::Open, Self::Gains, Self::Mpc];
}

/// Re-planning settings of `mode = "mpc"`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcSetup {
    /// Re-plan every this many control steps (the controls in between are the plan's).
    pub replan_every: usize,
    /// Steps of a receding window; 0: the movement's remaining steps (a shrinking horizon).
    pub horizon_steps: usize,
    /// iLQR iterations per re-plan (real-time iteration: a few, warm-started).
    pub max_iterations: usize,
    /// What a re-plan starts from: the latest solution's controls or its feedback law.
    pub warm_start: MpcWarmStart,
}

string_choice! {
    /// How a re-plan is warm-started by the latest solution, shifted to the current step.
    pub enum MpcWarmStart {
        /// Its controls, open loop (the default).
        Controls = "controls",
        /// Its feedback law played from the measured state, `u = clamp(u* + K (x̂ − x*))`:
        /// its own first-order correction for the deviation (`ilqr::Start::Policy`, which
        /// falls back on the controls when they start lower; the gains of a re-plan that
        /// spent its iterations are those of its last LQ subproblem, `ilqr::solve_realtime`).
        Policy = "policy",
    }
}

/// External torque pulses on the executed plant (through its `tau_ext`; the planner never
/// knows of them). Times are within each movement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSetup {
    /// Pulses in every movement.
    pub pulses: Vec<Pulse>,
    /// Further pulses per movement, drawn from the `[execution] seed`: duration
    /// `~ U[random_duration]`, start `~ U[0, T − duration]`, torque `± U[random_torque]`.
    pub random_pulses: usize,
    /// Range of the random pulses' |torque|, N·m.
    pub random_torque: [f64; 2],
    /// Range of the random pulses' duration, s.
    pub random_duration: [f64; 2],
}

/// A torque `torque` (N·m, added to `tau_ext`) from `start` for `duration` (s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pulse {
    pub start: f64,
    pub duration: f64,
    pub torque: f64,
}

/// The most random pulses per movement.
pub const MAX_RANDOM_PULSES: usize = 1_000;

/// Plant fields that differ from the planning model's (values, or factors in
/// `plant_scale`); unset ones keep its values.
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

    /// The fields with their names.
    pub fn fields(&self) -> [(&'static str, Option<f64>); 8] {
        [
            ("b_lever", self.b_lever),
            ("c_lever", self.c_lever),
            ("r_drum", self.r_drum),
            ("kappa", self.kappa),
            ("inertia", self.inertia),
            ("friction", self.friction),
            ("beta", self.beta),
            ("tau_ext", self.tau_ext),
        ]
    }

    /// `model` with these fields replaced; `None` when nothing differs.
    pub fn apply(&self, model: &MaccepaParams) -> Option<MaccepaParams> {
        self.combine(model, |_, v| v)
    }

    /// `model` with these fields as factors on its values; `None` when nothing differs.
    pub fn scale(&self, model: &MaccepaParams) -> Option<MaccepaParams> {
        self.combine(model, |m, f| m * f)
    }

    fn combine(
        &self,
        model: &MaccepaParams,
        op: impl Fn(f64, f64) -> f64,
    ) -> Option<MaccepaParams> {
        if self.is_empty() {
            return None;
        }
        let m = *model;
        let set = |o: Option<f64>, v: f64| o.map_or(v, |o| op(v, o));
        Some(MaccepaParams {
            b_lever: set(self.b_lever, m.b_lever),
            c_lever: set(self.c_lever, m.c_lever),
            r_drum: set(self.r_drum, m.r_drum),
            kappa: set(self.kappa, m.kappa),
            inertia: set(self.inertia, m.inertia),
            friction: set(self.friction, m.friction),
            beta: set(self.beta, m.beta),
            tau_ext: set(self.tau_ext, m.tau_ext),
        })
    }
}

/// Motor-circuit fields that differ from the planning model's damper (values, or factors
/// in `damper_scale`); unset ones keep its values.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CircuitOverrides {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_t: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r_l: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n_d: Option<f64>,
}

impl CircuitOverrides {
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// The fields with their names.
    pub fn fields(&self) -> [(&'static str, Option<f64>); 4] {
        [
            ("k_t", self.k_t),
            ("r_m", self.r_m),
            ("r_l", self.r_l),
            ("n_d", self.n_d),
        ]
    }

    fn combine(&self, c: &MotorCircuit, op: impl Fn(f64, f64) -> f64) -> MotorCircuit {
        let set = |o: Option<f64>, v: f64| o.map_or(v, |o| op(v, o));
        MotorCircuit {
            k_t: set(self.k_t, c.k_t),
            r_m: set(self.r_m, c.r_m),
            r_l: set(self.r_l, c.r_l),
            n_d: set(self.n_d, c.n_d),
        }
    }
}

impl ExecutionSetup {
    /// The executed plant's parameters: `plant` then `plant_scale` applied to `model`;
    /// `None` when neither changes anything.
    pub fn plant_params(&self, model: &MaccepaParams) -> Option<MaccepaParams> {
        if self.plant.is_empty() && self.plant_scale.is_empty() {
            return None;
        }
        let p = self.plant.apply(model).unwrap_or(*model);
        Some(self.plant_scale.scale(&p).unwrap_or(p))
    }

    /// The executed damper's circuit: `damper` then `damper_scale` applied to `model`;
    /// `None` when neither changes anything.
    pub fn circuit(&self, model: &MotorCircuit) -> Option<MotorCircuit> {
        if self.damper.is_empty() && self.damper_scale.is_empty() {
            return None;
        }
        let c = self.damper.combine(model, |_, v| v);
        Some(self.damper_scale.combine(&c, |m, f| m * f))
    }

    fn validate(&self, setup: &ReachSetup) -> Result<()> {
        for (name, v) in [
            ("execution.noise_q", self.noise_q),
            ("execution.noise_qdot", self.noise_qdot),
        ] {
            check(name, v, |v| v >= 0.0, ">= 0 (a standard deviation)")?;
        }
        let m = &self.mpc;
        check_count("execution.mpc.replan_every", m.replan_every, 1, MAX_STEPS)?;
        check_count("execution.mpc.horizon_steps", m.horizon_steps, 0, MAX_STEPS)?;
        check_count("execution.mpc.max_iterations", m.max_iterations, 1, 100_000)?;
        if self.mode == ExecutionMode::Mpc {
            let t = &setup.task;
            let window = if m.horizon_steps == 0 {
                t.steps
            } else {
                m.horizon_steps
            };
            let work = (t.steps.div_ceil(m.replan_every) as u128)
                * window as u128
                * m.max_iterations as u128
                * t.substeps as u128;
            if work > MAX_MPC_WORK as u128 {
                return Err(config(
                    "execution.mpc",
                    &format!(
                        "⌈task.steps / replan_every⌉ × window × max_iterations × task.substeps = \
                         ⌈{} / {}⌉ × {window} × {} × {} = {work} integration steps of re-planning \
                         per movement; at most {MAX_MPC_WORK} (about a minute of one core): \
                         re-plan less often, or with a shorter window or fewer iterations",
                        t.steps, m.replan_every, m.max_iterations, t.substeps
                    ),
                ));
            }
        }
        for (name, a, b) in [("plant", self.plant.fields(), self.plant_scale.fields())] {
            for ((field, x), (_, y)) in a.iter().zip(b.iter()) {
                if x.is_some() && y.is_some() {
                    return Err(config(
                        &format!("execution.{name}_scale.{field}"),
                        &format!(
                            "execution.{name}.{field} is set too; give a value or a factor, not both"
                        ),
                    ));
                }
            }
        }
        for ((field, x), (_, y)) in self
            .damper
            .fields()
            .iter()
            .zip(self.damper_scale.fields().iter())
        {
            if x.is_some() && y.is_some() {
                return Err(config(
                    &format!("execution.damper_scale.{field}"),
                    &format!(
                        "execution.damper.{field} is set too; give a value or a factor, not both"
                    ),
                ));
            }
        }
        for (field, f) in self.plant_scale.fields() {
            if let Some(f) = f {
                check(
                    &format!("execution.plant_scale.{field}"),
                    f,
                    |v| v > 0.0,
                    "> 0 (a factor)",
                )?;
            }
        }
        for (field, f) in self.damper_scale.fields() {
            if let Some(f) = f {
                check(
                    &format!("execution.damper_scale.{field}"),
                    f,
                    |v| v > 0.0,
                    "> 0 (a factor)",
                )?;
            }
        }
        let section = if self.plant_scale.is_empty() {
            "execution.plant"
        } else {
            "execution.plant_scale"
        };
        if let Some(p) = self.plant_params(&setup.plant) {
            p.validate().map_err(|e| within(section, e))?;
            setup.damper.drivetrain.validate(&p, section)?;
        }
        let section = if self.damper_scale.is_empty() {
            "execution.damper"
        } else {
            "execution.damper_scale"
        };
        if let Some(c) = self.circuit(&setup.damper.circuit) {
            c.validate().map_err(|e| within(section, e))?;
            DamperSetup {
                circuit: c,
                ..setup.damper
            }
            .module()
            .map_err(|e| within(section, e))?;
        }
        let n_d = setup.execution_circuit().n_d;
        setup.execution_plant().validate().map_err(|e| {
            within(
                &format!("damper.drivetrain at the executed n_d = {n_d}: execution.plant"),
                e,
            )
        })?;
        let d = &self.disturbance;
        let duration = setup.duration();
        for (i, p) in d.pulses.iter().enumerate() {
            let f = |n: &str| format!("execution.disturbance.pulses[{i}].{n}");
            check(&f("start"), p.start, |v| v >= 0.0, ">= 0 s")?;
            check(&f("duration"), p.duration, |v| v > 0.0, "> 0 s")?;
            check(&f("torque"), p.torque, |_| true, "")?;
        }
        check_count(
            "execution.disturbance.random_pulses",
            d.random_pulses,
            0,
            MAX_RANDOM_PULSES,
        )?;
        for (name, r, ok, what) in [
            (
                "execution.disturbance.random_torque",
                d.random_torque,
                0.0,
                ">= 0 N·m",
            ),
            (
                "execution.disturbance.random_duration",
                d.random_duration,
                f64::MIN_POSITIVE,
                "> 0 s",
            ),
        ] {
            for v in r {
                check(name, v, |v| v >= ok, what)?;
            }
            if r[0] > r[1] {
                return Err(config(
                    name,
                    &format!("[{}, {}] must have lo <= hi", r[0], r[1]),
                ));
            }
        }
        if d.random_pulses > 0 {
            check(
                "execution.disturbance.random_duration",
                d.random_duration[1],
                |v| v <= duration,
                &format!("<= the movement's duration, {duration} s"),
            )?;
        }
        Ok(())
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

    /// `plant` (fields as measured, see [`Drivetrain`]) with the damper's drivetrain at
    /// `circuit`'s gear ratio: the parameters the dynamics use.
    pub fn effective_plant(&self, plant: &MaccepaParams, circuit: &MotorCircuit) -> MaccepaParams {
        self.damper.drivetrain.reflect(plant, circuit.n_d)
    }

    /// The parameters the planner's model uses: `[plant]` with the drivetrain at
    /// `[damper.circuit] n_d` (the packaged set-up: exactly `[plant]`).
    pub fn planning_plant(&self) -> MaccepaParams {
        self.effective_plant(&self.plant, &self.damper.circuit)
    }

    /// The parameters the movements run on: `[plant]` with the `[execution.plant]` and
    /// `plant_scale` changes, and the drivetrain at the executed damper's gear ratio.
    pub fn execution_plant(&self) -> MaccepaParams {
        let p = self
            .execution
            .plant_params(&self.plant)
            .unwrap_or(self.plant);
        self.effective_plant(&p, &self.execution_circuit())
    }

    /// The loss terms of the planner's model with the damper `circuit` (the storage
    /// threshold smoothed over `[losses.storage] width`).
    pub fn planning_losses(&self, circuit: &MotorCircuit) -> LossTerms {
        let c = circuit;
        LossTerms::new(&self.losses, c.k_t, c.r_m, c.r_l, c.n_d)
    }

    /// The loss terms with their exact laws (the plants the movements run on).
    pub fn exact_losses(&self, circuit: &MotorCircuit) -> LossTerms {
        let c = circuit;
        LossTerms::new(&self.losses.exact(), c.k_t, c.r_m, c.r_l, c.n_d)
    }

    /// The damper circuit of the plant the movements run on.
    pub fn execution_circuit(&self) -> MotorCircuit {
        self.execution
            .circuit(&self.damper.circuit)
            .unwrap_or(self.damper.circuit)
    }
}

impl Setup for ReachSetup {
    const NAME: &'static str = "reach";
    const DEFAULTS: &'static str = super::packaged::REACH;

    fn validate(&self) -> Result<()> {
        self.plant.validate().map_err(|e| within("plant", e))?;
        self.damper
            .circuit
            .validate()
            .map_err(|e| within("damper.circuit", e))?;
        self.damper.module().map_err(|e| within("damper", e))?;
        self.damper.drivetrain.validate(&self.plant, "plant")?;
        let n_d = self.damper.circuit.n_d;
        self.planning_plant().validate().map_err(|e| {
            within(
                &format!("damper.drivetrain at damper.circuit.n_d = {n_d}: plant"),
                e,
            )
        })?;
        let t = &self.task;
        check("task.dt", t.dt, |v| v > 0.0 && v <= 10.0, "in (0, 10] s")?;
        check_count("task.substeps", t.substeps, 1, MAX_SUBSTEPS)?;
        check_count("task.steps", t.steps, 1, MAX_STEPS)?;
        if t.steps.saturating_mul(t.substeps) > MAX_INTEGRATION_STEPS {
            return Err(config(
                "task.steps × task.substeps",
                &format!(
                    "{} integration steps per movement; at most {MAX_INTEGRATION_STEPS}",
                    t.steps * t.substeps
                ),
            ));
        }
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
        let extra = &self.starts.extra;
        if extra.len() > MAX_EXTRA_STARTS {
            return Err(config(
                "starts.extra",
                &format!("{} starts; at most {MAX_EXTRA_STARTS}", extra.len()),
            ));
        }
        for (k, start) in extra.iter().enumerate() {
            if let Some(j) = extra[..k].iter().position(|s| s == start) {
                return Err(config(
                    &format!("starts.extra[{k}]"),
                    &format!("[{}, {}] is starts.extra[{j}] again", start[0], start[1]),
                ));
            }
            for (v, i) in [(start[0], 1), (start[1], 2)] {
                check(
                    &format!("starts.extra[{k}]"),
                    v,
                    |v| (lo[i]..=hi[i]).contains(&v),
                    &format!("u{} in [{}, {}]", i + 1, lo[i], hi[i]),
                )?;
            }
        }
        let w = &self.weights;
        check_weights(w.running(), w.terminal)?;
        check(
            "weights.terminal_rest",
            w.terminal_rest,
            |v| v >= 0.0,
            ">= 0",
        )?;
        check("weights.u3_ref", w.u3_ref, |_| true, "")?;
        for (name, v) in [
            ("weights.w_rege", w.w_rege),
            ("weights.w_pos", w.w_pos),
            ("weights.w_el", w.w_el),
        ] {
            check(
                name,
                v,
                |v| v >= 0.0,
                ">= 0 (a reward or a cost of energy; a negative weight would invert it)",
            )?;
        }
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
        // A band as wide as the smallest step lets a link that never moves "arrive".
        let (limit, why) = if g.s_min > 0.0 {
            (
                g.s_min,
                format!("targets.s_min = {} rad (the smallest step)", g.s_min),
            )
        } else {
            let half = 0.5 * (g.hi - g.lo);
            (
                half,
                format!("{half} rad (half the target range; targets.s_min = 0)"),
            )
        };
        check(
            "metrics.band_abs",
            self.metrics.band_abs,
            |v| v < limit,
            &format!("below {why}: a wider band lets a link that does not move arrive"),
        )?;
        self.losses.validate().map_err(|e| within("losses", e))?;
        if let Some(c) = &self.losses.coulomb {
            // Near rest tanh(q̇/v_c) acts as a damping τ_c/v_c: RK4 is stable only while the
            // step times its rate stays below 2.78; 2 keeps a margin.
            let tau = c.link + self.damper.circuit.n_d * c.rotor;
            let h = t.dt / t.substeps as f64;
            let rate = tau / (c.speed * self.planning_plant().inertia);
            if h * rate > 2.0 {
                return Err(config(
                    "losses.coulomb.speed",
                    &format!(
                        "= {} rad/s makes the friction near rest a damping τ_c/v_c that the \
                         integrator cannot follow (step × rate = {:.3} > 2; RK4 is unstable \
                         above 2.78): use speed >= {:.3e} rad/s or more task.substeps",
                        c.speed,
                        h * rate,
                        tau * h / (2.0 * self.planning_plant().inertia)
                    ),
                ));
            }
        }
        if w.w_el != 0.0 && self.losses.servo.is_none() {
            return Err(config(
                "weights.w_el",
                &format!(
                    "= {} prices the servos' electrical energy, which needs [losses.servo]",
                    w.w_el
                ),
            ));
        }
        self.solver.validate()?;
        self.execution.validate(self)?;
        // Last: the physics needs every field in range.
        super::feasible::reach_link_moves(self)
    }
}
