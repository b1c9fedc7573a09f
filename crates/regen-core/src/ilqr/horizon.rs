//! The box-constrained step over the whole horizon
//! ([`StepQp::Horizon`](super::StepQp::Horizon)): the quadratic model of `J` along the
//! trajectory, minimised over every control's step at once subject to the bounds,
//!
//! `min Σ_k [l_xᵀδx_k + l_uᵀδu_k + ½δx_kᵀL_xx δx_k + δu_kᵀL_ux δx_k + ½δu_kᵀ(L_uu + μI)δu_k]`
//! `    + φ_xᵀδx_N + ½δx_Nᵀφ_xx δx_N`, `δx_0 = 0`, `δx_{k+1} = f_x δx_k + f_u δu_k`,
//! `lo_k − u_k ≤ δu_k ≤ hi_k − u_k`
//!
//! (with the dynamics' second-order terms in the `L` of a Newton pass), on the Riccati
//! structure: with a set of controls clamped (held at a bound), the minimiser over the free
//! ones is an equality-constrained LQ problem, one Riccati sweep backward (each step's free
//! block of `Q_uu + μI` factorised) and its policy played forward on the linear model.
//!
//! The clamped set is found by a primal–dual active-set iteration (Hintermüller, Ito &
//! Kunisch 2003): after each sweep, clamp every control the solution put outside the box,
//! keep clamped those whose multiplier (the objective's gradient) holds them on their bound
//! and release the others; a set that repeats is optimal (the first-order conditions with
//! bound multipliers hold). It starts from the per-stage QP's clamped set (one backward
//! pass of the other method), which about halves its sweeps. Where it does not settle in
//! [`ACTIVE_SET_ITERATIONS`] sweeps, projected Newton (Bertsekas 1982; `boxQP.m` over the
//! horizon) finishes from its iterate clamped into the box: a monotone descent whose
//! sweeps reuse the factors while the clamped set is unchanged.
//!
//! Why: the per-stage box QP ([`StepQp::Stage`](super::StepQp::Stage)) clamps each step's
//! control for the value function of the unconstrained tail, so the steps it takes together
//! can raise the model (the default reach plan's first step predicted −42 and raised the
//! model by 558), and the line search then cuts them short; the whole-horizon step is the
//! model's constrained minimiser, so full steps are the rule.
//!
//! The result goes back in the form the forward pass plays: the gains `K_k` of the last
//! sweep (zero rows at clamped controls) and `k_k = δu_k − K_k δx_k`, which on the linear
//! model reproduce the QP's solution (and `α` times it for a step `α`).
//!
//! A control on its kink takes the side its steeper descending one-sided slope lies on
//! (the left where neither descends) and that side's derivatives; the box is narrowed to
//! it and to the side of every other breakpoint, as for the per-stage QP.

use nalgebra::{SMatrix, SVector};

use super::RunningExpansion;
use super::backward::{Backward, symmetrize};
use super::boxqp::{BoxQpOptions, factor_free, solve_free};
use super::solver::{Workspace, all_finite};

/// The most sweeps of the primal–dual active-set iteration before projected Newton takes
/// over (it settles in a few where it settles at all).
pub(super) const ACTIVE_SET_ITERATIONS: usize = 20;

