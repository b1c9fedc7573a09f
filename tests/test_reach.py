"""The consecutive-reaching experiment: targets, determinism across --jobs, resume."""

import json
import math

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import regendamp as rd
from regendamp import schema, worker
from regendamp.cache import Cache
from regendamp.cli import app
from regendamp.errors import Cancelled
from regendamp.experiments import reach as reaching
from regendamp.store import CACHE_DIR, Store


def _files(out, cond):
    """A condition's result files (and its manifest), by kind."""
    return {**{k: out / v for k, v in reaching.files(cond).items()}, "meta": out / f"reach_{cond}.json"}


runner = CliRunner()
SMALL = ["--trials", "2", "--targets", "3"]
SETUP = rd.ReachSetup.default()


def test_targets_range_minimum_step_and_determinism():
    t = reaching.draw_targets(SETUP)
    assert len(t) == 20 * 25 and list(t.columns) == ["trial", "movement", "target"]
    assert t["target"].between(-math.pi / 3, math.pi / 3).all()
    arr = reaching.targets_array(t)
    steps = np.abs(np.diff(np.column_stack([np.zeros(20), arr]), axis=1))
    assert (steps >= math.pi / 6).all()
    pd.testing.assert_frame_equal(t, reaching.draw_targets(SETUP))
    # A trial's targets do not depend on how many trials are drawn.
    few = reaching.targets_array(reaching.draw_targets(reaching.with_targets(SETUP, trials=3)))
    np.testing.assert_array_equal(few, arr[:3])
    other = reaching.draw_targets(reaching.with_targets(SETUP, seed=1))
    assert not np.array_equal(arr, reaching.targets_array(other))
    # with_targets is replace() on the [targets] table.
    assert reaching.with_targets(SETUP, trials=3, seed=1) == SETUP.replace({"targets.trials": 3, "targets.seed": 1})
    assert reaching.with_targets(SETUP) == SETUP


def test_the_papers_minimum_step_is_rejected():
    with pytest.raises(ValueError, match="s_min") as info:
        reaching.draw_targets(reaching.with_targets(SETUP, s_min=math.pi / 3))
    assert isinstance(info.value, rd.ConfigError)


def _frames(out, cond="VSVD"):
    files = _files(out, cond)
    m = pd.read_csv(files["movements"]).drop(columns=[c for c in schema.TIMING_COLUMNS if c != "wall_time"])
    return m, pd.read_csv(files["trials"]), pd.read_parquet(files["traj"])


