"""The consecutive-reaching experiment (paper §V, docs/MODEL.md §4–§5).

Targets are drawn once per seed (the same for every condition). Each condition's trials
run in parallel inside the Rust core. `reach()` runs in memory and returns a
`ReachResult`; `ensure()` is what `regendamp reach` and `report` do with a results folder:
the targets and each condition are units of the store (`targets`, `reach_C`), reused when
their key matches, and a condition that is interrupted keeps its finished trials in the
store's cache, from which a rerun with the same settings resumes.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import _core, analysis, schema
from .._core import ReachSetup
from ..cache import Cache
from ..errors import Cancelled, ConfigError, DamagedTable, InvalidInput, InvalidParameter, NonFiniteError
from ..store import CACHE_DIR, Store, log, now
from ..worker import run_in_worker
from .base import Experiment, PointOutcome, Progress, check_jobs, check_progress
from .reach_files import MOVEMENTS, TRAJECTORIES, TRIALS, context, files, unit, write_summary
from .targets import check_targets, condition_key, draw_targets, run_key, targets_array

CONDITIONS: tuple[str, ...] = schema.CONDITIONS
#: What a reach study row carries per condition: Table I's statistics and status counts.
ROW_METRICS = (*schema._nullable(schema.REACH_ROW_METRICS), *schema.STATUS_COUNTS)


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


#: Memory one executed sample costs while a condition runs (the core's record, its arrays
#: in Python and the tables built from them; measured ≈ 28 kB per 76-sample movement).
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


# ---------------------------------------------------------------------- running


def summarise_trials(moves: pd.DataFrame) -> pd.DataFrame:
    """Per trial: settling time (capped at the movement's duration when a movement never
    settles), the share that settled and overshoot averaged over movements; energies summed."""
    g = moves.groupby("trial", sort=True)
    out = pd.DataFrame(
        {
            "settling_time": g["settling_time"].mean(),
            "settled_share": g["settled"].mean(),
            "overshoot": g["overshoot"].mean(),
            "arrival_time": g["arrival_time"].mean(),
            "arrived_share": g["arrived"].mean(),
            "overshoot_arrived": g["overshoot_arrived"].mean(),  # of the arrived: NaN skipped
            "final_error": g["final_error"].mean(),
            "E_in": g["E_in"].sum(),
            "E_in_pos": g["E_in_pos"].sum(),
            "E_rege": g["E_rege"].sum(),
            "F_s_sq": g["F_s_sq"].sum(),
            "tau_s_sq": g["tau_s_sq"].sum(),
        }
    ).reset_index()
    return out[TRIALS.names]


def with_energy_total(traj: pd.DataFrame, moves: pd.DataFrame) -> pd.DataFrame:
    """One trial's trajectories with `E_rege_total`: the energy regenerated since the trial
    began (the movements before, plus `E_rege_acc` within the movement)."""
    trial = traj["trial"].iloc[0] if len(traj) else 0
    m = moves[moves["trial"] == trial].set_index("movement")
    before = m["E_rege"].cumsum().shift(fill_value=0.0)
    return traj.assign(E_rege_total=traj["E_rege_acc"] + traj["movement"].map(before))


def _trial_tables(trial: int, r: dict[str, Any]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """A trial's movement and trajectory tables from the core's record."""
    n = len(r["target"])
    moves = {"trial": np.full(n, trial), "movement": np.arange(n)}
    moves.update({c: np.asarray(r[c]) for c in MOVEMENTS.names[2:]})
    steps = r["steps"]
    traj = {"trial": np.full(n * steps, trial), "movement": np.repeat(np.arange(n), steps)}
    traj.update({c: r[c] for c in TRAJECTORIES.names[2:]})
    return pd.DataFrame(moves), pd.DataFrame(traj)


@dataclass
class ConditionResult:
    """One condition's movements, per-trial summary and trajectories (the files' tables)."""

    condition: str
    movements: pd.DataFrame
    trials: pd.DataFrame
    trajectories: pd.DataFrame
    key: str
    started: Any = None
    core_seconds: float = 0.0
    resumed_trials: int = 0
    jobs: int = 0

    def status_counts(self) -> dict[str, int]:
        return {str(k): int(v) for k, v in self.movements["status"].value_counts().items()}


def run_condition(
    setup: ReachSetup,
    condition: str,
    targets: pd.DataFrame,
    jobs: int = 0,
    progress: Progress | None = None,
    cache: Cache | None = None,
) -> ConditionResult:
    """Run one condition over `targets` in memory; with `cache`, resume from the trials an
    interrupted run with the same settings kept (each verified before use), and keep the
    finished ones on Ctrl-C."""
    condition = REACH.parse_conditions(condition)[0]
    arr = targets_array(targets)
    check_fits(setup, arr.size)
    ids = targets["trial"].drop_duplicates().to_numpy()
    key = condition_key(setup, condition, arr)
    started = now()
    per_trial, steps = arr.shape[1], setup["task.steps"]
    ctx = context(setup)

    def entry(i: int, what: str) -> str:
        return f"{key}-trial{i:05d}-{what}"

    frames: dict[int, tuple[pd.DataFrame, pd.DataFrame]] = {}
    if cache is not None:
        for i in range(arr.shape[0]):
            m = cache.load(entry(i, "movements"), MOVEMENTS.name, per_trial, ctx)
            t = cache.load(entry(i, "traj"), TRAJECTORIES.name, per_trial * steps, ctx) if m is not None else None
            if m is not None and t is not None and (m["trial"] == ids[i]).all():
                frames[i] = (m, t)
    resumed = len(frames)
    pending = [i for i in range(arr.shape[0]) if i not in frames]
    stage = f"reach {condition}"
    core_seconds = 0.0
    if pending:
        offset = resumed * per_trial

        def hook(k: int, total: int) -> None:
            if progress is not None:
                progress(stage, offset + k, arr.size)

        t0 = time.perf_counter()
        try:
            results, interrupted = run_in_worker(
                stage, lambda control: _core.reach_run(setup, condition, arr[pending], jobs, control), arr.size, hook
            )
        except (InvalidInput, InvalidParameter, NonFiniteError, ConfigError) as exc:
            # The core names the trial and movement; the condition is known here.
            raise type(exc)(f"reach {condition}: {exc}") from None
        core_seconds = time.perf_counter() - t0
        for i, r in zip(pending, results if results is not None else [None] * len(pending), strict=True):
            if r is not None:
                frames[i] = _trial_tables(int(ids[i]), r)
                if interrupted and cache is not None:
                    cache.save(entry(i, "movements"), frames[i][0], MOVEMENTS.name)
                    cache.save(entry(i, "traj"), frames[i][1], TRAJECTORIES.name)
        if interrupted:
            kept = (
                f"{len(frames)} of {arr.shape[0]} trials are kept and a rerun with the same settings resumes from them"
                if cache is not None
                else f"{len(frames)} of {arr.shape[0]} trials had finished (nothing kept: no results folder)"
            )
            raise Cancelled(f"{condition}: interrupted; {kept}")
    elif progress is not None:
        progress(stage, arr.size, arr.size)
    order = sorted(frames)
    # Through the schemas: typed alike whether computed, resumed or read from the files.
    try:
        moves = MOVEMENTS.check(pd.concat([frames[i][0] for i in order], ignore_index=True), context=ctx)
        traj = TRAJECTORIES.check(pd.concat([frames[i][1] for i in order], ignore_index=True), context=ctx)
        trials = TRIALS.check(summarise_trials(moves), context=ctx)
    except DamagedTable as exc:
        # Resumed entries were verified on loading: the set-up's own run left the ranges
        # (e.g. a push that spins the link): a failure of the set-up, not a damaged file.
        detail = str(exc).split(": ", 1)[-1]
        raise InvalidParameter(
            f"reach {condition}: the run left the range of its results ({detail}); "
            "the set-up drives the motion out of bounds (check execution, plant and weights)"
        ) from None
    return ConditionResult(condition, moves, trials, traj, key, started, core_seconds, resumed, int(jobs))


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
        return self.by_condition[REACH.parse_conditions(condition)[0]]

    def _table(self, name: str) -> pd.DataFrame:
        frames = {c: getattr(r, name) for c, r in self.by_condition.items()}
        if len(frames) == 1:
            return next(iter(frames.values()))
        out = pd.concat(frames, names=["condition", None]).reset_index(level=0).reset_index(drop=True)
        first = next(iter(frames.values())).attrs  # the schema's units, and the condition's
        out.attrs = {
            "table": first.get("table"),
            "units": {"condition": "—", **first.get("units", {})},
            "columns": {"condition": "the reaching condition", **first.get("columns", {})},
        }
        return out

    @property
    def movements(self) -> pd.DataFrame:
        return self._table("movements")

    @property
    def trials(self) -> pd.DataFrame:
        return self._table("trials")

    @property
    def trajectories(self) -> pd.DataFrame:
        return self._table("trajectories")

    def to_frame(self) -> pd.DataFrame:
        """Every movement (as the movement files, with `condition` when several)."""
        return self.movements

    def table1(self) -> pd.DataFrame:
        """Table I of the conditions run (analysis.table1)."""
        return analysis.table1(
            {c: r.trials for c, r in self.by_condition.items()}, {c: r.movements for c, r in self.by_condition.items()}
        )

    def plot(self, path: Any, movements: int = 5) -> None:
        """The first trial's first `movements` movements under each condition (the report's
        multireach figure), into `path` (a file or `{format: path}`)."""
        from .. import plots

        first = self.targets["trial"].min()
        trajs = {}
        for c, r in self.by_condition.items():
            t = with_energy_total(r.trajectories[r.trajectories["trial"] == first], r.movements)
            trajs[c] = t[t["movement"] < movements]
        tg = self.targets[(self.targets["trial"] == first) & (self.targets["movement"] < movements)]["target"]
        plots.multireach_figure(trajs, tg.to_numpy(), self.setup["task.steps"] * self.setup["task.dt"], path)

    def save(self, out: Path | str, command: str = "reach", force: bool = False) -> list[Path]:
        """Write `targets.csv` and, per condition, its movements, trials, trajectories and
        manifest: exactly what `regendamp reach` writes. A folder that holds reach results
        of another run is refused, or with `force` cleared first."""
        store = Store(out)
        with store.writing():
            paths = claim(store, self.setup, self.targets, self.targets_source, command, force, list(self.by_condition))
            for r in self.by_condition.values():
                paths += write_condition(store, r, self.setup, command)
            paths.append(write_summary(store, command))
        return paths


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
        Targets to replay (`trial, movement, target`, as `read_targets` gives): validated
        and sorted; `trials`, `targets` and `seed` must then be None.
    jobs
        Worker threads in the core (0 = all cores); the results do not depend on it.
    progress
        `progress(stage, done, total)`, called as movements finish (`stage` names the
        condition: "reach VSVD").

    Returns
    -------
    ReachResult
        `.movements`, `.trials`, `.trajectories` (DataFrames with the files' columns),
        `["VSVD"]` per condition, `.table1()`, `.plot(path)` and `.save(folder)`.
    """
    started = now()
    REACH.check_setup(setup)
    check_jobs(jobs)
    chosen = REACH.parse_conditions(condition)
    check_progress(progress)
    if target_table is not None:
        if any(v is not None for v in (trials, targets, seed)):
            raise InvalidInput("trials, targets and seed describe drawn targets; give them or a target table, not both")
        table, source = check_targets(target_table, setup), "replayed"
    else:
        setup = with_targets(setup, trials=trials, per_trial=targets, seed=seed)
        table, source = draw_targets(setup), "drawn"
    by = {c: run_condition(setup, c, table, jobs, progress) for c in chosen}
    return ReachResult(setup, table, by, source, started)


