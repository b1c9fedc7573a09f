"""Figures (matplotlib, Agg backend): the paper's figures from our result tables.

Every figure function takes a `path` that is either one path (written as PNG) or a dict
`{format: path}`, e.g. `{"png": p1, "pdf": p2, "svg": p3}`: the same figure is saved once
per entry, in the format named by the key (PNG at 150 dpi; PDF and SVG as vector
graphics). All figures share one style (`STYLE`, applied with `plt.rc_context`) and one
colour, line style and marker per reaching condition (`CONDITION_STYLE`) and per pendulum
case (`CASE_STYLE`).
"""

from __future__ import annotations

import functools
import string
import textwrap
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from cycler import cycler

# Okabe & Ito (2008), "Color universal design": distinguishable under the common colour
# vision deficiencies.
OKABE_ITO: dict[str, str] = {
    "black": "#000000",
    "orange": "#E69F00",
    "sky_blue": "#56B4E9",
    "green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "purple": "#CC79A7",
}
_PALETTE = [OKABE_ITO[k] for k in ("blue", "orange", "green", "vermillion", "purple", "sky_blue", "black", "yellow")]

STYLE: dict[str, Any] = {
    "font.family": "sans-serif",
    "font.sans-serif": ["DejaVu Sans", "Arial", "Helvetica", "sans-serif"],
    "mathtext.fontset": "dejavusans",
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "legend.fontsize": 8,
    "legend.title_fontsize": 8,
    "legend.framealpha": 0.9,
    "legend.handlelength": 3.0,
    "figure.titlesize": 10,
    "axes.linewidth": 0.8,
    "lines.linewidth": 1.5,
    "lines.markersize": 5,
    "lines.markeredgewidth": 1.0,
    "errorbar.capsize": 3,
    "axes.prop_cycle": cycler(color=_PALETTE),
    "axes.grid": True,
    "axes.axisbelow": True,
    "grid.alpha": 0.35,
    "grid.linewidth": 0.5,
    "grid.color": "#b0b0b0",
    "xtick.direction": "out",
    "ytick.direction": "out",
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "pdf.fonttype": 42,  # TrueType: editable text in the PDF
    "svg.fonttype": "none",  # text stays text in the SVG
    "svg.hashsalt": "regendamp",  # reproducible element ids
}

# One style per reaching condition and per pendulum case: colour, line style, marker and
# marker fill (`mfc`; filled when absent), so that overlapping curves differ by more than
# colour.
CONDITION_STYLE: dict[str, dict[str, Any]] = {
    "FSFD": {"color": OKABE_ITO["blue"], "ls": "--", "marker": "s"},
    "FSVD": {"color": OKABE_ITO["orange"], "ls": "-.", "marker": "^", "mfc": "white"},
    "VSFD": {"color": OKABE_ITO["green"], "ls": (0, (1.2, 1.2)), "marker": "o"},
    "VSVD": {"color": OKABE_ITO["vermillion"], "ls": "-", "marker": "D", "mfc": "white"},
}
CASE_STYLE: dict[str, dict[str, Any]] = {
    "hybrid": {"color": OKABE_ITO["vermillion"], "ls": "-", "marker": "D"},
    "dynamic": {"color": OKABE_ITO["blue"], "ls": "--", "marker": "s", "mfc": "white"},
    "regenerative": {"color": OKABE_ITO["green"], "ls": "-.", "marker": "^"},
    "fixed": {"color": OKABE_ITO["purple"], "ls": (0, (1.2, 1.2)), "marker": "o", "mfc": "white"},
    "critical": {"color": OKABE_ITO["black"], "ls": (0, (5, 1.5, 1, 1.5, 1, 1.5)), "marker": "x"},
}
# Anything else (a series without a fixed style), in order of appearance.
_FALLBACK_STYLE: list[dict[str, Any]] = [
    {"color": c, "ls": ls, "marker": m}
    for c, ls, m in zip(
        _PALETTE,
        ["-", "--", "-.", (0, (1.2, 1.2)), (0, (5, 1.5, 1, 1.5, 1, 1.5)), (0, (8, 2)), "-", "--"],
        ["o", "s", "^", "D", "v", "P", "X", "*"],
        strict=True,
    )
]

_MARK_STEP = 0.14  # marker spacing along a curve, as a fraction of the axes diagonal

PathArg = Path | str | Mapping[str, Path | str]
F = TypeVar("F", bound=Callable[..., Any])