/// The buffers of the whole-horizon QP, sized to the horizon.
#[derive(Debug, Clone, Default)]
pub(super) struct HorizonQp<const NX: usize, const NU: usize> {
    /// Per step: the model's cost terms (the side's derivatives at a kink, the second-order
    /// terms in a Newton pass; `L_uu` without `μ`) and `∂x_{k+1}/∂u_k` of the chosen sides.
    e: Vec<RunningExpansion<NX, NU>>,
    fu: Vec<SMatrix<f64, NX, NU>>,
    /// The bounds on `δu_k`.
    lo: Vec<SVector<f64, NU>>,
    hi: Vec<SVector<f64, NU>>,
    /// The iterate and its linear trajectory; a line-search candidate and its trajectory.
    du: Vec<SVector<f64, NU>>,
    dx: Vec<SVector<f64, NX>>,
    du_try: Vec<SVector<f64, NU>>,
    dx_try: Vec<SVector<f64, NX>>,
    /// The QP objective's gradient in `δu_k` at the iterate.
    grad: Vec<SVector<f64, NU>>,
    /// The clamped controls at the iterate, and those that the factors below were made for.
    clamped: Vec<[bool; NU]>,
    factored: Vec<[bool; NU]>,
    /// Per step, from the last sweep with factors: `Q_uu + μI`, `Q_ux`, the embedded
    /// Cholesky factor of `Q_uu + μI` on the free block; and the feed-forward of the last
    /// sweep (the gains are the workspace's `gains`).
    quu: Vec<SMatrix<f64, NU, NU>>,
    qux: Vec<SMatrix<f64, NU, NX>>,
    factor: Vec<SMatrix<f64, NU, NU>>,
    /// `V_xx` after step `k` (of step `k + 1`) in the last sweep with factors there.
    vxx: Vec<SMatrix<f64, NX, NX>>,
    /// Whether the factors of every step belong to `factored` (false until a full sweep).
    factors_valid: bool,
    ff: Vec<SVector<f64, NU>>,
    /// The Newton point: the last sweep's policy played on the linear model.
    point: Vec<SVector<f64, NU>>,
    /// Whether the last QP's active-set iteration settled (else projected Newton ended it).
    pub(super) converged: bool,
    /// Iterations of the last QP (active-set and projected-Newton), and the sweeps with
    /// factors among them.
    pub(super) iterations: usize,
    pub(super) factorizations: usize,
}

impl<const NX: usize, const NU: usize> HorizonQp<NX, NU> {
    pub(super) fn resize(&mut self, n: usize) {
        let (zx, zu) = (SVector::<f64, NX>::zeros(), SVector::<f64, NU>::zeros());
        self.e.resize(n, RunningExpansion::zeros());
        self.fu.resize(n, SMatrix::zeros());
        self.lo.resize(n, zu);
        self.hi.resize(n, zu);
        self.du.resize(n, zu);
        self.dx.resize(n + 1, zx);
        self.du_try.resize(n, zu);
        self.dx_try.resize(n + 1, zx);
        self.grad.resize(n, zu);
        self.clamped.resize(n, [false; NU]);
        self.factored.resize(n, [false; NU]);
        self.quu.resize(n, SMatrix::zeros());
        self.qux.resize(n, SMatrix::zeros());
        self.factor.resize(n, SMatrix::identity());
        self.vxx.resize(n, SMatrix::zeros());
        self.ff.resize(n, zu);
        self.point.resize(n, zu);
    }
}

/// `c` with the clamped components of `du` and zero elsewhere.
#[inline]
fn clamped_part<const NU: usize>(du: &SVector<f64, NU>, clamped: &[bool; NU]) -> SVector<f64, NU> {
    SVector::from_fn(|i, _| if clamped[i] { du[i] } else { 0.0 })
}

#[inline]
fn free_of<const NU: usize>(clamped: &[bool; NU]) -> [bool; NU] {
    std::array::from_fn(|i| !clamped[i])
}

impl<const NX: usize, const NU: usize> Workspace<NX, NU> {
    /// The whole-horizon step (see the module): `k_ff`, `gains`, the step box and the
    /// expected reduction terms `[Σ ∇Jᵀδu, ½ δuᵀHδu]` (the model without `μ`), or the step
    /// where `Q_uu + μI` was not positive definite on a sweep's free block (or not finite).
    /// The steps `k < second_until` get the dynamics' second-order terms.
    pub(super) fn horizon_pass(
        &mut self,
        mu: f64,
        options: &BoxQpOptions,
        second_until: usize,
    ) -> Backward {
        // The active set's first guess: the per-stage QP's (one backward pass, in `k_ff`),
        // where that pass succeeds. It about halves the sweeps of the first iterations.
        // (A Newton pass whose per-stage QP is indefinite takes the Gauss–Newton one's.)
        let guess = matches!(
            self.backward_pass(mu, options, second_until),
            Backward::Done(_)
        ) || (second_until > 0
            && matches!(self.backward_pass(mu, options, 0), Backward::Done(_)));
        self.load_horizon_model(second_until);
        if guess {
            let q = &mut self.hqp;
            for k in 0..q.du.len() {
                let (lo, hi, s) = (q.lo[k], q.hi[k], self.k_ff[k]);
                q.du[k] = SVector::from_fn(|i, _| {
                    if s[i] <= lo[i] {
                        lo[i]
                    } else if s[i] >= hi[i] {
                        hi[i]
                    } else {
                        0.0
                    }
                });
            }
        }
        self.horizon_rollout(false, mu);
        self.hqp.iterations = 0;
        self.hqp.factorizations = 0;
        if let Err(failed) = self.horizon_active_set(mu, guess) {
            return failed;
        }
        // Projected Newton's step descends on the model but need not reach its minimiser
        // within its iterations: then its small predicted reduction is no evidence of
        // convergence (taken as such, solves at 600 steps ended 1e-4 above the optimum).
        self.step_inexact = !self.hqp.converged;
        if self.step_inexact {
            if let Err(failed) = self.horizon_projected_newton(mu, options) {
                return failed;
            }
        }
        self.horizon_result()
    }

