"""`regendamp report`: run what is missing, then compare our numbers with the paper's.

Table I, the radar chart and the combined score, the multireach and strategies figures,
the circuit-test and pendulum results, and every finding of the paper stated as
reproduced or not, computed from the result files.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import __version__, circuit, pendulum, plots, reach
from .results import metadata, now, transaction

PAPER_TABLE1 = pd.DataFrame(
    {
        "settling_time": [(1.064, 0.039), (0.923, 0.063), (0.792, 0.061), (0.780, 0.045)],
        "overshoot": [(4.980, 1.040), (1.050, 0.350), (0.650, 1.990), (0.270, 0.120)],
        "E_in": [(4.080, 0.552), (3.989, 0.541), (3.412, 0.358), (3.067, 0.338)],
        "E_rege": [(0.152, 0.019), (0.071, 0.014), (0.089, 0.006), (0.092, 0.010)],
    },
    index=list(reach.CONDITIONS),
)
#: Radar axes: (column, label, higher is better).
AXES = [
    ("settling_time", "settling γt", False),
    ("overshoot", "overshoot γo", False),
    ("E_in", "consumption γc", False),
    ("E_rege", "regeneration γr", True),
]

Log = Callable[[str], None]


def _fmt(x: float, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x:.{digits}f}" if abs(x) >= 10 ** (-digits) or x == 0 else f"{x:.2e}"


def markdown_table(df: pd.DataFrame, digits: int = 3, fmt: Callable[[float], str] | None = None) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(str(c) for c in cols) + " |", "|" + "---|" * len(cols)]
    number = fmt or (lambda v: _fmt(v, digits))
    for _, row in df.iterrows():
        cells = [number(float(v)) if isinstance(v, float | np.floating) else str(v) for v in row]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


# ------------------------------------------------------------------ running what is missing


def _meta(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def ensure_circuit(out: Path, force: bool, log: Log) -> pd.DataFrame:
    path = out / "circuit_test.csv"
    if force or not path.exists() or not (out / "circuit_test.json").exists():
        log("running the circuit test …")
        cfg = circuit.CircuitConfig.load()
        started = now()
        circuit.write(circuit.run(cfg), cfg, out, started, command="report")
    return pd.read_csv(path)


def ensure_pendulum(out: Path, force: bool, jobs: int, log: Log) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The pendulum summary and the w4 × t_f sweep (run if missing)."""
    names = ["pendulum.csv", "pendulum_traj.csv", "pendulum_sweep.csv", "pendulum.json"]
    if force or not all((out / n).exists() for n in names):
        log("running the pendulum study and its w4 × t_f sweep …")
        cfg = pendulum.PendulumConfig.load()
        started = now()
        res = pendulum.run_cases(cfg, threads=jobs)
        sweep = pendulum.sweep_eta(cfg, cfg.sweep.w4, cfg.sweep.tf, threads=jobs)
        pendulum.write(res, cfg, out, started, sweep, command="report")
    return (
        pd.read_csv(out / "pendulum.csv"),
        pd.read_csv(out / "pendulum_sweep.csv"),
    )


