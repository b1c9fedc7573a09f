//! Continuous-time plant models `ẋ = f(x, u)` with analytic Jacobians and energy flows.

pub mod maccepa;
pub mod pendulum;

use nalgebra::{SMatrix, SVector};

use crate::ilqr::StepHessian;
use crate::integrator::Rk4;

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

    /// One RK4 control interval, [`Rk4::step`]. The default is the generic recursion
    /// [`Rk4::step_generic`]; a model may override it with the same arithmetic organised
    /// more cheaply (per-interval constants hoisted), and must then return the same state.
    #[inline]
    fn rk4_step(&self, rk4: &Rk4, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> SVector<f64, NX>
    where
        Self: Sized,
    {
        rk4.step_generic(self, x, u)
    }

    /// One RK4 control interval with its exact Jacobians, [`Rk4::step_linearized`]. The
    /// default is the generic forward-mode recursion [`Rk4::step_linearized_generic`]; a
    /// model may override it to skip structural zeros, and must then return the same
    /// state as [`Dynamics::rk4_step`] and the same Jacobians (to round-off).
    #[inline]
    fn rk4_step_linearized(
        &self,
        rk4: &Rk4,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>)
    where
        Self: Sized,
    {
        rk4.step_linearized_generic(self, x, u)
    }

    /// The components of the RK4 interval map `x⁺ = Φ(x, u)` that are nonlinear in
    /// `(x, u)`, whose Hessians [`Dynamics::rk4_step_linearized_second`] provides (every
    /// other component must be affine in `(x, u)`). Default: none.
    fn second_order_outputs(&self) -> [bool; NX] {
        [false; NX]
    }

    /// [`Dynamics::rk4_step_linearized`] (the same state and Jacobians) and, in `hessians`,
    /// the Hessians of the components flagged by [`Dynamics::second_order_outputs`] in
    /// `(x, u)`, in increasing order; left-sided at a breakpoint. Default: the linearised
    /// step, `hessians` untouched (a model that flags no component has none to fill).
    #[inline]
    fn rk4_step_linearized_second(
        &self,
        rk4: &Rk4,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        _hessians: &mut [StepHessian<NX, NU>],
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>)
    where
        Self: Sized,
    {
        self.rk4_step_linearized(rk4, x, u)
    }

    /// Controls at which `f` is only piecewise smooth: `Some(b)` in component `i` when `f`
    /// is continuous in `u_i` but its derivative jumps at `u_i = b` (a kink). At `u_i = b`
    /// the Jacobians of [`Dynamics::rk4_step_linearized`] are the left-sided ones (of the
    /// branch `u_i ≤ b`). Default: none.
    fn control_breakpoints(&self) -> [Option<f64>; NU] {
        [None; NU]
    }

    /// [`Dynamics::rk4_step_linearized`] with the derivatives in the components with
    /// `right[i]` taken from the right (the branch `u_i ≥ b_i`), for a control on those
    /// breakpoints. A model without breakpoints needs no override.
    #[inline]
    fn rk4_step_linearized_side(
        &self,
        rk4: &Rk4,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        _right: [bool; NU],
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>)
    where
        Self: Sized,
    {
        self.rk4_step_linearized(rk4, x, u)
    }

    /// `∂x⁺/∂u` of [`Dynamics::rk4_step_linearized_side`], given `fu`, the left-sided one
    /// at the same point, which a model may rescale instead of linearising again (see
    /// [`crate::damping::DampingModule::kink_slope_ratio`]). Default: the full side step.
    #[inline]
    fn rk4_jacobian_u_side(
        &self,
        rk4: &Rk4,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        right: [bool; NU],
        _fu: &SMatrix<f64, NX, NU>,
    ) -> SMatrix<f64, NX, NU>
    where
        Self: Sized,
    {
        self.rk4_step_linearized_side(rk4, x, u, right).2
    }
}

/// Instantaneous powers that the integrator accumulates into energies (quadrature states).
pub trait EnergyFlows<const NX: usize, const NU: usize, const NQ: usize>: Dynamics<NX, NU> {
    /// Names of the powers, in order (used for documentation and column names).
    const NAMES: [&'static str; NQ];
    fn powers(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> SVector<f64, NQ>;
}

/// The model-facing RK4 steps. They live here, not in `integrator`, so that the
/// integrator knows no model (one dependency direction); all run [`Rk4::integrate`].
impl Rk4 {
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
        self.integrate(*x, |x| model.derivative(x, u))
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
        // The energies are quadrature states: their stage values never feed back.
        self.integrate((*x, SVector::<f64, NQ>::zeros()), |(x, _)| {
            (model.derivative(x, u), model.powers(x, u))
        })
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

    /// [`Rk4::step_linearized`] and the Hessians of the model's second-order outputs
    /// ([`Dynamics::rk4_step_linearized_second`]).
    #[inline]
    pub fn step_linearized_second<M: Dynamics<NX, NU>, const NX: usize, const NU: usize>(
        &self,
        model: &M,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        hessians: &mut [StepHessian<NX, NU>],
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        model.rk4_step_linearized_second(self, x, u, hessians)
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
        let start = (
            *x,
            SMatrix::<f64, NX, NX>::identity(),
            SMatrix::<f64, NX, NU>::zeros(),
        );
        self.integrate(start, |(x, sx, su)| model.tangent(x, u, sx, su))
    }
}

/// The right-sided `∂x⁺/∂u` at the damper's kink for a model whose third control is the
/// damping command: `u3` enters only through `d(u3)`, held over the interval (zero-order
/// hold), so the right-sided column is the left-sided one times `d′_right/d′_left` — a
/// kink costs a rescaled column instead of a second linearisation. `None` when the ratio
/// is not defined (the caller then linearises again).
#[inline]
pub(crate) fn damper_column_side<const NX: usize>(
    damper: &crate::damping::DampingModule,
    u3: f64,
    fu: &SMatrix<f64, NX, 3>,
) -> Option<SMatrix<f64, NX, 3>> {
    damper.kink_slope_ratio(u3).map(|ratio| {
        let mut fu = *fu;
        fu.column_mut(2).scale_mut(ratio);
        fu
    })
}
