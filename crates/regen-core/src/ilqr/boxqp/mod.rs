//! Projected-Newton box-constrained QP (Tassa, Mansard & Todorov 2014, `boxQP.m`):
//! minimise `½xᵀHx + gᵀx` subject to `lo ≤ x ≤ hi`.
//!
//! The backward pass of iLQR solves one of these per time step, so everything is
//! fixed-size and on the stack. The Cholesky factor of `H` on the free subspace is
//! returned *embedded* in an `N×N` matrix (identity on the clamped rows/columns): solving
//! with it leaves clamped components at zero, which is exactly what the feedback gains need.

use nalgebra::{SMatrix, SVector};

/// Tuning of the projected-Newton iteration; the defaults are those of `boxQP.m`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BoxQpOptions {
    pub max_iterations: usize,
    /// Stop when the free-subspace gradient norm falls below this.
    pub min_grad: f64,
    /// Stop when an iteration improves the objective by less than this (relative).
    pub min_rel_improve: f64,
    /// Armijo backtracking factor.
    pub step_dec: f64,
    /// Give up backtracking below this step.
    pub min_step: f64,
    /// Armijo sufficient-decrease parameter.
    pub armijo: f64,
}

impl Default for BoxQpOptions {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            min_grad: 1e-8,
            min_rel_improve: 1e-8,
            step_dec: 0.6,
            min_step: 1e-22,
            armijo: 0.1,
        }
    }
}

/// How the QP ended (`boxQP.m`'s `result` codes, named).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoxQpStatus {
    /// `H` restricted to the free subspace is not positive definite (or not finite).
    NotPositiveDefinite,
    /// The iteration limit was reached.
    IterationLimit,
    /// The Armijo backtracking went below `min_step`.
    LineSearchLimit,
    /// No finite bound: the plain Newton step `-H⁻¹g` was taken.
    Unconstrained,
    /// The objective improved by less than `min_rel_improve`.
    SmallImprovement,
    /// The free-subspace gradient is below `min_grad`.
    SmallGradient,
    /// Every component sits on an active bound.
    AllClamped,
    /// The Newton direction is no descent direction although the factor is positive
    /// definite: only round-off can cause this, so the point is optimal to working
    /// precision. (`boxQP.m` reports this as a failure; we do not, see `is_success`.)
    NoDescent,
}

impl BoxQpStatus {
    /// Everything except an indefinite Hessian gives a usable `x` and factor.
    #[inline]
    pub fn is_success(self) -> bool {
        self != BoxQpStatus::NotPositiveDefinite
    }
}

/// Result of [`box_qp`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxQpSolution<const N: usize> {
    pub x: SVector<f64, N>,
    pub status: BoxQpStatus,
    /// `free[i]` is false when component `i` is clamped at a bound (or fixed, `lo == hi`).
    pub free: [bool; N],
    /// Lower-triangular `L` with `L Lᵀ = H_ff` on the free block and identity elsewhere.
    pub factor: SMatrix<f64, N, N>,
    pub iterations: usize,
    pub factorizations: usize,
}

impl<const N: usize> BoxQpSolution<N> {
    /// `H_ff⁻¹ b_f` on the free components, zero on the clamped ones.
    #[inline]
    pub fn solve_free<const C: usize>(&self, rhs: &SMatrix<f64, N, C>) -> SMatrix<f64, N, C> {
        solve_free(&self.factor, &self.free, rhs)
    }
}

/// `H_ff⁻¹ b_f` on the free components, zero on the clamped ones, by `factor_free`'s
/// embedded factor of `H`.
#[inline]
pub(crate) fn solve_free<const N: usize, const C: usize>(
    factor: &SMatrix<f64, N, N>,
    free: &[bool; N],
    rhs: &SMatrix<f64, N, C>,
) -> SMatrix<f64, N, C> {
    let mut b = *rhs;
    for i in 0..N {
        if !free[i] {
            b.row_mut(i).fill(0.0);
        }
    }
    chol_solve_in_place(factor, &mut b);
    b
}

/// Objective `½xᵀHx + gᵀx`.
#[inline]
fn objective<const N: usize>(
    h: &SMatrix<f64, N, N>,
    g: &SVector<f64, N>,
    x: &SVector<f64, N>,
) -> f64 {
    x.dot(g) + 0.5 * x.dot(&(h * x))
}

#[inline]
fn clamp<const N: usize>(
    x: &SVector<f64, N>,
    lo: &SVector<f64, N>,
    hi: &SVector<f64, N>,
) -> SVector<f64, N> {
    SVector::from_fn(|i, _| x[i].max(lo[i]).min(hi[i]))
}

/// In-place lower Cholesky factor of a symmetric matrix (the upper triangle is ignored
/// and zeroed). Strict: a non-positive or non-finite pivot fails, unlike nalgebra's
/// `Cholesky::new`, which accepts a zero pivot and then divides by it.
#[inline]
pub(crate) fn cholesky_in_place<const N: usize>(a: &mut SMatrix<f64, N, N>) -> bool {
    for j in 0..N {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        for i in (j + 1)..N {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s / d;
        }
        for i in 0..j {
            a[(i, j)] = 0.0;
        }
    }
    true
}

