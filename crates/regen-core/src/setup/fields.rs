//! The field dictionary: every field of every set-up with its unit, range and meaning
//! (`regendamp show --units`, the axis labels of sweep figures). A test checks that it
//! names every leaf of each packaged set-up and nothing else; the ranges are those the
//! set-ups' `validate` enforces, in words.

/// One field: its dotted path (a trailing `.*` stands for every field of an optional
/// section), unit ("1" dimensionless, "—" a label or a choice), range, meaning and, for a
/// property of the hardware, its plausible range ([`Plausible`], `regendamp`'s warnings).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldDoc {
    pub path: &'static str,
    pub unit: &'static str,
    pub range: &'static str,
    pub meaning: &'static str,
    pub plausible: Plausible,
}

/// The values a real part of this class of actuator has (docs/plausibility.md). A value
/// inside the valid range but outside this one is accepted with a warning: it is most
/// often a unit slip (k_t typed in mN·m/A, a rotor in g·cm²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Plausible {
    /// No plausible range: a setting of the experiment or of the software ([`SETTINGS`]).
    None,
    /// `lo..=hi` in the field's unit, or exactly 0 where `zero` (the part left out of the
    /// model, as `rotor_inertia = 0` does), with the `source` of the range.
    Range {
        lo: f64,
        hi: f64,
        zero: bool,
        source: &'static str,
    },
    /// A `.*` pattern whose fields take the range of the same-named field of this section
    /// (`execution.plant.inertia` that of `plant.inertia`).
    Like(&'static str),
}

/// Sections and fields that set up the experiment or the software (commands, weights,
/// the solver, the targets, the measurement) rather than describe the hardware: they have
/// no plausible range. Every other field must have one (tested), so a new field of a
/// hardware section, or a new section, gets its range next to its doc.
pub const SETTINGS: &[&str] = &[
    "task.",
    "bounds.",
    "fixed.",
    "starts.",
    "weights.",
    "targets.",
    "metrics.",
    "solver.",
    "initial.",
    "critical.",
    "sweep.",
    "execution.mode",
    "execution.seed",
    "execution.noise_",
    "execution.delay",
    "execution.mpc.",
    "execution.disturbance.",
    "damper.scheme",
    "damper.u_r",
    "losses.servo.regenerative",
    "losses.coulomb.speed",
    "losses.storage.width",
    "rig.u_r",
    "rig.settle_time",
    "rig.average_time",
    "rig.noise_",
];

/// Whether `path` is a setting ([`SETTINGS`]), not a property of the hardware.
pub fn is_setting(path: &str) -> bool {
    SETTINGS.iter().any(|s| path.starts_with(s))
}

impl FieldDoc {
    /// The field's plausible range, `lo..=hi` in its unit, from `source`.
    const fn typical(self, lo: f64, hi: f64, source: &'static str) -> Self {
        FieldDoc {
            plausible: Plausible::Range {
                lo,
                hi,
                zero: false,
                source,
            },
            ..self
        }
    }

    /// The same, with 0 also plausible (the part left out of the model).
    const fn typical_or_zero(self, lo: f64, hi: f64, source: &'static str) -> Self {
        FieldDoc {
            plausible: Plausible::Range {
                lo,
                hi,
                zero: true,
                source,
            },
            ..self
        }
    }

    /// A pattern's fields take the range of the same-named field of `section`.
    const fn typical_as(self, section: &'static str) -> Self {
        FieldDoc {
            plausible: Plausible::Like(section),
            ..self
        }
    }
}

