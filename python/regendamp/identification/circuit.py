"""`identify circuit`: the damper motor's k_t, R_m and the load R_l fitted to circuit-test
measurements in the shape of `circuit_test.csv` (docs/identification.md).

What the data can tell apart: at the commands where no switch modulates (the circuit sits
in one topology: open at `D_r = 0`, the load at `D_r = 1, D_d = 0`, the short at `D_d = 1`)
the module's `d(u)` and `P0(u)` (the core's, `_core.damping_coefficients`) and the rig's
steady state are exact:

    d̂ = n_d² k_t² / R          (R = R_m + R_l on the load, R_m shorted)
    P̂0 = α·d2_bar              (on the load)
    ω = V_bb / (n_d k_t + R_m (d + b) / (n_d k_t))   (driver torque n_d k_t i1 = (d + b) ω)

so `d̂` at two topologies gives `k_t²/R_m` and `R_l/R_m`, and the speed fixes the scale.
Between them the PWM switching with the winding's inductance lowers the damping by a few
per cent, a term this model does not have: those commands are not fitted, and their
relative misfit is reported as the switching term the data show. The rig's `V_bb`, `n_d`
and friction `b` are taken from the prior set-up. The Jacobian of this closed-form model
is by central differences in `log p` (three parameters; the plant fit's are exact).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from .. import _core
from .._core import CircuitSetup, ReachSetup
from ..errors import InvalidInput
from .estimates import FittedField, bootstrap_summary, summarize

CIRCUIT_FIELDS: tuple[FittedField, ...] = (
    FittedField("rig.motor.k_t", "N·m/A", "torque constant (= back-EMF constant)", (("k_t", "one"),)),
    FittedField("rig.motor.r_m", "Ω", "motor terminal resistance", (("r_m", "one"),)),
    FittedField("rig.motor.r_l", "Ω", "load (store) resistance", (("r_l", "one"),)),
)
REQUIRED = ("u", "D_r", "D_d", "d_hat_mean", "d_hat_std", "P0_hat_mean", "P0_hat_std", "omega_mean")
#: Floors of the signals' σ (a reading with zero spread still has its resolution).
D_FLOOR, P_FLOOR, OMEGA_REL = 1e-6, 1e-7, 1e-3


@dataclass
class CircuitIdentification:
    summary: dict[str, Any]
    fitted: CircuitSetup
    identified: dict[str, float]
    plot_data: dict[str, Any]


def check_table(t: pd.DataFrame) -> np.ndarray:
    """Refuse a table the fit cannot use (naming the column); the static commands' mask."""
    missing = [c for c in REQUIRED if c not in t.columns]
    if missing:
        raise InvalidInput(f"circuit table: missing column(s) {', '.join(missing)}")
    for c in REQUIRED:
        col = pd.to_numeric(t[c], errors="coerce").to_numpy(float)
        if not np.isfinite(col).all():
            raise InvalidInput(f"circuit table: column {c} has missing or non-finite values")
    if not t["u"].is_monotonic_increasing:
        raise InvalidInput("circuit table: column u is not sorted")
    dr, dd = t["D_r"].to_numpy(float), t["D_d"].to_numpy(float)
    static = (np.isclose(dr, 0) | np.isclose(dr, 1)) & (np.isclose(dd, 0) | np.isclose(dd, 1))
    kinds = {
        ("open" if np.isclose(a, 0) else "short" if np.isclose(b, 1) else "load")
        for a, b in zip(dr[static], dd[static], strict=True)
    }
    if not {"load", "short"} <= kinds:
        raise InvalidInput(
            "circuit table: the commands must include the load topology (D_r = 1, D_d = 0, u = u_r) and the "
            "short (D_d = 1, u = 1), where the circuit does not switch; "
            f"found {', '.join(sorted(kinds)) or 'none'}"
        )
    return static


