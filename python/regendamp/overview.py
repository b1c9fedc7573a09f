"""`regendamp summary DIR`: what any results folder holds — every unit with its files and
whether they are whole (each damaged or missing file named, with why), what made each
study (its kind, base set-up and how it differs from the packaged defaults, sizes,
conditions, variants, perturbations), Table I of the reaching conditions present, their
solver statuses and the units of every column — read only from the folder's manifests
and verified files. `Summary.problems()` lists what a script should not trust
(`regendamp summary --check` exits 1 when there is any)."""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from ._core import ReachSetup
from .atomic import sha256
from .errors import ConfigError, DamagedTable, InvalidInput
from .experiments import reach, reach_files
from .schema import compact
from .store import Store

#: The commands whose units are studies (their manifests record their base set-up).
STUDY_COMMANDS = ("energy", "robustness", "sweep")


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
    #: Per listed file that is not whole: why (`missing`, a checksum that differs, …).
    damaged: dict[str, str] = field(default_factory=dict)
    #: Per study unit: what made it, as lines of Markdown (`study_lines`).
    studies: dict[str, list[str]] = field(default_factory=dict)

    def markdown(self) -> str:
        return render(self)

    def problems(self) -> list[str]:
        """Everything a script should not trust, one line each: damaged or missing files
        (named, with why), unreadable manifests, unlisted files and unfinished commits;
        empty when the folder is whole."""
        out = [f"{name}: {why}" for name, why in self.damaged.items()]
        out += [f"{name}: not a readable manifest (damaged, or not regendamp's)" for name in self.unreadable]
        out += [f"{name}: no manifest lists it" for name in self.unlisted]
        out += [f"{unit}: a killed run's commit is unfinished (the next writer finishes it)" for unit in self.pending]
        for name, u in self.units.items():
            if not u["whole"] and not any(f in self.damaged for f in u["files"]):
                out.append(f"{name}.json: {u.get('problem') or 'its files are not whole'}")
        return out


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
        if not whole:
            out.damaged.update(_file_problems(folder, meta))
        if meta.get("command") in STUDY_COMMANDS:
            out.studies[name] = study_lines(meta)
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
                setup = ReachSetup.from_dict(meta["setup"], warn=False)
                ctx = {"duration": setup["task.steps"] * setup["task.dt"]}
                moves[cond] = store.read_table(name, reach.files(cond)["movements"], context=ctx)
                trials[cond] = store.read_table(name, reach.files(cond)["trials"], context=ctx)
            except (DamagedTable, ConfigError, KeyError, TypeError) as exc:
                out.units[name]["whole"] = False
                out.units[name]["problem"] = str(exc)
                out.damaged.setdefault(f"{name}.json", str(exc))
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


def _file_problems(folder: Path, meta: dict[str, Any]) -> dict[str, str]:
    """Why each file a manifest lists is not whole: missing, not a regular file, or not the
    bytes that were written (size or checksum)."""
    out = {}
    for name, info in meta["files"].items():
        path = folder / name
        try:
            if not path.exists():
                out[name] = f"missing (listed by {meta['unit']}.json)"
            elif not path.is_file():
                out[name] = "not a regular file"
            elif not isinstance(info, dict):
                out[name] = f"no checksum recorded in {meta['unit']}.json"
            elif isinstance(info.get("bytes"), int) and path.stat().st_size != info["bytes"]:
                out[name] = f"damaged: {path.stat().st_size} bytes where {info['bytes']} were written"
            elif sha256(path) != info.get("sha256"):
                out[name] = "damaged: its content is not what was written (checksum differs)"
        except OSError as exc:
            out[name] = f"unreadable: {exc.strerror or exc}"
    return out