// The sources of the plausible ranges (docs/plausibility.md gives each range with its source).
/// Small brushed DC motors with gearheads, as regenerative dampers use.
const DC_MOTOR: &str = "small brushed DC motors' catalogues, 6–40 mm: from a Pololu micro metal gearmotor (k_t ≈ 1.7 mN·m/A and R ≈ 16 Ω from its 12 V stall figures) through the paper's Maxon A-max 22 (21.2 mN·m/A, 21.2 Ω, rotor ≈ 4 g·cm²) to a 40 mm Maxon RE (tens of mN·m/A, a few tenths of an ohm, rotor ≈ 130 g·cm²); 6 mm motors' rotors ≈ 0.01 g·cm²; rotor friction from no-load current × k_t / no-load speed";
/// The store or load resistor of the damping circuit.
const LOAD: &str = "load and store resistors of damping circuits: a power resistor or a supercapacitor's charger, 0.5 Ω to 1 kΩ";
/// Gearheads of those motors.
const GEARHEAD: &str = "gearheads of those motors: Pololu micro metal gearboxes 5:1 to 1000:1, Maxon GP and Faulhaber planetary heads from about 4:1 to several hundred to one; output-side inertia and friction of couplings and gears";
/// MACCEPA-class joints built on hobby or Dynamixel-class servos.
const JOINT: &str = "bench-top MACCEPA-class joints on hobby or Dynamixel-class servos (levers of centimetres, links of 0.1–2 kg at 5–50 cm)";
/// Extension springs of such joints.
const SPRING: &str = "extension springs of such joints (catalogue springs, 10 N/m to 10 kN/m)";
/// Servo speed and torque.
const SERVO: &str = "hobby and Dynamixel-class servos: 60° in 0.05–0.5 s, stall torque 0.2–10 N·m";
/// The ideal VIA of the pendulum study.
const IDEAL_VIA: &str =
    "an ideal VIA at human-arm scale (the pendulum study's 1 kg at 1 m, within a decade or two)";
/// The circuit test's bench.
const BENCH: &str = "a bench circuit test: lab supplies, MOSFET H-bridges, microcontroller PWM";
/// Model errors of robustness studies.
/// The motors and gear trains inside such servos.
const SERVO_MOTOR: &str = "the small DC motors and spur gear trains inside hobby and Dynamixel-class servos: k ≈ 3–30 mN·m/A, windings of 1–20 Ω, 100:1 to 500:1 at an efficiency of 0.5–0.8";
/// The store of a regenerative damper and its rectifier.
const STORAGE: &str = "the store of a regenerative damper: a supercapacitor or one to a few Li-ion cells (0.5–50 V) charged through a diode bridge (Schottky 0.2–0.5 V, silicon 0.6–1 V per diode) or a charger IC (0.5–1 efficient)";
const MODEL_ERROR: &str =
    "model errors of a robustness study: within a factor of 5 of the nominal value";

const fn f(
    path: &'static str,
    unit: &'static str,
    range: &'static str,
    meaning: &'static str,
) -> FieldDoc {
    FieldDoc {
        path,
        unit,
        range,
        meaning,
        plausible: Plausible::None,
    }
}

/// The planner's settings, shared by the reaching and pendulum set-ups.
#[rustfmt::skip]
pub const SOLVER: &[FieldDoc] = &[
    f("solver.smoothing", "1", "1–64 widths ≥ 0, ending at 0", "widths of the smoothing homotopy across the damper's kink, solved in turn (0 = exact)"),
    f("solver.ilqr.max_iterations", "1", "[1, 100000]", "forward passes (accepted or not) before the solve gives up"),
    f("solver.ilqr.tol_cost_rel", "1", "≥ 0", "converged when an accepted step lowers the cost by less than this, relative"),
    f("solver.ilqr.tol_grad", "1", "≥ 0", "converged when the projected gradient's inf-norm is below this"),
    f("solver.ilqr.mu_init", "1", "[0, mu_max]", "initial Levenberg–Marquardt regularisation of Q_uu"),
    f("solver.ilqr.mu_min", "1", "> 0", "below this a decrease sets the regularisation to 0"),
    f("solver.ilqr.mu_max", "1", "> mu_min", "the solve gives up once the regularisation exceeds this"),
    f("solver.ilqr.mu_factor", "1", "> 1", "base factor of the adaptive regularisation schedule"),
    f("solver.ilqr.line_search_steps", "1", "1–64 steps in (0, 1]", "step sizes the line search tries, in order"),
    f("solver.ilqr.min_reduction_ratio", "1", "[0, 1)", "a step is accepted when actual / expected reduction exceeds this"),
    f("solver.ilqr.second_order", "—", "off | tail | always | newton", "when the backward pass adds the dynamics' second-order terms (off: Gauss–Newton only; newton: every pass, Gauss–Newton where they make it indefinite)"),
    f("solver.ilqr.second_order_below", "1", "≥ 0", "with \"tail\": second-order passes once an accepted full step lowers the cost by less than this, relative"),
    f("solver.ilqr.step_qp", "—", "horizon | stage", "the bound-constrained step: one box QP over the whole horizon, or one per time step"),
    f("solver.ilqr.box_qp.max_iterations", "1", "[1, 10000]", "projected-Newton iterations of one box QP"),
    f("solver.ilqr.box_qp.min_grad", "1", "≥ 0", "the box QP stops when its free-subspace gradient norm falls below this"),
    f("solver.ilqr.box_qp.min_rel_improve", "1", "≥ 0", "the box QP stops when an iteration improves its objective by less than this, relative"),
    f("solver.ilqr.box_qp.step_dec", "1", "(0, 1)", "Armijo backtracking factor of the box QP"),
    f("solver.ilqr.box_qp.min_step", "1", "> 0", "the box QP gives up backtracking below this step"),
    f("solver.ilqr.box_qp.armijo", "1", "(0, 1)", "Armijo sufficient-decrease parameter of the box QP"),
];

