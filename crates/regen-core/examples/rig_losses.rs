//! E_rege of FSFD per trial (packaged targets) with the loss terms at the rig's values,
//! each alone and together (docs/MODEL.md §9.6). `cargo run --release --example rig_losses`.
use regen_core::condition::Condition;
use regen_core::losses::{Coulomb, Losses, Storage};
use regen_core::reach::run_trial;
use regen_core::setup::{ReachSetup, Setup};
use regen_core::targets::draw_trial_targets;

fn e_rege(losses: Losses, trials: u64) -> (f64, f64) {
    let mut s = ReachSetup::packaged();
    s.losses = losses;
    let spec = s.targets.spec(s.task.x0[0]);
    let (mut rege, mut damper) = (0.0, 0.0);
    for trial in 0..trials {
        let t = draw_trial_targets(&spec, s.targets.seed, trial, s.targets.per_trial).unwrap();
        for m in run_trial(&s, Condition::Fsfd, trial as usize, &t, None).unwrap() {
            rege += m.e_rege;
            damper += m.losses.e_rectifier + m.losses.e_charging;
        }
    }
    (rege / trials as f64, damper / trials as f64)
}

fn main() {
    let trials: u64 = std::env::args().nth(1).map_or(3, |a| a.parse().unwrap());
    let gear = Some(0.7);
    let coulomb = Some(Coulomb {
        link: 0.0,
        rotor: 0.001,
        speed: 0.05,
    });
    let storage = |v: f64| {
        Some(Storage {
            voltage: v,
            diode_drop: 0.3,
            efficiency: 0.9,
            width: 0.05,
        })
    };
    let show = |name: &str, l: Losses| {
        let (r, d) = e_rege(l, trials);
        println!("{name:40} E_rege = {r:.4} J per trial (rectifier+charging {d:.4} J)");
    };
    show("lossless", Losses::default());
    show(
        "gear 0.7",
        Losses {
            gear_efficiency: gear,
            ..Default::default()
        },
    );
    show(
        "coulomb rotor 1 mN·m",
        Losses {
            coulomb,
            ..Default::default()
        },
    );
    for v in [0.0, 1.0, 2.0, 3.7, 5.0] {
        show(
            &format!("storage V_s = {v} V, V_D 0.3, η_c 0.9"),
            Losses {
                storage: storage(v),
                ..Default::default()
            },
        );
    }
    for v in [1.0, 2.0, 3.7, 5.0] {
        show(
            &format!("all: gear, coulomb, storage V_s = {v}"),
            Losses {
                gear_efficiency: gear,
                coulomb,
                storage: storage(v),
                ..Default::default()
            },
        );
    }
}
