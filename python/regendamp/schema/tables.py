"""Every table regendamp writes (and the frames its API returns), column by column: the
data of the schema. One line per column; `docs/columns.md` is rendered from here."""

# ruff: noqa: E501  (a data file: one column per line reads better than wrapped strings)
# fmt: off
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

from .. import _core
from .columns import Column, Table

STATUSES: tuple[str, ...] = tuple(_core.STATUSES)
CONDITIONS: tuple[str, ...] = tuple(_core.CONDITIONS)
CASES: tuple[str, ...] = tuple(_core.PENDULUM_CASES)
MODES = ("open", "gains", "mpc")

_trial = Column("trial", "int", "—", "trial index, from 0", 0)
_movement = Column("movement", "int", "—", "movement index within the trial, from 0", 0)
_status = Column("status", "str", "—", "how the solver ended (see the statuses above)", choices=STATUSES)

MOVEMENT_METRICS = (
    Column("target", "float", "rad", "$q^*$", -math.pi, math.pi),
    Column('q_start', 'float', 'rad', "joint angle at the movement's start (where the previous movement ended)", -10.0, 10.0),
    Column('settling_time', 'float', 's', 'first sample time from which on $\\lvert\\dot q\\rvert < 1\\,\\%\\max\\lvert\\dot q\\rvert$ and $\\lvert\\ddot q\\rvert < 1.5\\,\\%\\max\\lvert\\ddot q\\rvert$ to the end; the duration (1.5 s) if never (censored, MODEL.md §7.2)', 0.0, 'duration'),
    Column('settled', 'bool', '—', 'whether the movement entered its settling band before its end; if not, `settling_time` is the duration (a censored value)'),
    Column('overshoot', 'float', 'rad²·s', '$\\sum (q_k - q^*)^2\\,\\Delta t$ from first reaching $q^*$ until settling (to the end if never settled); 0 if never reached', 0.0),
    Column('E_in', 'float', 'J', "$\\int (P_\\mathrm{in1} + P_\\mathrm{in2})\\,dt$, signed servo work on the spring (the paper's)"),
    Column('E_in_pos', 'float', 'J', '$\\int ([P_\\mathrm{in1}]^+ + [P_\\mathrm{in2}]^+)\\,dt$, positive servo work only', 0.0),
    Column("E_rege", "float", "J", "$\\int P_\\mathrm{rege}\\,dt$", 0.0),
    Column("E_el", "float", "J", "the servos' electrical supply energy $\\int \\sum_i P_{\\mathrm{el},i}\\,dt$ (copper and gear losses included; $[P_{\\mathrm{el},i}]^+$ for a driver that does not regenerate); 0 without `[losses.servo]` (MODEL.md §9)"),
    Column("E_servo_copper", "float", "J", "the servos' copper loss $\\int \\sum_i R_s I_i^2\\,dt$; 0 without `[losses.servo]`", 0.0),
    Column("E_servo_gear", "float", "J", "the servos' gearhead loss; 0 without `[losses.servo]`", 0.0),
    Column("E_servo_driver", "float", "J", "what a servo driver that does not regenerate burns of the power the spring drives back, $\\int \\sum_i ([P_{\\mathrm{el},i}]^+ - P_{\\mathrm{el},i})\\,dt$", 0.0),
    Column("E_damper_gear", "float", "J", "the damper gearbox's loss $\\int (1-\\eta_g) P_\\mathrm{damper}\\,dt$; 0 without `[losses] gear_efficiency`", 0.0),
    Column("E_coulomb", "float", "J", "Coulomb friction of the link and the damper rotor; 0 without `[losses.coulomb]`", 0.0),
    Column("E_rectifier", "float", "J", "the rectifier diodes' loss $\\int 2 V_D \\lvert I\\rvert (D_r - D_d)\\,dt$; 0 without `[losses.storage]`", 0.0),
    Column("E_charging", "float", "J", "the store's charging loss $\\int (1-\\eta_c) V_s \\lvert I\\rvert (D_r - D_d)\\,dt$; 0 without `[losses.storage]`", 0.0),
    Column("F_s_sq", "float", "N²·s", "$\\sum_k F_s(x_k)^2\\,\\Delta t$, the spring force the servos hold, in the quadrature of the paper's consumption proxy $w_2 F_s^2$; servo losses that grow with torque (copper, gears) grow with it, which `E_in_pos` does not see", 0.0),
    Column("tau_s_sq", "float", "N²·m²·s", "$\\sum_k \\tau_s(x_k)^2\\,\\Delta t$, the spring torque on the equilibrium servo, likewise", 0.0),
    Column("arrival_band", "float", "rad", "the arrival band $\\max(b_\\mathrm{rel}\\lvert q^* - q_0\\rvert, b_\\mathrm{abs})$ (`[metrics] band_rel`, `band_abs`; MODEL.md §5.4)", 0.0),
    Column("arrival_time", "float", "s", "first sample time from which on $\\lvert q - q^*\\rvert$ stays within the arrival band to the end; the duration if never (censored, like `settling_time`)", 0.0, "duration"),
    Column("arrived", "bool", "—", "whether the movement entered its arrival band before its end and stayed in it (position-aware, beside the paper's `settled`)"),
    Column("overshoot_arrived", "float", "rad²·s", "the paper's overshoot of a movement that arrived; NaN (not 0) for one that never did", 0.0, nullable=True),
    Column("final_error", "float", "rad", "$\\lvert q_N - q^*\\rvert$ at the movement's end", 0.0),
    Column("qdot_end", "float", "rad/s", "joint speed at the movement's end (handed to the next movement)"),
    Column("theta1dot_end", "float", "rad/s", "equilibrium servo's speed at the end (MODEL.md §6.2: the free last control)"),
    Column("theta2dot_end", "float", "rad/s", "pretension servo's speed at the end"),
    Column("du1_end", "float", "rad", "the last command jump $\\lvert u_{1,N-1} - u_{1,N-2}\\rvert$", 0.0),
    Column("J", "float", "1", "the planning problem's cost of the executed states and controls (MODEL.md §4.6)"),
    Column("iterations", "int", "1", "iLQR forward passes, summed over homotopy stages", 0),
    _status,
    Column('solve_time', 'float', 'ms', "wall time of the movement's first (full) plan; depends on the machine, not the inputs, as `replan_time_*`", 0.0),
    Column('mode', 'str', '—', 'how the plan was executed: `open` (the paper), `gains` (tracking with the iLQR gains) or `mpc` (re-planning; MODEL.md §7.3)', choices=MODES),
    Column("replans", "int", "1", "warm-started re-plans from the measured state (0 unless `mode` is `mpc`)", 0),
    Column('replan_time_mean', 'float', 'ms', 'mean wall time of a re-plan (0 without re-plans; machine-dependent)', 0.0),
    Column('replan_time_max', 'float', 'ms', 'worst wall time of a re-plan (0 without re-plans; machine-dependent)', 0.0),
    Column('replan_iterations_mean', 'float', '1', 'mean iLQR iterations of a re-plan (capped by `[execution.mpc] max_iterations`)', 0.0),
    Column('replan_failures', 'int', '1', 're-plans that ended in a failure status (line search, regularisation, non-finite); reaching the iteration cap is not one', 0),
)

