"""report.md's text: small renderers over the report's numbers (`ReportData`), every
sentence generated from them."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import pandas as pd

from .. import _core, analysis, schema
from .._core import CircuitSetup, PendulumSetup, ReachSetup
from ..experiments.pendulum import PAPER_ETA_HYBRID
from ..schema.render import markdown_table
from ..store import now
from .findings import PAPER_TABLE1, Finding


def _differences(rs: ReachSetup, ps: PendulumSetup, cs: CircuitSetup) -> list[dict[str, Any]]:
    return [
        {"experiment": name, "field": path, "value": value, "default": default}
        for name, setup in (("reach", rs), ("pendulum", ps), ("circuit-test", cs))
        for path, value, default in setup.differences()
    ]


def censoring_paragraph(t1: pd.DataFrame, duration: float) -> str:
    """What the capped settling times hide, from the numbers."""
    share = 1.0 - t1["settled_share"]
    censored = share[share > 0.05].sort_values(ascending=False)
    if censored.empty:
        return (
            f"**Settling.** Every condition settles within its {duration:g} s movements in at least 95 % of "
            "movements, so the capped mean is a fair summary."
        )
    parts = ", ".join(f"{100 * v:.0f} % of {c}" for c, v in censored.items())
    worst = censored.index[0]
    settled = t1.loc[worst, "settling_time_settled_mean"]
    took = (
        f"the movements that did settle took {schema.compact(float(settled))} s on average"
        if math.isfinite(settled)
        else "none of its movements settled"
    )
    return (
        f"**Settling is censored.** {parts} movements never enter the settling band within their {duration:g} s, "
        f"and count {duration:g} s. {worst}'s mean {schema.compact(float(t1.loc[worst, 'settling_time_mean']))} s is "
        f"thus mostly the cap: its median is {schema.compact(float(t1.loc[worst, 'settling_time_median']))} s and "
        f"{took}. Orderings of the capped means between conditions that rarely settle say little; the settled share "
        "(Table I) is the fairer comparison there."
    )


def arrival_paragraph(t1: pd.DataFrame) -> str:
    """What the position-aware measures add, from the numbers (MODEL.md §5.4, §8)."""
    missed = t1[t1["arrived_share"] < 1.0]
    fake = t1[(t1["settled_share"] > t1["arrived_share"])]
    if missed.empty:
        same = list(t1["settling_time_mean"].sort_values().index) == list(t1["arrival_time_mean"].sort_values().index)
        order = "rank the conditions alike" if same else "rank the conditions differently"
        return (
            "**Arrival.** Every movement of every condition ends inside its arrival band (2 % of the step, at least "
            f"the floor) and stays there; the paper's settling time and the position-aware arrival time {order}. "
            "The findings below use the paper's measures."
        )
    parts = ", ".join(f"{c} {100 * (1 - r['arrived_share']):.0f} %" for c, r in missed.iterrows())
    also = (
        " Some movements count as settled although they never arrived ("
        + ", ".join(
            f"{c}: settled {100 * r['settled_share']:.0f} %, arrived {100 * r['arrived_share']:.0f} %"
            for c, r in fake.iterrows()
        )
        + "): the link came to rest short of its target."
        if len(fake)
        else ""
    )
    return (
        f"**Arrival.** Movements that never reach and stay inside their arrival band: {parts}.{also} "
        "Every finding below that compares settling or overshoot therefore uses the arrival time and the overshoot "
        "of the movements that arrived, not the paper's settling time, and the scores use them too."
    )


def convergence_paragraph(t1: pd.DataFrame) -> str:
    """The plans that did not converge, counted (they are in the tables all the same)."""
    bad = t1[t1["unconverged"] > 0]
    if bad.empty:
        return "**Plans.** Every plan converged (or had nothing to optimise)."
    parts = ", ".join(f"{c} {int(r['unconverged'])} of {int(r['movements'])}" for c, r in bad.iterrows())
    return (
        f"**Plans that did not converge:** {parts} (their statuses are in the movement tables; "
        "they count in Table I like the others, as the executed movements they are)."
    )


def _settings_header(rs: ReachSetup, ps: PendulumSetup, cs: CircuitSetup) -> list[str]:
    diffs = _differences(rs, ps, cs)
    if not diffs:
        return ["Set-ups: the packaged defaults (`regendamp show reach|pendulum|circuit-test` lists them)."]
    rows = [f"| {d['experiment']} | `{d['field']}` | {d['value']} | {d['default']} |" for d in diffs]
    return [
        "**Set-ups: these settings differ from the packaged defaults** (every number below comes from them):",
        "",
        "| experiment | setting | value | default |",
        "|---|---|---|---|",
        *rows,
    ]


def eta_paragraph(eta: float, sweep: pd.DataFrame, setup: PendulumSetup) -> str:
    """What the w4 × t_f sweep says about the paper's η = 27.4 %, from the numbers."""
    paper = PAPER_ETA_HYBRID
    w = setup["weights.w4"]
    tf0 = setup["task.tf"]
    at_tf = sweep[sweep["tf"] == tf0].sort_values("w4") if (sweep["tf"] == tf0).any() else sweep.sort_values("w4")
    lo, hi = at_tf["eta"].min(), at_tf["eta"].max()
    below = at_tf[at_tf["eta"] < paper]["w4"]
    above = at_tf[at_tf["eta"] >= paper]["w4"]
    bracket = (
        f"the paper's value lies between w4 = {below.max():g} and w4 = {above.min():g}"
        if len(below) and len(above)
        else "the paper's value lies outside the swept range"
    )
    spread = sweep[sweep["w4"] == w]["eta"]
    tf_effect = (
        f"At w4 = {w:g}, η varies by {100 * (spread.max() - spread.min()):.1f} points over t_f = "
        f"{sweep['tf'].min():g}–{sweep['tf'].max():g} s: the movement is over well before the horizon ends, "
        "so the unstated horizon does not explain the difference."
        if len(spread) > 1
        else ""
    )
    return (
        f"**On η.** Our hybrid case recovers η = {100 * eta:.1f} % of the actuator's work; the paper reports "
        f"{100 * paper:.1f} %. A movement that ends at rest cannot exceed η = α = {100 * setup['damper.alpha']:.0f} % "
        "(`P_rege ≤ α·d·q̇²`), and "
        "the hybrid module sits at that bound whenever `u3 ≤ u_r`, so η measures how much of the braking the "
        "optimiser puts above `u_r`. Over the sweep below (t_f = "
        f"{tf0:g} s), η rises with the regeneration weight from {100 * lo:.1f} % to {100 * hi:.1f} %: "
        f"{bracket}. {tf_effect}"
        + (
            " The weights, not the horizon, decide η."
            if len(spread) > 1 and (spread.max() - spread.min()) < 0.25 * (hi - lo)
            else ""
        )
    )


