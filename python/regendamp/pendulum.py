"""The pendulum study (paper §IV, MODEL.md §3): five damping cases, planned by iLQR in the
Rust core, executed open loop, measured, tabulated and plotted."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import _core
from .config import MetricsConfig, SolverConfig, load, to_dict
from .errors import ConfigError
from .plant import PendulumParams

CASES = ("hybrid", "dynamic", "regenerative", "fixed", "critical")
PAPER_ETA_HYBRID = 0.274


@dataclass(frozen=True)
class PendulumDamper:
    d2_bar: float = 25.0
    d3_bar: float = 50.0
    alpha: float = 0.5
    u_r: float | str = 0.5


@dataclass(frozen=True)
class PendulumTask:
    q0: float = 0.0
    target: float = math.pi / 3
    u1: float = math.pi / 3
    tf: float = 1.0
    dt: float = 0.02
    substeps: int = 4


@dataclass(frozen=True)
class PendulumWeights:
    w1: float = 1000.0
    w2: float = 1.0
    w3: float = 1.0
    w4: float = 0.01
    terminal: float = 0.0


@dataclass(frozen=True)
class PendulumBounds:
    u2: tuple[float, float] = (0.0, 1.0)
    u3: tuple[float, float] = (0.0, 1.0)


@dataclass(frozen=True)
class PendulumInitial:
    """Starting controls: `u2`, and one solve per `u3` start (the best is kept)."""

    u2: float = 0.5
    u3: tuple[float, ...] = (0.5, 0.0, 1.0)


@dataclass(frozen=True)
class CriticalCase:
    stiffness: float = 100.0
    damping: float = 20.0


@dataclass(frozen=True)
class PendulumSweep:
    w4: tuple[float, ...] = (0.0, 0.001, 0.002, 0.003, 0.005, 0.006, 0.007, 0.008, 0.01, 0.03, 0.1, 0.3, 1.0)
    tf: tuple[float, ...] = (0.6, 0.8, 1.0, 1.5, 2.0)


@dataclass(frozen=True)
class PendulumConfig:
    plant: PendulumParams = field(default_factory=PendulumParams)
    damper: PendulumDamper = field(default_factory=PendulumDamper)
    task: PendulumTask = field(default_factory=PendulumTask)
    weights: PendulumWeights = field(default_factory=PendulumWeights)
    bounds: PendulumBounds = field(default_factory=PendulumBounds)
    initial: PendulumInitial = field(default_factory=PendulumInitial)
    critical: CriticalCase = field(default_factory=CriticalCase)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    solver: SolverConfig = field(default_factory=lambda: SolverConfig(smoothing=(0.0,)))
    sweep: PendulumSweep = field(default_factory=PendulumSweep)

    @classmethod
    def load(cls, path: Path | None = None) -> PendulumConfig:
        return load(cls, path, "pendulum")

    def with_overrides(self, *, tf: float | None = None, w4: float | None = None) -> PendulumConfig:
        cfg = self
        if tf is not None:
            cfg = dataclasses.replace(cfg, task=dataclasses.replace(cfg.task, tf=tf))
        if w4 is not None:
            cfg = dataclasses.replace(cfg, weights=dataclasses.replace(cfg.weights, w4=w4))
        return cfg

    def study(self) -> dict[str, Any]:
        """The dict the core's `pendulum_run` reads."""
        t, w = self.task, self.weights
        if not all(math.isfinite(v) for v in (t.tf, t.dt, w.w1, w.w2, w.w3, w.w4)):
            raise ConfigError("pendulum set-up holds a non-finite number")
        return {
            "plant": dataclasses.asdict(self.plant),
            "d2_bar": self.damper.d2_bar,
            "d3_bar": self.damper.d3_bar,
            "alpha": self.damper.alpha,
            "u_r": self.damper.u_r,
            "q0": t.q0,
            "target": t.target,
            "u1": t.u1,
            "tf": t.tf,
            "dt": t.dt,
            "substeps": t.substeps,
            "weights": [w.w1, w.w2, w.w3, w.w4],
            "terminal_weight": w.terminal,
            "u2_bounds": self.bounds.u2,
            "u3_bounds": self.bounds.u3,
            "u2_init": self.initial.u2,
            "u3_starts": list(self.initial.u3),
            "critical_stiffness": self.critical.stiffness,
            "critical_damping": self.critical.damping,
            "settle_velocity": self.metrics.settle_velocity,
            "settle_acceleration": self.metrics.settle_acceleration,
            "solver": self.solver.core_options(),
            "smoothing": list(self.solver.smoothing),
        }


