"""Ctrl-C and kill -9 at random moments: the results of the reruns are an uninterrupted run's.

20 SIGINTs and 10 SIGKILLs, one per run, at seeded random moments, to
`regendamp reach -c all --trials 3 --targets 4 --out D` and
`regendamp report --trials 2 --targets 3 --out D2`, each run continuing in the same folder;
then one uninterrupted rerun. Every table (CSV, Parquet) must equal an uninterrupted run's
(timing columns dropped), with no `.tmp` file and no `.cache` left. The same for a sweep
and a robustness study on a Dask cluster: Ctrl-C ends them with one line and 130 (no
Dask tracebacks), and the rerun's tables are an uninterrupted local run's.

The moments are drawn after the child has finished importing (it holds its output folder's
lock file open): a Ctrl-C during the imports is test_ctrl_c_during_startup (a known bug).
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

from regendamp.store import LOCK_NAME

SCRIPT = Path(sys.executable).with_name("regendamp")
COMMAND = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "regendamp.cli"]
REACH = ["-q", "reach", "-c", "all", "--trials", "3", "--targets", "4"]
REPORT = ["-q", "report", "--trials", "2", "--targets", "3"]
SEED = 20240517


def _start(argv: list[str], out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [*COMMAND, *argv, "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _holds_lock_file(pid: int, out: Path) -> bool:
    """Whether process `pid` has the folder's lock file open (it is past its imports)."""
    lock = str((out / LOCK_NAME).resolve())
    try:
        for fd in os.listdir(f"/proc/{pid}/fd"):
            try:
                if os.readlink(f"/proc/{pid}/fd/{fd}") == lock:
                    return True
            except OSError:
                continue
    except OSError:
        return False
    return False


def _wait_ready(proc: subprocess.Popen, out: Path, timeout: float = 60) -> float:
    t0 = time.monotonic()
    while proc.poll() is None and time.monotonic() - t0 < timeout:
        if _holds_lock_file(proc.pid, out):
            break
        time.sleep(0.005)
    return time.monotonic()


def _run(argv: list[str], out: Path, timeout: float = 300) -> tuple[int, str, float]:
    """An uninterrupted run; (exit code, stderr, seconds from readiness to exit)."""
    proc = _start(argv, out)
    ready = _wait_ready(proc, out)
    _, err = proc.communicate(timeout=timeout)
    return proc.returncode, err, time.monotonic() - ready


def _tables(folder: Path) -> dict[str, pd.DataFrame]:
    tables = {}
    for p in sorted(folder.iterdir()):
        if p.suffix == ".csv":
            df = pd.read_csv(p)
        elif p.suffix == ".parquet":
            df = pd.read_parquet(p)
        else:
            continue
        timing = [c for c in df.columns if c in ("solve_time", "wall_time") or c.startswith("replan_time_")]
        tables[p.name] = df.drop(columns=timing)
    return tables


def _leftovers(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.name.endswith(".tmp") or p.name.startswith(".write-test-")]


def _interrupt_series(
    argv: list[str], folder: Path, reference: Path, sigs: list[int], rng: random.Random, log: list[str]
) -> None:
    code, err, span = _run(argv, reference)
    assert code == 0, err
    for i, sig in enumerate(sigs):
        proc = _start(argv, folder)
        ready = _wait_ready(proc, folder)
        delay = rng.uniform(0.0, 1.1 * span)
        while proc.poll() is None and time.monotonic() - ready < delay:
            time.sleep(0.002)
        sent = proc.poll() is None
        if sent:
            proc.send_signal(sig)
        _, err = proc.communicate(timeout=300)
        name = signal.Signals(sig).name
        log.append(f"{argv[1]} #{i} {name} after {delay:.2f} s: exit {proc.returncode}")
        assert "panicked" not in err and "Traceback" not in err, (name, delay, err)
        if sig == signal.SIGINT:
            assert proc.returncode in (130, 0), (delay, proc.returncode, err)
            if proc.returncode == 130:
                lines = [ln for ln in err.splitlines() if ln.strip()]
                assert len(lines) == 1 and "interrupted" in lines[0], err
        else:
            assert proc.returncode in (-signal.SIGKILL, 0), (delay, proc.returncode, err)
    code, err, _ = _run(argv, folder)
    assert code == 0, err
    ref, got = _tables(reference), _tables(folder)
    assert sorted(got) == sorted(ref)
    for name in ref:
        pd.testing.assert_frame_equal(got[name], ref[name], check_exact=True, obj=name)
    assert not _leftovers(folder), _leftovers(folder)
    assert not (folder / ".cache").exists()


