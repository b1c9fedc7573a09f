"""Table I and the scores of the reaching experiment (paper §V-D), from the result tables.

Two energy accountings are kept side by side (docs/MODEL.md §5): the paper's signed servo
work `E_in` (which credits a servo with negative work it cannot give back) and the
positive work `E_in_pos`, with the net energy `E_net = E_in_pos − E_rege`. Settling times
are censored at the movement's duration: Table I gives the share that settled, the
median and the settled-only mean beside the capped mean.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

#: Table I's metrics: per trial, mean ± std over trials.
METRICS = ("settling_time", "overshoot", "E_in", "E_in_pos", "E_rege", "E_net")
#: The position-aware ones (a trial without a movement that arrived has no overshoot_arrived).
POSITION_METRICS = ("arrival_time", "overshoot_arrived", "final_error")
#: Statuses of plans to trust.
SUCCESS = ("converged", "nothing_to_optimise")
#: Radar/score axes: (metric, score name, higher is better).
SIGNED_AXES = (
    ("settling_time", "settling", False),
    ("overshoot", "overshoot", False),
    ("E_in", "consumption", False),
    ("E_rege", "regeneration", True),
)
POSITIVE_AXES = (
    ("settling_time", "settling", False),
    ("overshoot", "overshoot", False),
    ("E_in_pos", "consumption_pos", False),
    ("E_rege", "regeneration", True),
    ("E_net", "net_energy", False),
)
#: How the report and the radar label each score.
LABELS = {
    "settling": "settling γt",
    "overshoot": "overshoot γo",
    "consumption": "consumption γc (signed E_in)",
    "consumption_pos": "positive work E_in_pos",
    "regeneration": "regeneration γr",
    "net_energy": "net energy E_in_pos − E_rege",
}


def table1(trials: dict[str, pd.DataFrame], movements: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """Per condition (index): trial means and standard deviations of every metric (SI:
    s, rad²·s, J), and, over movements, the settled share, the median settling time and
    the mean settling time of the movements that settled."""
    rows = []
    for cond, t in trials.items():
        t = t.assign(E_net=t["E_in_pos"] - t["E_rege"])
        m = movements[cond]
        settled = m["settling_time"][m["settled"].astype(bool)]
        row: dict[str, Any] = {"condition": cond, "trials": len(t), "movements": len(m)}
        for col in METRICS:
            row[f"{col}_mean"] = t[col].mean()
            row[f"{col}_std"] = t[col].std(ddof=1) if len(t) > 1 else 0.0
        row["settled_share"] = float(m["settled"].mean())
        row["settling_time_median"] = float(m["settling_time"].median())
        row["settling_time_settled_mean"] = float(settled.mean()) if len(settled) else float("nan")
        # Position-aware (MODEL.md §5.4): arrival in a band around the target, the final
        # error, and overshoot only of the movements that arrived (trials without one skip).
        row["arrived_share"] = float(m["arrived"].mean())
        for col in POSITION_METRICS:
            v = t[col].dropna()
            row[f"{col}_mean"] = float(v.mean()) if len(v) else float("nan")
            row[f"{col}_std"] = float(v.std(ddof=1)) if len(v) > 1 else (0.0 if len(v) else float("nan"))
        for e in ("E_in", "E_in_pos", "E_rege", "E_net"):  # beside per trial: comparable across --targets
            row[f"{e}_per_movement"] = float(t[e].sum()) / len(m) if len(m) else float("nan")
        row["unconverged"] = int((~m["status"].isin(SUCCESS)).sum())
        rows.append(row)
    from .schema import table

    return table("table1.csv").describe(pd.DataFrame(rows).set_index("condition"))


def table1_file(t1: pd.DataFrame) -> pd.DataFrame:
    """Table I as written to table1.csv (units in the column dictionary, not the names)."""
    from .schema import TABLE1_METRICS

    return t1[[c.name for c in TABLE1_METRICS]].reset_index()


def position_aware(t1: pd.DataFrame) -> bool:
    """Whether some condition misses its targets (arrived share below 1): then settling
    and overshoot are compared by arrival and by the overshoot of the movements that
    arrived (MODEL.md §7.4), since a link that stops short also "settles"."""
    return bool((t1["arrived_share"] < 1.0).any())


def motion_axes(t1: pd.DataFrame, axes: tuple[tuple[str, str, bool], ...]) -> tuple[tuple[str, str, bool], ...]:
    """`axes` with settling and overshoot position-aware when `position_aware(t1)`."""
    if not position_aware(t1):
        return axes
    swap = {"settling_time": "arrival_time", "overshoot": "overshoot_arrived"}
    return tuple((swap.get(col, col), name, higher) for col, name, higher in axes)


def scores(t1: pd.DataFrame, axes: tuple[tuple[str, str, bool], ...]) -> pd.DataFrame:
    """Per axis, min–max across the conditions: best = 1, worst = 0 (docs/MODEL.md §5);
    the columns are the axes' score names, in order. A condition without a value on an
    axis (an overshoot of arrived movements where none arrived) scores 0 there."""
    out = {}
    for col, name, higher in axes:
        v = t1[f"{col}_mean"]
        span = v.max() - v.min()
        if span > 0:
            s = (v - v.min()) / span
            out[name] = (s if higher else 1.0 - s).fillna(0.0)
        else:  # no spread: every condition with a value is best
            out[name] = (v * 0 + 1.0).fillna(0.0)
    return pd.DataFrame(out)


def scores_file(t1: pd.DataFrame) -> pd.DataFrame:
    """scores.csv: both accountings' normalised scores and their combined means."""
    signed, positive = scores(t1, motion_axes(t1, SIGNED_AXES)), scores(t1, motion_axes(t1, POSITIVE_AXES))
    out = signed.assign(combined=signed.mean(axis=1))
    out["consumption_pos"] = positive["consumption_pos"]
    out["net_energy"] = positive["net_energy"]
    out["combined_pos"] = positive.mean(axis=1)
    return out.reset_index(names="condition")


