"""Design studies (docs/sweeps.md): an experiment rerun over a grid or a sampled design of
set-up fields. Every point's set-up is built (and so validated) before anything runs, the
same targets at every point; the points run on the study engine (here or on Dask), with
each (point, condition) cached, so an interrupted sweep resumes and a finished one reruns
without work. Writes one unit, `sweep`: the table, its figures and its findings."""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import plots
from ..errors import ConfigError
from ..executors import Dask, Local
from ..experiments import Experiment
from ..schema import Column, compact
from ..schema.render import markdown_text
from ..store import Store, log, now
from . import files
from .engine import Point, Study, StudyRun, build_points, estimate, redraw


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
) -> Sweep:
    """A sweep from a file (or the name of a packaged study, or a file's content as a
    dict), with the flags' overrides; every point built and validated."""
    study = files.read_study(
        files.SweepFile,
        source,
        "sweep",
        trials=trials,
        targets=targets,
        seed=seed,
        conditions=conditions,
        file_what="sweep file",
    )
    spec, content, origin = study.spec, study.content, study.origin
    exp, base, chosen = study.experiment, study.base, study.conditions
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
    return Sweep(spec, content, exp, base, chosen, points)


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
        "sweep", sweep.experiment, points, sweep.conditions, sweep.experiment.shared(sweep.base), label_columns(sweep)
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
    `sweep.parquet` (also when some rows failed: their errors are in it), `sweep.json`,
    the figures and `sweep.md`. A finished sweep of the same key is read back, not rerun."""
    s = study(sweep)
    columns = s.row_columns()
    meta = store.holds("sweep", s.key, ["sweep.parquet"]) if store is not None else None
    if store is not None and meta is not None:
        from ..schema import Table

        table = store.read_table("sweep", "sweep.parquet", spec=Table("sweep.parquet", "", tuple(columns)))
        failed = int(table["error"].notna().sum())
        stems = _figure_stems(sweep) if failed < len(table) else []  # (no figure of failed rows only)
        done = redraw(store, "sweep", meta, stems, ["sweep.md"], formats)
        if done.redraw is not None:  # a figure or the findings deleted, or another format asked for
            log.info("sweep: redrawing its figures and findings from sweep.parquet (nothing is recomputed)")
            ran = meta.get("run")
            ran = ran if isinstance(ran, dict) else {}
            before = StudyRun(table, None, ran, done.detail("resumed_tasks", 0), failed, s.tasks)
            write(store, sweep, s, before, columns, done.redraw, done.started)
        if progress is not None:
            progress(f"sweep ({len(s.tasks)} tasks)", len(s.tasks), len(s.tasks))
        return StudyRun(table, None, {}, len(s.tasks), failed, s.tasks)
    started = now()
    result = s.run(store, executor, progress)
    if store is not None:
        write(store, sweep, s, result, columns, formats, started)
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
) -> None:
    from ..schema import Table

    exp = sweep.experiment
    spec = Table("sweep.parquet", "", tuple(columns))
    units = {c.name: c.unit for c in columns}
    per = f"energies per {exp.energies_per}"
    labels = {c.name: f"{c.name} ({c.unit}{', ' + per if c.unit == 'J' else ''})" for c in columns}
    ok = result.rows[result.rows["error"].isna()]
    with store.transaction(
        "sweep",
        command="sweep",
        key=s.key,
        setup={"file": sweep.content, "effective": sweep.spec.model_dump(mode="json")},
        seed=_seed(sweep.base),
        run=result.ran,
        started=started,
    ) as tx:
        tmp = tx.path("sweep.parquet", "sweep.parquet", len(result.rows))
        spec.check(result.rows, where="sweep.parquet").to_parquet(tmp, index=False)
        tx.manifest.setdefault("units", {})["sweep.parquet"] = units
        fields = sweep.fields
        if len(fields) == 1 and len(ok):
            tx.figure(
                "sweep_metrics",
                formats,
                lambda p: plots.sweep_lines_figure(ok, fields[0], exp.figure_metrics, labels, p),
            )
        elif len(fields) == 2 and sweep.spec.design.kind == "grid" and len(ok):
            for m in exp.figure_metrics:

                def heatmap(p: Any, m: str = m) -> None:
                    plots.sweep_heatmap_figure(ok, fields[0], fields[1], m, labels[m], p, labels)

                tx.figure(f"sweep_heatmap_{m}", formats, heatmap)
        if exp.pareto is not None and len(ok):
            x, y = exp.pareto
            tx.figure("sweep_pareto", formats, lambda p: plots.sweep_pareto_figure(ok, x, y, fields, labels, p))
        text = findings(sweep, result, units)
        tx.text(text, "sweep.md")
        tx.forget = s.cache_names(store)  # the tasks' entries go with the commit
        tx.details = {
            "estimate": estimate(s),
            "points": [{"point": p.index, "values": p.labels} for p in sweep.points],
            "resumed_tasks": result.resumed,
            "errors": result.failed,
            "energies_per": exp.energies_per,
        }


def _seed(setup: Any) -> int | None:
    try:
        return int(setup["targets.seed"])
    except Exception:
        try:
            return int(setup["sweep.seed"])
        except Exception:
            return None


def best_points(sweep: Sweep, table: pd.DataFrame) -> pd.DataFrame:
    """Per figure metric and condition: the point with the best value (lowest, or highest
    for regeneration, the settled share and η) and the value."""
    higher = {"E_rege_mean", "settled_share", "arrived_share", "eta", "E_rege"}
    rows = []
    ok = table[table["error"].isna()]
    for m in sweep.experiment.figure_metrics:
        for cond, g in ok.groupby("condition", sort=False):
            v = g[m].astype(float)
            if not v.notna().any():
                continue
            i = v.idxmax() if m in higher else v.idxmin()
            rows.append(
                {"metric": m, "condition": cond, "value": float(v[i]), **{f: g.loc[i, f] for f in sweep.fields}}
            )
    return pd.DataFrame(rows)


def findings(sweep: Sweep, result: StudyRun, units: dict[str, str]) -> str:
    """sweep.md: what the sweep was, its best points per metric, and its failures."""
    exp = sweep.experiment
    lines = [
        f"# Sweep: {exp.name} over {', '.join(sweep.fields)}",
        "",
        *([sweep.spec.description.strip(), ""] if sweep.spec.description else []),
        f"{len(sweep.points)} points ({sweep.spec.design.kind}) × {', '.join(sweep.conditions)}; "
        f"energies are per {exp.energies_per}.",
        "",
        "## Best point of each metric",
        "",
        "| metric | condition | best | at |",
        "|---|---|---|---|",
    ]
    for _, r in best_points(sweep, result.rows).iterrows():
        at = ", ".join(f"{markdown_text(f)} = {markdown_text(_show(r[f]))}" for f in sweep.fields)
        unit = units.get(r["metric"], "")
        value = compact(r["value"]) + ("" if unit in ("", "1") else f" {unit}")  # "1": dimensionless
        lines.append(f"| {r['metric']} | {r['condition']} | {value} | {at} |")
    failed = result.rows[result.rows["error"].notna()]
    lines += ["", f"## Failures: {len(failed)} of {len(result.rows)} rows", ""]
    lines += [f"- {markdown_text(e)}" for e in failed["error"].head(20)]
    if len(failed) > 20:
        lines.append(f"- … and {len(failed) - 20} more (column `error` of sweep.parquet)")
    return "\n".join(lines).rstrip() + "\n"


def _show(v: Any) -> str:
    return compact(v) if isinstance(v, float | bool) else str(v)