def test_interrupted_and_killed_runs_resume_to_the_same_tables(tmp_path):
    rng = random.Random(SEED)
    reach_sigs = [signal.SIGINT] * 12 + [signal.SIGKILL] * 6
    report_sigs = [signal.SIGINT] * 8 + [signal.SIGKILL] * 4
    rng.shuffle(reach_sigs)
    rng.shuffle(report_sigs)
    log: list[str] = []
    try:
        _interrupt_series(REACH, tmp_path / "D", tmp_path / "ref", reach_sigs, rng, log)
        _interrupt_series(REPORT, tmp_path / "D2", tmp_path / "ref2", report_sigs, rng, log)
    finally:
        print("\n".join(log))
    assert len(log) == 30


def test_second_ctrl_c_keeps_the_first_ones_work(tmp_path):
    """Two Ctrl-Cs in a row: exit 130, one line, and the rerun gives an uninterrupted run's tables."""
    argv = ["-q", "reach", "-c", "VSVD", "--trials", "4", "--targets", "4"]
    code, err, span = _run(argv, tmp_path / "ref")
    assert code == 0, err
    folder = tmp_path / "D"
    proc = _start(argv, folder)
    ready = _wait_ready(proc, folder)
    while proc.poll() is None and time.monotonic() - ready < 0.5 * span:
        time.sleep(0.002)
    for _ in range(2):
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            time.sleep(0.02)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode in (130, 0), err
    assert "panicked" not in err, err
    code, err, _ = _run(argv, folder)
    assert code == 0, err
    ref, got = _tables(tmp_path / "ref"), _tables(folder)
    assert sorted(got) == sorted(ref)
    for name in ref:
        pd.testing.assert_frame_equal(got[name], ref[name], check_exact=True, obj=name)
    assert not (folder / ".cache").exists()


