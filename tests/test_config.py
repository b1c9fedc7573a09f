"""Experiment files: the packaged TOMLs equal the typed defaults; typos are errors."""

import pytest

from regendamp.circuit import CircuitConfig
from regendamp.config import build, read_toml
from regendamp.errors import ConfigError
from regendamp.pendulum import PendulumConfig
from regendamp.reach import ReachConfig


@pytest.mark.parametrize("cls", [CircuitConfig, PendulumConfig, ReachConfig])
def test_packaged_file_equals_defaults(cls):
    assert cls.load() == cls()


def test_unknown_key_is_rejected(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[task]\ntff = 2.0\n")
    with pytest.raises(ConfigError, match=r"unknown key.*tff"):
        PendulumConfig.load(p)


def test_wrong_type_is_rejected(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('[sweep]\nreps = "ten"\n')
    with pytest.raises(ConfigError, match="integer"):
        CircuitConfig.load(p)


def test_invalid_toml_and_missing_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[task\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        ReachConfig.load(p)
    with pytest.raises(ConfigError, match="cannot read"):
        ReachConfig.load(tmp_path / "missing.toml")


def test_partial_file_keeps_defaults(tmp_path):
    p = tmp_path / "partial.toml"
    p.write_text("[targets]\ntrials = 3\n")
    cfg = ReachConfig.load(p)
    assert cfg.targets.trials == 3 and cfg.targets.per_trial == 25
    assert build(ReachConfig, read_toml(p)) == cfg
