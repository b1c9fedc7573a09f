"""The studies' figures: a 1-D sweep's lines, a 2-D grid's heatmaps, the Pareto front
of every point, and the robustness study's bars."""

from __future__ import annotations

import textwrap
from collections.abc import Mapping
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ._style import (
    CASE_STYLE,
    CONDITION_STYLE,
    PathArg,
    _finish,
    _panel_letters,
    _style,
    _styled,
    _title,
    wrapped,
)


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
    table: pd.DataFrame,
    field: str,
    metrics: tuple[str, ...],
    labels: Mapping[str, str],
    path: PathArg,
    title: str | None = None,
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
        # A panel is 2.5 in tall: a long label (name and unit) is wrapped to fit it.
        ax.set_ylabel(wrapped(labels.get(m, m), 24))
        ax.set_xlabel(labels.get(field, field))
        if ticks is not None:
            ax.set_xticks(range(len(ticks)), ticks)
        elif _is_log(x_all):
            ax.set_xscale("log")
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    _panel_letters(axes.ravel()[:n])
    handles, names = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=max(min(len(conds), 5), 1), title="condition")
    if title:
        _title(fig, title)
    _finish(fig, path)


#: The most cells a heatmap writes every value of.
HEATMAP_VALUES = 36


@_styled
def sweep_heatmap_figure(
    table: pd.DataFrame,
    x: str,
    y: str,
    metric: str,
    label: str,
    path: PathArg,
    labels: Mapping[str, str] | None = None,
    title: str | None = None,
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
        # Every cell's value while they stay legible on a slide; on a larger grid the colour
        # scale carries them and only the best cell is written.
        legible = z.size <= HEATMAP_VALUES
        best = (
            np.unravel_index(np.nanargmax(z) if higher else np.nanargmin(z), z.shape) if np.isfinite(z).any() else None
        )
        for (i, j), v in np.ndenumerate(z):
            if np.isfinite(v) and (legible or (i, j) == best):
                color = "black" if v > mid else "white"
                ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=6 if legible else 7, color=color)
        if best is not None:
            i, j = best
            ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="red", lw=1.5))
        ax.set_xticks(range(len(xs)), [f"{v:.3g}" if isinstance(v, float) else str(v) for v in xs], rotation=45)
        ax.set_yticks(range(len(ys)), [f"{v:.3g}" if isinstance(v, float) else str(v) for v in ys])
        ax.set_xlabel(labels.get(x, x))
        ax.set_ylabel(labels.get(y, y))
        ax.set_title(f"{cond} (best outlined)")
        ax.grid(False)
    if mesh is not None:
        fig.colorbar(mesh, ax=axes[0].tolist(), label=label.replace(" (", "\n(", 1) if len(label) > 28 else label)
    if title:
        _title(fig, title)
    _finish(fig, path)


#: The most front points labelled by name (more: the front is drawn, unlabelled).
PARETO_LABELS = 12


@_styled
def sweep_pareto_figure(
    table: pd.DataFrame,
    x: str,
    y: str,
    fields: list[str],
    labels: Mapping[str, str],
    path: PathArg,
    title: str | None = None,
) -> None:
    """Every point × condition in (`x`, `y`), both minimised, with the Pareto front across
    all of them; when few, the front's points are named (condition and swept values) in a
    column beside the axes, in the order of their `y`, each tied to its point by a thin
    line, so that no two labels overlap however the points cluster."""
    from ..analysis import pareto_front

    fig, ax = plt.subplots(figsize=(7.6, 4.2), layout="constrained")
    conds = list(dict.fromkeys(table["condition"]))
    for i, cond in enumerate(conds):
        g = table[table["condition"] == cond]
        st = _style({**CONDITION_STYLE, **CASE_STYLE}, cond, i)
        ax.plot(g[x], g[y], ls="none", marker=st["marker"], color=st["color"], mfc="none", alpha=0.5, label=str(cond))
    front = pareto_front(table[x].to_numpy(), table[y].to_numpy())
    f = table[front].sort_values(x)
    ax.plot(f[x], f[y], "-", color="black", lw=1.0, drawstyle="steps-post", zorder=3, label="Pareto front")
    ax.plot(f[x], f[y], "o", color="black", ms=3, zorder=4)
    ax.set_xlabel(labels.get(x, x))
    ax.set_ylabel(labels.get(y, y))
    if 0 < len(f) <= PARETO_LABELS:
        fig.canvas.draw()  # final limits: the labels' column is placed in axes coordinates
        rows = f.sort_values(y, ascending=False)
        slots = np.linspace(0.97, 0.03, len(rows)) if len(rows) > 1 else np.array([0.5])
        for slot, (_, r) in zip(slots, rows.iterrows(), strict=True):
            text = ", ".join(f"{p.split('.')[-1]} = {_short(r[p])}" for p in fields)
            ax.annotate(
                f"{r['condition']}: {text}",
                (r[x], r[y]),
                xytext=(1.03, slot),
                textcoords="axes fraction",
                fontsize=7,
                va="center",
                ha="left",
                arrowprops={"arrowstyle": "-", "lw": 0.35, "color": "0.6", "shrinkA": 0, "shrinkB": 2},
                annotation_clip=False,
            )
        ax.text(1.03, 1.02, "Pareto-optimal points", transform=ax.transAxes, fontsize=7, fontweight="bold")
    elif len(f):
        ax.text(0.98, 0.98, f"{len(f)} Pareto-optimal points", transform=ax.transAxes, ha="right", va="top", fontsize=7)
    ax.legend(loc="best")
    if title:
        _title(fig, title)
    _finish(fig, path, tight_bbox=True)