#: Columns that depend on the machine's speed, not on the inputs.
TIMING_COLUMNS = ("solve_time", "replan_time_mean", "replan_time_max", "wall_time")

TRIAL_METRICS = (
    Column('settling_time', 'float', 's', "mean over the trial's movements (censored at the duration)", 0.0, 'duration'),
    Column("settled_share", "float", "1", "share of the trial's movements that settled before their end", 0.0, 1.0),
    Column("overshoot", "float", "rad²·s", "mean over the trial's movements", 0.0),
    Column("arrival_time", "float", "s", "mean arrival time over the trial's movements (censored at the duration)", 0.0, "duration"),
    Column("arrived_share", "float", "1", "share of the trial's movements that arrived in their band", 0.0, 1.0),
    Column("overshoot_arrived", "float", "rad²·s", "mean overshoot of the trial's movements that arrived (NaN if none did)", 0.0, nullable=True),
    Column("final_error", "float", "rad", "mean final error over the trial's movements", 0.0),
    Column("E_in", "float", "J", "sum over the trial's movements (signed)"),
    Column("E_in_pos", "float", "J", "sum over the trial's movements (positive servo work)", 0.0),
    Column("E_rege", "float", "J", "sum over the trial's movements", 0.0),
    Column("F_s_sq", "float", "N²·s", "sum over the trial's movements of the held spring force's square", 0.0),
    Column("tau_s_sq", "float", "N²·m²·s", "sum over the trial's movements of the held spring torque's square", 0.0),
)

