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

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import comparisons as cmp
from .. import plots, schema
from .._core import ReachSetup
from ..executors import Dask, Local
from ..experiments import REGISTRY
from ..schema import Column
from ..schema.render import markdown_table, markdown_text
from ..store import Store, log, now
from . import files
from .engine import FAILED_STATUSES, Point, Study, StudyRun, build_points, design_title, redraw, setup_record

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
    #: Where the base came from and what it is (`files.provenance`), for the manifest.
    provenance: dict[str, Any] = field(default_factory=dict)


def load(
    source: str | Path | dict[str, Any] = "robustness",
    *,
    trials: int | None = None,
    targets: int | None = None,
    seed: int | None = None,
    base: Any = None,
) -> Robustness:
    """A study from a file (default: the packaged `experiments/robustness.toml`) or a
    file's content, with the flags' overrides (`base`: a name or a `ReachSetup` instead of
    the file's); every point built and validated."""
    study = files.read_study(
        files.RobustnessFile, source, "robustness study", trials=trials, targets=targets, seed=seed, base=base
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
    return Robustness(spec, study.content, base, study.conditions, points, study.provenance)


def point_seconds(base: ReachSetup, modes: list[str]) -> float:
    """Rough seconds of one point under one condition, averaged over `modes`."""
    shared = REACH.shared(base)
    return sum(REACH.task_seconds(base.replace({"execution.mode": m}), shared) for m in modes) / len(modes)


def study(r: Robustness) -> Study:
    return Study(
        "robustness", REACH, r.points, r.conditions, REACH.shared(r.base), LABELS, r.provenance.get("settings_key", "")
    )


def summarise(movements: pd.DataFrame, rows: pd.DataFrame) -> pd.DataFrame:
    """Per perturbation × mode × condition: the mean over trials of each metric (a trial
    averages final error, settling, arrival, their shares and overshoots over its movements
    and sums its energies), their standard deviation, the re-plan statistics; a row that
    failed keeps its error and no numbers."""
    per_trial = movements.groupby([*KEYS, "trial"], sort=False).agg(**{n: (c, how) for n, c, how in METRICS})
    per_trial["E_net"] = per_trial["E_in_pos"] - per_trial["E_rege"]
    g = per_trial.groupby(level=KEYS, sort=False)
    # A spread over one trial is 0; over none (no trial had an arrived movement) unknown.
    std = g.std(ddof=1).where(g.count() != 1, 0.0)
    # Shares keep Table I's names (every trial has as many movements: the mean over trials
    # of a trial's share is the share of all movements).
    shares = {"settled_share_mean": "settled_share", "arrived_share_mean": "arrived_share"}
    out = g.mean().add_suffix("_mean").rename(columns=shares).join(std.add_suffix("_std"))
    m = movements.groupby(KEYS, sort=False)
    out["trials"] = g.size()
    out["movements"] = m.size()
    for e in ("E_in", "E_in_pos", "E_rege", "E_net"):  # beside per trial: comparable across --targets
        out[f"{e}_per_movement"] = g[e].sum() / out["movements"]
    out["replans_mean"] = m["replans"].mean()
    out["replan_time_max"] = m["replan_time_max"].max()
    out["replan_failures"] = m["replan_failures"].sum()
    out["unconverged"] = m["status"].apply(lambda s: int((~s.isin(("converged", "nothing_to_optimise"))).sum()))
    out = out.reset_index()
    keys = rows[KEYS].assign(error=rows["error"])
    out = keys.merge(out, on=KEYS, how="left")
    for c in ("trials", "movements", "replan_failures", "unconverged"):
        out[c] = out[c].fillna(0).astype("int64")
    for col in SUMMARY.columns:  # every task failed: no movement gave the columns their type
        if col.dtype == "float":
            out[col.name] = pd.to_numeric(out[col.name], errors="coerce").astype("float64")
    return SUMMARY.describe(out[SUMMARY.names])


def _no_movements() -> pd.DataFrame:
    """The movements table with no row (every task failed), typed as its schema says."""
    return MOVEMENTS.empty()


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

    @cached_property
    def trials(self) -> pd.DataFrame:
        """Per perturbation × mode × condition × trial: the metrics comparisons pair."""
        return trial_table(self.movements)

    @cached_property
    def found(self) -> list[tuple[str, cmp.Comparison]]:
        """Every paired comparison behind the findings, with its context (computed once)."""
        return comparisons(self.summary, self.trials, self.failures())

    def comparisons(self) -> pd.DataFrame:
        """Every paired comparison behind the findings (robustness_comparisons.csv)."""
        return cmp.frame(self.found)

    def findings(self) -> list[str]:
        """The arms (each perturbation's fields) and the findings, as robustness.md's lines."""
        return [*arms_lines(self.study), *findings_text(self.summary, self.trials, self.failures(), self.found)]

    def failures(self) -> pd.Series:
        """Why each summary row is no result (None where it is one)."""
        return failures(self.summary, self.movements)

    def plot(self, path: Any) -> None:
        """robustness.png: the study's metrics per mode and plant, and the paired
        difference VSVD − VSFD in arrival time with its interval (variable against fixed
        damping, the comparison the study is about)."""
        title = design_title("Robustness study", self.study.base, self.study.provenance)
        plots.robustness_figure(self.summary, path, title=title, differences=arrival_differences(self.trials))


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
        done = redraw(
            store, "robustness", meta, ["robustness"], ["robustness.md", "robustness_comparisons.csv"], formats
        )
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
        setup=setup_record(r),
        seed=r.base["targets.seed"],
        run=ran if isinstance(ran, dict) else {},
        started=started,
    ) as tx:
        tx.table(result.summary, "robustness.parquet", context=ctx)
        tx.table(result.movements, "robustness_movements.parquet", context=ctx)
        tx.figure("robustness", formats, result.plot)
        tx.table(result.comparisons(), "robustness_comparisons.csv")
        tx.text("# Robustness\n\n" + "\n".join(result.findings()) + "\n", "robustness.md")
        tx.forget = s.cache_names(store)  # the tasks' entries go with the commit
        tx.details = {
            "points": [
                {"point": p.index, **p.labels, "changes": r.spec.perturbations[p.labels["perturbation"]]}
                for p in r.points
            ],
            "resumed_tasks": counts[0],
            "errors": counts[1],
            "arms": {"perturbations": r.spec.perturbations, "modes": list(r.spec.modes)},
        }


