//! The solver's second-order terms (`solver.ilqr.second_order`): a curved scalar toy on
//! which the Newton step, the shortened passes, the tail's start and the kink rule each
//! decide the path (a part of `solver_path.rs`, which holds the toys they share).

use super::*;

/// `x⁺ = x + u + c·x² + e·u² + g·x·u` (a declared second-order output, `∂²x⁺/∂x² = 2c`,
/// `∂²x⁺/∂u² = 2e`, `∂²x⁺/∂u∂x = g`), `l = ½ r u² + s·|u − b|` (an optional kink, declared),
/// terminal `½ w (x − t)²`, bounds `[lo, hi]`.
#[derive(Clone)]
pub(super) struct Curved {
    pub(super) n: usize,
    pub(super) c: f64,
    pub(super) r: f64,
    pub(super) w: f64,
    pub(super) t: f64,
    pub(super) lo: f64,
    pub(super) hi: f64,
    /// Declare the output and give its Hessian (else the solver cannot add the terms).
    pub(super) declare: bool,
    pub(super) e: f64,
    pub(super) g: f64,
    pub(super) kink: Option<(f64, f64)>,
}

impl Curved {
    fn slope(&self, u: f64, right: bool) -> f64 {
        let mut d = self.r * u;
        if let Some((b, s)) = self.kink {
            d += if u > b || (u == b && right) { s } else { -s };
        }
        d
    }
}

impl Problem<1, 1> for Curved {
    fn horizon(&self) -> usize {
        self.n
    }
    fn step(&self, _k: usize, x: &V, u: &V) -> V {
        let (x, u) = (x[0], u[0]);
        V::new(x + u + self.c * x * x + self.e * u * u + self.g * x * u)
    }
    fn step_linearized(&self, k: usize, x: &V, u: &V) -> (V, M, V) {
        let (x0, u0) = (x[0], u[0]);
        (
            self.step(k, x, u),
            m(1.0 + 2.0 * self.c * x0 + self.g * u0),
            V::new(1.0 + 2.0 * self.e * u0 + self.g * x0),
        )
    }
    fn second_order_outputs(&self) -> [bool; 1] {
        [self.declare]
    }
    fn step_linearized_second(
        &self,
        k: usize,
        x: &V,
        u: &V,
        hessians: &mut [StepHessian<1, 1>],
    ) -> (V, M, V) {
        for h in hessians.iter_mut() {
            h.xx = m(2.0 * self.c);
            h.ux = m(self.g);
            h.uu = m(2.0 * self.e);
        }
        self.step_linearized(k, x, u)
    }
    fn running_cost(&self, _k: usize, _x: &V, u: &V) -> f64 {
        let kink = self.kink.map_or(0.0, |(b, s)| s * (u[0] - b).abs());
        0.5 * self.r * u[0] * u[0] + kink
    }
    fn running_expansion(&self, k: usize, x: &V, u: &V) -> RunningExpansion<1, 1> {
        self.running_expansion_side(k, x, u, [false])
    }
    fn running_expansion_side(
        &self,
        k: usize,
        x: &V,
        u: &V,
        right: [bool; 1],
    ) -> RunningExpansion<1, 1> {
        RunningExpansion {
            l: self.running_cost(k, x, u),
            lx: V::zeros(),
            lu: V::new(self.slope(u[0], right[0])),
            lxx: M::zeros(),
            luu: m(self.r),
            lux: M::zeros(),
        }
    }
    fn control_breakpoints(&self, _k: usize) -> [Option<f64>; 1] {
        [self.kink.map(|(b, _)| b)]
    }
    fn terminal_cost(&self, x: &V) -> f64 {
        0.5 * self.w * (x[0] - self.t).powi(2)
    }
    fn terminal_expansion(&self, x: &V) -> TerminalExpansion<1> {
        TerminalExpansion {
            l: self.terminal_cost(x),
            lx: V::new(self.w * (x[0] - self.t)),
            lxx: m(self.w),
        }
    }
    fn control_bounds(&self, _k: usize) -> (V, V) {
        (V::new(self.lo), V::new(self.hi))
    }
}

