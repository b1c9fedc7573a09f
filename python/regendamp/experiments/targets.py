"""The reaching experiment's targets (docs/MODEL.md §5): drawn per seed, one stream per
trial, the same for every condition; or replayed from a table, validated; and the keys
that tie a run's results to its set-up and targets."""

from __future__ import annotations

import hashlib
import io
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import _core, schema
from .._core import ReachSetup
from ..atomic import read_bounded
from ..errors import InvalidInput

TARGETS = schema.table("targets.csv")


def draw_targets(setup: ReachSetup) -> pd.DataFrame:
    """Targets of every trial (docs/MODEL.md §5), long format `trial, movement, target`."""
    arr = _core.draw_targets(setup)
    trials, n = arr.shape
    return pd.DataFrame(
        {"trial": np.repeat(np.arange(trials), n), "movement": np.tile(np.arange(n), trials), "target": arr.ravel()}
    )


def check_targets(df: Any, setup: ReachSetup | None = None, where: str = "target table") -> pd.DataFrame:
    """A `trial, movement, target` table, validated and sorted: integer trial and movement
    ids, finite targets, every trial listing movements 0…n−1 once each (the same n for
    all), at most the core's movements per run; with a set-up, every target within
    `bounds.u1` (where the joint can rest)."""
    if not isinstance(df, pd.DataFrame):
        raise InvalidInput(f"{where} must be a DataFrame with columns trial, movement, target; got {type(df).__name__}")
    missing = [c for c in TARGETS.names if c not in df.columns]
    if missing:
        raise InvalidInput(f"{where} lacks column(s) {', '.join(missing)}")
    df = df[TARGETS.names]
    if len(df) == 0:  # (before the types: an empty column read from a file has none)
        raise InvalidInput(f"{where} holds no targets")
    for c in ("trial", "movement"):
        if not pd.api.types.is_integer_dtype(df[c]) or pd.api.types.is_bool_dtype(df[c]):
            raise InvalidInput(f"{where}: column {c} must hold integers")
        if len(df) and df[c].min() < 0:
            raise InvalidInput(f"{where}: column {c} must hold integers >= 0")
    t = df["target"]
    if not pd.api.types.is_numeric_dtype(t) or pd.api.types.is_bool_dtype(t):
        raise InvalidInput(f"{where}: column target must hold numbers")
    if not np.isfinite(t.to_numpy(dtype=float)).all():
        raise InvalidInput(f"{where} holds non-finite targets")
    if len(df) > _core.MAX_MOVEMENTS:
        raise InvalidInput(f"{where} holds {len(df)} movements; at most {_core.MAX_MOVEMENTS} fit one run")
    dup = df.duplicated(["trial", "movement"])
    if dup.any():
        trial, movement = df.loc[dup, ["trial", "movement"]].iloc[0]  # (a row of its own would be floats)
        raise InvalidInput(f"{where}: trial {trial} lists movement {movement} twice")
    df = df.sort_values(["trial", "movement"], kind="stable").reset_index(drop=True)
    counts = df.groupby("trial")["movement"].agg(list)
    n = len(counts.iloc[0])
    for trial, moves in counts.items():
        if moves != list(range(len(moves))):
            raise InvalidInput(f"{where}: trial {trial} must list movements 0…{len(moves) - 1} without gaps")
        if len(moves) != n:
            raise InvalidInput(
                f"{where}: every trial must have the same number of movements "
                f"(trial {counts.index[0]} has {n}, trial {trial} has {len(moves)})"
            )
    if setup is not None:
        lo, hi = setup["bounds.u1"]
        bad = df[(df["target"] < lo) | (df["target"] > hi)]
        if len(bad):
            r = bad.iloc[0]
            raise InvalidInput(
                f"{where}: target {schema.compact(float(r['target']))} (trial {r['trial']}, movement {r['movement']}) "
                f"lies outside bounds.u1 = [{schema.compact(lo)}, {schema.compact(hi)}], where the joint cannot rest"
            )
    return df.astype({"trial": "int64", "movement": "int64", "target": "float64"})


#: The largest targets file read (the most movements a run holds take some megabytes).
MAX_TARGETS_FILE_BYTES = 64 << 20


def read_targets(path: Path | str, setup: ReachSetup | None = None) -> pd.DataFrame:
    """Read a `trial, movement, target` file (e.g. a hardware session's targets)."""
    try:
        df = pd.read_csv(io.BytesIO(read_bounded(path, MAX_TARGETS_FILE_BYTES)))
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InvalidInput(f"cannot read targets file {path}: {exc}") from exc
    return check_targets(df, setup, f"targets file {path}")


def targets_array(df: pd.DataFrame) -> np.ndarray:
    trials = df["trial"].nunique()
    return df["target"].to_numpy(dtype=float).reshape(trials, -1)


def _digest(arr: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(arr, dtype=float).tobytes()).hexdigest()


def run_key(setup: ReachSetup, targets: np.ndarray) -> str:
    """The key of a reaching run: the set-up, the targets and the core's version. Every
    condition of a folder is computed from the run of this key (its `targets` unit)."""
    return setup.settings_key(f"run|{targets.shape}|{_digest(targets)}|{_core.__version__}")


def condition_key(setup: ReachSetup, condition: str, targets: np.ndarray) -> str:
    """A digest of everything that determines a condition's results: the set-up, the
    condition, the targets and the core's version."""
    return setup.settings_key(f"{condition}|{targets.shape}|{_digest(targets)}|{_core.__version__}")
