"""System identification: the plant recovered from simulated movements of a perturbed
plant with sensor noise, the damper circuit from another motor's circuit test, held-out
validation, the files `identify` writes, and bad input refused before anything is written."""

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import regendamp as rd
from regendamp.cli import app
from regendamp.identification import PLANT_FIELDS

runner = CliRunner()

BASE = rd.ReachSetup.default()
#: The hidden plant: inertia +17 %, viscous friction ×1.4, κ −8 %, a 6 g·cm² rotor.
TRUTH = {
    "plant.inertia": BASE["plant.inertia"] * 1.17,
    "plant.friction": BASE["plant.friction"] * 1.4,
    "plant.kappa": BASE["plant.kappa"] * 0.92,
    "plant.beta": BASE["plant.beta"],
    "damper.drivetrain.rotor_inertia": 6e-7,
}
#: Two runs of 10 movements: the rotor at 60:1, and at the plant's reference 40:1 (the link's
#: inertia and the rotor's are separable only with two gear ratios).
GEARS = (60.0, 40.0)
NOISE = 1e-3


def make_log(truth=TRUTH, gears=GEARS, targets=10, noise=NOISE, seed=1):
    """Planned VSVD movements on the hidden plant, logged with 1 mrad noise on q, θ1, θ2."""
    frames = []
    for trial, n_d in enumerate(gears):
        s = BASE.replace({**truth, "damper.circuit.n_d": n_d})
        tr = rd.reach(s, "VSVD", trials=1, targets=targets, seed=trial).trajectories
        frames.append(tr.assign(trial=trial, n_d=n_d).drop(columns=["condition"], errors="ignore"))
    log = pd.concat(frames, ignore_index=True)
    rng = np.random.default_rng(seed)
    for c in ("q", "theta1", "theta2"):
        log[c] = log[c] + noise * rng.standard_normal(len(log))
    return log.drop(columns=["qdot"])


@pytest.fixture(scope="module")
def log_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("log") / "reach_VSVD_traj.parquet"
    make_log().to_parquet(path)
    return path