pub(super) fn curved() -> Curved {
    Curved {
        n: 4,
        c: -0.2,
        r: 0.1,
        w: 10.0,
        t: 2.0,
        lo: -10.0,
        hi: 10.0,
        declare: true,
        e: 0.0,
        g: 0.0,
        kink: None,
    }
}

/// The solve of `p` from u = 0 and, per iteration, its step and second-order steps.
pub(super) fn run_second(p: &Curved, o: &IlqrOptions) -> (Solution<1, 1>, Vec<(f64, usize)>) {
    let mut steps = Vec::new();
    let s = solve_observed(
        p,
        &V::zeros(),
        &vec![V::zeros(); p.n],
        o,
        &mut Workspace::new(p.n),
        &mut |i| {
            steps.push((i.step, i.second_order_steps));
            true
        },
    )
    .unwrap();
    (s, steps)
}

#[test]
fn second_order_terms_make_the_tail_quadratic() {
    // x⁺ = x + u − 0.2x²: the Gauss–Newton model drops V_x·f_xx = −0.4·V_x, about half
    // the curvature here, and converges linearly in 31 full steps; with the terms from the
    // start the steps are Newton's (7), from the tail on the last pass is one (16).
    let p = curved();
    let with = |second_order| IlqrOptions {
        second_order,
        ..opts()
    };
    let (off, s_off) = run_second(&p, &with(SecondOrder::Off));
    pin("off", &off, (Status::Converged, 31, 32, 0.0));
    assert!(s_off.iter().all(|&(a, m)| a == 1.0 && m == 0), "{s_off:?}");
    let (tail, s_tail) = run_second(&p, &with(SecondOrder::Tail));
    pin("tail", &tail, (Status::Converged, 16, 17, 0.0));
    // Until the tail the path is Off's, bit for bit.
    assert_eq!(tail.cost_history[..16], off.cost_history[..16]);
    assert!(s_tail[..15].iter().all(|&(_, m)| m == 0), "{s_tail:?}");
    assert_eq!(s_tail[15], (1.0, 4));
    let (always, s_always) = run_second(&p, &with(SecondOrder::Always));
    pin("always", &always, (Status::Converged, 7, 8, 0.0));
    assert!(
        s_always.iter().all(|&(a, m)| a == 1.0 && m == 4),
        "{s_always:?}"
    );
    // The same optimum: that of a tight Gauss–Newton solve, which Off stops 1.0e-9 above
    // (its linear tail's last decrease fell below tol_cost_rel), the second-order solves
    // closer (their model's predicted reduction fell below it: the rest of the gap).
    let (tight, _) = run_second(
        &p,
        &IlqrOptions {
            tol_cost_rel: 0.0,
            tol_grad: 1e-13,
            ..with(SecondOrder::Off)
        },
    );
    assert!((off.cost - tight.cost) / tight.cost > 1e-9);
    for s in [&tail, &always] {
        let gap = (s.cost - tight.cost) / tight.cost;
        assert!(
            (0.0..3e-10).contains(&gap),
            "{} vs {}: {gap:e}",
            s.cost,
            tight.cost
        );
    }
    // Always's tail is quadratic: from 1e-2 on, each gap to the optimum (relative) is
    // below 1e3·(the last)², down to 1e-12; Off's tail is linear, each gap about half the
    // last.
    let gaps = |s: &Solution<1, 1>| -> Vec<f64> {
        s.cost_history
            .iter()
            .map(|c| (c - tight.cost) / tight.cost)
            .collect()
    };
    let g = gaps(&always);
    assert!(g[4] < 2e-2 && g[7] < 1e-11, "{g:?}");
    for k in 4..7 {
        assert!(g[k + 1] <= 1e3 * g[k] * g[k], "{g:?}");
    }
    let g = gaps(&off);
    for k in 20..30 {
        assert!((0.3..0.7).contains(&(g[k + 1] / g[k])), "{g:?}");
    }
    // Undeclared, the terms cannot be added: Always is Off, bit for bit.
    let plain = Curved {
        declare: false,
        ..curved()
    };
    let (undeclared, s_u) = run_second(&plain, &with(SecondOrder::Always));
    assert_eq!(undeclared, off);
    assert_eq!(s_u, s_off);
}

