"""Studies that cannot compare unlike things (issue: the third hostile trial): the arms of a
comparison differ only in what the arm is about, labels say what an arm is, one set-up per
report, and rows that are no result are never a result."""

import json

import pandas as pd
import pytest
from typer.testing import CliRunner

import regendamp as rd
from regendamp.cli import app
from regendamp.errors import ConfigError
from regendamp.studies import designs
from regendamp.studies import energy as en
from regendamp.studies import robustness as rb
from regendamp.studies import sweep as sw

runner = CliRunner()
PAPER_COST = {"weights.w2": 1.0, "weights.w3": 500.0, "weights.w_pos": 0.0, "weights.w_rege": 0.0}


def _energy(**kw):
    data = {
        "conditions": ["VSVD"],
        "variants": ["paper", "regeneration"],
        "modes": ["open"],
        "trials": 1,
        "targets": 2,
        "perturbations": {"nominal": {}},
    }
    data.update(kw)
    return data


def test_a_paper_arm_plans_with_the_papers_cost_whatever_the_base():
    # base = "both" used to leave the `paper` arm with both's weights, labelled paper.
    e = en.load(_energy(base="both"))
    arms = {p.labels["variant"]: p.setup for p in e.points}
    for path, value in PAPER_COST.items():
        assert arms["paper"][path] == value
    assert arms["regeneration"]["weights.w_rege"] == 1000.0 and arms["regeneration"]["weights.w2"] == 1.0
    # What no arm uses is said: the base's own cost.
    assert e.base_cost["weights.w2"] == 0.0 and e.arms["paper"] == {}
    assert e.arms["regeneration"] == {"weights.w3": 0.0, "weights.w_rege": 1000.0}


@pytest.mark.parametrize(
    "field",
    ["execution.plant_scale.inertia", "execution.damper.k_t", "metrics.band_rel", "task.steps", "plant.inertia"],
)
def test_a_cost_variant_that_sets_anything_but_the_cost_is_refused(tmp_path, field):
    value = {"metrics.band_rel": 0.05, "task.steps": 60}.get(field, 1.5 if "scale" in field else 0.03)
    section, key = field.rsplit(".", 1)
    (tmp_path / "heavy.toml").write_text(f"[{section}]\n{key} = {value}\n[weights]\nw2 = 0.5\n")
    (tmp_path / "study.toml").write_text(
        'conditions = ["VSVD"]\nvariants = ["paper", "heavy.toml"]\nmodes = ["open"]\n[perturbations.nominal]\n'
    )
    with pytest.raises(ConfigError, match=rf"variant 'heavy.toml'.*sets {field}.*only the planner's cost"):
        en.load(tmp_path / "study.toml")


@pytest.mark.parametrize("field", ["execution.mpc.horizon_steps", "execution.mpc.max_iterations", "weights.w1"])
def test_a_perturbation_that_changes_the_controller_or_the_planner_is_refused(field):
    value = 5 if "mpc" in field else 10.0
    with pytest.raises(ConfigError, match=rf"perturbation 'p' sets {field}: a perturbation changes only the executed"):
        rb.load({"perturbations": {"p": {field: value}}, "trials": 1, "targets": 1})


def test_a_perturbation_of_the_plant_disturbance_or_sensor_is_accepted():
    r = rb.load(
        {
            "modes": ["open"],
            "trials": 1,
            "targets": 1,
            "perturbations": {"p": {"execution.plant_scale.inertia": 1.1, "execution.noise_q": 1e-3}},
        }
    )
    assert r.points[0].setup["execution.noise_q"] == 1e-3


def test_the_manifest_states_each_arms_resolved_differences(tmp_path):
    rd.energy(
        _energy(base="both", perturbations={"nominal": {}, "heavy": {"execution.plant_scale.inertia": 1.2}}),
        out=tmp_path,
    )
    arms = json.loads((tmp_path / "energy.json").read_text())["details"]["arms"]
    assert arms["variants"] == {"paper": {}, "regeneration": {"weights.w3": 0.0, "weights.w_rege": 1000.0}}
    assert arms["perturbations"]["heavy"] == {"execution.plant_scale.inertia": 1.2}
    assert arms["base_cost_replaced"]["weights.w_pos"] == 200.0
    md = (tmp_path / "energy.md").read_text()
    assert "The base's own cost" in md and "**paper**: the paper's cost" in md


def test_a_sweep_plans_with_a_named_cost_variant_and_says_which():
    s = sw.load(
        {
            "experiment": "reach",
            "variant": "regeneration",
            "trials": 1,
            "targets": 1,
            "fields": [{"path": "damper.circuit.r_l", "values": [20.0, 30.0]}],
        }
    )
    assert all(p.setup["weights.w_rege"] == 1000.0 and p.setup["weights.w3"] == 0.0 for p in s.points)
    with pytest.raises(ConfigError, match="variant 'nope'"):
        sw.load({"experiment": "reach", "variant": "nope", "fields": [{"path": "damper.circuit.r_l", "values": [5]}]})
    with pytest.raises(ConfigError, match="the pendulum experiment has none"):
        sw.load({"experiment": "pendulum", "variant": "both", "fields": [{"path": "task.tf", "values": [1.0]}]})


