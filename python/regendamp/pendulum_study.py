"""The pendulum study (paper §IV, docs/MODEL.md §3): five damping cases, planned by iLQR
in the Rust core, executed open loop, measured, tabulated and plotted."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import _core, columns
from ._core import PendulumSetup
from .errors import Cancelled, InvalidInput
from .results import metadata, now, stale_report, transaction
from .worker import run_in_worker

#: The five cases, in the core's order.
CASES: tuple[str, ...] = tuple(_core.PENDULUM_CASES)
PAPER_ETA_HYBRID = 0.274

SUMMARY_COLUMNS = [
    "case",
    "J",
    "E",
    "E_rege",
    "E_net",
    "eta",
    "final_error",
    "peak_overshoot",
    "settling_time",
    "settled",
    "iterations",
    "status",
]
TRAJ_COLUMNS = ["case", "t", "q", "qdot", "u1", "u2", "u3", "k", "d", "P_rege"]
SWEEP_COLUMNS = ["w4", "tf", "eta", "E", "E_rege", "J", "final_error", "status"]


@dataclass
class PendulumResult:
    """`table` (as pendulum.csv), `trajectories` (as pendulum_traj.csv) and, when swept,
    `sweep` (as pendulum_sweep.csv); `raw` holds the core's per-case records."""

    setup: PendulumSetup
    table: pd.DataFrame
    trajectories: pd.DataFrame
    raw: list[dict[str, Any]]
    sweep: pd.DataFrame | None = None
    started: Any = field(default_factory=now)

    def save(self, out: Path | str, command: str = "pendulum", formats: tuple[str, ...] = ("png",)) -> list[Path]:
        """`pendulum.csv`, `pendulum_traj.csv`, `pendulum.png`, `pendulum.json` (and the
        sweep's `pendulum_sweep.csv` / `.png`), all or none; figures also in the other
        `formats` (pdf, svg)."""
        from . import plots
        from .results import writing_into

        with writing_into(Path(out)) as out:
            names = ["pendulum.csv", "pendulum_traj.csv", "pendulum.png", "pendulum.json"]
            with transaction(out) as tx:
                tx.remove(*stale_report(out, "pendulum", self.settings_key))
                if self.sweep is None:  # a sweep of earlier settings must not stay beside these
                    tx.remove(*(p.name for p in out.glob("pendulum_sweep.*")))
                tx.csv(self.table, "pendulum.csv")
                tx.csv(self.trajectories, "pendulum_traj.csv")
                plots.pendulum_figure(
                    self.trajectories,
                    self.table,
                    {f: tx.path(f"pendulum.{f}") for f in formats},
                    self.setup["task.target"],
                )
                names += [f"pendulum.{f}" for f in formats if f != "png"]
                meta = metadata(
                    command, {"setup": self.setup.to_dict(), "settings_key": self.settings_key}, None, self.started
                )
                meta["swept"] = self.sweep is not None
                tables = ["pendulum.csv", "pendulum_traj.csv"] + (
                    ["pendulum_sweep.csv"] if self.sweep is not None else []
                )
                meta["units"] = {f: columns.units(f) for f in tables}
                meta["cost_histories"] = {r["case"]: r["cost_history"] for r in self.raw}
                meta["projected_gradient"] = {r["case"]: r["projected_gradient"] for r in self.raw}
                tx.json(meta, "pendulum.json")
                if self.sweep is not None:
                    tx.csv(self.sweep, "pendulum_sweep.csv")
                    plots.sweep_figure(
                        self.sweep, {f: tx.path(f"pendulum_sweep.{f}") for f in formats}, PAPER_ETA_HYBRID
                    )
                    names += ["pendulum_sweep.csv", *(f"pendulum_sweep.{f}" for f in formats)]
            return [out / n for n in names]

    @property
    def settings_key(self) -> str:
        return settings_key(self.setup, self.sweep is not None)


def settings_key(setup: PendulumSetup, swept: bool) -> str:
    """A digest of everything that determines the study's results (with or without the sweep)."""
    return setup.settings_key(f"sweep={swept}|{_core.__version__}")


def pendulum(
    setup: PendulumSetup, *, cases: tuple[str, ...] = CASES, sweep: bool = False, jobs: int = 0
) -> PendulumResult:
    """Plan and execute the damping cases (in parallel in the core).

    Parameters
    ----------
    setup
        The study's set-up (`PendulumSetup.default()` is the paper's).
    cases
        Which of "hybrid", "dynamic", "regenerative", "fixed", "critical" to run.
    sweep
        Also sweep η of the hybrid case over the grid `sweep.w4 × sweep.tf`.
    jobs
        Worker threads (0 = all cores); results do not depend on it.
    """
    from .reaching import check_jobs, check_setup

    check_setup(setup, PendulumSetup)
    check_jobs(jobs)
    bad = [c for c in cases if c not in CASES]
    if bad or not cases:
        raise InvalidInput(f"unknown or no pendulum case(s) {bad}; choose from {', '.join(CASES)}")
    started = now()
    raw = _run([setup] * len(cases), list(cases), jobs, "pendulum")
    rows, traj = [], []
    dt = setup["task.dt"]
    for r in raw:
        rows.append({k: r[k] for k in SUMMARY_COLUMNS})
        n = r["controls"].shape[0]
        u = np.vstack([r["controls"], r["controls"][-1:]])  # the hold is still engaged at t_f
        traj.append(
            pd.DataFrame(
                {
                    "case": r["case"],
                    "t": np.arange(n + 1) * dt,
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
    table = pd.DataFrame(rows, columns=SUMMARY_COLUMNS)
    swept = sweep_eta(setup, jobs=jobs) if sweep else None
    return PendulumResult(setup, table, pd.concat(traj, ignore_index=True), raw, swept, started)


def _run(setups: list[PendulumSetup], cases: list[str], jobs: int, what: str) -> list[dict[str, Any]]:
    """The core's pendulum runs, interruptible by Ctrl-C (then `Cancelled`, nothing kept)."""
    raw, interrupted = run_in_worker("pendulum", lambda c: _core.pendulum_run(setups, cases, jobs, c), len(cases))
    if interrupted or raw is None:
        raise Cancelled(f"{what}: interrupted before it finished; nothing was written")
    return raw


def sweep_eta(setup: PendulumSetup, jobs: int = 0) -> pd.DataFrame:
    """η, E, E_rege and J of the hybrid case over `sweep.w4 × sweep.tf` (one parallel call)."""
    grid = [(w4, tf) for tf in setup["sweep.tf"] for w4 in setup["sweep.w4"]]
    setups = [setup.replace({"weights.w4": w4, "task.tf": tf}) for (w4, tf) in grid]
    raw = _run(setups, ["hybrid"] * len(grid), jobs, "the w4 × t_f sweep")
    return pd.DataFrame(
        [{"w4": w4, "tf": tf, **{k: r[k] for k in SWEEP_COLUMNS[2:]}} for (w4, tf), r in zip(grid, raw, strict=True)],
        columns=SWEEP_COLUMNS,
    )
