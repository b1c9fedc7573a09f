//! Second derivatives of MACCEPA's RK4 interval map, for the planner's second-order (DDP)
//! terms: the Hessians of `q⁺` and `q̇⁺` in `z = (x, u)` (9 × 9).
//!
//! Only the joint row `q̈ = g(q, q̇, θ1, θ2, u3) = (τ_s(θ1 − q, θ2) − (d(u3) + b)·q̇ − τ_ext)/m`
//! of `f` is nonlinear; the servo rows are linear, so `θ⁺`, `θ̇⁺` are affine in `z` and only
//! `q⁺`, `q̇⁺` have Hessians. For a composition of linear maps and evaluations of `g`, the
//! Hessian of an output `F` is the sum over every evaluation of `g` (each RK4 stage `i`) of
//! `ω_i·∇²g(y_i)[S_i, S_i]`: `∇²g` at the stage point, contracted with the stage point's
//! sensitivities `S_i = ∂(q, q̇, θ1, θ2, u3)/∂z` (the forward tangent of
//! `rk4_step_linearized`), weighted by `ω_i = ∂F/∂k_i[q̇]`, the adjoint of the stage's
//! `q̈` value.
//!
//! The adjoints of `q̈` values close over the joint components: a `q̈` value feeds later
//! `q`, `q̇` only, and the servo states never depend on them. So per sub-step the weights
//! come from a reverse sweep over its four stages with 2-vector adjoints (for the two unit
//! adjoints of the sub-step's end `q`, `q̇`), which also gives the sub-step's joint block
//! `Φ_t = ∂(q, q̇)_{t+1}/∂(q, q̇)_t`; the sub-steps are then chained forward,
//! `Y_t^b = Σ_a Φ_t[b][a]·Y_{t−1}^a + Σ_i ℓ_i[b]·P_i`, ending at `Y^0 = ∇²q⁺`,
//! `Y^1 = ∇²q̇⁺`. Nothing grows with the number of sub-steps.
//!
//! The state and Jacobians are those of `rk4_step_linearized`, bit for bit: the stage
//! arithmetic is the same (tested).

use nalgebra::SMatrix;

use super::{Control, Maccepa, StageTangent, State};
use crate::damping::Coefficients;
use crate::ilqr::StepHessian;
use crate::integrator::Rk4;

/// Inputs `z = (q, q̇, θ1, θ2, θ̇1, θ̇2, u1, u2, u3)`.
const NZ: usize = 9;
/// Entries of a symmetric `NZ × NZ` matrix (upper triangle, row by row).
const NP: usize = NZ * (NZ + 1) / 2;

/// `PACKED[i][j]`: where entry `(i, j)` of a symmetric matrix is stored.
const PACKED: [[usize; NZ]; NZ] = {
    let mut t = [[0; NZ]; NZ];
    let (mut i, mut n) = (0, 0);
    // Row by row until all NP entries are placed.
    while n < NP {
        let mut j = i;
        while j < NZ {
            t[i][j] = n;
            t[j][i] = n;
            n += 1;
            j += 1;
        }
        i += 1;
    }
    t
};
// The table fills exactly the packed storage.
const _: () = assert!(PACKED[NZ - 1][NZ - 1] + 1 == NP);

/// A symmetric 9 × 9 matrix, packed.
type Sym = [f64; NP];

/// One stage's contribution to the second derivatives: the joint row's `∂q̈/∂q`, `∂q̈/∂q̇`
/// (for the reverse sweep) and `P = ∇²g[S, S]`.
struct StageSecond {
    r0: f64,
    r1: f64,
    p: Sym,
}

