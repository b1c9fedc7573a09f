"""Planning one movement with iLQR, and simulating a control sequence (docs/MODEL.md §4, §6).

`plan()` and `simulate()` are the building blocks of the experiments, public so that a
notebook can ask its own questions: one movement, another motor, a warm start.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from . import _core, schema
from ._core import PendulumSetup, ReachSetup
from .errors import Cancelled, InvalidInput
from .worker import run_in_worker


def check_setup(setup: Any, kind: type | tuple[type, ...]) -> None:
    """`InvalidInput` unless `setup` is a `kind` (a ReachSetup, PendulumSetup, …)."""
    if not isinstance(setup, kind):
        kinds = kind if isinstance(kind, tuple) else (kind,)
        raise InvalidInput(f"expected a {' or '.join(k.__name__ for k in kinds)}, got {type(setup).__name__}")


def check_condition(name: Any) -> str:
    """The condition's canonical name (case-insensitive), or `InvalidInput`."""
    if isinstance(name, str) and name.upper() in schema.CONDITIONS:
        return name.upper()
    raise InvalidInput(f"unknown condition {name!r}; choose from {', '.join(schema.CONDITIONS)}")


STATE_NAMES = ("q", "qdot", "theta1", "theta2", "theta1dot", "theta2dot")
CONTROL_NAMES = ("u1", "u2", "u3")


@dataclass(frozen=True, eq=False)  # (arrays: == would be ambiguous; identity instead)
class Plan:
    """An iLQR plan of one movement.

    Attributes
    ----------
    status : str
        "converged", "nothing_to_optimise" (every control fixed by its bounds),
        "iteration_limit", "line_search_failed", "non_finite", "regularization_limit"
        or "stopped" (by the callback); `message` says more.
    cost : float
        The plan's cost `J`.
    iterations : int
        iLQR iterations, over every start (`starts.extra`) and every stage of the
        smoothing homotopy.
    cost_history : list of float
        The cost after every accepted iteration of the solve that made this plan (the first
        entry is its start's): the best start's last smoothing stage, so with several
        starts or stages it has fewer entries than `iterations`.
    projected_gradient : float
        Inf-norm of the projected gradient `∂J/∂u` at the plan.
    states : ndarray, shape (N+1, 6)
        `q, q̇, θ1, θ2, θ̇1, θ̇2` on the control grid (rad, rad/s).
    controls : ndarray, shape (N, 3)
        `u1, u2` (rad) and `u3` (duty), held over each interval.
    gains : ndarray, shape (N, 3, 6)
        The feedback gains `K_k` of the final backward pass.
    dt : float
        The control interval, s.
    """

    status: str
    message: str
    cost: float
    iterations: int
    cost_history: list[float]
    projected_gradient: float
    states: npt.NDArray[np.float64]
    controls: npt.NDArray[np.float64]
    gains: npt.NDArray[np.float64]
    dt: float
    condition: str
    target: float

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    def to_frame(self) -> pd.DataFrame:
        """`t, q, qdot, theta1, theta2, theta1dot, theta2dot, u1, u2, u3` on the grid
        (the last row repeats the last control: the hold is still engaged)."""
        n = self.controls.shape[0]
        u = np.vstack([self.controls, self.controls[-1:]])
        data: dict[str, Any] = {"t": np.arange(n + 1) * self.dt}
        data.update({name: self.states[:, i] for i, name in enumerate(STATE_NAMES)})
        data.update({name: u[:, i] for i, name in enumerate(CONTROL_NAMES)})
        return _described(pd.DataFrame(data))


def _described(df: pd.DataFrame) -> pd.DataFrame:
    """A frame of samples with its units and meanings in `attrs` (docs/columns.md,
    `Trajectory.to_frame()`; a pendulum's own columns are in the same table's note)."""
    from . import schema

    return schema.table("Trajectory.to_frame()").describe(df)


def _plan(raw: dict[str, Any], dt: float, condition: str, target: float) -> Plan:
    return Plan(
        status=raw["status"],
        message=raw["message"],
        cost=raw["J"],
        iterations=raw["iterations"],
        cost_history=list(raw["cost_history"]),
        projected_gradient=raw["projected_gradient"],
        states=raw["states"],
        controls=raw["controls"],
        gains=raw["gains"],
        dt=dt,
        condition=condition,
        target=target,
    )


