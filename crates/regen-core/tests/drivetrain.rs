//! The damper's drivetrain (MODEL.md §4.7): the rotor's inertia and friction reflected to the
//! joint through `n_d`, in the planned and the executed plant and in the energy books.

use nalgebra::{SVector, Vector3};
use regen_core::RegenError;
use regen_core::condition::Condition;
use regen_core::costs::ReachProblem;
use regen_core::execution::{ExecutedPlant, MovementId};
use regen_core::integrator::Rk4;
use regen_core::models::EnergyFlows;
use regen_core::models::maccepa::{Maccepa, flow};
use regen_core::reach::{Movement, ReachSetup, run_trials};
use regen_core::setup::{self, Setup};
use regen_core::simulate::simulate;
use toml::Value;

fn with(changes: &[(&str, f64)]) -> ReachSetup {
    setup::replace(
        &ReachSetup::packaged(),
        changes
            .iter()
            .map(|(p, v)| (p.to_string(), Value::Float(*v)))
            .collect(),
    )
    .unwrap()
}

fn trial(s: &ReachSetup, targets: &[f64]) -> Vec<Movement> {
    run_trials(s, Condition::Vsvd, &[targets.to_vec()], 1, None)
        .unwrap()
        .remove(0)
        .unwrap()
}

fn executed(s: &ReachSetup) -> Maccepa {
    let exact: ReachProblem = s.problem(Condition::Vsvd, 0.5, 0.0).unwrap();
    ExecutedPlant::new(s, &exact, MovementId::default())
        .unwrap()
        .model
}

const J_R: f64 = 4.0e-7;
const B_R: f64 = 1.25e-7;

#[test]
fn the_packaged_plant_is_the_measured_one_bit_for_bit() {
    // The paper's 0.0036 kg·m² and 0.0077 N·m·s/rad are the totals at 40:1, its own gear.
    let s = ReachSetup::packaged();
    let d = s.damper.drivetrain;
    assert_eq!(
        (d.rotor_inertia, d.rotor_friction, d.plant_includes_rotor_at),
        (J_R, B_R, 40.0)
    );
    assert_eq!(s.planning_plant(), s.plant);
    assert_eq!(s.execution_plant(), s.plant);
    assert_eq!(
        s.problem(Condition::Vsvd, 0.5, 0.0).unwrap().model.params,
        s.plant
    );
    assert_eq!(executed(&s).params, s.plant);
    // The link's own share: the rotor at 40:1 is 6.4e-4 of the 3.6e-3 kg·m².
    let link = d.link_only(&s.plant);
    assert!((link.inertia - (0.0036 - 1600.0 * J_R)).abs() < 1e-18);
    assert!((link.friction - (0.0077 - 1600.0 * B_R)).abs() < 1e-18);
    assert_eq!(
        (link.kappa, link.beta, link.b_lever),
        (s.plant.kappa, s.plant.beta, s.plant.b_lever)
    );
}

#[test]
fn the_drivetrain_defaults_are_the_circuit_rigs() {
    // J_r is the rig's rotor; b_r is the rig's output-shaft friction of two motors at its
    // 20:1, per motor, at the motor shaft.
    let rig = setup::CircuitSetup::packaged().rig;
    let d = ReachSetup::packaged().damper.drivetrain;
    assert_eq!(d.rotor_inertia, rig.rotor_inertia);
    let n = rig.motor.n_d;
    assert!((2.0 * n * n * d.rotor_friction - rig.friction).abs() < 1e-18);
}

#[test]
fn a_changed_gear_ratio_changes_only_the_reflected_part() {
    for (n_d, inertia, friction) in [
        (80.0, 0.0036 + 4800.0 * J_R, 0.0077 + 4800.0 * B_R),
        (20.0, 0.0036 - 1200.0 * J_R, 0.0077 - 1200.0 * B_R),
    ] {
        let s = with(&[("damper.circuit.n_d", n_d)]);
        let p = s.planning_plant();
        assert!((p.inertia - inertia).abs() < 1e-15, "{n_d}: {}", p.inertia);
        assert!(
            (p.friction - friction).abs() < 1e-15,
            "{n_d}: {}",
            p.friction
        );
        let rest = regen_core::models::maccepa::MaccepaParams {
            inertia: s.plant.inertia,
            friction: s.plant.friction,
            ..p
        };
        assert_eq!(rest, s.plant, "nothing else changes");
        assert_eq!(
            s.problem(Condition::Vsvd, 0.5, 0.0).unwrap().model.params,
            p
        );
        // Nothing is executed differently from what is planned.
        assert_eq!(s.execution_plant(), p);
        assert_eq!(executed(&s).params, p);
    }
    // Without a rotor the gear ratio changes the damper alone.
    let s = with(&[
        ("damper.circuit.n_d", 80.0),
        ("damper.drivetrain.rotor_inertia", 0.0),
        ("damper.drivetrain.rotor_friction", 0.0),
    ]);
    assert_eq!(s.planning_plant(), s.plant);
}