def _with_units(df: pd.DataFrame, file: str, scale: dict[str, tuple[float, str]] | None = None) -> pd.DataFrame:
    """`df` with each column headed `name (unit)` from the column dictionary; `scale`
    rescales a column for display (factor, shown unit)."""
    units = schema.units(file)
    out = df.copy()
    names = {}
    for c in df.columns:
        unit = units.get(c, "")
        if scale and c in scale:
            factor, unit = scale[c]
            out[c] = out[c] * factor
        names[c] = f"{c} ({unit})" if unit not in ("", "—", "1") else c
    return out.rename(columns=names)


@dataclass
class ReportData:
    """Everything the report says, computed by `build`."""

    reach_setup: ReachSetup
    pendulum_setup: PendulumSetup
    circuit_setup: CircuitSetup
    circuit: pd.DataFrame
    pendulum: pd.DataFrame
    sweep: pd.DataFrame
    table1: pd.DataFrame
    signed: pd.DataFrame
    positive: pd.DataFrame
    relative: pd.DataFrame
    findings: dict[str, list[Finding]]
    accounting: pd.DataFrame
    strategies_target: float
    formats: tuple[str, ...] = ("png",)


def render(d: ReportData) -> str:
    """report.md, from the numbers."""
    rs, ps, cs = d.reach_setup, d.pendulum_setup, d.circuit_setup
    ct, pend, sweep, t1 = d.circuit, d.pendulum, d.sweep, d.table1
    rel, findings, accounting = d.relative, d.findings, d.accounting
    strat_target, formats = d.strategies_target, d.formats

    tg = rs.to_dict()["targets"]
    duration = rs["task.steps"] * rs["task.dt"]

    def pm(col: str, factor: float = 1.0, why: str = "not computed") -> list[str]:
        return [
            schema.plus_minus(factor * a, factor * b, why)
            for a, b in zip(t1[f"{col}_mean"], t1[f"{col}_std"], strict=True)
        ]

    ours = pd.DataFrame(
        {
            "condition": t1.index,
            "settling (s)": pm("settling_time"),
            "settled (%)": [f"{100 * v:.0f}" for v in t1["settled_share"]],
            "median settling (s)": [schema.compact(float(v)) for v in t1["settling_time_median"]],
            "settled-only mean (s)": [
                schema.compact(float(v)) if math.isfinite(v) else "— (none settled)"
                for v in t1["settling_time_settled_mean"]
            ],
            "arrival (s)": pm("arrival_time"),
            "arrived (%)": [f"{100 * v:.0f}" for v in t1["arrived_share"]],
            "final error (mrad)": pm("final_error", 1e3),
            "overshoot (1e-2 rad²·s)": pm("overshoot", 100.0),
            "overshoot, arrived (1e-2 rad²·s)": pm("overshoot_arrived", 100.0, "none arrived"),
            "E_in (J)": pm("E_in"),
            "E_in_pos (J)": pm("E_in_pos"),
            "E_rege (J)": pm("E_rege"),
            "E_in_pos − E_rege (J)": pm("E_net"),
            "plans not converged": [str(int(v)) for v in t1["unconverged"]],
        }
    )
    paper = pd.DataFrame({"condition": PAPER_TABLE1.index})
    for col, unit in (("settling_time", "s"), ("overshoot", "1e-2 rad²·s"), ("E_in", "J"), ("E_rege", "J")):
        paper[f"{col} ({unit})"] = [f"{a:.3f} ± {b:.3f}" for a, b in PAPER_TABLE1[col]]
    sc = analysis.scores_file(t1)
    relp = rel.copy()
    cols = {name: col for col, name, _ in analysis.motion_axes(t1, analysis.SIGNED_AXES)}
    for c in relp.columns[1:]:
        relp[c] = [
            f"{100 * v:+.1f} %"
            if math.isfinite(v)
            else f"— ({(analysis.gain_gap(t1, cols[c], vs) if c in cols else None) or 'not computed'})"
            for vs, v in zip(relp["vs"], relp[c], strict=True)
        ]
    shown = {"holds": "holds", "tie": "tie", "fails": "**fails**"}
    acc = pd.DataFrame(
        {
            "paper's conclusion": accounting["claim"],
            "signed E_in (paper)": [shown[v] for v in accounting["signed"]],
            "positive work E_in_pos": [shown[v] for v in accounting["positive"]],
            "paired differences (95 % CI)": accounting["evidence"],
        }
    )
    holds_signed = accounting["signed"] == "holds"
    survive = accounting[holds_signed & (accounting["positive"] == "holds")]["claim"].tolist()
    lost = accounting[holds_signed & (accounting["positive"] != "holds")]["claim"].tolist()
    epos = t1["E_in_pos_mean"]
    eta = float(pend.set_index("case").loc["hybrid", "eta"])
    sw = sweep.pivot(index="w4", columns="tf", values="eta").sort_index()
    sw.columns = [f"t_f = {c:g} s" for c in sw.columns]
    sw = sw.map(lambda v: f"{100 * v:.1f} %").reset_index()
    n_repro = sum(f.reproduced for v in findings.values() for f in v)
    n_tie = sum(f.verdict == "tie" for v in findings.values() for f in v)
    n_all = sum(len(v) for v in findings.values())
    vector = [f for f in formats if f != "png"]
    lines = [
        "# regendamp report",
        "",
        f"regendamp {_core.__version__} ({_core.BUILD_PROFILE} build), "
        f"generated {now().isoformat(timespec='seconds')}. "
        f"Reaching: {tg['trials']} trials × {tg['per_trial']} targets, seed {tg['seed']}, "
        f"s_min = {tg['s_min']:.4f} rad, "
        f"{duration:g} s per movement. Every figure and table below is computed from the CSV/Parquet files in this "
        "folder; their JSON manifests record the set-ups, settings keys, seeds, units and versions that made them. "
        "The model is documented in the project's docs/MODEL.md; every column's unit in docs/columns.md."
        + (f" Figures also as {', '.join(vector).upper()}." if vector else ""),
        "",
        *_settings_header(rs, ps, cs),
        "",
        f"**{n_repro} of {n_all} findings of the paper reproduced**, {n_tie} "
        f"{'tie' if n_tie == 1 else 'ties'} (the model cannot tell the conditions apart) and "
        f"{n_all - n_repro - n_tie} not reproduced (details in each section), on the paper's accounting of servo "
        "work; the section on energy accounting says which survive when only positive servo work is counted. "
        "A claim that compares conditions is the paired per-trial difference over the same targets with its 95 % "
        "interval (a seeded BCa bootstrap over trials from 10 trials on, a t interval below; comparisons.csv): "
        "it is reproduced when it *holds* (the interval on the claimed side of zero, beyond a practical margin of "
        "1 % of the reference), a *tie* when the interval contains zero or lies within the margin.",
        "",
        "## Consecutive reaching (paper §V, Table I)",
        "",
        "Ours (simulation, MACCEPA-VD model, iLQR plans executed "
        + {
            "open": "open loop",
            "gains": "with the plans' iLQR gains",
            "mpc": "by MPC (re-planning from the measured state)",
        }[rs["execution.mode"]]
        + (
            " on a plant that differs from the planning model"
            if any(rs.to_dict()["execution"].get(k) for k in ("plant", "plant_scale", "damper", "damper_scale"))
            else ""
        )
        + (
            " with external torque pulses"
            if rs["execution.disturbance.pulses"] or rs["execution.disturbance.random_pulses"]
            else ""
        )
        + "):",
        "",
        markdown_table(ours),
        "",
        "Paper (hardware):",
        "",
        markdown_table(paper),
        "",
        "A simulation is not the robot: absolute values differ (no servo power model, no losses in the "
        "gearing or the converter, no sensor noise); the orderings are what can be compared. `E_in` is the signed "
        "integral of `P_in1 + P_in2`, as the paper integrates `P_in`; `E_in_pos` counts only positive servo power.",
        "",
        censoring_paragraph(t1, duration),
        "",
        arrival_paragraph(t1),
        "",
        convergence_paragraph(t1),
        "",
        "### Scores and the headline claim",
        "",
        "Each metric's condition means are normalised across the four conditions (best = 1, worst = 0; "
        "lower is better except regeneration). The **combined score** is the mean of the four normalised "
        "scores. Because min–max scores depend on which conditions are compared, we also give a "
        "scale-free measure: VSVD's relative gain on each metric over each other condition, and its mean "
        "(over the metrics where a gain is defined).",
        "",
        "![radar](radar.png)",
        "",
        markdown_table(sc, 2),
        "",
        markdown_table(relp),
        "",
        *[f.line() for f in findings["reach"]],
        "",
        "### Energy accounting: signed against positive servo work",
        "",
        "The paper integrates the servos' signed power, which credits a servo with the negative work it does "
        "when the spring drives it back. A hobby servo cannot return that energy, so the energy it actually "
        "spends is the positive work `E_in_pos`. Counted that way, the conditions spend "
        + ", ".join(f"{c} {epos[c]:.2f} J" for c in epos.index)
        + f" per trial (variable stiffness ×{min(epos['VSFD'], epos['VSVD']) / epos['FSFD']:.2f}–"
        f"{max(epos['VSFD'], epos['VSVD']) / epos['FSFD']:.2f} of FSFD).",
        "",
        "![radar, positive work](radar_positive.png)",
        "",
        markdown_table(acc),
        "",
        "Survive both accountings: " + ("; ".join(survive) if survive else "none") + ". "
        "Hold only on the signed accounting: " + ("; ".join(lost) if lost else "none") + ".",
        "",
        "### Five consecutive movements (trial 0)",
        "",
        "![multireach](multireach.png)",
        "",
        f"### Strategies: one movement from rest to q* = {strat_target:.3f} rad",
        "",
        "![strategies](strategies.png)",
        "",
        "## Circuit test (paper §III-D)",
        "",
        "![circuit test](circuit_test.png)",
        "",
        markdown_table(_with_units(ct, "circuit_test.csv"), fmt=lambda v: f"{v:.4g}"),
        "",
        *[f.line() for f in findings["circuit"]],
        "",
        "## Pendulum with an ideal VIA (paper §IV)",
        "",
        "![pendulum](pendulum.png)",
        "",
        markdown_table(_with_units(pend, "pendulum.csv"), 4),
        "",
        *[f.line() for f in findings["pendulum"]],
        "",
        eta_paragraph(eta, sweep, ps),
        "",
        "![sweep](pendulum_sweep.png)",
        "",
        markdown_table(sw),
        "",
    ]
    return "\n".join(lines)


