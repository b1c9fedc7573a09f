"""The experiments, each declared once in its own module (`base.Experiment`) and
registered here: `REGISTRY[name]`, `get(name)`."""

from __future__ import annotations

from ..errors import InvalidInput
from .base import Experiment, PointOutcome, Progress
from .circuit import CIRCUIT
from .pendulum import PENDULUM
from .reach import REACH

#: Every experiment by its name (the one registration of each).
REGISTRY: dict[str, Experiment] = {e.name: e for e in (CIRCUIT, PENDULUM, REACH)}


def get(name: str) -> Experiment:
    """The experiment `name` (`reach`, `pendulum`, `circuit-test`), or `InvalidInput`."""
    if not isinstance(name, str) or name not in REGISTRY:
        raise InvalidInput(f"unknown experiment {name!r}; choose from {', '.join(REGISTRY)}")
    return REGISTRY[name]


__all__ = ["REGISTRY", "Experiment", "PointOutcome", "Progress", "get"]