#[test]
fn the_executed_plant_follows_its_own_gear_ratio_and_overrides() {
    let base = ReachSetup::packaged();
    let at = |n_d: f64, inertia: f64| {
        let mut p = base.plant;
        p.inertia = inertia + (n_d * n_d - 1600.0) * J_R;
        p.friction = base.plant.friction + (n_d * n_d - 1600.0) * B_R;
        p
    };
    // An executed damper geared at 80:1, by value and by factor; the planner keeps 40:1.
    for s in [
        with(&[("execution.damper.n_d", 80.0)]),
        with(&[("execution.damper_scale.n_d", 2.0)]),
    ] {
        assert_eq!(s.planning_plant(), base.plant);
        assert_eq!(s.execution_plant(), at(80.0, 0.0036));
        assert_eq!(executed(&s).params, at(80.0, 0.0036));
        assert_eq!(
            executed(&s).damper.d2_bar,
            4.0 * base.damper.module().unwrap().d2_bar
        );
    }
    // A heavier link (the total at n_ref): as given at 40:1, plus the rotor at 80:1.
    let s = with(&[("execution.plant.inertia", 0.0045)]);
    assert_eq!(executed(&s).params.inertia, 0.0045);
    let s = with(&[
        ("execution.plant.inertia", 0.0045),
        ("execution.damper.n_d", 80.0),
    ]);
    assert_eq!(executed(&s).params, at(80.0, 0.0045));
    let s = with(&[("execution.plant_scale.inertia", 1.25)]);
    assert_eq!(executed(&s).params.inertia, 0.0036 * 1.25);
    // A warm motor (k_t only) leaves the mechanics exactly as planned.
    let s = with(&[("execution.damper_scale.k_t", 0.85)]);
    assert_eq!(executed(&s).params, base.plant);
}

#[test]
fn a_rotor_at_n_d_is_a_plant_of_inertia_i_plus_j_r_n_d_squared() {
    // Link-only plant fields (n_ref = 0): the rotor adds J_r n_d² and b_r n_d² exactly, so
    // the movements are bit for bit those of a plant without rotor of that inertia and
    // friction (and the damper is the same at the same n_d).
    let n_d = 60.0;
    let (i, b) = (0.003, 0.007);
    let bare = trial(
        &with(&[
            ("damper.circuit.n_d", n_d),
            ("plant.inertia", i),
            ("plant.friction", b),
            ("damper.drivetrain.plant_includes_rotor_at", 0.0),
            ("damper.drivetrain.rotor_inertia", 0.0),
            ("damper.drivetrain.rotor_friction", 0.0),
        ]),
        &[0.8],
    );
    for (j_r, b_r) in [(J_R, 0.0), (0.0, 4.0 * B_R), (J_R, B_R)] {
        let rotor = with(&[
            ("damper.circuit.n_d", n_d),
            ("plant.inertia", i),
            ("plant.friction", b),
            ("damper.drivetrain.plant_includes_rotor_at", 0.0),
            ("damper.drivetrain.rotor_inertia", j_r),
            ("damper.drivetrain.rotor_friction", b_r),
        ]);
        let plain = with(&[
            ("damper.circuit.n_d", n_d),
            ("plant.inertia", i + n_d * n_d * j_r),
            ("plant.friction", b + n_d * n_d * b_r),
            ("damper.drivetrain.rotor_inertia", 0.0),
            ("damper.drivetrain.rotor_friction", 0.0),
        ]);
        assert_eq!(rotor.planning_plant(), plain.planning_plant());
        let (a, c) = (trial(&rotor, &[0.8]), trial(&plain, &[0.8]));
        assert_eq!(a[0].trajectory.states, c[0].trajectory.states);
        assert_eq!(a[0].trajectory.energies, c[0].trajectory.energies);
        assert_eq!(a[0].cost, c[0].cost);
        // The rotor matters: a plant without it moves otherwise.
        assert_ne!(a[0].trajectory.states, bare[0].trajectory.states);
    }
}

