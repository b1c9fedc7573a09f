"""The `regendamp` command: parses options and calls the library. No physics here."""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Callable
from enum import Enum
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from . import __version__
from .errors import Cancelled, RegenError

app = typer.Typer(
    name="regendamp",
    no_args_is_help=True,
    rich_markup_mode="rich",
    add_completion=True,
    help="Variable impedance actuators with hybrid dynamic/regenerative damping: "
    "the experiments of Wu & Howard, simulated and planned by iLQR.",
)
err = Console(stderr=True, soft_wrap=True)
F = TypeVar("F", bound=Callable[..., Any])


class ConditionChoice(str, Enum):
    FSFD = "FSFD"
    FSVD = "FSVD"
    VSFD = "VSFD"
    VSVD = "VSVD"
    all = "all"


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
def main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Show the version and exit.")
    ] = False,
) -> None:
    """regendamp — simulate, plan and report."""


OutOption = Annotated[Path, typer.Option("--out", "-o", help="Output folder.", file_okay=False)]
ConfigOption = Annotated[
    Path | None,
    typer.Option("--config", help="Experiment file (TOML) to use instead of the packaged one.", dir_okay=False),
]
JobsOption = Annotated[int, typer.Option("--jobs", "-j", min=0, help="Worker threads (0 = all cores).")]


def _progress(description: str) -> Progress:
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err,
        disable=not err.is_terminal,
        transient=False,
    )


@app.command("circuit-test")
@_handle_errors
def circuit_test(
    reps: Annotated[int | None, typer.Option(min=1, help="Repetitions per command (config: 10).")] = None,
    seed: Annotated[int | None, typer.Option(min=0, help="Seed of the reading noise (config: 0).")] = None,
    pwm_hz: Annotated[
        float | None, typer.Option("--pwm-hz", callback=_positive_finite, help="PWM frequency, Hz (config: 490).")
    ] = None,
    inductance: Annotated[
        float | None, typer.Option(callback=_positive_finite, help="Motor inductance, H (config: 1e-3, assumed).")
    ] = None,
    noise_rel: Annotated[
        float | None, typer.Option(callback=_non_negative_finite, help="Relative reading noise (config: 0.005).")
    ] = None,
    config: ConfigOption = None,
    out: OutOption = Path("results"),
) -> None:
    """Simulate the damping module's test rig (paper §III-D) and compare it with the model.

    Writes circuit_test.csv, circuit_test.png and circuit_test.json.
    """
    from . import circuit
    from .results import now, prepare_output_dir

    cfg = circuit.CircuitConfig.load(config).with_overrides(
        reps=reps, seed=seed, pwm_hz=pwm_hz, inductance=inductance, noise_rel=noise_rel
    )
    out = prepare_output_dir(out)
    started = now()
    res = circuit.run(cfg)
    for p in circuit.write(res, cfg, out, started):
        typer.echo(p)


