//! Closed-loop execution of the reaching movements (MODEL.md §7.3): open loop, iLQR gains
//! and MPC, under model error, disturbance pulses, measurement noise and delay.

use regen_core::RegenError;
use regen_core::condition::Condition;
use regen_core::execution::MovementId;
use regen_core::ilqr::Workspace;
use regen_core::reach::{Movement, ReachSetup, run_movement, run_trials};
use regen_core::setup::{self, ExecutionMode, MpcWarmStart, Pulse, Setup};

const TARGETS: [f64; 3] = [0.9, -0.6, 0.3];

fn with(changes: &[(&str, toml::Value)]) -> ReachSetup {
    let s = ReachSetup::default();
    setup::replace(
        &s,
        changes
            .iter()
            .map(|(p, v)| (p.to_string(), v.clone()))
            .collect(),
    )
    .unwrap()
}

fn mode(m: &str) -> (&'static str, toml::Value) {
    ("execution.mode", toml::Value::String(m.into()))
}

fn push() -> ReachSetup {
    let mut s = ReachSetup::default();
    s.execution.disturbance.pulses = vec![Pulse {
        start: 0.7,
        duration: 0.05,
        torque: 0.05,
    }];
    s
}

fn trial(s: &ReachSetup, targets: &[f64]) -> Vec<Movement> {
    run_trials(s, Condition::Vsvd, &[targets.to_vec()], 1, None)
        .unwrap()
        .remove(0)
        .unwrap()
}

fn states(m: &[Movement]) -> Vec<Vec<f64>> {
    m.iter()
        .map(|m| {
            m.trajectory
                .states
                .iter()
                .flat_map(|x| x.iter().copied())
                .collect()
        })
        .collect()
}

#[test]
fn without_perturbations_gains_are_open_loop_and_mpc_is_within_the_solver_tolerance() {
    let open = trial(&ReachSetup::default(), &TARGETS);
    let gains = trial(&with(&[mode("gains")]), &TARGETS);
    assert_eq!(states(&open), states(&gains), "bit for bit");
    let mpc = trial(&with(&[mode("mpc")]), &TARGETS);
    let (mut dq, mut dj) = (0.0f64, 0.0f64);
    for (a, b) in open.iter().zip(&mpc) {
        for (xa, xb) in a.trajectory.states.iter().zip(&b.trajectory.states) {
            dq = dq.max((xa[0] - xb[0]).abs());
        }
        dj = dj.max((a.cost - b.cost).abs() / a.cost);
        assert_eq!(b.mode, ExecutionMode::Mpc);
        assert_eq!(b.replans, 74, "every step but the first");
        assert_eq!(b.replan_failures, 0);
        assert!(b.replan_iterations_mean <= 3.0 && b.replan_ms_max >= b.replan_ms_mean);
    }
    // Each re-plan lowers the rest's cost from the same state, so on the first movement
    // (the later ones start where the earlier ended) MPC's executed cost is no higher.
    assert!(
        mpc[0].cost <= open[0].cost * (1.0 + 1e-12),
        "{} vs {}",
        mpc[0].cost,
        open[0].cost
    );
    // The first movement starts where open loop's does: the re-plans only polish its plan.
    let dq0 = open[0]
        .trajectory
        .states
        .iter()
        .zip(&mpc[0].trajectory.states)
        .map(|(a, b)| (a[0] - b[0]).abs())
        .fold(0.0, f64::max);
    let dj0 = (open[0].cost - mpc[0].cost).abs() / open[0].cost;
    println!(
        "mpc vs open loop: first movement max |dq| = {dq0:.3e} rad, relative cost difference {dj0:.3e}; \
         over the trial (later movements start apart) {dq:.3e} rad, {dj:.3e}"
    );
    assert!(dq0 < 1e-4 && dj0 < 1e-8, "{dq0} {dj0}");
    assert!(dq < 1e-3 && dj < 1e-3, "{dq} {dj}");
    assert_eq!(open[0].replans, 0);
    assert_eq!(open[0].mode, ExecutionMode::Open);
}

