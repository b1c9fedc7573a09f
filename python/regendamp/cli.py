"""The `regendamp` command: parses options and calls the library. No physics here."""

from __future__ import annotations

import functools
import math
import os
import signal
import sys
import threading
from collections.abc import Callable
from enum import Enum
from pathlib import Path
from typing import Annotated, Any, TypeVar


def _interrupted_at_startup(signum: int, frame: Any) -> None:
    """Ctrl-C before the command has started: nothing was done, so stop at once."""
    os.write(2, b"interrupted\n")
    os._exit(130)


# Run as the `regendamp` command (not imported by a test or a notebook): a Ctrl-C while the
# libraries below still load ends with one line and 130, not an import traceback.
if Path(sys.argv[0]).name == "regendamp" and threading.current_thread() is threading.main_thread():
    signal.signal(signal.SIGINT, _interrupted_at_startup)

import typer  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.markup import escape  # noqa: E402
from rich.progress import (  # noqa: E402
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from . import __version__  # noqa: E402
from ._core import CircuitSetup, PendulumSetup, ReachSetup  # noqa: E402
from .errors import Cancelled, RegenError  # noqa: E402

#: Solver statuses of plans to trust (the rest are warned about).
SUCCESS = ("converged", "nothing_to_optimise")
# The packaged set-ups, for the defaults shown in --help (the TOML files are their source).
_C, _P, _R = CircuitSetup.default(), PendulumSetup.default(), ReachSetup.default()

app = typer.Typer(
    name="regendamp",
    no_args_is_help=True,
    rich_markup_mode="rich",
    add_completion=True,
    help="Variable impedance actuators with hybrid dynamic/regenerative damping: "
    "the experiments of Wu & Howard, simulated and planned by iLQR.",
)
err = Console(stderr=True, soft_wrap=True)
#: Progress, notes and warnings: silenced by --quiet (errors never are).
note = Console(stderr=True, soft_wrap=True)
F = TypeVar("F", bound=Callable[..., Any])


class ConditionChoice(str, Enum):
    FSFD = "FSFD"
    FSVD = "FSVD"
    VSFD = "VSFD"
    VSVD = "VSVD"
    all = "all"


class ExecutionChoice(str, Enum):
    open = "open"
    gains = "gains"
    mpc = "mpc"


def _positive_finite(value: float | None) -> float | None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise typer.BadParameter(f"must be a finite number > 0, got {value}")
    return value


def _non_negative_finite(value: float | None) -> float | None:
    if value is not None and not (math.isfinite(value) and value >= 0):
        raise typer.BadParameter(f"must be a finite number >= 0, got {value}")
    return value


def _handle_errors(fn: F) -> F:
    """Domain errors → a one-line message and exit 1; Ctrl-C → exit 130, work kept."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except Cancelled as exc:
            err.print(f"[yellow]interrupted:[/] {escape(str(exc))}")
            raise typer.Exit(130) from None
        except KeyboardInterrupt:
            err.print("[yellow]interrupted[/]; no result files were written for the unfinished step")
            raise typer.Exit(130) from None
        except (RegenError, ValueError, OSError) as exc:
            err.print(f"[red]error:[/] {escape(str(exc))}")
            raise typer.Exit(1) from None

    return wrapper  # type: ignore[return-value]


def _version(value: bool) -> None:
    if value:
        from . import BUILD_PROFILE

        typer.echo(f"regendamp {__version__} ({BUILD_PROFILE} build)")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", "-V", callback=_version, is_eager=True, help="Show the version and exit.")
    ] = False,
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="No progress bars, notes or warnings; errors and paths only.")
    ] = False,
) -> None:
    """regendamp — simulate, plan and report."""
    note.quiet = quiet


# typer (0.29) vendors click; its usage-error classes are reached through its own exports.
_UsageError: type[Exception] = typer.BadParameter.__mro__[1]  # type: ignore[assignment]
_ClickException: type[Exception] = typer.BadParameter.__mro__[2]  # type: ignore[assignment]


def main(argv: list[str] | None = None) -> int:
    """The `regendamp` command, callable in-process: the app, with a usage error as one
    line and exit code 2, and the caller's Ctrl-C handling restored afterwards."""
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.getsignal(signal.SIGINT) if main_thread else None
    try:
        return _run(argv)
    finally:
        if main_thread:
            signal.signal(signal.SIGINT, previous)


def _run(argv: list[str] | None) -> int:
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _first_interrupt)
    try:
        code = app(args=argv, prog_name="regendamp", standalone_mode=False)
    except _UsageError as exc:
        _quiet_exit()
        message = exc.format_message()  # type: ignore[attr-defined]
        if not message:  # no arguments: the help was printed
            return 0
        ctx = getattr(exc, "ctx", None)
        hint = f" (see `{ctx.command_path} --help`)" if ctx is not None else ""
        sys.stderr.write(f"error: {message}{hint}\n")
        return 2
    except _ClickException as exc:
        _quiet_exit()
        sys.stderr.write(f"error: {exc.format_message()}\n")  # type: ignore[attr-defined]
        return int(exc.exit_code)  # type: ignore[attr-defined]
    except (typer.Abort, KeyboardInterrupt):
        _quiet_exit()
        sys.stderr.write("interrupted\n")
        return 130
    _quiet_exit()
    return code if isinstance(code, int) else 0


