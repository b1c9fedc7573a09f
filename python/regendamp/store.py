"""The result store: a results folder that is consistent at every moment.

A folder holds *units*: sets of files that appear together, each described by one
manifest `<unit>.json` in one layout (docs/columns.md, "JSON manifests") with one `key`
(the digest of everything that determines its numbers), the checksum of every file, and
the keys of the units it was computed from (`inputs`). The store

- takes the folder's lock for every command that writes (`Store.writing`) and, on taking
  it, removes what killed runs left behind (temporary files, in the cache too);
- reuses a unit only when its key is the one asked for and every file matches its
  checksum and its table schema (`Store.fresh`, `Store.read_table`);
- commits all of a unit's files and its manifest together (`Store.transaction`), removing
  in the same commit the files of the unit's previous version that the new one does not
  write, and every unit that was computed from another version of it;
- keeps a keyed cache (`Store.cache`) whose entries carry their key, schema, row count and
  a checksum, verified before use; an entry that does not match is recomputed with a note.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import json
import logging
import os
import platform
import shutil
import sys
import tempfile
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any, ClassVar

from . import _core
from .errors import DamagedTable, InvalidInput
from .interrupts import deferred_interrupts

log = logging.getLogger("regendamp")

MANIFEST_SCHEMA = "regendamp-manifest/1"
#: The folder's lock file, held by every command while it writes.
LOCK_NAME = ".regendamp.lock"
#: Where cache entries live, inside the results folder.
CACHE_DIR = ".cache"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: Mode of result files: what `open()` would give (temporary files start at 0600).
FILE_MODE = 0o666 & ~_umask()


def now() -> _dt.datetime:
    return _dt.datetime.now(_dt.UTC)


def _temporary(target: Path) -> Path:
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    os.close(fd)
    os.chmod(tmp, FILE_MODE)
    return Path(tmp)


def _plain_name(name: Any) -> bool:
    """Whether a manifest's file name is a plain, visible file name of the folder itself:
    a manifest is read from disk, and the store removes the files it lists."""
    return (
        isinstance(name, str)
        and bool(name)
        and not name.startswith(".")
        and "/" not in name
        and "\\" not in name
        and "\x00" not in name
        and Path(name).name == name
    )


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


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


class Store:
    """A results folder (see the module's docstring)."""

    # The folders whose lock this thread holds, with how often it took each: re-entrant in
    # one thread only. Another thread of the process takes the file lock like another
    # process would, and is refused while this one writes.
    _local: ClassVar[threading.local] = threading.local()

    @staticmethod
    def _held() -> dict[Path, int]:
        held: dict[Path, int] = Store._local.__dict__.setdefault("held", {})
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
        while a command writes, and clean the leftovers of killed runs. A run that fails
        before writing anything leaves no folder it made (nor the parents it made for it).
        Re-entrant in one thread (a report running the experiments)."""
        made = [p for p in (self.folder, *self.folder.parents) if not p.exists()]
        self._prepare()
        # Refused the lock: the folder is another run's now, whoever made it.
        with self._lock():
            try:
                yield self
            except BaseException:
                # Still holding the lock, so that no other run can have begun writing here.
                if made and self.folder.is_dir() and {p.name for p in self.folder.iterdir()} <= {LOCK_NAME}:
                    shutil.rmtree(self.folder, ignore_errors=True)
                    for parent in made[1:]:  # innermost first; each only if nothing else came
                        with contextlib.suppress(OSError):
                            parent.rmdir()
                raise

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

    @contextlib.contextmanager
    def _lock(self) -> Iterator[None]:
        from filelock import FileLock, Timeout

        key = self.folder.resolve()
        held = Store._held()
        if held.get(key):
            held[key] += 1
            try:
                yield
            finally:
                held[key] -= 1
            return
        lock = FileLock(key / LOCK_NAME, timeout=0, thread_local=False)
        try:
            lock.acquire()
        except Timeout:
            raise InvalidInput(
                f"another regendamp run is writing into {self.folder}; wait for it to finish or use another --out"
            ) from None
        except OSError as exc:  # e.g. a folder where the lock file belongs
            raise InvalidInput(f"cannot take the lock {key / LOCK_NAME}: {exc.strerror or exc}") from None
        if not (key / LOCK_NAME).is_file():
            # The run that held it removed the folder it had made (it failed) after this one
            # opened the file: the lock taken is on a file no other run can see.
            lock.release()
            raise InvalidInput(
                f"another regendamp run was writing into {self.folder} and removed it; run again"
            ) from None
        held[key] = 1
        try:
            gone = self.clean_leftovers()
            if gone:
                log.info("removed %d temporary file(s) a killed run left in %s", len(gone), self.folder)
            yield
        finally:
            del held[key]
            lock.release()

    def holds_lock(self) -> bool:
        """Whether this thread holds the folder's lock (every writer must)."""
        return bool(Store._held().get(self.folder.resolve()))

    def clean_leftovers(self) -> list[Path]:
        """Temporary files of runs that were killed before they could remove them."""
        gone = []
        for p in [*self.folder.glob(".*.tmp"), *self.folder.glob(".write-test-*")]:
            if p.is_file():
                p.unlink(missing_ok=True)
                gone.append(p)
        cache = self.folder / CACHE_DIR
        if cache.is_dir():
            for p in cache.rglob(".*.tmp"):
                if p.is_file():
                    p.unlink(missing_ok=True)
                    gone.append(p)
        return gone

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
        if not self.holds_lock():
            raise InvalidInput(f"internal: writing {unit} into {self.folder} without holding its lock")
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
        """The unit's manifest, or None if it has none in this layout."""
        try:
            meta = json.loads((self.folder / f"{unit}.json").read_text())
        except (OSError, ValueError):
            return None
        if not isinstance(meta, dict) or meta.get("schema") != MANIFEST_SCHEMA or meta.get("unit") != unit:
            return None
        if not isinstance(meta.get("files"), dict) or not isinstance(meta.get("key"), str):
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
        for name, info in files.items():
            p = self.folder / name
            if not p.is_file() or not isinstance(info, dict) or info.get("sha256") != sha256(p):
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
        if meta is None or not isinstance(info, dict) or not path.is_file() or info.get("sha256") != sha256(path):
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
        the lock's holder, since loading an entry removes it when it is damaged."""
        if not self.holds_lock():
            raise InvalidInput(f"internal: using the cache of {self.folder} without holding its lock")
        return Cache(self.folder / CACHE_DIR / namespace)

    def prune_cache(self) -> None:
        """Remove the cache folder once no entry is left in it."""
        root = self.folder / CACHE_DIR
        if root.is_dir() and not any(p.is_file() for p in root.rglob("*")):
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
        tmp = _temporary(self.store.folder / name)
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
        unit computed from another version of this one, are removed."""
        store, folder = self.store, self.store.folder
        manifest_tmp: Path | None = None
        try:  # until the renames, a Ctrl-C (or any error) leaves no temporary file behind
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
        except BaseException:
            if manifest_tmp is not None:
                manifest_tmp.unlink(missing_ok=True)
            self.abort()
            raise
        done: list[Path] = []
        with deferred_interrupts():
            try:
                (folder / f"{self.unit}.json").unlink(missing_ok=True)
                for name, (tmp, _, _) in self._files.items():
                    os.replace(tmp, folder / name)
                    done.append(folder / name)
                os.replace(manifest_tmp, folder / f"{self.unit}.json")
            except OSError as exc:
                for p in done:
                    p.unlink(missing_ok=True)
                manifest_tmp.unlink(missing_ok=True)
                self.abort()
                raise InvalidInput(
                    f"could not write the result files into {folder} ({exc.strerror or exc}); none of this set was kept"
                ) from exc
            for name in (old or {}).get("files", {}):
                if name not in files and (folder / name).is_file():
                    (folder / name).unlink()
            for unit in stale:
                store.remove(unit)
                log.info("removed %s: it was computed from other results of %s", unit, self.unit)
        self._files.clear()
        return [*done, folder / f"{self.unit}.json"]

    def abort(self) -> None:
        for tmp, _, _ in self._files.values():
            tmp.unlink(missing_ok=True)
        self._files.clear()


# ---------------------------------------------------------------------- cache


class Cache:
    """Keyed entries, one Parquet file each, that carry their key, schema name, row count
    and a checksum of their content in the file's metadata; `load` verifies all of them."""

    META = b"regendamp"

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    def _path(self, key: str) -> Path:
        return self.folder / f"{key}.parquet"

    @staticmethod
    def checksum(df: Any) -> str:
        import pandas as pd

        h = hashlib.sha256(",".join(map(str, df.columns)).encode())
        h.update(pd.util.hash_pandas_object(df, index=False).to_numpy().tobytes())
        return h.hexdigest()

    def load(
        self, key: str, table: str | None = None, rows: int | None = None, context: Mapping[str, float] | None = None
    ) -> Any:
        """The entry `key` if it is whole and is what it says (else None, with a note, and
        the entry removed)."""
        import pyarrow.parquet as pq

        from . import schema

        p = self._path(key)
        if not p.is_file():
            return None
        try:
            t = pq.read_table(p)
            meta = json.loads((t.schema.metadata or {})[self.META])
            df = t.to_pandas()
            if meta.get("key") != key:
                raise DamagedTable(f"it was made for key {meta.get('key')!r}")
            if meta.get("table") != table:
                raise DamagedTable(f"it holds {meta.get('table')!r}, not {table!r}")
            if meta.get("rows") != len(df) or (rows is not None and len(df) != rows):
                raise DamagedTable(f"it has {len(df)} rows; {rows if rows is not None else meta.get('rows')} expected")
            if meta.get("checksum") != self.checksum(df):
                raise DamagedTable("its content does not match its checksum")
            if table is not None:
                df = schema.table(table).check(df, context=context, where=f"cache entry {p.name}")
        except Exception as exc:
            reason = str(exc) if isinstance(exc, DamagedTable) else f"it cannot be read ({type(exc).__name__})"
            log.warning("cache entry %s is not usable (%s); recomputing it", p, reason)
            p.unlink(missing_ok=True)
            return None
        return df

    def save(self, key: str, df: Any, table: str | None = None) -> None:
        """Store `df` as entry `key` (atomically; an existing entry is replaced)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        t = pa.Table.from_pandas(df, preserve_index=False)
        meta = {"key": key, "table": table, "rows": len(df), "checksum": self.checksum(df)}
        t = t.replace_schema_metadata({**(t.schema.metadata or {}), self.META: json.dumps(meta).encode()})
        target = self._path(key)
        tmp = _temporary(target)
        try:
            pq.write_table(t, tmp)
            os.replace(tmp, target)
        finally:
            tmp.unlink(missing_ok=True)

    def remove(self, key: str) -> None:
        self._path(key).unlink(missing_ok=True)

    def clear(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)
