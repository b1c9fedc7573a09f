//! The paper's experiments through the core: optimality, statuses, determinism.

use std::f64::consts::FRAC_PI_3;
use std::sync::atomic::Ordering;

use nalgebra::Vector3;
use regen_core::RegenError;
use regen_core::condition::Condition;
use regen_core::damping::SwitchOver;
use regen_core::ilqr::{Problem, Status, cost_gradient, solve_allocating};
use regen_core::pendulum_study::{PendulumCase, PendulumSetup, run_many};
use regen_core::reach::{ReachSetup, RunControl, run_trials};
use regen_core::setup::Setup;

fn setup() -> ReachSetup {
    ReachSetup::default()
}

#[test]
fn adjoint_gradient_of_the_reaching_cost_matches_finite_differences() {
    let s = setup();
    let p = s.problem(Condition::Vsvd, 0.7, 0.0).unwrap();
    // A generic control sequence away from the kink at u3 = 0.5.
    let u: Vec<_> = (0..s.task.steps)
        .map(|k| {
            Vector3::new(
                0.6 * (0.1 * k as f64).sin(),
                0.4 + 0.3 * (0.05 * k as f64).cos(),
                0.2 + 0.002 * k as f64,
            )
        })
        .collect();
    let (j, g) = cost_gradient(&p, &s.x0(), &u).unwrap();
    let cost = |u: &[Vector3<f64>]| cost_gradient(&p, &s.x0(), u).unwrap().0;
    let h = 1e-6;
    let gmax = g.iter().map(|v| v.amax()).fold(0.0, f64::max);
    for k in [0, 10, 37, 74] {
        for i in 0..3 {
            let (mut up, mut um) = (u.clone(), u.clone());
            up[k][i] += h;
            um[k][i] -= h;
            let fd = (cost(&up) - cost(&um)) / (2.0 * h);
            assert!(
                (g[k][i] - fd).abs() < 1e-6 * gmax.max(1.0),
                "k={k} i={i}: {} vs {fd} (J = {j})",
                g[k][i]
            );
        }
    }
}

#[test]
fn reaching_solve_meets_first_order_optimality_on_a_smooth_problem() {
    // u_r = d2/d3 makes d(u) linear: no kink, so the projected gradient must vanish.
    let mut s = setup();
    s.damper.u_r = SwitchOver::Linear;
    s.solver.ilqr.tol_cost_rel = 1e-12;
    for condition in [Condition::Vsvd, Condition::Fsvd, Condition::Vsfd] {
        let p = s.problem(condition, FRAC_PI_3, 0.0).unwrap();
        let u0 = s.initial_controls(condition, FRAC_PI_3).unwrap();
        let sol = solve_allocating(&p, &s.x0(), &u0, &s.solver.ilqr).unwrap();
        assert_eq!(sol.status, Status::Converged, "{condition:?}");
        let j0 = sol.cost_history[0];
        assert!(sol.cost < j0, "the solve must lower the cost");
        assert!(
            sol.cost_history.windows(2).all(|w| w[1] <= w[0]),
            "accepted iterations never raise the cost"
        );
        // Relative to the gradient at the start, the projected gradient is tiny.
        let (_, g0) = cost_gradient(&p, &s.x0(), &u0).unwrap();
        let g0max = g0.iter().map(|v| v.amax()).fold(0.0, f64::max);
        assert!(
            sol.projected_gradient_norm < 1e-4 * g0max,
            "{condition:?}: {} vs {g0max}",
            sol.projected_gradient_norm
        );
        let (lo, hi) = p.control_bounds(0);
        assert!(
            sol.u
                .iter()
                .all(|u| (0..3).all(|i| u[i] >= lo[i] && u[i] <= hi[i]))
        );
    }
}