def _styled(f: F) -> F:
    """Draw (and save) the figure inside the shared rcParams context."""

    @functools.wraps(f)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with plt.rc_context(STYLE):  # type: ignore[arg-type]
            return f(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def _style(table: Mapping[str, dict[str, Any]], name: Any, i: int = 0) -> dict[str, Any]:
    st = table.get(str(name))
    return dict(st) if st is not None else dict(_FALLBACK_STYLE[i % len(_FALLBACK_STYLE)])


def _marked(st: dict[str, Any], i: int, n: int) -> dict[str, Any]:
    """Line keywords with sparse markers, staggered between the `n` series so that markers
    of coinciding curves do not hide each other."""
    return {
        **st,
        "markevery": (_MARK_STEP * (i + 0.5) / max(n, 1), _MARK_STEP),
        "mfc": st.get("mfc", st["color"]),
        "mec": st["color"],
        # solid curves underneath, so that a dotted or dashed one on top stays visible
        "zorder": 2.0 if st["ls"] == "-" else 2.1 + 0.01 * i,
    }


def _panel_letters(axes: Any) -> None:
    """(a), (b), … in the top-left corner of every panel, above the axes frame."""
    for letter, ax in zip(string.ascii_lowercase, np.ravel(axes), strict=False):
        ax.set_title(f"({letter})", loc="left", fontweight="bold", fontsize=9, pad=4)


def _targets(path: PathArg) -> list[tuple[str, Path]]:
    if isinstance(path, Mapping):
        return [(str(fmt).lower().lstrip("."), Path(p)) for fmt, p in path.items()]
    return [("png", Path(path))]


def _finish(fig: plt.Figure, path: PathArg, tight_bbox: bool = False) -> None:
    """Save `fig` once per (format, path) of `path` (one path: PNG) and close it.
    `tight_bbox`: grow or crop the saved canvas to everything drawn (labels placed
    outside the axes that the layout engine does not see)."""
    try:
        if fig.get_layout_engine() is None:
            fig.tight_layout()
        for fmt, p in _targets(path):
            kw: dict[str, Any] = {"format": fmt, "dpi": 150}
            if tight_bbox:
                kw.update(bbox_inches="tight", pad_inches=0.06)
            if fmt == "pdf":
                kw["metadata"] = {"CreationDate": None, "ModDate": None}
            elif fmt == "svg":
                kw["metadata"] = {"Date": None}
            elif fmt == "png":
                kw["metadata"] = {"Software": None}
            fig.savefig(p, **kw)
    finally:
        plt.close(fig)


# ------------------------------------------------------------------ circuit test


def _hidden_error_bars(ax: plt.Axes, x: Any, y: Any, yerr: Any, ms: float) -> float:
    """Fraction of the (finite, non-zero-marker) points whose ±1 s.d. bar does not reach
    past the marker, measured in display units after the final layout."""
    fig = ax.figure
    fig.canvas.draw()  # final limits and layout
    x, y, e = (np.asarray(v, dtype=float) for v in (x, y, yerr))
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(e)
    if not ok.any():
        return 0.0
    lo = ax.transData.transform(np.c_[x[ok], y[ok] - e[ok]])[:, 1]
    hi = ax.transData.transform(np.c_[x[ok], y[ok] + e[ok]])[:, 1]
    half_px = np.abs(hi - lo) / 2
    marker_half_px = ms / 2 * fig.dpi / 72
    return float(np.mean(half_px <= marker_half_px))


def _error_bar_note(ax: plt.Axes, hidden: float, max_err: float, unit: str, loc: str = "lower right") -> None:
    if hidden <= 0:
        return
    how = "smaller than markers" if hidden >= 1 else f"smaller than markers at {100 * hidden:.0f} % of points"
    x, ha = (0.98, "right") if "right" in loc else (0.02, "left")
    y, va = (0.03, "bottom") if "lower" in loc else (0.97, "top")
    ax.text(
        x,
        y,
        f"error bars (±1 s.d., ≤ {max_err:.2g} {unit})\n{how}",
        transform=ax.transAxes,
        ha=ha,
        va=va,
        fontsize=7,
        color="#444444",
        bbox={"boxstyle": "round,pad=0.25", "fc": "white", "ec": "#cccccc", "lw": 0.5},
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


def _axis_values(s: pd.Series) -> tuple[np.ndarray, list[str] | None]:
    """Numeric positions of a swept column, and tick labels when it holds text."""
    if pd.api.types.is_numeric_dtype(s):
        return s.to_numpy(dtype=float), None
    levels = list(dict.fromkeys(s))
    return s.map({v: i for i, v in enumerate(levels)}).to_numpy(dtype=float), [str(v) for v in levels]


def _is_log(v: np.ndarray) -> bool:
    """A positive axis spanning at least a decade reads better on a log scale."""
    v = v[np.isfinite(v)]
    return bool(len(v) > 2 and v.min() > 0 and v.max() / v.min() >= 10)


@_styled
def sweep_lines_figure(
    table: pd.DataFrame, field: str, metrics: tuple[str, ...], labels: Mapping[str, str], path: PathArg
) -> None:
    """A 1-D sweep: each metric against the swept value, one line per condition."""
    n = len(metrics)
    ncol = min(n, 3)
    nrow = -(-n // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.0 * ncol, 2.5 * nrow), layout="constrained", squeeze=False)
    x_all, ticks = _axis_values(table[field])
    conds = list(dict.fromkeys(table["condition"]))
    for ax, m in zip(axes.ravel(), metrics, strict=False):
        for i, cond in enumerate(conds):
            sel = (table["condition"] == cond).to_numpy()
            order = np.argsort(x_all[sel], kind="stable")
            st = _style({**CONDITION_STYLE, **CASE_STYLE}, cond, i)
            ax.plot(
                x_all[sel][order],
                table[m].to_numpy(dtype=float)[sel][order],
                label=str(cond),
                mfc=st.pop("mfc", st["color"]),
                **st,
            )
        ax.set_ylabel(labels.get(m, m))
        ax.set_xlabel(labels.get(field, field))
        if ticks is not None:
            ax.set_xticks(range(len(ticks)), ticks)
        elif _is_log(x_all):
            ax.set_xscale("log")
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    _panel_letters(axes.ravel()[:n])
    handles, names = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=min(len(conds), 5), title="condition")
    _finish(fig, path)


@_styled
def sweep_heatmap_figure(
    table: pd.DataFrame, x: str, y: str, metric: str, label: str, path: PathArg, labels: Mapping[str, str] | None = None
) -> None:
    """A 2-D grid: `metric` over (`x`, `y`), one panel per condition on a shared colour
    scale, each cell with its value and the best cell of each panel outlined."""
    labels = labels or {}
    conds = list(dict.fromkeys(table["condition"]))
    fig, axes = plt.subplots(1, len(conds), figsize=(3.6 * len(conds) + 0.8, 3.2), layout="constrained", squeeze=False)
    vals = table[metric].to_numpy(dtype=float)
    finite = vals[np.isfinite(vals)]
    vmin, vmax = (float(finite.min()), float(finite.max())) if len(finite) else (0.0, 1.0)
    xs = list(dict.fromkeys(table[x]))
    ys = list(dict.fromkeys(table[y]))
    higher = metric in ("E_rege_mean", "settled_share", "eta", "E_rege")
    mesh = None
    for ax, cond in zip(axes[0], conds, strict=True):
        g = table[table["condition"] == cond]
        grid = g.pivot_table(index=y, columns=x, values=metric, aggfunc="mean").reindex(index=ys, columns=xs)
        z = grid.to_numpy(dtype=float)
        mesh = ax.imshow(z, origin="lower", aspect="auto", vmin=vmin, vmax=vmax, cmap="viridis")
        mid = (vmin + vmax) / 2
        for (i, j), v in np.ndenumerate(z):
            if np.isfinite(v):
                ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=4.5, color="black" if v > mid else "white")
        if np.isfinite(z).any():
            i, j = np.unravel_index(np.nanargmax(z) if higher else np.nanargmin(z), z.shape)
            ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="red", lw=1.5))
        ax.set_xticks(range(len(xs)), [f"{v:.3g}" if isinstance(v, float) else str(v) for v in xs], rotation=45)
        ax.set_yticks(range(len(ys)), [f"{v:.3g}" if isinstance(v, float) else str(v) for v in ys])
        ax.set_xlabel(labels.get(x, x))
        ax.set_ylabel(labels.get(y, y))
        ax.set_title(f"{cond} (best outlined)")
        ax.grid(False)
    if mesh is not None:
        fig.colorbar(mesh, ax=axes[0].tolist(), label=label)
    _finish(fig, path)