#: The energies offered per movement beside per trial: (name, meaning, lower bound).
_PER_MOVEMENT = (
    ("E_in", "signed servo work", None),
    ("E_in_pos", "positive servo work", 0.0),
    ("E_rege", "regenerated energy", 0.0),
    ("E_net", "net energy $E_\\mathrm{in,pos} - E_\\mathrm{rege}$", None),
)
#: Their names, in table order.
PER_MOVEMENT = tuple(f"{e}_per_movement" for e, _, _ in _PER_MOVEMENT)

#: Table I's statistics, per condition (regendamp.analysis.table1); energies per trial.
TABLE1_METRICS = (
    Column("trials", "int", "1", "number of trials", 0),
    Column("movements", "int", "1", "number of movements", 0),
    Column("settled_share", "float", "1", "share of the movements that settled before their end", 0.0, 1.0),
    Column('settling_time_mean', 'float', 's', 'mean over trials of the per-trial settling time (unsettled movements count their full duration: a censored mean)', 0.0, 'duration'),
    Column("settling_time_std", "float", "s", "sample standard deviation over trials (ddof 1; 0 for one trial)", 0.0),
    Column('overshoot_mean', 'float', 'rad²·s', 'mean over trials of the per-trial overshoot (the report prints it in 1e-2 rad²·s, as the paper)', 0.0),
    Column("overshoot_std", "float", "rad²·s", "its standard deviation", 0.0),
    Column('E_in_mean', 'float', 'J', "mean over trials of the per-trial signed $E_\\mathrm{in}$ (the paper's accounting)"),
    Column("E_in_std", "float", "J", "its standard deviation", 0.0),
    Column('E_in_pos_mean', 'float', 'J', 'mean over trials of the per-trial positive servo work $E_\\mathrm{in,pos}$', 0.0),
    Column("E_in_pos_std", "float", "J", "its standard deviation", 0.0),
    Column("E_rege_mean", "float", "J", "mean over trials of the per-trial $E_\\mathrm{rege}$", 0.0),
    Column("E_rege_std", "float", "J", "its standard deviation", 0.0),
    Column("E_net_mean", "float", "J", "mean over trials of the net energy $E_\\mathrm{in,pos} - E_\\mathrm{rege}$"),
    Column("E_net_std", "float", "J", "its standard deviation", 0.0),
    *(
        Column(f"{e}_per_movement", "float", "J", f"{what} per movement: the sum over every trial's movements divided by their number (`{e}_mean` is per trial, so it grows with `--targets`)", lo)
        for e, what, lo in _PER_MOVEMENT
    ),
    Column('settling_time_median', 'float', 's', 'median settling time over movements (robust to the censoring at the duration)', 0.0, 'duration'),
    Column('settling_time_settled_mean', 'float', 's', 'mean settling time of the movements that settled (NaN if none did)', 0.0, 'duration', nullable=True),
    Column("arrived_share", "float", "1", "share of the movements that arrived in their band (position-aware)", 0.0, 1.0),
    Column("arrival_time_mean", "float", "s", "mean over trials of the per-trial arrival time (censored at the duration)", 0.0, "duration"),
    Column("arrival_time_std", "float", "s", "its standard deviation", 0.0),
    Column("overshoot_arrived_mean", "float", "rad²·s", "mean over trials of the per-trial overshoot of the movements that arrived (NaN if none arrived)", 0.0, nullable=True),
    Column("overshoot_arrived_std", "float", "rad²·s", "its standard deviation (NaN if fewer than two trials have arrived movements)", 0.0, nullable=True),
    Column("final_error_mean", "float", "rad", "mean over trials of the per-trial mean final error", 0.0),
    Column("final_error_std", "float", "rad", "its standard deviation", 0.0),
    Column("unconverged", "int", "1", "movements whose plan did not converge (status other than `converged` or `nothing_to_optimise`)", 0),
)

