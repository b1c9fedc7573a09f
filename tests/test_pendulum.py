"""The pendulum study end to end: the command's files, columns and physics."""

import json

import pandas as pd
from typer.testing import CliRunner

from regendamp import pendulum
from regendamp.cli import app

runner = CliRunner()


def test_command_writes_the_tables_and_figure(out):
    r = runner.invoke(app, ["pendulum", "--out", str(out), "--jobs", "1"])
    assert r.exit_code == 0, r.output
    s = pd.read_csv(out / "pendulum.csv")
    assert list(s.columns) == pendulum.SUMMARY_COLUMNS
    assert list(s["case"]) == list(pendulum.CASES)
    t = pd.read_csv(out / "pendulum_traj.csv")
    assert list(t.columns) == pendulum.TRAJ_COLUMNS
    assert len(t) == 5 * 51
    assert (out / "pendulum.png").exists()
    meta = json.loads((out / "pendulum.json").read_text())
    assert meta["parameters"]["weights"]["w4"] == 0.01
    m = s.set_index("case")
    # Energies close: E_net = E − E_rege; dynamic braking harvests nothing.
    assert (m["E_net"] - (m["E"] - m["E_rege"])).abs().max() < 1e-9
    assert m.loc["dynamic", "E_rege"] == 0
    # The critically damped case uses k = 100 throughout and does not overshoot.
    crit = t[t["case"] == "critical"]
    assert (crit["k"] == 100.0).all() and m.loc["critical", "overshoot"] < 1e-3
    assert (m["final_error"] < 0.01).all()


def test_horizon_and_weight_flags_and_sweep(out):
    r = runner.invoke(app, ["pendulum", "--tf", "0.8", "--w4", "0.1", "--sweep-w4", "--out", str(out)])
    assert r.exit_code == 0, r.output
    t = pd.read_csv(out / "pendulum_traj.csv")
    assert t["t"].max() == 0.8
    sw = pd.read_csv(out / "pendulum_sweep.csv")
    cfg = pendulum.PendulumConfig()
    assert len(sw) == len(cfg.sweep.w4) * len(cfg.sweep.tf)
    assert (sw["eta"] <= cfg.damper.alpha + 1e-3).all()
    assert (out / "pendulum_sweep.png").exists()


def test_horizon_must_be_whole_intervals(out):
    r = runner.invoke(app, ["pendulum", "--tf", "0.333", "--out", str(out)])
    assert r.exit_code == 1 and "whole number of control intervals" in r.output
    assert not any(out.iterdir())
