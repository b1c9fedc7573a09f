//! Tests of the damping module: the schemes' formulas and bounds, the kink and its
//! one-sided slopes, the derivatives against finite differences.

use super::*;

/// The paper's damper circuit (the packaged reaching set-up's) with gear ratio `n_d`.
fn circuit(n_d: f64) -> MotorCircuit {
    use crate::setup::{ReachSetup, Setup};
    MotorCircuit {
        n_d,
        ..ReachSetup::packaged().damper.circuit
    }
}

fn hardware(scheme: Scheme) -> DampingModule {
    DampingModule::from_circuit(&circuit(40.0), scheme, SwitchOver::At(0.5)).unwrap()
}

#[test]
fn hardware_bounds_match_the_spec() {
    let c = circuit(40.0);
    assert!((c.d1_bar() - 0.03392).abs() < 1e-5, "{}", c.d1_bar());
    assert!((c.d2_bar() - 0.015465).abs() < 1e-6, "{}", c.d2_bar());
    assert!((c.alpha() - 0.5441).abs() < 1e-4, "{}", c.alpha());
}

#[test]
fn scheme_formulas() {
    let c = circuit(40.0);
    let (d1, d2, a) = (c.d1_bar(), c.d2_bar(), c.alpha());
    for &u in &[0.0, 0.13, 0.5, 0.77, 1.0] {
        let dynm = hardware(Scheme::Dynamic).coefficients(u);
        assert!((dynm.d - d1 * u).abs() < 1e-15 && dynm.p0 == 0.0);
        let reg = hardware(Scheme::Regenerative).coefficients(u);
        assert!((reg.d - d2 * u).abs() < 1e-15 && (reg.p0 - a * d2 * u).abs() < 1e-15);
        let hyb = hardware(Scheme::Hybrid);
        let DutyCycles { d_r, d_d } = hyb.duty_cycles(u);
        let (er, ed) = if u <= 0.5 {
            (u / 0.5, 0.0)
        } else {
            (1.0, (u - 0.5) / 0.5)
        };
        assert!((d_r - er).abs() < 1e-15 && (d_d - ed).abs() < 1e-15);
        let h = hyb.coefficients(u);
        assert!((h.d - (d2 * er + a * d1 * ed)).abs() < 1e-15);
        assert!((h.p0 - a * d2 * (er - ed)).abs() < 1e-15);
    }
    // The shortcut d = d3·u does not hold with the hardware's u_r = 0.5 ...
    let h = hardware(Scheme::Hybrid).coefficients(0.5);
    assert!((h.d - d1 * 0.5).abs() > 1e-4);
    // ... but holds exactly with the linear switch-over.
    let lin = DampingModule::from_circuit(&c, Scheme::Hybrid, SwitchOver::Linear).unwrap();
    assert!((lin.u_r - 0.456).abs() < 1e-3);
    for &u in &[0.1, 0.456, 0.8, 1.0] {
        assert!((lin.coefficients(u).d - d1 * u).abs() < 1e-12);
    }
    assert!((hardware(Scheme::Hybrid).coefficients(1.0).d - d1).abs() < 1e-12);
}

#[test]
fn rege_power_peaks_at_switch_over() {
    let m =
        DampingModule::from_bounds(25.0, 50.0, 0.5, Scheme::Hybrid, SwitchOver::At(0.3)).unwrap();
    let peak = m.rege_power(0.3, 2.0).value;
    assert!((peak - 0.5 * 25.0 * 4.0).abs() < 1e-12);
    for i in 0..=100 {
        let u = i as f64 / 100.0;
        assert!(m.rege_power(u, 2.0).value <= peak + 1e-12);
    }
    assert!(m.rege_power(1.0, 2.0).value.abs() < 1e-12);
}