@pytest.fixture(scope="module")
def plant_result(log_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("identify")
    r = runner.invoke(app, ["identify", "plant", str(log_file), "--out", str(out), "--bootstrap", "8"])
    assert r.exit_code == 0, r.output
    return out


def test_plant_recovers_the_hidden_parameters_within_2_percent(plant_result):
    s = json.loads((plant_result / "identification.json").read_text())
    for path, true in TRUTH.items():
        e = s["estimates"][path]
        assert e["determined"], (path, e["reason"])
        assert abs(e["estimate"] / true - 1) < 0.02, (path, e["estimate"], true)
        lo, hi = e["interval_95"]
        assert lo <= true <= hi, (path, lo, true, hi)
        assert e["bootstrap"]["refits"] == 8
    # The prior is off by 17 % in inertia: a fit that stayed there would fail above.
    assert abs(s["estimates"]["plant.inertia"]["prior"] / TRUTH["plant.inertia"] - 1) > 0.1
    assert s["residual_rms"]["q"] == pytest.approx(NOISE, rel=0.2)
    assert s["max_defect"] < 1e-6


def test_plant_files_load_and_name_only_the_fitted_fields(plant_result):
    from regendamp.studies.files import base_setup

    text = (plant_result / "identified.toml").read_text()
    s = json.loads((plant_result / "identification.json").read_text())
    assert set(s["identified"]) == set(TRUTH)
    # As --config takes it, and as a study's `base` (relative to the study file's folder).
    for fitted in (
        rd.ReachSetup.from_toml(plant_result / "identified.toml"),
        base_setup(rd.ReachSetup, "identified.toml", plant_result, "study"),
    ):
        assert {p for p, _, _ in fitted.differences()} <= set(s["identified"])
        for path, v in s["identified"].items():
            assert fitted[path] == v
    assert "n_d" not in text and "b_lever" not in text
    assert len(s["log_sha256"]) == 64 and s["seed"] == 0 and s["version"] == rd.__version__
    assert s["prior_setup"]["plant"]["inertia"] == BASE["plant.inertia"]
    corr = np.array(s["correlation"]["matrix"], float)
    np.testing.assert_allclose(np.diag(corr), 1.0)
    assert set(s["residual_rms"]) == {"q", "theta1", "theta2"}
    assert (plant_result / "identification_fit.png").stat().st_size > 0
    assert (plant_result / "identify_plant.json").exists()  # the store's manifest
    assert rd.summary(plant_result).problems() == []


def test_held_out_movements_are_predicted_better_by_the_fit(plant_result):
    s = json.loads((plant_result / "identification.json").read_text())
    v = s["validation"]
    assert len(v) == 4 and not {tuple(m) for m in s["movements"]["fit"]} & {(r["trial"], r["movement"]) for r in v}
    for row in v:
        assert row["fitted"]["q_rms"] < row["prior"]["q_rms"]
        assert row["fitted"]["q_rms"] < 3 * NOISE
        for e in ("E_in", "E_rege"):
            fit_err = abs(row["fitted"][e] - row["log"][e])
            prior_err = abs(row["prior"][e] - row["log"][e])
            assert fit_err <= prior_err + 1e-4 * abs(row["log"][e]), (e, row)


def test_one_gear_ratio_reports_the_rotor_as_undetermined():
    log = make_log(gears=(60.0,), targets=6)
    # By default the rotor is not fitted from one gear ratio, and says why.
    r = rd.identify_plant(log, BASE, bootstrap=0)
    assert "damper.drivetrain.rotor_inertia" in r.summary["not_fitted"]
    assert "damper.drivetrain.rotor_inertia" not in r.summary["estimates"]
    assert r.summary["estimates"]["plant.inertia"]["determined"]
    # Asked to fit it anyway, it and the link's inertia are reported as undetermined.
    r = rd.identify_plant(log, BASE, bootstrap=0, fields=PLANT_FIELDS)
    e = r.summary["estimates"]
    rotor, inertia = e["damper.drivetrain.rotor_inertia"], e["plant.inertia"]
    assert not rotor["determined"] and rotor["estimate"] is None and rotor["interval_95"] is None
    assert "separate" in rotor["reason"] and "plant.inertia" in rotor["reason"]
    assert not inertia["determined"]
    assert "damper.drivetrain.rotor_inertia" not in r.identified
    # The other parameters are still determined and close.
    for path in ("plant.friction", "plant.kappa"):
        assert e[path]["determined"] and abs(e[path]["estimate"] / TRUTH[path] - 1) < 0.03


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda g: g.drop(columns=["theta2"]), "theta2"),
        (lambda g: g.assign(u3=np.where(g.index == 7, np.nan, g["u3"])), "u3"),
        (lambda g: g.assign(t=g["t"].to_numpy()[::-1]), "column t"),
        (lambda g: g[g["movement"] < 1], "at least 3"),
        (lambda g: g.assign(t=g["t"] * 1.5), "task.dt"),
    ],
)
def test_bad_logs_are_refused_naming_the_column_and_write_nothing(tmp_path, change, message):
    bad = change(_small_log())
    path = tmp_path / "log.csv"
    bad.to_csv(path, index=False)
    out = tmp_path / "out"
    r = runner.invoke(app, ["identify", "plant", str(path), "--out", str(out)])
    assert r.exit_code == 1, r.output
    assert message in r.output
    assert not out.exists() or not any(out.iterdir())


def _small_log():
    """A log of 3 short movements (no planning: open-loop commands on the packaged plant)."""
    rows = []
    for mv in range(3):
        u = np.column_stack([np.full(20, 0.3 * (mv + 1)), np.full(20, 0.5), np.full(20, 0.5)])
        st = rd._core.simulate(BASE, u)["states"]
        for k in range(20):
            rows.append(
                {
                    "trial": 0,
                    "movement": mv,
                    "t": 0.02 * k,
                    "q": st[k, 0],
                    "theta1": st[k, 2],
                    "theta2": st[k, 3],
                    "u1": u[k, 0],
                    "u2": u[k, 1],
                    "u3": u[k, 2],
                }
            )
    return pd.DataFrame(rows)


def test_fitted_field_list_is_the_one_place_to_add_a_parameter():
    # Every fitted field is a set-up field, and each maps onto a parameter of the core.
    names = set(rd._core.segment_sensitivities(BASE, np.zeros(6), np.zeros((2, 3)))["params"])
    for f in PLANT_FIELDS:
        BASE[f.path]
        assert {m for m, _ in f.model} <= names


# ---------------------------------------------------------------------------- circuit


@pytest.fixture(scope="module")
def other_motor_table(tmp_path_factory):
    """The circuit test of another motor (k_t 0.030 N·m/A, R_m 12 Ω), with reading noise."""
    rig = rd.CircuitSetup.default().replace({"rig.motor.k_t": 0.030, "rig.motor.r_m": 12.0, "sweep.seed": 3})
    path = tmp_path_factory.mktemp("ct") / "circuit_test.csv"
    rd.circuit_test(rig).table.to_csv(path, index=False)
    return path


