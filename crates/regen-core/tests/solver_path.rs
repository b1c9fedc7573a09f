//! The iLQR solver's path, not only its result: exact iteration counts, regularisation
//! and statuses on small deterministic problems, one stopping rule per problem made for it,
//! and the kink logic on toys where each branch decides the outcome. Written against the
//! mutants that survived the rest of the suite (see docs/CONTRIBUTING.md).
//!
//! Every problem here is tiny (horizon ≤ 10, one state, one control), so the whole file
//! runs in milliseconds. Sections: a scalar toy, statuses and options, reference paths,
//! two kinked controls; the second-order terms are in `solver_path/second_order.rs`.

use nalgebra::{SMatrix, Vector1, Vector2};
use regen_core::RegenError;
use regen_core::ilqr::{
    BoxQpOptions, IlqrOptions, Problem, RunningExpansion, SecondOrder, Solution, Status,
    StepHessian, TerminalExpansion, Workspace, cost_gradient, solve_allocating, solve_observed,
};

type V = Vector1<f64>;
type M = SMatrix<f64, 1, 1>;

fn m(v: f64) -> M {
    M::new(v)
}

// ------------------------------------------------------------------ a scalar toy

/// `x⁺ = x + u`, `l(u) = ½ r (u − a)² + c₄ u⁴/4 − c₂ u²/2 + s·|u − b|·[declared kink]`,
/// terminal `½ w (x − t)²`, bounds `[lo, hi]`. With `c₂ > 0` the running cost is a
/// double well whose Hessian is negative near `u = 0` (so Quu needs regularising).
#[derive(Clone)]
struct Toy {
    n: usize,
    r: f64,
    /// Centre of the quadratic: `½ r (u − a)²`.
    a: f64,
    c2: f64,
    c4: f64,
    w: f64,
    t: f64,
    lo: f64,
    hi: f64,
    /// `Some((b, s))`: a kink `s·|u − b|` in the running cost, declared as a breakpoint.
    kink: Option<(f64, f64)>,
    /// Declare the kink to the solver (else it is hidden).
    declared: bool,
    /// The step returns NaN when `x` exceeds this.
    cliff: f64,
}

impl Toy {
    fn lq(n: usize) -> Self {
        Self {
            n,
            r: 1.0,
            a: 0.0,
            c2: 0.0,
            c4: 0.0,
            w: 4.0,
            t: 3.0,
            lo: -10.0,
            hi: 10.0,
            kink: None,
            declared: false,
            cliff: f64::INFINITY,
        }
    }

    fn slope(&self, u: f64, right: bool) -> f64 {
        let mut g = self.r * (u - self.a) + self.c4 * u.powi(3) - self.c2 * u;
        if let Some((b, s)) = self.kink {
            let side = if u > b || (u == b && right) {
                1.0
            } else {
                -1.0
            };
            g += s * side;
        }
        g
    }
}

impl Problem<1, 1> for Toy {
    fn horizon(&self) -> usize {
        self.n
    }
    fn step(&self, _k: usize, x: &V, u: &V) -> V {
        if x[0] > self.cliff {
            V::new(f64::NAN)
        } else {
            x + u
        }
    }
    fn step_linearized(&self, k: usize, x: &V, u: &V) -> (V, M, V) {
        (self.step(k, x, u), m(1.0), V::new(1.0))
    }
    fn running_cost(&self, _k: usize, _x: &V, u: &V) -> f64 {
        let u = u[0];
        let mut l = 0.5 * self.r * (u - self.a).powi(2) + 0.25 * self.c4 * u.powi(4)
            - 0.5 * self.c2 * u * u;
        if let Some((b, s)) = self.kink {
            l += s * (u - b).abs();
        }
        l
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
            luu: m(self.r + 3.0 * self.c4 * u[0] * u[0] - self.c2),
            lux: M::zeros(),
        }
    }
    fn terminal_cost(&self, x: &V) -> f64 {
        // w = 0: no terminal cost at all (not 0·NaN after a blow-up).
        if self.w == 0.0 {
            return 0.0;
        }
        0.5 * self.w * (x[0] - self.t).powi(2)
    }
    fn terminal_expansion(&self, x: &V) -> TerminalExpansion<1> {
        if self.w == 0.0 {
            return TerminalExpansion::zeros();
        }
        TerminalExpansion {
            l: self.terminal_cost(x),
            lx: V::new(self.w * (x[0] - self.t)),
            lxx: m(self.w),
        }
    }
    fn control_bounds(&self, _k: usize) -> (V, V) {
        (V::new(self.lo), V::new(self.hi))
    }
    fn control_breakpoints(&self, _k: usize) -> [Option<f64>; 1] {
        [self.kink.filter(|_| self.declared).map(|(b, _)| b)]
    }
}

fn run(p: &Toy, u0: f64, opts: &IlqrOptions) -> Solution<1, 1> {
    solve_allocating(p, &V::zeros(), &vec![V::new(u0); p.n], opts).unwrap()
}

fn path(s: &Solution<1, 1>) -> (Status, usize, usize, f64) {
    (
        s.status,
        s.iterations,
        s.cost_history.len(),
        s.regularization,
    )
}

fn opts() -> IlqrOptions {
    IlqrOptions::default()
}

// ------------------------------------------------------------------ statuses & options

