"""Experiment files: the packaged TOMLs equal the set-ups' defaults; typos are errors."""

import tomllib
from pathlib import Path

import numpy as np
import pytest

import regendamp as rd
from regendamp.errors import ConfigError

PACKAGED = {
    rd.CircuitSetup: "circuit_test.toml",
    rd.PendulumSetup: "pendulum.toml",
    rd.ReachSetup: "reach.toml",
}


@pytest.mark.parametrize("cls", list(PACKAGED), ids=lambda c: c.__name__)
def test_packaged_file_equals_defaults(cls, tmp_path):
    path = Path(__file__).parents[1] / "experiments" / PACKAGED[cls]
    s = cls.from_toml(path)
    assert s == cls.default()
    assert s.differences() == []
    # The full set-up round-trips through its dict and TOML forms.
    assert cls.from_dict(s.to_dict()) == s
    full = tmp_path / "full.toml"
    full.write_text(s.to_toml())
    assert cls.from_toml(full) == s


def test_unknown_key_is_rejected(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[task]\ntff = 2.0\n")
    with pytest.raises(ConfigError, match=r"task\.tff: unknown field.*tff"):
        rd.PendulumSetup.from_toml(p)


def test_wrong_type_is_rejected(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('[sweep]\nreps = "ten"\n')
    # The old loader said "integer"; the set-up names the field and the wrong type.
    with pytest.raises(ConfigError, match=r'sweep\.reps: invalid type: string "ten"'):
        rd.CircuitSetup.from_toml(p)


@pytest.mark.parametrize(
    "field, value, needle",
    [
        # A choice takes one of its names as a string: not a one-key table, nor a number.
        ("execution.mpc.warm_start", {"policy": {}}, r'invalid type: table, expected "controls" or "policy"$'),
        ("execution.mode", {"mpc": []}, r'invalid type: table, expected "open", "gains" or "mpc"$'),
        ("damper.scheme", 1, r'invalid type: integer `1`, expected "hybrid", "dynamic" or "regenerative"$'),
        (
            "solver.ilqr.second_order",
            True,
            r'invalid type: boolean `true`, expected "off", "tail", "always" or "newton"$',
        ),
        ("execution.mpc.warm_start", "Policy", r'must be "controls" or "policy" \(got "Policy"\)$'),
        # A line break in the value is escaped: the names that follow it are not cut off.
        ("execution.mpc.warm_start", "a\nb", r'must be "controls" or "policy" \(got "a\\nb"\)$'),
    ],
)
def test_a_choice_names_what_it_takes(field, value, needle):
    with pytest.raises(ConfigError, match=f"^{field}: " + needle) as e:
        rd.ReachSetup.default().replace({field: value})
    assert str(e.value).isprintable()
    assert (
        rd.ReachSetup.default().replace({field: rd.ReachSetup.default()[field]})[field]
        == rd.ReachSetup.default()[field]
    )


def test_an_empty_table_unsets_an_optional_section():
    base = rd.ReachSetup.default()
    heavy = base.replace({"execution.plant.inertia": 0.005})
    assert heavy.replace({"execution.plant": {}}) == base
    assert heavy.replace({"execution": {"plant": {}}}) == base
    assert base.replace({"execution.plant": {"inertia": 0.005}}) == heavy


def test_invisible_characters_in_a_key_are_escaped():
    for c in ("\u2028", "\u202e", "\u200b"):
        with pytest.raises(ConfigError) as e:
            rd.ReachSetup.default().replace({f"plant.x{c}y": 1.0})
        assert str(e.value).isprintable() and len(str(e.value).splitlines()) == 1, repr(str(e.value))


def test_user_keys_in_errors_are_escaped(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('[execution.mpc]\n"warm\\u001b[2Jstart" = "policy"\n"x\\ny" = 1\n')
    with pytest.raises(ConfigError) as e:
        rd.ReachSetup.from_toml(p)
    text = str(e.value)
    assert text.isprintable() and "warm\\u{1b}[2Jstart" in text, repr(text)


def test_invalid_toml_and_missing_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[task\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        rd.ReachSetup.from_toml(p)
    with pytest.raises(ConfigError, match="cannot read"):
        rd.ReachSetup.from_toml(tmp_path / "missing.toml")


@pytest.mark.parametrize("kind", ["sweep file", "robustness study", "report file"])
def test_study_files_that_cannot_be_read_or_parsed(kind, tmp_path):
    from regendamp.report import load_config
    from regendamp.studies import robustness, sweep

    read = {"sweep file": sweep.load, "robustness study": robustness.load, "report file": load_config}
    bad = tmp_path / "bad.toml"
    bad.write_text("[task\n")
    with pytest.raises(ConfigError, match=f"{kind} .*bad.toml is not valid TOML"):
        read[kind](bad)
    bad.write_bytes(b"\xff\xfe")
    with pytest.raises(ConfigError, match="is not valid TOML"):
        read[kind](bad)
    with pytest.raises(ConfigError, match=f"{kind} .*missing.toml"):  # "cannot read …", "no sweep file …"
        read[kind](tmp_path / "missing.toml")


def test_partial_file_keeps_defaults(tmp_path):
    p = tmp_path / "partial.toml"
    p.write_text("[targets]\ntrials = 3\n")
    s = rd.ReachSetup.from_toml(p)
    assert s["targets.trials"] == 3 and s["targets.per_trial"] == 25
    assert rd.ReachSetup.from_dict(tomllib.loads(p.read_text())) == s
    assert s == rd.ReachSetup.default().replace({"targets.trials": 3})
    assert s.differences() == [("targets.trials", 3, 20)]


def test_numpy_arrays_go_into_a_setup():
    s = rd.PendulumSetup.default().replace({"sweep.tf": np.array([0.8, 1.0]), "task.tf": np.float64(0.8)})
    assert s["sweep.tf"] == [0.8, 1.0] and s["task.tf"] == 0.8


@pytest.mark.parametrize(
    "changes",
    [
        {"targets.trials": np.int64(3)},
        {"execution.delay": np.bool_(True)},
        {"solver.smoothing": np.array([0.0])},
    ],
    ids=["int64", "bool_", "one-element array"],
)
def test_numpy_scalars_and_short_arrays_go_into_a_setup(changes):
    s = rd.ReachSetup.default().replace(changes)
    ((path, value),) = changes.items()
    assert s[path] == np.asarray(value).tolist()
