//! Physical and numerical properties of the models and the integrator.

use nalgebra::{SMatrix, SVector, Vector2, Vector3};
use regen_core::damping::{DampingModule, Scheme, SwitchOver};
use regen_core::integrator::Rk4;
use regen_core::models::maccepa::{Maccepa, flow};
use regen_core::models::pendulum::{Pendulum, flow as pflow};
use regen_core::models::{Dynamics, EnergyFlows};
use regen_core::simulate::simulate;

/// The paper's damper circuit (the packaged reaching set-up's) with gear ratio `n_d`.
fn hardware(n_d: f64) -> regen_core::damping::MotorCircuit {
    use regen_core::setup::{ReachSetup, Setup};
    regen_core::damping::MotorCircuit {
        n_d,
        ..ReachSetup::packaged().damper.circuit
    }
}

/// The paper's MACCEPA-VD (the packaged reaching set-up's plant).
fn reach_plant() -> regen_core::models::maccepa::MaccepaParams {
    use regen_core::setup::{ReachSetup, Setup};
    ReachSetup::packaged().plant
}

/// The paper's §IV pendulum (the packaged pendulum set-up's plant).
fn pendulum_plant() -> regen_core::models::pendulum::PendulumParams {
    use regen_core::setup::{PendulumSetup, Setup};
    PendulumSetup::packaged().plant
}

fn maccepa(scheme: Scheme) -> Maccepa {
    let damper = DampingModule::from_circuit(&hardware(40.0), scheme, SwitchOver::At(0.5)).unwrap();
    Maccepa::new(reach_plant(), damper).unwrap()
}

fn pendulum() -> Pendulum {
    let damper =
        DampingModule::from_bounds(25.0, 50.0, 0.5, Scheme::Hybrid, SwitchOver::At(0.5)).unwrap();
    Pendulum::new(pendulum_plant(), damper).unwrap()
}

/// Deterministic sample points (a tiny LCG keeps the test free of RNG crates).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

fn maccepa_points(n: usize) -> Vec<(SVector<f64, 6>, Vector3<f64>)> {
    let mut r = Lcg(7);
    (0..n)
        .map(|_| {
            let x = SVector::<f64, 6>::from([
                r.next(-1.0, 1.0),
                r.next(-3.0, 3.0),
                r.next(-1.0, 1.0),
                r.next(0.0, 1.0),
                r.next(-5.0, 5.0),
                r.next(-5.0, 5.0),
            ]);
            // Keep u3 away from the kink at u_r = 0.5 where d(u) has one-sided slopes.
            let mut u3 = r.next(0.0, 1.0);
            if (u3 - 0.5).abs() < 0.01 {
                u3 += 0.05;
            }
            (x, Vector3::new(r.next(-1.0, 1.0), r.next(0.0, 1.0), u3))
        })
        .collect()
}

fn assert_close<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    b: &SMatrix<f64, R, C>,
    tol: f64,
    what: &str,
) {
    let scale = 1.0 + b.amax();
    assert!(
        (a - b).amax() <= tol * scale,
        "{what}: analytic\n{a}\nfinite differences\n{b}"
    );
}

fn fd_jacobians<F, const NX: usize, const NU: usize>(
    g: F,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
) -> (SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>)
where
    F: Fn(&SVector<f64, NX>, &SVector<f64, NU>) -> SVector<f64, NX>,
{
    let h = 1e-6;
    let mut a = SMatrix::<f64, NX, NX>::zeros();
    let mut b = SMatrix::<f64, NX, NU>::zeros();
    for j in 0..NX {
        let mut e = SVector::<f64, NX>::zeros();
        e[j] = h;
        a.set_column(j, &((g(&(x + e), u) - g(&(x - e), u)) / (2.0 * h)));
    }
    for j in 0..NU {
        let mut e = SVector::<f64, NU>::zeros();
        e[j] = h;
        b.set_column(j, &((g(x, &(u + e)) - g(x, &(u - e))) / (2.0 * h)));
    }
    (a, b)
}

