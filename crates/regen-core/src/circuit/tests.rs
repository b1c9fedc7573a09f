//! Tests of the simulated circuit-test rig: the steady state against the theory, the
//! power balance, the commutation path, determinism and the readings' noise.

use super::*;

/// The packaged rig (`experiments/circuit_test.toml`).
fn rig() -> RigParams {
    use crate::setup::{CircuitSetup, Setup};
    CircuitSetup::packaged().rig
}

fn quiet(params: RigParams) -> RigParams {
    RigParams {
        noise_rel: 0.0,
        noise_abs: 0.0,
        ..params
    }
}

/// Fast switching, tiny inductance: the ideal-switching limit of the theory.
fn ideal() -> RigParams {
    quiet(RigParams {
        pwm_hz: 20_000.0,
        inductance: 1.0e-7,
        settle_time: 0.15,
        average_time: 0.05,
        ..rig()
    })
}

#[test]
fn defaults_validate_and_match_the_paper() {
    let p = rig();
    p.validate().unwrap();
    assert_eq!(
        (p.motor.k_t, p.motor.r_m, p.motor.r_l, p.motor.n_d),
        (0.0212, 21.2, 25.3, 20.0)
    );
    assert_eq!((p.v_bb, p.pwm_hz), (10.0, 490.0));
    assert!((p.total_inertia() - 3.2e-4).abs() < 1e-12);
}

#[test]
fn ideal_switching_limit_reproduces_the_theory() {
    let p = ideal();
    let module = p.module().unwrap();
    let (a, d2) = (module.alpha, module.d2_bar);
    let out = run_circuit_test(&p, &paper_commands(), 1, 7).unwrap();
    for r in &out {
        let (d_hat, p0_hat, p0_true) = (r.d_hat[0], r.p0_hat[0], r.p0_true[0]);
        if r.u == 0.0 {
            assert_eq!(d_hat, 0.0);
            assert_eq!(p0_true, 0.0);
            continue;
        }
        assert!(
            (d_hat / r.d_theory - 1.0).abs() < 1e-3,
            "u={} d_hat={d_hat} theory={}",
            r.u,
            r.d_theory
        );
        if r.p0_theory > 0.0 {
            assert!(
                (p0_true / r.p0_theory - 1.0).abs() < 2e-3,
                "u={} p0_true={p0_true} theory={}",
                r.u,
                r.p0_theory
            );
        } else {
            assert!(p0_true.abs() < 1e-9);
        }
        let ideal_hat = if r.d_d == 0.0 {
            a * d2 * r.d_r * r.d_r
        } else {
            a * d2 * (1.0 - r.d_d).powi(2)
        };
        if ideal_hat > 0.0 {
            assert!(
                (p0_hat / ideal_hat - 1.0).abs() < 3e-3,
                "u={} p0_hat={p0_hat} ideal={ideal_hat}",
                r.u
            );
        } else {
            assert!(p0_hat.abs() < 1e-9);
        }
        // The speed estimator agrees with the true mean speed (noise-free readings).
        assert!((r.omega_hat[0] / r.omega[0] - 1.0).abs() < 1e-6);
    }
    // P0_hat is not the theory off the end points: at u = 0.2 it is D_r² = 0.16 of the peak, not 0.4.
    let r = &out[2];
    assert!(
        (r.p0_hat[0] / r.p0_theory - 0.4).abs() < 0.01,
        "{}",
        r.p0_hat[0] / r.p0_theory
    );
}

#[test]
fn extremely_stiff_circuit_is_stable() {
    // L/R = 2e-11 s against a 2 ms PWM period: an explicit step would need ~1e8 steps per period.
    let p = quiet(RigParams {
        inductance: 1.0e-9,
        settle_time: 0.2,
        average_time: 0.05,
        ..rig()
    });
    for r in run_circuit_test(&p, &[0.1, 0.5, 0.8], 1, 0).unwrap() {
        assert!(
            (r.d_hat[0] / r.d_theory - 1.0).abs() < 1e-4,
            "u={} {} vs {}",
            r.u,
            r.d_hat[0],
            r.d_theory
        );
        assert!(
            (r.p0_true[0] / r.p0_theory - 1.0).abs() < 1e-4,
            "u={} {} vs {}",
            r.u,
            r.p0_true[0],
            r.p0_theory
        );
    }
}