@_styled
def sweep_pareto_figure(
    table: pd.DataFrame, x: str, y: str, fields: list[str], labels: Mapping[str, str], path: PathArg
) -> None:
    """Every point × condition in (`x`, `y`), both minimised, with the Pareto front across
    all of them; the front's points are labelled with their swept values when few."""
    from .analysis import pareto_front

    fig, ax = plt.subplots(figsize=(5.6, 4.0), layout="constrained")
    conds = list(dict.fromkeys(table["condition"]))
    for i, cond in enumerate(conds):
        g = table[table["condition"] == cond]
        st = _style({**CONDITION_STYLE, **CASE_STYLE}, cond, i)
        ax.plot(g[x], g[y], ls="none", marker=st["marker"], color=st["color"], mfc="none", alpha=0.6, label=str(cond))
    front = pareto_front(table[x].to_numpy(), table[y].to_numpy())
    f = table[front].sort_values(x)
    ax.plot(f[x], f[y], "-", color="black", lw=1.0, drawstyle="steps-post", zorder=1, label="Pareto front")
    ax.plot(f[x], f[y], "o", color="black", ms=3, zorder=4)
    if 0 < len(f) <= 12:
        for k, (_, r) in enumerate(f.iterrows()):
            text = ", ".join(
                f"{p.split('.')[-1]}={r[p]:.3g}" if isinstance(r[p], float) else f"{p.split('.')[-1]}={r[p]}"
                for p in fields
            )
            ax.annotate(
                f"{r['condition']}: {text} → ({r[x]:.3g}, {r[y]:.3g})",
                (r[x], r[y]),
                fontsize=5.5,
                xytext=(5, 5 + 7 * (k % 3)),
                textcoords="offset points",
                arrowprops={"arrowstyle": "-", "lw": 0.4, "color": "0.4"},
            )
    ax.set_xlabel(labels.get(x, x))
    ax.set_ylabel(labels.get(y, y))
    ax.legend(loc="best")
    _finish(fig, path)


