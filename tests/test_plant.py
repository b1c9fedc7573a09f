"""Open-loop simulation through the Python API: energy balance, symmetry, bad input."""

import math

import numpy as np
import pytest

import regendamp as rd


def busy_controls(n=75):
    t = np.arange(n) * 0.02
    return np.column_stack(
        [np.where(t < 0.4, 0.9, -0.6), np.where(t < 0.7, math.pi / 3, 0.2), 0.5 + 0.45 * np.sin(9 * t)]
    )


def test_maccepa_energy_balance_closes():
    s = rd.simulate_maccepa(
        rd.MaccepaParams(),
        rd.Damper(circuit=rd.MotorCircuit()),
        [0, 0, 0, math.pi / 6, 0, 0],
        busy_controls(),
        dt=0.02,
        substeps=5,
    )
    names = s["energy_names"]
    e = dict(zip(names, s["energies"][-1], strict=True))
    d_es = s["spring_energy"][-1] - s["spring_energy"][0]
    flow = e["P_in1"] + e["P_in2"] - e["P_out"]
    assert abs(e["P_in1"]) + abs(e["P_in2"]) > 1e-2
    assert d_es == pytest.approx(flow, abs=1e-5 * (abs(e["P_in1"]) + abs(e["P_in2"])))
    # The regenerated energy is the damper's dissipation times at most alpha.
    assert 0 < e["P_rege"] <= rd.MotorCircuit().alpha * e["P_damper"] + 1e-12


def test_pendulum_kinetic_energy_balance():
    p = rd.PendulumParams()
    u = np.tile([1.0, 0.6, 0.3], (10, 1))  # mid-movement: the link still moves
    s = rd.simulate_pendulum(p, rd.Damper(d2_bar=25.0, d3_bar=50.0, alpha=0.5), [0.0, 0.0], u)
    e = dict(zip(s["energy_names"], s["energies"][-1], strict=True))
    ke = 0.5 * p.m * p.l**2 * s["states"][-1, 1] ** 2
    assert ke > 1.0
    assert ke == pytest.approx(e["P_actuator"] - e["P_damper"] - e["P_friction"], abs=1e-6 * e["P_actuator"])


def test_bad_shapes_and_values():
    d = rd.Damper(circuit=rd.MotorCircuit())
    with pytest.raises(rd.InvalidInput):
        rd.simulate_maccepa(rd.MaccepaParams(), d, np.zeros(6), np.zeros((5, 2)))
    with pytest.raises(ValueError, match="6 entries"):
        rd.simulate_maccepa(rd.MaccepaParams(), d, np.zeros(5), np.zeros((5, 3)))
    u = np.zeros((5, 3))
    u[2, 1] = np.nan
    with pytest.raises(rd.NonFiniteError):
        rd.simulate_maccepa(rd.MaccepaParams(), d, np.zeros(6), u)
    with pytest.raises(rd.InvalidParameter):
        rd.simulate_maccepa(rd.MaccepaParams(inertia=-1.0), d, np.zeros(6), np.zeros((5, 3)))
    with pytest.raises(rd.InvalidParameter):
        rd.simulate_maccepa(rd.MaccepaParams(), d, np.zeros(6), np.zeros((5, 3)), substeps=0)
