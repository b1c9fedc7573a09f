"""The report builds from a small run and states every finding from the numbers."""

import json

import pandas as pd
from typer.testing import CliRunner

from regendamp import report
from regendamp.cli import app

runner = CliRunner()


def test_report_from_a_small_run(out):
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
    n = sum(len(v) for v in meta["findings"].values())
    assert n >= 15 and text.count("reproduced") >= n
    # A second report reuses every result (nothing missing) and gives the same table.
    mtime = (out / "reach_VSVD_movements.csv").stat().st_mtime_ns
    r = runner.invoke(app, ["report", "--out", str(out), "--trials", "2", "--targets", "3"])
    assert r.exit_code == 0, r.output
    assert (out / "reach_VSVD_movements.csv").stat().st_mtime_ns == mtime
    pd.testing.assert_frame_equal(t1, pd.read_csv(out / "table1.csv"))


def test_scores_are_normalised_per_axis():
    t1 = pd.DataFrame(
        {
            "condition": ["FSFD", "FSVD", "VSFD", "VSVD"],
            "settling_time_mean": [1.0, 0.9, 0.8, 0.7],
            "overshoot_mean": [4.0, 1.0, 0.5, 0.5],
            "E_in_mean": [4.0, 4.0, 3.0, 2.0],
            "E_rege_mean": [0.2, 0.05, 0.1, 0.15],
        }
    )
    s = report.normalised_scores(t1)
    assert s.loc["VSVD", "settling γt"] == 1.0 and s.loc["FSFD", "settling γt"] == 0.0
    assert s.loc["FSFD", "regeneration γr"] == 1.0 and s.loc["FSVD", "regeneration γr"] == 0.0
    assert s.loc["VSFD", "overshoot γo"] == 1.0 and abs(s.loc["FSVD", "overshoot γo"] - 3.0 / 3.5) < 1e-12
    rel = report.relative_improvement(t1).set_index("vs")
    assert abs(rel.loc["FSFD", "consumption γc"] - 0.5) < 1e-12
    assert abs(rel.loc["FSFD", "regeneration γr"] + 0.25) < 1e-12