#[test]
fn maccepa_jacobians_match_finite_differences() {
    for scheme in [Scheme::Hybrid, Scheme::Dynamic, Scheme::Regenerative] {
        let m = maccepa(scheme);
        for (x, u) in maccepa_points(20) {
            let (f, a, b) = m.linearize(&x, &u);
            assert_eq!(f, m.derivative(&x, &u));
            let (fa, fb) = fd_jacobians(|x, u| m.derivative(x, u), &x, &u);
            assert_close(&a, &fa, 1e-6, "df/dx");
            assert_close(&b, &fb, 1e-6, "df/du");
            // The sparse tangent equals the dense product.
            let sx = SMatrix::<f64, 6, 6>::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 - 2.0);
            let su = SMatrix::<f64, 6, 3>::from_fn(|i, j| ((i + 2 * j) % 4) as f64 - 1.5);
            let (_, tx, tu) = m.tangent(&x, &u, &sx, &su);
            assert_close(&tx, &(a * sx), 1e-13, "sparse A·sx");
            assert_close(&tu, &(a * su + b), 1e-13, "sparse A·su + B");
        }
    }
}

#[test]
fn pendulum_jacobians_match_finite_differences() {
    let p = pendulum();
    let mut r = Lcg(3);
    for _ in 0..20 {
        let x = Vector2::new(r.next(-1.0, 2.0), r.next(-4.0, 4.0));
        let u = Vector3::new(r.next(-1.5, 1.5), r.next(0.0, 1.0), r.next(0.0, 1.0));
        let (_, a, b) = p.linearize(&x, &u);
        let (fa, fb) = fd_jacobians(|x, u| p.derivative(x, u), &x, &u);
        assert_close(&a, &fa, 1e-7, "pendulum df/dx");
        assert_close(&b, &fb, 1e-7, "pendulum df/du");
    }
}

#[test]
fn rk4_jacobians_match_finite_differences() {
    let m = maccepa(Scheme::Hybrid);
    for substeps in [1, 5] {
        let rk4 = Rk4::new(0.02, substeps).unwrap();
        for (x, u) in maccepa_points(10) {
            let (xn, a, b) = rk4.step_linearized(&m, &x, &u);
            assert_close(&xn, &rk4.step(&m, &x, &u), 1e-14, "step");
            let (fa, fb) = fd_jacobians(|x, u| rk4.step(&m, x, u), &x, &u);
            assert_close(&a, &fa, 1e-7, "dx+/dx");
            assert_close(&b, &fb, 1e-7, "dx+/du");
        }
    }
}

/// `v` with `-0.0` made `+0.0`: the structured overrides skip terms that are exact zeros,
/// which can flip the sign of a zero entry and nothing else.
fn unsigned_zero_bits<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Vec<u64> {
    m.iter().map(|v| (v + 0.0).to_bits()).collect()
}

#[test]
fn maccepa_rk4_overrides_reproduce_the_generic_recursion_bit_for_bit() {
    let mut points = maccepa_points(40);
    // And on the kink and the saturation of u3.
    for u3 in [0.0, 0.5, 1.0, 1.2, -0.1] {
        points.push((points[0].0, Vector3::new(0.3, 0.6, u3)));
    }
    for scheme in [Scheme::Hybrid, Scheme::Dynamic, Scheme::Regenerative] {
        // An external torque enters the overrides' own copies of the joint equation.
        for (eps, tau_ext) in [(0.0, 0.0), (0.03, 0.0), (0.0, 0.05)] {
            let mut m = maccepa(scheme);
            m.damper = m.damper.smoothed(eps);
            m.params.tau_ext = tau_ext;
            for (dt, substeps) in [(0.02, 5), (0.02, 1), (0.013, 3)] {
                let rk4 = Rk4::new(dt, substeps).unwrap();
                for (x, u) in &points {
                    let x1 = rk4.step(&m, x, u);
                    assert_eq!(x1, rk4.step_generic(&m, x, u), "step at {x} {u}");
                    let (xl, a, b) = rk4.step_linearized(&m, x, u);
                    let (xg, ag, bg) = rk4.step_linearized_generic(&m, x, u);
                    assert_eq!(xl, xg);
                    assert_eq!(xl, x1, "the linearised step returns the plain step's state");
                    assert_eq!(
                        unsigned_zero_bits(&a),
                        unsigned_zero_bits(&ag),
                        "dx+/dx at {x} {u}"
                    );
                    assert_eq!(
                        unsigned_zero_bits(&b),
                        unsigned_zero_bits(&bg),
                        "dx+/du at {x} {u}"
                    );
                }
            }
        }
    }
}

