//! Physical consistency: a set-up whose link cannot move is refused before any plan
//! (docs/plausibility.md, "Refused set-ups"), instead of planning movements of a link that
//! never gets anywhere.
//!
//! The test is a bound that no plan can beat. The link obeys `m q̈ = τ_s + τ_ext − d q̇`.
//! The spring's torque is at most `τ_max`, its largest within the servos' ranges, and the
//! damping is at least `d_min`, the joint's friction plus the damper at its least command.
//! So against the external torque the link is driven by at most `F = τ_max − |τ_ext|`, and
//! from rest it covers at most
//!
//! `x(T) = F/d_min · (T − τ (1 − e^{−T/τ}))`, with `τ = m / d_min` (`F T² / 2m` when `d_min → 0`),
//!
//! in a time `T`. That is at most `F T² / 2m` (inertia-limited) and at most `F T / d_min`
//! (damping-limited). A set-up is refused when `F ≤ 0` (the spring cannot hold the link
//! against the external torque anywhere) or when even in [`HORIZONS`] movements' time
//! `x` stays below the smallest step its targets make: the time the link needs is far
//! beyond the task's horizon, and no command can make it take part. The bound is generous
//! (full torque all the way) and so is the factor, so that sluggish links and the short
//! movements of quick checks (`task.steps = 3`) are accepted.

use super::{ReachSetup, Setup, config, plausibility};
use crate::error::{Result, number};
use crate::models::maccepa::Maccepa;

/// How many movements' time the link is given to cover the smallest step: a link that
/// needs longer cannot take part in the task.
pub(crate) const HORIZONS: f64 = 10.0;

/// The farthest a link of inertia `m`, damping `d` driven by a constant torque `f` goes
/// from rest in time `t`.
fn reach_in(f: f64, m: f64, d: f64, t: f64) -> f64 {
    let tau = m / d;
    if !(tau.is_finite()) || t / tau < 1e-6 {
        // (The series of the exact form: its first term, to avoid cancellation.)
        return f * t * t / (2.0 * m);
    }
    f / d * (t - tau * (-(-t / tau).exp_m1()))
}

/// The set-up's implausible values, to name beside a refusal (they are its likely cause).
fn implausible<S: Setup>(setup: &S) -> String {
    let w = plausibility::warnings(setup);
    if w.is_empty() {
        String::new()
    } else {
        let lines: Vec<String> = w.iter().map(|w| w.message()).collect();
        format!(" (implausible: {})", lines.join("; "))
    }
}

