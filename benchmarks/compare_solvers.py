#!/usr/bin/env python
"""Independent-solver benchmark: regendamp's iLQR against CasADi + IPOPT on the same problems.

Run:  python benchmarks/compare_solvers.py [--repeats N] [--out FILE] [--with-kink] [--only TEXT ...] [--list]

Needs the `bench` extra (`pip install -e '.[bench]'`, i.e. casadi >= 3.6); without casadi
the script says so and exits 2. It exits 1 if IPOPT fails on a problem (cold or warm
start), 0 otherwise. The project's goals are reported, never enforced:

  * regendamp's cost at most 1e-5 relative above IPOPT's, (J_regen − J_ipopt)/|J_ipopt|;
  * at most 1e-6 above the cost IPOPT reaches when started from regendamp's solution;
  * regendamp at least 100× faster per solve (median of `--repeats` solves each).

Problems
--------
* The pendulum study (docs/MODEL.md §3) from `PendulumSetup.default()`: the `hybrid`,
  `dynamic` and `regenerative` cases. regendamp side: `_core.pendulum_run([setup],
  [case], 1)`: one exact solve from each of the configured starts (u3 = 0.5, 0, 1; the
  best is kept), with the hybrid kink at u_r handled as a breakpoint by the solver; its
  reported J is the cost of the executed controls on the exact problem, and its time
  covers all the starts.
* MACCEPA-VD reaching (docs/MODEL.md §4) from `ReachSetup.default()`: from rest
  x0 = (0, 0, 0, π/6, 0, 0) to q* = π/3, π/6 and −π/4, for VSVD, FSVD and VSFD.
  regendamp side: `_core.reach_plan_many(setup, condition, x0[None], [q*], 1)`.
* The cost terms on the model's powers (docs/MODEL.md §7.5, costs/energy.rs): the same
  reaching problems for VSVD and VSFD, q* = π/3 and −π/4, with the packaged cost variants
  `regeneration` (w3 = 0, w_rege = 1000: −w_rege·P_rege(u3, q̇)), `positive_work` (w2 = 0,
  w_pos = 200: w_pos·(max(P_in1, 0) + max(P_in2, 0)), P_in1 = τ_s·θ̇1, P_in2 = F_s·r·θ̇2,
  smoothing [1e-5, 1e-6, 1e-7, 0], three starts) and `both`, laid over `ReachSetup.default()` with
  `.replace(...)` (names `reach+VARIANT/...`). IPOPT gets exact epigraphs of both kinks:
  P_rege = alpha·d2_bar·min(u3/u_r, (1 − u3)/(1 − u_r))·q̇² enters with the weight
  −w_rege·alpha·d2_bar·q̇² ≤ 0, so the pendulum's hypograph argument below holds unchanged
  (with u3 fixed, VSFD, the term is smooth and kept as it is); max(P, 0) with w_pos ≥ 0 is
  replaced by s ≥ P, s ≥ 0 and w_pos·s. Besides the cold start and the two starts from
  regendamp's point, IPOPT is started from two more constant controls (u2 at its upper
  bound with u3 = 0.2, u2 at its lower bound with u3 = 0.8, clamped; the pendulum: u3 = 0
  and 1); "J IPOPT best" is the best re-simulated cost over all starts, and the controls
  of that plan are also costed in regendamp's own model (`rd.plan` on the exact problem
  with zero iterations from those controls), which must give the same J.

regendamp runs single-threaded (`threads = 1`), one problem per call; its time is the wall
time of that Python call (it includes the conversion of the set-up dict, a one-thread
rayon pool, and for the pendulum the open-loop execution and metrics: about 0.1 ms in
all, counted against regendamp). Times are medians of `--repeats` calls after one
untimed warm-up call, for both solvers; the "(CPU)" column is the speed-up in process CPU
time (both solvers are single-threaded here), less sensitive to other load on the machine.

The CasADi formulation (what a careful user would write)
--------------------------------------------------------
* Direct multiple shooting: variables X_0 … X_N (X_0 fixed to x0 by equal bounds) and the
  free control components U_0 … U_{N−1}, ordered stage by stage; the defects
  X_{k+1} − F(X_k, U_k) = 0, where F is the SAME discretisation as the core's: classical
  RK4 with the control held over the interval and `substeps` RK4 steps per interval
  (pendulum 4, MACCEPA 5, from the experiment files).
* Cost J = Σ_{k<N} dt·l(X_k, U_k) + w_T (q_N − q*)², the running cost taken at the interval
  start as in the core (docs/MODEL.md §6); w_T = 0 in both experiment files.
* Control bounds as in the core; a fixed control component (pendulum: u1 = π/3; FSVD:
  u1 = q*, u2 = π/6; VSFD: u3 = 0.5) is eliminated (substituted as a constant) rather than
  passed as lo = hi. The w4·uᵀu term of the reaching cost still counts the fixed ones.
* Everything is built from SX expressions (the RK4 map is inlined), `expand=True`, exact
  Hessian of the Lagrangian (`hessian_approximation = exact`), MUMPS,
  tol = constr_viol_tol = compl_inf_tol = 1e-10, acceptable_tol = 1e-9, max_iter 3000,
  `bound_relax_factor = 0` (IPOPT's default relaxes every bound by 1e-8, which would let
  it solve a slightly larger problem than the core's), print_level 0. The NLP solver is
  built once per problem, outside the timing; the timed region is the whole solver call.
* Cold start: the same initial controls as regendamp's (pendulum u2 = u3 = 0.5; reaching
  the fixed-impedance strategy u = (q*, π/6, 0.5) clamped to the condition's bounds), and
  the states obtained by simulating them.
* Warm start: primal point = regendamp's states and controls (and s below), with
  `mu_init = 1e-9`, `bound_push = bound_frac = 1e-12` so that IPOPT starts AT that point
  instead of being pushed into the interior (table column "J IPOPT warm"). It answers "is
  regendamp's solution a local optimum of the exact problem, to what precision?". The
  same start with the cold-start options (mu_init = 0.1) is also run (CSV column
  `J_ipopt_warm_default`, and the detail lines): its first barrier iterations move the
  point, so it may leave regendamp's basin for another local minimum — on these
  non-convex problems that happens (pendulum hybrid, VSFD q* = −π/4).
* The hybrid duty cycles (docs/MODEL.md §1) are written exactly with `fmin`/`fmax`: the command
  saturated to [0, 1], ramp = fmax(u − u_r, 0), D_r = (u − ramp)/u_r, D_d = ramp/(1 − u_r),
  d = d2_bar·D_r + alpha·d3_bar·D_d, P0 = alpha·d2_bar·(D_r − D_d). When the two slopes of
  d agree (d2_bar/u_r = alpha·d3_bar/(1 − u_r), as for the pendulum: 50 = 50), d(u) is
  linear and is written as the line; otherwise (MACCEPA, 0.0309 vs 0.0369) the fmax kink
  stays in the dynamics — there is no exact smooth rewrite of a kink inside an ODE short
  of a complementarity constraint, and IPOPT copes with this mild convex kink.
* Pendulum hybrid case, exact smooth reformulation of P_rege (epigraph). On [0, 1],
  D_r − D_d = min(u/u_r, (1 − u)/(1 − u_r)) (check: u ≤ u_r gives u/u_r ≤ 1 ≤ (1 − u)/(1 − u_r);
  above u_r the other way round). The cost contains −w4·alpha·d2_bar·q̇_k²·(D_r − D_d)(u3_k),
  whose coefficient −w4·alpha·d2_bar·q̇_k² is ≤ 0 because w4 ≥ 0 (the core rejects a negative
  weight), alpha ≥ 0, d2_bar > 0 and q̇² ≥ 0. Minimising the cost therefore maximises the
  min; replacing it by a variable s_k with s_k ≤ u3_k/u_r, s_k ≤ (1 − u3_k)/(1 − u_r),
  0 ≤ s_k ≤ 1 gives the same optimal value and controls (s_k = min(…) wherever q̇_k ≠ 0;
  where q̇_k = 0, e.g. at k = 0, s_k is cost-free and its value irrelevant; the bounds keep
  it bounded). The script checks the sign argument at run time and falls back to the
  fmin form if it does not hold. The reported J_ipopt is always the exact cost (fmin
  form) of IPOPT's controls, re-simulated. `--with-kink` adds a row that solves the
  hybrid case with the raw fmin/fmax cost, to show what IPOPT does on the kink.
* Costs in the table are all "cost of these controls on the exact problem": the controls
  are re-simulated by the CasADi RK4 map from x0 and the exact running cost is summed (for
  IPOPT's solutions this differs from its objective only by the 1e-10 defects).

Sanity check
------------
regendamp's controls are evaluated in the CasADi cost (re-simulation as above) and
compared with regendamp's own J (`check` column, relative) and states (`dx` column, max
abs). They must agree to ~1e-9; if not, the two formulations are not the same problem.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

TARGET_COLD = 1e-5
TARGET_WARM = 1e-6
TARGET_SPEEDUP = 100.0
CHECK_TOL = 1e-9
# Packaged cost variants (experiments/variants/) with the power terms: w_rege, w_pos, both.
ENERGY_VARIANTS = ("regeneration", "positive_work", "both")

IPOPT_OPTIONS: dict[str, Any] = {
    "hessian_approximation": "exact",
    "linear_solver": "mumps",
    "tol": 1e-10,
    "acceptable_tol": 1e-9,
    "constr_viol_tol": 1e-10,
    "compl_inf_tol": 1e-10,
    "max_iter": 3000,
    "bound_relax_factor": 0.0,
    "print_level": 0,
    "sb": "yes",
}
WARM_OPTIONS: dict[str, Any] = {"mu_init": 1e-9, "bound_push": 1e-12, "bound_frac": 1e-12}


# ---------------------------------------------------------------- problem definitions


@dataclass
class Problem:
    """One optimal control problem, in CasADi terms and as regendamp solves it."""

    name: str
    x0: np.ndarray
    horizon: int
    dt: float
    substeps: int
    lo: np.ndarray  # (3,), lo == hi fixes a component
    hi: np.ndarray
    u_init: np.ndarray  # (3,), the starting controls (regendamp's)
    dynamics: Callable[[Any, Any], Any]  # (x, u) -> ẋ, CasADi SX
    running: Callable[[Any, Any], Any]  # (x, u) -> l(x, u), exact, per unit time
    terminal: Callable[[Any], Any]  # x -> φ(x)
    regen: Callable[[], dict[str, Any]]  # one regendamp solve
    # Epigraph form (pendulum hybrid, reaching with w_rege or w_pos): per stage `epi_dim`
    # auxiliaries s in [epi_lo, epi_hi], the running cost with s in place of the kinked
    # terms, the constraints g(x, u, s) <= 0, and s at given states (N+1, nx) and controls
    # (N, 3) (the exact values of the terms they stand for: a feasible start).
    running_epi: Callable[[Any, Any, Any], Any] | None = None
    epi_constraints: Callable[[Any, Any, Any], list[Any]] | None = None
    epi_init: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None  # -> (N, epi_dim)
    epi_dim: int = 0
    epi_lo: tuple[float, ...] = ()
    epi_hi: tuple[float, ...] = ()
    # Further cold starts (constant controls, clamped to the bounds), untimed: J_ipopt_best
    # is the best over these, the cold start and the two starts from regendamp's solution.
    extra_starts: list[np.ndarray] = field(default_factory=list)
    # The cost of given controls (N, 3) in regendamp's own model (None: not available).
    model_cost: Callable[[np.ndarray], float] | None = None
    notes: list[str] = field(default_factory=list)


def hybrid_terms(ca: Any, u: Any, d2: float, d3: float, alpha: float, u_r: float) -> tuple[Any, Any]:
    """d(u) and P0(u) of the hybrid module, exactly as docs/MODEL.md §1 (u saturated to [0, 1])."""
    u = ca.fmin(ca.fmax(u, 0.0), 1.0)
    ramp = ca.fmax(u - u_r, 0.0)
    d_r = (u - ramp) / u_r
    d_d = ramp / (1.0 - u_r)
    slope_lo, slope_hi = d2 / u_r, alpha * d3 / (1.0 - u_r)
    if abs(slope_lo - slope_hi) <= 1e-14 * max(abs(slope_lo), abs(slope_hi)):
        d = slope_lo * u  # both pieces lie on one line: exact and smooth
    else:
        d = d2 * d_r + alpha * d3 * d_d
    return d, alpha * d2 * (d_r - d_d)


def damper_terms(ca: Any, scheme: str, u: Any, d2: float, d3: float, alpha: float, u_r: float) -> tuple[Any, Any]:
    """(d, P0) of a scheme for command u; P_rege = P0·q̇²."""
    if scheme == "hybrid":
        return hybrid_terms(ca, u, d2, d3, alpha, u_r)
    us = ca.fmin(ca.fmax(u, 0.0), 1.0)
    if scheme == "dynamic":
        return d3 * us, 0.0 * us
    if scheme == "regenerative":
        return d2 * us, alpha * d2 * us
    raise ValueError(f"unsupported scheme {scheme!r}")


def rege_min(u3: np.ndarray, u_r: float) -> np.ndarray:
    """D_r − D_d = min(u/u_r, (1 − u)/(1 − u_r)) of the exact hybrid module, u saturated to [0, 1]."""
    u3 = np.clip(u3, 0.0, 1.0)
    return np.minimum(u3 / u_r, (1.0 - u3) / (1.0 - u_r))


def rege_epigraph(u3: Any, s: Any, u_r: float) -> list[Any]:
    """s ≤ u3/u_r and s ≤ (1 − u3)/(1 − u_r), as g ≤ 0: the hypograph of the concave min."""
    return [s - u3 / u_r, s - (1.0 - u3) / (1.0 - u_r)]


def _fields(setup: Any) -> Any:
    """A set-up's fields as attributes (`cfg.plant.m`), from its dict."""
    from types import SimpleNamespace

    def ns(v: Any) -> Any:
        return SimpleNamespace(**{k: ns(x) for k, x in v.items()}) if isinstance(v, dict) else v

    return ns(setup.to_dict())


