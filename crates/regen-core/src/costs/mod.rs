//! The cost functions of the paper's two tasks, with analytic gradients and Hessians;
//! [`energy`]: terms on the model's own powers, beyond the paper's proxies.

pub mod energy;

use nalgebra::{SMatrix, Vector2, Vector3};

use crate::damping::DampingModule;
use crate::ilqr::{RunningExpansion, TerminalExpansion};
use crate::models::maccepa::{Maccepa, State};
use crate::ocp::{Ocp, StageCost};
pub use energy::EnergyTerms;

/// Pendulum reaching (docs/MODEL.md §3):
/// `l = w1 (q − q*)² + w2 (u1 − q*)² + w3 u2² − w4 P_rege(u3, q̇)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PendulumCost {
    pub target: f64,
    pub weights: [f64; 4],
    /// The damper whose regeneration the last term rewards (the plant's own).
    pub damper: DampingModule,
    /// Weight of an optional terminal term `w_T (q_N − q*)²`.
    pub terminal_weight: f64,
}

impl StageCost<2, 3> for PendulumCost {
    #[inline]
    fn running(&self, x: &Vector2<f64>, u: &Vector3<f64>) -> f64 {
        let [w1, w2, w3, w4] = self.weights;
        let p = self.damper.rege_power(u[2], x[1]).value;
        w1 * (x[0] - self.target).powi(2) + w2 * (u[0] - self.target).powi(2) + w3 * u[1] * u[1]
            - w4 * p
    }

    fn running_expansion(&self, x: &Vector2<f64>, u: &Vector3<f64>) -> RunningExpansion<2, 3> {
        let [w1, w2, w3, w4] = self.weights;
        let p = self.damper.rege_power(u[2], x[1]);
        let e = x[0] - self.target;
        let mut lux = SMatrix::<f64, 3, 2>::zeros();
        lux[(2, 1)] = -w4 * p.d_uqdot;
        RunningExpansion {
            l: self.running(x, u),
            lx: Vector2::new(2.0 * w1 * e, -w4 * p.d_qdot),
            lu: Vector3::new(
                2.0 * w2 * (u[0] - self.target),
                2.0 * w3 * u[1],
                -w4 * p.d_u,
            ),
            lxx: SMatrix::<f64, 2, 2>::new(2.0 * w1, 0.0, 0.0, -w4 * p.d_qdotqdot),
            luu: SMatrix::<f64, 3, 3>::from_diagonal(&Vector3::new(
                2.0 * w2,
                2.0 * w3,
                -w4 * p.d_uu,
            )),
            lux,
        }
    }

    /// `P_rege` has its kink (and maximum) at `u_r` for the hybrid scheme.
    fn control_breakpoints(&self) -> [Option<f64>; 3] {
        [None, None, self.damper.rege_kink()]
    }

    fn running_expansion_side(
        &self,
        x: &Vector2<f64>,
        u: &Vector3<f64>,
        right: [bool; 3],
    ) -> RunningExpansion<2, 3> {
        let cost = if right[2] {
            Self {
                damper: self.damper.with_right_derivatives(),
                ..*self
            }
        } else {
            *self
        };
        cost.running_expansion(x, u)
    }

    fn terminal(&self, x: &Vector2<f64>) -> f64 {
        self.terminal_weight * (x[0] - self.target).powi(2)
    }

    fn terminal_expansion(&self, x: &Vector2<f64>) -> TerminalExpansion<2> {
        let w = self.terminal_weight;
        TerminalExpansion {
            l: self.terminal(x),
            lx: Vector2::new(2.0 * w * (x[0] - self.target), 0.0),
            lxx: SMatrix::<f64, 2, 2>::new(2.0 * w, 0.0, 0.0, 0.0),
        }
    }
}

/// A reaching movement's optimal control problem: MACCEPA-VD, the reaching cost, its bounds.
pub type ReachProblem = Ocp<Maccepa, ReachCost, 3>;

/// Consecutive reaching with MACCEPA-VD (docs/MODEL.md §4, eq. j-consecutive-reaching):
/// `l = w1 (q − q*)² + w2 F_s² + w3 (u3 − u3_ref)² + w4 uᵀu`, plus the power terms of
/// [`EnergyTerms`] (zero in the paper's cost); at the horizon's end
/// `φ = w_T (q_N − q*)² + w_rest (q̇_N² + θ̇1_N² + θ̇2_N²)` (MODEL.md §6.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachCost {
    pub target: f64,
    pub weights: [f64; 4],
    /// The damping command that maximises regeneration (the paper's 0.5).
    pub u3_ref: f64,
    pub terminal_weight: f64,
    /// Weight `w_rest` on the joint's and the servos' squared speeds at the end.
    pub terminal_rest: f64,
    /// The cost terms on the model's powers (MODEL.md §7.5).
    pub energy: EnergyTerms,
    /// The plant whose spring force (and powers) are costed.
    pub plant: Maccepa,
}

