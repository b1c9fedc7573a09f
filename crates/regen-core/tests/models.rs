//! The plant models through their public API: parameter validation, observations, powers
//! and the MACCEPA spring against their defining formulas, the one-sided linearisation at
//! the damper's kink against one-sided finite differences, and the `Dynamics` defaults on
//! a linear model. Written against surviving mutants (see
//! docs/CONTRIBUTING.md).

use nalgebra::{SMatrix, SVector, Vector2, Vector3};
use regen_core::damping::{DampingModule, MotorCircuit, Scheme, SwitchOver};
use regen_core::integrator::Rk4;
use regen_core::models::maccepa::{Maccepa, MaccepaParams, flow};
use regen_core::models::pendulum::{Pendulum, PendulumParams, flow as pflow};
use regen_core::models::{Dynamics, EnergyFlows};
use regen_core::setup::{PendulumSetup, ReachSetup, Setup};

/// The paper's MACCEPA-VD (the packaged reaching set-up's plant).
fn reach_plant() -> MaccepaParams {
    ReachSetup::packaged().plant
}

/// The paper's §IV pendulum (the packaged pendulum set-up's plant).
fn pendulum_plant() -> PendulumParams {
    PendulumSetup::packaged().plant
}

/// The paper's damper circuit (the packaged reaching set-up's) with gear ratio `n_d`.
fn hardware(n_d: f64) -> MotorCircuit {
    MotorCircuit {
        n_d,
        ..ReachSetup::packaged().damper.circuit
    }
}

fn hybrid_hardware() -> DampingModule {
    DampingModule::from_circuit(&hardware(40.0), Scheme::Hybrid, SwitchOver::At(0.5)).unwrap()
}

/// Bounds (0.02, 0.05, 0.6) with u_r = 0.3: slopes 0.0667 and 0.0429 at the kink.
fn lopsided() -> DampingModule {
    DampingModule::from_bounds(0.02, 0.05, 0.6, Scheme::Hybrid, SwitchOver::At(0.3)).unwrap()
}

fn maccepa() -> Maccepa {
    Maccepa::new(reach_plant(), hybrid_hardware()).unwrap()
}

fn pendulum(damper: DampingModule) -> Pendulum {
    let params = PendulumParams {
        m: 1.3,
        l: 0.7,
        b: 0.02,
        k_max: 150.0,
    };
    Pendulum::new(params, damper).unwrap()
}

#[test]
fn parameters_are_validated_field_by_field() {
    let p = pendulum_plant();
    assert!(p.validate().is_ok());
    for bad in [
        PendulumParams { m: 0.0, ..p },
        PendulumParams { l: -1.0, ..p },
        PendulumParams { b: -0.1, ..p },
        PendulumParams { k_max: 0.0, ..p },
    ] {
        assert!(bad.validate().is_err(), "{bad:?}");
        assert!(Pendulum::new(bad, hybrid_hardware()).is_err());
    }
    assert!(PendulumParams { b: 0.0, ..p }.validate().is_ok());
    let q = reach_plant();
    assert!(q.validate().is_ok());
    for bad in [
        MaccepaParams { b_lever: 0.0, ..q },
        MaccepaParams { c_lever: -0.1, ..q },
        MaccepaParams { r_drum: 0.0, ..q },
        MaccepaParams { kappa: 0.0, ..q },
        MaccepaParams { inertia: 0.0, ..q },
        MaccepaParams {
            friction: -1e-3,
            ..q
        },
        MaccepaParams { beta: 0.0, ..q },
        MaccepaParams {
            tau_ext: f64::NAN,
            ..q
        },
        MaccepaParams {
            b_lever: q.c_lever,
            ..q
        },
    ] {
        assert!(bad.validate().is_err(), "{bad:?}");
        assert!(Maccepa::new(bad, hybrid_hardware()).is_err());
    }
    assert!(
        MaccepaParams {
            friction: 0.0,
            tau_ext: -0.3,
            ..q
        }
        .validate()
        .is_ok()
    );
}

