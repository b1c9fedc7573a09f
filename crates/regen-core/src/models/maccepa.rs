//! MACCEPA with variable damping (docs/MODEL.md §4, paper §V).
//!
//! State `x = (q, q̇, θ1, θ2, θ̇1, θ̇2)`, control `u = (u1, u2, u3)`: equilibrium servo,
//! pretension servo and damping command. The servos are critically damped second-order
//! systems with bandwidth `β`.

mod second;

use nalgebra::{SMatrix, SVector};

use super::{Dynamics, EnergyFlows};
use crate::damping::{Coefficients, DampingModule};
use crate::error::{RegenError, Result, check_finite, check_non_negative, check_positive};
use crate::integrator::Rk4;
use crate::losses::{LossTerms, ServoPowers, coulomb_torque};

pub type State = SVector<f64, 6>;
pub type Control = SVector<f64, 3>;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaccepaParams {
    /// Lever length `B`, m.
    pub b_lever: f64,
    /// Distance from the joint to the spring's fixed point `C`, m.
    pub c_lever: f64,
    /// Radius of the pretension drum `r`, m.
    pub r_drum: f64,
    /// Linear spring constant `κ`, N/m.
    pub kappa: f64,
    /// Link inertia `m`, kg·m².
    pub inertia: f64,
    /// Joint viscous friction `b`, Nms/rad.
    pub friction: f64,
    /// Servo bandwidth `β`, 1/s.
    pub beta: f64,
    /// External torque on the joint `τ_ext`, Nm.
    pub tau_ext: f64,
}

impl MaccepaParams {
    pub fn validate(&self) -> Result<()> {
        check_positive("b_lever", self.b_lever)?;
        check_positive("c_lever", self.c_lever)?;
        check_positive("r_drum", self.r_drum)?;
        check_positive("kappa", self.kappa)?;
        check_positive("inertia", self.inertia)?;
        check_non_negative("friction", self.friction)?;
        check_positive("beta", self.beta)?;
        check_finite("tau_ext", self.tau_ext)?;
        if self.b_lever == self.c_lever {
            return Err(RegenError::InvalidParameter {
                name: "b_lever".into(),
                value: self.b_lever,
                reason: "must differ from c_lever (the spring length would reach zero)".into(),
            });
        }
        Ok(())
    }
}

/// The spring's geometry and forces at one configuration, with the derivatives the
/// dynamics and the costs need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spring {
    /// `φ = θ1 − q`.
    pub phi: f64,
    /// Spring length `A(φ)` and its first two derivatives in `φ`.
    pub a: f64,
    pub a_phi: f64,
    pub a_phiphi: f64,
    /// Spring force `F_s = κ (A − D + p)`, N.
    pub force: f64,
    /// Torque on the link `τ_s = F_s·B C sin φ / A`, Nm.
    pub torque: f64,
    /// Joint stiffness `k = ∂τ_s/∂φ`, Nm/rad.
    pub stiffness: f64,
    /// `∂τ_s/∂θ2`.
    pub torque_theta2: f64,
    /// Stored energy `E_s = ½ κ (A − D + p)²`, J.
    pub energy: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Maccepa {
    pub params: MaccepaParams,
    pub damper: DampingModule,
    /// The hardware's loss terms (docs/MODEL.md §9); all off by default.
    pub losses: LossTerms,
}

/// Indices of [`Maccepa`]'s energy flows.
pub mod flow {
    pub const P_IN1: usize = 0;
    pub const P_IN2: usize = 1;
    pub const P_IN_POS: usize = 2;
    pub const P_OUT: usize = 3;
    pub const P_REGE: usize = 4;
    pub const P_DAMPER: usize = 5;
    pub const P_FRICTION: usize = 6;
    /// The servos' supply power (0 without `[losses.servo]`).
    pub const P_EL: usize = 7;
    /// The servos' copper loss `Σ R_s I_i²`.
    pub const P_SERVO_COPPER: usize = 8;
    /// The servos' gearhead loss.
    pub const P_SERVO_GEAR: usize = 9;
    /// What a driver that does not regenerate burns, `Σ (max(P_el,i, 0) − P_el,i)`.
    pub const P_SERVO_DRIVER: usize = 10;
    /// The damper gearbox's loss `(1 − η_g)·P_damper`.
    pub const P_DAMPER_GEAR: usize = 11;
    /// Coulomb friction (link and rotor).
    pub const P_COULOMB: usize = 12;
    /// The rectifier's diodes, `2 V_D |I|` on the regenerative branch.
    pub const P_RECTIFIER: usize = 13;
    /// The store's charging loss `(1 − η_c)·V_s |I|`.
    pub const P_CHARGING: usize = 14;
    /// The circuit's resistive loss: what reaches the generator, less the other parts.
    pub const P_CIRCUIT_COPPER: usize = 15;
    /// How many flows.
    pub const COUNT: usize = 16;
}