def _short(v: object) -> str:
    return f"{v:.3g}" if isinstance(v, float) else str(v)


#: The robustness figure's rows: (summary column, axis label, scale for display). Energies
#: per movement, so that runs of other sizes read alike.
ROBUSTNESS_METRICS = (
    ("final_error_mean", "final error\n(mrad)", 1e3),
    ("arrival_time_mean", "arrival time\n(s, mean over trials)", 1.0),  # the paper's settling is blind to position
    ("overshoot_arrived_mean", "overshoot of arrived\nmovements (1e-2 rad²·s)", 100.0),
    ("E_net_per_movement", "net energy\n(J per movement)", 1.0),
)
HATCHES = {"FSFD": "//", "FSVD": "..", "VSFD": "xx", "VSVD": ""}


def _bars(
    ax: plt.Axes, rows: pd.DataFrame, col: str, scale: float, x: np.ndarray, k: int, n: int, cond: str, per: float
) -> None:
    """One condition's bars of `col` (× `scale`) across the perturbations, ± one s.d. over
    trials (an energy per movement: the trial's s.d. over its `per` movements)."""
    std_col = col.replace("_mean", "_std").replace("_per_movement", "_std")
    std = rows[std_col] * scale / (per if col.endswith("_per_movement") else 1.0) if std_col in rows else None
    ax.bar(
        x + (k - (n - 1) / 2) * (0.8 / n),
        rows[col] * scale,
        0.8 / n,
        yerr=std,
        color=CONDITION_STYLE[cond]["color"],
        hatch=HATCHES.get(cond, ""),
        edgecolor="black",
        linewidth=0.4,
        error_kw={"elinewidth": 0.6, "capsize": 1.5},
        label=cond,
    )


def _mark_not_arrived(ax: plt.Axes, rows: pd.DataFrame, x: np.ndarray, k: int, n: int) -> bool:
    """Over each arrival-time bar whose movements did not all arrive, a marker: `x` where
    none arrived, `o` where some did not (their arrival time is the movement's duration:
    the bar is censored). True if any was marked."""
    share = rows["arrived_share"].to_numpy(dtype=float) if "arrived_share" in rows else np.ones(len(x))
    xpos = x + (k - (n - 1) / 2) * (0.8 / n)
    top = rows["arrival_time_mean"].to_numpy(dtype=float)
    none, some = share == 0, (share > 0) & (share < 1)
    ax.plot(xpos[none], top[none], "x", color="black", ms=4, mew=1.0, ls="none", zorder=5)
    ax.plot(xpos[some], top[some], "o", color="black", mfc="white", ms=3.5, mew=0.8, ls="none", zorder=5)
    return bool(none.any() or some.any())


def _not_arrived_legend(handles: list[Any], labels: list[str]) -> tuple[list[Any], list[str]]:
    """The legend's entries with the two markers of `_mark_not_arrived`."""
    from matplotlib.lines import Line2D

    marks = [
        Line2D([], [], marker="x", color="black", ls="none", ms=4),
        Line2D([], [], marker="o", color="black", mfc="white", ls="none", ms=3.5),
    ]
    return [*handles, *marks], [*labels, "none arrived", "some did not arrive"]


