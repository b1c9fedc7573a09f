//! Classical RK4 over one control interval with the control held (zero-order hold),
//! `substeps` RK4 steps per interval, exact discrete Jacobians by the chain rule through
//! every stage, and energies integrated as quadrature states inside the same stages
//! (docs/MODEL.md §6: a rectangle rule on the control grid misplaces the servo transients).
//!
//! One stage loop, [`Rk4::integrate`], serves every variant: the plain step, the step with
//! energies and the forward-mode linearisation integrate different [`Rk4State`]s. This
//! module knows no model: the model-facing steps (`Rk4::step` and the like) are in
//! `models`, which depends on it and not the other way round.

use nalgebra::SMatrix;

use crate::error::{RegenError, Result};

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

    /// `substeps` classical RK4 steps of `ż = f(z)` from `z`: the one stage loop.
    ///
    /// Every variant must round alike, so the arithmetic is fixed here: stage points
    /// `z + k·(h/2)`, `z + k·h`, and `z += (k1 + (k2 + k3)·2 + k4)·(h/6)`, per component.
    #[inline(always)]
    pub fn integrate<S: Rk4State>(&self, mut z: S, mut f: impl FnMut(&S) -> S) -> S {
        let h = self.h();
        let w = h / 6.0;
        for _ in 0..self.substeps {
            let k1 = f(&z);
            let k2 = f(&z.shifted(&k1, 0.5 * h));
            let k3 = f(&z.shifted(&k2, 0.5 * h));
            let k4 = f(&z.shifted(&k3, h));
            z.advance(&k1, &k2, &k3, &k4, w);
        }
        z
    }
}

/// What [`Rk4::integrate`] integrates: a state, or a state with quantities that ride along
/// (energies, sensitivities), component by component.
pub trait Rk4State: Sized {
    /// The stage point `self + k·c`.
    fn shifted(&self, k: &Self, c: f64) -> Self;
    /// `self += (k1 + (k2 + k3)·2 + k4)·w`.
    fn advance(&mut self, k1: &Self, k2: &Self, k3: &Self, k4: &Self, w: f64);
}

impl<const R: usize, const C: usize> Rk4State for SMatrix<f64, R, C> {
    #[inline(always)]
    fn shifted(&self, k: &Self, c: f64) -> Self {
        self + k * c
    }
    #[inline(always)]
    fn advance(&mut self, k1: &Self, k2: &Self, k3: &Self, k4: &Self, w: f64) {
        *self += (k1 + (k2 + k3) * 2.0 + k4) * w;
    }
}

impl<A: Rk4State, B: Rk4State> Rk4State for (A, B) {
    #[inline(always)]
    fn shifted(&self, k: &Self, c: f64) -> Self {
        (self.0.shifted(&k.0, c), self.1.shifted(&k.1, c))
    }
    #[inline(always)]
    fn advance(&mut self, k1: &Self, k2: &Self, k3: &Self, k4: &Self, w: f64) {
        self.0.advance(&k1.0, &k2.0, &k3.0, &k4.0, w);
        self.1.advance(&k1.1, &k2.1, &k3.1, &k4.1, w);
    }
}

impl<A: Rk4State, B: Rk4State, C: Rk4State> Rk4State for (A, B, C) {
    #[inline(always)]
    fn shifted(&self, k: &Self, c: f64) -> Self {
        (
            self.0.shifted(&k.0, c),
            self.1.shifted(&k.1, c),
            self.2.shifted(&k.2, c),
        )
    }
    #[inline(always)]
    fn advance(&mut self, k1: &Self, k2: &Self, k3: &Self, k4: &Self, w: f64) {
        self.0.advance(&k1.0, &k2.0, &k3.0, &k4.0, w);
        self.1.advance(&k1.1, &k2.1, &k3.1, &k4.1, w);
        self.2.advance(&k1.2, &k2.2, &k3.2, &k4.2, w);
    }
}