#[test]
fn status_messages_and_convergence_flags() {
    let all = [
        (Status::Converged, "converged"),
        (
            Status::IterationLimit,
            "iteration limit reached before convergence",
        ),
        (
            Status::LineSearchFailed,
            "line search failed: no step lowered the cost even at maximum regularisation",
        ),
        (
            Status::NonFinite,
            "non-finite values in the rollout, the linearisation or the backward pass",
        ),
        (
            Status::RegularizationLimit,
            "Quu stayed indefinite up to the maximum regularisation",
        ),
    ];
    for (s, text) in all {
        assert_eq!(s.message(), text);
        assert_eq!(s.to_string(), text);
        assert_eq!(s.is_converged(), s == Status::Converged);
    }
}

#[test]
fn every_option_is_validated() {
    let d = opts();
    assert!(d.validate().is_ok());
    let bad = [
        IlqrOptions {
            tol_cost_rel: -1e-9,
            ..d.clone()
        },
        IlqrOptions {
            tol_grad: -1.0,
            ..d.clone()
        },
        IlqrOptions {
            mu_init: -1.0,
            ..d.clone()
        },
        IlqrOptions {
            mu_min: 0.0,
            ..d.clone()
        },
        IlqrOptions {
            mu_max: f64::INFINITY,
            ..d.clone()
        },
        IlqrOptions {
            mu_max: d.mu_min,
            ..d.clone()
        },
        IlqrOptions {
            mu_factor: 1.0,
            ..d.clone()
        },
        IlqrOptions {
            mu_factor: f64::INFINITY,
            ..d.clone()
        },
        IlqrOptions {
            line_search_steps: vec![],
            ..d.clone()
        },
        IlqrOptions {
            line_search_steps: vec![1.0, 0.0],
            ..d.clone()
        },
        IlqrOptions {
            line_search_steps: vec![1.5],
            ..d.clone()
        },
        IlqrOptions {
            line_search_steps: vec![f64::NAN],
            ..d.clone()
        },
        IlqrOptions {
            min_reduction_ratio: f64::NAN,
            ..d.clone()
        },
        IlqrOptions {
            mu_init: 2.0 * d.mu_max,
            ..d.clone()
        },
        IlqrOptions {
            box_qp: BoxQpOptions {
                armijo: 0.0,
                ..d.box_qp
            },
            ..d.clone()
        },
        IlqrOptions {
            box_qp: BoxQpOptions {
                armijo: 1.0,
                ..d.box_qp
            },
            ..d.clone()
        },
    ];
    for o in &bad {
        assert!(o.validate().is_err(), "{o:?}");
        assert!(solve_allocating(&Toy::lq(2), &V::zeros(), &[V::zeros(); 2], o).is_err());
    }
    // Boundary values that are allowed.
    let ok = [
        IlqrOptions {
            tol_cost_rel: 0.0,
            tol_grad: 0.0,
            mu_init: 0.0,
            ..d.clone()
        },
        IlqrOptions {
            line_search_steps: vec![1.0],
            ..d.clone()
        },
        IlqrOptions {
            mu_max: 2.0 * d.mu_min,
            mu_factor: 1.0 + 1e-9,
            ..d.clone()
        },
        IlqrOptions {
            mu_init: d.mu_max,
            box_qp: BoxQpOptions {
                armijo: 1e-9,
                ..d.box_qp
            },
            ..d.clone()
        },
        IlqrOptions {
            box_qp: BoxQpOptions {
                armijo: 1.0 - 1e-9,
                ..d.box_qp
            },
            ..d.clone()
        },
    ];
    for o in &ok {
        assert!(o.validate().is_ok(), "{o:?}");
    }
}

#[test]
fn invalid_breakpoints_and_bounds_are_errors_or_ignored() {
    let mut p = Toy::lq(3);
    p.kink = Some((f64::NAN, 0.1));
    p.declared = true;
    assert!(matches!(
        solve_allocating(&p, &V::zeros(), &[V::zeros(); 3], &opts()),
        Err(RegenError::InvalidInput(_))
    ));
    // A breakpoint outside the box is never met: the solve is the smooth one.
    let mut outside = Toy::lq(3);
    outside.kink = Some((20.0, 0.0));
    outside.declared = true;
    let plain = run(&Toy::lq(3), 0.0, &opts());
    assert_eq!(run(&outside, 0.0, &opts()), plain);
    // Unbounded below on one side is fine, an infinite lower bound as upper bound is not.
    let mut inf = Toy::lq(3);
    inf.lo = f64::NEG_INFINITY;
    assert!(solve_allocating(&inf, &V::zeros(), &[V::zeros(); 3], &opts()).is_ok());
    inf.hi = f64::NEG_INFINITY;
    assert!(solve_allocating(&inf, &V::zeros(), &[V::zeros(); 3], &opts()).is_err());
    let mut up = Toy::lq(3);
    up.lo = f64::INFINITY;
    up.hi = f64::INFINITY;
    assert!(solve_allocating(&up, &V::zeros(), &[V::zeros(); 3], &opts()).is_err());
}

// ------------------------------------------------------------------ reference paths