#[test]
fn pendulum_quantities_follow_their_formulas() {
    let p = pendulum(lopsided());
    let (x, u) = (Vector2::new(0.3, -1.7), Vector3::new(0.9, 0.4, 0.62));
    assert!((p.inertia() - 1.3 * 0.49).abs() < 1e-15);
    assert_eq!(p.stiffness(&u), 150.0 * 0.4);
    assert!((p.spring_torque(&x, &u) - 60.0 * 0.6).abs() < 1e-12);
    let c = p.damper.coefficients(0.62);
    // m l² q̈ = k (u1 − q) − (b + d) q̇.
    let qddot = (60.0 * 0.6 + (0.02 + c.d) * 1.7) / (1.3 * 0.49);
    let f = p.derivative(&x, &u);
    assert_eq!(f[0], -1.7);
    assert!((f[1] - qddot).abs() < 1e-12);
    let o = p.observe(&x, &u);
    assert!((o.qddot - qddot).abs() < 1e-12);
    assert_eq!((o.stiffness, o.damping), (60.0, c.d));
    assert!((o.p_rege - c.p0 * 1.7 * 1.7).abs() < 1e-15);
    assert!((o.p_actuator - 36.0 * -1.7).abs() < 1e-12);
    let w = p.powers(&x, &u);
    assert!((w[pflow::ACTUATOR] - o.p_actuator).abs() < 1e-12);
    assert!((w[pflow::REGE] - o.p_rege).abs() < 1e-15);
    assert!((w[pflow::DAMPER] - c.d * 1.7 * 1.7).abs() < 1e-15);
    assert!((w[pflow::FRICTION] - 0.02 * 1.7 * 1.7).abs() < 1e-15);
    // linearize returns derivative's f.
    assert_eq!(p.linearize(&x, &u).0, f);
}

#[test]
fn maccepa_powers_and_observation_follow_their_formulas() {
    let m = maccepa();
    let x = SVector::<f64, 6>::from([0.2, -1.1, 0.5, 0.7, 2.0, -3.0]);
    let u = Vector3::new(0.4, 0.9, 0.8);
    let sp = m.spring_at(&x);
    let c = m.damper.coefficients(0.8);
    let p = m.powers(&x, &u);
    let p_in1 = sp.torque * 2.0;
    let p_in2 = sp.force * m.params.r_drum * -3.0;
    assert!((p[flow::P_IN1] - p_in1).abs() < 1e-15);
    assert!((p[flow::P_IN2] - p_in2).abs() < 1e-15);
    assert!((p[flow::P_IN_POS] - (p_in1.max(0.0) + p_in2.max(0.0))).abs() < 1e-15);
    assert!(
        p_in1 > 0.0 && p_in2 < 0.0,
        "one input positive, one negative here"
    );
    // Both servos delivering power: the positive work is their sum.
    let both = SVector::<f64, 6>::from([0.2, -1.1, 0.5, 0.7, 2.0, 3.0]);
    let pb = m.powers(&both, &u);
    assert!(pb[flow::P_IN1] > 0.0 && pb[flow::P_IN2] > 0.0);
    assert_eq!(pb[flow::P_IN_POS], pb[flow::P_IN1] + pb[flow::P_IN2]);
    assert!((p[flow::P_OUT] - sp.torque * -1.1).abs() < 1e-15);
    assert!((p[flow::P_REGE] - c.p0 * 1.21).abs() < 1e-15);
    assert!((p[flow::P_DAMPER] - c.d * 1.21).abs() < 1e-15);
    assert!((p[flow::P_FRICTION] - m.params.friction * 1.21).abs() < 1e-15);
    let o = m.observe(&x, &u);
    assert_eq!(o.qddot, m.joint_acceleration(&x, &u));
    assert_eq!(o.qddot, m.derivative(&x, &u)[1]);
    assert_eq!((o.spring_torque, o.spring_force), (sp.torque, sp.force));
    assert_eq!((o.stiffness, o.spring_energy), (sp.stiffness, sp.energy));
    assert_eq!((o.damping, o.p_rege), (c.d, p[flow::P_REGE]));
    assert_eq!((o.p_in1, o.p_in2, o.p_out), (p_in1, p_in2, p[flow::P_OUT]));
    // The servos: critically damped, β² (u − θ) − 2β θ̇.
    let f = m.derivative(&x, &u);
    assert!((f[4] - (625.0 * (0.4 - 0.5) - 50.0 * 2.0)).abs() < 1e-12);
    assert!((f[5] - (625.0 * (0.9 - 0.7) - 50.0 * -3.0)).abs() < 1e-12);
    // The joint with an external torque: τ_s − (d + b) q̇ − τ_ext over the inertia.
    let ext = Maccepa::new(
        MaccepaParams {
            tau_ext: 0.05,
            ..reach_plant()
        },
        hybrid_hardware(),
    )
    .unwrap();
    let acc = (sp.torque + (c.d + m.params.friction) * 1.1 - 0.05) / m.params.inertia;
    assert!((ext.derivative(&x, &u)[1] - acc).abs() < 1e-9 * acc.abs());
}

