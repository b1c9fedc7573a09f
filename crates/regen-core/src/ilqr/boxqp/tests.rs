//! Tests of the projected-Newton box QP: every stopping rule, the Armijo backtracking,
//! the factorisation of the free set, degenerate bounds and starts.

use super::*;
use nalgebra::{Matrix4, Vector4};

fn spd4() -> Matrix4<f64> {
    let a = Matrix4::new(
        2.0, 0.3, -0.5, 0.1, 0.0, 1.5, 0.2, -0.7, 0.4, -0.1, 1.8, 0.3, 0.2, 0.6, -0.3, 1.2,
    );
    a * a.transpose() + Matrix4::identity() * 0.1
}

fn g4() -> Vector4<f64> {
    Vector4::new(1.0, -2.0, 0.5, 3.0)
}

#[test]
fn unconstrained_equals_newton_step() {
    let (h, g) = (spd4(), g4());
    let exact = -h.try_inverse().unwrap() * g;
    let opts = BoxQpOptions::default();
    // Infinite bounds: the shortcut.
    let inf = Vector4::repeat(f64::INFINITY);
    let s = box_qp(&h, &g, &-inf, &inf, &Vector4::zeros(), &opts);
    assert_eq!(s.status, BoxQpStatus::Unconstrained);
    assert!((s.x - exact).amax() < 1e-12, "{} vs {}", s.x, exact);
    // Wide finite bounds: the projected-Newton iteration itself.
    let wide = Vector4::repeat(1e3);
    let s = box_qp(
        &h,
        &g,
        &-wide,
        &wide,
        &Vector4::new(5.0, -3.0, 0.0, 1.0),
        &opts,
    );
    assert!(s.status.is_success() && s.free.iter().all(|&f| f), "{s:?}");
    assert!((s.x - exact).amax() < 1e-12, "{} vs {}", s.x, exact);
    // The factor reproduces H⁻¹.
    assert!((s.solve_free(&g) + exact).amax() < 1e-12);
}

fn check_kkt(
    h: &Matrix4<f64>,
    g: &Vector4<f64>,
    lo: &Vector4<f64>,
    hi: &Vector4<f64>,
    s: &BoxQpSolution<4>,
) {
    let grad = g + h * s.x;
    for i in 0..4 {
        assert!(s.x[i] >= lo[i] && s.x[i] <= hi[i]);
        if s.free[i] {
            assert!(
                grad[i].abs() < 1e-9,
                "free component {i} has gradient {}",
                grad[i]
            );
        } else if lo[i] == hi[i] {
            assert_eq!(s.x[i], lo[i]);
        } else if s.x[i] == lo[i] {
            assert!(
                grad[i] >= -1e-12,
                "at lower bound {i} with gradient {}",
                grad[i]
            );
        } else {
            assert_eq!(s.x[i], hi[i]);
            assert!(
                grad[i] <= 1e-12,
                "at upper bound {i} with gradient {}",
                grad[i]
            );
        }
    }
}

/// The exact minimiser by enumerating all 3^4 active sets.
fn brute_force(
    h: &Matrix4<f64>,
    g: &Vector4<f64>,
    lo: &Vector4<f64>,
    hi: &Vector4<f64>,
) -> Vector4<f64> {
    let mut best = (f64::INFINITY, Vector4::zeros());
    for code in 0..81usize {
        let set: [usize; 4] = std::array::from_fn(|i| (code / 3usize.pow(i as u32)) % 3);
        let mut x = Vector4::zeros();
        for i in 0..4 {
            x[i] = match set[i] {
                1 => lo[i],
                2 => hi[i],
                _ => 0.0,
            };
        }
        let free: Vec<usize> = (0..4).filter(|&i| set[i] == 0).collect();
        if !free.is_empty() {
            let n = free.len();
            let hff = nalgebra::DMatrix::from_fn(n, n, |a, b| h[(free[a], free[b])]);
            let r = g + h * x;
            let rf = nalgebra::DVector::from_fn(n, |a, _| -r[free[a]]);
            let xf = hff.lu().solve(&rf).unwrap();
            for (a, &i) in free.iter().enumerate() {
                x[i] = xf[a];
            }
        }
        if (0..4).all(|i| x[i] >= lo[i] - 1e-14 && x[i] <= hi[i] + 1e-14) {
            let v = objective(h, g, &x);
            if v < best.0 {
                best = (v, x);
            }
        }
    }
    best.1
}

