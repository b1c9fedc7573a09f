"""regendamp: variable impedance actuators with hybrid dynamic/regenerative damping.

Simulation (Rust core), iLQR planning and the experiments of Wu & Howard, "Energy
regenerative damping in variable impedance actuators for long-term robotic deployment".

The public API (docs/api.md)::

    import regendamp as rd
    s = rd.ReachSetup.default().replace({"plant.inertia": 0.0045})
    p = rd.plan(s, "VSVD", target=1.0)
    res = rd.reach(s, "VSVD", trials=2, targets=5)
    table = rd.sweep("damper_design", out="results/sweep")   # a design study
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from . import _core
from ._core import CircuitSetup, PendulumSetup, ReachSetup
from .errors import Cancelled, ConfigError, InvalidInput, InvalidParameter, NonFiniteError, RegenError

__version__: str = _core.__version__
BUILD_PROFILE: str = _core.BUILD_PROFILE
#: The four conditions (paper §V-C), in the core's order.
CONDITIONS: tuple[str, ...] = tuple(_core.CONDITIONS)
#: Solver statuses, as the result files name them.
STATUSES: tuple[str, ...] = tuple(_core.STATUSES)

# The rest loads on first use (numpy, pandas, pyarrow and matplotlib take a while), so that
# `import regendamp` and the command start at once.
_LAZY = {
    "CircuitResult": ".circuit",
    "circuit_test": ".circuit",
    "PendulumResult": ".pendulum_study",
    "pendulum": ".pendulum_study",
    "Plan": ".planning",
    "Trajectory": ".planning",
    "damping": ".planning",
    "plan": ".planning",
    "simulate": ".planning",
    "ConditionResult": ".reaching",
    "ReachResult": ".reaching",
    "reach": ".reaching",
    "read_targets": ".reaching",
    "SweepSpec": ".sweeping",
    "sweep": ".sweeping",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'regendamp' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "BUILD_PROFILE",
    "CONDITIONS",
    "STATUSES",
    "Cancelled",
    "CircuitResult",
    "CircuitSetup",
    "ConditionResult",
    "ConfigError",
    "InvalidInput",
    "InvalidParameter",
    "NonFiniteError",
    "PendulumResult",
    "PendulumSetup",
    "Plan",
    "ReachResult",
    "ReachSetup",
    "RegenError",
    "SweepSpec",
    "Trajectory",
    "__version__",
    "circuit_test",
    "damping",
    "pendulum",
    "plan",
    "reach",
    "read_targets",
    "simulate",
    "sweep",
]
