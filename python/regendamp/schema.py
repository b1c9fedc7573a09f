"""Table schemas: every table regendamp writes (and the frames its API returns), column by
column, with type, unit, meaning and physical range — the one place they are defined.

`TABLES[name].check(df)` verifies a table (columns in order, types, ranges, row count)
before it is written and when it is read back; a table that fails is damaged and is
recomputed, never used. `units(name)` gives a file's units for its manifest, and
`markdown()` renders docs/columns.md (a test fails when the two differ). Units are never
part of a column's name.
"""

# ruff: noqa: E501  (a data file: one column per line reads better than wrapped strings)
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

from . import _core
from .errors import DamagedTable

#: Ranges that depend on the set-up, resolved from the context a check is given.
#: `duration`: the movement's length, s; `horizon`: the pendulum's t_f, s.
Bound = float | str | None


@dataclass(frozen=True)
class Column:
    """One column: its type (`int`, `float`, `bool`, `str`), unit ("1" dimensionless, "—"
    a label or index), meaning and physical range `[lo, hi]` (a bound may name a context
    value such as `"duration"`); `nullable` lets a float be NaN (a text None);
    `choices` lists a text column's values."""

    name: str
    dtype: str
    unit: str
    meaning: str
    lo: Bound = None
    hi: Bound = None
    nullable: bool = False
    choices: tuple[str, ...] | None = None


@dataclass(frozen=True)
class Table:
    """A table's description, columns (in file order) and a note for the docs."""

    name: str
    description: str
    columns: tuple[Column, ...]
    note: str = ""
    #: A column block documented once but repeated per value (sweep fields, statuses).
    open_ended: bool = False

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.columns]

    def column(self, name: str) -> Column:
        for c in self.columns:
            if c.name == name:
                return c
        raise KeyError(f"{self.name} has no column {name!r}")

    def units(self) -> dict[str, str]:
        return {c.name: c.unit for c in self.columns}

    def check(
        self,
        df: Any,
        *,
        rows: int | None = None,
        context: Mapping[str, float] | None = None,
        where: str | None = None,
        extra: Sequence[Column] = (),
    ) -> Any:
        """`df` with its columns in order and typed, or `DamagedTable` saying what is wrong
        (naming `where`, default the table's name). `extra` are columns known only at run
        time (a sweep's fields), placed where the schema says."""
        import numpy as np
        import pandas as pd

        place = where or self.name
        columns = list(self.columns) if not extra else self.with_extra(extra)
        expected = [c.name for c in columns]
        if list(df.columns) != expected:
            missing = [c for c in expected if c not in df.columns]
            unknown = [c for c in df.columns if c not in expected]
            detail = (
                f"lacks {', '.join(missing)}"
                if missing
                else f"has unknown column(s) {', '.join(map(str, unknown))}"
                if unknown
                else "has its columns out of order"
            )
            raise DamagedTable(f"{place} {detail}")
        if rows is not None and len(df) != rows:
            raise DamagedTable(f"{place} has {len(df)} rows; {rows} expected")
        ctx = dict(context or {})
        out = {}
        for c in columns:
            s = df[c.name]
            if c.dtype == "str":
                values = [v if isinstance(v, str) else None for v in s]
                if not c.nullable and any(v is None for v in values):
                    raise DamagedTable(f"{place}: column {c.name} has empty cells")
                if c.choices is not None:
                    bad = sorted({v for v in values if v is not None and v not in c.choices})
                    if bad:
                        raise DamagedTable(
                            f"{place}: column {c.name} holds {bad[0]!r}; expected one of {', '.join(c.choices)}"
                        )
                out[c.name] = pd.Series(values, index=df.index, dtype=object)
                continue
            if c.dtype == "bool":
                if pd.api.types.is_bool_dtype(s):
                    out[c.name] = s.astype(bool)
                    continue
                raise DamagedTable(f"{place}: column {c.name} must hold True/False")
            if not pd.api.types.is_numeric_dtype(s) or pd.api.types.is_bool_dtype(s):
                raise DamagedTable(f"{place}: column {c.name} must hold numbers")
            v = s.to_numpy(dtype=float)
            nan = np.isnan(v)
            if nan.any() and not c.nullable:
                raise DamagedTable(f"{place}: column {c.name} has empty or NaN cells")
            if c.dtype == "int":
                if nan.any() or not np.all(np.isfinite(v)) or not np.all(v == np.round(v)):
                    raise DamagedTable(f"{place}: column {c.name} must hold integers")
                out[c.name] = s.astype("int64")
            else:
                finite = v[~nan]
                if not np.all(np.isfinite(finite)):
                    raise DamagedTable(f"{place}: column {c.name} holds an infinite value")
                out[c.name] = s.astype("float64")
            lo, hi = _bound(c.lo, ctx), _bound(c.hi, ctx)
            ok = v[~nan]
            tol = 1e-9 * max(1.0, abs(lo or 0.0), abs(hi or 0.0))
            if lo is not None and ok.size and ok.min() < lo - tol:
                raise DamagedTable(
                    f"{place}: column {c.name} holds {compact(ok.min())} {c.unit}, below its range {range_text(c, ctx)}"
                )
            if hi is not None and ok.size and ok.max() > hi + tol:
                raise DamagedTable(
                    f"{place}: column {c.name} holds {compact(ok.max())} {c.unit}, above its range {range_text(c, ctx)}"
                )
        return pd.DataFrame(out, index=df.index)

    def with_extra(self, extra: Sequence[Column]) -> list[Column]:
        """The columns with `extra` in place of the `<field path>` placeholder."""
        out: list[Column] = []
        for c in self.columns:
            out.extend(extra) if c.name == "<field path>" else out.append(c)
        return out


