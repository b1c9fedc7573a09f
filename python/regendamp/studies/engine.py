"""The one study engine: an experiment run at many points (set-ups), each under some of
its conditions, on inputs shared by every point (the targets), here or on Dask.

Sweeps, robustness studies and the energy-cost study differ only in how they make their
points and what they write; they all run here. Every (point, condition) is a task whose
result is cached in the store by its settings key, verified before use, so an
interrupted study resumes and a finished one reruns without work. A task that fails
because of its own set-up (the plant blows up, a value the core refuses) gives a row with
its error, cached like any result; any other failure (how the study was run) stops the
study and is never cached.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from .. import _core, schema
from ..errors import Cancelled, ConfigError, InvalidInput, InvalidParameter, NonFiniteError, shown
from ..executors import Dask, Local
from ..experiments import Experiment, get
from ..schema import Column, compact
from ..store import CACHE_DIR, Store, log


@dataclass(frozen=True)
class Point:
    """One point of a study: its labels (the swept values, or the perturbation and mode,
    in column order) and its set-up, built and validated."""

    index: int
    labels: dict[str, Any]
    setup: Any

    def describe(self) -> str:
        return describe(self.labels)


def describe(labels: dict[str, Any]) -> str:
    """Labels as a message shows them, `w3 = 500, perturbation = heavy` (a user's text
    through `shown`: one line, whatever it holds)."""
    return ", ".join(
        f"{shown(str(k))} = {compact(v) if isinstance(v, float | bool) else shown(str(v))}" for k, v in labels.items()
    )


@dataclass(frozen=True)
class Task:
    """What a worker needs to run one condition of one point: plain values (it pickles)."""

    experiment: str
    point: int
    condition: str
    setup: dict[str, Any]
    key: str
    shared: Any
    where: str


@dataclass
class TaskResult:
    row: dict[str, Any]
    movements: pd.DataFrame | None = None


#: Failures that belong to a point (its plant or set-up), recorded as its row's error.
POINT_FAILURES = (NonFiniteError, InvalidParameter, ConfigError)


def run_task(task: Task, jobs: int = 0) -> TaskResult:
    """One task's row (metrics, wall time, error) and movements, in any process."""
    exp = get(task.experiment)
    setup: Any = exp.setup_class.from_dict(task.setup, warn=False)  # type: ignore[attr-defined]
    t0 = time.perf_counter()
    try:
        out = exp.run_point(setup, task.condition, task.shared, jobs)
    except POINT_FAILURES as exc:
        row: dict[str, Any] = {c.name: math.nan if c.dtype == "float" else 0 for c in exp.metrics}
        row["error"] = f"{task.where}: {type(exc).__name__}: {exc}"
        return TaskResult(row | {"wall_time": time.perf_counter() - t0})
    return TaskResult({**out.row, "error": None, "wall_time": time.perf_counter() - t0}, out.movements)


@dataclass
class StudyRun:
    """What a study gave: one row per point × condition (labels, condition, metrics,
    `wall_time`, `settings_key`, `error`), the movements of every task (experiments with
    movements; with the labels and the condition first), and how it ran."""

    rows: pd.DataFrame
    movements: pd.DataFrame | None
    #: Per trial of every task that has trials (labels, condition, `trial`, the metrics),
    #: what comparisons pair; None for experiments without trials.
    trials: pd.DataFrame | None
    ran: dict[str, Any]
    resumed: int
    failed: int
    tasks: list[Task] = field(default_factory=list)


