"""The command layer: version, help on every command, the reference kept in step."""

import importlib.util
from pathlib import Path

import pytest
from typer.testing import CliRunner

import regendamp
from regendamp.cli import app

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]
COMMANDS = ["circuit-test", "pendulum", "reach", "report"]


def test_version():
    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0 and regendamp.__version__ in r.output


def test_no_arguments_shows_help():
    r = runner.invoke(app, [])
    assert "Usage" in r.output and all(c in r.output for c in COMMANDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_help_on_every_command(command):
    r = runner.invoke(app, [command, "--help"])
    assert r.exit_code == 0 and "--out" in r.output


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


def test_extension_stub_lists_exactly_the_extension():
    import ast

    from regendamp import _core

    stub = ast.parse((ROOT / "python" / "regendamp" / "_core.pyi").read_text())
    names = {n.name for n in stub.body if isinstance(n, ast.FunctionDef | ast.ClassDef)}
    names |= {t.target.id for t in stub.body if isinstance(t, ast.AnnAssign) and isinstance(t.target, ast.Name)}
    names.discard("_F64")
    public = {n for n in dir(_core) if not n.startswith("_")} | {"__version__"}
    assert names == public