@_styled
def robustness_figure(
    summary: pd.DataFrame,
    path: PathArg,
    *,
    title: str | None = None,
    differences: pd.DataFrame | None = None,
    difference: tuple[str, str] = ("VSVD", "VSFD"),
) -> None:
    """For each metric (rows) and execution mode (columns): the conditions side by side
    (bars, hatched per condition, ± one s.d. over trials) for every perturbation; a number
    over an arrival bar is the share (%) of movements that arrived (the rest did not: their
    arrival time is the movement's duration). The last row, with `differences` (per
    perturbation and mode: `diff`, `lo`, `hi` in s and a `verdict`, as
    `robustness.arrival_differences` gives them from the statistics layer), is the paired
    difference of the comparison the study is about (`difference`, in arrival time) with
    its 95 % interval, grey where it is a tie."""
    modes = list(dict.fromkeys(summary["mode"]))
    perts = list(dict.fromkeys(summary["perturbation"]))
    conds = [c for c in CONDITION_STYLE if c in set(summary["condition"])]
    with_diff = differences is not None and len(differences) > 0
    nrow = len(ROBUSTNESS_METRICS) + int(with_diff)
    fig, axes = plt.subplots(
        nrow,
        len(modes),
        figsize=(3.3 * len(modes) + 1.0, 1.75 * nrow + 1.2),
        sharex=True,
        squeeze=False,
        sharey="row",
        layout="constrained",
    )
    x = np.arange(len(perts))
    per = float((summary["movements"] / summary["trials"]).replace(0, np.nan).max()) if "movements" in summary else 1.0
    marked = False
    for j, mode in enumerate(modes):
        for i, (col, label, scale) in enumerate(ROBUSTNESS_METRICS):
            ax = axes[i, j]
            for k, cond in enumerate(conds):
                rows = summary[(summary["mode"] == mode) & (summary["condition"] == cond)].set_index("perturbation")
                rows = rows.reindex(perts)
                _bars(ax, rows, col, scale, x, k, len(conds), cond, per)
                if col == "arrival_time_mean":
                    marked |= _mark_not_arrived(ax, rows, x, k, len(conds))
            if j == 0:
                ax.set_ylabel(label)
        if with_diff:
            ax = axes[-1, j]
            d = differences[differences["mode"] == mode].set_index("perturbation").reindex(perts)  # type: ignore[index]
            diff = 1e3 * d["diff"].to_numpy(dtype=float)
            lo, hi = 1e3 * d["lo"].to_numpy(dtype=float), 1e3 * d["hi"].to_numpy(dtype=float)
            err = np.vstack([np.where(np.isfinite(lo), diff - lo, 0), np.where(np.isfinite(hi), hi - diff, 0)])
            if "verdict" in d:  # the statistics layer's verdict (a tie: within the margin, or 0 inside)
                tie = (d["verdict"] == "tie").to_numpy()
            else:
                tie = ~((lo > 0) | (hi < 0))  # the interval contains 0 (or is not known)
            ax.bar(
                x, diff, 0.5, color=np.where(tie, "0.75", CONDITION_STYLE[difference[0]]["color"]), ec="black", lw=0.4
            )
            ax.errorbar(x, diff, yerr=err, fmt="none", ecolor="black", elinewidth=0.8, capsize=2.5)
            ax.axhline(0.0, color="black", lw=0.6)
            if j == 0:
                ax.set_ylabel(f"{difference[0]} − {difference[1]}\narrival time (ms)")
    for ax in axes[-1]:
        ax.set_xticks(x, [p.replace("_", " ") for p in perts], rotation=35, ha="right")
    fig.align_ylabels(axes[:, 0])
    _panel_letters(axes)
    for j, mode in enumerate(modes):  # panel letters sit left; the mode goes right
        axes[0, j].set_title(f"mode: {mode}", loc="right", fontsize=9)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if marked:
        handles, labels = _not_arrived_legend(handles, labels)
    notes = "bars: mean ± 1 s.d. over trials; arrival time of a movement that did not arrive: its duration (censored)"
    if with_diff:
        notes += (
            f"\nlast row: paired per-trial difference {difference[0]} − {difference[1]}, 95 % interval "
            "(grey: a tie, the interval contains 0 or lies within the practical margin)"
        )
    fig.legend(handles, labels, loc="outside lower center", ncol=max(len(labels), 1), frameon=True, title=notes)
    _title(fig, title or "Robustness study")
    _finish(fig, path)


