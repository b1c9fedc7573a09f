"""The consecutive-reaching experiment (paper §V, MODEL.md §4–§5).

Targets are drawn once per seed (the same for every condition). Each condition's trials
run in parallel inside the Rust core; finished trials are cached as they arrive so that an
interrupted run resumes where it stopped, and the result files appear only when complete.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import shutil
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import _core
from .config import MetricsConfig, SolverConfig, load, to_dict
from .errors import Cancelled, ConfigError, InvalidInput
from .plant import Damper, MaccepaParams, MotorCircuit
from .results import atomic_path, metadata, now, transaction

CONDITIONS = ("FSFD", "FSVD", "VSFD", "VSVD")
PI = math.pi


@dataclass(frozen=True)
class ReachDamper:
    scheme: str = "hybrid"
    u_r: float | str = 0.5
    circuit: MotorCircuit = field(default_factory=MotorCircuit)

    def damper(self) -> Damper:
        if self.scheme not in ("hybrid", "dynamic", "regenerative"):
            raise ConfigError(f"damper.scheme must be hybrid, dynamic or regenerative, got {self.scheme!r}")
        return Damper(scheme=self.scheme, u_r=self.u_r, circuit=self.circuit)  # type: ignore[arg-type]


@dataclass(frozen=True)
class ReachTask:
    dt: float = 0.02
    substeps: int = 5
    steps: int = 75
    x0: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, PI / 6, 0.0, 0.0)


@dataclass(frozen=True)
class ReachBounds:
    u1: tuple[float, float] = (-PI / 3, PI / 3)
    u2: tuple[float, float] = (0.0, PI / 3)
    u3: tuple[float, float] = (0.0, 1.0)


@dataclass(frozen=True)
class FixedCommands:
    u2: float = PI / 6
    u3: float = 0.5


@dataclass(frozen=True)
class ReachWeights:
    w1: float = 1000.0
    w2: float = 1.0
    w3: float = 500.0
    w4: float = 1e-6
    u3_ref: float = 0.5
    terminal: float = 0.0


@dataclass(frozen=True)
class TargetConfig:
    trials: int = 20
    per_trial: int = 25
    lo: float = -PI / 3
    hi: float = PI / 3
    s_min: float = PI / 6
    seed: int = 0


@dataclass(frozen=True)
class ExecutionConfig:
    """How plans run. The paper: open loop on the planning model. `plant` holds fields of
    `[plant]` that differ on the plant the movements run on (model error); `feedback`
    tracks each plan with iLQR's gains, `u = clamp(u* + K (x − x*))`."""

    feedback: bool = False
    plant: dict[str, float] = field(default_factory=dict)

    def plant_params(self, model: MaccepaParams) -> MaccepaParams | None:
        if not self.plant:
            return None
        known = [f.name for f in dataclasses.fields(MaccepaParams)]
        unknown = sorted(set(self.plant) - set(known))
        if unknown:
            raise ConfigError(f"unknown key(s) in [execution.plant]: {', '.join(unknown)}; known: {', '.join(known)}")
        values = {}
        for k, v in self.plant.items():
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ConfigError(f"execution.plant.{k}: expected a number, got {v!r}")
            values[k] = float(v)
        return dataclasses.replace(model, **values)