# ---------------------------------------------------------------------- findings

#: The paper's orderings: (name, metric, claim, the pairs (a, b) of conditions that must all
#: show it). `motion` is the settling measure of the (perturbation, mode): `motion_column`.
ORDERINGS: tuple[tuple[str, str, cmp.Claim, tuple[tuple[str, str], ...]], ...] = (
    ("VSVD settles fastest", "motion", "lower", tuple(("VSVD", c) for c in ("FSFD", "FSVD", "VSFD"))),
    ("VSVD consumes the least (signed E_in)", "E_in", "lower", tuple(("VSVD", c) for c in ("FSFD", "FSVD", "VSFD"))),
    ("FSFD harvests the most", "E_rege", "higher", tuple(("FSFD", c) for c in ("FSVD", "VSFD", "VSVD"))),
    (
        "variable stiffness settles faster than fixed",
        "motion",
        "lower",
        tuple((v, f) for v in ("VSFD", "VSVD") for f in ("FSFD", "FSVD")),
    ),
    ("VSVD ends closest to its targets", "final_error", "lower", tuple(("VSVD", c) for c in ("FSFD", "FSVD", "VSFD"))),
)
#: The comparison a reader asks about first: does variable damping pay, on top of variable stiffness?
FOCUS = ("VSVD", "VSFD")


def trial_table(movements: pd.DataFrame) -> pd.DataFrame:
    """Per perturbation × mode × condition × trial: the trial's metrics (as `reach_C_trials.csv`
    aggregates them), what comparisons pair."""
    per_trial = movements.groupby([*KEYS, "trial"], sort=False).agg(
        **{n: (c, how) for n, c, how in METRICS}, F_s_sq=("F_s_sq", "sum"), tau_s_sq=("tau_s_sq", "sum")
    )
    return per_trial.reset_index()