class Study:
    """`experiment` at `points` under `conditions`, on `shared` inputs."""

    def __init__(
        self,
        name: str,
        experiment: Experiment,
        points: Sequence[Point],
        conditions: Sequence[str],
        shared: Any,
        label_columns: Sequence[Column],
        base_key: str = "",
    ) -> None:
        self.name = name
        #: The settings key of the study's resolved base set-up (`files.provenance`).
        self.base_key = base_key
        self.experiment = experiment
        self.points = list(points)
        self.conditions = tuple(conditions)
        self.shared = shared
        self.label_columns = list(label_columns)
        self.tasks = [
            Task(
                experiment.name,
                p.index,
                c,
                p.setup.to_dict(),
                experiment.point_key(p.setup, c, shared),
                shared,
                f"point {p.index} ({p.describe()}), {experiment.condition_word} {c}",
            )
            for p in self.points
            for c in self.conditions
        ]

    @property
    def key(self) -> str:
        """A digest of the whole study: every task's key, in order, with its labels and
        the base set-up's settings key (a changed base file is a new study even where
        every point overrides what changed)."""
        text = json.dumps(
            {
                "study": self.name,
                "experiment": self.experiment.name,
                "tasks": [[t.point, t.condition, t.key] for t in self.tasks],
                "labels": [p.labels for p in self.points],
                "base": self.base_key,
                "version": _core.__version__,
            },
            sort_keys=True,
            default=str,
        )
        return hashlib.sha256(text.encode()).hexdigest()[:32]

    def row_columns(self) -> list[Column]:
        point = schema.table("sweep.parquet").column("point")
        extra = [
            Column("settings_key", "str", "—", "the task's settings key"),
            schema.table("sweep.parquet").column("error"),
        ]
        wall = schema.table("sweep.parquet").column("wall_time")
        cond = Column(
            "condition", "str", "—", f"the {self.experiment.condition_word}", choices=self.experiment.conditions
        )
        return [point, *self.label_columns, cond, *self.experiment.metrics, wall, *extra]

    def trial_columns(self) -> list[Column] | None:
        """The columns of the study's per-trial table (`StudyRun.trials`), or None."""
        if self.experiment.trials_table is None:
            return None
        row = self.row_columns()
        front = row[: 2 + len(self.label_columns)]  # point, the labels, condition
        return [*front, *schema.table(self.experiment.trials_table).columns]

    def trials_spec(self) -> schema.Table | None:
        cols = self.trial_columns()
        return None if cols is None else schema.Table(f"{self.name}_trials.parquet", "", tuple(cols))

    def run(
        self,
        store: Store | None,
        executor: Local | Dask,
        progress: Callable[[str, int, int], None] | None = None,
    ) -> StudyRun:
        """Run every task that the store's cache does not hold (verified), on `executor`."""
        cache = None if store is None else store.cache("study")
        metric_names = [c.name for c in self.experiment.metrics]
        row_names = [*metric_names, "error", "wall_time"]
        table = self.experiment.movements_table
        results: dict[int, TaskResult] = {}
        if cache is not None:
            for i, t in enumerate(self.tasks):
                row = cache.load(f"{t.key}-row")
                if row is None or list(row.columns) != row_names or len(row) != 1:
                    if row is not None:
                        log.warning("cache entry %s-row has other columns; recomputing it", t.key)
                    continue
                moves = None
                if table is not None and row["error"].iloc[0] is None:
                    setup = self.points[t.point].setup
                    n = self.experiment.work_units(setup, self.shared)
                    moves = cache.load(f"{t.key}-movements", table, n, self.experiment.context(setup))
                    if moves is None:
                        continue
                results[i] = TaskResult({k: _plain(row[k].iloc[0]) for k in row_names}, moves)
        resumed = len(results)
        total = len(self.tasks)
        stage = f"{self.name} ({total} tasks)"

        def finished(i: int, r: TaskResult) -> None:
            results[i] = r
            if cache is not None:
                t = self.tasks[i]
                if r.movements is not None:
                    cache.save(f"{t.key}-movements", r.movements, table)
                cache.save(
                    f"{t.key}-row", pd.DataFrame([{k: r.row.get(k) for k in row_names}]).astype({"error": object})
                )
            if progress is not None:
                progress(stage, len(results), total)

        if progress is not None:
            progress(stage, len(results), total)
        pending = [i for i in range(total) if i not in results]
        # Dask chunks are sized by the costliest point (an MPC point costs many open ones):
        # a chunk's results come back only when all of it is done.
        seconds = max((self.experiment.task_seconds(p.setup, self.shared) for p in self.points), default=0.0)
        ran = executor.describe()
        try:
            if pending:
                ran = executor.run(
                    [self.tasks[i] for i in pending], run_task, lambda j, r: finished(pending[j], r), seconds
                )
        except (KeyboardInterrupt, Cancelled):
            where = (
                "they are kept and a rerun resumes from them"
                if store is not None
                else "nothing was kept (no output folder)"
            )
            raise Cancelled(f"{self.name} interrupted: {len(results)} of {total} tasks had finished; {where}") from None
        rows = []
        moves = []
        trials = []
        for i, t in enumerate(self.tasks):
            r = results[i]
            p = self.points[t.point]
            rows.append({"point": t.point, **p.labels, "condition": t.condition, **r.row, "settings_key": t.key})
            if table is not None and r.movements is not None:
                front = {**p.labels, "condition": t.condition}
                # A label may repeat a movement column (`mode`): the label's value goes first.
                m = r.movements.drop(columns=[c for c in front if c in r.movements.columns])
                for col, v in list(front.items())[::-1]:
                    m.insert(0, col, v)
                moves.append(m)
                per_trial = self.experiment.trials_of(r.movements)
                if per_trial is not None:
                    trials.append(_in_front(per_trial, {"point": t.point, **front}))
        cols = [c.name for c in self.row_columns()]
        frame = pd.DataFrame.from_records(rows, columns=cols)
        frame = schema.Table(f"{self.name}.parquet", "", tuple(self.row_columns())).check(
            frame, where=f"{self.name} frame"
        )
        movements = pd.concat(moves, ignore_index=True) if moves else None
        spec = self.trials_spec()
        trial_table = None
        if spec is not None:
            joined = pd.concat(trials, ignore_index=True) if trials else spec.empty()
            trial_table = spec.check(joined[spec.names], where=f"{self.name} trials")
        failed = int(failures(frame, self.experiment.metrics).notna().sum())
        return StudyRun(frame, movements, trial_table, ran, resumed, failed, self.tasks)

    def cache_names(self, store: Store) -> list[str]:
        """The tasks' cache entries in `store`, as a commit's `forget` names them: the
        commit of the study's unit removes them as its last step (from its journal, so
        that a kill after the renames cannot leave them for good)."""
        root = store.cache("study").folder
        names = [f"{t.key}-{part}.parquet" for t in self.tasks for part in ("row", "movements")]
        return [f"{CACHE_DIR}/study/{n}" for n in names if (root / n).is_file()] if root.is_dir() else []


