"""A design study's answer (docs/sweeps.md): the best point of each metric among the rows
that are results, every point and the reference design paired against it per trial on
the same targets, and the best arrival time and net energy rerun with the reference on
held-out targets (a grid's best of many noisy points is biased in its favour), told in
sweep.md."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import pandas as pd

from .. import comparisons as cmp
from ..executors import Dask, Local
from ..experiments import Experiment
from ..schema import Column, Table, compact
from ..schema.render import markdown_text
from ..store import Store
from . import arms
from .engine import Point, Study, StudyRun


class Sweep(Protocol):
    """What a design answer reads of a sweep (`studies.sweep.Sweep`, which imports this
    module to write its findings)."""

    @property
    def spec(self) -> Any: ...

    @property
    def experiment(self) -> Experiment: ...

    @property
    def base(self) -> Any: ...

    @property
    def conditions(self) -> tuple[str, ...]: ...

    @property
    def points(self) -> list[Point]: ...

    @property
    def provenance(self) -> dict[str, Any]: ...

    @property
    def fields(self) -> list[str]: ...

    def label_columns(self) -> list[Column]: ...

    def labels_as_text(self) -> list[dict[str, Any]]: ...

    def failures(self, rows: pd.DataFrame) -> pd.Series: ...


#: Held-out targets: the seed a sweep's chosen designs are re-evaluated on is its own plus this.
HOLDOUT_SEED_OFFSET = 1


@dataclass
class Holdout:
    """The chosen designs (the best arrival time and net energy, and the reference design)
    rerun on held-out targets: their per-trial table (sweep_holdout.parquet, numbered by
    held-out point, the reference first), the seed, and the sweep's point each one is."""

    trials: pd.DataFrame
    seed: int
    #: The sweep's point index of each held-out point (None: the reference design).
    points: list[int | None]
    #: Its labels per held-out point, for the manifest.
    labels: list[dict[str, Any]]
    #: The study that ran it (None when read back), whose cache entries go after the commit.
    study: Study | None = None
    #: Why a held-out row is no result, by (held-out point, condition): no verdict from it.
    failed: dict[tuple[int, str], str] = field(default_factory=dict)

    def failed_record(self) -> list[dict[str, Any]]:
        """`failed` for the manifest."""
        return [{"point": j, "condition": c, "why": why} for (j, c), why in self.failed.items()]


def read_holdout(store: Store, meta: dict[str, Any], spec: Any) -> Holdout | None:
    """The held-out re-evaluation of a finished sweep, from its table and manifest."""
    details = meta.get("details")
    held = details.get("holdout") if isinstance(details, dict) else None
    if not isinstance(held, dict):
        return None
    trials = store.read_table("sweep", "sweep_holdout.parquet", spec=Table("sweep_holdout.parquet", "", spec.columns))
    points = [p.get("point") for p in held.get("points", [])]
    failed = {(int(f["point"]), str(f["condition"])): str(f["why"]) for f in held.get("failed", [])}
    labels = [p.get("values", {}) for p in held.get("points", [])]
    return Holdout(trials, int(held.get("seed", 0)), points, labels, failed=failed)


def reference_labels(sweep: Sweep) -> dict[str, Any]:
    """The reference design: the base set-up's values of the swept fields."""
    return {f: sweep.base[f] for f in sweep.fields}


def reference_point(sweep: Sweep) -> int | None:
    """The sweep's point at the reference design, if the grid holds it."""
    ref = reference_labels(sweep)
    for p in sweep.points:
        if all(_same(p.labels[f], ref[f]) for f in sweep.fields):
            return p.index
    return None


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, int | float) and isinstance(b, int | float) and not isinstance(a, bool):
        return abs(float(a) - float(b)) <= 1e-9 * max(1.0, abs(float(b)))
    return bool(a == b)