#[test]
fn active_bounds_satisfy_kkt_and_match_brute_force() {
    let (h, g) = (spd4(), g4());
    let opts = BoxQpOptions::default();
    let cases = [
        (
            Vector4::new(-0.2, -0.2, -0.2, -0.2),
            Vector4::new(0.2, 0.2, 0.2, 0.2),
        ),
        (
            Vector4::new(-1.0, 0.0, -0.1, -5.0),
            Vector4::new(0.0, 0.5, 0.1, -1.0),
        ),
        (
            Vector4::new(0.3, f64::NEG_INFINITY, -1.0, -0.5),
            Vector4::new(1.0, 0.1, f64::INFINITY, 0.5),
        ),
    ];
    for (lo, hi) in cases {
        for x0 in [Vector4::zeros(), Vector4::new(1.0, -1.0, 1.0, -1.0)] {
            let s = box_qp(&h, &g, &lo, &hi, &x0, &opts);
            assert!(s.status.is_success(), "{s:?}");
            assert!(
                s.free.iter().any(|&f| !f),
                "expected an active bound: {s:?}"
            );
            check_kkt(&h, &g, &lo, &hi, &s);
            let bf = brute_force(&h, &g, &lo, &hi);
            assert!((s.x - bf).amax() < 1e-9, "{} vs brute force {}", s.x, bf);
        }
    }
}

#[test]
fn fixed_components_stay_fixed() {
    let (h, g) = (spd4(), g4());
    let lo = Vector4::new(-1.0, 0.25, -1.0, -2.0);
    let hi = Vector4::new(1.0, 0.25, 1.0, -2.0);
    for x0 in [Vector4::zeros(), Vector4::new(0.5, 9.0, -0.5, 3.0)] {
        let s = box_qp(&h, &g, &lo, &hi, &x0, &BoxQpOptions::default());
        assert!(s.status.is_success());
        assert_eq!((s.x[1], s.x[3]), (0.25, -2.0));
        assert!(!s.free[1] && !s.free[3]);
        check_kkt(&h, &g, &lo, &hi, &s);
        // The free-subspace solve leaves the fixed rows at zero.
        let y = s.solve_free(&Vector4::repeat(1.0));
        assert_eq!((y[1], y[3]), (0.0, 0.0));
    }
    // Even a zero gradient cannot free a fixed component.
    let s = box_qp(
        &h,
        &Vector4::zeros(),
        &lo,
        &hi,
        &Vector4::zeros(),
        &BoxQpOptions::default(),
    );
    assert!(!s.free[1] && !s.free[3]);
}

#[test]
fn indefinite_hessian_is_reported() {
    let h = Matrix4::from_diagonal(&Vector4::new(1.0, -1.0, 2.0, 1.0));
    let b = Vector4::repeat(1.0);
    let s = box_qp(
        &h,
        &g4(),
        &-b,
        &b,
        &Vector4::zeros(),
        &BoxQpOptions::default(),
    );
    assert_eq!(s.status, BoxQpStatus::NotPositiveDefinite);
    let inf = Vector4::repeat(f64::INFINITY);
    let s = box_qp(
        &h,
        &g4(),
        &-inf,
        &inf,
        &Vector4::zeros(),
        &BoxQpOptions::default(),
    );
    assert_eq!(s.status, BoxQpStatus::NotPositiveDefinite);
    let mut nan = spd4();
    nan[(2, 2)] = f64::NAN;
    let s = box_qp(
        &nan,
        &g4(),
        &-b,
        &b,
        &Vector4::zeros(),
        &BoxQpOptions::default(),
    );
    assert_eq!(s.status, BoxQpStatus::NotPositiveDefinite);
}

#[test]
fn cholesky_matches_nalgebra() {
    let h = spd4();
    let mut l = h;
    assert!(cholesky_in_place(&mut l));
    let reference = h.cholesky().unwrap().l();
    assert!((l - reference).amax() < 1e-13);
    let mut singular = Matrix4::from_diagonal(&Vector4::new(1.0, 0.0, 1.0, 1.0));
    assert!(!cholesky_in_place(&mut singular));
}

// ------------------------------------------------ tests written against mutants

use nalgebra::{Matrix2, Vector2};

