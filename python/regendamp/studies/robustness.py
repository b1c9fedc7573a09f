"""Closed loop under model error and disturbances (docs/MODEL.md §7.3): every condition
under open loop, iLQR-gain tracking and MPC, on plants that differ from the planning model.

A robustness study (`experiments/robustness.toml`) names the conditions, the execution
modes and the perturbations — each a set of dotted set-up fields, e.g.
`"execution.plant_scale.inertia" = 1.25` — and the targets. Every (perturbation, mode) is
one point of the study engine, validated before anything runs; all of them replay the
same targets, so the rows differ only by how the plans meet the plant. Writes one unit,
`robustness`: the summary, every movement, the figure and the findings.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import plots, schema
from .._core import ReachSetup
from ..executors import Dask, Local
from ..experiments import REGISTRY
from ..schema import Column
from ..schema.render import markdown_table, markdown_text
from ..store import Store, log, now
from . import files
from .engine import Point, Study, StudyRun, build_points, redraw

REACH = REGISTRY["reach"]
#: The summary's metrics: (column, movement column, how a trial aggregates it).
METRICS = (
    ("final_error", "final_error", "mean"),
    ("settling_time", "settling_time", "mean"),
    ("settled_share", "settled", "mean"),
    ("overshoot", "overshoot", "mean"),
    ("arrival_time", "arrival_time", "mean"),
    ("arrived_share", "arrived", "mean"),
    ("overshoot_arrived", "overshoot_arrived", "mean"),  # NaN (never arrived) skipped
    ("E_in", "E_in", "sum"),
    ("E_in_pos", "E_in_pos", "sum"),
    ("E_rege", "E_rege", "sum"),
)
KEYS = ["perturbation", "mode", "condition"]
SUMMARY = schema.table("robustness.parquet")
MOVEMENTS = schema.table("robustness_movements.parquet")
LABELS = (Column("perturbation", "str", "—", "the perturbation"), Column("mode", "str", "—", "the execution mode"))


@dataclass(frozen=True)
class Robustness:
    """A robustness study, resolved: its base set-up (with the targets' sizes), the
    conditions, modes, perturbations and every (perturbation, mode) point."""

    spec: files.RobustnessFile
    content: dict[str, Any]
    base: ReachSetup
    conditions: tuple[str, ...]
    points: list[Point]


def load(
    source: str | Path | dict[str, Any] = "robustness",
    *,
    trials: int | None = None,
    targets: int | None = None,
    seed: int | None = None,
) -> Robustness:
    """A study from a file (default: the packaged `experiments/robustness.toml`) or a
    file's content, with the flags' overrides; every point built and validated."""
    study = files.read_study(
        files.RobustnessFile, source, "robustness study", trials=trials, targets=targets, seed=seed
    )
    spec, base = study.spec, study.base
    files.check_size(
        study.origin,
        f"{len(spec.perturbations):,} perturbations × {len(spec.modes)} modes",
        len(spec.perturbations) * len(spec.modes),
        len(study.conditions),
        lambda: point_seconds(base, spec.modes),
        "study fewer perturbations",
    )
    changes, labels = [], []
    for name, fields in spec.perturbations.items():
        for mode in spec.modes:
            changes.append({**fields, "execution.mode": mode})
            labels.append({"perturbation": name, "mode": mode})
    points = build_points(base, changes, labels, "robustness study")
    return Robustness(spec, study.content, base, study.conditions, points)


def point_seconds(base: ReachSetup, modes: list[str]) -> float:
    """Rough seconds of one point under one condition, averaged over `modes`."""
    shared = REACH.shared(base)
    return sum(REACH.task_seconds(base.replace({"execution.mode": m}), shared) for m in modes) / len(modes)


def study(r: Robustness) -> Study:
    return Study("robustness", REACH, r.points, r.conditions, REACH.shared(r.base), LABELS)


def summarise(movements: pd.DataFrame, rows: pd.DataFrame) -> pd.DataFrame:
    """Per perturbation × mode × condition: the mean over trials of each metric (a trial
    averages final error, settling, arrival, their shares and overshoots over its movements
    and sums its energies), their standard deviation, the re-plan statistics; a row that
    failed keeps its error and no numbers."""
    per_trial = movements.groupby([*KEYS, "trial"], sort=False).agg(**{n: (c, how) for n, c, how in METRICS})
    g = per_trial.groupby(level=KEYS, sort=False)
    # A spread over one trial is 0; over none (no trial had an arrived movement) unknown.
    std = g.std(ddof=1).where(g.count() != 1, 0.0)
    out = g.mean().add_suffix("_mean").join(std.add_suffix("_std"))
    m = movements.groupby(KEYS, sort=False)
    out["trials"] = g.size()
    out["replans_mean"] = m["replans"].mean()
    out["replan_time_max"] = m["replan_time_max"].max()
    out["replan_failures"] = m["replan_failures"].sum()
    out["unconverged_plans"] = m["status"].apply(lambda s: int((~s.isin(("converged", "nothing_to_optimise"))).sum()))
    out = out.reset_index()
    keys = rows[KEYS].assign(error=rows["error"])
    out = keys.merge(out, on=KEYS, how="left")
    for c in ("trials", "replan_failures", "unconverged_plans"):
        out[c] = out[c].fillna(0).astype("int64")
    for col in SUMMARY.columns:  # every task failed: no movement gave the columns their type
        if col.dtype == "float":
            out[col.name] = pd.to_numeric(out[col.name], errors="coerce").astype("float64")
    return out[SUMMARY.names]


def _no_movements() -> pd.DataFrame:
    """The movements table with no row (every task failed), typed as its schema says."""
    types = {"float": "float64", "int": "int64", "bool": "bool", "str": object}
    return pd.DataFrame({c.name: pd.Series(dtype=types[c.dtype]) for c in MOVEMENTS.columns})


@dataclass
class RobustnessResult:
    """`summary`: one row per perturbation × mode × condition; `movements`: every movement,
    with the three key columns first."""

    study: Robustness
    summary: pd.DataFrame
    movements: pd.DataFrame
    run: StudyRun | None = None

    def to_frame(self) -> pd.DataFrame:
        return self.summary

    def plot(self, path: Any) -> None:
        plots.robustness_figure(self.summary, path)


def run(
    r: Robustness,
    store: Store | None,
    executor: Local | Dask,
    *,
    progress: Any = None,
    formats: tuple[str, ...] = ("png",),
) -> RobustnessResult:
    """Run the study (resuming from the store's cache) and, with a store, write its unit;
    a finished study of the same key is read back, not rerun."""
    s = study(r)
    ctx = {"duration": r.base["task.steps"] * r.base["task.dt"]}
    tables = ["robustness.parquet", "robustness_movements.parquet"]
    meta = store.holds("robustness", s.key, tables) if store is not None else None
    if store is not None and meta is not None:
        summary = store.read_table("robustness", "robustness.parquet", rows=len(s.tasks), context=ctx)
        moves = store.read_table("robustness", "robustness_movements.parquet", context=ctx)
        result = RobustnessResult(r, summary, moves)
        done = redraw(store, "robustness", meta, ["robustness"], ["robustness.md"], formats)
        if done.redraw is not None:  # the figure or the findings deleted, or another format asked for
            log.info("robustness: redrawing its figure and findings from its tables (nothing is recomputed)")
            counts = (done.detail("resumed_tasks"), done.detail("errors"))
            _write(store, r, s, result, meta.get("run"), done.started, counts, done.redraw)
        if progress is not None:
            progress(f"robustness ({len(s.tasks)} tasks)", len(s.tasks), len(s.tasks))
        return result
    started = now()
    out = s.run(store, executor, progress)
    movements = out.movements if out.movements is not None and len(out.movements) else _no_movements()
    movements = movements[MOVEMENTS.names]
    result = RobustnessResult(r, summarise(movements, out.rows), movements, out)
    if store is not None:
        _write(store, r, s, result, out.ran, started, (out.resumed, out.failed), formats)
    return result


def _write(
    store: Store,
    r: Robustness,
    s: Study,
    result: RobustnessResult,
    ran: Any,
    started: Any,
    counts: tuple[Any, Any],
    formats: tuple[str, ...],
) -> None:
    """The unit `robustness`: both tables, the figure in `formats` and the findings;
    `counts`: the tasks resumed and failed."""
    ctx = {"duration": r.base["task.steps"] * r.base["task.dt"]}
    with store.transaction(
        "robustness",
        command="robustness",
        key=s.key,
        setup={"file": r.content, "effective": r.spec.model_dump(mode="json")},
        seed=r.base["targets.seed"],
        run=ran if isinstance(ran, dict) else {},
        started=started,
    ) as tx:
        tx.table(result.summary, "robustness.parquet", context=ctx)
        tx.table(result.movements, "robustness_movements.parquet", context=ctx)
        tx.figure("robustness", formats, result.plot)
        tx.text("# Robustness\n\n" + "\n".join(findings_text(result.summary)) + "\n", "robustness.md")
        tx.forget = s.cache_names(store)  # the tasks' entries go with the commit
        tx.details = {
            "points": [
                {"point": p.index, **p.labels, "changes": r.spec.perturbations[p.labels["perturbation"]]}
                for p in r.points
            ],
            "resumed_tasks": counts[0],
            "errors": counts[1],
        }


# ---------------------------------------------------------------------- findings

#: The paper's orderings, as tests on one (perturbation, mode)'s summary (index: condition)
#: and the column that measures settling there (`motion`).
ORDERINGS = (
    ("VSVD settles fastest", lambda s, motion: s[motion].idxmin() == "VSVD"),
    ("VSVD consumes the least (signed E_in)", lambda s, motion: s["E_in_mean"].idxmin() == "VSVD"),
    ("FSFD harvests the most", lambda s, motion: s["E_rege_mean"].idxmax() == "FSFD"),
    (
        "variable stiffness settles faster than fixed",
        lambda s, motion: max(s.loc[["VSFD", "VSVD"], motion]) < min(s.loc[["FSFD", "FSVD"], motion]),
    ),
    ("VSVD ends closest to its targets", lambda s, motion: s["final_error_mean"].idxmin() == "VSVD"),
)


def motion_column(s: pd.DataFrame) -> str:
    """The settling measure of one (perturbation, mode): the paper's settling time while
    every movement of every condition arrives, else the arrival time (MODEL.md §7.4: a link
    that stops short of its target "settles" too, and must not count as fast)."""
    return "arrival_time_mean" if (s["arrived_share_mean"] < 1.0).any() else "settling_time_mean"


def orderings(summary: pd.DataFrame) -> pd.DataFrame:
    """Which of the paper's orderings hold under each perturbation and mode (needs all
    four conditions, none failed); `settling by` names the measure used."""
    rows = []
    for (pert, mode), s in summary.groupby(["perturbation", "mode"], sort=False):
        s = s.set_index("condition")
        if set(s.index) != set(schema.CONDITIONS) or s["error"].notna().any():
            continue
        motion = motion_column(s)
        rows.append(
            {
                "perturbation": pert,
                "mode": mode,
                "settling by": "arrival" if motion == "arrival_time_mean" else "settling time",
                **{name: bool(test(s, motion)) for name, test in ORDERINGS},
            }
        )
    return pd.DataFrame(rows)


def closed_loop_cost(summary: pd.DataFrame) -> pd.DataFrame:
    """Per perturbation × condition: the positive servo work of gains and MPC relative to
    open loop, and their final errors."""
    s = summary.set_index(["perturbation", "condition", "mode"])
    rows = []
    for pert, cond in dict.fromkeys((p, c) for p, c, _ in s.index):
        if (pert, cond, "open") not in s.index:
            continue
        base = s.loc[(pert, cond, "open")]
        row: dict[str, Any] = {"perturbation": pert, "condition": cond, "final_error_open": base["final_error_mean"]}
        for mode in ("gains", "mpc"):
            if (pert, cond, mode) in s.index:
                r = s.loc[(pert, cond, mode)]
                row[f"E_in_pos_{mode}_vs_open"] = r["E_in_pos_mean"] / base["E_in_pos_mean"] - 1.0
                row[f"final_error_{mode}"] = r["final_error_mean"]
        rows.append(row)
    return pd.DataFrame(rows)


def findings_text(summary: pd.DataFrame) -> list[str]:
    """The study's findings, from the numbers (robustness.md and the report's section)."""
    o = orderings(summary)
    lines = []
    failed = summary[summary["error"].notna()]
    if len(failed):
        lines += [f"**{len(failed)} of {len(summary)} rows failed**; e.g. {markdown_text(failed['error'].iloc[0])}", ""]
    if not len(o):
        lines.append(
            f"No ordering of the paper's is checked: each needs all four conditions ({', '.join(schema.CONDITIONS)}) "
            "of a (perturbation, mode) pair without a failed row. The numbers are in robustness.parquet."
        )
    else:
        names = [n for n, _ in ORDERINGS]
        table = o.copy()
        for n in names:
            table[n] = table[n].map({True: "holds", False: "**fails**"})
        lines += [markdown_table(table, escape=["perturbation"]), ""]
        for n in names:
            held = o[o[n]]
            failing = o.loc[~o[n], ["perturbation", "mode"]].itertuples(index=False)
            bad = ", ".join(f"{markdown_text(p)}/{m}" for p, m in failing)
            tail = f"; fails under {bad}" if len(held) < len(o) else ""
            lines.append(f"- *{n}*: holds in {len(held)} of {len(o)} (perturbation, mode) pairs{tail}.")
        by_arrival = o[o["settling by"] == "arrival"]
        if len(by_arrival):
            arriving = by_arrival[["perturbation", "mode"]].itertuples(index=False)
            pairs = ", ".join(f"{markdown_text(p)}/{m}" for p, m in arriving)
            lines.append(
                f"- Settling is compared by arrival time in {len(by_arrival)} of {len(o)} pairs ({pairs}): there "
                "some condition's movements do not all end inside their arrival band, and a link that stops short "
                "of its target must not count as settling fast."
            )
    c = closed_loop_cost(summary)
    if len(c) and "E_in_pos_mpc_vs_open" in c:
        lines += [
            "",
            "What the closed loop costs (positive servo work relative to open loop, and final error in rad):",
            "",
        ]
        show = c.copy()
        for col in [k for k in show.columns if k.endswith("_vs_open")]:
            show[col] = show[col].map(lambda v: "—" if not np.isfinite(v) else f"{100 * v:+.1f} %")
        for col in [k for k in show.columns if k.startswith("final_error")]:
            show[col] = show[col].map(lambda v: "—" if not np.isfinite(v) else f"{v:.2e}")
        lines += [markdown_table(show, escape=["perturbation"])]
    return lines
