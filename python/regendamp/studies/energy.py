"""Energy-aware reaching (paper §V-B, docs/MODEL.md §7.5): plans on the model's own powers
instead of the paper's proxies, under model error and closed loop, and the trade-off
between energy and settling as the energy weight grows.

A study (`experiments/energy.toml`) names the conditions, the cost variants (partial
reach set-ups, `experiments/variants/`), the execution modes, the perturbations of the
executed plant and the trade-off sweep. Every (variant, perturbation, mode) and every
trade-off weight is one point of the study engine, all on the same targets. Writes one
unit, `energy`: the table, the figures and the findings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import comparisons as cmp
from .. import plots, schema
from .._core import ReachSetup
from ..errors import ConfigError, quoted
from ..executors import Dask, Local
from ..experiments import REGISTRY
from ..schema import compact
from ..schema.render import markdown_text
from ..store import Store, log, now
from . import arms, files
from .engine import Point, Study, StudyRun, describe, design_title, failures, redraw, setup_record
from .robustness import point_seconds as robustness_point_seconds

REACH = REGISTRY["reach"]
#: The label columns, as the schema defines them (energy.parquet, docs/columns.md).
LABELS = tuple(schema.table("energy.parquet").column(n) for n in ("part", "variant", "perturbation", "mode", "weight"))


@dataclass(frozen=True)
class Energy:
    """An energy study, resolved: its base set-up (targets), conditions and every point."""

    spec: files.EnergyFile
    content: dict[str, Any]
    base: ReachSetup
    conditions: tuple[str, ...]
    points: list[Point]
    #: Each variant's arm: its cost fields that differ from the paper's (the packaged set-up).
    arms: dict[str, dict[str, Any]]
    #: The base's own cost fields that differ from the paper's: replaced in every arm.
    base_cost: dict[str, Any]
    #: Where the base came from and what it is (`files.provenance`), for the manifest.
    provenance: dict[str, Any] = field(default_factory=dict)

    def arms_record(self) -> dict[str, Any]:
        """What the arms are, resolved, for the manifest: each variant's cost against the
        paper's, each perturbation's fields, the modes, and the base's cost that no arm uses."""
        return {
            "variants": self.arms,
            "perturbations": self.spec.perturbations,
            "modes": list(self.spec.modes),
            "base_cost_replaced": self.base_cost,
        }


def load(
    source: str | Path | dict[str, Any] = "energy",
    *,
    trials: int | None = None,
    targets: int | None = None,
    seed: int | None = None,
    base: Any = None,
) -> Energy:
    """A study from a file (default: the packaged `experiments/energy.toml`) or a file's
    content, with the flags' overrides (`base`: a name or a `ReachSetup` instead of the
    file's); every point built and validated."""
    study = files.read_study(
        files.EnergyFile, source, "energy study", trials=trials, targets=targets, seed=seed, base=base
    )
    spec, root, origin, base = study.spec, study.root, study.origin, study.base
    trade = len(spec.tradeoff.values) if spec.tradeoff is not None else 0
    files.check_size(
        origin,
        f"{len(spec.variants)} variants × {len(spec.perturbations):,} perturbations × {len(spec.modes)} modes"
        f" + {trade:,} trade-off values",
        len(spec.variants) * len(spec.perturbations) * len(spec.modes) + trade,
        len(study.conditions),
        lambda: robustness_point_seconds(base, spec.modes),
        "study fewer perturbations or trade-off values",
    )
    variants = {}
    for name in spec.variants:
        try:
            # The arm of a variant is the base with the variant's whole cost (arms.py): a
            # `paper` arm plans with the paper's cost whatever the base's is.
            vsetup = files.variant(name, root)
            arms.check_variant(name, {path: value for path, value, _ in vsetup.differences()})
            variants[name] = arms.variant_arm(base, vsetup)
        except ConfigError as exc:
            raise ConfigError(f"{origin}: variant {quoted(name)}: {exc}") from None
    names = list(variants)
    for i, a in enumerate(names):
        for b in names[:i]:
            if variants[a].settings_key("") == variants[b].settings_key(""):
                raise ConfigError(f"{origin}: variants {quoted(b)} and {quoted(a)} are the same cost variant")
    points: list[Point] = []

    def add(setup: ReachSetup, changes: dict[str, Any], labels: dict[str, Any]) -> None:
        try:
            points.append(Point(len(points), labels, setup.replace(changes) if changes else setup))
        except ConfigError as exc:
            shown_labels = {k: v for k, v in labels.items() if not (isinstance(v, float) and math.isnan(v))}
            raise ConfigError(f"{origin}: point {len(points)} ({describe(shown_labels)}): {exc}") from None

    for vname, vsetup in variants.items():
        for pname, fields in spec.perturbations.items():
            for mode in spec.modes:
                add(vsetup, {**fields, "execution.mode": mode}, _labels("variants", vname, pname, mode, math.nan))
    if spec.tradeoff is not None:
        t = spec.tradeoff
        if t.variant not in variants:
            raise ConfigError(f"{origin}: tradeoff.variant {quoted(t.variant)} is not one of the variants")
        for w in t.values:
            add(
                variants[t.variant],
                {f: float(w) for f in t.fields},
                _labels("tradeoff", t.variant, "nominal", "open", float(w)),
            )
    paper = ReachSetup.default()
    resolved = {name: arms.cost_differences(v, paper) for name, v in variants.items()}
    return Energy(
        spec,
        study.content,
        base,
        study.conditions,
        points,
        resolved,
        arms.cost_differences(base, paper),
        study.provenance,
    )


