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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import plots
from .._core import ReachSetup
from ..errors import ConfigError, quoted
from ..executors import Dask, Local
from ..experiments import REGISTRY
from ..schema import Column, compact
from ..schema.render import markdown_text
from ..store import Store, log, now
from . import files
from .engine import Point, Study, StudyRun, describe, redraw
from .robustness import point_seconds as robustness_point_seconds

REACH = REGISTRY["reach"]
LABELS = (
    Column("part", "str", "—", "`variants` (every variant × plant × mode) or `tradeoff` (the weight sweep)"),
    Column("variant", "str", "—", "the cost variant (experiments/variants/)"),
    Column("perturbation", "str", "—", "the executed plant's perturbation (`nominal`: the planning model)"),
    Column("mode", "str", "—", "the execution mode", choices=("open", "gains", "mpc")),
    Column("weight", "float", "1/J", "the trade-off's energy weight (NaN in the `variants` part)", 0.0, nullable=True),
)


@dataclass(frozen=True)
class Energy:
    """An energy study, resolved: its base set-up (targets), conditions and every point."""

    spec: files.EnergyFile
    content: dict[str, Any]
    base: ReachSetup
    conditions: tuple[str, ...]
    points: list[Point]


def load(
    source: str | Path | dict[str, Any] = "energy",
    *,
    trials: int | None = None,
    targets: int | None = None,
    seed: int | None = None,
) -> Energy:
    """A study from a file (default: the packaged `experiments/energy.toml`) or a file's
    content, with the flags' overrides; every point built and validated."""
    study = files.read_study(files.EnergyFile, source, "energy study", trials=trials, targets=targets, seed=seed)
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
            # A variant's own fields, laid over the study's base (which holds its targets).
            own = {path: value for path, value, _ in files.variant(name, root).differences()}
            shared = [p for p in own if p.startswith("targets.") or p == "execution.mode"]
            if shared:  # the study's targets and modes are shared by every variant: paired
                raise ConfigError(f"{shared[0]}: a cost variant may not set the study's targets or modes")
            variants[name] = base.replace(own) if own else base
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
    return Energy(spec, study.content, base, study.conditions, points)


def _labels(part: str, variant: str, perturbation: str, mode: str, weight: float) -> dict[str, Any]:
    return {"part": part, "variant": variant, "perturbation": perturbation, "mode": mode, "weight": weight}


def study(e: Energy) -> Study:
    return Study("energy", REACH, e.points, e.conditions, REACH.shared(e.base), LABELS)


@dataclass
class EnergyResult:
    """`table`: one row per point × condition (the labels, Table I's statistics, statuses)."""

    study: Energy
    table: pd.DataFrame
    run: StudyRun | None = None

    def to_frame(self) -> pd.DataFrame:
        return self.table

    def plot(self, path: Any) -> None:
        plots.energy_figure(self.table, path)

    def plot_tradeoff(self, path: Any) -> None:
        plots.tradeoff_figure(self.table[self.table["part"] == "tradeoff"], path)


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
    stems = ["energy", *(["energy_tradeoff"] if e.spec.tradeoff is not None else [])]
    meta = store.holds("energy", s.key, ["energy.parquet"]) if store is not None else None
    if store is not None and meta is not None:
        table = store.read_table("energy", "energy.parquet", spec=spec)
        result = EnergyResult(e, table)
        done = redraw(store, "energy", meta, stems, ["energy.md"], formats)
        if done.redraw is not None:  # a figure or the findings deleted, or another format asked for
            log.info("energy: redrawing its figures and findings from energy.parquet (nothing is recomputed)")
            details = {k: done.detail(k) for k in ("resumed_tasks", "errors", "energies_per")}
            _write(store, e, s, result, meta.get("run"), done.started, details, done.redraw)
        if progress is not None:
            progress(f"energy ({len(s.tasks)} tasks)", len(s.tasks), len(s.tasks))
        return result
    started = now()
    out = s.run(store, executor, progress)
    result = EnergyResult(e, out.rows, out)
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
    """The unit `energy`: the table, the figures in `formats` and the findings."""
    from ..schema import Table

    spec = Table("energy.parquet", "", tuple(s.row_columns()))
    with store.transaction(
        "energy",
        command="energy",
        key=s.key,
        setup={"file": e.content, "effective": e.spec.model_dump(mode="json")},
        seed=e.base["targets.seed"],
        run=ran if isinstance(ran, dict) else {},
        started=started,
    ) as tx:
        tmp = tx.path("energy.parquet", "energy.parquet", len(result.table))
        spec.check(result.table, where="energy.parquet").to_parquet(tmp, index=False)
        tx.manifest.setdefault("units", {})["energy.parquet"] = {c.name: c.unit for c in spec.columns}
        tx.figure("energy", formats, result.plot)
        if e.spec.tradeoff is not None:
            tx.figure("energy_tradeoff", formats, result.plot_tradeoff)
        tx.text("# Energy-aware reaching\n\n" + "\n".join(findings_text(result.table)) + "\n", "energy.md")
        tx.forget = s.cache_names(store)  # the tasks' entries go with the commit
        tx.details = details


# ---------------------------------------------------------------------- findings


def _pick(t: pd.DataFrame, **where: Any) -> pd.DataFrame:
    m = np.ones(len(t), dtype=bool)
    for k, v in where.items():
        m &= (t[k] == v).to_numpy()
    return t[m].set_index("condition")


