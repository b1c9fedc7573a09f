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
from ..store import Store, log, now
from . import arms, designs, files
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

    def label_columns(self) -> list[Column]:
        """The swept fields as columns (numbers, or text where the values mix text and numbers)."""
        out = []
        for f in self.fields:
            vals = [p.labels[f] for p in self.points]
            if all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
                kind = "int"
            elif all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals):
                kind = "float"
            else:
                kind = "str"
            out.append(Column(f, kind, _field_unit(self.experiment, f), "swept set-up field"))
        return out

    def labels_as_text(self) -> list[dict[str, Any]]:
        """Each point's labels as its table row holds them (text columns as JSON text)."""
        cols = self.label_columns()
        out = []
        for p in self.points:
            lab = {}
            for c in cols:
                v = p.labels[c.name]
                lab[c.name] = (v if isinstance(v, str) else _json(v)) if c.dtype == "str" else v
            out.append(lab)
        return out

    def failures(self, rows: pd.DataFrame) -> pd.Series:
        """Why each row of the sweep's table is no result (None where it is one)."""
        return task_failures(rows, self.experiment.metrics)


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


def _field_unit(exp: Experiment, path: str) -> str:
    from ..fields import unit

    return unit(exp.setup_class, path)


def _json(v: Any) -> str:
    import json

    return json.dumps(v)


def study(sweep: Sweep) -> Study:
    points = [Point(p.index, lab, p.setup) for p, lab in zip(sweep.points, sweep.labels_as_text(), strict=True)]
    return Study(
        "sweep",
        sweep.experiment,
        points,
        sweep.conditions,
        sweep.experiment.shared(sweep.base),
        sweep.label_columns(),
        sweep.provenance.get("settings_key", ""),
    )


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
        holdout = None if trials_spec is None else designs.read_holdout(store, meta, trials_spec)
        failed = int(sweep.failures(table).notna().sum())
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
        holdout = designs.rerun_held_out(sweep, result, store, executor, progress)
    if store is not None:
        write(store, sweep, s, result, columns, formats, started, holdout)
    return result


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
    holdout: designs.Holdout | None = None,
) -> None:
    exp = sweep.experiment
    spec = Table("sweep.parquet", "", tuple(columns))
    units = {c.name: c.unit for c in columns}
    labels = {c.name: plots.quantity_label(c.name, c.unit, exp.energies_per) for c in columns}
    desc = " ".join(sweep.spec.description.split())
    title = f"Sweep of {' × '.join(sweep.fields)}: {exp.name}, {len(sweep.points)} points" + (
        f" ({desc[:60]}{'…' if len(desc) > 60 else ''})" if desc else ""
    )
    ok = result.rows[sweep.failures(result.rows).isna()]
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
            tx.table(cmp.frame(designs.design_comparisons(sweep, result, holdout)), "sweep_comparisons.csv")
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
        text = designs.findings(sweep, result, units, holdout)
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
                "failed": holdout.failed_record(),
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