    /// The primal–dual active-set iteration (Hintermüller, Ito & Kunisch 2003) from the
    /// QP's start (with `guess`, from the clamped set that the start's `δu` puts on bounds):
    /// clamp every control whose Newton point left the box and every control on
    /// a bound whose multiplier (the gradient) holds it there, release the others, and
    /// solve again, until the clamped set repeats: then the Newton point is feasible and
    /// the multipliers have their signs, the QP's first-order optimality conditions.
    /// Usually a few sweeps, but it may cycle: `converged` is false after
    /// [`ACTIVE_SET_ITERATIONS`] sweeps, and the iterate is then clamped into the box.
    fn horizon_active_set(&mut self, mu: f64, guess: bool) -> Result<(), Backward> {
        self.hqp.converged = false;
        for iter in 0..=ACTIVE_SET_ITERATIONS {
            let changed = if iter == 0 && guess {
                // The guess: the controls that the per-stage step puts on a bound.
                let q = &mut self.hqp;
                for k in 0..q.du.len() {
                    let (lo, hi, s) = (&q.lo[k], &q.hi[k], &self.k_ff[k]);
                    q.clamped[k] =
                        std::array::from_fn(|i| lo[i] == hi[i] || s[i] <= lo[i] || s[i] >= hi[i]);
                }
                true
            } else {
                self.horizon_primal_dual_set(mu)
            };
            if iter > 0 && !changed {
                self.hqp.converged = true;
                return Ok(());
            }
            if iter == ACTIVE_SET_ITERATIONS {
                break;
            }
            self.hqp.iterations += 1;
            self.horizon_sweep(mu, true)?;
            self.horizon_newton_direction();
            std::mem::swap(&mut self.hqp.du, &mut self.hqp.point);
            std::mem::swap(&mut self.hqp.dx, &mut self.hqp.dx_try);
        }
        let q = &mut self.hqp;
        for k in 0..q.du.len() {
            let (lo, hi) = (&q.lo[k], &q.hi[k]);
            q.du[k] = SVector::from_fn(|i, _| q.du[k][i].max(lo[i]).min(hi[i]));
        }
        self.horizon_rollout(false, mu);
        Ok(())
    }

    /// The gradient at the iterate and the primal–dual clamped set: a fixed control, one
    /// outside the box, or one on a bound with the gradient pointing out of the box; the
    /// clamped controls are put on their bounds. Whether the set differs from the last
    /// sweep's.
    fn horizon_primal_dual_set(&mut self, mu: f64) -> bool {
        self.horizon_gradient(mu);
        let q = &mut self.hqp;
        let mut changed = false;
        for k in 0..q.du.len() {
            let (lo, hi, g) = (q.lo[k], q.hi[k], q.grad[k]);
            let u = &mut q.du[k];
            let c: [bool; NU] = std::array::from_fn(|i| {
                if lo[i] == hi[i] || u[i] < lo[i] || (u[i] == lo[i] && g[i] > 0.0) {
                    u[i] = lo[i];
                    true
                } else if u[i] > hi[i] || (u[i] == hi[i] && g[i] < 0.0) {
                    u[i] = hi[i];
                    true
                } else {
                    false
                }
            });
            changed |= c != q.factored[k];
            q.clamped[k] = c;
        }
        changed
    }