def _labels(part: str, variant: str, perturbation: str, mode: str, weight: float) -> dict[str, Any]:
    return {"part": part, "variant": variant, "perturbation": perturbation, "mode": mode, "weight": weight}


def study(e: Energy) -> Study:
    return Study(
        "energy", REACH, e.points, e.conditions, REACH.shared(e.base), LABELS, e.provenance.get("settings_key", "")
    )


@dataclass
class EnergyResult:
    """`table`: one row per point × condition (the labels, Table I's statistics, statuses);
    `trials`: one row per trial of each (energy_trials.parquet), what comparisons pair."""

    study: Energy
    table: pd.DataFrame
    trials: pd.DataFrame
    run: StudyRun | None = None

    def to_frame(self) -> pd.DataFrame:
        return self.table

    def failures(self) -> pd.Series:
        """Why each row of `table` is no result (None where it is one)."""
        return failures(self.table, REACH.metrics)

    def comparisons(self) -> pd.DataFrame:
        """Every paired comparison behind the findings (energy_comparisons.csv)."""
        return cmp.frame(comparisons(self.table, self.trials, self.failures()))

    def findings(self) -> list[str]:
        return findings_text(self.table, self.trials, self.failures(), self.study)

    def plot(self, path: Any) -> None:
        """energy.png: VSVD's cost variants on every plant and mode, and each variant's net
        energy against the paper's proxies (the comparison the study is about)."""
        plots.energy_figure(
            self.table,
            path,
            title=design_title("Energy-cost study", self.study.base, self.study.provenance),
            comparisons=self.comparisons(),
        )

    def plot_tradeoff(self, path: Any) -> None:
        title = design_title("Energy-cost study, the energy weight's trade-off", self.study.base, self.study.provenance)
        plots.tradeoff_figure(self.table[self.table["part"] == "tradeoff"], path, title)


def run(
    e: Energy,
    store: Store | None,
    executor: Local | Dask,
    *,
    progress: Any = None,
    formats: tuple[str, ...] = ("png",),
) -> EnergyResult:
    """Run the study (resuming from the store's cache) and, with a store, write its unit;
    a finished study of the same key is read back, not rerun."""
    from ..schema import Table

    s = study(e)
    spec = Table("energy.parquet", "", tuple(s.row_columns()))
    trials_spec = s.trials_spec()
    assert trials_spec is not None  # reach has trials
    stems = ["energy", *(["energy_tradeoff"] if e.spec.tradeoff is not None else [])]
    meta = store.holds("energy", s.key, ["energy.parquet", "energy_trials.parquet"]) if store is not None else None
    if store is not None and meta is not None:
        table = store.read_table("energy", "energy.parquet", spec=spec)
        trials = store.read_table("energy", "energy_trials.parquet", spec=trials_spec)
        result = EnergyResult(e, table, trials)
        done = redraw(store, "energy", meta, stems, ["energy.md", "energy_comparisons.csv"], formats)
        if done.redraw is not None:  # a figure or the findings deleted, or another format asked for
            log.info("energy: redrawing its figures and findings from its tables (nothing is recomputed)")
            details = {k: done.detail(k) for k in ("resumed_tasks", "errors", "energies_per")}
            _write(store, e, s, result, meta.get("run"), done.started, details, done.redraw)
        if progress is not None:
            progress(f"energy ({len(s.tasks)} tasks)", len(s.tasks), len(s.tasks))
        return result
    started = now()
    out = s.run(store, executor, progress)
    assert out.trials is not None
    result = EnergyResult(e, out.rows, out.trials, out)
    if store is not None:
        details = {"resumed_tasks": out.resumed, "errors": out.failed, "energies_per": "trial"}
        _write(store, e, s, result, out.ran, started, details, formats)
    return result


