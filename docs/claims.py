"""The numbers the README and the docs state about results, regenerated from the results.

    python docs/claims.py            # runs (or reuses) the commands below, then rewrites
                                     # docs/claims.json and every marked number in the docs

Every stated result is marked in the text as `<!--c:KEY-->VALUE<!--/c-->` (the markers do
not show when the Markdown is rendered). This script computes each KEY from the result
folders that these commands write (they reuse whatever is already there and whole):

    regendamp report --with-robustness --with-energy-costs --out results
    regendamp sweep damper_design --out results/damper_design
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
    for name in ("damper_design", "damper_rotor", "terminal_rest"):
        p = results / name / "sweep.parquet"
        if p.exists():
            t[name] = pd.read_parquet(p)
    return t


def _f(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}f}"


def _pm(t1: Any, cond: str, col: str, scale: float = 1.0) -> str:
    return f"{scale * t1.loc[cond, f'{col}_mean']:.3f} ± {scale * t1.loc[cond, f'{col}_std']:.3f}"


def _reproduced(results: Path) -> str:
    r = json.loads((results / "report.json").read_text())
    found = [f for group in r["details"]["findings"].values() for f in group]
    return f"{sum(1 for f in found if f['reproduced'])} of the paper's {len(found)}"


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
    for key, fn in EXTRA.items():
        try:
            value = fn(t)
        except KeyError:  # a result folder the claim needs is missing
            continue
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

    return robustness.orderings(t["robustness"])


def _count(t: dict[str, Any], name: str, mode: str) -> str:
    o = _orderings(t)
    return f"{int(o.loc[o['mode'] == mode, name].sum())}"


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
                claim(
                    f"{k}.E_in_pos_vs_open", f"robustness.parquet E_in_pos_mean, {pert}, {mode} against open, {cond}"
                )(
                    lambda t, a=(pert, mode, cond): _rel(
                        _rb(t, *a)["E_in_pos_mean"], _rb(t, a[0], "open", a[2])["E_in_pos_mean"]
                    )
                )
    claim("rb.pairs", "robustness orderings: the (perturbation, mode) pairs compared")(
        lambda t: f"{len(_orderings(t))}"
    )
    for name, key in (
        ("VSVD settles fastest", "vsvd_fastest"),
        ("variable stiffness settles faster than fixed", "vs_faster"),
        ("VSVD consumes the least (signed E_in)", "vsvd_least_signed"),
        ("VSVD ends closest to its targets", "vsvd_closest"),
    ):
        claim(f"rb.{key}", f"robustness orderings: pairs where '{name}' holds")(
            lambda t, name=name: f"{int(_orderings(t)[name].sum())}"
        )
        claim(f"rb.{key}.open", f"robustness orderings: open-loop plants where '{name}' holds")(
            lambda t, name=name: _count(t, name, "open")
        )
        claim(f"rb.{key}.mpc", f"robustness orderings: MPC plants where '{name}' holds")(
            lambda t, name=name: _count(t, name, "mpc")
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


# -- the rotor's size (results/damper_rotor/sweep.parquet)

J_R = "damper.drivetrain.rotor_inertia"


def _rotor_at(t: dict[str, Any], cond: str, j_r: float, n_d: float, r_l: float) -> Any:
    import numpy as np

    d = t["damper_rotor"]
    d = d[(d["condition"] == cond) & d["error"].isna()]
    row = d[np.isclose(d[J_R], j_r, rtol=1e-9, atol=1e-15) & np.isclose(d[N_D], n_d) & np.isclose(d[R_L], r_l)]
    if len(row) != 1:
        raise KeyError(f"no rotor point J_r = {j_r}, n_d = {n_d}, R_l = {r_l}")
    return row.iloc[0]


def _rotor_best(t: dict[str, Any], cond: str, j_r: float) -> Any:
    import numpy as np

    d = t["damper_rotor"]
    d = d[(d["condition"] == cond) & d["error"].isna() & np.isclose(d[J_R], j_r, rtol=1e-9, atol=1e-15)]
    return d.loc[d["E_net_mean"].idxmin()]


def _rotor_claims() -> None:
    for j_r, name in ((0.0, "0"), (2e-7, "2"), (4e-7, "4"), (8e-7, "8")):
        for cond in ("VSFD", "VSVD"):
            k = f"ddr.{cond}.J{name}"
            claim(f"{k}.80_75.vs_paper", f"damper_rotor E_net_mean at 80:1, 75 Ω against 40:1, 25.3 Ω, J_r = {j_r}")(
                lambda t, a=(cond, j_r): _rel(
                    _rotor_at(t, *a, 80.0, 75.0)["E_net_mean"], _rotor_at(t, *a, 40.0, 25.3)["E_net_mean"]
                )
            )
            claim(f"{k}.best.at", f"damper_rotor: the design of least E_net_mean, J_r = {j_r}")(
                lambda t, a=(cond, j_r): _where(_rotor_best(t, *a))
            )
            claim(f"{k}.best.vs_paper", f"damper_rotor: least E_net_mean against 40:1, 25.3 Ω, J_r = {j_r}")(
                lambda t, a=(cond, j_r): _rel(
                    _rotor_best(t, *a)["E_net_mean"], _rotor_at(t, *a, 40.0, 25.3)["E_net_mean"]
                )
            )


# -- energy-aware reaching (results/energy.parquet; README "Planning on the model's powers")

VARIANTS = ("paper", "regeneration", "positive_work", "both")


def _en(t: dict[str, Any], variant: str, pert: str, mode: str, cond: str) -> Any:
    e = t["energy"]
    e = e[e["part"] == "variants"]
    row = e[(e["variant"] == variant) & (e["perturbation"] == pert) & (e["mode"] == mode) & (e["condition"] == cond)]
    if len(row) != 1:
        raise KeyError(f"no energy row {variant}/{pert}/{mode}/{cond}")
    return row.iloc[0]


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
                return g.loc[getattr(g["weight"], pick)()]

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
    return g.iloc[0]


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