#[rustfmt::skip]
const SETTLING: &[FieldDoc] = &[
    f("metrics.settle_velocity", "1", "(0, 1)", "settling band of |q̇|, relative to the movement's max |q̇| (ε1)",),
    f("metrics.settle_acceleration", "1", "(0, 1)", "settling band of |q̈|, relative to the movement's max |q̈| (ε2)",),
];

/// The consecutive-reaching set-up (`experiments/reach.toml`).
#[rustfmt::skip]
pub const REACH: &[FieldDoc] = &[
    f("plant.b_lever", "m", "> 0, ≠ C", "lever length B").typical(0.005, 0.3, JOINT),
    f("plant.c_lever", "m", "> 0, ≠ B", "distance from the joint to the spring's fixed point C",).typical(0.01, 0.5, JOINT),
    f("plant.r_drum", "m", "> 0", "radius r of the pretension drum",).typical(0.002, 0.05, JOINT),
    f("plant.kappa", "N/m", "> 0", "linear spring constant κ").typical(10.0, 1e4, SPRING),
    f("plant.inertia", "kg·m²", "> 0", "inertia m at the joint: the paper's \"link inertia\", read as the total measured with the damper at plant_includes_rotor_at (an assumption; 0 reads it as the link's alone)",).typical(1e-5, 0.5, JOINT),
    f("plant.friction", "N·m·s/rad", "≥ 0", "joint viscous friction b",).typical_or_zero(1e-5, 0.5, JOINT),
    f("plant.beta", "1/s", "> 0", "servo bandwidth β (critically damped second-order servos)",).typical(2.0, 200.0, SERVO),
    f("plant.tau_ext", "N·m", "finite", "constant external torque on the joint",).typical(-10.0, 10.0, SERVO),
    f("damper.scheme", "—", "hybrid | dynamic | regenerative", "the damping module's switching scheme",),
    f("damper.u_r", "1", "(0, 1) or \"linear\"", "hybrid switch-over command (\"linear\": d2_bar/d3_bar, a linear d(u))",),
    f("damper.circuit.k_t", "N·m/A", "> 0", "torque (= back-EMF) constant of the damper motor",).typical(1e-3, 0.1, DC_MOTOR),
    f("damper.circuit.r_m", "Ω", "> 0", "terminal resistance of the damper motor",).typical(0.1, 200.0, DC_MOTOR),
    f("damper.circuit.r_l", "Ω", "> 0", "resistance standing in for the store",).typical(0.5, 1000.0, LOAD),
    f("damper.circuit.n_d", "1", "> 0", "gear ratio between the joint and the damper motor",).typical(1.0, 1000.0, GEARHEAD),
    f("damper.drivetrain.rotor_inertia", "kg·m²", "≥ 0", "damper rotor inertia J_r at the motor shaft; the joint sees n_d² J_r",).typical_or_zero(1e-9, 3e-5, DC_MOTOR),
    f("damper.drivetrain.rotor_friction", "N·m·s/rad", "≥ 0", "damper rotor-side viscous friction b_r; the joint sees n_d² b_r (dissipated, not regenerated)",).typical_or_zero(1e-9, 1e-5, DC_MOTOR),
    f("damper.drivetrain.plant_includes_rotor_at", "1", "≥ 0", "gear ratio at which [plant] inertia and friction were measured with the rotor (0: link only)",).typical_or_zero(1.0, 1000.0, GEARHEAD),
    f("task.dt", "s", "(0, 10]", "control interval (zero-order hold)",),
    f("task.substeps", "1", "[1, 1000]", "RK4 steps per control interval",),
    f("task.steps", "1", "[1, 100000]", "control intervals per movement",),
    f("task.x0", "rad, rad/s", "finite", "start state (q, q̇, θ1, θ2, θ̇1, θ̇2) of every trial",),
    f("bounds.u1", "rad", "[lo, hi], lo ≤ hi", "bounds of the equilibrium command u1",),
    f("bounds.u2", "rad", "[lo, hi], lo ≤ hi", "bounds of the pretension command u2",),
    f("bounds.u3", "1", "[lo, hi] ⊂ [0, 1]", "bounds of the damping command u3 (a duty cycle)",),
    f("fixed.u2", "rad", "within bounds.u2", "pretension command of the fixed-stiffness conditions",),
    f("fixed.u3", "1", "within bounds.u3", "damping command of the fixed-damping conditions",),
    f("starts.extra", "rad, 1", "≤ 16 pairs (u2, u3) within the bounds, none twice", "further constant starts of every cold-started plan, after the fixed-impedance strategy; the lowest cost wins",),
    f("weights.w1", "1/(rad²·s)", "≥ 0", "weight of the tracking error (q − q*)²",),
    f("weights.w2", "1/(N²·s)", "≥ 0", "weight of the squared spring force F_s² (the paper's consumption proxy)",),
    f("weights.w3", "1/s", "≥ 0", "weight of (u3 − u3_ref)² (the paper's regeneration proxy)",),
    f("weights.w4", "1/s", "≥ 0", "weight of the regulariser uᵀu"),
    f("weights.u3_ref", "1", "finite", "damping command the w3 term pulls towards (the peak of regeneration)",),
    f("weights.terminal", "1/rad²", "≥ 0", "weight of the terminal term (q_N − q*)²",),
    f("weights.terminal_rest", "s²/rad²", "≥ 0", "weight of the terminal rest term q̇_N² + θ̇1_N² + θ̇2_N² (end at rest)",),
    f("weights.w_rege", "1/J", "≥ 0", "weight of the regeneration reward −P_rege (the model's predicted regenerated power)",),
    f("weights.w_pos", "1/J", "≥ 0", "weight of the servos' positive power max(P_in1, 0) + max(P_in2, 0)",),
    f("weights.w_el", "1/J", "≥ 0; > 0 needs [losses.servo]", "weight of the servos' electrical supply power Σ P_el,i (copper and gear losses included; MODEL.md §9); absent: 0",),
    f("metrics.band_rel", "1", "[0, 1)", "arrival band relative to the step |q* − q_0|",),
    f("metrics.band_abs", "rad", "(0, targets.s_min) (or half the target range when s_min = 0)", "the arrival band's floor",),
    f("targets.trials", "1", "[1, 100000], trials × per_trial ≤ 100000", "trials per condition",),
    f("targets.per_trial", "1", "[1, 100000]", "targets (movements) per trial",),
    f("targets.lo", "rad", "≥ bounds.u1[0]", "lower end of the targets' range",),
    f("targets.hi", "rad", "(lo, bounds.u1[1]]", "upper end of the targets' range",),
    f("targets.s_min", "rad", "≥ 0, reachable in the range", "least step between consecutive targets",),
    f("targets.seed", "1", "≥ 0", "seed of the targets (one stream per trial)",),
    f("execution.mode", "—", "open | gains | mpc", "how plans are executed: open loop, tracking the iLQR gains, or MPC",),
    f("execution.seed", "1", "≥ 0", "seed of the measurement noise and random pulses",),
    f("execution.noise_q", "rad", "≥ 0", "standard deviation of the noise on the measured q",),
    f("execution.noise_qdot", "rad/s", "≥ 0", "standard deviation of the noise on the measured q̇",),
    f("execution.delay", "—", "true | false", "the controller sees the measurement one step late",),
    f("execution.mpc.replan_every", "1", "[1, 100000]", "re-plan every this many control steps",),
    f("execution.mpc.horizon_steps", "1", "[0, 100000]", "steps of a receding window (0: the rest of the movement); with mpc, ⌈task.steps / replan_every⌉ × window × max_iterations × task.substeps ≤ 1e8 integration steps of re-planning per movement",),
    f("execution.mpc.max_iterations", "1", "[1, 100000]", "iLQR iterations per warm-started re-plan",),
    f("execution.mpc.warm_start", "—", "controls | policy", "a re-plan starts from the latest solution's controls open loop, or its feedback law u* + K (x̂ − x*) from the measured state",),
    f("execution.disturbance.pulses", "s, s, N·m", "start ≥ 0, duration > 0", "torque pulses {start, duration, torque} in every movement",),
    f("execution.disturbance.random_pulses", "1", "[0, 1000]", "further seeded pulses per movement",),
    f("execution.disturbance.random_torque", "N·m", "[lo, hi], lo ≥ 0", "range of the random pulses' |torque|",),
    f("execution.disturbance.random_duration", "s", "[lo, hi] ⊂ (0, duration]", "range of the random pulses' duration",),
    f("execution.plant.*", "as [plant]", "as [plant]", "a [plant] field of the executed plant (model error)",).typical_as("plant"),
    f("execution.plant_scale.*", "1", "> 0", "a factor on a [plant] field of the executed plant",).typical(0.2, 5.0, MODEL_ERROR),
    f("execution.damper.*", "as [damper.circuit]", "as [damper.circuit]", "a [damper.circuit] field of the executed plant",).typical_as("damper.circuit"),
    f("execution.damper_scale.*", "1", "> 0", "a factor on a [damper.circuit] field of the executed plant",).typical(0.2, 5.0, MODEL_ERROR),
    // The hardware's optional losses (MODEL.md §9): an absent section is off. Defaults are
    // none; the rig's values, with their sources, are experiments/losses/rig.toml.
    f("losses.servo.k_s", "N·m/A", "> 0", "servo motor torque (= back-EMF) constant",).typical(1e-3, 0.1, SERVO_MOTOR),
    f("losses.servo.r_s", "Ω", "≥ 0", "servo motor winding resistance",).typical(0.3, 50.0, SERVO_MOTOR),
    f("losses.servo.n_s", "1", "> 0", "servo gear ratio, motor turns per output turn",).typical(20.0, 2000.0, SERVO_MOTOR),
    f("losses.servo.eta_s", "1", "(0, 1]", "servo gearhead efficiency η_s",).typical(0.3, 0.95, SERVO_MOTOR),
    f("losses.servo.regenerative", "—", "true | false", "whether the servo's driver returns a negative electrical power to the supply (a hobby servo's does not: its supply sees max(P_el, 0))",),
    f("losses.gear_efficiency", "1", "(0, 1]", "damper gearbox efficiency η_g: the link sees d/η_g, the gearbox dissipates (1 − η_g)·P_damper",).typical(0.4, 0.98, GEARHEAD),
    f("losses.coulomb.link", "N·m", "≥ 0", "the link's Coulomb friction torque τ_c·tanh(q̇/v_c)",).typical_or_zero(1e-4, 0.5, JOINT),
    f("losses.coulomb.rotor", "N·m", "≥ 0", "the damper rotor's Coulomb friction at the motor shaft (the joint sees n_d times it)",).typical_or_zero(1e-5, 0.02, DC_MOTOR),
    f("losses.coulomb.speed", "rad/s", "> 0", "smoothing speed v_c of tanh(q̇/v_c), at the joint",),
    f("losses.storage.voltage", "V", "≥ 0", "storage voltage V_s: the regenerative branch conducts only while n_d k_t |q̇| > V_s + 2 V_D",).typical_or_zero(0.5, 50.0, STORAGE),
    f("losses.storage.diode_drop", "V", "≥ 0", "forward drop V_D of one rectifier diode (two conduct)",).typical_or_zero(0.1, 1.2, STORAGE),
    f("losses.storage.efficiency", "1", "(0, 1]", "charging efficiency η_c: the share of V_s·|I| that is stored",).typical(0.5, 1.0, STORAGE),
    f("losses.storage.width", "V", "≥ 0", "width of the threshold's smoothing in the planner's model (0: exact); the plants the movements run on use the exact law",),
];

