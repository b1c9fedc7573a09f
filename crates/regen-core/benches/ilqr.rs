//! Benchmarks of the planner: one MACCEPA-VD reach solve per condition (the paper's
//! set-up, `ReachSetup::default()`), the VSVD one with the second-order terms, the
//! pendulum hybrid case, one RK4 linearised step (with and without second derivatives)
//! and one iLQR iteration.
//!
//! `cargo bench -p regen-core --bench ilqr` (the bench profile has fat LTO, one codegen unit).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use regen_core::condition::Condition;
use regen_core::ilqr::{self, IlqrOptions, SecondOrder, StepHessian, StepQp, Workspace};
use regen_core::integrator::Rk4;
use regen_core::models::maccepa::State;
use regen_core::pendulum_study::{PendulumCase, PendulumSetup};
use regen_core::reach::ReachSetup;

/// π/3 as the set-up file writes it (`bounds.u1[1]`): `FRAC_PI_3` lies 3e-16 above that bound,
/// and a target must lie within it.
fn pi_3(setup: &ReachSetup) -> f64 {
    setup.bounds.u1[1]
}

fn reach(c: &mut Criterion) {
    let setup = ReachSetup::default();
    let target = pi_3(&setup);
    let mut group = c.benchmark_group("reach_plan");
    for cond in [Condition::Vsvd, Condition::Fsvd, Condition::Vsfd] {
        let mut ws = Workspace::new(setup.task.steps);
        let sol = setup.plan(cond, &setup.x0(), target, &mut ws).unwrap();
        eprintln!(
            "{}: {:?}, {} iterations, cost {:.12e}",
            cond.name(),
            sol.solution.status,
            sol.iterations,
            sol.solution.cost
        );
        group.bench_function(cond.name(), |b| {
            b.iter(|| {
                setup
                    .plan(cond, black_box(&setup.x0()), black_box(target), &mut ws)
                    .unwrap()
            })
        });
    }
    group.finish();
    let mut group = c.benchmark_group("reach_plan_second_order");
    for (name, mode, step_qp) in [
        ("VSVD_tail", SecondOrder::Tail, StepQp::Stage),
        ("VSVD_always", SecondOrder::Always, StepQp::Stage),
        ("VSVD_horizon", SecondOrder::Off, StepQp::Horizon),
        ("VSVD_horizon_newton", SecondOrder::Newton, StepQp::Horizon),
    ] {
        let mut setup = ReachSetup::default();
        setup.solver.ilqr.second_order = mode;
        setup.solver.ilqr.step_qp = step_qp;
        let mut ws = Workspace::new(setup.task.steps);
        let sol = setup
            .plan(Condition::Vsvd, &setup.x0(), target, &mut ws)
            .unwrap();
        eprintln!(
            "{name}: {:?}, {} iterations, cost {:.12e}",
            sol.solution.status, sol.iterations, sol.solution.cost
        );
        group.bench_function(name, |b| {
            b.iter(|| {
                setup
                    .plan(
                        Condition::Vsvd,
                        black_box(&setup.x0()),
                        black_box(target),
                        &mut ws,
                    )
                    .unwrap()
            })
        });
    }
    group.finish();
}

fn pendulum(c: &mut Criterion) {
    let study = PendulumSetup::default();
    c.bench_function("pendulum_hybrid", |b| {
        b.iter(|| study.run(black_box(PendulumCase::Hybrid)).unwrap())
    });
}

fn step_linearized(c: &mut Criterion) {
    let setup = ReachSetup::default();
    let problem = setup.problem(Condition::Vsvd, pi_3(&setup), 0.0).unwrap();
    let rk4 = Rk4::new(setup.task.dt, setup.task.substeps).unwrap();
    let x = State::from([0.3, 1.2, 0.8, 0.6, 2.0, -1.0]);
    let u = Vector3::new(0.9, 0.7, 0.4);
    c.bench_function("maccepa_rk4_step_linearized", |b| {
        b.iter(|| rk4.step_linearized(&problem.model, black_box(&x), black_box(&u)))
    });
    let mut h = [StepHessian::zeros(); 2];
    c.bench_function("maccepa_rk4_step_linearized_second", |b| {
        b.iter(|| {
            let r =
                rk4.step_linearized_second(&problem.model, black_box(&x), black_box(&u), &mut h);
            black_box(&h);
            r
        })
    });
    c.bench_function("maccepa_rk4_step", |b| {
        b.iter(|| rk4.step(&problem.model, black_box(&x), black_box(&u)))
    });
}

/// `max_iterations = 0`: rollout, linearisation, gradient and one backward pass;
/// `max_iterations = 1` adds one line search and the next linearisation and pass.
fn ilqr_iteration(c: &mut Criterion) {
    let setup = ReachSetup::default();
    let target = pi_3(&setup);
    let problem = setup.problem(Condition::Vsvd, target, 0.0).unwrap();
    let u0 = setup.initial_controls(Condition::Vsvd, target).unwrap();
    let mut ws = Workspace::new(setup.task.steps);
    for iters in [0, 1] {
        let opts = IlqrOptions {
            max_iterations: iters,
            ..IlqrOptions::default()
        };
        c.bench_function(&format!("vsvd_solve_max_iterations_{iters}"), |b| {
            b.iter(|| ilqr::solve(&problem, black_box(&setup.x0()), &u0, &opts, &mut ws).unwrap())
        });
    }
}

criterion_group!(benches, reach, pendulum, step_linearized, ilqr_iteration);
criterion_main!(benches);