impl Maccepa {
    pub fn new(params: MaccepaParams, damper: DampingModule) -> Result<Self> {
        params.validate()?;
        Ok(Self {
            params,
            damper,
            losses: LossTerms::default(),
        })
    }

    /// The same model with the loss terms `losses`.
    pub fn with_losses(mut self, losses: LossTerms) -> Self {
        self.losses = losses;
        self
    }

    /// The damper's coefficients as the link sees them: `d(u3)/η_g` (the gearbox amplifies
    /// the generator's torque on its way to the link); `P0` is the circuit's, unchanged.
    /// Without a storage threshold this is the whole damper (linear in `q̇`).
    #[inline(always)]
    pub fn link_coefficients(&self, u3: f64) -> Coefficients {
        let c = self.damper.coefficients(u3);
        let eta = self.losses.eta_g;
        if eta == 1.0 {
            return c;
        }
        Coefficients {
            d: c.d / eta,
            d_u: c.d_u / eta,
            d_uu: c.d_uu / eta,
            ..c
        }
    }

    /// The damper's torque against the motion at the link, `τ_d(u3, q̇)`, with `∂/∂q̇` and
    /// `∂/∂u3`: `d(u3)·q̇/η_g`, or with the storage threshold
    /// `(τ_branch(q̇)·(D_r − D_d) + d3_bar·D_d·q̇)/η_g` (MODEL.md §9.4).
    #[inline]
    pub fn damper_torque(&self, u3: f64, qdot: f64) -> [f64; 3] {
        let eta = self.losses.eta_g;
        match &self.losses.storage {
            None => {
                let c = self.link_coefficients(u3);
                [c.d * qdot, c.d, c.d_u * qdot]
            }
            Some(branch) => {
                let (dr, dd) = self.damper.duty_derivatives(u3);
                let (load, load_u) = (dr[0] - dd[0], dr[1] - dd[1]);
                let b = branch.at(qdot).torque;
                let d3 = self.damper.d3_bar;
                [
                    (b[0] * load + d3 * dd[0] * qdot) / eta,
                    (b[1] * load + d3 * dd[0]) / eta,
                    (b[0] * load_u + d3 * dd[1] * qdot) / eta,
                ]
            }
        }
    }

    /// Everything against the motion at the joint but the viscous `b q̇`: the damper and
    /// Coulomb friction, with `∂/∂q̇` and `∂/∂u3` (the generic path, MODEL.md §9).
    #[inline]
    fn resisting_torque(&self, u3: f64, qdot: f64) -> [f64; 3] {
        let mut t = self.damper_torque(u3, qdot);
        if let Some(c) = &self.losses.coulomb {
            let f = coulomb_torque(c.torque, c.speed, qdot);
            t[0] += f[0];
            t[1] += f[1];
        }
        t
    }

    /// Regeneration power `P_rege(u3, q̇)` and its derivatives: the circuit's `P0(u3)·q̇²`,
    /// or with the storage threshold `η_c V_s |I(q̇)|·(D_r − D_d)`.
    #[inline]
    pub fn rege_power(&self, u3: f64, qdot: f64) -> crate::damping::PowerTerm {
        match &self.losses.storage {
            None => self.damper.rege_power(u3, qdot),
            Some(branch) => {
                let (dr, dd) = self.damper.duty_derivatives(u3);
                let l = [dr[0] - dd[0], dr[1] - dd[1], dr[2] - dd[2]];
                let i = branch.at(qdot).current;
                let k = branch.efficiency * branch.voltage;
                crate::damping::PowerTerm {
                    value: k * i[0] * l[0],
                    d_u: k * i[0] * l[1],
                    d_qdot: k * i[1] * l[0],
                    d_uu: k * i[0] * l[2],
                    d_uqdot: k * i[1] * l[1],
                    d_qdotqdot: k * i[2] * l[0],
                }
            }
        }
    }

