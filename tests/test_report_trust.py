"""The report never presents foreign or damaged numbers: whatever it reuses matches its
set-ups (settings key), anything else is recomputed; its sentences follow the numbers."""

import json

import pandas as pd
import pytest
from typer.testing import CliRunner

import regendamp as rd
from regendamp.cli import app
from regendamp.report import text as render

runner = CliRunner()
SMALL = ["--trials", "2", "--targets", "3"]


def _run(*args):
    r = runner.invoke(app, list(args))
    assert r.exit_code == 0, r.output
    return r


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A small default report, built once."""
    out = tmp_path_factory.mktemp("base")
    _run("report", *SMALL, "--out", str(out))
    return out


def _eta(out):
    return float(pd.read_csv(out / "pendulum.csv").set_index("case").loc["hybrid", "eta"])


def test_results_of_other_settings_are_recomputed(tmp_path, base):
    out = tmp_path / "x"
    _run("pendulum", "--w4", "0.1", "--sweep-w4", "--out", str(out))
    _run("circuit-test", "--inductance", "0.05", "--reps", "2", "--out", str(out))
    _run("reach", "-c", "VSVD", "--seed", "1", *SMALL, "--out", str(out))
    assert _eta(out) > 0.45  # w4 = 0.1
    r = _run("report", *SMALL, "--out", str(out))
    for what in ("the circuit test", "the pendulum", "reach VSVD"):
        assert f"running {what}" in r.output
    # Now every number is the default set-up's, as in a fresh folder.
    assert _eta(out) == _eta(base)
    for name in ("circuit_test.csv", "pendulum.csv", "table1.csv", "targets.csv", "reach_VSVD_trials.csv"):
        a, b = pd.read_csv(out / name), pd.read_csv(base / name)
        pd.testing.assert_frame_equal(a, b, check_exact=False, rtol=0, atol=0)
    text = (out / "report.md").read_text()
    assert f"η = {100 * _eta(base):.1f} %" in text and "packaged defaults" in text
    # A second run reuses everything.
    r = _run("report", *SMALL, "--out", str(out))
    assert "running" not in r.output


@pytest.mark.parametrize(
    "damage",
    [
        ("pendulum.csv", lambda p: p.write_text(p.read_text()[: len(p.read_text()) // 2])),
        ("circuit_test.csv", lambda p: p.write_text("garbage\n")),
        ("reach_FSVD_movements.csv", lambda p: p.write_text(p.read_text()[:200])),
        ("reach_VSFD_traj.parquet", lambda p: p.write_bytes(p.read_bytes()[:100])),
        ("reach_VSVD.json", lambda p: p.write_text("{")),
        ("pendulum_sweep.csv", lambda p: p.unlink()),
    ],
)
def test_a_damaged_file_is_recomputed(tmp_path, base, damage):
    import shutil

    out = tmp_path / "d"
    shutil.copytree(base, out)
    name, hurt = damage
    hurt(out / name)
    r = _run("report", *SMALL, "--out", str(out))
    assert "running" in r.output
    if name.endswith(".csv"):
        a, b = (pd.read_csv(d / name).drop(columns=["solve_time"], errors="ignore") for d in (out, base))
        pd.testing.assert_frame_equal(a, b)
    else:
        assert (out / name).stat().st_size > 100
    t1 = pd.read_csv(out / "table1.csv")
    pd.testing.assert_frame_equal(t1, pd.read_csv(base / "table1.csv"))


def test_a_report_file_sets_the_three_setups(tmp_path):
    cfg = tmp_path / "report.toml"
    cfg.write_text(
        "[pendulum.weights]\nw4 = 0.1\n[circuit_test.sweep]\nreps = 2\n[reach]\nplant = { inertia = 0.004 }\n"
    )
    out = tmp_path / "o"
    _run("report", *SMALL, "--config", str(cfg), "--out", str(out))
    text = (out / "report.md").read_text()
    assert "these settings differ from the packaged defaults" in text
    for field in ("`weights.w4`", "`sweep.reps`", "`plant.inertia`"):
        assert field in text
    eta = _eta(out)
    assert eta > 0.45 and f"η = {100 * eta:.1f} %" in text
    assert "At w4 = 0.1," in text  # the sweep paragraph speaks of the set-up's w4
    meta = json.loads((out / "report.json").read_text())
    fields = {d["field"] for d in meta["details"]["differences_from_defaults"]}
    assert fields == {"weights.w4", "sweep.reps", "plant.inertia", "targets.trials", "targets.per_trial"}
    assert meta["setup"]["reach"]["plant"]["inertia"] == 0.004
    # The reach results are the set-up's, not the defaults'.
    moves = json.loads((out / "reach_VSVD.json").read_text())
    assert moves["setup"]["plant"]["inertia"] == 0.004


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[reach.plant]\ninertia = -1.0\n", "plant.inertia"),
        ("[rech]\n", "rech"),
        ("reach = 3\n", "reach"),
        ("[pendulum.weights]\nw5 = 1.0\n", "w5"),
        ("reach = 'missing.toml'\n", "cannot read"),
    ],
)
def test_a_bad_report_file_is_an_error_before_anything_runs(tmp_path, text, needle):
    cfg = tmp_path / "report.toml"
    cfg.write_text(text)
    out = tmp_path / "o"
    r = runner.invoke(app, ["report", "--config", str(cfg), "--out", str(out)])
    assert r.exit_code == 1 and needle in r.output
    assert not out.exists()


def test_report_states_censoring_and_both_accountings(base):
    text = (base / "report.md").read_text()
    t1 = pd.read_csv(base / "table1.csv").set_index("condition")
    assert {"settled_share", "settling_time_median", "settling_time_settled_mean", "overshoot_mean"} <= set(t1.columns)
    assert "E_net_mean" in t1.columns
    assert (t1["E_net_mean"] - (t1["E_in_pos_mean"] - t1["E_rege_mean"])).abs().max() < 1e-12
    assert "### Energy accounting" in text and "radar_positive.png" in text
    assert (base / "radar_positive.png").exists()
    scores = pd.read_csv(base / "scores.csv")
    assert all(c.isidentifier() for c in scores.columns)
    meta = json.loads((base / "report.json").read_text())
    assert meta["units"]["table1.csv"]["overshoot_mean"] == "rad²·s"
    assert len(meta["details"]["accounting"]) >= 5


def test_censoring_paragraph_follows_the_numbers():
    t1 = pd.DataFrame(
        {
            "settled_share": [0.4, 1.0],
            "settling_time_mean": [1.47, 0.5],
            "settling_time_median": [1.5, 0.5],
            "settling_time_settled_mean": [1.2, 0.5],
        },
        index=["FSFD", "VSVD"],
    )
    p = render.censoring_paragraph(t1, 1.5)
    assert "60 % of FSFD" in p and "VSVD" not in p and "median is 1.5 s" in p
    p = render.censoring_paragraph(t1.assign(settling_time_settled_mean=[float("nan"), 0.5]), 1.5)
    assert "none of its movements settled" in p and "nan" not in p
    p = render.censoring_paragraph(t1.assign(settled_share=1.0), 1.5)
    assert "censored" not in p


def test_statuses_say_when_there_was_nothing_to_optimise(base):
    fsfd = pd.read_csv(base / "reach_FSFD_movements.csv")
    assert set(fsfd["status"]) == {"nothing_to_optimise"} and (fsfd["iterations"] == 0).all()
    pend = pd.read_csv(base / "pendulum.csv").set_index("case")
    assert pend.loc["critical", "status"] == "nothing_to_optimise"
    assert pend.loc["hybrid", "status"] == "converged"
    assert "nothing_to_optimise" in rd.STATUSES