def _in_front(table: pd.DataFrame, front: dict[str, Any]) -> pd.DataFrame:
    """`table` with the columns of `front` (each one value) first."""
    t = table.drop(columns=[c for c in front if c in table.columns])
    for col, v in list(front.items())[::-1]:
        t.insert(0, col, v)
    return t


#: Plan statuses that make a task's numbers no result: the solver gave up or blew up.
#: (`line_search_failed` is not one: on the exact stage of a kinked cost it is how a plan at
#: its local optimum ends, docs/MODEL.md §7.5; it is counted beside the numbers instead.)
FAILED_STATUSES = ("iteration_limit", "non_finite", "regularization_limit", "stopped")


def failures(rows: pd.DataFrame, metrics: Sequence[Column]) -> pd.Series:
    """Why each study row is not a result (None where it is one): its task failed (`error`),
    a plan ended in a failure status (`FAILED_STATUSES`), or a metric is not finite.
    Such rows are never a study's best point nor a finding's number."""
    reasons: list[str | None] = []
    floats = [c.name for c in metrics if c.dtype == "float" and not c.nullable and c.name in rows]
    status = [f"status_{s}" for s in FAILED_STATUSES if f"status_{s}" in rows]
    for _, r in rows.iterrows():
        if r.get("error") is not None and not (isinstance(r["error"], float) and math.isnan(r["error"])):
            reasons.append("the task failed")
            continue
        bad = {s.removeprefix("status_"): int(r[s]) for s in status if r[s] > 0}
        if bad:
            reasons.append("plans ended " + ", ".join(f"{n} × {k.replace('_', ' ')}" for k, n in bad.items()))
            continue
        nonfinite = [c for c in floats if not math.isfinite(float(r[c]))]
        reasons.append(f"non-finite {', '.join(nonfinite)}" if nonfinite else None)
    return pd.Series(reasons, index=rows.index, dtype=object)


#: Every figure format a study may have been drawn in (a redraw keeps those present).
FIGURE_FORMATS = ("png", "pdf", "svg")


