"""Type stubs of the compiled extension `regendamp._core` (crates/regen-py).

The set-up classes are the core's typed set-ups; the functions convert arrays and map
errors, nothing more. The public, documented API is the `regendamp` package.
"""

from collections.abc import Callable
from os import PathLike
from typing import Any, ClassVar, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "BUILD_PROFILE",
    "CONDITIONS",
    "GIT_DIRTY",
    "GIT_SHA",
    "MAX_MOVEMENTS",
    "MAX_THREADS",
    "PACKAGED",
    "PENDULUM_CASES",
    "STATUSES",
    "Cancelled",
    "CircuitSetup",
    "ConfigError",
    "InvalidInput",
    "InvalidParameter",
    "NonFiniteError",
    "PendulumSetup",
    "ReachSetup",
    "RegenError",
    "RunControl",
    "__version__",
    "circuit_test",
    "damping_coefficients",
    "draw_targets",
    "field_docs",
    "pendulum_run",
    "plausibility_warning",
    "reach_plan",
    "reach_plan_many",
    "reach_run",
    "segment_sensitivities",
    "simulate",
]
__version__: str
BUILD_PROFILE: str
GIT_SHA: str
GIT_DIRTY: bool | None
CONDITIONS: list[str]
PENDULUM_CASES: list[str]
STATUSES: list[str]
MAX_MOVEMENTS: int
MAX_THREADS: int
#: The packaged experiment and study files, name → TOML text (`reach`, `sweeps/weights`).
PACKAGED: dict[str, str]

_F64 = npt.NDArray[np.float64]

class RegenError(Exception): ...
class Cancelled(RegenError): ...
class InvalidParameter(RegenError, ValueError): ...
class InvalidInput(RegenError, ValueError): ...
class ConfigError(RegenError, ValueError): ...
class NonFiniteError(RegenError, ArithmeticError): ...

@final
class ReachSetup:
    """The consecutive-reaching set-up; see `regendamp` for the documented API."""

    NAME: ClassVar[str]

    @staticmethod
    def default() -> ReachSetup: ...
    @staticmethod
    def from_toml(path: str | PathLike[str]) -> ReachSetup: ...
    @staticmethod
    def from_dict(data: dict[str, Any], warn: bool = True) -> ReachSetup: ...
    @staticmethod
    def _restore(data: dict[str, Any]) -> ReachSetup: ...
    def to_dict(self) -> dict[str, Any]: ...
    def to_toml(self) -> str: ...
    def replace(self, changes: dict[str, Any]) -> ReachSetup: ...
    def __getitem__(self, path: str, /) -> Any: ...
    def warnings(self) -> list[dict[str, Any]]: ...
    def settings_key(self, extra: str = "") -> str: ...
    def differences(self, other: ReachSetup | None = None) -> list[tuple[str, Any, Any]]: ...
    def __eq__(self, other: object, /) -> bool: ...
    def __hash__(self) -> int: ...
    def __reduce__(self) -> tuple[Any, tuple[dict[str, Any]]]: ...

@final
class PendulumSetup:
    """The pendulum study's set-up; see `regendamp` for the documented API."""

    NAME: ClassVar[str]

    @staticmethod
    def default() -> PendulumSetup: ...
    @staticmethod
    def from_toml(path: str | PathLike[str]) -> PendulumSetup: ...
    @staticmethod
    def from_dict(data: dict[str, Any], warn: bool = True) -> PendulumSetup: ...
    @staticmethod
    def _restore(data: dict[str, Any]) -> PendulumSetup: ...
    def to_dict(self) -> dict[str, Any]: ...
    def to_toml(self) -> str: ...
    def replace(self, changes: dict[str, Any]) -> PendulumSetup: ...
    def __getitem__(self, path: str, /) -> Any: ...
    def warnings(self) -> list[dict[str, Any]]: ...
    def settings_key(self, extra: str = "") -> str: ...
    def differences(self, other: PendulumSetup | None = None) -> list[tuple[str, Any, Any]]: ...
    def __eq__(self, other: object, /) -> bool: ...
    def __hash__(self) -> int: ...
    def __reduce__(self) -> tuple[Any, tuple[dict[str, Any]]]: ...