#: The energy figure's rows: (column, axis label, scale). Energies per movement, so that
#: runs of other sizes read alike.
ENERGY_METRICS = (
    ("E_net_per_movement", "net energy\n(J per movement)", 1.0),
    ("E_in_pos_per_movement", "positive servo work\n(J per movement)", 1.0),
    ("E_rege_per_movement", "regenerated\n(J per movement)", 1.0),
    ("arrival_time_mean", "arrival time\n(s, mean over trials)", 1.0),
    ("final_error_mean", "final error\n(mrad)", 1e3),
)


@_styled
def energy_figure(
    table: pd.DataFrame,
    path: PathArg,
    condition: str | None = None,
    *,
    title: str | None = None,
    reference: str = "paper",
    comparisons: pd.DataFrame | None = None,
) -> None:
    """The cost variants under every plant (columns: execution modes; rows: metrics) for one
    condition (default VSVD, else the study's last): bars per variant, hatched, side by side
    for every perturbation (energies per movement, ± one s.d. over trials). The last row is
    the comparison the study is about: each variant's net energy per movement relative to the
    `reference` variant's (the paper's proxies) on the same plant and mode, in %; a difference
    of means (energy.md and energy_comparisons.csv give the paired intervals)."""
    if condition is None:
        present = list(dict.fromkeys(table["condition"]))
        condition = "VSVD" if "VSVD" in present or not present else present[-1]
    t = table[(table["part"] == "variants") & (table["condition"] == condition)]
    modes = list(dict.fromkeys(t["mode"]))
    perts = list(dict.fromkeys(t["perturbation"]))
    variants = list(dict.fromkeys(t["variant"]))
    others = [v for v in variants if v != reference]
    with_diff = reference in variants and bool(others)
    # The energy study's paired comparisons (energy_comparisons.csv): (variant, plant, mode) →
    # (relative change, its 95 % interval's ends) of the net energy, for `condition`.
    paired: dict[tuple[str, str, str], tuple[float, float, float]] | None = None
    if comparisons is not None:
        c = comparisons[
            (comparisons["metric"] == "E_net")
            & comparisons["a"].str.endswith(f" {condition}")
            & comparisons["b"].str.startswith("paper ")
        ]
        paired = {}
        for _, r in c.iterrows():
            pert, mode = str(r["context"]).split("/")
            variant = str(r["a"]).rsplit(" ", 1)[0]
            paired[(variant, pert, mode)] = (float(r["relative"]), float(r["relative_low"]), float(r["relative_high"]))
    hatches = ["", "//", "..", "xx", "\\\\", "++"]
    nrow = len(ENERGY_METRICS) + int(with_diff)
    ncol = max(len(modes), 1)
    fig, axes = plt.subplots(
        nrow,
        ncol,
        figsize=(3.5 * ncol + 1.0, 1.7 * nrow + 1.1),
        sharex=True,
        squeeze=False,
        sharey="row",
        layout="constrained",
    )
    width = 0.8 / max(len(variants), 1)
    x = np.arange(len(perts))
    per = float((t["movements"] / t["trials"]).replace(0, np.nan).max()) if len(t) else 1.0
    marked = False
    for j, mode in enumerate(modes):
        for i, (col, label, scale) in enumerate(ENERGY_METRICS):
            ax = axes[i, j]
            for k, v in enumerate(variants):
                rows = t[(t["mode"] == mode) & (t["variant"] == v)].set_index("perturbation").reindex(perts)
                std_col = col.replace("_per_movement", "_std").replace("_mean", "_std")
                std = (
                    rows[std_col] * scale / (per if col.endswith("_per_movement") else 1.0) if std_col in rows else None
                )
                ax.bar(
                    x + (k - (len(variants) - 1) / 2) * width,
                    rows[col] * scale,
                    width,
                    yerr=std,
                    color=_style({}, v, k)["color"],
                    hatch=hatches[k % len(hatches)],
                    edgecolor="black",
                    linewidth=0.4,
                    error_kw={"elinewidth": 0.6, "capsize": 1.5},
                    label=v,
                )
                if col == "arrival_time_mean":
                    marked |= _mark_not_arrived(ax, rows, x, k, len(variants))
            if j == 0:
                ax.set_ylabel(label)
        if with_diff:
            ax = axes[-1, j]
            ref = t[(t["mode"] == mode) & (t["variant"] == reference)].set_index("perturbation").reindex(perts)
            w = 0.8 / len(others)
            for k, v in enumerate(others):
                rows = t[(t["mode"] == mode) & (t["variant"] == v)].set_index("perturbation").reindex(perts)
                rel = 100 * (rows["E_net_per_movement"] / ref["E_net_per_movement"] - 1)
                k_all = variants.index(v)
                err = None
                if paired is not None:  # the paired per-trial change and its 95 % interval
                    got = [paired.get((v, p, mode)) for p in perts]
                    rel = np.array([100 * g[0] if g else np.nan for g in got])
                    err = np.array(
                        [
                            [100 * (g[0] - g[1]) if g else 0.0 for g in got],
                            [100 * (g[2] - g[0]) if g else 0.0 for g in got],
                        ]
                    )
                ax.bar(
                    x + (k - (len(others) - 1) / 2) * w,
                    rel,
                    w,
                    yerr=err,
                    capsize=2,
                    color=_style({}, v, k_all)["color"],
                    hatch=hatches[k_all % len(hatches)],
                    edgecolor="black",
                    linewidth=0.4,
                )
            ax.axhline(0.0, color="black", lw=0.6)
            if j == 0:
                ax.set_ylabel(f"net energy vs\n{reference} (%)")
    for ax in axes[-1]:
        ax.set_xticks(x, [p.replace("_", " ") for p in perts], rotation=35, ha="right")
    fig.align_ylabels(axes[:, 0])
    _panel_letters(axes)
    for j, mode in enumerate(modes):
        axes[0, j].set_title(f"{condition}, mode: {mode}", loc="right", fontsize=9)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if marked:
        handles, labels = _not_arrived_legend(handles, labels)
    notes = "bars: mean ± 1 s.d. over trials (an energy per movement: the trial's, over its movements)"
    if with_diff:
        notes += (
            f"\nlast row: each variant's net energy against {reference}'s, same plant and mode, paired per trial "
            "with its 95 % interval (a missing bar: a row that is no result)"
            if paired is not None
            else f"\nlast row: each variant's net energy per movement relative to {reference}'s, same plant and mode"
        )
    # The notes wrap to the figure's width (a one-mode study is narrow).
    width = max(int(fig.get_figwidth() * 12), 40)
    wrapped = "\n".join(textwrap.fill(line, width) for line in f"cost variant — {notes}".split("\n"))
    fig.legend(
        handles,
        labels,
        loc="outside lower center",
        ncol=max(min(len(variants), int(fig.get_figwidth() // 1.6)), 1),
        frameon=True,
        title=wrapped,
    )
    _title(fig, title or "Energy-cost study")
    _finish(fig, path)


@_styled
def tradeoff_figure(table: pd.DataFrame, path: PathArg, title: str | None = None) -> None:
    """The energy weight's trade-off per condition: (a) net energy against arrival time (the
    position-aware settling), each point labelled with its weight; (b) net energy and (c)
    arrival time against the weight."""
    fig, axes = plt.subplots(1, 3, figsize=(11.0, 3.4), layout="constrained")
    conds = list(dict.fromkeys(table["condition"]))
    for i, cond in enumerate(conds):
        g = table[table["condition"] == cond].sort_values("weight")
        st = _style(CONDITION_STYLE, cond, i)
        mfc = st.pop("mfc", st["color"])
        axes[0].plot(g["arrival_time_mean"], g["E_net_mean"], label=cond, mfc=mfc, **st)
        if cond == "VSVD":
            for _, r in g.iterrows():
                axes[0].annotate(
                    f"{r['weight']:g}",
                    (r["arrival_time_mean"], r["E_net_mean"]),
                    fontsize=6,
                    xytext=(3, 3),
                    textcoords="offset points",
                )
        w = g["weight"].to_numpy(dtype=float)
        shown = np.where(w > 0, w, np.nan)
        axes[1].plot(shown, g["E_net_mean"], label=cond, mfc=mfc, **st)
        axes[2].plot(shown, g["arrival_time_mean"], label=cond, mfc=mfc, **st)
    axes[0].set_xlabel("arrival time, mean over trials (s)")
    axes[0].set_ylabel("net energy E_in_pos − E_rege (J per trial)")
    for ax, label in ((axes[1], "net energy (J per trial)"), (axes[2], "arrival time (s)")):
        ax.set_xscale("log")
        ax.set_xlabel("energy weight (1/J; log, 0 not shown)")
        ax.set_ylabel(label)
    axes[0].legend(title="condition")
    _panel_letters(axes)
    if title:
        _title(fig, title)
    _finish(fig, path)