/// A servo-rich control sequence: steps in u1 and u2, u3 switching across u_r.
fn busy_controls(n: usize) -> Vec<Vector3<f64>> {
    (0..n)
        .map(|k| {
            let t = k as f64 * 0.02;
            Vector3::new(
                if t < 0.4 { 0.9 } else { -0.6 },
                if t < 0.7 { 1.0 } else { 0.2 },
                0.5 + 0.45 * (9.0 * t).sin(),
            )
        })
        .collect()
}

#[test]
fn the_rotors_friction_is_dissipated_not_regenerated() {
    // At 80:1 the rotor's friction at the joint is 6400 b_r = 8e-4 N·m·s/rad (10 % of b).
    let s = with(&[("damper.circuit.n_d", 80.0)]);
    let p = s.planning_plant();
    let m = s.problem(Condition::Vsvd, 0.5, 0.0).unwrap().model;
    let reflected = 6400.0 * B_R;
    let link = s.damper.drivetrain.link_only(&s.plant);
    assert!((p.friction - (link.friction + reflected)).abs() < 1e-15);
    // Per sample: the friction flow carries n_d² b_r q̇² more than the link's own; the
    // damper's and the store's flows are those of the damper alone.
    let without = Maccepa::new(
        regen_core::models::maccepa::MaccepaParams {
            friction: link.friction,
            inertia: link.inertia,
            ..p
        },
        m.damper,
    )
    .unwrap();
    let x = SVector::<f64, 6>::from([0.3, 2.0, 0.5, 0.6, 1.0, -0.5]);
    for u3 in [0.2, 0.5, 0.9] {
        let u = Vector3::new(0.4, 0.5, u3);
        let (a, c) = (m.powers(&x, &u), without.powers(&x, &u));
        assert!((a[flow::P_FRICTION] - c[flow::P_FRICTION] - reflected * 4.0).abs() < 1e-15);
        for i in [
            flow::P_DAMPER,
            flow::P_REGE,
            flow::P_OUT,
            flow::P_IN1,
            flow::P_IN2,
        ] {
            assert_eq!(a[i], c[i], "flow {i}");
        }
    }
    // Over a movement the books close with the rotor's inertia and friction in them.
    let rk4 = Rk4::new(0.02, 5).unwrap();
    let x0 = s.x0();
    let traj = simulate(&m, &rk4, &x0, &busy_controls(75)).unwrap();
    let e = traj.total_energy();
    let xf = traj.final_state();
    let scale = e[flow::P_IN1].abs() + e[flow::P_IN2].abs();
    assert!(scale > 1e-2, "the movement must move energy: {scale}");
    let ke = |x: &SVector<f64, 6>| 0.5 * p.inertia * x[1] * x[1];
    let balance = e[flow::P_OUT] - e[flow::P_DAMPER] - e[flow::P_FRICTION];
    assert!(
        (ke(&xf) - ke(&x0) - balance).abs() < 1e-5 * scale,
        "ΔE_k = {} vs ∫(P_out − P_damper − P_friction) = {balance}",
        ke(&xf) - ke(&x0)
    );
    // The link-only inertia would not close it (the rotor's kinetic energy is real).
    let ke_link = |x: &SVector<f64, 6>| 0.5 * link.inertia * x[1] * x[1];
    assert!((ke_link(&xf) - ke_link(&x0) - balance).abs() > 1e-3 * (ke(&xf) - ke(&x0)).abs());
    // The rotor's friction took its share, none of which reached the store.
    let rotor_share = e[flow::P_FRICTION] * reflected / p.friction;
    assert!(rotor_share > 1e-4 * scale, "{rotor_share}");
    assert!(e[flow::P_REGE] <= m.damper.alpha * e[flow::P_DAMPER] + 1e-12);
}

fn replaced(changes: &[(&str, f64)]) -> regen_core::Result<ReachSetup> {
    setup::replace(
        &ReachSetup::packaged(),
        changes
            .iter()
            .map(|(p, v)| (p.to_string(), Value::Float(*v)))
            .collect(),
    )
}

/// Refused with a config error whose message starts with `lead` and contains `needle`.
fn refused(changes: &[(&str, f64)], lead: &str, needle: &str) {
    let e = replaced(changes).expect_err(&format!("{changes:?} was accepted"));
    assert!(
        matches!(&e, RegenError::Config(m) if m.starts_with(lead) && m.contains(needle)),
        "{changes:?}: {e}"
    );
}