#[test]
fn pendulum_cases_obey_the_physics_and_ignore_thread_count() {
    let study = PendulumSetup::default();
    let items: Vec<_> = PendulumCase::ALL
        .iter()
        .map(|&c| (study.clone(), c))
        .collect();
    let one = run_many(&items, 1).unwrap();
    let two = run_many(&items, 2).unwrap();
    for (a, b) in one.iter().zip(&two) {
        let (a, b) = (a.as_ref().unwrap(), b.as_ref().unwrap());
        assert_eq!(a.cost, b.cost);
        assert_eq!(a.trajectory.controls, b.trajectory.controls);
        // The critical case fixes every control: nothing to optimise, and it says so.
        let expected = if a.case == PendulumCase::CriticallyDamped {
            Status::NothingToOptimise
        } else {
            Status::Converged
        };
        assert_eq!(a.status, expected, "{:?}", a.case);
        // A movement that ends at rest regenerates at most alpha of the work.
        assert!(
            a.eta <= study.damper.alpha + 1e-3,
            "{:?}: η = {}",
            a.case,
            a.eta
        );
        assert!(a.final_error < 1e-2);
    }
    let by = |c: PendulumCase| {
        one[PendulumCase::ALL.iter().position(|&x| x == c).unwrap()]
            .as_ref()
            .unwrap()
            .clone()
    };
    assert_eq!(by(PendulumCase::Dynamic).energy_rege, 0.0);
    assert!(by(PendulumCase::Hybrid).cost <= by(PendulumCase::Dynamic).cost);
    assert!(
        by(PendulumCase::CriticallyDamped)
            .stiffness
            .iter()
            .all(|&k| k == 100.0)
    );
    // u1 is fixed at the target in every case.
    assert!(
        by(PendulumCase::Hybrid)
            .trajectory
            .controls
            .iter()
            .all(|u| u[0] == study.task.u1)
    );
}

#[test]
fn reaching_trials_are_identical_whatever_the_thread_count() {
    let s = setup();
    let targets = vec![vec![0.8, -0.3], vec![-0.6, 0.4], vec![0.2, -0.9]];
    let one = run_trials(&s, Condition::Vsvd, &targets, 1, None).unwrap();
    let two = run_trials(&s, Condition::Vsvd, &targets, 2, None).unwrap();
    for (a, b) in one.iter().zip(&two) {
        for (ma, mb) in a.as_ref().unwrap().iter().zip(b.as_ref().unwrap()) {
            assert_eq!(ma.cost, mb.cost);
            assert_eq!(ma.trajectory.states, mb.trajectory.states);
            assert_eq!(ma.e_rege, mb.e_rege);
        }
    }
    // Each movement starts where the previous one ended.
    let t0 = one[0].as_ref().unwrap();
    assert_eq!(t0[1].q_start, t0[0].trajectory.final_state()[0]);
}

#[test]
fn cancelled_trials_report_cancelled() {
    let s = setup();
    let control = RunControl::default();
    control.cancel.store(true, Ordering::Relaxed);
    let r = run_trials(&s, Condition::Fsfd, &[vec![0.5]], 1, Some(&control)).unwrap();
    assert!(matches!(r[0], Err(RegenError::Cancelled)));
}

#[test]
fn invalid_setups_are_errors() {
    let mut s = setup();
    s.fixed.u2 = 2.0; // outside [0, π/3]
    assert!(s.validate().is_err());
    let mut s = setup();
    s.task.x0[0] = f64::NAN;
    assert!(s.validate().is_err());
    let s = setup();
    assert!(run_trials(&s, Condition::Vsvd, &[vec![f64::NAN]], 1, None).is_err());
    // A target the joint cannot hold at rest (outside bounds.u1) is refused up front.
    let e = run_trials(&s, Condition::Vsvd, &[vec![5.0]], 1, None).unwrap_err();
    assert!(e.to_string().contains("bounds.u1"), "{e}");
}