#[test]
fn second_order_options_are_validated() {
    let bad = IlqrOptions {
        second_order_below: -1.0,
        ..opts()
    };
    assert!(bad.validate().is_err());
    let nan = IlqrOptions {
        second_order_below: f64::NAN,
        ..opts()
    };
    assert!(nan.validate().is_err());
    assert!(
        IlqrOptions {
            second_order_below: 0.0,
            ..opts()
        }
        .validate()
        .is_ok()
    );
    assert_eq!(opts().second_order, SecondOrder::Off);
    assert_eq!(opts().second_order_below, 1e-5);
}

/// The controls' step of a pass's policy `δu_k = k_k + K_k δx_k` along the linearised
/// dynamics from `δx_0 = 0`.
fn policy_step(p: &Curved, s: &Solution<1, 1>) -> Vec<f64> {
    let mut dx = 0.0;
    let mut du = Vec::new();
    for k in 0..p.n {
        let (_, fx, fu) = p.step_linearized(k, &s.x[k], &s.u[k]);
        let d = s.k_ff[k][0] + s.gains[k][(0, 0)] * dx;
        du.push(d);
        dx = fx[(0, 0)] * dx + fu[0] * d;
    }
    du
}

#[test]
fn a_second_order_pass_takes_the_newton_step() {
    // Unconstrained, a pass with the dynamics' second-order terms solves the Newton system
    // of J(u) itself: its policy's step is −H⁻¹∇J with H the exact Hessian (here central
    // differences of the exact gradient). The Gauss–Newton pass's is not.
    let p = Curved { n: 3, ..curved() };
    let u0 = vec![V::new(0.3), V::new(-0.2), V::new(0.5)];
    let first_pass = |second_order| {
        let o = IlqrOptions {
            max_iterations: 0,
            second_order,
            ..opts()
        };
        solve_allocating(&p, &V::zeros(), &u0, &o).unwrap()
    };
    let (_, g) = cost_gradient(&p, &V::zeros(), &u0).unwrap();
    let n = p.n;
    let mut h = nalgebra::DMatrix::<f64>::zeros(n, n);
    let d = 1e-6;
    for j in 0..n {
        let (mut up, mut um) = (u0.clone(), u0.clone());
        up[j][0] += d;
        um[j][0] -= d;
        let (gp, gm) = (
            cost_gradient(&p, &V::zeros(), &up).unwrap().1,
            cost_gradient(&p, &V::zeros(), &um).unwrap().1,
        );
        for i in 0..n {
            h[(i, j)] = (gp[i][0] - gm[i][0]) / (2.0 * d);
        }
    }
    let gv = nalgebra::DVector::from_iterator(n, g.iter().map(|g| g[0]));
    let newton = -h.lu().solve(&gv).unwrap();
    let ddp = policy_step(&p, &first_pass(SecondOrder::Always));
    let gn = policy_step(&p, &first_pass(SecondOrder::Off));
    for i in 0..n {
        assert!(
            (ddp[i] - newton[i]).abs() < 1e-7 * newton.amax(),
            "{ddp:?} vs {newton:?}"
        );
    }
    let off: f64 = (0..n)
        .map(|i| (gn[i] - newton[i]).abs())
        .fold(0.0, f64::max);
    assert!(off > 0.05 * newton.amax(), "{gn:?} vs {newton:?}");
}