#[test]
fn drivetrain_values_that_leave_no_link_are_refused_naming_the_field() {
    // 40² · 2.5e-6 = 0.004 > 0.0036: the link would have no inertia of its own. The
    // message gives the rotor's share and what is left.
    let j = 2.5e-6;
    refused(
        &[("damper.drivetrain.rotor_inertia", j)],
        "damper.drivetrain.rotor_inertia: plant.inertia = 0.0036 is the total at n_ref",
        &format!(
            "holds n_ref² · damper.drivetrain.rotor_inertia = {} of the rotor, which leaves the link {}; the link's own inertia must be > 0",
            40.0 * 40.0 * j,
            0.0036 + (0.0 - 1600.0) * j
        ),
    );
    let b = 0.0077 / 1600.0 * 1.01;
    refused(
        &[("damper.drivetrain.rotor_friction", b)],
        "damper.drivetrain.rotor_friction: plant.friction = 0.0077",
        &format!(
            "= {} of the rotor, which leaves the link {}; the link's own friction must be >= 0",
            1600.0 * b,
            0.0077 + (0.0 - 1600.0) * b
        ),
    );
    refused(
        &[("plant.inertia", 0.0006)],
        "damper.drivetrain.rotor_inertia",
        "plant.inertia = 0.0006",
    );
    // An executed plant's override names itself.
    refused(
        &[("execution.plant.inertia", 0.0006)],
        "execution.plant.inertia: execution.plant.inertia = 0.0006 is the total",
        "damper.drivetrain.rotor_inertia",
    );
    refused(
        &[("execution.plant_scale.friction", 0.01)],
        "execution.plant_scale.friction: ",
        "leaves the link",
    );
    // Exactly no link (every number exact in binary): refused for the inertia, which must
    // be > 0; a friction of exactly 0 is a frictionless link, accepted. (The gear at n_ref,
    // so that the joint keeps the measured 0.25: at 40:1 the rotor's 1596 × 0.0625 N·m·s/rad
    // would hold the link still, which is refused for that.)
    let exact = |field: &str| {
        vec![
            (format!("plant.{field}"), Value::Float(0.25)),
            ("damper.circuit.n_d".to_string(), Value::Float(2.0)),
            (
                "damper.drivetrain.plant_includes_rotor_at".to_string(),
                Value::Float(2.0),
            ),
            (
                format!("damper.drivetrain.rotor_{field}"),
                Value::Float(0.0625),
            ),
        ]
    };
    let e = setup::replace(&ReachSetup::packaged(), exact("inertia")).unwrap_err();
    assert!(e.to_string().contains("leaves the link 0;"), "{e}");
    let s = setup::replace(&ReachSetup::packaged(), exact("friction")).unwrap();
    assert_eq!(s.damper.drivetrain.link_only(&s.plant).friction, 0.0);
    for field in ["rotor_inertia", "rotor_friction", "plant_includes_rotor_at"] {
        let path = format!("damper.drivetrain.{field}");
        refused(&[(&path, -1e-9)], &path, ">= 0");
        refused(&[(&path, f64::NAN)], &path, "finite");
        refused(&[(&path, f64::INFINITY)], &path, "finite");
    }
    // A rotor whose reflected inertia overflows, in the planned plant and in the executed
    // one alone.
    refused(
        &[
            ("damper.drivetrain.plant_includes_rotor_at", 0.0),
            ("damper.drivetrain.rotor_inertia", 1e306),
        ],
        "damper.drivetrain at damper.circuit.n_d = 40: plant.inertia = inf",
        "finite",
    );
    let big = [
        ("damper.drivetrain.plant_includes_rotor_at", 0.0),
        ("damper.drivetrain.rotor_inertia", 1e300),
    ];
    // (Finite at 40:1, 1.6e303 kg·m², but a link that heavy cannot move: refused for that,
    // after the executed plant's own checks below.)
    let e = replaced(&big).unwrap_err().to_string();
    assert!(e.contains("the link cannot move"), "{e}");
    refused(
        &[big[0], big[1], ("execution.damper.n_d", 1e5)],
        "damper.drivetrain at the executed n_d = 100000: execution.plant.inertia = inf",
        "finite",
    );
    // Just inside the edges: accepted.
    for changes in [
        &[("damper.drivetrain.rotor_inertia", 2.2e-6)][..],
        &[("damper.drivetrain.rotor_friction", 0.99 * 0.0077 / 1600.0)][..],
        &[("damper.drivetrain.plant_includes_rotor_at", 0.0)][..],
        &[("damper.drivetrain.rotor_inertia", 0.0)][..],
        &[("plant.inertia", 0.00065)][..],
        &[("execution.plant.friction", 0.00021)][..],
    ] {
        replaced(changes).unwrap_or_else(|e| panic!("{changes:?} refused: {e}"));
    }
}
