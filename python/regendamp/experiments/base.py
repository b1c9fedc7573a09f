"""What an experiment is: its declaration, the one place the CLI, the report and the
studies learn what it needs and gives.

An experiment declares its name, set-up class, conditions (reaching conditions, pendulum
cases, the rig), the metrics a study row carries per condition and which of them its
figures show; it runs a point of a study (`run_point`) from inputs shared by every point
(`shared`: the targets of a reaching study) and names the point's settings key. Its own
module adds the in-memory run and the result type (`to_frame`, `plot`, `save`) and
`ensure`, which the commands and the report call to run what a results folder lacks.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .. import _core
from ..errors import InvalidInput
from ..schema import Column

#: `progress(stage, done, total)`: called as work items (movements, cases, commands) finish.
Progress = Callable[[str, int, int], None]


def check_progress(progress: Any) -> None:
    """A progress reporter: None or a callable `progress(stage, done, total)`."""
    if progress is not None and not callable(progress):
        raise InvalidInput(f"progress must be callable, got {type(progress).__name__}")


def check_jobs(jobs: Any) -> int:
    """Core threads: an integer in [0, the core's maximum] (0 = all cores)."""
    if isinstance(jobs, bool) or not isinstance(jobs, int | np.integer) or not 0 <= jobs <= _core.MAX_THREADS:
        raise InvalidInput(f"jobs must be an integer in [0, {_core.MAX_THREADS}] (0 = all cores), got {jobs!r}")
    return int(jobs)


@dataclass
class Finding:
    """One claim of the paper and whether the model reproduces it. A claim that compares
    conditions carries its paired comparisons and their combined `verdict` (holds, tie,
    fails: regendamp.comparisons); it is reproduced only when it holds."""

    claim: str
    reproduced: bool
    evidence: str
    verdict: str | None = None
    comparisons: tuple[Any, ...] = ()

    def line(self) -> str:
        if self.verdict == "tie":
            mark = "**tie** (not reproduced: the model cannot tell them apart)"
        else:
            mark = "reproduced" if self.reproduced else "**not reproduced**"
        return f"- {self.claim} — {mark}. {self.evidence}"


@dataclass
class PointOutcome:
    """What one condition of one study point gave: its study row (the metrics), and for
    experiments with movements, every movement (else None)."""

    row: dict[str, Any]
    movements: Any = None


class Experiment(ABC):
    """The declaration of an experiment (see the module's docstring)."""

    #: The name in commands and study files (`reach`, `pendulum`, `circuit-test`).
    name: ClassVar[str]
    #: The set-up class (`ReachSetup`, …).
    setup_class: ClassVar[type]
    #: Every condition, in order; a study row carries one of them in column `condition`.
    conditions: ClassVar[tuple[str, ...]]
    #: What a condition is called in messages ("condition", "case").
    condition_word: ClassVar[str] = "condition"
    #: The metrics of a study row, per condition (schema columns).
    metrics: ClassVar[tuple[Column, ...]]
    #: The metrics a study's figures show; and the Pareto pair (time, energy), both minimised.
    figure_metrics: ClassVar[tuple[str, ...]]
    pareto: ClassVar[tuple[str, str] | None] = None
    #: Whether the energies of a study row are per trial (reach) or per movement.
    energies_per: ClassVar[str] = "movement"
    #: Rough single-thread cost of one work unit (a movement, a case, a command), s; sizes
    #: Dask tasks only.
    unit_seconds: ClassVar[float]
    #: Set-up fields a study may not vary (they are the shared inputs), as prefixes.
    shared_fields: ClassVar[tuple[str, ...]] = ()
    #: The schema of a point's movements, for experiments that have movements (else None).
    movements_table: ClassVar[str | None] = None
    #: The schema of a point's per-trial table (`trials_of`), for experiments with trials.
    trials_table: ClassVar[str | None] = None

    def check_setup(self, setup: Any) -> Any:
        if not isinstance(setup, self.setup_class):
            raise InvalidInput(f"expected a {self.setup_class.__name__}, got {type(setup).__name__}")
        return setup

    def parse_conditions(self, names: str | Sequence[str] | None) -> tuple[str, ...]:
        """`None`, `"all"` or `["all"]`: every condition; else the canonical names of the
        given ones (case-insensitive), each once."""
        if names is None:
            return self.conditions
        if isinstance(names, str):
            names = [names]
        if not isinstance(names, list | tuple) or not all(isinstance(n, str) for n in names):
            raise InvalidInput(f"{self.condition_word}s must be names, got {names!r}")
        if [n.lower() for n in names] == ["all"]:
            return self.conditions
        if not names:
            raise InvalidInput(f"no {self.condition_word} given; choose from {', '.join(self.conditions)} or all")
        by_lower = {c.lower(): c for c in self.conditions}
        out: list[str] = []
        for n in names:
            c = by_lower.get(n.lower())
            if c is None:
                raise InvalidInput(
                    f"unknown {self.condition_word} {n!r}; choose from {', '.join(self.conditions)}"
                    + (" (or all, alone)" if len(self.conditions) > 1 else "")
                )
            if c in out:
                raise InvalidInput(f"{self.condition_word} {c} is given twice")
            out.append(c)
        return tuple(out)

    def base_setup(self, setup: Any, trials: int | None, targets: int | None, seed: int | None) -> Any:
        """`setup` with a study's trials, targets and seed applied (None keeps a field);
        experiments without them refuse them."""
        given = [n for n, v in (("trials", trials), ("targets", targets), ("seed", seed)) if v is not None]
        if given:
            raise InvalidInput(f"{', '.join(given)} do not apply to the {self.name} experiment")
        return setup

    def shared(self, setup: Any) -> Any:
        """Inputs drawn once and replayed at every point of a study (default: none)."""
        return None

    def context(self, setup: Any) -> dict[str, float]:
        """The set-up values the schemas' ranges refer to (`duration`, `horizon`)."""
        return {}

    def work_units(self, setup: Any, shared: Any) -> int:
        """Work items of one condition of one point (for progress and Dask chunk sizes)."""
        return 1

    def trials_of(self, movements: Any) -> Any:
        """Per trial, the metrics that comparisons pair (a DataFrame with `trial` first), from
        one point's movements; None for an experiment without trials."""
        return None

    def task_seconds(self, setup: Any, shared: Any) -> float:
        """Rough single-thread seconds of one condition of one point with `setup` (for
        Dask chunk sizes and the size estimates of studies); default: `unit_seconds` per
        work unit."""
        return self.unit_seconds * self.work_units(setup, shared)

    @abstractmethod
    def point_key(self, setup: Any, condition: str, shared: Any) -> str:
        """A digest of everything that determines one condition's row of one point."""

    @abstractmethod
    def run_point(self, setup: Any, condition: str, shared: Any, jobs: int) -> PointOutcome:
        """Run one condition of one study point in memory (in any process)."""
