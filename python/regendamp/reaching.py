"""The consecutive-reaching experiment (paper §V, docs/MODEL.md §4–§5).

Targets are drawn once per seed (the same for every condition). Each condition's trials
run in parallel inside the Rust core. `reach()` runs in memory and returns a
`ReachResult`; `ReachResult.save()` writes exactly the files of `regendamp reach`. With a
`cache` folder, finished trials are kept when a run is interrupted, and a rerun with the
same settings resumes from them.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import _core, columns
from ._core import ReachSetup
from .errors import Cancelled, InvalidInput
from .results import atomic_path, deferred_interrupts, metadata, now, stale_report, transaction
from .worker import run_in_worker

#: The four conditions (paper §V-C), in the core's order.
CONDITIONS: tuple[str, ...] = tuple(_core.CONDITIONS)


def check_setup(setup: Any, kind: type | tuple[type, ...]) -> None:
    """`InvalidInput` unless `setup` is a `kind` (a ReachSetup, PendulumSetup, …)."""
    if not isinstance(setup, kind):
        kinds = kind if isinstance(kind, tuple) else (kind,)
        raise InvalidInput(f"expected a {' or '.join(k.__name__ for k in kinds)}, got {type(setup).__name__}")


def check_jobs(jobs: Any) -> int:
    """Worker threads: an integer in [0, the core's maximum] (0 = all cores)."""
    if isinstance(jobs, bool) or not isinstance(jobs, int | np.integer) or not 0 <= jobs <= _core.MAX_THREADS:
        raise InvalidInput(f"jobs must be an integer in [0, {_core.MAX_THREADS}] (0 = all cores), got {jobs!r}")
    return int(jobs)


def check_condition(name: str) -> str:
    """The condition's canonical name (case-insensitive), or `InvalidInput`."""
    c = str(name).upper()
    if c not in CONDITIONS:
        raise InvalidInput(f"unknown condition {name!r}; choose from {', '.join(CONDITIONS)} or all")
    return c


def conditions(name: str | Sequence[str]) -> tuple[str, ...]:
    """`"all"`, one name, or several, as canonical names."""
    if isinstance(name, str):
        return CONDITIONS if name.lower() == "all" else (check_condition(name),)
    chosen = tuple(check_condition(n) for n in name)
    if not chosen:
        raise InvalidInput(f"no condition given; choose from {', '.join(CONDITIONS)} or all")
    return chosen


def with_targets(
    setup: ReachSetup,
    trials: int | None = None,
    per_trial: int | None = None,
    seed: int | None = None,
    s_min: float | None = None,
) -> ReachSetup:
    """`setup` with the given `[targets]` fields changed (None keeps a field)."""
    changes = {
        f"targets.{k}": v
        for k, v in (("trials", trials), ("per_trial", per_trial), ("seed", seed), ("s_min", s_min))
        if v is not None
    }
    return setup.replace(changes) if changes else setup


# ------------------------------------------------------------------ targets

TARGET_COLUMNS = ["trial", "movement", "target"]


def draw_targets(setup: ReachSetup) -> pd.DataFrame:
    """Targets of every trial (docs/MODEL.md §5), long format `trial, movement, target`."""
    return targets_frame(_core.draw_targets(setup))


def targets_frame(arr: np.ndarray, trial_ids: Sequence[int] | None = None) -> pd.DataFrame:
    trials, n = arr.shape
    ids = np.arange(trials) if trial_ids is None else np.asarray(trial_ids)
    return pd.DataFrame({"trial": np.repeat(ids, n), "movement": np.tile(np.arange(n), trials), "target": arr.ravel()})


def read_targets(path: Path, setup: ReachSetup | None = None) -> pd.DataFrame:
    """Read a `trial, movement, target` file (e.g. a hardware session's targets). With a
    set-up, every target must lie where its joint can rest (within `bounds.u1`)."""
    try:
        df = pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InvalidInput(f"cannot read targets file {path}: {exc}") from exc
    missing = set(TARGET_COLUMNS) - set(df.columns)
    if missing:
        raise InvalidInput(f"targets file {path} lacks column(s) {', '.join(sorted(missing))}")
    df = df[TARGET_COLUMNS]
    for c in ("trial", "movement"):
        if not pd.api.types.is_integer_dtype(df[c]):
            raise InvalidInput(f"targets file {path}: column {c} must hold integers")
    if not pd.api.types.is_numeric_dtype(df["target"]) or not np.isfinite(df["target"].to_numpy(dtype=float)).all():
        raise InvalidInput(f"targets file {path} holds non-numeric or non-finite targets")
    df = df.sort_values(["trial", "movement"]).reset_index(drop=True)
    if len(df) == 0:
        raise InvalidInput(f"targets file {path} holds no targets")
    if len(df) > _core.MAX_MOVEMENTS:
        raise InvalidInput(f"targets file {path} holds {len(df)} movements; at most {_core.MAX_MOVEMENTS} fit one run")
    counts = df.groupby("trial")["movement"].apply(list)
    n = len(counts.iloc[0])
    for trial, moves in counts.items():
        if moves != list(range(n)):
            raise InvalidInput(f"targets file {path}: trial {trial} must list movements 0…{n - 1} once each")
    if setup is not None:
        lo, hi = setup["bounds.u1"]
        bad = df[(df["target"] < lo) | (df["target"] > hi)]
        if len(bad):
            r = bad.iloc[0]
            raise InvalidInput(
                f"targets file {path}: target {r['target']} (trial {r['trial']}, movement {r['movement']}) "
                f"lies outside bounds.u1 = [{lo}, {hi}], where the joint cannot rest"
            )
    return df


def targets_array(df: pd.DataFrame) -> np.ndarray:
    trials = df["trial"].nunique()
    return df["target"].to_numpy(dtype=float).reshape(trials, -1)


def trial_ids(df: pd.DataFrame) -> np.ndarray:
    return df["trial"].drop_duplicates().to_numpy()


# ------------------------------------------------------------------ columns

MOVEMENT_COLUMNS = [
    "trial",
    "movement",
    "target",
    "q_start",
    "settling_time",
    "settled",
    "overshoot",
    "E_in",
    "E_in_pos",
    "E_rege",
    "final_error",
    "J",
    "iterations",
    "status",
    "solve_ms",
    "mode",
    "replans",
    "replan_ms_mean",
    "replan_ms_max",
    "replan_iterations_mean",
    "replan_failures",
]
TRIAL_COLUMNS = ["trial", "settling_time", "settled_share", "overshoot", "E_in", "E_in_pos", "E_rege"]
TRAJ_COLUMNS = [
    "trial",
    "movement",
    "t",
    "q",
    "qdot",
    "qddot",
    "theta1",
    "theta2",
    "u1",
    "u2",
    "u3",
    "d",
    "P_rege",
    "P_in1",
    "P_in2",
    "E_rege_acc",
]
# `t` is the time within the movement; `E_rege_acc` the regenerated energy accumulated
# within the movement up to `t` (from the integrator's quadrature, not a grid sum).
#: Columns that depend on the machine's speed, not on the inputs.
TIMING_COLUMNS = ("solve_ms", "replan_ms_mean", "replan_ms_max")


def output_files(out: Path, condition: str) -> dict[str, Path]:
    out = Path(out)
    return {
        "movements": out / f"reach_{condition}_movements.csv",
        "trials": out / f"reach_{condition}_trials.csv",
        "traj": out / f"reach_{condition}_traj.parquet",
        "meta": out / f"reach_{condition}.json",
    }


def run_key(setup: ReachSetup, targets: np.ndarray) -> str:
    """What every file of one reach run shares: the set-up, the targets, the core's version.
    A results folder holds the files of one run key at a time."""
    digest = hashlib.sha256(np.ascontiguousarray(targets, dtype=float).tobytes()).hexdigest()
    return setup.settings_key(f"run|{targets.shape}|{digest}|{_core.__version__}")


def reach_files(out: Path) -> list[Path]:
    """Every reach result file in `out` (targets and all conditions')."""
    out = Path(out)
    names = ["targets.csv", "targets.json"] + [p.name for c in CONDITIONS for p in output_files(out, c).values()]
    return [out / n for n in names if (out / n).exists()]


def foreign_reach_files(out: Path, key: str) -> list[Path]:
    """The reach files in `out` that belong to another run than `key` (or to none known).
    If any does, every reach file is foreign to a run of `key`."""
    files = reach_files(out)
    mine = all(_manifest_run_key(p) == key for p in files if p.suffix == ".json")
    # A table without its manifest cannot be vouched for.
    orphan = any(not p.with_name(_manifest_name(p)).exists() for p in files if p.suffix != ".json")
    return [] if mine and not orphan else files


def _manifest_name(table: Path) -> str:
    if table.name.startswith("targets"):
        return "targets.json"
    return f"reach_{table.name.split('_')[1]}.json"


def _manifest_run_key(path: Path) -> str | None:
    try:
        key = json.loads(path.read_text())["parameters"]["run_key"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return key if isinstance(key, str) else None


def clear_reach_files(out: Path) -> None:
    """Remove every reach result file and the resume cache (replacing another run). If
    anything but a file stands at one of their names, nothing is removed."""
    blocked = [p for p in reach_files(out) if not p.is_file()]
    if blocked:
        raise InvalidInput(f"cannot replace {blocked[0]}: it is not a file; move it away first")
    with deferred_interrupts():
        for p in reach_files(out):
            p.unlink(missing_ok=True)
        shutil.rmtree(Path(out) / CACHE_DIR, ignore_errors=True)


#: Memory one executed sample costs while a condition runs: the core's record (states,
#: controls, energies, observations: ~170 B), its arrays in Python and the tables built from
#: them (~2 × 130 B). Measured peak ≈ 28 kB per 76-sample movement; this rounds up.
BYTES_PER_SAMPLE = 600


def _available_memory() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_fits(setup: ReachSetup, movements: int) -> None:
    """Refuse, before anything runs, a condition whose results would not fit in memory."""
    samples = setup["task.steps"] + 1
    need = movements * samples * BYTES_PER_SAMPLE
    available = _available_memory()
    if available is not None and need > 0.7 * available:
        fit = int(0.7 * available / (samples * BYTES_PER_SAMPLE))
        raise InvalidInput(
            f"{movements} movements of {samples} samples need about {need / 1e9:.1f} GB per condition, "
            f"and {available / 1e9:.1f} GB are available: run at most about {fit} movements at a time "
            "(fewer trials or targets per trial), e.g. split the trials over seeds"
        )


def _claim(out: Path, key: str, force: bool) -> None:
    """Make `out` a folder of run `key`: refuse another run's reach files, or (force)
    remove them all first."""
    foreign = foreign_reach_files(out, key)
    if not foreign:
        return
    if not force:
        names = ", ".join(p.name for p in foreign[:3]) + (" …" if len(foreign) > 3 else "")
        raise InvalidInput(
            f"{out} holds reach results of other settings or targets ({names}); "
            "rerun with --force to replace them all, or use another --out"
        )
    clear_reach_files(out)


def settings_key(setup: ReachSetup, condition: str, targets: np.ndarray) -> str:
    """A digest of everything that determines a condition's results: the set-up, the
    condition, the targets and the core's version."""
    digest = hashlib.sha256(np.ascontiguousarray(targets, dtype=float).tobytes()).hexdigest()
    return setup.settings_key(f"{condition}|{targets.shape}|{digest}|{_core.__version__}")


def _trial_columns(trial: int, r: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """A trial's movement and trajectory columns (arrays), tagged with its id."""
    n = len(r["target"])
    moves: dict[str, Any] = {"trial": np.full(n, trial), "movement": np.arange(n)}
    moves.update({c: np.asarray(r[c]) for c in MOVEMENT_COLUMNS[2:]})
    steps = r["steps"]
    traj: dict[str, Any] = {"trial": np.full(n * steps, trial), "movement": np.repeat(np.arange(n), steps)}
    traj.update({c: r[c] for c in TRAJ_COLUMNS[2:]})
    return moves, traj


def _concat(parts: list[dict[str, Any]], columns: list[str]) -> pd.DataFrame:
    return pd.DataFrame({c: np.concatenate([p[c] for p in parts]) for c in columns})


def summarise_trials(moves: pd.DataFrame) -> pd.DataFrame:
    """Per trial: settling time (capped at the movement's duration when a movement never
    settles), the share of movements that settled and overshoot averaged over movements;
    energies summed."""
    g = moves.groupby("trial", sort=True)
    out = pd.DataFrame(
        {
            "settling_time": g["settling_time"].mean(),
            "settled_share": g["settled"].mean(),
            "overshoot": g["overshoot"].mean(),
            "E_in": g["E_in"].sum(),
            "E_in_pos": g["E_in_pos"].sum(),
            "E_rege": g["E_rege"].sum(),
        }
    ).reset_index()
    return out[TRIAL_COLUMNS]


# ------------------------------------------------------------------ running

ProgressHook = Callable[[int, int], None]


def _run_pending(
    setup: ReachSetup, condition: str, targets: np.ndarray, jobs: int, on_progress: ProgressHook | None
) -> tuple[list[dict[str, Any] | None], bool]:
    """Run trials in the core from a worker thread; on Ctrl-C the core stops after the
    movements under way, and the trials that finished are returned (the rest None)."""
    result, interrupted = run_in_worker(
        f"reach-{condition}",
        lambda control: _core.reach_run(setup, condition, targets, jobs, control),
        targets.size,
        on_progress,
    )
    return result if result is not None else [None] * targets.shape[0], interrupted


@dataclass
class ConditionResult:
    """One condition's movements, per-trial summary and trajectories (the files' tables)."""

    condition: str
    movements: pd.DataFrame
    trials: pd.DataFrame
    trajectories: pd.DataFrame
    settings_key: str
    run_key: str = ""
    started: Any = None
    core_seconds: float = 0.0
    resumed_trials: int = 0
    jobs: int = 0

    def manifest(self, setup: ReachSetup, command: str) -> dict[str, Any]:
        meta = metadata(
            command,
            {
                "condition": self.condition,
                "setup": setup.to_dict(),
                "jobs": self.jobs,
                "settings_key": self.settings_key,
                "run_key": self.run_key,
            },
            setup["targets.seed"],
            self.started or now(),
        )
        meta["units"] = {
            f: columns.units(f)
            for f in (
                f"reach_{self.condition}_movements.csv",
                f"reach_{self.condition}_trials.csv",
                f"reach_{self.condition}_traj.parquet",
            )
        }
        meta["resumed_trials"] = self.resumed_trials
        meta["solver_status_counts"] = self.movements["status"].value_counts().to_dict()
        return meta


def run_condition(
    setup: ReachSetup,
    condition: str,
    targets: pd.DataFrame,
    jobs: int = 0,
    on_progress: ProgressHook | None = None,
    cache: Path | None = None,
) -> ConditionResult:
    """Run one condition over `targets` in memory; with `cache`, resume from trials kept
    by an interrupted run with the same settings, and keep finished ones on Ctrl-C."""
    condition = check_condition(condition)
    arr = targets_array(targets)
    check_fits(setup, arr.size)
    ids = trial_ids(targets)
    key = settings_key(setup, condition, arr)
    started = now()
    folder = None if cache is None else Path(cache) / f"{condition}-{key}"

    def cached(i: int) -> tuple[Path, Path]:
        assert folder is not None
        return folder / f"trial_{i:04d}_movements.parquet", folder / f"trial_{i:04d}_traj.parquet"

    frames: dict[int, tuple[dict[str, Any], dict[str, Any]]] = {}
    if folder is not None and folder.is_dir():
        for i in range(arr.shape[0]):
            mp, tp = cached(i)
            if mp.exists() and tp.exists():
                try:
                    m, t = pd.read_parquet(mp), pd.read_parquet(tp)
                    frames[i] = ({c: m[c].to_numpy() for c in m.columns}, {c: t[c].to_numpy() for c in t.columns})
                except Exception:  # a damaged entry (killed mid-write): recompute the trial
                    mp.unlink(missing_ok=True)
                    tp.unlink(missing_ok=True)
    done = sorted(frames)
    pending = [i for i in range(arr.shape[0]) if i not in frames]
    core_seconds = 0.0
    if pending:
        offset = len(done) * arr.shape[1]

        def hook(k: int, total: int) -> None:
            if on_progress is not None:
                on_progress(offset + k, arr.size)

        t0 = time.perf_counter()
        results, interrupted = _run_pending(setup, condition, arr[pending], jobs, hook)
        core_seconds = time.perf_counter() - t0
        for i, r in zip(pending, results, strict=True):
            if r is not None:
                frames[i] = _trial_columns(int(ids[i]), r)
        if interrupted:
            if folder is None:
                raise Cancelled(f"{condition}: interrupted; {len(frames)} of {arr.shape[0]} trials had finished")
            # Keep what finished, so that a rerun resumes from it.
            folder.mkdir(parents=True, exist_ok=True)
            for i, (m, t) in frames.items():
                mp, tp = cached(i)
                if mp.exists() and tp.exists():
                    continue
                with atomic_path(tp) as tmp:
                    pd.DataFrame(t).to_parquet(tmp, index=False)
                with atomic_path(mp) as tmp:
                    pd.DataFrame(m).to_parquet(tmp, index=False)
            raise Cancelled(
                f"{condition}: interrupted; {len(frames)} of {arr.shape[0]} trials are kept in {folder} "
                "and a rerun with the same settings resumes from there"
            )
    elif on_progress is not None:
        on_progress(arr.size, arr.size)
    order = sorted(frames)
    moves = _concat([frames[i][0] for i in order], MOVEMENT_COLUMNS)
    traj = _concat([frames[i][1] for i in order], TRAJ_COLUMNS)
    return ConditionResult(
        condition,
        moves,
        summarise_trials(moves),
        traj,
        key,
        run_key(setup, arr),
        started,
        core_seconds,
        len(done),
        jobs,
    )


@dataclass
class ReachResult:
    """The result of `reach()`: per condition, the tables of `regendamp reach`'s files.

    `movements`, `trials` and `trajectories` hold every condition's rows (with a leading
    `condition` column when there are several); `result["VSVD"]` is one condition's.
    """

    setup: ReachSetup
    targets: pd.DataFrame
    by_condition: dict[str, ConditionResult]
    targets_source: str = "drawn"
    started: Any = field(default_factory=now)

    def __getitem__(self, condition: str) -> ConditionResult:
        return self.by_condition[check_condition(condition)]

    def _table(self, name: str) -> pd.DataFrame:
        frames = {c: getattr(r, name) for c, r in self.by_condition.items()}
        if len(frames) == 1:
            return next(iter(frames.values()))
        return pd.concat(frames, names=["condition", None]).reset_index(level=0).reset_index(drop=True)

    @property
    def movements(self) -> pd.DataFrame:
        return self._table("movements")

    @property
    def trials(self) -> pd.DataFrame:
        return self._table("trials")

    @property
    def trajectories(self) -> pd.DataFrame:
        return self._table("trajectories")

    def save(self, out: Path | str, command: str = "reach", force: bool = False) -> list[Path]:
        """Write `targets.csv`, `targets.json` and, per condition, its movements, trials,
        trajectories and manifest: exactly what `regendamp reach` writes. A folder that
        holds reach results of another run is refused, or with `force` cleared first."""
        from .results import writing_into

        with writing_into(Path(out)) as folder:
            _claim(folder, run_key(self.setup, targets_array(self.targets)), force)
            paths = [write_targets(self.targets, folder, self.setup, self.targets_source, self.started)]
            for r in self.by_condition.values():
                paths += write_condition(r, self.setup, folder, command)
        return paths


def write_condition(r: ConditionResult, setup: ReachSetup, out: Path, command: str = "reach") -> list[Path]:
    """A condition's four files, all or none."""
    files = output_files(out, r.condition)
    with transaction(out) as tx:
        tx.remove(*stale_report(out, "reach", _report_key(out, setup, r)))
        tx.csv(r.movements, files["movements"].name)
        tx.csv(r.trials, files["trials"].name)
        r.trajectories.to_parquet(tx.path(files["traj"].name), index=False, compression="zstd")
        tx.json(r.manifest(setup, command), files["meta"].name)
    return list(files.values())


def _report_key(out: Path, setup: ReachSetup, r: ConditionResult) -> Any:
    """The reach settings keys a report over this folder would record, after `r`."""
    try:
        recorded = json.loads((Path(out) / "report.json").read_text())["settings_keys"]["reach"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return {**recorded, r.condition: r.settings_key} if isinstance(recorded, dict) else None


def write_targets(
    targets: pd.DataFrame, out: Path, setup: ReachSetup, source: str = "drawn", started: Any = None
) -> Path:
    """`targets.csv` and `targets.json` (seed and sampler settings, or the replayed file)."""
    with transaction(out) as tx:
        tx.csv(targets, "targets.csv")
        params: dict[str, Any] = {"source": source, "run_key": run_key(setup, targets_array(targets))}
        if source == "drawn":
            params["targets"] = setup.to_dict()["targets"]
        meta = metadata("targets", params, setup["targets.seed"] if source == "drawn" else None, started or now())
        meta["units"] = {"targets.csv": columns.units("targets.csv")}
        tx.json(meta, "targets.json")
    return Path(out) / "targets.csv"


def reach(
    setup: ReachSetup,
    condition: str | Sequence[str] = "all",
    *,
    trials: int | None = None,
    targets: int | None = None,
    seed: int | None = None,
    target_table: pd.DataFrame | None = None,
    jobs: int = 0,
    progress: Callable[[str, int, int], None] | None = None,
    cache: Path | None = None,
) -> ReachResult:
    """Consecutive reaching under one or all conditions, in memory.

    Parameters
    ----------
    setup
        The set-up (`ReachSetup.default()` is the paper's).
    condition
        "FSFD", "FSVD", "VSFD", "VSVD" (any case), "all", or a list of them.
    trials, targets, seed
        Override `targets.trials`, `targets.per_trial` and `targets.seed`.
    target_table
        Targets to replay (`trial, movement, target`, as `read_targets` gives) instead
        of drawing them; `trials`, `targets` and `seed` must then be None.
    jobs
        Worker threads in the core (0 = all cores); the results do not depend on it.
    progress
        `progress(condition, done, total)`, called as movements finish.
    cache
        A folder for finished trials of an interrupted run; a rerun resumes from it.

    Returns
    -------
    ReachResult
        `.movements`, `.trials`, `.trajectories` (DataFrames with the files' columns),
        `["VSVD"]` per condition, and `.save(folder)`.
    """
    started = now()
    check_setup(setup, ReachSetup)
    check_jobs(jobs)
    if target_table is not None:
        if any(v is not None for v in (trials, targets, seed)):
            raise InvalidInput("trials, targets and seed describe drawn targets; give them or a target table, not both")
        table = target_table
        source = "replayed"
    else:
        setup = with_targets(setup, trials=trials, per_trial=targets, seed=seed)
        table = draw_targets(setup)
        source = "drawn"
    by: dict[str, ConditionResult] = {}
    for cond in conditions(condition):

        def hook(done: int, total: int, cond: str = cond) -> None:
            if progress is not None:
                progress(cond, done, total)

        by[cond] = run_condition(setup, cond, table, jobs, hook, cache)
    return ReachResult(setup, table, by, source, started)


def prune_cache(cache: Path) -> None:
    """Remove the cache folder of a run once nothing is left in it."""
    if cache.is_dir() and not any(p for p in cache.iterdir() if p.is_dir() and any(p.iterdir())):
        shutil.rmtree(cache, ignore_errors=True)


def run_into(
    out: Path,
    setup: ReachSetup,
    condition: str | Sequence[str],
    table: pd.DataFrame,
    source: str = "drawn",
    jobs: int = 0,
    progress: Callable[[str, int, int], None] | None = None,
    command: str = "reach",
    force: bool = False,
) -> tuple[list[Path], dict[str, ConditionResult]]:
    """What `regendamp reach` does: write the targets, then run each condition (resuming
    from `out/.reach-cache`) and write its files as soon as it is done.

    A folder holds one run's reach files: if it holds another run's (other settings or
    targets), this refuses, or with `force` removes them all first."""
    _claim(out, run_key(setup, targets_array(table)), force)
    cache = Path(out) / CACHE_DIR
    paths = [write_targets(table, out, setup, source)]
    results: dict[str, ConditionResult] = {}
    for cond in conditions(condition):

        def hook(done: int, total: int, cond: str = cond) -> None:
            if progress is not None:
                progress(cond, done, total)

        r = results[cond] = run_condition(setup, cond, table, jobs, hook, cache)
        paths += write_condition(r, setup, out, command)
        # Written: keep one condition's trajectories in memory at a time.
        r.trajectories = r.trajectories.iloc[0:0]
        shutil.rmtree(cache / f"{cond}-{r.settings_key}", ignore_errors=True)
    prune_cache(cache)
    return paths, results


#: Where an interrupted run keeps its finished trials, inside the output folder.
CACHE_DIR = ".reach-cache"