#[test]
fn bidirectional_symmetry() {
    for scheme in [
        Scheme::Dynamic,
        Scheme::Regenerative,
        Scheme::Hybrid,
        Scheme::Fixed { d: 0.02 },
    ] {
        let m = hardware(scheme);
        for &u in &[0.2, 0.5, 0.9] {
            for &w in &[0.3, 4.0] {
                let (p, n) = (m.rege_power(u, w), m.rege_power(u, -w));
                assert_eq!(p.value, n.value);
                assert_eq!(p.d_u, n.d_u);
                assert_eq!(p.d_qdot, -n.d_qdot);
                assert!(p.value >= 0.0);
                assert_eq!(m.damping_power(u, w).value, m.damping_power(u, -w).value);
            }
        }
    }
}

#[test]
fn fixed_scheme_regenerates_as_the_hybrid_module() {
    let m = DampingModule::from_bounds(
        25.0,
        50.0,
        0.5,
        Scheme::Fixed { d: 25.0 },
        SwitchOver::At(0.5),
    )
    .unwrap();
    let c = m.coefficients(0.9);
    assert_eq!(c.d, 25.0);
    assert!((c.p0 - 12.5).abs() < 1e-12 && c.d_u == 0.0);
    let crit = DampingModule::from_bounds(
        25.0,
        50.0,
        0.5,
        Scheme::Fixed { d: 20.0 },
        SwitchOver::At(0.5),
    )
    .unwrap();
    assert!((crit.coefficients(0.0).p0 - 10.0).abs() < 1e-12);
}

#[test]
fn derivatives_match_finite_differences() {
    let h = 1e-6;
    for scheme in [Scheme::Dynamic, Scheme::Regenerative, Scheme::Hybrid] {
        for eps in [0.0, 0.05] {
            let m = hardware(scheme).smoothed(eps);
            for &u in &[0.1, 0.37, 0.62, 0.93] {
                for &w in &[-1.5, 0.7] {
                    let p = m.rege_power(u, w);
                    let fd_u =
                        (m.rege_power(u + h, w).value - m.rege_power(u - h, w).value) / (2.0 * h);
                    let fd_w =
                        (m.rege_power(u, w + h).value - m.rege_power(u, w - h).value) / (2.0 * h);
                    assert!((p.d_u - fd_u).abs() < 1e-7, "{scheme:?} {u} {p:?} {fd_u}");
                    assert!((p.d_qdot - fd_w).abs() < 1e-7);
                    let fd_uu =
                        (m.rege_power(u + h, w).d_u - m.rege_power(u - h, w).d_u) / (2.0 * h);
                    assert!((p.d_uu - fd_uu).abs() < 1e-5 * (1.0 + fd_uu.abs()));
                    let c = m.coefficients(u);
                    let fd_d = (m.coefficients(u + h).d - m.coefficients(u - h).d) / (2.0 * h);
                    assert!((c.d_u - fd_d).abs() < 1e-8);
                }
            }
        }
    }
}

#[test]
fn one_sided_derivatives_at_the_kink() {
    let m = hardware(Scheme::Hybrid);
    assert_eq!(m.damping_kink(), Some(0.5));
    assert_eq!(m.rege_kink(), Some(0.5));
    assert_eq!(m.smoothed(0.01).damping_kink(), None);
    assert_eq!(hardware(Scheme::Dynamic).rege_kink(), None);
    // With the linear switch-over d(u) has no kink, P0(u) still has.
    let lin =
        DampingModule::from_circuit(&circuit(40.0), Scheme::Hybrid, SwitchOver::Linear).unwrap();
    assert_eq!((lin.damping_kink(), lin.rege_kink()), (None, Some(lin.u_r)));
    let (left, right) = (
        m.coefficients(0.5),
        m.with_right_derivatives().coefficients(0.5),
    );
    assert_eq!(
        (left.d, left.p0),
        (right.d, right.p0),
        "values are continuous"
    );
    let h = 1e-7;
    let fd_left = (m.coefficients(0.5).d - m.coefficients(0.5 - h).d) / h;
    let fd_right = (m.coefficients(0.5 + h).d - m.coefficients(0.5).d) / h;
    assert!((left.d_u - fd_left).abs() < 1e-8 && (right.d_u - fd_right).abs() < 1e-8);
    assert!(
        (left.d_u - right.d_u).abs() > 1e-3,
        "the hardware's slopes differ"
    );
    let fdp_right = (m.coefficients(0.5 + h).p0 - m.coefficients(0.5).p0) / h;
    assert!((right.p0_u - fdp_right).abs() < 1e-8 && left.p0_u > 0.0 && right.p0_u < 0.0);
    // Away from the kink the flag changes nothing.
    assert_eq!(
        m.coefficients(0.3),
        m.with_right_derivatives().coefficients(0.3)
    );
}

