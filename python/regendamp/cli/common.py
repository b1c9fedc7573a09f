"""What the commands share: the app they are registered on, the packaged set-ups (for the
defaults --help shows), the choices and options, and the helpers that turn options into
library arguments. The experiment commands (`regendamp.cli`) and the study commands
(`regendamp.cli.studies`) both import it, and not each other."""

from __future__ import annotations

import math
from enum import Enum
from pathlib import Path
from typing import Annotated, Any

import typer

from .. import _core
from .._core import CircuitSetup, PendulumSetup, ReachSetup

# The packaged set-ups, for the defaults shown in --help (the TOML files are their source).
_C, _P, _R = CircuitSetup.default(), PendulumSetup.default(), ReachSetup.default()

app = typer.Typer(
    name="regendamp",
    no_args_is_help=True,
    rich_markup_mode="markdown",  # a docstring's wrapped lines are one paragraph
    add_completion=True,
    help="Variable impedance actuators with hybrid dynamic/regenerative damping: "
    "the experiments of Wu & Howard, simulated and planned by iLQR.",
)


class ConditionChoice(str, Enum):
    FSFD = "FSFD"
    FSVD = "FSVD"
    VSFD = "VSFD"
    VSVD = "VSVD"
    all = "all"


class ExecutionChoice(str, Enum):
    open = "open"
    gains = "gains"
    mpc = "mpc"


class ExecutorChoice(str, Enum):
    local = "local"
    dask = "dask"


class FigureFormat(str, Enum):
    png = "png"
    pdf = "pdf"
    svg = "svg"


class ExperimentChoice(str, Enum):
    reach = "reach"
    pendulum = "pendulum"
    circuit_test = "circuit-test"


def _positive_finite(value: float | None) -> float | None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise typer.BadParameter(f"must be a finite number > 0, got {value}")
    return value


def _non_negative_finite(value: float | None) -> float | None:
    if value is not None and not (math.isfinite(value) and value >= 0):
        raise typer.BadParameter(f"must be a finite number >= 0, got {value}")
    return value


def _folder(value: str | Path) -> Path:
    """An output folder's name as given: an empty one is refused (click would make it the
    current folder, where the API refuses `save("")`)."""
    if not str(value).strip():
        raise typer.BadParameter("a results folder needs a name (use '.' for the current folder)")
    return Path(value)


OutOption = Annotated[Path, typer.Option("--out", "-o", help="Output folder.", parser=_folder)]
ConfigOption = Annotated[
    Path | None,
    typer.Option("--config", help="Experiment file (TOML) to use instead of the packaged one.", dir_okay=False),
]
JobsOption = Annotated[
    int,
    typer.Option("--jobs", "-j", min=0, max=_core.MAX_THREADS, help="Core threads (0 = all cores)."),
]
FormatOption = Annotated[
    list[FigureFormat] | None,
    typer.Option("--format", case_sensitive=False, help="Figure formats (repeat for several; png always)."),
]


ForceOption = Annotated[
    bool, typer.Option("--force", help="Rerun even when the results in --out are whole and made with these settings.")
]


def _unit_files(store: Any, unit: str) -> list[Path]:
    """A unit's files and its manifest, as the command reports them."""
    meta = store.manifest(unit) or {"files": {}}
    return [store.path(n) for n in meta["files"]] + [store.path(f"{unit}.json")]


def _formats(figure_format: list[FigureFormat] | None) -> tuple[str, ...]:
    return tuple(dict.fromkeys(["png", *(f.value for f in figure_format or [])]))


def _load(cls: Any, config: Path | None, changes: dict[str, Any]) -> Any:
    """The packaged set-up or `config`'s, with the flags' fields replaced (None: unset)."""
    setup = cls.default() if config is None else cls.from_toml(config)
    changes = {k: v for k, v in changes.items() if v is not None}
    return setup.replace(changes) if changes else setup


def _paths(paths: list[Path]) -> None:
    for p in paths:
        typer.echo(p)