impl Maccepa {
    /// `rk4_step_linearized` and the Hessians of `q⁺` and `q̇⁺` in `z`.
    pub(super) fn rk4_second(
        &self,
        rk4: &Rk4,
        x: &State,
        u: &Control,
    ) -> (State, SMatrix<f64, 6, 6>, SMatrix<f64, 6, 3>, [Sym; 2]) {
        let h = rk4.h();
        let c = self.link_coefficients(u[2]);
        let mut x = *x;
        let mut jq = [0.0; 9];
        let mut jw = [0.0; 9];
        jq[0] = 1.0;
        jw[1] = 1.0;
        let mut st = [1.0, 0.0, 0.0];
        let mut so = [0.0, 1.0, 0.0];
        let w = h / 6.0;
        // Y^0, Y^1: the Hessians of q and q̇ at the current sub-step's end.
        let mut y = [[0.0; NP]; 2];
        for _ in 0..rk4.substeps {
            let (s1, d1) = self.stage_tangent_second(&x, u, &c, &jq, &jw, &st, &so);
            let (x2, jq2, jw2, st2, so2) = Self::stage_point(&x, &jq, &jw, &st, &so, &s1, 0.5 * h);
            let (s2, d2) = self.stage_tangent_second(&x2, u, &c, &jq2, &jw2, &st2, &so2);
            let (x3, jq3, jw3, st3, so3) = Self::stage_point(&x, &jq, &jw, &st, &so, &s2, 0.5 * h);
            let (s3, d3) = self.stage_tangent_second(&x3, u, &c, &jq3, &jw3, &st3, &so3);
            let (x4, jq4, jw4, st4, so4) = Self::stage_point(&x, &jq, &jw, &st, &so, &s3, h);
            let (s4, d4) = self.stage_tangent_second(&x4, u, &c, &jq4, &jw4, &st4, &so4);
            x += (s1.f + (s2.f + s3.f) * 2.0 + s4.f) * w;
            let comb =
                |a: f64, k1: f64, k2: f64, k3: f64, k4: f64| a + (k1 + (k2 + k3) * 2.0 + k4) * w;
            for j in 0..9 {
                jq[j] = comb(jq[j], s1.jq[j], s2.jq[j], s3.jq[j], s4.jq[j]);
                jw[j] = comb(jw[j], s1.jw[j], s2.jw[j], s3.jw[j], s4.jw[j]);
            }
            for j in 0..3 {
                st[j] = comb(st[j], s1.st[j], s2.st[j], s3.st[j], s4.st[j]);
                so[j] = comb(so[j], s1.so[j], s2.so[j], s3.so[j], s4.so[j]);
            }
            let stages = [&d1, &d2, &d3, &d4];
            // Per unit adjoint b of the sub-step's end (q, q̇): the stage weights ℓ[i][b] and
            // row b of Φ_t.
            let mut ell = [[0.0; 2]; 4];
            let mut phi = [[0.0; 2]; 2];
            for b in 0..2 {
                let mut lam = [0.0; 2];
                lam[b] = 1.0;
                let (l, z) = Self::reverse_substep(&stages, lam, h, w);
                for i in 0..4 {
                    ell[i][b] = l[i];
                }
                phi[b] = z;
            }
            let [y0, y1] = y;
            for e in 0..NP {
                y[0][e] = phi[0][0] * y0[e] + phi[0][1] * y1[e];
                y[1][e] = phi[1][0] * y0[e] + phi[1][1] * y1[e];
            }
            for (l, d) in ell.iter().zip(stages) {
                for e in 0..NP {
                    y[0][e] += l[0] * d.p[e];
                    y[1][e] += l[1] * d.p[e];
                }
            }
        }
        let mut sx = SMatrix::<f64, 6, 6>::zeros();
        let mut su = SMatrix::<f64, 6, 3>::zeros();
        for j in 0..6 {
            sx[(0, j)] = jq[j];
            sx[(1, j)] = jw[j];
        }
        for j in 0..3 {
            su[(0, j)] = jq[6 + j];
            su[(1, j)] = jw[6 + j];
        }
        for i in 0..2 {
            sx[(2 + i, 2 + i)] = st[0];
            sx[(2 + i, 4 + i)] = st[1];
            su[(2 + i, i)] = st[2];
            sx[(4 + i, 2 + i)] = so[0];
            sx[(4 + i, 4 + i)] = so[1];
            su[(4 + i, i)] = so[2];
        }
        (x, sx, su, y)
    }