def entry() -> None:
    """The console script: `main()`, then an exit that skips the interpreter's teardown
    (which restores the default Ctrl-C handler, so a late Ctrl-C would kill the process
    with -2 instead of the exit code). Every file is closed and every run finished by then."""
    code = _run(None)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _first_interrupt(signum: int, frame: Any) -> None:
    """Ctrl-C: the first stops the run (finished work is kept); later ones are ignored, so
    that a burst of them cannot break the clean stop or the exit code (Ctrl-\\ still kills)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise KeyboardInterrupt


def _quiet_exit() -> None:
    """The work is over: a further Ctrl-C must not turn the exit into a traceback."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


OutOption = Annotated[Path, typer.Option("--out", "-o", help="Output folder.", file_okay=False)]
ConfigOption = Annotated[
    Path | None,
    typer.Option("--config", help="Experiment file (TOML) to use instead of the packaged one.", dir_okay=False),
]
JobsOption = Annotated[
    int, typer.Option("--jobs", "-j", min=0, max=256, help="Worker threads (0 = all cores; at most 256).")
]


def _progress(description: str) -> Progress:
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=note,
        disable=note.quiet or not note.is_terminal,
        transient=False,
    )


def _load(cls: Any, config: Path | None, changes: dict[str, Any]) -> Any:
    """The packaged set-up or `config`'s, with the flags' fields replaced (None: unset)."""
    setup = cls.default() if config is None else cls.from_toml(config)
    changes = {k: v for k, v in changes.items() if v is not None}
    return setup.replace(changes) if changes else setup


@app.command("circuit-test")
@_handle_errors
def circuit_test(
    reps: Annotated[
        int | None, typer.Option(min=1, help=f"Repetitions per command (default {_C['sweep.reps']}).")
    ] = None,
    seed: Annotated[
        int | None, typer.Option(min=0, help=f"Seed of the reading noise (default {_C['sweep.seed']}).")
    ] = None,
    pwm_hz: Annotated[
        float | None,
        typer.Option("--pwm-hz", callback=_positive_finite, help=f"PWM frequency, Hz (default {_C['rig.pwm_hz']:g})."),
    ] = None,
    inductance: Annotated[
        float | None,
        typer.Option(
            callback=_positive_finite, help=f"Motor inductance, H (default {_C['rig.inductance']:g}, assumed)."
        ),
    ] = None,
    noise_rel: Annotated[
        float | None,
        typer.Option(callback=_non_negative_finite, help=f"Relative reading noise (default {_C['rig.noise_rel']:g})."),
    ] = None,
    config: ConfigOption = None,
    out: OutOption = Path("results"),
) -> None:
    """Simulate the damping module's test rig (paper §III-D) and compare it with the model.

    Writes circuit_test.csv, circuit_test.png and circuit_test.json.
    """
    from . import circuit_test
    from .results import writing_into

    setup = _load(
        CircuitSetup,
        config,
        {
            "sweep.reps": reps,
            "sweep.seed": seed,
            "rig.pwm_hz": pwm_hz,
            "rig.inductance": inductance,
            "rig.noise_rel": noise_rel,
        },
    )
    with writing_into(out) as folder:
        paths = circuit_test(setup).save(folder)
    for p in paths:
        typer.echo(p)


