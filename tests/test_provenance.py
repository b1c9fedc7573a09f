"""A study folder says what made it (base set-up, sizes, arms), `summary --check` names what
is damaged and exits non-zero, and the API runs every study from a set-up object too."""

import json
import shutil

import pytest
from typer.testing import CliRunner

import regendamp as rd
from regendamp.cli import main
from regendamp.overview import summary
from regendamp.studies import energy as en
from regendamp.studies import robustness as rb
from regendamp.studies import sweep as sw

runner = CliRunner()

STUDY = """description = "heavy hardware"
base = "my_reach.toml"
trials = 1
targets = 2
conditions = ["VSFD", "VSVD"]
modes = ["open"]
[perturbations]
nominal = {}
heavy = { "execution.plant_scale.inertia" = 1.25 }
"""


def _study_folder(tmp_path, inertia=0.0045):
    tmp_path.mkdir(parents=True, exist_ok=True)
    (tmp_path / "my_reach.toml").write_text(f"[plant]\ninertia = {inertia}\n")
    (tmp_path / "rob.toml").write_text(STUDY)
    out = tmp_path / "r"
    assert main(["-q", "robustness", str(tmp_path / "rob.toml"), "--out", str(out)]) == 0
    return out


def test_a_copied_study_folder_says_which_setup_made_it(tmp_path, capsys):
    out = _study_folder(tmp_path / "mine")
    meta = json.loads((out / "robustness.json").read_text())
    base = meta["setup"]["base"]
    assert base["kind"] == "file" and base["name"] == "my_reach.toml" and len(base["sha256"]) == 64
    assert base["setup"]["plant"]["inertia"] == 0.0045  # the full resolved set-up
    assert base["setup"]["targets"]["trials"] == 1 and base["settings_key"]
    assert {"field": "plant.inertia", "value": 0.0045, "default": 0.0036} in base["differences_from_defaults"]
    # A colleague's copy, the base file gone:
    theirs = tmp_path / "theirs"
    shutil.copytree(out, theirs)
    shutil.rmtree(tmp_path / "mine")
    text = summary(theirs).markdown()
    assert "What made `robustness`" in text and "heavy hardware" in text
    assert "the file `my_reach.toml`" in text and "gone from there" in text
    assert "`plant.inertia` = 0.0045 (default 0.0036)" in text
    assert "1 trial × 2 targets (seed 0)" in text
    assert "**conditions**: VSFD, VSVD" in text and "**modes**: open" in text
    assert "heavy (execution.plant_scale.inertia = 1.25)" in text
    capsys.readouterr()
    assert main(["summary", str(theirs), "--check"]) == 0


def test_an_edited_base_file_is_a_new_study(tmp_path):
    (tmp_path / "my_reach.toml").write_text("[plant]\ninertia = 0.0045\n")
    (tmp_path / "rob.toml").write_text(STUDY)
    a = rb.load(tmp_path / "rob.toml")
    (tmp_path / "my_reach.toml").write_text("[plant]\ninertia = 0.0050\n")
    b = rb.load(tmp_path / "rob.toml")
    assert rb.study(a).key != rb.study(b).key
    assert a.provenance["sha256"] != b.provenance["sha256"]
    # Even where every point overrides what changed, the base is in the key.
    (tmp_path / "my_reach.toml").write_text("[execution.plant_scale]\ninertia = 1.1\n")
    c = rb.load(tmp_path / "rob.toml")
    (tmp_path / "my_reach.toml").write_text("[execution.plant_scale]\ninertia = 1.2\n")
    d = rb.load(tmp_path / "rob.toml")
    assert [p.setup for p in c.points if p.labels["perturbation"] == "heavy"] == [
        p.setup for p in d.points if p.labels["perturbation"] == "heavy"
    ]
    assert rb.study(c).key != rb.study(d).key


