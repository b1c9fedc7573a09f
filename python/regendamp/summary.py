"""`regendamp summary DIR`: what any results folder holds — every unit with its files and
whether they are whole, Table I of the reaching conditions present, their solver
statuses and the units of every column — read only from the folder's manifests and
verified files."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from . import analysis, schema
from ._core import ReachSetup
from .errors import ConfigError, DamagedTable, InvalidInput
from .experiments import reach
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

    def markdown(self) -> str:
        return render(self)


def summary(folder: Path | str) -> Summary:
    """Read `folder` (any results folder) without changing it."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InvalidInput(f"{folder} is not a results folder")
    store = Store(folder)
    out = Summary(folder)
    trials, moves = {}, {}
    for name, meta in store.manifests().items():
        whole = store.fresh(name, meta["key"]) is not None
        out.units[name] = {
            "whole": whole,
            "command": meta.get("command"),
            "files": sorted(meta["files"]),
            "finished": meta.get("finished"),
        }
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
    if trials:
        order = [c for c in reach.CONDITIONS if c in trials]
        out.table1 = analysis.table1({c: trials[c] for c in order}, {c: moves[c] for c in order})
        out.statuses = pd.DataFrame(
            [{"condition": c, **{s: int((moves[c]["status"] == s).sum()) for s in schema.STATUSES}} for c in order]
        )
    return out


def render(s: Summary) -> str:
    """The summary as Markdown."""
    lines = [f"# Results in {s.folder}", ""]
    if not s.units:
        return "\n".join([*lines, "No regendamp results here (no manifests).", ""])
    lines += ["| unit | command | files | whole |", "|---|---|---|---|"]
    for name, u in s.units.items():
        whole = "yes" if u["whole"] else f"**no**{': ' + u['problem'] if u.get('problem') else ''}"
        lines.append(f"| {name} | {u['command']} | {len(u['files'])} | {whole} |")
    if s.table1 is not None and s.statuses is not None:
        t = s.table1
        lines += ["", "## Table I (mean ± std over trials; energies per trial)", ""]
        lines += [
            "| condition | settling (s) | settled | overshoot (rad²·s) | E_in (J) | E_in_pos (J) | E_rege (J) | net (J) |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for c, r in t.iterrows():
            lines.append(
                f"| {c} | {_pm(r, 'settling_time')} | {100 * r['settled_share']:.0f} % | {_pm(r, 'overshoot')} | "
                f"{_pm(r, 'E_in')} | {_pm(r, 'E_in_pos')} | {_pm(r, 'E_rege')} | {_pm(r, 'E_net')} |"
            )
        lines += ["", "## Solver statuses of the plans", ""]
        used = [st for st in schema.STATUSES if s.statuses[st].sum() > 0]
        lines += ["| condition | " + " | ".join(used) + " |", "|---|" + "---|" * len(used)]
        for _, r in s.statuses.iterrows():
            lines.append(f"| {r['condition']} | " + " | ".join(str(r[u]) for u in used) + " |")
        bad = s.statuses[[st for st in schema.STATUSES if st not in reach.SUCCESS]].sum(axis=1)
        for (_, r), n in zip(s.statuses.iterrows(), bad, strict=True):
            if n:
                total = int(r[list(schema.STATUSES)].sum())
                lines.append(f"\n{r['condition']}: {n} of {total} plans did not converge.")
    if s.columns:
        lines += ["", "## Units", ""]
        for f, cols in s.columns.items():
            lines.append(f"- `{f}`: " + ", ".join(f"{c} [{u}]" for c, u in cols.items()))
    return "\n".join(lines).rstrip() + "\n"


def _pm(r: pd.Series, col: str) -> str:
    return f"{schema.compact(float(r[f'{col}_mean']))} ± {schema.compact(float(r[f'{col}_std']))}"


def write(store: Store, command: str) -> Path:
    """`summary.md` into the folder, as a unit computed from the reach units it reads."""
    s = summary(store.folder)
    inputs = {u: store.manifest(u)["key"] for u in s.units if u == "targets" or u.startswith("reach_")}  # type: ignore[index]
    key = ReachSetup.default().settings_key("summary|" + "|".join(f"{u}={k}" for u, k in sorted(inputs.items())))
    with store.transaction("summary", command=command, key=key, inputs=inputs) as tx:
        s.units.pop("summary", None)
        tx.text(render(s), "summary.md")
    return store.path("summary.md")
