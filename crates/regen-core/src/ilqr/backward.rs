//! The backward pass: the Q-function's expansion along the trajectory, the box QP for
//! the feed-forward step at each time step, the feedback gains and the value function's
//! update (Tassa's, with the unregularised `Quu`).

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

/// Outcome of one backward pass.
pub(super) enum Backward {
    /// Expected reduction terms `[Σ kᵀQu, ½ Σ kᵀQuu k]`.
    Done([f64; 2]),
    NotPositiveDefinite,
    NonFinite,
}

/// `(m + mᵀ) / 2`: keeps `Quu` and `Vxx` exactly symmetric against round-off.
#[inline]
pub(super) fn symmetrize<const N: usize>(m: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (m + m.transpose()) * 0.5
}

impl<const NX: usize, const NU: usize> Workspace<NX, NU> {
    /// Riccati-like sweep producing `k_ff`, `gains` and the expected reduction.
    pub(super) fn backward_pass(&mut self, mu: f64, qp_options: &BoxQpOptions) -> Backward {
        let mut vx = self.terminal.lx;
        let mut vxx = symmetrize(&self.terminal.lxx);
        let mut dv = [0.0; 2];
        let eye = SMatrix::<f64, NU, NU>::identity();
        self.step_meets_kink = false;
        for k in (0..self.u.len()).rev() {
            let (fx, fu, e) = (&self.fx[k], &self.fu[k], &self.running[k]);
            let (step_lo, step_hi) = self.narrowed_box(k);
            let mut q = QTerms::new(e, fx, fu, &vx, &vxx);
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
                    Backward::NotPositiveDefinite
                } else {
                    Backward::NonFinite
                };
            }
            self.step_lo[k] = step_lo;
            self.step_hi[k] = step_hi;
            if self.any_breakpoint && self.on_kink[k].iter().any(|&o| o) {
                // The all-left QP above may be beaten by another side's (see `kink.rs`).
                if let Err(failed) =
                    self.best_side_at_kink(k, &mut q, &mut qp, &quu_reg, &vx, &vxx, mu, qp_options)
                {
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
                return Backward::NonFinite;
            }
            self.k_ff[k] = kk;
            self.gains[k] = gain;
        }
        if dv[0].is_finite() && dv[1].is_finite() {
            Backward::Done(dv)
        } else {
            Backward::NonFinite
        }
    }
}