/// The pendulum study's set-up (`experiments/pendulum.toml`).
#[rustfmt::skip]
pub const PENDULUM: &[FieldDoc] = &[
    f("plant.m", "kg", "> 0", "pendulum mass").typical(0.01, 20.0, IDEAL_VIA),
    f("plant.l", "m", "> 0", "pendulum length").typical(0.02, 2.0, IDEAL_VIA),
    f("plant.b", "N·m·s/rad", "≥ 0", "viscous friction").typical_or_zero(1e-5, 10.0, IDEAL_VIA),
    f("plant.k_max", "N·m/rad", "> 0", "maximum stiffness, k(u2) = k_max·u2",).typical(0.1, 2000.0, IDEAL_VIA),
    f("damper.d2_bar", "N·m·s/rad", "> 0", "maximum damping of regenerative braking",).typical(1e-3, 500.0, IDEAL_VIA),
    f("damper.d3_bar", "N·m·s/rad", "≥ d2_bar", "maximum damping of the hybrid scheme",).typical(1e-3, 1000.0, IDEAL_VIA),
    f("damper.alpha", "1", "[0, 1]", "share of the generated power that reaches the store",).typical(0.05, 1.0, IDEAL_VIA),
    f("damper.u_r", "1", "(0, 1) or \"linear\"", "hybrid switch-over command",),
    f("task.q0", "rad", "finite", "start angle (at rest)"),
    f("task.target", "rad", "finite", "target q*"),
    f("task.u1", "rad", "within ±π/2", "equilibrium command, fixed",),
    f("task.tf", "s", "(0, 1000]", "horizon"),
    f("task.dt", "s", "> 0", "control interval (zero-order hold)"),
    f("task.substeps", "1", "[1, 1000]", "RK4 steps per control interval",),
    f("weights.w1", "1/(rad²·s)", "≥ 0", "weight of (q − q*)²"),
    f("weights.w2", "1/(rad²·s)", "≥ 0", "weight of (u1 − q*)²"),
    f("weights.w3", "1/s", "≥ 0", "weight of u2² (lower stiffness)",),
    f("weights.w4", "1/W", "≥ 0", "weight of the regeneration reward −P_rege",),
    f("weights.terminal", "1/rad²", "≥ 0", "weight of the terminal term (q_N − q*)²",),
    f("bounds.u2", "1", "[lo, hi] ⊂ [0, 1]", "bounds of the stiffness command",),
    f("bounds.u3", "1", "[lo, hi] ⊂ [0, 1]", "bounds of the damping command",),
    f("initial.u2", "1", "within bounds.u2", "the planner's starting stiffness command",),
    f("initial.u3", "1", "1–16 values within bounds.u3", "the starting damping commands, one solve each (the best is kept)",),
    f("critical.stiffness", "N·m/rad", "(0, k_max]", "stiffness of the critically damped case",),
    f("critical.damping", "N·m·s/rad", "(0, d2_bar + α·d3_bar]", "damping of the critically damped case",),
    f("sweep.w4", "1/W", "≥ 0, non-empty", "w4 values of the η sweep",),
    f("sweep.tf", "s", "> 0, non-empty", "horizons of the η sweep"),
];