    /// The servos' electrical books at `x` (zero without `[losses.servo]`): servo 1 delivers
    /// the spring torque `τ_s` at `θ̇1`, servo 2 the drum torque `F_s r` at `θ̇2`.
    pub fn servo_electrical(&self, x: &State) -> [ServoPowers; 2] {
        match &self.losses.servo {
            None => [ServoPowers::default(); 2],
            Some(s) => {
                let sp = self.spring_at(x);
                [
                    s.powers(sp.torque, x[4]),
                    s.powers(sp.force * self.params.r_drum, x[5]),
                ]
            }
        }
    }

    /// Spring quantities at `(q, θ1, θ2)`.
    #[inline]
    pub fn spring(&self, q: f64, theta1: f64, theta2: f64) -> Spring {
        let p = &self.params;
        let (bc, kappa) = (p.b_lever * p.c_lever, p.kappa);
        let d0 = (p.c_lever - p.b_lever).abs();
        let phi = theta1 - q;
        let (s, c) = phi.sin_cos();
        let a = (p.b_lever * p.b_lever + p.c_lever * p.c_lever - 2.0 * bc * c).sqrt();
        let a_phi = bc * s / a;
        let a_phiphi = (bc * c - a_phi * a_phi) / a;
        let g = p.r_drum * theta2 - d0;
        let stretch = a + g;
        let torque = kappa * bc * s * (1.0 + g / a);
        let stiffness = kappa * bc * c * (1.0 + g / a) - kappa * bc * bc * s * s * g / (a * a * a);
        Spring {
            phi,
            a,
            a_phi,
            a_phiphi,
            force: kappa * stretch,
            torque,
            stiffness,
            torque_theta2: kappa * bc * s * p.r_drum / a,
            energy: 0.5 * kappa * stretch * stretch,
        }
    }

    #[inline]
    pub fn spring_at(&self, x: &State) -> Spring {
        self.spring(x[0], x[2], x[3])
    }

    /// Joint acceleration `q̈` from the dynamics (used by the settling-time metric).
    #[inline]
    pub fn joint_acceleration(&self, x: &State, u: &Control) -> f64 {
        self.derivative(x, u)[1]
    }
}

impl Dynamics<6, 3> for Maccepa {
    #[inline]
    fn derivative(&self, x: &State, u: &Control) -> State {
        let p = &self.params;
        if self.losses.nonlinear() {
            return self.joint_row(x, u).0;
        }
        let sp = self.spring_at(x);
        let d = self.link_coefficients(u[2]).d;
        let (beta, beta2) = (p.beta, p.beta * p.beta);
        State::new(
            x[1],
            (sp.torque - (d + p.friction) * x[1] - p.tau_ext) * (1.0 / p.inertia),
            x[4],
            x[5],
            beta2 * (u[0] - x[2]) - 2.0 * beta * x[4],
            beta2 * (u[1] - x[3]) - 2.0 * beta * x[5],
        )
    }

    fn linearize(&self, x: &State, u: &Control) -> (State, SMatrix<f64, 6, 6>, SMatrix<f64, 6, 3>) {
        let (f, row, d_u) = self.joint_row(x, u);
        let (beta, beta2) = (self.params.beta, self.params.beta * self.params.beta);
        let mut a = SMatrix::<f64, 6, 6>::zeros();
        a[(0, 1)] = 1.0;
        for j in 0..4 {
            a[(1, j)] = row[j];
        }
        a[(2, 4)] = 1.0;
        a[(3, 5)] = 1.0;
        a[(4, 2)] = -beta2;
        a[(4, 4)] = -2.0 * beta;
        a[(5, 3)] = -beta2;
        a[(5, 5)] = -2.0 * beta;
        let mut b = SMatrix::<f64, 6, 3>::zeros();
        b[(1, 2)] = d_u;
        b[(4, 0)] = beta2;
        b[(5, 1)] = beta2;
        (f, a, b)
    }

