"""The circuit test (paper §III-D, docs/MODEL.md §2): a simulated rig of two coupled
motors, the damper's switched circuit at PWM frequency, read by noisy multimeters. One
unit of the store, `circuit_test`."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import _core, schema
from .._core import CircuitSetup
from ..errors import Cancelled, DamagedTable, InvalidInput
from ..store import Store, log, now
from ..worker import run_in_worker
from .base import Experiment, Finding, PointOutcome, Progress, check_progress

TABLE = schema.table("circuit_test.csv")
UNIT = "circuit_test"


def settings_key(setup: CircuitSetup) -> str:
    """A digest of everything that determines the circuit test's results."""
    return setup.settings_key(_core.__version__)


@dataclass
class CircuitResult:
    """`table` (as circuit_test.csv: one row per command, SI units) and `raw`, the
    per-repetition readings `(n, reps)`."""

    setup: CircuitSetup
    table: pd.DataFrame
    raw: dict[str, Any]
    started: Any = field(default_factory=now)

    @property
    def key(self) -> str:
        return settings_key(self.setup)

    def to_frame(self) -> pd.DataFrame:
        return self.table

    def plot(self, path: Any) -> None:
        """The circuit-test figure (d̂ and P̂0 against the theory) into `path`."""
        from .. import plots

        rig, reps = self.setup["rig"], self.setup["sweep.reps"]
        title = f"simulated rig: {rig['pwm_hz']:g} Hz PWM, L = {rig['inductance'] * 1e3:g} mH, {reps} reps"
        plots.circuit_figure(self.table, path, title)

    def save(self, out: Path | str, command: str = "circuit-test", formats: tuple[str, ...] = ("png",)) -> list[Path]:
        """`circuit_test.csv`, the figure and `circuit_test.json`, all or none."""
        store = Store(out)
        with store.writing():
            return write(store, self, command, formats)


def write(store: Store, r: CircuitResult, command: str, formats: tuple[str, ...]) -> list[Path]:
    with store.transaction(
        UNIT, command=command, key=r.key, setup=r.setup.to_dict(), seed=r.setup["sweep.seed"], started=r.started
    ) as tx:
        tx.table(r.table, "circuit_test.csv")
        tx.figure("circuit_test", formats, r.plot)
        tx.text(findings_text(r), "circuit_test.md")
        names = tx.names()
    return [store.path(n) for n in names]


def circuit_test(
    setup: CircuitSetup, *, reps: int | None = None, seed: int | None = None, progress: Progress | None = None
) -> CircuitResult:
    """Simulate the rig at every command of `sweep.u`, `reps` readings each.

    Parameters
    ----------
    setup
        The rig and the sweep (`CircuitSetup.default()` is the paper's).
    reps, seed
        Override `sweep.reps` and `sweep.seed`.
    """
    CIRCUIT.check_setup(setup)
    check_progress(progress)
    started = now()
    changes = {k: v for k, v in (("sweep.reps", reps), ("sweep.seed", seed)) if v is not None}
    if changes:
        setup = setup.replace(changes)

    def hook(done: int, total: int) -> None:
        if progress is not None:
            progress("circuit test", done, total)

    raw, interrupted = run_in_worker(
        "circuit-test", lambda c: _core.circuit_test(setup, c), len(setup["sweep.u"]), hook
    )
    if interrupted or raw is None:
        raise Cancelled("circuit test: interrupted before it finished; nothing was written")
    return CircuitResult(setup, TABLE.describe(table(raw, setup["sweep.reps"])), raw, started)


def table(raw: dict[str, Any], reps: int) -> pd.DataFrame:
    """circuit_test.csv from the core's readings."""
    ddof = 1 if reps > 1 else 0
    return pd.DataFrame(
        {
            "u": raw["u"],
            "D_r": raw["d_r"],
            "D_d": raw["d_d"],
            "d_theory": raw["d_theory"],
            "P0_theory": raw["p0_theory"],
            "d_hat_mean": raw["d_hat"].mean(axis=1),
            "d_hat_std": raw["d_hat"].std(axis=1, ddof=ddof),
            "P0_hat_mean": raw["p0_hat"].mean(axis=1),
            "P0_hat_std": raw["p0_hat"].std(axis=1, ddof=ddof),
            "P0_true_mean": raw["p0_true"].mean(axis=1),
            "omega_mean": raw["omega"].mean(axis=1),
        }
    )[TABLE.names]


def load(store: Store, setup: CircuitSetup, formats: tuple[str, ...]) -> CircuitResult | None:
    """The circuit test's result from the folder if its unit is fresh and whole; else None."""
    need = ["circuit_test.csv", "circuit_test.md", *(f"circuit_test.{f}" for f in formats)]
    if store.fresh(UNIT, settings_key(setup), need) is None:
        return None
    try:
        t = store.read_table(UNIT, "circuit_test.csv", rows=len(setup["sweep.u"]))
    except DamagedTable:
        return None
    return CircuitResult(setup, t, {})