def arrival_differences(trials: pd.DataFrame, a: str = "VSVD", b: str = "VSFD") -> pd.DataFrame:
    """Per perturbation × mode: the paired comparison of `a` and `b` in arrival time (the
    statistics layer, `comparisons.between`), for the figure's difference row: `diff`,
    `lo`, `hi` (s) and the `verdict` of "a arrives first"."""
    rows = []
    for (pert, mode), g in trials.groupby(["perturbation", "mode"], sort=False):
        arms = {c: t for c, t in g.groupby("condition", sort=False)}
        if a in arms and b in arms:
            c = cmp.between(arms[a], arms[b], "arrival_time", a_name=a, b_name=b, claim="lower", unit="s")
            rows.append(
                {
                    "perturbation": pert,
                    "mode": mode,
                    "diff": c.difference,
                    "lo": c.low,
                    "hi": c.high,
                    "verdict": c.verdict,
                }
            )
    return pd.DataFrame(rows, columns=["perturbation", "mode", "diff", "lo", "hi", "verdict"])


def arms_lines(r: Robustness) -> list[str]:
    """What each arm is: a perturbation changes the executed plant only (studies/arms.py);
    the planner plans on the study's base in every arm, under each execution mode."""
    out = [f"The arms: {', '.join(r.spec.modes)} execution of plans made on the study's base, on these plants:", ""]
    for name, fields in r.spec.perturbations.items():
        shown = ", ".join(f"{k} = {v}" for k, v in fields.items()) or "the planning model itself"
        out.append(f"- **{markdown_text(name)}**: {markdown_text(shown)}")
    return [*out, ""]


def failures(summary: pd.DataFrame, movements: pd.DataFrame) -> pd.Series:
    """Why each summary row is no result (None where it is one): its task failed, a first
    plan or a re-plan gave up (`engine.FAILED_STATUSES`), or a number is not finite."""
    gave_up = movements[movements["status"].isin(FAILED_STATUSES)].groupby(KEYS, sort=False)["status"]
    counts = {k: dict(g.value_counts()) for k, g in gave_up} if len(gave_up.size()) else {}
    reasons: list[str | None] = []
    for _, r in summary.iterrows():
        key = (r["perturbation"], r["mode"], r["condition"])
        if isinstance(r["error"], str):
            reasons.append("the task failed")
        elif key in counts:
            reasons.append("plans ended " + ", ".join(f"{n} × {k.replace('_', ' ')}" for k, n in counts[key].items()))
        elif not all(math.isfinite(float(r[c])) for c in ("final_error_mean", "E_in_pos_mean", "E_rege_mean")):
            reasons.append("non-finite numbers")
        else:
            reasons.append(None)
    return pd.Series(reasons, index=summary.index, dtype=object)


def motion_column(s: pd.DataFrame) -> str:
    """The settling measure of one (perturbation, mode): the paper's settling time while
    every movement of every condition arrives, else the arrival time (MODEL.md §7.4: a link
    that stops short of its target "settles" too, and must not count as fast)."""
    return "arrival_time_mean" if (s["arrived_share"] < 1.0).any() else "settling_time_mean"


def _unit(metric: str) -> str:
    return schema.table("reach_C_trials.csv").column(metric).unit


def _complete(summary: pd.DataFrame, failed: pd.Series | None) -> list[tuple[str, str, pd.DataFrame]]:
    """The (perturbation, mode) groups whose four conditions are all results."""
    ok = summary if failed is None else summary[failed.isna()]
    out = []
    for (pert, mode), s in summary.groupby(["perturbation", "mode"], sort=False):
        good = ok[(ok["perturbation"] == pert) & (ok["mode"] == mode)]
        if set(good["condition"]) == set(schema.CONDITIONS) and len(good) == len(s):
            out.append((str(pert), str(mode), s.set_index("condition")))
    return out


def comparisons(
    summary: pd.DataFrame, trials: pd.DataFrame, failed: pd.Series | None = None
) -> list[tuple[str, cmp.Comparison]]:
    """Every paired comparison behind the findings, with its context (`perturbation/mode`);
    only (perturbation, mode) pairs whose four conditions are all results."""
    out = []
    for pert, mode, s in _complete(summary, failed):
        motion = motion_column(s).removesuffix("_mean")
        t = trials[(trials["perturbation"] == pert) & (trials["mode"] == mode)]
        by = {c: g for c, g in t.groupby("condition", sort=False)}
        ctx = f"{pert}/{mode}"
        done = set()
        for _name, metric, claim, pairs in ORDERINGS:
            m = motion if metric == "motion" else metric
            for a, b in pairs:
                if (m, a, b) not in done:
                    done.add((m, a, b))
                    out.append((ctx, cmp.between(by[a], by[b], m, a_name=a, b_name=b, claim=claim, unit=_unit(m))))
        for m in ("arrival_time", "E_net"):
            if (m, *FOCUS) not in done:
                a, b = FOCUS
                unit = "J" if m == "E_net" else _unit(m)
                out.append((ctx, cmp.between(by[a], by[b], m, a_name=a, b_name=b, unit=unit)))
    return out


