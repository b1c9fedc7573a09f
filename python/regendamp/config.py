"""Experiment set-ups: TOML files in `experiments/` read into frozen dataclasses.

The files are the single source of the paper's set-ups; command-line flags override
single fields. Unknown keys are errors, so a typo never silently falls back to a default.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

from .errors import ConfigError

T = TypeVar("T")


def experiment_file(name: str) -> Path:
    """Path of a packaged experiment file, e.g. `experiment_file("reach")`."""
    path = Path(str(resources.files("regendamp") / "experiments" / f"{name}.toml"))
    if not path.is_file():
        raise ConfigError(f"no packaged experiment file {name}.toml (looked in {path.parent})")
    return path


def read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise ConfigError(f"cannot read experiment file {path}: {exc.strerror or exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"experiment file {path} is not valid TOML: {exc}") from exc


def build(cls: type[T], data: Mapping[str, Any], where: str = "") -> T:
    """Build dataclass `cls` from a mapping, recursing into nested dataclasses.

    Missing keys take the field defaults; unknown keys and wrong types are errors.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"[{where}] must be a table, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(
            f"unknown key(s) in [{where or cls.__name__}]: {', '.join(unknown)}; known: {', '.join(fields)}"
        )
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for name, value in data.items():
        kwargs[name] = _coerce(hints[name], value, f"{where}.{name}" if where else name)
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ConfigError(f"[{where or cls.__name__}]: {exc}") from exc


def _coerce(hint: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(hint)
    if dataclasses.is_dataclass(hint):
        return build(hint, value, where)  # type: ignore[arg-type]
    if origin in (typing.Union, types.UnionType):
        for option in typing.get_args(hint):
            if option is type(None) and value is None:
                return None
            try:
                return _coerce(option, value, where)
            except ConfigError:
                continue
        raise ConfigError(f"{where}: {value!r} fits none of {hint}")
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], v, where) for v in value)
        if len(args) != len(value):
            raise ConfigError(f"{where}: expected {len(args)} values, got {len(value)}")
        return tuple(_coerce(a, v, where) for a, v in zip(args, value, strict=True))
    if origin is typing.Literal:
        if value not in typing.get_args(hint):
            raise ConfigError(f"{where}: {value!r} is not one of {typing.get_args(hint)}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    return value


def load(cls: type[T], path: Path | None, name: str) -> T:
    """Load `cls` from `path`, or from the packaged experiment file `name`."""
    source = Path(path) if path is not None else experiment_file(name)
    return build(cls, read_toml(source), "")


def to_dict(cfg: Any) -> dict[str, Any]:
    """A plain, JSON-ready dict of a (nested) config dataclass."""
    return dataclasses.asdict(cfg)


def check_finite(where: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise ConfigError(f"{where}: {v} is not a finite number")


@dataclasses.dataclass(frozen=True)
class SolverConfig:
    """iLQR options (the rest keep the core's defaults) and the smoothing homotopy."""

    max_iterations: int = 300
    tol_cost_rel: float = 1e-9
    tol_grad: float = 1e-6
    smoothing: tuple[float, ...] = (0.0,)

    def core_options(self) -> dict[str, Any]:
        return {"max_iterations": self.max_iterations, "tol_cost_rel": self.tol_cost_rel, "tol_grad": self.tol_grad}


@dataclasses.dataclass(frozen=True)
class MetricsConfig:
    """Settling bands relative to a movement's max |q̇| and max |q̈| (MODEL.md §5)."""

    settle_velocity: float = 0.01
    settle_acceleration: float = 0.015
