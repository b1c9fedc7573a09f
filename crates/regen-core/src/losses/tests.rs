//! The loss terms: their laws at known numbers, the energy balances they keep, and the
//! model's Jacobians against finite differences with each term on (MODEL.md §9).

use nalgebra::{SMatrix, SVector, Vector3};

use super::*;
use crate::damping::{DampingModule, Scheme, SwitchOver};
use crate::integrator::Rk4;
use crate::models::maccepa::{Control, Maccepa, State, flow};
use crate::models::{Dynamics, EnergyFlows};
use crate::setup::{ReachSetup, Setup};
use crate::simulate::simulate;

fn servo(regenerative: bool) -> ServoDrive {
    ServoDrive {
        k_s: 0.012,
        r_s: 6.0,
        n_s: 300.0,
        eta_s: 0.6,
        regenerative,
    }
}

fn coulomb() -> Coulomb {
    Coulomb {
        link: 0.01,
        rotor: 0.0005,
        speed: 0.05,
    }
}

fn storage(width: f64) -> Storage {
    Storage {
        voltage: 1.0,
        diode_drop: 0.3,
        efficiency: 0.9,
        width,
    }
}

/// The packaged MACCEPA-VD with `losses` and the damper scheme `scheme`.
fn model_with(losses: Losses, scheme: Scheme) -> Maccepa {
    let s = ReachSetup::packaged();
    let c = s.damper.circuit;
    let damper = DampingModule::from_circuit(&c, scheme, SwitchOver::At(0.5)).unwrap();
    Maccepa::new(s.planning_plant(), damper)
        .unwrap()
        .with_losses(LossTerms::new(&losses, c.k_t, c.r_m, c.r_l, c.n_d))
}

fn model(losses: Losses) -> Maccepa {
    model_with(losses, Scheme::Hybrid)
}

/// Controls that move the link fast in both directions and sweep `u3` over its range.
fn busy_controls(n: usize) -> Vec<Control> {
    (0..n)
        .map(|k| {
            let t = k as f64 * 0.02;
            Vector3::new(
                if t < 0.4 { 0.9 } else { -0.6 },
                if t < 0.7 {
                    std::f64::consts::FRAC_PI_3
                } else {
                    0.2
                },
                0.5 + 0.45 * (9.0 * t).sin(),
            )
        })
        .collect()
}

/// Simulates the busy movement and checks every balance of the books to 1e-5 relative;
/// returns the energies.
fn balances_close(m: &Maccepa) -> SVector<f64, { flow::COUNT }> {
    let x0 = State::from([0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_6, 0.0, 0.0]);
    let rk4 = Rk4::new(0.02, 5).unwrap();
    let traj = simulate(m, &rk4, &x0, &busy_controls(75)).unwrap();
    let e = traj.total_energy();
    let xf = traj.final_state();
    let scale = e[flow::P_IN1].abs() + e[flow::P_IN2].abs();
    assert!(scale > 1e-2, "the test movement must move energy: {scale}");
    let close = |what: &str, a: f64, b: f64| {
        assert!(
            (a - b).abs() < 1e-5 * scale,
            "{what}: {a} vs {b} (scale {scale})"
        );
    };
    let es = |x: &State| m.spring_at(x).energy;
    close(
        "spring",
        es(&xf) - es(&x0),
        e[flow::P_IN1] + e[flow::P_IN2] - e[flow::P_OUT],
    );
    let ke = |x: &State| 0.5 * m.params.inertia * x[1] * x[1];
    close(
        "link",
        ke(&xf) - ke(&x0),
        e[flow::P_OUT] - e[flow::P_DAMPER] - e[flow::P_FRICTION] - e[flow::P_COULOMB],
    );
    close(
        "damper",
        m.losses.eta_g * e[flow::P_DAMPER],
        e[flow::P_REGE] + e[flow::P_RECTIFIER] + e[flow::P_CHARGING] + e[flow::P_CIRCUIT_COPPER],
    );
    close(
        "damper gearbox",
        e[flow::P_DAMPER_GEAR],
        (1.0 - m.losses.eta_g) * e[flow::P_DAMPER],
    );
    if m.losses.servo.is_some() {
        close(
            "servos",
            e[flow::P_EL],
            e[flow::P_IN1]
                + e[flow::P_IN2]
                + e[flow::P_SERVO_COPPER]
                + e[flow::P_SERVO_GEAR]
                + e[flow::P_SERVO_DRIVER],
        );
    }
    for k in [
        flow::P_REGE,
        flow::P_DAMPER,
        flow::P_SERVO_COPPER,
        flow::P_SERVO_GEAR,
        flow::P_SERVO_DRIVER,
        flow::P_DAMPER_GEAR,
        flow::P_COULOMB,
        flow::P_RECTIFIER,
        flow::P_CHARGING,
        flow::P_CIRCUIT_COPPER,
    ] {
        assert!(
            e[k] >= -1e-12,
            "{} = {} must not be negative",
            Maccepa::NAMES[k],
            e[k]
        );
    }
    e
}

