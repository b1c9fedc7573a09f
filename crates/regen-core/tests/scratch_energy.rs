use regen_core::condition::Condition;
use regen_core::execution::MovementId;
use regen_core::ilqr::Workspace;
use regen_core::reach::{ReachSetup, run_movement};
use regen_core::setup::Setup;

#[test]
#[ignore]
fn explore() {
    let paper = ReachSetup::packaged();
    let mut ws = Workspace::new(paper.task.steps);
    for c in [Condition::Vsvd, Condition::Vsfd, Condition::Fsvd] {
        let a = run_movement(&paper, c, &paper.x0(), 1.0, MovementId::default(), &mut ws).unwrap();
        println!("{c:?} paper: e_in_pos {:.4} e_rege {:.4} settle {:.2} final {:.4} its {}", a.e_in_pos, a.e_rege, a.settling_time, a.final_error, a.iterations);
        for w in [100.0, 1000.0, 5000.0, 20000.0] {
            let mut s = paper.clone();
            s.weights.w3 = 0.0;
            s.weights.w_rege = w;
            let b = run_movement(&s, c, &s.x0(), 1.0, MovementId::default(), &mut ws).unwrap();
            println!("  w_rege {w}: e_rege {:.4} e_in_pos {:.4} settle {:.2} final {:.4} its {} {:?}", b.e_rege, b.e_in_pos, b.settling_time, b.final_error, b.iterations, b.status);
        }
        for (w, sched) in [(200.0, vec![0.1, 0.01, 0.0]), (200.0, vec![0.3, 0.1, 0.03, 0.01, 0.003, 0.001, 0.0]), (50.0, vec![0.1, 0.01, 0.001, 0.0]), (1000.0, vec![0.1, 0.01, 0.001, 0.0])] {
            let mut s = paper.clone();
            s.weights.w2 = 0.0;
            s.weights.w_pos = w;
            s.solver.smoothing = sched.clone();
            let b = run_movement(&s, c, &s.x0(), 1.0, MovementId::default(), &mut ws).unwrap();
            println!("  w_pos {w} {sched:?}: e_in_pos {:.4} e_rege {:.4} settle {:.2} final {:.4} its {} {:?}", b.e_in_pos, b.e_rege, b.settling_time, b.final_error, b.iterations, b.status);
        }
    }
}