#[test]
fn each_perturbation_changes_the_executed_plant_and_not_the_plan() {
    let nominal = ReachSetup::default();
    let x0 = nominal.x0();
    let target = 0.6;
    let mut ws = Workspace::new(nominal.task.steps);
    let plan = nominal
        .plan(Condition::Vsvd, &x0, target, &mut ws)
        .unwrap()
        .solution;
    let id = MovementId::default();
    let base = run_movement(&nominal, Condition::Vsvd, &x0, target, id, &mut ws).unwrap();
    let f = toml::Value::Float;
    let pulses = |v: &str| {
        let t: toml::Table = format!("p = {v}").parse().unwrap();
        t["p"].clone()
    };
    let cases: Vec<(&str, ReachSetup)> = vec![
        ("plant", with(&[("execution.plant.kappa", f(300.0))])),
        (
            "plant_scale",
            with(&[("execution.plant_scale.inertia", f(1.25))]),
        ),
        ("damper", with(&[("execution.damper.r_m", f(15.0))])),
        (
            "damper_scale",
            with(&[("execution.damper_scale.k_t", f(0.85))]),
        ),
        (
            "pulses",
            with(&[(
                "execution.disturbance.pulses",
                pulses("[{ start = 0.7, duration = 0.05, torque = 0.05 }]"),
            )]),
        ),
        (
            "random_pulses",
            with(&[(
                "execution.disturbance.random_pulses",
                toml::Value::Integer(2),
            )]),
        ),
        (
            "noise",
            with(&[mode("gains"), ("execution.noise_q", f(0.01))]),
        ),
        (
            "delay",
            with(&[
                mode("gains"),
                ("execution.delay", toml::Value::Boolean(true)),
                ("execution.noise_qdot", f(0.05)),
            ]),
        ),
    ];
    for (name, s) in cases {
        let p = s
            .plan(Condition::Vsvd, &x0, target, &mut ws)
            .unwrap()
            .solution;
        assert_eq!(p, plan, "{name}: the planner must not know");
        let m = run_movement(&s, Condition::Vsvd, &x0, target, id, &mut ws).unwrap();
        assert_eq!(m.iterations, base.iterations, "{name}");
        let dq = m
            .trajectory
            .states
            .iter()
            .zip(&base.trajectory.states)
            .map(|(a, b)| (a[0] - b[0]).abs())
            .fold(0.0, f64::max);
        assert!(
            dq > 1e-4,
            "{name}: the executed trajectory must differ ({dq})"
        );
    }
    // The warm motor is the damper's k_t −15 %.
    let warm = with(&[("execution.damper_scale.k_t", f(0.85))]);
    assert_eq!(
        warm.execution_circuit().k_t,
        0.85 * nominal.damper.circuit.k_t
    );
    assert_eq!(
        warm.damper, nominal.damper,
        "the planning model's damper is kept"
    );
}

#[test]
fn mpc_rejects_a_push_that_open_loop_does_not() {
    let targets = [0.6];
    let open = trial(&push(), &targets);
    let gains = trial(
        &ReachSetup {
            execution: {
                let mut e = push().execution;
                e.mode = ExecutionMode::Gains;
                e
            },
            ..push()
        },
        &targets,
    );
    let mut s = push();
    s.execution.mode = ExecutionMode::Mpc;
    let started = std::time::Instant::now();
    let mpc = trial(&s, &targets);
    let wall_ms = started.elapsed().as_secs_f64() * 1e3;
    // Re-plan times are in ms: together within the trial's wall time, each over 1 µs.
    let m = &mpc[0];
    assert!(m.replans > 10, "{}", m.replans);
    assert!(
        m.replan_ms_mean * m.replans as f64 <= wall_ms,
        "{} ms of {wall_ms}",
        m.replan_ms_mean
    );
    assert!(m.replan_ms_max >= m.replan_ms_mean && m.replan_ms_mean > 1e-3);
    let nominal = trial(&ReachSetup::default(), &targets);
    let (eo, eg, em, en) = (
        open[0].final_error,
        gains[0].final_error,
        mpc[0].final_error,
        nominal[0].final_error,
    );
    println!(
        "final error after a 0.05 N·m, 50 ms push at 0.7 s: open {eo:.2e}, gains {eg:.2e}, mpc {em:.2e} (undisturbed {en:.2e}) rad"
    );
    assert!(eo > 0.02, "the push must matter open loop: {eo}");
    // Tracking the plan with its gains corrects much of it (u* + K (x − x*), not − K).
    assert!(eg < 0.3 * eo, "gains {eg} vs open {eo}");
    assert!(em < 0.1 * eo, "mpc {em} vs open {eo}");
    assert!(mpc[0].cost < open[0].cost);
    // The same with the measurement a step late: the predictor keeps MPC on target.
    s.execution.delay = true;
    let late = trial(&s, &targets);
    assert_ne!(
        states(&late),
        states(&mpc),
        "the delay changes what the controller does"
    );
    assert!(late[0].final_error < 0.1 * eo, "{}", late[0].final_error);
}

