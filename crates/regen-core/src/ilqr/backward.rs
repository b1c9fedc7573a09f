//! The backward pass: the Q-function's expansion along the trajectory, the box QP for
//! the feed-forward step at each time step, the feedback gains and the value function's
//! update (Tassa's, with the unregularised `Quu`). Gauss–Newton, or with the dynamics'
//! second-order terms `Σ_i λ_{k+1}[i]·∇²f_i` added (a Newton pass).

use nalgebra::{SMatrix, SVector};

use super::RunningExpansion;
use super::boxqp::{BoxQpOptions, box_qp};
use super::solver::{Workspace, all_finite};

/// The Q-function's expansion at one step: `Q(δx, δu) ≈ qxᵀδx + quᵀδu + ½[δx; δu]ᵀ[qxx quxᵀ; qux quu][δx; δu]`.
pub(super) struct QTerms<const NX: usize, const NU: usize> {
    pub(super) qx: SVector<f64, NX>,
    pub(super) qu: SVector<f64, NU>,
    pub(super) qxx: SMatrix<f64, NX, NX>,
    pub(super) qux: SMatrix<f64, NU, NX>,
    pub(super) quu: SMatrix<f64, NU, NU>,
}

impl<const NX: usize, const NU: usize> QTerms<NX, NU> {
    #[inline]
    pub(super) fn new(
        e: &RunningExpansion<NX, NU>,
        fx: &SMatrix<f64, NX, NX>,
        fu: &SMatrix<f64, NX, NU>,
        vx: &SVector<f64, NX>,
        vxx: &SMatrix<f64, NX, NX>,
    ) -> Self {
        let fu_vxx = fu.tr_mul(vxx);
        Self {
            qx: e.lx + fx.tr_mul(vx),
            qu: e.lu + fu.tr_mul(vx),
            qxx: e.lxx + fx.tr_mul(&(vxx * fx)),
            qux: e.lux + fu_vxx * fx,
            quu: symmetrize(&(e.luu + fu_vxx * fu)),
        }
    }
}

impl<const NX: usize, const NU: usize> QTerms<NX, NU> {
    /// Add the dynamics' second-order terms (`second_terms`).
    #[inline]
    pub(super) fn add_second(&mut self, t: &SecondTerms<NX, NU>) {
        self.qxx = symmetrize(&(self.qxx + t.0));
        self.qux += t.1;
        self.quu = symmetrize(&(self.quu + t.2));
    }
}

/// Outcome of one backward pass; a failure names the step where it happened.
pub(super) enum Backward {
    /// Expected reduction terms `[Σ kᵀQu, ½ Σ kᵀQuu k]`.
    Done([f64; 2]),
    NotPositiveDefinite(usize),
    NonFinite(usize),
}

/// `(m + mᵀ) / 2`: keeps `Quu` and `Vxx` exactly symmetric against round-off.
#[inline]
pub(super) fn symmetrize<const N: usize>(m: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (m + m.transpose()) * 0.5
}

/// The second-order terms of the dynamics at one step, `Σ_i λ_{k+1}[i]·∇²f_i` by blocks
/// (`xx`, `ux`, `uu`), with the rows and columns of the components on a kink removed.
pub(super) type SecondTerms<const NX: usize, const NU: usize> = (
    SMatrix<f64, NX, NX>,
    SMatrix<f64, NU, NX>,
    SMatrix<f64, NU, NU>,
);