@dataclass(frozen=True)
class Finished:
    """A study's unit found whole with the study's key (its tables verified): its
    manifest, and the formats to redraw its figures and texts in, from its tables, or
    None when every file asked for is there."""

    meta: dict[str, Any]
    redraw: tuple[str, ...] | None

    @property
    def started(self) -> Any:
        import datetime as _dt

        try:
            return _dt.datetime.fromisoformat(self.meta["started"])
        except (KeyError, TypeError, ValueError):
            return None

    def detail(self, name: str, default: Any = None) -> Any:
        details = self.meta.get("details")
        return details.get(name, default) if isinstance(details, dict) else default


def redraw(
    store: Store, unit: str, meta: dict[str, Any], stems: Sequence[str], texts: Sequence[str], formats: Sequence[str]
) -> Finished:
    """What a finished unit (`meta`, its manifest) lacks of `texts` and of the figures
    `stems` in `formats`: a figure or a text deleted or damaged, or a format asked for
    later, is redrawn from the tables (in `formats` and every format the unit already
    had), never recomputed."""
    files = meta["files"]
    have = [f for f in FIGURE_FORMATS if any(f"{stem}.{f}" in files for stem in stems)]
    want = tuple(dict.fromkeys([*formats, *have]))
    need = [*texts, *(f"{stem}.{f}" for stem in stems for f in want)]
    return Finished(meta, None if store.holds(unit, meta["key"], need) is not None else want)


def _plain(v: Any) -> Any:
    """A cached cell as a plain Python value."""
    return v.item() if hasattr(v, "item") else v


def build_points(
    base: Any, changes: Sequence[dict[str, Any]], labels: Sequence[dict[str, Any]], what: str
) -> list[Point]:
    """Every point's set-up, `base` with `changes[i]`, each validated now (a bad one is a
    `ConfigError` naming the point and the field)."""
    points = []
    for i, (c, lab) in enumerate(zip(changes, labels, strict=True)):
        try:
            setup = base.replace(c) if c else base
        except (ConfigError, InvalidInput, ValueError, TypeError) as exc:
            raise ConfigError(f"{what} point {i} ({describe(lab)}): {exc}") from None
        points.append(Point(i, dict(lab), setup))
    return points


def setup_record(study: Any) -> dict[str, Any]:
    """What a study manifest's `setup` records of a resolved study (an energy, robustness or
    sweep study): the file as read, as validated, its resolved base (`files.provenance`)
    and its conditions."""
    return {
        "file": study.content,
        "effective": study.spec.model_dump(mode="json"),
        "base": study.provenance,
        "conditions": list(study.conditions),
    }


def estimate(study: Study) -> str:
    """The study's size in words, before it runs."""
    seconds = len(study.conditions) * sum(study.experiment.task_seconds(p.setup, study.shared) for p in study.points)
    return (
        f"{len(study.points)} points × {len(study.conditions)} {study.experiment.condition_word}s = "
        f"{len(study.tasks)} tasks, about {compact(seconds)} s of single-core work"
    )


def design_title(study: str, base: Any, provenance: dict[str, Any]) -> str:
    """A figure's title: the study, where its base came from and the damper design it ran
    on, with its size (`Robustness study, base my_reach.toml: damper 40:1, R_l 25.3 Ω,
    J_r 4 g·cm²; 20 trials × 25 targets`)."""
    where = {"packaged": "packaged set-up", "object": "set-up from the API"}.get(
        str(provenance.get("kind")), f"base {provenance.get('name')}"
    )
    try:
        design = (
            f"damper {compact(base['damper.circuit.n_d'])}:1, R_l {compact(base['damper.circuit.r_l'])} Ω, "
            f"J_r {compact(1e7 * base['damper.drivetrain.rotor_inertia'])} g·cm²; "
            f"{_count(base['targets.trials'], 'trial')} × {_count(base['targets.per_trial'], 'target')}"
        )
    except (KeyError, ValueError, TypeError):
        design = ""
    diffs = provenance.get("differences_from_defaults") or []
    changed = sum(1 for d in diffs if not str(d.get("field", "")).startswith("targets."))  # (the size is shown)
    more = f" ({changed} other setting{'s' if changed > 1 else ''} differ from the defaults)" if changed else ""
    return f"{study}, {where}" + (f": {design}" if design else "") + more


def _count(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"
