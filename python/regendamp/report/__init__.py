"""`regendamp report`: ensure every experiment's results in the folder (the store reruns
what is missing, damaged or made with other settings), then analyse them (findings as
data, `findings`) and write the text (`render`) with its tables and figures, as one unit
of the store (`report`) computed from the experiments' units."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from .. import analysis, plots
from .. import comparisons as cmp
from .._core import CircuitSetup, PendulumSetup, ReachSetup
from ..errors import ConfigError
from ..experiments import circuit, pendulum, reach
from ..experiments.base import Progress, check_jobs
from ..store import Store, now
from ..studies import files
from . import findings as fnd
from .text import ReportData, _differences, energy_section, render, robustness_section

#: The report file's sections, and the set-up class each holds.
SECTIONS: dict[str, Any] = {"reach": ReachSetup, "pendulum": PendulumSetup, "circuit_test": CircuitSetup}


def load_config(path: Path | str) -> tuple[ReachSetup, PendulumSetup, CircuitSetup]:
    """The three set-ups of a report file. Each of `[reach]`, `[pendulum]` and
    `[circuit_test]` is either a table that overrides the packaged set-up key by key (as
    an experiment file would), or a name as a study's `base` takes it: `packaged`, a
    packaged cost variant (reach only) or an experiment file (relative to the report
    file); a missing section keeps the packaged set-up."""
    spec, _, root = files.read(files.ReportFile, path, "report file")
    origin = f"report file {path}"
    setups = []
    for name, cls in SECTIONS.items():
        value = getattr(spec, name)
        if isinstance(value, str):
            setups.append(files.base_setup(cls, value, root or Path(), origin, field=name))
            continue
        try:
            setups.append(cls.from_dict(value))
        except ConfigError as exc:
            raise ConfigError(f"{origin}: [{name}] {exc}") from None
    rs, ps, cs = setups
    return rs, ps, cs


def build(
    out: Path | str,
    reach_setup: ReachSetup | None = None,
    pendulum_setup: PendulumSetup | None = None,
    circuit_setup: CircuitSetup | None = None,
    *,
    jobs: int = 0,
    force: bool = False,
    progress: Progress | None = None,
    formats: tuple[str, ...] = ("png",),
    robustness: Any = None,
    energy: Any = None,
    executor: Any = None,
) -> Path:
    """Run into `out` whatever is missing, damaged or made with other settings, then
    write `report.md` with its tables and figures. Set-ups default to the packaged ones;
    `formats` are the figures' file formats (png, pdf, svg); with a `robustness` study
    (`regendamp.studies.robustness.load()`) it is run or reused and gets its section, and
    so does an `energy` study (`regendamp.studies.energy.load()`)."""
    check_jobs(jobs)
    store = Store(out)
    with store.writing():
        return _build(
            store,
            reach_setup,
            pendulum_setup,
            circuit_setup,
            jobs,
            force,
            progress,
            formats,
            robustness,
            energy,
            executor,
        )


def _build(
    store: Store,
    rs: ReachSetup | None,
    ps: PendulumSetup | None,
    cs: CircuitSetup | None,
    jobs: int,
    force: bool,
    progress: Progress | None,
    formats: tuple[str, ...],
    study: Any,
    energy_study: Any,
    executor: Any,
) -> Path:
    started = now()
    rs = rs or ReachSetup.default()
    ps = ps or PendulumSetup.default()
    cs = cs or CircuitSetup.default()
    ct = circuit.ensure(store, cs, command="report", progress=progress, formats=formats, rerun=force)
    pend = pendulum.ensure(
        store, ps, sweep=True, command="report", jobs=jobs, progress=progress, formats=formats, rerun=force
    )
    targets = reach.draw_targets(rs)
    results = reach.ensure(
        store, rs, reach.CONDITIONS, targets, command="report", jobs=jobs, progress=progress, force=True, rerun=force
    )
    robust = None
    if study is not None:
        from ..executors import Local
        from ..studies import robustness as rb

        if force:
            store.remove("robustness")
        robust = rb.run(study, store, executor or Local(jobs), progress=progress, formats=formats)
    energy = None
    if energy_study is not None:
        from ..executors import Local
        from ..studies import energy as en

        if force:
            store.remove("energy")
        energy = en.run(energy_study, store, executor or Local(jobs), progress=progress, formats=formats)
    t1 = analysis.table1({c: r.trials for c, r in results.items()}, {c: r.movements for c, r in results.items()})
    signed_axes = analysis.motion_axes(t1, analysis.SIGNED_AXES)
    positive_axes = analysis.motion_axes(t1, analysis.POSITIVE_AXES)
    signed = analysis.scores(t1, signed_axes)
    positive = analysis.scores(t1, positive_axes)
    rel = analysis.relative_gain(t1, signed_axes)
    rel_pos = analysis.relative_gain(t1, positive_axes)
    trials = {c: r.trials for c, r in results.items()}
    found = {
        "circuit": circuit.findings(ct.table, cs),
        "pendulum": pendulum.findings(pend.table),
        "reach": fnd.reach_findings(t1, signed, rel, trials),
    }
    accounting = fnd.accounting_table(t1, signed, positive, rel, rel_pos, trials)
    compared = [(ctx, c) for f in found["reach"] for c in f.comparisons for ctx in ["Table I: " + f.claim]]
    compared += accounting.attrs["comparisons"]
    trial0 = {c: _trial0(store, c, results[c]) for c in reach.CONDITIONS}
    inputs = {
        u: m["key"]
        for u, m in store.manifests().items()
        if u in ("circuit_test", "pendulum", "targets", *(reach.unit(c) for c in reach.CONDITIONS))
    }
    for unit, result in (("robustness", robust), ("energy", energy)):
        meta = store.manifest(unit) if result is not None else None
        if meta is not None:
            inputs[unit] = meta["key"]
    key = rs.settings_key("report|" + "|".join(f"{u}={k}" for u, k in sorted(inputs.items())) + f"|{formats}")
    with store.transaction(
        "report",
        command="report",
        key=key,
        inputs=inputs,
        setup={"reach": rs.to_dict(), "pendulum": ps.to_dict(), "circuit_test": cs.to_dict()},
        seed=rs["targets.seed"],
        run={"jobs": jobs},
        started=started,
    ) as tx:
        tx.table(analysis.table1_file(t1), "table1.csv", context={"duration": _duration(rs)})
        tx.table(analysis.scores_file(t1), "scores.csv")
        tx.table(cmp.frame(compared), "comparisons.csv")
        labels = analysis.LABELS
        tx.figure(
            "radar",
            formats,
            lambda p: plots.radar_figure(signed.rename(columns=labels), p, title="paper's accounting (signed E_in)"),
        )
        tx.figure(
            "radar_positive",
            formats,
            lambda p: plots.radar_figure(
                positive.rename(columns=labels), p, title="positive servo work and net energy"
            ),
        )
        tx.figure("multireach", formats, lambda p: _multireach(trial0, targets, _duration(rs), p))
        strat_target = float(targets[(targets["trial"] == 0) & (targets["movement"] == 0)]["target"].iloc[0])
        tx.figure(
            "strategies",
            formats,
            lambda p: plots.strategies_figure({c: t[t["movement"] == 0] for c, t in trial0.items()}, strat_target, p),
        )
        data = ReportData(
            rs,
            ps,
            cs,
            ct.table,
            pend.table,
            pend.sweep,
            t1,
            signed,
            positive,
            rel,
            found,
            accounting,
            strat_target,
            formats,  # type: ignore[arg-type]
        )
        text = render(data)
        if robust is not None:
            text += robustness_section(robust, rs)
        if energy is not None:
            text += energy_section(energy, rs)
        tx.text(text, "report.md")
        tx.details = {
            "differences_from_defaults": _differences(rs, ps, cs),
            "findings": {
                k: [{"claim": f.claim, "reproduced": f.reproduced, "verdict": f.verdict} for f in v]
                for k, v in found.items()
            },
            "accounting": accounting.to_dict(orient="records"),
        }
    return store.path("report.md")


def _duration(rs: ReachSetup) -> float:
    return rs["task.steps"] * rs["task.dt"]


def _trial0(store: Store, cond: str, r: reach.ConditionResult) -> pd.DataFrame:
    """The first trial's trajectories of a condition (read from its verified file)."""
    first = int(r.movements["trial"].min())
    t = store.read_table(reach.unit(cond), reach.files(cond)["traj"], filters=[("trial", "==", first)])
    return reach.with_energy_total(t, r.movements)


def _multireach(
    trial0: dict[str, pd.DataFrame], targets: pd.DataFrame, duration: float, path: Any, movements: int = 5
) -> None:
    trajs = {c: t[t["movement"] < movements] for c, t in trial0.items()}
    first = targets["trial"].min()
    tg = targets[(targets["trial"] == first) & (targets["movement"] < movements)]["target"].to_numpy()
    plots.multireach_figure(trajs, tg, duration, path)