#[test]
fn power_balance_closes() {
    for params in [
        rig(),
        quiet(RigParams {
            inductance: 0.05,
            ..rig()
        }),
        ideal(),
    ] {
        for &u in &[0.0, 0.2, 0.5, 0.7, 1.0] {
            let tr = simulate_rig(&params, u, 2).unwrap();
            for w in &tr.windows {
                let m = params.motor;
                let supplied = params.v_bb * w.i1;
                let dissipated = w.i1_sq * m.r_m
                    + w.i2_sq * m.r_m
                    + w.load_power
                    + w.commutation_loss
                    + params.friction * w.omega_sq;
                let stored = (w.stored_energy_end - w.stored_energy_start) / w.duration;
                // Exact integrals: the balance closes to rounding (relative to the driver's
                // stall power; the stiff L = 1e-7 case loses a few digits), stored energy
                // included ...
                let scale = params.v_bb * params.v_bb / m.r_m;
                assert!(
                    (supplied - dissipated - stored).abs() < 1e-8 * scale,
                    "L={} u={u}: {supplied} vs {dissipated} + {stored}",
                    params.inductance
                );
                // ... and in steady state the stored energy no longer changes.
                assert!(
                    (supplied - dissipated).abs() < 1e-4 * supplied,
                    "L={} u={u}",
                    params.inductance
                );
                let k = params.emf_constant();
                assert!(w.i_r <= w.i2 + 1e-15 && w.i_r >= 0.0);
                assert!(w.omega > 0.0 && k * w.omega < params.v_bb);
            }
        }
    }
}

#[test]
fn commutation_path_is_modelled() {
    // With L/R comparable to the off interval, the current keeps flowing into the store
    // after the load switch opens: the load current exceeds the load-on share alone.
    let p = quiet(RigParams {
        inductance: 0.02,
        blocking_voltage: 0.0,
        diode_drop: 5.0,
        ..rig()
    });
    let w = simulate_rig(&p, 0.25, 1).unwrap().windows[0];
    assert!(w.commutation_loss > 0.0);
    assert!(
        (w.i_r - w.i2).abs() < 1e-15,
        "no short switch: all damper current goes to the store"
    );
    // With the default blocking voltage the commutation is fast and its loss small.
    let q = quiet(RigParams {
        inductance: 0.02,
        ..rig()
    });
    let v = simulate_rig(&q, 0.25, 1).unwrap().windows[0];
    assert!(v.commutation_loss > 0.0 && v.commutation_loss < w.commutation_loss);
    // The plain body-diode model (no blocking voltage, a 1 V drop): the current never
    // decays, so the load switch cannot interrupt it and d loses its modulation.
    let plain = quiet(RigParams {
        blocking_voltage: 0.0,
        ..rig()
    });
    let out = run_circuit_test(&plain, &[0.1, 0.3], 1, 0).unwrap();
    let d2 = plain.module().unwrap().d2_bar;
    for r in &out {
        assert!(
            r.d_hat[0] > 0.7 * d2,
            "u={} d_hat={} d2_bar={d2}",
            r.u,
            r.d_hat[0]
        );
    }
}

