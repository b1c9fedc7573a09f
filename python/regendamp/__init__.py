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

from . import _core
from ._core import CircuitSetup, PendulumSetup, ReachSetup
from .circuit import CircuitResult, circuit_test
from .errors import Cancelled, ConfigError, InvalidInput, InvalidParameter, NonFiniteError, RegenError
from .pendulum_study import PendulumResult, pendulum
from .planning import Plan, Trajectory, damping, plan, simulate
from .reaching import CONDITIONS, ConditionResult, ReachResult, reach, read_targets
from .sweep import SweepSpec, sweep

__version__: str = _core.__version__
BUILD_PROFILE: str = _core.BUILD_PROFILE
#: Solver statuses, as the result files name them.
STATUSES: tuple[str, ...] = tuple(_core.STATUSES)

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