SUMMARY_COLUMNS = [
    "case",
    "J",
    "E",
    "E_rege",
    "E_net",
    "eta",
    "final_error",
    "overshoot",
    "settling_time",
    "iterations",
    "status",
]
TRAJ_COLUMNS = ["case", "t", "q", "qdot", "u1", "u2", "u3", "k", "d", "P_rege"]


@dataclass
class PendulumResults:
    summary: pd.DataFrame
    trajectories: pd.DataFrame
    raw: list[dict[str, Any]]


def run_cases(cfg: PendulumConfig, cases: tuple[str, ...] = CASES, threads: int = 0) -> PendulumResults:
    """Plan and execute every case (in parallel in the core)."""
    study = cfg.study()
    raw = _core.pendulum_run([study] * len(cases), list(cases), threads)
    rows, traj = [], []
    for r in raw:
        rows.append({k: r[k] for k in SUMMARY_COLUMNS})
        n = r["controls"].shape[0]
        t = np.arange(n + 1) * cfg.task.dt
        u = np.vstack([r["controls"], r["controls"][-1:]])  # the hold is still engaged at t_f
        traj.append(
            pd.DataFrame(
                {
                    "case": r["case"],
                    "t": t,
                    "q": r["states"][:, 0],
                    "qdot": r["states"][:, 1],
                    "u1": u[:, 0],
                    "u2": u[:, 1],
                    "u3": u[:, 2],
                    "k": r["stiffness"],
                    "d": r["damping"],
                    "P_rege": r["p_rege"],
                }
            )
        )
    return PendulumResults(pd.DataFrame(rows, columns=SUMMARY_COLUMNS), pd.concat(traj, ignore_index=True), raw)


def sweep_eta(
    cfg: PendulumConfig, w4_values: tuple[float, ...], tf_values: tuple[float, ...], threads: int = 0
) -> pd.DataFrame:
    """η, E, E_rege and J of the hybrid case over a grid of `w4` × `t_f` (one parallel call)."""
    grid = [(w4, tf) for tf in tf_values for w4 in w4_values]
    studies = [cfg.with_overrides(tf=tf, w4=w4).study() for (w4, tf) in grid]
    raw = _core.pendulum_run(studies, ["hybrid"] * len(grid), threads)
    return pd.DataFrame(
        [
            {
                "w4": w4,
                "tf": tf,
                "eta": r["eta"],
                "E": r["E"],
                "E_rege": r["E_rege"],
                "J": r["J"],
                "final_error": r["final_error"],
                "status": r["status"],
            }
            for (w4, tf), r in zip(grid, raw, strict=True)
        ]
    )


def config_dict(cfg: PendulumConfig) -> dict[str, Any]:
    return to_dict(cfg)


def write(
    results: PendulumResults,
    cfg: PendulumConfig,
    out: Path,
    started: Any,
    sweep: pd.DataFrame | None = None,
    command: str = "pendulum",
) -> list[Path]:
    """`pendulum.csv`, `pendulum_traj.csv`, `pendulum.png`, `pendulum.json` (and the sweep's
    `pendulum_sweep.csv` / `.png`), all or none."""
    from . import plots
    from .results import metadata, transaction

    names = ["pendulum.csv", "pendulum_traj.csv", "pendulum.png", "pendulum.json"]
    with transaction(out) as tx:
        tx.csv(results.summary, "pendulum.csv")
        tx.csv(results.trajectories, "pendulum_traj.csv")
        plots.pendulum_figure(results.trajectories, results.summary, tx.path("pendulum.png"), cfg.task.target)
        meta = metadata(command, config_dict(cfg), None, started)
        meta["cost_histories"] = {r["case"]: r["cost_history"] for r in results.raw}
        meta["projected_gradient"] = {r["case"]: r["projected_gradient"] for r in results.raw}
        tx.json(meta, "pendulum.json")
        if sweep is not None:
            tx.csv(sweep, "pendulum_sweep.csv")
            plots.sweep_figure(sweep, tx.path("pendulum_sweep.png"), PAPER_ETA_HYBRID)
            names += ["pendulum_sweep.csv", "pendulum_sweep.png"]
    return [out / n for n in names]
