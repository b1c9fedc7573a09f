"""The result store: a results folder that is consistent at every moment.

A folder holds *units*: sets of files that appear together, each described by one
manifest `<unit>.json` in one layout (docs/columns.md, "JSON manifests") with one `key`
(the digest of everything that determines its numbers), the checksum of every file, and
the keys of the units it was computed from (`inputs`). The store

- takes the folder's lock for every command that writes (`Store.writing`) and, on taking
  it, finishes the commits that killed runs began (from their journals) and removes the
  temporary files they left (in the cache too); every write checks that the lock file is
  still the folder's (a folder removed under a run stops it);
- reuses a unit only when its key is the one asked for and every file matches its
  checksum and its table schema (`Store.fresh`, `Store.read_table`);
- commits all of a unit's files and its manifest together (`Store.transaction`, through
  a journal that lets a commit cut short by SIGKILL be finished), removing
  in the same commit the files of the unit's previous version that the new one does not
  write, and every unit that was computed from another version of it;
- keeps a keyed cache (`Store.cache`) whose entries carry their key, schema, row count and
  a checksum, verified before use; an entry that does not match is recomputed with a note.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import logging
import os
import platform
import shutil
import sys
import tempfile
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from . import _core
from .atomic import is_real_folder as _real_folder
from .atomic import matches as _matches
from .atomic import read_regular, sha256
from .atomic import temporary as _temporary
from .cache import Cache
from .errors import DamagedTable, InvalidInput
from .interrupts import deferred_interrupts
from .journal import CACHE_DIR, JOURNAL_SCHEMA, Recovery
from .journal import journal_path as _journal
from .journal import plain_name as _plain_name

log = logging.getLogger("regendamp")

MANIFEST_SCHEMA = "regendamp-manifest/1"
#: The folder's lock file, held by every command while it writes.
LOCK_NAME = ".regendamp.lock"


def now() -> _dt.datetime:
    return _dt.datetime.now(_dt.UTC)


def versions() -> dict[str, Any]:
    """What made a result: the package, the extension and the libraries."""
    from importlib.metadata import PackageNotFoundError, version

    def ver(name: str) -> str | None:
        try:
            return version(name)
        except PackageNotFoundError:
            return None

    return {
        "regendamp_version": ver("regendamp") or _core.__version__,
        "core_version": _core.__version__,
        "build_profile": _core.BUILD_PROFILE,
        "git_sha": _core.GIT_SHA or None,
        "git_dirty": _core.GIT_DIRTY,
        "python": platform.python_version(),
        "platform": platform.platform(),
        **{lib: ver(lib) for lib in ("numpy", "pandas", "matplotlib", "pyarrow")},
    }


def jsonable(value: Any) -> Any:
    """`json.dumps`' default: numpy values and paths as plain values."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


# ---------------------------------------------------------------------- the folder


def _identity(path: Path) -> tuple[int, int]:
    st = os.stat(path)
    return st.st_dev, st.st_ino


@dataclass
class _Hold:
    """A folder lock this thread holds: how often it took it, and the lock file's identity."""

    lock: Any
    identity: tuple[int, int]
    count: int = 1