#: A reach study row's statistics (Table I's), in sweep.parquet's order.
REACH_ROW_METRICS = tuple(
    next(c for c in TABLE1_METRICS if c.name == n)
    for n in (
        "trials", "movements", "settled_share", "settling_time_mean", "settling_time_std", "settling_time_median",
        "settling_time_settled_mean", "overshoot_mean", "overshoot_std", "E_in_mean", "E_in_std", "E_in_pos_mean",
        "E_in_pos_std", "E_rege_mean", "E_rege_std", "E_net_mean", "E_net_std", *PER_MOVEMENT, "arrived_share", "arrival_time_mean",
        "arrival_time_std", "overshoot_arrived_mean", "overshoot_arrived_std", "final_error_mean", "final_error_std",
        "unconverged",
    )
)  # fmt: skip

_point = Column('point', 'int', '—', 'point index, from 0, in the order of the design (a grid varies its first field slowest)', 0)
_field = Column('<field path>', 'float', 'as the field', 'one column per swept field, named by its dotted path (e.g. `damper.circuit.n_d`), in the set-up\'s units (`regendamp show reach --units`); text where the values mix text and numbers (`"linear"`)')
_wall = Column('wall_time', 'float', 's', 'wall time of the run that made the row (a pendulum or circuit-test point: the whole point); depends on the machine, not the inputs', 0.0, nullable=True)
_key = Column('settings_key', 'str', '—', "the point's settings key: digest of its set-up, the condition, the targets and the core's version; names its cache entry")
_error = Column('error', 'str', '—', 'null, or the error that made the row fail (its metrics are then NaN); the other points go on', nullable=True)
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
    Column('peak_overshoot', 'float', 'rad', "largest excursion past the target, $\\max(0, \\max_k (q_k - q^*)\\,\\mathrm{sign}(q^* - q_0))$ (MODEL.md §3.4); not the reaching experiment's rad²·s overshoot", 0.0),
    Column('settling_time', 'float', 's', 'first sample time from which on $\\lvert\\dot q\\rvert$ and $\\lvert\\ddot q\\rvert$ stay within 1 % / 1.5 % of their maxima; $t_f$ if never', 0.0, 'horizon'),
    Column('settled', 'bool', '—', 'whether the movement settled before $t_f$ (if not, `settling_time` is censored at $t_f$)'),
    Column("iterations", "int", "1", "iLQR forward passes, summed over the starts and homotopy stages", 0),
    Column("status", "str", "—", "how the kept (lowest-cost) solve ended", choices=STATUSES),
)
CIRCUIT_METRICS = (
    Column("d_hat_rel_err", "float", "1", "mean over the commands of $\\lvert\\hat d - d\\rvert$ / max $d$", 0.0),
    Column('P0_hat_rel_err', 'float', '1', 'mean over the commands of $\\lvert\\hat P_0 - P_0\\rvert$ / max $P_0$', 0.0),
    Column('P0_true_rel_err', 'float', '1', 'mean over the commands of $\\lvert P_{0,\\mathrm{true}} - P_0\\rvert$ / max $P_0$', 0.0),
)

