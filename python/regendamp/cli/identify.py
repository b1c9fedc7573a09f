"""`regendamp identify plant LOG` and `regendamp identify circuit FILE`: parse and call
`regendamp.identification` (docs/identification.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .._core import CircuitSetup, ReachSetup
from .common import FormatOption, OutOption, _formats, _load, _paths, app
from .console import handle_errors

identify_app = typer.Typer(
    help="Fit the model to measurements: the plant to logged movements, the damper circuit to a circuit test.",
    no_args_is_help=True,
)
app.add_typer(identify_app, name="identify")

SeedOption = Annotated[int, typer.Option(min=0, help="Seed of the held-out split and the bootstrap.")]
BootstrapOption = Annotated[int, typer.Option(min=0, help="Bootstrap refits (0: none).")]
PriorOption = Annotated[
    Path | None,
    typer.Option(
        "--config",
        help="The prior set-up (TOML) the fit starts from and keeps every other field of; default packaged.",
        dir_okay=False,
    ),
]


@identify_app.command("plant")
@handle_errors
def plant(
    log: Annotated[
        Path,
        typer.Argument(
            help="Logged movements (Parquet or CSV) in the shape of reach_<C>_traj.parquet.", dir_okay=False
        ),
    ],
    held_out: Annotated[
        float, typer.Option("--held-out", min=0.0, max=1.0, help="Share of the movements kept out of the fit.")
    ] = 0.2,
    segment: Annotated[int, typer.Option(min=1, help="Control intervals per shooting segment.")] = 25,
    noise: Annotated[float, typer.Option(min=0.0, help="Noise σ of the measured angles q, θ1, θ2, rad.")] = 1e-3,
    seed: SeedOption = 0,
    bootstrap: BootstrapOption = 20,
    figure_format: FormatOption = None,
    config: PriorOption = None,
    out: OutOption = Path("results/identify"),
) -> None:
    """Fit the link and drivetrain (inertia, friction, κ, β, the damper's rotor) to LOG.

    Writes identified.toml (a set-up file naming only the fitted fields), identification.json
    and identification_fit.png into --out, all or none.
    """
    from .. import identification as ident

    prior = _load(ReachSetup, config, {})
    r = ident.identify_plant(
        log,
        prior,
        held_out=held_out,
        seed=seed,
        bootstrap=bootstrap,
        segment=segment,
        sigma={"q": noise, "theta1": noise, "theta2": noise},
    )
    _paths(ident.save(r, out, formats=_formats(figure_format)))


@identify_app.command("circuit")
@handle_errors
def circuit(
    table: Annotated[
        Path, typer.Argument(help="Circuit-test measurements in the shape of circuit_test.csv.", dir_okay=False)
    ],
    seed: Annotated[int, typer.Option(min=0, help="Seed of the (parametric) bootstrap.")] = 0,
    bootstrap: BootstrapOption = 200,
    figure_format: FormatOption = None,
    config: PriorOption = None,
    out: OutOption = Path("results/identify"),
) -> None:
    """Fit the damper motor's k_t, R_m and the load R_l to a circuit test.

    --config: the rig (circuit-test set-up) whose V_bb, gear ratio, u_r and friction are known.
    """
    from .. import identification as ident

    prior = _load(CircuitSetup, config, {})
    r = ident.identify_circuit(table, prior, seed=seed, bootstrap=bootstrap)
    _paths(ident.save(r, out, formats=_formats(figure_format)))
