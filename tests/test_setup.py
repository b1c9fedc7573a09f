"""The typed set-ups: one source of defaults, dotted replace, validation naming the field."""

import math
import pickle
import tomllib

import pytest

import regendamp as rd

SETUPS = [(rd.ReachSetup, "reach"), (rd.PendulumSetup, "pendulum"), (rd.CircuitSetup, "circuit_test")]


def _packaged(name):
    return tomllib.loads(rd._core.PACKAGED[name])


def _leaves(d, prefix=""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


@pytest.mark.parametrize(("cls", "name"), SETUPS)
def test_defaults_are_the_packaged_file(cls, name, tmp_path):
    s = cls.default()
    # Every value of the file is the set-up's (the file is the one source of defaults).
    for path, value in _leaves(_packaged(name)):
        assert s[path] == value, path
    # Round trips: dict, TOML text, pickle.
    assert cls.from_dict(s.to_dict()) == s
    (tmp_path / "full.toml").write_text(s.to_toml())
    assert cls.from_toml(tmp_path / "full.toml") == s
    assert pickle.loads(pickle.dumps(s)) == s
    assert repr(s) == f"{cls.__name__}.default()"
    assert s.differences() == []
    # An empty file is the packaged set-up.
    (tmp_path / "empty.toml").write_text("")
    assert cls.from_toml(tmp_path / "empty.toml") == s


def test_replace_is_validated_and_keyed():
    s = rd.ReachSetup.default()
    t = s.replace({"plant.inertia": 0.0045, "damper.circuit.n_d": 30})
    assert t["plant.inertia"] == 0.0045 and t["damper.circuit.n_d"] == 30.0
    assert s["plant.inertia"] == 0.0036, "set-ups are frozen: replace makes a copy"
    assert sorted(p for p, _, _ in t.differences()) == ["damper.circuit.n_d", "plant.inertia"]
    assert t != s and t.settings_key() != s.settings_key()
    assert t.settings_key() == s.replace({"damper.circuit.n_d": 30.0, "plant.inertia": 0.0045}).settings_key()
    assert len({s.settings_key("a"), s.settings_key("b"), s.settings_key()}) == 3
    assert hash(t) == hash(s.replace({"plant.inertia": 0.0045, "damper.circuit.n_d": 30}))
    assert repr(t).startswith("ReachSetup.default().replace(")
    # An optional section can be filled field by field.
    e = s.replace({"execution.plant.inertia": 0.0045})
    assert e["execution.plant"] == {"inertia": 0.0045}
    assert s.replace({"damper.u_r": "linear"})["damper.u_r"] == "linear"


def test_differences_are_leaves_seen_from_either_side():
    """An override that one set-up sets and the other leaves unset is a difference both
    ways, leaf by leaf (it used to be one table one way and nothing the other)."""
    s = rd.ReachSetup.default()
    h = s.replace({"execution.plant.kappa": 400.0, "execution.damper_scale.k_t": 0.85})
    ours = [("execution.damper_scale.k_t", 0.85, "(unset)"), ("execution.plant.kappa", 400.0, "(unset)")]
    assert sorted(h.differences()) == ours
    assert sorted(s.differences(h)) == [(p, b, a) for p, a, b in ours]
    assert repr(h) == "ReachSetup.default().replace({" + ", ".join(f'"{p}": {v}' for p, v, _ in h.differences()) + "})"
    assert eval(repr(h), {"ReachSetup": rd.ReachSetup}) == h


@pytest.mark.parametrize(
    "changes",
    [
        {"execution.delay": True},
        {"execution.disturbance.pulses": [{"start": 0.7, "duration": 0.05, "torque": 0.05}]},
        {"damper.u_r": "linear", "starts.extra": [[0.5, 0.2]], "execution.plant_scale.inertia": 1.25},
    ],
)
def test_repr_is_python_that_gives_the_set_up_back(changes):
    """repr writes Python values (it wrote TOML's `true` and inline tables, which eval refused)."""
    s = rd.ReachSetup.default().replace(changes)
    assert eval(repr(s), {"ReachSetup": rd.ReachSetup}) == s


def test_an_unset_optional_field_is_named_as_unset():
    s = rd.ReachSetup.default().replace({"execution.plant.inertia": 0.0045})
    assert s["execution.plant.inertia"] == 0.0045
    for path in ("execution.plant.kappa", "execution.damper", "execution.damper_scale.n_d"):
        with pytest.raises(KeyError, match=f"`{path}` is not set \\(it is optional\\)"):
            s[path]
    for path in ("execution.plant.kapa", "execution.plants", "plant.kappa.x"):
        with pytest.raises(KeyError, match=f"has no field `{path}`"):
            s[path]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[damper]\ncircuit = [0.0212, 21.2, 25.3, 30.0]\n", "damper.circuit: invalid type: array, expected a table"),
        ("[execution]\nmpc = 3\n", "execution.mpc: invalid type: integer `3`, expected a table"),
        ("[execution.disturbance]\npulses = [[0.7, 0.05, 0.05]]\n", "pulses[0]: invalid type: array, expected a table"),
    ],
)
def test_a_section_written_as_an_array_is_refused(tmp_path, text, message):
    """serde would read a struct from an array by position (n_d = 30 here); a section is a
    table, and the message names no Rust type."""
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(rd.ConfigError) as e:
        rd.ReachSetup.from_toml(f)
    assert message in str(e.value) and "struct" not in str(e.value)