    /// Sparse product: only row 1 of `∂f/∂x` is dense, the servo rows have two entries.
    #[inline]
    fn tangent(
        &self,
        x: &State,
        u: &Control,
        sx: &SMatrix<f64, 6, 6>,
        su: &SMatrix<f64, 6, 3>,
    ) -> (State, SMatrix<f64, 6, 6>, SMatrix<f64, 6, 3>) {
        let (f, row, d_u) = self.joint_row(x, u);
        let (beta, beta2) = (self.params.beta, self.params.beta * self.params.beta);
        let mut ox = SMatrix::<f64, 6, 6>::zeros();
        let mut ou = SMatrix::<f64, 6, 3>::zeros();
        for j in 0..6 {
            ox[(0, j)] = sx[(1, j)];
            ox[(1, j)] = row[0] * sx[(0, j)]
                + row[1] * sx[(1, j)]
                + row[2] * sx[(2, j)]
                + row[3] * sx[(3, j)];
            ox[(2, j)] = sx[(4, j)];
            ox[(3, j)] = sx[(5, j)];
            ox[(4, j)] = -beta2 * sx[(2, j)] - 2.0 * beta * sx[(4, j)];
            ox[(5, j)] = -beta2 * sx[(3, j)] - 2.0 * beta * sx[(5, j)];
        }
        for j in 0..3 {
            ou[(0, j)] = su[(1, j)];
            ou[(1, j)] = row[0] * su[(0, j)]
                + row[1] * su[(1, j)]
                + row[2] * su[(2, j)]
                + row[3] * su[(3, j)];
            ou[(2, j)] = su[(4, j)];
            ou[(3, j)] = su[(5, j)];
            ou[(4, j)] = -beta2 * su[(2, j)] - 2.0 * beta * su[(4, j)];
            ou[(5, j)] = -beta2 * su[(3, j)] - 2.0 * beta * su[(5, j)];
        }
        ou[(1, 2)] += d_u;
        ou[(4, 0)] += beta2;
        ou[(5, 1)] += beta2;
        (f, ox, ou)
    }

    /// [`Rk4::step_generic`] with the damper's coefficients, constant over the interval,
    /// evaluated once instead of at every stage. Same arithmetic, same result.
    #[inline]
    fn rk4_step(&self, rk4: &Rk4, x: &State, u: &Control) -> State {
        if self.losses.nonlinear() {
            return rk4.step_generic(self, x, u);
        }
        let d = self.link_coefficients(u[2]).d;
        rk4.integrate(*x, |x| self.derivative_held(x, u, d))
    }