def rerun_held_out(
    sweep: Sweep, result: StudyRun, store: Store | None, executor: Local | Dask, progress: Any
) -> Holdout | None:
    """Rerun the best point of each of the design question's metrics (the experiment's
    Pareto pair: arrival time and net energy) and the reference design on held-out targets
    (the sweep's seed + HOLDOUT_SEED_OFFSET): a grid's best of many noisy points is biased
    low, so a sentence calls a design better only from targets it was not chosen on."""
    chosen = best_points(sweep, result.rows)
    if len(chosen) and sweep.experiment.pareto is not None:  # the design question: time and energy
        chosen = chosen[chosen["metric"].isin(sweep.experiment.pareto)]
    picks = sorted({int(i) for i in chosen["point"]}) if len(chosen) else []
    if not picks:
        return None
    h, seed = holdout_study(sweep, picks)
    run = h.run(store, executor, progress)
    assert run.trials is not None  # (a reach study has trials)
    why = sweep.failures(run.rows)
    failed = {(int(r["point"]), str(r["condition"])): str(why[i]) for i, r in run.rows[why.notna()].iterrows()}
    return Holdout(run.trials, seed, [None, *picks], [p.labels for p in h.points], h, failed)


def holdout_study(sweep: Sweep, picks: list[int]) -> tuple[Study, int]:
    """The study that reruns the reference design (its point 0) and the sweep's points
    `picks` (1, 2, …) on held-out targets, and that seed."""
    seed = int(sweep.base["targets.seed"]) + HOLDOUT_SEED_OFFSET
    base = sweep.base.replace({"targets.seed": seed})
    points = [Point(0, dict(reference_labels(sweep)), base)]
    for j, i in enumerate(picks, start=1):
        p = sweep.points[i]
        points.append(Point(j, dict(sweep.labels_as_text()[i]), base.replace(p.labels) if p.labels else base))
    study = Study(
        "sweep-holdout",
        sweep.experiment,
        points,
        sweep.conditions,
        sweep.experiment.shared(base),
        sweep.label_columns(),
        sweep.provenance.get("settings_key", ""),
    )
    return study, seed


#: Metrics whose best value is the highest.
HIGHER = {"E_rege_mean", "settled_share", "arrived_share", "eta", "E_rege"}


def best_points(sweep: Sweep, table: pd.DataFrame) -> pd.DataFrame:
    """Per figure metric and condition: the point with the best mean (lowest, or highest
    for regeneration, the settled share and η) among the rows that are results."""
    rows = []
    ok = table[sweep.failures(table).isna()]
    for m in sweep.experiment.figure_metrics:
        for cond, g in ok.groupby("condition", sort=False):
            v = g[m].astype(float)
            if not v.notna().any():
                continue
            i = v.idxmax() if m in HIGHER else v.idxmin()
            rows.append(
                {
                    "metric": m,
                    "condition": cond,
                    "value": float(v[i]),
                    "point": int(g.loc[i, "point"]),
                    **{f: g.loc[i, f] for f in sweep.fields},
                }
            )
    return pd.DataFrame(rows)


def _trial_metric(metric: str) -> str:
    """The per-trial metric behind a row metric (`E_net_mean` → `E_net`)."""
    return metric.removesuffix("_mean")


def _unit(sweep: Sweep, metric: str) -> str:
    return next((c.unit for c in sweep.experiment.metrics if c.name == metric), "")


def _trials(trials: pd.DataFrame, point: int, condition: str) -> pd.DataFrame:
    return trials[(trials["point"] == point) & (trials["condition"] == condition)]


def _at(sweep: Sweep, labels: Any) -> str:
    return ", ".join(f"{f} = {_show(labels[f])}" for f in sweep.fields)


def design_comparisons(sweep: Sweep, result: StudyRun, holdout: Holdout | None) -> list[tuple[str, cmp.Comparison]]:
    """Per figure metric and condition: every result point against the best (on the
    sweep's targets; a tie is "indistinguishable from the best"), and the best against the
    reference design, on the sweep's targets (when the grid holds it) and on held-out ones;
    never against a row that is no result."""
    if result.trials is None:
        return []
    out = []
    ok = result.rows[sweep.failures(result.rows).isna()]
    ref = reference_point(sweep)
    results = {(int(r["point"]), str(r["condition"])) for _, r in ok.iterrows()}
    for _, b in best_points(sweep, result.rows).iterrows():
        m, cond, best = b["metric"], b["condition"], int(b["point"])
        tm, unit = _trial_metric(m), _unit(sweep, m)
        claim: cmp.Claim = "higher" if m in HIGHER else "lower"
        mine = _trials(result.trials, best, cond)
        label = f"best {m}"
        for _, r in ok[ok["condition"] == cond].iterrows():
            i = int(r["point"])
            if i == best:
                continue
            c = cmp.between(
                mine,
                _trials(result.trials, i, cond),
                tm,
                a_name=f"point {best}",
                b_name=f"point {i}",
                claim=claim,
                unit=unit,
            )
            out.append((f"{label}, {cond}: against every point", c))
        if ref is not None and ref != best and (ref, cond) in results:
            c = cmp.between(
                mine,
                _trials(result.trials, ref, cond),
                tm,
                a_name=f"point {best}",
                b_name="reference",
                claim=claim,
                unit=unit,
            )
            out.append((f"{label}, {cond}: against the reference", c))
        if holdout is not None and best in holdout.points:
            j = holdout.points.index(best)
            if {(0, cond), (j, cond)} & set(holdout.failed):
                continue  # (a held-out row that is no result gives no verdict)
            c = cmp.between(
                _trials(holdout.trials, j, cond),
                _trials(holdout.trials, 0, cond),
                tm,
                a_name=f"point {best}",
                b_name="reference",
                claim=claim,
                unit=unit,
            )
            out.append((f"{label}, {cond}: held out (seed {holdout.seed})", c))
    return out


