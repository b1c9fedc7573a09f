"""The numbers the README and the docs state about results, regenerated from the results.

    python docs/claims.py            # runs (or reuses) the commands below, then rewrites
                                     # docs/claims.json and every marked number in the docs

Every stated result is marked in the text as `<!--c:KEY-->VALUE<!--/c-->` (the markers do
not show when the Markdown is rendered). This script computes each KEY from the result
folders that these commands write (they reuse whatever is already there and whole):

    regendamp report --with-robustness --with-energy-costs --out results
    regendamp sweep damper_design --out results/damper_design
    regendamp sweep damper_design_check --out results/damper_design_check
    regendamp sweep damper_design_energy --out results/damper_design_energy
    regendamp sweep damper_rotor --out results/damper_rotor
    regendamp sweep terminal_rest --out results/terminal_rest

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
    ["sweep", "damper_design_check", "--out", "{results}/damper_design_check"],
    ["sweep", "damper_design_energy", "--out", "{results}/damper_design_energy"],
    ["sweep", "damper_rotor", "--out", "{results}/damper_rotor"],
    ["sweep", "terminal_rest", "--out", "{results}/terminal_rest"],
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
    if (results / "robustness_movements.parquet").exists():
        from regendamp.studies import robustness

        moves = pd.read_parquet(results / "robustness_movements.parquet")
        t["robustness.movements"] = moves
        t["robustness.trials"] = robustness.trial_table(moves)
    for name in ("robustness", "energy"):
        for part, read in (("trials", pd.read_parquet), ("comparisons", pd.read_csv)):
            q = results / (f"{name}_{part}.parquet" if part == "trials" else f"{name}_{part}.csv")
            if q.exists() and f"{name}.{part}" not in t:
                t[f"{name}.{part}"] = read(q)
    for name in ("damper_design", "damper_design_check", "damper_design_energy", "damper_rotor", "terminal_rest"):
        p = results / name / "sweep.parquet"
        if p.exists():
            t[name] = pd.read_parquet(p)
        for part, read in (("trials", pd.read_parquet), ("comparisons", pd.read_csv)):
            q = results / name / (f"sweep_{part}.parquet" if part == "trials" else f"sweep_{part}.csv")
            if q.exists():
                t[f"{name}.{part}"] = read(q)
        manifest = results / name / "sweep.json"
        if manifest.exists():
            held = (json.loads(manifest.read_text()).get("details") or {}).get("holdout") or {}
            t[f"{name}.held_out_failed"] = held.get("failed", [])
    return t


def _f(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}f}"


def _pm(t1: Any, cond: str, col: str, scale: float = 1.0) -> str:
    return f"{scale * t1.loc[cond, f'{col}_mean']:.3f} ± {scale * t1.loc[cond, f'{col}_std']:.3f}"


def _reproduced(results: Path) -> str:
    r = json.loads((results / "report.json").read_text())
    found = [f for group in r["details"]["findings"].values() for f in group]
    return f"{sum(1 for f in found if f['reproduced'])} of the paper's {len(found)}"


def _report_comparisons(results: Path) -> dict[str, tuple[str, str]]:
    """The report's paired comparisons (comparisons.csv, Table I's findings): `rc.A.B.METRIC`,
    the difference with its 95 % interval, and `….verdict`."""
    import re

    import pandas as pd

    from regendamp import comparisons as cmp

    path = results / "comparisons.csv"
    if not path.exists():
        return {}
    out = {}
    for _, r in pd.read_csv(path).iterrows():
        if not str(r["context"]).startswith("Table I"):
            continue
        slug = [re.sub(r"[^A-Za-z0-9]+", "_", str(x)).strip("_") for x in (r["a"], r["b"])]
        key = f"rc.{slug[0]}.{slug[1]}.{r['metric']}"
        c = cmp.Comparison.from_row(r)
        unit = "" if r["unit"] == "1" else str(r["unit"])
        out[key] = (c.difference_text(unit), f"comparisons.csv: {r['a']} − {r['b']}, {r['metric']}, 95 % interval")
        out[f"{key}.verdict"] = (str(r["verdict"]), "comparisons.csv: its verdict")
    return out


def _energy_comparisons(results: Path) -> dict[str, tuple[str, str]]:
    """Each cost variant against the paper's, paired per trial (energy_comparisons.csv):
    `ec.VARIANT.CONDITION.PLANT.MODE.METRIC`, the relative difference with its 95 % interval,
    and `….verdict`; `ec.VARIANT.CONDITION.E_net.range`, the span over plants and modes."""
    import pandas as pd

    from regendamp import comparisons as cmp

    path = results / "energy_comparisons.csv"
    if not path.exists():
        return {}
    out: dict[str, tuple[str, str]] = {}
    spans: dict[str, list[float]] = {}
    for _, r in pd.read_csv(path).iterrows():
        variant, cond = str(r["a"]).rsplit(" ", 1)
        pert, mode = str(r["context"]).split("/")
        c = cmp.Comparison.from_row(r)
        key = f"ec.{variant}.{cond}.{pert}.{mode}.{r['metric']}"
        out[key] = (_rel_ci(c), f"energy_comparisons.csv: {variant} − paper, {cond}, {pert}/{mode}, {r['metric']}")
        out[f"{key}.verdict"] = (str(r["verdict"]), "energy_comparisons.csv: its verdict")
        if r["metric"] == "E_net" and pert != "tradeoff":  # (the trade-off pairs with FSFD, not the paper)
            spans.setdefault(f"ec.{variant}.{cond}.E_net", []).append(c)
    for key, cs in spans.items():
        lo, hi = min(100 * c.relative for c in cs), max(100 * c.relative for c in cs)
        out[f"{key}.range"] = (
            f"{'+' if lo >= 0 else '−'}{abs(lo):.1f} to {'+' if hi >= 0 else '−'}{abs(hi):.1f} %",
            "energy_comparisons.csv: the net-energy change against the paper over every plant and mode",
        )
        verdicts = [c.verdict for c in cs]
        out[f"{key}.verdicts"] = (
            ", ".join(f"{verdicts.count(v)} {v}" for v in ("holds", "tie", "fails") if verdicts.count(v)),
            "energy_comparisons.csv: the verdicts over every plant and mode",
        )
    return out


def _ties(results: Path) -> str:
    r = json.loads((results / "report.json").read_text())
    return f"{sum(1 for group in r['details']['findings'].values() for f in group if f.get('verdict') == 'tie')}"


def claims(results: Path, only: list[str] | None = None) -> dict[str, dict[str, str]]:
    """Every claim (or those whose key starts with one of `only`): KEY → {value, source}."""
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
        add(f"t1.{c}.arrival", _pm(t1, c, "arrival_time"), "table1.csv arrival_time_mean ± _std")
        add(f"t1.{c}.arrived", f"{100 * t1.loc[c, 'arrived_share']:.0f} %", "table1.csv arrived_share")
        add(
            f"t1.{c}.final_error",
            _mrad(t1.loc[c, "final_error_mean"]),
            "table1.csv final_error_mean, ×1000",
        )
        for col in ("E_in", "E_in_pos", "E_rege", "E_net"):
            add(f"t1.{c}.{col}", _pm(t1, c, col), f"table1.csv {col}_mean ± _std")
            add(f"t1.{c}.{col}.mean", f"{t1.loc[c, f'{col}_mean']:.2f} J", f"table1.csv {col}_mean")
        add(f"t1.{c}.unsettled", f"{100 * (1 - t1.loc[c, 'settled_share']):.0f} %", "table1.csv 1 − settled_share")
        add(
            f"t1.{c}.settled_mean",
            f"{t1.loc[c, 'settling_time_settled_mean']:.2f} s",
            "table1.csv settling_time_settled_mean",
        )
        add(f"t1.{c}.unconverged", f"{int(t1.loc[c, 'unconverged'])}", "table1.csv unconverged")
    add("report.reproduced", _reproduced(results), "report.json: findings reproduced of those checked")
    add("report.ties", _ties(results), "report.json: findings whose paired comparisons tie")
    for key, (value, source) in _report_comparisons(results).items():
        add(key, value, source)
    for key, (value, source) in _energy_comparisons(results).items():
        add(key, value, source)
    for key, fn in EXTRA.items():
        if only and not any(key.startswith(p) for p in only):
            continue
        try:
            value = fn(t)
        except KeyError:  # a result folder the claim needs is missing
            continue
        except NoResult:  # a compared row is no result: never a number
            value = "no result"
        add(key, value, fn.__doc__ or "")
    return out


#: Claims beyond Table I: KEY → a function of the tables (its docstring names the source).
EXTRA: dict[str, Callable[[dict[str, Any]], str]] = {}


def claim(key: str, source: str) -> Callable[[Callable[[dict[str, Any]], str]], Callable[[dict[str, Any]], str]]:
    """Register `fn(tables) -> value` as the claim KEY, `source` saying where it comes from."""

    def register(fn: Callable[[dict[str, Any]], str]) -> Callable[[dict[str, Any]], str]:
        fn.__doc__ = source
        EXTRA[key] = fn
        return fn

    return register


def _mrad(rad: float) -> str:
    """An error in mrad: one decimal from 1 mrad up, two significant digits below."""
    m = 1000.0 * rad
    return f"{m:.1f} mrad" if abs(m) >= 1.0 else f"{m:.2g} mrad"


def _rel(new: float, old: float) -> str:
    """`new` against `old` as a signed percentage, one decimal ("+7.0 %", "−2.8 %")."""
    r = 100.0 * (new / old - 1.0)
    return f"{'+' if r >= 0 else '−'}{abs(r):.1f} %"


# -- damper design (results/damper_design/sweep.parquet; docs/sweeps.md)

N_D, R_L = "damper.circuit.n_d", "damper.circuit.r_l"
#: The designs the text compares: name → (n_d, R_l).
DESIGNS = {"paper": (40.0, 25.3), "80_75": (80.0, 75.0), "80_25": (80.0, 25.3), "40_55": (40.0, 55.0)}


def _dd(t: dict[str, Any], cond: str) -> Any:
    d = t["damper_design"]
    return d[(d["condition"] == cond) & d["error"].isna()]


def _at(t: dict[str, Any], cond: str, n_d: float, r_l: float) -> Any:
    import numpy as np

    d = _dd(t, cond)
    row = d[np.isclose(d[N_D], n_d) & np.isclose(d[R_L], r_l)]
    if len(row) != 1:
        raise KeyError(f"no point n_d = {n_d}, R_l = {r_l}")
    return row.iloc[0]


def _where(row: Any) -> str:
    return f"{row[N_D]:.3g}:1 and {row[R_L]:.3g} Ω"


def _design_claims() -> None:
    cols = {
        "E_net": ("E_net_mean", "J"),
        "E_rege": ("E_rege_mean", "J"),
        "E_in_pos": ("E_in_pos_mean", "J"),
        "settling": ("settling_time_mean", "s"),
    }
    for cond in ("VSFD", "VSVD"):
        for name, (n_d, r_l) in DESIGNS.items():
            for key, (col, unit) in cols.items():
                claim(f"dd.{cond}.{name}.{key}", f"damper_design sweep.parquet {col} at n_d = {n_d}, R_l = {r_l}")(
                    lambda t, c=cond, n=n_d, r=r_l, col=col, u=unit: f"{_at(t, c, n, r)[col]:.3f} {u}"
                )
            claim(f"dd.{cond}.{name}.vs_paper", f"damper_design E_net_mean at {name} against the paper's design")(
                lambda t, c=cond, n=n_d, r=r_l: _rel(_at(t, c, n, r)["E_net_mean"], _at(t, c, 40.0, 25.3)["E_net_mean"])
            )
        # the least net energy, the most harvest, the fastest settling of the grid
        for what, col, best, unit in (
            ("min_E_net", "E_net_mean", "idxmin", "J"),
            ("max_E_rege", "E_rege_mean", "idxmax", "J"),
            ("fastest", "settling_time_mean", "idxmin", "s"),
        ):

            def row(t: dict[str, Any], c: str = cond, col: str = col, best: str = best) -> Any:
                d = _dd(t, c)
                return d.loc[getattr(d[col], best)()]

            claim(f"dd.{cond}.{what}", f"damper_design {col}, {best[3:]} over the grid")(
                lambda t, row=row, col=col, u=unit: f"{row(t)[col]:.3f} {u}"
            )
            claim(f"dd.{cond}.{what}.at", f"damper_design: where {col} is {best[3:]}")(
                lambda t, row=row: _where(row(t))
            )
            claim(f"dd.{cond}.{what}.E_net", f"damper_design E_net_mean where {col} is {best[3:]}")(
                lambda t, row=row: f"{row(t)['E_net_mean']:.3f} J"
            )
            claim(
                f"dd.{cond}.{what}.vs_paper", f"damper_design E_net_mean where {col} is {best[3:]}, against the paper's"
            )(lambda t, c=cond, row=row: _rel(row(t)["E_net_mean"], _at(t, c, 40.0, 25.3)["E_net_mean"]))
        # along the paper's gear: the store that harvests most
        claim(f"dd.{cond}.40.rege_peak_at", "damper_design: the R_l of the largest E_rege_mean at n_d = 40")(
            lambda t, c=cond: f"{_dd(t, c).loc[_along(t, c)['E_rege_mean'].idxmax(), R_L]:.3g} Ω"
        )
        claim(f"dd.{cond}.not_arrived", "damper_design: points where some movement did not arrive (share of the grid)")(
            lambda t, c=cond: f"{int((_dd(t, c)['arrived_share'] < 1).sum())}"
        )
        claim(f"dd.{cond}.least_arrived", "damper_design: the smallest arrived_share of the grid")(
            lambda t, c=cond: f"{100 * _dd(t, c)['arrived_share'].min():.1f} %"
        )


def _along(t: dict[str, Any], cond: str, n_d: float = 40.0) -> Any:
    import numpy as np

    d = _dd(t, cond)
    return d[np.isclose(d[N_D], n_d)]


# -- robustness (results/robustness.parquet; README "How much of VSVD's advantage survives?")

PERTURBATIONS = ("nominal", "heavy_link", "weak_spring", "warm_motor", "push", "all")
MODES = ("open", "gains", "mpc")


def _rb(t: dict[str, Any], pert: str, mode: str, cond: str) -> Any:
    r = t["robustness"]
    row = r[(r["perturbation"] == pert) & (r["mode"] == mode) & (r["condition"] == cond)]
    if len(row) != 1:
        raise KeyError(f"no robustness row {pert}/{mode}/{cond}")
    return row.iloc[0]


def _orderings(t: dict[str, Any]) -> Any:
    from regendamp.studies import robustness

    failed = robustness.failures(t["robustness"], t["robustness.movements"])
    return robustness.orderings(t["robustness"], t["robustness.trials"], failed)


def _count(t: dict[str, Any], name: str, mode: str | None = None, verdict: str = "holds") -> str:
    o = _orderings(t)
    o = o if mode is None else o[o["mode"] == mode]
    return f"{int((o[name] == verdict).sum())}"


def _closed_loop(t: dict[str, Any], pert: str, mode: str, cond: str) -> Any:
    from regendamp.studies import robustness

    pairs = robustness._closed_loop_pairs(t["robustness"], t["robustness.trials"], None)
    if (pert, cond, mode) not in pairs:
        raise KeyError(f"no closed-loop pair {pert}/{cond}/{mode}")
    return pairs[(pert, cond, mode)]


def _robustness_claims() -> None:
    for pert in PERTURBATIONS:
        for mode in MODES:
            for cond in ("FSFD", "FSVD", "VSFD", "VSVD"):
                k = f"rb.{pert}.{mode}.{cond}"
                claim(f"{k}.final_error", f"robustness.parquet final_error_mean, {pert}, {mode}, {cond}, in mrad")(
                    lambda t, a=(pert, mode, cond): _mrad(_rb(t, *a)["final_error_mean"])
                )
                claim(f"{k}.arrived", f"robustness.parquet arrived_share, {pert}, {mode}, {cond}")(
                    lambda t, a=(pert, mode, cond): f"{100 * _rb(t, *a)['arrived_share']:.0f} %"
                )
                claim(f"{k}.arrival", f"robustness.parquet arrival_time_mean, {pert}, {mode}, {cond}")(
                    lambda t, a=(pert, mode, cond): f"{_rb(t, *a)['arrival_time_mean']:.2f} s"
                )
                if mode != "open":
                    claim(
                        f"{k}.E_in_pos_vs_open",
                        f"robustness: E_in_pos, {pert}, {mode} against open, {cond}, paired per trial",
                    )(lambda t, a=(pert, mode, cond): _rel_ci(_closed_loop(t, *a)))
    claim("rb.pairs", "robustness orderings: the (perturbation, mode) pairs compared")(
        lambda t: f"{len(_orderings(t))}"
    )
    for name, key in (
        ("VSVD settles fastest", "vsvd_fastest"),
        ("variable stiffness settles faster than fixed", "vs_faster"),
        ("VSVD consumes the least (signed E_in)", "vsvd_least_signed"),
        ("VSVD ends closest to its targets", "vsvd_closest"),
    ):
        for verdict, word in (("holds", ""), ("tie", ".ties"), ("fails", ".fails")):
            claim(f"rb.{key}{word}", f"robustness orderings: pairs where '{name}' {verdict} (paired per trial)")(
                lambda t, name=name, v=verdict: _count(t, name, None, v)
            )
            for mode in ("open", "mpc"):
                claim(f"rb.{key}.{mode}{word}", f"robustness orderings: {mode} plants where '{name}' {verdict}")(
                    lambda t, name=name, m=mode, v=verdict: _count(t, name, m, v)
                )

    def focus(t: dict[str, Any], pert: str | None = None, mode: str | None = None) -> Any:
        from regendamp.studies import robustness

        failed = robustness.failures(t["robustness"], t["robustness.movements"])
        found = [
            (ctx, c)
            for ctx, c in robustness.comparisons(t["robustness"], t["robustness.trials"], failed)
            if (c.a, c.b) == robustness.FOCUS and c.metric == "arrival_time"
        ]
        if pert is None:
            return found
        hit = [c for ctx, c in found if ctx == f"{pert}/{mode}"]
        if not hit:
            raise KeyError(f"no VSVD − VSFD arrival at {pert}/{mode}")
        return hit[0]

    for pert in PERTURBATIONS:
        for mode in MODES:
            claim(f"rb.focus.{pert}.{mode}", f"robustness: VSVD − VSFD arrival time, {pert}/{mode}, paired, in ms")(
                lambda t, a=(pert, mode): focus(t, *a).difference_text("ms", 1e3, percent=False)
            )
            claim(f"rb.focus.{pert}.{mode}.verdict", f"robustness: its verdict, {pert}/{mode}")(
                lambda t, a=(pert, mode): focus(t, *a).verdict
            )
    for verdict in ("holds", "tie", "fails"):
        claim(f"rb.focus.{verdict}", f"robustness: (plant, mode) pairs where VSVD arrives before VSFD: {verdict}")(
            lambda t, v=verdict: f"{sum(c.verdict == v for _, c in focus(t))}"
        )
    claim("rb.by_arrival", "robustness orderings: pairs where settling is compared by arrival")(
        lambda t: f"{int((_orderings(t)['settling by'] == 'arrival').sum())}"
    )
    claim("rb.replan_max", "robustness.parquet replan_time_max, the slowest MPC re-plan")(
        lambda t: f"{t['robustness']['replan_time_max'].max():.1f} ms"
    )  # the column is in ms
    claim("rb.replan_failures", "robustness.parquet replan_failures, summed")(
        lambda t: f"{int(t['robustness']['replan_failures'].fillna(0).sum())}"
    )


# -- the pendulum (results/pendulum.csv, pendulum_sweep.csv)


def _pendulum_claims() -> None:
    claim("pend.hybrid.eta", "pendulum.csv eta of the hybrid case")(
        lambda t: f"{100 * t['pendulum'].set_index('case').loc['hybrid', 'eta']:.1f} %"
    )
    for w4 in (0.0, 0.006, 0.007, 0.3):
        claim(f"pend.sweep.eta.{w4:g}", f"pendulum_sweep.csv eta at w4 = {w4:g}, t_f = 1 s")(
            lambda t, w4=w4: f"{100 * _sweep_eta(t, w4):.1f} %"
        )
    claim("pend.sweep.tf_spread", "pendulum_sweep.csv: the largest spread of eta over t_f at one w4, in points")(
        lambda t: f"{100 * t['pendulum_sweep'].groupby('w4')['eta'].agg(lambda e: e.max() - e.min()).max():.1f}"
    )


def _sweep_eta(t: dict[str, Any], w4: float) -> float:
    import numpy as np

    d = t["pendulum_sweep"]
    row = d[np.isclose(d["w4"], w4) & np.isclose(d["tf"], 1.0)]
    if len(row) != 1:
        raise KeyError(f"no pendulum sweep point w4 = {w4}")
    return float(row["eta"].iloc[0])


# -- the design answers, paired per trial (results/damper_design_check, damper_design_energy,
#    damper_rotor: sweep_trials.parquet, sweep_comparisons.csv; docs/sweeps.md)

J_R = "damper.drivetrain.rotor_inertia"
#: The designs the design answers compare: name → (n_d, R_l).
COMPARED = {"26_40": (26.666666666666668, 40.0), "80_75": (80.0, 75.0), "80_25": (80.0, 25.3), "40_75": (40.0, 75.0)}


def _design_trials(t: dict[str, Any], study: str, cond: str, n_d: float, r_l: float, j_r: float | None = None) -> Any:
    import numpy as np

    d = t[f"{study}.trials"]
    m = (d["condition"] == cond) & np.isclose(d[N_D], n_d) & np.isclose(d[R_L], r_l)
    if j_r is not None:
        m &= np.isclose(d[J_R], j_r, rtol=1e-9, atol=1e-15)
    if not m.any():
        raise KeyError(f"no {study} trials at n_d = {n_d}, R_l = {r_l}, J_r = {j_r}")
    return d[m]


class NoResult(Exception):
    """A compared design's row is no result (a plan that gave up, a failed task)."""