#[test]
fn smoothing_approaches_the_exact_module() {
    let exact = hardware(Scheme::Hybrid);
    let smooth = exact.smoothed(1e-4);
    for &u in &[0.0, 0.2, 0.5, 0.8, 1.0] {
        assert!(
            (exact.coefficients(u).p0 - smooth.coefficients(u).p0).abs()
                <= 2.0e-4 * exact.alpha * exact.d2_bar / exact.u_r
        );
    }
}

#[test]
fn rejects_bad_parameters() {
    assert!(
        DampingModule::from_bounds(-1.0, 50.0, 0.5, Scheme::Hybrid, SwitchOver::At(0.5)).is_err()
    );
    assert!(
        DampingModule::from_bounds(25.0, 50.0, f64::NAN, Scheme::Hybrid, SwitchOver::At(0.5))
            .is_err()
    );
    assert!(
        DampingModule::from_bounds(60.0, 50.0, 0.5, Scheme::Hybrid, SwitchOver::At(0.5)).is_err()
    );
    assert!(
        DampingModule::from_bounds(25.0, 50.0, 0.5, Scheme::Hybrid, SwitchOver::At(1.0)).is_err()
    );
    assert!(
        DampingModule::from_bounds(
            25.0,
            50.0,
            0.5,
            Scheme::Fixed { d: 80.0 },
            SwitchOver::At(0.5)
        )
        .is_err()
    );
    let bad = MotorCircuit {
        r_m: 0.0,
        ..circuit(20.0)
    };
    assert!(DampingModule::from_circuit(&bad, Scheme::Hybrid, SwitchOver::At(0.5)).is_err());
}

// ------------------------------------------------ tests written against mutants

/// A module whose bounds do not come from one circuit (`d2 + alpha·d3 ≠ d3`), with
/// `u_r ≠ 0.5`, so that swapped branches and operators give different numbers.
fn lopsided(scheme: Scheme) -> DampingModule {
    DampingModule::from_bounds(20.0, 50.0, 0.4, scheme, SwitchOver::At(0.3)).unwrap()
}

#[test]
fn circuit_validation_rejects_each_non_positive_parameter() {
    let good = circuit(40.0);
    assert!(good.validate().is_ok());
    for bad in [
        MotorCircuit { k_t: 0.0, ..good },
        MotorCircuit { r_m: -1.0, ..good },
        MotorCircuit { r_l: 0.0, ..good },
        MotorCircuit {
            n_d: f64::NAN,
            ..good
        },
    ] {
        assert!(bad.validate().is_err(), "{bad:?}");
    }
}

#[test]
fn module_bounds_are_the_circuits() {
    let c = circuit(40.0);
    let m = hardware(Scheme::Hybrid);
    // d1 = d3 is the dynamic-braking bound, n²k²/R_m.
    assert_eq!(m.d1_bar(), c.d1_bar());
    assert_eq!(m.d1_bar(), m.d3_bar);
    assert_eq!(lopsided(Scheme::Hybrid).d1_bar(), 50.0);
    assert_eq!(hardware(Scheme::Dynamic).coefficients(1.0).d, m.d1_bar());
    // One circuit: d2 = (1 − alpha)·d3, so the hybrid module reaches d3 at u = 1.
    assert!((m.hybrid_max_damping() - m.d3_bar).abs() < 1e-15);
    let l = lopsided(Scheme::Hybrid);
    assert_eq!(l.hybrid_max_damping(), 20.0 + 0.4 * 50.0);
    assert_eq!(l.max_damping(), 40.0);
    assert_eq!(lopsided(Scheme::Dynamic).max_damping(), 50.0);
    assert_eq!(lopsided(Scheme::Regenerative).max_damping(), 20.0);
    assert_eq!(lopsided(Scheme::Fixed { d: 33.0 }).max_damping(), 33.0);
    // Each maximum is what the module realises at full command.
    for s in [Scheme::Dynamic, Scheme::Regenerative, Scheme::Hybrid] {
        let m = lopsided(s);
        assert!(
            (m.coefficients(1.0).d - m.max_damping()).abs() < 1e-12,
            "{s:?}"
        );
    }
}

