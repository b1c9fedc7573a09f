//! The bound-constrained step over the whole horizon (`solver.ilqr.step_qp = "horizon"`):
//! a toy on which the per-stage step is cut short and the whole-horizon one is not, the
//! first-order optimality of its QP solution against a dense reference, and the per-pass
//! fallback of `second_order = "newton"` (a part of `solver_path.rs`).

use nalgebra::{DMatrix, DVector, Matrix2, Vector2};
use regen_core::ilqr::StepQp;

use super::second_order::{Curved, curved, run_second};
use super::*;

fn horizon() -> IlqrOptions {
    IlqrOptions {
        step_qp: StepQp::Horizon,
        ..opts()
    }
}

fn stage() -> IlqrOptions {
    IlqrOptions {
        step_qp: StepQp::Stage,
        ..opts()
    }
}

/// `x⁺ = x + u`, `l_k = ½ r u² + ½ a_k (x − c)²` (a state cost at step 1 only), terminal
/// `½ b x²`, bounds `[lo, hi]`: reach `c` at step 1 and come back by step 2.
struct Track {
    r: f64,
    a: f64,
    c: f64,
    b: f64,
    lo: f64,
    hi: f64,
}

impl Problem<1, 1> for Track {
    fn horizon(&self) -> usize {
        2
    }
    fn step(&self, _k: usize, x: &V, u: &V) -> V {
        x + u
    }
    fn step_linearized(&self, k: usize, x: &V, u: &V) -> (V, M, V) {
        (self.step(k, x, u), m(1.0), V::new(1.0))
    }
    fn running_cost(&self, k: usize, x: &V, u: &V) -> f64 {
        let a = if k == 1 { self.a } else { 0.0 };
        0.5 * self.r * u[0] * u[0] + 0.5 * a * (x[0] - self.c).powi(2)
    }
    fn running_expansion(&self, k: usize, x: &V, u: &V) -> RunningExpansion<1, 1> {
        let a = if k == 1 { self.a } else { 0.0 };
        RunningExpansion {
            l: self.running_cost(k, x, u),
            lx: V::new(a * (x[0] - self.c)),
            lu: V::new(self.r * u[0]),
            lxx: m(a),
            luu: m(self.r),
            lux: M::zeros(),
        }
    }
    fn terminal_cost(&self, x: &V) -> f64 {
        0.5 * self.b * x[0] * x[0]
    }
    fn terminal_expansion(&self, x: &V) -> TerminalExpansion<1> {
        TerminalExpansion {
            l: self.terminal_cost(x),
            lx: V::new(self.b * x[0]),
            lxx: m(self.b),
        }
    }
    fn control_bounds(&self, _k: usize) -> (V, V) {
        (V::new(self.lo), V::new(self.hi))
    }
}

fn steps_of(p: &dyn Problem<1, 1>, n: usize, o: &IlqrOptions) -> (Solution<1, 1>, Vec<f64>) {
    let mut steps = Vec::new();
    let s = solve_observed(
        p,
        &V::zeros(),
        &vec![V::zeros(); n],
        o,
        &mut Workspace::new(n),
        &mut |i| {
            steps.push(i.step);
            true
        },
    )
    .unwrap();
    (s, steps)
}

#[test]
fn a_step_the_per_stage_qp_cuts_short_is_one_full_step_over_the_horizon() {
    // The per-stage QP leaves u_1 free with the gain K_1 ≈ −1 (come back); the step u_0 ≈
    // 0.98 then asks u_1 ≈ −0.98, below its bound −0.5, which the forward pass clamps: the
    // full step raises the cost (0.5 → ~11.5) and the line search cuts it short. On the
    // whole horizon the bound holds u_1 in the model itself: a linear-quadratic problem
    // is solved by one full step, and the next pass predicts nothing more.
    let p = Track {
        r: 0.01,
        a: 1.0,
        c: 1.0,
        b: 100.0,
        lo: -0.5,
        hi: 2.0,
    };
    let (h, h_steps) = steps_of(&p, 2, &horizon());
    assert_eq!(h_steps, [1.0], "{h:?}");
    pin("horizon", &h, (Status::Converged, 1, 2, 0.0));
    assert_eq!(h.u[1][0], -0.5, "the bound holds u_1: {h:?}");
    let (s, s_steps) = steps_of(&p, 2, &stage());
    assert!(
        s_steps[0] < 1.0,
        "the per-stage step is cut short: {s_steps:?}"
    );
    pin("stage", &s, (Status::Converged, 3, 4, 0.0));
    // Both end at the constrained optimum.
    assert!(
        (s.cost - h.cost).abs() <= 1e-9 * h.cost,
        "{} vs {}",
        s.cost,
        h.cost
    );
}

/// `x⁺ = A x + B u`, `l = ½xᵀQx + ½uᵀRu + uᵀSx + qᵀx`, terminal `½(x − t)ᵀW(x − t)`,
/// bounds that differ per step: a linear-quadratic problem, so its cost is its own
/// quadratic model and one step of the solver is the whole-horizon QP's solution.
struct Lq2 {
    n: usize,
}