def ensure_reach(
    out: Path, cfg: reach.ReachConfig, force: bool, jobs: int, progress: Callable[[str], Any] | None, log: Log
) -> pd.DataFrame:
    """Targets, and every condition's result files, rerunning those that are missing or
    were made with other settings."""
    tpath = out / "targets.csv"
    targets = reach.draw_targets(cfg)
    source = "drawn"
    if tpath.exists() and not force:
        # A report over a replayed targets file (same shape) keeps those targets.
        existing = reach.read_targets(tpath)
        if existing.shape == targets.shape and not np.allclose(existing["target"], targets["target"]):
            log("targets.csv differs from the configured draw; keeping the file's targets")
            targets, source = existing, str(tpath)
    reach.write_targets(targets, out, cfg, source)
    arr = reach.targets_array(targets)
    for cond in reach.CONDITIONS:
        files = reach.output_files(out, cond)
        meta = _meta(files["meta"])
        key = reach.settings_key(cfg, cond, arr)
        fresh = meta is not None and meta.get("parameters", {}).get("settings_key") == key
        if force or not fresh or not all(p.exists() for p in files.values()):
            log(f"running reach {cond} …")
            if progress is not None:
                with progress(cond) as bar:
                    task = bar.add_task(f"reach {cond}", total=arr.size)

                    def hook(done: int, total: int, bar: Any = bar, task: Any = task) -> None:
                        bar.update(task, completed=done, total=total)

                    reach.run_condition(cfg, cond, targets, out, jobs, on_progress=hook, command="report")
            else:
                reach.run_condition(cfg, cond, targets, out, jobs, command="report")
    return targets


# ------------------------------------------------------------------ analysis


def table1(out: Path) -> pd.DataFrame:
    """Mean ± std over trials per condition (overshoot in 1e-2 rad² s)."""
    rows = []
    for cond in reach.CONDITIONS:
        t = pd.read_csv(reach.output_files(out, cond)["trials"])
        row: dict[str, Any] = {"condition": cond, "trials": len(t)}
        for col in ("settling_time", "overshoot", "E_in", "E_in_pos", "E_rege"):
            v = t[col] * (100.0 if col == "overshoot" else 1.0)
            row[f"{col}_mean"] = v.mean()
            row[f"{col}_std"] = v.std(ddof=1) if len(v) > 1 else 0.0
        rows.append(row)
    return pd.DataFrame(rows)


def normalised_scores(t1: pd.DataFrame) -> pd.DataFrame:
    """Per axis, min–max across the conditions: best = 1, worst = 0 (MODEL.md §5)."""
    scores = {}
    for col, label, higher in AXES:
        v = t1.set_index("condition")[f"{col}_mean"]
        span = v.max() - v.min()
        s = (v - v.min()) / span if span > 0 else v * 0 + 1.0
        scores[label] = s if higher else 1.0 - s
    return pd.DataFrame(scores)


def relative_improvement(t1: pd.DataFrame, best: str = "VSVD") -> pd.DataFrame:
    """Scale-free comparison: for each metric, VSVD's relative gain over each condition
    (lower-is-better metrics: (m_X − m_VSVD)/m_X; regeneration: (m_VSVD − m_X)/m_X),
    and their mean over the four metrics."""
    m = t1.set_index("condition")
    rows = []
    for cond in m.index:
        if cond == best:
            continue
        gains = {}
        for col, label, higher in AXES:
            a, b = m.loc[best, f"{col}_mean"], m.loc[cond, f"{col}_mean"]
            gains[label] = ((a - b) if higher else (b - a)) / abs(b) if b != 0 else float("nan")
        gains["mean"] = float(np.nanmean(list(gains.values())))
        rows.append({"vs": cond, **gains})
    return pd.DataFrame(rows)


@dataclass
class Finding:
    claim: str
    reproduced: bool
    evidence: str

    def line(self) -> str:
        mark = "reproduced" if self.reproduced else "**not reproduced**"
        return f"- {self.claim} — {mark}. {self.evidence}"


