"""What a least-squares fit says about its parameters: standard errors and 95 % intervals
from the Jacobian at the solution, the correlation matrix, which parameters the data
cannot determine (and why), and the bootstrap's intervals beside them.

Parameters are fitted as `z = log(p / p_prior)`, so every interval is one in `z` mapped
back (positive, and asymmetric in `p`). Nuisance decision variables (multiple shooting's
segment states) are projected out before the parameters' information is analysed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

#: A direction of the parameters whose singular value is below this share of the largest
#: carries no information (the data cannot separate the parameters along it).
SINGULAR_RATIO = 1e-6
#: A parameter whose relative standard error exceeds this is reported as undetermined.
MAX_RELATIVE_ERROR = 0.25
#: A pair correlated beyond this is named (separable only in combination).
HIGH_CORRELATION = 0.99


@dataclass(frozen=True)
class FittedField:
    """One fitted set-up field: its dotted path, unit and meaning, and how it enters the
    core's model parameters (`model` → coefficient of this field in that parameter, as a
    function of the drivetrain's reflection factor `g = n_d² − n_ref²`)."""

    path: str
    unit: str
    meaning: str
    model: tuple[tuple[str, str], ...]  # (model parameter, "one" | "reflected")

    def coefficient(self, model_param: str, g: float) -> float:
        for name, kind in self.model:
            if name == model_param:
                return 1.0 if kind == "one" else g
        return 0.0


def parameter_information(jac: np.ndarray, n_params: int) -> tuple[np.ndarray, np.ndarray]:
    """Singular values and right singular vectors of the parameters' Jacobian with the
    nuisance columns (every column after the first `n_params`) projected out."""
    jp, js = jac[:, :n_params], jac[:, n_params:]
    if js.shape[1]:
        scale = np.linalg.norm(js, axis=0)
        scale[scale == 0] = 1.0
        q, _ = np.linalg.qr(js / scale)
        jp = jp - q @ (q.T @ jp)
    _, sv, vt = np.linalg.svd(jp, full_matrices=False)
    return sv, vt.T


def summarize(
    fields: list[FittedField],
    prior: np.ndarray,
    z: np.ndarray,
    jac: np.ndarray,
    residuals: np.ndarray,
) -> dict[str, Any]:
    """Estimates with standard errors and 95 % intervals from `σ² (JᵀJ)⁻¹` (σ² the
    residuals' mean square per degree of freedom), the correlation matrix, and the
    undetermined parameters with the reason."""
    n = len(fields)
    dof = max(len(residuals) - jac.shape[1], 1)
    sigma2 = float(residuals @ residuals) / dof
    sv, v = parameter_information(jac, n)
    good = sv > SINGULAR_RATIO * sv[0] if sv.size and sv[0] > 0 else np.zeros_like(sv, bool)
    inv = np.where(good, 1.0 / np.where(good, sv, 1.0) ** 2, 0.0)
    cov = sigma2 * (v * inv) @ v.T
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    quantile = float(stats.t.ppf(0.975, dof))
    reasons: dict[str, str] = {}
    for k in np.flatnonzero(~good):
        direction = v[:, k]
        involved = [fields[i].path for i in np.flatnonzero(np.abs(direction) > 0.1)]
        for name in involved:
            reasons.setdefault(
                name,
                "the data cannot separate it from "
                + (", ".join(p for p in involved if p != name) or "the segment states")
                + f" (singular value {sv[k]:.2e} of {sv[0]:.2e}): only a combination is determined",
            )
    for i, f in enumerate(fields):
        if f.path not in reasons and se[i] > MAX_RELATIVE_ERROR:
            reasons[f.path] = (
                f"its relative standard error is {100 * se[i]:.0f} % (> {100 * MAX_RELATIVE_ERROR:.0f} %): "
                "the movements barely excite it"
            )
    pairs = [
        {"a": fields[i].path, "b": fields[j].path, "correlation": float(corr[i, j])}
        for i in range(n)
        for j in range(i + 1, n)
        if np.isfinite(corr[i, j]) and abs(corr[i, j]) > HIGH_CORRELATION
    ]
    estimates = {}
    for i, f in enumerate(fields):
        value = float(prior[i] * np.exp(z[i]))
        determined = f.path not in reasons
        estimates[f.path] = {
            "unit": f.unit,
            "meaning": f.meaning,
            "prior": float(prior[i]),
            "determined": determined,
            "estimate": value if determined else None,
            "standard_error": float(value * se[i]) if determined else None,
            "relative_standard_error": float(se[i]) if determined else None,
            "interval_95": [float(value * np.exp(-quantile * se[i])), float(value * np.exp(quantile * se[i]))]
            if determined
            else None,
            "reason": reasons.get(f.path),
        }
    return {
        "estimates": estimates,
        "correlation": {
            "parameters": [f.path for f in fields],
            "matrix": [[float(c) if np.isfinite(c) else None for c in row] for row in corr],
        },
        "highly_correlated": pairs,
        "singular_values": [float(s) for s in sv],
        "residual_sigma2": sigma2,
        "degrees_of_freedom": int(dof),
        "undetermined": reasons,
    }


def bootstrap_summary(fields: list[FittedField], samples: np.ndarray) -> dict[str, Any]:
    """Standard deviation and percentile 95 % interval of each parameter over the bootstrap
    refits `samples` (B, n) in physical units."""
    out = {}
    for i, f in enumerate(fields):
        col = samples[:, i]
        col = col[np.isfinite(col)]
        out[f.path] = (
            {
                "standard_error": float(col.std(ddof=1)) if len(col) > 1 else None,
                "interval_95": [float(np.percentile(col, 2.5)), float(np.percentile(col, 97.5))],
                "refits": len(col),
            }
            if len(col)
            else {"standard_error": None, "interval_95": None, "refits": 0}
        )
    return out
