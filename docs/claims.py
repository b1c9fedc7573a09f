"""The numbers the README and the docs state about results, regenerated from the results.

    python docs/claims.py            # runs (or reuses) the commands below, then rewrites
                                     # docs/claims.json and every marked number in the docs

Every stated result is marked in the text as `<!--c:KEY-->VALUE<!--/c-->` (the markers do
not show when the Markdown is rendered). This script computes each KEY from the result
folders that these commands write (they reuse whatever is already there and whole):

    regendamp report --with-robustness --with-energy-costs --out results
    regendamp sweep damper_design --out results/damper_design

writes `docs/claims.json` (KEY → value as printed, and where it comes from) and puts each
value between its markers. `tests/test_claims.py` fails when a marked value differs from
claims.json, or a marker names a key claims.json lacks, so a rerun that changes a result
cannot leave a stale sentence.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CLAIMS = HERE / "claims.json"
#: The documents whose marked numbers are claims.
DOCUMENTS = [ROOT / "README.md", *sorted(HERE.glob("*.md"))]
MARK = re.compile(r"<!--c:([A-Za-z0-9_.:\-]+)-->(.*?)<!--/c-->", re.S)
COMMANDS = [
    ["report", "--with-robustness", "--with-energy-costs", "--out", "{results}"],
    ["sweep", "damper_design", "--out", "{results}/damper_design"],
]


def marks(text: str) -> list[tuple[str, str]]:
    """`(key, value)` of every marked number in `text`, in order."""
    return [(m.group(1), m.group(2)) for m in MARK.finditer(text)]


def fill(text: str, claims: dict[str, dict[str, str]]) -> str:
    """`text` with every marked value replaced by its claim's."""

    def one(m: re.Match[str]) -> str:
        key = m.group(1)
        if key not in claims:
            raise KeyError(f"no claim {key!r} (add it to docs/claims.py)")
        return f"<!--c:{key}-->{claims[key]['value']}<!--/c-->"

    return MARK.sub(one, text)


# ---------------------------------------------------------------------- the claims


def _tables(results: Path) -> dict[str, Any]:
    import pandas as pd

    t = {"table1": pd.read_csv(results / "table1.csv").set_index("condition")}
    for name in ("pendulum", "pendulum_sweep", "circuit_test"):
        p = results / f"{name}.csv"
        if p.exists():
            t[name] = pd.read_csv(p)
    for name in ("robustness", "energy"):
        p = results / f"{name}.parquet"
        if p.exists():
            t[name] = pd.read_parquet(p)
    p = results / "damper_design" / "sweep.parquet"
    if p.exists():
        t["damper_design"] = pd.read_parquet(p)
    return t


def _f(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}f}"


def _pm(t1: Any, cond: str, col: str, scale: float = 1.0) -> str:
    return f"{scale * t1.loc[cond, f'{col}_mean']:.3f} ± {scale * t1.loc[cond, f'{col}_std']:.3f}"


def claims(results: Path) -> dict[str, dict[str, str]]:
    """Every claim: KEY → {value, source}."""
    t = _tables(results)
    out: dict[str, dict[str, str]] = {}

    def add(key: str, value: str, source: str) -> None:
        out[key] = {"value": value, "source": source}

    t1 = t["table1"]
    for c in t1.index:
        add(f"t1.{c}.settling", _pm(t1, c, "settling_time"), "table1.csv settling_time_mean ± _std")
        add(f"t1.{c}.settled", f"{100 * t1.loc[c, 'settled_share']:.0f} %", "table1.csv settled_share")
        add(f"t1.{c}.median", _f(t1.loc[c, "settling_time_median"]), "table1.csv settling_time_median")
        add(f"t1.{c}.overshoot", _pm(t1, c, "overshoot", 100.0), "table1.csv overshoot_mean ± _std, ×100")
        for col in ("E_in", "E_in_pos", "E_rege", "E_net"):
            add(f"t1.{c}.{col}", _pm(t1, c, col), f"table1.csv {col}_mean ± _std")
    for key, fn in EXTRA.items():
        try:
            value = fn(t)
        except KeyError:  # a result folder the claim needs is missing
            continue
        add(key, value, fn.__doc__ or "")
    return out


#: Claims beyond Table I: KEY → a function of the tables (its docstring names the source).
EXTRA: dict[str, Callable[[dict[str, Any]], str]] = {}


# ---------------------------------------------------------------------- main


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", type=Path, default=ROOT / "results", help="the results folder (default results/)")
    ap.add_argument("--no-run", action="store_true", help="only read the folders, run no command")
    args = ap.parse_args()
    if not args.no_run:
        for cmd in COMMANDS:
            argv = [sys.executable, "-m", "regendamp.cli", "-q", *(a.format(results=args.results) for a in cmd)]
            subprocess.run(argv, check=True)
    found = claims(args.results)
    CLAIMS.write_text(json.dumps(found, indent=2, ensure_ascii=False, sort_keys=True) + "\n")
    for doc in DOCUMENTS:
        text = doc.read_text()
        if MARK.search(text):
            doc.write_text(fill(text, found))
    print(f"{len(found)} claims in {CLAIMS.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