    /// Projected Newton (`boxQP.m` over the horizon) from a feasible iterate, for a QP whose
    /// active-set iteration did not settle: a monotone descent that always ends.
    fn horizon_projected_newton(
        &mut self,
        mu: f64,
        options: &BoxQpOptions,
    ) -> Result<(), Backward> {
        let mut value = self.horizon_rollout(false, mu);
        let mut old_value = 0.0;
        let mut have_factors = false;
        let mut moved = true;
        for iter in 0..options.max_iterations {
            if iter > 0 && old_value - value < options.min_rel_improve * old_value.abs() {
                break;
            }
            old_value = value;
            self.hqp.iterations += 1;
            let (all_clamped, changed) = self.horizon_clamp(mu);
            moved = false;
            if all_clamped {
                break;
            }
            self.horizon_sweep(mu, changed || !have_factors)?;
            have_factors = true;
            if self.horizon_free_gradient_norm() < options.min_grad {
                break;
            }
            // The Newton point (the sweep's policy on the linear model) and the step to it.
            let sdotg = self.horizon_newton_direction();
            if sdotg.is_nan() || sdotg >= 0.0 {
                break;
            }
            // Armijo backtracking along the projected path: sufficient decrease against the
            // gradient times the projected step, which projection may shorten.
            let mut step = 1.0;
            let mut line_search_failed = false;
            let candidate = loop {
                let (candidate, gds) = self.horizon_candidate(step, mu);
                if candidate - old_value <= options.armijo * gds {
                    break candidate;
                }
                step *= options.step_dec;
                if step < options.min_step {
                    line_search_failed = true;
                    break candidate;
                }
            };
            std::mem::swap(&mut self.hqp.du, &mut self.hqp.du_try);
            std::mem::swap(&mut self.hqp.dx, &mut self.hqp.dx_try);
            value = candidate;
            moved = true;
            if line_search_failed {
                break;
            }
        }
        // The gains of the final clamped set.
        if moved {
            self.horizon_clamp(mu);
        }
        if !have_factors || self.hqp.clamped != self.hqp.factored {
            self.horizon_sweep(mu, true)?;
        }
        Ok(())
    }

    /// The per-step model and bounds of the QP, and its start `δu = 0`.
    fn load_horizon_model(&mut self, second_until: usize) {
        let n = self.u.len();
        self.step_meets_kink = false;
        for k in 0..n {
            let on_kink = self.any_breakpoint && self.on_kink[k].iter().any(|&o| o);
            let right: [bool; NU] = std::array::from_fn(|i| {
                on_kink
                    && self.on_kink[k][i]
                    && self
                        .kink_slopes(k, i)
                        .is_some_and(|(left, right)| right > left)
            });
            let (lo, hi) = self.side_box(k, &right);
            let (mut e, fu) = if on_kink {
                self.side_expansion(k, &right)
            } else {
                (self.running[k], self.fu[k])
            };
            if k < second_until {
                let t = self.second_terms(k);
                e.lxx = symmetrize(&(e.lxx + t.0));
                e.lux += t.1;
                e.luu = symmetrize(&(e.luu + t.2));
            }
            self.step_lo[k] = lo;
            self.step_hi[k] = hi;
            let q = &mut self.hqp;
            q.e[k] = e;
            q.fu[k] = fu;
            q.lo[k] = lo - self.u[k];
            q.hi[k] = hi - self.u[k];
            q.du[k] = SVector::zeros();
            q.factored[k] = [false; NU];
        }
        self.hqp.factors_valid = false;
    }

    /// The linear trajectory of `δu` (or of the candidate `δu_try`, with `candidate`) into
    /// `dx` (`dx_try`), and the QP objective there (with `½μ|δu|²`).
    fn horizon_rollout(&mut self, candidate: bool, mu: f64) -> f64 {
        let n = self.u.len();
        let q = &mut self.hqp;
        let (du, dx) = if candidate {
            (&q.du_try, &mut q.dx_try)
        } else {
            (&q.du, &mut q.dx)
        };
        dx[0] = SVector::zeros();
        let mut value = 0.0;
        for k in 0..n {
            let (e, x, u) = (&q.e[k], dx[k], du[k]);
            let lux_x = e.lux * x;
            value += e.lx.dot(&x)
                + e.lu.dot(&u)
                + 0.5 * x.dot(&(e.lxx * x))
                + u.dot(&lux_x)
                + 0.5 * u.dot(&(e.luu * u))
                + 0.5 * mu * u.norm_squared();
            dx[k + 1] = self.fx[k] * x + q.fu[k] * u;
        }
        let x = dx[n];
        value + self.terminal.lx.dot(&x) + 0.5 * x.dot(&(self.terminal.lxx * x))
    }

