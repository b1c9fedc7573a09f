//! The hardware's losses (MODEL.md §9) in whole movements: the rig's packaged values plan every
//! condition, the books see each loss, and the electrical cost variant plans.

use regen_core::condition::Condition;
use regen_core::ilqr::Status;
use regen_core::reach::{Movement, ReachSetup, run_trials};
use regen_core::setup::{self, Setup, packaged};

fn rig() -> ReachSetup {
    setup::from_toml_str(packaged::file("losses/rig").unwrap(), "losses/rig").unwrap()
}

fn trial(s: &ReachSetup, c: Condition, targets: &[f64]) -> Vec<Movement> {
    run_trials(s, c, &[targets.to_vec()], 1, None)
        .unwrap()
        .remove(0)
        .unwrap()
}

#[test]
fn the_rig_set_up_sets_every_term_and_leaves_the_rest_packaged() {
    let (r, p) = (rig(), ReachSetup::packaged());
    let l = r.losses;
    assert!(l.servo.is_some() && l.coulomb.is_some() && l.storage.is_some());
    assert_eq!(l.gear_efficiency, Some(0.7));
    assert!(p.losses.is_off());
    assert_eq!(
        (r.plant, r.damper, r.weights),
        (p.plant, p.damper, p.weights)
    );
}

#[test]
fn the_rig_plans_every_condition_and_its_books_see_the_losses() {
    let (r, p) = (rig(), ReachSetup::packaged());
    let targets = [0.6, -0.3];
    let mut damper_gear = 0.0;
    for c in [
        Condition::Fsfd,
        Condition::Fsvd,
        Condition::Vsfd,
        Condition::Vsvd,
    ] {
        let (lossy, lossless) = (trial(&r, c, &targets), trial(&p, c, &targets));
        for (m, n) in lossy.iter().zip(&lossless) {
            assert!(
                matches!(
                    m.status,
                    Status::Converged | Status::IterationLimit | Status::NothingToOptimise
                ),
                "{c:?}: {:?}",
                m.status
            );
            // The rotor's Coulomb friction (40 mN·m at the joint) stops a soft spring short of
            // its target: with fixed stiffness ~0.15 rad off; variable stiffness stays close.
            let tol = if matches!(c, Condition::Fsfd | Condition::Fsvd) {
                0.3
            } else {
                0.1
            };
            assert!(m.final_error < tol, "{c:?}: final error {}", m.final_error);
            // The supply pays the positive work and the copper and gears on top.
            assert!(m.losses.e_el > m.e_in_pos && m.losses.e_servo_copper > 0.0);
            assert!(m.losses.e_coulomb > 0.0, "{c:?}: {:?}", m.losses);
            // Below the threshold (|q̇| < (V_s + 2V_D)/(n_d k_t) = 5.1 rad/s) a damper
            // at u3 ≤ u_r does not brake at all: some movements have no damper losses.
            damper_gear += m.losses.e_damper_gear;
            assert!(
                m.e_rege < n.e_rege,
                "{c:?}: {} vs lossless {}",
                m.e_rege,
                n.e_rege
            );
            // Lossless movements keep the new columns at zero.
            assert_eq!(n.losses, Default::default());
        }
    }
    assert!(damper_gear > 0.0);
}

#[test]
fn the_electrical_variant_plans_and_prices_the_supply() {
    let v: ReachSetup =
        setup::from_toml_str(packaged::file("variants/electrical").unwrap(), "electrical").unwrap();
    assert!(v.weights.w_el > 0.0 && v.weights.w2 == 0.0 && v.losses.servo.is_some());
    let ms = trial(&v, Condition::Vsvd, &[0.6, -0.3]);
    for m in &ms {
        assert!(m.final_error < 0.1 && m.losses.e_el > m.e_in_pos, "{m:?}");
    }
}

#[test]
fn w_el_without_the_servos_electrical_side_is_refused_by_name() {
    let err = setup::from_toml_str::<ReachSetup>("[weights]\nw_el = 1.0\n", "test")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("weights.w_el") && err.contains("losses.servo"),
        "{err}"
    );
    let err = setup::from_toml_str::<ReachSetup>("[losses]\ngear_efficiency = 0.0\n", "test")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("losses") && err.contains("gear_efficiency"),
        "{err}"
    );
}

#[test]
fn a_coulomb_smoothing_too_narrow_for_the_integrator_is_refused() {
    // The rig's 40 mN·m at the joint over 0.0036 kg·m² with 4 ms steps: v_c = 0.05 rad/s is
    // stable (step × rate 0.89), 0.01 rad/s is not (4.4).
    let text = packaged::file("losses/rig")
        .unwrap()
        .replace("speed = 0.05", "speed = 0.01");
    let err = setup::from_toml_str::<ReachSetup>(&text, "test")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("losses.coulomb.speed") && err.contains("substeps"),
        "{err}"
    );
    let more = format!("{text}\n[task]\nsubsteps = 25\n");
    assert!(setup::from_toml_str::<ReachSetup>(&more, "test").is_ok());
}
