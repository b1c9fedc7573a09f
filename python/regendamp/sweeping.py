"""Design studies: one experiment rerun over a grid or a sampled design of set-up fields
(docs/sweeps.md).

A sweep file names the experiment, the base set-up, the fields to vary and how. Every
point's set-up is built (and so validated) before anything runs. Points run one after
another (`executor="local"`: each point's trials in parallel in the core) or in chunks on
a Dask cluster (`executor="dask"`). With an output folder, every finished point is cached
by its settings key in `out/.sweep-cache/`, so an interrupted sweep resumes where it
stopped and a finished one reruns as a no-op. The numbers do not depend on the executor,
the thread count or the number of workers (only `wall_s` does).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import _core, columns
from ._core import CircuitSetup, PendulumSetup, ReachSetup
from .errors import Cancelled, ConfigError, InvalidInput, read_toml
from .pendulum_study import SUMMARY_COLUMNS

#: The experiments a sweep can rerun, and their set-up classes.
EXPERIMENTS: dict[str, Any] = {"reach": ReachSetup, "pendulum": PendulumSetup, "circuit-test": CircuitSetup}
DESIGNS = ("grid", "random", "latin_hypercube")
TOP_KEYS = ("experiment", "description", "base", "fields", "design", "conditions", "trials", "targets", "seed")
FIELD_KEYS = ("path", "values", "linspace", "logspace", "range")
DESIGN_KEYS = ("kind", "n", "seed")
#: Where finished points are kept, inside the output folder.
CACHE_DIR = ".sweep-cache"
#: The least work one Dask task should hold, s (so that scheduling overhead stays small).
TASK_SECONDS = 0.5
#: Rough single-thread cost of one unit of work, s: a reaching movement, a pendulum case,
#: a circuit-test point (measured on a 2-core VM; only used to size Dask chunks).
UNIT_SECONDS = {"reach": 0.006, "pendulum": 0.03, "circuit-test": 0.5}

#: Table I's columns in sweep.parquet, per point × condition (regendamp.analysis.table1).
REACH_METRICS = (
    "trials",
    "movements",
    "settled_share",
    "settling_time_mean",
    "settling_time_std",
    "settling_time_median",
    "settling_time_settled_mean",
    "overshoot_mean",
    "overshoot_std",
    "E_in_mean",
    "E_in_std",
    "E_in_pos_mean",
    "E_in_pos_std",
    "E_rege_mean",
    "E_rege_std",
    "E_net_mean",
    "E_net_std",
)
STATUS_COLUMNS = tuple(f"status_{s}" for s in _core.STATUSES)
#: pendulum.csv's columns but the case (the sweep's condition column holds it).
PENDULUM_METRICS = tuple(c for c in SUMMARY_COLUMNS if c != "case")
CIRCUIT_METRICS = ("d_hat_rel_err", "P0_hat_rel_err", "P0_true_rel_err")
METRICS = {"reach": REACH_METRICS + STATUS_COLUMNS, "pendulum": PENDULUM_METRICS, "circuit-test": CIRCUIT_METRICS}
#: What the figures show, per experiment; and the Pareto pair (time, energy), both minimised.
FIGURE_METRICS = {
    "reach": ("settling_time_mean", "settled_share", "overshoot_mean", "E_in_pos_mean", "E_rege_mean", "E_net_mean"),
    "pendulum": ("settling_time", "E", "E_rege", "E_net", "eta", "J"),
    "circuit-test": CIRCUIT_METRICS,
}
PARETO = {"reach": ("settling_time_mean", "E_net_mean"), "pendulum": ("settling_time", "E_net")}
INT_COLUMNS = {"point", "trials", "movements", "iterations", *STATUS_COLUMNS}
TEXT_COLUMNS = {"condition", "status", "settings_key", "error"}
Progress = Callable[[int, int], None]


# ------------------------------------------------------------------ the sweep file


@dataclass(frozen=True)
class SweepField:
    """One swept field: a dotted set-up path with its grid `values` or its sampling `range`."""

    path: str
    values: tuple[Any, ...] = ()
    range: tuple[float, float] | None = None


@dataclass(frozen=True)
class SweepSpec:
    """A design study, as a sweep file describes it (docs/sweeps.md).

    Parameters
    ----------
    experiment
        "reach", "pendulum" or "circuit-test".
    fields
        The swept fields, in order (the first varies slowest in a grid).
    base
        "packaged" or the path of an experiment file (relative to `root`).
    design, n, design_seed
        "grid" (every combination of the fields' values), or "random" /
        "latin_hypercube": `n` points drawn in the fields' ranges with `design_seed`.
    conditions
        Reaching conditions or pendulum cases (empty: all of them).
    trials, targets, seed
        The targets (reach) and the seed (reach: of the targets; circuit-test: of the
        reading noise); None keeps the base set-up's.
    content
        The sweep file's content, as read (recorded in the manifest).
    root
        The folder `base` is relative to (the sweep file's).
    """

    experiment: str
    fields: tuple[SweepField, ...]
    base: str = "packaged"
    design: str = "grid"
    n: int = 0
    design_seed: int = 0
    conditions: tuple[str, ...] = ()
    trials: int | None = None
    targets: int | None = None
    seed: int | None = None
    content: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)
    root: Path | None = field(default=None, compare=False, repr=False)

    # -------------------------------------------------------------- reading

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> SweepSpec:
        """Read a sweep file; a name that is no file but a packaged study
        (`damper_design`, `switch_over`, `weights`) reads the packaged one."""
        path = resolve(path)
        if isinstance(path, str):  # a packaged study
            import tomllib

            return cls.from_dict(tomllib.loads(_core.PACKAGED[f"sweeps/{path}"]))
        data = read_toml(path, "sweep file")
        return cls.from_dict(data, root=Path(path).parent)

    @classmethod
    def from_dict(cls, data: dict[str, Any], root: Path | str | None = None) -> SweepSpec:
        """Build and check a spec from a sweep file's content (unknown keys are errors)."""
        if not isinstance(data, dict):
            raise ConfigError("a sweep must be a table of keys")
        _known(data, TOP_KEYS, "sweep")
        experiment = data.get("experiment")
        if experiment not in EXPERIMENTS:
            raise ConfigError(f"sweep: experiment = {experiment!r}: choose from {', '.join(EXPERIMENTS)}")
        design_table = data.get("design", {})
        if not isinstance(design_table, dict):
            raise ConfigError("sweep: [design] must be a table")
        _known(design_table, DESIGN_KEYS, "design")
        design = design_table.get("kind", "grid" if not design_table else None)
        if design not in DESIGNS:
            raise ConfigError(f"design.kind = {design!r}: choose from {', '.join(DESIGNS)}")
        raw_fields = data.get("fields")
        if not isinstance(raw_fields, list) or not raw_fields:
            raise ConfigError("sweep: give at least one [[fields]] entry")
        fields = tuple(_field(f, i, design) for i, f in enumerate(raw_fields))
        paths = [f.path for f in fields]
        if len(set(paths)) != len(paths):
            raise ConfigError(f"sweep: a field is swept twice ({', '.join(paths)})")
        conds = data.get("conditions", [])
        if isinstance(conds, str):
            conds = [conds]
        spec = cls(
            experiment=experiment,
            fields=fields,
            base=_typed(data.get("base", "packaged"), str, "base"),
            design=design,
            n=(_count(design_table.get("n"), "design.n") or 0) if design != "grid" else 0,
            design_seed=_count(design_table.get("seed", 0), "design.seed", 0) or 0,
            conditions=tuple(str(c) for c in conds),
            trials=_count(data.get("trials"), "trials"),
            targets=_count(data.get("targets"), "targets"),
            seed=_count(data.get("seed"), "seed", 0),
            content=json.loads(json.dumps(data)),
            root=None if root is None else Path(root),
        )
        return spec.checked()

    def checked(self) -> SweepSpec:
        """The spec with its conditions in canonical form, or `ConfigError`."""
        conds = self.conditions
        if self.experiment == "reach":
            from .reaching import conditions

            try:
                conds = conditions(list(conds)) if conds and list(conds) != ["all"] else ()
            except InvalidInput as exc:
                raise ConfigError(f"sweep: conditions: {exc}") from None
            for f in self.fields:
                if f.path == "targets" or f.path.startswith("targets."):
                    raise ConfigError(
                        f"sweep: field {f.path} changes the targets, which are drawn once for every point; "
                        "set trials, targets and seed in the sweep file instead"
                    )
        elif self.experiment == "pendulum":
            from .pendulum_study import CASES

            bad = [c for c in conds if c not in CASES]
            if bad:
                raise ConfigError(f"sweep: unknown pendulum case(s) {', '.join(bad)}; choose from {', '.join(CASES)}")
        elif conds:
            raise ConfigError("sweep: the circuit test has no conditions")
        unused = {"trials": self.trials, "targets": self.targets}
        if self.experiment == "pendulum":
            unused["seed"] = self.seed
        if self.experiment != "reach":
            given = [k for k, v in unused.items() if v is not None]
            if given:
                raise ConfigError(f"sweep: {', '.join(given)} do not apply to the {self.experiment} experiment")
        return dataclasses.replace(self, conditions=tuple(conds))

    def with_overrides(
        self,
        trials: int | None = None,
        targets: int | None = None,
        seed: int | None = None,
        conditions: Sequence[str] | None = None,
    ) -> SweepSpec:
        """The spec with the given settings changed (None keeps one): the CLI's flags."""
        changes: dict[str, Any] = {
            k: v for k, v in (("trials", trials), ("targets", targets), ("seed", seed)) if v is not None
        }
        if conditions:
            changes["conditions"] = tuple(conditions)
        return dataclasses.replace(self, **changes).checked() if changes else self

    def to_dict(self) -> dict[str, Any]:
        """The effective settings (after overrides), as plain values."""
        return {
            "experiment": self.experiment,
            "base": self.base,
            "design": {"kind": self.design, "n": self.n, "seed": self.design_seed},
            "fields": [{"path": f.path, "values": list(f.values), "range": f.range} for f in self.fields],
            "conditions": list(self.all_conditions()),
            "trials": self.trials,
            "targets": self.targets,
            "seed": self.seed,
        }

    # -------------------------------------------------------------- points

    def all_conditions(self) -> tuple[str, ...]:
        """The conditions (reach), cases (pendulum) or `("rig",)` (circuit test) of each point."""
        if self.conditions:
            return self.conditions
        if self.experiment == "reach":
            from .reaching import CONDITIONS

            return CONDITIONS
        if self.experiment == "pendulum":
            from .pendulum_study import CASES

            return CASES
        return ("rig",)

    def base_setup(self) -> Any:
        """The base set-up, with the sweep's trials, targets and seed applied."""
        cls = EXPERIMENTS[self.experiment]
        if self.base == "packaged":
            setup = cls.default()
        else:
            path = Path(self.base)
            if not path.is_absolute() and self.root is not None:
                path = self.root / path
            setup = cls.from_toml(path)
        if self.experiment == "reach":
            from .reaching import with_targets

            return with_targets(setup, trials=self.trials, per_trial=self.targets, seed=self.seed)
        if self.experiment == "circuit-test" and self.seed is not None:
            return setup.replace({"sweep.seed": self.seed})
        return setup

    def points(self, base: Any = None) -> list[dict[str, Any]]:
        """Every point's swept values, `{path: value}`, in order."""
        base = self.base_setup() if base is None else base
        if self.design == "grid":
            combos = itertools.product(*(f.values for f in self.fields))
            return [{f.path: _coerce(base, f.path, v) for f, v in zip(self.fields, c, strict=True)} for c in combos]
        rng = np.random.default_rng(self.design_seed)
        k = len(self.fields)
        if self.design == "random":
            u = rng.random((self.n, k))
        else:  # latin hypercube: one point in each of n equal strata per field
            u = np.column_stack([(rng.permutation(self.n) + rng.random(self.n)) / self.n for _ in range(k)])
        lo = np.array([f.range[0] for f in self.fields])  # type: ignore[index]
        hi = np.array([f.range[1] for f in self.fields])  # type: ignore[index]
        x = lo + u * (hi - lo)
        return [
            {f.path: _coerce(base, f.path, v, rounding=True) for f, v in zip(self.fields, row, strict=True)}
            for row in x
        ]


def resolve(path: str | os.PathLike[str]) -> Path:
    """`path`, or the packaged study of that name when no such file exists."""
    p = Path(path)
    if p.exists():
        return p
    if p.parent == Path(".") and f"sweeps/{p.stem}" in _core.PACKAGED:
        return p.stem  # type: ignore[return-value]
    raise ConfigError(f"no sweep file {path}")


def packaged_studies() -> list[str]:
    """Names of the packaged sweep files (experiments/sweeps/)."""
    return sorted(n.split("/", 1)[1] for n in _core.PACKAGED if n.startswith("sweeps/"))


def _known(table: dict[str, Any], keys: Sequence[str], where: str) -> None:
    unknown = [k for k in table if k not in keys]
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; allowed: {', '.join(keys)}")


def _typed(value: Any, kind: type, name: str) -> Any:
    if not isinstance(value, kind):
        raise ConfigError(f"sweep: {name} = {value!r}: must be a {kind.__name__}")
    return value


def _count(value: Any, name: str, least: int = 1) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < least:
        raise ConfigError(f"sweep: {name} = {value!r}: must be an integer >= {least}")
    return int(value)


def _numbers(value: Any, n: int, name: str) -> list[float]:
    ok = (
        isinstance(value, list)
        and len(value) == n
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    )
    if not ok or not all(math.isfinite(v) for v in value):
        raise ConfigError(f"{name} = {value!r}: must be {n} finite numbers")
    return [float(v) for v in value]


def _field(entry: Any, i: int, design: str) -> SweepField:
    """One `[[fields]]` entry, checked."""
    if not isinstance(entry, dict):
        raise ConfigError(f"fields[{i}]: must be a table with path = ... and its values")
    where = f"fields[{i}]" + (f" ({entry['path']})" if isinstance(entry.get("path"), str) else "")
    _known(entry, FIELD_KEYS, where)
    path = entry.get("path")
    if not isinstance(path, str) or not path:
        raise ConfigError(f'{where}: path must name a set-up field, e.g. path = "damper.circuit.n_d"')
    given = [k for k in ("values", "linspace", "logspace", "range") if k in entry]
    if design == "grid":
        if len(given) != 1 or given[0] == "range":
            raise ConfigError(f"{where}: a grid field needs exactly one of values, linspace or logspace")
        kind = given[0]
        if kind == "values":
            values = entry["values"]
            if not isinstance(values, list) or not values:
                raise ConfigError(f"{where}: values must be a non-empty list")
            return SweepField(path, tuple(values))
        lo, hi, n = _numbers(entry[kind], 3, f"{where}: {kind}")
        if n < 1 or not float(n).is_integer():
            raise ConfigError(f"{where}: {kind} = [lo, hi, n] needs an integer n >= 1")
        if kind == "logspace" and not (lo > 0 and hi > 0):
            raise ConfigError(
                f"{where}: logspace = [lo, hi, n] needs lo, hi > 0 (the values themselves, not exponents)"
            )
        grid = np.linspace(lo, hi, int(n)) if kind == "linspace" else np.geomspace(lo, hi, int(n))
        return SweepField(path, tuple(float(v) for v in grid))
    if given != ["range"]:
        raise ConfigError(f"{where}: a {design} design needs range = [lo, hi] (and nothing else) for every field")
    lo, hi = _numbers(entry["range"], 2, f"{where}: range")
    if not lo <= hi:
        raise ConfigError(f"{where}: range = [{lo}, {hi}] needs lo <= hi")
    return SweepField(path, (), (lo, hi))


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


# ------------------------------------------------------------------ points to run


@dataclass(frozen=True)
class PointTask:
    """What a worker needs to run one point: plain values only (it pickles anywhere)."""

    experiment: str
    index: int
    values: dict[str, Any]
    setup: dict[str, Any]
    conditions: tuple[str, ...]
    targets: np.ndarray | None
    key: str


def plan_points(spec: SweepSpec) -> list[PointTask]:
    """Every point's task, each set-up built and validated before anything runs. For the
    reaching experiment the targets are drawn once, from the base set-up's sampler, and
    shared by every point."""
    base = spec.base_setup()
    conds = spec.all_conditions()
    targets = None
    extra = f"sweep|{spec.experiment}|{','.join(conds)}|{_core.__version__}"
    if spec.experiment == "reach":
        from .reaching import draw_targets, targets_array

        targets = targets_array(draw_targets(base))
        digest = hashlib.sha256(np.ascontiguousarray(targets).tobytes()).hexdigest()
        extra += f"|{targets.shape}|{digest}"
    tasks = []
    for i, values in enumerate(spec.points(base)):
        try:
            setup = base.replace(values)
        except (ConfigError, ValueError, TypeError) as exc:
            raise ConfigError(f"sweep point {i} ({describe(values)}): {exc}") from None
        tasks.append(PointTask(spec.experiment, i, values, setup.to_dict(), conds, targets, setup.settings_key(extra)))
    return tasks


def describe(values: dict[str, Any]) -> str:
    return ", ".join(f"{k} = {v!r}" for k, v in values.items())


def run_point(task: PointTask, jobs: int = 0) -> list[dict[str, Any]]:
    """One point's rows (one per condition): metrics, wall time, and `error` (None, or
    the message of the failure, which does not stop the sweep)."""
    setup = EXPERIMENTS[task.experiment].from_dict(task.setup)
    run: Any = {"reach": _reach_rows, "pendulum": _pendulum_rows, "circuit-test": _circuit_rows}[task.experiment]
    return run(setup, task, jobs)


def run_chunk(tasks: list[PointTask], jobs: int = 1) -> list[tuple[int, list[dict[str, Any]]]]:
    """A Dask task: several points, one after another."""
    return [(t.index, run_point(t, jobs)) for t in tasks]


def _empty_row(experiment: str, condition: str, key: str) -> dict[str, Any]:
    row: dict[str, Any] = {"condition": condition}
    row.update({c: (0 if c in INT_COLUMNS else None if c in TEXT_COLUMNS else math.nan) for c in METRICS[experiment]})
    row.update({"wall_s": math.nan, "settings_key": key, "error": None})
    return row


def _failure(exc: Exception) -> str:
    return f"{type(exc).__name__}: {exc}"


def _reach_rows(setup: ReachSetup, task: PointTask, jobs: int) -> list[dict[str, Any]]:
    from .analysis import table1
    from .reaching import reach, targets_frame

    assert task.targets is not None
    table = targets_frame(task.targets)
    rows = []
    for cond in task.conditions:
        row = _empty_row("reach", cond, task.key)
        t0 = time.perf_counter()
        try:
            res = reach(setup, cond, target_table=table, jobs=jobs)
            t1 = table1({cond: res.trials}, {cond: res.movements}).iloc[0]
            row.update({c: (int(t1[c]) if c in INT_COLUMNS else float(t1[c])) for c in REACH_METRICS})
            counts = res.movements["status"].value_counts()
            row.update({f"status_{s}": int(counts.get(s, 0)) for s in _core.STATUSES})
        except Cancelled:
            raise
        except Exception as exc:
            row["error"] = _failure(exc)
        row["wall_s"] = time.perf_counter() - t0
        rows.append(row)
    return rows


def _pendulum_rows(setup: PendulumSetup, task: PointTask, jobs: int) -> list[dict[str, Any]]:
    from .pendulum_study import pendulum

    t0 = time.perf_counter()
    try:
        table = pendulum(setup, cases=task.conditions, jobs=jobs).table.set_index("case")
    except Cancelled:
        raise
    except Exception as exc:
        rows = [_empty_row("pendulum", c, task.key) | {"error": _failure(exc)} for c in task.conditions]
    else:
        rows = []
        for case in task.conditions:
            r = table.loc[case]
            row = _empty_row("pendulum", case, task.key)
            row.update(
                {
                    c: (r[c] if c in TEXT_COLUMNS else int(r[c]) if c in INT_COLUMNS else float(r[c]))
                    for c in PENDULUM_METRICS
                }
            )
            rows.append(row)
    wall = time.perf_counter() - t0
    return [r | {"wall_s": wall} for r in rows]


def _circuit_rows(setup: CircuitSetup, task: PointTask, jobs: int) -> list[dict[str, Any]]:
    from .circuit import circuit_test

    row = _empty_row("circuit-test", "rig", task.key)
    t0 = time.perf_counter()
    try:
        t = circuit_test(setup).table
        d_scale = float(t["d_theory"].abs().max()) or 1.0
        p_scale = float(t["P0_theory"].abs().max()) or 1.0
        row["d_hat_rel_err"] = float((t["d_hat_mean"] - t["d_theory"]).abs().mean() / d_scale)
        row["P0_hat_rel_err"] = float((t["P0_hat_mean"] - t["P0_theory"]).abs().mean() / p_scale)
        row["P0_true_rel_err"] = float((t["P0_true_mean"] - t["P0_theory"]).abs().mean() / p_scale)
    except Cancelled:
        raise
    except Exception as exc:
        row["error"] = _failure(exc)
    row["wall_s"] = time.perf_counter() - t0
    return [row]


# ------------------------------------------------------------------ executors


def chunk_size(tasks: Sequence[PointTask], workers: int) -> int:
    """Points per Dask task: enough for `TASK_SECONDS` of estimated work, but no more
    than an even share of the points per worker."""
    if not tasks:
        return 1
    t = tasks[0]
    units = len(t.conditions) * (t.targets.size if t.targets is not None else 1)
    per_point = units * UNIT_SECONDS[t.experiment]
    wanted = math.ceil(TASK_SECONDS / per_point)
    return max(1, min(wanted, math.ceil(len(tasks) / max(workers, 1))))


def run_local(tasks: Sequence[PointTask], jobs: int, done: Callable[[int, list[dict[str, Any]]], None]) -> None:
    """One point after another; each point's trials in parallel in the core (`jobs`)."""
    for t in tasks:
        done(t.index, run_point(t, jobs))


def run_dask(
    tasks: Sequence[PointTask],
    jobs: int,
    done: Callable[[int, list[dict[str, Any]]], None],
    client: Any = None,
    scheduler: str | None = None,
    workers: int | None = None,
    chunk: int | None = None,
) -> dict[str, Any]:
    """Chunks of points on a Dask cluster: `client`, or a new client of `scheduler`
    (`tcp://host:8786`), or of a `LocalCluster` of `workers` processes started here.
    Each chunk's rows reach `done` as the chunk finishes; a chunk lost with its worker is
    rerun (`retries=2`). Returns what ran it (for the manifest)."""
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise InvalidInput("the dask executor needs dask.distributed: pip install 'regendamp[dask]'") from exc
    owned: list[Any] = []
    if client is None:
        if scheduler is not None:
            client = Client(scheduler)
        else:
            cluster = LocalCluster(
                n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True, dashboard_address=None
            )
            owned.append(cluster)
            client = Client(cluster)
        owned.insert(0, client)
    try:
        n_workers = len(client.scheduler_info()["workers"]) or (workers or 1)
        size = chunk or chunk_size(tasks, n_workers)
        chunks = [list(tasks[i : i + size]) for i in range(0, len(tasks), size)]
        futures = client.map(run_chunk, chunks, jobs=jobs or 1, retries=2, pure=False)
        try:
            for fut in as_completed(futures):
                for index, rows in fut.result():
                    done(index, rows)
        except BaseException:
            client.cancel(futures)
            raise
        return {
            "scheduler": client.scheduler.address,
            "workers": n_workers,
            "chunk_points": size,
            "chunks": len(chunks),
        }
    finally:
        for thing in owned:
            thing.close()


# ------------------------------------------------------------------ the table


def frame(tasks: Sequence[PointTask], rows: dict[int, list[dict[str, Any]]], spec: SweepSpec) -> pd.DataFrame:
    """sweep.parquet's table: point, swept values, condition, metrics, wall_s,
    settings_key, error; in point and condition order, with fixed dtypes."""
    paths = [f.path for f in spec.fields]
    records = [{"point": t.index, **t.values, **r} for t in tasks for r in rows[t.index]]
    cols = ["point", *paths, "condition", *METRICS[spec.experiment], "wall_s", "settings_key", "error"]
    df = pd.DataFrame.from_records(records, columns=cols)
    for c in cols:
        if c in paths:
            vals = [t.values[c] for t in tasks]
            if any(isinstance(v, str) for v in vals) or not all(isinstance(v, int | float) for v in vals):
                df[c] = df[c].map(lambda v: v if isinstance(v, str) else json.dumps(v)).astype(object)
            else:
                df[c] = df[c].astype("int64" if all(isinstance(v, int) for v in vals) else "float64")
        elif c in INT_COLUMNS:
            df[c] = df[c].astype("int64")
        elif c not in TEXT_COLUMNS:
            df[c] = df[c].astype("float64")
    return _plain_text(df)


def _plain_text(df: pd.DataFrame) -> pd.DataFrame:
    """Text columns as Python objects with None for missing (the same whether the table was
    just built or read back from parquet)."""
    for c in df.columns:
        if not pd.api.types.is_numeric_dtype(df[c]) and not pd.api.types.is_bool_dtype(df[c]):
            df[c] = pd.Series([v if isinstance(v, str) else None for v in df[c]], index=df.index, dtype=object)
    return df


def units(spec: SweepSpec) -> dict[str, str]:
    """`{column: unit}` of sweep.parquet for this sweep (swept fields in the set-up's units)."""
    out = {"point": "—", **{f.path: "set-up field" for f in spec.fields}, "condition": "—"}
    if spec.experiment == "reach":
        out.update({c: u for c, u in columns.units("sweep.parquet").items() if c in METRICS["reach"]})
        out.update({c: "1" for c in STATUS_COLUMNS})
    elif spec.experiment == "pendulum":
        out.update({c: u for c, u in columns.units("pendulum.csv").items() if c in PENDULUM_METRICS})
    else:
        out.update({c: "1" for c in CIRCUIT_METRICS})
    out.update({"wall_s": "s", "settings_key": "—", "error": "—"})
    return out


def sweep_key(spec: SweepSpec, tasks: Sequence[PointTask]) -> str:
    """A digest of the whole sweep: its settings and every point's settings key."""
    text = json.dumps(
        {"spec": spec.to_dict(), "keys": [t.key for t in tasks], "fields": [t.values for t in tasks]},
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:32]


class Cache:
    """Finished points, one small parquet file per point named by its settings key."""

    def __init__(self, folder: Path | None) -> None:
        self.folder = folder

    def _path(self, key: str) -> Path:
        assert self.folder is not None
        return self.folder / f"{key}.parquet"

    def load(self, key: str) -> list[dict[str, Any]] | None:
        if self.folder is None:
            return None
        p = self._path(key)
        if not p.exists():
            return None
        try:
            rows = pd.read_parquet(p).to_dict("records")
        except Exception:  # a damaged entry: recompute the point
            p.unlink(missing_ok=True)
            return None
        return [{k: (None if k in TEXT_COLUMNS and not isinstance(v, str) else v) for k, v in r.items()} for r in rows]

    def save(self, key: str, rows: list[dict[str, Any]]) -> None:
        if self.folder is None:
            return
        from .results import atomic_path

        self.folder.mkdir(parents=True, exist_ok=True)
        with atomic_path(self._path(key)) as tmp:
            df = pd.DataFrame(rows)
            df["error"] = df["error"].astype(object)
            df.to_parquet(tmp, index=False)


# ------------------------------------------------------------------ the sweep


def sweep(
    spec: SweepSpec | dict[str, Any] | str | os.PathLike[str],
    executor: str = "local",
    client: Any = None,
    jobs: int = 0,
    out: Path | str | None = None,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    chunk: int | None = None,
    progress: Progress | None = None,
    formats: tuple[str, ...] = ("png",),
) -> pd.DataFrame:
    """Run a design study: every point of `spec` under each of its conditions.

    Parameters
    ----------
    spec
        A `SweepSpec`, a sweep file's content (dict) or the path of a sweep file.
    executor
        "local" (points one after another, each point's trials in parallel in the core) or
        "dask" (chunks of points on a cluster).
    client
        A `dask.distributed.Client` to use (dask executor); else `scheduler` or `workers`.
    jobs
        Core threads per point (0: all cores locally; 1 per worker with Dask). The
        numbers do not depend on it.
    out
        Output folder for sweep.parquet, sweep.json, the figures and the point cache
        (`.sweep-cache/`); None runs in memory and writes nothing.
    scheduler, workers
        Dask: the address of a running scheduler, or the number of worker processes of a
        `LocalCluster` started for this sweep (default: one per core).
    chunk
        Points per Dask task (default: enough for about 0.5 s of work).
    progress
        `progress(done, total)`, called with the number of finished points.
    formats
        Figure formats (png, pdf, svg).

    Returns
    -------
    pandas.DataFrame
        sweep.parquet's table, one row per point × condition (docs/columns.md).

    Raises
    ------
    ConfigError
        A malformed sweep file or an invalid point (named), before anything runs.
    Cancelled
        Interrupted (Ctrl-C); with `out`, finished points are kept and a rerun resumes.
    """
    from .results import metadata, now, prepare_output_dir

    if not isinstance(spec, SweepSpec):
        spec = SweepSpec.from_dict(spec) if isinstance(spec, dict) else SweepSpec.from_toml(spec)
    if executor not in ("local", "dask"):
        raise InvalidInput(f"unknown executor {executor!r}; choose local or dask")
    started = now()
    tasks = plan_points(spec)
    key = sweep_key(spec, tasks)
    out = None if out is None else prepare_output_dir(Path(out))
    if out is not None:
        done_table = _finished(out, key)
        if done_table is not None:
            if progress is not None:
                progress(len(tasks), len(tasks))
            return done_table
    cache = Cache(None if out is None else out / CACHE_DIR)
    rows: dict[int, list[dict[str, Any]]] = {}
    for t in tasks:
        cached = cache.load(t.key)
        if cached is not None:
            rows[t.index] = cached
    pending = [t for t in tasks if t.index not in rows]
    by_index = {t.index: t for t in tasks}

    def finished(index: int, point_rows: list[dict[str, Any]]) -> None:
        cache.save(by_index[index].key, point_rows)
        rows[index] = point_rows
        if progress is not None:
            progress(len(rows), len(tasks))

    if progress is not None:
        progress(len(rows), len(tasks))
    ran: dict[str, Any] = {"executor": executor, "jobs": jobs}
    try:
        if not pending:
            pass
        elif executor == "local":
            run_local(pending, jobs, finished)
        else:
            ran.update(run_dask(pending, jobs, finished, client, scheduler, workers, chunk))
    except (KeyboardInterrupt, Cancelled):
        where = (
            f"they are kept in {cache.folder} and a rerun resumes from there"
            if out is not None
            else "nothing was kept (no output folder)"
        )
        raise Cancelled(f"sweep interrupted: {len(rows)} of {len(tasks)} points had finished; {where}") from None
    table = frame(tasks, rows, spec)
    if out is not None:
        meta = metadata("sweep", {"sweep": spec.content, "effective": spec.to_dict(), **ran}, spec.seed, started)
        meta["sweep_key"] = key
        meta["points"] = [{"point": t.index, "values": t.values, "settings_key": t.key} for t in tasks]
        meta["resumed_points"] = len(tasks) - len(pending)
        meta["errors"] = int(table["error"].notna().sum())
        meta["units"] = {"sweep.parquet": units(spec)}
        write(out, table, spec, meta, formats)
    return table


def _finished(out: Path, key: str) -> pd.DataFrame | None:
    """The table of a finished sweep with the same key in `out`, or None."""
    try:
        meta = json.loads((out / "sweep.json").read_text())
        if meta.get("sweep_key") != key:
            return None
        return _plain_text(pd.read_parquet(out / "sweep.parquet"))
    except Exception:
        return None


def write(
    out: Path, table: pd.DataFrame, spec: SweepSpec, meta: dict[str, Any], formats: tuple[str, ...] = ("png",)
) -> list[Path]:
    """sweep.parquet, the figures and sweep.json (written last: it marks the sweep done)."""
    from . import plots
    from .results import transaction

    paths = [f.path for f in spec.fields]
    metrics = FIGURE_METRICS[spec.experiment]
    labels = {m: f"{m} ({u})" for m, u in units(spec).items()}
    with transaction(out) as tx:
        table.to_parquet(tx.path("sweep.parquet"), index=False)
        ok = table[table["error"].isna()]
        names = ["sweep.parquet"]
        if len(paths) == 1:
            plots.sweep_lines_figure(ok, paths[0], metrics, labels, {f: tx.path(f"sweep_metrics.{f}") for f in formats})
            names += [f"sweep_metrics.{f}" for f in formats]
        elif len(paths) == 2 and spec.design == "grid":
            for m in metrics:
                plots.sweep_heatmap_figure(
                    ok, paths[0], paths[1], m, labels[m], {f: tx.path(f"sweep_heatmap_{m}.{f}") for f in formats}
                )
                names += [f"sweep_heatmap_{m}.{f}" for f in formats]
        if spec.experiment in PARETO:
            x, y = PARETO[spec.experiment]
            plots.sweep_pareto_figure(ok, x, y, paths, labels, {f: tx.path(f"sweep_pareto.{f}") for f in formats})
            names += [f"sweep_pareto.{f}" for f in formats]
    with transaction(out) as tx:
        tx.json(meta, "sweep.json")
    return [out / n for n in [*names, "sweep.json"]]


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
