"""`regendamp report`: run what is missing, then compare our numbers with the paper's.

Table I, the radar chart and the combined score, the multireach and strategies figures,
the circuit-test and pendulum results, and every finding of the paper stated as
reproduced or not, computed from the result files.
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from . import __version__, analysis, circuit, columns, plots
from . import pendulum_study as pendulum
from . import reaching as reach
from ._core import CircuitSetup, PendulumSetup, ReachSetup
from .errors import ConfigError, read_toml
from .results import metadata, now, output_lock, transaction

PAPER_TABLE1 = pd.DataFrame(
    {
        "settling_time": [(1.064, 0.039), (0.923, 0.063), (0.792, 0.061), (0.780, 0.045)],
        "overshoot": [(4.980, 1.040), (1.050, 0.350), (0.650, 1.990), (0.270, 0.120)],
        "E_in": [(4.080, 0.552), (3.989, 0.541), (3.412, 0.358), (3.067, 0.338)],
        "E_rege": [(0.152, 0.019), (0.071, 0.014), (0.089, 0.006), (0.092, 0.010)],
    },
    index=list(reach.CONDITIONS),
)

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
        meta = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return meta if isinstance(meta, dict) else None


def _fresh(meta_path: Path, key: str, files: list[Path]) -> bool:
    """Whether the files exist and their manifest records settings key `key`."""
    meta = _meta(meta_path)
    params = meta.get("parameters") if meta else None
    return isinstance(params, dict) and params.get("settings_key") == key and all(p.is_file() for p in files)


def _table(path: Path, columns: list[str], rows: int | None = None) -> pd.DataFrame | None:
    """A result table, or None if it is damaged (unreadable, other columns, cut short)."""
    try:
        df = pd.read_csv(path)
    except Exception:
        return None
    if list(df.columns) != columns or (rows is not None and len(df) != rows):
        return None
    return df


def ensure_circuit(
    out: Path, setup: CircuitSetup, force: bool, log: Log, formats: tuple[str, ...] = ("png",)
) -> pd.DataFrame:
    """The circuit-test table: reused when its manifest's settings key is this set-up's,
    else (re)computed."""
    path, meta = out / "circuit_test.csv", out / "circuit_test.json"
    if not force and _fresh(meta, circuit.settings_key(setup), [path, *(out / f"circuit_test.{f}" for f in formats)]):
        table = _table(path, circuit.COLUMNS, len(setup["sweep.u"]))
        if table is not None:
            return table
    log("running the circuit test …")
    res = circuit.circuit_test(setup)
    res.save(out, command="report", formats=formats)
    return res.table


def ensure_pendulum(
    out: Path, setup: PendulumSetup, force: bool, jobs: int, log: Log, formats: tuple[str, ...] = ("png",)
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The pendulum summary and its w4 × t_f sweep: reused when the manifest's settings
    key is this set-up's (with the sweep), else (re)computed."""
    names = ["pendulum.csv", "pendulum_traj.csv", "pendulum_sweep.csv"]
    names += [f"{stem}.{f}" for stem in ("pendulum", "pendulum_sweep") for f in formats]
    if not force and _fresh(out / "pendulum.json", pendulum.settings_key(setup, True), [out / n for n in names]):
        table = _table(out / "pendulum.csv", pendulum.SUMMARY_COLUMNS, len(pendulum.CASES))
        grid = len(setup["sweep.w4"]) * len(setup["sweep.tf"])
        sweep = _table(out / "pendulum_sweep.csv", pendulum.SWEEP_COLUMNS, grid)
        if table is not None and sweep is not None:
            return table, sweep
    log("running the pendulum study and its w4 × t_f sweep …")
    res = pendulum.pendulum(setup, sweep=True, jobs=jobs)
    res.save(out, command="report", formats=formats)
    assert res.sweep is not None
    return res.table, res.sweep


