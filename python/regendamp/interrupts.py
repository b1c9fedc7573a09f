"""Ctrl-C, never lost and never noisy: the command's SIGINT handler records the request
before it raises, so that an interrupt Python swallows (one that lands in a garbage-
collector callback or a `__del__`) still stops the run — long loops poll `requested()`,
and the command ends with 130 whatever happened to the exception."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator
from typing import Any

_requested = threading.Event()


def requested() -> bool:
    """Whether Ctrl-C was pressed since the command started."""
    return _requested.is_set()


def reset() -> None:
    _requested.clear()


def first_interrupt(signum: int, frame: Any) -> None:
    """Ctrl-C: the first stops the run (finished work is kept); later ones are ignored, so
    that a burst of them cannot break the clean stop or the exit code (Ctrl-\\ still kills)."""
    _requested.set()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise KeyboardInterrupt


def at_startup(signum: int, frame: Any) -> None:
    """Ctrl-C before the command has started: nothing was done, so stop at once."""
    os.write(2, b"interrupted\n")
    os._exit(130)


def _raced(exc: BaseException | None) -> bool:
    """CPython's word for a Ctrl-C that landed while the SIGINT handler was being switched
    (it finds SIG_IGN or SIG_DFL where the signal was caught, e.g. at `quiet_exit`): the
    same Ctrl-C, not an error."""
    return isinstance(exc, OSError) and str(exc) == f"Signal {int(signal.SIGINT)} ignored due to race condition"


def quiet_unraisable(hook: Any = None) -> Any:
    """A `sys.unraisablehook` that says nothing of a Ctrl-C Python had to swallow (it is
    recorded, and the run stops with 130); anything else goes to `hook` (the default)."""
    previous = hook or sys.__unraisablehook__

    def unraisable(info: Any) -> None:
        if isinstance(info.exc_value, KeyboardInterrupt) or _raced(info.exc_value):
            _requested.set()
            return
        previous(info)

    return unraisable


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Hold back Ctrl-C (SIGINT) for a few renames; one that came meanwhile is delivered
    after, through the handler in force. Only the main thread can install handlers;
    elsewhere this does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        if callable(previous):
            previous(signal.SIGINT, None)
        elif previous != signal.SIG_IGN:
            raise KeyboardInterrupt