def _bound(b: Bound, ctx: Mapping[str, float]) -> float | None:
    if b is None or isinstance(b, float | int):
        return None if b is None else float(b)
    return float(ctx[b]) if b in ctx else None


def range_text(c: Column, ctx: Mapping[str, float] | None = None) -> str:
    """`[lo, hi]` in words, for messages and the docs (`≥ 0`, `[0, duration]`)."""
    ctx = ctx or {}

    def show(b: Bound) -> str:
        if isinstance(b, str):
            return compact(ctx[b]) if b in ctx else b
        return compact(float(b)) if b is not None else ""

    if c.lo is None and c.hi is None:
        return "—"
    if c.hi is None:
        return f"≥ {show(c.lo)}"
    if c.lo is None:
        return f"≤ {show(c.hi)}"
    return f"[{show(c.lo)}, {show(c.hi)}]"


def compact(x: float) -> str:
    """A number in compact form: 4 significant digits, no 300-digit decimals."""
    if isinstance(x, bool) or not isinstance(x, int | float):
        return str(x)
    if isinstance(x, int):
        return str(x) if abs(x) < 10**9 else f"{x:.4g}"
    if not math.isfinite(x):
        return str(x)
    return f"{x:.4g}"


# ---------------------------------------------------------------------- the columns

STATUSES: tuple[str, ...] = tuple(_core.STATUSES)
CONDITIONS: tuple[str, ...] = tuple(_core.CONDITIONS)
CASES: tuple[str, ...] = tuple(_core.PENDULUM_CASES)
MODES = ("open", "gains", "mpc")

_trial = Column("trial", "int", "—", "trial index, from 0", 0)
_movement = Column("movement", "int", "—", "movement index within the trial, from 0", 0)
_status = Column("status", "str", "—", "how the solver ended (see the statuses above)", choices=STATUSES)

MOVEMENT_METRICS = (
    Column("target", "float", "rad", "$q^*$", -math.pi, math.pi),
    Column(
        "q_start",
        "float",
        "rad",
        "joint angle at the movement's start (where the previous movement ended)",
        -10.0,
        10.0,
    ),
    Column(
        "settling_time",
        "float",
        "s",
        "first sample time from which on $\\lvert\\dot q\\rvert < 1\\,\\%\\max\\lvert\\dot q\\rvert$ and $\\lvert\\ddot q\\rvert < 1.5\\,\\%\\max\\lvert\\ddot q\\rvert$ to the end; the duration (1.5 s) if never (censored, MODEL.md §7.2)",
        0.0,
        "duration",
    ),
    Column(
        "settled",
        "bool",
        "—",
        "whether the movement entered its settling band before its end; if not, `settling_time` is the duration (a censored value)",
    ),
    Column(
        "overshoot",
        "float",
        "rad²·s",
        "$\\sum (q_k - q^*)^2\\,\\Delta t$ from first reaching $q^*$ until settling (to the end if never settled); 0 if never reached",
        0.0,
    ),
    Column(
        "E_in",
        "float",
        "J",
        "$\\int (P_\\mathrm{in1} + P_\\mathrm{in2})\\,dt$, signed servo work on the spring (the paper's)",
    ),
    Column(
        "E_in_pos",
        "float",
        "J",
        "$\\int ([P_\\mathrm{in1}]^+ + [P_\\mathrm{in2}]^+)\\,dt$, positive servo work only",
        0.0,
    ),
    Column("E_rege", "float", "J", "$\\int P_\\mathrm{rege}\\,dt$", 0.0),
    Column("final_error", "float", "rad", "$\\lvert q_N - q^*\\rvert$ at the movement's end", 0.0),
    Column("J", "float", "1", "the planning problem's cost of the executed states and controls (MODEL.md §4.6)"),
    Column("iterations", "int", "1", "iLQR forward passes, summed over homotopy stages", 0),
    _status,
    Column(
        "solve_time",
        "float",
        "ms",
        "wall time of the movement's first (full) plan; depends on the machine, not the inputs, as `replan_time_*`",
        0.0,
    ),
    Column(
        "mode",
        "str",
        "—",
        "how the plan was executed: `open` (the paper), `gains` (tracking with the iLQR gains) or `mpc` (re-planning; MODEL.md §7.3)",
        choices=MODES,
    ),
    Column("replans", "int", "1", "warm-started re-plans from the measured state (0 unless `mode` is `mpc`)", 0),
    Column(
        "replan_time_mean", "float", "ms", "mean wall time of a re-plan (0 without re-plans; machine-dependent)", 0.0
    ),
    Column(
        "replan_time_max", "float", "ms", "worst wall time of a re-plan (0 without re-plans; machine-dependent)", 0.0
    ),
    Column(
        "replan_iterations_mean",
        "float",
        "1",
        "mean iLQR iterations of a re-plan (capped by `[execution.mpc] max_iterations`)",
        0.0,
    ),
    Column(
        "replan_failures",
        "int",
        "1",
        "re-plans that ended in a failure status (line search, regularisation, non-finite); reaching the iteration cap is not one",
        0,
    ),
)

