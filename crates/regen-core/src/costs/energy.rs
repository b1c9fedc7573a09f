//! Cost terms on the model's own powers (docs/MODEL.md §7.5, paper §V-B): the regeneration
//! reward `−w_rege·P_rege(u3, q̇)` and the positive servo power
//! `w_pos·(max(P_in1, 0) + max(P_in2, 0))`, the consumption of servos that cannot take
//! energy back (`P_in1 = τ_s θ̇1`, `P_in2 = F_s r θ̇2`).
//!
//! `max(P, 0)` is not smooth at `P = 0`, a kink in the *state*, which the solver's
//! breakpoints (kinks in a control) do not cover. It is smoothed instead,
//! `smax_ε(P) = ½ (P + √(P² + ε²))`, with the homotopy of `solver.smoothing` (a stage of
//! width `ε` smooths the damper's `d(u3)` over `ε` and the servo powers over
//! `ε·POWER_SCALE`), ending on the exact term at `ε = 0` (where the derivatives are
//! one-sided: those of `P` where `P > 0`, zero where `P ≤ 0`). `P_rege` has its kink in the
//! control `u3` at `u_r`, handled like the pendulum's: a breakpoint.

use nalgebra::{SMatrix, Vector3};

use crate::ilqr::RunningExpansion;
use crate::models::maccepa::{Maccepa, State};

/// The power scale of the smoothing: a homotopy stage of width `ε` smooths `max(P, 0)`
/// over `ε·POWER_SCALE` (W). The servos' powers in a movement reach a few tenths of a W.
pub const POWER_SCALE: f64 = 1.0;

/// The weights of the power terms and the current smoothing width of `max(·, 0)`, W.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnergyTerms {
    /// Weight of the regeneration reward `−w_rege·P_rege`, 1/(W·s) per unit of cost.
    pub w_rege: f64,
    /// Weight of the positive servo power.
    pub w_pos: f64,
    /// Weight of the servos' electrical supply power (MODEL.md §9.1; needs the model's
    /// `[losses.servo]`).
    pub w_el: f64,
    /// Smoothing width of `max(P, 0)`, W (0: the exact term).
    pub smoothing: f64,
    /// Give the backward pass only the positive semidefinite part of the reward's Hessian
    /// in `(q̇, u3)`. Where `u3` varies the reward is bilinear in `(u3, q̇)` and its Hessian
    /// indefinite at every `q̇ ≠ 0`; the exact one makes `Quu` indefinite, every pass is
    /// regularised and a plan can crawl. The reach planner polishes such a plan with this
    /// model (MODEL.md §7.5). The value and gradient stay exact, and with them the
    /// stationary points.
    pub convex_reward: bool,
}

/// `smax_ε(P)` and its first two derivatives in `P`.
#[inline]
fn smooth_max(p: f64, eps: f64) -> (f64, f64, f64) {
    if eps > 0.0 {
        let r = (p * p + eps * eps).sqrt();
        (
            0.5 * (p + r),
            0.5 * (1.0 + p / r),
            0.5 * eps * eps / (r * r * r),
        )
    } else if p > 0.0 {
        (p, 1.0, 0.0)
    } else {
        (0.0, 0.0, 0.0)
    }
}

/// The positive semidefinite part `V max(Λ, 0) Vᵀ` of the symmetric 2×2 matrix
/// `[[a, b], [b, c]]`, as `(a, b, c)`.
fn psd_part(a: f64, b: f64, c: f64) -> (f64, f64, f64) {
    let mean = 0.5 * (a + c);
    let radius = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    let (hi, lo) = (mean + radius, mean - radius);
    if lo >= 0.0 {
        return (a, b, c);
    }
    if hi <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    // The eigenvector of `hi`, from the row of `A − hi·I` that is not (near) zero.
    let (v0, v1) = if a >= c { (hi - c, b) } else { (b, hi - a) };
    let n = v0 * v0 + v1 * v1;
    (hi * v0 * v0 / n, hi * v0 * v1 / n, hi * v1 * v1 / n)
}