/// The right-sided `∂x⁺/∂u3` at the kink, by a one-sided finite difference.
fn right_fd<M: Dynamics<NX, 3>, const NX: usize>(
    model: &M,
    rk4: &Rk4,
    x: &SVector<f64, NX>,
    u: &Vector3<f64>,
) -> SVector<f64, NX> {
    let h = 1e-7;
    let up = Vector3::new(u[0], u[1], u[2] + h);
    (rk4.step(model, x, &up) - rk4.step(model, x, u)) / h
}

#[test]
fn the_right_sided_damper_column_at_the_kink() {
    let rk4 = Rk4::new(0.02, 3).unwrap();
    // Pendulum with a damper whose d(u) has a kink at 0.3.
    let p = pendulum(lopsided());
    assert_eq!(p.control_breakpoints(), [None, None, Some(0.3)]);
    // The paper's (25, 50, 0.5) has equal slopes: no kink in d.
    let paper =
        DampingModule::from_bounds(25.0, 50.0, 0.5, Scheme::Hybrid, SwitchOver::At(0.5)).unwrap();
    assert_eq!(pendulum(paper).control_breakpoints(), [None; 3]);
    let (x, u) = (Vector2::new(0.3, -1.7), Vector3::new(0.9, 0.4, 0.3));
    let (_, _, fu) = p.rk4_step_linearized(&rk4, &x, &u);
    let right = p.rk4_jacobian_u_side(&rk4, &x, &u, [false, false, true], &fu);
    let full = p
        .rk4_step_linearized_side(&rk4, &x, &u, [false, false, true])
        .2;
    let fd = right_fd(&p, &rk4, &x, &u);
    assert!(
        (right.column(2) - fd).amax() < 1e-6 * fd.amax(),
        "{right} vs {fd}"
    );
    assert!((right - full).amax() < 1e-12 * full.amax());
    // The other columns are untouched, and the left column is the left slope's.
    assert_eq!(right.column(0), fu.column(0));
    assert!((right.column(2) - fu.column(2)).amax() > 0.1 * fu.column(2).amax());
    let r = p.damper.kink_slope_ratio(0.3).unwrap();
    assert!((right.column(2) - fu.column(2) * r).amax() < 1e-15);
    // Without right[2] nothing changes.
    assert_eq!(
        p.rk4_jacobian_u_side(&rk4, &x, &u, [true, true, false], &fu),
        fu
    );
    assert_eq!(p.rk4_step_linearized_side(&rk4, &x, &u, [false; 3]).2, fu);

    // MACCEPA with the hardware's kink at 0.5.
    let m = maccepa();
    assert_eq!(m.control_breakpoints(), [None, None, Some(0.5)]);
    let x = SVector::<f64, 6>::from([0.2, -1.1, 0.5, 0.7, 2.0, -3.0]);
    let u = Vector3::new(0.4, 0.9, 0.5);
    let (_, _, fu) = m.rk4_step_linearized(&rk4, &x, &u);
    let right = m.rk4_jacobian_u_side(&rk4, &x, &u, [false, false, true], &fu);
    let full = m
        .rk4_step_linearized_side(&rk4, &x, &u, [false, false, true])
        .2;
    let fd = right_fd(&m, &rk4, &x, &u);
    assert!(
        (right.column(2) - fd).amax() < 1e-5 * fd.amax(),
        "{right} vs {fd}"
    );
    assert!((right - full).amax() < 1e-12 * full.amax());
    assert!((right.column(2) - fu.column(2)).amax() > 1e-3 * fu.column(2).amax());
    assert_eq!(
        m.rk4_jacobian_u_side(&rk4, &x, &u, [true, false, false], &fu),
        fu
    );
    assert_eq!(m.rk4_step_linearized_side(&rk4, &x, &u, [false; 3]).2, fu);
    // A damper that is flat at the command (saturated) has no ratio: the side step is
    // linearised again, and equals the plain one there.
    let sat = Vector3::new(0.4, 0.9, 1.2);
    let (_, _, fu) = m.rk4_step_linearized(&rk4, &x, &sat);
    assert_eq!(
        m.rk4_jacobian_u_side(&rk4, &x, &sat, [false, false, true], &fu),
        fu
    );
}

