//! Iterations and costs of the planner on the problems whose optimum sits on the hybrid
//! damper's kink: reaching from rest, 50 consecutive movements (trials 0–1, seed 0) and
//! the pendulum hybrid case under a few smoothing schedules.
//!
//! `cargo run --release -p regen-core --example kink_report [out.tsv [starts.tsv]]`: a
//! summary on stdout and, if a path is given, one line per solve (for diffing two builds)
//! and the start state of every consecutive movement in `out.tsv.starts`. A consecutive
//! movement's start depends on every earlier plan, so two builds solve different problems
//! after their first difference; given another build's `starts.tsv`, the movements are
//! also planned from its start states, the same problems for both builds.

use std::f64::consts::{FRAC_PI_3, FRAC_PI_4, FRAC_PI_6};
use std::fmt::Write as _;

use regen_core::condition::Condition;
use regen_core::ilqr::Workspace;
use regen_core::pendulum_study::{PendulumCase, PendulumSetup};
use regen_core::reach::{ReachSetup, run_trial};
use regen_core::targets::{TargetSpec, draw_targets};

fn main() {
    let out = std::env::args().nth(1);
    let starts_in = std::env::args().nth(2);
    let mut starts = String::new();
    let mut lines = String::new();
    let setup = ReachSetup::default();
    let conds = [Condition::Vsvd, Condition::Fsvd, Condition::Vsfd];

    println!("from rest:");
    for cond in conds {
        for (name, q) in [
            ("pi/3", FRAC_PI_3),
            ("pi/6", FRAC_PI_6),
            ("-pi/4", -FRAC_PI_4),
        ] {
            let mut ws = Workspace::new(setup.task.steps);
            let plan = setup.plan(cond, &setup.x0(), q, &mut ws).unwrap();
            let s = &plan.solution;
            let ur = setup.damper.module().unwrap().u_r;
            let near = s.u.iter().filter(|u| (u[2] - ur).abs() < 1e-3).count();
            let on = s.u.iter().filter(|u| u[2] == ur).count();
            println!(
                "  {} q*={name:6} it {:3} (accepted {:3}) J {:.12} |g| {:.2e} {:?} u3 near/on u_r {near}/{on}",
                cond.name(),
                plan.iterations,
                s.cost_history.len() - 1,
                s.cost,
                s.projected_gradient_norm,
                s.status
            );
            writeln!(
                lines,
                "rest\t{}\t{name}\t{}\t{:.17e}",
                cond.name(),
                plan.iterations,
                s.cost
            )
            .unwrap();
        }
    }

    let spec = TargetSpec {
        lo: -FRAC_PI_3,
        hi: FRAC_PI_3,
        min_step: FRAC_PI_6,
        start: 0.0,
    };
    let targets = draw_targets(&spec, 0, 2, 25).unwrap();
    println!("consecutive (trials 0-1, 50 movements):");
    for cond in conds {
        let (mut it, mut cost, mut n, mut worst) = (0, 0.0, 0, 0usize);
        for (t, tr) in targets.iter().enumerate() {
            let ms = run_trial(&setup, cond, t, tr, None).unwrap();
            for (i, m) in ms.iter().enumerate() {
                let x: Vec<f64> = if i == 0 {
                    setup.x0().iter().copied().collect()
                } else {
                    ms[i - 1].trajectory.final_state().iter().copied().collect()
                };
                writeln!(starts, "{}\t{t}:{i}\t{}\t{x:?}", cond.name(), tr[i]).unwrap();
                it += m.iterations;
                cost += m.cost;
                n += 1;
                worst = worst.max(m.iterations);
                writeln!(
                    lines,
                    "trial\t{}\t{t}:{i}\t{}\t{:.17e}\t{:?}",
                    cond.name(),
                    m.iterations,
                    m.cost,
                    m.status
                )
                .unwrap();
            }
        }
        println!(
            "  {}: {n} movements, iterations total {it} (mean {:.1}, max {worst}), cost sum {cost:.10}",
            cond.name(),
            it as f64 / n as f64
        );
    }

    if let Some(path) = &starts_in {
        println!("movements from the start states of {path}:");
        let text = std::fs::read_to_string(path).unwrap();
        let mut sums = std::collections::BTreeMap::new();
        for line in text.lines() {
            let f: Vec<&str> = line.split('\t').collect();
            let cond = Condition::from_name(f[0]).unwrap();
            let target: f64 = f[2].parse().unwrap();
            let x: Vec<f64> = f[3]
                .trim_matches(|c| c == '[' || c == ']')
                .split(", ")
                .map(|v| v.parse().unwrap())
                .collect();
            let x = regen_core::models::maccepa::State::from_column_slice(&x);
            let mut ws = Workspace::new(setup.task.steps);
            let m = regen_core::reach::run_movement(
                &setup,
                cond,
                &x,
                target,
                regen_core::execution::MovementId::default(),
                &mut ws,
            )
            .unwrap();
            let e = sums
                .entry(f[0].to_string())
                .or_insert((0usize, 0.0f64, 0usize));
            e.0 += m.iterations;
            e.1 += m.cost;
            e.2 += 1;
            writeln!(
                lines,
                "fixed\t{}\t{}\t{}\t{:.17e}\t{:?}",
                f[0], f[1], m.iterations, m.cost, m.status
            )
            .unwrap();
        }
        for (c, (it, cost, n)) in sums {
            println!(
                "  {c}: {n} movements, iterations total {it} (mean {:.1}), cost sum {cost:.10}",
                it as f64 / n as f64
            );
        }
    }

    println!("pendulum hybrid:");
    let schedules: [&[f64]; 4] = [
        &[0.1, 0.03, 0.01, 0.003, 0.0],
        &[0.01, 0.0],
        &[0.1, 0.0],
        &[0.0],
    ];
    for sched in schedules {
        for starts in [vec![0.5, 0.0, 1.0], vec![0.5], vec![0.0]] {
            let mut study = PendulumSetup::default();
            study.solver.smoothing = sched.to_vec();
            study.initial.u3 = starts.clone();
            let o = study.run(PendulumCase::Hybrid).unwrap();
            println!(
                "  schedule {sched:?} starts {starts:?}: it {:3} J {:.9} |g| {:.2e} {:?} eta {:.4}",
                o.iterations, o.cost, o.projected_gradient, o.status, o.eta
            );
            writeln!(
                lines,
                "pend\t{sched:?}\t{starts:?}\t{}\t{:.17e}",
                o.iterations, o.cost
            )
            .unwrap();
        }
    }
    if let Some(path) = out {
        std::fs::write(&path, lines).unwrap();
        std::fs::write(format!("{path}.starts"), starts).unwrap();
    }
}