#[test]
fn without_losses_the_books_balance_and_the_new_columns_are_zero() {
    let e = balances_close(&model(Losses::default()));
    for k in [
        flow::P_EL,
        flow::P_SERVO_COPPER,
        flow::P_SERVO_GEAR,
        flow::P_SERVO_DRIVER,
        flow::P_DAMPER_GEAR,
        flow::P_COULOMB,
        flow::P_RECTIFIER,
        flow::P_CHARGING,
    ] {
        assert_eq!(e[k], 0.0, "{}", Maccepa::NAMES[k]);
    }
    assert!(e[flow::P_CIRCUIT_COPPER] > 0.0);
}

#[test]
fn servo_electrics_balance_and_cost_more_than_the_mechanical_work() {
    for regenerative in [false, true] {
        let e = balances_close(&model(Losses {
            servo: Some(servo(regenerative)),
            ..Default::default()
        }));
        assert!(e[flow::P_SERVO_COPPER] > 0.0 && e[flow::P_SERVO_GEAR] > 0.0);
        // The supply pays at least the positive mechanical work (regenerative or not).
        assert!(e[flow::P_EL] > e[flow::P_IN1] + e[flow::P_IN2]);
        if regenerative {
            assert_eq!(e[flow::P_SERVO_DRIVER], 0.0);
        } else {
            assert!(e[flow::P_EL] >= e[flow::P_IN_POS]);
        }
    }
}

#[test]
fn a_servo_holding_a_torque_pays_only_copper_and_one_driven_back_gets_the_gears_share() {
    let s = servo(false);
    let i = 0.5 / (s.n_s * s.eta_s * s.k_s);
    let hold = s.powers(0.5, 0.0);
    assert!((hold.copper - s.r_s * i * i).abs() < 1e-15 && hold.gear == 0.0);
    assert_eq!((hold.electrical, hold.supply), (hold.copper, hold.copper));
    // Driven back at 2 rad/s with 0.5 N·m against it: the motor sees η·τ/n.
    let back = s.powers(0.5, -2.0);
    let i = 0.5 * s.eta_s / (s.n_s * s.k_s);
    let want = s.k_s * s.n_s * -2.0 * i + s.r_s * i * i;
    assert!((back.electrical - want).abs() < 1e-12 && want < 0.0);
    assert!((back.gear - (1.0 - s.eta_s) * 1.0).abs() < 1e-12);
    assert_eq!(back.supply, 0.0);
    assert_eq!(servo(true).powers(0.5, -2.0).supply, back.electrical);
    // The smoothed law tends to the exact one away from P = 0.
    for (p, t) in [(0.3, 0.5), (-0.4, 0.2)] {
        let exact = s.electrical(p, t, 0.0).value;
        let smooth = s.electrical(p, t, 1e-6).value;
        assert!((exact - smooth).abs() < 1e-9, "{exact} vs {smooth}");
    }
}