    /// [`Rk4::step_linearized_generic`] without its structural zeros, the same arithmetic on
    /// the entries that are not identically zero (so the same values, up to the sign of
    /// zeros).
    ///
    /// The sensitivities of `x(t)` with respect to `(x_0, u)` have this structure: the two
    /// servos are linear, decoupled from the joint and alike, so the servo rows hold one
    /// 2×3 block `∂(θ_i, θ̇_i)/∂(θ_i0, θ̇_i0, u_i)`, the same for both servos, and zeros;
    /// only the joint rows `(q, q̇)` are dense (9 columns). The damper's coefficients are
    /// evaluated once per interval.
    #[inline]
    fn rk4_step_linearized(
        &self,
        rk4: &Rk4,
        x: &State,
        u: &Control,
    ) -> (State, SMatrix<f64, 6, 6>, SMatrix<f64, 6, 3>) {
        if self.losses.nonlinear() {
            // The held-coefficient structure below assumes a torque linear in q̇.
            return rk4.step_linearized_generic(self, x, u);
        }
        let h = rk4.h();
        let c = self.link_coefficients(u[2]);
        let mut x = *x;
        // Joint rows: ∂q/∂(x_0, u) and ∂q̇/∂(x_0, u), columns (q, q̇, θ1, θ2, θ̇1, θ̇2, u1, u2, u3).
        let mut jq = [0.0; 9];
        let mut jw = [0.0; 9];
        jq[0] = 1.0;
        jw[1] = 1.0;
        // Servo block: ∂θ/∂(θ_0, θ̇_0, u) and ∂θ̇/∂(θ_0, θ̇_0, u).
        let mut st = [1.0, 0.0, 0.0];
        let mut so = [0.0, 1.0, 0.0];
        let w = h / 6.0;
        for _ in 0..rk4.substeps {
            let s1 = self.stage_tangent(&x, u, &c, &jq, &jw, &st, &so);
            let (x2, jq2, jw2, st2, so2) = Self::stage_point(&x, &jq, &jw, &st, &so, &s1, 0.5 * h);
            let s2 = self.stage_tangent(&x2, u, &c, &jq2, &jw2, &st2, &so2);
            let (x3, jq3, jw3, st3, so3) = Self::stage_point(&x, &jq, &jw, &st, &so, &s2, 0.5 * h);
            let s3 = self.stage_tangent(&x3, u, &c, &jq3, &jw3, &st3, &so3);
            let (x4, jq4, jw4, st4, so4) = Self::stage_point(&x, &jq, &jw, &st, &so, &s3, h);
            let s4 = self.stage_tangent(&x4, u, &c, &jq4, &jw4, &st4, &so4);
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
        // Servo i ∈ {1, 2}: rows θ_i (2, 3) and θ̇_i (4, 5), columns θ_i0, θ̇_i0 and u_i.
        for i in 0..2 {
            sx[(2 + i, 2 + i)] = st[0];
            sx[(2 + i, 4 + i)] = st[1];
            su[(2 + i, i)] = st[2];
            sx[(4 + i, 2 + i)] = so[0];
            sx[(4 + i, 4 + i)] = so[1];
            su[(4 + i, i)] = so[2];
        }
        (x, sx, su)
    }

    /// `q⁺` and `q̇⁺`: the servo rows are linear (see `maccepa/second.rs`).
    fn second_order_outputs(&self) -> [bool; 6] {
        // The Hessians of `second.rs` know only the lossless joint row: with a term
        // nonlinear in q̇ the planner stays Gauss–Newton (MODEL.md §9).
        if self.losses.nonlinear() {
            return [false; 6];
        }
        Self::SECOND_ORDER_OUTPUTS
    }

    /// `rk4_step_linearized` and the Hessians of `q⁺`, `q̇⁺` (`maccepa/second.rs`).
    #[inline]
    fn rk4_step_linearized_second(
        &self,
        rk4: &Rk4,
        x: &State,
        u: &Control,
        hessians: &mut [crate::ilqr::StepHessian<6, 3>],
    ) -> (State, SMatrix<f64, 6, 6>, SMatrix<f64, 6, 3>) {
        if self.losses.nonlinear() {
            return self.rk4_step_linearized(rk4, x, u);
        }
        self.rk4_step_linearized_second_impl(rk4, x, u, hessians)
    }

    /// The damper's kink in `d(u3)` at `u_r` (hybrid scheme: slopes 0.0309 and 0.0369 with
    /// the paper's hardware).
    fn control_breakpoints(&self) -> [Option<f64>; 3] {
        [None, None, self.damper.damping_kink()]
    }

    /// `u3` enters only through `d(u3)`: see [`super::damper_column_side`].
    #[inline]
    fn rk4_jacobian_u_side(
        &self,
        rk4: &Rk4,
        x: &State,
        u: &Control,
        right: [bool; 3],
        fu: &SMatrix<f64, 6, 3>,
    ) -> SMatrix<f64, 6, 3> {
        if !right[2] {
            return *fu;
        }
        // With the storage threshold u3 enters through two duty cycles, not one `d(u3)`.
        if self.losses.storage.is_some() {
            return self.rk4_step_linearized_side(rk4, x, u, right).2;
        }
        super::damper_column_side(&self.damper, u[2], fu)
            .unwrap_or_else(|| self.rk4_step_linearized_side(rk4, x, u, right).2)
    }

    /// The same step with the damper's right-sided derivative at its kink.
    fn rk4_step_linearized_side(
        &self,
        rk4: &Rk4,
        x: &State,
        u: &Control,
        right: [bool; 3],
    ) -> (State, SMatrix<f64, 6, 6>, SMatrix<f64, 6, 3>) {
        let model = if right[2] {
            Self {
                damper: self.damper.with_right_derivatives(),
                ..*self
            }
        } else {
            *self
        };
        model.rk4_step_linearized(rk4, x, u)
    }
}

/// One RK4 stage of [`Maccepa`]'s structured tangent: `f` and the stage derivatives of the
/// joint rows (`jq`, `jw`) and of the servo block (`st`, `so`).
#[derive(Clone, Copy)]
struct StageTangent {
    f: State,
    jq: [f64; 9],
    jw: [f64; 9],
    st: [f64; 3],
    so: [f64; 3],
}

impl Maccepa {
    /// [`Dynamics::derivative`] with the damping coefficient `d = d(u3)` given.
    #[inline(always)]
    fn derivative_held(&self, x: &State, u: &Control, d: f64) -> State {
        let p = &self.params;
        let sp = self.spring_at(x);
        let (beta, beta2) = (p.beta, p.beta * p.beta);
        State::new(
            x[1],
            (sp.torque - (d + p.friction) * x[1] - p.tau_ext) * (1.0 / p.inertia),
            x[4],
            x[5],
            beta2 * (u[0] - x[2]) - 2.0 * beta * x[4],
            beta2 * (u[1] - x[3]) - 2.0 * beta * x[5],
        )
    }