/// A servo power with its gradient and Hessian in the state.
struct ServoPower {
    value: f64,
    grad: State,
    hess: SMatrix<f64, 6, 6>,
}

/// `P_in1 = τ_s θ̇1` and `P_in2 = F_s r θ̇2` at `x`, with exact first and second derivatives.
fn servo_powers(plant: &Maccepa, x: &State) -> [ServoPower; 2] {
    servo_loads(plant, x).map(|(p, _)| p)
}

/// Each servo's power and the torque it delivers, `(P_in,i, τ_i)` with `τ_1 = τ_s` and
/// `τ_2 = F_s r`, with exact first and second derivatives in the state.
fn servo_loads(plant: &Maccepa, x: &State) -> [(ServoPower, ServoPower); 2] {
    let p = &plant.params;
    let (kappa, b, c, r) = (p.kappa, p.b_lever, p.c_lever, p.r_drum);
    let sp = plant.spring_at(x);
    let (s, co) = sp.phi.sin_cos();
    let (a, a1, a2) = (sp.a, sp.a_phi, sp.a_phiphi);
    let g = r * x[3] - (c - b).abs();
    let kbc = kappa * b * c;
    // h = sin φ / A and its φ-derivatives; τ_s = κBC (sin φ + g h).
    let h = s / a;
    let num = co * a - s * a1;
    let h1 = num / (a * a);
    let num1 = -s * a - s * a2;
    let h2 = (num1 * a - 2.0 * num * a1) / (a * a * a);
    let tau_phi = kbc * (co + g * h1); // = the stiffness
    let tau_phiphi = kbc * (-s + g * h2);
    let tau_t2 = kbc * r * h;
    let tau_phit2 = kbc * r * h1;
    // φ = θ1 − q: ∂φ/∂q = −1, ∂φ/∂θ1 = 1. Gradient and Hessian of τ_s in (q, θ1, θ2).
    let mut dtau = State::zeros();
    dtau[0] = -tau_phi;
    dtau[2] = tau_phi;
    dtau[3] = tau_t2;
    let mut htau = SMatrix::<f64, 6, 6>::zeros();
    for (i, si) in [(0, -1.0), (2, 1.0)] {
        for (j, sj) in [(0, -1.0), (2, 1.0)] {
            htau[(i, j)] = si * sj * tau_phiphi;
        }
        htau[(i, 3)] = si * tau_phit2;
        htau[(3, i)] = si * tau_phit2;
    }
    // F_s = κ (A − D + r θ2).
    let mut dforce = State::zeros();
    dforce[0] = -kappa * a1;
    dforce[2] = kappa * a1;
    dforce[3] = kappa * r;
    let mut hforce = SMatrix::<f64, 6, 6>::zeros();
    for (i, si) in [(0, -1.0), (2, 1.0)] {
        for (j, sj) in [(0, -1.0), (2, 1.0)] {
            hforce[(i, j)] = si * sj * kappa * a2;
        }
    }
    let product = |f: f64, df: &State, hf: &SMatrix<f64, 6, 6>, k: usize, scale: f64| {
        // P = scale·f(x)·x_k: ∇P = scale (x_k ∇f + f e_k), ∇²P = scale (x_k ∇²f + e_k ∇fᵀ + ∇f e_kᵀ).
        let mut grad = df * x[k];
        grad[k] += f;
        let mut hess = hf * x[k];
        for j in 0..6 {
            hess[(k, j)] += df[j];
            hess[(j, k)] += df[j];
        }
        ServoPower {
            value: scale * f * x[k],
            grad: grad * scale,
            hess: hess * scale,
        }
    };
    [
        (
            product(sp.torque, &dtau, &htau, 4, 1.0),
            ServoPower {
                value: sp.torque,
                grad: dtau,
                hess: htau,
            },
        ),
        (
            product(sp.force, &dforce, &hforce, 5, r),
            ServoPower {
                value: r * sp.force,
                grad: dforce * r,
                hess: hforce * r,
            },
        ),
    ]
}