def test_ctrl_c_during_startup(tmp_path):
    proc = subprocess.Popen(
        [*COMMAND, "-q", "reach", "-c", "VSVD", "--trials", "1", "--targets", "1", "--out", str(tmp_path / "D")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, (proc.returncode, err[-300:])
    assert "Traceback" not in err


def test_ctrl_c_burst_exits_130(tmp_path):
    codes = []
    for k in range(3):
        out = tmp_path / f"D{k}"
        proc = _start(["-q", "reach", "-c", "VSVD", "--trials", "2", "--targets", "2"], out)
        _wait_ready(proc, out)
        while proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            time.sleep(0.005)
        _, err = proc.communicate(timeout=60)
        codes.append((proc.returncode, err.strip()[-200:]))
    assert all(code == 130 for code, _ in codes), codes


SWEEP = """experiment = "reach"
conditions = ["VSFD", "VSVD"]
trials = 1
targets = 3
[[fields]]
path = "weights.w3"
values = [50.0, 200.0, 500.0, 2000.0]
"""
STUDY = """conditions = ["FSVD", "VSVD"]
modes = ["open", "mpc"]
trials = 1
targets = 2
[perturbations.nominal]
[perturbations.heavy]
"execution.plant_scale.inertia" = 1.25
"""


def test_interrupted_dask_studies_resume_to_the_local_tables(tmp_path):
    (tmp_path / "s.toml").write_text(SWEEP)
    (tmp_path / "r.toml").write_text(STUDY)
    rng = random.Random(SEED + 1)
    for name, study in (("sweep", "s.toml"), ("robustness", "r.toml")):
        local = ["-q", name, str(tmp_path / study)]
        dask = [*local, "--executor", "dask", "--workers", "2"]
        code, err, _ = _run(local, tmp_path / f"{name}-ref")
        assert code == 0, err
        folder = tmp_path / name
        for _ in range(3):
            proc = _start(dask, folder)
            ready = _wait_ready(proc, folder)
            delay = rng.uniform(0.5, 4.0)  # the cluster starts, then tasks run
            while proc.poll() is None and time.monotonic() - ready < delay:
                time.sleep(0.005)
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=300)
            assert proc.returncode in (130, 0), (name, delay, proc.returncode, err)
            assert "Traceback" not in err and "panicked" not in err, (name, delay, err)
            if proc.returncode == 130:
                lines = [ln for ln in err.splitlines() if ln.strip()]
                assert len(lines) == 1 and "interrupted" in lines[0], (name, delay, err)
        code, err, _ = _run(dask, folder)
        assert code == 0, err
        ref, got = _tables(tmp_path / f"{name}-ref"), _tables(folder)
        assert sorted(got) == sorted(ref)
        for t in ref:
            pd.testing.assert_frame_equal(got[t], ref[t], check_exact=True, obj=t)
        assert not _leftovers(folder) and not (folder / ".cache").exists()


def test_ctrl_c_in_the_first_milliseconds(tmp_path):
    """Ctrl-C as soon as the command starts, at a few delays: 130 and one line, never an
    import traceback (the handler is installed before the package's modules load). The
    delays start after the interpreter's own start-up (its `site` import, ~50 ms here),
    which no code of ours can reach."""
    for k, delay in enumerate((0.08, 0.1, 0.12, 0.15, 0.2, 0.3)):
        proc = _start(["-q", "reach", "-c", "VSVD", "--trials", "1", "--targets", "1"], tmp_path / f"D{k}")
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        # Before the interpreter is up, SIGINT's default action ends the process (-2):
        # nothing ran, nothing is printed.
        assert proc.returncode in (130, 0) or (proc.returncode == -2 and not err), (delay, proc.returncode, err[-400:])
        assert "Traceback" not in err, (delay, err[-400:])


def test_ctrl_c_stops_a_long_plan_without_a_callback():
    """`rd.plan` without a callback solves without the GIL; a Ctrl-C must still end it
    promptly (`Cancelled`), not after the whole solve."""
    code = (
        "import signal, sys, time, regendamp as rd\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "s = rd.ReachSetup.default().replace({'task.steps': 20000, 'solver.ilqr.max_iterations': 1000})\n"
        "print('ready', flush=True)\n"
        "t0 = time.monotonic()\n"
        "try:\n"
        "    rd.plan(s, 'VSVD', 0.8)\n"
        "    print('finished', time.monotonic() - t0)\n"
        "except rd.Cancelled as e:\n"
        "    print('cancelled', time.monotonic() - t0, e)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    # `Cancelled`, with the iterations made: the solve stopped where it was (the whole one
    # takes ~6 s on the development machine; before, the KeyboardInterrupt came after it).
    assert proc.returncode == 0 and out.startswith("cancelled"), (out, err[-300:])
    assert "interrupted by Ctrl-C after" in out


def test_an_error_raised_by_the_interrupt_is_told_as_the_interrupt():
    """A Ctrl-C that lands while a C extension initialises (scipy's, imported lazily by the
    paired comparisons) surfaces as `ImportError: initialization failed`, not as a
    KeyboardInterrupt (seen in CI). After Ctrl-C, such an error is the interrupt's: one line
    and 130, never a traceback; without Ctrl-C the same error is a bug and propagates."""
    import pytest
    import typer

    from regendamp import interrupts
    from regendamp.cli.console import handle_errors

    @handle_errors
    def failing_import() -> None:
        raise ImportError("initialization failed")

    interrupts.reset()
    with pytest.raises(ImportError):
        failing_import()
    interrupts._requested.set()
    try:
        with pytest.raises(typer.Exit) as stop:
            failing_import()
        assert stop.value.exit_code == 130
    finally:
        interrupts.reset()


def test_a_ctrl_c_raced_with_a_handler_switch_is_a_quiet_interrupt():
    """A Ctrl-C that lands while the SIGINT handler is switched (CPython then writes an
    unraisable `OSError: Signal 2 ignored due to race condition`, seen in CI after the
    command's last `quiet_exit`) is recorded as the interrupt, without a traceback; any
    other unraisable error still reaches the previous hook."""
    from types import SimpleNamespace

    from regendamp import interrupts

    seen: list[object] = []
    hook = interrupts.quiet_unraisable(seen.append)
    interrupts.reset()
    try:
        hook(SimpleNamespace(exc_value=OSError(f"Signal {int(signal.SIGINT)} ignored due to race condition")))
        assert seen == [] and interrupts.requested()
        interrupts.reset()
        other = SimpleNamespace(exc_value=OSError("Signal 15 ignored due to race condition"))
        hook(other)
        assert seen == [other] and not interrupts.requested()
    finally:
        interrupts.reset()