#: Columns that depend on the machine's speed, not on the inputs.
TIMING_COLUMNS = ("solve_time", "replan_time_mean", "replan_time_max", "wall_time")

TRIAL_METRICS = (
    Column(
        "settling_time",
        "float",
        "s",
        "mean over the trial's movements (censored at the duration)",
        0.0,
        "duration",
    ),
    Column("settled_share", "float", "1", "share of the trial's movements that settled before their end", 0.0, 1.0),
    Column("overshoot", "float", "rad²·s", "mean over the trial's movements", 0.0),
    Column("E_in", "float", "J", "sum over the trial's movements (signed)"),
    Column("E_in_pos", "float", "J", "sum over the trial's movements (positive servo work)", 0.0),
    Column("E_rege", "float", "J", "sum over the trial's movements", 0.0),
)

#: Table I's statistics, per condition (regendamp.analysis.table1); energies per trial.
TABLE1_METRICS = (
    Column("trials", "int", "1", "number of trials", 0),
    Column("movements", "int", "1", "number of movements", 0),
    Column("settled_share", "float", "1", "share of the movements that settled before their end", 0.0, 1.0),
    Column(
        "settling_time_mean",
        "float",
        "s",
        "mean over trials of the per-trial settling time (unsettled movements count their full duration: a censored mean)",
        0.0,
        "duration",
    ),
    Column("settling_time_std", "float", "s", "sample standard deviation over trials (ddof 1; 0 for one trial)", 0.0),
    Column(
        "overshoot_mean",
        "float",
        "rad²·s",
        "mean over trials of the per-trial overshoot (the report prints it in 1e-2 rad²·s, as the paper)",
        0.0,
    ),
    Column("overshoot_std", "float", "rad²·s", "its standard deviation", 0.0),
    Column(
        "E_in_mean", "float", "J", "mean over trials of the per-trial signed $E_\\mathrm{in}$ (the paper's accounting)"
    ),
    Column("E_in_std", "float", "J", "its standard deviation", 0.0),
    Column(
        "E_in_pos_mean", "float", "J", "mean over trials of the per-trial positive servo work $E_\\mathrm{in,pos}$", 0.0
    ),
    Column("E_in_pos_std", "float", "J", "its standard deviation", 0.0),
    Column("E_rege_mean", "float", "J", "mean over trials of the per-trial $E_\\mathrm{rege}$", 0.0),
    Column("E_rege_std", "float", "J", "its standard deviation", 0.0),
    Column("E_net_mean", "float", "J", "mean over trials of the net energy $E_\\mathrm{in,pos} - E_\\mathrm{rege}$"),
    Column("E_net_std", "float", "J", "its standard deviation", 0.0),
    Column(
        "settling_time_median",
        "float",
        "s",
        "median settling time over movements (robust to the censoring at the duration)",
        0.0,
        "duration",
    ),
    Column(
        "settling_time_settled_mean",
        "float",
        "s",
        "mean settling time of the movements that settled (NaN if none did)",
        0.0,
        "duration",
        nullable=True,
    ),
)

#: A reach study row's statistics (Table I's), in sweep.parquet's order.
REACH_ROW_METRICS = tuple(
    next(c for c in TABLE1_METRICS if c.name == n)
    for n in (
        "trials", "movements", "settled_share", "settling_time_mean", "settling_time_std", "settling_time_median",
        "settling_time_settled_mean", "overshoot_mean", "overshoot_std", "E_in_mean", "E_in_std", "E_in_pos_mean",
        "E_in_pos_std", "E_rege_mean", "E_rege_std", "E_net_mean", "E_net_std",
    )
)  # fmt: skip

