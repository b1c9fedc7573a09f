//! Control breakpoints ("kinks"): a control component in which the dynamics or the
//! running cost are continuous but only piecewise smooth, with one-sided derivatives at
//! `u_i = b` ([`Problem::control_breakpoints`]).
//!
//! Why a module of its own: the rest of the solver sees a kink only through a few
//! hooks. The forward pass clamps into a box narrowed to the side of each breakpoint
//! that the step starts on, so a step that would cross a kink stops on it (like on a
//! bound) and only a later iteration, linearised on the kink, may leave it. On a kink the
//! backward pass solves the box QP of every combination of sides and keeps the lowest,
//! and the stopping test counts a component there with its steeper descending one-sided
//! slope.

use nalgebra::{SMatrix, SVector};

use super::backward::{Backward, QTerms, SecondTerms, symmetrize};
use super::boxqp::{BoxQpOptions, BoxQpSolution, box_qp};
use super::solver::{Workspace, all_finite};
use super::{Problem, RunningExpansion};
use crate::error::{RegenError, Result};

impl<const NX: usize, const NU: usize> Workspace<NX, NU> {
    /// Load step `k`'s breakpoints (its bounds `lo[k]`, `hi[k]` already loaded), keeping
    /// only those that a control can meet.
    pub(super) fn load_breakpoints<P: Problem<NX, NU> + ?Sized>(
        &mut self,
        problem: &P,
        k: usize,
    ) -> Result<()> {
        let (lo, hi) = (self.lo[k], self.hi[k]);
        self.breakpoints[k] = problem.control_breakpoints(k);
        for i in 0..NU {
            if let Some(b) = self.breakpoints[k][i] {
                if !b.is_finite() {
                    return Err(RegenError::InvalidInput(format!(
                        "breakpoint at step {k}, component {i} is not finite: {b}"
                    )));
                }
                // A breakpoint outside the box, or of a fixed component, is never met.
                if !(lo[i] <= b && b <= hi[i] && lo[i] < hi[i]) {
                    self.breakpoints[k][i] = None;
                }
            }
        }
        Ok(())
    }

    /// After every step's breakpoints are loaded: whether the kink logic is needed at all,
    /// and no component counted as on its kink before the first linearisation.
    pub(super) fn reset_kinks(&mut self) {
        self.any_breakpoint = self
            .breakpoints
            .iter()
            .any(|b| b.iter().any(Option::is_some));
        self.on_kink.fill([false; NU]);
    }

    /// Whether the candidate `u_new` puts a component onto a breakpoint that it was not on.
    pub(super) fn candidate_stopped_on_kink(&self) -> bool {
        self.any_breakpoint
            && (0..self.u.len()).any(|k| {
                (0..NU).any(|i| {
                    let b = self.breakpoints[k][i];
                    b == Some(self.u_new[k][i]) && b != Some(self.u[k][i])
                })
            })
    }

    /// Whether step `k`'s feed-forward step `qp.x` (in the box of the last backward pass)
    /// is clamped at a breakpoint strictly inside the bounds that `u_k` is not on.
    pub(super) fn step_meets_kink_at(&self, k: usize, qp: &BoxQpSolution<NU>) -> bool {
        (0..NU).any(|i| {
            let (u, lo, hi) = (self.u[k][i], self.lo[k][i], self.hi[k][i]);
            match self.breakpoints[k][i] {
                Some(b) if !qp.free[i] && lo < b && b < hi && u != b => {
                    let end = if u < b {
                        self.step_hi[k][i]
                    } else {
                        self.step_lo[k][i]
                    };
                    qp.x[i] == end - u
                }
                _ => false,
            }
        })
    }

    /// Find the components on their kinks and add the right-sided derivatives there.
    pub(super) fn linearize_kinks<P: Problem<NX, NU> + ?Sized>(&mut self, problem: &P) {
        if !self.any_breakpoint {
            return;
        }
        for k in 0..self.u.len() {
            let (u, lo, hi) = (&self.u[k], &self.lo[k], &self.hi[k]);
            let on: [bool; NU] =
                std::array::from_fn(|i| lo[i] < hi[i] && self.breakpoints[k][i] == Some(u[i]));
            self.on_kink[k] = on;
            if on.iter().any(|&o| o) {
                let (fu, e) =
                    problem.linearize_side(k, &self.x[k], u, on, &self.fu[k], &self.running[k]);
                self.fu_right[k] = fu;
                self.running_right[k] = e;
            }
        }
    }

    /// The descending one-sided slopes `(left, right)` of component `i` of `u_k`, which is
    /// on its kink: `∂J/∂u_i` from the left where it is positive (a step down descends)
    /// and `−∂J/∂u_i` from the right where that is negative, each 0 where it does not
    /// descend or the bound blocks that side. Neither descending (left derivative ≤ 0 ≤
    /// right derivative) blocks the component like a bound. `None` when the right-sided
    /// derivative is not finite.
    #[inline]
    pub(super) fn kink_slopes(&self, k: usize, i: usize) -> Option<(f64, f64)> {
        let (g, gr) = (self.grad[k][i], self.grad_right[k][i]);
        let (u, lo, hi) = (self.u[k][i], self.lo[k][i], self.hi[k][i]);
        if !gr.is_finite() {
            return None;
        }
        let left = if u > lo && g > 0.0 { g } else { 0.0 };
        let right = if u < hi && gr < 0.0 { -gr } else { 0.0 };
        Some((left, right))
    }