/// `H = I`, `g = (−½, ¼)`: the minimiser `−g = (½, −¼)` is exact in floating point,
/// and one Newton step from any point reaches it exactly.
fn exact2() -> (Matrix2<f64>, Vector2<f64>) {
    (Matrix2::identity(), Vector2::new(-0.5, 0.25))
}

fn run2(
    g: Vector2<f64>,
    lo: [f64; 2],
    hi: [f64; 2],
    x0: [f64; 2],
    opts: &BoxQpOptions,
) -> BoxQpSolution<2> {
    box_qp(
        &Matrix2::identity(),
        &g,
        &Vector2::from(lo),
        &Vector2::from(hi),
        &Vector2::from(x0),
        opts,
    )
}

/// The returned factor is that of `H` on the returned free set: `L Lᵀ = H_ff`,
/// identity on the clamped rows and columns, zero above the diagonal.
fn check_factor<const N: usize>(h: &SMatrix<f64, N, N>, s: &BoxQpSolution<N>) {
    let llt = s.factor * s.factor.transpose();
    for i in 0..N {
        for j in 0..N {
            let want = if s.free[i] && s.free[j] {
                h[(i, j)]
            } else if i == j {
                1.0
            } else {
                0.0
            };
            assert!((llt[(i, j)] - want).abs() < 1e-12, "({i}, {j}): {llt}");
            if j > i {
                assert_eq!(s.factor[(i, j)], 0.0);
            }
        }
    }
}

#[test]
fn objective_is_half_xhx_plus_gx() {
    let h = Matrix2::new(2.0, 1.0, 1.0, 4.0);
    let g = Vector2::new(1.0, -3.0);
    let x = Vector2::new(1.0, 2.0);
    // ½(2 + 2·1·2·1 + 4·4) + (1 − 6) = 11 − 5.
    assert_eq!(objective(&h, &g, &x), 6.0);
}

#[test]
fn strict_cholesky_rejects_bad_pivots_and_zeroes_the_upper_triangle() {
    let mut neg = Matrix2::new(1.0, 0.0, 0.0, -1.0);
    assert!(!cholesky_in_place(&mut neg));
    // A zero pivot in the last column (nothing after it to turn NaN).
    let mut zero = Matrix2::new(1.0, 0.0, 0.0, 0.0);
    assert!(!cholesky_in_place(&mut zero));
    let mut inf = Matrix2::new(f64::INFINITY, 0.0, 0.0, 1.0);
    assert!(!cholesky_in_place(&mut inf));
    let mut nan = Matrix2::new(1.0, 0.0, f64::NAN, 1.0);
    assert!(!cholesky_in_place(&mut nan));
    // Only the lower triangle is read; the upper one comes back zeroed.
    let mut a = Matrix2::new(4.0, 99.0, 2.0, 5.0);
    assert!(cholesky_in_place(&mut a));
    assert_eq!(a, Matrix2::new(2.0, 0.0, 1.0, 2.0));
    let mut b = Vector2::new(6.0, 9.0);
    // [4 2; 2 5] x = (6, 9) at x = (0.75, 1.5).
    chol_solve_in_place(&a, &mut b);
    assert!((b - Vector2::new(0.75, 1.5)).amax() < 1e-15, "{b}");
    let spd = spd4();
    let mut l = spd;
    assert!(cholesky_in_place(&mut l));
    assert!((l * l.transpose() - spd).amax() < 1e-12);
}

