"""The pendulum study (paper §IV, docs/MODEL.md §3): five damping cases, planned by iLQR
in the Rust core, executed open loop, measured, tabulated and plotted; optionally η of the
hybrid case over a `w4 × t_f` grid. One unit of the store, `pendulum`."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import _core, analysis, schema
from .._core import PendulumSetup
from ..errors import Cancelled, InvalidInput
from ..store import Store, now
from ..worker import run_in_worker
from .base import Experiment, Finding, PointOutcome, Progress, check_jobs, check_progress

#: The five cases, in the core's order.
CASES: tuple[str, ...] = schema.CASES
PAPER_ETA_HYBRID = 0.274
#: Statuses of plans to trust.
SUCCESS = analysis.SUCCESS
SUMMARY = schema.table("pendulum.csv")
TRAJECTORIES = schema.table("pendulum_traj.csv")
SWEEP = schema.table("pendulum_sweep.csv")
UNIT = "pendulum"


def settings_key(setup: PendulumSetup, swept: bool) -> str:
    """A digest of everything that determines the study's results (with or without the sweep)."""
    return setup.settings_key(f"sweep={swept}|{_core.__version__}")


def _context(setup: PendulumSetup) -> dict[str, float]:
    return {"horizon": setup["task.tf"]}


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

    @property
    def key(self) -> str:
        return settings_key(self.setup, self.sweep is not None)

    def to_frame(self) -> pd.DataFrame:
        return self.table

    def plot(self, path: Any) -> None:
        """The pendulum figure (trajectories, stiffness, damping, energies) into `path`."""
        from .. import plots

        plots.pendulum_figure(self.trajectories, self.table, path, self.setup["task.target"])

    def save(self, out: Path | str, command: str = "pendulum", formats: tuple[str, ...] = ("png",)) -> list[Path]:
        """`pendulum.csv`, `pendulum_traj.csv`, the figure and `pendulum.json` (and the
        sweep's `pendulum_sweep.csv` and figure), all or none."""
        store = Store(out)
        with store.writing():
            return write(store, self, command, formats)


def write(store: Store, r: PendulumResult, command: str, formats: tuple[str, ...]) -> list[Path]:
    from .. import plots

    ctx = _context(r.setup)
    with store.transaction(UNIT, command=command, key=r.key, setup=r.setup.to_dict(), started=r.started) as tx:
        tx.table(r.table, "pendulum.csv", context=ctx)
        tx.table(r.trajectories, "pendulum_traj.csv", context=ctx)
        tx.figure("pendulum", formats, r.plot)
        tx.text("# Pendulum\n\n" + "\n".join(f.line() for f in findings(r.table)) + "\n", "pendulum.md")
        if r.sweep is not None:
            tx.table(r.sweep, "pendulum_sweep.csv")
            tx.figure("pendulum_sweep", formats, lambda p: plots.sweep_figure(r.sweep, p, PAPER_ETA_HYBRID))
        tx.details = {
            "swept": r.sweep is not None,
            "cost_histories": {x["case"]: x["cost_history"] for x in r.raw},
            "projected_gradient": {x["case"]: x["projected_gradient"] for x in r.raw},
        }
        names = tx.names()
    return [store.path(n) for n in names]


def _run(setups: list[PendulumSetup], cases: list[str], jobs: int, what: str, progress: Progress | None) -> Any:
    """The core's pendulum runs, interruptible by Ctrl-C (then `Cancelled`, nothing kept)."""

    def hook(done: int, total: int) -> None:
        if progress is not None:
            progress(what, done, total)

    raw, interrupted = run_in_worker("pendulum", lambda c: _core.pendulum_run(setups, cases, jobs, c), len(cases), hook)
    if interrupted or raw is None:
        raise Cancelled(f"{what}: interrupted before it finished; nothing was written")
    return raw


def pendulum(
    setup: PendulumSetup,
    *,
    cases: tuple[str, ...] | list[str] | None = None,
    sweep: bool = False,
    jobs: int = 0,
    progress: Progress | None = None,
) -> PendulumResult:
    """Plan and execute the damping cases (in parallel in the core).

    Parameters
    ----------
    setup
        The study's set-up (`PendulumSetup.default()` is the paper's).
    cases
        Which of "hybrid", "dynamic", "regenerative", "fixed", "critical" to run (default all).
    sweep
        Also sweep η of the hybrid case over the grid `sweep.w4 × sweep.tf`.
    jobs
        Worker threads (0 = all cores); results do not depend on it.
    """
    PENDULUM.check_setup(setup)
    check_jobs(jobs)
    check_progress(progress)
    if not isinstance(sweep, bool | np.bool_):
        raise InvalidInput(f"sweep must be True or False, got {sweep!r}")
    # (A single name is one case, as rd.reach takes one condition; `list("hybrid")` is letters.)
    chosen = PENDULUM.parse_conditions(None if cases is None else [cases] if isinstance(cases, str) else list(cases))
    started = now()
    raw = _run([setup] * len(chosen), list(chosen), jobs, "pendulum cases", progress)
    dt = setup["task.dt"]
    rows, traj = [], []
    for r in raw:
        rows.append({k: r[k] for k in SUMMARY.names})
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
    table = pd.DataFrame(rows, columns=SUMMARY.names)
    swept = SWEEP.describe(sweep_eta(setup, jobs=jobs, progress=progress)) if sweep else None
    traj_frame = TRAJECTORIES.describe(pd.concat(traj, ignore_index=True))
    return PendulumResult(setup, SUMMARY.describe(table), traj_frame, raw, swept, started)