#[test]
fn an_indefinite_second_order_pass_shortens_its_terms() {
    // With c > 0 and the target above (λ < 0), λ·f_xx = 2cλ makes the reduced Hessian
    // indefinite at the start. The first pass meets a Quu that is not positive definite at
    // a late step; its terms are kept at the steps before it only, for the rest of the
    // solve, and μ is not raised for it.
    let always = IlqrOptions {
        second_order: SecondOrder::Always,
        ..opts()
    };
    let off = IlqrOptions {
        second_order: SecondOrder::Off,
        ..opts()
    };
    // c = 0.2: it fails at the first step, so every pass is Gauss–Newton: Off's path.
    let p = Curved {
        c: 0.2,
        r: 1.0,
        w: 4.0,
        t: 3.0,
        ..curved()
    };
    let (a, steps) = run_second(&p, &always);
    let (o, _) = run_second(&p, &off);
    assert_eq!(a, o);
    pin("shortened to none", &a, (Status::Converged, 6, 7, 0.0));
    assert!(steps.iter().all(|&(_, m)| m == 0), "{steps:?}");
    // c = 0.05: it fails at step 1; step 0 keeps its terms in every pass (they enter only
    // Qxx at step 0, which no control sees, so the path is still Off's).
    let p = Curved { c: 0.05, ..p };
    let (a, steps) = run_second(&p, &always);
    let (o, _) = run_second(&p, &off);
    pin("shortened to one", &a, (Status::Converged, 4, 5, 0.0));
    assert!(steps.iter().all(|&(a, m)| a == 1.0 && m == 1), "{steps:?}");
    assert_eq!(a.cost_history, o.cost_history);
    // Six steps, c = 0.1: it fails at step 2; steps 0 and 1 keep theirs, and the path
    // differs (here it is longer than Off's).
    let p = Curved {
        n: 6,
        c: 0.1,
        r: 0.5,
        w: 2.0,
        t: 1.0,
        ..curved()
    };
    let (a, steps) = run_second(&p, &always);
    let (o, _) = run_second(&p, &off);
    pin("shortened to two", &a, (Status::Converged, 6, 7, 0.0));
    pin("off, six steps", &o, (Status::Converged, 4, 5, 0.0));
    assert!(steps.iter().all(|&(a, m)| a == 1.0 && m == 2), "{steps:?}");
    assert!((a.cost - o.cost).abs() <= 1e-9 * o.cost);
}

#[test]
fn the_tail_starts_after_an_unregularised_full_step_that_gained_little() {
    let p = curved();
    let tail = |o: IlqrOptions| {
        run_second(
            &p,
            &IlqrOptions {
                second_order: SecondOrder::Tail,
                ..o
            },
        )
    };
    let first_second = |steps: &[(f64, usize)]| steps.iter().position(|&(_, m)| m > 0);
    // No decrease is ≤ 0: never.
    let (s, steps) = tail(IlqrOptions {
        second_order_below: 0.0,
        ..opts()
    });
    pin("below 0", &s, (Status::Converged, 31, 32, 0.0));
    assert_eq!(first_second(&steps), None);
    // Every decrease is below 1 (relative): from the second pass on.
    let (s, steps) = tail(IlqrOptions {
        second_order_below: 1.0,
        ..opts()
    });
    pin("below 1", &s, (Status::Converged, 5, 6, 0.0));
    assert_eq!(first_second(&steps), Some(1));
    assert!(steps[1..].iter().all(|&(_, m)| m == 4), "{steps:?}");
    // Regularised steps do not count: from μ_init = 1 it waits for a step made with
    // μ ≤ μ_min (the ninth), so the tenth pass is the first second-order one.
    let (s, steps) = tail(IlqrOptions {
        second_order_below: 1.0,
        mu_init: 1.0,
        ..opts()
    });
    pin("below 1, μ 1", &s, (Status::Converged, 10, 11, 0.0));
    assert_eq!(first_second(&steps), Some(9));
}

#[test]
fn a_step_cut_short_ends_the_tail_until_the_next_full_step() {
    // x⁺ = x + u − 0.2x² toward a far target (t = 4, r = 0.01): the third and fourth
    // steps are halved by the line search; after each the next pass is Gauss–Newton, and
    // after the next full step (the fifth) second-order again.
    let p = Curved {
        r: 0.01,
        w: 1.0,
        t: 4.0,
        ..curved()
    };
    let (s, steps) = run_second(
        &p,
        &IlqrOptions {
            second_order: SecondOrder::Tail,
            second_order_below: 1.0,
            ..opts()
        },
    );
    pin("cut short", &s, (Status::Converged, 8, 9, 0.0));
    let half = opts().line_search_steps[1];
    assert_eq!(
        steps,
        vec![
            (1.0, 0),
            (1.0, 4),
            (half, 4),
            (half, 0),
            (1.0, 0),
            (1.0, 4),
            (1.0, 4),
            (1.0, 4)
        ]
    );
}

