"""The command layer: version, help on every command, the reference kept in step."""

import importlib.util
import tomllib
from pathlib import Path

import pytest
from typer.testing import CliRunner

import regendamp
from regendamp.cli import app

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]
COMMANDS = ["circuit-test", "pendulum", "reach", "report", "show"]
#: The commands that run an experiment and write result files.
RUNNERS = ["circuit-test", "pendulum", "reach", "report"]


def test_version():
    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0 and regendamp.__version__ in r.output


def test_no_arguments_shows_help():
    r = runner.invoke(app, [])
    assert "Usage" in r.output and all(c in r.output for c in COMMANDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_help_on_every_command(command):
    r = runner.invoke(app, [command, "--help"])
    assert r.exit_code == 0 and "Usage" in r.output
    assert ("--out" in r.output) == (command in RUNNERS)
    if command != "report":
        assert "--config" in r.output


@pytest.mark.parametrize(
    "experiment, cls",
    [("reach", regendamp.ReachSetup), ("pendulum", regendamp.PendulumSetup), ("circuit-test", regendamp.CircuitSetup)],
)
def test_show_prints_the_full_setup(experiment, cls, tmp_path):
    r = runner.invoke(app, ["show", experiment])
    assert r.exit_code == 0, r.output
    assert r.output == cls.default().to_toml()
    shown = tmp_path / "shown.toml"
    shown.write_text(r.output)
    assert cls.from_toml(shown) == cls.default()
    assert tomllib.loads(r.output) == cls.default().to_dict()


def test_show_with_a_config_file(tmp_path):
    cfg = tmp_path / "heavy.toml"
    cfg.write_text("[plant]\ninertia = 0.0045\n[solver.ilqr]\nmax_iterations = 5\n")
    r = runner.invoke(app, ["show", "reach", "--config", str(cfg)])
    assert r.exit_code == 0, r.output
    data = tomllib.loads(r.output)
    assert data["plant"]["inertia"] == 0.0045 and data["solver"]["ilqr"]["max_iterations"] == 5
    # Every other field is shown with its packaged value.
    expected = regendamp.ReachSetup.default().replace({"plant.inertia": 0.0045, "solver.ilqr.max_iterations": 5})
    assert r.output == expected.to_toml()
    bad = tmp_path / "bad.toml"
    bad.write_text("[plant]\nmass = 1.0\n")
    r = runner.invoke(app, ["show", "reach", "--config", str(bad)])
    assert r.exit_code == 1 and "plant.mass" in r.output
    assert runner.invoke(app, ["show", "frobnicate"]).exit_code == 2
    assert runner.invoke(app, ["show"]).exit_code == 2


def test_unknown_command_and_option():
    assert runner.invoke(app, ["frobnicate"]).exit_code == 2
    r = runner.invoke(app, ["report", "--frobnicate"])
    assert r.exit_code == 2 and "No such option" in r.output


def test_reference_is_in_step_with_the_app():
    spec = importlib.util.spec_from_file_location("generate", ROOT / "cli" / "generate.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)  # type: ignore[union-attr]
    committed = (ROOT / "cli" / "reference.md").read_text()
    assert committed == gen.reference(), "run `python cli/generate.py` and commit cli/reference.md"
    for command in COMMANDS:
        assert f"## `regendamp {command}`" in committed


def test_extension_stubs_match_the_extension():
    """mypy's stubtest: `_core.pyi` names exactly what the compiled extension has, with the
    same signatures."""
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "mypy.stubtest", "regendamp._core"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_progress_lines_without_a_terminal_count_what_is_left(monkeypatch):
    """Off a terminal one line per stage start and end; a stage that resumes finished work
    says how much of it is left."""
    from regendamp.cli import console

    lines: list[str] = []
    monkeypatch.setattr(console.note, "print", lambda text, **_: lines.append(text))
    monkeypatch.setattr(console.note, "quiet", False)
    with console.Reporter() as report:
        assert not report.live
        report("sweep (16 tasks)", 8, 16)
        report("sweep (16 tasks)", 16, 16)
        report("reach VSVD", 0, 5)
    assert lines[0] == "sweep (16 tasks): 8 of 16 to do …"
    assert lines[1].startswith("sweep (16 tasks): done (")
    assert lines[2] == "reach VSVD: 5 to do …"


def test_progress_off_a_terminal_shows_a_line_at_a_steady_interval(monkeypatch):
    """A long stage shows signs of life in a log: done/total and the time left, every
    `interval` seconds, between its first and its last line."""
    import time

    from regendamp.cli import console

    lines: list[str] = []
    monkeypatch.setattr(console.note, "print", lambda text, **_: lines.append(text))
    monkeypatch.setattr(console.note, "quiet", False)
    with console.Reporter(interval=0.05) as report:
        report("energy (40 tasks)", 10, 40)  # 10 resumed
        time.sleep(0.12)
        report("energy (40 tasks)", 20, 40)
        time.sleep(0.12)
        report("energy (40 tasks)", 40, 40)
        time.sleep(0.12)  # (nothing more once the stage is done)
    assert lines[0] == "energy (40 tasks): 30 of 40 to do …"
    assert lines[-1].startswith("energy (40 tasks): done (")
    ticks = lines[1:-1]
    assert len(ticks) >= 2, lines
    assert "energy (40 tasks): 10 of 40 (25 %)" in ticks[0] and "time left not known yet" in ticks[0]
    last = ticks[-1]
    assert "20 of 40 (50 %)" in last and "so far, about" in last and last.endswith("left")
    # 10 made in about 0.12 s: 20 more take about 0.25 s
    assert " 0 s left" in last


def test_a_root_option_after_the_command_says_where_it_goes(capsys):
    from regendamp.cli import main

    assert main(["report", "-q"]) == 2
    err = capsys.readouterr().err
    assert "No such option: -q" in err and "goes before the command: regendamp -q report" in err
    assert main(["summary", "--quiet"]) == 2
    assert "regendamp --quiet summary" in capsys.readouterr().err


def test_a_study_name_typo_lists_the_packaged_studies(tmp_path, capsys):
    from regendamp.cli import main

    assert main(["sweep", "damper_desing", "--out", str(tmp_path / "s")]) == 1
    err = capsys.readouterr().err
    assert "did you mean damper_design?" in err
    assert "packaged: damper_design, damper_design_check, damper_design_energy, damper_rotor, switch_over, " in err
    assert main(["robustness", "robustnes", "--out", str(tmp_path / "r")]) == 1
    assert "did you mean robustness?" in capsys.readouterr().err