_point = Column(
    "point", "int", "—", "point index, from 0, in the order of the design (a grid varies its first field slowest)", 0
)
_field = Column(
    "<field path>",
    "float",
    "as the field",
    'one column per swept field, named by its dotted path (e.g. `damper.circuit.n_d`), in the set-up\'s units (`regendamp show reach --units`); text where the values mix text and numbers (`"linear"`)',
)
_wall = Column(
    "wall_time",
    "float",
    "s",
    "wall time of the run that made the row (a pendulum or circuit-test point: the whole point); depends on the machine, not the inputs",
    0.0,
    nullable=True,
)
_key = Column(
    "settings_key",
    "str",
    "—",
    "the point's settings key: digest of its set-up, the condition, the targets and the core's version; names its cache entry",
)
_error = Column(
    "error",
    "str",
    "—",
    "null, or the error that made the row fail (its metrics are then NaN); the other points go on",
    nullable=True,
)
STATUS_COUNTS = tuple(
    Column(f"status_{s}", "int", "1", f"movements whose plan ended with solver status `{s}`", 0) for s in STATUSES
)


def _nullable(cols: Sequence[Column]) -> tuple[Column, ...]:
    """The same columns, NaN allowed (a study row that failed has no metrics)."""
    return tuple(replace(c, nullable=True) for c in cols)


PENDULUM_METRICS = (
    Column("J", "float", "1", "cost of the executed controls on the exact problem (MODEL.md §3.2)"),
    Column("E", "float", "J", "$\\int k(u_2)(u_1 - q)\\,\\dot q\\,dt$, the actuator's signed work on the link"),
    Column("E_rege", "float", "J", "$\\int P_\\mathrm{rege}\\,dt$, energy delivered to the store", 0.0),
    Column("E_net", "float", "J", "$E - E_\\mathrm{rege}$"),
    Column("eta", "float", "1", "$\\eta = E_\\mathrm{rege}/E$ (a fraction, not %; NaN if $E = 0$)", nullable=True),
    Column("final_error", "float", "rad", "$\\lvert q_N - q^*\\rvert$ at $t_f$", 0.0),
    Column(
        "peak_overshoot",
        "float",
        "rad",
        "largest excursion past the target, $\\max(0, \\max_k (q_k - q^*)\\,\\mathrm{sign}(q^* - q_0))$ (MODEL.md §3.4); not the reaching experiment's rad²·s overshoot",
        0.0,
    ),
    Column(
        "settling_time",
        "float",
        "s",
        "first sample time from which on $\\lvert\\dot q\\rvert$ and $\\lvert\\ddot q\\rvert$ stay within 1 % / 1.5 % of their maxima; $t_f$ if never",
        0.0,
        "horizon",
    ),
    Column(
        "settled",
        "bool",
        "—",
        "whether the movement settled before $t_f$ (if not, `settling_time` is censored at $t_f$)",
    ),
    Column("iterations", "int", "1", "iLQR forward passes, summed over the starts and homotopy stages", 0),
    Column("status", "str", "—", "how the kept (lowest-cost) solve ended", choices=STATUSES),
)
CIRCUIT_METRICS = (
    Column("d_hat_rel_err", "float", "1", "mean over the commands of $\\lvert\\hat d - d\\rvert$ / max $d$", 0.0),
    Column(
        "P0_hat_rel_err", "float", "1", "mean over the commands of $\\lvert\\hat P_0 - P_0\\rvert$ / max $P_0$", 0.0
    ),
    Column(
        "P0_true_rel_err",
        "float",
        "1",
        "mean over the commands of $\\lvert P_{0,\\mathrm{true}} - P_0\\rvert$ / max $P_0$",
        0.0,
    ),
)

