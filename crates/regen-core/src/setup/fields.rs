//! The field dictionary: every field of every set-up with its unit, range and meaning
//! (`regendamp show --units`, the axis labels of sweep figures). A test checks that it
//! names every leaf of each packaged set-up and nothing else; the ranges are those the
//! set-ups' `validate` enforces, in words.

/// One field: its dotted path (a trailing `.*` stands for every field of an optional
/// section), unit ("1" dimensionless, "—" a label or a choice), range and meaning.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldDoc {
    pub path: &'static str,
    pub unit: &'static str,
    pub range: &'static str,
    pub meaning: &'static str,
}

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
    f("plant.b_lever", "m", "> 0, ≠ C", "lever length B"),
    f("plant.c_lever", "m", "> 0, ≠ B", "distance from the joint to the spring's fixed point C",),
    f("plant.r_drum", "m", "> 0", "radius r of the pretension drum",),
    f("plant.kappa", "N/m", "> 0", "linear spring constant κ"),
    f("plant.inertia", "kg·m²", "> 0", "inertia m at the joint: the paper's \"link inertia\", read as the total measured with the damper at plant_includes_rotor_at (an assumption; 0 reads it as the link's alone)",),
    f("plant.friction", "N·m·s/rad", "≥ 0", "joint viscous friction b",),
    f("plant.beta", "1/s", "> 0", "servo bandwidth β (critically damped second-order servos)",),
    f("plant.tau_ext", "N·m", "finite", "constant external torque on the joint",),
    f("damper.scheme", "—", "hybrid | dynamic | regenerative", "the damping module's switching scheme",),
    f("damper.u_r", "1", "(0, 1) or \"linear\"", "hybrid switch-over command (\"linear\": d2_bar/d3_bar, a linear d(u))",),
    f("damper.circuit.k_t", "N·m/A", "> 0", "torque (= back-EMF) constant of the damper motor",),
    f("damper.circuit.r_m", "Ω", "> 0", "terminal resistance of the damper motor",),
    f("damper.circuit.r_l", "Ω", "> 0", "resistance standing in for the store",),
    f("damper.circuit.n_d", "1", "> 0", "gear ratio between the joint and the damper motor",),
    f("damper.drivetrain.rotor_inertia", "kg·m²", "≥ 0", "damper rotor inertia J_r at the motor shaft; the joint sees n_d² J_r",),
    f("damper.drivetrain.rotor_friction", "N·m·s/rad", "≥ 0", "damper rotor-side viscous friction b_r; the joint sees n_d² b_r (dissipated, not regenerated)",),
    f("damper.drivetrain.plant_includes_rotor_at", "1", "≥ 0", "gear ratio at which [plant] inertia and friction were measured with the rotor (0: link only)",),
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
    f("execution.plant.*", "as [plant]", "as [plant]", "a [plant] field of the executed plant (model error)",),
    f("execution.plant_scale.*", "1", "> 0", "a factor on a [plant] field of the executed plant",),
    f("execution.damper.*", "as [damper.circuit]", "as [damper.circuit]", "a [damper.circuit] field of the executed plant",),
    f("execution.damper_scale.*", "1", "> 0", "a factor on a [damper.circuit] field of the executed plant",),
    // The hardware's optional losses (MODEL.md §9): an absent section is off. Defaults are
    // none; the rig's values, with their sources, are experiments/losses/rig.toml.
    f("losses.servo.k_s", "N·m/A", "> 0 (hobby-servo motors: 0.003–0.03)", "servo motor torque (= back-EMF) constant",),
    f("losses.servo.r_s", "Ω", "≥ 0 (1–20)", "servo motor winding resistance",),
    f("losses.servo.n_s", "1", "> 0 (100–500)", "servo gear ratio, motor turns per output turn",),
    f("losses.servo.eta_s", "1", "(0, 1] (spur gearheads: 0.5–0.8)", "servo gearhead efficiency η_s",),
    f("losses.servo.regenerative", "—", "true | false", "whether the servo's driver returns a negative electrical power to the supply (a hobby servo's does not: its supply sees max(P_el, 0))",),
    f("losses.gear_efficiency", "1", "(0, 1] (planetary gearheads: 0.6–0.9)", "damper gearbox efficiency η_g: the link sees d/η_g, the gearbox dissipates (1 − η_g)·P_damper",),
    f("losses.coulomb.link", "N·m", "≥ 0", "the link's Coulomb friction torque τ_c·tanh(q̇/v_c)",),
    f("losses.coulomb.rotor", "N·m", "≥ 0 (a few mN·m)", "the damper rotor's Coulomb friction at the motor shaft (the joint sees n_d times it)",),
    f("losses.coulomb.speed", "rad/s", "> 0", "smoothing speed v_c of tanh(q̇/v_c), at the joint",),
    f("losses.storage.voltage", "V", "≥ 0", "storage voltage V_s: the regenerative branch conducts only while n_d k_t |q̇| > V_s + 2 V_D",),
    f("losses.storage.diode_drop", "V", "≥ 0 (Schottky 0.2–0.5, silicon 0.6–1)", "forward drop V_D of one rectifier diode (two conduct)",),
    f("losses.storage.efficiency", "1", "(0, 1]", "charging efficiency η_c: the share of V_s·|I| that is stored",),
    f("losses.storage.width", "V", "≥ 0", "width of the threshold's smoothing in the planner's model (0: exact); the plants the movements run on use the exact law",),
];

