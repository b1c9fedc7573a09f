"""Property tests (hypothesis): invariants that must hold for any admissible input."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import regendamp as rd

CIRCUIT = rd.MotorCircuit()
HYBRID = rd.Damper(circuit=CIRCUIT)
unit = st.floats(0.0, 1.0, allow_nan=False)


@settings(max_examples=50, deadline=None, derandomize=True)
@given(arrays(np.float64, st.integers(5, 40), elements=unit), st.sampled_from([0.3, 0.5, 0.7, "linear"]))
def test_hybrid_regeneration_never_exceeds_alpha_times_dissipation(u, u_r):
    t = rd.Damper(circuit=CIRCUIT, u_r=u_r).coefficients(u)
    assert np.all(t["p0"] >= -1e-15)
    assert np.all(t["p0"] <= CIRCUIT.alpha * t["d"] + 1e-15)
    assert np.all(np.diff(t["d"][np.argsort(u)]) >= -1e-15), "d(u) is non-decreasing"
    assert np.all((t["d_r"] >= 0) & (t["d_r"] <= 1) & (t["d_d"] >= 0) & (t["d_d"] <= 1))


@settings(max_examples=25, deadline=None, derandomize=True)
@given(
    arrays(np.float64, (30, 3), elements=st.floats(-1.0, 1.0, allow_nan=False)),
    st.floats(-0.5, 0.5),
    st.floats(0.0, 1.0),
)
def test_energy_balance_of_any_control_sequence(raw, q0, theta2):
    # Map raw numbers into the paper's control box.
    u = np.column_stack([raw[:, 0] * math.pi / 3, (raw[:, 1] + 1) * math.pi / 6, (raw[:, 2] + 1) / 2])
    x0 = [q0, 0.0, 0.0, theta2, 0.0, 0.0]
    # Bang-bang sequences excite the servos hard: 20 sub-steps put the integration error
    # well below the tolerance (a wrong power term would be off by O(1)).
    s = rd.simulate_maccepa(rd.MaccepaParams(), HYBRID, x0, u, dt=0.02, substeps=20)
    e = dict(zip(s["energy_names"], s["energies"][-1], strict=True))
    scale = abs(e["P_in1"]) + abs(e["P_in2"]) + abs(e["P_out"]) + 1e-6
    d_es = s["spring_energy"][-1] - s["spring_energy"][0]
    assert abs(d_es - (e["P_in1"] + e["P_in2"] - e["P_out"])) <= 1e-5 * scale
    ke = 0.5 * rd.MaccepaParams().inertia * s["states"][:, 1] ** 2
    assert abs(ke[-1] - ke[0] - (e["P_out"] - e["P_damper"] - e["P_friction"])) <= 1e-5 * scale
    assert 0.0 <= e["P_rege"] <= CIRCUIT.alpha * e["P_damper"] + 1e-12


@settings(max_examples=25, deadline=None, derandomize=True)
@given(arrays(np.float64, (20, 3), elements=st.floats(-1.0, 1.0, allow_nan=False)))
def test_mirrored_commands_mirror_the_motion(raw):
    u = np.column_stack([raw[:, 0] * math.pi / 3, (raw[:, 1] + 1) * math.pi / 6, (raw[:, 2] + 1) / 2])
    m = u.copy()
    m[:, 0] = -m[:, 0]
    x0 = [0.0, 0.0, 0.0, 0.5, 0.0, 0.0]
    a = rd.simulate_maccepa(rd.MaccepaParams(), HYBRID, x0, u)
    b = rd.simulate_maccepa(rd.MaccepaParams(), HYBRID, x0, m)
    np.testing.assert_allclose(a["states"][:, [0, 1, 2, 4]], -b["states"][:, [0, 1, 2, 4]], atol=1e-12)
    np.testing.assert_allclose(a["energies"], b["energies"], atol=1e-12)