_tables = [
    Table(
        "circuit_test.csv",
        "one row per command $u$ (MODEL.md §2)",
        (
            Column("u", "float", "1", "damping command", 0.0, 1.0),
            Column("D_r", "float", "1", "duty cycle of the load switch (eq. D1D2)", 0.0, 1.0),
            Column("D_d", "float", "1", "duty cycle of the short switch", 0.0, 1.0),
            Column("d_theory", "float", "N·m·s/rad", "theory $d(u)$ of the hybrid module, rig gearing $n_d = 20$", 0.0),
            Column("P0_theory", "float", "W·s²/rad²", "theory $P_0(u) = \\alpha\\bar d_2 (D_r - D_d)$", 0.0),
            Column(
                "d_hat_mean",
                "float",
                "N·m·s/rad",
                "mean over repetitions of $\\hat d = n_d^2k_t^2 I_2/(V_{bb} - I_1R_m)$ from the noisy readings",
            ),
            Column(
                "d_hat_std",
                "float",
                "N·m·s/rad",
                "sample standard deviation of $\\hat d$ (ddof 1; 0 for one repetition)",
                0.0,
            ),
            Column(
                "P0_hat_mean",
                "float",
                "W·s²/rad²",
                "mean of $\\hat P_0 = n_d^2k_t^2 I_r^2R_l/(V_{bb} - I_1R_m)^2$ (the paper's estimator; squares an averaged current)",
                0.0,
            ),
            Column("P0_hat_std", "float", "W·s²/rad²", "sample standard deviation of $\\hat P_0$", 0.0),
            Column(
                "P0_true_mean",
                "float",
                "W·s²/rad²",
                "mean of the noise-free $\\langle i_r^2R_l\\rangle/\\langle\\omega\\rangle^2$, the rig's true load power over squared mean speed",
                0.0,
            ),
            Column(
                "omega_mean",
                "float",
                "rad/s",
                "mean over repetitions of the true mean output-shaft speed $\\langle\\omega\\rangle$",
                0.0,
            ),
        ),
    ),
    Table(
        "pendulum.csv",
        "one row per case (MODEL.md §3)",
        (
            Column(
                "case",
                "str",
                "—",
                "`hybrid`, `dynamic`, `regenerative`, `fixed` ($d = \\bar d_2$), `critical` ($k = 100$, $d = 20$)",
                choices=CASES,
            ),
            *PENDULUM_METRICS,
        ),
    ),
    Table(
        "pendulum_traj.csv",
        "one row per case and sample $k = 0 \\dots N$ (long format)",
        (
            Column("case", "str", "—", "as in `pendulum.csv`", choices=CASES),
            Column("t", "float", "s", "$k\\,\\Delta t$", 0.0, "horizon"),
            Column("q", "float", "rad", "joint angle"),
            Column("qdot", "float", "rad/s", "joint speed"),
            Column("u1", "float", "rad", "equilibrium command (fixed at $q^*$)"),
            Column("u2", "float", "1", "stiffness command, $k = \\bar k\\,u_2$", 0.0, 1.0),
            Column(
                "u3",
                "float",
                "1",
                "damping command (ignored by the `fixed` and `critical` cases' fixed damping)",
                0.0,
                1.0,
            ),
            Column("k", "float", "N·m/rad", "stiffness $k(u_2)$", 0.0),
            Column("d", "float", "N·m·s/rad", "damping $d(u_3)$", 0.0),
            Column("P_rege", "float", "W", "regeneration power $P_0(u_3)\\,\\dot q^2$", 0.0),
        ),
        "The controls of the last sample ($k = N$) repeat those of $k = N-1$: the hold is still\nengaged at $t_f$.",
    ),
    Table(
        "pendulum_sweep.csv",
        "hybrid case over $w_4 \\times t_f$ (`--sweep-w4`, and `report`)",
        (
            Column("w4", "float", "1", "weight of the regeneration reward $-w_4 P_\\mathrm{rege}$", 0.0),
            Column("tf", "float", "s", "horizon", 0.0),
            Column("eta", "float", "1", "$E_\\mathrm{rege}/E$", nullable=True),
            Column("E", "float", "J", "actuator work on the link"),
            Column("E_rege", "float", "J", "regenerated energy", 0.0),
            Column("J", "float", "1", "cost of the executed controls"),
            Column("final_error", "float", "rad", "$\\lvert q_N - q^*\\rvert$", 0.0),
            Column("status", "str", "—", "solver status", choices=STATUSES),
        ),
    ),
    Table(
        "targets.csv",
        "one row per target (MODEL.md §5.3)",
        (
            _trial,
            _movement,
            Column("target", "float", "rad", "$q^*$ of that movement", -math.pi, math.pi),
        ),
        "The same file format is what `--targets-file` replays.",
    ),
    Table(
        "reach_C_movements.csv",
        "one row per movement, `C` ∈ {FSFD, FSVD, VSFD, VSVD} (MODEL.md §5.4)",
        (_trial, _movement, *MOVEMENT_METRICS),
    ),
    Table(
        "reach_C_trials.csv",
        "one row per trial (MODEL.md §5.5)",
        (_trial, *TRIAL_METRICS),
    ),
    Table(
        "reach_C_traj.parquet",
        "one row per executed sample $k = 0 \\dots N-1$ of every movement",
        (
            _trial,
            _movement,
            Column(
                "t",
                "float",
                "s",
                "time within the movement, $k\\,\\Delta t$ (the end state, $k = N$, is the next movement's $k = 0$)",
                0.0,
                "duration",
            ),
            Column("q", "float", "rad", "joint angle"),
            Column("qdot", "float", "rad/s", "joint speed"),
            Column("qddot", "float", "rad/s²", "joint acceleration from the dynamics"),
            Column("theta1", "float", "rad", "equilibrium servo angle $\\theta_1$"),
            Column("theta2", "float", "rad", "pretension servo angle $\\theta_2$"),
            Column("u1", "float", "rad", "equilibrium command"),
            Column("u2", "float", "rad", "pretension command"),
            Column("u3", "float", "1", "damping command", 0.0, 1.0),
            Column("d", "float", "N·m·s/rad", "damping $d(u_3)$", 0.0),
            Column("P_rege", "float", "W", "regeneration power $P_0(u_3)\\,\\dot q^2$", 0.0),
            Column(
                "P_in1", "float", "W", "$\\tau_s\\dot\\theta_1$, equilibrium servo's power into the spring (signed)"
            ),
            Column("P_in2", "float", "W", "$F_s r\\dot\\theta_2$, pretension servo's power into the spring (signed)"),
            Column(
                "E_rege_acc",
                "float",
                "J",
                "regenerated energy accumulated within the movement up to $t$ (integrator quadrature, 0 at $t = 0$)",
                0.0,
            ),
        ),
    ),
    Table(
        "table1.csv",
        "one row per condition (MODEL.md §5.5); energies per trial",
        (Column("condition", "str", "—", "FSFD, FSVD, VSFD, VSVD", choices=CONDITIONS), *TABLE1_METRICS),
    ),
    Table(
        "scores.csv",
        "normalised scores, one row per condition (MODEL.md §5.5)",
        (
            Column("condition", "str", "—", "FSFD, FSVD, VSFD, VSVD", choices=CONDITIONS),
            Column(
                "settling",
                "float",
                "1",
                "settling-time score γt: min–max over the conditions' means, best (lowest) = 1",
                0.0,
                1.0,
            ),
            Column("overshoot", "float", "1", "overshoot score γo, lowest = 1", 0.0, 1.0),
            Column(
                "consumption",
                "float",
                "1",
                "consumption score γc on the signed `E_in` (the paper's), lowest = 1",
                0.0,
                1.0,
            ),
            Column("regeneration", "float", "1", "regeneration score γr on `E_rege`, highest = 1", 0.0, 1.0),
            Column("combined", "float", "1", "mean of the four scores above (the paper's combined score)", 0.0, 1.0),
            Column(
                "consumption_pos",
                "float",
                "1",
                "consumption score on the positive servo work `E_in_pos`, lowest = 1",
                0.0,
                1.0,
            ),
            Column("net_energy", "float", "1", "score on the net energy `E_in_pos − E_rege`, lowest = 1", 0.0, 1.0),
            Column(
                "combined_pos",
                "float",
                "1",
                "mean of settling, overshoot, consumption_pos, regeneration and net_energy",
                0.0,
                1.0,
            ),
        ),
        "An axis without spread scores 1 for every condition. VSVD's relative gains are in `report.md` and `report.json`.",
    ),
    Table(
        "sweep.parquet",
        "one row per point × condition of `regendamp sweep` (docs/sweeps.md); energies per trial",
        (
            _point,
            _field,
            Column(
                "condition",
                "str",
                "—",
                "FSFD, FSVD, VSFD, VSVD (a pendulum sweep: the case; a circuit-test sweep: `rig`)",
            ),
            *_nullable(REACH_ROW_METRICS),
            *STATUS_COUNTS,
            _wall,
            _key,
            _error,
        ),
        "A pendulum sweep carries the columns of `pendulum.csv` from `J` to `status` instead of Table I's\nand the status counts; a circuit-test sweep `d_hat_rel_err`, `P0_hat_rel_err` and\n`P0_true_rel_err` (1: mean over the commands of $\\lvert$estimate − theory$\\rvert$ / max theory).\nThe manifest `sweep.json` records the sweep file, the effective settings, the executor and\nevery point's values and settings key.",
        open_ended=True,
    ),
    Table(
        "robustness.parquet",
        "one row per perturbation × execution mode × condition (`regendamp robustness`, MODEL.md §7.3); energies per trial",
        (
            Column(
                "perturbation", "str", "—", "the perturbation's name in the study file (`nominal`: the planning model)"
            ),
            Column("mode", "str", "—", "`open`, `gains` or `mpc`", choices=MODES),
            Column("condition", "str", "—", "FSFD, FSVD, VSFD, VSVD", choices=CONDITIONS),
            Column(
                "final_error_mean",
                "float",
                "rad",
                "mean over trials of the trial's mean final error",
                0.0,
                nullable=True,
            ),
            Column(
                "settling_time_mean",
                "float",
                "s",
                "mean over trials of the trial's mean settling time (censored at the duration)",
                0.0,
                "duration",
                nullable=True,
            ),
            Column(
                "settled_share_mean",
                "float",
                "1",
                "mean over trials of the share of movements that settled",
                0.0,
                1.0,
                nullable=True,
            ),
            Column(
                "overshoot_mean",
                "float",
                "rad²·s",
                "mean over trials of the trial's mean overshoot",
                0.0,
                nullable=True,
            ),
            Column("E_in_mean", "float", "J", "mean over trials of the trial's signed servo work", nullable=True),
            Column(
                "E_in_pos_mean", "float", "J", "mean over trials of the trial's positive servo work", 0.0, nullable=True
            ),
            Column(
                "E_rege_mean", "float", "J", "mean over trials of the trial's regenerated energy", 0.0, nullable=True
            ),
            Column("final_error_std", "float", "rad", "sample standard deviation over trials", 0.0, nullable=True),
            Column("settling_time_std", "float", "s", "sample standard deviation over trials", 0.0, nullable=True),
            Column("settled_share_std", "float", "1", "sample standard deviation over trials", 0.0, nullable=True),
            Column("overshoot_std", "float", "rad²·s", "sample standard deviation over trials", 0.0, nullable=True),
            Column("E_in_std", "float", "J", "sample standard deviation over trials", 0.0, nullable=True),
            Column("E_in_pos_std", "float", "J", "sample standard deviation over trials", 0.0, nullable=True),
            Column("E_rege_std", "float", "J", "sample standard deviation over trials", 0.0, nullable=True),
            Column("trials", "int", "1", "number of trials", 0),
            Column("replans_mean", "float", "1", "mean re-plans per movement (MPC)", 0.0, nullable=True),
            Column("replan_time_max", "float", "ms", "worst re-plan wall time (machine-dependent)", 0.0, nullable=True),
            Column("replan_failures", "int", "1", "re-plans that ended in a failure status, summed", 0),
            Column(
                "unconverged_plans",
                "int",
                "1",
                "first plans that did not converge (or were not the only admissible one)",
                0,
            ),
            _error,
        ),
        "`robustness_movements.parquet` holds every movement: `perturbation`, `mode`, `condition` and the columns of `reach_C_movements.csv`.",
    ),
    Table(
        "robustness_movements.parquet",
        "one row per movement of every perturbation × mode × condition of `regendamp robustness`",
        (
            Column("perturbation", "str", "—", "as in `robustness.parquet`"),
            Column("mode", "str", "—", "as in `robustness.parquet`", choices=MODES),
            Column("condition", "str", "—", "FSFD, FSVD, VSFD, VSVD", choices=CONDITIONS),
            _trial,
            _movement,
            *(c for c in MOVEMENT_METRICS if c.name != "mode"),
        ),
    ),
    Table(
        "Trajectory.to_frame()",
        "`rd.simulate(setup, controls).to_frame()` of a reaching set-up: one row per sample $k = 0 \\dots N$",
        (
            Column("t", "float", "s", "$k\\,\\Delta t$", 0.0),
            Column("q", "float", "rad", "joint angle"),
            Column("qdot", "float", "rad/s", "joint speed"),
            Column("theta1", "float", "rad", "equilibrium servo angle"),
            Column("theta2", "float", "rad", "pretension servo angle"),
            Column("theta1dot", "float", "rad/s", "equilibrium servo speed"),
            Column("theta2dot", "float", "rad/s", "pretension servo speed"),
            Column("u1", "float", "rad", "equilibrium command (the last row repeats the last control)"),
            Column("u2", "float", "rad", "pretension command"),
            Column("u3", "float", "1", "damping command", 0.0, 1.0),
            Column("qddot", "float", "rad/s²", "joint acceleration from the dynamics"),
            Column("spring_force", "float", "N", "$F_s$"),
            Column("spring_torque", "float", "N·m", "$\\tau_s$"),
            Column("stiffness", "float", "N·m/rad", "$k = \\partial\\tau_s/\\partial\\varphi$"),
            Column("spring_energy", "float", "J", "$E_s = \\tfrac12\\kappa(A - D + p)^2$", 0.0),
            Column("d", "float", "N·m·s/rad", "damping $d(u_3)$", 0.0),
            Column("P_rege", "float", "W", "regeneration power", 0.0),
            Column("P_in1", "float", "W", "equilibrium servo's power into the spring (signed)"),
            Column("P_in2", "float", "W", "pretension servo's power into the spring (signed)"),
            Column("P_out", "float", "W", "$\\tau_s\\dot q$, the spring's power into the link"),
            Column("E_in1", "float", "J", "$\\int P_\\mathrm{in1}\\,dt$ from $t = 0$"),
            Column("E_in2", "float", "J", "$\\int P_\\mathrm{in2}\\,dt$"),
            Column("E_in_pos", "float", "J", "$\\int ([P_\\mathrm{in1}]^+ + [P_\\mathrm{in2}]^+)\\,dt$", 0.0),
            Column("E_out", "float", "J", "$\\int P_\\mathrm{out}\\,dt$"),
            Column("E_rege", "float", "J", "$\\int P_\\mathrm{rege}\\,dt$", 0.0),
            Column("E_damper", "float", "J", "$\\int d\\,\\dot q^2\\,dt$, electrical braking", 0.0),
            Column("E_friction", "float", "J", "$\\int b\\,\\dot q^2\\,dt$, joint friction", 0.0),
        ),
        "A pendulum set-up's frame has `t, q, qdot, u1, u2, u3, qddot, stiffness, d, P_rege`, the\nactuator's power on the link `P_actuator` and the energies `E_actuator, E_rege, E_damper,\nE_friction`. Integrals are the integrator's quadrature.",
    ),
]

