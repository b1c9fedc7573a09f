"""Long core calls in a worker thread, so that Ctrl-C is always heard.

The core releases the GIL and works on its own threads; the main thread waits on an
Event, reports progress, and on Ctrl-C asks the core (through a `RunControl`) to stop
after the items under way. A second Ctrl-C changes nothing: what finished is kept.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any, TypeVar

from . import _core, interrupts

T = TypeVar("T")
ProgressHook = Callable[[int, int], None]
#: How often progress is polled while the core works, s.
POLL_SECONDS = 0.1


def run_in_worker(
    name: str, work: Callable[[Any], T], total: int, on_progress: ProgressHook | None = None
) -> tuple[T | None, bool]:
    """Run `work(control)` in a thread; return its result and whether Ctrl-C stopped it.

    An exception of `work` is raised here, except `Cancelled` after a Ctrl-C (the result
    is then None). An exception of `on_progress` stops the core and is raised.
    """
    control = _core.RunControl()
    box: dict[str, Any] = {}
    finished = threading.Event()

    def target() -> None:
        try:
            box["result"] = work(control)
        except BaseException as exc:
            box["error"] = exc
        finally:
            finished.set()

    # Wait on an Event, not Thread.join: a join interrupted by Ctrl-C can leave the thread
    # reported as not alive while it still runs (CPython gh-90882).
    worker = threading.Thread(target=target, name=name, daemon=True)
    if on_progress is not None:
        # Before any work: the first report is of what was done before (resumed), not of
        # what the core finished before the first poll. A Ctrl-C here stops it as later.
        try:
            on_progress(0, total)
        except KeyboardInterrupt:
            return None, True
    worker.start()
    interrupted = False
    while not finished.is_set():
        try:
            finished.wait(timeout=POLL_SECONDS)
            if interrupts.requested() and not interrupted:
                raise KeyboardInterrupt  # one that Python swallowed elsewhere
            if on_progress is not None and not interrupted:
                on_progress(control.movements_done(), total)
        except KeyboardInterrupt:
            interrupted = True
            control.cancel()
        except BaseException:
            control.cancel()
            _wait(finished)
            raise
    _wait(finished)
    worker.join()
    if on_progress is not None and not interrupted:
        on_progress(control.movements_done(), total)
    error = box.get("error")
    if error is not None:
        if interrupted and isinstance(error, _core.Cancelled):
            return None, True
        raise error
    return box["result"], interrupted


def _wait(finished: threading.Event) -> None:
    """Wait for the worker, through any number of further Ctrl-Cs."""
    while not finished.is_set():
        try:
            finished.wait(timeout=POLL_SECONDS)
        except KeyboardInterrupt:
            continue