@dataclass(frozen=True)
class ReachConfig:
    plant: MaccepaParams = field(default_factory=MaccepaParams)
    damper: ReachDamper = field(default_factory=ReachDamper)
    task: ReachTask = field(default_factory=ReachTask)
    bounds: ReachBounds = field(default_factory=ReachBounds)
    fixed: FixedCommands = field(default_factory=FixedCommands)
    weights: ReachWeights = field(default_factory=ReachWeights)
    targets: TargetConfig = field(default_factory=TargetConfig)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)
    execution: ExecutionConfig = field(default_factory=ExecutionConfig)

    @classmethod
    def load(cls, path: Path | None = None) -> ReachConfig:
        return load(cls, path, "reach")

    def with_execution(self, feedback: bool | None = None) -> ReachConfig:
        if feedback is None:
            return self
        return dataclasses.replace(self, execution=dataclasses.replace(self.execution, feedback=feedback))

    def with_targets(self, **changes: Any) -> ReachConfig:
        changes = {k: v for k, v in changes.items() if v is not None}
        return dataclasses.replace(self, targets=dataclasses.replace(self.targets, **changes))

    @property
    def duration(self) -> float:
        return self.task.steps * self.task.dt

    def setup(self) -> dict[str, Any]:
        """The dict the core's `reach_plan` / `reach_run` read."""
        b, w = self.bounds, self.weights
        return {
            "plant": dataclasses.asdict(self.plant),
            "damper": self.damper.damper().spec(),
            "dt": self.task.dt,
            "substeps": self.task.substeps,
            "steps": self.task.steps,
            "x0": list(self.task.x0),
            "lo": [b.u1[0], b.u2[0], b.u3[0]],
            "hi": [b.u1[1], b.u2[1], b.u3[1]],
            "fixed_u2": self.fixed.u2,
            "fixed_u3": self.fixed.u3,
            "weights": [w.w1, w.w2, w.w3, w.w4],
            "u3_ref": w.u3_ref,
            "terminal_weight": w.terminal,
            "settle_velocity": self.metrics.settle_velocity,
            "settle_acceleration": self.metrics.settle_acceleration,
            "solver": self.solver.core_options(),
            "smoothing": list(self.solver.smoothing),
            "feedback": self.execution.feedback,
            "execution_plant": _asdict_or_none(self.execution.plant_params(self.plant)),
        }


def _asdict_or_none(p: MaccepaParams | None) -> dict[str, float] | None:
    return None if p is None else dataclasses.asdict(p)


def check_condition(name: str) -> str:
    c = name.upper()
    if c not in CONDITIONS:
        raise InvalidInput(f"unknown condition {name!r}; choose from {', '.join(CONDITIONS)}")
    return c


# ------------------------------------------------------------------ targets

TARGET_COLUMNS = ["trial", "movement", "target"]


def draw_targets(cfg: ReachConfig) -> pd.DataFrame:
    """Targets of every trial (MODEL.md §5), long format `trial, movement, target`."""
    t = cfg.targets
    if t.trials < 1 or t.per_trial < 1:
        raise InvalidInput("trials and targets per trial must be >= 1")
    arr = _core.draw_targets(t.seed, t.trials, t.per_trial, t.lo, t.hi, t.s_min, 0.0)
    return targets_frame(arr)


def targets_frame(arr: np.ndarray) -> pd.DataFrame:
    trials, n = arr.shape
    return pd.DataFrame(
        {"trial": np.repeat(np.arange(trials), n), "movement": np.tile(np.arange(n), trials), "target": arr.ravel()}
    )


def read_targets(path: Path) -> pd.DataFrame:
    """Read a `trial, movement, target` file (e.g. a hardware session's targets)."""
    try:
        df = pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InvalidInput(f"cannot read targets file {path}: {exc}") from exc
    missing = set(TARGET_COLUMNS) - set(df.columns)
    if missing:
        raise InvalidInput(f"targets file {path} lacks column(s) {', '.join(sorted(missing))}")
    df = df[TARGET_COLUMNS].sort_values(["trial", "movement"]).reset_index(drop=True)
    if not np.isfinite(df["target"].to_numpy(dtype=float)).all():
        raise InvalidInput(f"targets file {path} holds non-finite targets")
    counts = df.groupby("trial")["movement"].apply(list)
    n = len(counts.iloc[0]) if len(counts) else 0
    for trial, moves in counts.items():
        if moves != list(range(n)):
            raise InvalidInput(f"targets file {path}: trial {trial} must list movements 0…{n - 1} once each")
    if n == 0:
        raise InvalidInput(f"targets file {path} holds no targets")
    return df


def targets_array(df: pd.DataFrame) -> np.ndarray:
    trials = df["trial"].nunique()
    return df["target"].to_numpy(dtype=float).reshape(trials, -1)


# ------------------------------------------------------------------ planning one movement