TABLES: dict[str, Table] = {t.name: t for t in _tables}


def table(name: str) -> Table:
    """The schema of file `name`; per-condition files (`reach_VSVD_movements.csv`) map to
    their `reach_C_…` schema."""
    if name in TABLES:
        return TABLES[name]
    for c in CONDITIONS:
        if name.startswith(f"reach_{c}_"):
            return TABLES[name.replace(f"reach_{c}_", "reach_C_", 1)]
    raise KeyError(f"{name} is not a table regendamp writes")


def units(name: str) -> dict[str, str]:
    """`{column: unit}` of file `name`, for its manifest."""
    return table(name).units()


# ---------------------------------------------------------------------- docs/columns.md

INTRO = """# Column dictionary

Every table the commands write (and the frames the API returns), column by column, in
file order; generated from `python/regendamp/schema.py` (`python -m regendamp.schema >
docs/columns.md`; a test fails when the two differ). Units are SI: rad, rad/s, rad/s²,
N·m/rad (stiffness), N·m·s/rad (damping), W·s²/rad² (regeneration coefficient $P_0$,
power per squared speed), J, W, s, rad²·s; "1" marks a dimensionless number and "—" a
label or index. Planning and re-planning wall times are in ms, and the report prints
Table I's overshoot in 1e-2 rad²·s, as the paper. Units are never part of a column's name.
The *range* is the physical range every value must lie in: a result file holding a value
outside it is treated as damaged and recomputed. Symbols and definitions are those of
[`MODEL.md`](MODEL.md), cited by section.

Status values (`status` columns): `converged`, `iteration_limit`, `line_search_failed`,
`non_finite`, `regularization_limit`, `stopped` (by an API callback) and
`nothing_to_optimise` (every control fixed by its bounds, as in FSFD and the pendulum's
critical case) (MODEL.md §6.3).

A cost `J` is the optimal-control cost of MODEL.md §3.2 / §4.6 evaluated on the executed
states and controls; its unit is the weights' (unit "1" below: the weights carry the
physical units).
"""