def orderings(
    summary: pd.DataFrame,
    trials: pd.DataFrame,
    failed: pd.Series | None = None,
    found: list[tuple[str, cmp.Comparison]] | None = None,
) -> pd.DataFrame:
    """The verdict (holds, tie, fails) of each of the paper's orderings under each
    perturbation and mode (needs all four conditions, each a result): every pair of the
    ordering paired per trial; `settling by` names the measure used."""
    found = comparisons(summary, trials, failed) if found is None else found
    index = {(ctx, c.metric, c.a, c.b): c for ctx, c in found}
    rows = []
    for pert, mode, s in _complete(summary, failed):
        motion = motion_column(s).removesuffix("_mean")
        ctx = f"{pert}/{mode}"
        row: dict[str, Any] = {
            "perturbation": pert,
            "mode": mode,
            "settling by": "arrival" if motion == "arrival_time" else "settling time",
        }
        for name, metric, _, pairs in ORDERINGS:
            m = motion if metric == "motion" else metric
            row[name] = cmp.combined(index[(ctx, m, a, b)].verdict for a, b in pairs)
        rows.append(row)
    return pd.DataFrame(rows)


def _method_words() -> str:
    return (
        f"a seeded BCa bootstrap over trials from {cmp.BOOTSTRAP_MIN_TRIALS} trials on, a t interval below; "
        f"margin {100 * cmp.MARGIN_RELATIVE:g} % of the reference or 1 ms, 1 mJ"
    )


def _focus_lines(found: list[tuple[str, cmp.Comparison]]) -> list[str]:
    """Whether variable damping pays on top of variable stiffness: VSVD − VSFD per plant and mode."""
    a, b = FOCUS
    rows = []
    for ctx, c in found:
        if (c.a, c.b) == FOCUS and c.metric in ("arrival_time", "E_net"):
            rows.append((ctx, c))
    if not rows:
        return []
    out = [
        f"Does variable damping pay on top of variable stiffness? {a} − {b}, paired per trial "
        "(arrival time in ms; net energy E_in_pos − E_rege in J per trial):",
        "",
        "| plant/mode | arrival (ms) | verdict | net energy (J) | verdict |",
        "|---|---|---|---|---|",
    ]
    by_ctx: dict[str, dict[str, cmp.Comparison]] = {}
    for ctx, c in rows:
        by_ctx.setdefault(ctx, {})[c.metric] = c
    for ctx, cs in by_ctx.items():
        t, e = cs.get("arrival_time"), cs.get("E_net")
        cells = [
            (t.difference_text("", 1e3, percent=False), t.verdict) if t else ("—", "—"),
            (e.difference_text("", 1.0), e.verdict) if e else ("—", "—"),
        ]
        out.append(f"| {markdown_text(ctx)} | {cells[0][0]} | {cells[0][1]} | {cells[1][0]} | {cells[1][1]} |")
    verdicts = [c.verdict for ctx, c in rows if c.metric == "arrival_time"]
    out += ["", f"- {a} arrives before {b} (lower arrival time): {cmp.counted(verdicts)} of {len(verdicts)} pairs."]
    return out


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