#[test]
fn a_linear_quadratic_problem_takes_one_unregularised_step() {
    // J = Σ ½u_k² + 2(Σu − 3)²: u* = 12/(1 + 4n)·… solves (1 + 4n)u = 12 per step.
    let p = Toy::lq(3);
    let s = run(&p, 0.0, &opts());
    assert_eq!(path(&s), (Status::Converged, 1, 2, 0.0));
    let u_star = 12.0 / 13.0;
    assert!(
        s.u.iter().all(|u| (u[0] - u_star).abs() < 1e-14),
        "{:?}",
        s.u
    );
    assert!(s.projected_gradient_norm < 1e-14);
    // The gains are those of the last pass on the optimum: u_k reacts to x_k with
    // −w/(1 + w·(n − k)) (the remaining steps share a deviation), and k_ff ≈ 0.
    for k in 0..3 {
        let want = -4.0 / (1.0 + 4.0 * (3 - k) as f64);
        assert!(
            (s.gains[k][(0, 0)] - want).abs() < 1e-14,
            "k = {k}: {}",
            s.gains[k]
        );
        assert!(s.k_ff[k][0].abs() < 1e-14);
    }
    // The reported cost is that of the reported controls.
    let (j, g) = cost_gradient(&p, &V::zeros(), &s.u).unwrap();
    assert_eq!(j, s.cost);
    assert!(g.iter().all(|g| g[0].abs() < 1e-14));
}

/// A problem whose expansion lies about the sign of `∂l/∂u`: every model step goes uphill.
struct Liar(Toy);

impl Problem<1, 1> for Liar {
    fn horizon(&self) -> usize {
        self.0.n
    }
    fn step(&self, k: usize, x: &V, u: &V) -> V {
        self.0.step(k, x, u)
    }
    fn step_linearized(&self, k: usize, x: &V, u: &V) -> (V, M, V) {
        self.0.step_linearized(k, x, u)
    }
    fn running_cost(&self, k: usize, x: &V, u: &V) -> f64 {
        self.0.running_cost(k, x, u)
    }
    fn running_expansion(&self, k: usize, x: &V, u: &V) -> RunningExpansion<1, 1> {
        let mut e = self.0.running_expansion(k, x, u);
        e.lu = -e.lu;
        e
    }
    fn terminal_cost(&self, x: &V) -> f64 {
        self.0.terminal_cost(x)
    }
    fn terminal_expansion(&self, x: &V) -> TerminalExpansion<1> {
        let mut e = self.0.terminal_expansion(x);
        e.lx = -e.lx;
        e
    }
    fn control_bounds(&self, k: usize) -> (V, V) {
        self.0.control_bounds(k)
    }
}

fn kink(a: f64, b: f64, s: f64) -> Toy {
    Toy {
        a,
        w: 0.0,
        lo: -2.0,
        hi: 2.0,
        kink: Some((b, s)),
        declared: true,
        ..Toy::lq(3)
    }
}

/// `(status, iterations, accepted steps + 1, μ)` must be `want`, `μ` to 1e-9 relative.
fn pin(name: &str, s: &Solution<1, 1>, want: (Status, usize, usize, f64)) {
    let got = path(s);
    assert_eq!(
        (got.0, got.1, got.2),
        (want.0, want.1, want.2),
        "{name}: {s:?}"
    );
    assert!(
        (got.3 - want.3).abs() <= 1e-9 * want.3.abs(),
        "{name}: μ = {} instead of {}",
        got.3,
        want.3
    );
    assert!(
        s.cost_history.windows(2).all(|w| w[1] < w[0]),
        "{name}: accepted steps lower the cost"
    );
    assert_eq!(s.cost, *s.cost_history.last().unwrap());
}

fn well() -> Toy {
    Toy {
        r: 0.2,
        c2: 1.0,
        c4: 1.0,
        w: 0.01,
        t: 0.0,
        ..Toy::lq(1)
    }
}

#[test]
fn regularisation_schedule_variants_pin_their_paths() {
    // Quu(0.05) = 0.2 − 1 + 0.0075 + 0.01 = −0.7825: μ must rise past 0.7825 before the
    // first pass succeeds. The raises from μ_min = 1e-6 by factors 1.6, 1.6², … pass 1e-3
    // at 0.0121, so a cap of 1e-3 stops there, with no iteration made.
    let capped = run(
        &well(),
        0.05,
        &IlqrOptions {
            mu_max: 1e-3,
            ..opts()
        },
    );
    pin(
        "capped",
        &capped,
        (Status::RegularizationLimit, 0, 1, 0.01208925819614631),
    );
    assert_eq!(capped.u[0][0], 0.05);
    assert_eq!((capped.gains[0][(0, 0)], capped.k_ff[0][0]), (0.0, 0.0));
    // Starting regularised takes fewer steps here; a faster schedule takes more.
    let s = run(
        &well(),
        0.05,
        &IlqrOptions {
            mu_init: 1.0,
            ..opts()
        },
    );
    pin(
        "mu_init 1",
        &s,
        (Status::Converged, 6, 7, 0.0008673617379884035),
    );
    let s = run(
        &well(),
        0.05,
        &IlqrOptions {
            mu_factor: 4.0,
            ..opts()
        },
    );
    pin("mu_factor 4", &s, (Status::Converged, 11, 12, 0.0));
    let s = run(
        &well(),
        0.05,
        &IlqrOptions {
            max_iterations: 2,
            ..opts()
        },
    );
    pin(
        "2 iterations",
        &s,
        (Status::IterationLimit, 2, 3, 3.4028236692093925),
    );
    // The gains of an iteration-limited solve belong to the returned trajectory.
    assert!(s.gains[0][(0, 0)] != 0.0);
}