def findings(p: pd.DataFrame) -> list[Finding]:
    """The paper's claims about the pendulum cases, tested on the table."""
    m = p.set_index("case")
    st, os_ = m["settling_time"], m["peak_overshoot"]
    eta = float(m.loc["hybrid", "eta"])
    fastest = st[["hybrid", "dynamic"]].max()
    return [
        Finding(
            "the critically damped system is the slowest and does not overshoot",
            bool(st.idxmax() == "critical" and os_["critical"] < 1e-3),
            "settling: " + ", ".join(f"{c} {st[c]:.2f} s" for c in st.index) + ".",
        ),
        Finding(
            "fixed damping (d = d2_bar) is faster than critical damping",
            bool(st["fixed"] < st["critical"]),
            f"{st['fixed']:.2f} vs {st['critical']:.2f} s.",
        ),
        Finding(
            "regenerative braking overshoots more than hybrid and dynamic braking",
            bool(os_["regenerative"] > max(os_["hybrid"], os_["dynamic"])),
            "peak overshoot (rad): " + ", ".join(f"{c} {os_[c]:.4f}" for c in os_.index) + ".",
        ),
        Finding(
            "hybrid and dynamic braking reach the target quickest",
            bool(fastest <= st[["regenerative", "fixed", "critical"]].min()),
            f"hybrid {st['hybrid']:.2f} s, dynamic {st['dynamic']:.2f} s.",
        ),
        Finding(
            "dynamic braking recovers no energy",
            bool(abs(m.loc["dynamic", "E_rege"]) < 1e-12),
            f"E_rege = {m.loc['dynamic', 'E_rege']:.3g} J.",
        ),
        Finding(
            "the hybrid scheme recovers 27.4 % of the work",
            bool(abs(eta - PAPER_ETA_HYBRID) < 0.02),
            f"η = {100 * eta:.1f} %; see the w4 × t_f sweep below for why it differs.",
        ),
    ]


def sweep_eta(setup: PendulumSetup, jobs: int = 0, progress: Progress | None = None) -> pd.DataFrame:
    """η, E, E_rege and J of the hybrid case over `sweep.w4 × sweep.tf` (one parallel call)."""
    grid = [(w4, tf) for tf in setup["sweep.tf"] for w4 in setup["sweep.w4"]]
    setups = [setup.replace({"weights.w4": w4, "task.tf": tf}) for (w4, tf) in grid]
    raw = _run(setups, ["hybrid"] * len(grid), jobs, "pendulum w4 × t_f sweep", progress)
    return pd.DataFrame(
        [{"w4": w4, "tf": tf, **{k: r[k] for k in SWEEP.names[2:]}} for (w4, tf), r in zip(grid, raw, strict=True)],
        columns=SWEEP.names,
    )


def load(store: Store, setup: PendulumSetup, swept: bool, formats: tuple[str, ...]) -> PendulumResult | None:
    """The study's result from the folder if its unit is fresh and whole; else None."""
    need = ["pendulum.csv", "pendulum_traj.csv", "pendulum.md", *(f"pendulum.{f}" for f in formats)]
    if swept:
        need += ["pendulum_sweep.csv", *(f"pendulum_sweep.{f}" for f in formats)]
    if store.fresh(UNIT, settings_key(setup, swept), need) is None:
        return None
    from ..errors import DamagedTable

    ctx = _context(setup)
    try:
        table = store.read_table(UNIT, "pendulum.csv", rows=len(CASES), context=ctx)
        traj = store.read_table(UNIT, "pendulum_traj.csv", context=ctx)
        grid = len(setup["sweep.w4"]) * len(setup["sweep.tf"])
        sweep = store.read_table(UNIT, "pendulum_sweep.csv", rows=grid) if swept else None
    except DamagedTable:
        return None
    return PendulumResult(setup, table, traj, [], sweep)


def ensure(
    store: Store,
    setup: PendulumSetup,
    *,
    sweep: bool,
    command: str = "pendulum",
    jobs: int = 0,
    progress: Progress | None = None,
    formats: tuple[str, ...] = ("png",),
    rerun: bool = False,
) -> PendulumResult:
    """The study's unit in the folder: reused when fresh (unless `rerun`), else run and written."""
    from ..store import log

    done = None if rerun else load(store, setup, sweep, formats)
    if done is not None:
        return done
    log.info("running the pendulum study%s …", " and its w4 × t_f sweep" if sweep else "")
    r = pendulum(setup, sweep=sweep, jobs=jobs, progress=progress)
    write(store, r, command, formats)
    return r


class PendulumExperiment(Experiment):
    name = "pendulum"
    setup_class = PendulumSetup
    conditions = CASES
    condition_word = "case"
    metrics = schema._nullable(schema.PENDULUM_METRICS)
    figure_metrics = ("settling_time", "E", "E_rege", "E_net", "eta", "J")
    pareto = ("settling_time", "E_net")
    unit_seconds = 0.03

    def context(self, setup: Any) -> dict[str, float]:
        return _context(setup)

    def point_key(self, setup: Any, condition: str, shared: Any) -> str:
        return setup.settings_key(f"case={condition}|{_core.__version__}")

    def run_point(self, setup: Any, condition: str, shared: Any, jobs: int) -> PointOutcome:
        raw = _core.pendulum_run([setup], [condition], jobs, None)[0]
        return PointOutcome({c.name: raw[c.name] for c in schema.PENDULUM_METRICS})


PENDULUM = PendulumExperiment()