@app.command()
@_handle_errors
def pendulum(
    tf: Annotated[
        float | None, typer.Option("--tf", callback=_positive_finite, help=f"Horizon, s (default {_P['task.tf']:g}).")
    ] = None,
    w4: Annotated[
        float | None,
        typer.Option("--w4", callback=_non_negative_finite, help=f"Weight of -P_rege (default {_P['weights.w4']:g})."),
    ] = None,
    sweep_w4: Annotated[
        bool, typer.Option("--sweep-w4", help="Also sweep η of the hybrid case over w4 × t_f (grid in the config).")
    ] = False,
    jobs: JobsOption = 0,
    config: ConfigOption = None,
    out: OutOption = Path("results"),
) -> None:
    """Reach π/3 with an ideal-VIA pendulum under five damping cases (paper §IV).

    Writes pendulum.csv, pendulum_traj.csv, pendulum.png, pendulum.json (and with
    --sweep-w4 pendulum_sweep.csv and pendulum_sweep.png).
    """
    from . import pendulum as run_pendulum
    from .results import writing_into

    setup = _load(PendulumSetup, config, {"task.tf": tf, "weights.w4": w4})
    with writing_into(out) as folder:
        res = run_pendulum(setup, sweep=sweep_w4, jobs=jobs)
        paths = res.save(folder)
    for p in paths:
        typer.echo(p)
    bad = res.table[~res.table["status"].isin(SUCCESS)]
    if len(bad):
        note.print(f"[yellow]warning:[/] solver did not converge for: {', '.join(bad['case'])}")


@app.command()
@_handle_errors
def reach(
    condition: Annotated[
        ConditionChoice, typer.Option("--condition", "-c", case_sensitive=False, help="Condition to run.")
    ] = ConditionChoice.all,
    trials: Annotated[int | None, typer.Option(min=1, help=f"Trials (default {_R['targets.trials']}).")] = None,
    targets: Annotated[
        int | None, typer.Option(min=1, help=f"Targets per trial (default {_R['targets.per_trial']}).")
    ] = None,
    seed: Annotated[
        int | None, typer.Option(min=0, help=f"Seed of the targets (default {_R['targets.seed']}).")
    ] = None,
    s_min: Annotated[
        float | None, typer.Option("--s-min", callback=_non_negative_finite, help="Minimum step between targets, rad.")
    ] = None,
    targets_file: Annotated[
        Path | None,
        typer.Option("--targets-file", exists=True, dir_okay=False, help="Replay targets (trial, movement, target)."),
    ] = None,
    execution: Annotated[
        ExecutionChoice | None,
        typer.Option(
            "--execution",
            case_sensitive=False,
            help=f"How plans run: open loop as the paper, tracking iLQR's gains, or MPC re-planning "
            f"(default {_R['execution.mode']}).",
        ),
    ] = None,
    jobs: JobsOption = 0,
    config: ConfigOption = None,
    out: OutOption = Path("results"),
    force: Annotated[
        bool, typer.Option("--force", help="Replace reach results of other settings in --out (else refused).")
    ] = False,
) -> None:
    """Consecutive reaching with MACCEPA-VD under FSFD, FSVD, VSFD and VSVD (paper §V).

    Writes targets.csv and, per condition C, reach_C_movements.csv, reach_C_trials.csv,
    reach_C_traj.parquet and reach_C.json. Ctrl-C stops cleanly; rerun to resume.
    """
    from . import reaching as rc
    from .results import writing_into

    if targets_file is not None and any(v is not None for v in (trials, targets, seed, s_min)):
        raise typer.BadParameter("--trials, --targets, --seed and --s-min draw targets; --targets-file replays them")
    setup = _load(
        ReachSetup,
        config,
        {
            "targets.trials": trials,
            "targets.per_trial": targets,
            "targets.seed": seed,
            "targets.s_min": s_min,
            "execution.mode": None if execution is None else execution.value,
        },
    )
    if targets_file is not None:
        table, source = rc.read_targets(targets_file, setup), str(targets_file)
    else:
        table, source = rc.draw_targets(setup), "drawn"
    conditions = rc.conditions(condition.value)
    with writing_into(out) as folder, _progress("reach") as bar:
        tasks = {c: bar.add_task(f"reach {c}", total=table.shape[0], start=False) for c in conditions}

        def hook(cond: str, done: int, total: int) -> None:
            bar.start_task(tasks[cond])
            bar.update(tasks[cond], completed=done, total=total)

        paths, results = rc.run_into(folder, setup, conditions, table, source, jobs, hook, force=force)
    for p in paths:
        typer.echo(p)
    for cond, r in results.items():
        moves = r.movements
        bad = moves[~moves["status"].isin(SUCCESS)]
        if len(bad):
            counts = ", ".join(f"{n} {s}" for s, n in bad["status"].value_counts().items())
            note.print(f"[yellow]warning:[/] {cond}: {len(bad)} of {len(moves)} plans did not converge ({counts})")