#: The robustness figure's rows: (summary column, axis label, scale for display).
ROBUSTNESS_METRICS = (
    ("final_error_mean", "final error (mrad)", 1e3),
    ("settling_time_mean", "settling time (s)", 1.0),
    ("overshoot_mean", "overshoot (1e-2 rad²·s)", 100.0),
    ("E_in_mean", "E_in, signed (J)", 1.0),
    ("E_in_pos_mean", "E_in_pos (J)", 1.0),
    ("E_rege_mean", "E_rege (J)", 1.0),
)


@_styled
def robustness_figure(summary: pd.DataFrame, path: PathArg) -> None:
    """For each metric (rows) and execution mode (columns): the conditions side by side
    (bars, hatched per condition, ± one s.d. over trials) for every perturbation."""
    modes = list(dict.fromkeys(summary["mode"]))
    perts = list(dict.fromkeys(summary["perturbation"]))
    conds = [c for c in CONDITION_STYLE if c in set(summary["condition"])]
    hatches = {"FSFD": "//", "FSVD": "..", "VSFD": "xx", "VSVD": ""}
    fig, axes = plt.subplots(
        len(ROBUSTNESS_METRICS),
        len(modes),
        figsize=(3.2 * len(modes) + 0.6, 1.9 * len(ROBUSTNESS_METRICS)),
        sharex=True,
        squeeze=False,
        sharey="row",
    )
    width = 0.8 / max(len(conds), 1)
    x = np.arange(len(perts))
    for j, mode in enumerate(modes):
        for i, (col, label, scale) in enumerate(ROBUSTNESS_METRICS):
            ax = axes[i, j]
            for k, cond in enumerate(conds):
                rows = summary[(summary["mode"] == mode) & (summary["condition"] == cond)].set_index("perturbation")
                rows = rows.reindex(perts)
                std = rows[col.replace("_mean", "_std")] * scale if col.replace("_mean", "_std") in rows else None
                ax.bar(
                    x + (k - (len(conds) - 1) / 2) * width,
                    rows[col] * scale,
                    width,
                    yerr=std,
                    color=CONDITION_STYLE[cond]["color"],
                    hatch=hatches.get(cond, ""),
                    edgecolor="black",
                    linewidth=0.4,
                    error_kw={"elinewidth": 0.6, "capsize": 1.5},
                    label=cond,
                )
            if j == 0:
                ax.set_ylabel(label)
            ax.set_xticks(x, [p.replace("_", " ") for p in perts], rotation=35, ha="right")
    _panel_letters(axes)
    for j, mode in enumerate(modes):  # panel letters sit left; the mode goes right
        axes[0, j].set_title(f"mode: {mode}", loc="right", fontsize=9)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(conds), frameon=True, bbox_to_anchor=(0.5, 1.0))
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    _finish(fig, path)
