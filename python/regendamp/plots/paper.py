"""The paper's figures from our result tables: the circuit test, the pendulum and its η
sweep, the radar charts, five consecutive movements and the strategies."""

from __future__ import annotations

import textwrap

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ._style import (
    CASE_STYLE,
    CONDITION_STYLE,
    OKABE_ITO,
    PathArg,
    _error_bar_note,
    _finish,
    _hidden_error_bars,
    _marked,
    _panel_letters,
    _style,
    _styled,
)


@_styled
def circuit_figure(table: pd.DataFrame, path: PathArg, title: str = "") -> None:
    """Fig. circuit_exp_result: measured mean ± std (error bars) over the theory line."""
    fig, (a, b) = plt.subplots(2, 1, figsize=(4.8, 5.6), sharex=True, layout="constrained")
    u = table["u"].to_numpy(dtype=float)
    ms = 4.5
    model = {"color": OKABE_ITO["black"], "ls": "-", "lw": 1.2, "zorder": 1}
    meas = {"fmt": "o", "color": OKABE_ITO["blue"], "ms": ms, "elinewidth": 1.0, "zorder": 3}

    d_mean, d_std = 1e3 * table["d_hat_mean"], 1e3 * table["d_hat_std"]
    a.plot(u, 1e3 * table["d_theory"], label="model $d(u)$", **model)
    a.errorbar(u, d_mean, yerr=d_std, label=r"simulated rig $\hat d$ (mean ± 1 s.d.)", **meas)
    a.set_ylabel("damping $d$ (mN·m·s/rad)")
    a.legend(loc="upper left")

    p_mean, p_std = 1e3 * table["P0_hat_mean"], 1e3 * table["P0_hat_std"]
    b.plot(u, 1e3 * table["P0_theory"], label=r"model $P_0(u)$", **model)
    b.errorbar(u, p_mean, yerr=p_std, label=r"estimate $\hat P_0$ (mean ± 1 s.d.)", **meas)
    b.plot(
        u,
        1e3 * table["P0_true_mean"],
        "s",
        mfc="none",
        mec=OKABE_ITO["orange"],
        ms=ms + 1,
        zorder=2,
        label=r"true $\langle i_r^2 R_l\rangle/\langle\omega\rangle^2$",
    )
    b.set_xlabel("damping command $u$ (–)")
    b.set_ylabel("regeneration coeff. $P_0$ (mW·s²/rad²)")
    p_top = float(np.nanmax(np.r_[1e3 * table["P0_theory"], p_mean + p_std, 1e3 * table["P0_true_mean"]]))
    b.set_ylim(bottom=min(0.0, float(np.nanmin(p_mean))), top=1.5 * p_top)
    b.legend(loc="upper left", fontsize=7)
    b.set_xlim(u.min() - 0.05 * np.ptp(u), u.max() + 0.05 * np.ptp(u))
    if title:
        fig.suptitle(title)
    _panel_letters((a, b))
    _error_bar_note(a, _hidden_error_bars(a, u, d_mean, d_std, ms), float(np.nanmax(d_std)), "mN·m·s/rad")
    p_hidden = _hidden_error_bars(b, u, p_mean, p_std, ms)
    _error_bar_note(b, p_hidden, float(np.nanmax(p_std)), "mW·s²/rad²", "upper right")
    _finish(fig, path)


# ------------------------------------------------------------------ pendulum