def test_a_rerun_after_editing_the_base_recomputes(tmp_path, capsys):
    out = _study_folder(tmp_path)
    first = json.loads((out / "robustness.json").read_text())
    assert main(["-q", "robustness", str(tmp_path / "rob.toml"), "--out", str(out)]) == 0
    assert json.loads((out / "robustness.json").read_text())["key"] == first["key"]  # reused
    (tmp_path / "my_reach.toml").write_text("[plant]\ninertia = 0.005\n")
    assert main(["-q", "robustness", str(tmp_path / "rob.toml"), "--out", str(out)]) == 0
    again = json.loads((out / "robustness.json").read_text())
    assert again["key"] != first["key"] and again["setup"]["base"]["setup"]["plant"]["inertia"] == 0.005
    capsys.readouterr()
    assert "that file is unchanged since" in summary(out).markdown()
    (tmp_path / "my_reach.toml").write_text("[plant]\ninertia = 0.006\n")
    assert "**changed since**" in summary(out).markdown()


def test_summary_check_names_a_deleted_and_a_corrupted_file(tmp_path, capsys):
    out = _study_folder(tmp_path)
    (out / "robustness.md").unlink()
    data = (out / "robustness_movements.parquet").read_bytes()
    (out / "robustness_movements.parquet").write_bytes(data[:100] + b"x" + data[101:])
    s = summary(out)
    assert "missing" in s.damaged["robustness.md"]
    assert "checksum differs" in s.damaged["robustness_movements.parquet"]
    text = s.markdown()
    assert "`robustness.md`: missing" in text and "`robustness_movements.parquet`: damaged" in text
    capsys.readouterr()
    assert main(["summary", str(out)]) == 0  # reading: a report for people
    assert main(["summary", str(out), "--check"]) == 1
    err = capsys.readouterr().err
    assert "robustness.md: missing" in err and "robustness_movements.parquet: damaged" in err


def test_summary_check_fails_on_an_unlisted_file(tmp_path, capsys):
    out = _study_folder(tmp_path)
    (out / "stray.csv").write_text("a\n1\n")
    capsys.readouterr()
    assert main(["summary", str(out), "--check"]) == 1
    assert "stray.csv: no manifest lists it" in capsys.readouterr().err


SMALL_ENERGY = {
    "trials": 1,
    "targets": 1,
    "conditions": ["VSVD"],
    "variants": ["paper"],
    "modes": ["open"],
    "perturbations": {"nominal": {}},
}


def test_rd_energy_runs_and_takes_a_setup_object(tmp_path):
    setup = rd.ReachSetup.default().replace({"plant.inertia": 0.0045})
    res = rd.energy({**SMALL_ENERGY, "base": setup}, out=tmp_path / "e")
    assert list(res.table["variant"]) == ["paper"]
    meta = json.loads((tmp_path / "e" / "energy.json").read_text())
    assert meta["setup"]["base"]["kind"] == "object" and meta["setup"]["base"]["setup"]["plant"]["inertia"] == 0.0045
    text = summary(tmp_path / "e").markdown()
    assert "a ReachSetup object passed to the API" in text and "**cost variants**: paper" in text


def test_every_study_takes_a_setup_object_as_its_base():
    setup = rd.ReachSetup.default().replace({"plant.inertia": 0.0045})
    r = rb.load(_rob(), base=setup)
    assert r.base["plant.inertia"] == 0.0045 and r.provenance["kind"] == "object"
    e = en.load(SMALL_ENERGY, base=setup)
    assert all(p.setup["plant.inertia"] == 0.0045 for p in e.points)
    s = sw.load(
        {
            "experiment": "reach",
            "trials": 1,
            "targets": 1,
            "fields": [{"path": "damper.circuit.r_l", "values": [40.0]}],
        },
        base=setup,
    )
    assert s.points[0].setup["plant.inertia"] == 0.0045
    # The same validation as a file's base: the wrong kind of set-up is refused by name.
    with pytest.raises(rd.ConfigError, match=r"base must be .* ReachSetup for a reach study"):
        rb.load(_rob(), base=rd.PendulumSetup.default())
    with pytest.raises(rd.ConfigError, match="base must be"):
        rb.load(_rob(), base=3)
    # A file name still works, and a study's own points are still validated.
    with pytest.raises(rd.ConfigError, match=r"no cost variant|base"):
        rb.load(_rob(), base="no_such_file.toml")


def _rob():
    return {"trials": 1, "targets": 1, "modes": ["open"], "perturbations": {"nominal": {}}}


def test_the_api_study_functions_take_base(tmp_path):
    setup = rd.ReachSetup.default().replace({"plant.inertia": 0.0045})
    res = rd.robustness({**_rob(), "conditions": ["VSVD"]}, base=setup)
    assert len(res.summary) == 1