def findings_text(table: pd.DataFrame) -> list[str]:
    """The study's answers, from the numbers (energy.md and the report's section)."""
    t = table[table["part"] == "variants"]
    lines: list[str] = []
    failed = table[table["error"].notna()]
    if len(failed):
        lines += [f"**{len(failed)} of {len(table)} rows failed**; e.g. {markdown_text(failed['error'].iloc[0])}", ""]
    variants = list(dict.fromkeys(t["variant"]))
    nominal = {v: _pick(t, variant=v, perturbation="nominal", mode="open") for v in variants}
    if "paper" not in nominal or nominal["paper"].empty:
        return [*lines, "The study has no `paper` variant on the nominal plant: nothing to compare with."]
    paper = nominal["paper"]
    lines += [
        "Net energy `E_in_pos − E_rege` per trial (J) on the nominal plant, open loop:",
        "",
        "| condition | " + " | ".join(markdown_text(v) for v in variants) + " |",
        "|---|" + "---|" * len(variants),
    ]
    for c in paper.index:
        cells = [compact(float(nominal[v].loc[c, "E_net_mean"])) if c in nominal[v].index else "—" for v in variants]
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    lines.append("")
    for v in variants:
        if v == "paper" or nominal[v].empty:
            continue
        n = nominal[v]
        best = n["E_net_mean"].idxmin()
        gain = {c: n.loc[c, "E_net_mean"] / paper.loc[c, "E_net_mean"] - 1 for c in n.index if c in paper.index}
        varied = [c for c in ("VSFD", "VSVD") if c in n.index]
        harvest = ""
        if "VSVD" in n.index and "VSFD" in n.index:
            more = n.loc["VSVD", "E_rege_mean"] > n.loc["VSFD", "E_rege_mean"]
            harvest = (
                f" Variable damping then harvests {'more' if more else 'less'} than fixed damping "
                f"(VSVD {compact(float(n.loc['VSVD', 'E_rege_mean']))} J against VSFD "
                f"{compact(float(n.loc['VSFD', 'E_rege_mean']))} J)."
            )
        cost = ", ".join(
            f"{c} arrival {compact(float(paper.loc[c, 'arrival_time_mean']))} → "
            f"{compact(float(n.loc[c, 'arrival_time_mean']))} s "
            f"({100 * float(n.loc[c, 'arrived_share']):.0f} % arrived), final error "
            f"{compact(1e3 * float(paper.loc[c, 'final_error_mean']))} → "
            f"{compact(1e3 * float(n.loc[c, 'final_error_mean']))} mrad"
            for c in varied
        )
        lines.append(
            f"- **{markdown_text(v)}**: {best} needs the least net energy "
            f"({compact(float(n.loc[best, 'E_net_mean']))} J per trial); "
            "against the paper's proxies the net energy changes by "
            + ", ".join(f"{c} {100 * g:+.0f} %" for c, g in gain.items())
            + f".{harvest} What it costs in motion: {cost}.{_unconverged(t, v)}"
        )
    lines += ["", *_survival(t, variants)]
    trade = table[table["part"] == "tradeoff"]
    if len(trade):
        lines += ["", *_tradeoff_lines(trade)]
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


def _survival(t: pd.DataFrame, variants: list[str]) -> list[str]:
    """Whether each variant's net-energy gain over the paper survives model error, open
    loop and with MPC (the paper's warning, measured)."""
    present = list(dict.fromkeys(t["condition"]))
    cond = "VSVD" if "VSVD" in present or not present else present[-1]  # (a study without VSVD: its own)
    out = [f"Net-energy change against the paper's proxies under each plant ({cond}; open loop / MPC):", ""]
    perts = list(dict.fromkeys(t["perturbation"]))
    modes = list(dict.fromkeys(t["mode"]))
    others = [v for v in variants if v != "paper"]
    out += ["| plant | " + " | ".join(f"{markdown_text(v)} ({m})" for v in others for m in modes) + " |"]
    out += ["|---|" + "---|" * (len(others) * len(modes))]
    for p in perts:
        cells = []
        for v in others:
            for m in modes:
                a, b = _pick(t, variant="paper", perturbation=p, mode=m), _pick(t, variant=v, perturbation=p, mode=m)
                if cond in a.index and cond in b.index:
                    g = b.loc[cond, "E_net_mean"] / a.loc[cond, "E_net_mean"] - 1
                    cells.append("—" if not np.isfinite(g) else f"{100 * g:+.0f} %")
                else:
                    cells.append("—")
        out.append(f"| {markdown_text(p)} | " + " | ".join(cells) + " |")
    return out


def _tradeoff_lines(trade: pd.DataFrame) -> list[str]:
    v = trade["variant"].iloc[0]
    out = [
        f"The trade-off ({markdown_text(v)}, nominal plant, open loop), net energy per trial and arrival time "
        "as the weight grows:",
        "",
    ]
    for c, g in trade.groupby("condition", sort=False):
        g = g.sort_values("weight")
        pts = "; ".join(
            f"w = {compact(float(r['weight']))}: {compact(float(r['E_net_mean']))} J, "
            f"arrival {compact(float(r['arrival_time_mean']))} s"
            for _, r in g.iterrows()
        )
        out.append(f"- {c}: {pts}.")
    return out