@app.command()
@_handle_errors
def pendulum(
    tf: Annotated[
        float | None, typer.Option("--tf", callback=_positive_finite, help="Horizon, s (config: 1.0).")
    ] = None,
    w4: Annotated[
        float | None, typer.Option("--w4", callback=_non_negative_finite, help="Weight of -P_rege (config: 0.01).")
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
    from . import pendulum as pend
    from .results import now, prepare_output_dir

    cfg = pend.PendulumConfig.load(config).with_overrides(tf=tf, w4=w4)
    out = prepare_output_dir(out)
    started = now()
    res = pend.run_cases(cfg, threads=jobs)
    sweep = pend.sweep_eta(cfg, cfg.sweep.w4, cfg.sweep.tf, threads=jobs) if sweep_w4 else None
    for p in pend.write(res, cfg, out, started, sweep):
        typer.echo(p)
    bad = res.summary[res.summary["status"] != "converged"]
    if len(bad):
        err.print(f"[yellow]warning:[/] solver did not converge for: {', '.join(bad['case'])}")


@app.command()
@_handle_errors
def reach(
    condition: Annotated[
        ConditionChoice, typer.Option("--condition", "-c", help="Condition to run.")
    ] = ConditionChoice.all,
    trials: Annotated[int | None, typer.Option(min=1, help="Trials (config: 20).")] = None,
    targets: Annotated[int | None, typer.Option(min=1, help="Targets per trial (config: 25).")] = None,
    seed: Annotated[int | None, typer.Option(min=0, help="Seed of the targets (config: 0).")] = None,
    s_min: Annotated[
        float | None, typer.Option("--s-min", callback=_non_negative_finite, help="Minimum step between targets, rad.")
    ] = None,
    targets_file: Annotated[
        Path | None,
        typer.Option("--targets-file", exists=True, dir_okay=False, help="Replay targets (trial, movement, target)."),
    ] = None,
    feedback: Annotated[
        bool | None,
        typer.Option(
            "--feedback/--open-loop",
            help="Track plans with iLQR's feedback gains, or play them open loop as the paper (config: open loop).",
        ),
    ] = None,
    jobs: JobsOption = 0,
    config: ConfigOption = None,
    out: OutOption = Path("results"),
) -> None:
    """Consecutive reaching with MACCEPA-VD under FSFD, FSVD, VSFD and VSVD (paper §V).

    Writes targets.csv and, per condition C, reach_C_movements.csv, reach_C_trials.csv,
    reach_C_traj.parquet and reach_C.json. Ctrl-C stops cleanly; rerun to resume.
    """
    from . import reach as rc
    from .results import prepare_output_dir

    cfg = (
        rc.ReachConfig.load(config)
        .with_targets(trials=trials, per_trial=targets, seed=seed, s_min=s_min)
        .with_execution(feedback=feedback)
    )
    out = prepare_output_dir(out)
    tdf = rc.read_targets(targets_file) if targets_file is not None else rc.draw_targets(cfg)
    rc.write_targets(tdf, out, cfg, source=str(targets_file) if targets_file is not None else "drawn")
    conditions = rc.CONDITIONS if condition is ConditionChoice.all else (condition.value,)
    for cond in conditions:
        with _progress(cond) as bar:
            task = bar.add_task(f"reach {cond}", total=tdf.shape[0])

            def hook(done: int, total: int, task: Any = task, bar: Progress = bar) -> None:
                bar.update(task, completed=done, total=total)

            res = rc.run_condition(cfg, cond, tdf, out, jobs=jobs, on_progress=hook)
        for p in res.files.values():
            typer.echo(p)
        bad = res.movements[res.movements["status"] != "converged"]
        if len(bad):
            counts = ", ".join(f"{n} {s}" for s, n in bad["status"].value_counts().items())
            err.print(
                f"[yellow]warning:[/] {cond}: {len(bad)} of {len(res.movements)} plans did not converge ({counts})"
            )


@app.command()
@_handle_errors
def report(
    out: OutOption = Path("results"),
    trials: Annotated[int | None, typer.Option(min=1, help="Trials per condition (config: 20).")] = None,
    targets: Annotated[int | None, typer.Option(min=1, help="Targets per trial (config: 25).")] = None,
    seed: Annotated[int | None, typer.Option(min=0, help="Seed of the targets (config: 0).")] = None,
    jobs: JobsOption = 0,
    force: Annotated[bool, typer.Option("--force", help="Rerun every experiment, even those already present.")] = False,
) -> None:
    """Run whatever is missing (circuit test, pendulum, reach ×4) and write report.md."""
    from . import report as rep
    from .results import prepare_output_dir

    out = prepare_output_dir(out)
    path = rep.build(
        out,
        trials=trials,
        per_trial=targets,
        seed=seed,
        jobs=jobs,
        force=force,
        progress=_progress,
        log=lambda m: err.print(m, markup=False),
    )
    typer.echo(path)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
