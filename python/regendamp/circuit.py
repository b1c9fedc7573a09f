"""The circuit test (paper §III-D, docs/MODEL.md §2): a simulated rig of two coupled
motors, the damper's switched circuit at PWM frequency, read by noisy multimeters."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from . import _core, columns
from ._core import CircuitSetup
from .errors import Cancelled
from .results import metadata, now, stale_report, transaction
from .worker import run_in_worker

COLUMNS = [
    "u",
    "D_r",
    "D_d",
    "d_theory",
    "P0_theory",
    "d_hat_mean",
    "d_hat_std",
    "P0_hat_mean",
    "P0_hat_std",
    "P0_true_mean",
    "omega_mean",
]


@dataclass
class CircuitResult:
    """`table` (as circuit_test.csv: one row per command, SI units) and `raw`, the
    per-repetition readings `(n, reps)`."""

    setup: CircuitSetup
    table: pd.DataFrame
    raw: dict[str, Any]
    started: Any = field(default_factory=now)

    @property
    def settings_key(self) -> str:
        return settings_key(self.setup)

    def save(self, out: Path | str, command: str = "circuit-test", formats: tuple[str, ...] = ("png",)) -> list[Path]:
        """`circuit_test.csv`, `circuit_test.png` and `circuit_test.json`, all or none;
        the figure also in the other `formats` (pdf, svg)."""
        from . import plots
        from .results import writing_into

        with writing_into(Path(out)) as out:
            rig, reps = self.setup["rig"], self.setup["sweep.reps"]
            title = f"simulated rig: {rig['pwm_hz']:g} Hz PWM, L = {rig['inductance'] * 1e3:g} mH, {reps} reps"
            with transaction(out) as tx:
                tx.remove(*stale_report(out, "circuit_test", self.settings_key))
                tx.csv(self.table, "circuit_test.csv")
                plots.circuit_figure(self.table, {f: tx.path(f"circuit_test.{f}") for f in formats}, title)
                params = {"setup": self.setup.to_dict(), "settings_key": self.settings_key}
                meta = metadata(command, params, self.setup["sweep.seed"], self.started)
                meta["units"] = {"circuit_test.csv": columns.units("circuit_test.csv")}
                tx.json(meta, "circuit_test.json")
            return [out / n for n in ("circuit_test.csv", *(f"circuit_test.{f}" for f in formats), "circuit_test.json")]


def settings_key(setup: CircuitSetup) -> str:
    """A digest of everything that determines the circuit test's results."""
    return setup.settings_key(_core.__version__)


def circuit_test(setup: CircuitSetup, *, reps: int | None = None, seed: int | None = None) -> CircuitResult:
    """Simulate the rig at every command of `sweep.u`, `reps` readings each.

    Parameters
    ----------
    setup
        The rig and the sweep (`CircuitSetup.default()` is the paper's).
    reps, seed
        Override `sweep.reps` and `sweep.seed`.
    """
    from .reaching import check_setup

    check_setup(setup, CircuitSetup)
    started = now()
    changes = {k: v for k, v in (("sweep.reps", reps), ("sweep.seed", seed)) if v is not None}
    if changes:
        setup = setup.replace(changes)
    raw, interrupted = run_in_worker("circuit-test", lambda c: _core.circuit_test(setup, c), len(setup["sweep.u"]))
    if interrupted or raw is None:
        raise Cancelled("circuit test: interrupted before it finished; nothing was written")
    reps_ = setup["sweep.reps"]
    ddof = 1 if reps_ > 1 else 0
    table = pd.DataFrame(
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
    )
    return CircuitResult(setup, table[COLUMNS], raw, started)