#[test]
fn reaching_problem_declares_the_kink_with_one_sided_jacobians() {
    let s = setup();
    let p = s.problem(Condition::Vsvd, 0.7, 0.0).unwrap();
    assert_eq!(p.control_breakpoints(0), [None, None, Some(0.5)]);
    assert_eq!(
        s.problem(Condition::Vsvd, 0.7, 0.01)
            .unwrap()
            .control_breakpoints(0),
        [None; 3],
        "smoothed: no kink"
    );
    let x = regen_core::models::maccepa::State::from([0.1, 0.8, 0.6, 0.5, 1.0, -0.3]);
    let u = Vector3::new(0.3, 0.9, 0.5);
    let (x1, _, left) = p.step_linearized(0, &x, &u);
    let (x1r, _, right) = p.step_linearized_side(0, &x, &u, [false, false, true]);
    assert_eq!(x1, x1r);
    let h = 1e-7;
    let e = Vector3::new(0.0, 0.0, h);
    let fd_left = (x1 - p.step(0, &x, &(u - e))) / h;
    let fd_right = (p.step(0, &x, &(u + e)) - x1) / h;
    let scale = left.column(2).amax();
    assert!(
        (left.column(2) - fd_left).amax() < 1e-6 * scale,
        "{} vs {fd_left}",
        left.column(2)
    );
    assert!(
        (right.column(2) - fd_right).amax() < 1e-6 * scale,
        "{} vs {fd_right}",
        right.column(2)
    );
    assert!(
        (left.column(2) - right.column(2)).amax() > 0.1 * scale,
        "the two sides differ by the slope ratio"
    );
    assert_eq!(left.columns(0, 2), right.columns(0, 2));
    // The solver's shortcut rescales the left column instead of linearising again.
    let e = p.running_expansion(0, &x, &u);
    let (rescaled, e_right) = p.linearize_side(0, &x, &u, [false, false, true], &left, &e);
    assert!(
        (rescaled - right).amax() <= 1e-14 * scale,
        "{rescaled} vs {right}"
    );
    assert_eq!(e_right, e, "the reach cost has no kink");
}

#[test]
fn gains_execution_tracks_the_plan_on_a_mismatched_plant() {
    use regen_core::setup::{ExecutionMode, PlantOverrides};
    let targets = vec![vec![0.9, -0.6, 0.3]];
    let run = |mode: ExecutionMode, plant: PlantOverrides| {
        let mut s = setup();
        s.execution.mode = mode;
        s.execution.plant = plant;
        run_trials(&s, Condition::Vsvd, &targets, 1, None)
            .unwrap()
            .remove(0)
            .unwrap()
    };
    let nominal = PlantOverrides::default();
    let open = run(ExecutionMode::Open, nominal);
    // On the planning model itself, the gains change nothing (x = x* along the plan).
    let same = run(ExecutionMode::Gains, nominal);
    for (a, b) in open.iter().zip(&same) {
        assert_eq!(a.trajectory.states, b.trajectory.states);
    }
    // A 25 % heavier link: open loop misses, the iLQR gains bring it back.
    let heavy = PlantOverrides {
        inertia: Some(0.0045),
        ..PlantOverrides::default()
    };
    let open_heavy = run(ExecutionMode::Open, heavy);
    let fb_heavy = run(ExecutionMode::Gains, heavy);
    let err = |m: &[regen_core::reach::Movement]| m.iter().map(|m| m.final_error).sum::<f64>();
    assert!(
        err(&fb_heavy) < 0.2 * err(&open_heavy),
        "{} vs {}",
        err(&fb_heavy),
        err(&open_heavy)
    );
    assert!(
        err(&open_heavy) > 10.0 * err(&open),
        "the mismatch must matter"
    );
}

#[test]
fn a_plan_with_every_control_fixed_says_there_was_nothing_to_optimise() {
    let s = setup();
    let mut ws = regen_core::ilqr::Workspace::new(s.task.steps);
    let fixed = s.plan(Condition::Fsfd, &s.x0(), 0.6, &mut ws).unwrap();
    assert_eq!(fixed.solution.status, Status::NothingToOptimise);
    assert_eq!(fixed.iterations, 0);
    assert!(fixed.solution.status.is_success() && !fixed.solution.status.is_converged());
    let free = s.plan(Condition::Fsvd, &s.x0(), 0.6, &mut ws).unwrap();
    assert_eq!(free.solution.status, Status::Converged);
}