#[test]
fn large_inductance_moves_the_curves_away_from_theory() {
    // L/(R_m + R_l) = 2.2 ms, about one PWM period at 490 Hz.
    let p = quiet(RigParams {
        inductance: 0.1,
        ..rig()
    });
    let out = run_circuit_test(&p, &[0.2, 0.5, 0.75], 1, 1).unwrap();
    // Regenerative region: the current never reaches its load value within D_r·T.
    let r = &out[0];
    assert!(
        r.d_hat[0] < 0.5 * r.d_theory,
        "u=0.2: {} vs {}",
        r.d_hat[0],
        r.d_theory
    );
    assert!(r.p0_true[0] < 0.5 * r.p0_theory);
    // Hybrid region: the current hardly ripples, so d follows 1/(R_m + (1 − D_d) R_l),
    // not the linear blend of the two topologies.
    let h = &out[2];
    let k2 = (p.motor.n_d * p.motor.k_t).powi(2);
    let smooth = k2 / (p.motor.r_m + (1.0 - h.d_d) * p.motor.r_l);
    assert!(
        h.d_hat[0] < 0.93 * h.d_theory,
        "u=0.75: {} vs {}",
        h.d_hat[0],
        h.d_theory
    );
    assert!(
        (h.d_hat[0] / smooth - 1.0).abs() < 0.05,
        "{} vs {smooth}",
        h.d_hat[0]
    );
    // The default inductance (1 mH) stays close to the ideal limit.
    let q = quiet(rig());
    let near = run_circuit_test(&q, &[0.2, 0.75], 1, 1).unwrap();
    for r in &near {
        assert!(
            (r.d_hat[0] / r.d_theory - 1.0).abs() < 0.05,
            "u={} {} vs {}",
            r.u,
            r.d_hat[0],
            r.d_theory
        );
    }
}

#[test]
fn deterministic_and_seeded() {
    let p = RigParams {
        settle_time: 0.1,
        average_time: 0.05,
        ..rig()
    };
    let u = [0.0, 0.3, 0.6, 1.0];
    let a = run_circuit_test(&p, &u, 3, 42).unwrap();
    let b = run_circuit_test(&p, &u, 3, 42).unwrap();
    assert_eq!(a, b);
    let c = run_circuit_test(&p, &u, 3, 43).unwrap();
    assert_ne!(a[1].d_hat, c[1].d_hat);
    assert_eq!(
        a[1].p0_true, c[1].p0_true,
        "the noise-free quantities do not depend on the seed"
    );
    // Repetitions differ (fresh noise per repetition).
    assert_ne!(a[1].d_hat[0], a[1].d_hat[1]);
    let pool = crate::pipeline::pool(1).unwrap();
    let single = pool.install(|| run_circuit_test(&p, &u, 3, 42)).unwrap();
    assert_eq!(a, single);
    // A command's results do not depend on which other commands are run beside it at the same index.
    let alone = run_circuit_test(&p, &u[..2], 3, 42).unwrap();
    assert_eq!(alone[1], a[1]);
}

#[test]
fn noise_has_the_stated_size() {
    let p = RigParams {
        settle_time: 0.1,
        average_time: 0.01,
        ..rig()
    };
    let out = run_circuit_test(&p, &[0.5], 400, 3).unwrap();
    let tr = simulate_rig(&p, 0.5, 400).unwrap();
    let errs: Vec<f64> = out[0]
        .currents
        .iter()
        .zip(&tr.windows)
        .map(|(c, w)| c[1] - w.i2)
        .collect();
    let (mean, std) = mean_std(&errs);
    let sigma = p.noise_rel * tr.windows[0].i2 + p.noise_abs;
    assert!(mean.abs() < 4.0 * sigma / 20.0, "{mean} {sigma}");
    assert!((std / sigma - 1.0).abs() < 0.15, "{std} {sigma}");
}

#[test]
fn paper_sweep_runs_fast_and_peaks_at_switch_over() {
    let p = rig();
    let t0 = std::time::Instant::now();
    let out = run_circuit_test(&p, &paper_commands(), 10, 2024).unwrap();
    let dt = t0.elapsed();
    eprintln!("11 x 10 sweep (default rig): {dt:?}");
    assert_eq!(out.len(), 11);
    let (peak, _) = out
        .iter()
        .enumerate()
        .map(|(i, r)| (i, r.p0_hat_mean_std().0))
        .fold(
            (0, f64::MIN),
            |acc, (i, v)| if v > acc.1 { (i, v) } else { acc },
        );
    assert_eq!(peak, 5, "P0_hat peaks at u = u_r = 0.5");
    for w in out.windows(2) {
        assert!(
            w[1].d_hat_mean_std().0 > w[0].d_hat_mean_std().0,
            "d_hat increases with u"
        );
    }
    for r in &out[1..] {
        let (m, s) = r.d_hat_mean_std();
        assert!(s > 0.0 && s < 0.05 * m, "u={} {m} ± {s}", r.u);
    }
}