@final
class CircuitSetup:
    """The circuit test's set-up; see `regendamp` for the documented API."""

    NAME: ClassVar[str]

    @staticmethod
    def default() -> CircuitSetup: ...
    @staticmethod
    def from_toml(path: str | PathLike[str]) -> CircuitSetup: ...
    @staticmethod
    def from_dict(data: dict[str, Any], warn: bool = True) -> CircuitSetup: ...
    @staticmethod
    def _restore(data: dict[str, Any]) -> CircuitSetup: ...
    def to_dict(self) -> dict[str, Any]: ...
    def to_toml(self) -> str: ...
    def replace(self, changes: dict[str, Any]) -> CircuitSetup: ...
    def __getitem__(self, path: str, /) -> Any: ...
    def warnings(self) -> list[dict[str, Any]]: ...
    def settings_key(self, extra: str = "") -> str: ...
    def differences(self, other: CircuitSetup | None = None) -> list[tuple[str, Any, Any]]: ...
    def __eq__(self, other: object, /) -> bool: ...
    def __hash__(self) -> int: ...
    def __reduce__(self) -> tuple[Any, tuple[dict[str, Any]]]: ...

def damping_coefficients(setup: ReachSetup | PendulumSetup, u: _F64, case: str | None = None) -> dict[str, Any]:
    """`d`, `d_u`, `p0`, `p0_u`, `d_r`, `d_d` (arrays) and `u_r`, `d2_bar`, `d3_bar`, `alpha`."""

def simulate(
    setup: ReachSetup | PendulumSetup, controls: _F64, x0: _F64 | None = None, case: str | None = None
) -> dict[str, Any]:
    """`states`, `controls`, cumulative `energies`, `energy_names`, `dt` and per-sample observations."""

def segment_sensitivities(setup: ReachSetup, x0: _F64, controls: _F64) -> dict[str, Any]:
    """`states` (L+1, 6) from `x0` under `controls` (L, 3), `d_state` (L+1, 6, 6) = ∂x_k/∂x0,
    `d_params` (L+1, 6, P) = ∂x_k/∂p and `params`, the P parameter names (of `[plant]`)."""

def field_docs(name: str) -> list[dict[str, Any]]:
    """Every field of the set-up `name`: `path`, `unit`, `range`, `meaning`, `plausible`
    (`lo`, `hi`, `zero`, `source`; `like` for a pattern; empty for a setting)."""

def plausibility_warning(name: str, path: str, value: float) -> dict[str, Any] | None:
    """The warning for `value` at `path` (as `setup.warnings()` gives), or None."""

def draw_targets(setup: ReachSetup) -> _F64:
    """Targets `(trials, per_trial)`, one seeded stream per trial."""

def circuit_test(setup: CircuitSetup, control: RunControl | None = None) -> dict[str, Any]:
    """Theory per command (`u`, `d_r`, `d_d`, `d_theory`, `p0_theory`) and readings
    `(n, reps)`: `d_hat`, `p0_hat`, `p0_true`, `omega`, `omega_hat`, `i1`, `i2`, `i_r`."""

def pendulum_run(
    setups: list[PendulumSetup], cases: list[str], threads: int = ..., control: RunControl | None = None
) -> list[dict[str, Any]]:
    """One result per (set-up, case): scalars (`J`, `E`, `E_rege`, `eta`, …, `status`) and
    arrays (`states`, `controls`, `energies`, `stiffness`, `damping`, `p_rege`, `qddot`)."""

def reach_plan(
    setup: ReachSetup,
    condition: str,
    x0: _F64,
    target: float,
    warm_start: _F64 | None = None,
    warm_policy: tuple[_F64, _F64] | None = None,
    callback: Callable[[dict[str, Any]], bool | None] | None = None,
    control: RunControl | None = None,
) -> dict[str, Any]:
    """One plan: `status`, `message`, `iterations`, `J`, `cost_history`,
    `projected_gradient`, `states` (N+1, 6), `controls` (N, 3), `gains` (N, 3, 6)."""

def reach_plan_many(
    setup: ReachSetup, condition: str, x0s: _F64, targets: _F64, threads: int = ...
) -> list[dict[str, Any]]:
    """One plan per movement, planned in parallel."""

@final
class RunControl:
    """Progress and cancellation shared with a running `reach_run`."""

    def __init__(self) -> None: ...
    def movements_done(self) -> int: ...
    def cancel(self) -> None: ...
    def cancelled(self) -> bool: ...

def reach_run(
    setup: ReachSetup, condition: str, targets: _F64, threads: int = ..., control: RunControl | None = None
) -> list[dict[str, Any] | None]:
    """Per trial a dict of movement columns and concatenated trajectory samples, or `None`
    when the run was cancelled before the trial finished."""