# ---------------------------------------------------------------------- the store


def _orphans(store: Store) -> list[str]:
    """Reach files in the folder that no unit vouches for (an older version's, or cut)."""
    listed = {n for m in store.manifests().values() for n in m["files"]}
    names = ["targets.csv", *(n for c in CONDITIONS for n in files(c).values())]
    return [n for n in names if store.path(n).exists() and n not in listed]


def claim(
    store: Store,
    setup: ReachSetup,
    targets: pd.DataFrame,
    source: str,
    command: str,
    force: bool,
    conditions: Sequence[str] = CONDITIONS,
) -> list[Path]:
    """Make the folder one of this run's (its `targets` unit), before anything runs: the
    reach results of another run (other settings or targets), or files no unit vouches
    for, are refused, or with `force` removed (right after the new targets' commit).
    Anything but a file at a name the run will write stops it before anything changes."""
    conditions_files = (n for c in conditions for n in [*files(c).values(), f"{unit(c)}.json"])
    names = ["targets.csv", "targets.json", *conditions_files, "summary.md", "summary.json"]
    for name in names:
        p = store.path(name)
        if p.exists() and not p.is_file():
            raise InvalidInput(f"cannot write {p}: something other than a file is in the way; move it away first")
    key = run_key(setup, targets_array(targets))
    stale = [u for u in store.dependents("targets", key) if u.startswith("reach_")]
    orphans = _orphans(store)
    if (stale or orphans) and not force:

        def shown(names: list[str]) -> str:
            return ", ".join(names[:3]) + (" …" if len(names) > 3 else "")

        what = [f"reach results of other settings or targets ({shown(stale)})"] if stale else []
        if orphans:  # their manifest is unreadable or gone: damaged, cut, or another version's
            what.append(f"reach files whose manifest is damaged or missing ({shown(orphans)})")
        raise InvalidInput(
            f"{store.folder} holds {' and '.join(what)}; rerun with --force (in Python: force=True) to replace them "
            "all, or use another folder"
        )
    for name in orphans:
        blocked = store.path(name)
        if not blocked.is_file():
            raise InvalidInput(f"cannot replace {blocked}: it is not a file; move it away first")
    meta = store.fresh("targets", key, need=["targets.csv"])
    if meta is not None and not orphans:
        return [store.path("targets.csv")]
    with store.transaction(
        "targets",
        command=command,
        key=key,
        setup={"source": source, "targets": setup.to_dict()["targets"] if source == "drawn" else None},
        seed=setup["targets.seed"] if source == "drawn" else None,
    ) as tx:
        tx.table(targets, "targets.csv")
        written = set(tx.names())
    # (`targets.csv` may have been one of them: it is this run's now.)
    for name in orphans:
        if name not in written:
            store.path(name).unlink(missing_ok=True)
    return [store.path("targets.csv")]


