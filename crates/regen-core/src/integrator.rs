//! Classical RK4 over one control interval with the control held (zero-order hold),
//! `substeps` RK4 steps per interval, exact discrete Jacobians by the chain rule through
//! every stage, and energies integrated as quadrature states inside the same stages
//! (MODEL.md §6: a rectangle rule on the control grid misplaces the servo transients).

use nalgebra::{SMatrix, SVector};

use crate::error::{RegenError, Result};
use crate::models::{Dynamics, EnergyFlows};

/// Time grid of a discretisation: control interval `dt` split into `substeps` RK4 steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rk4 {
    pub dt: f64,
    pub substeps: usize,
}

impl Rk4 {
    pub fn new(dt: f64, substeps: usize) -> Result<Self> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(RegenError::InvalidParameter {
                name: "dt".into(),
                value: dt,
                reason: "must be finite and > 0".into(),
            });
        }
        if substeps == 0 {
            return Err(RegenError::InvalidParameter {
                name: "substeps".into(),
                value: 0.0,
                reason: "must be >= 1".into(),
            });
        }
        Ok(Self { dt, substeps })
    }

    /// The RK4 step `dt / substeps`.
    #[inline]
    pub fn h(&self) -> f64 {
        self.dt / self.substeps as f64
    }

    /// State after one control interval (the model's [`Dynamics::rk4_step`], by default
    /// [`Rk4::step_generic`]).
    #[inline]
    pub fn step<M: Dynamics<NX, NU>, const NX: usize, const NU: usize>(
        &self,
        model: &M,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> SVector<f64, NX> {
        model.rk4_step(self, x, u)
    }

    /// State after one control interval by the generic recursion over
    /// [`Dynamics::derivative`]: the reference that models' overrides must reproduce.
    #[inline]
    pub fn step_generic<M: Dynamics<NX, NU>, const NX: usize, const NU: usize>(
        &self,
        model: &M,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> SVector<f64, NX> {
        let h = self.h();
        let mut x = *x;
        for _ in 0..self.substeps {
            let k1 = model.derivative(&x, u);
            let k2 = model.derivative(&(x + k1 * (0.5 * h)), u);
            let k3 = model.derivative(&(x + k2 * (0.5 * h)), u);
            let k4 = model.derivative(&(x + k3 * h), u);
            x += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
        }
        x
    }

    /// State after one interval and the energies accumulated over it (`∫ P dt`).
    #[inline]
    pub fn step_with_energy<
        M: EnergyFlows<NX, NU, NQ>,
        const NX: usize,
        const NU: usize,
        const NQ: usize,
    >(
        &self,
        model: &M,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SVector<f64, NX>, SVector<f64, NQ>) {
        let h = self.h();
        let mut x = *x;
        let mut e = SVector::<f64, NQ>::zeros();
        for _ in 0..self.substeps {
            let k1 = model.derivative(&x, u);
            let x2 = x + k1 * (0.5 * h);
            let k2 = model.derivative(&x2, u);
            let x3 = x + k2 * (0.5 * h);
            let k3 = model.derivative(&x3, u);
            let x4 = x + k3 * h;
            let k4 = model.derivative(&x4, u);
            let p = model.powers(&x, u)
                + (model.powers(&x2, u) + model.powers(&x3, u)) * 2.0
                + model.powers(&x4, u);
            e += p * (h / 6.0);
            x += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
        }
        (x, e)
    }

    /// State after one interval with its exact Jacobians `∂x⁺/∂x`, `∂x⁺/∂u` (the model's
    /// [`Dynamics::rk4_step_linearized`], by default [`Rk4::step_linearized_generic`]).
    #[inline]
    pub fn step_linearized<M: Dynamics<NX, NU>, const NX: usize, const NU: usize>(
        &self,
        model: &M,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        model.rk4_step_linearized(self, x, u)
    }

    /// [`Rk4::step_linearized`] with right-sided derivatives in the components with
    /// `right[i]`, for a control on the model's breakpoints
    /// ([`Dynamics::rk4_step_linearized_side`]).
    #[inline]
    pub fn step_linearized_side<M: Dynamics<NX, NU>, const NX: usize, const NU: usize>(
        &self,
        model: &M,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        right: [bool; NU],
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        model.rk4_step_linearized_side(self, x, u, right)
    }

    /// [`Rk4::step_linearized`] by the generic recursion over [`Dynamics::tangent`]: the
    /// reference that models' overrides must reproduce.
    ///
    /// Forward-mode sensitivities ride along every stage: for a stage evaluated at
    /// `y = x + c·h·k_prev`, `∂k/∂· = A(y)·∂y/∂· (+ B(y) for u)`.
    #[inline]
    pub fn step_linearized_generic<M: Dynamics<NX, NU>, const NX: usize, const NU: usize>(
        &self,
        model: &M,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        let h = self.h();
        let mut x = *x;
        let mut sx = SMatrix::<f64, NX, NX>::identity();
        let mut su = SMatrix::<f64, NX, NU>::zeros();
        for _ in 0..self.substeps {
            let (k1, k1x, k1u) = model.tangent(&x, u, &sx, &su);
            let (k2, k2x, k2u) = model.tangent(
                &(x + k1 * (0.5 * h)),
                u,
                &(sx + k1x * (0.5 * h)),
                &(su + k1u * (0.5 * h)),
            );
            let (k3, k3x, k3u) = model.tangent(
                &(x + k2 * (0.5 * h)),
                u,
                &(sx + k2x * (0.5 * h)),
                &(su + k2u * (0.5 * h)),
            );
            let (k4, k4x, k4u) = model.tangent(&(x + k3 * h), u, &(sx + k3x * h), &(su + k3u * h));
            let w = h / 6.0;
            x += (k1 + (k2 + k3) * 2.0 + k4) * w;
            sx += (k1x + (k2x + k3x) * 2.0 + k4x) * w;
            su += (k1u + (k2u + k3u) * 2.0 + k4u) * w;
        }
        (x, sx, su)
    }
}