def _write(
    store: Store,
    e: Energy,
    s: Study,
    result: EnergyResult,
    ran: Any,
    started: Any,
    details: dict[str, Any],
    formats: tuple[str, ...],
) -> None:
    """The unit `energy`: the table, the per-trial table, the paired comparisons, the
    figures in `formats` and the findings."""
    from ..schema import Table

    spec = Table("energy.parquet", "", tuple(s.row_columns()))
    trials_spec = s.trials_spec()
    assert trials_spec is not None  # reach has trials
    with store.transaction(
        "energy",
        command="energy",
        key=s.key,
        setup=setup_record(e),
        seed=e.base["targets.seed"],
        run=ran if isinstance(ran, dict) else {},
        started=started,
    ) as tx:
        tmp = tx.path("energy.parquet", "energy.parquet", len(result.table))
        spec.check(result.table, where="energy.parquet").to_parquet(tmp, index=False)
        tx.manifest.setdefault("units", {})["energy.parquet"] = {c.name: c.unit for c in spec.columns}
        tmp = tx.path("energy_trials.parquet", "energy_trials.parquet", len(result.trials))
        trials_spec.check(result.trials, where="energy_trials.parquet").to_parquet(tmp, index=False)
        tx.manifest["units"]["energy_trials.parquet"] = {c.name: c.unit for c in trials_spec.columns}
        tx.table(result.comparisons(), "energy_comparisons.csv")
        tx.figure("energy", formats, result.plot)
        if e.spec.tradeoff is not None:
            tx.figure("energy_tradeoff", formats, result.plot_tradeoff)
        tx.text("# Energy-aware reaching\n\n" + "\n".join(result.findings()) + "\n", "energy.md")
        tx.forget = s.cache_names(store)  # the tasks' entries go with the commit
        tx.details = {**details, "arms": e.arms_record()}


# ---------------------------------------------------------------------- findings


def _pick(t: pd.DataFrame, **where: Any) -> pd.DataFrame:
    m = np.ones(len(t), dtype=bool)
    for k, v in where.items():
        m &= (t[k] == v).to_numpy()
    return t[m].set_index("condition")


def _trials_of(trials: pd.DataFrame, point: int, condition: str) -> pd.DataFrame:
    return trials[(trials["point"] == point) & (trials["condition"] == condition)]


#: What each variant is compared with the paper on: (metric, unit, claim).
COMPARED: tuple[tuple[str, str, cmp.Claim], ...] = (
    ("E_net", "J", "lower"),
    ("F_s_sq", "N²·s", "lower"),
    ("tau_s_sq", "N²·m²·s", "lower"),
    ("arrival_time", "s", "lower"),
    ("E_rege", "J", "higher"),
)


def comparisons(
    table: pd.DataFrame, trials: pd.DataFrame, failed: pd.Series | None = None
) -> list[tuple[str, cmp.Comparison]]:
    """Each variant against the paper's cost, per plant, mode and condition, paired per trial
    (the same targets): only where both rows are results."""
    ok = table if failed is None else table[failed.isna()]
    t = ok[ok["part"] == "variants"]
    out = []
    papers = t[t["variant"] == "paper"]
    for _, r in t[t["variant"] != "paper"].iterrows():
        ref = papers[
            (papers["perturbation"] == r["perturbation"])
            & (papers["mode"] == r["mode"])
            & (papers["condition"] == r["condition"])
        ]
        if ref.empty:
            continue
        mine = _trials_of(trials, int(r["point"]), r["condition"])
        theirs = _trials_of(trials, int(ref["point"].iloc[0]), r["condition"])
        ctx = f"{r['perturbation']}/{r['mode']}"
        for metric, unit, claim in COMPARED:
            c = cmp.between(
                mine,
                theirs,
                metric,
                a_name=f"{r['variant']} {r['condition']}",
                b_name=f"paper {r['condition']}",
                claim=claim,
                unit=unit,
            )
            out.append((ctx, c))
    return out + tradeoff_comparisons(ok, trials)