impl StageCost<6, 3> for ReachCost {
    /// Squares with non-negative weights, without the power terms (the regeneration
    /// reward is negative; the positive-work term is ≥ 0 only up to round-off).
    fn non_negative(&self) -> bool {
        self.energy.is_zero()
            && self.weights.iter().all(|&w| w >= 0.0)
            && self.terminal_weight >= 0.0
            && self.terminal_rest >= 0.0
    }

    #[inline]
    fn running(&self, x: &State, u: &Vector3<f64>) -> f64 {
        let [w1, w2, w3, w4] = self.weights;
        let f = self.plant.spring_at(x).force;
        let proxies = w1 * (x[0] - self.target).powi(2)
            + w2 * f * f
            + w3 * (u[2] - self.u3_ref).powi(2)
            + w4 * u.norm_squared();
        if self.energy.is_zero() {
            proxies
        } else {
            proxies + self.energy.running(&self.plant, x, u)
        }
    }

    fn running_expansion(&self, x: &State, u: &Vector3<f64>) -> RunningExpansion<6, 3> {
        let [w1, w2, w3, w4] = self.weights;
        let sp = self.plant.spring_at(x);
        let kappa = self.plant.params.kappa;
        // F_s = κ (A(θ1 − q) − D + r θ2): gradient and Hessian in x.
        let mut gf = State::zeros();
        gf[0] = -kappa * sp.a_phi;
        gf[2] = kappa * sp.a_phi;
        gf[3] = kappa * self.plant.params.r_drum;
        let h = kappa * sp.a_phiphi;
        let mut hf = SMatrix::<f64, 6, 6>::zeros();
        hf[(0, 0)] = h;
        hf[(0, 2)] = -h;
        hf[(2, 0)] = -h;
        hf[(2, 2)] = h;
        let mut lx = gf * (2.0 * w2 * sp.force);
        lx[0] += 2.0 * w1 * (x[0] - self.target);
        let mut lxx = (gf * gf.transpose() + hf * sp.force) * (2.0 * w2);
        lxx[(0, 0)] += 2.0 * w1;
        let mut lu = u * (2.0 * w4);
        lu[2] += 2.0 * w3 * (u[2] - self.u3_ref);
        let mut luu = SMatrix::<f64, 3, 3>::identity() * (2.0 * w4);
        luu[(2, 2)] += 2.0 * w3;
        let mut e = RunningExpansion {
            l: w1 * (x[0] - self.target).powi(2)
                + w2 * sp.force * sp.force
                + w3 * (u[2] - self.u3_ref).powi(2)
                + w4 * u.norm_squared(),
            lx,
            lu,
            lxx,
            luu,
            lux: SMatrix::zeros(),
        };
        if !self.energy.is_zero() {
            self.energy.add_expansion(&self.plant, x, u, &mut e);
        }
        e
    }

    /// With the regeneration reward, `P_rege` has its kink (and maximum) at `u_r`.
    fn control_breakpoints(&self) -> [Option<f64>; 3] {
        if self.energy.w_rege != 0.0 {
            [None, None, self.plant.damper.rege_kink()]
        } else {
            [None; 3]
        }
    }

    fn running_expansion_side(
        &self,
        x: &State,
        u: &Vector3<f64>,
        right: [bool; 3],
    ) -> RunningExpansion<6, 3> {
        if right[2] && self.energy.w_rege != 0.0 {
            let mut plant = self.plant;
            plant.damper = plant.damper.with_right_derivatives();
            Self { plant, ..*self }.running_expansion(x, u)
        } else {
            self.running_expansion(x, u)
        }
    }

    fn terminal(&self, x: &State) -> f64 {
        self.terminal_weight * (x[0] - self.target).powi(2)
            + self.terminal_rest * (x[1] * x[1] + x[4] * x[4] + x[5] * x[5])
    }