def plan_movements(
    cfg: ReachConfig, condition: str, x0s: np.ndarray, targets: Sequence[float], threads: int = 0
) -> list[dict[str, Any]]:
    """Plan movements from states `x0s` (m, 6) to `targets` (m) in parallel (GIL released)."""
    return _core.reach_plan(
        cfg.setup(),
        check_condition(condition),
        np.ascontiguousarray(x0s, dtype=float),
        np.ascontiguousarray(targets, dtype=float),
        threads,
    )


# ------------------------------------------------------------------ the experiment

MOVEMENT_COLUMNS = [
    "trial",
    "movement",
    "target",
    "q_start",
    "settling_time",
    "overshoot",
    "E_in",
    "E_in_pos",
    "E_rege",
    "final_error",
    "J",
    "iterations",
    "status",
    "solve_ms",
]
TRIAL_COLUMNS = ["trial", "settling_time", "overshoot", "E_in", "E_in_pos", "E_rege"]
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
TIMING_COLUMNS = ("solve_ms",)


def output_files(out: Path, condition: str) -> dict[str, Path]:
    return {
        "movements": out / f"reach_{condition}_movements.csv",
        "trials": out / f"reach_{condition}_trials.csv",
        "traj": out / f"reach_{condition}_traj.parquet",
        "meta": out / f"reach_{condition}.json",
    }