def test_identical_results_for_one_and_two_jobs(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    # The condition is case-insensitive.
    for d, j, cond in ((a, "1", "VSVD"), (b, "2", "vsvd")):
        r = runner.invoke(app, ["reach", "--condition", cond, *SMALL, "--jobs", j, "--out", str(d)])
        assert r.exit_code == 0, r.output
        assert "warning" not in r.output
    for fa, fb in zip(_frames(a), _frames(b), strict=True):
        pd.testing.assert_frame_equal(fa, fb)
    m, t, traj = _frames(a)
    files = _files(a, "VSVD")
    assert list(pd.read_csv(files["movements"]).columns) == reaching.MOVEMENTS.names
    assert list(t.columns) == reaching.TRIALS.names
    assert list(traj.columns) == reaching.TRAJECTORIES.names
    assert len(traj) == 2 * 3 * 75
    # Each movement starts where the previous one ended.
    for _, g in m.groupby("trial"):
        assert g["q_start"].iloc[0] == 0.0
    assert (m["status"] == "converged").all()
    meta = json.loads(files["meta"].read_text())
    assert meta["seed"] == 0 and meta["details"]["condition"] == "VSVD" and meta["regendamp_version"]
    assert meta["setup"]["targets"]["trials"] == 2
    assert rd.ReachSetup.from_dict(meta["setup"]) == reaching.with_targets(SETUP, trials=2, per_trial=3)
    pd.testing.assert_frame_equal(pd.read_csv(a / "targets.csv"), pd.read_csv(b / "targets.csv"))
    # The trial table aggregates the movements.
    g = m.groupby("trial")
    np.testing.assert_allclose(t["settling_time"], g["settling_time"].mean())
    np.testing.assert_allclose(t["E_rege"], g["E_rege"].sum())
    # The library call gives the same tables in memory, and saves the same files.
    res = rd.reach(SETUP, "VSVD", trials=2, targets=3, jobs=2)
    mem = res["vsvd"]
    timing = [c for c in schema.TIMING_COLUMNS if c != "wall_time"]
    # (pandas reads text as its string dtype; the library's tables hold Python strings.)
    pd.testing.assert_frame_equal(mem.movements.drop(columns=timing), m, check_dtype=False)
    pd.testing.assert_frame_equal(res.trials, t)
    pd.testing.assert_frame_equal(res.trajectories, traj)
    c = tmp_path / "c"
    res.save(c)
    for fa, fc in zip(_frames(a), _frames(c), strict=True):
        pd.testing.assert_frame_equal(fa, fc)
    pd.testing.assert_frame_equal(pd.read_csv(a / "targets.csv"), pd.read_csv(c / "targets.csv"))


def _run_into(out, setup, cond, targets, **kw):
    store = Store(out)
    with store.writing():
        return reaching.ensure(store, setup, [cond], targets, **kw)


def test_resume_after_an_interrupted_run(tmp_path, monkeypatch):
    monkeypatch.setattr(worker, "POLL_SECONDS", 0.001)
    setup = reaching.with_targets(SETUP, trials=5, per_trial=4)
    targets = reaching.draw_targets(setup)
    out = tmp_path / "run"
    out.mkdir()

    def interrupt(cond, done, total):
        if done >= 5:  # trial 0 finished, trial 1 under way
            raise KeyboardInterrupt

    with pytest.raises(Cancelled, match="resumes"):
        _run_into(out, setup, "VSVD", targets, jobs=1, progress=interrupt)
    # Nothing half-written: no result file, only the cache of finished trials.
    assert not any(p.exists() for p in _files(out, "VSVD").values())
    cached = list((out / CACHE_DIR).rglob("*-movements.parquet"))
    assert 1 <= len(cached) < 5
    results = _run_into(out, setup, "VSVD", targets, jobs=1)
    assert results["VSVD"].resumed_trials == len(cached)
    assert not (out / CACHE_DIR).exists()
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    again = _run_into(fresh, setup, "VSVD", targets, jobs=2)
    assert again["VSVD"].resumed_trials == 0
    for fa, fb in zip(_frames(out, "VSVD"), _frames(fresh, "VSVD"), strict=True):
        pd.testing.assert_frame_equal(fa, fb)
    meta = json.loads(_files(out, "VSVD")["meta"].read_text())
    assert meta["details"]["resumed_trials"] == len(cached)


def test_resume_in_memory_and_interrupt_without_cache(tmp_path, monkeypatch):
    monkeypatch.setattr(worker, "POLL_SECONDS", 0.001)
    setup = reaching.with_targets(SETUP, trials=4, per_trial=3)
    targets = reaching.draw_targets(setup)

    def interrupt(stage, done, total):
        if done >= 4:
            raise KeyboardInterrupt

    # Without a cache an interrupted run keeps nothing, and says so.
    with pytest.raises(Cancelled, match="interrupted") as info:
        reaching.run_condition(setup, "VSVD", targets, jobs=1, progress=interrupt)
    assert "resumes" not in str(info.value)
    cache = Cache(tmp_path / "reach")  # the cache alone, no folder lock
    with pytest.raises(Cancelled, match="resumes"):
        reaching.run_condition(setup, "VSVD", targets, jobs=1, progress=interrupt, cache=cache)
    cached = list(cache.folder.rglob("*-movements.parquet"))
    assert 1 <= len(cached) < 4
    progress = []
    res = reaching.run_condition(
        setup, "VSVD", targets, jobs=1, progress=lambda s, d, n: progress.append((d, n)), cache=cache
    )
    assert res.resumed_trials == len(cached)
    assert progress[-1] == (12, 12)
    fresh = reaching.run_condition(setup, "VSVD", targets, jobs=2)
    drop = [c for c in schema.TIMING_COLUMNS if c != "wall_time"]
    pd.testing.assert_frame_equal(res.movements.drop(columns=drop), fresh.movements.drop(columns=drop))
    pd.testing.assert_frame_equal(res.trials, fresh.trials)
    pd.testing.assert_frame_equal(res.trajectories, fresh.trajectories)
    # Other settings do not resume from that cache.
    other = reaching.run_condition(setup.replace({"weights.w4": 2e-6}), "VSVD", targets, jobs=2, cache=cache)
    assert other.resumed_trials == 0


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
    # FSFD fixes every command: nothing to optimise, and nothing to warn about.
    assert (m["status"] == "nothing_to_optimise").all() and (m["iterations"] == 0).all()
    assert "warning" not in r.output
    json.loads((out / "targets.json").read_text())  # the replayed file's manifest
    # The library reads the same file and replays it.
    table = rd.read_targets(tf, SETUP)
    res = rd.reach(SETUP, "FSFD", target_table=table, jobs=1)
    np.testing.assert_allclose(res.movements["target"], [0.5, -0.4, -0.8, 0.1])
    with pytest.raises(rd.InvalidInput, match="not both"):
        rd.reach(SETUP, "FSFD", target_table=table, trials=2)
    bad = tmp_path / "bad.csv"
    bad.write_text("trial,movement\n0,0\n")
    r = runner.invoke(app, ["reach", "-c", "FSFD", "--targets-file", str(bad), "--out", str(tmp_path / "o2")])
    assert r.exit_code == 1 and "lacks column" in r.output
    # A target where the joint cannot rest is rejected before anything runs.
    far = tmp_path / "far.csv"
    far.write_text("trial,movement,target\n0,0,0.5\n0,1,1.5\n")
    r = runner.invoke(app, ["reach", "-c", "FSFD", "--targets-file", str(far), "--out", str(tmp_path / "o3")])
    assert r.exit_code == 1 and "bounds.u1" in r.output
    assert not (tmp_path / "o3").exists()
    with pytest.raises(rd.InvalidInput, match=r"bounds\.u1"):
        rd.read_targets(far, SETUP)
    # Drawing options and a targets file do not go together.
    for flag in (["--trials", "2"], ["--seed", "1"], ["--s-min", "0.3"], ["--targets", "2"]):
        r = runner.invoke(app, ["reach", "-c", "FSFD", "--targets-file", str(tf), *flag, "--out", str(tmp_path / "o4")])
        assert r.exit_code == 2, (flag, r.output)
    assert not (tmp_path / "o4").exists()


def test_bad_reach_input(tmp_path):
    r = runner.invoke(app, ["reach", "--condition", "XXXX", "--out", str(tmp_path)])
    assert r.exit_code == 2
    r = runner.invoke(app, ["reach", "--trials", "0", "--out", str(tmp_path)])
    assert r.exit_code == 2
    r = runner.invoke(app, ["reach", "--s-min", "nan", "--out", str(tmp_path)])
    assert r.exit_code == 2
    r = runner.invoke(app, ["reach", "--s-min", "1.2", *SMALL, "--out", str(tmp_path / "x")])
    assert r.exit_code == 1 and "s_min" in r.output
    assert not (tmp_path / "x").exists()
    with pytest.raises(rd.InvalidInput, match="unknown condition"):
        rd.reach(SETUP, "XXXX", trials=1, targets=1)


def test_execution_modes_on_a_mismatched_plant(tmp_path):
    cfgfile = tmp_path / "heavy.toml"
    cfgfile.write_text("[execution.plant]\ninertia = 0.0045\n[targets]\ntrials = 1\nper_trial = 3\n")
    finals, moves = {}, {}
    for mode in ("open", "gains", "mpc"):
        out = tmp_path / mode
        r = runner.invoke(
            app, ["reach", "-c", "VSVD", "--config", str(cfgfile), "--execution", mode, "--out", str(out)]
        )
        assert r.exit_code == 0, r.output
        moves[mode] = pd.read_csv(out / "reach_VSVD_movements.csv")
        finals[mode] = moves[mode]["final_error"].sum()
        meta = json.loads((out / "reach_VSVD.json").read_text())
        assert meta["setup"]["execution"]["plant"] == {"inertia": 0.0045}
        assert meta["setup"]["execution"]["mode"] == mode
        assert (moves[mode]["mode"] == mode).all()
    assert finals["gains"] < 0.2 * finals["open"]
    assert finals["mpc"] < 0.2 * finals["open"]
    assert (moves["open"]["replans"] == 0).all() and (moves["mpc"]["replans"] == 74).all()
    assert (moves["mpc"]["replan_time_max"] >= moves["mpc"]["replan_time_mean"]).all()
    assert (moves["mpc"]["replan_iterations_mean"] <= 3).all()
    # The same through the library.
    heavy = rd.ReachSetup.from_toml(cfgfile)
    assert heavy == SETUP.replace({"execution.plant.inertia": 0.0045, "targets.trials": 1, "targets.per_trial": 3})
    lib = rd.reach(heavy.replace({"execution.mode": "gains"}), "VSVD", jobs=1)
    np.testing.assert_allclose(lib.movements["final_error"].sum(), finals["gains"], rtol=1e-12)
    # MPC re-planning from the last plan's feedback law: a run of its own, as good here.
    policy = rd.reach(heavy.replace({"execution.mode": "mpc", "execution.mpc.warm_start": "policy"}), "VSVD", jobs=1)
    assert policy.movements["final_error"].sum() < 0.2 * finals["open"]
    assert not np.array_equal(policy.movements["final_error"], moves["mpc"]["final_error"])
    with pytest.raises(rd.ConfigError, match=r"execution\.mpc\.warm_start"):
        heavy.replace({"execution.mpc.warm_start": "feedback"})
    bad = tmp_path / "bad.toml"
    bad.write_text("[execution.plant]\nmass = 1.0\n")
    r = runner.invoke(app, ["reach", "-c", "VSVD", "--config", str(bad), "--out", str(tmp_path / "bad")])
    assert r.exit_code == 1 and "execution.plant" in r.output
    r = runner.invoke(app, ["reach", "--execution", "closed", "--out", str(tmp_path / "bad2")])
    assert r.exit_code == 2


def test_plans_that_did_not_converge_are_warned_about(tmp_path):
    cfgfile = tmp_path / "short.toml"
    cfgfile.write_text("[solver.ilqr]\nmax_iterations = 1\n[targets]\ntrials = 1\nper_trial = 2\n")
    r = runner.invoke(app, ["reach", "-c", "VSVD", "--config", str(cfgfile), "--out", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    assert "warning: VSVD: 2 of 2 plans did not converge (2 iteration_limit)" in r.output
    m = pd.read_csv(tmp_path / "o" / "reach_VSVD_movements.csv")
    assert (m["status"] == "iteration_limit").all()


def test_a_fresh_runs_first_progress_report_is_of_nothing_done():
    """The first report says what was done before the run (nothing here; resumed trials
    otherwise), not what the core finished before the first poll: the command's "N of M
    to do" note reads it as resumed work."""
    seen = []
    rd.reach(rd.ReachSetup.default(), "VSVD", trials=2, targets=3, seed=0, jobs=1, progress=lambda *a: seen.append(a))
    assert seen[0] == ("reach VSVD", 0, 6) and seen[-1] == ("reach VSVD", 6, 6), seen