def write_condition(
    store: Store, r: ConditionResult, setup: ReachSetup, command: str, forget: Sequence[str] = ()
) -> list[Path]:
    """A condition's files and manifest, all or none; the commit removes the cache
    entries `forget` (`.cache/reach/<entry>`) as its last step, from its journal."""
    names = files(r.condition)
    ctx = context(setup)
    targets = store.manifest("targets")
    with store.transaction(
        unit(r.condition),
        command=command,
        key=r.key,
        inputs={"targets": targets["key"]} if targets else {},
        setup=setup.to_dict(),
        seed=setup["targets.seed"],
        run={"jobs": r.jobs},
        started=r.started,
    ) as tx:
        tx.table(r.movements, names["movements"], context=ctx)
        tx.table(r.trials, names["trials"], context=ctx)
        tx.table(r.trajectories, names["traj"], context=ctx)
        tx.forget = list(forget)
        tx.details = {
            "condition": r.condition,
            "resumed_trials": r.resumed_trials,
            "solver_status_counts": r.status_counts(),
        }
    return [*(store.path(n) for n in names.values()), store.path(f"{unit(r.condition)}.json")]


def load_condition(store: Store, setup: ReachSetup, condition: str, targets: np.ndarray) -> ConditionResult | None:
    """The condition's result from the folder if its unit is fresh and whole (without the
    trajectories, read on demand); else None."""
    key = condition_key(setup, condition, targets)
    names = files(condition)
    meta = store.fresh(unit(condition), key, need=list(names.values()))
    if meta is None:
        return None
    ctx = context(setup)
    try:
        moves = store.read_table(unit(condition), names["movements"], rows=targets.size, context=ctx)
        trials = store.read_table(unit(condition), names["trials"], rows=targets.shape[0], context=ctx)
        rows = meta["files"][names["traj"]].get("rows")
        if rows != targets.size * setup["task.steps"]:
            raise DamagedTable(f"{names['traj']} has {rows} rows")
    except DamagedTable as exc:
        log.warning("%s; recomputing %s", exc, condition)
        return None
    return ConditionResult(condition, moves, trials, pd.DataFrame(columns=TRAJECTORIES.names), key)