    /// The point of the next RK4 stage, `y = x + c·k` (`c` = ½h or h), and its sensitivities.
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    fn stage_point(
        x: &State,
        jq: &[f64; 9],
        jw: &[f64; 9],
        st: &[f64; 3],
        so: &[f64; 3],
        k: &StageTangent,
        c: f64,
    ) -> (State, [f64; 9], [f64; 9], [f64; 3], [f64; 3]) {
        (
            x + k.f * c,
            std::array::from_fn(|j| jq[j] + k.jq[j] * c),
            std::array::from_fn(|j| jw[j] + k.jw[j] * c),
            std::array::from_fn(|j| st[j] + k.st[j] * c),
            std::array::from_fn(|j| so[j] + k.so[j] * c),
        )
    }

    /// [`Dynamics::tangent`] on the structured sensitivities of `rk4_step_linearized`: the
    /// same products and sums as the dense version, with the identically zero terms left out
    /// (in the dense sums they come last or add an exact zero, so nothing else changes).
    #[inline(always)]
    fn stage_tangent(
        &self,
        x: &State,
        u: &Control,
        c: &Coefficients,
        jq: &[f64; 9],
        jw: &[f64; 9],
        st: &[f64; 3],
        so: &[f64; 3],
    ) -> StageTangent {
        let (f, row) = self.joint_row_with(x, u, c);
        let (beta, beta2) = (self.params.beta, self.params.beta * self.params.beta);
        let inv = 1.0 / self.params.inertia;
        // Joint rows: q̇ row is jw; q̈ row is row · (jq, jw, ∂θ1, ∂θ2), where the servo
        // sensitivities are st in the columns of their own servo and zero elsewhere.
        let mut kw = [0.0; 9];
        for j in 0..9 {
            kw[j] = row[0] * jq[j] + row[1] * jw[j];
        }
        // Columns θ1_0, θ̇1_0, u1 (2, 4, 6) see θ1; θ2_0, θ̇2_0, u2 (3, 5, 7) see θ2.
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
        StageTangent {
            f,
            jq: *jw,
            jw: kw,
            st: *so,
            so: ko,
        }
    }

    /// `f`, the dense row `∂q̈/∂(q, q̇, θ1, θ2)` and `∂q̈/∂u3`.
    #[inline]
    fn joint_row(&self, x: &State, u: &Control) -> (State, [f64; 4], f64) {
        if self.losses.nonlinear() {
            return self.joint_row_nonlinear(x, u);
        }
        let c = self.link_coefficients(u[2]);
        let (f, row) = self.joint_row_with(x, u, &c);
        (f, row, -c.d_u * x[1] * (1.0 / self.params.inertia))
    }

    /// [`Maccepa::joint_row`] with the loss terms nonlinear in `q̇`:
    /// `q̈ = (τ_s − b q̇ − τ_r(u3, q̇) − τ_ext)/m`, `τ_r` the damper and Coulomb friction.
    fn joint_row_nonlinear(&self, x: &State, u: &Control) -> (State, [f64; 4], f64) {
        let p = &self.params;
        let sp = self.spring_at(x);
        let inv = 1.0 / p.inertia;
        let (beta, beta2) = (p.beta, p.beta * p.beta);
        let r = self.resisting_torque(u[2], x[1]);
        let f = State::new(
            x[1],
            (sp.torque - p.friction * x[1] - r[0] - p.tau_ext) * inv,
            x[4],
            x[5],
            beta2 * (u[0] - x[2]) - 2.0 * beta * x[4],
            beta2 * (u[1] - x[3]) - 2.0 * beta * x[5],
        );
        let row = [
            -sp.stiffness * inv,
            -(p.friction + r[1]) * inv,
            sp.stiffness * inv,
            sp.torque_theta2 * inv,
        ];
        (f, row, -r[2] * inv)
    }

