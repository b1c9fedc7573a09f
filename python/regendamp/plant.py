"""Plant parameters (typed, frozen) and open-loop simulation of the two models.

Defaults are the paper's values; MODEL.md §1, §3 and §4 give their sources.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from . import _core
from .errors import InvalidInput

Scheme = Literal["hybrid", "dynamic", "regenerative", "fixed"]


@dataclass(frozen=True)
class MotorCircuit:
    """Damping motor and store: torque constant (Nm/A), resistances (Ω), gear ratio."""

    k_t: float = 0.0212
    r_m: float = 21.2
    r_l: float = 25.3
    n_d: float = 40.0

    @property
    def d1_bar(self) -> float:
        return (self.n_d * self.k_t) ** 2 / self.r_m

    @property
    def d2_bar(self) -> float:
        return (self.n_d * self.k_t) ** 2 / (self.r_m + self.r_l)

    @property
    def alpha(self) -> float:
        return self.r_l / (self.r_m + self.r_l)


@dataclass(frozen=True)
class Damper:
    """A damping module: from a motor circuit, or from bounds `(d2_bar, d3_bar, alpha)`.

    `u_r` is the hybrid switch-over command (a number, or "linear" for `d2_bar/d3_bar`);
    `fixed_d` is the constant damping of the "fixed" scheme.
    """

    scheme: Scheme = "hybrid"
    u_r: float | str = 0.5
    circuit: MotorCircuit | None = None
    d2_bar: float | None = None
    d3_bar: float | None = None
    alpha: float | None = None
    fixed_d: float | None = None

    def spec(self) -> dict[str, Any]:
        """The dict the extension reads."""
        out: dict[str, Any] = {"scheme": self.scheme, "u_r": self.u_r, "fixed_d": self.fixed_d}
        if self.circuit is not None:
            out["circuit"] = dataclasses.asdict(self.circuit)
        else:
            out.update(d2_bar=self.d2_bar, d3_bar=self.d3_bar, alpha=self.alpha)
        return out

    def with_scheme(self, scheme: Scheme, fixed_d: float | None = None) -> Damper:
        return dataclasses.replace(self, scheme=scheme, fixed_d=fixed_d)

    def coefficients(self, u: npt.ArrayLike) -> dict[str, Any]:
        """`d(u)`, `P0(u)`, slopes and duty cycles for commands `u` (arrays)."""
        return _core.damping_coefficients(self.spec(), np.ascontiguousarray(u, dtype=float).ravel())


@dataclass(frozen=True)
class MaccepaParams:
    """MACCEPA-VD geometry and dynamics (paper Fig. maccepavd)."""

    b_lever: float = 0.036
    c_lever: float = 0.135
    r_drum: float = 0.015
    kappa: float = 394.0
    inertia: float = 0.0036
    friction: float = 0.0077
    beta: float = 25.0
    tau_ext: float = 0.0


@dataclass(frozen=True)
class PendulumParams:
    """Pendulum with an ideal VIA (paper §IV)."""

    m: float = 1.0
    l: float = 1.0  # noqa: E741 - the paper's symbol
    b: float = 0.01
    k_max: float = 200.0


def _controls(controls: npt.ArrayLike) -> npt.NDArray[np.float64]:
    u = np.ascontiguousarray(controls, dtype=float)
    if u.ndim != 2 or u.shape[1] != 3:
        raise InvalidInput(f"controls must have shape (N, 3), got {u.shape}")
    return u


def simulate_maccepa(
    params: MaccepaParams,
    damper: Damper,
    x0: npt.ArrayLike,
    controls: npt.ArrayLike,
    dt: float = 0.02,
    substeps: int = 5,
) -> dict[str, Any]:
    """Open-loop MACCEPA-VD simulation: `states` (N+1, 6), cumulative `energies`
    (N+1, 7; names in `energy_names`) and per-sample observations."""
    return _core.simulate_maccepa(
        dataclasses.asdict(params),
        damper.spec(),
        np.ascontiguousarray(x0, dtype=float),
        _controls(controls),
        dt,
        substeps,
    )


def simulate_pendulum(
    params: PendulumParams,
    damper: Damper,
    x0: npt.ArrayLike,
    controls: npt.ArrayLike,
    dt: float = 0.02,
    substeps: int = 4,
) -> dict[str, Any]:
    """Open-loop pendulum simulation: `states` (N+1, 2), cumulative `energies` (N+1, 4)."""
    return _core.simulate_pendulum(
        dataclasses.asdict(params),
        damper.spec(),
        np.ascontiguousarray(x0, dtype=float),
        _controls(controls),
        dt,
        substeps,
    )