#[test]
fn pendulum_with_a_non_unit_inertia() {
    // The physics tests use m = l = 1, where dividing by the inertia and multiplying by it
    // agree; here m l² = 0.637.
    let p = pendulum(lopsided());
    let rk4 = Rk4::new(0.02, 3).unwrap();
    let (x, u) = (Vector2::new(0.3, -1.7), Vector3::new(0.9, 0.4, 0.62));
    assert_eq!(rk4.step(&p, &x, &u), rk4.step_generic(&p, &x, &u));
    // Jacobians of f against central differences.
    let (f, a, b) = p.linearize(&x, &u);
    let h = 1e-6;
    for j in 0..2 {
        let mut e = Vector2::zeros();
        e[j] = h;
        let fd = (p.derivative(&(x + e), &u) - p.derivative(&(x - e), &u)) / (2.0 * h);
        assert!(
            (a.column(j) - fd).amax() < 1e-6 * (1.0 + fd.amax()),
            "{a} vs {fd}"
        );
    }
    for j in 0..3 {
        let mut e = Vector3::zeros();
        e[j] = h;
        let fd = (p.derivative(&x, &(u + e)) - p.derivative(&x, &(u - e))) / (2.0 * h);
        assert!(
            (b.column(j) - fd).amax() < 1e-6 * (1.0 + fd.amax()),
            "{b} vs {fd}"
        );
    }
    assert_eq!(f, p.derivative(&x, &u));
}