/// Solve `L Lᵀ X = B` in place, column by column.
#[inline]
pub(crate) fn chol_solve_in_place<const N: usize, const C: usize>(
    l: &SMatrix<f64, N, N>,
    b: &mut SMatrix<f64, N, C>,
) {
    for c in 0..C {
        for i in 0..N {
            let mut s = b[(i, c)];
            for k in 0..i {
                s -= l[(i, k)] * b[(k, c)];
            }
            b[(i, c)] = s / l[(i, i)];
        }
        for i in (0..N).rev() {
            let mut s = b[(i, c)];
            for k in (i + 1)..N {
                s -= l[(k, i)] * b[(k, c)];
            }
            b[(i, c)] = s / l[(i, i)];
        }
    }
}

/// `H` on the free block, identity on the clamped rows/columns, factorised in place.
#[inline]
pub(crate) fn factor_free<const N: usize>(
    h: &SMatrix<f64, N, N>,
    free: &[bool; N],
) -> Option<SMatrix<f64, N, N>> {
    let mut m = SMatrix::<f64, N, N>::from_fn(|i, j| {
        if free[i] && free[j] {
            h[(i, j)]
        } else if i == j {
            1.0
        } else {
            0.0
        }
    });
    cholesky_in_place(&mut m).then_some(m)
}

/// Minimise `½xᵀHx + gᵀx` over `lo ≤ x ≤ hi`, starting from `x0` (clamped into the box).
///
/// `H` must be symmetric (only its lower triangle enters the factorisation). Components
/// with `lo == hi` are always clamped. Bounds may be infinite; they must satisfy `lo ≤ hi`.
pub fn box_qp<const N: usize>(
    h: &SMatrix<f64, N, N>,
    g: &SVector<f64, N>,
    lo: &SVector<f64, N>,
    hi: &SVector<f64, N>,
    x0: &SVector<f64, N>,
    options: &BoxQpOptions,
) -> BoxQpSolution<N> {
    let fixed: [bool; N] = std::array::from_fn(|i| lo[i] == hi[i]);
    let mut x = clamp(x0, lo, hi);
    for i in 0..N {
        if !x[i].is_finite() {
            x[i] = 0.0f64.max(lo[i]).min(hi[i]);
        }
    }
    let mut out = BoxQpSolution {
        x,
        status: BoxQpStatus::IterationLimit,
        free: [true; N],
        factor: SMatrix::identity(),
        iterations: 0,
        factorizations: 0,
    };

    // No finite bound at all: one Newton step.
    if (0..N).all(|i| lo[i] == f64::NEG_INFINITY && hi[i] == f64::INFINITY) {
        match factor_free(h, &out.free) {
            Some(l) => {
                out.factor = l;
                out.factorizations = 1;
                out.x = -out.solve_free(g);
                out.status = BoxQpStatus::Unconstrained;
            }
            None => out.status = BoxQpStatus::NotPositiveDefinite,
        }
        return out;
    }

    let mut value = objective(h, g, &x);
    let mut old_value = 0.0;
    let mut clamped = [false; N];
    for iter in 0..options.max_iterations {
        out.iterations = iter + 1;
        if iter > 0 && (old_value - value) < options.min_rel_improve * old_value.abs() {
            out.status = BoxQpStatus::SmallImprovement;
            break;
        }
        old_value = value;

        let grad = g + h * x;
        let old_clamped = clamped;
        for i in 0..N {
            clamped[i] =
                fixed[i] || (x[i] == lo[i] && grad[i] > 0.0) || (x[i] == hi[i] && grad[i] < 0.0);
            out.free[i] = !clamped[i];
        }
        if clamped.iter().all(|&c| c) {
            out.status = BoxQpStatus::AllClamped;
            break;
        }
        if iter == 0 || old_clamped != clamped {
            match factor_free(h, &out.free) {
                Some(l) => {
                    out.factor = l;
                    out.factorizations += 1;
                }
                None => {
                    out.status = BoxQpStatus::NotPositiveDefinite;
                    break;
                }
            }
        }

        let grad_norm = (0..N)
            .filter(|&i| out.free[i])
            .map(|i| grad[i] * grad[i])
            .sum::<f64>()
            .sqrt();
        if grad_norm < options.min_grad {
            out.status = BoxQpStatus::SmallGradient;
            break;
        }

        // Newton step on the free subspace with the clamped components held.
        let x_clamped = SVector::<f64, N>::from_fn(|i, _| if clamped[i] { x[i] } else { 0.0 });
        let grad_clamped = g + h * x_clamped;
        let newton = out.solve_free(&grad_clamped);
        let search =
            SVector::<f64, N>::from_fn(|i, _| if clamped[i] { 0.0 } else { -newton[i] - x[i] });
        let sdotg = search.dot(&grad);
        if sdotg.is_nan() || sdotg >= 0.0 {
            out.status = BoxQpStatus::NoDescent;
            break;
        }

        // Armijo backtracking along the projected path.
        let mut step = 1.0;
        let mut xc = clamp(&(x + search), lo, hi);
        let mut vc = objective(h, g, &xc);
        let mut line_search_failed = false;
        while (vc - old_value) / (step * sdotg) < options.armijo {
            step *= options.step_dec;
            xc = clamp(&(x + step * search), lo, hi);
            vc = objective(h, g, &xc);
            if step < options.min_step {
                line_search_failed = true;
                break;
            }
        }
        x = xc;
        value = vc;
        if line_search_failed {
            out.status = BoxQpStatus::LineSearchLimit;
            break;
        }
    }
    out.x = x;
    out
}

#[cfg(test)]
mod tests;