/// The circuit test's set-up (`experiments/circuit_test.toml`).
#[rustfmt::skip]
pub const CIRCUIT: &[FieldDoc] = &[
    f("rig.v_bb", "V", "[1e-3, 1e3]", "driver supply voltage").typical(3.0, 60.0, BENCH),
    f("rig.u_r", "1", "(0, 1) or \"linear\"", "hybrid switch-over command",),
    f("rig.pwm_hz", "Hz", "[1, 1e6]", "PWM frequency of the switches",).typical(50.0, 1e5, BENCH),
    f("rig.inductance", "H", "[1e-9, 10]", "terminal inductance of each motor (assumed)",).typical(1e-5, 0.02, DC_MOTOR),
    f("rig.rotor_inertia", "kg·m²", "[1e-12, 1]", "rotor inertia of each motor, motor side (assumed)",).typical(1e-9, 3e-5, DC_MOTOR),
    f("rig.gear_inertia", "kg·m²", "≥ 0", "extra inertia at the output shaft (gears, coupling)",).typical_or_zero(1e-9, 1e-3, GEARHEAD),
    f("rig.friction", "N·m·s/rad", "≥ 0", "viscous friction at the output shaft (assumed)",).typical_or_zero(1e-7, 0.1, GEARHEAD),
    f("rig.diode_drop", "V", "≥ 0", "forward drop of a MOSFET body diode",).typical_or_zero(0.2, 2.0, BENCH),
    f("rig.blocking_voltage", "V", "≥ 0", "the clamp an interrupted inductive current works against (0: the plain body-diode path)",).typical_or_zero(5.0, 500.0, BENCH),
    f("rig.settle_time", "s", "[0, 100]", "time let pass before reading, per command",),
    f("rig.average_time", "s", "[1e-6, 100]", "one multimeter reading window",),
    f("rig.noise_rel", "1", "[0, 1]", "relative reading noise σ/|I|"),
    f("rig.noise_abs", "A", "[0, 1]", "absolute reading noise"),
    f("rig.motor.k_t", "N·m/A", "> 0", "torque constant of both motors",).typical(1e-3, 0.1, DC_MOTOR),
    f("rig.motor.r_m", "Ω", "> 0", "terminal resistance of both motors",).typical(0.1, 200.0, DC_MOTOR),
    f("rig.motor.r_l", "Ω", "> 0", "load resistor standing in for the store",).typical(0.5, 1000.0, LOAD),
    f("rig.motor.n_d", "1", "> 0", "gearhead ratio of both motors").typical(1.0, 1000.0, GEARHEAD),
    f("sweep.u", "1", "values in [0, 1], non-empty", "damping commands to test",),
    f("sweep.reps", "1", "[1, 10000]", "repetitions (readings) per command",),
    f("sweep.seed", "1", "≥ 0", "seed of the reading noise"),
];