const A2: [f64; 4] = [1.0, 0.1, -0.05, 0.98];
const B2: [f64; 4] = [0.0, 0.1, 0.08, 0.02];

impl Lq2 {
    fn a() -> Matrix2<f64> {
        Matrix2::from_row_slice(&A2)
    }
    fn b() -> Matrix2<f64> {
        Matrix2::from_row_slice(&B2)
    }
    fn q() -> Matrix2<f64> {
        Matrix2::new(0.3, 0.05, 0.05, 0.1)
    }
    fn r() -> Matrix2<f64> {
        Matrix2::new(0.2, 0.05, 0.05, 0.3)
    }
    fn s() -> Matrix2<f64> {
        Matrix2::new(0.01, -0.02, 0.0, 0.015)
    }
    fn w() -> Matrix2<f64> {
        Matrix2::new(6.0, 0.5, 0.5, 3.0)
    }
    fn t() -> Vector2<f64> {
        Vector2::new(2.0, -1.0)
    }
}

impl Problem<2, 2> for Lq2 {
    fn horizon(&self) -> usize {
        self.n
    }
    fn step(&self, _k: usize, x: &Vector2<f64>, u: &Vector2<f64>) -> Vector2<f64> {
        Self::a() * x + Self::b() * u
    }
    fn step_linearized(
        &self,
        k: usize,
        x: &Vector2<f64>,
        u: &Vector2<f64>,
    ) -> (Vector2<f64>, Matrix2<f64>, Matrix2<f64>) {
        (self.step(k, x, u), Self::a(), Self::b())
    }
    fn running_cost(&self, _k: usize, x: &Vector2<f64>, u: &Vector2<f64>) -> f64 {
        let q = Vector2::new(-0.2, 0.1);
        0.5 * x.dot(&(Self::q() * x))
            + 0.5 * u.dot(&(Self::r() * u))
            + u.dot(&(Self::s() * x))
            + q.dot(x)
    }
    fn running_expansion(
        &self,
        k: usize,
        x: &Vector2<f64>,
        u: &Vector2<f64>,
    ) -> RunningExpansion<2, 2> {
        let q = Vector2::new(-0.2, 0.1);
        RunningExpansion {
            l: self.running_cost(k, x, u),
            lx: Self::q() * x + Self::s().tr_mul(u) + q,
            lu: Self::r() * u + Self::s() * x,
            lxx: Self::q(),
            luu: Self::r(),
            lux: Self::s(),
        }
    }
    fn terminal_cost(&self, x: &Vector2<f64>) -> f64 {
        let d = x - Self::t();
        0.5 * d.dot(&(Self::w() * d))
    }
    fn terminal_expansion(&self, x: &Vector2<f64>) -> TerminalExpansion<2> {
        TerminalExpansion {
            l: self.terminal_cost(x),
            lx: Self::w() * (x - Self::t()),
            lxx: Self::w(),
        }
    }
    fn control_bounds(&self, k: usize) -> (Vector2<f64>, Vector2<f64>) {
        let h = 1.0 + 0.25 * (k % 3) as f64;
        (
            Vector2::new(-h, -0.5),
            Vector2::new(h, 0.8 + 0.1 * k as f64),
        )
    }
}

/// `min ½ zᵀHz + gᵀz` over `lo ≤ z ≤ hi`, densely, by projected gradient steps of
/// `1/‖H‖_F` until they stop moving: slow and simple, a reference for the fast method.
fn dense_box_qp(
    h: &DMatrix<f64>,
    g: &DVector<f64>,
    lo: &DVector<f64>,
    hi: &DVector<f64>,
) -> DVector<f64> {
    let step = 1.0 / h.norm();
    let mut z = DVector::zeros(g.len());
    for _ in 0..2_000_000 {
        let next = (&z - (h * &z + g) * step).zip_zip_map(lo, hi, |v, l, u| v.max(l).min(u));
        if (&next - &z).amax() < 1e-15 {
            return next;
        }
        z = next;
    }
    panic!("the dense reference did not converge");
}