#: A reach study's per-trial table (the labels, open-ended, as in the study's own table).
_STUDY_TRIALS = (
            Column("point", "int", "—", "the study's point (as in the study's table)", 0),
            Column("<labels>", "str", "—", "the point's labels, as in the study's table (swept fields; part, variant, perturbation, mode, weight)"),
            Column("condition", "str", "—", "FSFD, FSVD, VSFD, VSVD", choices=CONDITIONS),
            _trial,
            *TRIAL_METRICS,
)
#: A paired comparison (regendamp.comparisons.Comparison.row).
_COMPARISONS = (
            Column("context", "str", "—", "where the comparison is made (the plant and mode, the variant, the design point)"),
            Column("metric", "str", "—", "the compared per-trial metric (`E_net`: `E_in_pos − E_rege`)"),
            Column("unit", "str", "—", "the metric's unit (energies per trial)"),
            Column("a", "str", "—", "the arm the claim is about"),
            Column("b", "str", "—", "the arm it is compared with"),
            Column("claim", "str", "—", "that a's metric is `lower` or `higher` than b's", choices=("lower", "higher")),
            Column("n", "int", "1", "trials paired (both arms finite)", 0),
            Column("mean_a", "float", "unit", "a's mean over the trials", nullable=True),
            Column("mean_b", "float", "unit", "b's mean over the trials", nullable=True),
            Column("difference", "float", "unit", "mean over trials of a − b (the same targets)", nullable=True),
            Column("low", "float", "unit", "lower end of its 95 % interval", nullable=True),
            Column("high", "float", "unit", "upper end of its 95 % interval", nullable=True),
            Column("margin", "float", "unit", "the practical margin: a difference within ±margin is a tie", 0.0, nullable=True),
            Column("method", "str", "—", "`bootstrap-BCa` (≥ 10 trials, seeded), `t` (fewer), `constant` (identical differences), `none`"),
            Column("verdict", "str", "—", "`holds` (the interval on the claimed side of 0, beyond the margin), `fails` (on the other side), `tie`", choices=("holds", "tie", "fails")),
            Column("relative", "float", "1", "difference / |mean_b|", nullable=True),
            Column("relative_low", "float", "1", "low / |mean_b|", nullable=True),
            Column("relative_high", "float", "1", "high / |mean_b|", nullable=True),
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
            Column('d_hat_mean', 'float', 'N·m·s/rad', 'mean over repetitions of $\\hat d = n_d^2k_t^2 I_2/(V_{bb} - I_1R_m)$ from the noisy readings'),
            Column('d_hat_std', 'float', 'N·m·s/rad', 'sample standard deviation of $\\hat d$ (ddof 1; 0 for one repetition)', 0.0),
            Column('P0_hat_mean', 'float', 'W·s²/rad²', "mean of $\\hat P_0 = n_d^2k_t^2 I_r^2R_l/(V_{bb} - I_1R_m)^2$ (the paper's estimator; squares an averaged current)", 0.0),
            Column("P0_hat_std", "float", "W·s²/rad²", "sample standard deviation of $\\hat P_0$", 0.0),
            Column('P0_true_mean', 'float', 'W·s²/rad²', "mean of the noise-free $\\langle i_r^2R_l\\rangle/\\langle\\omega\\rangle^2$, the rig's true load power over squared mean speed", 0.0),
            Column('omega_mean', 'float', 'rad/s', 'mean over repetitions of the true mean output-shaft speed $\\langle\\omega\\rangle$', 0.0),
        ),
    ),
    Table(
        "pendulum.csv",
        "one row per case (MODEL.md §3)",
        (
            Column('case', 'str', '—', '`hybrid`, `dynamic`, `regenerative`, `fixed` ($d = \\bar d_2$), `critical` ($k = 100$, $d = 20$)', choices=CASES),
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
            Column('u3', 'float', '1', "damping command (ignored by the `fixed` and `critical` cases' fixed damping)", 0.0, 1.0),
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
            Column('t', 'float', 's', "time within the movement, $k\\,\\Delta t$ (the end state, $k = N$, is the next movement's $k = 0$)", 0.0, 'duration'),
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
            Column('P_in1', 'float', 'W', "$\\tau_s\\dot\\theta_1$, equilibrium servo's power into the spring (signed)"),
            Column("P_in2", "float", "W", "$F_s r\\dot\\theta_2$, pretension servo's power into the spring (signed)"),
            Column('E_rege_acc', 'float', 'J', 'regenerated energy accumulated within the movement up to $t$ (integrator quadrature, 0 at $t = 0$)', 0.0),
        ),
    ),
    Table(
        "table1.csv",
        "one row per condition (MODEL.md §5.5); energies per trial (`_mean`, `_std`) and per movement (`_per_movement`)",
        (Column("condition", "str", "—", "FSFD, FSVD, VSFD, VSVD", choices=CONDITIONS), *TABLE1_METRICS),
    ),
    Table(
        "scores.csv",
        "normalised scores, one row per condition (MODEL.md §5.5)",
        (
            Column("condition", "str", "—", "FSFD, FSVD, VSFD, VSVD", choices=CONDITIONS),
            Column('settling', 'float', '1', "settling-time score γt: min–max over the conditions' means, best (lowest) = 1", 0.0, 1.0),
            Column("overshoot", "float", "1", "overshoot score γo, lowest = 1", 0.0, 1.0),
            Column('consumption', 'float', '1', "consumption score γc on the signed `E_in` (the paper's), lowest = 1", 0.0, 1.0),
            Column("regeneration", "float", "1", "regeneration score γr on `E_rege`, highest = 1", 0.0, 1.0),
            Column("combined", "float", "1", "mean of the four scores above (the paper's combined score)", 0.0, 1.0),
            Column('consumption_pos', 'float', '1', 'consumption score on the positive servo work `E_in_pos`, lowest = 1', 0.0, 1.0),
            Column("net_energy", "float", "1", "score on the net energy `E_in_pos − E_rege`, lowest = 1", 0.0, 1.0),
            Column('combined_pos', 'float', '1', 'mean of settling, overshoot, consumption_pos, regeneration and net_energy', 0.0, 1.0),
        ),
        "An axis without spread scores 1 for every condition. VSVD's relative gains are in `report.md` and `report.json`.",
    ),
    Table(
        "sweep.parquet",
        "one row per point × condition of `regendamp sweep` (docs/sweeps.md); energies per trial (`_mean`, `_std`) and per movement (`_per_movement`)",
        (
            _point,
            _field,
            Column('condition', 'str', '—', 'FSFD, FSVD, VSFD, VSVD (a pendulum sweep: the case; a circuit-test sweep: `rig`)'),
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
        "energy.parquet",
        "one row per point × condition of `regendamp energy` (MODEL.md §7.5): every cost variant × perturbation × mode (`part` = `variants`) and every trade-off weight (`tradeoff`); energies per trial (`_mean`, `_std`) and per movement (`_per_movement`)",
        (
            _point,
            Column("part", "str", "—", "`variants` (every variant × plant × mode) or `tradeoff` (the weight sweep)", choices=("variants", "tradeoff")),
            Column("variant", "str", "—", "the cost variant (experiments/variants/)"),
            Column("perturbation", "str", "—", "the executed plant's perturbation (`nominal`: the planning model)"),
            Column("mode", "str", "—", "the execution mode", choices=MODES),
            Column("weight", "float", "1/J", "the trade-off's energy weight (NaN in the `variants` part)", 0.0, nullable=True),
            Column("condition", "str", "—", "FSFD, FSVD, VSFD, VSVD", choices=CONDITIONS),
            *_nullable(REACH_ROW_METRICS),
            *STATUS_COUNTS,
            _wall,
            _key,
            _error,
        ),
        "The manifest `energy.json` records the study file, the effective settings and the base set-up.",
    ),
    Table(
        "robustness.parquet",
        "one row per perturbation × execution mode × condition (`regendamp robustness`, MODEL.md §7.3); energies per trial (`_mean`, `_std`) and per movement (`_per_movement`)",
        (
            Column('perturbation', 'str', '—', "the perturbation's name in the study file (`nominal`: the planning model)"),
            Column("mode", "str", "—", "`open`, `gains` or `mpc`", choices=MODES),
            Column("condition", "str", "—", "FSFD, FSVD, VSFD, VSVD", choices=CONDITIONS),
            Column("trials", "int", "1", "number of trials", 0),
            Column("movements", "int", "1", "number of movements", 0),
            Column('final_error_mean', 'float', 'rad', "mean over trials of the trial's mean final error", 0.0, nullable=True),
            Column("final_error_std", "float", "rad", "its standard deviation over trials", 0.0, nullable=True),
            Column('settled_share', 'float', '1', 'share of the movements that settled before their end (as in Table I; every trial has as many movements, so also the mean over trials of the trial\'s share)', 0.0, 1.0, nullable=True),
            Column("settled_share_std", "float", "1", "standard deviation over trials of the trial's settled share", 0.0, nullable=True),
            Column('settling_time_mean', 'float', 's', "mean over trials of the trial's mean settling time (censored at the duration)", 0.0, 'duration', nullable=True),
            Column("settling_time_std", "float", "s", "its standard deviation over trials", 0.0, nullable=True),
            Column('overshoot_mean', 'float', 'rad²·s', "mean over trials of the trial's mean overshoot", 0.0, nullable=True),
            Column("overshoot_std", "float", "rad²·s", "its standard deviation over trials", 0.0, nullable=True),
            Column('arrived_share', 'float', '1', 'share of the movements that arrived in their band (as in Table I; also the mean over trials of the trial\'s share)', 0.0, 1.0, nullable=True),
            Column("arrived_share_std", "float", "1", "standard deviation over trials of the trial's arrived share", 0.0, nullable=True),
            Column('arrival_time_mean', 'float', 's', "mean over trials of the trial's mean arrival time (censored at the duration)", 0.0, 'duration', nullable=True),
            Column("arrival_time_std", "float", "s", "its standard deviation over trials", 0.0, nullable=True),
            Column('overshoot_arrived_mean', 'float', 'rad²·s', "mean over the trials with an arrived movement of the arrived movements' mean overshoot", 0.0, nullable=True),
            Column("overshoot_arrived_std", "float", "rad²·s", "its standard deviation over the trials with an arrived movement", 0.0, nullable=True),
            Column("E_in_mean", "float", "J", "mean over trials of the trial's signed servo work (per trial)", nullable=True),
            Column("E_in_std", "float", "J", "its standard deviation over trials", nullable=True),
            Column('E_in_pos_mean', 'float', 'J', "mean over trials of the trial's positive servo work (per trial)", 0.0, nullable=True),
            Column("E_in_pos_std", "float", "J", "its standard deviation over trials", 0.0, nullable=True),
            Column('E_rege_mean', 'float', 'J', "mean over trials of the trial's regenerated energy (per trial)", 0.0, nullable=True),
            Column("E_rege_std", "float", "J", "its standard deviation over trials", 0.0, nullable=True),
            Column("E_net_mean", "float", "J", "mean over trials of the trial's net energy $E_\\mathrm{in,pos} - E_\\mathrm{rege}$ (per trial)", nullable=True),
            Column("E_net_std", "float", "J", "its standard deviation over trials", 0.0, nullable=True),
            *_nullable([c for c in TABLE1_METRICS if c.name in PER_MOVEMENT]),
            Column("replans_mean", "float", "1", "mean re-plans per movement (MPC)", 0.0, nullable=True),
            Column("replan_time_max", "float", "ms", "worst re-plan wall time (machine-dependent)", 0.0, nullable=True),
            Column("replan_failures", "int", "1", "re-plans that ended in a failure status, summed", 0),
            Column("unconverged", "int", "1", "movements whose first plan did not converge (status other than `converged` or `nothing_to_optimise`), as in Table I", 0),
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
    *(
        Table(
            name,
            f"one row per trial of every point × condition of {what}: what its comparisons pair",
            _STUDY_TRIALS,
            "Every point replays the same trials (the same targets), so two points' rows of one trial and condition pair up.",
            open_ended=True,
        )
        for name, what in (
            ("sweep_trials.parquet", "`regendamp sweep` (a reach sweep)"),
            ("energy_trials.parquet", "`regendamp energy`"),
            (
                "sweep_holdout.parquet",
                "a reach sweep's chosen designs rerun on held-out targets (the sweep's seed + 1): the best arrival "
                "time and net energy, and the reference design (the base's values of the swept fields) as point 0",
            ),
        )
    ),
    *(
        Table(
            name,
            f"one row per paired comparison behind the findings of {what} (regendamp.comparisons)",
            _COMPARISONS,
            "Columns in unit `unit` are in the row's `unit`.",
        )
        for name, what in (
            ("comparisons.csv", "`regendamp report` (report.md)"),
            ("robustness_comparisons.csv", "`regendamp robustness` (robustness.md)"),
            ("energy_comparisons.csv", "`regendamp energy` (energy.md)"),
            ("sweep_comparisons.csv", "`regendamp sweep` (sweep.md): each best point against every point, the reference design and, held out, the reference again"),
        )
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
            Column("E_el", "float", "J", "the servos' supply energy (0 without `[losses.servo]`; MODEL.md §9)"),
            Column("E_servo_copper", "float", "J", "the servos' copper loss", 0.0),
            Column("E_servo_gear", "float", "J", "the servos' gearhead loss", 0.0),
            Column("E_servo_driver", "float", "J", "what a driver that does not regenerate burns", 0.0),
            Column("E_damper_gear", "float", "J", "the damper gearbox's loss", 0.0),
            Column("E_coulomb", "float", "J", "Coulomb friction (link and damper rotor)", 0.0),
            Column("E_rectifier", "float", "J", "the rectifier diodes' loss", 0.0),
            Column("E_charging", "float", "J", "the store's charging loss", 0.0),
            Column("E_circuit_copper", "float", "J", "the damper circuit's resistive loss: what reaches the generator less the store, diodes and charging", 0.0),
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
# fmt: on