    /// The reverse sweep over one sub-step's four stages with the adjoint `lam` of its end
    /// `(q, q̇)`: the adjoints of the stages' `q̈` values and that of its start `(q, q̇)`.
    ///
    /// `x⁺ = x + w(k1 + 2k2 + 2k3 + k4)` with stage points `x`, `x + (h/2)k1`,
    /// `x + (h/2)k2`, `x + h·k3`; the joint block of `∂k/∂y` is `[[0, 1], [r0, r1]]`.
    #[inline(always)]
    fn reverse_substep(
        stages: &[&StageSecond; 4],
        lam: [f64; 2],
        h: f64,
        w: f64,
    ) -> ([f64; 4], [f64; 2]) {
        let tr = |s: &StageSecond, k: [f64; 2]| [s.r0 * k[1], k[0] + s.r1 * k[1]];
        let add = |a: [f64; 2], c: f64, b: [f64; 2]| [a[0] + c * b[0], a[1] + c * b[1]];
        let k4 = [w * lam[0], w * lam[1]];
        let y4 = tr(stages[3], k4);
        let k3 = add([2.0 * w * lam[0], 2.0 * w * lam[1]], h, y4);
        let y3 = tr(stages[2], k3);
        let k2 = add([2.0 * w * lam[0], 2.0 * w * lam[1]], 0.5 * h, y3);
        let y2 = tr(stages[1], k2);
        let k1 = add(k4, 0.5 * h, y2);
        let y1 = tr(stages[0], k1);
        let z = [
            lam[0] + y1[0] + y2[0] + y3[0] + y4[0],
            lam[1] + y1[1] + y2[1] + y3[1] + y4[1],
        ];
        ([k1[1], k2[1], k3[1], k4[1]], z)
    }