def same_setup(a: ReachSetup, b: ReachSetup) -> bool:
    """Whether two reach set-ups are the same but for their targets (a study draws its own)."""
    da, db = a.to_dict(), b.to_dict()
    da.pop("targets", None)
    db.pop("targets", None)
    return bool(da == db)


def _made_from(base: ReachSetup, report: ReachSetup | None) -> str:
    """The section's first sentence: which set-up made it."""
    if report is None or same_setup(base, report):
        return "Made from the report's reach set-up (with the study's own targets). "
    diff = "; ".join(f"{p} = {schema.compact(v) if isinstance(v, float) else v}" for p, v, _ in base.differences())
    return (
        "**Made from another set-up than the report's** (the study given to the report has its own base, which "
        f"differs from the packaged defaults in: {diff or 'nothing'}). "
    )


def robustness_section(result: Any, report_setup: ReachSetup | None = None) -> str:
    """The report's closed-loop section, from the study's numbers; its first sentence says
    which set-up made it (`report_setup`: the report's)."""
    spec, base = result.study.spec, result.study.base
    return "\n".join(
        [
            "",
            "## Closed loop under model error (beyond the paper)",
            "",
            _made_from(base, report_setup)
            + f"Every condition under {', '.join(spec.modes)} execution, on {len(spec.perturbations)} plants "
            f"({', '.join(spec.perturbations)}), {base['targets.trials']} trials × {base['targets.per_trial']} targets "
            f"(seed {base['targets.seed']}), "
            "the same targets throughout; the planner always uses the nominal model "
            "(robustness.parquet, robustness_movements.parquet).",
            "",
            "![robustness](robustness.png)",
            "",
            "Which of the paper's orderings survive each perturbation and execution mode:",
            "",
            *result.findings(),
            "",
        ]
    )


def energy_section(result: Any, report_setup: ReachSetup | None = None) -> str:
    """The report's section on planning on the model's powers, from the study's numbers;
    its first sentence says which set-up made it."""
    spec, base = result.study.spec, result.study.base
    return "\n".join(
        [
            "",
            "## Planning on the model's powers (beyond the paper, §V-B)",
            "",
            _made_from(base, report_setup)
            + f"Every condition planned with the cost variants {', '.join(spec.variants)} (experiments/variants/: "
            "the paper's proxies; the predicted regenerated power instead of the u3 term; the servos' positive power "
            "instead of F_s²; both) and executed "
            f"{' and '.join(spec.modes)} on {len(spec.perturbations)} plants ({', '.join(spec.perturbations)}), "
            f"{base['targets.trials']} trials × {base['targets.per_trial']} targets (seed {base['targets.seed']}); "
            "energies per trial (energy.parquet).",
            "",
            "![energy](energy.png)",
            "",
            "![trade-off](energy_tradeoff.png)",
            "",
            *result.findings(),
            "",
        ]
    )