#[test]
fn delay_on_the_planning_model_changes_nothing_and_otherwise_costs_tracking() {
    // Without noise or model error, the one-step predictor is exact.
    let mut s = ReachSetup::default();
    s.execution.mode = ExecutionMode::Gains;
    let now = trial(&s, &TARGETS);
    s.execution.delay = true;
    let late = trial(&s, &TARGETS);
    assert_eq!(states(&now), states(&late));
    // With noise the delay matters.
    s.execution.noise_q = 0.005;
    let late_noisy = trial(&s, &TARGETS);
    s.execution.delay = false;
    let now_noisy = trial(&s, &TARGETS);
    assert_ne!(states(&late_noisy), states(&now_noisy));
}

#[test]
fn noise_is_seeded_per_movement_and_independent_of_threads() {
    let mut s = ReachSetup::default();
    s.execution.mode = ExecutionMode::Mpc;
    s.execution.mpc.replan_every = 5;
    s.execution.noise_q = 0.01;
    s.execution.noise_qdot = 0.05;
    s.execution.disturbance.random_pulses = 1;
    let targets = vec![vec![0.9, -0.6], vec![-0.5, 0.4]];
    let run = |s: &ReachSetup, threads| {
        run_trials(s, Condition::Vsvd, &targets, threads, None)
            .unwrap()
            .into_iter()
            .map(|t| states(&t.unwrap()))
            .collect::<Vec<_>>()
    };
    let a = run(&s, 1);
    assert_eq!(a, run(&s, 2), "independent of the thread count");
    assert_eq!(a, run(&s, 1), "same seed, same result");
    assert_ne!(a[0], a[1]);
    s.execution.seed = 1;
    let b = run(&s, 2);
    assert_ne!(a[0], b[0], "another seed, other noise");
    assert_eq!(b[0].len(), 2);
}

#[test]
fn a_receding_window_and_sparse_replanning() {
    let mut s = push();
    s.execution.mode = ExecutionMode::Mpc;
    s.execution.mpc.horizon_steps = 30;
    s.execution.mpc.replan_every = 5;
    let m = trial(&s, &[0.6]);
    assert_eq!(m[0].replans, 14, "k = 5, 10, …, 70");
    let open = trial(&push(), &[0.6]);
    assert!(
        m[0].final_error < 0.2 * open[0].final_error,
        "{} vs {}",
        m[0].final_error,
        open[0].final_error
    );
    // A window shorter than the re-plan interval: its last control is held until the next
    // re-plan.
    s.execution.mpc.horizon_steps = 2;
    s.execution.mpc.replan_every = 4;
    let short = &trial(&s, &[0.6])[0];
    assert_eq!(short.replans, 18, "k = 4, 8, …, 72");
    let u = &short.trajectory.controls;
    for k in [4, 8, 40] {
        assert_eq!(u[k + 2], u[k + 1], "held at k = {}", k + 2);
        assert_eq!(u[k + 3], u[k + 1], "held at k = {}", k + 3);
    }
}

#[test]
fn a_policy_warm_start_is_the_controls_on_the_planning_model_and_corrects_a_push() {
    let mut s = ReachSetup::default();
    s.execution.mode = ExecutionMode::Mpc;
    assert_eq!(
        s.execution.mpc.warm_start,
        MpcWarmStart::Controls,
        "the default"
    );
    let controls = trial(&s, &TARGETS);
    s.execution.mpc.warm_start = MpcWarmStart::Policy;
    let policy = trial(&s, &TARGETS);
    // Every measured state is the planned one: the feedback adds nothing.
    assert_eq!(states(&policy), states(&controls));
    // After a push it does.
    let mut s = push();
    s.execution.mode = ExecutionMode::Mpc;
    let controls = trial(&s, &[0.6]);
    s.execution.mpc.warm_start = MpcWarmStart::Policy;
    let policy = trial(&s, &[0.6]);
    assert_ne!(states(&policy), states(&controls));
    let open = trial(&push(), &[0.6]);
    let (ep, ec, eo) = (
        policy[0].final_error,
        controls[0].final_error,
        open[0].final_error,
    );
    println!(
        "final error after the push: policy {ep:.3e}, controls {ec:.3e}, open loop {eo:.3e} rad"
    );
    assert!(ep < 0.1 * eo, "{ep} vs {eo}");
    assert_eq!(policy[0].replan_failures, 0);
    // A receding window: beyond the latest solution, its last control without feedback.
    s.execution.mpc.horizon_steps = 30;
    s.execution.mpc.replan_every = 5;
    let window = trial(&s, &[0.6]);
    s.execution.mpc.warm_start = MpcWarmStart::Controls;
    assert_ne!(states(&window), states(&trial(&s, &[0.6])));
    assert!(
        window[0].final_error < 0.2 * eo,
        "{}",
        window[0].final_error
    );
    assert_eq!(window[0].replan_failures, 0);
}

