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

use std::f64::consts::{FRAC_PI_3, FRAC_PI_6};
use std::fmt::Write as _;

use rayon::prelude::*;
use regen_core::condition::Condition;
use regen_core::ilqr::Workspace;
use regen_core::models::maccepa::State;
use regen_core::reach::{ReachSetup, run_movement, run_trials};
use regen_core::targets::{TargetSpec, draw_targets};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let trials: usize = args.get(3).map_or(4, |s| s.parse().unwrap());
    let setup = ReachSetup::default();
    let spec = TargetSpec {
        lo: -FRAC_PI_3,
        hi: FRAC_PI_3,
        min_step: FRAC_PI_6,
        start: 0.0,
    };
    let targets = draw_targets(&spec, 0, 20, 25).unwrap();
    let targets = &targets[..trials];
    let mut lines = String::new();
    let (mut core_ms, started) = (0.0, std::time::Instant::now());
    for cond in Condition::ALL {
        for (t, r) in run_trials(&setup, cond, targets, 0, None)
            .unwrap()
            .into_iter()
            .enumerate()
        {
            for (i, m) in r.unwrap().iter().enumerate() {
                core_ms += m.solve_ms;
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
        "{trials} trials x 4 conditions: planning core time {:.0} ms, wall {:.0} ms",
        core_ms,
        started.elapsed().as_secs_f64() * 1e3
    );
    if let Some(out) = args.get(1) {
        std::fs::write(out, &lines).unwrap();
    }
    if let Some(reference) = args.get(2) {
        let old = std::fs::read_to_string(reference).unwrap();
        let rows: Vec<Vec<&str>> = old.lines().map(|l| l.split('\t').collect()).collect();
        let redo: Vec<(usize, f64)> = rows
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
                    (m.iterations, m.cost)
                },
            )
            .collect();
        let (mut worst, mut it_diff) = (0.0f64, 0);
        for (f, (it, cost)) in rows.iter().zip(&redo) {
            let c_ref: f64 = f[3].parse().unwrap();
            worst = worst.max((c_ref - cost).abs() / c_ref.abs().max(f64::MIN_POSITIVE));
            if f[2].parse::<usize>().unwrap() != *it || c_ref != *cost {
                it_diff += usize::from(f[2].parse::<usize>().unwrap() != *it);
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
            "{} movements compared: max relative cost difference {worst:.3e}, {it_diff} iteration counts differ",
            rows.len()
        );
    }
}
