//! Sensitivities for fitting MACCEPA-VD to logged movements (system identification by
//! multiple shooting, docs/identification.md).
//!
//! A *segment* is a stretch of a logged movement: an initial state `s` (a decision variable
//! of the fit), the logged zero-order-hold commands `u_0 … u_{L−1}` and the plant's
//! parameters `p` ([`PlantParam::ALL`]). [`segment_sensitivities`] integrates it with the
//! planner's own integrator (the same RK4 and sub-steps) and returns the states
//! `x_0 … x_L` and their exact Jacobians `∂x_k/∂s` and `∂x_k/∂p`: forward-mode
//! sensitivities ride along every RK4 stage, `∂k/∂· = A(y)·∂y/∂· (+ ∂f/∂p(y))` at the stage
//! point `y`, with `A` from [`Dynamics::linearize`] and `∂f/∂p` from
//! [`Maccepa::parameter_jacobian`], so they are the derivatives of the discrete map itself
//! (not of the ODE), to round-off.
//!
//! The damper enters through `d(u3)`, evaluated at the logged command; its circuit is not
//! among the fitted parameters here (the circuit test fits it).

use nalgebra::SMatrix;

use crate::error::{RegenError, Result};
use crate::integrator::Rk4;
use crate::models::Dynamics;
use crate::models::maccepa::{Control, Maccepa, N_PLANT_PARAMS, State};

/// Columns of the joint sensitivity: the 6 initial-state components, then the parameters.
pub const N_SENS: usize = 6 + N_PLANT_PARAMS;

/// A segment's states and their Jacobians, `k = 0 … L`.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentSensitivity {
    pub states: Vec<State>,
    /// `∂x_k/∂s`, 6 × 6 (identity at `k = 0`).
    pub d_state: Vec<SMatrix<f64, 6, 6>>,
    /// `∂x_k/∂p`, 6 × [`N_PLANT_PARAMS`] (zero at `k = 0`).
    pub d_params: Vec<SMatrix<f64, 6, N_PLANT_PARAMS>>,
}

/// One control interval of `model` from `x` with its joint sensitivity `s = ∂x/∂(s_0, p)`
/// carried through every stage.
fn step_with_sensitivity(
    model: &Maccepa,
    rk4: &Rk4,
    x: &State,
    s: &SMatrix<f64, 6, N_SENS>,
    u: &Control,
) -> (State, SMatrix<f64, 6, N_SENS>) {
    rk4.integrate((*x, *s), |(y, sy)| {
        let (f, a, _) = model.linearize(y, u);
        let mut ds = a * sy;
        let fp = model.parameter_jacobian(y, u);
        for j in 0..N_PLANT_PARAMS {
            for i in 0..6 {
                ds[(i, 6 + j)] += fp[(i, j)];
            }
        }
        (f, ds)
    })
}