#[test]
fn switch_over_point_must_lie_strictly_inside() {
    for u_r in [0.0, -0.2, 1.0, 1.5, f64::NAN, f64::INFINITY] {
        assert!(
            DampingModule::from_bounds(25.0, 50.0, 0.5, Scheme::Hybrid, SwitchOver::At(u_r))
                .is_err(),
            "u_r = {u_r}"
        );
    }
    // d2 = d3 is allowed (a load of no resistance), d2 > d3 is not.
    assert!(
        DampingModule::from_bounds(50.0, 50.0, 0.0, Scheme::Hybrid, SwitchOver::At(0.5)).is_ok()
    );
    // The linear switch-over is d2/d3.
    let lin =
        DampingModule::from_bounds(20.0, 50.0, 0.6, Scheme::Hybrid, SwitchOver::Linear).unwrap();
    assert_eq!(lin.u_r, 0.4);
    // A fixed damping up to the hybrid maximum is realisable, beyond it not.
    assert!(
        DampingModule::from_bounds(
            20.0,
            50.0,
            0.4,
            Scheme::Fixed { d: 40.0 },
            SwitchOver::At(0.3)
        )
        .is_ok()
    );
    assert!(
        DampingModule::from_bounds(
            20.0,
            50.0,
            0.4,
            Scheme::Fixed { d: 40.5 },
            SwitchOver::At(0.3)
        )
        .is_err()
    );
}

#[test]
fn hybrid_command_for_inverts_the_hybrid_damping() {
    let m = lopsided(Scheme::Hybrid);
    for i in 0..=40 {
        let u = i as f64 / 40.0;
        let d = m.coefficients(u).d;
        let back = m.hybrid_command_for(d);
        assert!((back - u).abs() < 1e-14, "u = {u}: d = {d} gives {back}");
    }
    // Two points by hand: the blended branch is u_r + (1 − u_r)(d − d2)/(alpha·d3).
    assert!((m.hybrid_command_for(10.0) - 0.15).abs() < 1e-15);
    assert!((m.hybrid_command_for(30.0) - (0.3 + 0.7 * 10.0 / 20.0)).abs() < 1e-15);
    // Out-of-range requests saturate.
    assert_eq!(m.hybrid_command_for(-3.0), 0.0);
    assert_eq!(m.hybrid_command_for(1e3), 1.0);
    assert_eq!(m.hybrid_command_for(20.0), 0.3);
}

#[test]
fn fixed_damping_in_the_blended_range_regenerates_less() {
    // d = 35 of (25, 50, 0.5) needs u = 0.5 + 0.5·10/25 = 0.7: D_r = 1, D_d = 0.4, so
    // P0 = alpha·d2·(D_r − D_d) = 12.5·0.6.
    let m = DampingModule::from_bounds(
        25.0,
        50.0,
        0.5,
        Scheme::Fixed { d: 35.0 },
        SwitchOver::At(0.5),
    )
    .unwrap();
    let c = m.coefficients(0.1);
    assert_eq!(c.d, 35.0);
    assert!((c.p0 - 7.5).abs() < 1e-12, "{c:?}");
    assert_eq!((c.d_u, c.d_uu, c.p0_u, c.p0_uu), (0.0, 0.0, 0.0, 0.0));
    let DutyCycles { d_r, d_d } = m.duty_cycles(0.1);
    assert!((d_r - 1.0).abs() < 1e-15 && (d_d - 0.4).abs() < 1e-15);
    // The same as the hybrid module at that command.
    let h = DampingModule {
        scheme: Scheme::Hybrid,
        ..m
    };
    assert!((h.coefficients(0.7).p0 - c.p0).abs() < 1e-12);
}

