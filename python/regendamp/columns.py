"""The column dictionary: every column of every table regendamp writes, with its unit
and meaning. The one source of units: docs/columns.md is generated from it
(`python -m regendamp.columns > docs/columns.md`; a test keeps the two in step) and every
manifest carries its files' units from here."""

# ruff: noqa: E501  (a data file: one column per line reads better than wrapped strings)
from __future__ import annotations

#: (file, description, [(column, unit, meaning)], note)
FILES: list[tuple[str, str, list[tuple[str, str, str]], str]] = [
    (
        "circuit_test.csv",
        "one row per command $u$ (MODEL.md §2)",
        [
            ("u", "1", "damping command"),
            ("D_r", "1", "duty cycle of the load switch (eq. D1D2)"),
            ("D_d", "1", "duty cycle of the short switch"),
            ("d_theory", "N·m·s/rad", "theory $d(u)$ of the hybrid module, rig gearing $n_d = 20$"),
            ("P0_theory", "W·s²/rad²", "theory $P_0(u) = \\alpha\\bar d_2 (D_r - D_d)$"),
            (
                "d_hat_mean",
                "N·m·s/rad",
                "mean over repetitions of $\\hat d = n_d^2k_t^2 I_2/(V_{bb} - I_1R_m)$ from the noisy readings",
            ),
            ("d_hat_std", "N·m·s/rad", "sample standard deviation of $\\hat d$ (ddof 1; 0 for one repetition)"),
            (
                "P0_hat_mean",
                "W·s²/rad²",
                "mean of $\\hat P_0 = n_d^2k_t^2 I_r^2R_l/(V_{bb} - I_1R_m)^2$ (the paper's estimator; squares an averaged current)",
            ),
            ("P0_hat_std", "W·s²/rad²", "sample standard deviation of $\\hat P_0$"),
            (
                "P0_true_mean",
                "W·s²/rad²",
                "mean of the noise-free $\\langle i_r^2R_l\\rangle/\\langle\\omega\\rangle^2$, the rig's true load power over squared mean speed",
            ),
            (
                "omega_mean",
                "rad/s",
                "mean over repetitions of the true mean output-shaft speed $\\langle\\omega\\rangle$",
            ),
        ],
        "",
    ),
    (
        "pendulum.csv",
        "one row per case (MODEL.md §3)",
        [
            (
                "case",
                "—",
                "`hybrid`, `dynamic`, `regenerative`, `fixed` ($d = \\bar d_2$), `critical` ($k = 100$, $d = 20$)",
            ),
            ("J", "1", "cost of the executed controls on the exact problem (MODEL.md §3.2)"),
            ("E", "J", "$\\int k(u_2)(u_1 - q)\\,\\dot q\\,dt$, the actuator's signed work on the link"),
            ("E_rege", "J", "$\\int P_\\mathrm{rege}\\,dt$, energy delivered to the store"),
            ("E_net", "J", "$E - E_\\mathrm{rege}$"),
            ("eta", "1", "$\\eta = E_\\mathrm{rege}/E$ (a fraction, not %; NaN if $E = 0$)"),
            ("final_error", "rad", "$\\lvert q_N - q^*\\rvert$ at $t_f$"),
            (
                "peak_overshoot",
                "rad",
                "largest excursion past the target, $\\max(0, \\max_k (q_k - q^*)\\,\\mathrm{sign}(q^* - q_0))$ (MODEL.md §3.4); not the reaching experiment's rad²·s overshoot",
            ),
            (
                "settling_time",
                "s",
                "first sample time from which on $\\lvert\\dot q\\rvert$ and $\\lvert\\ddot q\\rvert$ stay within 1 % / 1.5 % of their maxima; $t_f$ if never",
            ),
            (
                "settled",
                "—",
                "whether the movement settled before $t_f$ (if not, `settling_time` is censored at $t_f$)",
            ),
            ("iterations", "1", "iLQR forward passes, summed over the starts and homotopy stages"),
            ("status", "—", "how the kept (lowest-cost) solve ended"),
        ],
        "The column was called `overshoot` before; it is `peak_overshoot` (rad).",
    ),
    (
        "pendulum_traj.csv",
        "one row per case and sample $k = 0 \\dots N$ (long format)",
        [
            ("case", "—", "as in `pendulum.csv`"),
            ("t", "s", "$k\\,\\Delta t$"),
            ("q", "rad", "joint angle"),
            ("qdot", "rad/s", "joint speed"),
            ("u1", "rad", "equilibrium command (fixed at $q^*$)"),
            ("u2", "1", "stiffness command, $k = \\bar k\\,u_2$"),
            ("u3", "1", "damping command (ignored by the `fixed` and `critical` cases' fixed damping)"),
            ("k", "N·m/rad", "stiffness $k(u_2)$"),
            ("d", "N·m·s/rad", "damping $d(u_3)$"),
            ("P_rege", "W", "regeneration power $P_0(u_3)\\,\\dot q^2$"),
        ],
        "The controls of the last sample ($k = N$) repeat those of $k = N-1$: the hold is still\nengaged at $t_f$.",
    ),
    (
        "pendulum_sweep.csv",
        "hybrid case over $w_4 \\times t_f$ (`--sweep-w4`, and `report`)",
        [
            ("w4", "1", "weight of the regeneration reward $-w_4 P_\\mathrm{rege}$"),
            ("tf", "s", "horizon"),
            ("eta", "1", "$E_\\mathrm{rege}/E$"),
            ("E", "J", "actuator work on the link"),
            ("E_rege", "J", "regenerated energy"),
            ("J", "1", "cost of the executed controls"),
            ("final_error", "rad", "$\\lvert q_N - q^*\\rvert$"),
            ("status", "—", "solver status"),
        ],
        "",
    ),
    (
        "targets.csv",
        "one row per target (MODEL.md §5.3)",
        [
            ("trial", "—", "trial index, from 0"),
            ("movement", "—", "movement index within the trial, from 0"),
            ("target", "rad", "$q^*$ of that movement"),
        ],
        "The same file format is what `--targets-file` replays.",
    ),
    (
        "reach_C_movements.csv",
        "one row per movement, `C` ∈ {FSFD, FSVD, VSFD, VSVD} (MODEL.md §5.4)",
        [
            ("trial", "—", "trial index"),
            ("movement", "—", "movement index within the trial"),
            ("target", "rad", "$q^*$"),
            ("q_start", "rad", "joint angle at the movement's start (where the previous movement ended)"),
            (
                "settling_time",
                "s",
                "first sample time from which on $\\lvert\\dot q\\rvert < 1\\,\\%\\max\\lvert\\dot q\\rvert$ and $\\lvert\\ddot q\\rvert < 1.5\\,\\%\\max\\lvert\\ddot q\\rvert$ to the end; the duration (1.5 s) if never (censored, MODEL.md §7.2)",
            ),
            (
                "settled",
                "—",
                "whether the movement entered its settling band before its end; if not, `settling_time` is the duration (a censored value)",
            ),
            (
                "overshoot",
                "rad²·s",
                "$\\sum (q_k - q^*)^2\\,\\Delta t$ from first reaching $q^*$ until settling (to the end if never settled); 0 if never reached",
            ),
            (
                "E_in",
                "J",
                "$\\int (P_\\mathrm{in1} + P_\\mathrm{in2})\\,dt$, signed servo work on the spring (the paper's)",
            ),
            ("E_in_pos", "J", "$\\int ([P_\\mathrm{in1}]^+ + [P_\\mathrm{in2}]^+)\\,dt$, positive servo work only"),
            ("E_rege", "J", "$\\int P_\\mathrm{rege}\\,dt$"),
            ("final_error", "rad", "$\\lvert q_N - q^*\\rvert$ at the movement's end"),
            ("J", "1", "the planning problem's cost of the executed states and controls (MODEL.md §4.6)"),
            ("iterations", "1", "iLQR forward passes, summed over homotopy stages"),
            ("status", "—", "solver status of the plan"),
            (
                "solve_ms",
                "ms",
                "wall time of the movement's first (full) plan; depends on the machine, not the inputs, as `replan_ms_*`",
            ),
            (
                "mode",
                "—",
                "how the plan was executed: `open` (the paper), `gains` (tracking with the iLQR gains) or `mpc` (re-planning; MODEL.md §7.3)",
            ),
            ("replans", "1", "warm-started re-plans from the measured state (0 unless `mode` is `mpc`)"),
            ("replan_ms_mean", "ms", "mean wall time of a re-plan (0 without re-plans; machine-dependent)"),
            ("replan_ms_max", "ms", "worst wall time of a re-plan (0 without re-plans; machine-dependent)"),
            (
                "replan_iterations_mean",
                "1",
                "mean iLQR iterations of a re-plan (capped by `[execution.mpc] max_iterations`)",
            ),
            (
                "replan_failures",
                "1",
                "re-plans that ended in a failure status (line search, regularisation, non-finite); reaching the iteration cap is not one",
            ),
        ],
        "",
    ),
    (
        "reach_C_trials.csv",
        "one row per trial (MODEL.md §5.5)",
        [
            ("trial", "—", "trial index"),
            ("settling_time", "s", "mean over the trial's movements"),
            ("settled_share", "1", "share of the trial's movements that settled before their end"),
            ("overshoot", "rad²·s", "mean over the trial's movements"),
            ("E_in", "J", "sum over the trial's movements (signed)"),
            ("E_in_pos", "J", "sum over the trial's movements (positive servo work)"),
            ("E_rege", "J", "sum over the trial's movements"),
        ],
        "",
    ),
    (
        "reach_C_traj.parquet",
        "one row per executed sample $k = 0 \\dots N-1$ of every movement",
        [
            ("trial", "—", "trial index"),
            ("movement", "—", "movement index within the trial"),
            (
                "t",
                "s",
                "time within the movement, $k\\,\\Delta t$ (the end state, $k = N$, is the next movement's $k = 0$)",
            ),
            ("q", "rad", "joint angle"),
            ("qdot", "rad/s", "joint speed"),
            ("qddot", "rad/s²", "joint acceleration from the dynamics"),
            ("theta1", "rad", "equilibrium servo angle $\\theta_1$"),
            ("theta2", "rad", "pretension servo angle $\\theta_2$"),
            ("u1", "rad", "equilibrium command"),
            ("u2", "rad", "pretension command"),
            ("u3", "1", "damping command"),
            ("d", "N·m·s/rad", "damping $d(u_3)$"),
            ("P_rege", "W", "regeneration power $P_0(u_3)\\,\\dot q^2$"),
            ("P_in1", "W", "$\\tau_s\\dot\\theta_1$, equilibrium servo's power into the spring (signed)"),
            ("P_in2", "W", "$F_s r\\dot\\theta_2$, pretension servo's power into the spring (signed)"),
            (
                "E_rege_acc",
                "J",
                "regenerated energy accumulated within the movement up to $t$ (integrator quadrature, 0 at $t = 0$)",
            ),
        ],
        "",
    ),
    (
        "table1.csv",
        "one row per condition (MODEL.md §5.5); every column is named with its unit",
        [
            ("condition", "—", "FSFD, FSVD, VSFD, VSVD"),
            ("trials", "1", "number of trials"),
            ("movements", "1", "number of movements"),
            ("settled_share", "1", "share of the movements that settled before their end"),
            (
                "settling_time_mean_s",
                "s",
                "mean over trials of the per-trial settling time (unsettled movements count their full duration: a censored mean)",
            ),
            ("settling_time_std_s", "s", "sample standard deviation over trials (ddof 1; 0 for one trial)"),
            (
                "overshoot_mean_rad2s",
                "rad²·s",
                "mean over trials of the per-trial overshoot (the report prints it in 1e-2 rad²·s, as the paper)",
            ),
            ("overshoot_std_rad2s", "rad²·s", "its standard deviation"),
            ("E_in_mean_J", "J", "mean over trials of the per-trial signed $E_\\mathrm{in}$ (the paper's accounting)"),
            ("E_in_std_J", "J", "its standard deviation"),
            ("E_in_pos_mean_J", "J", "mean over trials of the per-trial positive servo work $E_\\mathrm{in,pos}$"),
            ("E_in_pos_std_J", "J", "its standard deviation"),
            ("E_rege_mean_J", "J", "mean over trials of the per-trial $E_\\mathrm{rege}$"),
            ("E_rege_std_J", "J", "its standard deviation"),
            ("E_net_mean_J", "J", "mean over trials of the net energy $E_\\mathrm{in,pos} - E_\\mathrm{rege}$"),
            ("E_net_std_J", "J", "its standard deviation"),
            (
                "settling_time_median_s",
                "s",
                "median settling time over movements (robust to the censoring at the duration)",
            ),
            ("settling_time_settled_mean_s", "s", "mean settling time of the movements that settled (NaN if none did)"),
        ],
        "",
    ),
    (
        "scores.csv",
        "normalised scores, one row per condition (MODEL.md §5.5)",
        [
            ("condition", "—", "FSFD, FSVD, VSFD, VSVD"),
            ("settling", "1", "settling-time score γt: min–max over the conditions' means, best (lowest) = 1"),
            ("overshoot", "1", "overshoot score γo, lowest = 1"),
            ("consumption", "1", "consumption score γc on the signed `E_in` (the paper's), lowest = 1"),
            ("regeneration", "1", "regeneration score γr on `E_rege`, highest = 1"),
            ("combined", "1", "mean of the four scores above (the paper's combined score)"),
            ("consumption_pos", "1", "consumption score on the positive servo work `E_in_pos`, lowest = 1"),
            ("net_energy", "1", "score on the net energy `E_in_pos − E_rege`, lowest = 1"),
            ("combined_pos", "1", "mean of settling, overshoot, consumption_pos, regeneration and net_energy"),
        ],
        "An axis without spread scores 1 for every condition. VSVD's relative gains are in `report.md` and `report.json`.",
    ),
    (
        "sweep.parquet",
        "one row per point × condition of `regendamp sweep` (docs/sweeps.md)",
        [
            ("point", "—", "point index, from 0, in the order of the design (a grid varies its first field slowest)"),
            (
                "<field path>",
                "as the field",
                'one column per swept field, named by its dotted path (e.g. `damper.circuit.n_d`), in the set-up\'s units; text where the values mix text and numbers (`"linear"`)',
            ),
            ("condition", "—", "FSFD, FSVD, VSFD, VSVD (a pendulum sweep: the case; a circuit-test sweep: `rig`)"),
            ("trials", "1", "number of trials (0 when the row failed)"),
            ("movements", "1", "number of movements (0 when the row failed)"),
            ("settled_share", "1", "share of the movements that settled before their end"),
            (
                "settling_time_mean",
                "s",
                "mean over trials of the per-trial settling time (censored at the duration, as Table I)",
            ),
            ("settling_time_std", "s", "its sample standard deviation over trials (ddof 1; 0 for one trial)"),
            ("settling_time_median", "s", "median settling time over movements"),
            ("settling_time_settled_mean", "s", "mean settling time of the movements that settled (NaN if none did)"),
            ("overshoot_mean", "rad²·s", "mean over trials of the per-trial overshoot"),
            ("overshoot_std", "rad²·s", "its standard deviation"),
            ("E_in_mean", "J", "mean over trials of the signed servo work $E_\\mathrm{in}$"),
            ("E_in_std", "J", "its standard deviation"),
            ("E_in_pos_mean", "J", "mean over trials of the positive servo work $E_\\mathrm{in,pos}$"),
            ("E_in_pos_std", "J", "its standard deviation"),
            ("E_rege_mean", "J", "mean over trials of the regenerated energy $E_\\mathrm{rege}$"),
            ("E_rege_std", "J", "its standard deviation"),
            ("E_net_mean", "J", "mean over trials of the net energy $E_\\mathrm{in,pos} - E_\\mathrm{rege}$"),
            ("E_net_std", "J", "its standard deviation"),
            (
                "status_<s>",
                "1",
                "movements whose plan ended with solver status `<s>`, one column per status (`status_converged`, …)",
            ),
            (
                "wall_s",
                "s",
                "wall time of the run that made the row (a pendulum or circuit-test point: the whole point); depends on the machine, not the inputs",
            ),
            (
                "settings_key",
                "—",
                "the point's settings key: digest of its set-up, the conditions, the targets and the core's version; names its cache file",
            ),
            (
                "error",
                "—",
                "null, or the error that made the row fail (its metrics are then NaN); the other points go on",
            ),
        ],
        "A pendulum sweep carries the columns of `pendulum.csv` from `J` to `status` instead of Table I's\nand the status counts; a circuit-test sweep `d_hat_rel_err`, `P0_hat_rel_err` and\n`P0_true_rel_err` (1: mean over the commands of $\\lvert$estimate − theory$\\rvert$ / max theory).\nThe manifest `sweep.json` records the sweep file, the effective settings, the executor and\nevery point's values and settings key.",
    ),
    (
        "robustness.parquet",
        "one row per perturbation × execution mode × condition (`regendamp robustness`, MODEL.md §7.3)",
        [
            ("perturbation", "—", "the perturbation's name in the study file (`nominal`: the planning model)"),
            ("mode", "—", "`open`, `gains` or `mpc`"),
            ("condition", "—", "FSFD, FSVD, VSFD, VSVD"),
            ("final_error_mean", "rad", "mean over trials of the trial's mean final error"),
            (
                "settling_time_mean",
                "s",
                "mean over trials of the trial's mean settling time (censored at the duration)",
            ),
            ("settled_share_mean", "1", "mean over trials of the share of movements that settled"),
            ("overshoot_mean", "rad²·s", "mean over trials of the trial's mean overshoot"),
            ("E_in_mean", "J", "mean over trials of the trial's signed servo work"),
            ("E_in_pos_mean", "J", "mean over trials of the trial's positive servo work"),
            ("E_rege_mean", "J", "mean over trials of the trial's regenerated energy"),
            ("final_error_std", "rad", "sample standard deviation over trials"),
            ("settling_time_std", "s", "sample standard deviation over trials"),
            ("settled_share_std", "1", "sample standard deviation over trials"),
            ("overshoot_std", "rad²·s", "sample standard deviation over trials"),
            ("E_in_std", "J", "sample standard deviation over trials"),
            ("E_in_pos_std", "J", "sample standard deviation over trials"),
            ("E_rege_std", "J", "sample standard deviation over trials"),
            ("trials", "1", "number of trials"),
            ("replans_mean", "1", "mean re-plans per movement (MPC)"),
            ("replan_ms_max", "ms", "worst re-plan wall time (machine-dependent)"),
            ("replan_failures", "1", "re-plans that ended in a failure status, summed"),
            ("unconverged_plans", "1", "first plans that did not converge (or were not the only admissible one)"),
        ],
        "`robustness_movements.parquet` holds every movement: `perturbation`, `mode`, `condition` and the columns of `reach_C_movements.csv`.",
    ),
]

