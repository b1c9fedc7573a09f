"""The `regendamp` command: parses options and calls the library. No physics, no files.

Every command that writes holds its folder's lock (through the store); progress shows as
bars on a terminal and as one line per stage otherwise; notes and warnings go to stderr
(`-q` silences them, never errors); a domain error is one line and exit 1, bad usage
exit 2, Ctrl-C exit 130 with finished work kept.
"""

from __future__ import annotations

import logging
import os
import re
import signal
import sys
import threading
import warnings
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape

from .. import _core, interrupts
from .._core import CircuitSetup, PendulumSetup, ReachSetup
from .common import (
    _C,
    _P,
    _R,
    ConditionChoice,
    ConfigOption,
    ExecutionChoice,
    ExperimentChoice,
    ForceOption,
    FormatOption,
    JobsOption,
    OutOption,
    _folder,
    _formats,
    _load,
    _non_negative_finite,
    _paths,
    _positive_finite,
    _unit_files,
    app,
)
from .console import Notes, Reporter, _ClickException, _UsageError, err, handle_errors, note, quiet_exit


def _version(value: bool) -> None:
    if value:
        typer.echo(f"regendamp {_core.__version__} ({_core.BUILD_PROFILE} build)")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", "-V", callback=_version, is_eager=True, help="Show the version and exit.")
    ] = False,
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="No progress, notes or warnings; errors and paths only.")
    ] = False,
) -> None:
    """regendamp — simulate, plan and report."""
    note.quiet = quiet
    lib = logging.getLogger("regendamp")
    if not any(isinstance(h, Notes) for h in lib.handlers):
        lib.addHandler(Notes())
    lib.setLevel(logging.INFO)


# ---------------------------------------------------------------------- running


#: The options of `regendamp` itself, which go before the command (`regendamp -q report`).
ROOT_OPTIONS = ("-q", "--quiet", "-V", "--version")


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
    interrupts.reset()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, interrupts.first_interrupt)
    unraisable = sys.unraisablehook
    sys.unraisablehook = interrupts.quiet_unraisable(unraisable)
    # A library's warning (e.g. matplotlib's missing glyph) is a note: one line, and
    # silenced by --quiet like every other.
    show = warnings.showwarning
    warnings.showwarning = _warning_as_note
    try:
        return _app(argv)
    finally:
        sys.unraisablehook = unraisable
        warnings.showwarning = show


def _warning_as_note(message: Warning | str, category: type[Warning], *_: Any, **__: Any) -> None:
    logging.getLogger("regendamp").warning("%s: %s", category.__name__, message)


def _app(argv: list[str] | None) -> int:
    try:
        code = app(args=argv, prog_name="regendamp", standalone_mode=False)
    except _UsageError as exc:
        quiet_exit()
        message = exc.format_message()  # type: ignore[attr-defined]
        if not message:  # no arguments: the help was printed
            return 0
        ctx = getattr(exc, "ctx", None)
        hint = f" (see `{ctx.command_path} --help`)" if ctx is not None else ""
        root = next((o for o in ROOT_OPTIONS if re.match(f"No such option: {o}( |$)", message)), None)
        if root is not None and ctx is not None:  # `regendamp report -q`: the option is the command's root's
            hint = (
                f"; {root} is an option of regendamp itself and goes before the command: "
                f"regendamp {root} {ctx.info_name} …"
            )
        sys.stderr.write(f"error: {message}{hint}\n")
        return 2
    except _ClickException as exc:
        quiet_exit()
        sys.stderr.write(f"error: {exc.format_message()}\n")  # type: ignore[attr-defined]
        return int(exc.exit_code)  # type: ignore[attr-defined]
    except (typer.Abort, KeyboardInterrupt):
        quiet_exit()
        sys.stderr.write("interrupted\n")
        return 130
    quiet_exit()
    if interrupts.requested() and code in (0, None):
        # A Ctrl-C that Python swallowed (in a garbage-collector callback): still a stop.
        sys.stderr.write("interrupted\n")
        return 130
    return code if isinstance(code, int) else 0


def entry() -> None:
    """The console script: `main()`, then an exit that skips the interpreter's teardown
    (which restores the default Ctrl-C handler, so a late Ctrl-C would kill the process
    with -2 instead of the exit code). Every file is closed and every run finished by then."""
    code = _run(None)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


# ---------------------------------------------------------------------- commands


