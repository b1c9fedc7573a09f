"""Result folders: metadata manifests and writes that never leave half a file behind."""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import platform
import sys
import tempfile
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
        done = []
        for tmp, target in self._pending:
            os.replace(tmp, target)
            done.append(target)
        self._pending.clear()
        return done

    def abort(self) -> None:
        for tmp, _ in self._pending:
            tmp.unlink(missing_ok=True)
        self._pending.clear()


@contextlib.contextmanager
def transaction(out: Path) -> Iterator[Transaction]:
    tx = Transaction(out)
    try:
        yield tx
    except BaseException:
        tx.abort()
        raise
    tx.commit()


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