    /// The QP objective's gradient in `δu` at the iterate, by the adjoint sweep along `dx`.
    fn horizon_gradient(&mut self, mu: f64) {
        let n = self.u.len();
        let q = &mut self.hqp;
        let mut p = self.terminal.lx + self.terminal.lxx * q.dx[n];
        for k in (0..n).rev() {
            let (e, x, u) = (&q.e[k], &q.dx[k], &q.du[k]);
            q.grad[k] = e.lu + e.lux * x + e.luu * u + u * mu + q.fu[k].tr_mul(&p);
            p = e.lx + e.lxx * x + e.lux.tr_mul(u) + self.fx[k].tr_mul(&p);
        }
    }

    /// The gradient at the (feasible) iterate and its clamped set: a fixed control, or one
    /// on a bound whose gradient points out of the box. Whether every control is clamped,
    /// and whether the set differs from the factored one.
    fn horizon_clamp(&mut self, mu: f64) -> (bool, bool) {
        self.horizon_gradient(mu);
        let q = &mut self.hqp;
        let (mut all, mut changed) = (true, false);
        for k in 0..q.du.len() {
            let (lo, hi, g, u) = (&q.lo[k], &q.hi[k], &q.grad[k], &q.du[k]);
            let c: [bool; NU] = std::array::from_fn(|i| {
                lo[i] == hi[i] || (u[i] == lo[i] && g[i] > 0.0) || (u[i] == hi[i] && g[i] < 0.0)
            });
            all &= c.iter().all(|&c| c);
            changed |= c != q.factored[k];
            q.clamped[k] = c;
        }
        (all, changed)
    }

    /// The Euclidean norm of the gradient on the free controls.
    fn horizon_free_gradient_norm(&self) -> f64 {
        let q = &self.hqp;
        let mut s = 0.0;
        for (g, c) in q.grad.iter().zip(&q.clamped) {
            for i in (0..NU).filter(|&i| !c[i]) {
                s += g[i] * g[i];
            }
        }
        s.sqrt()
    }

    /// The Riccati sweep of the LQ problem with the clamped controls held at the iterate's
    /// values: the feed-forward `ff` and, with `factor`, the gains, `Q_uu + μI`, `Q_ux` and
    /// the free blocks' factors (for the current clamped set); without, those of the last
    /// sweep with factors (made for the same clamped set) and only the feed-forward terms.
    fn horizon_sweep(&mut self, mu: f64, factor: bool) -> Result<(), Backward> {
        let n = self.u.len();
        let eye = SMatrix::<f64, NU, NU>::identity();
        let q = &mut self.hqp;
        let mut vx = self.terminal.lx;
        let mut vxx = symmetrize(&self.terminal.lxx);
        // The steps after the last one whose clamped set changed keep their factors: their
        // matrices depend only on the clamped sets from them on.
        let from = match (factor, q.factors_valid) {
            (false, _) => None,
            (true, false) => Some(n - 1),
            (true, true) => (0..n).rev().find(|&k| q.clamped[k] != q.factored[k]),
        };
        if let Some(from) = from {
            q.factorizations += 1;
            if from + 1 < n {
                vxx = q.vxx[from];
            }
        }
        for k in (0..n).rev() {
            let (e, fx, fu) = (&q.e[k], &self.fx[k], &q.fu[k]);
            let clamped = q.clamped[k];
            let free = free_of(&clamped);
            let qx = e.lx + fx.tr_mul(&vx);
            let qu = e.lu + fu.tr_mul(&vx);
            if from.is_some_and(|from| k <= from) {
                q.vxx[k] = vxx;
                let fu_vxx = fu.tr_mul(&vxx);
                let qxx = e.lxx + fx.tr_mul(&(vxx * fx));
                q.qux[k] = e.lux + fu_vxx * fx;
                q.quu[k] = symmetrize(&(e.luu + fu_vxx * fu)) + eye * mu;
                let Some(l) = factor_free(&q.quu[k], &free) else {
                    q.factors_valid = false;
                    return Err(if all_finite(&q.quu[k]) {
                        Backward::NotPositiveDefinite(k)
                    } else {
                        Backward::NonFinite(k)
                    });
                };
                q.factor[k] = l;
                q.factored[k] = clamped;
                self.gains[k] = -solve_free(&l, &free, &q.qux[k]);
                let gain = &self.gains[k];
                vxx = symmetrize(
                    &(qxx
                        + gain.tr_mul(&(q.quu[k] * gain))
                        + gain.tr_mul(&q.qux[k])
                        + q.qux[k].tr_mul(gain)),
                );
            }
            let (quu, qux, gain) = (&q.quu[k], &q.qux[k], &self.gains[k]);
            let c = clamped_part(&q.du[k], &clamped);
            let ff = c - solve_free(&q.factor[k], &free, &(qu + quu * c));
            vx = qx + gain.tr_mul(&(quu * ff)) + gain.tr_mul(&qu) + qux.tr_mul(&ff);
            if !(all_finite(&ff) && all_finite(&vx) && all_finite(&vxx) && all_finite(gain)) {
                q.factors_valid = false;
                return Err(Backward::NonFinite(k));
            }
            q.ff[k] = ff;
        }
        if from.is_some() {
            q.factors_valid = true;
        }
        Ok(())
    }

