"""The command's terminal: errors (always) and notes (unless --quiet) on stderr, the
library's log records as notes, progress as bars on a terminal and as one line per stage
otherwise, and domain errors and Ctrl-C turned into one line and an exit code."""

from __future__ import annotations

import functools
import logging
import signal
import threading
import time
from collections.abc import Callable
from typing import Any, TypeVar

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from .. import interrupts
from ..errors import Cancelled, RegenError, one_line

err = Console(stderr=True, soft_wrap=True, emoji=False)
#: Progress, notes and warnings: silenced by --quiet (errors never are).
note = Console(stderr=True, soft_wrap=True, emoji=False)
F = TypeVar("F", bound=Callable[..., Any])


class Notes(logging.Handler):
    """The library's notes (logger `regendamp`) on stderr, unless --quiet."""

    def emit(self, record: logging.LogRecord) -> None:
        style = "[yellow]warning:[/] " if record.levelno >= logging.WARNING else ""
        note.print(style + escape(one_line(record.getMessage())))


def handle_errors(fn: F) -> F:
    """Domain errors → a one-line message and exit 1; Ctrl-C → exit 130, work kept. An
    error raised after Ctrl-C is its consequence (a KeyboardInterrupt inside a C
    extension's import surfaces as `ImportError: initialization failed`), so it is told
    as the interrupt it is."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except Cancelled as exc:
            err.print(f"[yellow]interrupted:[/] {escape(one_line(str(exc)))}")
            raise typer.Exit(130) from None
        except KeyboardInterrupt:
            err.print("[yellow]interrupted[/]; no result files were written for the unfinished step")
            raise typer.Exit(130) from None
        except Exception as exc:
            if interrupts.requested():
                err.print("[yellow]interrupted[/]; no result files were written for the unfinished step")
                raise typer.Exit(130) from None
            if not isinstance(exc, (RegenError, ValueError, OSError)):
                raise
            err.print(f"[red]error:[/] {escape(one_line(str(exc)))}")
            raise typer.Exit(1) from None

    return wrapper  # type: ignore[return-value]


class Reporter:
    """A command's progress: `reporter(stage, done, total)`. Bars on a terminal; without
    one (a log, a pipe, a CI job), a line when a stage starts, one every `interval`
    seconds while it runs (done/total, the share, the time spent and an estimate of the
    time left) and one when it ends."""

    def __init__(self, interval: float = 10.0) -> None:
        self.live = not note.quiet and note.is_terminal
        self.bar = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            console=note,
            transient=False,
            disable=not self.live,
        )
        self.tasks: dict[str, Any] = {}
        self.started: dict[str, float] = {}
        self.interval = interval
        #: Per stage still running: (done at its first report, done now, total).
        self.state: dict[str, tuple[int, int, int]] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._ticker: threading.Thread | None = None

    def __enter__(self) -> Reporter:
        self.bar.__enter__()
        if not self.live and not note.quiet:
            self._ticker = threading.Thread(target=self._tick, name="regendamp-progress", daemon=True)
            self._ticker.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        if self._ticker is not None:
            self._ticker.join()
        self.bar.__exit__(*exc)

    def _tick(self) -> None:
        """Off a terminal: a line per running stage every `interval` seconds, so that a
        log sees a long stage alive and how long it has left."""
        while not self._stop.wait(self.interval):
            with self._lock:
                lines = [self.line(stage) for stage in self.state]
            for text in lines:
                note.print(text, markup=False, highlight=False)

    def line(self, stage: str) -> str:
        """`stage: done of total (share), time spent, estimate of the time left`."""
        first, done, total = self.state[stage]
        spent = time.perf_counter() - self.started[stage]
        share = f"{100 * done / total:.0f} %" if total else "—"
        made = done - first  # (resumed work took no time in this run)
        left = f"about {_duration(spent / made * (total - done))} left" if made > 0 else "time left not known yet"
        return f"{stage}: {done} of {total} ({share}), {_duration(spent)} so far, {left}"

    def __call__(self, stage: str, done: int, total: int) -> None:
        with self._lock:
            if stage not in self.tasks:
                self.tasks[stage] = self.bar.add_task(stage, total=total)
                self.started[stage] = time.perf_counter()
                if not self.live and done < total:
                    left = f"{total - done} of {total}" if done else f"{total}"  # (finished ones resumed)
                    note.print(f"{stage}: {left} to do …", markup=False, highlight=False)
                if done < total:
                    self.state[stage] = (done, done, total)
            if self.bar.tasks[self.tasks[stage]].finished:
                return
            self.bar.update(self.tasks[stage], completed=done, total=total)
            if stage in self.state:
                self.state[stage] = (self.state[stage][0], done, total)
            if done >= total:
                self.state.pop(stage, None)
                if not self.live:
                    note.print(
                        f"{stage}: done ({time.perf_counter() - self.started[stage]:.1f} s)",
                        markup=False,
                        highlight=False,
                    )


def _duration(seconds: float) -> str:
    """A duration as a log line says it: `40 s`, `3.5 min`, `2.1 h`."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


# typer (0.29) vendors click; its usage-error classes are reached through its own exports.
_UsageError: type[Exception] = typer.BadParameter.__mro__[1]  # type: ignore[assignment]
_ClickException: type[Exception] = typer.BadParameter.__mro__[2]  # type: ignore[assignment]


def quiet_exit() -> None:
    """The work is over: a further Ctrl-C must not turn the exit into a traceback."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