def pendulum_problems(ca: Any, cases: tuple[str, ...], *, with_kink: bool) -> list[Problem]:
    from regendamp import PendulumSetup, _core

    study = PendulumSetup.default()
    cfg = _fields(study)
    pl, dm, task, w = cfg.plant, cfg.damper, cfg.task, cfg.weights
    u_r = dm.d2_bar / dm.d3_bar if dm.u_r == "linear" else float(dm.u_r)
    n = round(task.tf / task.dt)
    inertia = pl.m * pl.l**2
    lo = np.array([task.u1, cfg.bounds.u2[0], cfg.bounds.u3[0]])
    hi = np.array([task.u1, cfg.bounds.u2[1], cfg.bounds.u3[1]])
    u_init = np.clip([task.u1, cfg.initial.u2, cfg.initial.u3[0]], lo, hi)  # the first of regendamp's starts
    qs = task.target
    out = []
    for case in cases:

        def dynamics(x: Any, u: Any, case: str = case) -> Any:
            d, _ = damper_terms(ca, case, u[2], dm.d2_bar, dm.d3_bar, dm.alpha, u_r)
            acc = (pl.k_max * u[1] * (u[0] - x[0]) - (pl.b + d) * x[1]) / inertia
            return ca.vertcat(x[1], acc)

        def base(x: Any, u: Any) -> Any:
            return w.w1 * (x[0] - qs) ** 2 + w.w2 * (u[0] - qs) ** 2 + w.w3 * u[1] ** 2

        def running(x: Any, u: Any, case: str = case) -> Any:
            _, p0 = damper_terms(ca, case, u[2], dm.d2_bar, dm.d3_bar, dm.alpha, u_r)
            return base(x, u) - w.w4 * p0 * x[1] ** 2

        def terminal(x: Any) -> Any:
            return w.terminal * (x[0] - qs) ** 2

        def regen(case: str = case) -> dict[str, Any]:
            return _core.pendulum_run([study], [case], 1)[0]

        prob = Problem(
            name=f"pendulum/{case}",
            x0=np.array([task.q0, 0.0]),
            horizon=n,
            dt=task.dt,
            substeps=task.substeps,
            lo=lo,
            hi=hi,
            u_init=u_init,
            dynamics=dynamics,
            running=running,
            terminal=terminal,
            regen=regen,
            extra_starts=[np.clip([task.u1, cfg.initial.u2, u3], lo, hi) for u3 in cfg.initial.u3[1:]],
        )
        # Epigraph form of the hybrid P_rege: valid when its weight −w4·alpha·d2·q̇² is ≤ 0.
        if case == "hybrid" and w.w4 >= 0 and dm.alpha >= 0 and dm.d2_bar > 0:
            c = w.w4 * dm.alpha * dm.d2_bar

            def running_epi(x: Any, u: Any, s: Any, c: float = c) -> Any:
                return base(x, u) - c * s[0] * x[1] ** 2

            def epi_constraints(x: Any, u: Any, s: Any) -> list[Any]:
                return rege_epigraph(u[2], s[0], u_r)

            def epi_init(states: np.ndarray, controls: np.ndarray) -> np.ndarray:
                return rege_min(controls[:, 2], u_r)[:, None]

            if with_kink:  # diagnostic: the same case with the raw fmin/fmax cost
                out.append(dataclasses.replace(prob, name="pendulum/hybrid[fmin]", notes=["fmin/fmax cost"]))
            prob = dataclasses.replace(
                prob,
                running_epi=running_epi,
                epi_constraints=epi_constraints,
                epi_init=epi_init,
                epi_dim=1,
                epi_lo=(0.0,),
                epi_hi=(1.0,),
                notes=["epigraph"],
            )
            out.insert(len(out) - 1 if with_kink else len(out), prob)
            continue
        out.append(prob)
    return out