def ensure(
    store: Store,
    setup: ReachSetup,
    conditions: Sequence[str],
    targets: pd.DataFrame,
    *,
    source: str = "drawn",
    command: str = "reach",
    jobs: int = 0,
    progress: Progress | None = None,
    force: bool = False,
    rerun: bool = False,
) -> dict[str, ConditionResult]:
    """What `regendamp reach` (and the report) do: claim the folder for this run (`force`:
    replace another run's reach results), then per condition reuse its unit if it is
    fresh (unless `rerun`), else run it (resuming from the cache) and write it as soon as
    it is done. Returns the conditions' results (trajectories not kept in memory)."""
    check_jobs(jobs)
    chosen = REACH.parse_conditions(list(conditions))
    arr = targets_array(targets)
    claim(store, setup, targets, source, command, force, chosen)
    cache = store.cache("reach")
    out: dict[str, ConditionResult] = {}
    for cond in chosen:
        done = None if rerun else load_condition(store, setup, cond, arr)
        if done is not None:
            if progress is not None:
                progress(f"reach {cond}", arr.size, arr.size)
            out[cond] = done
            continue
        log.info("running reach %s …", cond)
        r = run_condition(setup, cond, targets, jobs, progress, cache)
        # The trials' entries go with the commit (a kill between the two left one for good).
        entries = [
            f"{r.key}-trial{i:05d}-{what}.parquet" for i in range(arr.shape[0]) for what in ("movements", "traj")
        ]
        forget = [f"{CACHE_DIR}/reach/{n}" for n in entries if (cache.folder / n).is_file()]
        write_condition(store, r, setup, command, forget)
        r.trajectories = r.trajectories.iloc[0:0]
        out[cond] = r
    store.prune_cache()
    return out