def study_lines(meta: dict[str, Any]) -> list[str]:
    """What made a study unit, from its manifest alone: the study's kind and description,
    its base (where it came from, its checksum, whether that file is still the same, its
    settings key and every setting that differs from the packaged defaults), its sizes,
    conditions, modes, variants, perturbations and swept fields."""
    setup = _table(meta, "setup")
    eff, base, details = _table(setup, "effective"), _table(setup, "base"), _table(meta, "details")
    lines = [f"- **study**: {meta.get('command')} (`regendamp {meta.get('command')}`), key `{meta.get('key')}`"]
    if eff.get("description"):
        lines.append(f"- **description**: {_one_line(str(eff['description']))}")
    if not base:
        return [*lines, "- **base**: not recorded (a manifest of an older regendamp)"]
    kind, name = base.get("kind"), base.get("name")
    where = {
        "packaged": "the packaged set-up",
        "variant": f"the packaged cost variant `{name}`",
        "object": f"a {name} object passed to the API",
    }.get(str(kind), f"the file `{name}`")
    if kind == "file":
        digest = base.get("sha256")
        where += f" ({base.get('path')}; sha256 {str(digest)[:16]}…"
        path = Path(str(base.get("path")))
        try:
            now = sha256(path) if path.is_file() else None
        except OSError:
            now = None
        state = "gone from there" if now is None else "unchanged since" if now == digest else "**changed since**"
        where += f"; that file is {state})"
    lines.append(f"- **base**: {where}; {base.get('experiment')} set-up, settings key `{base.get('settings_key')}`")
    diffs = base.get("differences_from_defaults") or []
    if diffs:
        shown = ", ".join(
            f"`{d['field']}` = {_value(d.get('value'))} (default {_value(d.get('default'))})"
            for d in diffs
            if isinstance(d, dict)
        )
        lines.append(f"- **differs from the packaged defaults in**: {shown}")
    else:
        lines.append("- **differs from the packaged defaults in**: nothing")
    targets = _table(_table(base, "setup"), "targets")
    if "trials" in targets:
        n, k = targets.get("trials"), targets.get("per_trial")
        points = details.get("points")
        tasks = f"; {len(points)} points × {len(setup.get('conditions') or [])} conditions" if points else ""
        lines.append(
            f"- **sizes**: {n} trial{'' if n == 1 else 's'} × {k} target{'' if k == 1 else 's'} "
            f"(seed {targets.get('seed')}){tasks}"
        )
    if setup.get("conditions"):
        lines.append(f"- **conditions**: {', '.join(map(str, setup['conditions']))}")
    if eff.get("modes"):
        lines.append(f"- **modes**: {', '.join(map(str, eff['modes']))}")
    if eff.get("variants"):
        lines.append(f"- **cost variants**: {', '.join(map(str, eff['variants']))}")
    perts = eff.get("perturbations")
    if isinstance(perts, dict):
        lines.append(
            "- **perturbations**: "
            + "; ".join(
                f"{_one_line(str(p))} ({', '.join(f'{k} = {_value(v)}' for k, v in f.items()) or 'none'})"
                for p, f in perts.items()
                if isinstance(f, dict)
            )
        )
    trade = _table(eff, "tradeoff")
    if trade:
        lines.append(
            f"- **trade-off**: {trade.get('variant')}, {_fields(trade.get('field'))} over "
            + ", ".join(_value(v) for v in trade.get("values") or [])
        )
    fields = eff.get("fields")
    if isinstance(fields, list):
        design = _table(eff, "design")
        points = details.get("points")
        count = f", {len(points)} points" if isinstance(points, list) else ""
        lines.append(
            f"- **swept**: {eff.get('experiment')} over "
            + ", ".join(f"`{f.get('path')}`" for f in fields if isinstance(f, dict))
            + f" ({design.get('kind', 'grid')}{count})"
        )
    return lines


def _fields(v: Any) -> str:
    """A trade-off's field or fields (several take the same value)."""
    return " = ".join(f"`{f}`" for f in v) if isinstance(v, list) else f"`{v}`"


def _table(d: dict[str, Any], key: str) -> dict[str, Any]:
    """`d[key]` where it is a table (a manifest is read from disk: anything may be there)."""
    v = d.get(key)
    return v if isinstance(v, dict) else {}


def _value(v: Any) -> str:
    return compact(v) if isinstance(v, float | bool) else _one_line(str(v))


def _one_line(text: str) -> str:
    from .errors import one_line

    return one_line(text).replace("|", "\\|")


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
    if s.damaged:
        lines += ["", "Files that are not whole (a rerun of their command redoes them):", ""]
        lines += [f"- `{n}`: {why}" for n, why in s.damaged.items()]
    for name, study in s.studies.items():
        lines += ["", f"## What made `{name}`", "", *study]
    if s.table1 is not None and s.statuses is not None:
        lines += ["", *reach_files.summary_lines(s.table1, s.statuses)]
    if s.columns:
        lines += ["", "## Units", ""]
        for f, cols in s.columns.items():
            lines.append(f"- `{f}`: " + ", ".join(f"{c} [{u}]" for c, u in cols.items()))
    return "\n".join(lines).rstrip() + "\n"
