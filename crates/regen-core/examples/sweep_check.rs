//! Round-off check for speed work: per-movement costs and iterations of trials `0..T`
//! (default 4) of every condition of the consecutive-reaching sweep (seed 0), and the
//! sweep's core time.
//!
//! `cargo run --release -p regen-core --example sweep_check [out.tsv [ref.tsv [trials]]]`:
//! writes one line per movement (with its start state) to `out.tsv`; given a reference
//! file from another build, plans every movement again from the reference's start state
//! (a consecutive movement's start depends on every earlier plan, so the chains of two
//! builds drift apart after their first round-off difference) and prints the max relative
//! cost difference and the iteration-count mismatches.
//! With `trials = 20` it is the full sweep (run on all cores: the time printed is the sum
//! of the planning times, i.e. core time).
//! `STEP_QP` and `SECOND_ORDER` (5th and 6th arguments) set the solver's `step_qp` and
//! `second_order` (default: the set-up's): a reference file made with one method and a
//! run with another compare the two on the same start states, movement by movement
//! (the summary counts the plans that end more than 1e-8, relative, above the reference).

use std::f64::consts::{FRAC_PI_3, FRAC_PI_6};
use std::fmt::Write as _;

use rayon::prelude::*;
use regen_core::condition::Condition;
use regen_core::ilqr::{SecondOrder, StepQp, Workspace};
use regen_core::models::maccepa::State;
use regen_core::reach::{ReachSetup, run_movement, run_trials};
use regen_core::targets::{TargetSpec, draw_targets};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let trials: usize = args.get(3).map_or(4, |s| s.parse().unwrap());
    let mut setup = ReachSetup::default();
    if let Some(step_qp) = args.get(4) {
        setup.solver.ilqr.step_qp = match step_qp.as_str() {
            "horizon" => StepQp::Horizon,
            "stage" => StepQp::Stage,
            other => panic!("STEP_QP: horizon or stage, not {other}"),
        };
    }
    if let Some(mode) = args.get(5) {
        setup.solver.ilqr.second_order = match mode.as_str() {
            "off" => SecondOrder::Off,
            "tail" => SecondOrder::Tail,
            "always" => SecondOrder::Always,
            "newton" => SecondOrder::Newton,
            other => panic!("SECOND_ORDER: off, tail, always or newton, not {other}"),
        };
    }
    let spec = TargetSpec {
        lo: -FRAC_PI_3,
        hi: FRAC_PI_3,
        min_step: FRAC_PI_6,
        start: 0.0,
    };
    let targets = draw_targets(&spec, 0, 20, 25).unwrap();
    let targets = &targets[..trials];
    let mut lines = String::new();
    let (mut core_ms, mut iterations, started) = (0.0, 0, std::time::Instant::now());
    for cond in Condition::ALL {
        for (t, r) in run_trials(&setup, cond, targets, 0, None)
            .unwrap()
            .into_iter()
            .enumerate()
        {
            for (i, m) in r.unwrap().iter().enumerate() {
                core_ms += m.solve_ms;
                iterations += m.iterations;
                let x: Vec<f64> = m.trajectory.states[0].iter().copied().collect();
                writeln!(
                    lines,
                    "{}\t{t}:{i}\t{}\t{:.17e}\t{:?}\t{x:?}",
                    cond.name(),
                    m.iterations,
                    m.cost,
                    m.target
                )
                .unwrap();
            }
        }
    }
    println!(
        "{trials} trials x 4 conditions: {iterations} iterations, planning core time {:.0} ms, wall {:.0} ms",
        core_ms,
        started.elapsed().as_secs_f64() * 1e3
    );
    if let Some(out) = args.get(1) {
        std::fs::write(out, &lines).unwrap();
    }
    if let Some(reference) = args.get(2).filter(|r| !r.is_empty() && r.as_str() != "-") {
        let old = std::fs::read_to_string(reference).unwrap();
        let rows: Vec<Vec<&str>> = old.lines().map(|l| l.split('\t').collect()).collect();
        let redo: Vec<(usize, f64, f64)> = rows
            .par_iter()
            .map_init(
                || Workspace::new(setup.task.steps),
                |ws, f| {
                    let cond = Condition::from_name(f[0]).unwrap();
                    let x: Vec<f64> = f[5]
                        .trim_matches(|c| c == '[' || c == ']')
                        .split(", ")
                        .map(|v| v.parse().unwrap())
                        .collect();
                    let m = run_movement(
                        &setup,
                        cond,
                        &State::from_column_slice(&x),
                        f[4].parse().unwrap(),
                        regen_core::execution::MovementId::default(),
                        ws,
                    )
                    .unwrap();
                    (m.iterations, m.cost, m.solve_ms)
                },
            )
            .collect();
        let (mut worst, mut it_diff, mut above, mut below, mut it_ref, mut it_new) =
            (0.0f64, 0, 0, 0, 0, 0);
        let mut ms = 0.0;
        for (f, (it, cost, solve_ms)) in rows.iter().zip(&redo) {
            it_ref += f[2].parse::<usize>().unwrap();
            it_new += it;
            ms += solve_ms;
            let c_ref: f64 = f[3].parse().unwrap();
            below += usize::from((cost - c_ref) / c_ref.abs() < -1e-8);
            if (cost - c_ref) / c_ref.abs() > 1e-8 {
                above += 1;
                println!(
                    "  above the reference at {} {}: {c_ref:.17e} -> {cost:.17e} ({:+.3e} relative), iterations {} -> {it}",
                    f[0],
                    f[1],
                    (cost - c_ref) / c_ref.abs(),
                    f[2]
                );
            }
            let c_ref: f64 = f[3].parse().unwrap();
            worst = worst.max((c_ref - cost).abs() / c_ref.abs().max(f64::MIN_POSITIVE));
            if f[2].parse::<usize>().unwrap() != *it || c_ref != *cost {
                it_diff += usize::from(f[2].parse::<usize>().unwrap() != *it);
                if std::env::var_os("SWEEP_CHECK_QUIET").is_some() {
                    continue;
                }
                println!(
                    "  differs at {} {}: iterations {} vs {it}, cost {c_ref:.17e} vs {cost:.17e} ({:+.3e} relative)",
                    f[0],
                    f[1],
                    f[2],
                    (cost - c_ref) / c_ref.abs()
                );
            }
        }
        println!(
            "{} movements compared: max relative cost difference {worst:.3e}, {it_diff} iteration counts differ; \
             {above} end more than 1e-8 above the reference and {below} below; iterations {it_ref} (reference) -> {it_new} ({:.3}x); \
             re-planning core time {ms:.0} ms",
            rows.len(),
            it_new as f64 / it_ref as f64
        );
    }
}