#[test]
fn every_stopping_rule_is_reached_by_a_problem_made_for_it() {
    let d = BoxQpOptions::default();
    let g = exact2().1;
    let b = ([-1.0, -1.0], [1.0, 1.0]);
    let pin = |s: &BoxQpSolution<2>, status, iterations, factorizations| {
        assert_eq!(
            (s.status, s.iterations, s.factorizations),
            (status, iterations, factorizations),
            "{s:?}"
        );
    };
    // One Newton step lands on the minimiser; the next iteration sees a zero gradient.
    let s = run2(g, b.0, b.1, [0.0, 0.0], &d);
    pin(&s, BoxQpStatus::SmallGradient, 2, 1);
    assert_eq!(s.x, -g);
    check_factor(&Matrix2::identity(), &s);
    // The same from a start of positive objective (the first iteration has no
    // improvement to judge yet).
    let s = run2(g, b.0, b.1, [-1.0, 1.0], &d);
    pin(&s, BoxQpStatus::SmallGradient, 2, 1);
    assert_eq!(s.x, -g);
    // A start within 1e-9 of the minimiser: the gradient norm √2·1e-9 is already small.
    let x0 = [0.5 + 1e-9, -0.25 + 1e-9];
    let s = run2(g, b.0, b.1, x0, &d);
    pin(&s, BoxQpStatus::SmallGradient, 1, 1);
    assert_eq!(s.x, Vector2::from(x0));
    // With min_grad = 0 the exact minimiser gives a zero search direction: no descent.
    let s = run2(
        g,
        b.0,
        b.1,
        [0.0, 0.0],
        &BoxQpOptions { min_grad: 0.0, ..d },
    );
    pin(&s, BoxQpStatus::NoDescent, 2, 1);
    assert_eq!(s.x, -g);
    assert!(s.status.is_success());
    // One iteration allowed: the Newton step is taken, then the limit.
    let s = run2(
        g,
        b.0,
        b.1,
        [0.0, 0.0],
        &BoxQpOptions {
            max_iterations: 1,
            ..d
        },
    );
    pin(&s, BoxQpStatus::IterationLimit, 1, 1);
    assert_eq!(s.x, -g);
    // A start close to the minimiser under a demanding relative-improvement test: the
    // Newton step improves the objective by 4 % of it, below the 90 % asked for.
    let opts = BoxQpOptions {
        min_rel_improve: 0.9,
        ..d
    };
    let s = run2(g, b.0, b.1, [0.4, -0.2], &opts);
    pin(&s, BoxQpStatus::SmallImprovement, 2, 1);
    assert!((s.x + g).amax() < 1e-15);
    // Both components pushed onto their lower bounds: all clamped, nothing factorised.
    let s = run2(
        Vector2::new(1.0, 2.0),
        [0.0, -1.0],
        [1.0, 1.0],
        [0.0, 0.5],
        &d,
    );
    assert_eq!(s.x, Vector2::new(0.0, -1.0));
    assert!(!s.free[0] && !s.free[1]);
    let s0 = run2(
        Vector2::new(1.0, 2.0),
        [0.0, -1.0],
        [1.0, 1.0],
        [0.0, -1.0],
        &d,
    );
    pin(&s0, BoxQpStatus::AllClamped, 1, 0);
    assert_eq!(s0.factor, Matrix2::identity());
    // And onto their upper bounds.
    let s = run2(
        Vector2::new(-3.0, -2.0),
        [0.0, -1.0],
        [1.0, 1.0],
        [1.0, 1.0],
        &d,
    );
    pin(&s, BoxQpStatus::AllClamped, 1, 0);
}

#[test]
fn armijo_backtracking_and_its_limit() {
    // Along the Newton direction of a quadratic the Armijo ratio is 1 − s/2, so with
    // armijo = 0.9 the steps 1, 0.6, 0.36, 0.216 fail and 0.1296 passes.
    let (h, g) = exact2();
    let d = BoxQpOptions::default();
    let steps = [1.0, 0.6, 0.6 * 0.6, 0.6 * 0.6 * 0.6, 0.6 * 0.6 * 0.6 * 0.6];
    let strict = BoxQpOptions {
        armijo: 0.9,
        max_iterations: 1,
        ..d
    };
    let s = run2(g, [-1.0; 2], [1.0; 2], [0.0, 0.0], &strict);
    assert_eq!((s.status, s.iterations), (BoxQpStatus::IterationLimit, 1));
    assert!((s.x + g * steps[4]).amax() < 1e-15, "{}", s.x);
    // The test is "ratio ≥ armijo": the full step's ratio is exactly ½, so armijo = ½
    // accepts it.
    let half = BoxQpOptions {
        armijo: 0.5,
        max_iterations: 1,
        ..d
    };
    let s = run2(g, [-1.0; 2], [1.0; 2], [0.0, 0.0], &half);
    assert_eq!(s.x, -g);
    // Giving up below 0.3: the last step tried, 0.216, is kept.
    let limited = BoxQpOptions {
        min_step: 0.3,
        ..strict
    };
    let s = run2(g, [-1.0; 2], [1.0; 2], [0.0, 0.0], &limited);
    assert_eq!((s.status, s.iterations), (BoxQpStatus::LineSearchLimit, 1));
    assert!((s.x + g * steps[3]).amax() < 1e-15, "{}", s.x);
    // "Below" is strict: with a limit of exactly 0.1296 that step is still judged (and
    // passes); the limit is checked on each new step before its Armijo test.
    let edge = BoxQpOptions {
        min_step: steps[4],
        ..strict
    };
    let s = run2(g, [-1.0; 2], [1.0; 2], [0.0, 0.0], &edge);
    assert_eq!(s.status, BoxQpStatus::IterationLimit);
    assert!((s.x + g * steps[4]).amax() < 1e-15, "{}", s.x);
    // Run to the end, each iteration covers 0.1296 of the way left: the relative
    // improvement falls below 1e-8 after 64 iterations, 8e-5 short of the minimiser.
    let s = box_qp(
        &h,
        &g,
        &Vector2::repeat(-1.0),
        &Vector2::repeat(1.0),
        &Vector2::zeros(),
        &BoxQpOptions { armijo: 0.9, ..d },
    );
    assert_eq!(
        (s.status, s.iterations, s.factorizations),
        (BoxQpStatus::SmallImprovement, 64, 1),
        "{s:?}"
    );
    assert!((s.x + g).amax() < 1e-4, "{s:?}");
}

