"""Hand-typed values: a value outside its field's plausible range is accepted with one
warning naming the field, the value, the range and the likely unit slip; a set-up whose
link cannot move is refused before any plan, by every path that loads one."""

import logging
from pathlib import Path

import pytest

import regendamp as rd
from regendamp import plausibility
from regendamp.cli import main
from regendamp.studies import energy, robustness, sweep

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = sorted(p.stem for p in (ROOT / "experiments" / "sweeps").glob("*.toml"))

#: The issue's new user's own damper: k_t 0.030 N·m/A, R_m 12 Ω, 60:1, a rotor of
#: 6 g·cm², and a 30 % heavier link.
NEW_RIG = {
    "damper.circuit.k_t": 0.030,
    "damper.circuit.r_m": 12.0,
    "damper.circuit.n_d": 60.0,
    "damper.drivetrain.rotor_inertia": 6e-7,
    "plant.inertia": 0.0036 * 1.3,
}


def _logged(caplog):
    return [r.getMessage() for r in caplog.records if r.name == "regendamp" and r.levelno == logging.WARNING]


@pytest.fixture
def warned(caplog):
    caplog.set_level(logging.WARNING, logger="regendamp")
    return lambda: _logged(caplog)


@pytest.mark.parametrize(
    "path, value, slip",
    [
        ("damper.circuit.k_t", 30.0, "mN·m/A? 30 mN·m/A = 0.03 N·m/A"),
        ("damper.circuit.r_l", 0.025, "kΩ? 0.025 kΩ = 25 Ω"),
        ("execution.damper.k_t", 30.0, "mN·m/A? 30 mN·m/A = 0.03 N·m/A"),
    ],
)
def test_a_unit_slip_is_one_warning_naming_the_field(warned, path, value, slip):
    s = rd.ReachSetup.default().replace({path: value})
    (line,) = warned()
    assert line.startswith(f"{path} = {value:g} ") and "outside the plausible" in line and line.endswith(slip)
    assert "\n" not in line
    (record,) = s.warnings()
    assert record["path"] == path and record["value"] == value and record["message"] == line
    assert record["likely_unit"] in slip and record["lo"] < record["hi"] and record["source"]


def test_a_rotor_in_kg_m2_instead_of_g_cm2_is_named_with_its_slip(warned):
    # (The link's own inertia measured alone, so that the rotor is what the joint adds.)
    rotor = {
        "damper.drivetrain.plant_includes_rotor_at": 0.0,
        "plant.inertia": 0.003,
        "damper.drivetrain.rotor_inertia": 6.0,
    }
    # Accepted at 1:1, where the 6 kg·m² rotor leaves a sluggish link that still moves, with
    # the warning …
    s = rd.ReachSetup.default().replace({**rotor, "damper.circuit.n_d": 1.0})
    slip = "g·cm²? 6 g·cm² = 6e-7 kg·m²"
    (line,) = [w for w in warned() if w.startswith("damper.drivetrain.rotor_inertia")]
    assert line.startswith("damper.drivetrain.rotor_inertia = 6 kg·m² is outside the plausible 1e-9–3e-5 kg·m²")
    assert line.endswith(slip)
    assert [w["message"] for w in s.warnings() if w["path"] == "damper.drivetrain.rotor_inertia"] == [line]
    # … and refused at 40:1, where 40² × 6 kg·m² leaves a link that cannot move; the
    # refusal names the fields and the slip.
    with pytest.raises(rd.ConfigError) as e:
        rd.ReachSetup.default().replace(rotor)
    message = str(e.value)
    assert message.startswith("plant.inertia, damper.drivetrain.rotor_inertia") and "cannot move" in message
    assert message.endswith(slip + ")")
    assert plausibility.check("reach", "damper.drivetrain.rotor_inertia", 6.0)["message"] == line


def test_the_new_users_rig_is_plausible(warned):
    s = rd.ReachSetup.default().replace(NEW_RIG)
    assert s.warnings() == [] and warned() == []


def test_a_replace_warns_of_the_fields_it_changes_only(warned):
    s = rd.ReachSetup.default().replace({"damper.circuit.k_t": 30.0})
    assert len(warned()) == 1
    s.replace({"targets.seed": 3})
    assert len(warned()) == 1  # (k_t was warned of where it was typed)
    assert len(s.replace({"targets.seed": 3}).warnings()) == 1