#[test]
fn pendulum_rk4_override_reproduces_the_generic_recursion_bit_for_bit() {
    let mut r = Lcg(5);
    for eps in [0.0, 0.03] {
        let mut p = pendulum();
        p.damper = p.damper.smoothed(eps);
        for (dt, substeps) in [(0.02, 4), (0.05, 1)] {
            let rk4 = Rk4::new(dt, substeps).unwrap();
            for _ in 0..40 {
                let x = Vector2::new(r.next(-1.0, 2.0), r.next(-4.0, 4.0));
                let u = Vector3::new(r.next(-1.5, 1.5), r.next(0.0, 1.0), r.next(-0.1, 1.1));
                assert_eq!(rk4.step(&p, &x, &u), rk4.step_generic(&p, &x, &u));
                assert_eq!(rk4.step_linearized(&p, &x, &u).0, rk4.step(&p, &x, &u));
            }
        }
    }
}

#[test]
fn stiffness_is_the_derivative_of_the_spring_torque() {
    let m = maccepa(Scheme::Hybrid);
    let h = 1e-6;
    let mut r = Lcg(11);
    for _ in 0..50 {
        let (q, t1, t2) = (r.next(-1.2, 1.2), r.next(-1.2, 1.2), r.next(0.0, 1.1));
        let s = m.spring(q, t1, t2);
        let fd = (m.spring(q, t1 + h, t2).torque - m.spring(q, t1 - h, t2).torque) / (2.0 * h);
        assert!(
            (s.stiffness - fd).abs() < 1e-7 * (1.0 + fd.abs()),
            "k = {} vs {fd}",
            s.stiffness
        );
        // τ_s = F_s·B C sin φ / A and τ_s = ∂E_s/∂θ1, F_s r = ∂E_s/∂θ2.
        let p = reach_plant();
        let tau = s.force * p.b_lever * p.c_lever * s.phi.sin() / s.a;
        assert!((s.torque - tau).abs() < 1e-12);
        let de1 = (m.spring(q, t1 + h, t2).energy - m.spring(q, t1 - h, t2).energy) / (2.0 * h);
        assert!((s.torque - de1).abs() < 1e-8);
        let de2 = (m.spring(q, t1, t2 + h).energy - m.spring(q, t1, t2 - h).energy) / (2.0 * h);
        assert!((s.force * p.r_drum - de2).abs() < 1e-8);
        let da = (m.spring(q, t1 + h, t2).a_phi - m.spring(q, t1 - h, t2).a_phi) / (2.0 * h);
        assert!((s.a_phiphi - da).abs() < 1e-7);
    }
}