def _gave_up(t: dict[str, Any], study: str, cond: str, n_d: float, r_l: float, j_r: float | None) -> int:
    import numpy as np

    d = t[study]
    m = (d["condition"] == cond) & np.isclose(d[N_D], n_d) & np.isclose(d[R_L], r_l)
    if j_r is not None:
        m &= np.isclose(d[J_R], j_r, rtol=1e-9, atol=1e-15)
    gave_up = ("iteration_limit", "non_finite", "regularization_limit", "stopped")
    cols = [f"status_{x}" for x in gave_up if f"status_{x}" in d]
    rows = d[m]
    return int(rows[cols].to_numpy().sum()) + int(rows["error"].notna().sum())


def _versus_paper(
    t: dict[str, Any], study: str, cond: str, design: tuple[float, float], j_r: float | None = None
) -> Any:
    from regendamp import comparisons as cmp

    for n_d, r_l in (design, (40.0, 25.3)):
        if _gave_up(t, study, cond, n_d, r_l, j_r):
            raise NoResult(f"{n_d}:1, {r_l} Ω")
    a = _design_trials(t, study, cond, *design, j_r)
    b = _design_trials(t, study, cond, 40.0, 25.3, j_r)
    return cmp.between(a, b, "E_net", a_name="design", b_name="paper", unit="J")