/// Every field of the set-up named `name` (`reach`, `pendulum`, `circuit-test`).
pub fn docs(name: &str) -> Vec<FieldDoc> {
    let own: &[&[FieldDoc]] = match name {
        "reach" => &[REACH, SETTLING, SOLVER],
        "pendulum" => &[PENDULUM, SETTLING, SOLVER],
        "circuit-test" => &[CIRCUIT],
        _ => &[],
    };
    own.iter().flat_map(|d| d.iter().copied()).collect()
}

/// The doc of the field at `path`, if the dictionary has one.
pub fn doc(name: &str, path: &str) -> Option<FieldDoc> {
    docs(name).into_iter().find(|d| {
        d.path == path
            || d.path
                .strip_suffix(".*")
                .is_some_and(|p| path.starts_with(p) && path[p.len()..].starts_with('.'))
    })
}

/// Whether the dictionary documents fields below `path`: a section, an optional one
/// (`execution.plant`, documented by its `.*` pattern) included.
pub fn is_section(name: &str, path: &str) -> bool {
    let prefix = format!("{path}.");
    docs(name).iter().any(|d| d.path.starts_with(&prefix))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::setup::{CircuitSetup, PendulumSetup, ReachSetup, Setup, to_table};
    use toml::Value;

    fn leaves(prefix: &str, v: &Value, out: &mut Vec<String>) {
        match v {
            Value::Table(t) if !t.is_empty() => {
                for (k, x) in t {
                    let p = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    leaves(&p, x, out);
                }
            }
            _ => out.push(prefix.to_string()),
        }
    }

    /// The packaged set-up and the packaged partial files of its kind laid over it (the
    /// optional sections they set are then checked as the packaged set-up's fields are).
    fn covered<S: Setup>(partials: &[&str]) {
        let mut paths = Vec::new();
        leaves("", &Value::Table(to_table(&S::packaged())), &mut paths);
        for name in partials {
            let text = crate::setup::packaged::file(name).unwrap();
            let s: S = crate::setup::from_toml_str(text, name).unwrap();
            leaves("", &Value::Table(to_table(&s)), &mut paths);
        }
        paths.sort();
        paths.dedup();
        let docs = docs(S::NAME);
        for p in &paths {
            let n = docs
                .iter()
                .filter(|d| {
                    d.path == p || d.path.strip_suffix(".*").is_some_and(|s| p.starts_with(s))
                })
                .count();
            assert_eq!(n, 1, "{} field {p} has {n} docs", S::NAME);
        }
        for d in &docs {
            let used = paths.iter().any(|p| {
                d.path == p || d.path.strip_suffix(".*").is_some_and(|s| p.starts_with(s))
            });
            // Optional sections (unset in the packaged set-up) are documented by pattern.
            assert!(
                used || d.path.ends_with(".*"),
                "{}: {} names no field",
                S::NAME,
                d.path
            );
            assert!(!d.unit.is_empty() && !d.range.is_empty() && !d.meaning.is_empty());
        }
    }

    /// Every property of the hardware has a plausible range and no setting has one: a
    /// new field fails here until its doc names its range (or [`SETTINGS`] lists it).
    #[test]
    fn every_physical_field_has_a_plausible_range() {
        for name in ["reach", "pendulum", "circuit-test"] {
            for d in docs(name) {
                match d.plausible {
                    Plausible::None => assert!(
                        is_setting(d.path),
                        "{name}: {} has no plausible range (add .typical(lo, hi, SOURCE) to its doc, \
                         or list it in SETTINGS if it is not a property of the hardware)",
                        d.path
                    ),
                    Plausible::Range { lo, hi, .. } => {
                        assert!(!is_setting(d.path), "{name}: {} is a setting", d.path);
                        assert!(lo.is_finite() && hi.is_finite() && lo < hi, "{}", d.path);
                    }
                    Plausible::Like(section) => {
                        // Every field the pattern stands for has a range of its own.
                        let mirrored: Vec<_> = docs(name)
                            .into_iter()
                            .filter(|m| m.path.starts_with(&format!("{section}.")))
                            .collect();
                        assert!(!mirrored.is_empty(), "{}", d.path);
                        for m in mirrored {
                            assert!(
                                matches!(m.plausible, Plausible::Range { .. })
                                    || is_setting(m.path),
                                "{}",
                                m.path
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn every_field_of_every_set_up_is_documented_once() {
        let reach_partials: Vec<&str> = crate::setup::packaged::FILES
            .iter()
            .map(|(n, _)| *n)
            .filter(|n| n.starts_with("variants/") || n.starts_with("losses/"))
            .collect();
        assert!(reach_partials.contains(&"losses/rig"));
        covered::<ReachSetup>(&reach_partials);
        covered::<PendulumSetup>(&[]);
        covered::<CircuitSetup>(&[]);
        assert_eq!(doc("reach", "plant.inertia").unwrap().unit, "kg·m²");
        assert_eq!(
            doc("reach", "execution.plant.inertia").unwrap().path,
            "execution.plant.*"
        );
        assert!(doc("reach", "execution.plantx").is_none());
        assert!(docs("nope").is_empty());
    }
}