#[test]
fn line_search_rejections_raise_mu_until_it_fails() {
    // Dynamics that blow up past x = 1.5 while the cost pulls x to 3: blown-up candidates
    // are rejected, accepted ones lower the cost, and the solver ends up against the cliff.
    let cliff = Toy {
        cliff: 1.5,
        ..Toy::lq(3)
    };
    let s = run(&cliff, 0.0, &opts());
    pin(
        "cliff",
        &s,
        (Status::LineSearchFailed, 51, 18, 13349918974.505777),
    );
    assert!(s.regularization > opts().mu_max);
    assert!(s.x.iter().all(|x| x[0].is_finite() && x[0] <= 1.5 + 10.0));
    // An expansion with the wrong sign: every step goes uphill and is rejected; μ rises
    // (1e-6 · 1.6 · 1.6² · …) past 1e10 on the 13th rejection.
    let liar = Liar(Toy::lq(3));
    let s = solve_allocating(&liar, &V::zeros(), &[V::zeros(); 3], &opts()).unwrap();
    pin(
        "liar",
        &s,
        (Status::LineSearchFailed, 13, 1, 2348542582773.8457),
    );
    assert_eq!(s.u, vec![V::zeros(); 3], "the warm start comes back");
    // On a linear-quadratic problem the model is exact (actual/expected = 1), so asking for
    // a ratio above 1 rejects every step — the same schedule; asking for 0.99 accepts.
    let strict = IlqrOptions {
        min_reduction_ratio: 1.5,
        ..opts()
    };
    let s = run(&Toy::lq(3), 0.0, &strict);
    pin(
        "ratio 1.5",
        &s,
        (Status::LineSearchFailed, 13, 1, 2348542582773.8457),
    );
    let s = run(
        &Toy::lq(3),
        0.0,
        &IlqrOptions {
            min_reduction_ratio: 0.99,
            ..opts()
        },
    );
    pin("ratio 0.99", &s, (Status::Converged, 1, 2, 0.0));
}

#[test]
fn each_stopping_rule_on_a_problem_made_for_it() {
    let lq = Toy::lq(3);
    // At u = 0 every ∂J/∂u_k is w·(0 − 3) = −12 exactly: a gradient tolerance of 12 stops
    // before any step (≤), one just below it does not.
    let s = run(
        &lq,
        0.0,
        &IlqrOptions {
            tol_grad: 12.0,
            ..opts()
        },
    );
    pin("tol_grad 12", &s, (Status::Converged, 0, 1, 0.0));
    assert_eq!(s.projected_gradient_norm, 12.0);
    // The returned gains are those of the pass at the returned trajectory (the LQR gains).
    assert!((s.gains[0][(0, 0)] + 4.0 / 13.0).abs() < 1e-14);
    let s = run(
        &lq,
        0.0,
        &IlqrOptions {
            tol_grad: 11.999,
            ..opts()
        },
    );
    pin("tol_grad 11.999", &s, (Status::Converged, 1, 2, 0.0));
    // The predicted reduction −(ΔV₁ + ΔV₂) = 18 − 18/13 = 16.6 against tol·|J| = 36: an
    // unregularised model promising too little stops at once (with ΔV₁ − ΔV₂ = 49.8 it
    // would not).
    let s = run(
        &lq,
        0.0,
        &IlqrOptions {
            tol_cost_rel: 2.0,
            ..opts()
        },
    );
    pin("tol_cost 2", &s, (Status::Converged, 0, 1, 0.0));
    // μ = μ_min still counts as unregularised ...
    let s = run(
        &lq,
        0.0,
        &IlqrOptions {
            tol_cost_rel: 2.0,
            mu_init: 1e-6,
            ..opts()
        },
    );
    pin("tol_cost 2, μ_min", &s, (Status::Converged, 0, 1, 1e-6));
    // ... μ = 1 does not: one step is taken, and its relative decrease (< 2) stops the solve.
    let s = run(
        &lq,
        0.0,
        &IlqrOptions {
            tol_cost_rel: 2.0,
            mu_init: 1.0,
            ..opts()
        },
    );
    pin("tol_cost 2, μ 1", &s, (Status::Converged, 1, 2, 0.625));
    // With 0.5 the first step (−91 %) is not small enough, the second (−16 %) is.
    let s = run(
        &lq,
        0.0,
        &IlqrOptions {
            tol_cost_rel: 0.5,
            mu_init: 1.0,
            ..opts()
        },
    );
    pin(
        "tol_cost 0.5, μ 1",
        &s,
        (Status::Converged, 2, 3, 0.244140625),
    );
    // No iteration allowed.
    let s = run(
        &lq,
        0.0,
        &IlqrOptions {
            max_iterations: 0,
            ..opts()
        },
    );
    pin("0 iterations", &s, (Status::IterationLimit, 0, 1, 0.0));
    // The double well from an indefinite start: regularised steps, then Newton steps.
    let s = run(&well(), 0.05, &opts());
    pin("well", &s, (Status::Converged, 8, 9, 6.250000000000014e-7));
    assert!((s.u[0][0] - 0.79f64.sqrt()).abs() < 1e-6, "{:?}", s.u);
}