def _rel_ci(c: Any) -> str:
    """A relative difference with its 95 % interval: `−1.6 % [−1.9, −1.3]`."""
    lo, hi = c.relative_interval

    def pct(x: float) -> str:
        return f"{'+' if x >= 0 else '−'}{abs(100 * x):.1f}"

    return f"{pct(c.relative)} % [{pct(lo)}, {pct(hi)}]"


def _held_out(t: dict[str, Any], study: str, cond: str) -> Any:
    from regendamp import comparisons as cmp

    d = t[f"{study}.comparisons"]
    row = d[d["context"].str.startswith(f"best E_net_mean, {cond}: held out")]
    if len(row) != 1:
        # The sweep reran its chosen designs, but a held-out row is no result (its
        # manifest says which): no verdict, never a number.
        if any(f.get("condition") == cond for f in t.get(f"{study}.held_out_failed", [])):
            raise NoResult(f"{study}: a held-out row of {cond}")
        raise KeyError(f"no held-out comparison in {study}")
    return cmp.Comparison.from_row(row.iloc[0])


def _best(t: dict[str, Any], study: str, cond: str) -> Any:
    d = t[study]
    d = d[(d["condition"] == cond) & d["error"].isna()]
    bad = [
        c
        for c in d
        if c.startswith("status_")
        and c.split("_", 1)[1] in ("iteration_limit", "non_finite", "regularization_limit", "stopped")
    ]
    d = d[(d[bad].sum(axis=1) == 0)] if bad else d
    return d.loc[d["E_net_mean"].idxmin()]


