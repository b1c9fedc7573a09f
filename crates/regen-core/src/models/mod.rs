//! Continuous-time plant models `ẋ = f(x, u)` with analytic Jacobians and energy flows.

pub mod maccepa;
pub mod pendulum;

use nalgebra::{SMatrix, SVector};

/// A continuous-time model with `NX` states and `NU` controls.
pub trait Dynamics<const NX: usize, const NU: usize>: Sync {
    /// `ẋ = f(x, u)`.
    fn derivative(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> SVector<f64, NX>;

    /// `f` and its Jacobians `∂f/∂x`, `∂f/∂u`.
    fn linearize(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>);

    /// Forward-mode tangent: `f`, `A·sx` and `A·su + B` for sensitivities `sx`, `su` of the
    /// evaluation point. Models with sparse Jacobians override this to skip the zeros.
    #[inline]
    fn tangent(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        sx: &SMatrix<f64, NX, NX>,
        su: &SMatrix<f64, NX, NU>,
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        let (f, a, b) = self.linearize(x, u);
        (f, a * sx, a * su + b)
    }
}

/// Instantaneous powers that the integrator accumulates into energies (quadrature states).
pub trait EnergyFlows<const NX: usize, const NU: usize, const NQ: usize>: Dynamics<NX, NU> {
    /// Names of the powers, in order (used for documentation and column names).
    const NAMES: [&'static str; NQ];
    fn powers(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> SVector<f64, NQ>;
}