def findings_text(
    summary: pd.DataFrame,
    trials: pd.DataFrame,
    failed: pd.Series | None = None,
    found: list[tuple[str, cmp.Comparison]] | None = None,
) -> list[str]:
    """The study's findings, from the numbers (robustness.md and the report's section):
    each ordering's verdict per (perturbation, mode), counted with ties apart, and the
    paired VSVD − VSFD differences with their intervals. Rows that are no result
    (`failed`) are left out, and counted."""
    if found is None:  # (computed once: every paired comparison is a bootstrap)
        found = comparisons(summary, trials, failed)
    o = orderings(summary, trials, failed, found)
    lines = []
    if failed is not None and failed.notna().any():
        bad = summary[failed.notna()]
        first = bad["error"].iloc[0] if isinstance(bad["error"].iloc[0], str) else failed.dropna().iloc[0]
        lines += [
            f"**{len(bad)} of {len(summary)} rows are no result** (left out of every ordering below); "
            f"e.g. {markdown_text(str(bad['perturbation'].iloc[0]))}/{bad['mode'].iloc[0]}/{bad['condition'].iloc[0]}: "
            f"{markdown_text(str(first))}",
            "",
        ]
    if not len(o):
        lines.append(
            f"No ordering of the paper's is checked: each needs all four conditions ({', '.join(schema.CONDITIONS)}) "
            "of a (perturbation, mode) pair without a failed row. The numbers are in robustness.parquet."
        )
    else:
        names = [n for n, *_ in ORDERINGS]
        table = o.copy()
        for n in names:
            table[n] = table[n].map({"holds": "holds", "tie": "tie", "fails": "**fails**"})
        lines += [
            "Each ordering is the paired per-trial difference of every pair it names (the same targets), with its "
            f"95 % interval (regendamp.comparisons: {_method_words()}); it **holds** when every pair's interval "
            "lies on its side of zero beyond the practical margin, **fails** when one lies on the other side, and is a "
            "**tie** otherwise (robustness_comparisons.csv has every pair).",
            "",
            markdown_table(table, escape=["perturbation"]),
            "",
        ]
        for n in names:
            verdicts = list(o[n])
            failing = o.loc[o[n] == "fails", ["perturbation", "mode"]].itertuples(index=False)
            bad = ", ".join(f"{markdown_text(p)}/{m}" for p, m in failing)
            tail = f"; fails under {bad}" if bad else ""
            lines.append(f"- *{n}*: of {len(o)} (perturbation, mode) pairs, {cmp.counted(verdicts)}{tail}.")
        lines += ["", *_focus_lines(found)]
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
            "What the closed loop costs: the positive servo work of each closed-loop mode against open loop, "
            "paired per trial (relative difference, its 95 % interval and whether the closed loop spends more), "
            "and the final error in rad:",
            "",
        ]
        show = c.copy()
        paired = _closed_loop_pairs(summary, trials, failed)
        for mode in ("gains", "mpc"):
            col = f"E_in_pos_{mode}_vs_open"
            if col in show:
                show[col] = [
                    _relative_cell(paired.get((p, cond, mode)))
                    for p, cond in zip(show["perturbation"], show["condition"], strict=True)
                ]
        for col in [k for k in show.columns if k.startswith("final_error")]:
            show[col] = show[col].map(lambda v: "—" if not np.isfinite(v) else f"{v:.2e}")
        lines += [markdown_table(show, escape=["perturbation"])]
    return lines


def _closed_loop_pairs(
    summary: pd.DataFrame, trials: pd.DataFrame, failed: pd.Series | None
) -> dict[tuple[str, str, str], cmp.Comparison]:
    """E_in_pos of each closed-loop mode against open loop, per plant and condition, paired
    per trial (claim: the closed loop spends more), where both rows are results."""
    ok = summary if failed is None else summary[failed.isna()]
    have = {(r.perturbation, r.condition, r.mode) for r in ok[["perturbation", "condition", "mode"]].itertuples()}
    out = {}
    for (pert, cond, mode), t in trials.groupby(["perturbation", "condition", "mode"], sort=False):
        if mode == "open" or (pert, cond, mode) not in have or (pert, cond, "open") not in have:
            continue
        base = trials[(trials["perturbation"] == pert) & (trials["condition"] == cond) & (trials["mode"] == "open")]
        out[(pert, cond, mode)] = cmp.between(
            t, base, "E_in_pos", a_name=f"{cond} {mode}", b_name=f"{cond} open", claim="higher", unit="J"
        )
    return out


def _relative_cell(c: cmp.Comparison | None) -> str:
    if c is None or not np.isfinite(c.relative):
        return "—"
    lo, hi = c.relative_interval
    return f"{100 * c.relative:+.1f} % [{100 * lo:+.1f}, {100 * hi:+.1f}] {c.verdict}"