def ensure_reach(
    out: Path, setup: ReachSetup, force: bool, jobs: int, progress: Callable[[str], Any] | None, log: Log
) -> pd.DataFrame:
    """The set-up's targets, and every condition's result files, rerunning those that are
    missing, damaged or made with other settings."""
    targets = reach.draw_targets(setup)
    arr = reach.targets_array(targets)
    if reach.foreign_reach_files(out, reach.run_key(setup, arr)):
        log("the reach results here were made with other settings: replacing them all …")
        reach.clear_reach_files(out)
    reach.write_targets(targets, out, setup, "drawn")
    cache = out / reach.CACHE_DIR
    for cond in reach.CONDITIONS:
        files = reach.output_files(out, cond)
        key = reach.settings_key(setup, cond, arr)
        if not force and _fresh(files["meta"], key, list(files.values())):
            moves = _table(files["movements"], reach.MOVEMENT_COLUMNS, arr.size)
            trials = _table(files["trials"], reach.TRIAL_COLUMNS, arr.shape[0])
            try:
                traj_rows = pq.ParquetFile(files["traj"]).metadata.num_rows
            except Exception:
                traj_rows = -1
            if moves is not None and trials is not None and traj_rows == arr.size * setup["task.steps"]:
                continue
        log(f"running reach {cond} …")

        def run(hook: Any = None, cond: str = cond) -> None:
            r = reach.run_condition(setup, cond, targets, jobs, hook, cache)
            reach.write_condition(r, setup, out, "report")
            shutil.rmtree(cache / f"{cond}-{r.settings_key}", ignore_errors=True)

        if progress is not None:
            with progress(cond) as bar:
                task = bar.add_task(f"reach {cond}", total=arr.size)

                def hook(done: int, total: int, bar: Any = bar, task: Any = task) -> None:
                    bar.update(task, completed=done, total=total)

                run(hook)
        else:
            run()
    reach.prune_cache(cache)
    return targets


# ------------------------------------------------------------------ analysis


def table1(out: Path) -> pd.DataFrame:
    """Table I from the folder's per-condition tables (analysis.table1)."""
    files = {c: reach.output_files(out, c) for c in reach.CONDITIONS}
    trials = {c: pd.read_csv(f["trials"]) for c, f in files.items()}
    moves = {c: pd.read_csv(f["movements"]) for c, f in files.items()}
    return analysis.table1(trials, moves)


@dataclass
class Finding:
    claim: str
    reproduced: bool
    evidence: str

    def line(self) -> str:
        mark = "reproduced" if self.reproduced else "**not reproduced**"
        return f"- {self.claim} — {mark}. {self.evidence}"


def reach_findings(t1: pd.DataFrame, scores: pd.DataFrame, rel: pd.DataFrame) -> list[Finding]:
    """The paper's claims about Table I, tested on the paper's (signed) accounting."""
    st, ein, er = (t1[f"{c}_mean"] for c in ("settling_time", "E_in", "E_rege"))
    os_ = 100.0 * t1["overshoot_mean"]  # as the paper prints it, 1e-2 rad²·s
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


def circuit_findings(ct: pd.DataFrame, setup: CircuitSetup) -> list[Finding]:
    rel = (ct["d_hat_mean"] - ct["d_theory"]).abs() / ct["d_theory"].where(ct["d_theory"] > 0)
    peak = float(ct.loc[ct["P0_hat_mean"].idxmax(), "u"])
    u_r = setup["rig.u_r"]
    if isinstance(u_r, str):  # "linear": u_r = d2_bar/d3_bar = R_m/(R_m + R_l)
        u_r = setup["rig.motor.r_m"] / (setup["rig.motor.r_m"] + setup["rig.motor.r_l"])
    reg = ct[(ct["u"] > 0) & (ct["u"] <= u_r)]
    lin_ratio = (reg["P0_hat_mean"] / reg["P0_theory"]).to_numpy()
    return [
        Finding(
            "the damping coefficient grows almost proportionally with u",
            bool(np.nanmax(rel) < 0.1),
            f"max |d̂ − d|/d = {100 * np.nanmax(rel):.1f} % over u > 0.",
        ),
        Finding(
            "the regeneration coefficient peaks at the switch-over point u_r",
            bool(abs(peak - u_r) <= 0.5 * np.diff(np.sort(ct["u"])).min()),
            f"P̂0 is largest at u = {peak:g} (u_r = {u_r:g}; the commands are {ct['u'].min():g} … {ct['u'].max():g}).",
        ),
        Finding(
            "P̂0 is not linear in u within each region",
            bool(np.ptp(lin_ratio) > 0.1),
            f"P̂0/P0 over u ∈ (0, {u_r:g}] ranges {lin_ratio.min():.2f}–{lin_ratio.max():.2f}: the estimator squares a "
            "time-averaged current, so under ideal switching it equals α·d2·D_r², not α·d2·D_r (docs/MODEL.md §2).",
        ),
    ]


