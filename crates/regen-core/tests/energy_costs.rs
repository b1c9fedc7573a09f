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

#[test]
fn further_starts_are_clamped_deduplicated_and_the_lowest_plan_wins() {
    use nalgebra::Vector3;
    use regen_core::reach::{PlanRequest, WarmStart};
    let mut s = setup();
    s.weights.w_pos = 200.0;
    s.weights.w2 = 0.0;
    s.solver.smoothing = vec![1e-3, 0.0];
    s.solver.ilqr.max_iterations = 60;
    let target = -0.7;
    assert_eq!(s.cold_starts(Condition::Vsvd, target).unwrap().len(), 1);
    s.starts.extra = vec![[0.0, 0.2], [1.0, 0.9], [0.0, 0.2]];
    let starts = s.cold_starts(Condition::Vsvd, target).unwrap();
    let first = |u: &Vec<Vector3<f64>>| u[0];
    assert_eq!(
        starts.iter().map(first).collect::<Vec<_>>(),
        [
            Vector3::new(target, s.fixed.u2, s.fixed.u3),
            Vector3::new(target, 0.0, 0.2),
            Vector3::new(target, 1.0, 0.9),
        ]
    );
    assert!(starts.iter().all(|u| u.len() == s.task.steps));
    // Fixed damping clamps u3 to fixed.u3; fixed impedance leaves one start.
    let vsfd = s.cold_starts(Condition::Vsfd, target).unwrap();
    assert_eq!(
        vsfd.iter().map(first).collect::<Vec<_>>(),
        [
            Vector3::new(target, s.fixed.u2, 0.5),
            Vector3::new(target, 0.0, 0.5),
            Vector3::new(target, 1.0, 0.5),
        ]
    );
    assert_eq!(s.cold_starts(Condition::Fsfd, target).unwrap().len(), 1);
    // The cold plan is the lowest of the plans warm-started at each start, iterations summed.
    let mut ws = Workspace::new(s.task.steps);
    let x0 = s.x0();
    let cold = s.plan(Condition::Vsvd, &x0, target, &mut ws).unwrap();
    let each: Vec<_> = starts
        .iter()
        .map(|u| {
            let r = PlanRequest {
                x0,
                target,
                warm_start: Some(WarmStart::Controls(u.clone())),
            };
            s.plan_observed(Condition::Vsvd, &r, &mut ws, &mut |_| true)
                .unwrap()
        })
        .collect();
    let costs: Vec<f64> = each.iter().map(|h| h.solution.cost).collect();
    let best = costs.iter().copied().fold(f64::INFINITY, f64::min);
    assert_eq!(cold.solution.cost, best, "{costs:?}");
    assert!(
        costs.iter().any(|&c| c > best),
        "the starts should reach different plans here: {costs:?}"
    );
    assert_eq!(
        cold.iterations,
        each.iter().map(|h| h.iterations).sum::<usize>()
    );
}

#[test]
fn further_starts_are_checked_against_the_bounds_and_counted() {
    use toml::Value;
    let pair = |a: f64, b: f64| Value::Array(vec![Value::Float(a), Value::Float(b)]);
    for (value, needle) in [
        (Value::Array(vec![pair(2.0, 0.5)]), "starts.extra[0]"),
        (
            Value::Array(vec![pair(0.5, 0.5), pair(0.5, -0.1)]),
            "starts.extra[1]",
        ),
        (
            Value::Array(vec![pair(0.5, 0.5); 17]),
            "17 starts; at most 16",
        ),
        (
            Value::Array(vec![pair(0.5, 0.5), pair(0.5, 0.5)]),
            "starts.extra[1]: [0.5, 0.5] is starts.extra[0] again",
        ),
        (
            Value::Array(vec![Value::Array(vec![Value::Float(0.5)])]),
            "starts.extra",
        ),
    ] {
        let e =
            regen_core::setup::replace(&setup(), vec![("starts.extra".into(), value)]).unwrap_err();
        assert!(e.to_string().contains(needle), "{needle}: {e}");
    }
    let s = regen_core::setup::replace(
        &setup(),
        vec![(
            "starts.extra".into(),
            // (16 different starts: one given twice is refused)
            Value::Array((0..16).map(|k| pair(0.0, k as f64 / 15.0)).collect()),
        )],
    )
    .unwrap();
    assert_eq!(s.starts.extra.len(), 16);
}

