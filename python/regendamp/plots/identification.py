"""Figures of `identify`: the fit over the measurements and its residuals."""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from ._style import OKABE_ITO, PathArg, _finish, _panel_letters, _styled


@_styled
def plant_fit_figure(series: list[dict[str, Any]], path: PathArg, title: str = "") -> None:
    """(a) measured q against the fitted segments for the first movements; (b) the
    residuals of every signal over time (mrad)."""
    fig, (a, b) = plt.subplots(2, 1, figsize=(7.2, 5.4), layout="constrained")
    for i, s in enumerate(series):
        label = i == 0
        a.plot(s["t"], s["y"][:, 0], ".", color=OKABE_ITO["black"], ms=2, label="measured q" if label else None)
        a.plot(
            s["t"],
            s["pred"][:, 0],
            "-",
            color=OKABE_ITO["blue"],
            lw=1.0,
            label="fitted model (segments)" if label else None,
        )
        for j, name in enumerate(s["signals"]):
            b.plot(
                s["t"],
                1e3 * (s["pred"][:, j] - s["y"][:, j]),
                ".",
                ms=1.5,
                color=list(OKABE_ITO.values())[1 + j],
                label=name if label else None,
            )
    a.set_ylabel("q (rad)")
    a.legend(loc="upper left")
    b.set_xlabel("time along the fitted movements (s)")
    b.set_ylabel("residual (mrad, mrad/s)")
    b.legend(loc="upper right", markerscale=4)
    if title:
        fig.suptitle(title)
    _panel_letters((a, b))
    _finish(fig, path)


@_styled
def circuit_fit_figure(
    u: np.ndarray, d_hat: np.ndarray, d_std: np.ndarray, d_fit: np.ndarray, static: np.ndarray, path: PathArg
) -> None:
    """Measured d̂ (fitted commands filled) against the fitted d(u), and the relative misfit."""
    fig, (a, b) = plt.subplots(2, 1, figsize=(4.8, 5.4), sharex=True, layout="constrained")
    a.plot(u, 1e3 * d_fit, "-", color=OKABE_ITO["black"], lw=1.2, label="fitted model $d(u)$")
    a.errorbar(
        u[static],
        1e3 * d_hat[static],
        yerr=1e3 * d_std[static],
        fmt="o",
        color=OKABE_ITO["blue"],
        label="fitted (no switching)",
    )
    a.errorbar(
        u[~static],
        1e3 * d_hat[~static],
        yerr=1e3 * d_std[~static],
        fmt="o",
        mfc="none",
        color=OKABE_ITO["orange"],
        label="not fitted (PWM)",
    )
    a.set_ylabel("damping $d$ (mN·m·s/rad)")
    a.legend(loc="upper left")
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.where(d_fit > 0, 100 * (d_hat / d_fit - 1), np.nan)
    b.axhline(0, color=OKABE_ITO["black"], lw=0.8)
    b.plot(u, rel, "o", color=OKABE_ITO["vermillion"])
    b.set_xlabel("damping command $u$ (–)")
    b.set_ylabel(r"$\hat d / d - 1$ (%)")
    _panel_letters((a, b))
    _finish(fig, path)