def _model(prior: CircuitSetup, values: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
    k_t, r_m, r_l = values
    rig = prior["rig"]
    n_d = prior["rig.motor.n_d"]
    reach = ReachSetup.default().replace(
        {
            "damper.circuit.k_t": float(k_t),
            "damper.circuit.r_m": float(r_m),
            "damper.circuit.r_l": float(r_l),
            "damper.circuit.n_d": float(n_d),
            "damper.u_r": prior["rig.u_r"],
            "damper.scheme": "hybrid",
        }
    )
    c = _core.damping_coefficients(reach, u)
    nk = n_d * k_t
    omega = rig["v_bb"] / (nk + r_m * (c["d"] + rig["friction"]) / nk)
    return {"d": c["d"], "p0": c["p0"], "omega": omega}


def identify_circuit(
    table: Path | str | pd.DataFrame,
    prior: CircuitSetup | None = None,
    *,
    seed: int = 0,
    bootstrap: int = 200,
) -> CircuitIdentification:
    """Fit `rig.motor.k_t`, `r_m`, `r_l` to a circuit-test table (`circuit_test.csv`'s
    columns). `prior`: the rig the fit starts from (its `v_bb`, `n_d`, `u_r`, friction are
    taken as known). `bootstrap`: parametric refits, each reading redrawn from its mean
    and spread (the table holds no single repetitions)."""
    prior = prior if prior is not None else CircuitSetup.default()
    checksum = source = None
    if not isinstance(table, pd.DataFrame):
        source = str(table)
        try:
            t = pd.read_csv(table)
        except FileNotFoundError:
            raise InvalidInput(f"circuit table {table}: no such file") from None
        except Exception as exc:
            raise InvalidInput(f"circuit table {table}: cannot be read ({exc})") from None
        checksum = hashlib.sha256(Path(table).read_bytes()).hexdigest()
    else:
        t = table
    static = check_table(t)
    if bootstrap < 0:
        raise InvalidInput("bootstrap must be >= 0")
    fields = list(CIRCUIT_FIELDS)
    p0 = np.array([prior[f.path] for f in fields], float)
    u = t["u"].to_numpy(float)
    load = static & np.isclose(t["D_r"], 1) & np.isclose(t["D_d"], 0)
    moving = static & (t["D_r"].to_numpy(float) + t["D_d"].to_numpy(float) > 0)

    def residuals_for(d_hat: np.ndarray, p_hat: np.ndarray, omega: np.ndarray) -> Any:
        sd = np.maximum(t["d_hat_std"].to_numpy(float), D_FLOOR)
        sp = np.maximum(t["P0_hat_std"].to_numpy(float), P_FLOOR)
        so = np.maximum(OMEGA_REL * np.abs(omega), 1e-9)

        def res(z: np.ndarray) -> np.ndarray:
            m = _model(prior, p0 * np.exp(z), u)
            return np.concatenate(
                [
                    ((m["d"] - d_hat) / sd)[moving],
                    ((m["p0"] - p_hat) / sp)[load],
                    ((m["omega"] - omega) / so)[static],
                ]
            )

        return res

    meas = (t["d_hat_mean"].to_numpy(float), t["P0_hat_mean"].to_numpy(float), t["omega_mean"].to_numpy(float))
    res = residuals_for(*meas)
    sol = least_squares(
        res, np.zeros(3), jac="3-point", method="trf", bounds=(-5, 5), x_scale=1.0, xtol=1e-14, ftol=1e-14
    )
    result = summarize(fields, p0, sol.x, sol.jac, sol.fun)
    rng = np.random.default_rng(seed)
    samples = []
    for _ in range(bootstrap):
        drawn = [
            meas[0] + rng.standard_normal(len(u)) * t["d_hat_std"].to_numpy(float),
            meas[1] + rng.standard_normal(len(u)) * t["P0_hat_std"].to_numpy(float),
            meas[2] * (1 + OMEGA_REL * rng.standard_normal(len(u))),
        ]
        b = least_squares(residuals_for(*drawn), sol.x, jac="3-point", method="trf", bounds=(-5, 5))
        samples.append(p0 * np.exp(b.x))
    boot = bootstrap_summary(fields, np.array(samples).reshape(-1, 3))
    for path, e in result["estimates"].items():
        e["bootstrap"] = boot[path] if e["determined"] else None
    values = p0 * np.exp(sol.x)
    fit = _model(prior, values, u)
    with np.errstate(invalid="ignore", divide="ignore"):
        switching = np.where(fit["d"] > 0, meas[0] / fit["d"] - 1.0, np.nan)
    identified = {
        f.path: float(v) for f, v in zip(fields, values, strict=True) if result["estimates"][f.path]["determined"]
    }
    from .. import __version__

    summary = {
        "command": "identify circuit",
        "table": source,
        "table_sha256": checksum,
        "version": __version__,
        "seed": seed,
        "bootstrap_refits": bootstrap,
        "bootstrap_kind": "parametric: each reading redrawn from its mean and standard deviation",
        "fitted_commands": [float(x) for x in u[static]],
        "known": {
            "rig.v_bb": prior["rig.v_bb"],
            "rig.motor.n_d": prior["rig.motor.n_d"],
            "rig.friction": prior["rig.friction"],
            "rig.u_r": prior["rig.u_r"],
        },
        "solver": {"status": int(sol.status), "message": str(sol.message), "evaluations": int(sol.nfev)},
        "residual_rms": {
            "d_hat": float(np.sqrt(np.mean((fit["d"] - meas[0])[moving] ** 2))),
            "P0_hat": float(np.sqrt(np.mean((fit["p0"] - meas[1])[load] ** 2))),
            "omega": float(np.sqrt(np.mean((fit["omega"] - meas[2])[static] ** 2))),
        },
        **result,
        "switching_term": {
            "note": "d̂/d − 1 at every command with the fitted motor: between the static topologies the PWM switching "
            "lowers the damping, a term the model does not have (not fitted)",
            "u": [float(x) for x in u],
            "relative": [None if not np.isfinite(s) else float(s) for s in switching],
        },
        "prior_setup": prior.to_dict(),
        "identified": identified,
    }
    return CircuitIdentification(
        summary, prior.replace(identified), identified, {"table": t, "fit": fit, "static": static}
    )