def test_a_fits_trial_values_are_quiet_and_its_result_is_not(warned):
    """`identify` makes a set-up per trial value of its solver: those log nothing; the
    same change outside `quiet()` warns once."""
    base = rd.ReachSetup.default()
    with plausibility.quiet():
        base.replace({"damper.circuit.k_t": 30.0})
    assert warned() == []
    base.replace({"damper.circuit.k_t": 30.0})
    assert len(warned()) == 1 and "damper.circuit.k_t" in warned()[0]


def test_a_set_up_file_warns_with_its_path(warned, tmp_path):
    cfg = tmp_path / "rig.toml"
    cfg.write_text("[damper.circuit]\nk_t = 30.0\n")
    s = rd.ReachSetup.from_toml(cfg)
    (line,) = warned()
    assert line.startswith(f"{cfg}: damper.circuit.k_t = 30 N·m/A")
    # Stored set-ups and unpickled copies are read back quietly.
    import pickle

    pickle.loads(pickle.dumps(s))
    rd.ReachSetup.from_dict(s.to_dict(), warn=False)
    assert len(warned()) == 1
    rd.ReachSetup.from_dict(s.to_dict())
    assert len(warned()) == 2


def test_the_packaged_set_ups_studies_and_variants_are_plausible(warned):
    for cls in (rd.ReachSetup, rd.PendulumSetup, rd.CircuitSetup):
        assert cls.default().warnings() == []
    loaded = [sweep.load(name) for name in SWEEPS] + [energy.load(), robustness.load()]
    for study in loaded:
        assert study.base.warnings() == []
        for p in study.points:
            assert p.setup.warnings() == [], (p.labels, p.setup.warnings())
    assert warned() == []


def test_the_cli_prints_each_warning_as_one_line(tmp_path, capsys):
    cfg = tmp_path / "slips.toml"
    cfg.write_text("[damper.circuit]\nk_t = 30.0\nr_l = 0.025\n")
    assert main(["show", "reach", "--config", str(cfg)]) == 0
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("warning:")]
    assert len(lines) == 2, lines
    assert "damper.circuit.k_t = 30 N·m/A" in lines[0] and lines[0].endswith("= 0.03 N·m/A")
    assert "damper.circuit.r_l = 0.025 Ω" in lines[1] and lines[1].endswith("= 25 Ω")
    # --quiet silences them (never errors).
    assert main(["-q", "show", "reach", "--config", str(cfg)]) == 0
    assert "warning" not in capsys.readouterr().err


def test_a_link_that_cannot_move_is_refused_by_the_cli_and_nothing_is_written(tmp_path, capsys):
    cfg = tmp_path / "stuck.toml"  # a rotor of 6.0 kg·m² (6 g·cm² meant) at 40:1
    cfg.write_text(
        "[plant]\ninertia = 0.003\n[damper.drivetrain]\nrotor_inertia = 6.0\nplant_includes_rotor_at = 0.0\n"
    )
    out = tmp_path / "out"
    assert main(["reach", "--config", str(cfg), "--out", str(out), "--trials", "1", "--targets", "1"]) == 1
    err = capsys.readouterr().err
    (line,) = [line for line in err.splitlines() if line.startswith("error:")]
    assert "damper.drivetrain.rotor_inertia" in line and "the link cannot move" in line
    assert line.endswith("g·cm²? 6 g·cm² = 6e-7 kg·m²)")
    assert not out.exists()
    # A study whose point leaves the link stuck is refused as it loads, before any plan.
    with pytest.raises(rd.ConfigError, match="the link cannot move"):
        sweep.load(
            {
                "experiment": "reach",
                "base": "packaged",
                "conditions": ["VSVD"],
                "trials": 1,
                "targets": 1,
                "fields": [{"path": "plant.friction", "values": [0.0077, 100.0]}],
            }
        )


def test_docs_plausibility_md_holds_the_generated_tables():
    text = (ROOT / "docs" / "plausibility.md").read_text()
    assert plausibility.markdown() in text, "run `python -m regendamp.plausibility` and paste its tables"
    assert "plausibility.md" in (ROOT / "README.md").read_text()
