//! Pendulum driven by an ideal VIA (docs/MODEL.md §3):
//! `m l² q̈ + b q̇ = k(u2)·(u1 − q) − d(u3)·q̇`, `k(u2) = k_max·u2`.
//! State `(q, q̇)`, control `(u1, u2, u3)`: equilibrium, stiffness and damping commands.

use nalgebra::{SMatrix, SVector, Vector2, Vector3};

use super::{Dynamics, EnergyFlows};
use crate::damping::DampingModule;
use crate::error::{Result, check_non_negative, check_positive};
use crate::integrator::Rk4;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumParams {
    /// Mass, kg.
    pub m: f64,
    /// Length, m.
    pub l: f64,
    /// Viscous friction, Nms/rad.
    pub b: f64,
    /// Maximum stiffness `k̄`, Nm/rad.
    pub k_max: f64,
}

impl PendulumParams {
    pub fn validate(&self) -> Result<()> {
        check_positive("m", self.m)?;
        check_positive("l", self.l)?;
        check_non_negative("b", self.b)?;
        check_positive("k_max", self.k_max)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pendulum {
    pub params: PendulumParams,
    pub damper: DampingModule,
}

impl Pendulum {
    pub fn new(params: PendulumParams, damper: DampingModule) -> Result<Self> {
        params.validate()?;
        Ok(Self { params, damper })
    }

    pub fn inertia(&self) -> f64 {
        self.params.m * self.params.l * self.params.l
    }

    pub fn stiffness(&self, u: &Vector3<f64>) -> f64 {
        self.params.k_max * u[1]
    }

    /// Torque of the ideal VIA's spring on the link, `k(u2)·(u1 − q)`.
    pub fn spring_torque(&self, x: &Vector2<f64>, u: &Vector3<f64>) -> f64 {
        self.stiffness(u) * (u[0] - x[0])
    }
}

/// Indices of [`Pendulum`]'s energy flows.
pub mod flow {
    pub const ACTUATOR: usize = 0;
    pub const REGE: usize = 1;
    pub const DAMPER: usize = 2;
    pub const FRICTION: usize = 3;
}

impl Dynamics<2, 3> for Pendulum {
    #[inline]
    fn derivative(&self, x: &Vector2<f64>, u: &Vector3<f64>) -> Vector2<f64> {
        let d = self.damper.coefficients(u[2]).d;
        let acc = (self.spring_torque(x, u) - (self.params.b + d) * x[1]) / self.inertia();
        Vector2::new(x[1], acc)
    }

    #[inline]
    fn linearize(
        &self,
        x: &Vector2<f64>,
        u: &Vector3<f64>,
    ) -> (Vector2<f64>, SMatrix<f64, 2, 2>, SMatrix<f64, 2, 3>) {
        let c = self.damper.coefficients(u[2]);
        let inv = 1.0 / self.inertia();
        let k = self.stiffness(u);
        // `f` exactly as `derivative` computes it, so that RK4's linearised step returns the
        // plain step's state.
        let f = Vector2::new(
            x[1],
            (k * (u[0] - x[0]) - (self.params.b + c.d) * x[1]) / self.inertia(),
        );
        let a = SMatrix::<f64, 2, 2>::new(0.0, 1.0, -k * inv, -(self.params.b + c.d) * inv);
        let b = SMatrix::<f64, 2, 3>::new(
            0.0,
            0.0,
            0.0,
            k * inv,
            self.params.k_max * (u[0] - x[0]) * inv,
            -c.d_u * x[1] * inv,
        );
        (f, a, b)
    }

    /// [`Rk4::step_generic`] with the damper's coefficient, constant over the interval,
    /// evaluated once instead of at every stage. Same arithmetic, same result.
    #[inline]
    fn rk4_step(&self, rk4: &Rk4, x: &Vector2<f64>, u: &Vector3<f64>) -> Vector2<f64> {
        let d = self.damper.coefficients(u[2]).d;
        rk4.integrate(*x, |x: &Vector2<f64>| {
            let acc = (self.spring_torque(x, u) - (self.params.b + d) * x[1]) / self.inertia();
            Vector2::new(x[1], acc)
        })
    }

    /// The damper's kink in `d(u3)`, if its slopes differ (with the paper's `(25, 50, 0.5)`
    /// they do not: only `P_rege`, in the cost, has a kink).
    fn control_breakpoints(&self) -> [Option<f64>; 3] {
        [None, None, self.damper.damping_kink()]
    }

    /// `u3` enters only through `d(u3)`: see [`super::damper_column_side`].
    #[inline]
    fn rk4_jacobian_u_side(
        &self,
        rk4: &Rk4,
        x: &Vector2<f64>,
        u: &Vector3<f64>,
        right: [bool; 3],
        fu: &SMatrix<f64, 2, 3>,
    ) -> SMatrix<f64, 2, 3> {
        if !right[2] {
            return *fu;
        }
        super::damper_column_side(&self.damper, u[2], fu)
            .unwrap_or_else(|| self.rk4_step_linearized_side(rk4, x, u, right).2)
    }

    /// The same step with the damper's right-sided derivative at its kink.
    fn rk4_step_linearized_side(
        &self,
        rk4: &Rk4,
        x: &Vector2<f64>,
        u: &Vector3<f64>,
        right: [bool; 3],
    ) -> (Vector2<f64>, SMatrix<f64, 2, 2>, SMatrix<f64, 2, 3>) {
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

impl EnergyFlows<2, 3, 4> for Pendulum {
    const NAMES: [&'static str; 4] = ["P_actuator", "P_rege", "P_damper", "P_friction"];

    #[inline]
    fn powers(&self, x: &Vector2<f64>, u: &Vector3<f64>) -> SVector<f64, 4> {
        let c = self.damper.coefficients(u[2]);
        let w2 = x[1] * x[1];
        SVector::<f64, 4>::new(
            self.spring_torque(x, u) * x[1],
            c.p0 * w2,
            c.d * w2,
            self.params.b * w2,
        )
    }
}

/// Derived quantities of the pendulum at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    pub qddot: f64,
    pub stiffness: f64,
    pub damping: f64,
    pub p_rege: f64,
    pub p_actuator: f64,
}

impl Pendulum {
    pub fn observe(&self, x: &Vector2<f64>, u: &Vector3<f64>) -> Observation {
        let c = self.damper.coefficients(u[2]);
        Observation {
            qddot: self.derivative(x, u)[1],
            stiffness: self.stiffness(u),
            damping: c.d,
            p_rege: c.p0 * x[1] * x[1],
            p_actuator: self.spring_torque(x, u) * x[1],
        }
    }
}
