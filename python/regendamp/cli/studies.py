"""The study commands: robustness, energy, report and sweep (registered on the shared app
of `regendamp.cli.common`; `regendamp.cli` imports this module after its experiment
commands, so that --help lists them in that order)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape

from .common import (
    _C,
    _P,
    _R,
    ExecutorChoice,
    FormatOption,
    JobsOption,
    OutOption,
    _formats,
    _paths,
    _unit_files,
    app,
)
from .console import Reporter, err, handle_errors, note

# The options every study command shares: where its tasks run, and the targets' overrides.
ExecutorOption = Annotated[
    ExecutorChoice, typer.Option("--executor", case_sensitive=False, help="Run here, or on a Dask cluster.")
]
SchedulerOption = Annotated[
    str | None, typer.Option("--scheduler", help="Dask: address of a running scheduler, e.g. tcp://HOST:8786.")
]
WorkersOption = Annotated[
    int | None,
    typer.Option(
        "--workers", min=1, max=256, help="Dask: a local cluster of this many worker processes (default: one per core)."
    ),
]
TrialsOption = Annotated[int | None, typer.Option(min=1, help="Trials (default: the study file's).")]
TargetsOption = Annotated[int | None, typer.Option(min=1, help="Targets per trial (default: the study file's).")]
SeedOption = Annotated[int | None, typer.Option(min=0, help="Seed of the targets (default: the study file's).")]


@app.command()
@handle_errors
def robustness(
    study: Annotated[
        Path | None,
        typer.Argument(
            help="Robustness study (TOML); default the packaged experiments/robustness.toml.", dir_okay=False
        ),
    ] = None,
    trials: TrialsOption = None,
    targets: TargetsOption = None,
    seed: SeedOption = None,
    executor: ExecutorOption = ExecutorChoice.local,
    scheduler: SchedulerOption = None,
    workers: WorkersOption = None,
    jobs: JobsOption = 0,
    figure_format: FormatOption = None,
    out: OutOption = Path("results"),
) -> None:
    """Every condition under open loop, iLQR-gain tracking and MPC, on perturbed plants
    (heavier link, weaker spring, warm motor, a push, all together).

    Writes robustness.parquet (summary), robustness_movements.parquet, robustness.json,
    robustness.md and robustness.png. Ctrl-C stops cleanly; rerun to resume.
    """
    from ..studies import robustness as rb

    _reach_study(
        rb,
        "robustness",
        "summary",
        "- *",
        study,
        trials,
        targets,
        seed,
        executor,
        scheduler,
        workers,
        jobs,
        figure_format,
        out,
    )


@app.command()
@handle_errors
def energy(
    study: Annotated[
        Path | None,
        typer.Argument(help="Energy study (TOML); default the packaged experiments/energy.toml.", dir_okay=False),
    ] = None,
    trials: TrialsOption = None,
    targets: TargetsOption = None,
    seed: SeedOption = None,
    executor: ExecutorOption = ExecutorChoice.local,
    scheduler: SchedulerOption = None,
    workers: WorkersOption = None,
    jobs: JobsOption = 0,
    figure_format: FormatOption = None,
    out: OutOption = Path("results"),
) -> None:
    """Plan on the model's own powers instead of the paper's proxies: every condition ×
    cost variant × perturbed plant × open loop and MPC, and the energy weight's trade-off
    (paper §V-B).

    Writes energy.parquet, energy.json, energy.md, energy.png and energy_tradeoff.png.
    Ctrl-C stops cleanly; rerun to resume.
    """
    from ..studies import energy as en

    _reach_study(
        en,
        "energy",
        "table",
        "- **",
        study,
        trials,
        targets,
        seed,
        executor,
        scheduler,
        workers,
        jobs,
        figure_format,
        out,
    )


def _reach_study(
    module: Any,
    name: str,
    table_attr: str,
    headline: str,
    study: Path | None,
    trials: int | None,
    targets: int | None,
    seed: int | None,
    executor: ExecutorChoice,
    scheduler: str | None,
    workers: int | None,
    jobs: int,
    figure_format: list[Any] | None,
    out: Path,
) -> None:
    """Run the robustness or energy study (`module`, packaged as `name`): print the findings
    that start with `headline`, the files, and exit 3 if any row of the result's
    `table_attr` failed."""
    from ..executors import executor as make
    from ..store import Store

    ex = make(executor.value, jobs=jobs, scheduler=scheduler, workers=workers)
    spec = module.load(study if study is not None else name, trials=trials, targets=targets, seed=seed)
    store = Store(out)
    with store.writing(), Reporter() as progress:
        result = module.run(spec, store, ex, progress=progress, formats=_formats(figure_format))
    table = getattr(result, table_attr)
    for line in result.findings():
        if line.startswith(headline):
            note.print(line, markup=False)
    _paths(_unit_files(store, name))
    _exit_on_failures(table, result.failures())


@app.command()
@handle_errors
def report(
    out: OutOption = Path("results"),
    trials: Annotated[
        int | None, typer.Option(min=1, help=f"Trials per condition (default {_R['targets.trials']}).")
    ] = None,
    targets: Annotated[
        int | None, typer.Option(min=1, help=f"Targets per trial (default {_R['targets.per_trial']}).")
    ] = None,
    seed: Annotated[
        int | None, typer.Option(min=0, help=f"Seed of the targets (default {_R['targets.seed']}).")
    ] = None,
    config: Annotated[
        Path | None,
        typer.Option(
            "--config",
            dir_okay=False,
            help="Report file (TOML) with \\[reach], \\[pendulum] and \\[circuit_test] sections: each a table that "
            "overrides the packaged set-up, or a name as a study's base: packaged, a cost variant (reach) or an "
            "experiment file.",
        ),
    ] = None,
    figure_format: FormatOption = None,
    with_robustness: Annotated[
        bool,
        typer.Option(
            "--with-robustness",
            help="Also run (or reuse) the packaged robustness study, at the report's --trials/--targets, "
            "and add its section.",
        ),
    ] = False,
    with_energy_costs: Annotated[
        bool,
        typer.Option(
            "--with-energy-costs",
            help="Also run (or reuse) the packaged energy-cost study, at the report's --trials/--targets, "
            "and add its section.",
        ),
    ] = False,
    jobs: JobsOption = 0,
    force: Annotated[bool, typer.Option("--force", help="Rerun every experiment, even those already present.")] = False,
) -> None:
    """Run whatever is missing, damaged or made with other settings (circuit test,
    pendulum, reach ×4), then write report.md."""
    from .. import report as rep
    from ..experiments.reach import with_targets

    rs, ps, cs = rep.load_config(config) if config is not None else (_R, _P, _C)
    rs = with_targets(rs, trials=trials, per_trial=targets, seed=seed)
    study = None
    if with_robustness:
        from ..studies import robustness as rb

        # One set-up per report: the study is made from the report's reach set-up (its own
        # trials and targets unless the flags give them).
        study = rb.load("robustness", trials=trials, targets=targets, seed=seed, base=rs)
    energy_study = None
    if with_energy_costs:
        from ..studies import energy as en

        energy_study = en.load("energy", trials=trials, targets=targets, seed=seed, base=rs)
    with Reporter() as progress:
        path = rep.build(
            out,
            reach_setup=rs,
            pendulum_setup=ps,
            circuit_setup=cs,
            jobs=jobs,
            force=force,
            progress=progress,
            formats=_formats(figure_format),
            robustness=study,
            energy=energy_study,
        )
    typer.echo(path)


@app.command()
@handle_errors
def sweep(
    file: Annotated[
        Path,
        typer.Argument(
            help="Sweep file (TOML, docs/sweeps.md), or the name of a packaged study: "
            "damper_design, damper_design_check, damper_design_energy, damper_rotor, switch_over, "
            "terminal_rest, weights.",
            dir_okay=False,
        ),
    ],
    trials: TrialsOption = None,
    targets: TargetsOption = None,
    seed: SeedOption = None,
    conditions: Annotated[
        str | None,
        typer.Option("--conditions", help="Comma-separated conditions, e.g. VSFD,VSVD (default: the sweep file's)."),
    ] = None,
    executor: ExecutorOption = ExecutorChoice.local,
    scheduler: SchedulerOption = None,
    workers: WorkersOption = None,
    jobs: JobsOption = 0,
    figure_format: FormatOption = None,
    out: OutOption = Path("results/sweep"),
) -> None:
    """Rerun an experiment over a grid or a sampled design of set-up fields.

    Writes sweep.parquet (one row per point × condition, failed rows with their error),
    sweep.json, sweep.md and figures; keeps finished points in OUT/.cache, so Ctrl-C and
    a rerun resume (a finished sweep reruns as a no-op). Exits 3 when any row is no result.
    """
    from ..executors import executor as make
    from ..store import Store
    from ..studies import sweep as sw

    ex = make(executor.value, jobs=jobs, scheduler=scheduler, workers=workers)
    chosen = None if conditions is None else [c.strip() for c in conditions.split(",") if c.strip()]
    if chosen == []:  # (`--conditions ''` is not "the file's": it names none)
        raise typer.BadParameter("names no condition; give e.g. VSFD,VSVD, or leave it out", param_hint="--conditions")
    spec = sw.load(file, trials=trials, targets=targets, seed=seed, conditions=chosen)
    store = Store(out)
    with store.writing(), Reporter() as progress:
        result = sw.run(spec, store, ex, progress=progress, formats=_formats(figure_format))
    _paths(_unit_files(store, "sweep"))
    _exit_on_failures(result.rows, spec.failures(result.rows))


#: The exit status of a study that finished and wrote its files, but some of whose rows are
#: no result (a failed task, a plan that gave up, a non-finite number): they are left out of
#: its best points and findings, and counted there.
EXIT_NOT_ALL_RESULTS = 3


def _exit_on_failures(table: Any, reasons: Any) -> None:
    bad = reasons.dropna()
    if len(bad):
        row = table.loc[bad.index[0]]
        first = row["error"] if isinstance(row.get("error"), str) else bad.iloc[0]
        err.print(
            f"[yellow]warning:[/] {len(bad)} of {len(table)} rows are no result, left out of the findings; "
            f"e.g. {escape(str(first))} (exit status {EXIT_NOT_ALL_RESULTS})"
        )
        raise typer.Exit(EXIT_NOT_ALL_RESULTS)