def ensure(
    store: Store,
    setup: CircuitSetup,
    *,
    command: str = "circuit-test",
    progress: Progress | None = None,
    formats: tuple[str, ...] = ("png",),
    rerun: bool = False,
) -> CircuitResult:
    """The circuit test's unit in the folder: reused when fresh (unless `rerun`), else run."""
    done = None if rerun else load(store, setup, formats)
    if done is not None:
        return done
    log.info("running the circuit test …")
    r = circuit_test(setup, progress=progress)
    write(store, r, command, formats)
    return r


def findings(ct: pd.DataFrame, setup: CircuitSetup) -> list[Finding]:
    """The paper's claims about the circuit test, tested on the table."""
    rel = (ct["d_hat_mean"] - ct["d_theory"]).abs() / ct["d_theory"].where(ct["d_theory"] > 0)
    peak = float(ct.loc[ct["P0_hat_mean"].idxmax(), "u"])
    u_r = setup["rig.u_r"]
    if isinstance(u_r, str):  # "linear": u_r = d2_bar/d3_bar = R_m/(R_m + R_l)
        u_r = setup["rig.motor.r_m"] / (setup["rig.motor.r_m"] + setup["rig.motor.r_l"])
    reg = ct[(ct["u"] > 0) & (ct["u"] <= u_r)]
    lin_ratio = (reg["P0_hat_mean"] / reg["P0_theory"]).to_numpy()
    return [
        Finding(
            "the damping coefficient grows almost proportionally with u",
            bool(np.nanmax(rel) < 0.1),
            f"max |d̂ − d|/d = {100 * np.nanmax(rel):.1f} % over u > 0.",
        ),
        Finding(
            "the regeneration coefficient peaks at the switch-over point u_r",
            bool(abs(peak - u_r) <= 0.5 * np.diff(np.sort(ct["u"])).min()),
            f"P̂0 is largest at u = {peak:g} (u_r = {u_r:g}; the commands are {ct['u'].min():g} … {ct['u'].max():g}).",
        ),
        Finding(
            "P̂0 is not linear in u within each region",
            bool(np.ptp(lin_ratio) > 0.1),
            f"P̂0/P0 over u ∈ (0, {u_r:g}] ranges {lin_ratio.min():.2f}–{lin_ratio.max():.2f}: the estimator squares a "
            "time-averaged current, so under ideal switching it equals α·d2·D_r², not α·d2·D_r (docs/MODEL.md §2).",
        ),
    ]


def findings_text(r: CircuitResult) -> str:
    """circuit_test.md: the table's findings."""
    return "# Circuit test\n\n" + "\n".join(f.line() for f in findings(r.table, r.setup)) + "\n"


def rel_errors(t: pd.DataFrame) -> dict[str, float]:
    """How far the estimates are from the theory: mean |estimate − theory| / max theory."""
    d_scale = float(t["d_theory"].abs().max()) or 1.0
    p_scale = float(t["P0_theory"].abs().max()) or 1.0
    return {
        "d_hat_rel_err": float((t["d_hat_mean"] - t["d_theory"]).abs().mean() / d_scale),
        "P0_hat_rel_err": float((t["P0_hat_mean"] - t["P0_theory"]).abs().mean() / p_scale),
        "P0_true_rel_err": float((t["P0_true_mean"] - t["P0_theory"]).abs().mean() / p_scale),
    }


class CircuitExperiment(Experiment):
    name = "circuit-test"
    setup_class = CircuitSetup
    conditions = ("rig",)
    condition_word = "rig"
    metrics = schema._nullable(schema.CIRCUIT_METRICS)
    figure_metrics = tuple(c.name for c in schema.CIRCUIT_METRICS)
    unit_seconds = 0.5

    def base_setup(self, setup: Any, trials: int | None, targets: int | None, seed: int | None) -> Any:
        if trials is not None or targets is not None:
            raise InvalidInput("trials and targets do not apply to the circuit-test experiment")
        return setup.replace({"sweep.seed": seed}) if seed is not None else setup

    def work_units(self, setup: Any, shared: Any) -> int:
        return len(setup["sweep.u"])

    def point_key(self, setup: Any, condition: str, shared: Any) -> str:
        return settings_key(setup)

    def run_point(self, setup: Any, condition: str, shared: Any, jobs: int) -> PointOutcome:
        raw = _core.circuit_test(setup, None)
        return PointOutcome(rel_errors(table(raw, setup["sweep.reps"])))


CIRCUIT = CircuitExperiment()