    /// Step `k`'s box narrowed to one side of each breakpoint: the side `u_k` lies on, and
    /// for a component on its kink the right side where `right[i]`, else the left.
    pub(super) fn side_box(
        &self,
        k: usize,
        right: &[bool; NU],
    ) -> (SVector<f64, NU>, SVector<f64, NU>) {
        let (mut lo, mut hi) = (self.lo[k], self.hi[k]);
        if self.any_breakpoint {
            for i in 0..NU {
                if let Some(b) = self.breakpoints[k][i].filter(|&b| lo[i] <= b && b <= hi[i]) {
                    let u = self.u[k][i];
                    if u < b || (u == b && !right[i]) {
                        hi[i] = b;
                    } else {
                        lo[i] = b;
                    }
                }
            }
        }
        (lo, hi)
    }

    /// The box of the all-left side choice (what a step off every kink keeps to).
    #[inline]
    pub(super) fn narrowed_box(&self, k: usize) -> (SVector<f64, NU>, SVector<f64, NU>) {
        self.side_box(k, &[false; NU])
    }

    /// Cost expansion and `∂x_{k+1}/∂u_k` at step `k` with the components `right[i]` (on
    /// their kinks) taken from the right-sided linearisation.
    pub(super) fn side_expansion(
        &self,
        k: usize,
        right: &[bool; NU],
    ) -> (RunningExpansion<NX, NU>, SMatrix<f64, NX, NU>) {
        let (mut e, mut fu) = (self.running[k], self.fu[k]);
        let r = &self.running_right[k];
        for i in (0..NU).filter(|&i| right[i]) {
            e.lu[i] = r.lu[i];
            e.lux.set_row(i, &r.lux.row(i));
            e.luu.set_row(i, &r.luu.row(i));
            e.luu.set_column(i, &r.luu.column(i));
            fu.set_column(i, &self.fu_right[k].column(i));
        }
        (e, fu)
    }

    /// The per-side QP at step `k`, where a component of `u_k` is on its kink: `q`, `qp`
    /// and `quu_reg` come in as the all-left side's Q terms, box-QP solution and
    /// regularised `Quu`; `q`, `qp` and the step box leave as those of the side whose QP
    /// value is lowest. `second`: the pass's second-order terms at this step (the same for
    /// every side, see `second_terms`). `Err` with the backward pass's outcome when a
    /// side's `Quu` is not positive definite (or not finite).
    pub(super) fn best_side_at_kink(
        &mut self,
        k: usize,
        q: &mut QTerms<NX, NU>,
        qp: &mut BoxQpSolution<NU>,
        quu_reg: &SMatrix<f64, NU, NU>,
        vx: &SVector<f64, NX>,
        vxx: &SMatrix<f64, NX, NX>,
        second: Option<&SecondTerms<NX, NU>>,
        mu: f64,
        qp_options: &BoxQpOptions,
    ) -> std::result::Result<(), Backward> {
        let eye = SMatrix::<f64, NU, NU>::identity();
        // On a kink the local model is piecewise quadratic: minimise it on every
        // combination of sides (the one above is all-left) and keep the lowest.
        // Both one-sided models agree where the component stays on the kink, so
        // staying there is a candidate of each.
        let mut best = qp.x.dot(&q.qu) + 0.5 * qp.x.dot(&(quu_reg * qp.x));
        for sides in 1..(1usize << NU) {
            let right: [bool; NU] = std::array::from_fn(|i| sides >> i & 1 == 1);
            if (0..NU).any(|i| right[i] && !self.on_kink[k][i]) {
                continue;
            }
            let (lo_c, hi_c) = self.side_box(k, &right);
            let (e_c, fu_c) = self.side_expansion(k, &right);
            let mut q_c = q.side(&e_c, &self.fx[k], &fu_c, vx, vxx);
            if let Some(t) = second {
                q_c.add_second_u(t);
            }
            let quu_reg_c = q_c.quu + eye * mu;
            let qp_c = box_qp(
                &quu_reg_c,
                &q_c.qu,
                &(lo_c - self.u[k]),
                &(hi_c - self.u[k]),
                &self.k_ff[k],
                qp_options,
            );
            if !qp_c.status.is_success() {
                return Err(if all_finite(&quu_reg_c) {
                    Backward::NotPositiveDefinite(k)
                } else {
                    Backward::NonFinite(k)
                });
            }
            let value = qp_c.x.dot(&q_c.qu) + 0.5 * qp_c.x.dot(&(quu_reg_c * qp_c.x));
            if value < best {
                best = value;
                *q = q_c;
                *qp = qp_c;
                self.step_lo[k] = lo_c;
                self.step_hi[k] = hi_c;
            }
        }
        Ok(())
    }
}

impl<const NX: usize, const NU: usize> QTerms<NX, NU> {
    /// Add the second-order terms of `qux`, `quu` to a side's terms (`side` keeps `qxx`,
    /// which has them already).
    #[inline]
    fn add_second_u(&mut self, t: &SecondTerms<NX, NU>) {
        self.qux += t.1;
        self.quu = symmetrize(&(self.quu + t.2));
    }

    /// The terms with another side's `e`, `fu` at a kink: only `qu`, `qux`, `quu` depend
    /// on them, so `qx` and the costly `qxx = lxx + fxᵀ Vxx fx` are kept (same values).
    #[inline]
    pub(super) fn side(
        &self,
        e: &RunningExpansion<NX, NU>,
        fx: &SMatrix<f64, NX, NX>,
        fu: &SMatrix<f64, NX, NU>,
        vx: &SVector<f64, NX>,
        vxx: &SMatrix<f64, NX, NX>,
    ) -> Self {
        let fu_vxx = fu.tr_mul(vxx);
        Self {
            qx: self.qx,
            qu: e.lu + fu.tr_mul(vx),
            qxx: self.qxx,
            qux: e.lux + fu_vxx * fx,
            quu: symmetrize(&(e.luu + fu_vxx * fu)),
        }
    }
}