def reach_findings(t1: pd.DataFrame, scores: pd.DataFrame, rel: pd.DataFrame) -> list[Finding]:
    m = t1.set_index("condition")
    st, os_, ein, er = (m[f"{c}_mean"] for c in ("settling_time", "overshoot", "E_in", "E_rege"))
    comb = scores.mean(axis=1)
    f = [
        Finding(
            "FSFD harvests the most energy",
            bool(er.idxmax() == "FSFD"),
            "E_rege: " + ", ".join(f"{c} {er[c]:.3f} J" for c in er.index) + ".",
        ),
        Finding(
            "FSFD is worst in settling time and overshoot",
            bool(st.idxmax() == "FSFD" and os_.idxmax() == "FSFD"),
            f"settling max at {st.idxmax()} ({st.max():.3f} s), "
            f"overshoot max at {os_.idxmax()} ({os_.max():.3f}e-2 rad² s).",
        ),
        Finding(
            "FSVD settles faster and overshoots less than FSFD",
            bool(st["FSVD"] < st["FSFD"] and os_["FSVD"] < os_["FSFD"]),
            f"settling {st['FSVD']:.3f} vs {st['FSFD']:.3f} s; "
            f"overshoot {os_['FSVD']:.3f} vs {os_['FSFD']:.3f}e-2 rad² s.",
        ),
        Finding(
            "FSVD regenerates the least energy",
            bool(er.idxmin() == "FSVD"),
            f"minimum E_rege at {er.idxmin()} ({er.min():.3f} J).",
        ),
        Finding(
            "FSVD's consumption is not clearly lower than FSFD's",
            bool(abs(ein["FSVD"] - ein["FSFD"]) < 0.1 * ein["FSFD"]),
            f"E_in {ein['FSVD']:.3f} vs {ein['FSFD']:.3f} J ({100 * (ein['FSVD'] / ein['FSFD'] - 1):+.1f} %).",
        ),
        Finding(
            "VSFD beats FSVD on every metric",
            bool(
                st["VSFD"] < st["FSVD"]
                and os_["VSFD"] < os_["FSVD"]
                and ein["VSFD"] < ein["FSVD"]
                and er["VSFD"] > er["FSVD"]
            ),
            f"settling {st['VSFD']:.3f}/{st['FSVD']:.3f} s, overshoot {os_['VSFD']:.3f}/{os_['FSVD']:.3f}, "
            f"E_in {ein['VSFD']:.3f}/{ein['FSVD']:.3f} J, E_rege {er['VSFD']:.3f}/{er['FSVD']:.3f} J.",
        ),
        Finding(
            "VSVD consumes the least energy",
            bool(ein.idxmin() == "VSVD"),
            "E_in: " + ", ".join(f"{c} {ein[c]:.3f} J" for c in ein.index) + ".",
        ),
        Finding(
            "VSVD regenerates more than VSFD and FSVD",
            bool(er["VSVD"] > er["VSFD"] and er["VSVD"] > er["FSVD"]),
            f"E_rege VSVD {er['VSVD']:.3f}, VSFD {er['VSFD']:.3f}, FSVD {er['FSVD']:.3f} J.",
        ),
        Finding(
            "VSVD has the lowest overshoot, with settling time close to VSFD's",
            bool(os_.idxmin() == "VSVD" and abs(st["VSVD"] - st["VSFD"]) < 0.1 * st["VSFD"]),
            f"overshoot min at {os_.idxmin()} ({os_.min():.4f}e-2 rad² s); "
            f"settling VSVD {st['VSVD']:.3f} vs VSFD {st['VSFD']:.3f} s.",
        ),
        Finding(
            "VSVD has the best combined score",
            bool(comb.idxmax() == "VSVD"),
            "combined: " + ", ".join(f"{c} {comb[c]:.2f}" for c in comb.index) + ".",
        ),
    ]
    r = rel.set_index("vs")["mean"]
    gains = ", ".join(f"{c} {100 * r[c]:+.1f} %" for c in r.index)
    fixed_stiffness = [c for c in ("FSFD", "FSVD") if c in r.index]
    f.append(
        Finding(
            "VSVD improves on the fixed-stiffness conditions by 25 % or more (paper's headline)",
            bool(min(r[c] for c in fixed_stiffness) >= 0.25),
            f"mean relative gain of VSVD over the four metrics: {gains}.",
        )
    )
    f.append(
        Finding(
            "VSVD improves on every other condition, VSFD included (paper's headline)",
            bool(r.min() > 0),
            f"smallest mean relative gain: {r.idxmin()} {100 * r.min():+.1f} %.",
        )
    )
    return f