def settings_key(cfg: ReachConfig, condition: str, targets: np.ndarray) -> str:
    """A digest of everything that determines a condition's results."""
    blob = json.dumps(
        {"setup": cfg.setup(), "condition": condition, "targets": targets.tolist(), "core": _core.__version__},
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _trial_columns(trial: int, r: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """A trial's movement and trajectory columns (arrays), tagged with its index."""
    n = len(r["target"])
    moves: dict[str, Any] = {"trial": np.full(n, trial), "movement": np.arange(n)}
    moves.update({c: np.asarray(r[c]) for c in MOVEMENT_COLUMNS[2:]})
    steps = r["steps"]
    traj: dict[str, Any] = {"trial": np.full(n * steps, trial), "movement": np.repeat(np.arange(n), steps)}
    traj.update({c: r[c] for c in TRAJ_COLUMNS[2:]})
    return moves, traj


def _concat(parts: list[dict[str, Any]], columns: list[str]) -> pd.DataFrame:
    return pd.DataFrame({c: np.concatenate([p[c] for p in parts]) for c in columns})


ProgressHook = Callable[[int, int], None]
#: How often the progress hook is polled while the core works, s.
POLL_SECONDS = 0.1


def _run_pending(
    setup: dict[str, Any], condition: str, targets: np.ndarray, jobs: int, on_progress: ProgressHook | None
) -> tuple[list[dict[str, Any] | None], bool]:
    """Run trials in a worker thread (the core releases the GIL); poll progress; on Ctrl-C
    ask the core to stop after the current movements and return what finished."""
    control = _core.RunControl()
    box: dict[str, Any] = {}
    finished = threading.Event()

    def work() -> None:
        try:
            box["result"] = _core.reach_run(setup, condition, targets, jobs, control)
        except BaseException as exc:
            box["error"] = exc
        finally:
            finished.set()

    # Wait on an Event, not Thread.join: a join interrupted by Ctrl-C can leave the thread
    # reported as not alive while it still runs (CPython gh-90882).
    worker = threading.Thread(target=work, name=f"reach-{condition}", daemon=True)
    worker.start()
    total = targets.size
    interrupted = False
    while not finished.is_set():
        try:
            finished.wait(timeout=POLL_SECONDS)
            if on_progress is not None and not interrupted:
                on_progress(control.movements_done(), total)
        except KeyboardInterrupt:
            interrupted = True
            control.cancel()
    worker.join()
    if on_progress is not None and not interrupted:
        on_progress(control.movements_done(), total)
    if "error" in box:
        raise box["error"]
    return box["result"], interrupted


@dataclass
class ConditionResult:
    condition: str
    movements: pd.DataFrame
    trials: pd.DataFrame
    trajectories: pd.DataFrame
    files: dict[str, Path]
    core_seconds: float = 0.0
    resumed_trials: int = 0


def run_condition(
    cfg: ReachConfig,
    condition: str,
    targets: pd.DataFrame,
    out: Path,
    jobs: int = 0,
    on_progress: ProgressHook | None = None,
    command: str = "reach",
) -> ConditionResult:
    """Run (or resume) one condition and write its result files."""
    condition = check_condition(condition)
    arr = targets_array(targets)
    setup = cfg.setup()
    key = settings_key(cfg, condition, arr)
    cache = out / ".reach-cache" / f"{condition}-{key}"
    started = now()

    def cached(i: int) -> tuple[Path, Path]:
        return cache / f"trial_{i:04d}_movements.parquet", cache / f"trial_{i:04d}_traj.parquet"

    done = [i for i in range(arr.shape[0]) if all(p.exists() for p in cached(i))]
    pending = [i for i in range(arr.shape[0]) if i not in done]
    frames: dict[int, tuple[dict[str, Any], dict[str, Any]]] = {}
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
                frames[i] = _trial_columns(i, r)
        if interrupted:
            # Keep what finished, so that a rerun resumes from it.
            cache.mkdir(parents=True, exist_ok=True)
            for i, (m, t) in frames.items():
                mp, tp = cached(i)
                with atomic_path(tp) as tmp:
                    pd.DataFrame(t).to_parquet(tmp, index=False)
                with atomic_path(mp) as tmp:
                    pd.DataFrame(m).to_parquet(tmp, index=False)
            finished = len(frames) + len(done)
            raise Cancelled(
                f"{condition}: interrupted; {finished} of {arr.shape[0]} trials are kept in {cache} "
                "and a rerun with the same settings resumes from there"
            )
    elif on_progress is not None:
        on_progress(arr.size, arr.size)
    for i in done:
        mp, tp = cached(i)
        m, t = pd.read_parquet(mp), pd.read_parquet(tp)
        frames[i] = ({c: m[c].to_numpy() for c in m.columns}, {c: t[c].to_numpy() for c in t.columns})

    order = sorted(frames)
    moves = _concat([frames[i][0] for i in order], MOVEMENT_COLUMNS)
    traj = _concat([frames[i][1] for i in order], TRAJ_COLUMNS)
    trials = summarise_trials(moves)
    files = output_files(out, condition)
    meta = metadata(
        command,
        {"condition": condition, "config": to_dict(cfg), "jobs": jobs, "settings_key": key},
        cfg.targets.seed,
        started,
    )
    meta["resumed_trials"] = len(done)
    meta["solver_status_counts"] = moves["status"].value_counts().to_dict()
    with transaction(out) as tx:
        tx.csv(moves, files["movements"].name)
        tx.csv(trials, files["trials"].name)
        traj.to_parquet(tx.path(files["traj"].name), index=False, compression="zstd")
        tx.json(meta, files["meta"].name)
    shutil.rmtree(cache, ignore_errors=True)
    _prune_cache(out)
    return ConditionResult(condition, moves, trials, traj, files, core_seconds, len(done))


def _prune_cache(out: Path) -> None:
    root = out / ".reach-cache"
    if root.is_dir() and not any(root.iterdir()):
        root.rmdir()


def summarise_trials(moves: pd.DataFrame) -> pd.DataFrame:
    """Per trial: settling time and overshoot averaged over movements, energies summed."""
    g = moves.groupby("trial", sort=True)
    out = pd.DataFrame(
        {
            "settling_time": g["settling_time"].mean(),
            "overshoot": g["overshoot"].mean(),
            "E_in": g["E_in"].sum(),
            "E_in_pos": g["E_in_pos"].sum(),
            "E_rege": g["E_rege"].sum(),
        }
    ).reset_index()
    return out[TRIAL_COLUMNS]


def write_targets(targets: pd.DataFrame, out: Path, cfg: ReachConfig, source: str = "drawn") -> Path:
    """`targets.csv` and `targets.json` (seed, sampler settings, or the replayed file)."""
    started = now()
    with transaction(out) as tx:
        tx.csv(targets, "targets.csv")
        meta = metadata(
            "targets", {"targets": dataclasses.asdict(cfg.targets), "source": source}, cfg.targets.seed, started
        )
        tx.json(meta, "targets.json")
    return out / "targets.csv"


def config_dict(cfg: ReachConfig) -> dict[str, Any]:
    return to_dict(cfg)