#[test]
fn a_plan_warm_started_from_a_policy_is_solve_policy_on_the_exact_problem() {
    use regen_core::ilqr::{Policy, Workspace, solve_policy};
    use regen_core::reach::{PlanRequest, WarmStart};
    let s = setup();
    // π/3 as the file writes it (`FRAC_PI_3` lies 3e-16 above the bound).
    let (c, target) = (Condition::Vsvd, s.bounds.u1[1]);
    let mut ws = Workspace::new(s.task.steps);
    let earlier = s.plan(c, &s.x0(), target, &mut ws).unwrap().solution;
    // A start off the earlier plan: a push of 0.3 rad/s and 0.02 rad.
    let mut x1 = s.x0();
    x1[0] += 0.02;
    x1[1] += 0.3;
    let request = |warm| PlanRequest {
        x0: x1,
        target,
        warm_start: Some(warm),
    };
    let policy = WarmStart::Policy {
        u: earlier.u.clone(),
        x: earlier.x.clone(),
        gains: earlier.gains.clone(),
    };
    let from_policy = s
        .plan_observed(c, &request(policy), &mut ws, &mut |_| true)
        .unwrap();
    let exact = s.problem(c, target, 0.0).unwrap();
    let reference = Policy {
        u: &earlier.u,
        x: &earlier.x,
        gains: &earlier.gains,
    };
    let direct = solve_policy(&exact, &x1, &reference, &s.solver.ilqr, &mut ws).unwrap();
    assert_eq!(from_policy.solution, direct);
    // From the controls open loop it starts higher and needs more iterations (13 against 7
    // when this was written) for the same optimum.
    let from_controls = s
        .plan_observed(
            c,
            &request(WarmStart::Controls(earlier.u.clone())),
            &mut ws,
            &mut |_| true,
        )
        .unwrap()
        .solution;
    println!(
        "from the push: policy {} iterations from {:.6}, controls {} from {:.6}",
        direct.iterations,
        direct.cost_history[0],
        from_controls.iterations,
        from_controls.cost_history[0]
    );
    assert!(direct.cost_history[0] < from_controls.cost_history[0]);
    assert!(direct.iterations < from_controls.iterations);
    assert!((direct.cost - from_controls.cost).abs() < 1e-6 * direct.cost);
    // A policy of the wrong length is refused.
    let short = WarmStart::Policy {
        u: earlier.u.clone(),
        x: earlier.x.clone(),
        gains: earlier.gains[1..].to_vec(),
    };
    let e = s
        .plan_observed(c, &request(short), &mut ws, &mut |_| true)
        .unwrap_err();
    assert!(
        matches!(&e, RegenError::InvalidInput(m) if m.contains("gains")),
        "{e}"
    );
}

#[test]
fn an_observer_that_says_stop_stops_the_plan_not_only_its_start() {
    use regen_core::ilqr::Workspace;
    use regen_core::reach::PlanRequest;
    let mut s = setup();
    s.starts.extra = vec![[0.2, 0.1], [0.9, 0.9]];
    let request = PlanRequest {
        x0: s.x0(),
        target: 0.8,
        warm_start: None,
    };
    let mut ws = Workspace::new(s.task.steps);
    let mut seen = Vec::new();
    let plan = s
        .plan_observed(Condition::Vsvd, &request, &mut ws, &mut |info| {
            seen.push(info.iteration);
            info.iteration < 3
        })
        .unwrap();
    assert_eq!(seen, [1, 2, 3], "the later starts were not tried");
    assert_eq!(plan.solution.status, Status::Stopped);
    assert_eq!(plan.iterations, 3);
    // Left alone, the plan tries all three starts.
    let mut all = 0;
    let whole = s
        .plan_observed(Condition::Vsvd, &request, &mut ws, &mut |info| {
            all += usize::from(info.iteration == 1);
            true
        })
        .unwrap();
    assert_eq!(all, 3);
    assert!(whole.solution.status.is_converged());
}

