"""Design studies (docs/sweeps.md): an experiment rerun over a grid or a sampled design of
set-up fields. Every point's set-up is built (and so validated) before anything runs, the
same targets at every point; the points run on the study engine (here or on Dask), with
each (point, condition) cached, so an interrupted sweep resumes and a finished one reruns
without work. Writes one unit, `sweep`: the table, its figures and its findings."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import comparisons as cmp
from .. import plots
from ..errors import ConfigError, quoted
from ..executors import Dask, Local
from ..experiments import Experiment
from ..schema import Column, Table, compact
from ..schema.render import markdown_text
from ..store import Store, log, now
from . import arms, files
from .engine import Point, Study, StudyRun, build_points, estimate, redraw, setup_record
from .engine import failures as task_failures


@dataclass(frozen=True)
class Sweep:
    """A sweep file, resolved: the experiment, its base set-up (with the file's trials,
    targets and seed), the conditions and every point."""

    spec: files.SweepFile
    content: dict[str, Any]
    experiment: Experiment
    base: Any
    conditions: tuple[str, ...]
    points: list[Point]
    #: Where the base came from and what it is (`files.provenance`), for the manifest.
    provenance: dict[str, Any] = field(default_factory=dict)

    @property
    def fields(self) -> list[str]:
        return [f.path for f in self.spec.fields]


def load(
    source: str | Path | dict[str, Any],
    *,
    trials: int | None = None,
    targets: int | None = None,
    seed: int | None = None,
    conditions: list[str] | None = None,
    base: Any = None,
) -> Sweep:
    """A sweep from a file (or the name of a packaged study, or a file's content as a
    dict), with the flags' overrides (`base`: a name or a set-up object of the sweep's
    experiment instead of the file's); every point built and validated."""
    study = files.read_study(
        files.SweepFile,
        source,
        "sweep",
        trials=trials,
        targets=targets,
        seed=seed,
        conditions=conditions,
        file_what="sweep file",
        base=base,
    )
    spec, content, origin = study.spec, study.content, study.origin
    exp, base, chosen = study.experiment, study.base, study.conditions
    provenance = study.provenance
    if spec.variant is not None:
        if exp.name != "reach":
            raise ConfigError(f"{origin}: variant: a cost variant plans reaching; the {exp.name} experiment has none")
        try:
            vsetup = files.variant(spec.variant, study.root)
            arms.check_variant(spec.variant, {path: value for path, value, _ in vsetup.differences()})
        except ConfigError as exc:
            raise ConfigError(f"{origin}: variant {quoted(spec.variant)}: {exc}") from None
        base = arms.variant_arm(base, vsetup)
        provenance = {**files.provenance(base, provenance), "variant": spec.variant}
    for f in spec.fields:
        if any(f.path == s or f.path.startswith(s + ".") for s in exp.shared_fields):
            raise ConfigError(
                f"{origin}: field {f.path} changes the {f.path.split('.')[0]}, drawn once for every point; "
                "set trials, targets and seed in the sweep file instead"
            )
    grid = spec.design.kind == "grid"
    files.check_size(
        origin,
        "the grid's " + " × ".join(f"{len(f.grid())} values of {f.path}" for f in spec.fields) if grid else "design.n",
        spec.size(),
        len(chosen),
        lambda: exp.task_seconds(base, exp.shared(base)),
        "use a sampled design" if grid else "sample fewer points",
    )
    if grid:  # a value given twice would be one point run twice, as two
        for i, f in enumerate(spec.fields):
            again = files.repeated([_coerce(base, f.path, v) for v in f.grid()])
            if again is not None:
                shown_value = compact(again) if isinstance(again, float | bool) else repr(again)
                raise ConfigError(f"{origin}: fields[{i}] ({f.path}): the value {shown_value} is given twice")
    values = _design(spec, base)
    labels = [dict(zip([f.path for f in spec.fields], v, strict=True)) for v in values]
    points = build_points(base, labels, labels, "sweep")
    return Sweep(spec, content, exp, base, chosen, points, provenance)


