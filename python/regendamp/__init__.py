"""regendamp: variable impedance actuators with hybrid dynamic/regenerative damping.

Simulation (Rust core), iLQR planning and the experiments of Wu & Howard, "Energy
regenerative damping in variable impedance actuators for long-term robotic deployment".

The public API (docs/api.md)::

    import regendamp as rd
    s = rd.ReachSetup.default().replace({"plant.inertia": 0.0045})
    p = rd.plan(s, "VSVD", target=1.0)
    res = rd.reach(s, "VSVD", trials=2, targets=5)
    table = rd.sweep("damper_design", out="results/sweep")   # a design study

Everything loads on first use (the compiled core, numpy, pandas, matplotlib), so that
`import regendamp` and the command start at once.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_LAZY = {
    "_core": ("._core", None),
    "__version__": ("._core", "__version__"),
    "BUILD_PROFILE": ("._core", "BUILD_PROFILE"),
    "CircuitSetup": ("._core", "CircuitSetup"),
    "PendulumSetup": ("._core", "PendulumSetup"),
    "ReachSetup": ("._core", "ReachSetup"),
    "CONDITIONS": (".schema", "CONDITIONS"),
    "STATUSES": (".schema", "STATUSES"),
    "Cancelled": (".errors", "Cancelled"),
    "ConfigError": (".errors", "ConfigError"),
    "DamagedTable": (".errors", "DamagedTable"),
    "InvalidInput": (".errors", "InvalidInput"),
    "InvalidParameter": (".errors", "InvalidParameter"),
    "NonFiniteError": (".errors", "NonFiniteError"),
    "RegenError": (".errors", "RegenError"),
    "CircuitResult": (".experiments.circuit", "CircuitResult"),
    "circuit_test": (".experiments.circuit", "circuit_test"),
    "PendulumResult": (".experiments.pendulum", "PendulumResult"),
    "pendulum": (".experiments.pendulum", "pendulum"),
    "ConditionResult": (".experiments.reach", "ConditionResult"),
    "ReachResult": (".experiments.reach", "ReachResult"),
    "reach": (".experiments.reach", "reach"),
    "read_targets": (".experiments.targets", "read_targets"),
    "Plan": (".planning", "Plan"),
    "Trajectory": (".planning", "Trajectory"),
    "damping": (".planning", "damping"),
    "plan": (".planning", "plan"),
    "simulate": (".planning", "simulate"),
    "sweep": (".api", "sweep"),
    "robustness": (".api", "robustness"),
    "energy": (".api", "energy"),
    "summary": (".overview", "summary"),
    "identify_plant": (".identification", "identify_plant"),
    "identify_circuit": (".identification", "identify_circuit"),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module, attr = _LAZY[name]
        mod = import_module(module, __name__)
        value = mod if attr is None else getattr(mod, attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'regendamp' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = sorted(n for n in _LAZY if n != "_core")
