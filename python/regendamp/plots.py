"""Figures (matplotlib, Agg backend): the paper's figures from our result tables."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

CONDITION_STYLE: dict[str, dict[str, Any]] = {
    "FSFD": {"color": "tab:blue", "ls": "--"},
    "FSVD": {"color": "tab:orange", "ls": "-."},
    "VSFD": {"color": "tab:green", "ls": ":"},
    "VSVD": {"color": "tab:red", "ls": "-"},
}
CASE_STYLE: dict[str, dict[str, Any]] = {
    "hybrid": {"color": "tab:red", "ls": "-"},
    "dynamic": {"color": "tab:blue", "ls": "--"},
    "regenerative": {"color": "tab:green", "ls": "-."},
    "fixed": {"color": "tab:purple", "ls": ":"},
    "critical": {"color": "black", "ls": (0, (1, 1))},
}


def _finish(fig: plt.Figure, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, format="png", dpi=150)
    plt.close(fig)


def circuit_figure(table: pd.DataFrame, path: Path, title: str = "") -> None:
    """Fig. circuit_exp_result: measured mean ± std (error bars) over the theory line."""
    fig, (a, b) = plt.subplots(2, 1, figsize=(6.4, 6.4), sharex=True)
    u = table["u"]
    a.plot(u, table["d_theory"] * 1e3, "r-", label="model $d(u)$")
    a.errorbar(
        u,
        table["d_hat_mean"] * 1e3,
        yerr=table["d_hat_std"] * 1e3,
        fmt="o",
        color="tab:blue",
        capsize=3,
        ms=4,
        label=r"simulated rig $\hat d$",
    )
    a.set_ylabel("damping $d$ (mNms/rad)")
    a.legend(loc="upper left")
    a.grid(alpha=0.3)
    b.plot(u, table["P0_theory"] * 1e3, "r-", label=r"model $P^0_\mathrm{rege}$")
    b.errorbar(
        u,
        table["P0_hat_mean"] * 1e3,
        yerr=table["P0_hat_std"] * 1e3,
        fmt="o",
        color="tab:blue",
        capsize=3,
        ms=4,
        label=r"estimate $\hat P^0$ (from mean $I_r$)",
    )
    b.plot(
        u,
        table["P0_true_mean"] * 1e3,
        "s",
        mfc="none",
        color="tab:gray",
        ms=5,
        label=r"true $\langle i_r^2 R_l\rangle/\omega^2$",
    )
    b.set_xlabel("damping command $u$")
    b.set_ylabel(r"regeneration coeff. (mW s$^2$/rad$^2$)")
    b.legend(loc="upper right", fontsize=8)
    b.grid(alpha=0.3)
    if title:
        a.set_title(title)
    _finish(fig, path)


def pendulum_figure(traj: pd.DataFrame, summary: pd.DataFrame, path: Path, target: float) -> None:
    """Fig. toy_example: q(t), k(t), E with η, d(t) for every case."""
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.5))
    (aq, ak), (ae, ad) = axes
    for case, g in traj.groupby("case", sort=False):
        st = CASE_STYLE.get(str(case), {})
        aq.plot(g["t"], g["q"], label=case, **st)
        ak.plot(g["t"], g["k"], **st)
        ad.step(g["t"], g["d"], where="post", **st)
    aq.axhline(target, color="gray", lw=0.8)
    aq.set_ylabel("$q$ (rad)")
    aq.legend(fontsize=8)
    ak.set_ylabel("stiffness $k$ (Nm/rad)")
    ad.set_ylabel("damping $d$ (Nms/rad)")
    for ax in (aq, ak, ad):
        ax.set_xlabel("$t$ (s)")
        ax.grid(alpha=0.3)
    x = np.arange(len(summary))
    ae.bar(x - 0.2, summary["E"], 0.4, label="$E$ (work on link)", color="tab:gray")
    ae.bar(x + 0.2, summary["E_rege"], 0.4, label=r"$E_\mathrm{rege}$", color="tab:green")
    for i, (e, eta) in enumerate(zip(summary["E"], summary["eta"], strict=True)):
        ae.text(i, e, f"η={100 * eta:.1f}%", ha="center", va="bottom", fontsize=8)
    ae.set_xticks(x, summary["case"], rotation=20)
    ae.set_ylabel("energy (J)")
    ae.set_ylim(0, 1.35 * float(summary["E"].max()))
    ae.legend(fontsize=8, loc="upper right", ncol=2)
    _finish(fig, path)


def sweep_figure(sweep: pd.DataFrame, path: Path, paper_eta: float) -> None:
    """η of the hybrid case against w4, one line per horizon."""
    fig, ax = plt.subplots(figsize=(6.4, 4))
    for tf, g in sweep.groupby("tf"):
        g = g.sort_values("w4")
        ax.plot(g["w4"].where(g["w4"] > 0, np.nan), 100 * g["eta"], "o-", label=f"$t_f$ = {tf:g} s")
    ax.axhline(100 * paper_eta, color="gray", ls="--", label=f"paper: {100 * paper_eta:.1f} %")
    ax.axhline(50, color="k", lw=0.6, ls=":", label=r"bound $\alpha$ = 50 %")
    ax.set_xscale("log")
    ax.set_xlabel("$w_4$ (weight of $-P_\\mathrm{rege}$)")
    ax.set_ylabel(r"$\eta = E_\mathrm{rege}/E$ (%)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    _finish(fig, path)


def radar_figure(scores: pd.DataFrame, path: Path) -> None:
    """Radar chart of normalised scores (rows: conditions; columns: axes; 1 = best)."""
    axes = list(scores.columns)
    angles = np.linspace(0, 2 * np.pi, len(axes), endpoint=False)
    fig = plt.figure(figsize=(5.2, 5.2))
    ax = fig.add_subplot(projection="polar")
    for cond, row in scores.iterrows():
        vals = np.r_[row.to_numpy(dtype=float), row.iloc[0]]
        st = CONDITION_STYLE.get(str(cond), {})
        ax.plot(np.r_[angles, angles[0]], vals, label=cond, lw=2, **st)
        ax.fill(np.r_[angles, angles[0]], vals, alpha=0.08, color=st.get("color"))
    ax.set_xticks(angles, axes)
    ax.tick_params(axis="x", pad=14)
    ax.set_ylim(0, 1.05)
    ax.set_yticks([0.25, 0.5, 0.75, 1.0])
    ax.set_rlabel_position(22.5)  # type: ignore[attr-defined]  # a PolarAxes
    ax.tick_params(axis="y", labelsize=7)
    ax.legend(loc="upper right", bbox_to_anchor=(1.25, 1.1), fontsize=8)
    _finish(fig, path)


def multireach_figure(trajs: dict[str, pd.DataFrame], targets: np.ndarray, duration: float, path: Path) -> None:
    """Fig. multireach: q, q̇ and accumulated E_rege over consecutive movements."""
    fig, (aq, av, ae) = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for cond, g in trajs.items():
        st = CONDITION_STYLE.get(cond, {})
        t = g["movement"] * duration + g["t"]
        aq.plot(t, g["q"], label=cond, **st)
        av.plot(t, g["qdot"], **st)
        ae.plot(t, g["E_rege_total"], **st)
    for i, q in enumerate(targets):
        aq.hlines(q, i * duration, (i + 1) * duration, color="gray", ls="-.", lw=0.8)
    for ax in (aq, av, ae):
        for i in range(1, len(targets)):
            ax.axvline(i * duration, color="gray", ls="--", lw=0.6)
        ax.grid(alpha=0.3)
    aq.set_ylabel("$q$ (rad)")
    aq.legend(ncol=4, fontsize=8)
    av.set_ylabel(r"$\dot q$ (rad/s)")
    ae.set_ylabel(r"accumulated $E_\mathrm{rege}$ (J)")
    ae.set_xlabel("$t$ (s)")
    _finish(fig, path)


def strategies_figure(trajs: dict[str, pd.DataFrame], target: float, path: Path) -> None:
    """Fig. compare_strategies: q, θ1, θ2, u3 of one movement under several conditions."""
    fig, axes = plt.subplots(2, 2, figsize=(9, 6), sharex=True)
    (aq, a1), (a2, ad) = axes
    for cond, g in trajs.items():
        st = CONDITION_STYLE.get(cond, {})
        aq.plot(g["t"], g["q"], label=cond, **st)
        a1.plot(g["t"], g["theta1"], **st)
        a2.plot(g["t"], g["theta2"], **st)
        ad.step(g["t"], g["u3"], where="post", **st)
    aq.axhline(target, color="gray", lw=0.8)
    aq.set_ylabel("$q$ (rad)")
    aq.legend(fontsize=8)
    a1.set_ylabel(r"motor 1 $\theta_1$ (rad)")
    a2.set_ylabel(r"motor 2 $\theta_2$ (rad)")
    ad.set_ylabel("damping command $u_3$")
    for ax in (a2, ad):
        ax.set_xlabel("$t$ (s)")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    _finish(fig, path)
