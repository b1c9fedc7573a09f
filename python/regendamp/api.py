"""The studies as library calls: `rd.sweep(...)`, `rd.robustness(...)` and `rd.energy(...)`,
what the `sweep`, `robustness` and `energy` commands run, in memory or into a results
folder. Every study's base may be given as a name (as a study file's `base` takes) or as a
set-up object (`base=rd.ReachSetup...`, or a content dict's `"base"`), validated alike."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pandas as pd

from .errors import InvalidInput
from .executors import executor as make_executor
from .store import Store
from .studies import energy as en
from .studies import robustness as rb
from .studies import sweep as sw


def _executor(
    executor: str, jobs: int, client: Any, scheduler: str | None, workers: int | None, chunk: int | None
) -> Any:
    from .experiments.base import check_jobs

    check_jobs(jobs)
    if not isinstance(executor, str):
        raise InvalidInput(f"executor must be 'local' or 'dask', got {executor!r}")
    dask = {"scheduler": scheduler, "workers": workers, "client": client, "chunk": chunk}
    return make_executor(executor, jobs=jobs, **dask)


def _spec(spec: Any, what: str) -> Any:
    """A study's source as its loader takes it: a dict (a file's content) or a path."""
    if isinstance(spec, dict | str | os.PathLike):
        return spec if isinstance(spec, dict) else Path(spec)
    raise InvalidInput(f"{what} must be a file path, a packaged study's name or a dict, got {type(spec).__name__}")


def _progress(progress: Any) -> Any:
    if progress is not None and not callable(progress):
        raise InvalidInput(f"progress must be None or a callable progress(stage, done, total), got {progress!r}")
    return progress


def _formats(formats: Any) -> tuple[str, ...]:
    """Figure formats as the commands take them (png always, then the others once)."""
    known = ("png", "pdf", "svg")
    if isinstance(formats, str) or not isinstance(formats, list | tuple):
        raise InvalidInput(f"formats must be a tuple of {', '.join(known)}, got {formats!r}")
    bad = [f for f in formats if f not in known]
    if bad:
        raise InvalidInput(f"formats: {bad[0]!r} is not one of {', '.join(known)}")
    return tuple(dict.fromkeys(["png", *formats]))


def _run_in(out: Path | str | None, fn: Any) -> Any:
    if out is None:
        return fn(None)
    if not isinstance(out, str | os.PathLike):
        raise InvalidInput(f"out must be a folder path or None, got {type(out).__name__}")
    store = Store(out)
    with store.writing():
        return fn(store)


def sweep(
    spec: str | os.PathLike[str] | dict[str, Any],
    executor: str = "local",
    client: Any = None,
    jobs: int = 0,
    out: Path | str | None = None,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    chunk: int | None = None,
    progress: Any = None,
    formats: tuple[str, ...] = ("png",),
    base: Any = None,
) -> pd.DataFrame:
    """Run a design study: every point of a sweep file (a path, a packaged study's name, or
    a file's content as a dict) under each of its conditions.

    Parameters
    ----------
    spec
        The sweep (docs/sweeps.md).
    executor
        "local" (points one after another, each point's trials in parallel in the core) or
        "dask" (chunks of points on a cluster: `client`, `scheduler`, or a `LocalCluster` of
        `workers` processes started for the sweep).
    jobs
        Core threads per point locally (0 = all cores); a Dask worker uses one.
    out
        Output folder for sweep.parquet, sweep.json, sweep.md, the figures and the cache of
        finished points; None runs in memory and writes nothing.
    chunk
        Points per Dask task (default: enough for about 0.5 s of work).
    progress
        `progress(stage, done, total)`, called as tasks finish.
    base
        The set-up every point starts from, instead of the file's `base`: a name (`packaged`,
        a cost variant, an experiment file) or a set-up object of the sweep's experiment.

    Returns
    -------
    pandas.DataFrame
        sweep.parquet's table, one row per point × condition (docs/columns.md); a row that
        failed has its message in `error` and no metrics.
    """
    ex = _executor(executor, jobs, client, scheduler, workers, chunk)
    progress, formats = _progress(progress), _formats(formats)
    s = sw.load(_spec(spec, "spec"), base=base)
    return _run_in(out, lambda store: sw.run(s, store, ex, progress=progress, formats=formats).rows)


def robustness(
    spec: str | os.PathLike[str] | dict[str, Any] = "robustness",
    *,
    trials: int | None = None,
    targets: int | None = None,
    seed: int | None = None,
    executor: str = "local",
    client: Any = None,
    jobs: int = 0,
    out: Path | str | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: Any = None,
    formats: tuple[str, ...] = ("png",),
    base: Any = None,
) -> rb.RobustnessResult:
    """Run a robustness study (default: the packaged one) in memory or into `out`; see
    `sweep` for the executor options and `base`. Returns `.summary` and `.movements`."""
    ex = _executor(executor, jobs, client, scheduler, workers, None)
    progress, formats = _progress(progress), _formats(formats)
    s = rb.load(_spec(spec, "spec"), trials=trials, targets=targets, seed=seed, base=base)
    return _run_in(out, lambda store: rb.run(s, store, ex, progress=progress, formats=formats))


def energy(
    spec: str | os.PathLike[str] | dict[str, Any] = "energy",
    *,
    trials: int | None = None,
    targets: int | None = None,
    seed: int | None = None,
    executor: str = "local",
    client: Any = None,
    jobs: int = 0,
    out: Path | str | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: Any = None,
    formats: tuple[str, ...] = ("png",),
    base: Any = None,
) -> en.EnergyResult:
    """Run an energy-cost study (default: the packaged `experiments/energy.toml`), what
    `regendamp energy` runs, in memory or into `out`; see `sweep` for the executor options
    and `base`. Returns `.table` (energy.parquet's rows, docs/columns.md)."""
    ex = _executor(executor, jobs, client, scheduler, workers, None)
    progress, formats = _progress(progress), _formats(formats)
    s = en.load(_spec(spec, "spec"), trials=trials, targets=targets, seed=seed, base=base)
    return _run_in(out, lambda store: en.run(s, store, ex, progress=progress, formats=formats))