def _design(spec: files.SweepFile, base: Any) -> list[tuple[Any, ...]]:
    """Every point's values, in order (a grid varies its first field slowest)."""
    if spec.design.kind == "grid":
        combos = list(itertools.product(*(f.grid() for f in spec.fields)))
        return [tuple(_coerce(base, f.path, v) for f, v in zip(spec.fields, c, strict=True)) for c in combos]
    rng = np.random.default_rng(spec.design.seed)
    n, k = spec.design.n or 0, len(spec.fields)
    if spec.design.kind == "random":
        u = rng.random((n, k))
    else:  # latin hypercube: one point in each of n equal strata per field
        u = np.column_stack([(rng.permutation(n) + rng.random(n)) / n for _ in range(k)])
    lo = np.array([f.range[0] for f in spec.fields if f.range is not None], dtype=float)
    hi = np.array([f.range[1] for f in spec.fields if f.range is not None], dtype=float)
    x = lo + u * (hi - lo)
    return [tuple(_coerce(base, f.path, v, rounding=True) for f, v in zip(spec.fields, row, strict=True)) for row in x]


def _coerce(base: Any, path: str, value: Any, rounding: bool = False) -> Any:
    """Plain Python values; an integer field gets an integer."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        try:
            current = base[path]
        except (KeyError, ValueError, TypeError):  # an unknown path: replace() names it
            return value
        if isinstance(current, int) and not isinstance(current, bool) and (rounding or value.is_integer()):
            return round(value)
    return value


def label_columns(sweep: Sweep) -> list[Column]:
    """The swept fields as columns (numbers, or text where the values mix text and numbers)."""
    out = []
    for f in sweep.fields:
        vals = [p.labels[f] for p in sweep.points]
        if all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
            kind = "int"
        elif all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals):
            kind = "float"
        else:
            kind = "str"
        out.append(Column(f, kind, _field_unit(sweep.experiment, f), "swept set-up field"))
    return out


def _field_unit(exp: Experiment, path: str) -> str:
    from ..fields import unit

    return unit(exp.setup_class, path)


def _labels_as_text(sweep: Sweep) -> list[dict[str, Any]]:
    cols = label_columns(sweep)
    out = []
    for p in sweep.points:
        lab = {}
        for c in cols:
            v = p.labels[c.name]
            lab[c.name] = (v if isinstance(v, str) else _json(v)) if c.dtype == "str" else v
        out.append(lab)
    return out


def _json(v: Any) -> str:
    import json

    return json.dumps(v)


def study(sweep: Sweep) -> Study:
    points = [Point(p.index, lab, p.setup) for p, lab in zip(sweep.points, _labels_as_text(sweep), strict=True)]
    return Study(
        "sweep",
        sweep.experiment,
        points,
        sweep.conditions,
        sweep.experiment.shared(sweep.base),
        label_columns(sweep),
        sweep.provenance.get("settings_key", ""),
    )


#: Held-out targets: the seed a sweep's chosen designs are re-evaluated on is its own plus this.
HOLDOUT_SEED_OFFSET = 1


def failures(sweep: Sweep, rows: pd.DataFrame) -> pd.Series:
    """Why each row of a sweep's table is no result (None where it is one)."""
    return task_failures(rows, sweep.experiment.metrics)


def run(
    sweep: Sweep,
    store: Store | None,
    executor: Local | Dask,
    *,
    progress: Any = None,
    formats: tuple[str, ...] = ("png",),
) -> StudyRun:
    """Run the sweep (resuming from the store's cache) and, with a store, write its unit:
    `sweep.parquet` (also when some rows failed: their errors are in it), the per-trial
    table and the paired comparisons behind sweep.md (experiments with trials), the
    re-evaluation of the chosen designs on held-out targets, `sweep.json`, the figures and
    `sweep.md`. A finished sweep of the same key is read back, not rerun."""
    s = study(sweep)
    columns = s.row_columns()
    trials_spec = s.trials_spec()
    tables = ["sweep.parquet", *(["sweep_trials.parquet", "sweep_holdout.parquet"] if trials_spec else [])]
    meta = store.holds("sweep", s.key, tables) if store is not None else None
    if store is not None and meta is not None:
        table = store.read_table("sweep", "sweep.parquet", spec=Table("sweep.parquet", "", tuple(columns)))
        trials = None if trials_spec is None else store.read_table("sweep", "sweep_trials.parquet", spec=trials_spec)
        holdout = None if trials_spec is None else _read_holdout(store, meta, trials_spec)
        failed = int(failures(sweep, table).notna().sum())
        stems = _figure_stems(sweep) if failed < len(table) else []  # (no figure of failed rows only)
        texts = ["sweep.md", *(["sweep_comparisons.csv"] if trials_spec else [])]
        done = redraw(store, "sweep", meta, stems, texts, formats)
        if done.redraw is not None:  # a figure or the findings deleted, or another format asked for
            log.info("sweep: redrawing its figures and findings from its tables (nothing is recomputed)")
            ran = meta.get("run")
            ran = ran if isinstance(ran, dict) else {}
            before = StudyRun(table, None, trials, ran, done.detail("resumed_tasks", 0), failed, s.tasks)
            write(store, sweep, s, before, columns, done.redraw, done.started, holdout)
        if progress is not None:
            progress(f"sweep ({len(s.tasks)} tasks)", len(s.tasks), len(s.tasks))
        return StudyRun(table, None, trials, {}, len(s.tasks), failed, s.tasks)
    started = now()
    result = s.run(store, executor, progress)
    holdout = None
    if result.trials is not None:
        holdout = _holdout(sweep, result, store, executor, progress)
    if store is not None:
        write(store, sweep, s, result, columns, formats, started, holdout)
    return result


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