impl<const NX: usize, const NU: usize> Workspace<NX, NU> {
    /// `Σ_i λ_{k+1}[i]·∇²f_i` at step `k` over the second-order outputs `i`.
    ///
    /// `λ` is the adjoint of the current trajectory (`costate`), not DDP's `V_x'`: with it
    /// the quadratic model is the second-order expansion of `J(u)` itself, so an
    /// unconstrained pass takes the exact Newton step (stagewise Newton, Pantoja 1988) and
    /// its `Quu` are positive definite exactly when the reduced Hessian is. The two agree
    /// at an optimum, where the feed-forward steps vanish.
    ///
    /// A component on its kink gets no second-order terms (zero row in `ux`, zero row and
    /// column in `uu`): its one-sided second derivatives differ, and with them removed the
    /// terms are the same for every combination of sides that `best_side_at_kink` tries.
    pub(super) fn second_terms(&self, k: usize) -> SecondTerms<NX, NU> {
        let m = self.second_count;
        let lambda = &self.costate[k];
        let mut t: SecondTerms<NX, NU> = (SMatrix::zeros(), SMatrix::zeros(), SMatrix::zeros());
        let outputs = (0..NX).filter(|&i| self.second_outputs[i]);
        for (h, i) in self.hess[k * m..(k + 1) * m].iter().zip(outputs) {
            t.0 += h.xx * lambda[i];
            t.1 += h.ux * lambda[i];
            t.2 += h.uu * lambda[i];
        }
        if self.any_breakpoint {
            for i in (0..NU).filter(|&i| self.on_kink[k][i]) {
                t.1.row_mut(i).fill(0.0);
                t.2.row_mut(i).fill(0.0);
                t.2.column_mut(i).fill(0.0);
            }
        }
        t
    }

    /// Riccati-like sweep producing `k_ff`, `gains` and the expected reduction; at the steps
    /// `k < second_until` the Q terms include the dynamics' second-order terms (from
    /// `hess`): 0 makes a Gauss–Newton pass.
    pub(super) fn backward_pass(
        &mut self,
        mu: f64,
        qp_options: &BoxQpOptions,
        second_until: usize,
    ) -> Backward {
        let mut vx = self.terminal.lx;
        let mut vxx = symmetrize(&self.terminal.lxx);
        let mut dv = [0.0; 2];
        let eye = SMatrix::<f64, NU, NU>::identity();
        self.step_meets_kink = false;
        for k in (0..self.u.len()).rev() {
            let (fx, fu, e) = (&self.fx[k], &self.fu[k], &self.running[k]);
            let (step_lo, step_hi) = self.narrowed_box(k);
            let mut q = QTerms::new(e, fx, fu, &vx, &vxx);
            let terms = (k < second_until).then(|| self.second_terms(k));
            if let Some(t) = &terms {
                q.add_second(t);
            }
            let quu_reg = q.quu + eye * mu;
            // Steps keep u + k inside the bounds (and on this side of the breakpoints).
            let mut qp = box_qp(
                &quu_reg,
                &q.qu,
                &(step_lo - self.u[k]),
                &(step_hi - self.u[k]),
                &self.k_ff[k],
                qp_options,
            );
            if !qp.status.is_success() {
                return if all_finite(&quu_reg) {
                    Backward::NotPositiveDefinite(k)
                } else {
                    Backward::NonFinite(k)
                };
            }
            self.step_lo[k] = step_lo;
            self.step_hi[k] = step_hi;
            if self.any_breakpoint && self.on_kink[k].iter().any(|&o| o) {
                // The all-left QP above may be beaten by another side's (see `kink.rs`).
                if let Err(failed) = self.best_side_at_kink(
                    k,
                    &mut q,
                    &mut qp,
                    &quu_reg,
                    &vx,
                    &vxx,
                    terms.as_ref(),
                    mu,
                    qp_options,
                ) {
                    return failed;
                }
            }
            let QTerms {
                qx,
                qu,
                qxx,
                qux,
                quu,
            } = q;
            let kk = qp.x;
            if self.any_breakpoint {
                self.step_meets_kink |= self.step_meets_kink_at(k, &qp);
            }
            let gain = -qp.solve_free(&qux);

            dv[0] += kk.dot(&qu);
            dv[1] += 0.5 * kk.dot(&(quu * kk));
            // Tassa's update with the unregularised Quu.
            let quu_k = quu * kk;
            vx = qx + gain.tr_mul(&quu_k) + gain.tr_mul(&qu) + qux.tr_mul(&kk);
            vxx = symmetrize(
                &(qxx + gain.tr_mul(&(quu * gain)) + gain.tr_mul(&qux) + qux.tr_mul(&gain)),
            );
            if !(all_finite(&kk) && all_finite(&gain) && all_finite(&vx) && all_finite(&vxx)) {
                return Backward::NonFinite(k);
            }
            self.k_ff[k] = kk;
            self.gains[k] = gain;
        }
        if dv[0].is_finite() && dv[1].is_finite() {
            Backward::Done(dv)
        } else {
            Backward::NonFinite(0)
        }
    }
}