#[test]
fn failed_replans_are_counted() {
    // A line search that accepts only near-perfect model predictions, with little room
    // to regularise: re-plans after the push end in line_search_failed / the μ limit.
    let mut s = push();
    s.execution.mode = ExecutionMode::Mpc;
    s.solver.ilqr.min_reduction_ratio = 0.999;
    s.solver.ilqr.mu_max = 1e-5;
    let m = &trial(&s, &[0.6])[0];
    assert!(
        m.replan_failures > 0 && m.replan_failures <= m.replans,
        "{} of {}",
        m.replan_failures,
        m.replans
    );
    // With the default options none fails.
    s.solver = ReachSetup::default().solver;
    assert_eq!(trial(&s, &[0.6])[0].replan_failures, 0);
}

#[test]
fn execution_settings_are_checked_by_their_dotted_names() {
    let s = ReachSetup::default();
    let f = toml::Value::Float;
    for (changes, needle) in [
        (
            vec![
                ("execution.plant.inertia", f(0.004)),
                ("execution.plant_scale.inertia", f(1.1)),
            ],
            "execution.plant_scale.inertia",
        ),
        (
            vec![("execution.plant_scale.kappa", f(-1.0))],
            "execution.plant_scale.kappa",
        ),
        (
            vec![("execution.damper_scale.k_t", f(0.0))],
            "execution.damper_scale.k_t",
        ),
        (
            vec![("execution.damper.r_m", f(-1.0))],
            "execution.damper.r_m",
        ),
        (vec![("execution.noise_q", f(-0.1))], "execution.noise_q"),
        (
            vec![("execution.mpc.replan_every", toml::Value::Integer(0))],
            "execution.mpc.replan_every",
        ),
        (
            vec![("execution.mpc.max_iterations", toml::Value::Integer(0))],
            "execution.mpc.max_iterations",
        ),
        (
            vec![("execution.mpc.horizon", toml::Value::Integer(3))],
            "horizon",
        ),
        (
            vec![("execution.mode", toml::Value::String("closed".into()))],
            "execution.mode",
        ),
        (
            vec![(
                "execution.mpc.warm_start",
                toml::Value::String("feedback".into()),
            )],
            "execution.mpc.warm_start",
        ),
        (
            vec![("execution.feedback", toml::Value::Boolean(true))],
            "feedback",
        ),
        (
            vec![(
                "execution.disturbance.random_duration",
                toml::Value::Array(vec![f(0.2), f(0.1)]),
            )],
            "execution.disturbance.random_duration",
        ),
    ] {
        let e = setup::replace(
            &s,
            changes
                .iter()
                .map(|(p, v)| (p.to_string(), v.clone()))
                .collect(),
        )
        .unwrap_err();
        assert!(
            matches!(&e, RegenError::Config(m) if m.contains(needle)),
            "{needle}: {e}"
        );
    }
    let bad: Result<ReachSetup, _> = setup::from_toml_str(
        "[execution.disturbance]\npulses = [{ start = 0.7, duration = 0.0, torque = 0.05 }]\n",
        "test",
    );
    let e = bad.unwrap_err().to_string();
    assert!(
        e.contains("execution.disturbance.pulses[0].duration"),
        "{e}"
    );
    let ok: ReachSetup = setup::from_toml_str(
        "[execution]\nmode = \"mpc\"\n[execution.disturbance]\npulses = [{ start = 0.7, duration = 0.05, torque = 0.05 }]\n",
        "test",
    )
    .unwrap();
    assert_eq!(ok.execution.disturbance.pulses.len(), 1);
    assert_eq!(ReachSetup::packaged().execution.mode, ExecutionMode::Open);
}