#[test]
fn a_warm_start_of_the_wrong_length_or_not_finite_is_refused_before_any_solve() {
    use regen_core::ilqr::Workspace;
    use regen_core::reach::{PlanRequest, WarmStart};
    let s = setup();
    let mut ws = Workspace::new(s.task.steps);
    let n = s.task.steps;
    let mut nan = vec![Vector3::new(0.5, 0.5, 0.5); n];
    nan[3][2] = f64::NAN;
    for (u, needle) in [
        (
            vec![Vector3::new(0.5, 0.5, 0.5); n - 1],
            "warm start has 74 controls; the horizon has task.steps = 75",
        ),
        (nan, "non-finite value: warm start"),
    ] {
        for warm in [
            WarmStart::Controls(u.clone()),
            WarmStart::Policy {
                u: u.clone(),
                x: vec![s.x0(); n + 1],
                gains: vec![nalgebra::Matrix3x6::zeros(); n],
            },
        ] {
            let request = PlanRequest {
                x0: s.x0(),
                target: 0.5,
                warm_start: Some(warm),
            };
            let mut calls = 0;
            let e = s
                .plan_observed(Condition::Vsvd, &request, &mut ws, &mut |_| {
                    calls += 1;
                    true
                })
                .unwrap_err();
            assert!(e.to_string().contains(needle), "{e}");
            assert_eq!(calls, 0);
        }
    }
}

#[test]
fn a_smoothing_schedule_plans_each_stage_on_its_smoothed_problem() {
    use regen_core::ilqr::Workspace;
    use regen_core::ocp::solve_homotopy;
    let mut s = setup();
    s.solver.smoothing = vec![0.05, 0.0];
    let (c, target) = (Condition::Vsvd, 0.8);
    let mut ws = Workspace::new(s.task.steps);
    let plan = s.plan(c, &s.x0(), target, &mut ws).unwrap();
    let cold = s.initial_controls(c, target).unwrap();
    let direct = solve_homotopy(
        |eps| s.problem(c, target, eps).unwrap(),
        &[0.05, 0.0],
        &s.x0(),
        &cold,
        &s.solver.ilqr,
        &mut ws,
    )
    .unwrap();
    assert_eq!(plan.solution, direct.solution);
    assert_eq!(plan.stage_costs, direct.stage_costs);
    // The first stage solved the smoothed problem, whose optimum is not the exact one's.
    assert_ne!(plan.stage_costs[0], plan.stage_costs[1]);
}

#[test]
fn a_longer_whole_horizon_plan_is_not_stopped_short_of_its_optimum() {
    // At 150 steps (the same 1.5 s movement) some whole-horizon QPs do not settle and
    // projected Newton ends them short of their solution; taken as evidence of
    // convergence, their small predicted reductions had stopped the plan 2.2e-6 above the
    // per-stage planner's optimum after 5 iterations.
    use regen_core::ilqr::{StepQp, Workspace, solve};
    let mut s = setup();
    s.task.dt *= s.task.steps as f64 / 150.0;
    s.task.steps = 150;
    let (c, target) = (Condition::Vsvd, s.bounds.u1[1]);
    let p = s.problem(c, target, 0.0).unwrap();
    let u0 = s.initial_controls(c, target).unwrap();
    let run = |step_qp| {
        let o = regen_core::ilqr::IlqrOptions {
            step_qp,
            ..s.solver.ilqr.clone()
        };
        solve(&p, &s.x0(), &u0, &o, &mut Workspace::new(150)).unwrap()
    };
    let (stage, horizon) = (run(StepQp::Stage), run(StepQp::Horizon));
    assert_eq!(stage.status, Status::Converged);
    assert_eq!(horizon.status, Status::Converged);
    assert!(horizon.cost <= stage.cost * (1.0 + 1e-9), "{} vs {}", horizon.cost, stage.cost);
    assert!(horizon.iterations < stage.iterations, "{} vs {}", horizon.iterations, stage.iterations);
}