    /// `f` and the dense row `∂q̈/∂(q, q̇, θ1, θ2)` for given damper coefficients (the RK4
    /// hooks evaluate the damper once per interval, the control being held).
    #[inline(always)]
    fn joint_row_with(&self, x: &State, u: &Control, c: &Coefficients) -> (State, [f64; 4]) {
        let p = &self.params;
        let sp = self.spring_at(x);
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
        (f, row)
    }
}

/// The physical parameters of [`MaccepaParams`] that a fit to measurements may adjust,
/// in the column order of [`Maccepa::parameter_jacobian`]. Adding one is one entry here,
/// one arm in each `match` below and one column in `parameter_jacobian`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantParam {
    /// Link inertia `m` (with the reflected rotor), kg·m².
    Inertia,
    /// Joint viscous friction `b`, N·m·s/rad.
    Friction,
    /// Spring constant `κ`, N/m.
    Kappa,
    /// Servo bandwidth `β`, 1/s.
    Beta,
}

impl PlantParam {
    pub const ALL: [PlantParam; 4] = [Self::Inertia, Self::Friction, Self::Kappa, Self::Beta];

    /// The field's name in `[plant]`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Inertia => "inertia",
            Self::Friction => "friction",
            Self::Kappa => "kappa",
            Self::Beta => "beta",
        }
    }

    pub fn get(self, p: &MaccepaParams) -> f64 {
        match self {
            Self::Inertia => p.inertia,
            Self::Friction => p.friction,
            Self::Kappa => p.kappa,
            Self::Beta => p.beta,
        }
    }

    pub fn set(self, p: &mut MaccepaParams, v: f64) {
        match self {
            Self::Inertia => p.inertia = v,
            Self::Friction => p.friction = v,
            Self::Kappa => p.kappa = v,
            Self::Beta => p.beta = v,
        }
    }
}

/// How many [`PlantParam`]s there are.
pub const N_PLANT_PARAMS: usize = PlantParam::ALL.len();

impl Maccepa {
    /// `∂f/∂p` at `(x, u)` for the parameters [`PlantParam::ALL`], column by column:
    ///
    /// - `m`: only `q̈` depends on it, every joint torque divided by `m`: `∂q̈/∂m = −q̈/m`;
    /// - `b`: `∂q̈/∂b = −q̇/m`;
    /// - `κ`: `τ_s` is proportional to `κ`, so `∂q̈/∂κ = τ_s/(κ m)`;
    /// - `β`: the servo rows `β²(u_i − θ_i) − 2β θ̇_i` give `2β(u_i − θ_i) − 2θ̇_i`.
    pub fn parameter_jacobian(&self, x: &State, u: &Control) -> SMatrix<f64, 6, N_PLANT_PARAMS> {
        let p = &self.params;
        let sp = self.spring_at(x);
        let inv = 1.0 / p.inertia;
        // Every joint torque (the spring's, the damper's, friction viscous and Coulomb, the
        // external one) is divided by m and none depends on it: ∂q̈/∂m = −q̈/m with the
        // model's own q̈, the loss terms included.
        let qddot = self.joint_acceleration(x, u);
        let mut j = SMatrix::<f64, 6, N_PLANT_PARAMS>::zeros();
        for (col, param) in PlantParam::ALL.iter().enumerate() {
            match param {
                PlantParam::Inertia => j[(1, col)] = -qddot * inv,
                PlantParam::Friction => j[(1, col)] = -x[1] * inv,
                PlantParam::Kappa => j[(1, col)] = sp.torque / p.kappa * inv,
                PlantParam::Beta => {
                    j[(4, col)] = 2.0 * p.beta * (u[0] - x[2]) - 2.0 * x[4];
                    j[(5, col)] = 2.0 * p.beta * (u[1] - x[3]) - 2.0 * x[5];
                }
            }
        }
        j
    }
}

impl EnergyFlows<6, 3, { flow::COUNT }> for Maccepa {
    const NAMES: [&'static str; flow::COUNT] = [
        "P_in1",
        "P_in2",
        "P_in_pos",
        "P_out",
        "P_rege",
        "P_damper",
        "P_friction",
        "P_el",
        "P_servo_copper",
        "P_servo_gear",
        "P_servo_driver",
        "P_damper_gear",
        "P_coulomb",
        "P_rectifier",
        "P_charging",
        "P_circuit_copper",
    ];