def _stalled_sweep(tmp_path, values):
    (tmp_path / "sweep.toml").write_text(
        'experiment = "reach"\nconditions = ["VSVD"]\ntrials = 2\ntargets = 2\n'
        f'[[fields]]\npath = "solver.ilqr.max_iterations"\nvalues = {values}\n'
    )
    return tmp_path / "sweep.toml"


def test_a_point_whose_plans_hit_the_iteration_limit_is_never_the_best_and_the_command_says_so(tmp_path):
    # One iteration leaves the link near its start: the least servo work and the least net
    # energy, had it counted (it did: "best design", "Failures: 0 of 2", exit 0).
    path = _stalled_sweep(tmp_path, "[1, 300]")
    res = runner.invoke(app, ["sweep", str(path), "--out", str(tmp_path / "out")])
    assert res.exit_code == 3, res.output
    assert "1 of 2 rows are no result" in res.output
    s = sw.load(path)
    table = pd.read_parquet(tmp_path / "out" / "sweep.parquet")
    assert int(table.loc[table["solver.ilqr.max_iterations"] == 1, "status_iteration_limit"].iloc[0]) > 0
    best = designs.best_points(s, table)
    assert set(best["solver.ilqr.max_iterations"]) == {300}
    md = (tmp_path / "out" / "sweep.md").read_text()
    assert "Rows that are no result: 1 of 2" in md and "iteration limit" in md


def test_a_sweep_whose_every_row_failed_still_writes_its_table_and_manifest(tmp_path):
    path = _stalled_sweep(tmp_path, "[1, 2]")
    res = runner.invoke(app, ["sweep", str(path), "--out", str(tmp_path / "out")])
    assert res.exit_code == 3, res.output
    for name in ("sweep.parquet", "sweep.json", "sweep.md", "sweep_trials.parquet", "sweep_comparisons.csv"):
        assert (tmp_path / "out" / name).is_file(), name
    assert "Rows that are no result: 2 of 2" in (tmp_path / "out" / "sweep.md").read_text()


def test_an_energy_study_whose_every_plan_gives_up_writes_its_failures(tmp_path):
    (tmp_path / "stall.toml").write_text("[solver.ilqr]\nmax_iterations = 1\n")
    res = rd.energy(_energy(base=str(tmp_path / "stall.toml")), out=tmp_path / "out")
    assert res.failures().notna().all()
    md = (tmp_path / "out" / "energy.md").read_text()
    assert "2 of 2 rows are no result" in md and "nothing to compare with" in md
    assert (tmp_path / "out" / "energy.json").is_file()


def test_a_report_with_both_sections_makes_them_from_the_reports_set_up(tmp_path):
    from regendamp import report as rep

    heavy = rd.ReachSetup.default().replace({"plant.inertia": 0.0045, "targets.trials": 1, "targets.per_trial": 2})
    rob = rb.load({"conditions": ["VSVD"], "modes": ["open"], "perturbations": {"nominal": {}}}, base=heavy)
    energy = en.load(_energy(), base=heavy)
    rep.build(tmp_path, heavy, robustness=rob, energy=energy)
    for unit in ("robustness", "energy"):
        meta = json.loads((tmp_path / f"{unit}.json").read_text())
        assert meta["setup"]["base"]["setup"]["plant"]["inertia"] == 0.0045, unit
        assert meta["details"]["arms"]["perturbations"] == {"nominal": {}}, unit
    assert "**nominal**: the planning model itself" in (tmp_path / "robustness.md").read_text()
    text = (tmp_path / "report.md").read_text()
    assert text.count("Made from the report's reach set-up") == 2
    # A study made from another set-up says so in its section's first sentence.
    other = rb.load({"conditions": ["VSVD"], "modes": ["open"], "perturbations": {"nominal": {}}, "trials": 1})
    rep.build(tmp_path / "b", heavy, robustness=other)
    assert "**Made from another set-up than the report's**" in (tmp_path / "b" / "report.md").read_text()


def test_the_report_command_hands_its_set_up_to_the_robustness_study(tmp_path):
    (tmp_path / "r.toml").write_text("[reach.plant]\ninertia = 0.0045\n")
    res = runner.invoke(
        app,
        [
            "report",
            "--config",
            str(tmp_path / "r.toml"),
            "--with-robustness",
            "--trials",
            "1",
            "--targets",
            "2",
            "--out",
            str(tmp_path / "out"),
        ],
    )
    assert res.exit_code == 0, res.output
    meta = json.loads((tmp_path / "out" / "robustness.json").read_text())
    assert meta["setup"]["base"]["setup"]["plant"]["inertia"] == 0.0045
    assert "Made from the report's reach set-up" in (tmp_path / "out" / "report.md").read_text()