@dataclass(frozen=True)
class ManifestKey:
    key: str
    meaning: str
    unit: str = "—"


#: The one manifest schema (regendamp.store): every result unit's `<unit>.json`.
MANIFEST_KEYS: tuple[ManifestKey, ...] = (
    ManifestKey("schema", "`regendamp-manifest/1`: the version of this layout"),
    ManifestKey(
        "unit",
        "the name of the result unit the manifest describes (`circuit_test`, `pendulum`, `targets`, `reach_VSVD`, `summary`, `report`, `sweep`, `robustness`, `energy`)",
    ),
    ManifestKey("command", "the command that wrote it (`report` when the report ran an experiment)"),
    ManifestKey(
        "key",
        "the settings key: a digest of everything that determines the unit's numbers (set-up, conditions, targets, the core's version); a unit is reused only when its key is the one asked for",
    ),
    ManifestKey(
        "inputs",
        "`{unit: key}` of the units it was computed from (a reach condition: the targets; the report: every experiment); when one of them is rewritten with another key, this unit is stale and removed in the same commit",
    ),
    ManifestKey(
        "files",
        "`{file: {sha256, bytes, rows, table}}`: every file of the unit with its checksum (a file that does not match is damaged and recomputed), its row count and its schema in this dictionary",
    ),
    ManifestKey("units", "`{file: {column: unit}}` of every table of the unit, from this dictionary"),
    ManifestKey("setup", "the full set-up (every field) or the study file that made the unit"),
    ManifestKey("seed", "seed of the random numbers (circuit noise, targets); `null` where none is used", "1"),
    ManifestKey(
        "run",
        "how it ran: `jobs` (core threads asked for; 0 = all cores), and for studies `executor`, `workers`, `scheduler`, `chunks`",
    ),
    ManifestKey(
        "details",
        "what the unit adds: solver status counts and resumed trials (reach), cost histories (pendulum), points and errors (studies), findings (report)",
    ),
    ManifestKey("argv", "the command line"),
    ManifestKey("regendamp_version, core_version", "versions of the Python package and of the Rust extension"),
    ManifestKey("build_profile", "build profile of the extension (`release`, `debug`)"),
    ManifestKey("git_sha, git_dirty", "the commit the extension was built from, and whether the tree had changes then"),
    ManifestKey("python, platform, numpy, pandas, matplotlib, pyarrow", "versions of the interpreter and libraries"),
    ManifestKey("started, finished", "ISO 8601 UTC time stamps, to the second"),
)


def markdown() -> str:
    """docs/columns.md."""
    out = [INTRO.rstrip(), ""]
    for t in _tables:
        out += [
            f"## `{t.name}` — {t.description}",
            "",
            "| column | type | unit | range | meaning |",
            "|---|---|---|---|---|",
        ]
        for c in t.columns:
            kind = c.dtype + (" or null" if c.nullable else "")
            out.append(f"| `{c.name}` | {kind} | {c.unit} | {range_text(c)} | {c.meaning} |")
        out += ["", t.note, ""] if t.note else [""]
    out += [
        "## JSON manifests",
        "",
        "Every result unit (a set of files that appear together) has a manifest `<unit>.json`",
        "beside its files, all in one layout (`regendamp.store`):",
        "",
        "| key | unit | meaning |",
        "|---|---|---|",
        *[f"| `{k.key}` | {k.unit} | {k.meaning} |" for k in MANIFEST_KEYS],
        "",
    ]
    return "\n".join(out).rstrip() + "\n"


if __name__ == "__main__":  # pragma: no cover
    print(markdown(), end="")