#[test]
fn second_order_terms_leave_out_a_control_on_its_kink() {
    // x⁺ = x + u − 0.1x² + 0.2u² − 0.3xu with a convex kink 0.5|u − 0.5| in the cost: the
    // optimum holds two of the three controls on the kink. There the one-sided models
    // differ and the second-order terms of that control (f_uu, f_ux) are left out, the
    // state's (f_xx) kept.
    let p = Curved {
        n: 3,
        c: -0.1,
        r: 1.0,
        w: 4.0,
        t: 2.0,
        lo: -2.0,
        hi: 2.0,
        e: 0.2,
        g: -0.3,
        kink: Some((0.5, 0.5)),
        ..curved()
    };
    let with = |second_order| IlqrOptions {
        second_order,
        ..opts()
    };
    let (a, steps) = run_second(&p, &with(SecondOrder::Always));
    let (o, _) = run_second(&p, &with(SecondOrder::Off));
    pin("kink, always", &a, (Status::Converged, 4, 5, 0.0));
    pin("kink, off", &o, (Status::Converged, 6, 7, 0.0));
    assert!(steps.iter().all(|&(a, m)| a == 1.0 && m == 3), "{steps:?}");
    assert_eq!(a.u.iter().filter(|u| u[0] == 0.5).count(), 2, "{:?}", a.u);
    assert_eq!(o.u.iter().filter(|u| u[0] == 0.5).count(), 2, "{:?}", o.u);
    assert!(
        (a.cost - o.cost).abs() <= 1e-10 * o.cost,
        "{} vs {}",
        a.cost,
        o.cost
    );
    assert!(
        a.projected_gradient_norm < 1e-5,
        "{}",
        a.projected_gradient_norm
    );
}

#[test]
fn a_problem_without_second_order_outputs_stays_gauss_newton() {
    // Toy keeps the trait's defaults: no outputs, and step_linearized_second is
    // step_linearized with the Hessians left alone.
    let p = well();
    assert_eq!(p.second_order_outputs(), [false]);
    let mut h = [StepHessian {
        xx: m(7.0),
        ux: m(8.0),
        uu: m(9.0),
    }];
    let (x, u) = (V::new(0.3), V::new(-0.4));
    assert_eq!(
        p.step_linearized_second(0, &x, &u, &mut h),
        p.step_linearized(0, &x, &u)
    );
    assert_eq!((h[0].xx, h[0].ux, h[0].uu), (m(7.0), m(8.0), m(9.0)));
    for second_order in [SecondOrder::Tail, SecondOrder::Always] {
        let o = IlqrOptions {
            second_order,
            ..opts()
        };
        assert_eq!(run(&p, 0.05, &o), run(&p, 0.05, &opts()));
    }
}

/// A problem that counts its linearisations: with and without Hessians.
struct Counted<P> {
    inner: P,
    first: std::sync::atomic::AtomicUsize,
    second: std::sync::atomic::AtomicUsize,
}

impl<P> Counted<P> {
    fn new(inner: P) -> Self {
        Self {
            inner,
            first: 0.into(),
            second: 0.into(),
        }
    }
    /// `(step_linearized calls, step_linearized_second calls)` so far.
    fn counts(&self) -> (usize, usize) {
        use std::sync::atomic::Ordering::Relaxed;
        (self.first.load(Relaxed), self.second.load(Relaxed))
    }
}