#: The trade-off's question: does the energy weight let a condition beat the reference on
#: both counts? (metric, unit, claim), and the condition it is paired against.
TRADEOFF_COMPARED: tuple[tuple[str, str, cmp.Claim], ...] = (("E_net", "J", "lower"), ("arrival_time", "s", "lower"))
TRADEOFF_REFERENCE = "FSFD"


def tradeoff_comparisons(ok: pd.DataFrame, trials: pd.DataFrame) -> list[tuple[str, cmp.Comparison]]:
    """At each weight of the trade-off, every condition against FSFD at the same weight,
    paired per trial (the same targets; context `tradeoff/w<weight>`): only rows that are
    results."""
    t = ok[ok["part"] == "tradeoff"]
    out = []
    for w, g in t.groupby("weight", sort=True):
        ref = g[g["condition"] == TRADEOFF_REFERENCE]
        if ref.empty:
            continue
        theirs = _trials_of(trials, int(ref["point"].iloc[0]), TRADEOFF_REFERENCE)
        for _, r in g[g["condition"] != TRADEOFF_REFERENCE].iterrows():
            mine = _trials_of(trials, int(r["point"]), r["condition"])
            for metric, unit, claim in TRADEOFF_COMPARED:
                c = cmp.between(
                    mine,
                    theirs,
                    metric,
                    a_name=f"{r['variant']} {r['condition']}",
                    b_name=f"{r['variant']} {TRADEOFF_REFERENCE}",
                    claim=claim,
                    unit=unit,
                )
                out.append((f"tradeoff/w{compact(float(w))}", c))
    return out


def _index(found: list[tuple[str, cmp.Comparison]]) -> dict[tuple[str, str, str], cmp.Comparison]:
    """(context, metric, a) → comparison."""
    return {(ctx, c.metric, c.a): c for ctx, c in found}


def _cost_words(cost: dict[str, Any]) -> str:
    if not cost:
        return "the paper's cost"
    return ", ".join(f"{k} = {compact(v) if isinstance(v, float) else v}" for k, v in cost.items())