#[test]
fn bounds_block_the_projected_gradient() {
    // Optimum 12/13 beyond an upper bound of 0.5: every u_k ends on it with ∂J/∂u < 0,
    // blocked, so the projected gradient is exactly zero.
    let hi = Toy {
        hi: 0.5,
        ..Toy::lq(3)
    };
    let s = run(&hi, 0.0, &opts());
    pin("upper bound", &s, (Status::Converged, 1, 2, 0.0));
    assert!(s.u.iter().all(|u| u[0] == 0.5));
    assert_eq!(s.projected_gradient_norm, 0.0);
    let (_, g) = cost_gradient(&hi, &V::zeros(), &s.u).unwrap();
    assert!(g.iter().all(|g| g[0] < -1.0), "{g:?}");
    assert!(
        s.gains.iter().all(|g| g[(0, 0)] == 0.0),
        "no feedback on a bound"
    );
    // Mirrored: a lower bound with ∂J/∂u > 0.
    let lo = Toy {
        lo: -0.5,
        t: -3.0,
        ..Toy::lq(3)
    };
    let s = run(&lo, 0.0, &opts());
    pin("lower bound", &s, (Status::Converged, 1, 2, 0.0));
    assert!(s.u.iter().all(|u| u[0] == -0.5));
    assert_eq!(s.projected_gradient_norm, 0.0);
    // A fixed control (lo = hi) is blocked whatever its gradient.
    let fixed = Toy {
        lo: 0.3,
        hi: 0.3,
        ..Toy::lq(3)
    };
    let s = run(&fixed, 0.0, &opts());
    // Every control fixed: nothing to optimise, and the status says so.
    pin("fixed", &s, (Status::NothingToOptimise, 0, 1, 0.0));
    assert_eq!(s.projected_gradient_norm, 0.0);
    // From the interior side of a bound the gradient counts: not converged at once.
    let s = run(
        &hi,
        0.2,
        &IlqrOptions {
            max_iterations: 0,
            ..opts()
        },
    );
    assert_eq!(s.status, Status::IterationLimit);
    assert!(s.projected_gradient_norm > 1.0);
    // At the bound with the gradient pointing inside, it counts too.
    let inward = Toy {
        hi: 0.5,
        t: -3.0,
        ..Toy::lq(3)
    };
    let s = run(
        &inward,
        0.5,
        &IlqrOptions {
            max_iterations: 0,
            ..opts()
        },
    );
    assert!(s.projected_gradient_norm > 1.0, "{s:?}");
    let up = Toy {
        lo: -0.5,
        ..Toy::lq(3)
    };
    let s = run(
        &up,
        -0.5,
        &IlqrOptions {
            max_iterations: 0,
            ..opts()
        },
    );
    assert!(s.projected_gradient_norm > 1.0, "{s:?}");
}

#[test]
fn kinks_decide_the_outcome_of_toy_problems() {
    // l = ½(u − a)² + s|u − b| per step, steps decoupled (w = 0), bounds [−2, 2].
    // Convex kink with |a − b| = 0.3 < s = 0.5: the optimum is the kink itself, reached in
    // one step from either side (the step stops on the kink) and held with zero gradient.
    for (u0, want) in [
        (0.0, (Status::Converged, 1, 2, 0.0)),
        (1.5, (Status::Converged, 1, 2, 0.0)),
        (0.5, (Status::Converged, 0, 1, 0.0)),
    ] {
        let s = run(&kink(0.8, 0.5, 0.5), u0, &opts());
        pin(&format!("on the kink from {u0}"), &s, want);
        assert!(s.u.iter().all(|u| u[0] == 0.5), "{:?}", s.u);
        assert_eq!(s.projected_gradient_norm, 0.0);
        assert!(s.gains.iter().all(|g| g[(0, 0)] == 0.0));
    }
    // s = 0.1: u* = a − s = 0.7 beyond the kink. From 0 the first step stops on the kink
    // (a truncated step, so no convergence test on it) and the second crosses it.
    for (u0, want) in [
        (0.0, (Status::Converged, 2, 3, 0.0)),
        (1.5, (Status::Converged, 1, 2, 0.0)),
        (0.5, (Status::Converged, 1, 2, 0.0)),
    ] {
        let s = run(&kink(0.8, 0.5, 0.1), u0, &opts());
        pin(&format!("across the kink from {u0}"), &s, want);
        assert!(s.u.iter().all(|u| (u[0] - 0.7).abs() < 1e-12), "{:?}", s.u);
        assert!(s.projected_gradient_norm < 1e-12);
    }
    // Concave kinks, started on them: both sides descend and the better one is taken:
    // a = 0.8 → u = a + 0.1 = 0.9 on the right; a = 0.2 → u = a − 0.1 = 0.1 on the left.
    let s = run(&kink(0.8, 0.5, -0.1), 0.5, &opts());
    pin("concave, right", &s, (Status::Converged, 1, 2, 0.0));
    assert!(s.u.iter().all(|u| (u[0] - 0.9).abs() < 1e-12), "{:?}", s.u);
    let s = run(&kink(0.2, 0.5, -0.1), 0.5, &opts());
    pin("concave, left", &s, (Status::Converged, 1, 2, 0.0));
    assert!(s.u.iter().all(|u| (u[0] - 0.1).abs() < 1e-12), "{:?}", s.u);
    // A kink on the lower bound: only its right side exists, and it descends.
    let s = run(&kink(0.8, -2.0, 0.1), -2.0, &opts());
    pin("kink on lo", &s, (Status::Converged, 1, 2, 0.0));
    assert!(s.u.iter().all(|u| (u[0] - 0.7).abs() < 1e-12), "{:?}", s.u);
    // A kink on the upper bound with the cost pulling beyond: held there, zero gradient.
    let s = run(&kink(3.0, 2.0, 0.1), 2.0, &opts());
    pin("kink on hi", &s, (Status::Converged, 0, 1, 0.0));
    assert_eq!(s.projected_gradient_norm, 0.0);
    let s = run(&kink(3.0, 2.0, 0.1), 0.0, &opts());
    pin("kink on hi, from 0", &s, (Status::Converged, 1, 2, 0.0));
    assert!(s.u.iter().all(|u| u[0] == 2.0));
    // The same convex kink undeclared: one-sided Newton steps never settle on it.
    let hidden = Toy {
        declared: false,
        ..kink(0.8, 0.5, 0.5)
    };
    let s = run(&hidden, 0.0, &opts());
    pin(
        "hidden kink",
        &s,
        (Status::LineSearchFailed, 74, 32, 13349918974.505796),
    );
    assert!(s.u.iter().any(|u| u[0] != 0.5));
}

