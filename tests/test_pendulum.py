"""The pendulum study end to end: the command's files, columns and physics."""

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import regendamp as rd
from regendamp.cli import app
from regendamp.experiments import pendulum

runner = CliRunner()


def test_command_writes_the_tables_and_figure(out):
    r = runner.invoke(app, ["pendulum", "--out", str(out), "--jobs", "1"])
    assert r.exit_code == 0, r.output
    assert "warning" not in r.output  # every case's plan is one to trust
    s = pd.read_csv(out / "pendulum.csv")
    assert list(s.columns) == pendulum.SUMMARY.names
    assert list(s["case"]) == list(pendulum.CASES)
    t = pd.read_csv(out / "pendulum_traj.csv")
    assert list(t.columns) == pendulum.TRAJECTORIES.names
    assert len(t) == 5 * 51
    assert (out / "pendulum.png").exists()
    meta = json.loads((out / "pendulum.json").read_text())
    assert meta["setup"]["weights"]["w4"] == 0.01
    assert rd.PendulumSetup.from_dict(meta["setup"]) == rd.PendulumSetup.default()
    m = s.set_index("case")
    # Energies close: E_net = E − E_rege; dynamic braking harvests nothing.
    assert (m["E_net"] - (m["E"] - m["E_rege"])).abs().max() < 1e-9
    assert m.loc["dynamic", "E_rege"] == 0
    # The critically damped case uses k = 100 throughout and does not overshoot.
    crit = t[t["case"] == "critical"]
    assert (crit["k"] == 100.0).all() and m.loc["critical", "peak_overshoot"] < 1e-3
    assert (m["final_error"] < 0.01).all()
    assert (m.drop(index="critical")["status"] == "converged").all()
    assert m.loc["critical", "status"] == "nothing_to_optimise" and m.loc["critical", "iterations"] == 0
    # The library gives the same tables in memory.
    res = rd.pendulum(rd.PendulumSetup.default(), jobs=2)
    pd.testing.assert_frame_equal(res.table, s)
    pd.testing.assert_frame_equal(res.trajectories, t)
    assert res.sweep is None and [x["case"] for x in res.raw] == list(pendulum.CASES)


def test_horizon_and_weight_flags_and_sweep(out):
    r = runner.invoke(app, ["pendulum", "--tf", "0.8", "--w4", "0.1", "--sweep-w4", "--out", str(out)])
    assert r.exit_code == 0, r.output
    t = pd.read_csv(out / "pendulum_traj.csv")
    assert t["t"].max() == 0.8
    meta = json.loads((out / "pendulum.json").read_text())
    assert meta["setup"]["task"]["tf"] == 0.8 and meta["setup"]["weights"]["w4"] == 0.1
    sw = pd.read_csv(out / "pendulum_sweep.csv")
    setup = rd.PendulumSetup.default()
    assert list(sw.columns) == pendulum.SWEEP.names
    assert len(sw) == len(setup["sweep.w4"]) * len(setup["sweep.tf"])
    assert (sw["eta"] <= setup["damper.alpha"] + 1e-3).all()
    assert (out / "pendulum_sweep.png").exists()


def test_cases_subset_matches_the_full_study():
    setup = rd.PendulumSetup.default()
    full = rd.pendulum(setup, jobs=1).table.set_index("case")
    two = rd.pendulum(setup, cases=("dynamic", "hybrid"), jobs=2).table.set_index("case")
    assert list(two.index) == ["dynamic", "hybrid"]
    pd.testing.assert_frame_equal(two, full.loc[["dynamic", "hybrid"]])
    # Each case's planned controls, executed open loop with that case's module, give the
    # study's states, stiffness and damping.
    for raw in rd.pendulum(setup, jobs=2).raw:
        traj = rd.simulate(setup, raw["controls"], case=raw["case"])
        np.testing.assert_allclose(traj.states, raw["states"], atol=1e-12)
        np.testing.assert_allclose(traj.observations["stiffness"], raw["stiffness"], atol=1e-12)
        np.testing.assert_allclose(traj.observations["damping"], raw["damping"], atol=1e-12)


def test_horizon_must_be_whole_intervals(out):
    r = runner.invoke(app, ["pendulum", "--tf", "0.333", "--out", str(out)])
    assert r.exit_code == 1 and "whole number of control intervals" in r.output
    assert not out.exists() or not any(out.iterdir())
    with pytest.raises(rd.ConfigError, match=r"^task\.tf.*whole number of control intervals"):
        rd.PendulumSetup.default().replace({"task.tf": 0.333})