/// A servo-rich control sequence: steps in u1 and u2, u3 switching across u_r.
fn busy_controls(n: usize) -> Vec<Vector3<f64>> {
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

#[test]
fn maccepa_energy_balance_closes() {
    // E_s(T) − E_s(0) = ∫ (P_in1 + P_in2 − P_out) dt, and the link's kinetic energy
    // changes by ∫ (P_out − P_damper − P_friction) dt.
    let m = maccepa(Scheme::Hybrid);
    let x0 = SVector::<f64, 6>::from([0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_6, 0.0, 0.0]);
    let rk4 = Rk4::new(0.02, 5).unwrap();
    let traj = simulate(&m, &rk4, &x0, &busy_controls(75)).unwrap();
    let e = traj.total_energy();
    let xf = traj.final_state();
    let es = |x: &SVector<f64, 6>| m.spring_at(x).energy;
    let lhs = es(&xf) - es(&x0);
    let rhs = e[flow::P_IN1] + e[flow::P_IN2] - e[flow::P_OUT];
    let scale = e[flow::P_IN1].abs() + e[flow::P_IN2].abs();
    assert!(scale > 1e-2, "the test movement must move energy: {scale}");
    assert!(
        (lhs - rhs).abs() < 1e-5 * scale,
        "spring balance: ΔE_s = {lhs}, ∫P = {rhs}"
    );
    let ke = |x: &SVector<f64, 6>| 0.5 * m.params.inertia * x[1] * x[1];
    let rhs_k = e[flow::P_OUT] - e[flow::P_DAMPER] - e[flow::P_FRICTION];
    assert!((ke(&xf) - ke(&x0) - rhs_k).abs() < 1e-5 * scale);
    // Regeneration never exceeds alpha times the damper's dissipation.
    assert!(e[flow::P_REGE] > 0.0 && e[flow::P_REGE] <= m.damper.alpha * e[flow::P_DAMPER] + 1e-12);
    assert!(e[flow::P_IN_POS] >= e[flow::P_IN1] + e[flow::P_IN2] - 1e-12);
}

#[test]
fn energy_balance_is_off_with_a_coarse_grid_rule() {
    // Why energies are quadrature states: a rectangle rule on the 50 Hz grid misses the
    // servo transients. This guards the reason for the design, not just the design.
    let m = maccepa(Scheme::Hybrid);
    let x0 = SVector::<f64, 6>::from([0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_6, 0.0, 0.0]);
    let rk4 = Rk4::new(0.02, 5).unwrap();
    let traj = simulate(&m, &rk4, &x0, &busy_controls(75)).unwrap();
    let grid: f64 = traj
        .states
        .iter()
        .zip(&traj.controls)
        .map(|(x, u)| {
            let p = m.powers(x, u);
            (p[flow::P_IN1] + p[flow::P_IN2]) * 0.02
        })
        .sum();
    let e = traj.total_energy();
    let exact = e[flow::P_IN1] + e[flow::P_IN2];
    assert!(
        (grid - exact).abs() > 1e-3 * exact.abs(),
        "grid {grid} vs quadrature {exact}"
    );
}

#[test]
fn pendulum_work_balance_closes() {
    let p = pendulum();
    let rk4 = Rk4::new(0.02, 4).unwrap();
    let controls: Vec<_> = (0..50)
        .map(|k| Vector3::new(1.0, 0.6, (k as f64 * 0.03).min(1.0)))
        .collect();
    let traj = simulate(&p, &rk4, &Vector2::new(0.0, 0.0), &controls).unwrap();
    let e = traj.total_energy();
    let xf = traj.final_state();
    let ke = 0.5 * p.inertia() * xf[1] * xf[1];
    let rhs = e[pflow::ACTUATOR] - e[pflow::DAMPER] - e[pflow::FRICTION];
    assert!(
        (ke - rhs).abs() < 1e-6 * e[pflow::ACTUATOR].abs(),
        "{ke} vs {rhs}"
    );
}

#[test]
fn rk4_converges_at_fourth_order() {
    let m = maccepa(Scheme::Regenerative);
    let x0 = SVector::<f64, 6>::from([0.1, 0.5, 0.3, 0.6, 2.0, -1.0]);
    let u = Vector3::new(0.8, 0.9, 0.3);
    let reference = Rk4::new(0.1, 4096).unwrap().step(&m, &x0, &u);
    let err = |n: usize| (Rk4::new(0.1, n).unwrap().step(&m, &x0, &u) - reference).norm();
    let (e1, e2, e3) = (err(16), err(32), err(64));
    let (o1, o2) = ((e1 / e2).log2(), (e2 / e3).log2());
    assert!(
        (o1 - 4.0).abs() < 0.3 && (o2 - 4.0).abs() < 0.3,
        "orders {o1}, {o2} (errors {e1}, {e2}, {e3})"
    );
}

#[test]
fn simulate_rejects_non_finite_input() {
    let m = maccepa(Scheme::Hybrid);
    let rk4 = Rk4::new(0.02, 1).unwrap();
    let x0 = SVector::<f64, 6>::zeros();
    let mut u = busy_controls(5);
    u[2][0] = f64::NAN;
    assert!(simulate(&m, &rk4, &x0, &u).is_err());
    assert!(
        Rk4::new(0.0, 1).is_err() && Rk4::new(0.02, 0).is_err() && Rk4::new(f64::NAN, 1).is_err()
    );
}

#[test]
fn bidirectional_plant_is_mirror_symmetric() {
    // Mirroring q, θ1 and u1 mirrors the motion; the energies are unchanged.
    let m = maccepa(Scheme::Hybrid);
    let rk4 = Rk4::new(0.02, 5).unwrap();
    let x0 = SVector::<f64, 6>::from([0.0, 0.0, 0.0, 0.5, 0.0, 0.0]);
    let c = busy_controls(40);
    let mirrored: Vec<_> = c.iter().map(|u| Vector3::new(-u[0], u[1], u[2])).collect();
    let a = simulate(&m, &rk4, &x0, &c).unwrap();
    let b = simulate(&m, &rk4, &x0, &mirrored).unwrap();
    let (xa, xb) = (a.final_state(), b.final_state());
    for i in [0, 1, 2, 4] {
        assert!((xa[i] + xb[i]).abs() < 1e-12);
    }
    assert!((a.total_energy() - b.total_energy()).amax() < 1e-12);
}