# ---------------------------------------------------------------------- the declaration


def _row(moves: pd.DataFrame, trials: pd.DataFrame) -> dict[str, Any]:
    """A study row: Table I's statistics of one condition and its status counts."""
    t1 = analysis.table1({"c": trials}, {"c": moves}).iloc[0]
    row: dict[str, Any] = {c.name: t1[c.name] for c in schema.REACH_ROW_METRICS}
    counts = moves["status"].value_counts()
    row.update({f"status_{s}": int(counts.get(s, 0)) for s in schema.STATUSES})
    return row


class ReachExperiment(Experiment):
    name = "reach"
    setup_class = ReachSetup
    conditions = CONDITIONS
    metrics = ROW_METRICS
    # Motion by position (arrival in the band, its share, the overshoot of the arrived): the
    # paper's settling time, kept in the table, calls a link that stalls short "settled".
    figure_metrics = (
        "arrival_time_mean",
        "arrived_share",
        "overshoot_arrived_mean",
        "E_in_pos_mean",
        "E_rege_mean",
        "E_net_mean",
    )
    pareto = ("arrival_time_mean", "E_net_mean")
    energies_per = "trial"
    unit_seconds = 0.006
    shared_fields = ("targets",)
    movements_table = MOVEMENTS.name
    trials_table = TRIALS.name

    def base_setup(self, setup: Any, trials: int | None, targets: int | None, seed: int | None) -> Any:
        return with_targets(setup, trials=trials, per_trial=targets, seed=seed)

    def shared(self, setup: Any) -> pd.DataFrame:
        return draw_targets(setup)

    def context(self, setup: Any) -> dict[str, float]:
        return context(setup)

    def work_units(self, setup: Any, shared: Any) -> int:
        return len(shared)

    def trials_of(self, movements: pd.DataFrame) -> pd.DataFrame:
        return summarise_trials(movements)

    def task_seconds(self, setup: Any, shared: Any) -> float:
        return movement_seconds(setup) * self.work_units(setup, shared)

    def point_key(self, setup: Any, condition: str, shared: Any) -> str:
        return condition_key(setup, condition, targets_array(shared))

    def run_point(self, setup: Any, condition: str, shared: Any, jobs: int) -> PointOutcome:
        r = run_condition(setup, condition, shared, jobs)
        return PointOutcome(_row(r.movements, r.trials), r.movements)


#: Single-thread seconds of one integration step of one iLQR iteration (re-planning, MPC).
STEP_ITERATION_SECONDS = 3e-7
#: The packaged movement's integration steps (75 × 5), which `unit_seconds` was measured on.
PACKAGED_STEPS = 375


def movement_seconds(setup: Any) -> float:
    """Rough single-thread seconds of one movement of `setup`: its plan (`unit_seconds` per
    packaged movement, scaled by its integration steps, its starts and its smoothing
    stages) and, under MPC, its re-plans (an upper bound: every re-plan spends all of its
    iterations over the whole window)."""
    if setup is None:
        return ReachExperiment.unit_seconds
    steps, substeps = int(setup["task.steps"]), int(setup["task.substeps"])
    starts = 1 + len(setup["starts.extra"])
    stages = len(setup["solver.smoothing"])
    seconds = ReachExperiment.unit_seconds * steps * substeps / PACKAGED_STEPS * starts * stages
    if setup["execution.mode"] == "mpc":
        horizon = int(setup["execution.mpc.horizon_steps"]) or steps
        replans = -(-steps // int(setup["execution.mpc.replan_every"]))
        seconds += STEP_ITERATION_SECONDS * replans * horizon * int(setup["execution.mpc.max_iterations"]) * substeps
    return seconds


REACH = ReachExperiment()
