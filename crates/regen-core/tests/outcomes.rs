//! What a movement achieved (MODEL.md §5.4, §6.2): arrival in a band around the target beside
//! the paper's settling time, and the state a movement hands the next one.

use regen_core::condition::Condition;
use regen_core::reach::{Movement, ReachSetup, run_trials};
use regen_core::setup::{self, Setup};
use regen_core::targets::draw_trial_targets;
use toml::Value;

fn with(changes: &[(&str, f64)]) -> ReachSetup {
    setup::replace(
        &ReachSetup::packaged(),
        changes
            .iter()
            .map(|(p, v)| (p.to_string(), Value::Float(*v)))
            .collect(),
    )
    .unwrap()
}

fn trial(s: &ReachSetup, condition: Condition, targets: &[f64]) -> Vec<Movement> {
    run_trials(s, condition, &[targets.to_vec()], 1, None)
        .unwrap()
        .remove(0)
        .unwrap()
}

/// The first `n` targets of the packaged set-up's first trial.
fn packaged_targets(n: usize) -> Vec<f64> {
    let s = ReachSetup::packaged();
    draw_trial_targets(&s.targets.spec(s.task.x0[0]), s.targets.seed, 0, n).unwrap()
}

/// Arrival as its definition says, from the executed samples.
fn check_arrival(m: &Movement, s: &ReachSetup) {
    let q: Vec<f64> = m.trajectory.states.iter().map(|x| x[0]).collect();
    let band = (0.02 * (m.target - m.q_start).abs()).max(0.01);
    assert_eq!(m.arrival_band, band);
    let inside = |k: usize| (q[k] - m.target).abs() <= band;
    let from = (0..q.len()).find(|&k| (k..q.len()).all(inside));
    assert_eq!(m.arrived, from.is_some_and(|k| k + 1 < q.len()));
    if m.arrived {
        assert_eq!(m.arrival_time, from.unwrap() as f64 * s.task.dt);
        assert_eq!(m.overshoot_arrived, m.overshoot);
        assert!(m.final_error <= band);
    } else {
        assert_eq!(m.arrival_time, s.duration());
        assert!(m.overshoot_arrived.is_nan());
    }
}

#[test]
fn with_the_heavier_link_open_loop_the_stalls_are_settled_but_not_arrived() {
    // MODEL.md §5.4: a link 25 % heavier than planned (open loop) comes to rest 0.05–0.2 rad
    // short of its targets. The paper's settling test, blind to position, calls several of
    // these movements settled; none of them arrived.
    let targets = packaged_targets(4);
    let nominal = ReachSetup::packaged();
    let heavy = with(&[("execution.plant.inertia", 0.0045)]);
    let stalls = trial(&heavy, Condition::Vsvd, &targets);
    for m in &stalls {
        check_arrival(m, &heavy);
        assert!(m.final_error > 0.05, "{}: {}", m.target, m.final_error);
        assert!(!m.arrived, "{}", m.target);
        assert_eq!(m.arrival_time, 1.5);
        assert!(m.overshoot_arrived.is_nan());
    }
    let settled = stalls.iter().filter(|m| m.settled).count();
    assert!(
        settled >= 1,
        "some stalls must count as settled by the paper's test"
    );
    // On the planning model every movement arrives, well before the horizon's end.
    for m in &trial(&nominal, Condition::Vsvd, &targets) {
        check_arrival(m, &nominal);
        assert!(m.arrived && m.arrival_time < 1.0, "{}", m.arrival_time);
        assert!(m.arrival_time <= m.settling_time + 0.2);
    }
}

/// Mean speed of the two servos at the movements' ends, rad/s.
fn servo_speed_end(m: &[Movement]) -> f64 {
    m.iter()
        .map(|m| m.theta1dot_end.abs() + m.theta2dot_end.abs())
        .sum::<f64>()
        / m.len() as f64
}

#[test]
fn a_terminal_rest_term_ends_the_movements_at_rest() {
    // Without it, no cost depends on the last control but w4·uᵀu: it is left nearly free,
    // jumps, and the servos are moving when the next movement starts.
    let targets = [0.9, -0.6, 0.3];
    let paper = trial(&ReachSetup::packaged(), Condition::Vsvd, &targets);
    for m in &paper {
        let [a, b] = [m.trajectory.controls[73], m.trajectory.controls[74]];
        assert_eq!(m.du1_end, (b[0] - a[0]).abs());
        assert_eq!(m.qdot_end, m.trajectory.final_state()[1]);
        assert_eq!(m.theta1dot_end, m.trajectory.final_state()[4]);
        assert_eq!(m.theta2dot_end, m.trajectory.final_state()[5]);
    }
    assert!(servo_speed_end(&paper) > 1.0, "{}", servo_speed_end(&paper));
    let rest = with(&[("weights.terminal_rest", 1.0)]);
    let ending = trial(&rest, Condition::Vsvd, &targets);
    assert!(
        servo_speed_end(&ending) < 0.05 * servo_speed_end(&paper),
        "{} vs {}",
        servo_speed_end(&ending),
        servo_speed_end(&paper)
    );
    let mean = |m: &[Movement], f: fn(&Movement) -> f64| m.iter().map(f).sum::<f64>() / 3.0;
    assert!(mean(&ending, |m| m.du1_end) < 0.5 * mean(&paper, |m| m.du1_end));
    assert!(mean(&ending, |m| m.qdot_end.abs()) <= mean(&paper, |m| m.qdot_end.abs()));
    // The movements still reach their targets.
    for m in &ending {
        check_arrival(m, &rest);
        assert!(m.arrived && m.final_error < 0.01);
    }
    // The term is part of the cost the movement reports.
    let m = &ending[0];
    let x = m.trajectory.final_state();
    let p = rest.problem(Condition::Vsvd, m.target, 0.0).unwrap();
    let base = ReachSetup::packaged()
        .problem(Condition::Vsvd, m.target, 0.0)
        .unwrap();
    let term = x[1] * x[1] + x[4] * x[4] + x[5] * x[5];
    assert!(
        (p.trajectory_cost(&m.trajectory) - base.trajectory_cost(&m.trajectory) - term).abs()
            < 1e-9
    );
}