/// The reaching link can move: its spring can hold it against the external torque and
/// can carry it across the targets' smallest step within a movement.
pub(crate) fn reach_link_moves(setup: &ReachSetup) -> Result<()> {
    let plant = setup.planning_plant();
    let damper = setup.damper.module()?;
    let model = Maccepa::new(plant, damper)?;
    let (u1, u2, u3) = (setup.bounds.u1, setup.bounds.u2, setup.bounds.u3);
    let g = &setup.targets;
    // The largest deflection φ = θ1 − q: the servo anywhere in bounds.u1, the link anywhere
    // in the targets' range (beyond π the spring's torque turns back).
    let phi_max = (u1[1] - g.lo).max(g.hi - u1[0]).min(std::f64::consts::PI);
    // The spring's torque grows with the pretension θ2 (∂τ_s/∂θ2 = κ B C r sin φ / A ≥ 0).
    let torque_max = (0..=512)
        .map(|i| {
            let phi = phi_max * i as f64 / 512.0;
            model.spring(0.0, phi, u2[1]).torque.abs()
        })
        .fold(0.0, f64::max);
    // What the spring must exceed before the link moves at all: the external torque and
    // the Coulomb friction of the link and of the damper's rotor (n_d times it at the
    // joint), when the set-up has it.
    let losses = setup.planning_losses(&setup.damper.circuit);
    let coulomb = losses.coulomb.map_or(0.0, |c| c.torque);
    let holding = plant.tau_ext.abs() + coulomb;
    let drive = torque_max - holding;
    if drive <= 0.0 {
        let (field, what) = if coulomb > 0.0 {
            (
                "plant.tau_ext, losses.coulomb",
                format!(
                    "|τ_ext| + the Coulomb friction (losses.coulomb.link + n_d · losses.coulomb.rotor) \
                     = {} N·m + {} N·m",
                    number(plant.tau_ext.abs()),
                    short(coulomb)
                ),
            )
        } else {
            (
                "plant.tau_ext",
                format!("|τ_ext| = {} N·m", number(plant.tau_ext.abs())),
            )
        };
        return Err(config(
            field,
            &format!(
                "{what} is more than the spring can overcome: its largest torque within bounds.u1 \
                 and bounds.u2 (plant.kappa = {} N/m, pretension up to bounds.u2[1] = {}) is {} N·m, \
                 so the link cannot be moved to or held at any target{}",
                number(plant.kappa),
                short(u2[1]),
                short(torque_max),
                implausible(setup)
            ),
        ));
    }
    // The damper's least braking as the link sees it (through the gearbox: d/η_g).
    let d_min = plant.friction + damper.coefficients(u3[0]).d / losses.eta_g;
    let m = plant.inertia;
    let t = HORIZONS * setup.duration();
    // A step within the arrival band arrives without moving: with s_min = 0 the link must
    // still be able to cross one band.
    let (step, step_name) = if g.s_min > 0.0 {
        (g.s_min, "targets.s_min")
    } else {
        (setup.metrics.band_abs, "metrics.band_abs")
    };
    let farthest = reach_in(drive, m, d_min, t);
    if farthest >= step {
        return Ok(());
    }
    // Name the fields of whichever limit binds (both, when both do).
    let mut fields = Vec::new();
    if drive * t * t / (2.0 * m) < step {
        fields.extend(["plant.inertia", "damper.drivetrain.rotor_inertia"]);
    }
    if drive * t / d_min < step {
        fields.extend([
            "plant.friction",
            "damper.drivetrain.rotor_friction",
            "damper.circuit",
            "bounds.u3[0]",
        ]);
    }
    fields.push("damper.circuit.n_d");
    Err(config(
        &fields.join(", "),
        &format!(
            "the link cannot move: within ten movements' time (10 × task.steps × task.dt = {} s) \
             the spring's largest torque less the external one ({} N·m) moves the link's inertia ({} kg·m², \
             the rotor's n_d² J_r included) against its least damping ({} N·m·s/rad, the \
             friction and the damper at bounds.u3[0] = {}) by at most {} rad, less than \
             {step_name} = {} rad{}",
            number(t),
            short(drive),
            short(m),
            short(d_min),
            number(u3[0]),
            short(farthest),
            short(step),
            implausible(setup)
        ),
    ))
}

/// The pendulum can move to its target within the horizon: the bound above with the
/// ideal VIA's torque `k_max · bounds.u2[1] · |u1 − q0|` (its largest, at the start).
pub(crate) fn pendulum_moves(setup: &super::PendulumSetup) -> Result<()> {
    let p = &setup.plant;
    let t = &setup.task;
    let damper = setup.damper.module(crate::damping::Scheme::Hybrid)?;
    let drive = p.k_max * setup.bounds.u2[1] * (t.u1 - t.q0).abs();
    let d_min = p.b + damper.coefficients(setup.bounds.u3[0]).d;
    let m = p.m * p.l * p.l;
    let step = (t.target - t.q0).abs();
    let farthest = reach_in(drive, m, d_min, HORIZONS * t.tf);
    if farthest >= step {
        return Ok(());
    }
    Err(config(
        "plant.m, plant.l, plant.b, plant.k_max, task.tf",
        &format!(
            "the pendulum cannot reach its target: within ten horizons (10 × task.tf = {} s) its largest spring \
             torque ({} N·m) moves its inertia m l² = {} kg·m² against its least damping ({} \
             N·m·s/rad) by at most {} rad, less than |task.target − task.q0| = {} rad{}",
            number(HORIZONS * t.tf),
            short(drive),
            short(m),
            short(d_min),
            short(farthest),
            short(step),
            implausible(setup)
        ),
    ))
}