def _answers(study: str, conds: tuple[str, ...]) -> None:
    key = {"damper_design_check": "ddc", "damper_design_energy": "dde"}[study]
    for cond in conds:
        for name, design in COMPARED.items():
            claim(f"{key}.{cond}.{name}.vs_paper", f"{study}: E_net of {name} against 40:1, 25.3 Ω, paired per trial")(
                lambda t, c=cond, d=design: _rel_ci(_versus_paper(t, study, c, d))
            )
            claim(
                f"{key}.{cond}.{name}.verdict", f"{study}: verdict of {name} needing less net energy than the paper's"
            )(lambda t, c=cond, d=design: _versus_paper(t, study, c, d).verdict)
        claim(f"{key}.{cond}.best.at", f"{study}: the design of least E_net_mean (a result)")(
            lambda t, c=cond: _where(_best(t, study, c))
        )
        claim(f"{key}.{cond}.best.held", f"{study}: the best design against the paper's on held-out targets")(
            lambda t, c=cond: _rel_ci(_held_out(t, study, c))
        )
        claim(f"{key}.{cond}.best.held.verdict", f"{study}: its verdict")(
            lambda t, c=cond: _held_out(t, study, c).verdict
        )
        claim(f"{key}.{cond}.best.held.trials", f"{study}: held-out trials")(
            lambda t, c=cond: f"{_held_out(t, study, c).n}"
        )