/// Each servo's supply power `P_el,i` (or `max(P_el,i, 0)` for a driver that does not
/// regenerate) with its gradient and Hessian in the state; the gear's driving/driven step
/// and the supply's `max` smoothed over `eps` (W), exact at 0 (MODEL.md §9.1). Empty
/// without `[losses.servo]`.
fn servo_supplies(plant: &Maccepa, x: &State, eps: f64) -> Vec<ServoPower> {
    let Some(drive) = plant.losses.servo else {
        return Vec::new();
    };
    servo_loads(plant, x)
        .into_iter()
        .map(|(p, t)| {
            let v = drive.electrical(p.value, t.value, eps);
            let grad = p.grad * v.d_p + t.grad * v.d_t;
            let pt = p.grad * t.grad.transpose();
            let hess = p.hess * v.d_p
                + t.hess * v.d_t
                + p.grad * p.grad.transpose() * v.d_pp
                + (pt + pt.transpose()) * v.d_pt
                + t.grad * t.grad.transpose() * v.d_tt;
            if drive.regenerative {
                return ServoPower {
                    value: v.value,
                    grad,
                    hess,
                };
            }
            let (m, m1, m2) = smooth_max(v.value, eps);
            ServoPower {
                value: m,
                grad: grad * m1,
                hess: hess * m1 + grad * grad.transpose() * m2,
            }
        })
        .collect()
}

impl EnergyTerms {
    pub fn is_zero(&self) -> bool {
        self.w_rege == 0.0 && self.w_pos == 0.0 && self.w_el == 0.0
    }

    /// The terms' running cost (per unit time) at `(x, u)`.
    #[inline]
    pub fn running(&self, plant: &Maccepa, x: &State, u: &Vector3<f64>) -> f64 {
        let mut l = 0.0;
        if self.w_rege != 0.0 {
            l -= self.w_rege * plant.rege_power(u[2], x[1]).value;
        }
        if self.w_pos != 0.0 {
            for p in servo_powers(plant, x) {
                l += self.w_pos * smooth_max(p.value, self.smoothing).0;
            }
        }
        if self.w_el != 0.0 {
            for p in servo_supplies(plant, x, self.smoothing) {
                l += self.w_el * p.value;
            }
        }
        l
    }

    /// Adds the terms' value, gradients and Hessians to `e` (per unit time). `plant`'s
    /// damper decides the one-sided derivatives of `P_rege` at its kink.
    pub fn add_expansion(
        &self,
        plant: &Maccepa,
        x: &State,
        u: &Vector3<f64>,
        e: &mut RunningExpansion<6, 3>,
    ) {
        if self.w_rege != 0.0 {
            let p = plant.rege_power(u[2], x[1]);
            let w = self.w_rege;
            e.l -= w * p.value;
            e.lx[1] -= w * p.d_qdot;
            e.lu[2] -= w * p.d_u;
            let (a, b, c) = (-w * p.d_qdotqdot, -w * p.d_uqdot, -w * p.d_uu);
            let (a, b, c) = if self.convex_reward {
                psd_part(a, b, c)
            } else {
                (a, b, c)
            };
            e.lxx[(1, 1)] += a;
            e.lux[(2, 1)] += b;
            e.luu[(2, 2)] += c;
        }
        if self.w_pos != 0.0 {
            for p in servo_powers(plant, x) {
                let (m, m1, m2) = smooth_max(p.value, self.smoothing);
                e.l += self.w_pos * m;
                e.lx += p.grad * (self.w_pos * m1);
                e.lxx += (p.hess * m1 + p.grad * p.grad.transpose() * m2) * self.w_pos;
            }
        }
        if self.w_el != 0.0 {
            for p in servo_supplies(plant, x, self.smoothing) {
                e.l += self.w_el * p.value;
                e.lx += p.grad * self.w_el;
                e.lxx += p.hess * self.w_el;
            }
        }
    }

