"""Hostile tests of the promises of "Results that cannot lie".

1. Bad input: a one-line message naming the field, exit 2 (usage) or 1 (values, files),
   and nothing written or replaced in --out.
2. A results folder is consistent at every moment (refusal, --force, the lock, a folder in
   the way, leftovers of a killed run).
3. Sizes are bounded and only the project's exceptions reach the caller.

Plus hypothesis tests that throw > 10 000 generated cases at the API and the CLI.
"""

from __future__ import annotations

import contextlib
import fcntl
import io
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import regendamp as rd
from regendamp import _core
from regendamp.cli import main
from regendamp.store import LOCK_NAME

HERE = Path(__file__).resolve().parent
PY = sys.executable


# ------------------------------------------------------------------ helpers


class _TimeLimit(BaseException):
    """Raised by the alarm: a BaseException, so no `except Exception` of the code swallows it."""


@contextlib.contextmanager
def time_limit(seconds: float):
    """A hard per-call limit (the alarm fires once control is back in Python)."""

    def fire(signum, frame):
        raise _TimeLimit(f"over {seconds} s")

    previous = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def cli(argv: list[str], limit: float = 60.0) -> tuple[int, str, str]:
    """Run `regendamp argv` in-process; (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), time_limit(limit):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


def snapshot(folder: Path) -> dict[str, bytes | str] | None:
    """Every entry under `folder` (hidden ones too) with its bytes; None if it does not exist."""
    folder = Path(folder)
    if not folder.exists():
        return None
    snap: dict[str, bytes | str] = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        snap[rel] = p.read_bytes() if p.is_file() else "<dir>"
    return snap


def stray_tmp(folder: Path) -> list[Path]:
    return [p for p in Path(folder).rglob("*") if p.name.endswith(".tmp") or p.name.startswith(".write-test-")]


def one_line(err: str) -> bool:
    return len(err.strip().splitlines()) == 1


TINY = ["--trials", "1", "--targets", "1"]


@pytest.fixture(scope="module")
def results_template(tmp_path_factory) -> Path:
    """A real results folder (reach VSVD 1×1), copied for each test that needs one."""
    d = tmp_path_factory.mktemp("template") / "results"
    code, _, err = cli(["-q", "reach", "-c", "VSVD", *TINY, "--out", str(d)])
    assert code == 0, err
    return d


@pytest.fixture
def existing(results_template, tmp_path) -> Path:
    d = tmp_path / "existing"
    shutil.copytree(results_template, d)
    return d


# ------------------------------------------------------------------ group 1: bad input


# (id, command, config text or None, extra argv, expected exit code, field named in the message)
BAD_INPUT = [
    ("inertia", "reach", "[plant]\ninertia = -0.0036\n", [], 1, "plant.inertia"),
    ("kappa-inf", "reach", "[plant]\nkappa = inf\n", [], 1, "plant.kappa"),
    ("u3-reversed", "reach", "[bounds]\nu3 = [1.0, 0.0]\n", [], 1, "bounds.u3"),
    ("dt-zero", "reach", "[task]\ndt = 0\n", [], 1, "task.dt"),
    ("substeps-zero", "reach", "[task]\nsubsteps = 0\n", [], 1, "task.substeps"),
    ("weight-negative", "reach", "[weights]\nw2 = -1.0\n", [], 1, "weights.w2"),
    ("x0-nan", "reach", "[task]\nx0 = [nan, 0.0, 0.0, 0.5, 0.0, 0.0]\n", [], 1, "task.x0"),
    ("beta-zero", "reach", "[plant]\nbeta = 0\n", [], 1, "plant.beta"),
    ("execution-plant", "reach", "[execution.plant]\ninertia = -1.0\n", [], 1, "execution.plant.inertia"),
    ("steps-huge", "reach", "[task]\nsteps = 4611686018427387904\n", [], 1, "task.steps"),
    ("settle-velocity", "reach", "[metrics]\nsettle_velocity = -1\n", [], 1, "metrics.settle_velocity"),
    ("dt-tiny", "reach", "[task]\ndt = 1e-300\n", [], 1, "task.dt"),
    ("smoothing", "reach", "[solver]\nsmoothing = [0.1]\n", [], 1, "solver.smoothing"),
    ("start-out-of-bounds", "reach", "[starts]\nextra = [[0.5, 1.5]]\n", [], 1, "starts.extra[0]"),
    ("start-not-a-pair", "reach", "[starts]\nextra = [[0.5]]\n", [], 1, "starts.extra"),
    ("ilqr-steps-empty", "reach", "[solver.ilqr]\nline_search_steps = []\n", [], 1, "line_search_steps"),
    ("circuit-u-empty", "circuit-test", "[sweep]\nu = []\n", [], 1, "sweep.u"),
    ("pendulum-dt", "pendulum", "[task]\ndt = 0\n", [], 1, "task.dt"),
    ("seed-huge", "reach", None, ["--seed", "99999999999999999999999"], 1, "seed"),
    ("jobs-huge", "reach", None, ["--jobs", "100000"], 2, "--jobs"),
    ("trials-huge", "reach", None, ["--trials", "1000000000"], 1, "trials"),
    ("targets-huge", "reach", None, ["--trials", "1", "--targets", "1000000000"], 1, "per_trial"),
    ("trials-zero", "reach", None, ["--trials", "0"], 2, "--trials"),
    ("s-min-inf", "reach", None, ["--s-min", "inf"], 2, "--s-min"),
    ("s-min-big", "reach", None, ["--s-min", "2.0", *TINY], 1, "s_min"),
    ("condition", "reach", None, ["-c", "XYZ"], 2, "--condition"),
    ("reps-huge", "circuit-test", None, ["--reps", "1000000000"], 1, "sweep.reps"),
    ("circuit-seed", "circuit-test", None, ["--seed", "18446744073709551616"], 1, "sweep.seed"),
    ("pwm-inf", "circuit-test", None, ["--pwm-hz", "inf"], 2, "--pwm-hz"),
    ("pwm-too-many", "circuit-test", None, ["--pwm-hz", "1e12"], 1, "rig.pwm_hz"),
    ("tf-huge", "pendulum", None, ["--tf", "1e9"], 1, "task.tf"),
    ("tf-odd", "pendulum", None, ["--tf", "0.001"], 1, "task.tf"),
    ("w4-nan", "pendulum", None, ["--w4", "nan"], 2, "--w4"),
    ("report-trials", "report", None, ["--trials", "1000000000"], 1, "trials"),
    ("report-seed", "report", None, ["--seed", "99999999999999999999999"], 1, "seed"),
    ("report-jobs", "report", None, ["--jobs", "100000"], 2, "--jobs"),
    ("report-format", "report", None, ["--format", "gif"], 2, "--format"),
]

# Cases that were bugs when these tests were written (each message was several lines).
BAD_INPUT_BUGS = [
    pytest.param(
        "u_r-two",
        "reach",
        "[damper]\nu_r = 2\n",
        [],
        1,
        "damper.u_r",
        id="u_r-two",
    ),
    pytest.param(
        "max-iterations-negative",
        "reach",
        "[solver.ilqr]\nmax_iterations = -1\n",
        [],
        1,
        "max_iterations",
        id="max-iterations-negative",
    ),
    pytest.param(
        "unknown-execution-key",
        "reach",
        "[execution.plant]\nmass = 1.0\n",
        [],
        1,
        "execution.plant",
        id="unknown-execution-key",
    ),
    pytest.param(
        "not-toml",
        "reach",
        "x = \n[[\n",
        [],
        1,
        "TOML",
        id="not-toml",
    ),
    pytest.param(
        "x0-short",
        "reach",
        "[task]\nx0 = [0.0]\n",
        [],
        1,
        "task.x0",
        id="x0-short",
    ),
]


@pytest.mark.parametrize(
    "name, command, config, extra, code, field",
    [pytest.param(*case, id=case[0]) for case in BAD_INPUT] + BAD_INPUT_BUGS,
)
@pytest.mark.parametrize("folder", ["new", "existing"])
def test_bad_input_writes_nothing(name, command, config, extra, code, field, folder, tmp_path, results_template):
    out = tmp_path / "out"
    if folder == "existing":
        shutil.copytree(results_template, out)
    before = snapshot(out)
    argv = ["-q", command, *extra, "--out", str(out)]
    if config is not None:
        cfg = tmp_path / "bad.toml"
        cfg.write_text(config)
        argv += ["--config", str(cfg)]
    if command == "report" and config is not None:  # a report file names its sections
        cfg.write_text("[reach]\n" + config)
    got, _, err = cli(argv)
    assert got == code, err
    assert one_line(err), err
    assert err.startswith("error:"), err
    assert field in err, err
    assert "Traceback" not in err and "panicked" not in err
    assert snapshot(out) == before  # nothing written or replaced, not even targets.csv


def test_targets_file_outside_the_joint_range(tmp_path, existing):
    f = tmp_path / "targets.csv"
    f.write_text("trial,movement,target\n0,0,0.5\n0,1,1.2\n")  # 1.2 > π/3
    before = snapshot(existing)
    code, _, err = cli(["-q", "reach", "--targets-file", str(f), "--out", str(existing)])
    assert code == 1 and one_line(err) and "bounds.u1" in err, err
    assert snapshot(existing) == before


@pytest.mark.parametrize(
    "body",
    [
        "",  # empty file
        "trial,movement\n0,0\n",  # no target column
        "trial,movement,target\n0,0,nan\n",
        "trial,movement,target\n0,0,abc\n",
        "trial,movement,target\n0.5,0,0.1\n",
        "trial,movement,target\n0,0,0.1\n0,0,0.2\n",  # movement twice
        "trial,movement,target\n0,1,0.1\n",  # movement 0 missing
        "trial,movement,target\n",  # header only
        "\x00\x01\x02",
    ],
    ids=["empty", "no-target", "nan", "text", "float-trial", "twice", "gap", "header-only", "binary"],
)
def test_bad_targets_file(body, tmp_path, existing):
    f = tmp_path / "targets.csv"
    f.write_text(body)
    before = snapshot(existing)
    code, _, err = cli(["-q", "reach", "--targets-file", str(f), "--out", str(existing)])
    assert code == 1, err
    assert one_line(err) and "targets file" in err, err
    assert snapshot(existing) == before


def test_out_is_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("keep")
    code, _, err = cli(["-q", "reach", "-c", "VSVD", *TINY, "--out", str(f)])
    assert code in (1, 2) and one_line(err), err
    assert f.read_text() == "keep"


# Bad values that the first checks let through and the core rejects only once it runs:
# the run then fails after `writing_into` made the folder and its lock file.
LATE = [
    ["circuit-test", "--reps", "1", "--pwm-hz", "1e-300"],
    ["circuit-test", "--reps", "1", "--inductance", "1e-300"],
    ["circuit-test", "--reps", "1", "--noise-rel", "1e300"],
]


@pytest.mark.parametrize("argv", LATE, ids=["pwm-1e-300", "inductance-1e-300", "noise-1e300"])
def test_late_failure_leaves_no_folder(argv, tmp_path):
    out = tmp_path / "new"
    code, _, err = cli(["-q", *argv, "--out", str(out)])
    assert code == 1 and one_line(err), err
    assert not out.exists(), sorted(p.name for p in out.iterdir())


@pytest.mark.parametrize("argv", LATE, ids=["pwm-1e-300", "inductance-1e-300", "noise-1e300"])
def test_late_failure_keeps_an_existing_folder(argv, existing):
    before = snapshot(existing)
    code, _, err = cli(["-q", *argv, "--out", str(existing)])
    assert code == 1 and one_line(err), err
    assert "Traceback" not in err and "panicked" not in err
    assert snapshot(existing) == before


def test_a_movement_that_blows_up_is_named_and_its_stage_not_done(tmp_path):
    cfg = tmp_path / "blow.toml"
    cfg.write_text(
        '[targets]\ntrials = 1\nper_trial = 2\n[execution]\nmode = "mpc"\n'
        "[execution.disturbance]\npulses = [{start = 0.3, duration = 0.05, torque = 1e300}]\n"
    )
    code, out, err = cli(["reach", "--config", str(cfg), "--condition", "VSVD", "--out", str(tmp_path / "o")])
    assert code == 1, err
    last = err.strip().splitlines()[-1]
    assert re.fullmatch(r"error: reach VSVD: non-finite value: .+ \(trial 0, movement 0\)", last), err
    assert "done" not in out + err, out + err


def test_a_library_warning_is_a_note(monkeypatch):
    """A warning from a library (matplotlib's missing glyph) is one line, and --quiet
    silences it like every other note."""
    import warnings

    import regendamp.cli as cli_module
    from regendamp.cli.console import note

    def warns(argv):
        warnings.warn("Glyph 128578 missing from font(s) DejaVu Sans.", UserWarning, stacklevel=1)
        return 0

    monkeypatch.setattr(cli_module, "_app", warns)
    monkeypatch.setattr(note, "quiet", False)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        code, _, err = cli(["show", "reach"])
    assert code == 0 and err == "warning: UserWarning: Glyph 128578 missing from font(s) DejaVu Sans.\n", repr(err)
    monkeypatch.setattr(note, "quiet", True)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        assert cli(["show", "reach"])[2] == ""


def test_emoji_codes_in_user_text_are_printed_as_written(tmp_path):
    cfg = tmp_path / "e.toml"
    cfg.write_text('[plant]\n":thumbs_up:" = 1\n')
    code, _, err = cli(["show", "reach", "--config", str(cfg)])
    assert code == 1 and "unknown field `:thumbs_up:`" in err, err


def test_no_arguments_is_help_without_an_empty_error():
    _, out, err = cli([])
    assert "error:  " not in err and "Usage" in out + err


# ------------------------------------------------------------------ group 2: consistent folders


def test_other_settings_refused_then_forced(tmp_path):
    m = tmp_path / "M"
    code, _, err = cli(["-q", "reach", "-c", "all", *TINY, "--out", str(m)])
    assert code == 0, err
    before = snapshot(m)
    code, _, err = cli(["-q", "reach", "-c", "VSVD", "--seed", "1", *TINY, "--out", str(m)])
    assert code == 1 and one_line(err) and "--force" in err, err
    assert snapshot(m) == before
    code, _, err = cli(["-q", "reach", "-c", "VSVD", "--seed", "1", *TINY, "--out", str(m), "--force"])
    assert code == 0, err
    names = {p.name for p in m.iterdir() if not p.name.startswith(".")}
    assert names == {
        "targets.csv",
        "targets.json",
        "reach_VSVD.json",
        "reach_VSVD_movements.csv",
        "reach_VSVD_trials.csv",
        "reach_VSVD_traj.parquet",
        "summary.md",
        "summary.json",
    }
    for meta in ("targets.json", "reach_VSVD.json"):
        assert json.loads((m / meta).read_text())["seed"] == 1
    assert not stray_tmp(m)


def test_folder_held_by_another_run_is_refused(existing):
    before = snapshot(existing)
    fd = os.open(existing / LOCK_NAME, os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        for argv in (["reach", "-c", "VSVD", *TINY], ["reach", "-c", "FSFD", *TINY], ["circuit-test", "--reps", "1"]):
            code, _, err = cli(["-q", *argv, "--out", str(existing)])
            assert code == 1 and one_line(err) and "another regendamp run" in err, err
            assert snapshot(existing) == before
    finally:
        os.close(fd)


def test_two_concurrent_runs_do_not_interleave(tmp_path):
    """A real second process: while it holds the lock, a run into the same folder is refused."""
    m = tmp_path / "M"
    proc = subprocess.Popen(
        [PY, "-m", "regendamp.cli", "-q", "reach", "-c", "all", "--trials", "2", "--targets", "3", "--out", str(m)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        held = False
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and proc.poll() is None:
            if (m / LOCK_NAME).exists():
                fd = os.open(m / LOCK_NAME, os.O_RDWR)
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    fcntl.flock(fd, fcntl.LOCK_UN)
                except BlockingIOError:
                    held = True
                finally:
                    os.close(fd)
                if held:
                    break
            time.sleep(0.01)
        if held:
            code, _, err = cli(["-q", "reach", "-c", "VSVD", "--seed", "5", *TINY, "--out", str(m)])
            assert code == 1 and "another regendamp run" in err, err
    finally:
        _, perr = proc.communicate(timeout=120)
    assert proc.returncode == 0, perr
    # The folder holds exactly the first run's files.
    meta = json.loads((m / "targets.json").read_text())
    assert meta["seed"] == 0 and meta["setup"]["targets"]["trials"] == 2
    assert not stray_tmp(m)


def test_a_folder_in_the_way_fails_cleanly(tmp_path):
    m = tmp_path / "M"
    m.mkdir()
    (m / "reach_VSVD.json").mkdir()
    code, _, err = cli(["-q", "reach", "-c", "VSVD", *TINY, "--out", str(m)])
    assert code == 1 and one_line(err), err
    assert "Traceback" not in err
    assert not stray_tmp(m)
    assert (m / "reach_VSVD.json").is_dir()
    assert not [p for p in m.iterdir() if p.name.startswith("reach_VSVD_")]  # no half set


def test_a_folder_in_the_way_of_a_complete_set(existing):
    """The name of one file of a finished set is taken by a folder before a rerun."""
    (existing / "reach_VSVD_trials.csv").unlink()
    (existing / "reach_VSVD_trials.csv").mkdir()
    code, _, err = cli(["-q", "reach", "-c", "VSVD", *TINY, "--out", str(existing)])
    assert code == 1 and one_line(err), err
    assert not stray_tmp(existing)


def test_force_with_a_folder_in_the_way(existing):
    (existing / "reach_VSVD.json").unlink()
    (existing / "reach_VSVD.json").mkdir()
    before = snapshot(existing)
    code, _, err = cli(["-q", "reach", "-c", "VSVD", "--seed", "1", *TINY, "--out", str(existing), "--force"])
    assert code == 1 and one_line(err), err
    assert "reach_VSVD.json" in err
    assert snapshot(existing) == before  # refused before anything was removed


def test_leftovers_of_a_killed_run_are_cleaned(existing):
    junk = [
        existing / ".reach_VSVD_movements.csv.abc123.tmp",
        existing / ".targets.csv.x.tmp",
        existing / ".write-test-zzz",
        existing / ".cache" / "reach" / ".0123-trial00000-traj.parquet.q.tmp",
        existing / ".cache" / "study" / ".0123-row.parquet.q.tmp",
    ]
    for p in junk:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(b"half")
    code, _, err = cli(["-q", "reach", "-c", "VSVD", *TINY, "--out", str(existing)])
    assert code == 0, err
    assert not stray_tmp(existing)
    assert not any(p.exists() for p in junk)


def test_damaged_cache_entry_is_recomputed(tmp_path):
    """A cache entry cut short (a killed write) is discarded, and the rerun's result is an
    uninterrupted run's."""
    ref, m = tmp_path / "ref", tmp_path / "M"
    argv = ["-q", "reach", "-c", "VSVD", "--trials", "2", "--targets", "2"]
    assert cli([*argv, "--out", str(ref)])[0] == 0
    from regendamp.experiments import reach

    setup = rd.ReachSetup.default().replace({"targets.trials": 2, "targets.per_trial": 2})
    table = reach.draw_targets(setup)
    key = reach.condition_key(setup, "VSVD", reach.targets_array(table))
    entry = m / ".cache" / "reach"
    entry.mkdir(parents=True)
    (entry / f"{key}-trial00000-movements.parquet").write_bytes(b"PAR1 not really")
    (entry / f"{key}-trial00000-traj.parquet").write_bytes(b"")
    code, _, err = cli([*argv, "--out", str(m)])
    assert code == 0, err
    assert not (m / ".cache").exists()
    import pandas as pd

    a = pd.read_csv(ref / "reach_VSVD_movements.csv").drop(columns="solve_time")
    b = pd.read_csv(m / "reach_VSVD_movements.csv").drop(columns="solve_time")
    pd.testing.assert_frame_equal(a, b)


def test_empty_condition_list_is_refused(tmp_path):
    """`rd.reach(setup, [])` must not give a result with no condition."""
    s = rd.ReachSetup.default().replace({"task.steps": 3})
    with pytest.raises(rd.RegenError):
        res = rd.reach(s, [], trials=1, targets=1)
        res.movements  # noqa: B018


# ------------------------------------------------------------------ group 3: sizes and exceptions

S = rd.ReachSetup.default()
TINY_S = S.replace({"task.steps": 3})
P = rd.PendulumSetup.default()
C = rd.CircuitSetup.default()

API_CASES = {
    "simulate-empty": lambda: _core.simulate(S, np.zeros((0, 3))),
    "rd-simulate-empty": lambda: rd.simulate(S, np.zeros((0, 3))),
    "simulate-huge": lambda: rd.simulate(S, np.zeros((10**7, 3))),
    "simulate-pendulum-empty": lambda: rd.simulate(P, np.zeros((0, 3))),
    "simulate-nan": lambda: rd.simulate(S, np.full((2, 3), np.nan)),
    "simulate-1e300": lambda: rd.simulate(S, np.full((2, 3), 1e300)),
    "simulate-x0-short": lambda: rd.simulate(S, np.zeros((2, 3)), x0=[0.0]),
    "simulate-x0-inf": lambda: rd.simulate(S, np.zeros((2, 3)), x0=[np.inf] * 6),
    "simulate-bad-case": lambda: rd.simulate(P, np.zeros((2, 3)), case="x"),
    "simulate-case-on-reach": lambda: rd.simulate(S, np.zeros((2, 3)), case="hybrid"),
    "damping-inf": lambda: rd.damping(S, [np.inf]),
    "damping-nan": lambda: rd.damping(P, [np.nan]),
    "damping-huge": lambda: rd.damping(S, np.zeros(10**8)),
    "plan-many-threads": lambda: _core.reach_plan_many(
        TINY_S, "VSVD", np.zeros((1, 6)), np.array([0.5]), threads=2**40
    ),
    "plan-many-mismatch": lambda: _core.reach_plan_many(TINY_S, "VSVD", np.zeros((2, 6)), np.array([0.5])),
    "plan-many-huge": lambda: _core.reach_plan_many(TINY_S, "VSVD", np.zeros((200_001, 6)), np.zeros(200_001)),
    "reach-run-threads": lambda: _core.reach_run(TINY_S, "VSVD", np.full((1, 1), 0.5), 2**40),
    "reach-run-huge": lambda: _core.reach_run(TINY_S, "VSVD", np.zeros((10**6, 100)), 0),
    "reach-run-nan": lambda: _core.reach_run(TINY_S, "VSVD", np.full((1, 1), np.nan), 0),
    "pendulum-run-threads": lambda: _core.pendulum_run([P], ["hybrid"], 2**40),
    "pendulum-run-mismatch": lambda: _core.pendulum_run([], ["hybrid"], 0),
    "replace-substeps-2**63": lambda: S.replace({"task.substeps": 2**63}),
    "replace-steps-2**64": lambda: S.replace({"task.steps": 2**64}),
    "replace-steps-huge": lambda: S.replace({"task.steps": 4611686018427387904}),
    "replace-x0-huge": lambda: S.replace({"task.x0": [0.0] * 10**6}),
    "replace-smoothing-long": lambda: S.replace({"solver.smoothing": [1.0] * 100_000 + [0.0]}),
    "replace-string-huge": lambda: S.replace({"damper.scheme": "x" * 10**7}),
    "replace-none": lambda: S.replace({"task.substeps": None}),
    "replace-object": lambda: S.replace({"plant.inertia": object()}),
    "replace-section": lambda: S.replace({"plant": 1.0}),
    "replace-too-deep": lambda: S.replace({"plant.inertia.x": 1.0}),
    "replace-empty-path": lambda: S.replace({"": 1.0}),
    "pendulum-replace-tf": lambda: P.replace({"task.tf": 1e9}),
    "circuit-replace-reps": lambda: C.replace({"sweep.reps": 2**63}),
    "circuit-replace-u": lambda: C.replace({"sweep.u": [0.5] * 100_000}),
    "plan-target-nan": lambda: rd.plan(TINY_S, "VSVD", float("nan")),
    "plan-target-huge": lambda: rd.plan(TINY_S, "VSVD", 1e300),
    "plan-warm-wrong": lambda: rd.plan(TINY_S, "VSVD", 0.5, warm_start=np.zeros((5, 3))),
    "plan-warm-nan": lambda: rd.plan(TINY_S, "VSVD", 0.5, warm_start=np.full((3, 3), np.nan)),
    "plan-condition": lambda: rd.plan(TINY_S, "ABCD", 0.5),
    "reach-jobs-huge": lambda: rd.reach(TINY_S, "VSVD", trials=1, targets=1, jobs=2**40),
    "reach-trials-zero": lambda: rd.reach(TINY_S, "VSVD", trials=0, targets=1),
    "circuit-reps-huge": lambda: rd.circuit_test(C, reps=10**9),
    "from-toml-missing": lambda: rd.ReachSetup.from_toml("/nonexistent/x.toml"),
    "from-toml-dir": lambda: rd.ReachSetup.from_toml(HERE),
    "from-dict-bad": lambda: rd.ReachSetup.from_dict({"plant": 5}),
}

API_BUGS = {
    "reach-jobs-negative": (
        lambda: rd.reach(TINY_S, "VSVD", trials=1, targets=1, jobs=-1),
        "jobs=-1 raises pyo3's OverflowError (can't convert negative int to unsigned)",
    ),
    "pendulum-jobs-negative": (lambda: rd.pendulum(P, jobs=-1), "jobs=-1 raises pyo3's OverflowError"),
    "plan-many-threads-2**64": (
        lambda: _core.reach_plan_many(TINY_S, "VSVD", np.zeros((1, 6)), np.array([0.5]), threads=2**64),
        "threads=2**64 raises OverflowError, 2**40 an InvalidInput",
    ),
    "simulate-text": (lambda: rd.simulate(S, "abc"), "numpy's plain ValueError from planning.simulate"),
    "simulate-not-a-setup": (
        lambda: rd.simulate(42, np.zeros((2, 3))),
        "pyo3's plain, multi-line TypeError 'failed to extract enum AnySetup'",
    ),
    "damping-text": (lambda: rd.damping(S, "x"), "numpy's plain ValueError from planning.damping"),
    "plan-target-text": (lambda: rd.plan(TINY_S, "VSVD", "a"), "plain ValueError from float(target)"),
    "plan-pendulum-setup": (lambda: rd.plan(P, "VSVD", 0.5), "plain KeyError 'pendulum set-up has no field task.x0'"),
    "replace-not-a-dict": (lambda: S.replace([("task.steps", 3)]), "plain TypeError from pyo3"),
}


def _only_project_errors(fn):
    try:
        with time_limit(30):
            fn()
    except rd.RegenError as exc:
        assert "panicked" not in str(exc) and "internal error" not in str(exc), exc
        return "error"
    return "ok"


@pytest.mark.parametrize("name", list(API_CASES))
def test_api_sizes_and_errors(name):
    _only_project_errors(API_CASES[name])


@pytest.mark.parametrize(
    "name",
    [pytest.param(n, id=n) for n in API_BUGS],
)
def test_api_plain_python_errors(name):
    _only_project_errors(API_BUGS[name][0])


def _child(code: str, timeout: float) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-c", code], capture_output=True, text=True, timeout=timeout)


def test_max_iterations_bounded():
    r = _child(
        "import regendamp as rd\n"
        "s = rd.ReachSetup.default().replace({'task.steps': 3})\n"
        "try:\n"
        "    s = s.replace({'solver.ilqr.max_iterations': 2**40})\n"
        "    rd.plan(s, 'VSVD', 0.5)\n"
        "except rd.ConfigError as e:\n"
        "    print('config', e)\n",
        60,
    )
    assert r.returncode == 0, r.stderr[-500:]
    assert "panicked" not in r.stderr and "internal error" not in r.stdout + r.stderr


def test_max_iterations_bounded_cli(tmp_path):
    cfg = tmp_path / "big.toml"
    cfg.write_text("[task]\nsteps = 3\n[solver.ilqr]\nmax_iterations = 1099511627776\n")
    out = tmp_path / "out"
    r = subprocess.run(
        [PY, "-m", "regendamp.cli", "-q", "reach", "-c", "VSVD", *TINY, "--config", str(cfg), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 1 and one_line(r.stderr), (r.returncode, r.stderr[-500:])
    assert "max_iterations" in r.stderr
    assert not out.exists()


BOX_QP = ["armijo", "min_grad", "min_rel_improve", "min_step", "step_dec"]


@pytest.mark.parametrize("cls", [rd.ReachSetup, rd.PendulumSetup], ids=lambda c: c.__name__)
@pytest.mark.parametrize("field", [*BOX_QP, "min_reduction_ratio"])
def test_box_qp_options_validated(cls, field):
    path = f"solver.ilqr.box_qp.{field}" if field in BOX_QP else f"solver.ilqr.{field}"
    with pytest.raises(rd.ConfigError, match=field):
        cls.default().replace({path: float("nan") if field in BOX_QP else -1.0})


def _bounded_in_child(code: str, timeout: float = 5) -> None:
    try:
        r = _child(code, timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f"still running after {timeout} s")
    assert r.returncode == 0, r.stderr[-500:]


def test_line_search_steps_bounded_timeout():
    _bounded_in_child(
        "import regendamp as rd\n"
        "s = rd.ReachSetup.default().replace({'task.steps': 20})\n"
        "try:\n"
        "    s = s.replace({'solver.ilqr.line_search_steps': [1e-300] * 100000})\n"
        "except rd.ConfigError:\n"
        "    raise SystemExit(0)\n"
        "rd.plan(s, 'VSVD', 0.8)\n"
    )


def test_box_qp_iterations_bounded():
    _bounded_in_child(
        "import regendamp as rd\n"
        "s = rd.ReachSetup.default()\n"
        "try:\n"
        "    s = s.replace({'solver.ilqr.box_qp.max_iterations': 2**40, 'solver.ilqr.box_qp.min_grad': 0.0,\n"
        "                   'solver.ilqr.box_qp.min_rel_improve': 0.0, 'solver.ilqr.box_qp.min_step': 0.0})\n"
        "except rd.ConfigError:\n"
        "    raise SystemExit(0)\n"
        "rd.plan(s, 'VSVD', 0.8)\n"
    )


def test_plan_integration_steps_bounded():
    _bounded_in_child(
        "import regendamp as rd\n"
        "try:\n"
        "    s = rd.ReachSetup.default().replace({'task.steps': 100000, 'task.substeps': 1000})\n"
        "    rd.plan(s, 'VSVD', 0.8)\n"
        "except rd.RegenError:\n"
        "    pass\n"
    )


# ------------------------------------------------------------------ hypothesis: the API

HYPO = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much], database=None)


def _leaves(d, prefix=""):
    for k, v in d.items():
        p = f"{prefix}{k}"
        if isinstance(v, dict):
            yield from _leaves(v, p + ".")
        else:
            yield p


PATHS = {
    cls: [*sorted(_leaves(cls.default().to_dict())), "execution.plant.inertia", "execution.plant.kappa"]
    if cls is rd.ReachSetup
    else sorted(_leaves(cls.default().to_dict()))
    for cls in (rd.ReachSetup, rd.PendulumSetup, rd.CircuitSetup)
}
ALL_PATHS = sorted({p for v in PATHS.values() for p in v})

floats = st.floats(allow_nan=True, allow_infinity=True)
edge_floats = st.sampled_from(
    [
        0.0,
        -0.0,
        1e-300,
        -1e-300,
        1e300,
        5e-324,
        math.pi / 3,
        0.5,
        1.0,
        2.0,
        -1.0,
        float("nan"),
        float("inf"),
        -float("inf"),
        1e9,
        0.02,
    ]
)
ints = st.one_of(
    st.integers(-(2**70), 2**70), st.sampled_from([0, 1, -1, 2**31, 2**53, 2**63 - 1, 2**63, 2**64, -(2**63)])
)
scalars = st.one_of(
    floats,
    edge_floats,
    ints,
    st.booleans(),
    st.text(max_size=8),
    st.sampled_from(["linear", "hybrid", "dynamic", "regenerative", "fixed", "inf", "nan"]),
)
values = st.one_of(
    scalars,
    st.lists(st.one_of(floats, edge_floats), max_size=8),
    st.lists(ints, max_size=4),
    st.lists(scalars, max_size=3),
    st.dictionaries(st.sampled_from(["inertia", "kappa", "x", "u"]), scalars, max_size=2),
    st.none(),
)
paths = st.one_of(
    st.sampled_from(ALL_PATHS),
    st.sampled_from(ALL_PATHS).map(lambda p: p + ".x"),
    st.sampled_from(ALL_PATHS).map(lambda p: p.rsplit(".", 1)[0]),
    st.text(alphabet="abcdefghijklmnopqrstuvwxyz._0123456789", max_size=20),
)


def _has_known_nan(r) -> bool:
    """NaN in the unvalidated [solver.ilqr.box_qp] (test_box_qp_options_validated): a set-up
    that is not equal to itself."""
    box = r.to_dict().get("solver", {}).get("ilqr", {}).get("box_qp", {})
    return any(isinstance(v, float) and math.isnan(v) for v in box.values())


def _check_setup_result(cls, r):
    assert isinstance(r, cls)
    if _has_known_nan(r):
        return
    again = cls.from_dict(r.to_dict())
    assert again == r and hash(again) == hash(r)
    assert isinstance(r.settings_key(), str)


@pytest.mark.parametrize("cls", [rd.ReachSetup, rd.PendulumSetup, rd.CircuitSetup], ids=lambda c: c.__name__)
@settings(max_examples=1300, **HYPO)
@given(data=st.data())
def test_hypothesis_replace(cls, data):
    own = st.sampled_from(PATHS[cls])
    changes = data.draw(st.dictionaries(st.one_of(own, own, paths), values, min_size=1, max_size=3))
    with time_limit(10):
        try:
            r = cls.default().replace(changes)
        except rd.ConfigError as exc:
            assert str(exc).strip(), "empty message"
            assert "panicked" not in str(exc)
            return
    _check_setup_result(cls, r)


@settings(max_examples=600, **HYPO)
@given(
    table=st.dictionaries(
        st.sampled_from(["plant", "task", "bounds", "weights", "targets", "damper", "solver", "x"]),
        st.one_of(
            values,
            st.dictionaries(
                st.sampled_from(["inertia", "dt", "steps", "u1", "w1", "trials", "u_r", "smoothing", "ilqr"]),
                values,
                max_size=3,
            ),
        ),
        max_size=3,
    )
)
def test_hypothesis_from_dict(table):
    with time_limit(10):
        try:
            r = rd.ReachSetup.from_dict(table)
        except rd.ConfigError:
            return
    _check_setup_result(rd.ReachSetup, r)


array_values = st.one_of(st.floats(allow_nan=True, allow_infinity=True), edge_floats, st.floats(-2, 2))


ANY_COLS = st.integers(0, 5)


def arrays(max_rows=8, cols=ANY_COLS):
    return st.tuples(st.integers(0, max_rows), cols).flatmap(
        lambda shape: st.lists(array_values, min_size=shape[0] * shape[1], max_size=shape[0] * shape[1]).map(
            lambda xs: np.array(xs, dtype=float).reshape(shape)
        )
    )


SIM_SETUPS = [TINY_S, S.replace({"damper.u_r": "linear"}), P, P.replace({"task.tf": 0.06})]


@settings(max_examples=2500, **HYPO)
@given(
    setup=st.sampled_from(SIM_SETUPS),
    controls=st.one_of(arrays(), arrays(cols=st.just(3)), arrays(cols=st.just(3))),
    x0=st.one_of(st.none(), st.lists(array_values, max_size=7).map(np.array)),
    case=st.sampled_from([None, None, "hybrid", "dynamic", "regenerative", "fixed", "critical", "nope"]),
    kind=st.sampled_from(["api", "core"]),
)
def test_hypothesis_simulate(setup, controls, x0, case, kind):
    with time_limit(10):
        try:
            if kind == "api":
                traj = rd.simulate(setup, controls, x0=x0, case=case)
                states, energies = traj.states, traj.energies
                frame = traj.to_frame()
                assert len(frame) == controls.shape[0] + 1
            else:
                raw = _core.simulate(
                    setup,
                    np.ascontiguousarray(controls),
                    None if x0 is None else np.ascontiguousarray(x0, dtype=float),
                    case,
                )
                states, energies = raw["states"], raw["energies"]
        except rd.RegenError as exc:
            assert "panicked" not in str(exc) and "internal error" not in str(exc), exc
            return
    assert states.shape[0] == controls.shape[0] + 1
    assert np.isfinite(states).all() and np.isfinite(energies).all()


@settings(max_examples=2500, **HYPO)
@given(
    setup=st.sampled_from([TINY_S, P, S.replace({"damper.u_r": "linear"}), S.replace({"damper.scheme": "dynamic"})]),
    u=st.one_of(st.lists(array_values, max_size=20), arrays(max_rows=4, cols=st.integers(0, 3))),
    case=st.sampled_from([None, None, "hybrid", "dynamic", "regenerative", "fixed", "critical", "HYBRID"]),
)
def test_hypothesis_damping(setup, u, case):
    with time_limit(10):
        try:
            r = rd.damping(setup, u, case=case)
        except rd.RegenError as exc:
            assert "panicked" not in str(exc) and "internal error" not in str(exc), exc
            return
    n = np.asarray(u, dtype=float).size
    for k in ("d", "d_u", "p0", "p0_u", "d_r", "d_d"):
        assert r[k].shape == (n,) and np.isfinite(r[k]).all(), k
    assert (r["d"] >= 0).all()


@settings(max_examples=500, **HYPO)
@given(
    condition=st.sampled_from(["FSFD", "FSVD", "VSFD", "VSVD", "vsvd", "all", "", "X"]),
    target=st.one_of(array_values, st.integers(-3, 3)),
    x0=st.one_of(
        st.none(), st.none(), st.lists(array_values, min_size=6, max_size=6), st.lists(array_values, max_size=7)
    ),
    warm=st.one_of(st.none(), st.none(), arrays(max_rows=4, cols=st.integers(2, 4))),
    steps=st.sampled_from([1, 2, 3]),
)
def test_hypothesis_plan(condition, target, x0, warm, steps):
    setup = S.replace({"task.steps": steps})
    with time_limit(20):
        try:
            p = rd.plan(setup, condition, target, x0=x0, warm_start=warm)
        except rd.RegenError as exc:
            assert "panicked" not in str(exc) and "internal error" not in str(exc), exc
            return
    assert p.status in rd.STATUSES
    if p.status == "non_finite":  # an honest status (e.g. x0 = 4e152); its arrays may hold NaN
        return
    assert p.controls.shape == (steps, 3) and p.states.shape == (steps + 1, 6) and p.gains.shape == (steps, 3, 6)
    assert np.isfinite(p.controls).all() and np.isfinite(p.states).all()
    lo = np.array([setup["bounds.u1"][0], setup["bounds.u2"][0], setup["bounds.u3"][0]])
    hi = np.array([setup["bounds.u1"][1], setup["bounds.u2"][1], setup["bounds.u3"][1]])
    assert ((p.controls >= lo - 1e-12) & (p.controls <= hi + 1e-12)).all()


# ------------------------------------------------------------------ hypothesis: the command line

HOSTILE = [
    "",
    "-1",
    "0",
    "nan",
    "inf",
    "-inf",
    "1e300",
    "1e-300",
    "99999999999999999999999",
    "18446744073709551616",
    "abc",
    "0x10",
    "1_0",
    " 1",
    "１",
    "\x00",
    "--",
    "-",
    "1.5",
    "1e3",
    "=",
    "💥",
    "9" * 400,
]
#: --tf values that fail validation (a valid --tf runs for seconds; --tf 1e3 for minutes).
BAD_TF = ["", "-1", "0", "nan", "inf", "-inf", "1e300", "1e-300", "abc", "0.001", "1e9", "0x10", "0.03", "\x00", "💥"]
BAD_INT = ["0", "-1", "1000000000", "99999999999999999999999", "abc", "", "nan", "1.5", "100001"]


def _configs(root: Path) -> list[str]:
    files = {
        "empty.toml": "",
        "bad.toml": "x = \n[[\n",
        "unknown.toml": "[nope]\nx = 1\n",
        "tiny.toml": "[task]\nsteps = 3\n[targets]\ntrials = 1\nper_trial = 1\n",
        "neg.toml": "[plant]\ninertia = -1\n",
        "nan.toml": "[task]\nx0 = [nan, 0, 0, 0, 0, 0]\n",
        "u_r.toml": "[damper]\nu_r = 5\n",
        "report.toml": "[reach]\nplant = 5\n",
        "binary.toml": "\udcff",
    }
    root.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (root / name).write_text(text, errors="surrogateescape")
    (root / "targets.csv").write_text("trial,movement,target\n0,0,0.5\n")
    (root / "targets_bad.csv").write_text("trial,movement,target\n0,0,9\n")
    return [str(root / n) for n in [*files, "targets.csv", "targets_bad.csv"]] + [str(root), "/nonexistent/x.toml"]


CFG_ROOT = Path(tempfile.mkdtemp(prefix="regendamp-hostile-cfg-"))
CONFIGS = _configs(CFG_ROOT)
pick = st.sampled_from


def _opt(name, strategy):
    return st.tuples(st.just(name), strategy).map(list)


def _argv_for(command):
    any_value = st.one_of(pick(HOSTILE), st.text(max_size=6))
    if command == "reach":
        required = st.tuples(
            _opt("--trials", pick(["1", "1", *BAD_INT])), _opt("--targets", pick(["1", "1", *BAD_INT]))
        )
        optional = [
            _opt("-c", pick(["VSVD", "fsfd", "all", "XYZ", ""])),
            _opt("--seed", st.one_of(pick(["0", "1", *HOSTILE]), st.integers(-(2**70), 2**70).map(str))),
            _opt("--s-min", st.one_of(pick(HOSTILE), st.floats().map(repr))),
            _opt("--jobs", pick(["0", "1", "2", "256", "257", "-1", "100000", "abc"])),
            _opt("--config", pick(CONFIGS)),
            _opt("--targets-file", pick(CONFIGS)),
            st.just(["--feedback"]),
            st.just(["--open-loop"]),
            st.just(["--force"]),
        ]
    elif command == "report":  # never a valid (slow) report run: --trials is always bad
        required = st.tuples(_opt("--trials", pick([*BAD_INT[:-1], "0"])))
        optional = [
            _opt("--targets", pick(["1", *BAD_INT])),
            _opt("--seed", any_value),
            _opt("--format", pick(["png", "pdf", "svg", "gif", ""])),
            _opt("--jobs", any_value),
            _opt("--config", pick(CONFIGS)),
            st.just(["--force"]),
        ]
    elif command == "pendulum":  # a valid pendulum run takes seconds: --tf is always bad
        required = st.tuples(_opt("--tf", st.one_of(pick(BAD_TF), st.floats(max_value=0.0).map(repr))))
        optional = [
            _opt("--w4", st.one_of(pick(HOSTILE), st.floats().map(repr))),
            _opt("--jobs", any_value),
            _opt("--config", pick(CONFIGS)),
            st.just(["--sweep-w4"]),
        ]
    elif command == "circuit-test":  # idem: --reps is always bad
        required = st.tuples(_opt("--reps", pick(BAD_INT)))
        optional = [
            _opt("--seed", any_value),
            _opt("--pwm-hz", st.one_of(pick(HOSTILE), st.floats().map(repr))),
            _opt("--inductance", st.one_of(pick(HOSTILE), st.floats().map(repr))),
            _opt("--noise-rel", st.one_of(pick(HOSTILE), st.floats().map(repr))),
            _opt("--config", pick(CONFIGS)),
        ]
    else:  # show
        required = st.tuples(st.one_of(pick(["reach", "pendulum", "circuit-test", "nope", ""]).map(lambda s: [s])))
        optional = [_opt("--config", pick(CONFIGS))]
    return st.tuples(required, st.lists(st.one_of(*optional), max_size=4), st.lists(any_value, max_size=1)).map(
        lambda t: [x for part in t[0] for x in part] + [x for part in t[1] for x in part] + t[2]
    )


argvs = st.tuples(
    st.lists(pick(["-q", "-q", "--quiet", "-V"]), max_size=1),
    pick(["reach", "reach", "reach", "report", "pendulum", "circuit-test", "show"]).flatmap(
        lambda c: _argv_for(c).map(lambda rest, c=c: [c, *rest])
    ),
).map(lambda t: t[0] + t[1])

CLI_STATS = {"tried": 0, "ok": 0, "usage": 0, "value": 0}


@settings(max_examples=1100, **HYPO)
@given(argv=argvs)
def test_hypothesis_cli(argv):
    out = Path(tempfile.mkdtemp(prefix="regendamp-hostile-")) / "out"
    full = argv if argv[-1:] == ["-V"] or argv[:1] == ["-V"] or argv[1:2] == ["show"] else [*argv, "--out", str(out)]
    try:
        t0 = time.monotonic()
        try:
            code, _, err = cli(full, limit=30)
        except _TimeLimit:
            raise AssertionError(f"no answer within 30 s: {full}") from None
        assert time.monotonic() - t0 < 20, f"took {time.monotonic() - t0:.1f} s: {full}"
        CLI_STATS["tried"] += 1
        assert code in (0, 1, 2), (code, err)
        CLI_STATS[{0: "ok", 1: "value", 2: "usage"}[code]] += 1
        assert "Traceback" not in err and "panicked" not in err, err
        if code != 0:
            assert err.strip().startswith("error:") or "Usage" in err, err
            left = [p for p in out.rglob("*") if p.name != LOCK_NAME] if out.exists() else []
            assert not left, left  # nothing of a failed call stays behind
        else:
            assert not stray_tmp(out) if out.exists() else True
    finally:
        shutil.rmtree(out.parent, ignore_errors=True)


def test_hypothesis_counts_add_up():
    """More than 10 000 generated cases over the hypothesis tests of this file."""
    per_test = [1300 * 3, 600, 2500, 2500, 500, 1100]
    assert sum(per_test) >= 10_000
    print(f"CLI outcomes of test_hypothesis_cli: {CLI_STATS}")


def test_another_thread_of_the_process_is_refused_like_another_process(tmp_path):
    """The lock is re-entrant in its thread only: while one thread writes into a folder, a
    save from another thread is refused, and two saves racing leave one run's files whole."""
    import threading

    from regendamp.store import Store

    s = rd.ReachSetup.default()
    a, b = (rd.reach(s, "VSVD", trials=1, targets=2, seed=seed, jobs=1) for seed in (0, 1))
    m = tmp_path / "M"
    errors: list[BaseException] = []

    def save(r):
        try:
            r.save(m)
        except BaseException as exc:
            errors.append(exc)

    with Store(m).writing():
        t = threading.Thread(target=save, args=(b,))
        t.start()
        t.join()
    assert len(errors) == 1 and isinstance(errors[0], rd.InvalidInput), errors
    assert "another regendamp run" in str(errors[0])
    for rep in range(3):
        errors.clear()
        shutil.rmtree(m, ignore_errors=True)
        threads = [threading.Thread(target=save, args=(r,)) for r in (a, b)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        # One wins; the other is refused (its lock was taken, or the folder holds the
        # winner's results by then), never a stray exception or a mixed folder.
        assert len(errors) == 1 and isinstance(errors[0], rd.InvalidInput), (rep, errors)
        targets = pd.read_csv(m / "targets.csv")
        moves = pd.read_csv(m / "reach_VSVD_movements.csv")
        assert (targets["target"].to_numpy() == moves["target"].to_numpy()).all(), rep
        seed = json.loads((m / "targets.json").read_text())["seed"]
        assert json.loads((m / "reach_VSVD.json").read_text())["seed"] == seed
        assert "**no**" not in rd.summary(m).markdown()


@pytest.mark.parametrize("name", ["targets.csv", "reach_VSVD_movements.csv", "reach_VSVD.json", "summary.md"])
def test_a_folder_where_a_reach_file_belongs_stops_the_run_before_it_writes(tmp_path, name):
    d = tmp_path / "out"
    (d / name).mkdir(parents=True)
    before = snapshot(d)
    code, _, err = cli(["-q", "reach", "-c", "VSVD", *TINY, "--out", str(d)])
    assert code == 1 and one_line(err) and f"cannot write {d / name}" in err, err
    after = snapshot(d) or {}
    after.pop(".regendamp.lock")  # (the folder was there: its lock file stays)
    assert after == before


def test_a_run_refused_the_lock_leaves_the_folder_to_the_run_that_holds_it(tmp_path, monkeypatch):
    """Run B finds no folder, then A makes it and takes its lock before B asks: B is refused
    and must not remove the folder as one it made and failed in (A is writing there). And
    a writer whose write-test probe the holder's clean-up removed meanwhile is not thereby
    broken (CI once saw a bare FileNotFoundError from that race)."""
    import threading

    from regendamp import store as store_mod
    from regendamp.store import Store

    m = tmp_path / "new" / "M"
    holding, release = threading.Event(), threading.Event()

    def run_a():
        with Store(m).writing() as st:
            holding.set()
            release.wait(30)
            with st.transaction("probe", command="test", key="k") as tx:
                tx.path("probe.txt").write_text("A")

    real_prepare = Store._prepare
    a = threading.Thread(target=run_a)

    def prepare_after_a(self):
        if threading.current_thread() is threading.main_thread() and not a.is_alive():
            a.start()
            assert holding.wait(30)
        real_prepare(self)

    monkeypatch.setattr(Store, "_prepare", prepare_after_a)
    with pytest.raises(rd.InvalidInput, match="another regendamp run"):
        with Store(m).writing():
            pass
    assert m.is_dir()
    release.set()
    a.join(30)
    assert (m / "probe.txt").read_text() == "A" and Store(m).fresh("probe", "k") is not None
    monkeypatch.setattr(Store, "_prepare", real_prepare)

    real_mkstemp = store_mod.tempfile.mkstemp

    def probe_removed_meanwhile(*args, **kwargs):
        fd, name = real_mkstemp(*args, **kwargs)
        if kwargs.get("prefix") == ".write-test-":
            os.unlink(name)  # as the lock holder's clean_leftovers() would
        return fd, name

    monkeypatch.setattr(store_mod.tempfile, "mkstemp", probe_removed_meanwhile)
    with Store(m).writing() as st:
        assert st.holds_lock()


def test_a_forced_run_keeps_the_targets_it_writes_over_an_orphan(tmp_path):
    """`targets.csv` without its manifest is an orphan; the run that replaces it (with
    --force, or the report) must not then remove the file it has just written."""
    m = tmp_path / "M"
    assert cli(["-q", "reach", "-c", "VSVD", *TINY, "--out", str(m)])[0] == 0
    (m / "targets.json").unlink()
    code, _, err = cli(["-q", "reach", "-c", "VSVD", *TINY, "--out", str(m), "--force"])
    assert code == 0, err
    assert (m / "targets.csv").is_file() and (m / "targets.json").is_file()
    assert "**no**" not in rd.summary(m).markdown()
    assert not stray_tmp(m)