#[test]
fn the_maccepa_spring_follows_its_geometry() {
    // A(φ) = √(B² + C² − 2BC cos φ), the stretch A − |C − B| + r θ2, F = κ·stretch.
    let m = maccepa();
    let p = m.params;
    let (b, c) = (p.b_lever, p.c_lever);
    assert!(b != c && b * b != b + b, "a lever that tells B² from 2B");
    // At rest (φ = 0, no pretension) the spring is slack: no force, torque or energy.
    let rest = m.spring(0.3, 0.3, 0.0);
    assert!((rest.a - (c - b).abs()).abs() < 1e-15, "{rest:?}");
    assert!(rest.force.abs() < 1e-12 && rest.energy.abs() < 1e-15 && rest.torque == 0.0);
    for (phi, theta2) in [(0.4, 0.0), (std::f64::consts::FRAC_PI_2, 0.6), (-2.0, 1.1)] {
        let s = m.spring(0.1, 0.1 + phi, theta2);
        let a = (b * b + c * c - 2.0 * b * c * phi.cos()).sqrt();
        let stretch = a - (c - b).abs() + p.r_drum * theta2;
        assert!((s.phi - phi).abs() < 1e-15);
        assert!((s.a - a).abs() < 1e-15, "A at φ = {phi}");
        assert!(
            (s.force - p.kappa * stretch).abs() < 1e-12 * p.kappa,
            "F at φ = {phi}"
        );
        assert!((s.energy - 0.5 * p.kappa * stretch * stretch).abs() < 1e-12 * p.kappa);
        // The torque on the link is ∂E/∂φ, the stiffness ∂τ/∂φ, and ∂A/∂φ, ∂²A/∂φ²,
        // ∂τ/∂θ2 are what they name (central differences).
        let h = 1e-6;
        let (sp, sm) = (
            m.spring(0.1, 0.1 + phi + h, theta2),
            m.spring(0.1, 0.1 + phi - h, theta2),
        );
        let d = |f: fn(&regen_core::models::maccepa::Spring) -> f64| (f(&sp) - f(&sm)) / (2.0 * h);
        assert!((s.torque - d(|s| s.energy)).abs() < 1e-6 * s.torque.abs().max(1e-3));
        assert!((s.stiffness - d(|s| s.torque)).abs() < 1e-6 * s.stiffness.abs().max(1e-3));
        assert!((s.a_phi - d(|s| s.a)).abs() < 1e-8);
        assert!((s.a_phiphi - d(|s| s.a_phi)).abs() < 1e-7);
        let (tp, tm) = (
            m.spring(0.1, 0.1 + phi, theta2 + h),
            m.spring(0.1, 0.1 + phi, theta2 - h),
        );
        let t2 = (tp.torque - tm.torque) / (2.0 * h);
        assert!((s.torque_theta2 - t2).abs() < 1e-6 * t2.abs().max(1e-3));
    }
}

/// `ẋ = A x + B u`, a model that keeps every default of [`Dynamics`].
struct Linear;

impl Dynamics<2, 1> for Linear {
    fn derivative(&self, x: &Vector2<f64>, u: &SVector<f64, 1>) -> Vector2<f64> {
        let (a, b) = Self::ab();
        a * x + b * u
    }
    fn linearize(
        &self,
        x: &Vector2<f64>,
        u: &SVector<f64, 1>,
    ) -> (Vector2<f64>, SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>) {
        let (a, b) = Self::ab();
        (self.derivative(x, u), a, b)
    }
}

impl Linear {
    fn ab() -> (SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>) {
        (
            SMatrix::<f64, 2, 2>::new(0.0, 1.0, -4.0, -0.6),
            SMatrix::<f64, 2, 1>::new(0.0, 2.0),
        )
    }
}

#[test]
fn the_default_model_hooks_linearise_the_generic_rk4_step() {
    let m = Linear;
    let rk4 = Rk4::new(0.05, 3).unwrap();
    let (x, u) = (Vector2::new(0.3, -0.8), SVector::<f64, 1>::new(0.7));
    assert_eq!(
        m.control_breakpoints(),
        [None],
        "no kinks unless a model declares them"
    );
    // The default tangent: (f, A·sx, A·su + B).
    let sx = SMatrix::<f64, 2, 2>::new(1.0, 2.0, -0.5, 3.0);
    let su = SMatrix::<f64, 2, 1>::new(0.4, -1.5);
    let (f, tx, tu) = m.tangent(&x, &u, &sx, &su);
    let (a, b) = Linear::ab();
    assert_eq!((f, tx, tu), (m.derivative(&x, &u), a * sx, a * su + b));
    // For a linear model the RK4 step is linear, so its Jacobians are exact differences.
    let (x1, fx, fu) = rk4.step_linearized(&m, &x, &u);
    assert_eq!(x1, rk4.step(&m, &x, &u));
    for i in 0..2 {
        let mut e = Vector2::zeros();
        e[i] = 1.0;
        let col = rk4.step(&m, &(x + e), &u) - x1;
        assert!((fx.column(i) - col).norm() < 1e-12, "∂x⁺/∂x{i}");
    }
    let col = rk4.step(&m, &x, &(u + SVector::<f64, 1>::new(1.0))) - x1;
    assert!((fu.column(0) - col).norm() < 1e-12);
    // The side hooks fall back to the plain linearisation.
    assert_eq!(rk4.step_linearized_side(&m, &x, &u, [true]), (x1, fx, fu));
}