#[test]
fn the_servo_law_matches_finite_differences() {
    let s = servo(false);
    let h = 1e-6;
    for (p, t) in [(0.3, 0.5), (-0.4, 0.2), (0.01, -0.7)] {
        let v = s.electrical(p, t, 0.05);
        let fp = |p: f64, t: f64| s.electrical(p, t, 0.05);
        let dp = (fp(p + h, t).value - fp(p - h, t).value) / (2.0 * h);
        let dt = (fp(p, t + h).value - fp(p, t - h).value) / (2.0 * h);
        let dpp = (fp(p + h, t).d_p - fp(p - h, t).d_p) / (2.0 * h);
        let dpt = (fp(p, t + h).d_p - fp(p, t - h).d_p) / (2.0 * h);
        let dtt = (fp(p, t + h).d_t - fp(p, t - h).d_t) / (2.0 * h);
        for (a, b) in [
            (v.d_p, dp),
            (v.d_t, dt),
            (v.d_pp, dpp),
            (v.d_pt, dpt),
            (v.d_tt, dtt),
        ] {
            assert!(
                (a - b).abs() < 1e-6 * (1.0 + b.abs()),
                "{a} vs {b} at ({p}, {t})"
            );
        }
    }
}

#[test]
fn the_damper_gearbox_amplifies_the_damping_and_keeps_the_circuits_regeneration() {
    let eta = 0.8;
    let lossless = model(Losses::default());
    let m = model(Losses {
        gear_efficiency: Some(eta),
        ..Default::default()
    });
    for u3 in [0.2, 0.7] {
        let (a, b) = (lossless.link_coefficients(u3), m.link_coefficients(u3));
        assert!((b.d - a.d / eta).abs() < 1e-15 && b.p0 == a.p0);
        assert_eq!(m.rege_power(u3, 1.5), lossless.rege_power(u3, 1.5));
    }
    let e = balances_close(&m);
    assert!(e[flow::P_DAMPER_GEAR] > 0.01 * e[flow::P_DAMPER]);
}

#[test]
fn coulomb_friction_balances_and_reflects_the_rotor_through_the_gear() {
    let m = model(Losses {
        coulomb: Some(coulomb()),
        ..Default::default()
    });
    let c = m.losses.coulomb.unwrap();
    assert!((c.torque - (0.01 + 40.0 * 0.0005)).abs() < 1e-15);
    let e = balances_close(&m);
    assert!(e[flow::P_COULOMB] > 1e-3, "{}", e[flow::P_COULOMB]);
    // Far above v_c the law is the constant torque τ_c·sign(q̇).
    let f = coulomb_torque(0.03, 0.05, 2.0);
    assert!((f[0] - 0.03).abs() < 1e-15 && f[1] < 1e-15);
}

#[test]
fn the_storage_threshold_blocks_slow_braking_and_gives_the_circuit_law_above_it() {
    let m = model_with(
        Losses {
            storage: Some(storage(0.0)),
            ..Default::default()
        },
        Scheme::Regenerative,
    );
    let b = m.losses.storage.unwrap();
    let s = ReachSetup::packaged().damper.circuit;
    let (k, r, v0) = (s.n_d * s.k_t, s.r_m + s.r_l, 1.0 + 2.0 * 0.3);
    // Below the threshold nothing flows: no braking, nothing stored.
    let slow = 0.9 * v0 / k;
    assert_eq!(m.damper_torque(1.0, slow)[0], 0.0);
    assert_eq!(m.rege_power(1.0, -slow).value, 0.0);
    // Above it: I = (k|q̇| − V0)/R, the torque k·I, the stored power η_c V_s I.
    for qdot in [3.0, -3.0] {
        let i = (k * 3.0 - v0) / r;
        let t = m.damper_torque(1.0, qdot)[0];
        assert!((t - qdot.signum() * k * i).abs() < 1e-12, "{t}");
        assert!((m.rege_power(1.0, qdot).value - 0.9 * 1.0 * i).abs() < 1e-12);
        assert!((b.at(qdot).current[0] - i).abs() < 1e-12);
    }
    // With no voltage and no diodes the branch is the resistor store's damping n²k²/R.
    let zero = model(Losses {
        storage: Some(Storage {
            voltage: 0.0,
            diode_drop: 0.0,
            efficiency: 1.0,
            width: 0.0,
        }),
        ..Default::default()
    });
    let lossless = model(Losses::default());
    for (u3, qdot) in [(0.3, 1.7), (0.8, -2.2)] {
        let (a, b) = (
            zero.damper_torque(u3, qdot)[0],
            lossless.damper_torque(u3, qdot)[0],
        );
        assert!((a - b).abs() < 1e-12 * b.abs(), "{a} vs {b}");
    }
}