    fn terminal_expansion(&self, x: &State) -> TerminalExpansion<6> {
        let w = self.terminal_weight;
        let mut lx = State::zeros();
        lx[0] = 2.0 * w * (x[0] - self.target);
        let mut lxx = SMatrix::<f64, 6, 6>::zeros();
        lxx[(0, 0)] = 2.0 * w;
        // The speeds q̇, θ̇1, θ̇2 (states 1, 4, 5).
        for i in [1, 4, 5] {
            lx[i] = 2.0 * self.terminal_rest * x[i];
            lxx[(i, i)] = 2.0 * self.terminal_rest;
        }
        TerminalExpansion {
            l: self.terminal(x),
            lx,
            lxx,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::damping::{Scheme, SwitchOver};
    use crate::setup::{ReachSetup, Setup};
    use nalgebra::SVector;

    /// The packaged reach plant with a hybrid damper switching over at `u_r`.
    pub(crate) fn packaged_plant(u_r: f64) -> Maccepa {
        let s = ReachSetup::packaged();
        let damper =
            DampingModule::from_circuit(&s.damper.circuit, Scheme::Hybrid, SwitchOver::At(u_r))
                .unwrap();
        Maccepa::new(s.plant, damper).unwrap()
    }

    fn check_expansion<C: StageCost<NX, NU>, const NX: usize, const NU: usize>(
        c: &C,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) {
        let h = 1e-5;
        let e = c.running_expansion(x, u);
        assert!((e.l - c.running(x, u)).abs() < 1e-14);
        let gx = |x: &SVector<f64, NX>| c.running_expansion(x, u).lx;
        let gu = |u: &SVector<f64, NU>| c.running_expansion(x, u).lu;
        for j in 0..NX {
            let mut d = SVector::<f64, NX>::zeros();
            d[j] = h;
            let fd = (c.running(&(x + d), u) - c.running(&(x - d), u)) / (2.0 * h);
            assert!(
                (e.lx[j] - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                "lx[{j}] {} vs {fd}",
                e.lx[j]
            );
            let col = (gx(&(x + d)) - gx(&(x - d))) / (2.0 * h);
            for i in 0..NX {
                assert!(
                    (e.lxx[(i, j)] - col[i]).abs() < 1e-5 * (1.0 + col[i].abs()),
                    "lxx[{i},{j}]"
                );
            }
            let colu = (c.running_expansion(&(x + d), u).lu - c.running_expansion(&(x - d), u).lu)
                / (2.0 * h);
            for i in 0..NU {
                assert!(
                    (e.lux[(i, j)] - colu[i]).abs() < 1e-5 * (1.0 + colu[i].abs()),
                    "lux[{i},{j}]"
                );
            }
        }
        for j in 0..NU {
            let mut d = SVector::<f64, NU>::zeros();
            d[j] = h;
            let fd = (c.running(x, &(u + d)) - c.running(x, &(u - d))) / (2.0 * h);
            assert!(
                (e.lu[j] - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                "lu[{j}] {} vs {fd}",
                e.lu[j]
            );
            let col = (gu(&(u + d)) - gu(&(u - d))) / (2.0 * h);
            for i in 0..NU {
                assert!(
                    (e.luu[(i, j)] - col[i]).abs() < 1e-5 * (1.0 + col[i].abs()),
                    "luu[{i},{j}]"
                );
            }
        }
    }

    /// The terminal expansion against central differences of `terminal`.
    fn check_terminal<C: StageCost<NX, NU>, const NX: usize, const NU: usize>(
        c: &C,
        x: &SVector<f64, NX>,
    ) {
        let h = 1e-5;
        let e = c.terminal_expansion(x);
        assert_eq!(e.l, c.terminal(x));
        for j in 0..NX {
            let mut d = SVector::<f64, NX>::zeros();
            d[j] = h;
            let fd = (c.terminal(&(x + d)) - c.terminal(&(x - d))) / (2.0 * h);
            assert!(
                (e.lx[j] - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                "terminal lx[{j}] {} vs {fd}",
                e.lx[j]
            );
            let col =
                (c.terminal_expansion(&(x + d)).lx - c.terminal_expansion(&(x - d)).lx) / (2.0 * h);
            for i in 0..NX {
                assert!(
                    (e.lxx[(i, j)] - col[i]).abs() < 1e-5 * (1.0 + col[i].abs()),
                    "terminal lxx[{i},{j}] {} vs {}",
                    e.lxx[(i, j)],
                    col[i]
                );
            }
        }
    }

    #[test]
    fn pendulum_cost_derivatives_match_finite_differences() {
        for eps in [0.0, 0.05] {
            let damper =
                DampingModule::from_bounds(25.0, 50.0, 0.5, Scheme::Hybrid, SwitchOver::At(0.5))
                    .unwrap()
                    .smoothed(eps);
            let c = PendulumCost {
                target: 1.0,
                // Weights other than 1, so that `w·x` and `x/w` differ.
                weights: [1000.0, 2.0, 3.0, 0.01],
                damper,
                terminal_weight: 3.0,
            };
            // u1 off the target, so that every term of the sum is seen (the study fixes u1 = q*).
            for &(q, w, u1, u3) in &[
                (0.2, 1.5, 0.7, 0.3),
                (1.3, -2.0, 1.2, 0.8),
                (0.9, 0.4, 1.0, 0.55),
            ] {
                let (x, u) = (Vector2::new(q, w), Vector3::new(u1, 0.4, u3));
                check_expansion(&c, &x, &u);
                check_terminal(&c, &x);
                let p = c.damper.rege_power(u3, w).value;
                let by_hand =
                    1000.0 * (q - 1.0f64).powi(2) + 2.0 * (u1 - 1.0f64).powi(2) + 3.0 * 0.16
                        - 0.01 * p;
                assert!((c.running(&x, &u) - by_hand).abs() < 1e-12 * by_hand.abs().max(1.0));
            }
        }
    }

    #[test]
    fn reach_cost_derivatives_match_finite_differences() {
        let plant = packaged_plant(0.5);
        let paper = ReachCost {
            target: 0.7,
            weights: [1000.0, 1.0, 500.0, 1e-6],
            u3_ref: 0.5,
            terminal_weight: 0.0,
            terminal_rest: 0.0,
            energy: EnergyTerms::default(),
            plant,
        };
        let ending = ReachCost {
            terminal_weight: 30.0,
            terminal_rest: 2.5,
            ..paper
        };
        for x in [
            State::from([0.1, 0.5, 0.6, 0.5, 1.0, -0.3]),
            State::from([-0.8, -2.0, 0.2, 1.0, 0.0, 0.0]),
        ] {
            for c in [paper, ending] {
                check_expansion(&c, &x, &Vector3::new(0.3, 0.9, 0.2));
                check_terminal(&c, &x);
            }
        }
    }

    #[test]
    fn reach_costs_are_never_negative_without_the_power_terms_and_negative_weights() {
        let paper = ReachCost {
            target: 0.7,
            weights: [1000.0, 1.0, 500.0, 1e-6],
            u3_ref: 0.5,
            terminal_weight: 30.0,
            terminal_rest: 2.5,
            energy: EnergyTerms::default(),
            plant: packaged_plant(0.5),
        };
        assert!(paper.non_negative());
        let problem = Ocp {
            model: paper.plant,
            cost: paper,
            bounds: crate::ocp::Bounds::new(Vector3::repeat(-1.0), Vector3::repeat(1.0)).unwrap(),
            rk4: crate::integrator::Rk4::new(0.02, 1).unwrap(),
            horizon: 3,
        };
        assert!(crate::ilqr::Problem::costs_non_negative(&problem));
        let rewarded = Ocp {
            cost: ReachCost {
                energy: EnergyTerms {
                    w_rege: 0.1,
                    ..EnergyTerms::default()
                },
                ..paper
            },
            ..problem.clone()
        };
        assert!(!crate::ilqr::Problem::costs_non_negative(&rewarded));
        // The pendulum's cost rewards regeneration, −w4 P_rege.
        let pendulum = PendulumCost {
            target: 1.0,
            weights: [1.0, 1.0, 1.0, 1.0],
            damper: paper.plant.damper,
            terminal_weight: 0.0,
        };
        assert!(!pendulum.non_negative());
        let energy = |w_rege, w_pos| EnergyTerms {
            w_rege,
            w_pos,
            ..EnergyTerms::default()
        };
        for c in [
            ReachCost {
                energy: energy(0.1, 0.0),
                ..paper
            },
            ReachCost {
                energy: energy(0.0, 0.1),
                ..paper
            },
            ReachCost {
                terminal_weight: -1.0,
                ..paper
            },
            ReachCost {
                terminal_rest: -1.0,
                ..paper
            },
        ]
        .into_iter()
        .chain((0..4).map(|i| {
            let mut weights = paper.weights;
            weights[i] = -1.0;
            ReachCost { weights, ..paper }
        })) {
            assert!(!c.non_negative(), "{c:?}");
        }
    }

    #[test]
    fn the_terminal_rest_term_weighs_the_three_speeds_alone() {
        let plant = packaged_plant(0.5);
        let c = ReachCost {
            target: 0.7,
            weights: [1000.0, 1.0, 500.0, 1e-6],
            u3_ref: 0.5,
            terminal_weight: 3.0,
            terminal_rest: 2.0,
            energy: EnergyTerms::default(),
            plant,
        };
        // φ = 3 (q − 0.7)² + 2 (q̇² + θ̇1² + θ̇2²); θ1 and θ2 themselves cost nothing.
        let x = State::from([0.2, 0.5, 9.0, -4.0, 1.5, -2.0]);
        let expected = 3.0 * 0.25 + 2.0 * (0.25 + 2.25 + 4.0);
        assert!((c.terminal(&x) - expected).abs() < 1e-12);
        let e = c.terminal_expansion(&x);
        assert_eq!(
            e.lx.as_slice(),
            &[6.0 * (0.2 - 0.7), 2.0, 0.0, 0.0, 6.0, -8.0]
        );
        assert_eq!(
            e.lxx,
            SMatrix::<f64, 6, 6>::from_diagonal(&State::from([6.0, 4.0, 0.0, 0.0, 4.0, 4.0]))
        );
        // At rest on the target the terminal cost and its gradient vanish.
        let rest = State::from([0.7, 0.0, 0.3, 0.5, 0.0, 0.0]);
        assert_eq!(c.terminal(&rest), 0.0);
        assert_eq!(c.terminal_expansion(&rest).lx, State::zeros());
    }

    /// `∂l/∂u3` by a one-sided difference at `u` (`side` = +1 right, −1 left).
    fn one_sided_u3<const NX: usize, C: StageCost<NX, 3>>(
        c: &C,
        x: &SVector<f64, NX>,
        u: &Vector3<f64>,
        side: f64,
    ) -> f64 {
        let h = 1e-7;
        let mut v = *u;
        v[2] += side * h;
        side * (c.running(x, &v) - c.running(x, u)) / h
    }

    #[test]
    fn the_regeneration_kink_is_a_breakpoint_with_its_right_sided_expansion() {
        // The pendulum's reward and the reach cost's −w_rege·P_rege: a breakpoint at u_r,
        // whose right-sided expansion has the right-sided slope; smoothed or without the
        // reward, none.
        let damper =
            DampingModule::from_bounds(25.0, 50.0, 0.5, Scheme::Hybrid, SwitchOver::At(0.4))
                .unwrap();
        let pend = PendulumCost {
            target: 1.0,
            weights: [1000.0, 2.0, 3.0, 0.7],
            damper,
            terminal_weight: 0.0,
        };
        assert_eq!(pend.control_breakpoints(), [None, None, Some(0.4)]);
        let smooth = PendulumCost {
            damper: damper.smoothed(0.05),
            ..pend
        };
        assert_eq!(smooth.control_breakpoints(), [None; 3]);
        let (x, u) = (Vector2::new(0.3, 2.0), Vector3::new(0.9, 0.4, 0.4));
        let left = pend.running_expansion(&x, &u).lu[2];
        let right = pend.running_expansion_side(&x, &u, [false, false, true]).lu[2];
        assert!((left - one_sided_u3(&pend, &x, &u, -1.0)).abs() < 1e-5 * left.abs());
        assert!((right - one_sided_u3(&pend, &x, &u, 1.0)).abs() < 1e-5 * right.abs());
        assert!(
            left < 0.0 && right > 0.0,
            "the reward peaks at u_r: {left}, {right}"
        );
        assert_eq!(
            pend.running_expansion_side(&x, &u, [true, true, false]).lu[2],
            left
        );

        let reach = ReachCost {
            target: 0.7,
            weights: [1000.0, 1.0, 0.0, 1e-6],
            u3_ref: 0.5,
            terminal_weight: 0.0,
            terminal_rest: 0.0,
            energy: EnergyTerms {
                w_rege: 300.0,
                ..EnergyTerms::default()
            },
            plant: packaged_plant(0.4),
        };
        assert_eq!(reach.control_breakpoints(), [None, None, Some(0.4)]);
        let paper = ReachCost {
            energy: EnergyTerms::default(),
            ..reach
        };
        assert_eq!(paper.control_breakpoints(), [None; 3]);
        let x = State::from([0.1, 1.5, 0.6, 0.5, 1.0, -0.3]);
        let left = reach.running_expansion(&x, &u).lu[2];
        let right = reach
            .running_expansion_side(&x, &u, [false, false, true])
            .lu[2];
        assert!((left - one_sided_u3(&reach, &x, &u, -1.0)).abs() < 1e-5 * left.abs());
        assert!((right - one_sided_u3(&reach, &x, &u, 1.0)).abs() < 1e-5 * right.abs());
        assert!(left < right, "{left}, {right}");
    }
}