@app.command("circuit-test")
@handle_errors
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
    figure_format: FormatOption = None,
    config: ConfigOption = None,
    out: OutOption = Path("results"),
    force: ForceOption = False,
) -> None:
    """Simulate the damping module's test rig (paper §III-D) and compare it with the model.

    Writes circuit_test.csv, circuit_test.md, circuit_test.png and circuit_test.json (kept
    as they are when they are whole and made with these settings, unless --force).
    """
    from ..experiments import circuit
    from ..store import Store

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
    store = Store(out)
    with store.writing(), Reporter() as progress:
        circuit.ensure(store, setup, progress=progress, formats=_formats(figure_format), rerun=force)
    _paths(_unit_files(store, circuit.UNIT))


@app.command()
@handle_errors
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
    figure_format: FormatOption = None,
    config: ConfigOption = None,
    out: OutOption = Path("results"),
    force: ForceOption = False,
) -> None:
    """Reach π/3 with an ideal-VIA pendulum under five damping cases (paper §IV).

    Writes pendulum.csv, pendulum_traj.csv, pendulum.md, pendulum.png, pendulum.json (and
    with --sweep-w4 pendulum_sweep.csv and pendulum_sweep.png); kept as they are when they
    are whole and made with these settings, unless --force.
    """
    from ..experiments import pendulum as pend
    from ..store import Store

    setup = _load(PendulumSetup, config, {"task.tf": tf, "weights.w4": w4})
    store = Store(out)
    with store.writing(), Reporter() as progress:
        r = pend.ensure(
            store, setup, sweep=sweep_w4, jobs=jobs, progress=progress, formats=_formats(figure_format), rerun=force
        )
    _paths(_unit_files(store, pend.UNIT))
    bad = r.table[~r.table["status"].isin(pend.SUCCESS)]
    if len(bad):
        note.print(f"[yellow]warning:[/] solver did not converge for: {', '.join(bad['case'])}")


@app.command()
@handle_errors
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
    reach_C_traj.parquet and reach_C.json, then summary.md. A condition whose files are
    whole and made with these settings is kept; Ctrl-C stops cleanly; rerun to resume.
    """
    from ..experiments import reach as rc
    from ..experiments import reach_files
    from ..experiments.targets import read_targets
    from ..store import Store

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
        table, source = read_targets(targets_file, setup), str(targets_file)
    else:
        table, source = rc.draw_targets(setup), "drawn"
    conditions = rc.REACH.parse_conditions(condition.value)
    store = Store(out)
    with store.writing(), Reporter() as progress:
        results = rc.ensure(store, setup, conditions, table, source=source, jobs=jobs, progress=progress, force=force)
        reach_files.write_summary(store, "reach")
    _paths([store.path("targets.csv"), *(store.path(f) for c in results for f in rc.files(c).values())])
    typer.echo(store.path("summary.md"))
    for cond, r in results.items():
        moves = r.movements
        bad = moves[~moves["status"].isin(reach_files.SUCCESS)]
        if len(bad):
            counts = ", ".join(f"{n} {s}" for s, n in bad["status"].value_counts().items())
            note.print(f"[yellow]warning:[/] {cond}: {len(bad)} of {len(moves)} plans did not converge ({counts})")


@app.command()
@handle_errors
def show(
    experiment: Annotated[ExperimentChoice, typer.Argument(help="Which set-up.")],
    config: ConfigOption = None,
    units: Annotated[
        bool, typer.Option("--units", help="List every field with its unit, range and meaning instead.")
    ] = False,
) -> None:
    """Print a set-up in full (every field, as TOML): the packaged one, or --config's."""
    from ..experiments import get

    cls = get(experiment.value).setup_class
    setup = _load(cls, config, {})
    if not units:
        typer.echo(setup.to_toml(), nl=False)
        return
    from ..fields import field_table

    typer.echo(field_table(setup), nl=False)


@app.command()
@handle_errors
def summary(
    folder: Annotated[Path, typer.Argument(help="A results folder.", parser=_folder)] = Path("results"),
    check: Annotated[
        bool,
        typer.Option(
            "--check",
            help="Exit 1 (after the summary, each problem on stderr) when any file is damaged, missing or "
            "unlisted, a manifest unreadable or a commit unfinished.",
        ),
    ] = False,
) -> None:
    """Print what a results folder holds: its units and whether their files are whole
    (each damaged or missing file named, with why), what made each study, Table I of the
    reaching conditions, their solver statuses and every column's unit."""
    from ..overview import summary as read

    s = read(folder)
    typer.echo(s.markdown(), nl=False)
    problems = s.problems()
    if check and problems:
        for line in problems:
            err.print(f"[red]error:[/] {escape(line)}", highlight=False)
        raise typer.Exit(1)


# The study commands (robustness, energy, report, sweep) live in studies.py; importing it
# registers them on `app`, after the experiment commands, in the order `--help` lists them.
# isort: off
from . import studies  # noqa: E402, F401
from . import identify  # noqa: E402, F401
# isort: on

if __name__ == "__main__":  # pragma: no cover
    entry()