#[test]
fn duty_cycles_of_the_single_switch_schemes() {
    let dy = lopsided(Scheme::Dynamic).duty_cycles(0.37);
    assert_eq!((dy.d_r, dy.d_d), (0.0, 0.37));
    let re = lopsided(Scheme::Regenerative).duty_cycles(0.37);
    assert_eq!((re.d_r, re.d_d), (0.37, 0.0));
    // Commands saturate like a PWM duty cycle.
    let sat = lopsided(Scheme::Hybrid).duty_cycles(1.7);
    assert_eq!((sat.d_r, sat.d_d), (1.0, 1.0));
    let low = lopsided(Scheme::Dynamic).duty_cycles(-0.5);
    assert_eq!((low.d_r, low.d_d), (0.0, 0.0));
}

#[test]
fn outside_the_command_range_the_coefficients_saturate_and_are_flat() {
    for s in [Scheme::Dynamic, Scheme::Regenerative, Scheme::Hybrid] {
        for eps in [0.0, 0.05] {
            let m = lopsided(s).smoothed(eps);
            for (u, edge) in [(-0.25, 0.0), (1.25, 1.0)] {
                let (c, e) = (m.coefficients(u), m.coefficients(edge));
                assert_eq!((c.d, c.p0), (e.d, e.p0), "{s:?} {u}");
                assert_eq!((c.d_u, c.d_uu, c.p0_u, c.p0_uu), (0.0, 0.0, 0.0, 0.0));
            }
        }
    }
    // Inside, the single-switch schemes are linear with the bound as slope.
    let dy = lopsided(Scheme::Dynamic).coefficients(0.4);
    assert_eq!((dy.d, dy.d_u, dy.p0, dy.p0_u), (20.0, 50.0, 0.0, 0.0));
    let re = lopsided(Scheme::Regenerative).coefficients(0.4);
    assert_eq!((re.d, re.d_u), (8.0, 20.0));
    assert!((re.p0 - 3.2).abs() < 1e-14 && (re.p0_u - 8.0).abs() < 1e-14);
}

#[test]
fn second_derivatives_match_finite_differences() {
    // d_uu (damping) and the speed derivatives of both powers, where the smoothed
    // kink curves d(u).
    let h = 1e-6;
    let m = lopsided(Scheme::Hybrid).smoothed(0.1);
    for &u in &[0.2, 0.28, 0.33, 0.45] {
        let c = m.coefficients(u);
        let fd = (m.coefficients(u + h).d_u - m.coefficients(u - h).d_u) / (2.0 * h);
        assert!(c.d_uu.abs() > 1.0, "curvature expected at {u}: {}", c.d_uu);
        assert!(
            (c.d_uu - fd).abs() < 1e-5 * (1.0 + fd.abs()),
            "{u}: {} vs {fd}",
            c.d_uu
        );
        let fdp = (m.coefficients(u + h).p0_u - m.coefficients(u - h).p0_u) / (2.0 * h);
        assert!((c.p0_uu - fdp).abs() < 1e-5 * (1.0 + fdp.abs()));
        for w in [-1.3, 0.6] {
            for power in [DampingModule::rege_power, DampingModule::damping_power] {
                let p = power(&m, u, w);
                let fd_uw = (power(&m, u, w + h).d_u - power(&m, u, w - h).d_u) / (2.0 * h);
                let fd_ww = (power(&m, u, w + h).d_qdot - power(&m, u, w - h).d_qdot) / (2.0 * h);
                let fd_w = (power(&m, u, w + h).value - power(&m, u, w - h).value) / (2.0 * h);
                let fd_u = (power(&m, u + h, w).value - power(&m, u - h, w).value) / (2.0 * h);
                let fd_uu = (power(&m, u + h, w).d_u - power(&m, u - h, w).d_u) / (2.0 * h);
                let tol = |x: f64| 1e-6 * (1.0 + x.abs());
                assert!((p.d_uqdot - fd_uw).abs() < tol(fd_uw), "{p:?} {fd_uw}");
                assert!((p.d_qdotqdot - fd_ww).abs() < tol(fd_ww), "{p:?} {fd_ww}");
                assert!((p.d_qdot - fd_w).abs() < tol(fd_w));
                assert!((p.d_u - fd_u).abs() < tol(fd_u));
                assert!((p.d_uu - fd_uu).abs() < 1e-5 * (1.0 + fd_uu.abs()));
            }
            // The damper absorbs d·q̇², of which P0·q̇² reaches the store.
            assert!((m.damping_power(u, w).value - c.d * w * w).abs() < 1e-12);
            assert!((m.rege_power(u, w).value - c.p0 * w * w).abs() < 1e-12);
        }
    }
}

