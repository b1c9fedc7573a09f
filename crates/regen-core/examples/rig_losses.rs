//! FSFD's E_rege per trial (the packaged targets) with the rig's loss terms
//! (`experiments/losses/rig.toml`, docs/MODEL.md §9.7), each alone and together, and the
//! store's voltage varied. `cargo run --release -p regen-core --example rig_losses [TRIALS]`.
use regen_core::condition::Condition;
use regen_core::losses::{Losses, Storage};
use regen_core::reach::{ReachSetup, run_trial};
use regen_core::setup::{self, Setup, packaged};
use regen_core::targets::draw_trial_targets;

/// Mean and standard deviation over `trials` of the per-trial E_rege, and the means of the
/// rectifier's and charging losses and of the servos' E_in and E_el, J per trial.
fn e_rege(losses: Losses, trials: u64) -> [f64; 5] {
    let mut s = ReachSetup::packaged();
    s.losses = losses;
    let spec = s.targets.spec(s.task.x0[0]);
    let (mut per_trial, mut circuit, mut e_in, mut e_el) = (Vec::new(), 0.0, 0.0, 0.0);
    for trial in 0..trials {
        let t = draw_trial_targets(&spec, s.targets.seed, trial, s.targets.per_trial).unwrap();
        let mut rege = 0.0;
        for m in run_trial(&s, Condition::Fsfd, trial as usize, &t, None).unwrap() {
            rege += m.e_rege;
            circuit += m.losses.e_rectifier + m.losses.e_charging;
            e_in += m.e_in;
            e_el += m.losses.e_el;
        }
        per_trial.push(rege);
    }
    let n = trials as f64;
    let mean = per_trial.iter().sum::<f64>() / n;
    let var = per_trial.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    [mean, var.sqrt(), circuit / n, e_in / n, e_el / n]
}

fn main() {
    let trials: u64 = std::env::args().nth(1).map_or(3, |a| a.parse().unwrap());
    let rig: ReachSetup =
        setup::from_toml_str(packaged::file("losses/rig").unwrap(), "losses/rig").unwrap();
    let rig = rig.losses;
    let show = |name: &str, l: Losses| {
        let [r, sd, c, e_in, e_el] = e_rege(l, trials);
        println!(
            "{name:36} E_rege = {r:.3} ± {sd:.3} J (rectifier + charging {c:.3}; E_in {e_in:.3}, E_el {e_el:.3})"
        );
    };
    println!("FSFD, {trials} trials of the packaged targets");
    show("lossless", Losses::default());
    let none = Losses::default();
    show(
        "gearbox alone",
        Losses {
            gear_efficiency: rig.gear_efficiency,
            ..none
        },
    );
    show(
        "Coulomb friction alone",
        Losses {
            coulomb: rig.coulomb,
            ..none
        },
    );
    show(
        "storage alone",
        Losses {
            storage: rig.storage,
            ..none
        },
    );
    show("the rig (every term)", rig);
    let at = |v: f64| {
        Some(Storage {
            voltage: v,
            ..rig.storage.unwrap()
        })
    };
    for v in [0.5, 1.0, 2.0, 5.0, 6.0, 8.0] {
        show(
            &format!("storage alone, V_s = {v} V"),
            Losses {
                storage: at(v),
                ..none
            },
        );
        show(
            &format!("the rig with V_s = {v} V"),
            Losses {
                storage: at(v),
                ..rig
            },
        );
    }
}