class Store(Recovery):
    """A results folder (see the module's docstring); finishing the commits killed runs
    began is `journal.Recovery`'s."""

    # The folders whose lock this thread holds, with how often it took each: re-entrant in
    # one thread only. Another thread of the process takes the file lock like another
    # process would, and is refused while this one writes.
    _local: ClassVar[threading.local] = threading.local()

    @staticmethod
    def _held() -> dict[Path, _Hold]:
        held: dict[Path, _Hold] = Store._local.__dict__.setdefault("held", {})
        return held

    def __init__(self, folder: Path | str) -> None:
        if not isinstance(folder, str | os.PathLike):
            raise InvalidInput(f"a results folder is a path (str or os.PathLike), got {type(folder).__name__}")
        if not str(folder).strip():
            raise InvalidInput("a results folder needs a name (use '.' for the current folder)")
        self.folder = Path(folder)

    def path(self, name: str) -> Path:
        return self.folder / name

    # ------------------------------------------------------------------ writing

    @contextlib.contextmanager
    def writing(self) -> Iterator[Store]:
        """Make the folder (a writable folder, checked before any work), hold its lock
        while a command writes, complete the commits and clean the leftovers of killed
        runs. A run that fails (or is interrupted) before writing anything leaves no folder
        it made (nor the parents it made for it). Re-entrant in one thread (a report
        running the experiments)."""
        made = [p for p in (self.folder, *self.folder.parents) if not p.exists()]
        took = False
        try:
            # A Ctrl-C while the folder is made and its lock taken comes after, here, where
            # the clean-up below sees it; a refusal leaves `took` False: the folder is
            # another run's then, whoever made it.
            with deferred_interrupts():
                self._prepare()
                took = self._acquire()
            yield self
        except BaseException:
            # Still holding the lock, so that no other run can have begun writing here.
            if took and made and self.folder.is_dir() and {p.name for p in self.folder.iterdir()} <= {LOCK_NAME}:
                shutil.rmtree(self.folder, ignore_errors=True)
                for parent in made[1:]:  # innermost first; each only if nothing else came
                    with contextlib.suppress(OSError):
                        parent.rmdir()
            raise
        finally:
            if took:
                self._release()

    def _prepare(self) -> None:
        path = self.folder
        if path.exists() and not path.is_dir():
            raise InvalidInput(f"output path {path} exists and is not a folder")
        try:
            path.mkdir(parents=True, exist_ok=True)
            fd, probe = tempfile.mkstemp(dir=path, prefix=".write-test-")
            os.close(fd)
            # Not holding the lock yet: the run that holds it may already have removed the
            # probe as a killed run's leftover.
            Path(probe).unlink(missing_ok=True)
        except OSError as exc:
            raise InvalidInput(f"cannot write to output folder {path}: {exc.strerror or exc}") from exc

    def _acquire(self) -> bool:
        """Take the folder's lock (or count one more hold of this thread's), then finish
        what killed runs left; True once held. Refused: `InvalidInput`."""
        from filelock import FileLock, Timeout

        key = self.folder.resolve()
        held = Store._held()
        if key in held:
            held[key].count += 1
            return True
        path = key / LOCK_NAME
        lock = FileLock(path, timeout=0, thread_local=False)
        try:
            lock.acquire()
        except Timeout:
            raise InvalidInput(
                f"another regendamp run is writing into {self.folder}; wait for it to finish or use another --out"
            ) from None
        except OSError as exc:  # e.g. a folder where the lock file belongs
            raise InvalidInput(f"cannot take the lock {path}: {exc.strerror or exc}") from None
        try:
            identity = _identity(path)
        except OSError:
            # The run that held it removed the folder it had made (it failed) after this one
            # opened the file: the lock taken is on a file no other run can see.
            lock.release()
            raise InvalidInput(
                f"another regendamp run was writing into {self.folder} and removed it; run again"
            ) from None
        held[key] = _Hold(lock, identity)
        try:
            done = self.complete_commits()
            gone = self.clean_leftovers()
        except BaseException:
            self._release()
            raise
        for unit in done:
            log.info("completed the commit of %s that a killed run had begun in %s", unit, self.folder)
        if gone:
            log.info("removed %d temporary file(s) a killed run left in %s", len(gone), self.folder)
        return True

    def _release(self) -> None:
        key = self.folder.resolve()
        held = Store._held()
        hold = held[key]
        hold.count -= 1
        if hold.count == 0:
            del held[key]
            hold.lock.release()

    def check_lock(self) -> None:
        """That this thread holds the folder's lock, and that its lock file is still the
        folder's: a folder removed or replaced under a run would otherwise be recreated by
        its next write, unlocked, while another run takes a new lock there."""
        hold = Store._held().get(self.folder.resolve())
        if hold is None:
            raise InvalidInput(f"internal: writing into {self.folder} without holding its lock")
        try:
            same = _identity(self.folder / LOCK_NAME) == hold.identity
        except OSError:
            same = False
        if not same:
            raise InvalidInput(
                f"{self.folder} was removed or replaced while this run wrote into it; nothing more was written"
            )

    def holds_lock(self) -> bool:
        """Whether this thread holds the folder's lock (every writer must)."""
        return self.folder.resolve() in Store._held()

    def transaction(
        self,
        unit: str,
        *,
        command: str,
        key: str,
        inputs: Mapping[str, str] | None = None,
        setup: Any = None,
        seed: int | None = None,
        run: Mapping[str, Any] | None = None,
        started: _dt.datetime | None = None,
    ) -> Transaction:
        """A new version of `unit`: add its files, then `commit()` (or use it as a context
        manager, which commits on success and discards everything on an exception)."""
        self.check_lock()
        return Transaction(
            self,
            unit,
            {
                "schema": MANIFEST_SCHEMA,
                "unit": unit,
                "command": command,
                "key": key,
                "inputs": dict(inputs or {}),
                "setup": setup,
                "seed": seed,
                "run": dict(run or {}),
                "started": (started or now()).isoformat(timespec="seconds"),
            },
        )

    # ------------------------------------------------------------------ reading

    def manifest(self, unit: str) -> dict[str, Any] | None:
        """The unit's manifest, or None if it has none in this layout. Only a regular file
        of at most `MAX_JSON_BYTES` is read, without blocking: a FIFO, a device, a link or
        a huge file named `<unit>.json` is no manifest (and cannot hang or fill a reader)."""
        try:
            meta = json.loads(read_regular(self.folder / f"{unit}.json"))
        except (OSError, ValueError, RecursionError):
            return None
        if not isinstance(meta, dict) or meta.get("schema") != MANIFEST_SCHEMA or meta.get("unit") != unit:
            return None
        if not isinstance(meta.get("files"), dict) or not isinstance(meta.get("key"), str):
            return None
        # The parts readers walk have our shapes, or it is no manifest of ours (a list of
        # inputs made a commit raise TypeError, a list of details summary AttributeError).
        inputs, units = meta.get("inputs"), meta.get("units")
        if not (inputs is None or (isinstance(inputs, dict) and all(isinstance(k, str) for k in inputs.values()))):
            return None
        if not (units is None or (isinstance(units, dict) and all(isinstance(u, dict) for u in units.values()))):
            return None
        if not isinstance(meta.get("details"), dict | None) or not isinstance(meta.get("run"), dict | None):
            return None
        if not all(_plain_name(n) and n != f"{unit}.json" for n in meta["files"]):
            return None  # names outside the folder (or hidden, or its own): no unit of ours
        return meta

    def manifests(self) -> dict[str, dict[str, Any]]:
        """Every unit of the folder, by name."""
        out = {}
        for p in sorted(self.folder.glob("*.json")):
            meta = self.manifest(p.stem)
            if meta is not None:
                out[p.stem] = meta
        return out

    def fresh(self, unit: str, key: str, need: Iterable[str] = ()) -> dict[str, Any] | None:
        """The unit's manifest if its key is `key`, it lists every file of `need`, and
        every file it lists is present with its recorded checksum; else None."""
        meta = self.manifest(unit)
        if meta is None or meta["key"] != key:
            return None
        files = meta["files"]
        if any(n not in files for n in need):
            return None
        if not all(_matches(self.folder / name, info) for name, info in files.items()):
            return None
        return meta

    def holds(self, unit: str, key: str, names: Iterable[str]) -> dict[str, Any] | None:
        """The unit's manifest if its key is `key` and it lists every file of `names`,
        each present with its recorded checksum (its other files may be missing, as a
        deleted figure that is redrawn from the tables); else None."""
        meta = self.manifest(unit)
        if meta is None or meta["key"] != key:
            return None
        files = meta["files"]
        if not all(n in files and _matches(self.folder / n, files[n]) for n in names):
            return None
        return meta

    def read_table(
        self,
        unit: str,
        name: str,
        *,
        rows: int | None = None,
        context: Mapping[str, float] | None = None,
        extra: Any = (),
        columns: list[str] | None = None,
        filters: Any = None,
        spec: Any = None,
    ) -> Any:
        """File `name` of `unit` as a DataFrame, verified: listed in the manifest with a
        matching checksum, and valid against its schema (`spec`, default the file's in the
        dictionary; `DamagedTable` otherwise). `columns`/`filters` read part of a parquet
        file (then only the checksum is checked)."""
        import pandas as pd

        from . import schema

        meta = self.manifest(unit)
        path = self.folder / name
        info = (meta or {}).get("files", {}).get(name)
        if meta is None or not _matches(path, info):
            raise DamagedTable(f"{path} is missing, damaged or not listed by {unit}.json")
        try:
            if name.endswith(".parquet"):
                df = pd.read_parquet(path, columns=columns, filters=filters)
            else:
                df = pd.read_csv(path)
        except Exception as exc:
            raise DamagedTable(f"cannot read {path}: {exc}") from None
        if columns is not None or filters is not None:
            return df
        spec = spec or schema.table(info.get("table") or name)
        return spec.check(df, rows=rows, context=context, where=str(path), extra=extra)

    def dependents(self, unit: str, key: str) -> list[str]:
        """The units that a new version of `unit` with `key` would make stale: those
        computed from another version of it, and (transitively) theirs."""
        metas = self.manifests()
        changed = {unit: key}
        stale: list[str] = []
        grew = True
        while grew:
            grew = False
            for name, meta in metas.items():
                if name in stale or name in changed:
                    continue
                inputs = meta.get("inputs") or {}
                if any(u in inputs and (k is None or inputs[u] != k) for u, k in changed.items()):
                    stale.append(name)
                    changed[name] = None  # type: ignore[assignment]
                    grew = True
        return stale

    def remove(self, unit: str) -> None:
        """Remove a unit: its files and its manifest."""
        meta = self.manifest(unit)
        with deferred_interrupts():
            for name in (meta or {}).get("files", {}):
                p = self.folder / name
                if p.is_file():
                    p.unlink()
            (self.folder / f"{unit}.json").unlink(missing_ok=True)

    # ------------------------------------------------------------------ cache

    def cache(self, namespace: str) -> Cache:
        """The cache entries under `namespace` (e.g. `reach-VSVD-<key>`, `study`): only for
        the lock's holder, since loading an entry removes it when it is damaged. The cache
        and its namespace are folders of this results folder: a link there (to a folder
        elsewhere, whose files the cache would write, clean and remove) is refused."""
        self.check_lock()
        for path in (self.folder / CACHE_DIR, self.folder / CACHE_DIR / namespace):
            if os.path.lexists(path) and not _real_folder(path):
                raise InvalidInput(
                    f"{path} is a link or not a folder; the cache lives in a folder of its own: remove it and run again"
                )
        return Cache(self.folder / CACHE_DIR / namespace)

    def prune_cache(self) -> None:
        """Remove the cache folder once no entry is left in it (a link there is left)."""
        root = self.folder / CACHE_DIR
        if not _real_folder(root):
            return
        for top, folders, files in os.walk(root, followlinks=False):
            if files or not all(_real_folder(Path(top) / f) for f in folders):
                return  # an entry, or something not ours, is left
        shutil.rmtree(root, ignore_errors=True)