def findings(sweep: Sweep, result: StudyRun, units: dict[str, str], holdout: Holdout | None = None) -> str:
    """sweep.md: what the sweep was and with which cost, its best points per metric (with
    the points indistinguishable from each and the re-evaluation against the reference
    design on held-out targets), and its rows that are no result."""
    exp = sweep.experiment
    cost = ""
    if exp.name == "reach":
        diff = arms.cost_differences(sweep.base, type(sweep.base).default())
        words = ", ".join(f"{k} = {_show(v)}" for k, v in diff.items()) or "the paper's proxies"
        name = f"cost variant `{markdown_text(sweep.spec.variant)}`" if sweep.spec.variant else "the base's cost"
        cost = f" Planned with {name}: {markdown_text(words)}."
    lines = [
        f"# Sweep: {exp.name} over {', '.join(sweep.fields)}",
        "",
        *([markdown_text(sweep.spec.description.strip()), ""] if sweep.spec.description else []),
        f"{len(sweep.points)} points ({sweep.spec.design.kind}) × {', '.join(sweep.conditions)}; "
        f"energies are per {exp.energies_per}.{cost}",
        "",
        "## Best point of each metric",
        "",
    ]
    found = design_comparisons(sweep, result, holdout)
    ref = reference_labels(sweep)
    if result.trials is None:
        lines += [
            "One run per point and no trials to pair: the best points below are exploratory (no interval).",
            "",
            "| metric | condition | best | at |",
            "|---|---|---|---|",
        ]
    else:
        lines += [
            f"Each best point against every other point and the reference design ({markdown_text(_at(sweep, ref))}), "
            "paired per trial on the same targets (regendamp.comparisons: 95 % interval, holds / tie / fails); "
            "*indistinguishable* are the points whose difference from the best is a tie. The best of many noisy "
            "points is biased in its favour, so the best arrival time and the best net energy (the design "
            f"question) are rerun with the reference on held-out targets (seed {holdout.seed if holdout else '—'}) "
            "before a sentence calls one better (sweep_comparisons.csv, sweep_holdout.parquet).",
            "",
            "| metric | condition | best | at | indistinguishable | against the reference | held out |",
            "|---|---|---|---|---|---|---|",
        ]
    for _, r in best_points(sweep, result.rows).iterrows():
        at = ", ".join(f"{markdown_text(f)} = {markdown_text(_show(r[f]))}" for f in sweep.fields)
        unit = units.get(r["metric"], "")
        value = compact(r["value"]) + ("" if unit in ("", "1") else f" {unit}")  # "1": dimensionless
        if result.trials is None:
            lines.append(f"| {r['metric']} | {r['condition']} | {value} | {at} |")
            continue
        label = f"best {r['metric']}, {r['condition']}"
        every = [c for ctx, c in found if ctx == f"{label}: against every point"]
        same = [c for c in every if c.verdict == "tie"]
        spread = ""
        if same:
            vals = [c.mean_b for c in same]
            spread = f" ({compact(min(vals))}–{compact(max(vals))})"
        against = next((c for ctx, c in found if ctx == f"{label}: against the reference"), None)
        held = next((c for ctx, c in found if ctx.startswith(f"{label}: held out")), None)
        against_cell = _verdict_cell(against, unit)
        if against is None and reference_row_failed(sweep, result, r["condition"]):
            against_cell = "the reference is no result"
        held_cell = _verdict_cell(held, unit)
        if held is None and held_out_failure(holdout, int(r["point"]), r["condition"]):
            held_cell = "no result"
        lines.append(
            f"| {r['metric']} | {r['condition']} | {value} | {at} | {len(same)} of {len(every)}{spread} | "
            f"{against_cell} | {held_cell} |"
        )
    if result.trials is not None:
        lines += ["", *_design_sentences(sweep, result, found, holdout)]
    bad = sweep.failures(result.rows)
    failed = result.rows[bad.notna()]
    lines += [
        "",
        f"## Rows that are no result: {len(failed)} of {len(result.rows)}",
        "",
        "A failed task, a plan that gave up (iteration limit, non-finite, regularisation limit) or a non-finite "
        "number: left out of every best point above.",
        "",
    ]
    for i, r in failed.head(20).iterrows():
        why = r["error"] if isinstance(r["error"], str) else f"point {int(r['point'])}, {r['condition']}: {bad[i]}"
        lines.append(f"- {markdown_text(str(why))}")
    if len(failed) > 20:
        lines.append(f"- … and {len(failed) - 20} more (column `error` and the status counts of sweep.parquet)")
    return "\n".join(lines).rstrip() + "\n"