#[test]
fn the_storage_law_balances_and_harvests_less_than_the_resistor_store() {
    let m = model(Losses {
        storage: Some(storage(0.0)),
        ..Default::default()
    });
    let e = balances_close(&m);
    let lossless = balances_close(&model(Losses::default()));
    assert!(e[flow::P_REGE] > 0.0 && e[flow::P_REGE] < lossless[flow::P_REGE]);
    assert!(e[flow::P_RECTIFIER] > 0.0 && e[flow::P_CHARGING] > 0.0);
}

#[test]
fn every_term_at_once_balances() {
    let m = model(Losses {
        servo: Some(servo(false)),
        gear_efficiency: Some(0.7),
        coulomb: Some(coulomb()),
        storage: Some(storage(0.0)),
    });
    balances_close(&m);
}

/// Deterministic sample points (an LCG keeps the test free of RNG crates); `q̇` avoids the
/// exact storage law's kinks where `exact`.
fn points(n: usize, threshold_speed: Option<f64>) -> Vec<(State, Control)> {
    let mut s = 11u64;
    let mut next = |lo: f64, hi: f64| {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((s >> 11) as f64 / (1u64 << 53) as f64)
    };
    (0..n)
        .map(|_| {
            let mut qdot = next(-4.0, 4.0);
            if threshold_speed.is_some_and(|v| (qdot.abs() - v).abs() < 0.05) {
                qdot += 0.1;
            }
            let x = State::from([
                next(-1.0, 1.0),
                qdot,
                next(-1.0, 1.0),
                next(0.0, 1.0),
                next(-5.0, 5.0),
                next(-5.0, 5.0),
            ]);
            let mut u3 = next(0.0, 1.0);
            if (u3 - 0.5).abs() < 0.01 {
                u3 += 0.05;
            }
            (x, Vector3::new(next(-1.0, 1.0), next(0.0, 1.0), u3))
        })
        .collect()
}

fn close<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    b: &SMatrix<f64, R, C>,
    tol: f64,
    what: &str,
) {
    for i in 0..R {
        for j in 0..C {
            let (x, y) = (a[(i, j)], b[(i, j)]);
            assert!(
                (x - y).abs() <= tol * (1.0 + y.abs()),
                "{what}[{i},{j}]: {x} vs {y}"
            );
        }
    }
}

/// `linearize` and the RK4 interval's Jacobians against central differences.
fn jacobians_match_differences(m: &Maccepa, pts: &[(State, Control)]) {
    let rk4 = Rk4::new(0.02, 5).unwrap();
    let h = 1e-6;
    for (x, u) in pts {
        let (f, a, b) = m.linearize(x, u);
        assert_eq!(f, m.derivative(x, u));
        let (xn, sx, su) = m.rk4_step_linearized(&rk4, x, u);
        assert_eq!(xn, m.rk4_step(&rk4, x, u));
        let mut fa = SMatrix::<f64, 6, 6>::zeros();
        let mut fsx = SMatrix::<f64, 6, 6>::zeros();
        for j in 0..6 {
            let mut d = State::zeros();
            d[j] = h;
            fa.set_column(
                j,
                &((m.derivative(&(x + d), u) - m.derivative(&(x - d), u)) / (2.0 * h)),
            );
            fsx.set_column(
                j,
                &((m.rk4_step(&rk4, &(x + d), u) - m.rk4_step(&rk4, &(x - d), u)) / (2.0 * h)),
            );
        }
        let mut fb = SMatrix::<f64, 6, 3>::zeros();
        let mut fsu = SMatrix::<f64, 6, 3>::zeros();
        for j in 0..3 {
            let mut d = Control::zeros();
            d[j] = h;
            fb.set_column(
                j,
                &((m.derivative(x, &(u + d)) - m.derivative(x, &(u - d))) / (2.0 * h)),
            );
            fsu.set_column(
                j,
                &((m.rk4_step(&rk4, x, &(u + d)) - m.rk4_step(&rk4, x, &(u - d))) / (2.0 * h)),
            );
        }
        close(&a, &fa, 1e-5, "∂f/∂x");
        close(&b, &fb, 1e-5, "∂f/∂u");
        close(&sx, &fsx, 1e-5, "∂x⁺/∂x");
        close(&su, &fsu, 1e-5, "∂x⁺/∂u");
    }
}

