"""Property tests (hypothesis): invariants that must hold for any admissible input."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import regendamp as rd

REACH = rd.ReachSetup.default()  # the hybrid damper of the paper's motor circuit
ALPHA = rd.damping(REACH, [0.5])["alpha"]
#: The damper under each switch-over command.
SWITCH_OVER = {u_r: REACH.replace({"damper.u_r": u_r}) for u_r in (0.3, 0.5, 0.7, "linear")}
# Bang-bang sequences excite the servos hard: 20 sub-steps put the integration error
# well below the tolerance (a wrong power term would be off by O(1)).
FINE = REACH.replace({"task.dt": 0.02, "task.substeps": 20})
unit = st.floats(0.0, 1.0, allow_nan=False)


@settings(max_examples=50, deadline=None, derandomize=True)
@given(arrays(np.float64, st.integers(5, 40), elements=unit), st.sampled_from(list(SWITCH_OVER)))
def test_hybrid_regeneration_never_exceeds_alpha_times_dissipation(u, u_r):
    t = rd.damping(SWITCH_OVER[u_r], u)
    assert t["alpha"] == ALPHA
    assert np.all(t["p0"] >= -1e-15)
    assert np.all(t["p0"] <= ALPHA * t["d"] + 1e-15)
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
    s = rd.simulate(FINE, u, x0=x0)
    e = dict(zip(s.energy_names, s.energies[-1], strict=True))
    scale = abs(e["P_in1"]) + abs(e["P_in2"]) + abs(e["P_out"]) + 1e-6
    spring = s.observations["spring_energy"]
    d_es = spring[-1] - spring[0]
    assert abs(d_es - (e["P_in1"] + e["P_in2"] - e["P_out"])) <= 1e-5 * scale
    ke = 0.5 * FINE["plant.inertia"] * s.states[:, 1] ** 2
    assert abs(ke[-1] - ke[0] - (e["P_out"] - e["P_damper"] - e["P_friction"])) <= 1e-5 * scale
    assert 0.0 <= e["P_rege"] <= ALPHA * e["P_damper"] + 1e-12


@settings(max_examples=25, deadline=None, derandomize=True)
@given(arrays(np.float64, (20, 3), elements=st.floats(-1.0, 1.0, allow_nan=False)))
def test_mirrored_commands_mirror_the_motion(raw):
    u = np.column_stack([raw[:, 0] * math.pi / 3, (raw[:, 1] + 1) * math.pi / 6, (raw[:, 2] + 1) / 2])
    m = u.copy()
    m[:, 0] = -m[:, 0]
    x0 = [0.0, 0.0, 0.0, 0.5, 0.0, 0.0]
    a = rd.simulate(REACH, u, x0=x0)
    b = rd.simulate(REACH, m, x0=x0)
    np.testing.assert_allclose(a.states[:, [0, 1, 2, 4]], -b.states[:, [0, 1, 2, 4]], atol=1e-12)
    np.testing.assert_allclose(a.states[:, [3, 5]], b.states[:, [3, 5]], atol=1e-12)
    np.testing.assert_allclose(a.energies, b.energies, atol=1e-12)