class Experiment(str, Enum):
    reach = "reach"
    pendulum = "pendulum"
    circuit_test = "circuit-test"


@app.command()
@_handle_errors
def show(
    experiment: Annotated[Experiment, typer.Argument(help="Which set-up.")],
    config: ConfigOption = None,
) -> None:
    """Print a set-up in full (every field, as TOML): the packaged one, or --config's."""
    cls = {"reach": ReachSetup, "pendulum": PendulumSetup, "circuit-test": CircuitSetup}[experiment.value]
    typer.echo(_load(cls, config, {}).to_toml(), nl=False)


@app.command()
@_handle_errors
def robustness(
    study: Annotated[
        Path | None,
        typer.Argument(
            help="Robustness study (TOML); default the packaged experiments/robustness.toml.", dir_okay=False
        ),
    ] = None,
    trials: Annotated[int | None, typer.Option(min=1, help="Trials (default: the study's).")] = None,
    targets: Annotated[int | None, typer.Option(min=1, help="Targets per trial (default: the study's).")] = None,
    seed: Annotated[int | None, typer.Option(min=0, help="Seed of the targets (default: the study's).")] = None,
    jobs: JobsOption = 0,
    out: OutOption = Path("results"),
) -> None:
    """Every condition under open loop, iLQR-gain tracking and MPC, on perturbed plants
    (heavier link, weaker spring, warm motor, a push, all together).

    Writes robustness.parquet (summary), robustness_movements.parquet, robustness.json and
    robustness.png. Ctrl-C stops cleanly; rerun to resume.
    """
    from . import robustness as rb
    from .results import writing_into

    spec = (rb.RobustnessSpec.packaged() if study is None else rb.RobustnessSpec.from_toml(study)).with_sizes(
        trials=trials, targets=targets, seed=seed
    )
    total = len(spec.points()) * len(spec.conditions)
    with writing_into(out) as folder, _progress("robustness") as bar:
        task = bar.add_task("robustness", total=total)
        result = rb.run_into(folder, spec, jobs, lambda done, n: bar.update(task, completed=done, total=n))
    for line in rb.findings_text(result.summary):
        if line.startswith("- *"):
            note.print(line, markup=False)
    for name in ("robustness.parquet", "robustness_movements.parquet", "robustness.json", "robustness.png"):
        typer.echo(out / name)


class FigureFormat(str, Enum):
    png = "png"
    pdf = "pdf"
    svg = "svg"


@app.command()
@_handle_errors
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
            help="Report file (TOML) with [reach], [pendulum] and [circuit_test] sections: each a table that "
            "overrides the packaged set-up, or the name of an experiment file.",
        ),
    ] = None,
    figure_format: Annotated[
        list[FigureFormat] | None,
        typer.Option("--format", case_sensitive=False, help="Figure formats (repeat for several; default png)."),
    ] = None,
    with_robustness: Annotated[
        bool,
        typer.Option(
            "--with-robustness",
            help="Also run (or reuse) the packaged robustness study, at the report's --trials/--targets, "
            "and add its section.",
        ),
    ] = False,
    jobs: JobsOption = 0,
    force: Annotated[bool, typer.Option("--force", help="Rerun every experiment, even those already present.")] = False,
) -> None:
    """Run whatever is missing, damaged or made with other settings (circuit test,
    pendulum, reach ×4), then write report.md."""
    from . import report as rep
    from .reaching import with_targets
    from .results import writing_into

    rs, ps, cs = rep.load_config(config) if config is not None else (_R, _P, _C)
    rs = with_targets(rs, trials=trials, per_trial=targets, seed=seed)
    study = None
    if with_robustness:
        from .robustness import RobustnessSpec

        study = RobustnessSpec.packaged().with_sizes(trials=trials, targets=targets, seed=seed)
    formats = tuple(dict.fromkeys(["png", *(f.value for f in figure_format or [])]))
    with writing_into(out) as folder:
        path = rep.build(
            folder,
            reach_setup=rs,
            pendulum_setup=ps,
            circuit_setup=cs,
            jobs=jobs,
            force=force,
            progress=_progress,
            log=lambda m: note.print(m, markup=False),
            formats=formats,
            robustness=study,
        )
    typer.echo(path)