def circuit_findings(ct: pd.DataFrame) -> list[Finding]:
    rel = (ct["d_hat_mean"] - ct["d_theory"]).abs() / ct["d_theory"].where(ct["d_theory"] > 0)
    peak = float(ct.loc[ct["P0_hat_mean"].idxmax(), "u"])
    reg = ct[(ct["u"] > 0) & (ct["u"] <= 0.5)]
    lin_ratio = (reg["P0_hat_mean"] / reg["P0_theory"]).to_numpy()
    return [
        Finding(
            "the damping coefficient grows almost proportionally with u",
            bool(np.nanmax(rel) < 0.1),
            f"max |d̂ − d|/d = {100 * np.nanmax(rel):.1f} % over u > 0.",
        ),
        Finding(
            "the regeneration coefficient peaks at u = 0.5",
            bool(abs(peak - 0.5) < 1e-9),
            f"P̂0 is largest at u = {peak:g}.",
        ),
        Finding(
            "P̂0 is not linear in u within each region",
            bool(np.ptp(lin_ratio) > 0.1),
            f"P̂0/P0 over u ∈ (0, 0.5] ranges {lin_ratio.min():.2f}–{lin_ratio.max():.2f}: the estimator squares a "
            "time-averaged current, so under ideal switching it equals α·d2·D_r², not α·d2·D_r (MODEL.md §2).",
        ),
    ]


def pendulum_findings(p: pd.DataFrame) -> list[Finding]:
    m = p.set_index("case")
    st, os_ = m["settling_time"], m["overshoot"]
    eta = float(m.loc["hybrid", "eta"])
    fastest = st[["hybrid", "dynamic"]].max()
    return [
        Finding(
            "the critically damped system is the slowest and does not overshoot",
            bool(st.idxmax() == "critical" and os_["critical"] < 1e-3),
            "settling: " + ", ".join(f"{c} {st[c]:.2f} s" for c in st.index) + ".",
        ),
        Finding(
            "fixed damping (d = d2_bar) is faster than critical damping",
            bool(st["fixed"] < st["critical"]),
            f"{st['fixed']:.2f} vs {st['critical']:.2f} s.",
        ),
        Finding(
            "regenerative braking overshoots more than hybrid and dynamic braking",
            bool(os_["regenerative"] > max(os_["hybrid"], os_["dynamic"])),
            "peak overshoot (rad): " + ", ".join(f"{c} {os_[c]:.4f}" for c in os_.index) + ".",
        ),
        Finding(
            "hybrid and dynamic braking reach the target quickest",
            bool(fastest <= st[["regenerative", "fixed", "critical"]].min()),
            f"hybrid {st['hybrid']:.2f} s, dynamic {st['dynamic']:.2f} s.",
        ),
        Finding(
            "dynamic braking recovers no energy",
            bool(abs(m.loc["dynamic", "E_rege"]) < 1e-12),
            f"E_rege = {m.loc['dynamic', 'E_rege']:.3g} J.",
        ),
        Finding(
            "the hybrid scheme recovers 27.4 % of the work",
            bool(abs(eta - pendulum.PAPER_ETA_HYBRID) < 0.02),
            f"η = {100 * eta:.1f} %; see the w4 × t_f sweep below for why it differs.",
        ),
    ]


# ------------------------------------------------------------------ figures and report


def _multireach(out: Path, targets: pd.DataFrame, duration: float, path: Path, movements: int = 5) -> None:
    trajs = {}
    for cond in reach.CONDITIONS:
        t = pd.read_parquet(reach.output_files(out, cond)["traj"], filters=[("trial", "==", 0)])
        t = t[t["movement"] < movements].copy()
        moves = pd.read_csv(reach.output_files(out, cond)["movements"])
        before = moves[moves["trial"] == 0].set_index("movement")["E_rege"].cumsum().shift(fill_value=0.0)
        t["E_rege_total"] = t["E_rege_acc"] + t["movement"].map(before)
        trajs[cond] = t
    tg = targets[(targets["trial"] == 0) & (targets["movement"] < movements)]["target"].to_numpy()
    plots.multireach_figure(trajs, tg, duration, path)


