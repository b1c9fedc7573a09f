"""`regendamp summary DIR`: what any results folder holds — every unit with its files and
whether they are whole, Table I of the reaching conditions present, their solver
statuses and the units of every column — read only from the folder's manifests and
verified files."""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from ._core import ReachSetup
from .errors import ConfigError, DamagedTable, InvalidInput
from .experiments import reach, reach_files
from .store import Store


@dataclass
class Summary:
    """A results folder's units (name → whole or not, command, key), Table I of the reach
    conditions whose files are whole, their status counts, and the units of each table."""

    folder: Path
    units: dict[str, dict[str, Any]] = field(default_factory=dict)
    table1: pd.DataFrame | None = None
    statuses: pd.DataFrame | None = None
    columns: dict[str, dict[str, str]] = field(default_factory=dict)
    #: JSON files that are no readable manifest and no file of a unit: a damaged manifest,
    #: or something not regendamp's.
    unreadable: list[str] = field(default_factory=list)
    #: Other visible files that no manifest lists: another program's, or a unit's whose
    #: manifest is gone.
    unlisted: list[str] = field(default_factory=list)
    #: Units whose commit a killed run began: the next command that writes here finishes it.
    pending: list[str] = field(default_factory=list)

    def markdown(self) -> str:
        return render(self)


def summary(folder: Path | str) -> Summary:
    """Read `folder` (any results folder) without changing it."""
    if not isinstance(folder, str | os.PathLike):
        raise InvalidInput(f"folder must be a path, got {type(folder).__name__}")
    folder = Path(folder)
    if not folder.is_dir():
        raise InvalidInput(f"{folder} is not a results folder")
    store = Store(folder)
    out = Summary(folder)
    trials, moves = {}, {}
    # One listing, read once: the folder may be written meanwhile (a reader takes no lock).
    # Everything but folders: a FIFO, a device or a link is named too (and never read).
    entries = sorted(p for p in folder.iterdir() if not stat.S_ISDIR(_lstat_mode(p)))
    jsons = [p for p in entries if p.suffix == ".json"]
    metas = {p.stem: m for p in jsons if (m := store.manifest(p.stem)) is not None}
    stale = _stale(metas)
    for name, meta in metas.items():
        whole = store.fresh(name, meta["key"]) is not None
        out.units[name] = {
            "whole": whole,
            "command": meta.get("command"),
            "files": sorted(meta["files"]),
            "finished": meta.get("finished"),
        }
        if whole and name in stale:
            whole = out.units[name]["whole"] = False
            out.units[name]["problem"] = "computed from another version of " + ", ".join(
                f"{u}" + ("" if u in metas else " (not in the folder)") for u in stale[name]
            )
        out.columns.update(meta.get("units") or {})
        cond = (meta.get("details") or {}).get("condition")
        if whole and name.startswith("reach_") and cond in reach.CONDITIONS:
            try:
                setup = ReachSetup.from_dict(meta["setup"])
                ctx = {"duration": setup["task.steps"] * setup["task.dt"]}
                moves[cond] = store.read_table(name, reach.files(cond)["movements"], context=ctx)
                trials[cond] = store.read_table(name, reach.files(cond)["trials"], context=ctx)
            except (DamagedTable, ConfigError, KeyError, TypeError) as exc:
                out.units[name]["whole"] = False
                out.units[name]["problem"] = str(exc)
    listed = {f for u in out.units.values() for f in u["files"]}
    # A commit a killed run began names its files; the next writer finishes it.
    pending = {u: rec for u, rec in store.journals().items() if rec}
    out.pending = sorted(pending)
    listed |= {n for rec in pending.values() for n in [*rec["files"], *rec["dropped"]]}
    # (A manifest that a commit replaces meanwhile is gone, or readable, at a second look.)
    out.unreadable = [
        p.name
        for p in jsons
        if p.stem not in out.units and p.name not in listed and os.path.lexists(p) and store.manifest(p.stem) is None
    ]
    out.unlisted = [
        p.name for p in entries if p.suffix != ".json" and not p.name.startswith(".") and p.name not in listed
    ]
    if trials:
        out.table1, out.statuses = reach_files.summary_tables(trials, moves)
    return out


def _stale(metas: dict[str, dict[str, Any]]) -> dict[str, list[str]]:
    """The units computed from another version of one of their inputs (e.g. targets copied
    in from another run), or from a unit that is itself stale, with those inputs: a unit
    is what it was computed from, however whole its own files are."""
    stale: dict[str, list[str]] = {}
    grew = True
    while grew:
        grew = False
        for name, meta in metas.items():
            inputs = meta.get("inputs")
            inputs = inputs if isinstance(inputs, dict) else {}
            bad = [u for u, k in inputs.items() if u not in metas or metas[u]["key"] != k or u in stale]
            if bad and name not in stale:
                stale[name] = bad
                grew = True
    return stale


def _lstat_mode(p: Path) -> int:
    try:
        return os.lstat(p).st_mode
    except OSError:  # removed meanwhile: a reader takes no lock
        return stat.S_IFDIR


def render(s: Summary) -> str:
    """The summary as Markdown."""
    lines = [f"# Results in {s.folder}", ""]
    if s.unreadable:
        lines += [
            "Unreadable manifests (damaged, or not regendamp's; a rerun redoes their unit, and `reach` asks "
            "for --force first, since the files they listed may be another run's): "
            + ", ".join(f"`{n}`" for n in s.unreadable),
            "",
        ]
    if s.pending:
        lines += [
            "A killed run was committing "
            + ", ".join(f"`{n}`" for n in s.pending)
            + "; the next regendamp command that writes here finishes that commit.",
            "",
        ]
    if s.unlisted:
        lines += [
            "Files no manifest lists (another program's, or a unit's whose manifest is gone; `reach` asks for "
            "--force before it replaces such reach files): " + ", ".join(f"`{n}`" for n in s.unlisted),
            "",
        ]
    if not s.units:
        return "\n".join([*lines, "No regendamp results here (no readable manifests).", ""])
    lines += ["| unit | command | files | whole |", "|---|---|---|---|"]
    for name, u in s.units.items():
        whole = "yes" if u["whole"] else f"**no**{': ' + u['problem'] if u.get('problem') else ''}"
        lines.append(f"| {name} | {u['command']} | {len(u['files'])} | {whole} |")
    if s.table1 is not None and s.statuses is not None:
        lines += ["", *reach_files.summary_lines(s.table1, s.statuses)]
    if s.columns:
        lines += ["", "## Units", ""]
        for f, cols in s.columns.items():
            lines.append(f"- `{f}`: " + ", ".join(f"{c} [{u}]" for c, u in cols.items()))
    return "\n".join(lines).rstrip() + "\n"