/// Four significant digits, for the numbers of a message.
fn short(x: f64) -> String {
    number(format!("{x:.3e}").parse().unwrap_or(x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::setup::{PendulumSetup, replace};
    use toml::Value;

    fn reach_with(changes: &[(&str, f64)]) -> Result<ReachSetup> {
        replace(
            &ReachSetup::packaged(),
            changes
                .iter()
                .map(|(p, v)| (p.to_string(), Value::Float(*v)))
                .collect(),
        )
    }

    #[test]
    fn the_bound_is_the_damped_motion_from_rest() {
        // m ẍ = F − d ẋ: x(t) = F/d (t − τ (1 − e^{−t/τ})), τ = m/d.
        let (f, m, d, t): (f64, f64, f64, f64) = (0.5, 0.01, 0.02, 1.5);
        let tau = m / d;
        let exact = f / d * (t - tau * (1.0 - (-t / tau).exp()));
        assert!((reach_in(f, m, d, t) - exact).abs() < 1e-12 * exact);
        // Undamped: F t² / 2m, and the damped form tends to it.
        assert_eq!(reach_in(f, m, 0.0, t), f * t * t / (2.0 * m));
        let tiny = reach_in(f, m, 1e-9, t);
        assert!((tiny - f * t * t / (2.0 * m)).abs() < 1e-6 * tiny);
        // Heavily damped: the terminal speed F/d for the whole time, less the start.
        assert!((reach_in(f, m, 100.0, t) - (f / 100.0 * (t - m / 100.0))).abs() < 1e-15);
    }

    #[test]
    fn a_rotor_in_the_wrong_unit_leaves_a_link_that_cannot_move() {
        // 6.0 kg·m² instead of 6 g·cm², the link's inertia measured alone: 40² × 6 kg·m²
        // at the joint.
        let err = reach_with(&[
            ("damper.drivetrain.plant_includes_rotor_at", 0.0),
            ("plant.inertia", 0.0036 - 1600.0 * 4e-7),
            ("damper.drivetrain.rotor_inertia", 6.0),
        ])
        .unwrap_err()
        .to_string();
        assert!(
            err.starts_with("plant.inertia, damper.drivetrain.rotor_inertia"),
            "{err}"
        );
        assert!(err.contains("the link cannot move"), "{err}");
        assert!(err.contains("g·cm²? 6 g·cm² = 6e-7 kg·m²"), "{err}");
        // With 6 g·cm² it moves.
        reach_with(&[
            ("damper.drivetrain.plant_includes_rotor_at", 0.0),
            ("plant.inertia", 0.0036 - 1600.0 * 4e-7),
            ("damper.drivetrain.rotor_inertia", 6e-7),
        ])
        .unwrap();
    }

    #[test]
    fn friction_or_damping_that_hold_the_link_still_are_refused() {
        // A friction of 100 N·m·s/rad: 0.12 rad in ten movements.
        let err = reach_with(&[("plant.friction", 100.0)])
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("plant.friction"), "{err}");
        assert!(
            err.contains("ten movements' time (10 × task.steps × task.dt = 15 s)"),
            "{err}"
        );
        // Friction typed in mN·m·s/rad (7.7 for 0.0077): sluggish (5 s a step), accepted;
        // its plausibility warning names the slip.
        reach_with(&[("plant.friction", 7.7)]).unwrap();
        // A damper whose least command still brakes hard: u3 ≥ 0.5 with k_t ×1000.
        let s = replace(
            &ReachSetup::packaged(),
            vec![
                (
                    "bounds.u3".into(),
                    Value::Array(vec![Value::Float(0.5), Value::Float(1.0)]),
                ),
                ("damper.circuit.k_t".into(), Value::Float(21.2)),
            ],
        );
        let err = s.unwrap_err().to_string();
        assert!(
            err.contains("bounds.u3[0]") && err.contains("damper.circuit"),
            "{err}"
        );
        assert!(err.contains("mN·m/A? 21.2 mN·m/A = 0.0212 N·m/A"), "{err}");
        // The same k_t with the damper free to open its circuit (u3 = 0) is accepted (with
        // a plausibility warning): a plan can let the link move.
        reach_with(&[("damper.circuit.k_t", 21.2)]).unwrap();
    }

    #[test]
    fn the_short_movements_of_quick_checks_are_accepted() {
        for steps in [1, 3] {
            replace(
                &ReachSetup::packaged(),
                vec![("task.steps".into(), Value::Integer(steps))],
            )
            .unwrap();
        }
    }

    #[test]
    fn an_external_torque_the_spring_cannot_hold_is_refused() {
        let err = reach_with(&[("plant.tau_ext", 2.0)])
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("plant.tau_ext: |τ_ext| = 2 N·m is more"),
            "{err}"
        );
        assert!(err.contains("more than the spring can overcome"), "{err}");
        assert!(err.contains("is 0.8118 N·m"), "{err}");
        reach_with(&[("plant.tau_ext", -0.3)]).unwrap();
    }

    #[test]
    fn coulomb_friction_the_spring_cannot_overcome_is_refused() {
        // The spring's largest torque is 0.8118 N·m: the link's Coulomb friction and the
        // rotor's, n_d = 40 times 10 mN·m at the joint, together 0.5 + 0.4 N·m, exceed it.
        let with = |link: f64, rotor: f64| {
            replace(
                &ReachSetup::packaged(),
                vec![
                    ("losses.coulomb.link".into(), Value::Float(link)),
                    ("losses.coulomb.rotor".into(), Value::Float(rotor)),
                    ("losses.coulomb.speed".into(), Value::Float(1.0)),
                ],
            )
        };
        let err = with(0.5, 0.01).unwrap_err().to_string();
        assert!(err.starts_with("plant.tau_ext, losses.coulomb: "), "{err}");
        assert!(
            err.contains("= 0 N·m + 0.9 N·m is more than the spring can overcome"),
            "{err}"
        );
        // Within the spring's reach (0.5 + 0.2 N·m) the link moves: accepted.
        with(0.5, 0.005).unwrap();
    }

    #[test]
    fn the_least_damping_is_the_dampers_through_its_gearbox() {
        // The damper held near full braking (bounds.u3 = [0.95, 1]): the link sees d/η_g.
        // A joint friction b just inside the bound with a lossless gearbox is refused with
        // η_g = 0.5, which doubles the damper's share of the least damping.
        let at = |friction: f64, eta: f64| {
            let mut changes = vec![
                (
                    "bounds.u3".to_string(),
                    Value::Array(vec![Value::Float(0.95), Value::Float(1.0)]),
                ),
                ("fixed.u3".to_string(), Value::Float(1.0)),
                ("weights.u3_ref".to_string(), Value::Float(1.0)),
                ("plant.friction".to_string(), Value::Float(friction)),
            ];
            if eta < 1.0 {
                changes.push(("losses.gear_efficiency".to_string(), Value::Float(eta)));
            }
            replace(&ReachSetup::packaged(), changes)
        };
        let d = ReachSetup::packaged()
            .damper
            .module()
            .unwrap()
            .coefficients(0.95)
            .d;
        assert!(d > 0.0);
        // The friction where the lossless set-up starts to be refused (bisection).
        // (From 1 mN·m·s/rad: the packaged friction holds the rotor's, 0.2 mN·m·s/rad.)
        let (mut lo, mut hi) = (1e-3, 1e4);
        at(lo, 1.0).unwrap();
        assert!(at(hi, 1.0).is_err());
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if at(mid, 1.0).is_ok() {
                lo = mid
            } else {
                hi = mid
            }
        }
        // b + d is just inside the bound; b + 2d (η_g = 0.5) is d beyond it.
        let b = lo - 0.5 * d;
        assert!(b > 1e-3, "b* = {lo}, d = {d}");
        at(b, 1.0).unwrap();
        let err = at(b, 0.5).unwrap_err().to_string();
        assert!(err.contains("the link cannot move"), "{err}");
    }

    #[test]
    fn reasonable_variations_are_never_refused() {
        // The packaged studies' grids and wider: inertia ×0.2…×10, friction ×0…×10, κ ×0.2…×5,
        // n_d 1…120, R_l 1…1000 Ω, k_t ×0.1…×3, the rotor 0…8e-7 kg·m² (the rotor study's).
        for inertia in [0.2, 1.0, 1.3, 3.0, 10.0] {
            for friction in [0.0, 1.0, 10.0] {
                for kappa in [0.2, 1.0, 5.0] {
                    for n_d in [1.0, 20.0, 40.0, 80.0, 120.0] {
                        for r_l in [1.0, 5.0, 25.3, 100.0, 1000.0] {
                            for k_t in [0.1, 1.0, 3.0] {
                                for j_r in [0.0, 4e-7, 8e-7] {
                                    reach_with(&[
                                        ("damper.drivetrain.plant_includes_rotor_at", 0.0),
                                        ("plant.inertia", (0.0036 - 1600.0 * 4e-7) * inertia),
                                        ("plant.friction", 0.0077 * friction),
                                        ("plant.kappa", 394.0 * kappa),
                                        ("damper.circuit.n_d", n_d),
                                        ("damper.circuit.r_l", r_l),
                                        ("damper.circuit.k_t", 0.0212 * k_t),
                                        ("damper.drivetrain.rotor_inertia", j_r),
                                    ])
                                    .unwrap_or_else(|e| {
                                        panic!(
                                            "{inertia} {friction} {kappa} {n_d} {r_l} {k_t} {j_r}: {e}"
                                        )
                                    });
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn a_pendulum_that_cannot_reach_its_target_is_refused() {
        PendulumSetup::packaged().validate().unwrap();
        let err = replace(
            &PendulumSetup::packaged(),
            vec![("plant.m".into(), Value::Float(1e5))],
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("the pendulum cannot reach its target"),
            "{err}"
        );
        assert!(
            err.contains("plant.m = 1e5 kg is outside the plausible"),
            "{err}"
        );
        // A heavy one (1000 kg at 1 m: 10 rad in ten horizons) is accepted.
        replace(
            &PendulumSetup::packaged(),
            vec![("plant.m".into(), Value::Float(1000.0))],
        )
        .unwrap();
    }
}