#[test]
fn a_regeneration_plan_left_at_the_iteration_limit_is_polished_with_the_convex_reward() {
    // The `regeneration` variant's VSVD movement to −π/4 (benchmarks/README.md): with the
    // reward's exact, indefinite Hessian every pass needs μ ≈ 0.03 and 300 iterations end
    // 1.4e-5 above the optimum; polished from there with its positive semidefinite part,
    // the plan converges.
    let mut s = setup();
    s.weights.w3 = 0.0;
    s.weights.w_rege = 1000.0;
    let target = -std::f64::consts::FRAC_PI_4;
    let x0 = s.x0();
    let u0 = s.initial_controls(Condition::Vsvd, target).unwrap();
    let exact = s.problem(Condition::Vsvd, target, 0.0).unwrap();
    assert!(!exact.cost.energy.convex_reward);
    let alone = solve_allocating(&exact, &x0, &u0, &s.solver.ilqr).unwrap();
    assert_eq!(alone.status, Status::IterationLimit);
    let mut ws = Workspace::new(s.task.steps);
    let plan = s.plan(Condition::Vsvd, &x0, target, &mut ws).unwrap();
    // The polish starts where the exact solve stopped.
    let mut convex = exact.clone();
    convex.cost.energy.convex_reward = true;
    let polish = solve_allocating(&convex, &x0, &alone.u, &s.solver.ilqr).unwrap();
    assert_eq!(plan.solution.status, Status::Converged);
    assert_eq!(plan.solution.cost, polish.cost);
    assert_eq!(plan.iterations, alone.iterations + polish.iterations);
    assert_eq!(plan.stage_costs, [alone.cost, polish.cost]);
    assert!(
        polish.cost < alone.cost - 1e-5 * alone.cost.abs(),
        "{} vs {}",
        polish.cost,
        alone.cost
    );
    // From a cold start the convex reward alone also converges here, to the same plan
    // within the tolerance.
    let cold = solve_allocating(&convex, &x0, &u0, &s.solver.ilqr).unwrap();
    assert_eq!(cold.status, Status::Converged);
    assert!((cold.cost - plan.solution.cost).abs() < 1e-6 * cold.cost.abs());
    // No polish: a plan that converged, fixed damping, and a plan without the reward.
    let converged = s.plan(Condition::Vsvd, &x0, 0.3, &mut ws).unwrap();
    let mut few = s.clone();
    few.solver.ilqr.max_iterations = 5;
    let vsfd = few.plan(Condition::Vsfd, &x0, target, &mut ws).unwrap();
    let mut paper = few.clone();
    paper.weights.w_rege = 0.0;
    let no_reward = paper.plan(Condition::Vsvd, &x0, target, &mut ws).unwrap();
    assert_eq!(converged.solution.status, Status::Converged);
    assert_eq!(vsfd.solution.status, Status::IterationLimit);
    assert_eq!(no_reward.solution.status, Status::IterationLimit);
    for (name, p) in [
        ("converged", converged),
        ("VSFD", vsfd),
        ("no reward", no_reward),
    ] {
        assert_eq!(p.stage_costs.len(), 1, "{name}");
    }
}

#[test]
fn the_held_spring_force_is_the_papers_consumption_proxy() {
    // With every weight but w2 at 0, the executed cost is Σ dt·w2·F_s², the running cost's
    // quadrature, which is what spring_force_sq reports (w2 = 1): two independent paths.
    let mut s = setup();
    let w = &mut s.weights;
    (w.w1, w.w2, w.w3, w.w4, w.terminal, w.terminal_rest) = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0);
    let m = movement(&s, Condition::Vsvd, 0.8);
    assert!(m.spring_force_sq > 0.0);
    assert!(
        (m.cost - m.spring_force_sq).abs() <= 1e-12 * m.cost,
        "{} vs {}",
        m.cost,
        m.spring_force_sq
    );
    // The paper's weights: the held force is part of the cost, never more than all of it.
    let p = movement(&setup(), Condition::Vsvd, 0.8);
    assert!(p.spring_force_sq > 0.0 && p.spring_force_sq < p.cost);
    assert!(p.spring_torque_sq > 0.0);
}