class Transaction:
    """The files of one new version of a unit, written to temporary files and renamed onto
    their names together with the manifest (see `Store.transaction`)."""

    def __init__(self, store: Store, unit: str, manifest: dict[str, Any]) -> None:
        self.store = store
        self.unit = unit
        self.manifest = manifest
        #: What the unit adds to its manifest (`details`).
        self.details: dict[str, Any] = {}
        #: Cache entries (`.cache/<namespace>/<entry>`) that the commit removes once the
        #: unit holds their results: in its journal, so that a kill cannot leave them.
        self.forget: list[str] = []
        self._files: dict[str, tuple[Path, str | None, int | None]] = {}

    def __enter__(self) -> Transaction:
        return self

    def __exit__(self, kind: Any, value: Any, tb: Any) -> None:
        if kind is None:
            self.commit()
        else:
            self.abort()

    def path(self, name: str, table: str | None = None, rows: int | None = None) -> Path:
        """A temporary file that becomes `name` on commit."""
        if name in self._files:
            raise InvalidInput(f"internal: {name} is written twice in one commit")
        self.store.check_lock()
        try:
            tmp = _temporary(self.store.folder / name)
        except OSError:
            self.store.check_lock()
            raise
        self._files[name] = (tmp, table, rows)
        return tmp

    def table(
        self,
        df: Any,
        name: str,
        *,
        context: Mapping[str, float] | None = None,
        extra: Any = (),
        schema_name: str | None = None,
    ) -> None:
        """A table, checked against its schema before it is written (CSV or Parquet by
        the name's suffix; Parquet with zstd)."""
        from . import schema

        spec = schema.table(schema_name or name)
        checked = spec.check(df, context=context, where=name, extra=extra)
        tmp = self.path(name, spec.name, len(checked))
        if name.endswith(".parquet"):
            checked.to_parquet(tmp, index=False, compression="zstd")
        else:
            checked.to_csv(tmp, index=False)
        self.manifest.setdefault("units", {})[name] = {c.name: c.unit for c in spec.with_extra(extra)}

    def figure(self, stem: str, formats: Iterable[str], draw: Callable[[dict[str, Path]], None]) -> None:
        """A figure in each of `formats`, drawn by `draw({format: path})`."""
        draw({f: self.path(f"{stem}.{f}") for f in formats})

    def text(self, text: str, name: str) -> None:
        self.path(name).write_text(text)

    def names(self) -> list[str]:
        return list(self._files)

    def commit(self) -> list[Path]:
        """Rename every file onto its name and write the manifest, with Ctrl-C held back:
        the old manifest goes first (so no reader pairs it with new files), the new one
        last; then the previous version's files that this one does not write, and every
        unit computed from another version of this one, are removed. A journal written
        before the first rename lets the next run that takes the lock finish a commit that
        a SIGKILL cut short (`Store.complete_commits`)."""
        store, folder = self.store, self.store.folder
        manifest_tmp: Path | None = None
        journal_tmp: Path | None = None
        try:  # until the renames, a Ctrl-C (or any error) leaves no temporary file behind
            store.check_lock()
            for name in [*self._files, f"{self.unit}.json"]:
                target = folder / name
                if target.is_dir() or (target.exists() and not target.is_file()):
                    raise InvalidInput(f"cannot write {target}: something other than a file is in the way")
            files = {}
            for name, (tmp, table, rows) in self._files.items():
                files[name] = {"sha256": sha256(tmp), "bytes": tmp.stat().st_size, "rows": rows, "table": table}
            meta = dict(self.manifest)
            meta["files"] = files
            meta["details"] = self.details
            meta["argv"] = sys.argv
            meta.update(versions())
            meta["finished"] = now().isoformat(timespec="seconds")
            manifest_tmp = _temporary(folder / f"{self.unit}.json")
            manifest_tmp.write_text(json.dumps(meta, indent=2, default=jsonable, allow_nan=True) + "\n")
            old = store.manifest(self.unit)
            stale = store.dependents(self.unit, meta["key"])
            dropped = [n for n in (old or {}).get("files", {}) if n not in files]
            journal = {
                "schema": JOURNAL_SCHEMA,
                "unit": self.unit,
                "manifest": manifest_tmp.name,
                "files": {name: tmp.name for name, (tmp, _, _) in self._files.items()},
                "dropped": dropped,
                "stale": stale,
                "cache": self.forget,
            }
            journal_tmp = _temporary(_journal(folder, self.unit))
            journal_tmp.write_text(json.dumps(journal, indent=2) + "\n")
            store.check_lock()  # (again: the hashing may have taken a while)
        except BaseException as exc:
            for leftover in (manifest_tmp, journal_tmp):
                if leftover is not None:
                    leftover.unlink(missing_ok=True)
            self.abort()
            if isinstance(exc, OSError):
                store.check_lock()  # the folder went meanwhile: say so, not its errno
            raise
        done: list[Path] = []
        with deferred_interrupts():
            try:
                os.replace(journal_tmp, _journal(folder, self.unit))
                (folder / f"{self.unit}.json").unlink(missing_ok=True)
                for name, (tmp, _, _) in self._files.items():
                    os.replace(tmp, folder / name)
                    done.append(folder / name)
                os.replace(manifest_tmp, folder / f"{self.unit}.json")
            except OSError as exc:
                for p in done:
                    p.unlink(missing_ok=True)
                for leftover in (manifest_tmp, journal_tmp, _journal(folder, self.unit)):
                    leftover.unlink(missing_ok=True)
                self.abort()
                store.check_lock()
                raise InvalidInput(
                    f"could not write the result files into {folder} ({exc.strerror or exc}); none of this set was kept"
                ) from exc
            store._finish(self.unit, dropped, stale, self.forget)
        self._files.clear()
        return [*done, folder / f"{self.unit}.json"]

    def abort(self) -> None:
        for tmp, _, _ in self._files.values():
            tmp.unlink(missing_ok=True)
        self._files.clear()