#[test]
fn jacobians_match_finite_differences_with_each_term() {
    let s = ReachSetup::packaged().damper.circuit;
    let v_threshold = (1.0 + 2.0 * 0.3) / (s.n_d * s.k_t);
    let cases = [
        (
            Losses {
                gear_efficiency: Some(0.8),
                ..Default::default()
            },
            None,
        ),
        (
            Losses {
                coulomb: Some(Coulomb {
                    speed: 0.5,
                    ..coulomb()
                }),
                ..Default::default()
            },
            None,
        ),
        (
            Losses {
                storage: Some(storage(0.05)),
                ..Default::default()
            },
            None,
        ),
        (
            Losses {
                storage: Some(storage(0.0)),
                ..Default::default()
            },
            Some(v_threshold),
        ),
        (
            Losses {
                servo: Some(servo(false)),
                gear_efficiency: Some(0.7),
                coulomb: Some(Coulomb {
                    speed: 0.5,
                    ..coulomb()
                }),
                storage: Some(storage(0.05)),
            },
            None,
        ),
    ];
    for (losses, avoid) in cases {
        for scheme in [Scheme::Hybrid, Scheme::Regenerative, Scheme::Dynamic] {
            jacobians_match_differences(&model_with(losses, scheme), &points(40, avoid));
        }
    }
}

#[test]
fn the_generic_path_reproduces_the_fast_one_when_the_nonlinear_terms_vanish() {
    // Coulomb friction of zero torque takes the generic RK4 paths with the lossless law.
    let fast = model(Losses::default());
    let generic = model(Losses {
        coulomb: Some(Coulomb {
            link: 0.0,
            rotor: 0.0,
            speed: 0.05,
        }),
        ..Default::default()
    });
    assert!(generic.losses.nonlinear());
    let rk4 = Rk4::new(0.02, 5).unwrap();
    for (x, u) in points(20, None) {
        let (a, b) = (
            fast.rk4_step_linearized(&rk4, &x, &u),
            generic.rk4_step_linearized(&rk4, &x, &u),
        );
        close(&b.0, &a.0, 1e-13, "x⁺");
        close(&b.1, &a.1, 1e-12, "∂x⁺/∂x");
        close(&b.2, &a.2, 1e-12, "∂x⁺/∂u");
    }
}

#[test]
fn invalid_loss_fields_are_refused_by_name() {
    let bad = [
        (
            Losses {
                gear_efficiency: Some(1.2),
                ..Default::default()
            },
            "gear_efficiency",
        ),
        (
            Losses {
                servo: Some(ServoDrive {
                    eta_s: 0.0,
                    ..servo(false)
                }),
                ..Default::default()
            },
            "servo.eta_s",
        ),
        (
            Losses {
                coulomb: Some(Coulomb {
                    speed: 0.0,
                    ..coulomb()
                }),
                ..Default::default()
            },
            "coulomb.speed",
        ),
        (
            Losses {
                storage: Some(Storage {
                    voltage: -1.0,
                    ..storage(0.0)
                }),
                ..Default::default()
            },
            "storage.voltage",
        ),
    ];
    for (l, name) in bad {
        let err = l.validate().unwrap_err().to_string();
        assert!(err.contains(name), "{err}");
    }
    assert!(Losses::default().validate().is_ok() && Losses::default().is_off());
}
