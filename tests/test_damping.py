"""The damping module through the Python API: formulas, peak, symmetry, errors."""

import numpy as np
import pytest

import regendamp as rd

U = np.linspace(0, 1, 41)
REACH = rd.ReachSetup.default()
PENDULUM = rd.PendulumSetup.default()  # d2_bar = 25, d3_bar = 50, alpha = 0.5


def circuit_bounds(setup):
    """d1_bar, d2_bar and alpha of a reaching set-up's motor circuit (docs/MODEL.md §1)."""
    c = setup["damper.circuit"]
    gain = c["n_d"] ** 2 * c["k_t"] ** 2
    return gain / c["r_m"], gain / (c["r_m"] + c["r_l"]), c["r_l"] / (c["r_m"] + c["r_l"])


def test_hardware_bounds_match_the_paper():
    d1_bar, d2_bar, alpha = circuit_bounds(REACH)
    assert d1_bar == pytest.approx(0.03392, rel=1e-4)
    assert d2_bar == pytest.approx(0.015465, rel=1e-4)
    assert alpha == pytest.approx(0.5441, rel=1e-4)
    t = rd.damping(REACH, [0.5])
    assert t["d2_bar"] == pytest.approx(d2_bar) and t["d3_bar"] == pytest.approx(d1_bar)
    assert t["alpha"] == pytest.approx(alpha)


def test_another_circuit_changes_the_bounds():
    s = REACH.replace({"damper.circuit.r_m": 10.0})
    d1_bar, d2_bar, alpha = circuit_bounds(s)
    t = rd.damping(s, [0.5])
    assert t["d3_bar"] == pytest.approx(d1_bar) and t["d2_bar"] == pytest.approx(d2_bar)
    assert t["alpha"] == pytest.approx(alpha) and t["d3_bar"] > rd.damping(REACH, [0.5])["d3_bar"]


@pytest.mark.parametrize("u_r", [0.5, 0.3, 0.7])
def test_hybrid_formulas_and_peak(u_r):
    s = PENDULUM.replace({"damper.u_r": u_r})
    t = rd.damping(s, U)
    assert (t["d2_bar"], t["d3_bar"], t["alpha"], t["u_r"]) == (25.0, 50.0, 0.5, u_r)
    d_r = np.where(U <= u_r, U / u_r, 1.0)
    d_d = np.where(U <= u_r, 0.0, (U - u_r) / (1 - u_r))
    np.testing.assert_allclose(t["d_r"], d_r, atol=1e-14)
    np.testing.assert_allclose(t["d_d"], d_d, atol=1e-14)
    np.testing.assert_allclose(t["d"], 25.0 * d_r + 0.5 * 50.0 * d_d, atol=1e-12)
    np.testing.assert_allclose(t["p0"], 0.5 * 25.0 * (d_r - d_d), atol=1e-12)
    fine = np.linspace(0, 1, 100001)
    assert fine[np.argmax(rd.damping(s, fine)["p0"])] == pytest.approx(u_r, abs=1e-5)
    # "hybrid" is the pendulum's default case.
    np.testing.assert_array_equal(rd.damping(s, U, case="hybrid")["d"], t["d"])


def test_linear_switch_over_makes_damping_linear():
    d1_bar, d2_bar, _ = circuit_bounds(REACH)
    t = rd.damping(REACH.replace({"damper.u_r": "linear"}), U)
    np.testing.assert_allclose(t["d"], d1_bar * U, rtol=1e-12, atol=1e-15)
    assert t["u_r"] == pytest.approx(d2_bar / d1_bar)
    # ... while the paper's u_r = 0.5 leaves a kink: d(0.5) = d2_bar, not d3_bar/2.
    assert rd.damping(REACH, [0.5])["d"][0] == pytest.approx(d2_bar)