class ExecutorChoice(str, Enum):
    local = "local"
    dask = "dask"


@app.command()
@_handle_errors
def sweep(
    file: Annotated[
        Path,
        typer.Argument(
            help="Sweep file (TOML, docs/sweeps.md), or the name of a packaged study: "
            "damper_design, switch_over, weights.",
            dir_okay=False,
        ),
    ],
    trials: Annotated[int | None, typer.Option(min=1, help="Trials per point (default: the sweep file's).")] = None,
    targets: Annotated[int | None, typer.Option(min=1, help="Targets per trial (default: the sweep file's).")] = None,
    seed: Annotated[int | None, typer.Option(min=0, help="Seed of the targets (default: the sweep file's).")] = None,
    conditions: Annotated[
        str | None,
        typer.Option("--conditions", help="Comma-separated conditions, e.g. VSFD,VSVD (default: the sweep file's)."),
    ] = None,
    executor: Annotated[
        ExecutorChoice, typer.Option("--executor", case_sensitive=False, help="Run points here, or on a Dask cluster.")
    ] = ExecutorChoice.local,
    scheduler: Annotated[
        str | None, typer.Option("--scheduler", help="Dask: address of a running scheduler, e.g. tcp://HOST:8786.")
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option(
            "--workers",
            min=1,
            help="Dask: start a local cluster of this many worker processes (default: one per core).",
        ),
    ] = None,
    jobs: Annotated[
        int,
        typer.Option("--jobs", "-j", min=0, help="Core threads per point (0 = all cores locally, 1 per Dask worker)."),
    ] = 0,
    figure_format: Annotated[
        list[FigureFormat] | None,
        typer.Option("--format", case_sensitive=False, help="Figure formats (repeat for several; default png)."),
    ] = None,
    out: OutOption = Path("results/sweep"),
) -> None:
    """Rerun an experiment over a grid or a sampled design of set-up fields.

    Writes sweep.parquet (one row per point × condition), sweep.json and figures; keeps
    finished points in OUT/.sweep-cache, so Ctrl-C and a rerun resume (a finished sweep
    reruns as a no-op).
    """
    from .sweeping import SweepSpec
    from .sweeping import sweep as run_sweep

    if executor is ExecutorChoice.local and (scheduler is not None or workers is not None):
        raise typer.BadParameter("--scheduler and --workers need --executor dask")
    if scheduler is not None and workers is not None:
        raise typer.BadParameter("give --scheduler (a running cluster) or --workers (a local one), not both")
    spec = SweepSpec.from_toml(file).with_overrides(
        trials=trials,
        targets=targets,
        seed=seed,
        conditions=[c.strip() for c in conditions.split(",") if c.strip()] if conditions else None,
    )
    formats = tuple(dict.fromkeys(["png", *(f.value for f in figure_format or [])]))
    with _progress("sweep") as bar:
        task = bar.add_task("sweep points", total=None)

        def hook(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        table = run_sweep(
            spec,
            executor.value,
            jobs=jobs,
            out=out,
            scheduler=scheduler,
            workers=workers,
            progress=hook,
            formats=formats,
        )
    for p in sorted(out.glob("sweep*")):
        typer.echo(p)
    failed = table[table["error"].notna()]
    if len(failed):
        first = failed.iloc[0]
        note.print(
            f"[yellow]warning:[/] {len(failed)} of {len(table)} rows failed; e.g. point {first['point']} "
            f"{first['condition']}: {escape(str(first['error']))}"
        )


if __name__ == "__main__":  # pragma: no cover
    entry()