def reference_row_failed(sweep: Sweep, result: StudyRun, condition: str) -> bool:
    """Whether the grid's reference design is a row that is no result for `condition`."""
    ref = reference_point(sweep)
    if ref is None:
        return False
    why = sweep.failures(result.rows)
    rows = result.rows[(result.rows["point"] == ref) & (result.rows["condition"] == condition)]
    return bool(len(rows)) and bool(why[rows.index].notna().any())


def held_out_failure(holdout: Holdout | None, point: int, condition: str) -> str | None:
    """Why the held-out rerun of `point` (or of the reference) gives no verdict, if it is
    no result."""
    if holdout is None or point not in holdout.points:
        return None
    j = holdout.points.index(point)
    for k, name in ((j, f"point {point}"), (0, "the reference design")):
        if (k, condition) in holdout.failed:
            return f"{name} on held-out targets: {holdout.failed[(k, condition)]}"
    return None


def _verdict_cell(c: cmp.Comparison | None, unit: str) -> str:
    if c is None:
        return "—"
    return f"{c.difference_text(unit)}: {c.verdict}"


def _design_sentences(
    sweep: Sweep, result: StudyRun, found: list[tuple[str, cmp.Comparison]], holdout: Holdout | None = None
) -> list[str]:
    """One sentence per condition on the net energy, the design question: is the best
    design better than the reference, on targets it was not chosen on?"""
    out = []
    for cond in sweep.conditions:
        label = f"best E_net_mean, {cond}"
        held = next((c for ctx, c in found if ctx.startswith(f"{label}: held out")), None)
        every = [c for ctx, c in found if ctx == f"{label}: against every point"]
        if not every and held is None:
            continue
        same = sum(c.verdict == "tie" for c in every)
        best = best_points(sweep, result.rows)
        best = best[(best["metric"] == "E_net_mean") & (best["condition"] == cond)]
        failure = held_out_failure(holdout, int(best["point"].iloc[0]), cond) if len(best) else None
        if held is None and failure is not None:
            out.append(
                f"- {cond}: no verdict on held-out targets, where a row is no result "
                f"({markdown_text(failure)}); {same} of {len(every)} other points are indistinguishable from the "
                "grid's least net energy on the sweep's targets."
            )
            continue
        if held is None:
            out.append(f"- {cond}: the reference design is the least net energy's best point.")
            continue
        word = {
            "holds": "needs less net energy than the reference design",
            "tie": "is not distinguishable from the reference design",
            "fails": "needs more net energy than the reference design",
        }[held.verdict]
        out.append(
            f"- {cond}: the grid's least net energy, on held-out targets, {word} "
            f"({held.difference_text('J')}, {held.n} trials: **{held.verdict}**); {same} of {len(every)} other "
            "points are indistinguishable from it on the sweep's targets."
        )
    return out


def _show(v: Any) -> str:
    return compact(v) if isinstance(v, float | bool) else str(v)
