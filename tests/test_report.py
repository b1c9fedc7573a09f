"""The report builds from a small run and states every finding from the numbers."""

import json
import logging

import pandas as pd
import pytest
from typer.testing import CliRunner

import regendamp as rd
from regendamp import report
from regendamp.cli import app
from regendamp.experiments.reach import with_targets

runner = CliRunner()


def test_report_from_a_small_run(out, caplog):
    r = runner.invoke(app, ["report", "--out", str(out), "--trials", "2", "--targets", "3"])
    assert r.exit_code == 0, r.output
    text = (out / "report.md").read_text()
    for needle in (
        "Table I",
        "radar.png",
        "multireach.png",
        "strategies.png",
        "circuit_test.png",
        "pendulum.png",
        "pendulum_sweep.png",
        "combined score",
        "27.4 %",
    ):
        assert needle in text, needle
    for name in ("radar.png", "multireach.png", "strategies.png", "table1.csv", "report.json"):
        assert (out / name).exists(), name
    t1 = pd.read_csv(out / "table1.csv")
    assert list(t1["condition"]) == ["FSFD", "FSVD", "VSFD", "VSVD"] and (t1["trials"] == 2).all()
    meta = json.loads((out / "report.json").read_text())
    n = sum(len(v) for v in meta["details"]["findings"].values())
    assert n >= 15 and text.count("reproduced") >= n
    # A second report reuses every result (nothing missing) and gives the same table.
    mtime = (out / "reach_VSVD_movements.csv").stat().st_mtime_ns
    r = runner.invoke(app, ["report", "--out", str(out), "--trials", "2", "--targets", "3"])
    assert r.exit_code == 0, r.output
    assert (out / "reach_VSVD_movements.csv").stat().st_mtime_ns == mtime
    pd.testing.assert_frame_equal(t1, pd.read_csv(out / "table1.csv"))
    assert rd.ReachSetup.from_dict(meta["setup"]["reach"]) == with_targets(
        rd.ReachSetup.default(), trials=2, per_trial=3
    )
    # The library call with the same set-ups reruns nothing ...
    small = with_targets(rd.ReachSetup.default(), trials=2, per_trial=3)
    stamps = {p.name: p.stat().st_mtime_ns for p in out.glob("*_test.csv")} | {
        p.name: p.stat().st_mtime_ns for p in out.glob("pendulum*.csv")
    }
    caplog.set_level(logging.INFO, logger="regendamp")
    caplog.clear()
    assert report.build(out, reach_setup=small) == out / "report.md"
    logs = [r.getMessage() for r in caplog.records]
    assert not [m for m in logs if "running" in m], logs
    assert (out / "reach_VSVD_movements.csv").stat().st_mtime_ns == mtime
    # ... and another circuit set-up reruns only the circuit test.
    caplog.clear()
    report.build(out, reach_setup=small, circuit_setup=rd.CircuitSetup.default().replace({"sweep.reps": 2}))
    logs = [r.getMessage() for r in caplog.records]
    assert [m for m in logs if "running" in m] == ["running the circuit test …"], logs
    assert (out / "reach_VSVD_movements.csv").stat().st_mtime_ns == mtime
    assert (out / "circuit_test.csv").stat().st_mtime_ns != stamps["circuit_test.csv"]
    assert all((out / n).stat().st_mtime_ns == t for n, t in stamps.items() if n.startswith("pendulum"))
    meta = json.loads((out / "report.json").read_text())
    assert meta["setup"]["circuit_test"]["sweep"]["reps"] == 2
    pd.testing.assert_frame_equal(t1, pd.read_csv(out / "table1.csv"))


