"""The circuit test (paper §III-D, MODEL.md §2): a simulated rig of two coupled motors,
the damper's switched circuit at PWM frequency, read by noisy multimeters."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import _core
from .config import load, to_dict
from .errors import InvalidParameter
from .plant import MotorCircuit


@dataclass(frozen=True)
class RigConfig:
    v_bb: float = 10.0
    u_r: float | str = 0.5
    pwm_hz: float = 490.0
    inductance: float = 1.0e-3
    rotor_inertia: float = 4.0e-7
    gear_inertia: float = 0.0
    friction: float = 1.0e-4
    diode_drop: float = 1.0
    blocking_voltage: float = 100.0
    settle_time: float = 0.5
    average_time: float = 0.2
    noise_rel: float = 0.005
    noise_abs: float = 1.0e-4
    motor: MotorCircuit = field(default_factory=lambda: MotorCircuit(n_d=20.0))


@dataclass(frozen=True)
class SweepConfig:
    u: tuple[float, ...] = tuple(round(0.1 * i, 10) for i in range(11))
    reps: int = 10
    seed: int = 0


@dataclass(frozen=True)
class CircuitConfig:
    rig: RigConfig = field(default_factory=RigConfig)
    sweep: SweepConfig = field(default_factory=SweepConfig)

    @classmethod
    def load(cls, path: Path | None = None) -> CircuitConfig:
        return load(cls, path, "circuit_test")

    def with_overrides(self, **changes: Any) -> CircuitConfig:
        """Override rig fields (`pwm_hz`, `inductance`, …) and sweep fields (`reps`, `seed`)."""
        rig_fields = {f.name for f in dataclasses.fields(RigConfig)}
        sweep_fields = {f.name for f in dataclasses.fields(SweepConfig)}
        rig = {k: v for k, v in changes.items() if k in rig_fields and v is not None}
        sweep = {k: v for k, v in changes.items() if k in sweep_fields and v is not None}
        unknown = set(changes) - rig_fields - sweep_fields
        if unknown:
            raise TypeError(f"unknown override(s): {', '.join(sorted(unknown))}")
        return dataclasses.replace(
            self, rig=dataclasses.replace(self.rig, **rig), sweep=dataclasses.replace(self.sweep, **sweep)
        )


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
class CircuitResults:
    table: pd.DataFrame
    raw: dict[str, Any]


def run(cfg: CircuitConfig) -> CircuitResults:
    """Simulate the sweep; one table row per command (SI: Nms/rad, W·s²/rad², rad/s)."""
    s = cfg.sweep
    if s.reps < 1:
        raise InvalidParameter(f"reps must be >= 1, got {s.reps}")
    u = np.asarray(s.u, dtype=float)
    if not np.isfinite(u).all():
        raise InvalidParameter("commands must be finite")
    rig = dataclasses.asdict(cfg.rig)
    for k, v in rig.items():
        if isinstance(v, float) and not math.isfinite(v):
            raise InvalidParameter(f"rig.{k} = {v} is not finite")
    raw = _core.circuit_test(rig, u, s.reps, s.seed)
    ddof = 1 if s.reps > 1 else 0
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
    return CircuitResults(table[COLUMNS], raw)


def config_dict(cfg: CircuitConfig) -> dict[str, Any]:
    return to_dict(cfg)


def write(
    results: CircuitResults, cfg: CircuitConfig, out: Path, started: Any, command: str = "circuit-test"
) -> list[Path]:
    """`circuit_test.csv`, `circuit_test.png` and `circuit_test.json`, all or none."""
    from . import plots
    from .results import metadata, transaction

    s = cfg.sweep
    title = f"simulated rig: {cfg.rig.pwm_hz:g} Hz PWM, L = {cfg.rig.inductance * 1e3:g} mH, {s.reps} reps"
    with transaction(out) as tx:
        tx.csv(results.table, "circuit_test.csv")
        plots.circuit_figure(results.table, tx.path("circuit_test.png"), title)
        tx.json(metadata(command, config_dict(cfg), s.seed, started), "circuit_test.json")
    return [out / n for n in ("circuit_test.csv", "circuit_test.png", "circuit_test.json")]