#[test]
fn degenerate_bounds_and_starts() {
    let d = BoxQpOptions::default();
    // Every component has one infinite bound, but not both: no Newton shortcut.
    let s = run2(
        Vector2::new(-1.0, 1.0),
        [f64::NEG_INFINITY, f64::NEG_INFINITY],
        [0.5, f64::INFINITY],
        [0.0, 0.0],
        &d,
    );
    assert_ne!(s.status, BoxQpStatus::Unconstrained);
    assert_eq!(s.x, Vector2::new(0.5, -1.0));
    assert_eq!(s.free, [false, true]);
    // A non-finite start is replaced by the projection of zero.
    let s = run2(
        Vector2::new(-0.5, 0.25),
        [f64::NEG_INFINITY, -1.0],
        [f64::INFINITY, 1.0],
        [f64::NAN, f64::INFINITY],
        &d,
    );
    assert!(s.status.is_success(), "{s:?}");
    assert_eq!(s.x, Vector2::new(0.5, -0.25));
    // A component on its bound with zero gradient is free (it may leave the bound).
    let s = run2(
        Vector2::new(0.0, -1.0),
        [0.0, -2.0],
        [1.0, 2.0],
        [0.0, 0.0],
        &d,
    );
    assert_eq!(s.x, Vector2::new(0.0, 1.0));
    assert_eq!(s.free, [true, true]);
    check_factor(&Matrix2::identity(), &s);
    // The same on an upper bound.
    let s = run2(
        Vector2::new(0.0, -1.0),
        [-1.0, -2.0],
        [0.0, 2.0],
        [0.0, 0.0],
        &d,
    );
    assert_eq!(s.x, Vector2::new(0.0, 1.0));
    assert_eq!(s.free, [true, true]);
}

#[test]
fn the_factor_follows_the_active_set() {
    // Starting from the interior of a box whose solution has active bounds, the active
    // set changes and the factor must be that of the final free set.
    let (h, g) = (spd4(), g4());
    let lo = Vector4::new(-0.2, -0.2, -0.2, -0.2);
    let hi = Vector4::new(0.2, 0.2, 0.2, 0.2);
    let s = box_qp(
        &h,
        &g,
        &lo,
        &hi,
        &Vector4::zeros(),
        &BoxQpOptions::default(),
    );
    assert!(s.status.is_success());
    check_factor(&h, &s);
    assert!(s.factorizations >= 2, "{s:?}");
    assert!(s.factorizations <= s.iterations);
    // solve_free is H_ff⁻¹ on the free block.
    let rhs = Vector4::new(1.0, 2.0, 3.0, 4.0);
    let y = s.solve_free(&rhs);
    let free: Vec<usize> = (0..4).filter(|&i| s.free[i]).collect();
    for &i in &free {
        let r: f64 = free.iter().map(|&j| h[(i, j)] * y[j]).sum();
        assert!((r - rhs[i]).abs() < 1e-12);
    }
    for i in (0..4).filter(|&i| !s.free[i]) {
        assert_eq!(y[i], 0.0);
    }
    assert!(!BoxQpStatus::NotPositiveDefinite.is_success());
    assert!(BoxQpStatus::NoDescent.is_success() && BoxQpStatus::AllClamped.is_success());
}