#[test]
fn blow_ups_are_detected_by_the_state_not_only_by_the_cost() {
    // No terminal cost and a running cost in u only: a NaN state leaves the cost finite.
    // l = ½(u − 1)² pulls every u_k to 1, and the step returns NaN from x > 1.5.
    let p = Toy {
        a: 1.0,
        w: 0.0,
        cliff: 1.5,
        ..Toy::lq(3)
    };
    // The warm start u = 1 reaches x = 2 at k = 2, whose step blows up.
    let s = run(&p, 1.0, &opts());
    assert_eq!(path(&s), (Status::NonFinite, 0, 1, 0.0));
    assert_eq!((s.x[0][0], s.x[1][0], s.x[2][0]), (0.0, 1.0, 2.0));
    assert!(s.x[3][0].is_nan(), "the states after the blow-up are NaN");
    assert!(s.gains.iter().all(|g| g[(0, 0)] == 0.0));
    assert!(matches!(
        cost_gradient(&p, &V::zeros(), &[V::new(1.0); 3]),
        Err(RegenError::NonFinite(_))
    ));
    // From u = 0 the full step to u = 1 blows up and must be rejected; the solve ends on
    // a finite trajectory that keeps x ≤ 1.5 before the last step.
    let s = run(&p, 0.0, &opts());
    assert!(s.x.iter().all(|x| x[0].is_finite()), "{s:?}");
    assert!(s.x[..3].iter().all(|x| x[0] <= 1.5));
    assert!(s.cost < s.cost_history[0]);
    pin(
        "cliff, no terminal cost",
        &s,
        (Status::LineSearchFailed, 57, 20, 54681268119.57571),
    );
}

#[test]
fn kinks_coupled_through_the_dynamics() {
    // With a terminal cost ½w(Σu − t)² the right-sided Q terms include Vx, Vxx:
    // per step (u − a) + w(3u − t) ± s = 0. With a = 0, w = 4, t = 3:
    // s = 0.3 → u* = 11.7/13 = 0.9 beyond the kink at 0.5;
    // s = 6 → left slope 0.5 − 6 − 6 < 0 < right slope 0.5 − 6 + 6: u* = 0.5 on it.
    let coupled = |s: f64| Toy {
        w: 4.0,
        t: 3.0,
        lo: -2.0,
        hi: 2.0,
        kink: Some((0.5, s)),
        declared: true,
        ..Toy::lq(3)
    };
    // The paths (iterations, accepted steps) are pinned; from below the first step stops
    // on the kink, a truncated step after which the cost test is not applied.
    for (u0, across, on) in [(0.0, 2, 1), (0.5, 1, 0), (1.5, 2, 1)] {
        let s = run(&coupled(0.3), u0, &opts());
        pin(
            &format!("across from {u0}"),
            &s,
            (Status::Converged, across, across + 1, 0.0),
        );
        assert!(s.u.iter().all(|u| (u[0] - 0.9).abs() < 1e-12), "{:?}", s.u);
        assert!(s.projected_gradient_norm < 1e-12);
        let s = run(&coupled(6.0), u0, &opts());
        pin(
            &format!("on from {u0}"),
            &s,
            (Status::Converged, on, on + 1, 0.0),
        );
        assert!(s.u.iter().all(|u| u[0] == 0.5), "{:?}", s.u);
        assert_eq!(s.projected_gradient_norm, 0.0);
    }
}

#[test]
fn the_projected_gradient_on_a_kink() {
    let at_start = IlqrOptions {
        max_iterations: 0,
        ..opts()
    };
    // Concave kink, left slope 0.3 + 0.1 > 0 (descends leftwards), right slope 0.2 > 0:
    // the norm is the left slope.
    let s = run(&kink(0.2, 0.5, -0.1), 0.5, &at_start);
    assert!((s.projected_gradient_norm - 0.4).abs() < 1e-15, "{s:?}");
    // Mirrored: right slope −0.4 < 0 (descends rightwards), left −0.2.
    let s = run(&kink(0.8, 0.5, -0.1), 0.5, &at_start);
    assert!((s.projected_gradient_norm - 0.4).abs() < 1e-15, "{s:?}");
    // Convex kink: neither side descends.
    let s = run(&kink(0.8, 0.5, 0.5), 0.5, &at_start);
    assert_eq!(s.projected_gradient_norm, 0.0);
    // A kink on the lower bound whose left slope 1 − 0.1 > 0 cannot be followed (the
    // bound), and whose right slope 1.1 > 0 ascends: blocked, converged where it stands.
    let s = run(&kink(-3.0, -2.0, 0.1), -2.0, &opts());
    pin("kink on lo, blocked", &s, (Status::Converged, 0, 1, 0.0));
    assert_eq!(s.projected_gradient_norm, 0.0);
}

// ------------------------------------------------------------------ two kinked controls