@_styled
def pendulum_figure(traj: pd.DataFrame, summary: pd.DataFrame, path: PathArg, target: float) -> None:
    """Fig. toy_example: q(t), k(t), E with η, d(t) for every case."""
    fig, axes = plt.subplots(2, 2, figsize=(7.2, 5.4), layout="constrained")
    (aq, ak), (ae, ad) = axes
    groups = list(traj.groupby("case", sort=False))
    for i, (case, g) in enumerate(groups):
        st = _marked(_style(CASE_STYLE, case, i), i, len(groups))
        aq.plot(g["t"], g["q"], label=str(case), **st)
        ak.plot(g["t"], g["k"], **st)
        ad.step(g["t"], g["d"], where="post", **st)
    aq.axhline(target, color="#777777", lw=0.8, zorder=0)
    aq.annotate(
        "target $q^*$",
        (1.0, target),
        xycoords=("axes fraction", "data"),
        xytext=(-2, -3),
        textcoords="offset points",
        ha="right",
        va="top",
        fontsize=7,
        color="#555555",
    )
    aq.set_ylabel("joint angle $q$ (rad)")
    ak.set_ylabel("stiffness $k$ (N·m/rad)")
    ad.set_ylabel("damping $d$ (N·m·s/rad)")
    for ax in (aq, ak, ad):
        ax.set_xlabel("time $t$ (s)")

    cases = summary["case"].astype(str).tolist()
    x = np.arange(len(summary))
    ae.bar(x - 0.2, summary["E"], 0.4, label="$E$ (work on link)", color="#9a9a9a", edgecolor="black", lw=0.5)
    ae.bar(
        x + 0.2,
        summary["E_rege"],
        0.4,
        label=r"$E_\mathrm{rege}$ (regenerated)",
        color=OKABE_ITO["green"],
        edgecolor="black",
        lw=0.5,
        hatch="///",
    )
    for i, (e, eta) in enumerate(zip(summary["E"], summary["eta"], strict=True)):
        txt = "—" if not np.isfinite(eta) else f"{100 * eta:.1f} %"
        ae.text(i, max(float(e), 0.0), txt, ha="center", va="bottom", fontsize=7)
    ae.set_xticks(x, cases, rotation=20)
    ae.grid(axis="x", visible=False)
    ae.set_ylabel("energy (J)")
    ae.set_ylim(0, 1.4 * float(np.nanmax(summary["E"])))
    ae.legend(
        loc="upper left",
        ncol=2,
        fontsize=7,
        handlelength=1.8,
        title=r"above bars: $\eta = E_\mathrm{rege}/E$",
        title_fontsize=7,
    )
    fig.legend(*aq.get_legend_handles_labels(), loc="outside upper center", ncol=len(groups), title="case")
    _panel_letters(axes)
    _finish(fig, path)


def _symlog_linthresh(w: np.ndarray) -> float:
    pos = w[w > 0]
    return float(pos.min()) if pos.size else 1.0


@_styled
def sweep_figure(sweep: pd.DataFrame, path: PathArg, paper_eta: float) -> None:
    """η of the hybrid case against w4, one line per horizon (a), and each horizon's
    departure from the mean over the horizons (b), where the curves of (a) coincide."""
    groups = list(sweep.groupby("tf"))
    two = len(groups) > 1
    fig, axes = plt.subplots(
        2 if two else 1,
        1,
        figsize=(4.8, 4.6 if two else 3.4),
        sharex=True,
        layout="constrained",
        squeeze=False,
        gridspec_kw={"height_ratios": [2.2, 1] if two else [1]},
    )
    ax = axes[0, 0]
    w = sweep["w4"].to_numpy(dtype=float)
    lin = _symlog_linthresh(w)
    mean_eta = sweep.groupby("w4")["eta"].mean()
    for i, (tf, g) in enumerate(groups):
        g = g.sort_values("w4")
        st = _style({}, tf, i)
        kw = {
            "color": st["color"],
            "ls": st["ls"],
            "marker": st["marker"],
            "ms": max(7.5 - 1.0 * i, 3.5),
            "mfc": "none",
            "mew": 1.1,
            "label": f"{float(tf):g} s",
        }
        ax.plot(g["w4"], 100 * g["eta"], **kw)
        if two:
            dev = 100 * (g["eta"].to_numpy() - g["w4"].map(mean_eta).to_numpy())
            axes[1, 0].plot(g["w4"], dev, **{**kw, "ms": 5})
    ax.axhline(100 * paper_eta, color="#555555", ls="--", lw=1.0, label=f"paper: {100 * paper_eta:.1f} %")
    ax.axhline(50, color="black", lw=0.8, ls=":", label=r"bound $\alpha$ = 50 %")
    ax.set_ylabel(r"$\eta = E_\mathrm{rege}/E$ (%)")
    ax.set_ylim(0, 60)
    handles, labels = ax.get_legend_handles_labels()
    n = len(groups)
    leg1 = ax.legend(handles[:n], labels[:n], title="horizon $t_f$", loc="upper left", handlelength=3.2)
    ax.add_artist(leg1)
    ax.legend(handles[n:], labels[n:], loc="lower right", fontsize=7)
    bottom = axes[-1, 0]
    if two:
        bottom.axhline(0, color="black", lw=0.6, zorder=0)
        bottom.set_ylabel("η − mean over $t_f$\n(percentage points)")
        _panel_letters(axes[:, 0])
    for a in axes[:, 0]:
        a.set_xscale("symlog", linthresh=lin, linscale=0.6)
        a.grid(True, which="major")
    bottom.set_xlim(-0.3 * lin, 1.3 * float(np.nanmax(w)) if np.nanmax(w) > 0 else lin)
    bottom.set_xlabel(f"regeneration weight $w_4$ (–); symlog axis, linear below {lin:g}")
    _finish(fig, path)