    /// `stage_tangent` (the same values) and the stage's second-order data.
    #[inline(always)]
    fn stage_tangent_second(
        &self,
        x: &State,
        u: &Control,
        c: &Coefficients,
        jq: &[f64; 9],
        jw: &[f64; 9],
        st: &[f64; 3],
        so: &[f64; 3],
    ) -> (StageTangent, StageSecond) {
        let p = &self.params;
        let sp = self.spring_at(x);
        // `joint_row_with`, keeping the spring.
        let inv = 1.0 / p.inertia;
        let (beta, beta2) = (p.beta, p.beta * p.beta);
        let f = State::new(
            x[1],
            (sp.torque - (c.d + p.friction) * x[1] - p.tau_ext) * inv,
            x[4],
            x[5],
            beta2 * (u[0] - x[2]) - 2.0 * beta * x[4],
            beta2 * (u[1] - x[3]) - 2.0 * beta * x[5],
        );
        let row = [
            -sp.stiffness * inv,
            -(c.d + p.friction) * inv,
            sp.stiffness * inv,
            sp.torque_theta2 * inv,
        ];
        // `stage_tangent` on that row.
        let mut kw = [0.0; 9];
        for j in 0..9 {
            kw[j] = row[0] * jq[j] + row[1] * jw[j];
        }
        for m in 0..3 {
            kw[2 + 2 * m] += row[2] * st[m];
            kw[3 + 2 * m] += row[3] * st[m];
        }
        kw[8] += -c.d_u * x[1] * inv;
        let ko = [
            -beta2 * st[0] - 2.0 * beta * so[0],
            -beta2 * st[1] - 2.0 * beta * so[1],
            -beta2 * st[2] - 2.0 * beta * so[2] + beta2,
        ];
        let tangent = StageTangent {
            f,
            jq: *jw,
            jw: kw,
            st: *so,
            so: ko,
        };

        // ∇²g: τ_s = κ·S·(1 + G/A) with S = BC sin φ = A·A_φ, BC cos φ = A·A_φφ + A_φ²,
        // G = r θ2 − |C − B|.
        let (a, a1, a2) = (sp.a, sp.a_phi, sp.a_phiphi);
        let s = a * a1;
        let cb = a * a2 + a1 * a1;
        let g = p.r_drum * x[3] - (p.c_lever - p.b_lever).abs();
        let ai = 1.0 / a;
        let tau_pp = p.kappa
            * (-s
                + g * (-s * ai - (2.0 * cb * a1 + s * a2) * ai * ai
                    + 2.0 * s * a1 * a1 * ai * ai * ai));
        let tau_pt = p.kappa * p.r_drum * (cb * ai - s * a1 * ai * ai);
        let (gpp, gpt, gwu, guu) = (
            tau_pp * inv,
            tau_pt * inv,
            -c.d_u * inv,
            -c.d_uu * x[1] * inv,
        );
        // Sensitivities of φ = θ1 − q and θ2 at the stage point (θ_i: the servo block in
        // the columns of servo i).
        let mut phi = [0.0; 9];
        for j in 0..9 {
            phi[j] = -jq[j];
        }
        let mut th = [0.0; 9];
        for m in 0..3 {
            phi[2 + 2 * m] += st[m];
            th[3 + 2 * m] = st[m];
        }
        // P = gpp φφᵀ + gpt (φθᵀ + θφᵀ) + gwu (w e8ᵀ + e8 wᵀ) + guu e8 e8ᵀ, w = ∂q̇.
        let mut t = [0.0; 9];
        for j in 0..9 {
            t[j] = gpp * phi[j] + gpt * th[j];
        }
        let mut pm = [0.0; NP];
        let mut e = 0;
        for i in 0..NZ {
            for j in i..NZ {
                pm[e] = phi[i] * t[j];
                e += 1;
            }
        }
        // The other half of gpt (φθᵀ + θφᵀ): θ is zero but in the columns of servo 2.
        for m in 0..3 {
            let i = 3 + 2 * m;
            let c = gpt * st[m];
            for j in i..NZ {
                pm[PACKED[i][j]] += c * phi[j];
            }
        }
        for i in 0..NZ {
            pm[PACKED[i][8]] += gwu * jw[i];
        }
        pm[PACKED[8][8]] += gwu * jw[8] + guu;
        (
            tangent,
            StageSecond {
                r0: row[0],
                r1: row[1],
                p: pm,
            },
        )
    }
}

/// The blocks of a packed Hessian in `z = (x, u)`.
fn blocks(p: &Sym) -> StepHessian<6, 3> {
    let mut out = StepHessian::zeros();
    for i in 0..6 {
        for j in 0..6 {
            out.xx[(i, j)] = p[PACKED[i][j]];
        }
    }
    for i in 0..3 {
        for j in 0..6 {
            out.ux[(i, j)] = p[PACKED[6 + i][j]];
        }
        for j in 0..3 {
            out.uu[(i, j)] = p[PACKED[6 + i][6 + j]];
        }
    }
    out
}

impl Maccepa {
    /// `Dynamics::second_order_outputs`: `q⁺` and `q̇⁺`.
    pub(super) const SECOND_ORDER_OUTPUTS: [bool; 6] = [true, true, false, false, false, false];