    /// The sweep's policy played on the linear model into `point` (the Newton point),
    /// and `sᵀg` for the step `s = δu_try − δu` (zero on the clamped controls).
    fn horizon_newton_direction(&mut self) -> f64 {
        let n = self.u.len();
        let q = &mut self.hqp;
        q.dx_try[0] = SVector::zeros();
        let mut sdotg = 0.0;
        for k in 0..n {
            let x = q.dx_try[k];
            let u = q.ff[k] + self.gains[k] * x;
            q.point[k] = u;
            q.dx_try[k + 1] = self.fx[k] * x + q.fu[k] * u;
            sdotg += (u - q.du[k]).dot(&q.grad[k]);
        }
        sdotg
    }

    /// The candidate `clamp(δu + step·(p − δu))` into `du_try` (`p` the Newton point),
    /// its trajectory; its objective and the gradient times the step to it.
    fn horizon_candidate(&mut self, step: f64, mu: f64) -> (f64, f64) {
        let q = &mut self.hqp;
        let mut gds = 0.0;
        for k in 0..q.du.len() {
            let (u, p) = (q.du[k], q.point[k]);
            let s = p - u;
            let (lo, hi) = (&q.lo[k], &q.hi[k]);
            q.du_try[k] = SVector::from_fn(|i, _| (u[i] + step * s[i]).max(lo[i]).min(hi[i]));
            gds += (q.du_try[k] - u).dot(&q.grad[k]);
        }
        (self.horizon_rollout(true, mu), gds)
    }

    /// `k_ff`, the expected reduction and `step_meets_kink` from the QP's solution (the
    /// gains are the last sweep's).
    fn horizon_result(&mut self) -> Backward {
        let n = self.u.len();
        let q = &self.hqp;
        let (mut lin, mut quad) = (0.0, 0.0);
        for k in 0..n {
            let (e, x, u) = (&q.e[k], q.dx[k], q.du[k]);
            lin += e.lx.dot(&x) + e.lu.dot(&u);
            quad += 0.5 * x.dot(&(e.lxx * x)) + u.dot(&(e.lux * x)) + 0.5 * u.dot(&(e.luu * u));
            self.k_ff[k] = u - self.gains[k] * x;
            if !all_finite(&self.k_ff[k]) {
                return Backward::NonFinite(k);
            }
        }
        let x = q.dx[n];
        lin += self.terminal.lx.dot(&x);
        quad += 0.5 * x.dot(&(self.terminal.lxx * x));
        if self.any_breakpoint {
            self.step_meets_kink = (0..n).any(|k| self.horizon_meets_kink_at(k));
        }
        if lin.is_finite() && quad.is_finite() {
            Backward::Done([lin, quad])
        } else {
            Backward::NonFinite(0)
        }
    }

    /// Whether the QP's step at step `k` stops a component on an interior breakpoint that
    /// `u_k` is not on.
    fn horizon_meets_kink_at(&self, k: usize) -> bool {
        let q = &self.hqp;
        (0..NU).any(|i| {
            let (u, lo, hi) = (self.u[k][i], self.lo[k][i], self.hi[k][i]);
            match self.breakpoints[k][i] {
                Some(b) if lo < b && b < hi && u != b => {
                    if u < b {
                        self.step_hi[k][i] == b && q.du[k][i] == q.hi[k][i]
                    } else {
                        self.step_lo[k][i] == b && q.du[k][i] == q.lo[k][i]
                    }
                }
                _ => false,
            }
        })
    }
}
