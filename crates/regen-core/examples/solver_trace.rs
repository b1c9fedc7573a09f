//! Why a plan takes the iterations it takes: the default reach plan from rest to π/3
//! (`bounds.u1[1]`), traced.
//!
//! `cargo run --release -p regen-core --example solver_trace [COND [ITER [MODE]]]`
//! (COND: FSVD, VSFD, VSVD, default VSVD; ITER default 15; MODE off, tail or always, the
//! solver's `second_order`, default off). Prints:
//!
//! 1. every iteration: cost, gap to a tightly converged optimum, step `α`, `μ`,
//!    actual/predicted reduction, projected gradient, controls on a bound and on a kink,
//!    and the steps with second-order terms;
//! 2. along the step of iteration ITER: the Gauss–Newton model's curvature `dᵀH_GN d`, the
//!    true `dᵀH d` (central differences of `J` along `d`), and the dropped second-order
//!    term `Σ_k λ_{k+1}ᵀ F''[δz_k, δz_k]` (central differences of `F` along the linearised
//!    trajectory): GN + dropped term = true, and `c = H_GN/H` gives actual/predicted
//!    `2 − 1/c` for a full step;
//! 3. at the tight optimum, the reduced Hessian on the strictly free controls: its
//!    extreme eigenvalues and the generalised eigenvalues of `(H, H_GN)` (1 where
//!    Gauss–Newton is exact).

use nalgebra::{DMatrix, DVector, SVector, Vector3};
use regen_core::condition::Condition;
use regen_core::ilqr::{
    self, IlqrOptions, IterationInfo, Problem, SecondOrder, Workspace, cost_gradient,
};
use regen_core::models::maccepa::State;
use regen_core::reach::ReachSetup;

