"""The damping module through the Python API: formulas, peak, symmetry, errors."""

import numpy as np
import pytest

import regendamp as rd
from regendamp import Damper, MotorCircuit

U = np.linspace(0, 1, 41)


def test_hardware_bounds_match_the_paper():
    c = MotorCircuit()
    assert c.d1_bar == pytest.approx(0.03392, rel=1e-4)
    assert c.d2_bar == pytest.approx(0.015465, rel=1e-4)
    assert c.alpha == pytest.approx(0.5441, rel=1e-4)
    t = Damper(circuit=c).coefficients([0.5])
    assert t["d2_bar"] == pytest.approx(c.d2_bar) and t["d3_bar"] == pytest.approx(c.d1_bar)


@pytest.mark.parametrize("u_r", [0.5, 0.3, 0.7])
def test_hybrid_formulas_and_peak(u_r):
    d = Damper(d2_bar=25.0, d3_bar=50.0, alpha=0.5, u_r=u_r)
    t = d.coefficients(U)
    d_r = np.where(U <= u_r, U / u_r, 1.0)
    d_d = np.where(U <= u_r, 0.0, (U - u_r) / (1 - u_r))
    np.testing.assert_allclose(t["d_r"], d_r, atol=1e-14)
    np.testing.assert_allclose(t["d_d"], d_d, atol=1e-14)
    np.testing.assert_allclose(t["d"], 25.0 * d_r + 0.5 * 50.0 * d_d, atol=1e-12)
    np.testing.assert_allclose(t["p0"], 0.5 * 25.0 * (d_r - d_d), atol=1e-12)
    fine = np.linspace(0, 1, 100001)
    assert fine[np.argmax(d.coefficients(fine)["p0"])] == pytest.approx(u_r, abs=1e-5)


def test_linear_switch_over_makes_damping_linear():
    c = MotorCircuit()
    t = Damper(circuit=c, u_r="linear").coefficients(U)
    np.testing.assert_allclose(t["d"], c.d1_bar * U, rtol=1e-12, atol=1e-15)
    assert t["u_r"] == pytest.approx(c.d2_bar / c.d1_bar)
    # ... while the paper's u_r = 0.5 leaves a kink: d(0.5) = d2_bar, not d3_bar/2.
    assert Damper(circuit=c).coefficients([0.5])["d"][0] == pytest.approx(c.d2_bar)


def test_dynamic_and_regenerative_schemes():
    dyn = Damper(scheme="dynamic", d2_bar=25.0, d3_bar=50.0, alpha=0.5).coefficients(U)
    np.testing.assert_allclose(dyn["d"], 50.0 * U)
    assert np.all(dyn["p0"] == 0.0)
    reg = Damper(scheme="regenerative", d2_bar=25.0, d3_bar=50.0, alpha=0.5).coefficients(U)
    np.testing.assert_allclose(reg["d"], 25.0 * U)
    np.testing.assert_allclose(reg["p0"], 12.5 * U)


def test_fixed_scheme_regenerates_as_hybrid_at_that_damping():
    t = Damper(scheme="fixed", fixed_d=20.0, d2_bar=25.0, d3_bar=50.0, alpha=0.5).coefficients([0.0, 1.0])
    np.testing.assert_allclose(t["d"], 20.0)
    np.testing.assert_allclose(t["p0"], 10.0)  # u = 0.4 → D_r = 0.8


@pytest.mark.parametrize(
    "kwargs",
    [
        {"d2_bar": -1.0, "d3_bar": 50.0, "alpha": 0.5},
        {"d2_bar": 25.0, "d3_bar": 50.0, "alpha": float("nan")},
        {"d2_bar": 60.0, "d3_bar": 50.0, "alpha": 0.5},
        {"d2_bar": 25.0, "d3_bar": 50.0, "alpha": 0.5, "u_r": 1.5},
        {"circuit": MotorCircuit(r_m=0.0)},
    ],
)
def test_bad_parameters_raise_invalid_parameter(kwargs):
    with pytest.raises(rd.InvalidParameter) as info:
        Damper(**kwargs).coefficients([0.5])
    assert isinstance(info.value, ValueError)
    assert "must" in str(info.value)


def test_unknown_scheme_is_a_value_error():
    with pytest.raises(ValueError, match="unknown damping scheme"):
        Damper(scheme="magic", d2_bar=1.0, d3_bar=2.0, alpha=0.5).coefficients([0.5])  # type: ignore[arg-type]