def pendulum_findings(p: pd.DataFrame) -> list[Finding]:
    m = p.set_index("case")
    st, os_ = m["settling_time"], m["peak_overshoot"]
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


def _multireach(out: Path, targets: pd.DataFrame, duration: float, path: dict[str, Path], movements: int = 5) -> None:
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


def _strategies(out: Path, targets: pd.DataFrame, path: dict[str, Path]) -> float:
    trajs = {}
    for cond in reach.CONDITIONS:
        t = pd.read_parquet(reach.output_files(out, cond)["traj"], filters=[("trial", "==", 0)])
        trajs[cond] = t[t["movement"] == 0]
    target = float(targets[(targets["trial"] == 0) & (targets["movement"] == 0)]["target"].iloc[0])
    plots.strategies_figure(trajs, target, path)
    return target


#: The report file's sections, and the set-up class each holds.
REPORT_SECTIONS: dict[str, Any] = {"reach": ReachSetup, "pendulum": PendulumSetup, "circuit_test": CircuitSetup}


def load_config(path: Path) -> tuple[ReachSetup, PendulumSetup, CircuitSetup]:
    """The three set-ups of a report file. Each of `[reach]`, `[pendulum]` and
    `[circuit_test]` is either a table that overrides the packaged set-up key by key (as
    an experiment file would), or a string naming an experiment file (relative to the
    report file); a missing section keeps the packaged set-up."""
    data = read_toml(path, "report file")
    unknown = sorted(set(data) - set(REPORT_SECTIONS))
    if unknown:
        raise ConfigError(
            f"report file {path}: unknown section(s) {', '.join(unknown)}; known: {', '.join(REPORT_SECTIONS)}"
        )
    setups = []
    for name, cls in REPORT_SECTIONS.items():
        value = data.get(name, {})
        if isinstance(value, str):
            setups.append(cls.from_toml(Path(path).parent / value))
        elif isinstance(value, dict):
            try:
                setups.append(cls.from_dict(value))
            except ConfigError as exc:
                raise ConfigError(f"[{name}] {exc}") from None
        else:
            raise ConfigError(f"report file {path}: [{name}] must be a table or a file name")
    rs, ps, cs = setups
    return rs, ps, cs


def build(
    out: Path,
    reach_setup: ReachSetup | None = None,
    pendulum_setup: PendulumSetup | None = None,
    circuit_setup: CircuitSetup | None = None,
    jobs: int = 0,
    force: bool = False,
    progress: Callable[[str], Any] | None = None,
    log: Log = lambda _m: None,
    formats: tuple[str, ...] = ("png",),
    robustness: Any = None,
) -> Path:
    """Run into `out` whatever is missing, damaged or made with other settings, then
    write `report.md` with its tables and figures. Set-ups default to the packaged ones;
    `formats` are the figures' file formats (png, pdf, svg); with a `robustness` study
    (`regendamp.robustness.RobustnessSpec`) it is run or reused and gets its section."""
    with output_lock(out):
        return _build(out, reach_setup, pendulum_setup, circuit_setup, jobs, force, progress, log, formats, robustness)