def relative_gain(t1: pd.DataFrame, axes: tuple[tuple[str, str, bool], ...], best: str = "VSVD") -> pd.DataFrame:
    """Scale-free comparison: for each metric, `best`'s relative gain over each other
    condition (lower-is-better: (m_X − m_best)/|m_X|; higher-is-better: (m_best − m_X)/|m_X|),
    and their mean over the metrics where it is defined (NaN where not: `gain_gap` says why)."""
    rows = []
    for cond in t1.index:
        if cond == best:
            continue
        gains = {}
        for col, name, higher in axes:
            a, b = t1.loc[best, f"{col}_mean"], t1.loc[cond, f"{col}_mean"]
            gains[name] = ((a - b) if higher else (b - a)) / abs(b) if b != 0 else float("nan")
        gains["mean"] = float(np.nanmean(list(gains.values())))
        rows.append({"vs": cond, **gains})
    return pd.DataFrame(rows)


def gain_gap(t1: pd.DataFrame, col: str, cond: str, best: str = "VSVD") -> str | None:
    """Why `relative_gain` has no number for `best` over `cond` on `col` (None: it has
    one), in words for the report."""
    a, b = t1.loc[best, f"{col}_mean"], t1.loc[cond, f"{col}_mean"]
    for c, v in ((best, a), (cond, b)):
        if not math.isfinite(v):
            return f"{c}: none arrived" if col == "overshoot_arrived" else f"{c}: not computed"
    return f"{cond}'s is 0" if b == 0 else None


def pareto_front(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Mask of the points no other point beats in both `x` and `y` (both minimised)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    mask = np.zeros(len(x), dtype=bool)
    order = np.lexsort((y, x))
    best = math.inf
    for i in order:  # sorted by x: a point is on the front if it lowers the best y so far
        if ok[i] and y[i] < best:
            mask[i], best = True, y[i]
    return mask