#[test]
fn the_whole_horizon_step_meets_first_order_optimality_against_a_dense_reference() {
    let p = Lq2 { n: 8 };
    let (n, nz) = (p.n, 2 * p.n);
    let x0 = Vector2::new(0.3, -0.2);
    // (From u0 = (0.1, 0.2) the per-stage step happens to solve the same QP.)
    let u0 = vec![Vector2::new(0.9, 0.7); n];
    let one = IlqrOptions {
        max_iterations: 1,
        ..horizon()
    };
    let s = solve_allocating(&p, &x0, &u0, &one).unwrap();
    assert_eq!((s.iterations, s.cost_history.len()), (1, 2), "{s:?}");
    // The dense QP in z = δu: g the gradient at u0, H by differences of the gradient (exact
    // for a quadratic cost up to round-off).
    let flat = |u: &[Vector2<f64>]| DVector::from_iterator(nz, u.iter().flat_map(|v| [v[0], v[1]]));
    let grad_at = |u: &[Vector2<f64>]| flat(&cost_gradient(&p, &x0, u).unwrap().1);
    let g = grad_at(&u0);
    let mut h = DMatrix::zeros(nz, nz);
    for j in 0..nz {
        let mut u = u0.clone();
        u[j / 2][j % 2] += 1.0;
        h.set_column(j, &(grad_at(&u) - &g));
    }
    let h = (&h + h.transpose()) * 0.5;
    let lo = DVector::from_iterator(
        nz,
        (0..n).flat_map(|k| {
            let (l, _) = p.control_bounds(k);
            [l[0] - u0[k][0], l[1] - u0[k][1]]
        }),
    );
    let hi = DVector::from_iterator(
        nz,
        (0..n).flat_map(|k| {
            let (_, u) = p.control_bounds(k);
            [u[0] - u0[k][0], u[1] - u0[k][1]]
        }),
    );
    let z = &flat(&s.u) - &flat(&u0);
    // First-order optimality with bound multipliers: the gradient at the solution vanishes
    // on the free controls and points out of the box on the clamped ones.
    let grad = &h * &z + &g;
    let (mut free, mut clamped) = (0, 0);
    for i in 0..nz {
        if z[i] == lo[i] {
            clamped += 1;
            assert!(
                grad[i] >= -1e-10,
                "component {i} at its lower bound: gradient {}",
                grad[i]
            );
        } else if z[i] == hi[i] {
            clamped += 1;
            assert!(
                grad[i] <= 1e-10,
                "component {i} at its upper bound: gradient {}",
                grad[i]
            );
        } else {
            free += 1;
            assert!(z[i] > lo[i] && z[i] < hi[i]);
            assert!(
                grad[i].abs() <= 1e-10,
                "free component {i}: gradient {}",
                grad[i]
            );
        }
    }
    assert_eq!((free, clamped), (8, 8), "a QP with both");
    let reference = dense_box_qp(&h, &g, &lo, &hi);
    assert!((&z - &reference).amax() <= 1e-9, "{z} vs {reference}");
    // The per-stage step is not this QP's solution here (so the check above can fail).
    let staged = solve_allocating(
        &p,
        &x0,
        &u0,
        &IlqrOptions {
            step_qp: StepQp::Stage,
            ..one
        },
    )
    .unwrap();
    let d = (&flat(&staged.u) - &flat(&u0) - &reference).amax();
    assert!(d > 0.1, "{d}");
}

#[test]
fn a_reused_workspace_repeats_the_whole_horizon_solve_bit_for_bit() {
    let p = Lq2 { n: 8 };
    let x0 = Vector2::new(0.3, -0.2);
    let u0 = vec![Vector2::new(0.1, 0.2); 8];
    let mut ws = Workspace::new(8);
    let first = regen_core::ilqr::solve(&p, &x0, &u0, &horizon(), &mut ws).unwrap();
    // Another start in between leaves other active sets in the buffers.
    let other = vec![Vector2::new(-0.9, 0.7); 8];
    regen_core::ilqr::solve(&p, &x0, &other, &horizon(), &mut ws).unwrap();
    let again = regen_core::ilqr::solve(&p, &x0, &u0, &horizon(), &mut ws).unwrap();
    assert_eq!(first, again);
    assert_eq!(first, solve_allocating(&p, &x0, &u0, &horizon()).unwrap());
}

#[test]
fn newton_passes_fall_back_to_gauss_newton_one_pass_at_a_time() {
    // c = 0.05 with the target above: the exact terms leave the reduced Hessian indefinite
    // at the start (`Always` then keeps them at step 0 only, for good). `Newton` makes the
    // failing pass Gauss–Newton and tries again in the next, so its passes are Newton on
    // every step (n) or on none (0), and the exact ones come back as the model turns convex.
    let p = Curved {
        c: 0.05,
        r: 1.0,
        w: 4.0,
        t: 3.0,
        ..curved()
    };
    for step_qp in [StepQp::Stage, StepQp::Horizon] {
        let newton = IlqrOptions {
            second_order: SecondOrder::Newton,
            step_qp,
            ..opts()
        };
        let (s, steps) = run_second(&p, &newton);
        // The first pass falls back, the next two are Newton on all four steps.
        assert_eq!(steps, [(1.0, 0), (1.0, 4), (1.0, 4)], "{step_qp:?}");
        pin("newton", &s, (Status::Converged, 3, 4, 0.0));
        let (off, _) = run_second(&p, &IlqrOptions { step_qp, ..opts() });
        assert!((s.cost - off.cost).abs() <= 1e-9 * off.cost, "{step_qp:?}");
        assert!(
            s.iterations <= off.iterations,
            "{step_qp:?}: {} vs {}",
            s.iterations,
            off.iterations
        );
    }
}