def findings_text(
    table: pd.DataFrame, trials: pd.DataFrame, failed: pd.Series | None = None, study: Energy | None = None
) -> list[str]:
    """The study's answers, from the numbers (energy.md and the report's section): every
    variant against the paper's cost, paired per trial with its interval and verdict; rows
    that are no result are left out and counted."""
    lines: list[str] = []
    if failed is None:
        failed = pd.Series([None] * len(table), index=table.index, dtype=object)
    bad = table[failed.notna()]
    if len(bad):
        r = bad.iloc[0]
        lines += [
            f"**{len(bad)} of {len(table)} rows are no result** and are left out of every comparison below "
            f"(a failed task, a plan that gave up, or a non-finite number); e.g. {markdown_text(str(r['variant']))}/"
            f"{markdown_text(str(r['perturbation']))}/{r['mode']}/{r['condition']}: "
            f"{markdown_text(str(r['error'] if isinstance(r['error'], str) else failed[bad.index[0]]))}",
            "",
        ]
    ok = table[failed.isna()]
    t = ok[ok["part"] == "variants"]
    variants = list(dict.fromkeys(table[table["part"] == "variants"]["variant"]))
    nominal = {v: _pick(t, variant=v, perturbation="nominal", mode="open") for v in variants}
    if "paper" not in nominal or nominal["paper"].empty:
        return [*lines, "The study has no `paper` variant on the nominal plant with results: nothing to compare with."]
    if study is not None:
        lines += [
            "Each arm plans with its variant's whole cost on the study's base (the cost against the paper's):",
            "",
        ]
        lines += [f"- **{markdown_text(v)}**: {markdown_text(_cost_words(c))}" for v, c in study.arms.items()]
        if study.base_cost:
            lines += [
                f"- The base's own cost ({markdown_text(_cost_words(study.base_cost))}) is not used: every arm "
                "brings its whole cost."
            ]
        lines.append("")
    found = comparisons(table, trials, failed)
    idx = _index(found)
    lines += [
        "Net energy `E_in_pos − E_rege` per trial (J) on the nominal plant, open loop (means; "
        "`no result` where the row is none):",
        "",
        "| condition | " + " | ".join(markdown_text(v) for v in variants) + " |",
        "|---|" + "---|" * len(variants),
    ]
    for c in schema.CONDITIONS:
        cells = []
        for v in variants:
            n = nominal.get(v)
            cells.append(compact(float(n.loc[c, "E_net_mean"])) if n is not None and c in n.index else "no result")
        if any(x != "no result" for x in cells) or c in set(table["condition"]):
            lines.append(f"| {c} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Each variant against the paper's cost, paired per trial (the same targets; difference of the means "
        "with its 95 % interval and verdict, regendamp.comparisons):",
        "",
    ]
    for v in variants:
        if v == "paper" or nominal[v].empty:
            continue
        n = nominal[v]
        ctx = "nominal/open"

        def get(metric: str, cond: str, v: str = v, ctx: str = ctx) -> cmp.Comparison:
            return idx[(ctx, metric, f"{v} {cond}")]  # (every metric of a compared condition is there)

        conds = [c for c in n.index if (ctx, "E_net", f"{v} {c}") in idx]
        if not conds:
            continue
        net = "; ".join(f"{c} {get('E_net', c).difference_text('J')}: {get('E_net', c).verdict}" for c in conds)
        held = [c for c in ("VSFD", "VSVD") if c in conds]
        force = "; ".join(
            f"{c} ∫F_s² dt {get('F_s_sq', c).difference_text('N²·s')}: {get('F_s_sq', c).verdict}, "
            f"∫τ_s² dt {get('tau_s_sq', c).difference_text('N²·m²·s')}: {get('tau_s_sq', c).verdict}"
            for c in held
        )
        more_force = [c for c in held if get("F_s_sq", c).verdict == "fails"]
        less_force = [c for c in held if get("F_s_sq", c).verdict == "holds"]
        if more_force:
            losses = (
                f"the plans hold more spring force ({', '.join(more_force)}), so copper and gear losses, which grow "
                "with the servos' torque, would shrink the saving"
            )
        elif less_force:
            losses = (
                f"the plans hold less spring force ({', '.join(less_force)}), so copper and gear losses would "
                "enlarge the saving"
            )
        else:
            losses = "the held spring force ties, so the losses would move the saving little"
        motion = "; ".join(
            f"{c} {get('arrival_time', c).difference_text('ms', 1e3, percent=False)}: {get('arrival_time', c).verdict}"
            for c in held
        )
        # The held force and the arrival are the variable-stiffness conditions' question (the
        # fixed-stiffness servos hold what the fixed pretension sets).
        held_words = (
            f"E_in_pos is the servos' mechanical positive work, a lower bound of their consumption; {losses} "
            f"({force}). Arrival time: {motion}."
            if held
            else "E_in_pos is the servos' mechanical positive work, a lower bound of their consumption."
        )
        lines.append(
            f"- **{markdown_text(v)}** against the paper's cost: net energy {net}. {held_words}{_unconverged(t, v)}"
        )
    lines += ["", *_survival(t, variants, idx)]
    trade = table[table["part"] == "tradeoff"]
    if len(trade):
        lines += ["", *_tradeoff_lines(trade, failed[trade.index]), *_tradeoff_verdicts(found)]
    return lines


STATUSES_NOT_CONVERGED = (
    "status_iteration_limit",
    "status_line_search_failed",
    "status_non_finite",
    "status_regularization_limit",
    "status_stopped",
)


