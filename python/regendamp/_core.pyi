"""Type stubs of the compiled extension `regendamp._core` (crates/regen-py).

Parameter dicts are built by the typed configs of the Python package
(`Damper.spec()`, `PendulumConfig.study()`, `ReachConfig.setup()`, `RigConfig`).
"""

from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str
BUILD_PROFILE: str
GIT_SHA: str
GIT_DIRTY: bool | None

_F64 = npt.NDArray[np.float64]

def damping_coefficients(damper_spec: dict[str, Any], u: _F64) -> dict[str, Any]:
    """`d`, `d_u`, `p0`, `p0_u`, `d_r`, `d_d` (arrays) and `u_r`, `d2_bar`, `d3_bar`, `alpha`."""

def simulate_maccepa(
    params: dict[str, float], damper_spec: dict[str, Any], x0: _F64, controls: _F64, dt: float, substeps: int
) -> dict[str, Any]:
    """`states` (N+1, 6), `energies` (N+1, 7) cumulative, `energy_names`, and per-sample
    `qddot`, `spring_force`, `spring_torque`, `stiffness`, `spring_energy`, `damping`,
    `p_rege`, `p_in1`, `p_in2`, `p_out`."""

def simulate_pendulum(
    params: dict[str, float], damper_spec: dict[str, Any], x0: _F64, controls: _F64, dt: float, substeps: int
) -> dict[str, Any]:
    """`states` (N+1, 2), `energies` (N+1, 4), `energy_names`, `qddot`, `stiffness`, `damping`, `p_rege`."""

def draw_targets(seed: int, trials: int, n: int, lo: float, hi: float, min_step: float, start: float = 0.0) -> _F64:
    """Targets `(trials, n)`, one seeded stream per trial."""

def circuit_test(rig: dict[str, Any], commands: _F64, reps: int, seed: int) -> dict[str, Any]:
    """Theory per command (`u`, `d_r`, `d_d`, `d_theory`, `p0_theory`) and readings
    `(n, reps)`: `d_hat`, `p0_hat`, `p0_true`, `omega`, `omega_hat`, `i1`, `i2`, `i_r`."""

def pendulum_run(studies: list[dict[str, Any]], cases: list[str], threads: int = 0) -> list[dict[str, Any]]:
    """One result per (study, case): scalars (`J`, `E`, `E_rege`, `eta`, …, `status`) and
    arrays (`states`, `controls`, `energies`, `stiffness`, `damping`, `p_rege`, `qddot`)."""

def reach_plan(
    setup: dict[str, Any], condition: str, x0s: _F64, targets: _F64, threads: int = 0
) -> list[dict[str, Any]]:
    """One plan per movement: `status`, `message`, `iterations`, `J`, `cost_history`,
    `projected_gradient`, `states` (N+1, 6), `controls` (N, 3), `gains` (N, 3, 6)."""

class RunControl:
    """Progress and cancellation shared with a running `reach_run`."""

    def __init__(self) -> None: ...
    def movements_done(self) -> int: ...
    def cancel(self) -> None: ...
    def cancelled(self) -> bool: ...

def reach_run(
    setup: dict[str, Any], condition: str, targets: _F64, threads: int = 0, control: RunControl | None = None
) -> list[dict[str, Any] | None]:
    """Per trial a dict of movement columns and concatenated trajectory samples, or `None`
    when the run was cancelled before the trial finished."""