impl<P: Problem<1, 1>> Problem<1, 1> for Counted<P> {
    fn horizon(&self) -> usize {
        self.inner.horizon()
    }
    fn step(&self, k: usize, x: &V, u: &V) -> V {
        self.inner.step(k, x, u)
    }
    fn step_linearized(&self, k: usize, x: &V, u: &V) -> (V, M, V) {
        self.first
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.inner.step_linearized(k, x, u)
    }
    fn second_order_outputs(&self) -> [bool; 1] {
        self.inner.second_order_outputs()
    }
    fn step_linearized_second(
        &self,
        k: usize,
        x: &V,
        u: &V,
        hessians: &mut [StepHessian<1, 1>],
    ) -> (V, M, V) {
        self.second
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.inner.step_linearized_second(k, x, u, hessians)
    }
    fn running_cost(&self, k: usize, x: &V, u: &V) -> f64 {
        self.inner.running_cost(k, x, u)
    }
    fn running_expansion(&self, k: usize, x: &V, u: &V) -> RunningExpansion<1, 1> {
        self.inner.running_expansion(k, x, u)
    }
    fn running_expansion_side(
        &self,
        k: usize,
        x: &V,
        u: &V,
        right: [bool; 1],
    ) -> RunningExpansion<1, 1> {
        self.inner.running_expansion_side(k, x, u, right)
    }
    fn terminal_cost(&self, x: &V) -> f64 {
        self.inner.terminal_cost(x)
    }
    fn terminal_expansion(&self, x: &V) -> TerminalExpansion<1> {
        self.inner.terminal_expansion(x)
    }
    fn control_bounds(&self, k: usize) -> (V, V) {
        self.inner.control_bounds(k)
    }
    fn control_breakpoints(&self, k: usize) -> [Option<f64>; 1] {
        self.inner.control_breakpoints(k)
    }
}

/// The linearisations (first-order, with Hessians) of a solve of `p` from u = 0.
fn linearisations(p: &Curved, o: &IlqrOptions) -> ((usize, usize), Solution<1, 1>) {
    let c = Counted::new(p.clone());
    let s = solve_allocating(&c, &V::zeros(), &vec![V::zeros(); p.n], o).unwrap();
    (c.counts(), s)
}

#[test]
fn hessians_are_computed_only_for_the_passes_and_steps_that_use_them() {
    let p = curved();
    let n = p.n;
    let with = |second_order| IlqrOptions {
        second_order,
        ..opts()
    };
    // Off: one linearised rollout per iteration and one at the start (every step full),
    // never a Hessian.
    let ((first, second), s) = linearisations(&p, &with(SecondOrder::Off));
    assert_eq!(s.iterations, 31);
    assert_eq!((first, second), ((31 + 1) * n, 0));
    // Always: the same rollouts, every one with Hessians.
    let ((first, second), s) = linearisations(&p, &with(SecondOrder::Always));
    assert_eq!(s.iterations, 7);
    assert_eq!((first, second), (0, (7 + 1) * n));
    // Tail: the start and the candidates of iterations 1–15 without. Iteration 15's step
    // gained less than second_order_below although its candidate's predicted reduction had
    // not been below it: its trajectory is linearised again, with Hessians, for the
    // second-order pass 16, whose candidate (predicted below) computes them on the way.
    let ((first, second), s) = linearisations(&p, &with(SecondOrder::Tail));
    assert_eq!(s.iterations, 16);
    assert_eq!((first, second), (16 * n, 2 * n));
    // Shortened to two of six steps: Hessians at steps 0 and 1 only after the first pass.
    let short = Curved {
        n: 6,
        c: 0.1,
        r: 0.5,
        w: 2.0,
        t: 1.0,
        ..curved()
    };
    let ((first, second), s) = linearisations(&short, &with(SecondOrder::Always));
    assert_eq!(s.iterations, 6);
    // The start's rollout: six with Hessians; each of the 6 iterations' candidates: 2 with
    // and 4 without.
    assert_eq!((first, second), (6 * 4, 6 + 6 * 2));
}

/// Two controls: `x⁺ = x + u₁ + u₂ + c·x² + e·u₂²` (declared, `∂²x⁺/∂u₂² = 2e`),
/// `l = ½ r (u₁² + u₂²) + s·|u₁ − b|` (u₁'s kink declared), terminal `½ w (x − t)²`,
/// bounds `[−2, 2]²`.
struct Curved2 {
    n: usize,
    c: f64,
    e: f64,
    r: f64,
    b: f64,
    s: f64,
    w: f64,
    t: f64,
}