/// The states of a segment from `x0` under `controls` and their exact Jacobians with
/// respect to `x0` and to the parameters [`crate::models::maccepa::PlantParam::ALL`] of
/// `model`. Fails with `NonFinite` if a state or sensitivity leaves the finite numbers (a
/// guess that makes the plant blow up), and with `InvalidInput` on a non-finite input.
pub fn segment_sensitivities(
    model: &Maccepa,
    rk4: &Rk4,
    x0: &State,
    controls: &[Control],
) -> Result<SegmentSensitivity> {
    if x0.iter().any(|v| !v.is_finite()) {
        return Err(RegenError::InvalidInput(
            "segment initial state must be finite".into(),
        ));
    }
    if let Some(k) = controls
        .iter()
        .position(|u| u.iter().any(|v| !v.is_finite()))
    {
        return Err(RegenError::InvalidInput(format!(
            "segment control {k} must be finite"
        )));
    }
    let n = controls.len() + 1;
    let mut out = SegmentSensitivity {
        states: Vec::with_capacity(n),
        d_state: Vec::with_capacity(n),
        d_params: Vec::with_capacity(n),
    };
    let mut x = *x0;
    let mut s = SMatrix::<f64, 6, N_SENS>::zeros();
    s.fixed_view_mut::<6, 6>(0, 0).fill_with_identity();
    let mut record = |x: &State, s: &SMatrix<f64, 6, N_SENS>| {
        out.states.push(*x);
        out.d_state.push(s.fixed_view::<6, 6>(0, 0).into_owned());
        out.d_params
            .push(s.fixed_view::<6, N_PLANT_PARAMS>(0, 6).into_owned());
    };
    record(&x, &s);
    for (k, u) in controls.iter().enumerate() {
        (x, s) = step_with_sensitivity(model, rk4, &x, &s, u);
        if x.iter().chain(s.iter()).any(|v| !v.is_finite()) {
            return Err(RegenError::NonFinite(format!(
                "segment state after step {k}"
            )));
        }
        record(&x, &s);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::damping::{DampingModule, MotorCircuit, Scheme, SwitchOver};
    use crate::models::maccepa::{MaccepaParams, PlantParam};

    fn model(params: MaccepaParams) -> Maccepa {
        let circuit = MotorCircuit {
            k_t: 0.0212,
            r_m: 21.2,
            r_l: 25.3,
            n_d: 40.0,
        };
        let damper =
            DampingModule::from_circuit(&circuit, Scheme::Hybrid, SwitchOver::At(0.5)).unwrap();
        Maccepa::new(params, damper).unwrap()
    }

    fn params() -> MaccepaParams {
        MaccepaParams {
            b_lever: 0.036,
            c_lever: 0.135,
            r_drum: 0.015,
            kappa: 394.0,
            inertia: 0.0036,
            friction: 0.0077,
            beta: 25.0,
            tau_ext: 0.01,
        }
    }

    /// A moving start and varied commands on both sides of the damper's kink, so that every
    /// sensitivity is exercised (none is identically zero by accident of the inputs).
    fn inputs() -> (State, Vec<Control>) {
        let x0 = State::new(0.1, 0.5, 0.3, 0.6, -1.0, 0.4);
        let controls = (0..25)
            .map(|k| {
                let t = k as f64 * 0.02;
                Control::new(0.8 * (3.0 * t).sin(), 0.5 + 0.3 * t, 0.2 + 0.03 * k as f64)
            })
            .collect();
        (x0, controls)
    }

    #[test]
    fn states_are_the_planners_steps() {
        let m = model(params());
        let rk4 = Rk4::new(0.02, 5).unwrap();
        let (x0, u) = inputs();
        let seg = segment_sensitivities(&m, &rk4, &x0, &u).unwrap();
        let mut x = x0;
        assert_eq!(seg.states.len(), u.len() + 1);
        for (k, uk) in u.iter().enumerate() {
            x = rk4.step(&m, &x, uk);
            let err = (seg.states[k + 1] - x).amax();
            assert!(err <= 1e-13 * (1.0 + x.amax()), "step {k}: {err}");
        }
    }

    #[test]
    fn state_jacobian_is_the_discrete_maps() {
        // Equal to the product of the planner's exact one-step Jacobians.
        let m = model(params());
        let rk4 = Rk4::new(0.02, 5).unwrap();
        let (x0, u) = inputs();
        let seg = segment_sensitivities(&m, &rk4, &x0, &u).unwrap();
        let mut x = x0;
        let mut phi = SMatrix::<f64, 6, 6>::identity();
        for (k, uk) in u.iter().enumerate() {
            let (xn, a, _) = rk4.step_linearized(&m, &x, uk);
            phi = a * phi;
            x = xn;
            let err = (seg.d_state[k + 1] - phi).amax();
            assert!(err <= 1e-10 * (1.0 + phi.amax()), "step {k}: {err}");
        }
    }

    #[test]
    fn parameter_jacobian_matches_finite_differences() {
        let p0 = params();
        let rk4 = Rk4::new(0.02, 5).unwrap();
        let (x0, u) = inputs();
        let seg = segment_sensitivities(&model(p0), &rk4, &x0, &u).unwrap();
        for (col, param) in PlantParam::ALL.iter().enumerate() {
            let v = param.get(&p0);
            let h = 1e-6 * v;
            let run = |v: f64| {
                let mut p = p0;
                param.set(&mut p, v);
                segment_sensitivities(&model(p), &rk4, &x0, &u)
                    .unwrap()
                    .states
            };
            let (plus, minus) = (run(v + h), run(v - h));
            let mut largest = 0.0_f64;
            for k in 0..=u.len() {
                let fd = (plus[k] - minus[k]) / (2.0 * h);
                let exact = seg.d_params[k].column(col).into_owned();
                largest = largest.max(exact.amax());
                // Compared as log-scale sensitivities `v·∂x/∂v` (the fit's own scaling).
                let err = (fd - exact).amax() * v;
                assert!(
                    err <= 1e-7 * (1.0 + exact.amax() * v),
                    "{} step {k}: fd {fd:?} exact {exact:?}",
                    param.name()
                );
            }
            assert!(largest > 0.0, "{}: no sensitivity at all", param.name());
        }
    }

    /// The continuous-time ∂f/∂p of `model_of(params())` at two points, each parameter on
    /// its own, against central differences.
    fn check_parameter_jacobian(model_of: impl Fn(MaccepaParams) -> Maccepa) {
        let p0 = params();
        let (x0, u) = inputs();
        let m0 = model_of(p0);
        for (x, u) in [
            (x0, u[3]),
            (State::new(-0.4, -2.0, 0.2, 0.9, 3.0, -1.0), u[20]),
        ] {
            let j = m0.parameter_jacobian(&x, &u);
            for (col, param) in PlantParam::ALL.iter().enumerate() {
                let v = param.get(&p0);
                let h = 1e-7 * v;
                let f = |v: f64| {
                    let mut p = p0;
                    param.set(&mut p, v);
                    model_of(p).derivative(&x, &u)
                };
                let fd = (f(v + h) - f(v - h)) / (2.0 * h);
                let err = (fd - j.column(col)).amax();
                assert!(
                    err <= 1e-6 * (1.0 + fd.amax()),
                    "{}: fd {fd:?} exact {:?}",
                    param.name(),
                    j.column(col)
                );
            }
        }
    }

    #[test]
    fn model_parameter_jacobian_matches_finite_differences() {
        check_parameter_jacobian(model);
    }

    #[test]
    fn model_parameter_jacobian_holds_with_the_loss_terms() {
        // ∂q̈/∂m = −q̈/m with the model's own q̈: the gearbox's d/η_g, Coulomb friction and
        // the store's threshold (smoothed) included.
        use crate::losses::{Coulomb, LossTerms, Losses, Storage};
        let losses = Losses {
            gear_efficiency: Some(0.7),
            coulomb: Some(Coulomb {
                link: 0.02,
                rotor: 0.001,
                speed: 0.5,
            }),
            storage: Some(Storage {
                voltage: 0.2,
                diode_drop: 0.1,
                efficiency: 0.9,
                width: 0.1,
            }),
            ..Losses::default()
        };
        let terms = LossTerms::new(&losses, 0.0212, 21.2, 25.3, 40.0);
        let lossy = |p: MaccepaParams| model(p).with_losses(terms);
        // (The terms change the dynamics, so the check is not the lossless one again.)
        let (x0, u) = inputs();
        assert!(
            (lossy(params()).derivative(&x0, &u[3]) - model(params()).derivative(&x0, &u[3]))
                .amax()
                > 1e-3
        );
        check_parameter_jacobian(lossy);
    }

    #[test]
    fn state_jacobian_matches_finite_differences() {
        let m = model(params());
        let rk4 = Rk4::new(0.02, 5).unwrap();
        let (x0, u) = inputs();
        let seg = segment_sensitivities(&m, &rk4, &x0, &u).unwrap();
        for i in 0..6 {
            let h = 1e-6;
            let mut xp = x0;
            xp[i] += h;
            let mut xm = x0;
            xm[i] -= h;
            let plus = segment_sensitivities(&m, &rk4, &xp, &u).unwrap().states;
            let minus = segment_sensitivities(&m, &rk4, &xm, &u).unwrap().states;
            let k = u.len();
            let fd = (plus[k] - minus[k]) / (2.0 * h);
            let err = (fd - seg.d_state[k].column(i)).amax();
            assert!(err <= 1e-6 * (1.0 + fd.amax()), "column {i}: {err}");
        }
    }

    #[test]
    fn non_finite_inputs_and_blow_ups_are_errors() {
        let m = model(params());
        let rk4 = Rk4::new(0.02, 5).unwrap();
        let (x0, mut u) = inputs();
        let mut bad = x0;
        bad[1] = f64::NAN;
        assert!(matches!(
            segment_sensitivities(&m, &rk4, &bad, &u),
            Err(RegenError::InvalidInput(_))
        ));
        u[4][2] = f64::INFINITY;
        assert!(matches!(
            segment_sensitivities(&m, &rk4, &x0, &u),
            Err(RegenError::InvalidInput(_))
        ));
    }
}