def variant_fields(name: str) -> dict[str, Any]:
    """The fields a packaged cost variant (experiments/variants/NAME.toml) sets, flattened."""
    import tomllib

    from regendamp import _core

    def flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in d.items():
            out.update(flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
        return out

    return flat(tomllib.loads(_core.PACKAGED[f"variants/{name}"]))


def reach_problems(
    ca: Any, conditions: tuple[str, ...], targets: tuple[float, ...], variant: str | None = None
) -> list[Problem]:
    """Reaching problems of the packaged set-up, or of it with a packaged cost variant's fields."""
    import regendamp as rd
    from regendamp import ReachSetup, _core, damping

    setup = ReachSetup.default()
    if variant is not None:
        setup = setup.replace(variant_fields(variant))
    cfg = _fields(setup)
    p, task, w, b = cfg.plant, cfg.task, cfg.weights, cfg.bounds
    module = damping(setup, [0.5])
    d2, d3, alpha = module["d2_bar"], module["d3_bar"], module["alpha"]
    u_r = d2 / d3 if cfg.damper.u_r == "linear" else float(cfg.damper.u_r)
    scheme = cfg.damper.scheme
    x0 = np.array([0.0, 0.0, 0.0, math.pi / 6, 0.0, 0.0])
    bc, d0 = p.b_lever * p.c_lever, abs(p.c_lever - p.b_lever)
    # The planning plant: [plant] with the damper's rotor reflected at the gear ratio n_d
    # (docs/MODEL.md §4.7); for the packaged set-up (n_d = plant_includes_rotor_at) exactly [plant].
    dt_ = cfg.damper.drivetrain
    n2 = cfg.damper.circuit.n_d**2 - dt_.plant_includes_rotor_at**2
    inertia = p.inertia + n2 * dt_.rotor_inertia
    friction = p.friction + n2 * dt_.rotor_friction
    w_rege, w_pos = float(getattr(w, "w_rege", 0.0)), float(getattr(w, "w_pos", 0.0))
    terminal_rest = float(getattr(w, "terminal_rest", 0.0))
    c_rege = alpha * d2  # P_rege = c_rege·(D_r − D_d)(u3)·q̇² for the hybrid scheme
    # An evaluator of any controls' cost in regendamp's own model: the exact problem
    # (no smoothing stage) started from them; the first entry of its cost history is the
    # start's cost (one iteration, the fewest the set-up's validation allows: it refuses 0).
    evaluator = setup.replace({"solver.smoothing": [0.0], "solver.ilqr.max_iterations": 1})

    def spring(x: Any) -> tuple[Any, Any]:
        phi = x[2] - x[0]
        a = ca.sqrt(p.b_lever**2 + p.c_lever**2 - 2.0 * bc * ca.cos(phi))
        g = p.r_drum * x[3] - d0
        torque = p.kappa * bc * ca.sin(phi) * (1.0 + g / a)
        return p.kappa * (a + g), torque

    def servo_powers(x: Any) -> tuple[Any, Any]:
        """P_in1 = τ_s·θ̇1, P_in2 = F_s·r·θ̇2 (costs/energy.rs)."""
        f_s, torque = spring(x)
        return torque * x[4], f_s * p.r_drum * x[5]

    xs_ = ca.SX.sym("x", 6)
    powers_fn = ca.Function("P_in", [xs_], [ca.vertcat(*servo_powers(xs_))])

    def dynamics(x: Any, u: Any) -> Any:
        _, torque = spring(x)
        d, _ = damper_terms(ca, scheme, u[2], d2, d3, alpha, u_r)
        beta = p.beta
        return ca.vertcat(
            x[1],
            (torque - (d + friction) * x[1] - p.tau_ext) / inertia,
            x[4],
            x[5],
            beta**2 * (u[0] - x[2]) - 2.0 * beta * x[4],
            beta**2 * (u[1] - x[3]) - 2.0 * beta * x[5],
        )

    out = []
    for cond in conditions:
        for qs in targets:
            lo = np.array([b.u1[0], b.u2[0], b.u3[0]])
            hi = np.array([b.u1[1], b.u2[1], b.u3[1]])
            if cond not in ("VSFD", "VSVD"):  # fixed stiffness
                lo[0] = hi[0] = min(max(qs, b.u1[0]), b.u1[1])
                lo[1] = hi[1] = cfg.fixed.u2
            if cond not in ("FSVD", "VSVD"):  # fixed damping
                lo[2] = hi[2] = cfg.fixed.u3
            u_init = np.clip([qs, cfg.fixed.u2, cfg.fixed.u3], lo, hi)
            # Further starts: the other ends of the free channels' ranges.
            extra = []
            for cand in ([qs, b.u2[1], 0.2], [qs, b.u2[0], 0.8]):
                c = np.clip(cand, lo, hi)
                if all(np.max(np.abs(c - e)) > 1e-12 for e in [u_init, *extra]):
                    extra.append(c)

            def base(x: Any, u: Any, qs: float = qs) -> Any:
                f_s, _ = spring(x)
                return (
                    w.w1 * (x[0] - qs) ** 2
                    + w.w2 * f_s**2
                    + w.w3 * (u[2] - w.u3_ref) ** 2
                    + w.w4 * (u[0] ** 2 + u[1] ** 2 + u[2] ** 2)
                )

            def rege_exact(x: Any, u: Any) -> Any:
                _, p0 = damper_terms(ca, scheme, u[2], d2, d3, alpha, u_r)
                return -w_rege * p0 * x[1] ** 2

            def pos_exact(x: Any) -> Any:
                p1, p2 = servo_powers(x)
                return w_pos * (ca.fmax(p1, 0.0) + ca.fmax(p2, 0.0))

            def running(x: Any, u: Any, base: Any = base) -> Any:
                val = base(x, u)
                if w_rege != 0.0:
                    val = val + rege_exact(x, u)
                if w_pos != 0.0:
                    val = val + pos_exact(x)
                return val

            def terminal(x: Any, qs: float = qs) -> Any:
                return w.terminal * (x[0] - qs) ** 2 + terminal_rest * (x[1] ** 2 + x[4] ** 2 + x[5] ** 2)

            def regen(cond: str = cond, qs: float = qs) -> dict[str, Any]:
                return _core.reach_plan_many(setup, cond, x0[None, :], np.array([qs]), 1)[0]

            def model_cost(controls: np.ndarray, cond: str = cond, qs: float = qs) -> float:
                return float(rd.plan(evaluator, cond, qs, x0=x0, warm_start=controls).cost_history[0])

            prob = Problem(
                name=f"reach{'+' + variant if variant else ''}/{cond} q*={fmt_angle(qs)}",
                x0=x0,
                horizon=task.steps,
                dt=task.dt,
                substeps=task.substeps,
                lo=lo,
                hi=hi,
                u_init=u_init,
                dynamics=dynamics,
                running=running,
                terminal=terminal,
                regen=regen,
                extra_starts=extra,
                model_cost=model_cost,
            )
            # Exact smooth reformulations (epigraphs) of the kinked cost terms, where valid:
            # * −w_rege·c·q̇²·min(u3/u_r, (1 − u3)/(1 − u_r)) with u3 free: its coefficient
            #   −w_rege·c·q̇² is ≤ 0 (w_rege ≥ 0, c = alpha·d2 ≥ 0), so minimising maximises the
            #   concave min, and s ≤ both pieces (0 ≤ s ≤ 1) is exact — as for the pendulum.
            #   With u3 fixed (VSFD) the term is −w_rege·P0(u3_fixed)·q̇², smooth: kept as is.
            # * w_pos·max(P, 0) with w_pos ≥ 0: s ≥ P, s ≥ 0, cost w_pos·s is exact.
            epi_rege = w_rege > 0 and scheme == "hybrid" and lo[2] < hi[2] and c_rege > 0
            epi_pos = w_pos > 0
            if w_rege < 0 or w_pos < 0:
                raise ValueError("negative energy weights: the epigraph forms would not be exact")
            if epi_rege or epi_pos:
                n_r, n_p = int(epi_rege), 2 * int(epi_pos)

                def running_epi(x: Any, u: Any, s: Any, base: Any = base, n_r: int = n_r, n_p: int = n_p) -> Any:
                    val = base(x, u)
                    if n_r:
                        val = val - w_rege * c_rege * s[0] * x[1] ** 2
                    elif w_rege != 0.0:
                        val = val + rege_exact(x, u)
                    if n_p:
                        val = val + w_pos * (s[n_r] + s[n_r + 1])
                    return val

                def epi_constraints(x: Any, u: Any, s: Any, n_r: int = n_r, n_p: int = n_p) -> list[Any]:
                    g = rege_epigraph(u[2], s[0], u_r) if n_r else []
                    if n_p:
                        p1, p2 = servo_powers(x)
                        g += [p1 - s[n_r], p2 - s[n_r + 1]]
                    return g

                def epi_init(states: np.ndarray, controls: np.ndarray, n_r: int = n_r, n_p: int = n_p) -> np.ndarray:
                    cols = [rege_min(controls[:, 2], u_r)[:, None]] if n_r else []
                    if n_p:
                        pw = np.array([np.asarray(powers_fn(x)).ravel() for x in states[:-1]])
                        cols.append(np.maximum(pw, 0.0))
                    return np.hstack(cols)

                prob = dataclasses.replace(
                    prob,
                    running_epi=running_epi,
                    epi_constraints=epi_constraints,
                    epi_init=epi_init,
                    epi_dim=n_r + n_p,
                    epi_lo=(0.0,) * (n_r + n_p),
                    epi_hi=(1.0,) * n_r + (math.inf,) * n_p,
                    notes=["epigraph P_rege"] * n_r + ["epigraph max(P_in,0)"] * bool(n_p),
                )
            out.append(prob)
    return out


def fmt_angle(v: float) -> str:
    for num, den in ((1, 3), (1, 4), (1, 6), (-1, 3), (-1, 4), (-1, 6)):
        if abs(v - num * math.pi / den) < 1e-12:
            return f"{'-' if num < 0 else ''}pi/{den}"
    return f"{v:.4g}"


# ---------------------------------------------------------------- CasADi side


class CasadiOcp:
    """The multiple-shooting NLP of a Problem and an exact re-simulation of any controls."""

    def __init__(self, ca: Any, prob: Problem) -> None:
        self.ca, self.prob = ca, prob
        nx = prob.x0.size
        self.nx = nx
        self.free = [i for i in range(3) if prob.lo[i] < prob.hi[i]]
        x, u = ca.SX.sym("x", nx), ca.SX.sym("u", 3)
        f = ca.Function("f", [x, u], [prob.dynamics(x, u)])
        h = prob.dt / prob.substeps
        xk = x
        for _ in range(prob.substeps):  # classical RK4, control held
            k1 = f(xk, u)
            k2 = f(xk + 0.5 * h * k1, u)
            k3 = f(xk + 0.5 * h * k2, u)
            k4 = f(xk + h * k3, u)
            xk = xk + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        self.step = ca.Function("F", [x, u], [xk])
        self.l = ca.Function("l", [x, u], [prob.running(x, u)])
        self.phi = ca.Function("phi", [x], [prob.terminal(x)])
        self.epigraph = prob.running_epi is not None and prob.epi_dim > 0
        self._build_nlp()

    def full_u(self, uf: Any, k: int) -> Any:
        """Control vector of stage k: free components from uf, fixed ones as constants."""
        ca, prob = self.ca, self.prob
        comps, j = [], 0
        for i in range(3):
            if i in self.free:
                comps.append(uf[j])
                j += 1
            else:
                comps.append(ca.SX(float(prob.lo[i])))
        return ca.vertcat(*comps)

    def _build_nlp(self) -> None:
        ca, prob, nx = self.ca, self.prob, self.nx
        n, nf = prob.horizon, len(self.free)
        w, lbw, ubw, g, lbg, ubg = [], [], [], [], [], []
        self.idx_x, self.idx_u, self.idx_s = [], [], []
        off = 0

        def add(var: Any, lo: list[float], hi: list[float]) -> list[int]:
            nonlocal off
            w.append(var)
            lbw.extend(lo)
            ubw.extend(hi)
            ids = list(range(off, off + var.numel()))
            off += var.numel()
            return ids

        J = 0
        xs = ca.SX.sym("X0", nx)
        self.idx_x.append(add(xs, list(prob.x0), list(prob.x0)))
        for k in range(n):
            uf = ca.SX.sym(f"U{k}", nf)
            self.idx_u.append(add(uf, [prob.lo[i] for i in self.free], [prob.hi[i] for i in self.free]))
            uk = self.full_u(uf, k)
            if self.epigraph:
                s = ca.SX.sym(f"S{k}", prob.epi_dim)
                self.idx_s.append(add(s, list(prob.epi_lo), list(prob.epi_hi)))
                J = J + prob.dt * prob.running_epi(xs, uk, s)
                for gi in prob.epi_constraints(xs, uk, s):
                    g.append(gi)
                    lbg.append(-ca.inf)
                    ubg.append(0.0)
            else:
                J = J + prob.dt * self.l(xs, uk)
            xn = self.step(xs, uk)
            xs = ca.SX.sym(f"X{k + 1}", nx)
            self.idx_x.append(add(xs, [-ca.inf] * nx, [ca.inf] * nx))
            g.append(xs - xn)
            lbg.extend([0.0] * nx)
            ubg.extend([0.0] * nx)
        J = J + self.phi(xs)
        self.nlp = {"x": ca.vertcat(*w), "f": J, "g": ca.vertcat(*g)}
        self.lbw, self.ubw = np.array(lbw), np.array(ubw)
        self.lbg, self.ubg = np.array(lbg), np.array(ubg)
        self.nw = off
        self.cold = ca.nlpsol(
            "ipopt_cold", "ipopt", self.nlp, {"expand": True, "print_time": False, "ipopt": dict(IPOPT_OPTIONS)}
        )
        self.warm = ca.nlpsol(
            "ipopt_warm",
            "ipopt",
            self.nlp,
            {"expand": True, "print_time": False, "ipopt": {**IPOPT_OPTIONS, **WARM_OPTIONS}},
        )

    def simulate(self, controls: np.ndarray) -> tuple[float, np.ndarray]:
        """Exact cost and states of full controls (N, 3) from x0, by the same RK4 map."""
        prob = self.prob
        x = prob.x0.copy()
        xs, J = [x], 0.0
        for k in range(prob.horizon):
            u = controls[k]
            J += prob.dt * float(self.l(x, u))
            x = np.asarray(self.step(x, u)).ravel()
            xs.append(x)
        J += float(self.phi(x))
        return J, np.array(xs)

    def pack(self, states: np.ndarray, controls: np.ndarray) -> np.ndarray:
        w0 = np.zeros(self.nw)
        for k, ids in enumerate(self.idx_x):
            w0[ids] = states[k]
        for k, ids in enumerate(self.idx_u):
            w0[ids] = controls[k, self.free]
        if self.epigraph:
            s = self.prob.epi_init(states, controls)
            for k, ids in enumerate(self.idx_s):
                w0[ids] = s[k]
        return w0

    def unpack_controls(self, w: np.ndarray) -> np.ndarray:
        u = np.tile(self.prob.lo, (self.prob.horizon, 1)).astype(float)
        for k, ids in enumerate(self.idx_u):
            u[k, self.free] = w[ids]
        return u

    def initial_guess(self, u: np.ndarray | None = None) -> np.ndarray:
        """Constant controls (default the problem's u_init) and the states they give."""
        controls = np.tile(self.prob.u_init if u is None else u, (self.prob.horizon, 1))
        _, states = self.simulate(controls)
        return self.pack(states, controls)

    def solve(self, w0: np.ndarray, warm: bool = False) -> dict[str, Any]:
        """IPOPT from w0: the cold-start options, or (warm) the ones that keep it at w0."""
        solver = self.warm if warm else self.cold
        t0, c0 = time.perf_counter(), time.process_time()
        sol = solver(x0=w0, lbx=self.lbw, ubx=self.ubw, lbg=self.lbg, ubg=self.ubg)
        elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
        st = solver.stats()
        w = np.asarray(sol["x"]).ravel()
        callbacks = sum(float(st.get(f"t_wall_nlp_{k}", 0.0)) for k in ("f", "g", "grad_f", "jac_g", "hess_l"))
        return {
            "w": w,
            "f": float(sol["f"]),
            "time": elapsed,
            "cpu": cpu,
            "success": bool(st["success"]),
            "status": st["return_status"],
            "iterations": int(st["iter_count"]),
            "callback_share": callbacks / max(float(st.get("t_wall_total", elapsed)), 1e-12),
        }


# ---------------------------------------------------------------- the benchmark


def run_problem(ca: Any, prob: Problem, repeats: int) -> dict[str, Any]:
    ocp = CasadiOcp(ca, prob)
    # regendamp: one warm-up call, then the median of `repeats` timed calls.
    r = prob.regen()
    times, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        r = prob.regen()
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    u_reg = np.asarray(r["controls"], dtype=float)
    x_reg = np.asarray(r["states"], dtype=float)
    J_reg = float(r["J"])
    J_chk, x_chk = ocp.simulate(u_reg)
    # IPOPT, cold start (the same start as regendamp's), one warm-up call then timed calls.
    w0 = ocp.initial_guess()
    res = ocp.solve(w0)
    ip_times, ip_cpu = [], []
    for _ in range(repeats):
        res = ocp.solve(w0)
        ip_times.append(res["time"])
        ip_cpu.append(res["cpu"])
    u_ip = ocp.unpack_controls(res["w"])
    J_ip, _ = ocp.simulate(u_ip)
    # IPOPT started from regendamp's solution: kept there (local check), and with the
    # cold-start options (mu_init = 0.1 first moves the point into the interior, so this
    # one may leave regendamp's basin for another local minimum).
    w_reg = ocp.pack(x_reg, u_reg)
    warm = ocp.solve(w_reg, warm=True)
    J_warm, _ = ocp.simulate(ocp.unpack_controls(warm["w"]))
    warm_d = ocp.solve(w_reg)
    J_warm_d, _ = ocp.simulate(ocp.unpack_controls(warm_d["w"]))
    # Every IPOPT start: the cold one, the two from regendamp's point, the further ones.
    starts = [("cold", res, u_ip, J_ip), ("warm", warm, None, J_warm), ("warm_default", warm_d, None, J_warm_d)]
    for j, u0 in enumerate(prob.extra_starts):
        ex = ocp.solve(ocp.initial_guess(u0))
        u_ex = ocp.unpack_controls(ex["w"])
        starts.append((f"start{j + 1}", ex, u_ex, ocp.simulate(u_ex)[0]))
    ok_starts = [s for s in starts if s[1]["success"]] or starts
    best_name, best, _, J_best = min(ok_starts, key=lambda s: s[3])
    u_best = ocp.unpack_controls(best["w"])
    # The best IPOPT plan's cost in regendamp's own model (its exact cost function and RK4).
    J_best_model = prob.model_cost(u_best) if prob.model_cost is not None else math.nan
    t_reg, t_ip = statistics.median(times), statistics.median(ip_times)
    return {
        "problem": prob.name,
        "regen_ms": 1e3 * t_reg,
        "J_regen": J_reg,
        "regen_iters": int(r["iterations"]),
        "regen_status": r["status"],
        "ipopt_ms": 1e3 * t_ip,
        "J_ipopt": J_ip,
        "ipopt_iters": res["iterations"],
        "ipopt_status": res["status"],
        "rel_diff": (J_reg - J_ip) / abs(J_ip),
        "J_ipopt_warm": J_warm,
        "rel_diff_warm": (J_reg - J_warm) / abs(J_warm),
        "warm_iters": warm["iterations"],
        "warm_status": warm["status"],
        "J_ipopt_warm_default": J_warm_d,
        "rel_diff_warm_default": (J_reg - J_warm_d) / abs(J_warm_d),
        "warm_default_status": warm_d["status"],
        "J_ipopt_best": J_best,
        "rel_diff_best": (J_reg - J_best) / abs(J_best),
        "best_start": best_name,
        "starts": len(starts),
        "extra_failed": sum(not s[1]["success"] for s in starts[3:]),
        "J_best_model": J_best_model,
        "best_model_vs_resim": abs(J_best_model - J_best) / abs(J_best),
        "ipopt_callback_share": res["callback_share"],
        "speedup": t_ip / t_reg,
        "regen_cpu_ms": 1e3 * statistics.median(cpu),
        "ipopt_cpu_ms": 1e3 * statistics.median(ip_cpu),
        "speedup_cpu": statistics.median(ip_cpu) / statistics.median(cpu),
        "regen_ms_min": 1e3 * min(times),
        "ipopt_ms_min": 1e3 * min(ip_times),
        "check": abs(J_chk - J_reg) / abs(J_reg),
        "dx": float(np.max(np.abs(x_chk - x_reg))),
        "ipopt_obj_vs_resim": abs(res["f"] - J_ip) / abs(J_ip),
        "ipopt_ok": res["success"] and warm["success"] and warm_d["success"],
        "formulation": ",".join(prob.notes) or "exact",
        "counts": "[fmin]" not in prob.name,
    }


COLUMNS = [
    ("problem", "problem", "{}"),
    ("regen_ms", "regen ms", "{:.2f}"),
    ("J_regen", "J regen", "{:.10g}"),
    ("ipopt_ms", "IPOPT ms", "{:.1f}"),
    ("J_ipopt", "J IPOPT", "{:.10g}"),
    ("rel_diff", "rel diff", "{:+.2e}"),
    ("J_ipopt_warm", "J IPOPT warm", "{:.10g}"),
    ("rel_diff_warm", "rel diff warm", "{:+.2e}"),
    ("J_ipopt_best", "J IPOPT best", "{:.10g}"),
    ("rel_diff_best", "rel diff best", "{:+.2e}"),
    ("speedup", "speed-up", "{:.0f}x"),
    ("speedup_cpu", "(CPU)", "{:.0f}x"),
    ("check", "check", "{:.1e}"),
]


def print_table(rows: list[dict[str, Any]]) -> None:
    cells = [[h for _, h, _ in COLUMNS]] + [[f.format(r[k]) for k, _, f in COLUMNS] for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(COLUMNS))]
    for j, line in enumerate(cells):
        print(
            "  ".join(
                c.ljust(wd) if i == 0 else c.rjust(wd) for i, (c, wd) in enumerate(zip(line, widths, strict=True))
            )
        )
        if j == 0:
            print("  ".join("-" * wd for wd in widths))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="timed solves per problem and solver (median)")
    ap.add_argument("--out", help="also write the table as CSV to this file")
    ap.add_argument(
        "--with-kink",
        action="store_true",
        help="also solve the pendulum hybrid case with the raw fmin/fmax cost (diagnostic row)",
    )
    ap.add_argument(
        "--only",
        action="append",
        metavar="TEXT",
        help="solve only the problems whose name contains TEXT (repeatable; e.g. 'regeneration', "
        "'positive_work', 'reach/VSVD q*=pi/3'); without it, all",
    )
    ap.add_argument("--list", action="store_true", help="list the problems' names and exit")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be >= 1")
    try:
        import casadi as ca
    except ImportError:
        print(
            "compare_solvers: casadi is not installed; install the benchmark extra, "
            "e.g. pip install 'regendamp[bench]' (or pip install 'casadi>=3.6')",
            file=sys.stderr,
        )
        return 2

    problems = pendulum_problems(ca, ("hybrid", "dynamic", "regenerative"), with_kink=args.with_kink)
    problems += reach_problems(ca, ("VSVD", "FSVD", "VSFD"), (math.pi / 3, math.pi / 6, -math.pi / 4))
    # The cost terms on the model's powers (docs/MODEL.md §7.5), with the packaged variants' weights.
    for variant in ENERGY_VARIANTS:
        problems += reach_problems(ca, ("VSVD", "VSFD"), (math.pi / 3, -math.pi / 4), variant)
    if args.list:
        print("\n".join(prob.name for prob in problems))
        return 0
    if args.only:
        problems = [prob for prob in problems if any(s in prob.name for s in args.only)]
        if not problems:
            ap.error(f"no problem matches {args.only} (see --list)")
    rows = []
    for prob in problems:
        print(f"  solving {prob.name} …", file=sys.stderr, flush=True)
        rows.append(run_problem(ca, prob, args.repeats))

    sys.stderr.flush()
    print(
        f"\nregendamp vs CasADi {ca.__version__} + IPOPT (median of {args.repeats} solves; "
        "rel diff = (J_regen − J_ipopt)/|J_ipopt|; check = |J_regen − J_casadi(u_regen)|/|J_regen|)\n"
    )
    print_table(rows)
    print()
    for r in rows:
        print(
            f"  {r['problem']}: regendamp {r['regen_iters']} it ({r['regen_status']}), "
            f"IPOPT {r['ipopt_iters']} it ({r['ipopt_status']}, {100 * r['ipopt_callback_share']:.0f} % in "
            f"CasADi callbacks), warm {r['warm_iters']} it ({r['warm_status']}); "
            f"max|x_regen − x_casadi| = {r['dx']:.1e}; IPOPT objective vs re-simulated {r['ipopt_obj_vs_resim']:.1e}; "
            f"warm start with the cold options: J = {r['J_ipopt_warm_default']:.10g} "
            f"(rel diff {r['rel_diff_warm_default']:+.2e}, {r['warm_default_status']}); "
            f"best of {r['starts']} IPOPT starts: {r['best_start']}"
            + (f" ({r['extra_failed']} further starts failed)" if r["extra_failed"] else "")
            + (
                ""
                if math.isnan(r["J_best_model"])
                else f", its controls in regendamp's model J = {r['J_best_model']:.10g} "
                f"(vs CasADi re-simulation {r['best_model_vs_resim']:.1e})"
            )
        )

    if args.out:
        with open(args.out, "w", newline="") as fh:
            keys = [k for k in rows[0] if k != "counts"]
            wr = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
            wr.writeheader()
            wr.writerows(rows)
        print(f"\nwrote {args.out}")

    counted = [r for r in rows if r["counts"]]
    bad_check = [r["problem"] for r in rows if r["check"] > CHECK_TOL]
    cold_ok = all(r["rel_diff"] <= TARGET_COLD for r in counted)
    warm_ok = all(r["rel_diff_warm"] <= TARGET_WARM for r in counted)
    fast_ok = all(r["speedup"] >= TARGET_SPEEDUP for r in counted)
    print("\ntargets (reported, not enforced):")
    print(
        f"  cost <= {TARGET_COLD:g} rel. above IPOPT on every problem: {'met' if cold_ok else 'NOT met'}"
        + ("" if cold_ok else f" ({', '.join(r['problem'] for r in counted if r['rel_diff'] > TARGET_COLD)})")
    )
    print(
        f"  cost <= {TARGET_WARM:g} rel. above warm-started IPOPT:     {'met' if warm_ok else 'NOT met'}"
        + ("" if warm_ok else f" ({', '.join(r['problem'] for r in counted if r['rel_diff_warm'] > TARGET_WARM)})")
    )
    escaped = [r for r in counted if r["rel_diff_warm_default"] > TARGET_WARM]
    if escaped:
        print(
            "    (from regendamp's point with the cold-start options IPOPT leaves for a better local minimum on "
            + ", ".join(f"{r['problem']} ({r['rel_diff_warm_default']:+.1e})" for r in escaped)
            + ")"
        )
    energy = [r for r in counted if any(f"+{v}/" in r["problem"] for v in ENERGY_VARIANTS)]
    if energy:
        below = [r for r in energy if r["rel_diff_best"] > TARGET_WARM]
        print(
            f"  power cost terms: no IPOPT plan (best of all starts) > {TARGET_WARM:g} rel. below regendamp's: "
            + (
                "met"
                if not below
                else "NOT met (" + ", ".join(f"{r['problem']} {r['rel_diff_best']:+.1e}" for r in below) + ")"
            )
        )
    print(
        f"  >= {TARGET_SPEEDUP:g}x faster:                                  {'met' if fast_ok else 'NOT met'}"
        + ("" if fast_ok else f" ({', '.join(r['problem'] for r in counted if r['speedup'] < TARGET_SPEEDUP)})")
    )
    if bad_check:
        print(f"  WARNING: the formulations disagree (cost check > {CHECK_TOL:g}) on {', '.join(bad_check)}")
    failed = [r["problem"] for r in counted if not r["ipopt_ok"]]
    diag = [r["problem"] for r in rows if not r["counts"] and not r["ipopt_ok"]]
    if diag:
        print(f"  (diagnostic rows where IPOPT did not succeed: {', '.join(diag)})")
    if failed:
        print(f"\nIPOPT FAILED on: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