# ------------------------------------------------------------------ reaching


@_styled
def radar_figure(scores: pd.DataFrame, path: PathArg, title: str | None = None) -> None:
    """Radar chart of normalised scores (rows: conditions; columns: axes, in order,
    clockwise from the top; 1 = best, 0 = worst)."""
    labels = [str(c) for c in scores.columns]
    n = len(labels)
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    fig = plt.figure(figsize=(4.8, 4.2), layout="constrained")
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_offset(np.pi / 2)  # type: ignore[attr-defined]  # a PolarAxes
    ax.set_theta_direction(-1)  # type: ignore[attr-defined]
    closed = np.r_[angles, angles[:1]]
    for i, (cond, row) in enumerate(scores.iterrows()):
        st = _style(CONDITION_STYLE, cond, i)
        vals = row.to_numpy(dtype=float)
        vals = np.r_[vals, vals[:1]]
        ax.plot(closed, vals, label=str(cond), lw=1.6, ms=5, mec=st["color"], zorder=3 + i, **st)
        ax.fill(closed, vals, alpha=0.07, color=st["color"], zorder=2)
    ax.set_ylim(0, max(1.0, float(np.nanmax(scores.to_numpy(dtype=float), initial=1.0))))
    ax.set_rorigin(-0.18)  # type: ignore[attr-defined]  # a zero score is a small ring, not a point
    rings = [0.0, 0.25, 0.5, 0.75, 1.0]
    ax.set_yticks(rings, [f"{r:g}" for r in rings])
    # ring labels on a ray halfway between the first two axes, clear of the spokes
    ax.set_rlabel_position(180.0 / n if n > 1 else 45.0)  # type: ignore[attr-defined]
    ax.tick_params(axis="y", labelsize=7, labelcolor="#555555")
    # long labels wrap, narrower beside the chart than above and below it
    shown = [textwrap.fill(lab, 15 if abs(np.sin(a)) > 0.2 else 28) for lab, a in zip(labels, angles, strict=True)]
    ax.set_xticks(angles, shown)
    ax.tick_params(axis="x", pad=3)
    for lab, ang in zip(ax.get_xticklabels(), angles, strict=True):
        s = np.sin(ang)  # > 0: right of the centre (clockwise from the top)
        lab.set_horizontalalignment("left" if s > 0.2 else "right" if s < -0.2 else "center")
        c = np.cos(ang)
        lab.set_verticalalignment("bottom" if c > 0.7 else "top" if c < -0.7 else "center")
    ax.spines["polar"].set_linewidth(0.6)
    ax.grid(True, lw=0.5, alpha=0.5)
    fig.legend(
        loc="outside lower center",
        ncol=min(len(scores), 4),
        title="condition (normalised score per axis: 1 = best, 0 = worst of the conditions)",
    )
    if title:
        fig.suptitle(title)
    _finish(fig, path, tight_bbox=True)


