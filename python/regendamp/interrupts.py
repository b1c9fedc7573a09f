"""Ctrl-C, never lost and never noisy: the command's SIGINT handler records the request
before it raises, so that an interrupt Python swallows (one that lands in a garbage-
collector callback or a `__del__`) still stops the run — long loops poll `requested()`,
and the command ends with 130 whatever happened to the exception."""

from __future__ import annotations

import os
import signal
import threading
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