def test_dynamic_and_regenerative_schemes():
    dyn = rd.damping(PENDULUM, U, case="dynamic")
    np.testing.assert_allclose(dyn["d"], 50.0 * U)
    assert np.all(dyn["p0"] == 0.0)
    reg = rd.damping(PENDULUM, U, case="regenerative")
    np.testing.assert_allclose(reg["d"], 25.0 * U)
    np.testing.assert_allclose(reg["p0"], 12.5 * U)
    # The reaching damper's schemes, from its circuit.
    d1_bar, d2_bar, alpha = circuit_bounds(REACH)
    dyn = rd.damping(REACH.replace({"damper.scheme": "dynamic"}), U)
    np.testing.assert_allclose(dyn["d"], d1_bar * U, rtol=1e-12)
    assert np.all(dyn["p0"] == 0.0)
    reg = rd.damping(REACH.replace({"damper.scheme": "regenerative"}), U)
    np.testing.assert_allclose(reg["d"], d2_bar * U, rtol=1e-12)
    np.testing.assert_allclose(reg["p0"], alpha * d2_bar * U, rtol=1e-12)


def test_fixed_schemes_regenerate_as_hybrid_at_that_damping():
    # "critical": the set-up's critical.damping (20), whatever the command.
    assert PENDULUM["critical.damping"] == 20.0
    t = rd.damping(PENDULUM, [0.0, 1.0], case="critical")
    np.testing.assert_allclose(t["d"], 20.0)
    np.testing.assert_allclose(t["p0"], 10.0)  # u = 0.4 → D_r = 0.8
    np.testing.assert_allclose(t["d_r"], 0.8)
    t = rd.damping(PENDULUM.replace({"critical.damping": 10.0}), [0.0, 1.0], case="critical")
    np.testing.assert_allclose(t["d"], 10.0)
    np.testing.assert_allclose(t["p0"], 0.5 * 25.0 * 0.4)  # u = 0.2 → D_r = 0.4
    # "fixed": d2_bar, the most the module can regenerate at.
    t = rd.damping(PENDULUM, [0.0, 1.0], case="fixed")
    np.testing.assert_allclose(t["d"], 25.0)
    np.testing.assert_allclose(t["p0"], 12.5)


@pytest.mark.parametrize(
    "setup, changes, field",
    [
        (PENDULUM, {"damper.d2_bar": -1.0}, "damper.d2_bar"),
        (PENDULUM, {"damper.alpha": float("nan")}, "damper.alpha"),
        (PENDULUM, {"damper.d2_bar": 60.0}, "damper.d2_bar"),
        (PENDULUM, {"damper.u_r": 1.5}, "damper.u_r"),
        (REACH, {"damper.circuit.r_m": 0.0}, "damper.circuit.r_m"),
        (REACH, {"damper.circuit.r_l": -1.0}, "damper.circuit.r_l"),
    ],
)
def test_bad_parameters_raise_config_error(setup, changes, field):
    # The module's parameters are the set-up's: they are checked when the set-up is made.
    with pytest.raises(rd.ConfigError) as info:
        setup.replace(changes)
    assert isinstance(info.value, ValueError) and isinstance(info.value, rd.RegenError)
    assert "must" in str(info.value)
    # The message starts with the field's dotted path.
    assert str(info.value).startswith(field), str(info.value)


def test_unknown_scheme_is_a_value_error():
    with pytest.raises(ValueError, match=r'must be "hybrid", "dynamic" or "regenerative" \(got "magic"\)') as info:
        REACH.replace({"damper.scheme": "magic"})
    assert isinstance(info.value, rd.ConfigError) and str(info.value).startswith("damper.scheme")
    with pytest.raises(rd.InvalidInput, match="unknown pendulum case"):
        rd.damping(PENDULUM, [0.5], case="magic")
    with pytest.raises(rd.InvalidInput, match="case"):
        rd.damping(REACH, [0.5], case="hybrid")


def test_non_finite_commands_are_rejected():
    with pytest.raises(rd.InvalidInput, match="finite"):
        rd.damping(REACH, [0.5, float("nan")])