@_styled
def multireach_figure(trajs: dict[str, pd.DataFrame], targets: np.ndarray, duration: float, path: PathArg) -> None:
    """Fig. multireach: q, q̇ and accumulated E_rege over consecutive movements."""
    fig, axes = plt.subplots(3, 1, figsize=(7.2, 6.2), sharex=True, layout="constrained")
    aq, av, ae = axes
    n = len(trajs)
    for i, (cond, g) in enumerate(trajs.items()):
        st = _marked(_style(CONDITION_STYLE, cond, i), i, n)
        t = g["movement"] * duration + g["t"]
        aq.plot(t, g["q"], label=cond, **st)
        av.plot(t, g["qdot"], **st)
        ae.plot(t, g["E_rege_total"], **st)
    for i, q in enumerate(targets):
        aq.hlines(
            q,
            i * duration,
            (i + 1) * duration,
            color="#777777",
            lw=2.5,
            alpha=0.5,
            zorder=0,
            label="target $q^*$" if i == 0 else None,
        )
    for ax in axes:
        for i in range(1, len(targets)):
            ax.axvline(i * duration, color="#999999", ls="--", lw=0.6, zorder=0)
    aq.set_ylabel("joint angle $q$ (rad)")
    av.set_ylabel(r"joint speed $\dot q$ (rad/s)")
    ae.set_ylabel(r"accumulated $E_\mathrm{rege}$ (J)")
    ae.set_xlabel("time $t$ (s); dashed lines: start of a new movement")
    if len(targets):
        ae.set_xlim(0, len(targets) * duration)
    fig.legend(*aq.get_legend_handles_labels(), loc="outside upper center", ncol=n + 1)
    _panel_letters(axes)
    _finish(fig, path)


def _is_constant(s: pd.Series) -> bool:
    v = s.to_numpy(dtype=float)
    return bool(v.size) and float(np.nanmax(v) - np.nanmin(v)) <= 1e-9 * max(1.0, float(np.nanmax(np.abs(v))))


@_styled
def strategies_figure(trajs: dict[str, pd.DataFrame], target: float, path: PathArg) -> None:
    """Fig. compare_strategies: q, θ1, θ2, u3 of one movement under several conditions
    (FSFD too when given: its pretension and damping commands are constant)."""
    fig, axes = plt.subplots(2, 2, figsize=(7.2, 5.2), sharex=True, layout="constrained")
    (aq, a1), (a2, ad) = axes
    n = len(trajs)
    const: dict[str, list[str]] = {"theta2": [], "u3": []}
    for i, (cond, g) in enumerate(trajs.items()):
        st = _marked(_style(CONDITION_STYLE, cond, i), i, n)
        aq.plot(g["t"], g["q"], label=cond, **st)
        a1.plot(g["t"], g["theta1"], **st)
        a2.plot(g["t"], g["theta2"], **st)
        ad.step(g["t"], g["u3"], where="post", **st)
        for col in const:
            if _is_constant(g[col]):
                const[col].append(cond)
    aq.axhline(target, color="#777777", lw=2.5, alpha=0.5, zorder=0, label="target $q^*$")
    aq.set_ylabel("joint angle $q$ (rad)")
    a1.set_ylabel(r"equilibrium servo $\theta_1$ (rad)")
    a2.set_ylabel(r"pretension servo $\theta_2$ (rad)")
    ad.set_ylabel("damping command $u_3$ (–)")
    for ax, col in ((a2, "theta2"), (ad, "u3")):
        if const[col]:
            ax.set_title("constant: " + ", ".join(const[col]), loc="right", fontsize=7, color="#444444", pad=4)
    ad.set_ylim(-0.05, 1.05)
    for ax in (a2, ad):
        ax.set_xlabel("time $t$ (s)")
    fig.legend(*aq.get_legend_handles_labels(), loc="outside upper center", ncol=n + 1)
    _panel_letters(axes)
    _finish(fig, path)


# ------------------------------------------------------------------ design sweeps