def test_scores_turn_position_aware_when_a_condition_misses():
    """A link that stops short 'settles' too: once a condition misses its targets, the
    motion axes score arrival and the overshoot of the movements that arrived, and a
    condition with no arrived movement scores 0 on that overshoot (not NaN)."""
    from regendamp import analysis

    t1 = pd.DataFrame(
        {
            "settling_time_mean": [0.5, 0.9, 0.8, 0.7],  # FSFD 'settles' fastest: it stopped short
            "arrival_time_mean": [1.5, 0.9, 0.8, 0.7],
            "overshoot_mean": [0.0, 1.0, 0.5, 0.5],
            "overshoot_arrived_mean": [float("nan"), 1.0, 0.5, 0.25],
            "E_in_mean": [4.0, 4.0, 3.0, 2.0],
            "E_in_pos_mean": [4.0, 4.0, 6.0, 5.0],
            "E_rege_mean": [0.2, 0.05, 0.1, 0.15],
            "E_net_mean": [3.8, 3.95, 5.9, 4.85],
            "arrived_share": [0.0, 1.0, 1.0, 1.0],
        },
        index=["FSFD", "FSVD", "VSFD", "VSVD"],
    )
    assert analysis.position_aware(t1)
    s = analysis.scores(t1, analysis.motion_axes(t1, analysis.SIGNED_AXES))
    assert s.loc["FSFD", "settling"] == 0.0 and s.loc["VSVD", "settling"] == 1.0
    assert s.loc["FSFD", "overshoot"] == 0.0 and s.loc["VSVD", "overshoot"] == 1.0
    assert not s.isna().any().any()
    t1["arrived_share"] = 1.0
    assert analysis.motion_axes(t1, analysis.SIGNED_AXES) == analysis.SIGNED_AXES


def test_scores_are_normalised_per_axis():
    from regendamp import analysis

    t1 = pd.DataFrame(
        {
            "settling_time_mean": [1.0, 0.9, 0.8, 0.7],
            "overshoot_mean": [4.0, 1.0, 0.5, 0.5],
            "E_in_mean": [4.0, 4.0, 3.0, 2.0],
            "E_in_pos_mean": [4.0, 4.0, 6.0, 5.0],
            "E_rege_mean": [0.2, 0.05, 0.1, 0.15],
            "E_net_mean": [3.8, 3.95, 5.9, 4.85],
            "arrived_share": [1.0, 1.0, 1.0, 1.0],
        },
        index=["FSFD", "FSVD", "VSFD", "VSVD"],
    )
    s = analysis.scores(t1, analysis.SIGNED_AXES)
    assert list(s.columns) == ["settling", "overshoot", "consumption", "regeneration"]
    assert s.loc["VSVD", "settling"] == 1.0 and s.loc["FSFD", "settling"] == 0.0
    assert s.loc["FSFD", "regeneration"] == 1.0 and s.loc["FSVD", "regeneration"] == 0.0
    assert s.loc["VSFD", "overshoot"] == 1.0 and abs(s.loc["FSVD", "overshoot"] - 3.0 / 3.5) < 1e-12
    p = analysis.scores(t1, analysis.POSITIVE_AXES)
    assert p.loc["VSFD", "consumption_pos"] == 0.0 and p.loc["FSFD", "consumption_pos"] == 1.0
    assert p.loc["FSFD", "net_energy"] == 1.0 and p.loc["VSFD", "net_energy"] == 0.0
    f = analysis.scores_file(t1)
    assert f.loc[f.condition == "VSVD", "combined"].item() == pytest.approx(s.loc["VSVD"].mean())
    assert f.loc[f.condition == "VSVD", "combined_pos"].item() == pytest.approx(p.loc["VSVD"].mean())
    rel = analysis.relative_gain(t1, analysis.SIGNED_AXES).set_index("vs")
    assert abs(rel.loc["FSFD", "consumption"] - 0.5) < 1e-12
    assert abs(rel.loc["FSFD", "regeneration"] + 0.25) < 1e-12
    # A metric without spread scores 1 everywhere.
    flat = analysis.scores(t1.assign(E_in_mean=3.0), analysis.SIGNED_AXES)
    assert (flat["consumption"] == 1.0).all()