INTRO = '# Column dictionary\n\nEvery table the commands write, column by column, in file order. Units are SI: rad, rad/s,\nrad/s², N·m/rad (stiffness), N·m·s/rad (damping), W·s²/rad² (regeneration coefficient\n$P_0$, power per squared speed), J, W, s, rad²·s; "1" marks a dimensionless number and "—" a\nlabel or index. Two columns are not SI and say so: `solve_ms` (ms) and Table I\'s overshoot\n(1e-2 rad²·s, as the paper prints it). Symbols and definitions are those of\n[`MODEL.md`](MODEL.md); this page is generated from `python/regendamp/columns.py`, cited by section.\n\nStatus values (`status` columns): `converged`, `iteration_limit`, `line_search_failed`,\n`non_finite`, `regularization_limit`, `stopped` (by an API callback) and\n`nothing_to_optimise` (every control fixed by its bounds, as in FSFD and the pendulum\'s\ncritical case) (MODEL.md §6.3).\n\nA cost `J` is the optimal-control cost of MODEL.md §3.2 / §4.6 evaluated on the executed\nstates and controls; its unit is the weights\' (unit "1" below: the weights carry the\nphysical units).\n\n'

MANIFESTS = "## JSON manifests\n\nEvery command writes a manifest next to its tables: `circuit_test.json`, `pendulum.json`\n(also for `pendulum_sweep.csv`), `targets.json`, `reach_C.json` per condition,\n`report.json`, `sweep.json`. Common keys:\n\n| key | unit | meaning |\n|---|---|---|\n| `command` | — | the command that wrote the files (`circuit-test`, `pendulum`, `targets`, `reach`, or `report` when the report ran it) |\n| `argv` | — | the command line |\n| `regendamp_version` | — | Python package version |\n| `core_version` | — | version of the Rust extension |\n| `build_profile` | — | build profile of the extension (`release`, `debug`) |\n| `seed` | 1 | seed of the random numbers (circuit noise, targets); `null` where none is used (pendulum) |\n| `parameters` | — | the full set-up that made the files (see below) |\n| `started`, `finished` | — | ISO 8601 UTC time stamps, to the second |\n| `python`, `platform` | — | interpreter version and platform string |\n| `numpy`, `pandas`, `matplotlib`, `pyarrow` | — | versions of those packages (`null` if absent) |\n| `git_sha`, `git_dirty` | — | commit the extension was built from, and whether the tree had uncommitted changes then |\n\nPer manifest:\n\n| file | `parameters` | further keys |\n|---|---|---|\n| `circuit_test.json` | the circuit-test set-up (`rig`, `sweep`) | — |\n| `pendulum.json` | the pendulum set-up (every section of `pendulum.toml`) | `cost_histories`: per case, the cost after each accepted iLQR step (1); `projected_gradient`: per case, the final $\\lVert\\partial J/\\partial u\\rVert_\\infty$ (1) |\n| `targets.json` | `targets` (trials, per_trial, lo, hi, s_min, seed) and `source` (`drawn` or the replayed file's path) | — |\n| `reach_C.json` | `condition`, `config` (the reaching set-up), `jobs` (worker threads asked for), `settings_key` (digest of set-up, condition, targets and core version; decides whether a result is fresh) | `resumed_trials`: trials taken from an interrupted run's cache; `solver_status_counts`: movements per solver status |\n| `report.json` | `reach` (the reaching set-up) | `findings`: per section (`circuit`, `pendulum`, `reach`), a list of `{claim, reproduced}` |\n| `sweep.json` | `sweep` (the sweep file as read), `effective` (after the flags), `executor`, `jobs` and, with Dask, `scheduler`, `workers`, `chunk_points`, `chunks` | `sweep_key`: digest of the whole sweep (a rerun with the same key is a no-op); `points`: per point its `values` and `settings_key`; `resumed_points`: points taken from `.sweep-cache/`; `errors`: failed rows |"


def _file(name: str) -> tuple[str, list[tuple[str, str, str]], str]:
    for f, desc, cols, note in FILES:
        if f == name or (f.startswith("reach_C") and name.startswith("reach_") and name.endswith(f[len("reach_C") :])):
            return desc, cols, note
    raise KeyError(f"{name} is not in the column dictionary")


def columns(name: str) -> list[str]:
    """The columns of file `name` (e.g. `reach_VSVD_movements.csv`), in file order."""
    return [c for c, _, _ in _file(name)[1]]


def units(name: str) -> dict[str, str]:
    """`{column: unit}` of file `name`, for its manifest."""
    return {c: u for c, u, _ in _file(name)[1]}


def markdown() -> str:
    """docs/columns.md."""
    out = [INTRO.rstrip(), ""]
    for name, desc, cols, note in FILES:
        out += [f"## `{name}` — {desc}", "", "| column | unit | meaning |", "|---|---|---|"]
        out += [f"| `{c}` | {u} | {m} |" for c, u, m in cols]
        out += ["", note, ""] if note else [""]
    out.append(MANIFESTS.rstrip())
    return "\n".join(out) + "\n"


if __name__ == "__main__":  # pragma: no cover
    print(markdown(), end="")