impl Problem<1, 2> for Curved2 {
    fn horizon(&self) -> usize {
        self.n
    }
    fn step(&self, _k: usize, x: &V, u: &V2) -> V {
        V::new(x[0] + u[0] + u[1] + self.c * x[0] * x[0] + self.e * u[1] * u[1])
    }
    fn step_linearized(&self, k: usize, x: &V, u: &V2) -> (V, M, SMatrix<f64, 1, 2>) {
        (
            self.step(k, x, u),
            m(1.0 + 2.0 * self.c * x[0]),
            SMatrix::<f64, 1, 2>::new(1.0, 1.0 + 2.0 * self.e * u[1]),
        )
    }
    fn second_order_outputs(&self) -> [bool; 1] {
        [true]
    }
    fn step_linearized_second(
        &self,
        k: usize,
        x: &V,
        u: &V2,
        hessians: &mut [StepHessian<1, 2>],
    ) -> (V, M, SMatrix<f64, 1, 2>) {
        hessians[0] = StepHessian {
            xx: m(2.0 * self.c),
            ux: SMatrix::zeros(),
            uu: SMatrix::<f64, 2, 2>::new(0.0, 0.0, 0.0, 2.0 * self.e),
        };
        self.step_linearized(k, x, u)
    }
    fn running_cost(&self, _k: usize, _x: &V, u: &V2) -> f64 {
        0.5 * self.r * u.norm_squared() + self.s * (u[0] - self.b).abs()
    }
    fn running_expansion(&self, k: usize, x: &V, u: &V2) -> RunningExpansion<1, 2> {
        self.running_expansion_side(k, x, u, [false; 2])
    }
    fn running_expansion_side(
        &self,
        k: usize,
        x: &V,
        u: &V2,
        right: [bool; 2],
    ) -> RunningExpansion<1, 2> {
        let side = if u[0] > self.b || (u[0] == self.b && right[0]) {
            1.0
        } else {
            -1.0
        };
        RunningExpansion {
            l: self.running_cost(k, x, u),
            lx: V::zeros(),
            lu: V2::new(self.r * u[0] + self.s * side, self.r * u[1]),
            lxx: M::zeros(),
            luu: SMatrix::<f64, 2, 2>::identity() * self.r,
            lux: SMatrix::<f64, 2, 1>::zeros(),
        }
    }
    fn terminal_cost(&self, x: &V) -> f64 {
        0.5 * self.w * (x[0] - self.t).powi(2)
    }
    fn terminal_expansion(&self, x: &V) -> TerminalExpansion<1> {
        TerminalExpansion {
            l: self.terminal_cost(x),
            lx: V::new(self.w * (x[0] - self.t)),
            lxx: m(self.w),
        }
    }
    fn control_bounds(&self, _k: usize) -> (V2, V2) {
        (V2::repeat(-2.0), V2::repeat(2.0))
    }
    fn control_breakpoints(&self, _k: usize) -> [Option<f64>; 2] {
        [Some(self.b), None]
    }
}

#[test]
fn on_a_kink_the_other_controls_keep_their_second_order_terms() {
    // u₁ ends on its kink at every step; u₂ is free and x⁺ is curved in it (e = −0.3). The
    // side models tried on the kink leave out u₁'s second-order terms only (there are none
    // here) and keep u₂'s: 7 iterations to the optimum, against Off's 18 (and 24 with u₂'s
    // terms missing from the side models).
    let p = Curved2 {
        n: 3,
        c: -0.2,
        e: -0.3,
        r: 0.1,
        b: 0.2,
        s: 0.1,
        w: 10.0,
        t: 1.5,
    };
    let solve2 = |second_order| {
        let o = IlqrOptions {
            second_order,
            ..opts()
        };
        solve_allocating(&p, &V::zeros(), &vec![V2::zeros(); p.n], &o).unwrap()
    };
    let (a, o) = (solve2(SecondOrder::Always), solve2(SecondOrder::Off));
    let key = |s: &Solution<1, 2>| (s.status, s.iterations, s.cost_history.len());
    assert_eq!(key(&a), (Status::Converged, 7, 8));
    assert_eq!(key(&o), (Status::Converged, 18, 19));
    assert!(a.u.iter().all(|u| u[0] == 0.2), "{:?}", a.u);
    assert!(
        (a.cost - o.cost).abs() <= 1e-9 * o.cost,
        "{} vs {}",
        a.cost,
        o.cost
    );
}
