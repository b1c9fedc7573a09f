"""Figures (matplotlib, Agg backend): the one style of every figure and the helpers they
share; the paper's figures are in `paper`, the studies' in `studies`.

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
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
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

#: What a column measures, as an axis says it (its unit follows).
QUANTITIES: dict[str, str] = {
    "E_net_mean": "net energy E_in_pos − E_rege",
    "E_in_pos_mean": "positive servo work",
    "E_in_mean": "signed servo work E_in",
    "E_rege_mean": "regenerated energy",
    "E_net_per_movement": "net energy E_in_pos − E_rege",
    "E_in_pos_per_movement": "positive servo work",
    "E_rege_per_movement": "regenerated energy",
    "arrival_time_mean": "arrival time, mean over trials",
    "settling_time_mean": "settling time, mean over trials",
    "overshoot_mean": "overshoot, mean over trials",
    "overshoot_arrived_mean": "overshoot of arrived movements",
    "final_error_mean": "final error, mean over trials",
    "arrived_share": "share of movements that arrived",
    "settled_share": "share of movements that settled",
}


def wrapped(label: str, width: int) -> str:
    """An axis label on lines of about `width` characters, its unit `(…)` kept whole on
    the last line (`positive servo work` / `(J per trial)`)."""
    import textwrap

    what, sep, unit = label.rpartition(" (")
    if not sep or len(label) <= width:
        return "\n".join(textwrap.wrap(label, width)) or label
    return "\n".join([*textwrap.wrap(what, width), "(" + unit])


def quantity_label(name: str, unit: str, energies_per: str = "trial") -> str:
    """An axis label: what `name` measures and its unit, an energy's with what it is per
    (`net energy E_in_pos − E_rege (J per trial)`); a dimensionless one without "(1)"."""
    what = QUANTITIES.get(name, name)
    if unit == "J":
        per = "movement" if name.endswith("_per_movement") else energies_per
        return f"{what} (J per {per})"
    return what if unit in ("1", "—", "") else f"{what} ({unit})"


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


def _title(fig: plt.Figure, title: str) -> None:
    """The figure's title, wrapped to its width (a one-column figure is narrow)."""
    import textwrap

    fig.suptitle("\n".join(textwrap.wrap(title, max(40, int(fig.get_figwidth() * 12)))), fontsize=10)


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
