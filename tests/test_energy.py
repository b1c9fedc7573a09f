"""Planning on the model's powers: the packaged study and its variants, a small run whose
numbers follow the physics (positive-work plans spend less positive work), the command,
the report's section and bad input."""

import json

import pandas as pd
import pytest
from typer.testing import CliRunner

import regendamp as rd
from regendamp.cli import app
from regendamp.executors import Local
from regendamp.studies import energy as en
from regendamp.studies import files

runner = CliRunner()


def _small(**kw):
    data = {
        "conditions": ["VSFD", "VSVD"],
        "variants": ["paper", "positive_work"],
        "modes": ["open"],
        "trials": 1,
        "targets": 2,
        "perturbations": {"nominal": {}, "heavy": {"execution.plant_scale.inertia": 1.25}},
        "tradeoff": {"variant": "positive_work", "field": "weights.w_pos", "values": [20.0, 500.0]},
    }
    data.update(kw)
    return en.load(data)


@pytest.fixture(scope="module")
def small():
    return en.run(_small(), None, Local())


def test_the_packaged_study_and_variants_are_valid():
    e = en.load()
    assert e.spec.variants == ["paper", "regeneration", "positive_work", "both"]
    assert list(e.spec.perturbations) == ["nominal", "heavy_link", "weak_spring", "warm_motor", "push", "all"]
    assert len(e.points) == 4 * 6 * 2 + 8
    for name in files.packaged_variants():
        v = files.variant(name)
        assert v["targets"] == rd.ReachSetup.default()["targets"]
    assert files.variant("paper") == rd.ReachSetup.default()
    assert files.variant("positive_work")["weights.w_pos"] > 0 and files.variant("positive_work")["weights.w2"] == 0
    both = files.variant("both")
    assert both["weights.w_pos"] == both["weights.w_rege"] > 0  # a weight on the net energy
    # Every point keeps the study's targets, whatever the variant.
    assert {p.setup["targets.trials"] for p in e.points} == {e.base["targets.trials"]}


def test_positive_work_plans_spend_less_and_the_findings_say_so(small):
    t = small.table.set_index(["part", "variant", "perturbation", "mode", "condition"])
    for c in ("VSFD", "VSVD"):
        paper = t.loc[("variants", "paper", "nominal", "open", c)]
        pos = t.loc[("variants", "positive_work", "nominal", "open", c)]
        assert pos["E_in_pos_mean"] < 0.8 * paper["E_in_pos_mean"], c
    trade = small.table[small.table["part"] == "tradeoff"].set_index(["condition", "weight"])
    assert trade.loc[("VSVD", 500.0), "E_in_pos_mean"] < trade.loc[("VSVD", 20.0), "E_in_pos_mean"]
    text = "\n".join(small.findings())
    assert "**positive_work** against the paper's cost: net energy" in text and "The trade-off" in text
    # Each comparison is paired per trial, with its interval and verdict; the held spring
    # force and torque stand beside it, with which way the unmodelled losses would move it.
    assert "95 % interval" in text and "∫F_s² dt" in text and "∫τ_s² dt" in text and "lower bound" in text
    # What energy costs in motion is said by position (the paper's settling is blind to it).
    assert "Arrival time" in text and "settling" not in text


def test_the_findings_count_the_plans_that_did_not_converge(small):
    t = small.table.copy()
    rows = (t["variant"] == "positive_work") & (t["mode"] == "open") & (t["part"] == "variants")
    t.loc[rows, "status_line_search_failed"] = 1
    t.loc[rows, "status_converged"] -= 1
    n = int(rows.sum())
    text = "\n".join(en.findings_text(t, small.trials))
    assert f"{n} did not converge ({n} line search failed)" in text
    clean = small.table.copy()
    clean[[c for c in clean if c.startswith("status_") and c != "status_converged"]] = 0
    assert "did not converge" not in "\n".join(en.findings_text(clean, small.trials))


def test_the_command_writes_its_unit(tmp_path):
    study = tmp_path / "e.toml"
    study.write_text(
        'conditions = ["VSVD"]\nvariants = ["paper", "regeneration"]\nmodes = ["open"]\ntrials = 1\ntargets = 2\n'
        "[perturbations.nominal]\n"
    )
    out = tmp_path / "o"
    r = runner.invoke(app, ["energy", str(study), "--out", str(out)])
    assert r.exit_code == 0, r.output
    meta = json.loads((out / "energy.json").read_text())
    assert set(meta["files"]) == {  # no trade-off: no figure of it
        "energy.parquet",
        "energy_trials.parquet",
        "energy_comparisons.csv",
        "energy.md",
        "energy.png",
    }
    assert meta["units"]["energy.parquet"]["E_net_mean"] == "J"
    assert not (out / ".cache").exists()