def plan(
    setup: ReachSetup,
    condition: str,
    target: float,
    *,
    x0: npt.ArrayLike | None = None,
    warm_start: Plan | npt.ArrayLike | None = None,
    warm_start_mode: str = "controls",
    callback: Callable[[dict[str, Any]], bool | None] | None = None,
) -> Plan:
    """Plan one reaching movement of MACCEPA-VD by iLQR.

    Parameters
    ----------
    setup
        The set-up: plant, damper, horizon, bounds, weights and solver options.
    condition
        "FSFD", "FSVD", "VSFD" or "VSVD" (any case): which impedance channels may vary.
    target
        The target angle `q*`, rad; it must lie within `bounds.u1`.
    x0
        Start state (6,); default the set-up's `task.x0`.
    warm_start
        Controls (N, 3) or an earlier `Plan` to start the solver from, instead of the
        condition's fixed-impedance strategy and the set-up's further starts
        (`starts.extra`; without a warm start the lowest of those plans is returned).
    warm_start_mode
        "controls" (default): the warm start's controls, played open loop from `x0`.
        "policy": an earlier `Plan`'s feedback law `u = clamp(u*_k + K_k (x_k − x*_k))`,
        played closed loop from `x0` (or its controls open loop where those cost less),
        as MPC's `warm_start = "policy"` re-plans: the start for a state off that plan.
    callback
        Called after every iteration with a dict of `iteration, cost, regularization,
        step, expected_reduction, actual_reduction, projected_gradient`; returning
        False stops the plan (status "stopped": that solve's current iterate, with no
        further start or smoothing stage). `iteration` counts from 1 in each start and
        stage. Without a callback the solve runs without the GIL, and a Ctrl-C stops it
        after the iteration under way (`Cancelled`).

    Returns
    -------
    Plan
    """
    check_setup(setup, ReachSetup)
    cond = check_condition(condition)
    x = _floats(setup["task.x0"] if x0 is None else x0, "x0", 1)
    if warm_start_mode not in ("controls", "policy"):
        raise InvalidInput(f'warm_start_mode must be "controls" or "policy", got {warm_start_mode!r}')
    policy = None
    if isinstance(warm_start, Plan):
        # A Plan is a plain dataclass: one rebuilt without gains (or states) is named, not
        # a TypeError from the extension.
        warm = _floats(warm_start.controls, "warm_start.controls", 2)
        if warm_start_mode == "policy":
            policy = (
                _floats(warm_start.states, "warm_start.states", 2),
                _floats(warm_start.gains, "warm_start.gains", 3),
            )
    elif warm_start_mode == "policy":
        raise InvalidInput('warm_start_mode = "policy" needs an earlier Plan as warm_start (its states and gains)')
    elif warm_start is not None:
        warm = _floats(warm_start, "warm_start", 2)
    else:
        warm = None
    if callback is not None and not callable(callback):
        raise InvalidInput(f"callback must be callable, got {type(callback).__name__}")
    t = float(_floats(target, "target", 0))
    raw: dict[str, Any] | None
    if callback is not None:  # (it runs here, with the GIL: a Ctrl-C interrupts it)
        raw = _core.reach_plan(setup, cond, x, t, warm, policy, callback)
    else:
        raw, interrupted = run_in_worker(
            "plan", lambda control: _core.reach_plan(setup, cond, x, t, warm, policy, None, control), 0
        )
        if interrupted or raw is None:
            done = f" after {raw['iterations']} iterations" if raw is not None else ""
            raise Cancelled(f"plan {cond} to {t:g}: interrupted by Ctrl-C{done}; nothing kept")
    return _plan(raw, setup["task.dt"], cond, t)


def _floats(value: Any, name: str, ndim: int) -> npt.NDArray[np.float64]:
    """`value` as a float array of `ndim` dimensions, or `InvalidInput` naming it (None,
    booleans, text and complex numbers are not: numpy would make NaN of None, 1.0 of True,
    0.5 of "0.5", and drop an imaginary part)."""
    not_numbers = {"b": "booleans", "U": "text", "S": "bytes", "c": "complex numbers"}
    try:
        raw = np.asarray(value)
        if value is None or raw.dtype.kind in not_numbers:
            raise TypeError(f"got {'None' if value is None else not_numbers[raw.dtype.kind]}")
        a = np.asarray(value, dtype=float)  # (ascontiguousarray would make a scalar 1-D)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"{name} must be numbers: {exc}") from None
    if a.ndim != ndim:
        raise InvalidInput(f"{name} must have {ndim} dimension(s), got shape {a.shape}")
    return np.ascontiguousarray(a) if ndim else a