/// `x⁺ = x + u₁ + u₂`, `l = Σᵢ ½(uᵢ − aᵢ)² + sᵢ|uᵢ − bᵢ|`, bounds `[−2, 2]²`, no
/// terminal cost: the components decouple, each optimum is known.
struct TwoKinks {
    n: usize,
    a: [f64; 2],
    b: [f64; 2],
    s: [f64; 2],
}

type V2 = Vector2<f64>;

impl TwoKinks {
    fn slope(&self, i: usize, u: f64, right: bool) -> f64 {
        let side = if u > self.b[i] || (u == self.b[i] && right) {
            1.0
        } else {
            -1.0
        };
        (u - self.a[i]) + self.s[i] * side
    }
}

impl Problem<1, 2> for TwoKinks {
    fn horizon(&self) -> usize {
        self.n
    }
    fn step(&self, _k: usize, x: &V, u: &V2) -> V {
        V::new(x[0] + u[0] + u[1])
    }
    fn step_linearized(&self, k: usize, x: &V, u: &V2) -> (V, M, SMatrix<f64, 1, 2>) {
        (
            self.step(k, x, u),
            m(1.0),
            SMatrix::<f64, 1, 2>::new(1.0, 1.0),
        )
    }
    fn running_cost(&self, _k: usize, _x: &V, u: &V2) -> f64 {
        (0..2)
            .map(|i| 0.5 * (u[i] - self.a[i]).powi(2) + self.s[i] * (u[i] - self.b[i]).abs())
            .sum()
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
        RunningExpansion {
            l: self.running_cost(k, x, u),
            lx: V::zeros(),
            lu: V2::new(self.slope(0, u[0], right[0]), self.slope(1, u[1], right[1])),
            lxx: M::zeros(),
            luu: SMatrix::<f64, 2, 2>::identity(),
            lux: SMatrix::<f64, 2, 1>::zeros(),
        }
    }
    fn terminal_cost(&self, _x: &V) -> f64 {
        0.0
    }
    fn terminal_expansion(&self, _x: &V) -> TerminalExpansion<1> {
        TerminalExpansion::zeros()
    }
    fn control_bounds(&self, _k: usize) -> (V2, V2) {
        (V2::repeat(-2.0), V2::repeat(2.0))
    }
    fn control_breakpoints(&self, _k: usize) -> [Option<f64>; 2] {
        [Some(self.b[0]), Some(self.b[1])]
    }
}

#[test]
fn every_combination_of_sides_is_tried_on_two_kinks() {
    // Both controls start on concave kinks at 0.5; the better sides are
    // u₁ → right (a₁ = 0.8: u₁* = 0.9) and u₂ → left (a₂ = 0.2: u₂* = 0.1), so the first
    // backward pass must try the combination (right, left).
    let mut p = TwoKinks {
        n: 2,
        a: [0.8, 0.2],
        b: [0.5, 0.5],
        s: [-0.1, -0.1],
    };
    let check = |p: &TwoKinks, want: [f64; 2]| {
        let s = solve_allocating(p, &V::zeros(), &vec![V2::repeat(0.5); p.n], &opts()).unwrap();
        println!(
            "{want:?}: {:?} {} {}",
            s.status,
            s.iterations,
            s.cost_history.len()
        );
        assert_eq!(s.status, Status::Converged);
        assert_eq!((s.iterations, s.cost_history.len()), (1, 2), "{s:?}");
        for u in &s.u {
            assert!((u - V2::from(want)).amax() < 1e-12, "{:?}", s.u);
        }
    };
    check(&p, [0.9, 0.1]);
    // (left, right) and (right, right).
    p.a = [0.2, 0.8];
    check(&p, [0.1, 0.9]);
    p.a = [0.8, 0.8];
    check(&p, [0.9, 0.9]);
    // One concave kink (u₂ → right) beside a convex one that holds u₁ on its kink.
    p.a = [0.8, 0.8];
    p.s = [0.5, -0.1];
    check(&p, [0.5, 0.9]);
}

#[test]
fn a_step_that_stops_on_a_kink_is_no_evidence_of_convergence() {
    // Started 1e-10 below the kink with u* = 0.7 beyond it: the first step can only reach
    // the kink, improving the cost by ~1e-10 relative. That must not pass for convergence.
    // (With μ > μ_min the predicted-reduction stop is off; see the next test for μ = 0.)
    let p = kink(0.8, 0.5, 0.1);
    let slow = IlqrOptions {
        mu_init: 1.0,
        ..opts()
    };
    let s = run(&p, 0.5 - 1e-10, &slow);
    assert!(s.u.iter().all(|u| (u[0] - 0.7).abs() < 1e-6), "{s:?}");
    assert_eq!(s.status, Status::Converged);
    // Convergence by the cost test alone (no gradient test, μ > μ_min): the path is pinned.
    let cost_only = IlqrOptions {
        tol_grad: 0.0,
        mu_init: 1.0,
        ..opts()
    };
    let s = run(&p, 0.0, &cost_only);
    pin(
        "across, cost test only",
        &s,
        (Status::Converged, 7, 8, 1.9259299443872358e-6),
    );
    assert!(s.u.iter().all(|u| (u[0] - 0.7).abs() < 1e-9), "{:?}", s.u);
    let s = run(&kink(0.8, 0.5, 0.5), 0.0, &cost_only);
    pin("on, cost test only", &s, (Status::Converged, 1, 2, 0.625));
}

