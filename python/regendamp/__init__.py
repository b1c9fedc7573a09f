"""regendamp: variable impedance actuators with hybrid dynamic/regenerative damping.

Simulation (Rust core), iLQR planning and the experiments of Wu & Howard, "Energy
regenerative damping in variable impedance actuators for long-term robotic deployment".
"""

from __future__ import annotations

from . import _core
from .errors import Cancelled, ConfigError, InvalidInput, InvalidParameter, NonFiniteError, RegenError
from .plant import Damper, MaccepaParams, MotorCircuit, PendulumParams, simulate_maccepa, simulate_pendulum

__version__: str = _core.__version__
BUILD_PROFILE: str = _core.BUILD_PROFILE

__all__ = [
    "BUILD_PROFILE",
    "Cancelled",
    "ConfigError",
    "Damper",
    "InvalidInput",
    "InvalidParameter",
    "MaccepaParams",
    "MotorCircuit",
    "NonFiniteError",
    "PendulumParams",
    "RegenError",
    "__version__",
    "simulate_maccepa",
    "simulate_pendulum",
]