def _strategies(out: Path, targets: pd.DataFrame, path: Path) -> float:
    trajs = {}
    for cond in ("FSVD", "VSFD", "VSVD"):
        t = pd.read_parquet(reach.output_files(out, cond)["traj"], filters=[("trial", "==", 0)])
        trajs[cond] = t[t["movement"] == 0]
    target = float(targets[(targets["trial"] == 0) & (targets["movement"] == 0)]["target"].iloc[0])
    plots.strategies_figure(trajs, target, path)
    return target


def build(
    out: Path,
    trials: int | None = None,
    per_trial: int | None = None,
    seed: int | None = None,
    jobs: int = 0,
    force: bool = False,
    progress: Callable[[str], Any] | None = None,
    log: Log = lambda _m: None,
) -> Path:
    """Run what is missing into `out` and write `report.md` (with its tables and figures)."""
    started = now()
    cfg = reach.ReachConfig.load().with_targets(trials=trials, per_trial=per_trial, seed=seed)
    ct = ensure_circuit(out, force, log)
    pend, sweep = ensure_pendulum(out, force, jobs, log)
    targets = ensure_reach(out, cfg, force, jobs, progress, log)
    t1 = table1(out)
    scores = normalised_scores(t1)
    rel = relative_improvement(t1)
    findings = {
        "circuit": circuit_findings(ct),
        "pendulum": pendulum_findings(pend),
        "reach": reach_findings(t1, scores, rel),
    }
    with transaction(out) as tx:
        tx.csv(t1, "table1.csv")
        tx.csv(scores.reset_index(names="condition"), "scores.csv")
        plots.radar_figure(scores, tx.path("radar.png"))
        _multireach(out, targets, cfg.duration, tx.path("multireach.png"))
        strat_target = _strategies(out, targets, tx.path("strategies.png"))
        text = render(cfg, ct, pend, sweep, t1, scores, rel, findings, strat_target)
        tx.text(text, "report.md")
        meta = metadata("report", {"reach": reach.config_dict(cfg)}, cfg.targets.seed, started)
        meta["findings"] = {k: [{"claim": f.claim, "reproduced": f.reproduced} for f in v] for k, v in findings.items()}
        tx.json(meta, "report.json")
    return out / "report.md"


def eta_paragraph(eta: float, sweep: pd.DataFrame) -> str:
    """What the w4 × t_f sweep says about the paper's η = 27.4 %, from the numbers."""
    paper = pendulum.PAPER_ETA_HYBRID
    w = pendulum.PendulumConfig().weights.w4
    tf0 = pendulum.PendulumConfig().task.tf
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
        f"{100 * paper:.1f} %. A movement that ends at rest cannot exceed η = α = 50 % (`P_rege ≤ α·d·q̇²`), and "
        "the hybrid module sits at that bound whenever `u3 ≤ u_r`, so η measures how much of the braking the "
        "optimiser puts above `u_r`. Over the sweep below (t_f = "
        f"{tf0:g} s), η rises with the regeneration weight from {100 * lo:.1f} % to {100 * hi:.1f} %: "
        f"{bracket}. {tf_effect} The weights, not the horizon, decide η."
    )