@pytest.mark.parametrize(
    ("changes", "needle"),
    [
        ({"plant.inertia": -0.0036}, "plant.inertia"),
        ({"plant.inertia": math.nan}, "plant.inertia"),
        ({"plant.kappa": math.inf}, "plant.kappa"),
        ({"plant.beta": 0.0}, "plant.beta"),
        ({"bounds.u3": [1.0, 0.0]}, "bounds.u3"),
        ({"bounds.u3": [0.0, 2.0]}, "bounds.u3"),
        ({"task.dt": 0.0}, "task.dt"),
        ({"task.substeps": 0}, "task.substeps"),
        ({"task.steps": 4611686018427387904}, "task.steps"),
        ({"task.x0": [0.0, math.nan, 0, 0, 0, 0]}, "task.x0"),
        ({"task.x0": [0.0]}, "task.x0"),
        ({"weights.w1": -1.0}, "weights.w1"),
        ({"damper.u_r": 2.0}, "damper.u_r"),
        ({"damper.u_r": "lin"}, "damper.u_r"),
        ({"damper.scheme": "magic"}, "damper.scheme"),
        ({"damper.circuit.r_m": 0.0}, "damper.circuit.r_m"),
        ({"execution.plant.inertia": -1.0}, "execution.plant.inertia"),
        ({"execution.plant.mass": 1.0}, "mass"),
        ({"solver.smoothing": [0.1]}, "solver.smoothing"),
        ({"solver.ilqr.max_iterations": -1}, "solver.ilqr.max_iterations"),
        ({"solver.ilqr.max_iteration": 5}, "max_iteration"),
        ({"metrics.settle_velocity": -1.0}, "metrics.settle_velocity"),
        ({"targets.trials": 0}, "targets.trials"),
        ({"targets.trials": 10**6}, "targets"),
        ({"targets.seed": 10**30}, "targets.seed"),
        ({"targets.s_min": math.pi / 3}, "s_min"),
        ({"targets.hi": 5.0}, "targets.hi"),
        ({"fixed.u2": 2.0}, "fixed.u2"),
        ({"plant.inertai": 1.0}, "inertai"),
        ({"plant": 1.0}, "plant"),
        ({"plant.inertia.x": 1.0}, "plant.inertia"),
        ({"plant.inertia": "heavy"}, "plant.inertia"),
        ({"plant.inertia": None}, "plant.inertia"),
    ],
)
def test_bad_reach_settings_name_the_field(changes, needle):
    with pytest.raises(rd.ConfigError) as info:
        rd.ReachSetup.default().replace(changes)
    assert needle in str(info.value)


@pytest.mark.parametrize(
    ("cls", "changes", "needle"),
    [
        (rd.PendulumSetup, {"task.tf": 1.01}, "task.tf"),
        (rd.PendulumSetup, {"task.tf": 1e9}, "task.tf"),
        (rd.PendulumSetup, {"damper.d2_bar": 60.0}, "d2_bar"),
        (rd.PendulumSetup, {"critical.stiffness": 500.0}, "critical.stiffness"),
        (rd.PendulumSetup, {"initial.u3": []}, "initial.u3"),
        (rd.PendulumSetup, {"sweep.tf": [0.55]}, "sweep"),
        (rd.CircuitSetup, {"sweep.reps": 0}, "sweep.reps"),
        (rd.CircuitSetup, {"sweep.reps": 10**9}, "sweep.reps"),
        (rd.CircuitSetup, {"sweep.u": []}, "sweep.u"),
        (rd.CircuitSetup, {"sweep.u": [1.5]}, "sweep.u"),
        (rd.CircuitSetup, {"rig.pwm_hz": -1.0}, "rig.pwm_hz"),
        (rd.CircuitSetup, {"rig.pwm_hz": 1e12}, "rig.pwm_hz"),
    ],
)
def test_bad_settings_of_the_other_experiments(cls, changes, needle):
    with pytest.raises(rd.ConfigError) as info:
        cls.default().replace(changes)
    assert needle in str(info.value)


def test_a_file_names_only_what_it_changes(tmp_path):
    f = tmp_path / "r.toml"
    f.write_text("[plant]\nkappa = 300\n[solver.ilqr]\nmax_iterations = 50\n")
    s = rd.ReachSetup.from_toml(f)
    assert s["plant.kappa"] == 300.0 and s["solver.ilqr.max_iterations"] == 50
    assert s["plant.inertia"] == rd.ReachSetup.default()["plant.inertia"]
    f.write_text("[plant]\nkapa = 300\n")
    with pytest.raises(rd.ConfigError, match="kapa"):
        rd.ReachSetup.from_toml(f)
    f.write_text("[plant\n")
    with pytest.raises(rd.ConfigError, match="not valid TOML"):
        rd.ReachSetup.from_toml(f)
    with pytest.raises(rd.ConfigError, match="cannot read"):
        rd.ReachSetup.from_toml(tmp_path / "missing.toml")


def test_a_negative_zero_is_zero():
    """`-0.0 == 0.0`: the set-ups must hash and key alike too (they got two settings keys)."""
    s = rd.ReachSetup.default()
    z = s.replace({"weights.w_pos": -0.0})
    assert z == s and hash(z) == hash(s) and z.settings_key() == s.settings_key() and len({z, s}) == 1
    assert math.copysign(1.0, z["weights.w_pos"]) == 1.0
