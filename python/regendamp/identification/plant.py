"""`identify plant`: MACCEPA-VD's link and drivetrain fitted to logged movements
(docs/identification.md).

Multiple shooting: every movement is cut into segments of `segment` control intervals; each
segment's initial state is a decision variable, its states come from the core's own RK4
(`_core.segment_sensitivities`, the planner's integrator and sub-steps, with the exact
Jacobians in the state and the parameters), and the residuals are the measured signals'
misfits (in units of their noise) and the continuity defects between segments. The outer
loop is `scipy.optimize.least_squares` (dogbox, with the exact Jacobian) on `z = log(p / p_prior)`
and the segment states. Python loops over segments; the time steps are the core's.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy.optimize import least_squares
from threadpoolctl import threadpool_limits

from .. import _core, plausibility
from .._core import ReachSetup
from ..errors import ConfigError, InvalidInput, NonFiniteError
from .estimates import FittedField, bootstrap_summary, summarize

#: The fitted fields, in order. One more is one entry (and, for a new model parameter, its
#: column in the core's `Maccepa::parameter_jacobian`).
PLANT_FIELDS: tuple[FittedField, ...] = (
    FittedField("plant.inertia", "kg·m²", "link inertia, measured at the drivetrain's n_ref", (("inertia", "one"),)),
    FittedField("plant.friction", "N·m·s/rad", "joint viscous friction at n_ref", (("friction", "one"),)),
    FittedField("plant.kappa", "N/m", "spring constant", (("kappa", "one"),)),
    FittedField("plant.beta", "1/s", "servo bandwidth (both servos)", (("beta", "one"),)),
    FittedField(
        "damper.drivetrain.rotor_inertia",
        "kg·m²",
        "damper rotor inertia at the motor shaft (seen as (n_d² − n_ref²)·J_r); "
        "separable from the link's only with movements at two gear ratios",
        (("inertia", "reflected"),),
    ),
)

#: Columns a log must have; `qdot` and `n_d` (the damper's gear ratio of the movement) are optional.
REQUIRED = ("trial", "movement", "t", "q", "theta1", "theta2", "u1", "u2", "u3")
#: Measured signals: column, index in the state, default noise σ.
SIGNALS = (("q", 0, 1e-3), ("theta1", 2, 1e-3), ("theta2", 3, 1e-3), ("qdot", 1, 0.05))
#: Scale of the continuity defects (rad, rad/s): near-constraints beside mrad-level data.
DEFECT_SCALE = np.array([1e-6, 1e-5, 1e-6, 1e-6, 1e-5, 1e-5])
#: A weak pull of every `z = log(p / p_prior)` towards 0, σ = 3 (a factor e³ ≈ 20): it only
#: steers the solver along directions the data leave free (a rotor at one gear ratio);
#: the data's information dwarfs it elsewhere, and the estimates' uncertainty and the
#: undetermined directions are computed from the data's residuals alone.
PRIOR_SPREAD = 3.0
#: The fewest movements: at least one for the fit and one held out.
MIN_MOVEMENTS = 3


@dataclass
class Movement:
    trial: int
    movement: int
    n_d: float
    y: np.ndarray  # (N, signals)
    u: np.ndarray  # (N, 3)
    guess: np.ndarray  # (N, 6) state guesses from the log
    p_in: np.ndarray | None = None  # (N,) logged P_in1 + P_in2
    e_rege: float | None = None  # logged E_rege_acc at the last sample
    segments: list[tuple[int, int]] = field(default_factory=list)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def read_log(path: Path | str) -> pd.DataFrame:
    """A log file (Parquet or CSV), as a frame; unreadable files are a clear error."""
    path = Path(path)
    try:
        if path.suffix == ".parquet":
            return pd.read_parquet(path)
        return pd.read_csv(path)
    except FileNotFoundError:
        raise InvalidInput(f"log {path}: no such file") from None
    except Exception as exc:
        raise InvalidInput(f"log {path}: cannot be read ({exc})") from None


def check_log(log: pd.DataFrame, setup: ReachSetup, held_out: float) -> None:
    """Refuse a log the fit cannot use, naming the column: missing columns, non-numbers,
    NaN, unsorted or off-grid `t`, too few movements."""
    missing = [c for c in REQUIRED if c not in log.columns]
    if missing:
        raise InvalidInput(f"log: missing column(s) {', '.join(missing)} (needs {', '.join(REQUIRED)})")
    optional = [c for c in ("qdot", "n_d", "P_in1", "P_in2", "E_rege_acc") if c in log.columns]
    for c in (*REQUIRED, *optional):
        col = pd.to_numeric(log[c], errors="coerce")
        bad = ~np.isfinite(col.to_numpy(float))
        if bad.any():
            raise InvalidInput(
                f"log: column {c} has {int(bad.sum())} missing or non-finite value(s) "
                f"(first at row {int(np.flatnonzero(bad)[0])})"
            )
    if "n_d" in log.columns and (log["n_d"] <= 0).any():
        raise InvalidInput("log: column n_d must be > 0 (the damper's gear ratio)")
    dt = setup["task.dt"]
    groups = log.groupby(["trial", "movement"], sort=False)
    if groups.ngroups < MIN_MOVEMENTS:
        raise InvalidInput(
            f"log: {groups.ngroups} movement(s) (trial, movement); the fit needs at least {MIN_MOVEMENTS}"
        )
    for (trial, mv), g in groups:
        t = g["t"].to_numpy(float)
        if len(t) < 3:
            raise InvalidInput(f"log: movement (trial {trial}, movement {mv}) has {len(t)} sample(s); needs at least 3")
        steps = np.diff(t)
        if (steps <= 0).any():
            raise InvalidInput(f"log: column t is not increasing within movement (trial {trial}, movement {mv})")
        if np.abs(steps - dt).max() > 1e-6 * dt + 1e-9:
            raise InvalidInput(
                f"log: column t of movement (trial {trial}, movement {mv}) is not on the set-up's control grid "
                f"task.dt = {dt:g} s (steps {steps.min():g}–{steps.max():g} s)"
            )
    if not (0.0 < held_out < 1.0):
        raise InvalidInput(f"held_out = {held_out:g} must lie in (0, 1)")


def movements(log: pd.DataFrame, setup: ReachSetup, segment: int) -> list[Movement]:
    dt = setup["task.dt"]
    n_prior = setup["damper.circuit.n_d"]
    out = []
    for (trial, mv), g in log.groupby(["trial", "movement"], sort=True):
        g = g.sort_values("t")
        y = np.column_stack([g[c].to_numpy(float) for c, _, _ in SIGNALS if c in g.columns])
        q, th1, th2 = (g[c].to_numpy(float) for c in ("q", "theta1", "theta2"))
        qdot = g["qdot"].to_numpy(float) if "qdot" in g.columns else np.gradient(q, dt)
        guess = np.column_stack([q, qdot, th1, th2, np.gradient(th1, dt), np.gradient(th2, dt)])
        n_d = float(g["n_d"].iloc[0]) if "n_d" in g.columns else float(n_prior)
        m = Movement(int(trial), int(mv), n_d, y, g[["u1", "u2", "u3"]].to_numpy(float), guess)
        if {"P_in1", "P_in2", "E_rege_acc"} <= set(g.columns):
            m.p_in = (g["P_in1"] + g["P_in2"]).to_numpy(float)
            m.e_rege = float(g["E_rege_acc"].iloc[-1])
        n = len(q)
        starts = list(range(0, n - 1, segment))
        m.segments = [(a, min(a + segment, n - 1)) for a in starts]
        out.append(m)
    return out


class PlantProblem:
    """The multiple-shooting least-squares problem over some movements.

    Decision vector: `z` (one per fitted field), then 6 states per segment."""

    def __init__(
        self, prior: ReachSetup, moves: list[Movement], fields: tuple[FittedField, ...], sigma: dict[str, float]
    ):
        self.prior, self.moves, self.fields = prior, moves, fields
        self.p0 = np.array([prior[f.path] for f in fields], float)
        self.n_ref = prior["damper.drivetrain.plant_includes_rotor_at"]
        self.signals = [(c, i, sigma.get(c, s)) for c, i, s in SIGNALS]
        self.n_seg = sum(len(m.segments) for m in moves)
        self._cache: tuple[bytes, np.ndarray, np.ndarray] | None = None

    def initial(self) -> np.ndarray:
        states = [m.guess[a] for m in self.moves for a, _ in m.segments]
        return np.concatenate([np.zeros(len(self.fields)), *states])

    def setup_at(self, z: np.ndarray, n_d: float) -> ReachSetup:
        values = self.p0 * np.exp(z)
        changes: dict[str, Any] = {f.path: float(v) for f, v in zip(self.fields, values, strict=True)}
        changes["damper.circuit.n_d"] = n_d
        with plausibility.quiet():  # (the solver's trial values; the fitted ones warn once)
            return self.prior.replace(changes)

    def _evaluate(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = v.tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1], self._cache[2]
        npar = len(self.fields)
        z = v[:npar]
        rows_r: list[np.ndarray] = []
        rows_j: list[np.ndarray] = []
        ncol = npar + 6 * self.n_seg
        try:
            setups = {n: self.setup_at(z, n) for n in {m.n_d for m in self.moves}}
            seg_index = 0
            values = self.p0 * np.exp(z)
            for m in self.moves:
                s = setups[m.n_d]
                g = m.n_d**2 - self.n_ref**2
                sig = [(c, i, sg) for c, i, sg in self.signals if c in ("q", "theta1", "theta2") or m.y.shape[1] > 3]
                idx = np.array([i for _, i, _ in sig])
                scale = np.array([sg for _, _, sg in sig])
                for a, b in m.segments:
                    x0 = v[npar + 6 * seg_index : npar + 6 * seg_index + 6]
                    out = _core.segment_sensitivities(s, x0, m.u[a:b])
                    names = out["params"]
                    # ∂(model parameter)/∂z_j = coefficient · p_j.
                    dmz = np.array(
                        [[f.coefficient(name, g) * values[j] for j, f in enumerate(self.fields)] for name in names]
                    )
                    last = b == m.segments[-1][1]
                    ks = np.arange(0, b - a + (1 if last else 0))
                    pred = out["states"][ks][:, idx]
                    r = ((pred - m.y[a + ks]) / scale).ravel()
                    jac = np.zeros((len(r), ncol))
                    dpar = out["d_params"][ks][:, idx, :] @ dmz  # (k, sig, npar)
                    jac[:, :npar] = (dpar / scale[None, :, None]).reshape(len(r), npar)
                    c0 = npar + 6 * seg_index
                    jac[:, c0 : c0 + 6] = (out["d_state"][ks][:, idx, :] / scale[None, :, None]).reshape(len(r), 6)
                    rows_r.append(r)
                    rows_j.append(jac)
                    if not last:  # continuity: this segment's end is the next one's start
                        c1 = c0 + 6
                        d = (out["states"][-1] - v[c1 : c1 + 6]) / DEFECT_SCALE
                        jd = np.zeros((6, ncol))
                        jd[:, :npar] = (out["d_params"][-1] @ dmz) / DEFECT_SCALE[:, None]
                        jd[:, c0 : c0 + 6] = out["d_state"][-1] / DEFECT_SCALE[:, None]
                        jd[:, c1 : c1 + 6] = -np.eye(6) / DEFECT_SCALE[:, None]
                        rows_r.append(d)
                        rows_j.append(jd)
                    seg_index += 1
            r, j = np.concatenate(rows_r), np.vstack(rows_j)
        except (ConfigError, NonFiniteError, InvalidInput):
            # A step to an invalid or unstable plant: the solver shrinks its trust region.
            m_rows = sum(len(x) for x in rows_r) or 1
            r, j = np.full(m_rows, np.nan), np.zeros((m_rows, ncol))
        self._cache = (key, r, j)
        return r, j

    def residuals(self, v: np.ndarray) -> np.ndarray:
        return np.concatenate([self._evaluate(v)[0], v[: len(self.fields)] / PRIOR_SPREAD])

    def jacobian(self, v: np.ndarray) -> np.ndarray:
        n = len(self.fields)
        anchor = np.zeros((n, len(v)))
        anchor[:, :n] = np.eye(n) / PRIOR_SPREAD
        return np.vstack([self._evaluate(v)[1], anchor])

    def solve(self, v0: np.ndarray, max_nfev: int = 50) -> Any:
        npar = len(self.fields)
        lo = np.full(len(v0), -np.inf)
        hi = np.full(len(v0), np.inf)
        lo[:npar], hi[:npar] = -3.0, 3.0  # a factor e³ ≈ 20 either way of the prior
        # dogbox: with bounds on a handful of the hundreds of variables, trf's reflective
        # scaling took ten times the evaluations (80 against 7 on the 2 × 10-movement test).
        # The dense solves are a few hundred columns wide, where BLAS threads on a shared
        # machine cost more than they give (10× slower on 2 loaded cores): one thread.
        with threadpool_limits(limits=1, user_api="blas"):
            return least_squares(
                self.residuals,
                v0,
                jac=self.jacobian,
                bounds=(lo, hi),
                method="dogbox",
                x_scale="jac",
                max_nfev=max_nfev,
                xtol=1e-12,
                ftol=1e-12,
                gtol=1e-10,
            )


def _predict(setup: ReachSetup, m: Movement, sigma: dict[str, float], fit_samples: int = 5) -> dict[str, Any]:
    """A held-out movement as `setup` predicts it: the initial state fitted to the first
    `fit_samples` samples with this model, then the whole movement open loop from it."""
    idx = np.array([0, 2, 3])
    scale = np.array([sigma.get(c, 1e-3) for c in ("q", "theta1", "theta2")])
    k = min(fit_samples, len(m.u) - 1)

    def res(x0: np.ndarray) -> np.ndarray:
        out = _core.segment_sensitivities(setup, x0, m.u[:k])
        return ((out["states"][:, idx] - m.y[: k + 1, :3]) / scale).ravel()

    def jac(x0: np.ndarray) -> np.ndarray:
        out = _core.segment_sensitivities(setup, x0, m.u[:k])
        return (out["d_state"][:, idx, :] / scale[None, :, None]).reshape(-1, 6)

    x0 = least_squares(res, m.guess[0], jac=jac, method="lm").x
    sim = _core.simulate(setup, m.u, x0)
    n = len(m.u)
    q = sim["states"][:n, 0]
    row: dict[str, Any] = {"q_rms": float(np.sqrt(np.mean((q - m.y[:, 0]) ** 2)))}
    dt = setup["task.dt"]
    if m.p_in is not None:
        names = list(sim["energy_names"])
        p_in = sim["p_in1"][:n] + sim["p_in2"][:n]
        row["E_in"] = float(np.trapezoid(p_in, dx=dt))
        row["E_rege"] = float(sim["energies"][n - 1, names.index("P_rege")])
    return row


@dataclass
class PlantIdentification:
    """The fit's results: `summary` (identification.json's content), the fitted set-up,
    the fitted fields' values and the data for the plots."""

    summary: dict[str, Any]
    fitted: ReachSetup
    identified: dict[str, float]
    plot_data: dict[str, Any]