def _read_holdout(store: Store, meta: dict[str, Any], spec: Any) -> Holdout | None:
    """The held-out re-evaluation of a finished sweep, from its table and manifest."""
    details = meta.get("details")
    held = details.get("holdout") if isinstance(details, dict) else None
    if not isinstance(held, dict):
        return None
    trials = store.read_table("sweep", "sweep_holdout.parquet", spec=Table("sweep_holdout.parquet", "", spec.columns))
    points = [p.get("point") for p in held.get("points", [])]
    return Holdout(trials, int(held.get("seed", 0)), points, [p.get("values", {}) for p in held.get("points", [])])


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


def _holdout(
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
    return Holdout(run.trials, seed, [None, *picks], [p.labels for p in h.points], h)


def holdout_study(sweep: Sweep, picks: list[int]) -> tuple[Study, int]:
    """The study that reruns the reference design (its point 0) and the sweep's points
    `picks` (1, 2, …) on held-out targets, and that seed."""
    seed = int(sweep.base["targets.seed"]) + HOLDOUT_SEED_OFFSET
    base = sweep.base.replace({"targets.seed": seed})
    points = [Point(0, dict(reference_labels(sweep)), base)]
    for j, i in enumerate(picks, start=1):
        p = sweep.points[i]
        points.append(Point(j, dict(_labels_as_text(sweep)[i]), base.replace(p.labels) if p.labels else base))
    study = Study(
        "sweep-holdout",
        sweep.experiment,
        points,
        sweep.conditions,
        sweep.experiment.shared(base),
        label_columns(sweep),
        sweep.provenance.get("settings_key", ""),
    )
    return study, seed


def _figure_stems(sweep: Sweep) -> list[str]:
    exp = sweep.experiment
    stems = []
    if len(sweep.fields) == 1:
        stems.append("sweep_metrics")
    elif len(sweep.fields) == 2 and sweep.spec.design.kind == "grid":
        stems += [f"sweep_heatmap_{m}" for m in exp.figure_metrics]
    if exp.pareto is not None:
        stems.append("sweep_pareto")
    return stems


def write(
    store: Store,
    sweep: Sweep,
    s: Study,
    result: StudyRun,
    columns: list[Column],
    formats: tuple[str, ...],
    started: Any,
    holdout: Holdout | None = None,
) -> None:
    exp = sweep.experiment
    spec = Table("sweep.parquet", "", tuple(columns))
    units = {c.name: c.unit for c in columns}
    labels = {c.name: plots.quantity_label(c.name, c.unit, exp.energies_per) for c in columns}
    desc = " ".join(sweep.spec.description.split())
    title = f"Sweep of {' × '.join(sweep.fields)}: {exp.name}, {len(sweep.points)} points" + (
        f" ({desc[:60]}{'…' if len(desc) > 60 else ''})" if desc else ""
    )
    ok = result.rows[failures(sweep, result.rows).isna()]
    with store.transaction(
        "sweep",
        command="sweep",
        key=s.key,
        setup=setup_record(sweep),
        seed=_seed(sweep.base),
        run=result.ran,
        started=started,
    ) as tx:
        tmp = tx.path("sweep.parquet", "sweep.parquet", len(result.rows))
        spec.check(result.rows, where="sweep.parquet").to_parquet(tmp, index=False)
        tx.manifest.setdefault("units", {})["sweep.parquet"] = units
        trials_spec = s.trials_spec()
        if trials_spec is not None and result.trials is not None:
            tmp = tx.path("sweep_trials.parquet", "sweep_trials.parquet", len(result.trials))
            trials_spec.check(result.trials, where="sweep_trials.parquet").to_parquet(tmp, index=False)
            tx.manifest["units"]["sweep_trials.parquet"] = {c.name: c.unit for c in trials_spec.columns}
            tx.table(cmp.frame(design_comparisons(sweep, result, holdout)), "sweep_comparisons.csv")
            held = holdout.trials if holdout is not None else trials_spec.empty()
            tmp = tx.path("sweep_holdout.parquet", "sweep_holdout.parquet", len(held))
            trials_spec.check(held, where="sweep_holdout.parquet").to_parquet(tmp, index=False)
            tx.manifest["units"]["sweep_holdout.parquet"] = {c.name: c.unit for c in trials_spec.columns}
        fields = sweep.fields
        if len(fields) == 1 and len(ok):
            tx.figure(
                "sweep_metrics",
                formats,
                lambda p: plots.sweep_lines_figure(ok, fields[0], exp.figure_metrics, labels, p, title),
            )
        elif len(fields) == 2 and sweep.spec.design.kind == "grid" and len(ok):
            for m in exp.figure_metrics:

                def heatmap(p: Any, m: str = m) -> None:
                    plots.sweep_heatmap_figure(ok, fields[0], fields[1], m, labels[m], p, labels, title)

                tx.figure(f"sweep_heatmap_{m}", formats, heatmap)
        if exp.pareto is not None and len(ok):
            x, y = exp.pareto
            tx.figure("sweep_pareto", formats, lambda p: plots.sweep_pareto_figure(ok, x, y, fields, labels, p, title))
        text = findings(sweep, result, units, holdout)
        tx.text(text, "sweep.md")
        # The tasks' entries, the held-out study's too, go with the commit (from its journal).
        held_study = holdout.study if holdout is not None else None
        tx.forget = [*s.cache_names(store), *(held_study.cache_names(store) if held_study is not None else [])]
        tx.details = {
            "estimate": estimate(s),
            "points": [{"point": p.index, "values": p.labels} for p in sweep.points],
            "resumed_tasks": result.resumed,
            "errors": result.failed,
            "energies_per": exp.energies_per,
            "cost": {
                "variant": sweep.spec.variant,
                "differences_from_paper": arms.cost_differences(sweep.base, type(sweep.base).default())
                if exp.name == "reach"
                else {},
            },
            "holdout": None
            if holdout is None
            else {
                "seed": holdout.seed,
                "points": [{"point": i, "values": v} for i, v in zip(holdout.points, holdout.labels, strict=True)],
            },
        }


def _seed(setup: Any) -> int | None:
    try:
        return int(setup["targets.seed"])
    except Exception:
        try:
            return int(setup["sweep.seed"])
        except Exception:
            return None


#: Metrics whose best value is the highest.
HIGHER = {"E_rege_mean", "settled_share", "arrived_share", "eta", "E_rege"}


def best_points(sweep: Sweep, table: pd.DataFrame) -> pd.DataFrame:
    """Per figure metric and condition: the point with the best mean (lowest, or highest
    for regeneration, the settled share and η) among the rows that are results."""
    rows = []
    ok = table[failures(sweep, table).isna()]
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
    reference design, on the sweep's targets (when the grid holds it) and on held-out ones."""
    if result.trials is None:
        return []
    out = []
    ok = result.rows[failures(sweep, result.rows).isna()]
    ref = reference_point(sweep)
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
        if ref is not None and ref != best:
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
        lines.append(
            f"| {r['metric']} | {r['condition']} | {value} | {at} | {len(same)} of {len(every)}{spread} | "
            f"{_verdict_cell(against, unit)} | {_verdict_cell(held, unit)} |"
        )
    if result.trials is not None:
        lines += ["", *_design_sentences(sweep, result, found)]
    bad = failures(sweep, result.rows)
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


def _verdict_cell(c: cmp.Comparison | None, unit: str) -> str:
    if c is None:
        return "—"
    return f"{c.difference_text(unit)}: {c.verdict}"


def _design_sentences(sweep: Sweep, result: StudyRun, found: list[tuple[str, cmp.Comparison]]) -> list[str]:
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
