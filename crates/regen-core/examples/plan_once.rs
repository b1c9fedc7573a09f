//! One reach plan from rest to π/3 (`VSVD`, `FSVD`, `VSFD`), or the pendulum hybrid case
//! (`pendulum`): a fixed workload for `valgrind --tool=callgrind` instruction counts. A
//! second argument sets the solver's `second_order` (`off`, `tail`, `always`; default: the
//! set-up's).
//!
//! `cargo build --release -p regen-core --example plan_once && valgrind --tool=callgrind target/release/examples/plan_once VSVD`

use regen_core::condition::Condition;
use regen_core::ilqr::{SecondOrder, Workspace};
use regen_core::pendulum_study::{PendulumCase, PendulumSetup};
use regen_core::reach::ReachSetup;

fn main() {
    let which = std::env::args().nth(1).unwrap_or_else(|| "VSVD".into());
    if which == "pendulum" {
        let r = PendulumSetup::default().run(PendulumCase::Hybrid).unwrap();
        std::hint::black_box(r);
        return;
    }
    let mut setup = ReachSetup::default();
    match std::env::args().nth(2).as_deref() {
        Some("off") => setup.solver.ilqr.second_order = SecondOrder::Off,
        Some("tail") => setup.solver.ilqr.second_order = SecondOrder::Tail,
        Some("always") => setup.solver.ilqr.second_order = SecondOrder::Always,
        _ => {}
    }
    let mut ws = Workspace::new(setup.task.steps);
    let plan = setup
        .plan(
            Condition::from_name(&which).unwrap(),
            &setup.x0(),
            // π/3 as the set-up file writes it (`FRAC_PI_3` lies 3e-16 above the bound).
            setup.bounds.u1[1],
            &mut ws,
        )
        .unwrap();
    println!(
        "{which}: {} iterations, cost {:.17e}",
        plan.iterations, plan.solution.cost
    );
}
