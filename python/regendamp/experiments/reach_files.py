"""The reach experiment's files: their names and schemas per condition, and `summary.md`
(Table I and the solver statuses of every reach condition in a results folder)."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Literal

import pandas as pd

from .. import analysis, schema
from .._core import ReachSetup
from ..store import Store

CONDITIONS: tuple[str, ...] = schema.CONDITIONS
MOVEMENTS = schema.table("reach_C_movements.csv")
TRIALS = schema.table("reach_C_trials.csv")
TRAJECTORIES = schema.table("reach_C_traj.parquet")
#: Statuses of plans to trust.
SUCCESS = analysis.SUCCESS


def unit(condition: str) -> str:
    return f"reach_{condition}"


def files(condition: str) -> dict[str, str]:
    return {
        "movements": f"reach_{condition}_movements.csv",
        "trials": f"reach_{condition}_trials.csv",
        "traj": f"reach_{condition}_traj.parquet",
    }


def context(setup: ReachSetup) -> dict[str, float]:
    """What the schemas' checks need to know of a set-up (a movement's duration)."""
    return {"duration": setup["task.steps"] * setup["task.dt"]}


def summary_tables(
    trials: dict[str, pd.DataFrame], moves: dict[str, pd.DataFrame]
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Table I and the status counts of the conditions given (in the conditions' order)."""
    order = [c for c in CONDITIONS if c in trials]
    t1 = analysis.table1({c: trials[c] for c in order}, {c: moves[c] for c in order})
    statuses = pd.DataFrame(
        [{"condition": c, **{s: int((moves[c]["status"] == s).sum()) for s in schema.STATUSES}} for c in order]
    )
    return t1, statuses


def summary_lines(table1: pd.DataFrame, statuses: pd.DataFrame) -> list[str]:
    """Table I, the solver statuses and a sentence per condition whose plans did not all
    converge, as Markdown lines."""
    lines = [
        "## Table I (mean ± std over trials; energies per trial)",
        "",
        "| condition | settling (s) | settled | overshoot (rad²·s) | E_in (J) | E_in_pos (J) | E_rege (J) | net (J) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c, r in table1.iterrows():
        lines.append(
            f"| {c} | {_pm(r, 'settling_time')} | {100 * r['settled_share']:.0f} % | {_pm(r, 'overshoot')} | "
            f"{_pm(r, 'E_in')} | {_pm(r, 'E_in_pos')} | {_pm(r, 'E_rege')} | {_pm(r, 'E_net')} |"
        )
    used = [st for st in schema.STATUSES if statuses[st].sum() > 0]
    lines += ["", "## Solver statuses of the plans", ""]
    lines += ["| condition | " + " | ".join(used) + " |", "|---|" + "---|" * len(used)]
    for _, r in statuses.iterrows():
        lines.append(f"| {r['condition']} | " + " | ".join(str(r[u]) for u in used) + " |")
    for _, r in statuses.iterrows():
        bad = sum(int(r[st]) for st in schema.STATUSES if st not in SUCCESS)
        if bad:
            total = sum(int(r[st]) for st in schema.STATUSES)
            lines += ["", f"{r['condition']}: {bad} of {total} plans did not converge."]
    return lines


#: What summary.md pairs: (metric, unit, claim that the first condition is …).
PAIRED: tuple[tuple[str, str, Literal["lower", "higher"]], ...] = (
    ("arrival_time", "s", "lower"),
    ("E_in_pos", "J", "lower"),
    ("E_rege", "J", "higher"),
    ("E_net", "J", "lower"),
)


def paired_lines(trials: dict[str, pd.DataFrame]) -> list[str]:
    """VSVD (else the last condition) against each other condition of the folder, paired per
    trial over their shared targets: the difference, its 95 % interval and the verdict."""
    from .. import comparisons as cmp

    order = [c for c in CONDITIONS if c in trials]
    if len(order) < 2:
        return []
    ref = "VSVD" if "VSVD" in order else order[-1]
    lines = [
        "",
        f"## {ref} against each condition, paired per trial (the same targets)",
        "",
        "Difference of the means with its 95 % interval (regendamp.comparisons) and the verdict of the claim "
        f"that {ref} arrives sooner, spends less positive servo work, harvests more and needs less net energy.",
        "",
        "| against | " + " | ".join(f"{m} ({u})" for m, u, _ in PAIRED) + " |",
        "|---|" + "---|" * len(PAIRED),
    ]
    for other in order:
        if other == ref:
            continue
        cells = []
        for m, u, claim in PAIRED:
            c = cmp.between(trials[ref], trials[other], m, a_name=ref, b_name=other, claim=claim, unit=u)
            cells.append(f"{c.difference_text(u)}: {c.verdict}")
        lines.append(f"| {other} | " + " | ".join(cells) + " |")
    return lines


def _pm(r: pd.Series, col: str) -> str:
    return f"{schema.compact(float(r[f'{col}_mean']))} ± {schema.compact(float(r[f'{col}_std']))}"


def write_summary(store: Store, command: str) -> Path:
    """`summary.md`: Table I and the statuses of every reach condition in the folder, as
    a unit computed from the reach units it reads."""
    trials, moves, inputs = {}, {}, {}
    for cond in CONDITIONS:
        meta = store.manifest(unit(cond))
        if meta is None or store.fresh(unit(cond), meta["key"]) is None:
            continue
        setup = ReachSetup.from_dict(meta["setup"], warn=False)
        ctx = context(setup)
        moves[cond] = store.read_table(unit(cond), files(cond)["movements"], context=ctx)
        trials[cond] = store.read_table(unit(cond), files(cond)["trials"], context=ctx)
        inputs[unit(cond)] = meta["key"]
    text = ["# Reaching results", ""]
    if trials:
        text += summary_lines(*summary_tables(trials, moves))
        text += paired_lines(trials)
    key = hashlib.sha256(repr(sorted(inputs.items())).encode()).hexdigest()[:16]
    with store.transaction("summary", command=command, key=key, inputs=inputs) as tx:
        tx.text("\n".join(text).rstrip() + "\n", "summary.md")
    return store.path("summary.md")
