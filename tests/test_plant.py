"""Open-loop simulation through the Python API: energy balance, symmetry, bad input."""

import math

import numpy as np
import pytest

import regendamp as rd

REACH = rd.ReachSetup.default()
PENDULUM = rd.PendulumSetup.default()


def busy_controls(n=75):
    t = np.arange(n) * 0.02
    return np.column_stack(
        [np.where(t < 0.4, 0.9, -0.6), np.where(t < 0.7, math.pi / 3, 0.2), 0.5 + 0.45 * np.sin(9 * t)]
    )


def test_maccepa_energy_balance_closes():
    assert REACH["task.dt"] == 0.02 and REACH["task.substeps"] == 5
    s = rd.simulate(REACH, busy_controls(), x0=[0, 0, 0, math.pi / 6, 0, 0])
    assert s.dt == 0.02 and s.states.shape == (76, 6) and s.energies.shape == (76, len(s.energy_names))
    np.testing.assert_array_equal(s.energies[0], 0.0)
    e = dict(zip(s.energy_names, s.energies[-1], strict=True))
    spring = s.observations["spring_energy"]
    d_es = spring[-1] - spring[0]
    flow = e["P_in1"] + e["P_in2"] - e["P_out"]
    assert abs(e["P_in1"]) + abs(e["P_in2"]) > 1e-2
    assert d_es == pytest.approx(flow, abs=1e-5 * (abs(e["P_in1"]) + abs(e["P_in2"])))
    # The regenerated energy is the damper's dissipation times at most alpha.
    alpha = rd.damping(REACH, [0.5])["alpha"]
    assert 0 < e["P_rege"] <= alpha * e["P_damper"] + 1e-12
    # The default start is the set-up's task.x0 (θ2 = π/6).
    np.testing.assert_array_equal(rd.simulate(REACH, busy_controls()).states, s.states)


def test_step_and_substeps_come_from_the_setup():
    u = busy_controls(20)
    base = rd.simulate(REACH, u)
    fine = rd.simulate(REACH.replace({"task.substeps": 20}), u)
    assert fine.dt == base.dt == 0.02
    # More sub-steps: the same motion up to the integration error, not bit for bit.
    assert not np.array_equal(fine.states, base.states)
    np.testing.assert_allclose(fine.states, base.states, atol=1e-3)
    half = rd.simulate(REACH.replace({"task.dt": 0.01}), u)
    assert half.dt == 0.01 and not np.allclose(half.states[-1], base.states[-1])


def test_pendulum_kinetic_energy_balance():
    u = np.tile([1.0, 0.6, 0.3], (10, 1))  # mid-movement: the link still moves
    s = rd.simulate(PENDULUM, u, x0=[0.0, 0.0])
    e = dict(zip(s.energy_names, s.energies[-1], strict=True))
    ke = 0.5 * PENDULUM["plant.m"] * PENDULUM["plant.l"] ** 2 * s.states[-1, 1] ** 2
    assert ke > 1.0
    assert ke == pytest.approx(e["P_actuator"] - e["P_damper"] - e["P_friction"], abs=1e-6 * e["P_actuator"])
    # The default case is the hybrid module; the dynamic one regenerates nothing.
    np.testing.assert_array_equal(rd.simulate(PENDULUM, u, case="hybrid").states, s.states)
    dyn = rd.simulate(PENDULUM, u, case="dynamic")
    assert dict(zip(dyn.energy_names, dyn.energies[-1], strict=True))["P_rege"] == 0.0
    assert e["P_rege"] > 0.0


def test_bad_shapes_and_values():
    with pytest.raises(rd.InvalidInput):
        rd.simulate(REACH, np.zeros((5, 2)))
    with pytest.raises(ValueError, match="6 entries"):
        rd.simulate(REACH, np.zeros((5, 3)), x0=np.zeros(5))
    with pytest.raises(rd.InvalidInput, match="2 entries"):
        rd.simulate(PENDULUM, np.zeros((5, 3)), x0=np.zeros(6))
    with pytest.raises(rd.InvalidInput):
        rd.simulate(REACH, np.zeros((0, 3)))
    u = np.zeros((5, 3))
    u[2, 1] = np.nan
    with pytest.raises(rd.NonFiniteError):
        rd.simulate(REACH, u)
    with pytest.raises(rd.NonFiniteError):
        rd.simulate(REACH, np.zeros((5, 3)), x0=np.full(6, np.nan))
    with pytest.raises(rd.InvalidInput, match="case"):
        rd.simulate(REACH, np.zeros((5, 3)), case="hybrid")
    # Parameters are checked when the set-up is made (the old API raised InvalidParameter
    # from the simulation call).
    with pytest.raises(rd.ConfigError, match=r"^plant\.inertia.*must"):
        REACH.replace({"plant.inertia": -1.0})
    with pytest.raises(rd.ConfigError, match=r"^task\.substeps"):
        REACH.replace({"task.substeps": 0})
