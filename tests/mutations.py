"""Hand mutations of the Python code that computes numbers (Table I, scores, findings,
trial summaries, censoring): each is applied alone, the tests that should notice run, and
the mutation must make them fail. Not collected by pytest; run by hand:

    python tests/mutations.py            # every mutation
    python tests/mutations.py 3 7        # some of them

It restores every file it touched, also when interrupted.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "python" / "regendamp"
TESTS = [
    "tests/test_analysis.py",
    "tests/test_hostile.py::test_other_settings_refused_then_forced",
    "tests/test_report.py",
    "tests/test_report_trust.py",
    "tests/test_reach.py",
    "tests/test_api.py",
]

#: (file, original text, mutated text, what it breaks)
MUTATIONS = [
    (
        "analysis.py",
        'row[f"{col}_std"] = t[col].std(ddof=1)',
        'row[f"{col}_std"] = t[col].std(ddof=0)',
        "std with ddof 0",
    ),
    (
        "analysis.py",
        't = t.assign(E_net=t["E_in_pos"] - t["E_rege"])',
        't = t.assign(E_net=t["E_in"] - t["E_rege"])',
        "net energy on signed work",
    ),
    (
        "analysis.py",
        'row["settled_share"] = float(m["settled"].mean())',
        'row["settled_share"] = float(1 - m["settled"].mean())',
        "settled share inverted",
    ),
    (
        "analysis.py",
        'row["settling_time_median"] = float(m["settling_time"].median())',
        'row["settling_time_median"] = float(m["settling_time"].mean())',
        "median is the mean",
    ),
    (
        "analysis.py",
        "            out[name] = s if higher else 1.0 - s",
        "            out[name] = 1.0 - s if higher else s",
        "score direction flipped",
    ),
    (
        "analysis.py",
        '    out["combined_pos"] = positive.mean(axis=1)',
        '    out["combined_pos"] = signed.mean(axis=1)',
        "positive combined from signed scores",
    ),
    (
        "analysis.py",
        '            gains[name] = ((a - b) if higher else (b - a)) / abs(b) if b != 0 else float("nan")',
        '            gains[name] = ((b - a) if higher else (a - b)) / abs(b) if b != 0 else float("nan")',
        "relative gain sign",
    ),
    (
        "reaching.py",
        '            "settled_share": g["settled"].mean(),',
        '            "settled_share": g["settled"].sum(),',
        "settled share as a count",
    ),
    (
        "reaching.py",
        '            "E_in_pos": g["E_in_pos"].sum(),',
        '            "E_in_pos": g["E_in_pos"].mean(),',
        "trial energy averaged, not summed",
    ),
    (
        "report.py",
        '        epos.idxmin() == "VSVD",',
        '        ein.idxmin() == "VSVD",',
        "positive accounting tested on signed work",
    ),
    (
        "report.py",
        "    censored = share[share > 0.05].sort_values(ascending=False)",
        "    censored = share[share > 0.95].sort_values(ascending=False)",
        "censoring threshold",
    ),
    (
        "report.py",
        '    os_ = 100.0 * t1["overshoot_mean"]',
        '    os_ = t1["overshoot_mean"]',
        "overshoot printed in the wrong unit",
    ),
    (
        "reaching.py",
        "    return [] if mine and not orphan else files",
        "    return []",
        "another run's reach files taken as this run's",
    ),
    # (The per-condition key check in report.ensure_reach is not mutated: the run-key check
    # before it clears any folder of other settings, so that mutant is equivalent.)
    (
        "report.py",
        "    if list(df.columns) != columns or (rows is not None and len(df) != rows):",
        "    if list(df.columns) != columns:",
        "truncated tables trusted",
    ),
]


def run(indices: list[int]) -> int:
    survived = []
    for i in indices:
        name, old, new, what = MUTATIONS[i]
        path = PKG / name
        text = path.read_text()
        if text.count(old) != 1:
            print(f"[{i}] {name}: the original text is not there exactly once; skipped")
            survived.append(i)
            continue
        try:
            path.write_text(text.replace(old, new))
            r = subprocess.run(
                [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *TESTS],
                cwd=ROOT,
                capture_output=True,
                text=True,
            )
        finally:
            path.write_text(text)
        killed = r.returncode != 0
        print(f"[{i}] {'killed  ' if killed else 'SURVIVED'} {name}: {what}")
        if not killed:
            survived.append(i)
    print(f"{len(indices) - len(survived)} of {len(indices)} hand mutations killed")
    return 1 if survived else 0


if __name__ == "__main__":
    chosen = [int(a) for a in sys.argv[1:]] or list(range(len(MUTATIONS)))
    sys.exit(run(chosen))