@dataclass(frozen=True, eq=False)  # (arrays: == would be ambiguous; identity instead)
class Trajectory:
    """An open-loop simulation: states, cumulative energies and per-sample observations.

    Attributes
    ----------
    states : ndarray, shape (N+1, n_x)
    controls : ndarray, shape (N, 3)
    energies : ndarray, shape (N+1, n_e)
        Cumulative `∫ P dt` of each flow in `energy_names`, J (the first row is zero).
    energy_names : list of str
    observations : dict of str to ndarray (N+1,)
        `qddot`, `damping` (`d`), `p_rege`, … at every sample.
    dt : float
    """

    states: npt.NDArray[np.float64]
    controls: npt.NDArray[np.float64]
    energies: npt.NDArray[np.float64]
    energy_names: list[str]
    observations: dict[str, npt.NDArray[np.float64]]
    dt: float

    def to_frame(self) -> pd.DataFrame:
        """One row per sample: `t`, the states, the controls (held), every observation
        (`qddot`, `d`, powers `P_*`) and the cumulative energies `E_*`."""
        n = self.controls.shape[0]
        nx = self.states.shape[1]
        names = STATE_NAMES if nx == 6 else ("q", "qdot")
        u = np.vstack([self.controls, self.controls[-1:]])
        data: dict[str, Any] = {"t": np.arange(n + 1) * self.dt}
        data.update({name: self.states[:, i] for i, name in enumerate(names)})
        data.update({name: u[:, i] for i, name in enumerate(CONTROL_NAMES)})
        for k, v in self.observations.items():
            data[_column(k)] = v
        for i, name in enumerate(self.energy_names):
            data[f"E_{name.removeprefix('P_')}"] = self.energies[:, i]
        return _described(pd.DataFrame(data))


def _column(name: str) -> str:
    return {"damping": "d"}.get(name, name if not name.startswith("p_") else "P_" + name[2:])


def simulate(
    setup: ReachSetup | PendulumSetup,
    controls: npt.ArrayLike,
    *,
    x0: npt.ArrayLike | None = None,
    case: str | None = None,
) -> Trajectory:
    """Simulate `controls` (N, 3) open loop on the set-up's plant and integrator.

    Parameters
    ----------
    setup
        A `ReachSetup` (MACCEPA-VD) or a `PendulumSetup` (the ideal-VIA pendulum).
    controls
        `(N, 3)` commands, held over each control interval.
    x0
        Start state; default the set-up's (`task.x0`, or `(task.q0, 0)`).
    case
        For a pendulum: the damping case ("hybrid" by default, "dynamic",
        "regenerative", "fixed", "critical").
    """
    check_setup(setup, (ReachSetup, PendulumSetup))
    u = _floats(controls, "controls", 2)
    if u.shape[1] != 3:
        raise InvalidInput(f"controls must have shape (N, 3), got {u.shape}")
    # Duty cycles (and the pendulum's stiffness fraction) are physical only in [0, 1]: a
    # value outside would be clamped by the plant and reported as given, so it is refused.
    for col in (2,) if isinstance(setup, ReachSetup) else (1, 2):
        v = u[:, col]
        bad = np.flatnonzero(np.isfinite(v) & ((v < 0.0) | (v > 1.0)))  # non-finite: the core says so
        if bad.size:
            k = int(bad[0])
            raise InvalidInput(
                f"controls[{k}, {col}] = u{col + 1} = {schema.compact(float(u[k, col]))}: must lie in [0, 1]"
                + (" (a duty cycle)" if col == 2 else " (a stiffness fraction)")
            )
    x = None if x0 is None else _floats(x0, "x0", 1)
    if case is not None and not isinstance(case, str):
        raise InvalidInput(f"case must be a damping case's name, got {type(case).__name__}")
    raw = _core.simulate(setup, u, x, case)
    skip = {"states", "controls", "energies", "energy_names", "dt"}
    return Trajectory(
        states=raw["states"],
        controls=raw["controls"],
        energies=raw["energies"],
        energy_names=list(raw["energy_names"]),
        observations={k: v for k, v in raw.items() if k not in skip},
        dt=raw["dt"],
    )


def damping(setup: ReachSetup | PendulumSetup, u: npt.ArrayLike, *, case: str | None = None) -> dict[str, Any]:
    """The damping module's `d(u)`, `P0(u)`, slopes `d_u`, `p0_u` and duty cycles `d_r`,
    `d_d` at commands `u`, with its `u_r`, `d2_bar`, `d3_bar` and `alpha`.

    The module is the set-up's: the reaching damper from its motor circuit, or the
    pendulum's from its bounds, under `case`'s scheme.
    """
    check_setup(setup, (ReachSetup, PendulumSetup))
    try:
        commands = np.ascontiguousarray(u, dtype=float).ravel()
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"u must be numbers: {exc}") from None
    return _core.damping_coefficients(setup, commands, case)