def _build(
    out: Path,
    reach_setup: ReachSetup | None,
    pendulum_setup: PendulumSetup | None,
    circuit_setup: CircuitSetup | None,
    jobs: int,
    force: bool,
    progress: Callable[[str], Any] | None,
    log: Log,
    formats: tuple[str, ...],
    study: Any = None,
) -> Path:
    started = now()
    rs = reach_setup or ReachSetup.default()
    ps = pendulum_setup or PendulumSetup.default()
    cs = circuit_setup or CircuitSetup.default()
    ct = ensure_circuit(out, cs, force, log, formats)
    pend, sweep = ensure_pendulum(out, ps, force, jobs, log, formats)
    targets = ensure_reach(out, rs, force, jobs, progress, log)
    robust = None
    if study is not None:
        from . import robustness as rb

        if force or rb.finished(out, study) is None:
            log("running the robustness study …")
        robust = rb.run_into(out, study, jobs, formats=formats) if not force else _rerun(out, study, jobs, formats)
    t1 = table1(out)
    signed = analysis.scores(t1, analysis.SIGNED_AXES)
    positive = analysis.scores(t1, analysis.POSITIVE_AXES)
    rel = analysis.relative_gain(t1, analysis.SIGNED_AXES)
    rel_pos = analysis.relative_gain(t1, analysis.POSITIVE_AXES)
    findings = {
        "circuit": circuit_findings(ct, cs),
        "pendulum": pendulum_findings(pend),
        "reach": reach_findings(t1, signed, rel),
    }
    accounting = accounting_table(t1, signed, positive, rel, rel_pos)
    with transaction(out) as tx:
        tx.csv(analysis.table1_file(t1), "table1.csv")
        tx.csv(analysis.scores_file(t1), "scores.csv")
        labels = analysis.LABELS
        plots.radar_figure(
            signed.rename(columns=labels), _figure_paths(tx, "radar", formats), title="paper's accounting (signed E_in)"
        )
        plots.radar_figure(
            positive.rename(columns=labels),
            _figure_paths(tx, "radar_positive", formats),
            title="positive servo work and net energy",
        )
        _multireach(out, targets, rs["task.steps"] * rs["task.dt"], _figure_paths(tx, "multireach", formats))
        strat_target = _strategies(out, targets, _figure_paths(tx, "strategies", formats))
        text = render(
            rs, ps, cs, ct, pend, sweep, t1, signed, positive, rel, findings, accounting, strat_target, formats
        )
        if robust is not None:
            text += robustness_section(robust)
        tx.text(text, "report.md")
        params = {"reach": rs.to_dict(), "pendulum": ps.to_dict(), "circuit_test": cs.to_dict()}
        meta = metadata("report", params, rs["targets.seed"], started)
        meta["settings_keys"] = {
            "reach": {c: reach.settings_key(rs, c, reach.targets_array(targets)) for c in reach.CONDITIONS},
            "pendulum": pendulum.settings_key(ps, True),
            "circuit_test": circuit.settings_key(cs),
        }
        meta["differences_from_defaults"] = _differences(rs, ps, cs)
        meta["findings"] = {k: [{"claim": f.claim, "reproduced": f.reproduced} for f in v] for k, v in findings.items()}
        meta["accounting"] = accounting.to_dict(orient="records")
        meta["units"] = {f: columns.units(f) for f in ("table1.csv", "scores.csv")}
        tx.json(meta, "report.json")
    return out / "report.md"


def _rerun(out: Path, study: Any, jobs: int, formats: tuple[str, ...]) -> Any:
    from . import robustness as rb

    result = rb.robustness(study, jobs=jobs, cache=out / rb.CACHE_DIR)
    result.save(out, formats)
    shutil.rmtree(out / rb.CACHE_DIR, ignore_errors=True)
    return result


def robustness_section(result: Any) -> str:
    """The report's closed-loop section, from the study's numbers."""
    from . import robustness as rb

    spec = result.spec
    return "\n".join(
        [
            "",
            "## Closed loop under model error (beyond the paper)",
            "",
            f"Every condition under {', '.join(spec.modes)} execution, on {len(spec.perturbations)} plants "
            f"({', '.join(spec.perturbations)}), {spec.trials} trials × {spec.targets} targets (seed {spec.seed}), "
            "the same targets throughout; the planner always uses the nominal model "
            "(robustness.parquet, robustness_movements.parquet).",
            "",
            "![robustness](robustness.png)",
            "",
            "Which of the paper's orderings survive each perturbation and execution mode:",
            "",
            *rb.findings_text(result.summary),
            "",
        ]
    )


def _figure_paths(tx: Any, stem: str, formats: tuple[str, ...]) -> dict[str, Path]:
    return {fmt: tx.path(f"{stem}.{fmt}") for fmt in formats}


def _differences(rs: ReachSetup, ps: PendulumSetup, cs: CircuitSetup) -> list[dict[str, Any]]:
    return [
        {"experiment": name, "field": path, "value": value, "default": default}
        for name, setup in (("reach", rs), ("pendulum", ps), ("circuit-test", cs))
        for path, value, default in setup.differences()
    ]