def render(
    cfg: reach.ReachConfig,
    ct: pd.DataFrame,
    pend: pd.DataFrame,
    sweep: pd.DataFrame,
    t1: pd.DataFrame,
    scores: pd.DataFrame,
    rel: pd.DataFrame,
    findings: dict[str, list[Finding]],
    strat_target: float,
) -> str:
    from . import BUILD_PROFILE

    tg = cfg.targets
    ours = pd.DataFrame({"condition": t1["condition"]})
    for col, unit in (
        ("settling_time", "s"),
        ("overshoot", "1e-2 rad² s"),
        ("E_in", "J"),
        ("E_in_pos", "J"),
        ("E_rege", "J"),
    ):
        ours[f"{col} ({unit})"] = [
            f"{a:.3f} ± {b:.3f}" for a, b in zip(t1[f"{col}_mean"], t1[f"{col}_std"], strict=True)
        ]
    paper = pd.DataFrame({"condition": PAPER_TABLE1.index})
    for col in PAPER_TABLE1.columns:
        paper[col] = [f"{a:.3f} ± {b:.3f}" for a, b in PAPER_TABLE1[col]]
    comb = scores.mean(axis=1)
    sc = scores.copy()
    sc["combined"] = comb
    sc = sc.reset_index(names="condition")
    relp = rel.copy()
    for c in relp.columns[1:]:
        relp[c] = [f"{100 * v:+.1f} %" for v in relp[c]]
    eta = float(pend.set_index("case").loc["hybrid", "eta"])
    sw = sweep.pivot(index="w4", columns="tf", values="eta").sort_index()
    sw.columns = [f"t_f = {c:g} s" for c in sw.columns]
    sw = sw.map(lambda v: f"{100 * v:.1f} %").reset_index()
    n_repro = sum(f.reproduced for v in findings.values() for f in v)
    n_all = sum(len(v) for v in findings.values())
    lines = [
        "# regendamp report",
        "",
        f"regendamp {__version__} ({BUILD_PROFILE} build), generated {now().isoformat(timespec='seconds')}. "
        f"Reaching: {tg.trials} trials × {tg.per_trial} targets, seed {tg.seed}, s_min = {tg.s_min:.4f} rad. "
        "Every figure and table below is computed from the CSV/Parquet files in this folder; their JSON "
        "files record the parameters, seeds and versions that made them.",
        "",
        f"**{n_repro} of {n_all} findings of the paper reproduced** (details in each section).",
        "",
        "## Consecutive reaching (paper §V, Table I)",
        "",
        "Ours (simulation, MACCEPA-VD model of MODEL.md §4, iLQR plans executed open loop):",
        "",
        markdown_table(ours),
        "",
        "Paper (hardware):",
        "",
        markdown_table(paper),
        "",
        "A simulation is not the robot: absolute values differ (no servo power model, no friction in the "
        "gearing, no sensor noise); the orderings are what can be compared. A movement that has not settled "
        "by its end counts its full duration as settling time. `E_in` is the signed integral "
        "of `P_in1 + P_in2`, as the paper integrates `P_in`; `E_in_pos` counts only positive servo power.",
        "",
        "### Scores and the headline claim",
        "",
        "Each metric's condition means are normalised across the four conditions (best = 1, worst = 0; "
        "lower is better except regeneration). The **combined score** is the mean of the four normalised "
        "scores. Because min–max scores depend on which conditions are compared, we also give a "
        "scale-free measure: VSVD's relative gain on each metric over each other condition, and its mean.",
        "",
        "![radar](radar.png)",
        "",
        markdown_table(sc, 2),
        "",
        markdown_table(relp),
        "",
        *[f.line() for f in findings["reach"]],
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
        markdown_table(ct, fmt=lambda v: f"{v:.4g}"),
        "",
        *[f.line() for f in findings["circuit"]],
        "",
        "## Pendulum with an ideal VIA (paper §IV)",
        "",
        "![pendulum](pendulum.png)",
        "",
        markdown_table(pend, 4),
        "",
        *[f.line() for f in findings["pendulum"]],
        "",
        eta_paragraph(eta, sweep),
        "",
        "![sweep](pendulum_sweep.png)",
        "",
        markdown_table(sw),
        "",
    ]
    return "\n".join(lines)
