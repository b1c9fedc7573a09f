//! MACCEPA with variable damping (MODEL.md §4, paper §V).
//!
//! State `x = (q, q̇, θ1, θ2, θ̇1, θ̇2)`, control `u = (u1, u2, u3)`: equilibrium servo,
//! pretension servo and damping command. The servos are critically damped second-order
//! systems with bandwidth `β`.

use nalgebra::{SMatrix, SVector};

use super::{Dynamics, EnergyFlows};
use crate::damping::DampingModule;
use crate::error::{Result, RegenError, check_finite, check_non_negative, check_positive};

pub type State = SVector<f64, 6>;
pub type Control = SVector<f64, 3>;

#[derive(Debug, Clone, Copy, PartialEq)]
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

impl Default for MaccepaParams {
    /// The paper's hardware (Fig. maccepavd).
    fn default() -> Self {
        Self {
            b_lever: 0.036,
            c_lever: 0.135,
            r_drum: 0.015,
            kappa: 394.0,
            inertia: 0.0036,
            friction: 0.0077,
            beta: 25.0,
            tau_ext: 0.0,
        }
    }
}

impl MaccepaParams {
    pub fn validate(&self) -> Result<()> {
        check_positive("B", self.b_lever)?;
        check_positive("C", self.c_lever)?;
        check_positive("r", self.r_drum)?;
        check_positive("kappa", self.kappa)?;
        check_positive("inertia", self.inertia)?;
        check_non_negative("friction", self.friction)?;
        check_positive("beta", self.beta)?;
        check_finite("tau_ext", self.tau_ext)?;
        if self.b_lever == self.c_lever {
            return Err(RegenError::InvalidParameter {
                name: "B".into(),
                value: self.b_lever,
                reason: "must differ from C (the spring length would reach zero)".into(),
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
}

impl Maccepa {
    pub fn new(params: MaccepaParams, damper: DampingModule) -> Result<Self> {
        params.validate()?;
        Ok(Self { params, damper })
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
        let sp = self.spring_at(x);
        let d = self.damper.coefficients(u[2]).d;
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
            ox[(1, j)] = row[0] * sx[(0, j)] + row[1] * sx[(1, j)] + row[2] * sx[(2, j)] + row[3] * sx[(3, j)];
            ox[(2, j)] = sx[(4, j)];
            ox[(3, j)] = sx[(5, j)];
            ox[(4, j)] = -beta2 * sx[(2, j)] - 2.0 * beta * sx[(4, j)];
            ox[(5, j)] = -beta2 * sx[(3, j)] - 2.0 * beta * sx[(5, j)];
        }
        for j in 0..3 {
            ou[(0, j)] = su[(1, j)];
            ou[(1, j)] = row[0] * su[(0, j)] + row[1] * su[(1, j)] + row[2] * su[(2, j)] + row[3] * su[(3, j)];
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
}

impl Maccepa {
    /// `f`, the dense row `∂q̈/∂(q, q̇, θ1, θ2)` and `∂q̈/∂u3`.
    #[inline]
    fn joint_row(&self, x: &State, u: &Control) -> (State, [f64; 4], f64) {
        let p = &self.params;
        let sp = self.spring_at(x);
        let c = self.damper.coefficients(u[2]);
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
        let row = [-sp.stiffness * inv, -(c.d + p.friction) * inv, sp.stiffness * inv, sp.torque_theta2 * inv];
        (f, row, -c.d_u * x[1] * inv)
    }
}

impl EnergyFlows<6, 3, 7> for Maccepa {
    const NAMES: [&'static str; 7] = ["P_in1", "P_in2", "P_in_pos", "P_out", "P_rege", "P_damper", "P_friction"];

    #[inline]
    fn powers(&self, x: &State, u: &Control) -> SVector<f64, 7> {
        let sp = self.spring_at(x);
        let c = self.damper.coefficients(u[2]);
        let p_in1 = sp.torque * x[4];
        let p_in2 = sp.force * self.params.r_drum * x[5];
        let w2 = x[1] * x[1];
        SVector::<f64, 7>::from([
            p_in1,
            p_in2,
            p_in1.max(0.0) + p_in2.max(0.0),
            sp.torque * x[1],
            c.p0 * w2,
            c.d * w2,
            self.params.friction * w2,
        ])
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
        let c = self.damper.coefficients(u[2]);
        let pw = self.powers(x, u);
        Observation {
            qddot: self.joint_acceleration(x, u),
            spring_torque: sp.torque,
            spring_force: sp.force,
            stiffness: sp.stiffness,
            spring_energy: sp.energy,
            damping: c.d,
            p_rege: pw[flow::P_REGE],
            p_in1: pw[flow::P_IN1],
            p_in2: pw[flow::P_IN2],
            p_out: pw[flow::P_OUT],
        }
    }
}
