use regen_core::pendulum_study::{PendulumCase, PendulumStudy};
use regen_core::reach::{Condition, ReachSetup, run_trial};
use regen_core::damping::{DampingModule, MotorCircuit, Scheme, SwitchOver};
use regen_core::models::maccepa::{MaccepaParams, State};
use regen_core::ilqr::IlqrOptions;
use std::f64::consts::*;
fn main() {
    let s = PendulumStudy::default();
    for c in PendulumCase::ALL {
        let t = std::time::Instant::now();
        let o = s.run(c).unwrap();
        println!("{:12} J={:.5} E={:.4} Er={:.4} eta={:.3} err={:.2e} os={:.3} ts={:.2} it={} st={:?} pg={:.2e} {:?}", c.name(), o.cost, o.energy, o.energy_rege, o.eta, o.final_error, o.overshoot, o.settling_time, o.iterations, o.status, o.projected_gradient, t.elapsed());
    }
    let damper = DampingModule::from_circuit(&MotorCircuit::paper_hardware(40.0), Scheme::Hybrid, SwitchOver::At(0.5)).unwrap();
    let setup = ReachSetup { plant: MaccepaParams::default(), damper, dt: 0.02, substeps: 5, steps: 75,
        x0: State::from([0.0,0.0,0.0,FRAC_PI_6,0.0,0.0]), lo: [-FRAC_PI_3, 0.0, 0.0], hi: [FRAC_PI_3, FRAC_PI_3, 1.0],
        fixed_u2: FRAC_PI_6, fixed_u3: 0.5, weights: [1000.0, 1.0, 500.0, 1e-6], u3_ref: 0.5, terminal_weight: 0.0,
        settle_velocity: 0.01, settle_acceleration: 0.015, solver: IlqrOptions::default(), smoothing: vec![0.0] };
    let targets = [FRAC_PI_3, -0.5, 0.6, -0.9, 0.2];
    for c in Condition::ALL {
        let t = std::time::Instant::now();
        let ms = run_trial(&setup, c, &targets, None).unwrap();
        let el = t.elapsed();
        for m in &ms { print!("[ts={:.2} os={:.4} Ein={:.3} Er={:.4} it={} {:?} {:.2}ms J={:.3}] ", m.settling_time, m.overshoot, m.e_in, m.e_rege, m.iterations, m.status, m.solve_ms, m.cost); }
        println!("\n{} {:?}", c.name(), el);
    }
}
