//! Planning on the model's powers (MODEL.md §7.5): the regeneration reward and the positive
//! servo power lower what they weigh, the solves meet first-order optimality, the smoothing
//! homotopy ends on the exact term, and with both weights at 0 the plans are the paper's,
//! bit for bit.

use regen_core::condition::Condition;
use regen_core::execution::MovementId;
use regen_core::ilqr::{Status, Workspace, cost_gradient, solve_allocating};
use regen_core::reach::{ReachSetup, run_movement};
use regen_core::setup::Setup;

fn setup() -> ReachSetup {
    ReachSetup::packaged()
}

fn movement(s: &ReachSetup, c: Condition, target: f64) -> regen_core::reach::Movement {
    let mut ws = Workspace::new(s.task.steps);
    run_movement(s, c, &s.x0(), target, MovementId::default(), &mut ws).unwrap()
}

#[test]
fn zero_weights_are_the_papers_cost_bit_for_bit() {
    let s = setup();
    assert_eq!((s.weights.w_rege, s.weights.w_pos), (0.0, 0.0));
    let p = s.problem(Condition::Vsvd, 0.8, 0.0).unwrap();
    assert!(p.cost.energy.is_zero());
    // Planning with the schedule the energy variants use still gives the paper's plan
    // when the weights are 0 for a condition with fixed damping (one exact stage).
    let a = movement(&s, Condition::Vsfd, 0.8);
    let mut t = s.clone();
    t.solver.smoothing = vec![0.3, 0.0];
    let b = movement(&t, Condition::Vsfd, 0.8);
    assert_eq!(a.trajectory.controls, b.trajectory.controls);
}

#[test]
fn the_positive_work_weight_lowers_the_positive_servo_work() {
    let paper = setup();
    let mut pos = paper.clone();
    pos.weights.w_pos = 200.0;
    pos.weights.w2 = 0.0;
    pos.solver.smoothing = vec![0.1, 0.01, 0.0];
    for c in [Condition::Vsvd, Condition::Vsfd] {
        let a = movement(&paper, c, 1.0);
        let b = movement(&pos, c, 1.0);
        assert!(b.final_error < 0.01, "{c:?}: {}", b.final_error);
        assert!(
            b.e_in_pos < 0.8 * a.e_in_pos,
            "{c:?}: {} vs {}",
            b.e_in_pos,
            a.e_in_pos
        );
    }
}

#[test]
fn the_regeneration_reward_raises_the_regenerated_energy() {
    let paper = setup();
    let mut rege = paper.clone();
    rege.weights.w3 = 0.0;
    rege.weights.w_rege = 1000.0;
    for c in [Condition::Vsvd, Condition::Fsvd] {
        let a = movement(&paper, c, 1.0);
        let b = movement(&rege, c, 1.0);
        assert!(b.status.is_success(), "{c:?}: {:?}", b.status);
        assert!(b.e_rege > a.e_rege, "{c:?}: {} vs {}", b.e_rege, a.e_rege);
    }
}

#[test]
fn smoothed_solves_meet_first_order_optimality() {
    // A stage of the homotopy is smooth (u_r linear: no damper kink, ε > 0): its solve's
    // projected gradient must vanish relative to the start's.
    let mut s = setup();
    s.damper.u_r = regen_core::damping::SwitchOver::Linear;
    s.weights.w_pos = 100.0;
    s.weights.w_rege = 50.0;
    s.solver.ilqr.tol_cost_rel = 1e-12;
    let p = s.problem(Condition::Vsvd, 0.9, 0.05).unwrap();
    assert!(p.cost.energy.smoothing > 0.0);
    let u0 = s.initial_controls(Condition::Vsvd, 0.9).unwrap();
    let sol = solve_allocating(&p, &s.x0(), &u0, &s.solver.ilqr).unwrap();
    assert_eq!(sol.status, Status::Converged);
    assert!(sol.cost < sol.cost_history[0]);
    let (_, g0) = cost_gradient(&p, &s.x0(), &u0).unwrap();
    let g0max = g0.iter().map(|v| v.amax()).fold(0.0, f64::max);
    assert!(
        sol.projected_gradient_norm < 1e-4 * g0max,
        "{} vs {g0max}",
        sol.projected_gradient_norm
    );
}

#[test]
fn negative_energy_weights_are_refused_naming_the_field() {
    for field in ["weights.w_rege", "weights.w_pos"] {
        let e =
            regen_core::setup::replace(&setup(), vec![(field.into(), toml::Value::Float(-1.0))])
                .unwrap_err();
        assert!(e.to_string().contains(field), "{e}");
    }
}
