"""Result folders: metadata manifests and writes that never leave half a file behind."""

from __future__ import annotations

import contextlib
import datetime as _dt
import fcntl
import json
import os
import platform
import shutil
import signal
import sys
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from . import _core
from .errors import InvalidInput


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: Mode of result files: what `open()` would give (temporary files start at 0600).
FILE_MODE = 0o666 & ~_umask()


def _temporary(target: Path) -> Path:
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    os.close(fd)
    os.chmod(tmp, FILE_MODE)
    return Path(tmp)


def prepare_output_dir(path: Path) -> Path:
    """Create `path` if needed and check that it is a writable folder, before any work."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InvalidInput(f"output path {path} exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise InvalidInput(f"cannot write to output folder {path}: {exc.strerror or exc}") from exc
    return path


@contextlib.contextmanager
def atomic_path(target: Path) -> Iterator[Path]:
    """Yield a temporary path next to `target`; on success it replaces `target` at once."""
    tmp_path = _temporary(Path(target))
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


class Transaction:
    """A set of result files that appear together or not at all.

    `path(name)` hands out a temporary file in the output folder; `commit()` renames every
    one onto its final name; leaving the block with an exception removes them all.
    """

    def __init__(self, out: Path) -> None:
        self.out = Path(out)
        self._pending: list[tuple[Path, Path]] = []
        self._removals: list[Path] = []

    def remove(self, *names: str) -> None:
        """Delete these files (if present) when the transaction commits: results that the
        new files make stale."""
        self._removals += [self.out / n for n in names]

    def path(self, name: str) -> Path:
        target = self.out / name
        tmp = _temporary(target)
        self._pending.append((tmp, target))
        return tmp

    def csv(self, df: Any, name: str) -> None:
        df.to_csv(self.path(name), index=False)

    def json(self, obj: Any, name: str) -> None:
        self.path(name).write_text(json.dumps(obj, indent=2, default=_jsonable) + "\n")

    def text(self, text: str, name: str) -> None:
        self.path(name).write_text(text)

    def commit(self) -> list[Path]:
        """Rename every file onto its name, with Ctrl-C held back meanwhile. If a rename
        fails (a folder in the way, a full disk), every file of the set is removed, new or
        old, so the folder never mixes two runs' files; the error is raised."""
        for _, target in self._pending:
            if target.is_dir() or (target.exists() and not target.is_file()):
                self.abort()
                raise InvalidInput(f"cannot write {target}: something other than a file is in the way")
        done: list[Path] = []
        with deferred_interrupts():
            try:
                for path in self._removals:
                    if path.is_file():
                        path.unlink()
                for tmp, target in self._pending:
                    os.replace(tmp, target)
                    done.append(target)
            except OSError as exc:
                for _, target in self._pending:
                    if target.is_file():
                        target.unlink(missing_ok=True)
                self.abort()
                raise InvalidInput(
                    f"could not write the result files into {self.out} ({exc.strerror or exc}); "
                    "none of this set was kept"
                ) from exc
        self._pending.clear()
        return done

    def abort(self) -> None:
        for tmp, _ in self._pending:
            tmp.unlink(missing_ok=True)
        self._pending.clear()
        self._removals.clear()


@contextlib.contextmanager
def transaction(out: Path) -> Iterator[Transaction]:
    tx = Transaction(out)
    try:
        yield tx
    except BaseException:
        tx.abort()
        raise
    tx.commit()


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Hold back Ctrl-C (SIGINT) for a few renames; one that came meanwhile is raised after.
    Only the main thread can install signal handlers; elsewhere this does nothing."""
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
        # Deliver it as the handler in force would have (it may also mute later ones).
        if callable(previous):
            previous(signal.SIGINT, None)
        elif previous != signal.SIG_IGN:
            raise KeyboardInterrupt


#: Name of the lock file every command holds in its output folder while it writes.
LOCK_NAME = ".regendamp.lock"
_held: dict[Path, int] = {}


@contextlib.contextmanager
def output_lock(out: Path) -> Iterator[None]:
    """Hold the folder's lock while writing into it, so that two runs cannot interleave;
    on taking it, remove what a killed run left behind (hidden temporary files)."""
    key = Path(out).resolve()
    if key in _held:  # this process holds it already (a report running the experiments)
        _held[key] += 1
        try:
            yield
        finally:
            _held[key] -= 1
        return
    fd = os.open(key / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise InvalidInput(
            f"another regendamp run is writing into {out}; wait for it to finish or use another --out"
        ) from None
    _held[key] = 1
    try:
        clean_leftovers(key)
        yield
    finally:
        del _held[key]
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


@contextlib.contextmanager
def writing_into(out: Path) -> Iterator[Path]:
    """Prepare `out` (a writable folder) and hold its lock while a command writes there."""
    created = not Path(out).exists()
    folder = prepare_output_dir(out)
    try:
        with output_lock(folder):
            yield folder
    except BaseException:
        # A run that failed before writing anything leaves no folder it made.
        if created and {p.name for p in folder.iterdir()} <= {LOCK_NAME}:
            shutil.rmtree(folder, ignore_errors=True)
        raise


def clean_leftovers(out: Path) -> list[Path]:
    """Temporary files of a run that was killed before it could remove them."""
    gone = []
    for pattern in (".*.tmp", ".write-test-*", f"{'.reach-cache'}/*/.*.tmp"):
        for p in Path(out).glob(pattern):
            if p.is_file():
                p.unlink(missing_ok=True)
                gone.append(p)
    return gone


#: Files the report derives from the experiments' results (any figure format).
REPORT_FILES = ("report.md", "report.json", "table1.csv", "scores.csv")
REPORT_FIGURES = ("radar", "radar_positive", "multireach", "strategies")


def stale_report(out: Path, experiment: str, key: str | dict[str, str]) -> list[str]:
    """The report files in `out` that were built from other results of `experiment`
    than those with settings key `key` (none if there is no report)."""
    try:
        meta = json.loads((Path(out) / "report.json").read_text())
        recorded = meta["settings_keys"][experiment]
    except (OSError, ValueError, KeyError, TypeError):
        recorded = None
    present = [p.name for p in Path(out).glob("*") if p.name in REPORT_FILES or p.stem in REPORT_FIGURES]
    if not present or recorded == key:
        return []
    return present


def _jsonable(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _git_state() -> dict[str, Any]:
    """The commit the extension was built from (recorded at build time)."""
    return {"git_sha": _core.GIT_SHA or None, "git_dirty": _core.GIT_DIRTY}


def metadata(command: str, parameters: dict[str, Any], seed: int | None, started: _dt.datetime) -> dict[str, Any]:
    """The manifest every result file set carries: what made it, with what, when."""
    from importlib.metadata import PackageNotFoundError, version

    from . import __version__

    def ver(name: str) -> str | None:
        try:
            return version(name)
        except PackageNotFoundError:
            return None

    return {
        "command": command,
        "argv": sys.argv,
        "regendamp_version": __version__,
        "core_version": _core.__version__,
        "build_profile": _core.BUILD_PROFILE,
        "seed": seed,
        "parameters": parameters,
        "started": started.isoformat(timespec="seconds"),
        "finished": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "numpy": ver("numpy"),
        "pandas": ver("pandas"),
        "matplotlib": ver("matplotlib"),
        "pyarrow": ver("pyarrow"),
        **_git_state(),
    }


def now() -> _dt.datetime:
    return _dt.datetime.now(_dt.UTC)