def _rotor_claims() -> None:
    for j_r, name in ((0.0, "0"), (1e-7, "1"), (2e-7, "2"), (3e-7, "3"), (4e-7, "4"), (6e-7, "6"), (8e-7, "8")):
        k = f"ddr.VSVD.J{name}"
        claim(f"{k}.80_75.vs_paper", f"damper_rotor: E_net at 80:1, 75 Ω against 40:1, 25.3 Ω, J_r = {j_r}, paired")(
            lambda t, j=j_r: _rel_ci(_versus_paper(t, "damper_rotor", "VSVD", (80.0, 75.0), j))
        )
        claim(f"{k}.80_75.verdict", f"damper_rotor: its verdict, J_r = {j_r}")(
            lambda t, j=j_r: _versus_paper(t, "damper_rotor", "VSVD", (80.0, 75.0), j).verdict
        )

    def crossover(t: dict[str, Any]) -> str:
        from regendamp import comparisons as cmp

        xs = sorted(float(x) for x in t["damper_rotor.trials"][J_R].unique())
        found = [_versus_paper(t, "damper_rotor", "VSVD", (80.0, 75.0), x) for x in xs]
        got = cmp.crossover([1e7 * x for x in xs], found)
        if got is None:
            raise KeyError("80:1 / 75 Ω never changes sign against the paper's design")
        mid, lo, hi = got
        return f"{mid:.2f} g·cm² [{lo:.2f}, {hi:.2f}]"

    claim(
        "ddr.VSVD.crossover", "damper_rotor: the J_r where 80:1, 75 Ω stops needing less net energy than 40:1, 25.3 Ω"
    )(crossover)