#[test]
fn kinks_are_reported_only_where_slopes_differ() {
    assert_eq!(hardware(Scheme::Dynamic).damping_kink(), None);
    assert_eq!(hardware(Scheme::Regenerative).damping_kink(), None);
    assert_eq!(hardware(Scheme::Fixed { d: 0.02 }).damping_kink(), None);
    assert_eq!(hardware(Scheme::Hybrid).smoothed(0.01).rege_kink(), None);
    assert_eq!(lopsided(Scheme::Hybrid).damping_kink(), Some(0.3));
    // Exactly equal slopes (50 and 0.5·50/0.5): no kink in d, one in P0.
    let lin =
        DampingModule::from_bounds(25.0, 50.0, 0.5, Scheme::Hybrid, SwitchOver::At(0.5)).unwrap();
    assert_eq!((lin.damping_kink(), lin.rege_kink()), (None, Some(0.5)));
    // Slopes 2000 + 2e-11 and 2000 agree to round-off (relative 1e-14): no kink either.
    let near = DampingModule::from_bounds(
        1000.0 + 1e-11,
        2000.0,
        0.5,
        Scheme::Hybrid,
        SwitchOver::At(0.5),
    )
    .unwrap();
    assert_eq!(near.damping_kink(), None);
    // Nothing harvested (alpha = 0): P0 ≡ 0 has no kink.
    let none =
        DampingModule::from_bounds(25.0, 50.0, 0.0, Scheme::Hybrid, SwitchOver::At(0.5)).unwrap();
    assert_eq!(none.rege_kink(), None);
}

#[test]
fn kink_slope_ratio_is_the_ratio_of_one_sided_slopes() {
    let m = lopsided(Scheme::Hybrid);
    // Left slope d2/u_r = 20/0.3, right slope alpha·d3/(1 − u_r) = 20/0.7.
    let r = m.kink_slope_ratio(0.3).unwrap();
    assert!((r - 0.3 / 0.7).abs() < 1e-14, "{r}");
    let h = hardware(Scheme::Hybrid);
    let rh = h.kink_slope_ratio(0.5).unwrap();
    let expected = h.with_right_derivatives().coefficients(0.5).d_u / h.coefficients(0.5).d_u;
    assert_eq!(rh, expected);
    assert!((rh - 1.0).abs() > 0.1);
    // Off the kink both sides agree.
    assert_eq!(m.kink_slope_ratio(0.6), Some(1.0));
    assert_eq!(m.kink_slope_ratio(0.1), Some(1.0));
    // Where d is flat (saturated command) the ratio is undefined.
    assert_eq!(m.kink_slope_ratio(1.4), None);
    assert_eq!(m.kink_slope_ratio(-0.1), None);
    assert_eq!(
        lopsided(Scheme::Fixed { d: 10.0 }).kink_slope_ratio(0.3),
        None
    );
}