def _unconverged(t: pd.DataFrame, variant: str) -> str:
    """A sentence on the plans of `variant` (open loop, every plant) that did not converge."""
    g = t[(t["variant"] == variant) & (t["mode"] == "open")]
    cols = [c for c in STATUSES_NOT_CONVERGED if c in g]
    total = int(g[[c for c in g if c.startswith("status_")]].to_numpy().sum()) if cols else 0
    bad = {c.removeprefix("status_"): int(g[c].sum()) for c in cols if g[c].sum() > 0}
    if not bad:
        return ""
    parts = ", ".join(f"{n} {k.replace('_', ' ')}" for k, n in bad.items())
    why = (
        " A failed line search on the exact stage of max(P_in, 0) means no step descends at the kink"
        " (docs/MODEL.md §7.5); on the benchmark problems such plans lie within 5e-8 of IPOPT's local"
        " optimum, and no IPOPT start ends more than 1e-6 below them."
        if "line_search_failed" in bad
        else ""
    )
    return f" Of its {total} open-loop plans {sum(bad.values())} did not converge ({parts}).{why}"


def _survival(t: pd.DataFrame, variants: list[str], idx: dict[tuple[str, str, str], cmp.Comparison]) -> list[str]:
    """Whether each variant's net-energy change against the paper survives model error, open
    loop and with MPC (the paper's warning, measured), paired per trial."""
    present = list(dict.fromkeys(t["condition"]))
    cond = "VSVD" if "VSVD" in present or not present else present[-1]  # (a study without VSVD: its own)
    out = [
        f"Net-energy change against the paper's cost under each plant ({cond}, paired per trial: relative "
        "difference with its 95 % interval and verdict):",
        "",
    ]
    perts = list(dict.fromkeys(t["perturbation"]))
    modes = list(dict.fromkeys(t["mode"]))
    others = [v for v in variants if v != "paper"]
    out += ["| plant | " + " | ".join(f"{markdown_text(v)} ({m})" for v in others for m in modes) + " |"]
    out += ["|---|" + "---|" * (len(others) * len(modes))]
    for p in perts:
        cells = []
        for v in others:
            for m in modes:
                c = idx.get((f"{p}/{m}", "E_net", f"{v} {cond}"))
                if c is None or not np.isfinite(c.relative):
                    cells.append("—")
                else:
                    lo, hi = c.relative_interval
                    cells.append(f"{100 * c.relative:+.1f} % [{100 * lo:+.1f}, {100 * hi:+.1f}] {c.verdict}")
        out.append(f"| {markdown_text(p)} | " + " | ".join(cells) + " |")
    return out


def _tradeoff_lines(trade: pd.DataFrame, failed: pd.Series) -> list[str]:
    v = trade["variant"].iloc[0]
    out = [
        f"The trade-off ({markdown_text(v)}, nominal plant, open loop), net energy per trial and arrival time "
        "as the weight grows (means; a value whose row is no result is marked so):",
        "",
    ]
    for c, g in trade.groupby("condition", sort=False):
        g = g.sort_values("weight")
        pts = "; ".join(
            f"w = {compact(float(r['weight']))}: "
            + (
                f"no result ({markdown_text(str(failed[i]))})"
                if failed[i] is not None
                else f"{compact(float(r['E_net_mean']))} J, arrival {compact(float(r['arrival_time_mean']))} s"
            )
            for i, r in g.iterrows()
        )
        out.append(f"- {c}: {pts}.")
    return out


def _tradeoff_verdicts(found: list[tuple[str, cmp.Comparison]]) -> list[str]:
    """Per weight, each condition against FSFD at that weight (paired): net energy and
    arrival, and whether it beats FSFD on both counts."""
    by: dict[tuple[str, str], dict[str, cmp.Comparison]] = {}
    for ctx, c in found:
        if ctx.startswith("tradeoff/"):
            by.setdefault((ctx.removeprefix("tradeoff/"), c.a), {})[c.metric] = c
    if not by:
        return []
    out = ["", f"Against {TRADEOFF_REFERENCE} at the same weight, paired per trial (95 % interval and verdict):", ""]
    for (w, a), cs in by.items():
        e, t = cs.get("E_net"), cs.get("arrival_time")
        if e is None or t is None:
            continue
        both = " — better on both counts" if e.verdict == "holds" and t.verdict == "holds" else ""
        out.append(
            f"- {w.replace('w', 'w = ', 1)}, {markdown_text(a)}: net energy {e.difference_text('J')}: {e.verdict}; "
            f"arrival {t.difference_text('ms', 1e3, percent=False)}: {t.verdict}{both}."
        )
    return out