_answers("damper_design_check", ("VSFD", "VSVD"))
_answers("damper_design_energy", ("VSVD",))


# -- energy-aware reaching (results/energy.parquet; README "Planning on the model's powers")

VARIANTS = ("paper", "regeneration", "positive_work", "both")


def _en(t: dict[str, Any], variant: str, pert: str, mode: str, cond: str) -> Any:
    e = t["energy"]
    e = e[e["part"] == "variants"]
    row = e[(e["variant"] == variant) & (e["perturbation"] == pert) & (e["mode"] == mode) & (e["condition"] == cond)]
    if len(row) != 1:
        raise KeyError(f"no energy row {variant}/{pert}/{mode}/{cond}")
    return _a_result(row.iloc[0], f"{variant}/{pert}/{mode}/{cond}")


def _a_result(row: Any, what: str) -> Any:
    """The row, if it is a result (no plan gave up, no error); else NoResult."""
    gave_up = ("iteration_limit", "non_finite", "regularization_limit", "stopped")
    if any(row.get(f"status_{x}", 0) > 0 for x in gave_up) or isinstance(row.get("error"), str):
        raise NoResult(what)
    return row


def _energy_claims() -> None:
    for v in VARIANTS:
        for cond in ("FSFD", "FSVD", "VSFD", "VSVD"):
            k = f"en.{v}.{cond}"
            a = (v, "nominal", "open", cond)
            for key, col, fmt in (
                ("E_net", "E_net_mean", "{:.3f} J"),
                ("E_rege", "E_rege_mean", "{:.3f} J"),
                ("E_in_pos", "E_in_pos_mean", "{:.3f} J"),
                ("arrival", "arrival_time_mean", "{:.3f} s"),
            ):
                claim(f"{k}.{key}", f"energy.parquet {col}, {v}, nominal, open, {cond}")(
                    lambda t, a=a, col=col, fmt=fmt: fmt.format(_en(t, *a)[col])
                )
            claim(f"{k}.arrived", f"energy.parquet arrived_share, {v}, nominal, open, {cond}")(
                lambda t, a=a: f"{100 * _en(t, *a)['arrived_share']:.0f} %"
            )
            claim(f"{k}.final_error", f"energy.parquet final_error_mean, {v}, nominal, open, {cond}, mrad")(
                lambda t, a=a: _mrad(_en(t, *a)["final_error_mean"])
            )
            for col, key in (
                ("E_net_mean", "vs_paper"),
                ("E_rege_mean", "E_rege.vs_paper"),
                ("E_in_pos_mean", "E_in_pos.vs_paper"),
            ):
                claim(f"{k}.{key}", f"energy.parquet {col}, {v} against paper, nominal, open, {cond}")(
                    lambda t, a=a, col=col: _rel(_en(t, *a)[col], _en(t, "paper", *a[1:])[col])
                )
        claim(f"en.{v}.best", f"energy.parquet: the condition of least E_net_mean, {v}, nominal, open")(
            lambda t, v=v: min(
                ("FSFD", "FSVD", "VSFD", "VSVD"), key=lambda c: _en(t, v, "nominal", "open", c)["E_net_mean"]
            )
        )
        claim(f"en.{v}.unconverged", f"energy.parquet: open-loop plans of {v} that did not converge, of all")(
            lambda t, v=v: _unconverged(t, v)
        )
        for pert in PERTURBATIONS:
            for mode in ("open", "mpc"):
                claim(
                    f"en.{v}.{pert}.{mode}.VSVD.vs_paper",
                    f"energy.parquet E_net_mean, {v} against paper, {pert}, {mode}, VSVD",
                )(
                    lambda t, a=(pert, mode), v=v: _rel(
                        _en(t, v, *a, "VSVD")["E_net_mean"], _en(t, "paper", *a, "VSVD")["E_net_mean"]
                    )
                )
                claim(
                    f"en.{v}.{pert}.{mode}.VSVD.final_error",
                    f"energy.parquet final_error_mean, {v}, {pert}, {mode}, VSVD",
                )(lambda t, a=(pert, mode), v=v: _mrad(_en(t, v, *a, "VSVD")["final_error_mean"]))
    for cond in ("FSFD", "FSVD", "VSFD", "VSVD"):
        for end, pick in (("low", "idxmin"), ("high", "idxmax")):

            def row(t: dict[str, Any], cond: str = cond, pick: str = pick) -> Any:
                e = t["energy"]
                g = e[(e["part"] == "tradeoff") & (e["condition"] == cond)]
                return _a_result(g.loc[getattr(g["weight"], pick)()], f"trade-off {cond}, {pick[3:]} weight")

            for key, col, fmt in (
                ("weight", "weight", "{:g}"),
                ("E_net", "E_net_mean", "{:.3f} J"),
                ("arrival", "arrival_time_mean", "{:.3f} s"),
            ):
                claim(f"en.tradeoff.{cond}.{end}.{key}", f"energy.parquet tradeoff {col}, {cond}, weight {pick[3:]}")(
                    lambda t, row=row, col=col, fmt=fmt: fmt.format(row(t)[col])
                )