def accounting_table(
    t1: pd.DataFrame, signed: pd.DataFrame, positive: pd.DataFrame, rel: pd.DataFrame, rel_pos: pd.DataFrame
) -> pd.DataFrame:
    """The paper's energy-dependent conclusions, tested under both accountings: the signed
    servo work `E_in` (the paper's) and the positive work `E_in_pos` (what a servo that
    cannot recover energy spends), with the net energy `E_in_pos − E_rege`."""
    rows = []

    def claim(text: str, signed_holds: bool, positive_holds: bool, evidence: str) -> None:
        rows.append(
            {"claim": text, "signed": bool(signed_holds), "positive": bool(positive_holds), "evidence": evidence}
        )

    ein, epos, enet = t1["E_in_mean"], t1["E_in_pos_mean"], t1["E_net_mean"]
    claim(
        "VSVD consumes the least energy",
        ein.idxmin() == "VSVD",
        epos.idxmin() == "VSVD",
        f"least E_in: {ein.idxmin()} ({ein.min():.2f} J); least E_in_pos: {epos.idxmin()} ({epos.min():.2f} J)",
    )
    claim(
        "FSVD's consumption is not clearly lower than FSFD's",
        abs(ein["FSVD"] - ein["FSFD"]) < 0.1 * ein["FSFD"],
        abs(epos["FSVD"] - epos["FSFD"]) < 0.1 * epos["FSFD"],
        f"FSVD/FSFD: E_in {ein['FSVD']:.2f}/{ein['FSFD']:.2f} J, E_in_pos {epos['FSVD']:.2f}/{epos['FSFD']:.2f} J",
    )
    claim(
        "VSFD consumes less than FSVD",
        ein["VSFD"] < ein["FSVD"],
        epos["VSFD"] < epos["FSVD"],
        f"VSFD/FSVD: E_in {ein['VSFD']:.2f}/{ein['FSVD']:.2f} J, E_in_pos {epos['VSFD']:.2f}/{epos['FSVD']:.2f} J",
    )
    vs, fs = epos[["VSFD", "VSVD"]], epos[["FSFD", "FSVD"]]
    claim(
        "variable stiffness saves energy over fixed stiffness",
        max(ein["VSFD"], ein["VSVD"]) < min(ein["FSFD"], ein["FSVD"]),
        vs.max() < fs.min(),
        f"E_in_pos VSFD/VSVD {vs['VSFD']:.2f}/{vs['VSVD']:.2f} J vs FSFD/FSVD {fs['FSFD']:.2f}/{fs['FSVD']:.2f} J "
        f"(×{vs.min() / epos['FSFD']:.2f}–{vs.max() / epos['FSFD']:.2f} of FSFD)",
    )
    sc, pc = signed.mean(axis=1), positive.mean(axis=1)
    claim(
        "VSVD has the best combined score",
        sc.idxmax() == "VSVD",
        pc.idxmax() == "VSVD",
        f"best combined: {sc.idxmax()} ({sc.max():.2f}) signed, {pc.idxmax()} ({pc.max():.2f}) positive",
    )
    r, rp = rel.set_index("vs")["mean"], rel_pos.set_index("vs")["mean"]
    fixed = [c for c in ("FSFD", "FSVD") if c in r.index]
    claim(
        "VSVD improves on the fixed-stiffness conditions by 25 % or more (the headline)",
        min(r[c] for c in fixed) >= 0.25,
        min(rp[c] for c in fixed) >= 0.25,
        "mean relative gain over " + ", ".join(f"{c}: {100 * r[c]:+.0f} % / {100 * rp[c]:+.0f} %" for c in fixed),
    )
    claim(
        "VSVD needs the least net energy (E_in_pos − E_rege)",
        (ein - t1["E_rege_mean"]).idxmin() == "VSVD",
        enet.idxmin() == "VSVD",
        "E_in_pos − E_rege: " + ", ".join(f"{c} {enet[c]:.2f} J" for c in enet.index),
    )
    return pd.DataFrame(rows)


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
    return (
        f"**Settling is censored.** {parts} movements never enter the settling band within their {duration:g} s, "
        f"and count {duration:g} s. {worst}'s mean {t1.loc[worst, 'settling_time_mean']:.3f} s is thus mostly the cap: "
        f"its median is {t1.loc[worst, 'settling_time_median']:.3f} s and the movements that did settle took "
        f"{t1.loc[worst, 'settling_time_settled_mean']:.3f} s on average. Orderings of the capped means between "
        "conditions that rarely settle say little; the settled share (Table I) is the fairer comparison there."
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
    paper = pendulum.PAPER_ETA_HYBRID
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
    units = columns.units(file)
    out = df.copy()
    names = {}
    for c in df.columns:
        unit = units.get(c, "")
        if scale and c in scale:
            factor, unit = scale[c]
            out[c] = out[c] * factor
        names[c] = f"{c} ({unit})" if unit not in ("", "—", "1") else c
    return out.rename(columns=names)


def render(
    rs: ReachSetup,
    ps: PendulumSetup,
    cs: CircuitSetup,
    ct: pd.DataFrame,
    pend: pd.DataFrame,
    sweep: pd.DataFrame,
    t1: pd.DataFrame,
    signed: pd.DataFrame,
    positive: pd.DataFrame,
    rel: pd.DataFrame,
    findings: dict[str, list[Finding]],
    accounting: pd.DataFrame,
    strat_target: float,
    formats: tuple[str, ...] = ("png",),
) -> str:
    from . import BUILD_PROFILE

    tg = rs.to_dict()["targets"]
    duration = rs["task.steps"] * rs["task.dt"]

    def pm(col: str, factor: float = 1.0, digits: int = 3) -> list[str]:
        return [
            f"{factor * a:.{digits}f} ± {factor * b:.{digits}f}"
            for a, b in zip(t1[f"{col}_mean"], t1[f"{col}_std"], strict=True)
        ]

    ours = pd.DataFrame(
        {
            "condition": t1.index,
            "settling (s)": pm("settling_time"),
            "settled (%)": [f"{100 * v:.0f}" for v in t1["settled_share"]],
            "median settling (s)": [f"{v:.3f}" for v in t1["settling_time_median"]],
            "settled-only mean (s)": [_fmt(v) for v in t1["settling_time_settled_mean"]],
            "overshoot (1e-2 rad²·s)": pm("overshoot", 100.0),
            "E_in (J)": pm("E_in"),
            "E_in_pos (J)": pm("E_in_pos"),
            "E_rege (J)": pm("E_rege"),
            "E_in_pos − E_rege (J)": pm("E_net"),
        }
    )
    paper = pd.DataFrame({"condition": PAPER_TABLE1.index})
    for col, unit in (("settling_time", "s"), ("overshoot", "1e-2 rad²·s"), ("E_in", "J"), ("E_rege", "J")):
        paper[f"{col} ({unit})"] = [f"{a:.3f} ± {b:.3f}" for a, b in PAPER_TABLE1[col]]
    sc = analysis.scores_file(t1)
    relp = rel.copy()
    for c in relp.columns[1:]:
        relp[c] = [f"{100 * v:+.1f} %" for v in relp[c]]
    acc = pd.DataFrame(
        {
            "paper's conclusion": accounting["claim"],
            "signed E_in (paper)": ["holds" if v else "**fails**" for v in accounting["signed"]],
            "positive work E_in_pos": ["holds" if v else "**fails**" for v in accounting["positive"]],
            "numbers": accounting["evidence"],
        }
    )
    survive = accounting[accounting["signed"] & accounting["positive"]]["claim"].tolist()
    lost = accounting[accounting["signed"] & ~accounting["positive"]]["claim"].tolist()
    epos = t1["E_in_pos_mean"]
    eta = float(pend.set_index("case").loc["hybrid", "eta"])
    sw = sweep.pivot(index="w4", columns="tf", values="eta").sort_index()
    sw.columns = [f"t_f = {c:g} s" for c in sw.columns]
    sw = sw.map(lambda v: f"{100 * v:.1f} %").reset_index()
    n_repro = sum(f.reproduced for v in findings.values() for f in v)
    n_all = sum(len(v) for v in findings.values())
    vector = [f for f in formats if f != "png"]
    lines = [
        "# regendamp report",
        "",
        f"regendamp {__version__} ({BUILD_PROFILE} build), generated {now().isoformat(timespec='seconds')}. "
        f"Reaching: {tg['trials']} trials × {tg['per_trial']} targets, seed {tg['seed']}, "
        f"s_min = {tg['s_min']:.4f} rad, "
        f"{duration:g} s per movement. Every figure and table below is computed from the CSV/Parquet files in this "
        "folder; their JSON manifests record the set-ups, settings keys, seeds, units and versions that made them. "
        "The model is documented in the project's docs/MODEL.md; every column's unit in docs/columns.md."
        + (f" Figures also as {', '.join(vector).upper()}." if vector else ""),
        "",
        *_settings_header(rs, ps, cs),
        "",
        f"**{n_repro} of {n_all} findings of the paper reproduced** (details in each section), on the paper's "
        "accounting of servo work; the section on energy accounting says which survive when only positive servo "
        "work is counted.",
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