    /// The books (MODEL.md §7, §9). Two balances hold at every instant: the link's,
    /// `P_out = d/dt(½ m q̇²) + P_damper + P_friction + P_coulomb + τ_ext q̇`, and the
    /// damper's, `η_g·P_damper = P_rege + P_rectifier + P_charging + P_circuit_copper`
    /// (exactly with the exact storage law); the servos' is
    /// `P_el = P_in1 + P_in2 + P_servo_copper + P_servo_gear`.
    #[inline]
    fn powers(&self, x: &State, u: &Control) -> SVector<f64, { flow::COUNT }> {
        let sp = self.spring_at(x);
        let c = self.link_coefficients(u[2]);
        let p_in1 = sp.torque * x[4];
        let p_in2 = sp.force * self.params.r_drum * x[5];
        let w2 = x[1] * x[1];
        let mut pw = SVector::<f64, { flow::COUNT }>::zeros();
        pw[flow::P_IN1] = p_in1;
        pw[flow::P_IN2] = p_in2;
        pw[flow::P_IN_POS] = p_in1.max(0.0) + p_in2.max(0.0);
        pw[flow::P_OUT] = sp.torque * x[1];
        pw[flow::P_FRICTION] = self.params.friction * w2;
        let eta = self.losses.eta_g;
        match &self.losses.storage {
            None => {
                pw[flow::P_REGE] = c.p0 * w2;
                pw[flow::P_DAMPER] = c.d * w2;
                // What reaches the generator, `η_g·d·q̇²`, less what the store takes.
                pw[flow::P_CIRCUIT_COPPER] = (eta * c.d - c.p0) * w2;
            }
            Some(branch) => {
                let (dr, dd) = self.damper.duty_derivatives(u[2]);
                let load = dr[0] - dd[0];
                let i = branch.at(x[1]).current[0] * load;
                pw[flow::P_REGE] = self.rege_power(u[2], x[1]).value;
                pw[flow::P_DAMPER] = self.damper_torque(u[2], x[1])[0] * x[1];
                pw[flow::P_RECTIFIER] = 2.0 * branch.diode_drop * i;
                pw[flow::P_CHARGING] = (1.0 - branch.efficiency) * branch.voltage * i;
                // Each conducting interval's current through R_m + R_l, and the shorted
                // motor's R_m (its torque d3_bar·q̇ during D_d).
                let i_on = branch.at(x[1]).current[0];
                pw[flow::P_CIRCUIT_COPPER] =
                    branch.resistance * i_on * i_on * load + self.damper.d3_bar * dd[0] * w2;
            }
        }
        pw[flow::P_DAMPER_GEAR] = (1.0 - eta) * pw[flow::P_DAMPER];
        if let Some(k) = &self.losses.coulomb {
            pw[flow::P_COULOMB] = coulomb_torque(k.torque, k.speed, x[1])[0] * x[1];
        }
        if self.losses.servo.is_some() {
            for s in self.servo_electrical(x) {
                pw[flow::P_EL] += s.supply;
                pw[flow::P_SERVO_COPPER] += s.copper;
                pw[flow::P_SERVO_GEAR] += s.gear;
                pw[flow::P_SERVO_DRIVER] += s.supply - s.electrical;
            }
        }
        pw
    }
}

/// What a sensor suite would read at one sample: derived quantities of `(x, u)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    pub qddot: f64,
    pub spring_torque: f64,
    pub spring_force: f64,
    pub stiffness: f64,
    pub spring_energy: f64,
    pub damping: f64,
    pub p_rege: f64,
    pub p_in1: f64,
    pub p_in2: f64,
    pub p_out: f64,
}

impl Maccepa {
    pub fn observe(&self, x: &State, u: &Control) -> Observation {
        let sp = self.spring_at(x);
        let pw = self.powers(x, u);
        // The damping the link feels, `τ_d/q̇` (its slope at rest): `d(u3)` when lossless.
        let damping = if self.losses.storage.is_none() {
            self.link_coefficients(u[2]).d
        } else {
            let t = self.damper_torque(u[2], x[1]);
            if x[1] != 0.0 { t[0] / x[1] } else { t[1] }
        };
        Observation {
            qddot: self.joint_acceleration(x, u),
            spring_torque: sp.torque,
            spring_force: sp.force,
            stiffness: sp.stiffness,
            spring_energy: sp.energy,
            damping,
            p_rege: pw[flow::P_REGE],
            p_in1: pw[flow::P_IN1],
            p_in2: pw[flow::P_IN2],
            p_out: pw[flow::P_OUT],
        }
    }
}