    /// `Dynamics::rk4_step_linearized_second`: `hessians[0] = ∇²q⁺`, `hessians[1] = ∇²q̇⁺`.
    pub(super) fn rk4_step_linearized_second_impl(
        &self,
        rk4: &Rk4,
        x: &State,
        u: &Control,
        hessians: &mut [StepHessian<6, 3>],
    ) -> (State, SMatrix<f64, 6, 6>, SMatrix<f64, 6, 3>) {
        let (x, sx, su, y) = self.rk4_second(rk4, x, u);
        for (h, p) in hessians.iter_mut().zip(&y) {
            *h = blocks(p);
        }
        (x, sx, su)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::damping::{DampingModule, MotorCircuit, Scheme, SwitchOver};
    use crate::models::Dynamics;
    use crate::models::maccepa::MaccepaParams;
    use crate::setup::{PendulumSetup, ReachSetup, Setup};

    fn model(eps: f64, tau_ext: f64) -> Maccepa {
        let damper = DampingModule::from_circuit(
            &MotorCircuit {
                n_d: 40.0,
                ..ReachSetup::packaged().damper.circuit
            },
            Scheme::Hybrid,
            SwitchOver::At(0.5),
        )
        .unwrap()
        .smoothed(eps);
        let params = MaccepaParams {
            tau_ext,
            ..ReachSetup::packaged().plant
        };
        Maccepa::new(params, damper).unwrap()
    }

    /// Points of the reaching motion: large and small spring angles, both sides of the
    /// damper's kink, a pretension near zero.
    fn points() -> Vec<(State, Control)> {
        vec![
            (
                State::from([0.1, 0.5, 0.6, 0.5, 1.0, -0.3]),
                Control::new(0.3, 0.9, 0.2),
            ),
            (
                State::from([-0.8, -2.0, 0.2, 1.0, 0.0, 0.4]),
                Control::new(-0.9, 0.1, 0.7),
            ),
            (
                State::from([1.0, 0.01, 1.04, 0.02, -0.5, 0.1]),
                Control::new(1.0, 0.0, 0.45),
            ),
            (
                State::from([0.3, 3.0, -0.4, 0.8, 2.0, -1.5]),
                Control::new(0.5, 0.6, 0.55),
            ),
        ]
    }

    fn z_of(x: &State, u: &Control) -> [f64; 9] {
        std::array::from_fn(|i| if i < 6 { x[i] } else { u[i - 6] })
    }

    fn split(z: &[f64; 9]) -> (State, Control) {
        (
            State::from_fn(|i, _| z[i]),
            Control::from_fn(|i, _| z[6 + i]),
        )
    }

    /// The Jacobian row `r` of the interval map in `z`.
    fn jac_row(m: &Maccepa, rk4: &Rk4, z: &[f64; 9], r: usize) -> [f64; 9] {
        let (x, u) = split(z);
        let (_, sx, su) = m.rk4_step_linearized(rk4, &x, &u);
        std::array::from_fn(|j| if j < 6 { sx[(r, j)] } else { su[(r, j - 6)] })
    }

    #[test]
    fn state_and_jacobians_are_rk4_step_linearized_bit_for_bit() {
        for eps in [0.0, 0.05] {
            let m = model(eps, 0.01);
            for substeps in [1, 3, 5] {
                let rk4 = Rk4::new(0.02, substeps).unwrap();
                for (x, u) in points() {
                    let mut h = [StepHessian::zeros(); 2];
                    let got = m.rk4_step_linearized_second(&rk4, &x, &u, &mut h);
                    let want = m.rk4_step_linearized(&rk4, &x, &u);
                    assert_eq!(got, want);
                    assert_eq!(got.0, m.rk4_step(&rk4, &x, &u));
                }
            }
        }
    }

    #[test]
    fn hessians_match_central_differences_of_the_jacobians() {
        for eps in [0.0, 0.05] {
            let m = model(eps, 0.01);
            assert_eq!(
                m.second_order_outputs(),
                [true, true, false, false, false, false]
            );
            for substeps in [1, 5] {
                let rk4 = Rk4::new(0.02, substeps).unwrap();
                for (x, u) in points() {
                    let mut h = [StepHessian::zeros(); 2];
                    m.rk4_step_linearized_second(&rk4, &x, &u, &mut h);
                    let z = z_of(&x, &u);
                    let d = 1e-6;
                    for r in 0..6 {
                        for j in 0..9 {
                            let (mut zp, mut zm) = (z, z);
                            zp[j] += d;
                            zm[j] -= d;
                            let (jp, jm) = (jac_row(&m, &rk4, &zp, r), jac_row(&m, &rk4, &zm, r));
                            for i in 0..9 {
                                let fd = (jp[i] - jm[i]) / (2.0 * d);
                                let an = if r < 2 {
                                    let b = &h[r];
                                    match (i < 6, j < 6) {
                                        (true, true) => b.xx[(i, j)],
                                        (false, true) => b.ux[(i - 6, j)],
                                        (true, false) => b.ux[(j - 6, i)],
                                        (false, false) => b.uu[(i - 6, j - 6)],
                                    }
                                } else {
                                    // The servo rows are affine: no Hessian.
                                    0.0
                                };
                                // Central differences of the Jacobians agree to ~2e-7 here.
                                assert!(
                                    (an - fd).abs() <= 1e-6 * (1e-3 + fd.abs()),
                                    "eps {eps}, {substeps} sub-steps, x {x:?}, u {u:?}: \
                                     ∂²x⁺[{r}]/∂z{i}∂z{j} = {an} vs {fd}"
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn hessians_are_symmetric_and_left_sided_at_the_kink() {
        let m = model(0.0, 0.0);
        let rk4 = Rk4::new(0.02, 5).unwrap();
        let x = State::from([0.2, 1.5, 0.6, 0.4, 0.5, -0.2]);
        let mut h = [StepHessian::zeros(); 2];
        // On the kink (u3 = u_r = 0.5): the second derivatives are those of the branch
        // u3 ≤ u_r, the limit from the left.
        m.rk4_step_linearized_second(&rk4, &x, &Control::new(0.3, 0.5, 0.5), &mut h);
        let mut left = [StepHessian::zeros(); 2];
        m.rk4_step_linearized_second(&rk4, &x, &Control::new(0.3, 0.5, 0.5 - 1e-9), &mut left);
        let mut right = [StepHessian::zeros(); 2];
        m.rk4_step_linearized_second(&rk4, &x, &Control::new(0.3, 0.5, 0.5 + 1e-9), &mut right);
        for r in 0..2 {
            assert!((h[r].xx - h[r].xx.transpose()).amax() == 0.0);
            assert!((h[r].uu - h[r].uu.transpose()).amax() == 0.0);
            let near = |a: &StepHessian<6, 3>, b: &StepHessian<6, 3>| {
                (a.xx - b.xx).amax() + (a.ux - b.ux).amax() + (a.uu - b.uu).amax()
            };
            assert!(near(&h[r], &left[r]) < 1e-6, "{:?}", (h[r], left[r]));
            // The right branch differs in the u3 row of ux (d′ jumps).
            assert!((h[r].ux.row(2) - right[r].ux.row(2)).amax() > 1e-4);
        }
    }

    #[test]
    fn a_model_without_second_order_outputs_keeps_the_defaults() {
        use crate::models::pendulum::Pendulum;
        let damper =
            DampingModule::from_bounds(25.0, 50.0, 0.5, Scheme::Hybrid, SwitchOver::At(0.5))
                .unwrap();
        let p = Pendulum::new(PendulumSetup::packaged().plant, damper).unwrap();
        assert_eq!(Dynamics::<2, 3>::second_order_outputs(&p), [false, false]);
        let rk4 = Rk4::new(0.02, 4).unwrap();
        let (x, u) = (
            nalgebra::Vector2::new(0.4, -1.0),
            nalgebra::Vector3::new(1.0, 0.3, 0.6),
        );
        let mut h = [StepHessian::<2, 3> {
            xx: SMatrix::repeat(7.0),
            ux: SMatrix::repeat(8.0),
            uu: SMatrix::repeat(9.0),
        }];
        let before = h;
        assert_eq!(
            rk4.step_linearized_second(&p, &x, &u, &mut h),
            rk4.step_linearized(&p, &x, &u)
        );
        assert_eq!(h, before);
    }
}