#[test]
fn the_predicted_reduction_of_a_truncated_step_is_no_evidence_of_convergence() {
    // Unregularised from the start (μ = μ_min = 0), 1e-10 below the kink: the first
    // backward pass predicts ~0.4·1e-10, below tol_cost_rel·J, because the kink cuts the
    // step short. The predicted-reduction stop must not fire on it (it used to, leaving
    // u at the start with |g| = 0.4); the solve crosses the kink and converges at 0.7.
    let s = run(&kink(0.8, 0.5, 0.1), 0.5 - 1e-10, &opts());
    assert!(s.u.iter().all(|u| (u[0] - 0.7).abs() < 1e-9), "{s:?}");
    assert_eq!(s.status, Status::Converged);
    assert!(s.projected_gradient_norm < 1e-9, "{s:?}");
    assert!(s.iterations >= 2, "{s:?}");
}

#[test]
fn side_choice_on_concave_kinks_and_with_regularisation() {
    // Both sides descend from the kink at 0.5 (a = 0.45, s = −0.3): left slope 0.35, right
    // −0.25. The left model predicts −0.35²/2, the right −0.25²/2, so the left side is
    // taken: its local minimum a + s = 0.15 (l = −0.06) beats the right one a − s = 0.75
    // (l = −0.03).
    let s = run(&kink(0.45, 0.5, -0.3), 0.5, &opts());
    pin("concave, asymmetric", &s, (Status::Converged, 1, 2, 0.0));
    assert!(s.u.iter().all(|u| (u[0] - 0.15).abs() < 1e-12), "{:?}", s.u);
    // A tie (a = b): both models predict the same; the all-left choice is kept.
    let s = run(&kink(0.5, 0.5, -0.3), 0.5, &opts());
    pin("concave, tie", &s, (Status::Converged, 1, 2, 0.0));
    assert!(s.u.iter().all(|u| (u[0] - 0.2).abs() < 1e-12), "{:?}", s.u);
    // Regularised from the start: μ enters both sides' QPs alike.
    let mu1 = IlqrOptions {
        mu_init: 1.0,
        ..opts()
    };
    let s = run(&kink(0.8, 0.5, -0.1), 0.5, &mu1);
    pin(
        "concave, μ = 1",
        &s,
        (Status::Converged, 6, 7, 5.169878828456423e-5),
    );
    assert!(s.u.iter().all(|u| (u[0] - 0.9).abs() < 1e-7), "{:?}", s.u);
    let s = run(&kink(0.45, 0.5, -0.3), 0.5, &mu1);
    pin(
        "concave asymmetric, μ = 1",
        &s,
        (Status::Converged, 6, 7, 5.169878828456423e-5),
    );
    assert!(s.u.iter().all(|u| (u[0] - 0.15).abs() < 1e-7), "{:?}", s.u);
}

#[test]
fn schedule_edges() {
    // μ = μ_min counts as "small": a decrease from it goes to 0, not to 0.625·μ_min.
    let s = run(
        &Toy::lq(3),
        0.0,
        &IlqrOptions {
            mu_init: 1e-6,
            ..opts()
        },
    );
    pin("from μ_min", &s, (Status::Converged, 1, 2, 0.0));
    // The cap is "μ > μ_max": a raise that lands exactly on μ_max is still tried, the next
    // one (0.3245) ends the solve.
    let cap = IlqrOptions {
        mu_max: 0.01208925819614631,
        ..opts()
    };
    let s = run(&well(), 0.05, &cap);
    pin(
        "cap on the schedule",
        &s,
        (Status::RegularizationLimit, 0, 1, 0.32451855365842736),
    );
    // A demanding acceptance ratio on the non-quadratic double well rejects some steps.
    let s = run(
        &well(),
        0.05,
        &IlqrOptions {
            min_reduction_ratio: 0.9,
            ..opts()
        },
    );
    pin(
        "ratio 0.9",
        &s,
        (Status::Converged, 10, 11, 2.684354560000007e-5),
    );
    assert!((s.u[0][0] - 0.79f64.sqrt()).abs() < 1e-6);
}

#[test]
fn line_search_edges() {
    // The liar's μ after 12 rejections is 5.2148e9; with exactly that as μ_max the solve
    // goes on ("μ > μ_max" ends it), and the 13th rejection ends it.
    let liar = Liar(Toy::lq(3));
    let twelve = IlqrOptions {
        max_iterations: 12,
        ..opts()
    };
    let s = solve_allocating(&liar, &V::zeros(), &[V::zeros(); 3], &twelve).unwrap();
    pin(
        "liar, 12 iterations",
        &s,
        (Status::IterationLimit, 12, 1, 5214812099.416308),
    );
    let cap = IlqrOptions {
        mu_max: 5214812099.416308,
        ..opts()
    };
    let s = solve_allocating(&liar, &V::zeros(), &[V::zeros(); 3], &cap).unwrap();
    pin(
        "liar, cap on the schedule",
        &s,
        (Status::LineSearchFailed, 13, 1, 2348542582773.8457),
    );
    // Acceptance is "actual/expected > ratio": on a linear-quadratic problem the ratio is 1
    // up to round-off, so asking for exactly 1 accepts some steps and rejects others.
    let s = run(
        &Toy::lq(3),
        0.0,
        &IlqrOptions {
            min_reduction_ratio: 1.0,
            ..opts()
        },
    );
    pin("ratio 1", &s, (Status::Converged, 18, 17, 0.0));
}

// ------------------------------------------------------------------ second-order terms

#[path = "solver_path/horizon.rs"]
mod horizon;
#[path = "solver_path/second_order.rs"]
mod second_order;