def test_circuit_recovers_another_motors_k_t_and_r_m(other_motor_table, tmp_path):
    out = tmp_path / "out"
    r = runner.invoke(app, ["identify", "circuit", str(other_motor_table), "--out", str(out), "--bootstrap", "30"])
    assert r.exit_code == 0, r.output
    s = json.loads((out / "identification.json").read_text())
    for path, true in (("rig.motor.k_t", 0.030), ("rig.motor.r_m", 12.0), ("rig.motor.r_l", 25.3)):
        e = s["estimates"][path]
        assert e["determined"] and abs(e["estimate"] / true - 1) < 0.02, (path, e)
        assert e["bootstrap"]["interval_95"][0] <= true <= e["bootstrap"]["interval_95"][1], (path, e)
    # The prior (the paper's motor) is far from it: k_t −29 %, R_m +77 %.
    assert s["estimates"]["rig.motor.k_t"]["prior"] == 0.0212
    fitted = rd.CircuitSetup.from_toml(out / "identified.toml")
    assert fitted["rig.motor.k_t"] == s["identified"]["rig.motor.k_t"]
    # The PWM switching lowers d̂ between the static topologies: reported, not fitted.
    rel = [x for x in s["switching_term"]["relative"] if x is not None]
    assert min(rel) < -0.01


def test_circuit_table_without_the_static_topologies_is_refused(other_motor_table, tmp_path):
    t = pd.read_csv(other_motor_table)
    t = t[(t["u"] > 0.05) & (t["u"] < 0.45)]
    path = tmp_path / "ct.csv"
    t.to_csv(path, index=False)
    r = runner.invoke(app, ["identify", "circuit", str(path), "--out", str(tmp_path / "o")])
    assert r.exit_code == 1 and "load topology" in r.output
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
    t = pd.read_csv(other_motor_table).drop(columns=["omega_mean"])
    t.to_csv(path, index=False)
    r = runner.invoke(app, ["identify", "circuit", str(path), "--out", str(tmp_path / "o")])
    assert r.exit_code == 1 and "omega_mean" in r.output


# ---------------------------------------------------------------------------- the document


def test_the_identification_document_runs():
    """docs/identification.md's Python blocks, in order: the fit recovers the hidden plant,
    and MPC and the energy predictions on the fitted model beat the nominal model's."""
    import re
    from pathlib import Path

    doc = Path(__file__).resolve().parents[1] / "docs" / "identification.md"
    ns: dict = {}
    for code in re.findall(r"```python\n(.*?)```", doc.read_text(), re.S):
        exec(compile(code, str(doc), "exec"), ns)
    truth, fit = ns["truth"], ns["fit"]
    for path, e in fit.summary["estimates"].items():
        true = truth[path.split(".")[1]]
        assert abs(e["estimate"] / true - 1) < 0.02 and e["interval_95"][0] <= true <= e["interval_95"][1], (path, e)
    for row in fit.summary["validation"]:
        assert row["fitted"]["q_rms"] < 0.2 * row["prior"]["q_rms"]
        assert abs(row["fitted"]["E_rege"] - row["log"]["E_rege"]) < abs(row["prior"]["E_rege"] - row["log"]["E_rege"])
    assert ns["errors"]["fitted"] < ns["errors"]["nominal"]
    assert (ns["energy_error"]["fitted"] < 0.2 * ns["energy_error"]["nominal"]).all()


def test_segment_sensitivities_refuse_bad_input_with_errors_not_panics():
    core = rd._core
    with pytest.raises(rd.InvalidInput, match="controls"):
        core.segment_sensitivities(BASE, np.zeros(6), np.zeros((3, 2)))
    with pytest.raises(rd.InvalidInput, match="x0"):
        core.segment_sensitivities(BASE, np.zeros(5), np.zeros((3, 3)))
    with pytest.raises(rd.InvalidInput, match="finite"):
        core.segment_sensitivities(BASE, np.array([0, np.nan, 0, 0, 0, 0.0]), np.zeros((3, 3)))
    out = core.segment_sensitivities(BASE, np.zeros(6), np.zeros((4, 3)))
    assert out["states"].shape == (5, 6) and out["d_state"].shape == (5, 6, 6)
    assert out["d_params"].shape == (5, 6, len(out["params"]))
    np.testing.assert_array_equal(out["d_state"][0], np.eye(6))
    # The states are the planner's simulation, bit for bit.
    u = np.column_stack([np.linspace(0, 0.5, 10), np.full(10, 0.6), np.linspace(0, 1, 10)])
    x0 = np.array([0.1, 0.2, 0.0, 0.5, 0.1, 0.0])
    np.testing.assert_array_equal(
        core.segment_sensitivities(BASE, x0, u)["states"], core.simulate(BASE, u, x0)["states"]
    )