/// The pendulum study's set-up (`experiments/pendulum.toml`).
#[rustfmt::skip]
pub const PENDULUM: &[FieldDoc] = &[
    f("plant.m", "kg", "> 0", "pendulum mass"),
    f("plant.l", "m", "> 0", "pendulum length"),
    f("plant.b", "N·m·s/rad", "≥ 0", "viscous friction"),
    f("plant.k_max", "N·m/rad", "> 0", "maximum stiffness, k(u2) = k_max·u2",),
    f("damper.d2_bar", "N·m·s/rad", "> 0", "maximum damping of regenerative braking",),
    f("damper.d3_bar", "N·m·s/rad", "≥ d2_bar", "maximum damping of the hybrid scheme",),
    f("damper.alpha", "1", "[0, 1]", "share of the generated power that reaches the store",),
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
    f("rig.v_bb", "V", "[1e-3, 1e3]", "driver supply voltage"),
    f("rig.u_r", "1", "(0, 1) or \"linear\"", "hybrid switch-over command",),
    f("rig.pwm_hz", "Hz", "[1, 1e6]", "PWM frequency of the switches",),
    f("rig.inductance", "H", "[1e-9, 10]", "terminal inductance of each motor (assumed)",),
    f("rig.rotor_inertia", "kg·m²", "[1e-12, 1]", "rotor inertia of each motor, motor side (assumed)",),
    f("rig.gear_inertia", "kg·m²", "≥ 0", "extra inertia at the output shaft (gears, coupling)",),
    f("rig.friction", "N·m·s/rad", "≥ 0", "viscous friction at the output shaft (assumed)",),
    f("rig.diode_drop", "V", "≥ 0", "forward drop of a MOSFET body diode",),
    f("rig.blocking_voltage", "V", "≥ 0", "the clamp an interrupted inductive current works against (0: the plain body-diode path)",),
    f("rig.settle_time", "s", "[0, 100]", "time let pass before reading, per command",),
    f("rig.average_time", "s", "[1e-6, 100]", "one multimeter reading window",),
    f("rig.noise_rel", "1", "[0, 1]", "relative reading noise σ/|I|"),
    f("rig.noise_abs", "A", "[0, 1]", "absolute reading noise"),
    f("rig.motor.k_t", "N·m/A", "> 0", "torque constant of both motors",),
    f("rig.motor.r_m", "Ω", "> 0", "terminal resistance of both motors",),
    f("rig.motor.r_l", "Ω", "> 0", "load resistor standing in for the store",),
    f("rig.motor.n_d", "1", "> 0", "gearhead ratio of both motors"),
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