def test_the_report_gains_a_section(tmp_path, monkeypatch):
    small = _small(conditions=list(rd.CONDITIONS), modes=["open"], perturbations={"nominal": {}})
    monkeypatch.setattr(en, "load", lambda *a, **k: small)
    out = tmp_path / "r"
    r = runner.invoke(app, ["report", "--trials", "1", "--targets", "2", "--with-energy-costs", "--out", str(out)])
    assert r.exit_code == 0, r.output
    text = (out / "report.md").read_text()
    assert "## Planning on the model's powers" in text and "energy_tradeoff.png" in text
    assert "energy" in json.loads((out / "report.json").read_text())["inputs"]


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        ({"variants": ["nope"]}, "no cost variant 'nope'"),
        ({"variants": ["w" * 5000]}, r"variant name 'w{79}…' must be printable text of 1 to 80 characters"),
        ({"variants": ["paper", " both"]}, "variant name ' both' must be .* without spaces at either end"),
        (
            {"tradeoff": {"variant": "paper", "field": "targets.s_min", "values": [1.0]}},
            r"tradeoff: field 'targets.s_min': the trade-off sweeps an energy weight, a field of \[weights\]",
        ),
        (
            {"tradeoff": {"variant": "paper", "field": ["weights.w_pos", "weights.w_pos"], "values": [1.0]}},
            "a field is listed twice",
        ),
        ({"variants": ["paper", "paper"]}, "a variant is listed twice"),
        ({"tradeoff": {"variant": "paper", "field": "weights.w_pos", "values": [-1.0]}}, "must be >= 0"),
        ({"tradeoff": {"variant": "both", "field": "weights.w_pos", "values": [1.0]}}, "not one of the variants"),
        ({"variants": "paper"}, "variants"),
    ],
)
def test_bad_energy_studies_are_refused(data, needle):
    with pytest.raises(rd.ConfigError, match=needle):
        _small(**data)


def test_negative_energy_weights_are_refused():
    for field in ("weights.w_rege", "weights.w_pos"):
        with pytest.raises(rd.ConfigError, match=field.replace(".", r"\.")):
            rd.ReachSetup.default().replace({field: -1.0})


def test_a_variant_may_not_change_the_shared_targets(tmp_path):
    (tmp_path / "mine.toml").write_text("[weights]\nw_pos = 50.0\n[targets]\ntrials = 3\n")
    study = tmp_path / "e.toml"
    study.write_text(
        'conditions = ["VSVD"]\nvariants = ["paper", "mine.toml"]\nmodes = ["open"]\ntrials = 1\ntargets = 2\n'
        "[perturbations.nominal]\n"
    )
    with pytest.raises(rd.ConfigError, match=r"variant 'mine.toml'.*sets targets.trials: a cost variant changes only"):
        en.load(study)


def test_the_tradeoff_pairs_each_condition_with_fsfd_at_the_same_weight(small):
    """At each weight, VSVD against FSFD on the same targets: here VSFD's trade-off rows
    stand in for FSFD's (one trial); a copy of them shifted by −0.1 J is a paired difference of exactly
    −0.1 J (holds), and the findings say where a condition beats FSFD on both counts."""
    table, trials = small.table.copy(), small.trials.copy()
    trade = table["part"] == "tradeoff"
    table.loc[trade & (table["condition"] == "VSFD"), "condition"] = "FSFD"
    points = set(table.loc[trade, "point"])
    trials.loc[trials["point"].isin(points) & (trials["condition"] == "VSFD"), "condition"] = "FSFD"
    found = en.tradeoff_comparisons(table, trials)
    assert sorted({ctx for ctx, _ in found}) == ["tradeoff/w20", "tradeoff/w500"]
    for ctx, c in found:
        w = float(ctx.removeprefix("tradeoff/w"))
        row = table[trade & (table["weight"] == w) & (table["condition"] == "VSVD")].iloc[0]
        assert c.a == "positive_work VSVD" and c.b == "positive_work FSFD" and c.n == 1
        if c.metric == "E_net":
            assert c.mean_a == pytest.approx(row["E_net_mean"], rel=1e-12)
    # VSVD's trials replaced by FSFD's minus 0.1 J and 10 ms faster: holds on both counts.
    ref = trials[trials["point"].isin(points) & (trials["condition"] == "FSFD")].copy()
    vsvd = trials["point"].isin(points) & (trials["condition"] == "VSVD")
    shifted = ref.assign(condition="VSVD", E_in_pos=ref["E_in_pos"] - 0.1, arrival_time=ref["arrival_time"] - 0.01)
    trials = pd.concat([trials[~vsvd], shifted], ignore_index=True)
    found = en.tradeoff_comparisons(table, trials)
    for _, c in found:
        assert c.verdict == "holds"
        assert c.difference == pytest.approx(-0.1 if c.metric == "E_net" else -0.01, abs=1e-12)
        assert c.low == c.high == c.difference  # a constant difference: a point, not an interval
    text = "\n".join(en._tradeoff_verdicts(found))
    assert "w = 500, positive_work VSVD: net energy -0.1 J" in text and "better on both counts" in text
