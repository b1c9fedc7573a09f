"""The consecutive-reaching experiment: targets, determinism across --jobs, resume."""

import json
import math

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from regendamp import reach
from regendamp.cli import app
from regendamp.errors import Cancelled

runner = CliRunner()
SMALL = ["--trials", "2", "--targets", "3"]


def test_targets_range_minimum_step_and_determinism():
    cfg = reach.ReachConfig()
    t = reach.draw_targets(cfg)
    assert len(t) == 20 * 25 and list(t.columns) == reach.TARGET_COLUMNS
    assert t["target"].between(-math.pi / 3, math.pi / 3).all()
    arr = reach.targets_array(t)
    steps = np.abs(np.diff(np.column_stack([np.zeros(20), arr]), axis=1))
    assert (steps >= math.pi / 6).all()
    pd.testing.assert_frame_equal(t, reach.draw_targets(cfg))
    # A trial's targets do not depend on how many trials are drawn.
    few = reach.targets_array(reach.draw_targets(cfg.with_targets(trials=3)))
    np.testing.assert_array_equal(few, arr[:3])
    assert not np.array_equal(arr, reach.targets_array(reach.draw_targets(cfg.with_targets(seed=1))))


def test_the_papers_minimum_step_is_rejected():
    with pytest.raises(ValueError, match="s_min"):
        reach.draw_targets(reach.ReachConfig().with_targets(s_min=math.pi / 3))


def _frames(out, cond="VSVD"):
    files = reach.output_files(out, cond)
    m = pd.read_csv(files["movements"]).drop(columns=list(reach.TIMING_COLUMNS))
    return m, pd.read_csv(files["trials"]), pd.read_parquet(files["traj"])


def test_identical_results_for_one_and_two_jobs(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for d, j in ((a, "1"), (b, "2")):
        r = runner.invoke(app, ["reach", "--condition", "VSVD", *SMALL, "--jobs", j, "--out", str(d)])
        assert r.exit_code == 0, r.output
    for fa, fb in zip(_frames(a), _frames(b), strict=True):
        pd.testing.assert_frame_equal(fa, fb)
    m, t, traj = _frames(a)
    assert list(pd.read_csv(reach.output_files(a, "VSVD")["movements"]).columns) == reach.MOVEMENT_COLUMNS
    assert list(t.columns) == reach.TRIAL_COLUMNS
    assert list(traj.columns) == reach.TRAJ_COLUMNS
    assert len(traj) == 2 * 3 * 75
    # Each movement starts where the previous one ended.
    for _, g in m.groupby("trial"):
        assert g["q_start"].iloc[0] == 0.0
    assert (m["status"] == "converged").all()
    meta = json.loads(reach.output_files(a, "VSVD")["meta"].read_text())
    assert meta["seed"] == 0 and meta["parameters"]["condition"] == "VSVD" and meta["regendamp_version"]
    pd.testing.assert_frame_equal(pd.read_csv(a / "targets.csv"), pd.read_csv(b / "targets.csv"))
    # The trial table aggregates the movements.
    g = m.groupby("trial")
    np.testing.assert_allclose(t["settling_time"], g["settling_time"].mean())
    np.testing.assert_allclose(t["E_rege"], g["E_rege"].sum())


def test_resume_after_an_interrupted_run(tmp_path, monkeypatch):
    monkeypatch.setattr(reach, "POLL_SECONDS", 0.001)
    cfg = reach.ReachConfig().with_targets(trials=5, per_trial=4)
    targets = reach.draw_targets(cfg)
    out = tmp_path / "run"
    out.mkdir()

    def interrupt(done, total):
        if done >= 5:  # trial 0 finished, trial 1 under way
            raise KeyboardInterrupt

    with pytest.raises(Cancelled, match="resumes"):
        reach.run_condition(cfg, "VSVD", targets, out, jobs=1, on_progress=interrupt)
    # Nothing half-written: no result file, only the cache of finished trials.
    assert not any(p.exists() for p in reach.output_files(out, "VSVD").values())
    cached = list((out / ".reach-cache").rglob("*_movements.parquet"))
    assert 1 <= len(cached) < 5
    res = reach.run_condition(cfg, "VSVD", targets, out, jobs=1)
    assert res.resumed_trials == len(cached)
    assert not (out / ".reach-cache").exists()
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    reach.run_condition(cfg, "VSVD", targets, fresh, jobs=2)
    for fa, fb in zip(_frames(out, "VSVD"), _frames(fresh, "VSVD"), strict=True):
        pd.testing.assert_frame_equal(fa, fb)


def test_targets_file_replay(tmp_path):
    tf = tmp_path / "hw.csv"
    pd.DataFrame({"trial": [0, 0, 1, 1], "movement": [0, 1, 0, 1], "target": [0.5, -0.4, -0.8, 0.1]}).to_csv(
        tf, index=False
    )
    out = tmp_path / "out"
    r = runner.invoke(app, ["reach", "-c", "FSFD", "--targets-file", str(tf), "--out", str(out)])
    assert r.exit_code == 0, r.output
    m = pd.read_csv(out / "reach_FSFD_movements.csv")
    np.testing.assert_allclose(m["target"], [0.5, -0.4, -0.8, 0.1])
    bad = tmp_path / "bad.csv"
    bad.write_text("trial,movement\n0,0\n")
    r = runner.invoke(app, ["reach", "-c", "FSFD", "--targets-file", str(bad), "--out", str(tmp_path / "o2")])
    assert r.exit_code == 1 and "lacks column" in r.output


def test_bad_reach_input(tmp_path):
    r = runner.invoke(app, ["reach", "--condition", "XXXX", "--out", str(tmp_path)])
    assert r.exit_code == 2
    r = runner.invoke(app, ["reach", "--trials", "0", "--out", str(tmp_path)])
    assert r.exit_code == 2
    r = runner.invoke(app, ["reach", "--s-min", "nan", "--out", str(tmp_path)])
    assert r.exit_code == 2
    r = runner.invoke(app, ["reach", "--s-min", "1.2", *SMALL, "--out", str(tmp_path / "x")])
    assert r.exit_code == 1 and "s_min" in r.output


def test_feedback_execution_on_a_mismatched_plant(tmp_path):
    cfgfile = tmp_path / "heavy.toml"
    cfgfile.write_text("[execution.plant]\ninertia = 0.0045\n[targets]\ntrials = 1\nper_trial = 3\n")
    finals = {}
    for mode in ("--open-loop", "--feedback"):
        out = tmp_path / mode.strip("-")
        r = runner.invoke(app, ["reach", "-c", "VSVD", "--config", str(cfgfile), mode, "--out", str(out)])
        assert r.exit_code == 0, r.output
        finals[mode] = pd.read_csv(out / "reach_VSVD_movements.csv")["final_error"].sum()
        meta = json.loads((out / "reach_VSVD.json").read_text())
        assert meta["parameters"]["config"]["execution"]["plant"] == {"inertia": 0.0045}
        assert meta["parameters"]["config"]["execution"]["feedback"] == (mode == "--feedback")
    assert finals["--feedback"] < 0.2 * finals["--open-loop"]
    bad = tmp_path / "bad.toml"
    bad.write_text("[execution.plant]\nmass = 1.0\n")
    r = runner.invoke(app, ["reach", "-c", "VSVD", "--config", str(bad), "--out", str(tmp_path / "bad")])
    assert r.exit_code == 1 and "execution.plant" in r.output