def identify_plant(
    log: Path | str | pd.DataFrame,
    prior: ReachSetup | None = None,
    *,
    held_out: float = 0.2,
    seed: int = 0,
    bootstrap: int = 20,
    segment: int = 25,
    sigma: dict[str, float] | None = None,
    fields: tuple[FittedField, ...] | None = None,
) -> PlantIdentification:
    """Fit the plant's fields (`fields`, default `PLANT_FIELDS`) to a log of movements.

    Parameters
    ----------
    log
        A file (Parquet or CSV) or frame in the shape of `reach_<C>_traj.parquet`: trial,
        movement, t, q, theta1, theta2, u1, u2, u3; optional qdot, n_d (the damper's gear
        ratio of each movement; default the prior's), P_in1, P_in2 and E_rege_acc (then the
        held-out movements' energies are compared too).
    prior
        The set-up the fit starts from and keeps every other field of (default packaged).
    held_out
        Share of the movements kept out of the fit (seeded by `seed`; at least one).
    bootstrap
        Refits on movements resampled with replacement (0: none).
    segment
        Control intervals per shooting segment.
    sigma
        Noise σ per signal (`q`, `theta1`, `theta2` in rad, `qdot` in rad/s): the residuals'
        units; the covariance is rescaled by the residuals' own variance.
    fields
        The fields to fit (default `PLANT_FIELDS`, less the rotor's inertia when every
        movement has the same gear ratio: there it only adds to the link's, and the total
        is fitted as `plant.inertia` with the prior's rotor). A field the data cannot
        determine is reported as such and left out of `identified`.
    """
    prior = prior if prior is not None else ReachSetup.default()
    sigma = dict(sigma or {})
    checksum = None
    source = None
    if not isinstance(log, pd.DataFrame):
        source = str(log)
        frame = read_log(log)
        checksum = _sha256(Path(log))
    else:
        frame = log
    check_log(frame, prior, held_out)
    if bootstrap < 0 or segment < 1:
        raise InvalidInput("bootstrap must be >= 0 and segment >= 1")
    moves = movements(frame, prior, segment)
    not_fitted: dict[str, str] = {}
    if fields is None:
        fields = PLANT_FIELDS
        gears = sorted({m.n_d for m in moves})
        if len(gears) < 2:
            for f in fields:
                if any(kind == "reflected" for _, kind in f.model):
                    not_fitted[f.path] = (
                        f"every movement has the gear ratio n_d = {gears[0]:g}, where the rotor's inertia only adds "
                        "to the link's: the total is fitted as plant.inertia with the prior's rotor "
                        "(log movements at a second gear ratio, column n_d, to separate them)"
                    )
            fields = tuple(f for f in fields if f.path not in not_fitted)
    rng = np.random.default_rng(seed)
    n_out = max(1, round(held_out * len(moves)))
    out_idx = set(rng.choice(len(moves), size=n_out, replace=False).tolist())
    fit_moves = [m for i, m in enumerate(moves) if i not in out_idx]
    test_moves = [m for i, m in enumerate(moves) if i in out_idx]

    problem = PlantProblem(prior, fit_moves, fields, sigma)
    sol = problem.solve(problem.initial())
    npar = len(fields)
    r, jac = problem._evaluate(sol.x)
    if not np.all(np.isfinite(r)):
        raise NonFiniteError("identify plant: the fit ended on a plant that cannot be simulated")
    with threadpool_limits(limits=1, user_api="blas"):
        result = summarize(list(fields), problem.p0, sol.x[:npar], jac, r)

    # Bootstrap over movements: refit on resampled movements, warm-started at the estimate.
    samples = []
    for _ in range(bootstrap):
        pick = rng.integers(0, len(fit_moves), len(fit_moves))
        sub = PlantProblem(prior, [fit_moves[i] for i in pick], fields, sigma)
        starts = {i: sol.x[npar + 6 * sum(len(m.segments) for m in fit_moves[:i]) :] for i in range(len(fit_moves))}
        v0 = np.concatenate([sol.x[:npar], *[starts[i][: 6 * len(fit_moves[i].segments)] for i in pick]])
        b = sub.solve(v0, max_nfev=15)
        samples.append(problem.p0 * np.exp(b.x[:npar]))
    boot = bootstrap_summary(list(fields), np.array(samples).reshape(-1, npar))
    for path, e in result["estimates"].items():
        e["bootstrap"] = boot[path] if e["determined"] else None

    values = problem.p0 * np.exp(sol.x[:npar])
    identified = {
        f.path: float(v) for f, v in zip(fields, values, strict=True) if result["estimates"][f.path]["determined"]
    }
    fitted = prior.replace(identified)

    # Residual RMS per signal, in the signal's units.
    rms: dict[str, float] = {}
    pos = 0
    per_signal: dict[str, list[np.ndarray]] = {}
    for m in fit_moves:
        sig = [s for s in problem.signals if s[0] in ("q", "theta1", "theta2") or m.y.shape[1] > 3]
        for a, b in m.segments:
            last = b == m.segments[-1][1]
            k = b - a + (1 if last else 0)
            block = r[pos : pos + k * len(sig)].reshape(k, len(sig))
            for j, (c, _, sg) in enumerate(sig):
                per_signal.setdefault(c, []).append(block[:, j] * sg)
            pos += k * len(sig) + (0 if last else 6)
    for c, parts in per_signal.items():
        rms[c] = float(np.sqrt(np.mean(np.concatenate(parts) ** 2)))

    validation = []
    for m in test_moves:
        setup_fit = fitted.replace({"damper.circuit.n_d": m.n_d})
        setup_prior = prior.replace({"damper.circuit.n_d": m.n_d})
        row: dict[str, Any] = {"trial": m.trial, "movement": m.movement, "n_d": m.n_d}
        for name, s in (("fitted", setup_fit), ("prior", setup_prior)):
            row[name] = _predict(s, m, sigma)
        if m.p_in is not None:
            row["log"] = {"E_in": float(np.trapezoid(m.p_in, dx=prior["task.dt"])), "E_rege": m.e_rege}
        validation.append(row)

    from .. import __version__

    summary = {
        "command": "identify plant",
        "log": source,
        "log_sha256": checksum,
        "version": __version__,
        "seed": seed,
        "held_out_share": held_out,
        "movements": {
            "fit": [[m.trial, m.movement] for m in fit_moves],
            "held_out": [[m.trial, m.movement] for m in test_moves],
        },
        "segment_steps": segment,
        "bootstrap_refits": bootstrap,
        "sigma": {c: sg for c, _, sg in problem.signals},
        "solver": {
            "status": int(sol.status),
            "message": str(sol.message),
            "evaluations": int(sol.nfev),
            "cost": float(sol.cost),
        },
        # The largest continuity gap between segments at the solution, rad or rad/s.
        "max_defect": float(np.max(np.abs(r[_defect_mask(problem)].reshape(-1, 6) * DEFECT_SCALE)))
        if problem.n_seg > len(fit_moves)
        else 0.0,
        "residual_rms": rms,
        "not_fitted": not_fitted,
        **result,
        "validation": validation,
        "prior_setup": prior.to_dict(),
        "identified": identified,
    }
    return PlantIdentification(
        summary, fitted, identified, {"problem": problem, "x": sol.x, "test": test_moves, "prior": prior}
    )


def _defect_mask(problem: PlantProblem) -> np.ndarray:
    mask = []
    for m in problem.moves:
        n_sig = 3 if m.y.shape[1] == 3 else 4
        for a, b in m.segments:
            last = b == m.segments[-1][1]
            k = b - a + (1 if last else 0)
            mask += [False] * (k * n_sig)
            if not last:
                mask += [True] * 6
    return np.array(mask, bool)