#[test]
fn rejects_bad_input() {
    let p = rig();
    assert!(matches!(
        run_circuit_test(&p, &[0.5], 0, 0),
        Err(RegenError::InvalidInput(_))
    ));
    for u in [f64::NAN, -0.1, 1.1, f64::INFINITY] {
        assert!(
            matches!(
                run_circuit_test(&p, &[0.2, u], 1, 0),
                Err(RegenError::InvalidParameter { .. })
            ),
            "{u}"
        );
        assert!(simulate_rig(&p, u, 1).is_err());
    }
    let bad = [
        RigParams {
            inductance: 0.0,
            ..p
        },
        RigParams {
            inductance: f64::NAN,
            ..p
        },
        RigParams {
            rotor_inertia: -1.0,
            ..p
        },
        RigParams {
            gear_inertia: -1e-6,
            ..p
        },
        RigParams {
            friction: f64::INFINITY,
            ..p
        },
        RigParams { pwm_hz: 0.0, ..p },
        RigParams { pwm_hz: 1e12, ..p },
        RigParams { v_bb: -10.0, ..p },
        RigParams {
            diode_drop: -0.1,
            ..p
        },
        RigParams {
            blocking_voltage: f64::NAN,
            ..p
        },
        RigParams {
            settle_time: -1.0,
            ..p
        },
        RigParams {
            average_time: 0.0,
            ..p
        },
        RigParams {
            noise_rel: -0.01,
            ..p
        },
        RigParams {
            noise_abs: f64::NAN,
            ..p
        },
        RigParams {
            switch_over: SwitchOver::At(1.0),
            ..p
        },
        RigParams {
            motor: MotorCircuit {
                r_l: 0.0,
                ..p.motor
            },
            ..p
        },
    ];
    for b in &bad {
        assert!(
            matches!(b.validate(), Err(RegenError::InvalidParameter { .. })),
            "{b:?}"
        );
        assert!(run_circuit_test(b, &[0.5], 1, 0).is_err());
    }
    assert!(run_circuit_test(&p, &[], 1, 0).unwrap().is_empty());
}

/// `cargo test --release -p regen-core print_sweeps -- --ignored --nocapture`
#[test]
#[ignore = "prints tables for reports"]
fn print_sweeps() {
    let cases = [
        ("default (L = 1 mH, 490 Hz)", rig()),
        (
            "L = 10 mH",
            RigParams {
                inductance: 0.01,
                ..rig()
            },
        ),
        (
            "L = 0.1 H",
            RigParams {
                inductance: 0.1,
                ..rig()
            },
        ),
        (
            "plain body diode (blocking_voltage = 0)",
            RigParams {
                blocking_voltage: 0.0,
                ..rig()
            },
        ),
    ];
    for (name, p) in cases {
        let t0 = std::time::Instant::now();
        let out = run_circuit_test(&p, &paper_commands(), 10, 2024).unwrap();
        println!("{name}: 11 x 10 sweep in {:?}", t0.elapsed());
        println!(
            "   u   D_r   D_d   d_theory   d_hat(mean±std)      p0_theory  p0_hat(mean±std)     p0_true    omega"
        );
        for r in &out {
            let (dm, ds) = r.d_hat_mean_std();
            let (pm, ps) = r.p0_hat_mean_std();
            println!(
                "{:4.1} {:5.2} {:5.2} {:9.3e} {:9.3e}±{:8.2e} {:9.3e} {:9.3e}±{:8.2e} {:9.3e} {:7.3}",
                r.u,
                r.d_r,
                r.d_d,
                r.d_theory,
                dm,
                ds,
                r.p0_theory,
                pm,
                ps,
                r.p0_true_mean_std().0,
                mean_std(&r.omega).0
            );
        }
    }
}
