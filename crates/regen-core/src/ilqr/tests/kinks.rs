//! Control breakpoints: optima on a kink and across one.

use super::*;

/// `x⁺ = x + u`, `l = s·c·|u − b| + ½ r (u − a)²` per step (`s = ±1`: a convex or a
/// concave kink at `b`), bounds `[−2, 2]`. The steps decouple, so the optimum is known:
/// for `s = 1`, `u* = b` when `r·|a − b| ≤ c`, else `a ∓ c/r` on `a`'s side.
struct KinkToy {
    n: usize,
    a: f64,
    b: f64,
    c: f64,
    r: f64,
    sign: f64,
    declared: bool,
}

impl KinkToy {
    /// `∂l/∂u`, left-sided at `u = b` unless `right`.
    fn slope(&self, u: f64, right: bool) -> f64 {
        let side = if u > self.b || (u == self.b && right) {
            1.0
        } else {
            -1.0
        };
        self.sign * self.c * side + self.r * (u - self.a)
    }
}

impl Problem<1, 1> for KinkToy {
    fn horizon(&self) -> usize {
        self.n
    }
    fn step(&self, _k: usize, x: &Vector1<f64>, u: &Vector1<f64>) -> Vector1<f64> {
        x + u
    }
    fn step_linearized(
        &self,
        k: usize,
        x: &Vector1<f64>,
        u: &Vector1<f64>,
    ) -> (Vector1<f64>, SMatrix<f64, 1, 1>, Vector1<f64>) {
        (
            self.step(k, x, u),
            SMatrix::<f64, 1, 1>::new(1.0),
            Vector1::new(1.0),
        )
    }
    fn running_cost(&self, _k: usize, _x: &Vector1<f64>, u: &Vector1<f64>) -> f64 {
        self.sign * self.c * (u[0] - self.b).abs() + 0.5 * self.r * (u[0] - self.a).powi(2)
    }
    fn running_expansion(
        &self,
        k: usize,
        x: &Vector1<f64>,
        u: &Vector1<f64>,
    ) -> RunningExpansion<1, 1> {
        self.running_expansion_side(k, x, u, [false])
    }
    fn running_expansion_side(
        &self,
        k: usize,
        x: &Vector1<f64>,
        u: &Vector1<f64>,
        right: [bool; 1],
    ) -> RunningExpansion<1, 1> {
        RunningExpansion {
            l: self.running_cost(k, x, u),
            lx: Vector1::zeros(),
            lu: Vector1::new(self.slope(u[0], right[0])),
            lxx: SMatrix::zeros(),
            luu: SMatrix::<f64, 1, 1>::new(self.r),
            lux: SMatrix::zeros(),
        }
    }
    fn terminal_cost(&self, _x: &Vector1<f64>) -> f64 {
        0.0
    }
    fn terminal_expansion(&self, _x: &Vector1<f64>) -> TerminalExpansion<1> {
        TerminalExpansion::zeros()
    }
    fn control_bounds(&self, _k: usize) -> (Vector1<f64>, Vector1<f64>) {
        (Vector1::new(-2.0), Vector1::new(2.0))
    }
    fn control_breakpoints(&self, _k: usize) -> [Option<f64>; 1] {
        [self.declared.then_some(self.b)]
    }
}

fn kink_toy(c: f64, sign: f64, declared: bool) -> KinkToy {
    KinkToy {
        n: 10,
        a: 0.8,
        b: 0.5,
        c,
        r: 1.0,
        sign,
        declared,
    }
}

/// Starts on both sides of the kink and on it.
fn kink_starts(p: &KinkToy) -> Vec<Vec<Vector1<f64>>> {
    [
        vec![Vector1::new(0.0); p.n],
        vec![Vector1::new(1.5); p.n],
        vec![Vector1::new(p.b); p.n],
    ]
    .into()
}

#[test]
fn an_optimum_on_a_kink_is_reached_exactly_in_a_few_iterations() {
    // r·|a − b| = 0.3 < c = 0.5: the optimum is the kink itself.
    let p = kink_toy(0.5, 1.0, true);
    for u0 in kink_starts(&p) {
        let sol = solve_allocating(&p, &Vector1::zeros(), &u0, &IlqrOptions::default()).unwrap();
        println!(
            "on the kink from {}: {:?} in {} iterations, |g| = {:e}",
            u0[0][0], sol.status, sol.iterations, sol.projected_gradient_norm
        );
        assert_eq!(sol.status, Status::Converged);
        assert!(sol.iterations <= 3, "{} iterations", sol.iterations);
        assert!(sol.u.iter().all(|u| u[0] == p.b), "{:?}", sol.u);
        assert!(
            sol.projected_gradient_norm == 0.0,
            "{}",
            sol.projected_gradient_norm
        );
        assert!(
            sol.gains.iter().all(|g| g[(0, 0)] == 0.0),
            "a control held on its kink has no feedback"
        );
    }
    // The same problem without the breakpoint declared: the one-sided Newton steps
    // overshoot the kink and never settle on it.
    let blind = kink_toy(0.5, 1.0, false);
    let sol = solve_allocating(
        &blind,
        &Vector1::zeros(),
        &vec![Vector1::new(0.0); blind.n],
        &IlqrOptions::default(),
    )
    .unwrap();
    println!(
        "undeclared: {:?} in {} iterations, |g| = {:e}",
        sol.status, sol.iterations, sol.projected_gradient_norm
    );
    assert!(sol.u.iter().any(|u| u[0] != blind.b));
}

#[test]
fn an_optimum_off_the_kink_is_reached_across_it() {
    // c = 0.1 < r·|a − b|: u* = a − c/r = 0.7, beyond the kink from u = 0.
    let p = kink_toy(0.1, 1.0, true);
    for u0 in kink_starts(&p) {
        let sol = solve_allocating(&p, &Vector1::zeros(), &u0, &IlqrOptions::default()).unwrap();
        println!(
            "off the kink from {}: {:?} in {} iterations",
            u0[0][0], sol.status, sol.iterations
        );
        assert_eq!(sol.status, Status::Converged);
        assert!(sol.iterations <= 4, "{} iterations", sol.iterations);
        assert!(
            sol.u.iter().all(|u| (u[0] - 0.7).abs() < 1e-12),
            "{:?}",
            sol.u
        );
        assert!(sol.projected_gradient_norm < 1e-12);
    }
    // A concave kink (a local maximum of l in u): started on it, both sides descend and
    // the solver takes the better one, u = a + c = 0.9 (l = −0.005) over a − c = 0.7 (0.02).
    let p = kink_toy(0.1, -1.0, true);
    let sol = solve_allocating(
        &p,
        &Vector1::zeros(),
        &vec![Vector1::new(p.b); p.n],
        &IlqrOptions::default(),
    )
    .unwrap();
    assert_eq!(sol.status, Status::Converged);
    assert!(
        sol.u.iter().all(|u| (u[0] - 0.9).abs() < 1e-12),
        "{:?}",
        sol.u
    );
}
