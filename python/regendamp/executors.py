"""Where a study's tasks run: here, one after another (each task's trials in parallel in
the core), or in chunks on a Dask cluster (an embedded `LocalCluster` or a running
scheduler). Options are checked before anything starts; a task's result never depends on
the executor or the number of workers (only its wall time does)."""

from __future__ import annotations

import contextlib
import logging
import math
import os
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from .errors import InvalidInput
from .interrupts import deferred_interrupts

#: The most Dask worker processes a local cluster may start.
MAX_WORKERS = 256
#: How long to wait for a scheduler to answer, s.
CONNECT_TIMEOUT = 5.0
#: The least work one Dask task should hold, s (so that scheduling overhead stays small).
TASK_SECONDS = 0.5
_ADDRESS = re.compile(r"^(tcp|tls|inproc|ucx)://[^\s/:]+(:\d{1,5})?$")

Done = Callable[[int, Any], None]


@dataclass(frozen=True)
class Local:
    """Tasks one after another in this process."""

    jobs: int = 0

    def describe(self) -> dict[str, Any]:
        return {"executor": "local", "jobs": self.jobs}

    def run(self, tasks: Sequence[Any], fn: Callable[[Any, int], Any], done: Done, seconds: float) -> dict[str, Any]:
        for i, t in enumerate(tasks):
            done(i, fn(t, self.jobs))
        return self.describe()


@dataclass(frozen=True)
class Dask:
    """Chunks of tasks on a Dask cluster: `client`, or a client of `scheduler`
    (`tcp://host:8786`), or of a `LocalCluster` of `workers` processes (default one per
    core). Each worker runs its chunk with one core thread (`jobs = 1`)."""

    scheduler: str | None = None
    workers: int | None = None
    client: Any = None
    chunk: int | None = None

    def __post_init__(self) -> None:
        if self.scheduler is not None and self.workers is not None:
            raise InvalidInput("give a scheduler (a running cluster) or workers (a local one), not both")
        if self.scheduler is not None and (not isinstance(self.scheduler, str) or not _ADDRESS.match(self.scheduler)):
            raise InvalidInput(f"scheduler must be an address such as tcp://HOST:8786, got {self.scheduler!r}")
        for name, v, hi in (("workers", self.workers, MAX_WORKERS), ("chunk", self.chunk, 10**6)):
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= hi):
                raise InvalidInput(f"{name} must be an integer in [1, {hi}], got {v!r}")
        try:
            import dask.distributed
        except ImportError:  # pragma: no cover - depends on the installation
            raise InvalidInput("the dask executor needs dask.distributed: pip install 'regendamp[dask]'") from None
        if self.client is not None and not isinstance(self.client, dask.distributed.Client):
            raise InvalidInput(f"client must be a dask.distributed.Client, got {type(self.client).__name__}")

    def describe(self) -> dict[str, Any]:
        return {"executor": "dask", "jobs": 1, "scheduler": self.scheduler, "workers": self.workers}

    @contextlib.contextmanager
    def _client(self) -> Iterator[Any]:
        from dask.distributed import Client, LocalCluster

        if self.client is not None:
            yield self.client
            return
        client = cluster = None
        try:
            # A Ctrl-C while the cluster starts is held back until it has started (and is
            # then delivered here), so that it can be closed: a half-started cluster leaks
            # its processes.
            with _quiet_dask(), deferred_interrupts():
                if self.scheduler is not None:
                    try:
                        client = Client(self.scheduler, timeout=CONNECT_TIMEOUT)
                    except (OSError, TimeoutError) as exc:
                        raise InvalidInput(
                            f"cannot reach the Dask scheduler at {self.scheduler} within {CONNECT_TIMEOUT:g} s ({exc})"
                        ) from None
                else:
                    cluster = LocalCluster(
                        n_workers=self.workers or os.cpu_count() or 1,
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=None,
                        # Workers log at CRITICAL only: a task's error reaches us through its
                        # future, and on Ctrl-C a worker that loses its scheduler logs a comm
                        # traceback at ERROR (heartbeat failures) while the cluster closes.
                        silence_logs=logging.CRITICAL,
                    )
                    client = Client(cluster)
            yield client
        finally:
            with _quiet_dask(), deferred_interrupts():
                if client is not None:
                    client.close()
                if cluster is not None:
                    cluster.close()

    def run(self, tasks: Sequence[Any], fn: Callable[[Any, int], Any], done: Done, seconds: float) -> dict[str, Any]:
        """Run `fn(task, 1)` for every task in chunks of about `TASK_SECONDS` of estimated
        work (`seconds` per task); chunks lost with their worker are rerun (`retries=2`).
        On Ctrl-C the futures are cancelled and the cluster closed quietly."""
        from dask.distributed import as_completed

        with self._client() as client:
            workers = len(client.scheduler_info()["workers"]) or (self.workers or 1)
            size = self.chunk or max(
                1, min(math.ceil(TASK_SECONDS / max(seconds, 1e-6)), math.ceil(len(tasks) / workers))
            )
            chunks = [list(range(i, min(i + size, len(tasks)))) for i in range(0, len(tasks), size)]
            futures = client.map(_chunk, [[tasks[i] for i in c] for c in chunks], fn=fn, retries=2, pure=False)
            index = {f.key: c for f, c in zip(futures, chunks, strict=True)}
            try:
                for fut in as_completed(futures):
                    for i, result in zip(index[fut.key], fut.result(), strict=True):
                        done(i, result)
            except BaseException:
                with _quiet_dask():
                    client.cancel(futures)
                raise
            return {**self.describe(), "scheduler": client.scheduler.address, "workers": workers, "chunk_tasks": size}


def _chunk(tasks: list[Any], fn: Callable[[Any, int], Any]) -> list[Any]:
    """One Dask task: several study tasks, one after another, one core thread each."""
    return [fn(t, 1) for t in tasks]


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    """Dask's own loggers say nothing below ERROR meanwhile (no comm tracebacks on Ctrl-C)."""
    loggers = [logging.getLogger(n) for n in ("distributed", "tornado", "asyncio")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


def executor(kind: str, *, jobs: int = 0, **dask: Any) -> Local | Dask:
    """`local` or `dask` (with `scheduler`, `workers`, `client`, `chunk`), checked."""
    if kind == "local":
        given = [k for k, v in dask.items() if v is not None]
        if given:
            raise InvalidInput(f"{', '.join(given)} {'needs' if len(given) == 1 else 'need'} the dask executor")
        return Local(jobs)
    if kind == "dask":
        return Dask(**dask)
    raise InvalidInput(f"unknown executor {kind!r}; choose local or dask")