def _tradeoff_at(t: dict[str, Any], cond: str, weight: float) -> Any:
    import numpy as np

    e = t["energy"]
    g = e[(e["part"] == "tradeoff") & (e["condition"] == cond) & np.isclose(e["weight"], weight)]
    if len(g) != 1:
        raise KeyError(f"no trade-off point {cond}, w = {weight}")
    return _a_result(g.iloc[0], f"trade-off {cond}, w = {weight:g}")


def _tradeoff_claims() -> None:
    for cond in ("FSFD", "FSVD", "VSFD", "VSVD"):
        for w in (0.0, 200.0, 1000.0, 3000.0):
            k = f"en.tradeoff.{cond}.w{w:g}"
            claim(f"{k}.E_net", f"energy.parquet tradeoff E_net_mean, {cond}, w = {w:g}")(
                lambda t, a=(cond, w): f"{_tradeoff_at(t, *a)['E_net_mean']:.3f} J"
            )
            claim(f"{k}.arrival", f"energy.parquet tradeoff arrival_time_mean, {cond}, w = {w:g}")(
                lambda t, a=(cond, w): f"{_tradeoff_at(t, *a)['arrival_time_mean']:.2f} s"
            )
            claim(f"{k}.arrived", f"energy.parquet tradeoff arrived_share, {cond}, w = {w:g}")(
                lambda t, a=(cond, w): f"{100 * _tradeoff_at(t, *a)['arrived_share']:.1f} %"
            )
            claim(f"{k}.vs_FSFD", f"energy.parquet tradeoff E_net_mean, {cond} against FSFD, w = {w:g}")(
                lambda t, a=(cond, w): _rel(
                    _tradeoff_at(t, *a)["E_net_mean"], _tradeoff_at(t, "FSFD", a[1])["E_net_mean"]
                )
            )