type U = Vector3<f64>;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cond = Condition::from_name(args.get(1).map_or("VSVD", |s| s.as_str())).unwrap();
    let at: usize = args.get(2).map_or(15, |s| s.parse().unwrap());
    let mode = match args.get(3).map_or("off", |s| s.as_str()) {
        "tail" => SecondOrder::Tail,
        "always" => SecondOrder::Always,
        _ => SecondOrder::Off,
    };
    let setup = ReachSetup::default();
    let target = setup.bounds.u1[1];
    let problem = setup.problem(cond, target, 0.0).unwrap();
    let x0 = setup.x0();
    let u0 = setup.initial_controls(cond, target).unwrap();
    let n = problem.horizon();
    let opts = IlqrOptions {
        second_order: mode,
        ..setup.solver.ilqr.clone()
    };
    let solve = |o: &IlqrOptions, u: &[U]| {
        ilqr::solve(&problem, &x0, u, o, &mut Workspace::new(n)).unwrap()
    };

    let tight = IlqrOptions {
        tol_cost_rel: 0.0,
        tol_grad: 1e-12,
        max_iterations: 2000,
        second_order: SecondOrder::Off,
        ..opts.clone()
    };
    let best = solve(&tight, &u0);
    let j_star = best.cost;
    println!(
        "tight Gauss–Newton solve: {:?}, {} iterations, J* = {:.15e}, |g| = {:.1e}",
        best.status, best.iterations, j_star, best.projected_gradient_norm
    );
    let mut infos: Vec<IterationInfo> = Vec::new();
    let sol = ilqr::solve_observed(
        &problem,
        &x0,
        &u0,
        &opts,
        &mut Workspace::new(n),
        &mut |i| {
            infos.push(*i);
            true
        },
    )
    .unwrap();
    println!(
        "{mode:?} solve: {:?}, {} iterations, J = {:.15e}, (J − J*)/J* = {:.2e}",
        sol.status,
        sol.iterations,
        sol.cost,
        (sol.cost - j_star) / j_star
    );
    println!("  it        cost      gap       α        μ  act/pred      |g| bound kink 2nd");
    for info in &infos {
        let s = solve(
            &IlqrOptions {
                max_iterations: info.iteration,
                ..opts.clone()
            },
            &u0,
        );
        let (bound, kink) = active_set(&problem, &s.u);
        println!(
            "{:4} {:11.6} {:8.2e} {:7.3} {:8.2e} {:9.3} {:8.2e} {:5} {:4} {:3}",
            info.iteration,
            info.cost,
            info.cost - j_star,
            info.step,
            info.regularization,
            info.actual_reduction / info.expected_reduction,
            info.projected_gradient,
            bound,
            kink,
            info.second_order_steps
        );
    }

    // 2. Curvature along the step of iteration `at` (from the iterate after `at − 1`).
    if at >= 1 && at <= infos.len() {
        let upto = |m: usize| {
            solve(
                &IlqrOptions {
                    max_iterations: m,
                    ..opts.clone()
                },
                &u0,
            )
        };
        let (a, b) = (upto(at - 1), upto(at));
        let d: Vec<U> = a.u.iter().zip(&b.u).map(|(p, q)| q - p).collect();
        let (j0, g) = cost_gradient(&problem, &x0, &a.u).unwrap();
        let gd: f64 = g.iter().zip(&d).map(|(g, d)| g.dot(d)).sum();
        let mut xs = vec![x0];
        for k in 0..n {
            xs.push(problem.step(k, &xs[k], &a.u[k]));
        }
        let mut lam = vec![SVector::<f64, 6>::zeros(); n + 1];
        lam[n] = problem.terminal_expansion(&xs[n]).lx;
        for k in (0..n).rev() {
            let (_, fx, _) = problem.step_linearized(k, &xs[k], &a.u[k]);
            lam[k] = problem.running_expansion(k, &xs[k], &a.u[k]).lx + fx.tr_mul(&lam[k + 1]);
        }
        let mut dx = State::zeros();
        let (mut h_gn, mut h_dyn) = (0.0, 0.0);
        for k in 0..n {
            let e = problem.running_expansion(k, &xs[k], &a.u[k]);
            h_gn +=
                dx.dot(&(e.lxx * dx)) + 2.0 * d[k].dot(&(e.lux * dx)) + d[k].dot(&(e.luu * d[k]));
            let t = 1e-3;
            let fp = problem.step(k, &(xs[k] + dx * t), &(a.u[k] + d[k] * t));
            let fm = problem.step(k, &(xs[k] - dx * t), &(a.u[k] - d[k] * t));
            let f0 = problem.step(k, &xs[k], &a.u[k]);
            h_dyn += lam[k + 1].dot(&((fp - f0 * 2.0 + fm) / (t * t)));
            let (_, fx, fu) = problem.step_linearized(k, &xs[k], &a.u[k]);
            dx = fx * dx + fu * d[k];
        }
        h_gn += dx.dot(&(problem.terminal_expansion(&xs[n]).lxx * dx));
        let jt = |t: f64| {
            let u: Vec<U> = a.u.iter().zip(&d).map(|(u, d)| u + d * t).collect();
            cost_gradient(&problem, &x0, &u).unwrap().0
        };
        println!(
            "\nalong the step of iteration {at} (α = {}):",
            infos[at - 1].step
        );
        println!("  gᵀd = {gd:.6e}, dᵀH_GN d = {h_gn:.6e}, Σλᵀ F''[δz, δz] = {h_dyn:.6e}");
        for t in [1e-3, 1e-2, 1e-1] {
            let h = (jt(t) - 2.0 * j0 + jt(-t)) / (t * t);
            println!(
                "  true dᵀH d (t = {t:.0e}) = {h:.6e}; GN + dropped = {:.6e}; c = H_GN/H = {:.3}",
                h_gn + h_dyn,
                h_gn / h
            );
        }
    }

    // 3. The reduced Hessian at the tight optimum on the strictly free controls.
    let mut free = Vec::new();
    for k in 0..n {
        let (lo, hi) = problem.control_bounds(k);
        for i in 0..3 {
            let v = best.u[k][i];
            if lo[i] < hi[i] && v > lo[i] && v < hi[i] {
                free.push((k, i));
            }
        }
    }
    let m = free.len();
    let grad = |u: &[U]| {
        let g = cost_gradient(&problem, &x0, u).unwrap().1;
        DVector::from_iterator(m, free.iter().map(|&(k, i)| g[k][i]))
    };
    let mut ht = DMatrix::<f64>::zeros(m, m);
    for (c, &(k, i)) in free.iter().enumerate() {
        let h = 1e-6;
        let (mut up, mut um) = (best.u.clone(), best.u.clone());
        // One-sided away from a kink close by (the one-sided slopes differ there).
        let near = problem.control_breakpoints(k)[i].filter(|b| (best.u[k][i] - b).abs() < 1e-5);
        let col = match near {
            Some(b) if best.u[k][i] > b => {
                up[k][i] += h;
                (grad(&up) - grad(&best.u)) / h
            }
            Some(_) => {
                um[k][i] -= h;
                (grad(&best.u) - grad(&um)) / h
            }
            None => {
                up[k][i] += h;
                um[k][i] -= h;
                (grad(&up) - grad(&um)) / (2.0 * h)
            }
        };
        ht.set_column(c, &col);
    }
    let ht = (&ht + ht.transpose()) * 0.5;
    // Gauss–Newton: Σ_k δz_kᵀ ∇²l δz_k + δx_Nᵀ ∇²φ δx_N over the linearised sensitivities.
    let mut xs = vec![x0];
    let mut jac = Vec::new();
    for k in 0..n {
        let (x1, fx, fu) = problem.step_linearized(k, &xs[k], &best.u[k]);
        xs.push(x1);
        jac.push((fx, fu));
    }
    let mut dx = vec![vec![State::zeros(); n + 1]; m];
    for (c, &(kc, ic)) in free.iter().enumerate() {
        for k in kc..n {
            let mut du = U::zeros();
            if k == kc {
                du[ic] = 1.0;
            }
            dx[c][k + 1] = jac[k].0 * dx[c][k] + jac[k].1 * du;
        }
    }
    let exp: Vec<_> = (0..n)
        .map(|k| problem.running_expansion(k, &xs[k], &best.u[k]))
        .collect();
    let lxx_n = problem.terminal_expansion(&xs[n]).lxx;
    let mut hg = DMatrix::<f64>::zeros(m, m);
    for a in 0..m {
        for b in a..m {
            let mut v = dx[a][n].dot(&(lxx_n * dx[b][n]));
            for (k, e) in exp.iter().enumerate() {
                let unit = |c: usize| {
                    let mut du = U::zeros();
                    if free[c].0 == k {
                        du[free[c].1] = 1.0;
                    }
                    du
                };
                let (ua, ub) = (unit(a), unit(b));
                v += dx[a][k].dot(&(e.lxx * dx[b][k]))
                    + ua.dot(&(e.lux * dx[b][k]))
                    + ub.dot(&(e.lux * dx[a][k]))
                    + ua.dot(&(e.luu * ub));
            }
            hg[(a, b)] = v;
            hg[(b, a)] = v;
        }
    }
    let sorted = |v: DVector<f64>| {
        let mut v: Vec<f64> = v.iter().copied().collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let et = sorted(ht.clone().symmetric_eigen().eigenvalues);
    let eg = hg.clone().symmetric_eigen();
    let ginv = &eg.eigenvectors
        * DMatrix::from_diagonal(&eg.eigenvalues.map(|l| 1.0 / l.max(1e-14).sqrt()))
        * eg.eigenvectors.transpose();
    let ratio = sorted((&ginv * &ht * &ginv).symmetric_eigen().eigenvalues);
    println!("\nat the optimum, {m} strictly free controls:");
    println!(
        "  eigenvalues of H: {:.2e} … {:.2e} (condition {:.1e})",
        et[0],
        et[m - 1],
        et[m - 1] / et[0]
    );
    let below = |x: f64| ratio.iter().filter(|&&r| r < x).count();
    println!(
        "  generalised eigenvalues of (H, H_GN): {:.3} … {:.3}; below 0.5: {}, below 0.9: {}, \
         below 0.99: {}",
        ratio[0],
        ratio[m - 1],
        below(0.5),
        below(0.9),
        below(0.99)
    );
}

/// Controls on a bound (not fixed), and on a breakpoint.
fn active_set<P: Problem<6, 3>>(p: &P, u: &[U]) -> (usize, usize) {
    let (mut bound, mut kink) = (0, 0);
    for (k, u) in u.iter().enumerate() {
        let (lo, hi) = p.control_bounds(k);
        let bp = p.control_breakpoints(k);
        for i in 0..3 {
            if lo[i] < hi[i] && (u[i] == lo[i] || u[i] == hi[i]) {
                bound += 1;
            }
            if bp[i] == Some(u[i]) {
                kink += 1;
            }
        }
    }
    (bound, kink)
}