    /// The servo powers `(P_in1, P_in2)` at `x` (as the energy books define them).
    pub fn servo_powers(plant: &Maccepa, x: &State) -> [f64; 2] {
        servo_powers(plant, x).map(|p| p.value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::costs::ReachCost;
    use crate::models::EnergyFlows;
    use crate::ocp::StageCost;

    fn plant() -> Maccepa {
        crate::costs::tests::packaged_plant(0.5)
    }

    fn cost(w_rege: f64, w_pos: f64, smoothing: f64) -> ReachCost {
        ReachCost {
            target: 0.7,
            weights: [1000.0, 1.0, 500.0, 1e-6],
            u3_ref: 0.5,
            terminal_weight: 0.0,
            terminal_rest: 0.0,
            energy: EnergyTerms {
                w_rege,
                w_pos,
                w_el: 0.0,
                smoothing,
                convex_reward: false,
            },
            plant: plant(),
        }
    }

    /// The expansion's gradient and Hessian against central differences of the cost.
    fn matches_differences(c: &ReachCost, x: &State, u: &Vector3<f64>) {
        let h = 1e-6;
        let e = c.running_expansion(x, u);
        assert!((e.l - c.running(x, u)).abs() < 1e-12 * (1.0 + e.l.abs()));
        for j in 0..6 {
            let mut d = State::zeros();
            d[j] = h;
            let fd = (c.running(&(x + d), u) - c.running(&(x - d), u)) / (2.0 * h);
            assert!(
                (e.lx[j] - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                "lx[{j}] {} vs {fd}",
                e.lx[j]
            );
            let col = (c.running_expansion(&(x + d), u).lx - c.running_expansion(&(x - d), u).lx)
                / (2.0 * h);
            for i in 0..6 {
                assert!(
                    (e.lxx[(i, j)] - col[i]).abs() < 1e-5 * (1.0 + col[i].abs()),
                    "lxx[{i},{j}] {} vs {}",
                    e.lxx[(i, j)],
                    col[i]
                );
            }
            let colu = (c.running_expansion(&(x + d), u).lu - c.running_expansion(&(x - d), u).lu)
                / (2.0 * h);
            for i in 0..3 {
                assert!(
                    (e.lux[(i, j)] - colu[i]).abs() < 1e-5 * (1.0 + colu[i].abs()),
                    "lux[{i},{j}]"
                );
            }
        }
        for j in 0..3 {
            let mut d = Vector3::zeros();
            d[j] = h;
            let fd = (c.running(x, &(u + d)) - c.running(x, &(u - d))) / (2.0 * h);
            assert!(
                (e.lu[j] - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                "lu[{j}] {} vs {fd}",
                e.lu[j]
            );
            let col = (c.running_expansion(x, &(u + d)).lu - c.running_expansion(x, &(u - d)).lu)
                / (2.0 * h);
            for i in 0..3 {
                assert!(
                    (e.luu[(i, j)] - col[i]).abs() < 1e-5 * (1.0 + col[i].abs()),
                    "luu[{i},{j}]"
                );
            }
        }
    }

    const STATES: [[f64; 6]; 4] = [
        [0.1, 0.5, 0.6, 0.5, 1.0, -0.3],
        [-0.8, -2.0, 0.2, 1.0, 0.4, 0.7],
        [0.3, 1.0, -0.4, 0.2, -2.0, 1.5],
        [0.0, 0.0, 0.9, 0.7, 0.3, -0.2],
    ];

    #[test]
    fn power_terms_match_finite_differences_smoothed_and_exact() {
        for &(w_rege, w_pos) in &[(3.0, 0.0), (0.0, 2.0), (3.0, 2.0)] {
            for smoothing in [0.05, 0.0] {
                let c = cost(w_rege, w_pos, smoothing);
                for x in STATES {
                    // u3 off the kink at u_r = 0.5; with ε = 0 the powers here are off 0.
                    for u3 in [0.3, 0.8] {
                        matches_differences(&c, &State::from(x), &Vector3::new(0.3, 0.9, u3));
                    }
                }
            }
        }
    }

    #[test]
    fn the_convex_reward_keeps_value_and_gradient_and_gives_the_hessians_psd_part() {
        let exact = cost(3.0, 2.0, 0.0);
        let convex = ReachCost {
            energy: EnergyTerms {
                convex_reward: true,
                ..exact.energy
            },
            ..exact
        };
        let base = cost(0.0, 2.0, 0.0);
        for x in STATES {
            let x = State::from(x);
            for u3 in [0.3, 0.8] {
                let u = Vector3::new(0.3, 0.9, u3);
                let (e, v, b) = (
                    exact.running_expansion(&x, &u),
                    convex.running_expansion(&x, &u),
                    base.running_expansion(&x, &u),
                );
                assert_eq!((v.l, v.lx, v.lu), (e.l, e.lx, e.lu));
                // The reward's own block in (q̇, u3): exact, and what the pass is given.
                let block = |m: &RunningExpansion<6, 3>| {
                    nalgebra::Matrix2::new(
                        m.lxx[(1, 1)] - b.lxx[(1, 1)],
                        m.lux[(2, 1)] - b.lux[(2, 1)],
                        m.lux[(2, 1)] - b.lux[(2, 1)],
                        m.luu[(2, 2)] - b.luu[(2, 2)],
                    )
                };
                let (he, hv) = (block(&e), block(&v));
                let eig = he.symmetric_eigen();
                let want = eig.eigenvectors
                    * nalgebra::Matrix2::from_diagonal(&eig.eigenvalues.map(|l| l.max(0.0)))
                    * eig.eigenvectors.transpose();
                assert!(eig.eigenvalues.min() < 0.0, "indefinite where q̇ ≠ 0: {he}");
                assert!(
                    (hv - want).abs().max() < 1e-9 * he.abs().max(),
                    "{hv} vs {want}"
                );
                // Nothing else changes.
                let mut rest = v.lxx - e.lxx;
                rest[(1, 1)] = 0.0;
                assert_eq!(rest.abs().max(), 0.0);
            }
        }
        assert_eq!(psd_part(2.0, 1.0, 3.0), (2.0, 1.0, 3.0));
        assert_eq!(psd_part(-2.0, 1.0, -3.0), (0.0, 0.0, 0.0));
        assert_eq!(psd_part(-2.0, 0.0, 3.0), (0.0, 0.0, 3.0));
        assert_eq!(psd_part(2.0, 0.0, -3.0), (2.0, 0.0, 0.0));
    }

    #[test]
    fn the_powers_are_the_energy_books_powers_and_the_terms_their_definitions() {
        let p = plant();
        for x in STATES {
            let x = State::from(x);
            let u = Vector3::new(0.2, 0.5, 0.4);
            let books = p.powers(&x, &u);
            let [p1, p2] = EnergyTerms::servo_powers(&p, &x);
            assert_eq!((p1, p2), (books[0], books[1]));
            let exact = cost(0.7, 1.3, 0.0);
            let base = cost(0.0, 0.0, 0.0);
            let want = -0.7 * books[4] + 1.3 * (p1.max(0.0) + p2.max(0.0));
            assert!((exact.running(&x, &u) - base.running(&x, &u) - want).abs() < 1e-12);
            // The smoothed max lies above the max by at most ε/2 per power and tends to it.
            let s = cost(0.0, 1.0, 0.01).running(&x, &u) - base.running(&x, &u);
            let m = p1.max(0.0) + p2.max(0.0);
            assert!(s >= m && s - m <= 0.01 + 1e-15, "{s} vs {m}");
        }
        assert_eq!(smooth_max(-1.0, 0.0), (0.0, 0.0, 0.0));
        assert_eq!(smooth_max(2.0, 0.0), (2.0, 1.0, 0.0));
        let (v, d1, d2) = smooth_max(0.0, 0.2);
        assert!((v - 0.1).abs() < 1e-15 && (d1 - 0.5).abs() < 1e-15 && (d2 - 2.5).abs() < 1e-12);
    }

    #[test]
    fn the_regeneration_reward_has_the_damper_kink_as_a_breakpoint() {
        assert_eq!(cost(0.0, 1.0, 0.0).control_breakpoints(), [None; 3]);
        assert_eq!(
            cost(1.0, 0.0, 0.0).control_breakpoints(),
            [None, None, Some(0.5)]
        );
        // Right of the kink the reward's u3-slope is the right-sided one.
        let c = cost(1.0, 0.0, 0.0);
        let x = State::from([0.1, 2.0, 0.6, 0.5, 1.0, -0.3]);
        let u = Vector3::new(0.3, 0.9, 0.5);
        let left = c.running_expansion(&x, &u).lu[2];
        let right = c.running_expansion_side(&x, &u, [false, false, true]).lu[2];
        let d = c.plant.damper;
        let pl = d.rege_power(0.5, 2.0).d_u;
        let pr = d.with_right_derivatives().rege_power(0.5, 2.0).d_u;
        assert!(
            pl > 0.0 && pr < 0.0,
            "P_rege rises to u_r and falls after it"
        );
        assert!(
            (right - left - (pl - pr)).abs() < 1e-9,
            "{left} {right} {pl} {pr}"
        );
        assert_eq!(
            c.running_expansion_side(&x, &u, [false; 3]).lu,
            c.running_expansion(&x, &u).lu
        );
    }

    /// The packaged plant with the rig's servo electrics (MODEL.md §9.1) and the storage law.
    fn lossy_plant(regenerative: bool, width: f64) -> Maccepa {
        let s = <crate::setup::ReachSetup as crate::setup::Setup>::packaged();
        let c = s.damper.circuit;
        let losses = crate::losses::Losses {
            servo: Some(crate::losses::ServoDrive {
                k_s: 0.012,
                r_s: 6.0,
                n_s: 300.0,
                eta_s: 0.6,
                regenerative,
            }),
            storage: Some(crate::losses::Storage {
                voltage: 1.0,
                diode_drop: 0.3,
                efficiency: 0.9,
                width,
            }),
            ..Default::default()
        };
        plant().with_losses(crate::losses::LossTerms::new(
            &losses, c.k_t, c.r_m, c.r_l, c.n_d,
        ))
    }

    #[test]
    fn the_electrical_servo_term_and_the_storage_reward_match_finite_differences() {
        for regenerative in [false, true] {
            for smoothing in [0.05, 0.01] {
                let mut c = cost(2.0, 0.0, smoothing);
                c.energy.w_el = 3.0;
                c.plant = lossy_plant(regenerative, 0.05);
                for x in STATES {
                    for u3 in [0.3, 0.8] {
                        matches_differences(&c, &State::from(x), &Vector3::new(0.3, 0.9, u3));
                    }
                }
            }
        }
    }

    #[test]
    fn the_exact_electrical_term_is_the_books_supply_power() {
        for regenerative in [false, true] {
            let p = lossy_plant(regenerative, 0.0);
            let mut c = cost(0.0, 0.0, 0.0);
            c.plant = p;
            let base = c.running(&State::from(STATES[0]), &Vector3::new(0.2, 0.5, 0.4));
            c.energy.w_el = 1.0;
            for x in STATES {
                let x = State::from(x);
                let u = Vector3::new(0.2, 0.5, 0.4);
                let books = p.powers(&x, &u);
                let mut b = c;
                b.energy.w_el = 0.0;
                let got = c.running(&x, &u) - b.running(&x, &u);
                assert!(
                    (got - books[crate::models::maccepa::flow::P_EL]).abs() < 1e-12,
                    "{got} vs {}",
                    books[crate::models::maccepa::flow::P_EL]
                );
                assert!(books[crate::models::maccepa::flow::P_EL] != 0.0);
            }
            assert!(base.is_finite());
        }
    }
}