def _unconverged(t: dict[str, Any], v: str) -> str:
    e = t["energy"]
    g = e[(e["part"] == "variants") & (e["variant"] == v) & (e["mode"] == "open")]
    status = [c for c in g if c.startswith("status_")]
    bad = [c for c in status if c not in ("status_converged", "status_nothing_to_optimise")]
    return f"{int(g[bad].to_numpy().sum())} of {int(g[status].to_numpy().sum())}"


# -- the horizon's end (results/terminal_rest/sweep.parquet; docs/MODEL.md §6.2)


def _rest_at(t: dict[str, Any], cond: str, w: float) -> Any:
    import numpy as np

    d = t["terminal_rest"]
    row = d[(d["condition"] == cond) & np.isclose(d["weights.terminal_rest"], w) & d["error"].isna()]
    if len(row) != 1:
        raise KeyError(f"no terminal_rest point {cond}, w = {w}")
    return row.iloc[0]


def _rest_claims() -> None:
    for cond in ("FSFD", "FSVD", "VSFD", "VSVD"):
        for w in (0.0, 1.0, 10.0):
            k = f"rest.{cond}.w{w:g}"
            for key, col, fmt in (
                ("settling", "settling_time_mean", "{:.3f} s"),
                ("arrival", "arrival_time_mean", "{:.3f} s"),
                ("E_in_pos", "E_in_pos_mean", "{:.3f} J"),
                ("E_rege", "E_rege_mean", "{:.3f} J"),
            ):
                claim(f"{k}.{key}", f"terminal_rest sweep.parquet {col}, {cond}, w_rest = {w:g}")(
                    lambda t, a=(cond, w), col=col, fmt=fmt: fmt.format(_rest_at(t, *a)[col])
                )
            claim(f"{k}.final_error", f"terminal_rest sweep.parquet final_error_mean, {cond}, w_rest = {w:g}")(
                lambda t, a=(cond, w): _mrad(_rest_at(t, *a)["final_error_mean"])
            )
            claim(f"{k}.E_in_pos.vs_0", f"terminal_rest E_in_pos_mean against w_rest = 0, {cond}, w_rest = {w:g}")(
                lambda t, a=(cond, w): _rel(_rest_at(t, *a)["E_in_pos_mean"], _rest_at(t, a[0], 0.0)["E_in_pos_mean"])
            )


def _robustness_table_claims() -> None:
    """The heavier link played open loop (docs/MODEL.md §7.4): settled and arrived shares."""
    for cond in ("FSFD", "FSVD", "VSFD", "VSVD"):
        claim(f"rb.heavy_link.open.{cond}.settled", f"robustness.parquet settled_share, heavy_link, open, {cond}")(
            lambda t, c=cond: f"{100 * _rb(t, 'heavy_link', 'open', c)['settled_share']:.0f} %"
        )


_design_claims()
_robustness_claims()
_pendulum_claims()
_rotor_claims()
_energy_claims()
_tradeoff_claims()
_rest_claims()
_robustness_table_claims()


# ---------------------------------------------------------------------- main


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", type=Path, default=ROOT / "results", help="the results folder (default results/)")
    ap.add_argument("--no-run", action="store_true", help="only read the folders, run no command")
    ap.add_argument(
        "--only",
        action="append",
        default=[],
        metavar="PREFIX",
        help="recompute only the claims whose key starts with PREFIX (repeatable); the others keep the value and "
        "source claims.json has, which the last full run wrote (implies --no-run)",
    )
    args = ap.parse_args()
    if not args.no_run and not args.only:
        for cmd in COMMANDS:
            argv = [sys.executable, "-m", "regendamp.cli", "-q", *(a.format(results=args.results) for a in cmd)]
            subprocess.run(argv, check=True)
    found = claims(args.results, args.only or None)
    if args.only:
        kept = json.loads(CLAIMS.read_text())
        fresh = {k: v for k, v in found.items() if any(k.startswith(p) for p in args.only)}
        found = {**{k: v for k, v in kept.items() if not any(k.startswith(p) for p in args.only)}, **fresh}
    CLAIMS.write_text(json.dumps(found, indent=2, ensure_ascii=False, sort_keys=True) + "\n")
    for doc in DOCUMENTS:
        text = doc.read_text()
        if MARK.search(text):
            doc.write_text(fill(text, found))
    print(f"{len(found)} claims in {CLAIMS.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
