"""A commit's journal, and the recovery of the commits that killed runs began.

`Store.transaction` writes a unit's files and manifest as temporaries, then its journal
`.<unit>.commit` (every rename still to make, the files the new version drops, the units it
makes stale, the cache entries it takes over), then makes the renames and removes the
journal. A run killed in between leaves the journal: the next writer checks it (a regular
file of our layout, naming only the folder's own files) and finishes the commit
(`Recovery.complete_commits`), and removes the temporaries killed runs left
(`Recovery.clean_leftovers`).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import stat
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .atomic import is_real_folder, is_regular, read_regular
from .interrupts import deferred_interrupts

log = logging.getLogger("regendamp")

#: A commit under way: what its renames are, so that a killed one can be finished.
JOURNAL_SCHEMA = "regendamp-commit/1"
#: Where cache entries live, inside the results folder.
CACHE_DIR = ".cache"


def journal_path(folder: Path, unit: str) -> Path:
    return folder / f".{unit}.commit"


def temporary_name(name: Any) -> bool:
    """Whether a journal's name is of a temporary file in the folder itself."""
    return (
        isinstance(name, str)
        and name.startswith(".")
        and name.endswith(".tmp")
        and "/" not in name
        and "\x00" not in name
    )


def plain_name(name: Any) -> bool:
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


def cache_name(name: Any) -> bool:
    """Whether a journal's name is of a cache entry: `.cache/<namespace>/<entry>.parquet`."""
    if not isinstance(name, str):
        return False
    parts = name.split("/")
    return (
        len(parts) == 3
        and parts[0] == CACHE_DIR
        and all(plain_name(n) for n in parts[1:])
        and parts[2].endswith(".parquet")
    )


class Recovery:
    """The store's part that finishes killed commits (mixed into `store.Store`)."""

    folder: Path

    if TYPE_CHECKING:  # (the store's)

        def manifests(self) -> dict[str, dict[str, Any]]: ...

        def remove(self, unit: str) -> None: ...

        def prune_cache(self) -> None: ...

    def journals(self) -> dict[str, dict[str, Any]]:
        """The journals of commits that killed runs began, by unit, each one checked: a
        regular file of our layout, its unit its name's, its files plain names of the
        folder and its temporaries the folder's, no file it drops listed by another unit,
        and each unit it makes stale (and not yet removed) computed from this one or
        another it makes stale.
        Reading changes nothing (a reader may call it)."""
        out = {}
        metas: dict[str, dict[str, Any]] | None = None
        for path in sorted(self.folder.glob(".*.commit")):
            try:
                if not stat.S_ISREG(os.lstat(path).st_mode):
                    continue  # not a file of ours (a FIFO would block the read)
                rec = json.loads(read_regular(path))
                unit, files, manifest = rec["unit"], rec["files"], rec["manifest"]
                dropped, stale = rec["dropped"], rec["stale"]
                forget = rec.setdefault("cache", [])  # (journals of earlier versions have none)
                ok = (
                    rec["schema"] == JOURNAL_SCHEMA
                    and isinstance(unit, str)
                    and path == journal_path(self.folder, unit)
                    and isinstance(files, dict)
                    and isinstance(dropped, list)
                    and isinstance(stale, list)
                    and all(plain_name(n) for n in [*files, *dropped])
                    and all(temporary_name(t) for t in [manifest, *files.values()])
                    and all(isinstance(u, str) and plain_name(f"{u}.json") for u in stale)
                    and isinstance(forget, list)
                    and all(cache_name(n) for n in forget)
                )
                if ok:
                    metas = self.manifests() if metas is None else metas
                    others = {n for u, m in metas.items() if u != unit for n in m["files"]}
                    ok = not others & set(dropped) and all(
                        u not in metas or {unit, *stale} & set(metas[u].get("inputs") or {}) for u in stale
                    )  # (a stale unit without a manifest any more: already removed)
            except (OSError, ValueError, KeyError, TypeError, RecursionError):
                ok = False
            out[unit if ok else path.name] = rec if ok else {}
        return out

    def complete_commits(self) -> list[str]:
        """Finish the commits that killed runs began (their journal was written, so every
        file of theirs was whole): the renames not yet made, then the manifest, then the
        removals; the units done. A journal that is not one of ours is removed."""
        done = []
        for unit, rec in self.journals().items():
            if not rec:  # `unit` is the file's name then
                with contextlib.suppress(OSError):
                    (self.folder / unit).unlink()
                continue
            files, manifest = rec["files"], rec["manifest"]
            with deferred_interrupts():
                if (self.folder / manifest).is_file():  # cut short before its manifest
                    (self.folder / f"{unit}.json").unlink(missing_ok=True)
                    for name, tmp in files.items():
                        if (self.folder / tmp).is_file():
                            os.replace(self.folder / tmp, self.folder / name)
                    os.replace(self.folder / manifest, self.folder / f"{unit}.json")
                self._finish(unit, rec["dropped"], rec["stale"], rec["cache"])
            done.append(unit)
        return done

    def _finish(self, unit: str, dropped: Iterable[str], stale: Iterable[str], cache: Iterable[str] = ()) -> None:
        """A commit's last step: remove the files of the unit's previous version that the
        new one does not write, the units computed from that version, the cache entries
        whose results the unit now holds (`cache`: `.cache/<namespace>/<entry>`), then its
        journal (so a kill before that is finished by the next writer)."""
        for name in dropped:
            if (self.folder / name).is_file():
                (self.folder / name).unlink()
        for other in stale:
            self.remove(other)
            log.info("removed %s: it was computed from other results of %s", other, unit)
        cache = list(cache)
        if cache and is_real_folder(self.folder / CACHE_DIR):
            for name in cache:
                p = self.folder / name
                if is_real_folder(p.parent):  # (never through a link)
                    p.unlink(missing_ok=True)
            self.prune_cache()
        journal_path(self.folder, unit).unlink(missing_ok=True)

    def clean_leftovers(self) -> list[Path]:
        """Temporary files of runs that were killed before they could remove them."""
        gone = []
        for p in [*self.folder.glob(".*.tmp"), *self.folder.glob(".write-test-*")]:
            if p.is_file():
                p.unlink(missing_ok=True)
                gone.append(p)
        cache = self.folder / CACHE_DIR
        if is_real_folder(cache):  # (never through a link: its target is not ours to clean)
            for root, _, names in os.walk(cache, followlinks=False):
                for name in names:
                    p = Path(root) / name
                    if name.startswith(".") and name.endswith(".tmp") and is_regular(p):
                        p.unlink(missing_ok=True)
                        gone.append(p)
        return gone
