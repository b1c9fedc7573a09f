"""iLQR through the Python API: bounds, descent, determinism across threads, statuses."""

import math

import numpy as np
import pytest

import regendamp as rd
from regendamp import _core

SETUP = rd.ReachSetup.default()
X0 = np.array(SETUP["task.x0"])
#: FSFD fixes every command: its start is the only admissible plan.
STATUS = {"FSFD": "nothing_to_optimise", "FSVD": "converged", "VSFD": "converged", "VSVD": "converged"}


@pytest.mark.parametrize("condition", ["FSFD", "FSVD", "VSFD", "VSVD"])
def test_reach_plan_respects_bounds_and_descends(condition):
    p = rd.plan(SETUP, condition, math.pi / 3)
    u = p.controls
    lo = np.array([SETUP["bounds.u1"][0], SETUP["bounds.u2"][0], SETUP["bounds.u3"][0]])
    hi = np.array([SETUP["bounds.u1"][1], SETUP["bounds.u2"][1], SETUP["bounds.u3"][1]])
    assert np.all(u >= lo) and np.all(u <= hi)
    if condition in ("FSFD", "FSVD"):
        assert np.all(u[:, 0] == math.pi / 3) and np.all(u[:, 1] == SETUP["fixed.u2"])
    if condition in ("FSFD", "VSFD"):
        assert np.all(u[:, 2] == SETUP["fixed.u3"])
    h = np.array(p.cost_history)
    assert np.all(np.diff(h) <= 1e-12 * np.abs(h[:-1]))
    assert p.status == STATUS[condition], p.message
    assert p.converged == (condition != "FSFD") and p.condition == condition and p.target == math.pi / 3
    if condition == "FSFD":
        assert p.iterations == 0 and len(p.cost_history) == 1
    assert p.cost == h[-1]
    steps = SETUP["task.steps"]
    assert p.gains.shape == (steps, 3, 6)
    assert p.controls.shape == (steps, 3) and p.states.shape == (steps + 1, 6)
    np.testing.assert_array_equal(p.states[0], X0)
    frame = p.to_frame()
    assert len(frame) == steps + 1 and frame["t"].iloc[-1] == pytest.approx(steps * SETUP["task.dt"])


def test_plan_matches_the_low_level_call():
    p = rd.plan(SETUP, "vsvd", 0.7)  # condition names are case-insensitive
    raw = _core.reach_plan(SETUP, "VSVD", X0, 0.7, None, None)
    assert p.condition == "VSVD" and p.cost == raw["J"] and p.iterations == raw["iterations"]
    np.testing.assert_array_equal(p.controls, raw["controls"])
    # Executing the plan on the planning model reproduces its states.
    traj = rd.simulate(SETUP, p.controls)
    np.testing.assert_allclose(traj.states, p.states, atol=1e-12)


def test_variable_impedance_lowers_the_cost():
    costs = {c: rd.plan(SETUP, c, math.pi / 3).cost for c in ("FSFD", "FSVD", "VSFD", "VSVD")}
    # Each condition's feasible set contains the fixed-impedance controls.
    assert costs["VSVD"] <= costs["VSFD"] + 1e-9 and costs["VSVD"] <= costs["FSVD"] + 1e-9
    assert costs["FSVD"] <= costs["FSFD"] + 1e-9 and costs["VSFD"] < costs["FSFD"]


def test_many_solves_are_identical_whatever_the_thread_count():
    rng = np.random.default_rng(3)
    targets = rng.uniform(-1.0, 1.0, 6)
    x0s = np.tile(X0, (6, 1))
    one = _core.reach_plan_many(SETUP, "VSVD", x0s, targets, 1)
    two = _core.reach_plan_many(SETUP, "VSVD", x0s, targets, 2)
    for a, b in zip(one, two, strict=True):
        assert a["J"] == b["J"] and a["iterations"] == b["iterations"]
        np.testing.assert_array_equal(a["controls"], b["controls"])
    # ... and identical to one solve at a time.
    single = rd.plan(SETUP, "VSVD", targets[0])
    assert single.cost == one[0]["J"]
    np.testing.assert_array_equal(single.controls, one[0]["controls"])


def test_pendulum_cases_and_thread_independence():
    setup = rd.PendulumSetup.default()
    cases = ["hybrid", "dynamic", "regenerative", "fixed", "critical"]
    a = _core.pendulum_run([setup] * 5, cases, 1)
    b = _core.pendulum_run([setup] * 5, cases, 2)
    for ra, rb in zip(a, b, strict=True):
        assert ra["J"] == rb["J"]
        np.testing.assert_array_equal(ra["controls"], rb["controls"])
    r = {x["case"]: x for x in a}
    assert list(r) == cases
    assert r["dynamic"]["E_rege"] == 0.0
    for x in a:
        # The critical case fixes every command (k = 100 and its damping throughout).
        assert x["status"] == ("nothing_to_optimise" if x["case"] == "critical" else "converged"), x["message"]
        # A movement that ends at rest cannot regenerate more than alpha of the work.
        assert x["eta"] <= setup["damper.alpha"] + 1e-3
    # The hybrid module's range contains the dynamic module's damping: it can do no worse
    # on the tracking terms, and it is rewarded for regenerating.
    assert r["hybrid"]["J"] <= r["dynamic"]["J"] + 1e-6


def test_non_finite_setup_is_reported():
    with pytest.raises(rd.NonFiniteError):
        rd.plan(SETUP, "VSVD", 0.5, x0=np.full(6, np.nan))
    with pytest.raises(rd.NonFiniteError):
        rd.plan(SETUP, "VSVD", float("nan"))
    with pytest.raises(ValueError, match="unknown condition"):
        rd.plan(SETUP, "XX", 0.5)
    with pytest.raises(ValueError, match="unknown condition"):
        _core.reach_plan(SETUP, "XX", X0, 0.5, None, None)
    # Solver options are set-up fields: a typo is caught when the set-up is made.
    with pytest.raises(rd.ConfigError, match=r"solver\.ilqr\.bogus: unknown field"):
        SETUP.replace({"solver.ilqr.max_iterations": 10, "solver.ilqr.bogus": 1})


def test_targets_outside_the_command_bounds_are_rejected():
    for target in (2.0, -math.pi / 3 - 1e-9):
        with pytest.raises(rd.InvalidParameter, match=r"bounds\.u1"):
            rd.plan(SETUP, "VSVD", target)
    with pytest.raises(rd.InvalidParameter, match=r"bounds\.u1"):
        _core.reach_plan_many(SETUP, "VSVD", X0[None, :], np.array([2.0]), 1)
    # The bounds themselves are inclusive.
    assert rd.plan(SETUP, "VSVD", -math.pi / 3).converged
    assert rd.plan(SETUP, "FSFD", -math.pi / 3).status == "nothing_to_optimise"


def test_warm_start_and_callback():
    cold = rd.plan(SETUP, "VSVD", 0.8)
    warm = rd.plan(SETUP, "VSVD", 0.8, warm_start=cold)
    assert warm.cost <= cold.cost + 1e-12 and warm.iterations <= cold.iterations
    with pytest.raises(rd.InvalidInput, match=r"task\.steps"):
        rd.plan(SETUP, "VSVD", 0.8, warm_start=np.zeros((3, 3)))
    seen = []
    p = rd.plan(SETUP, "VSVD", 0.8, callback=lambda info: seen.append(info["cost"]) or len(seen) < 2)
    assert p.status == "stopped" and len(seen) == 2
    # A callback that only watches changes nothing.
    watched = rd.plan(SETUP, "VSVD", 0.8, callback=lambda info: None)
    assert watched.cost == cold.cost and watched.iterations == cold.iterations


def test_a_callback_that_says_stop_stops_every_start():
    extra = SETUP.replace({"starts.extra": [[0.2, 0.1], [0.9, 0.9]]})
    seen = []
    p = rd.plan(extra, "VSVD", 0.8, callback=lambda info: seen.append(info["iteration"]) or len(seen) < 5)
    assert p.status == "stopped" and seen == [1, 2, 3, 4, 5] and p.iterations == 5


def test_a_policy_warm_start_replans_from_a_pushed_state():
    """`warm_start_mode="policy"` plays the earlier plan's feedback law from `x0`: from a
    push it starts lower than the controls open loop and needs fewer iterations for the
    same optimum; from the plan's own start it is the plan."""
    earlier = rd.plan(SETUP, "VSVD", 0.8)
    pushed = earlier.states[0] + np.array([0.02, 0.3, 0, 0, 0, 0])
    controls = rd.plan(SETUP, "VSVD", 0.8, x0=pushed, warm_start=earlier)
    policy = rd.plan(SETUP, "VSVD", 0.8, x0=pushed, warm_start=earlier, warm_start_mode="policy")
    assert policy.cost_history[0] < controls.cost_history[0]
    assert policy.iterations < controls.iterations
    assert policy.cost == pytest.approx(controls.cost, rel=1e-6)
    again = rd.plan(SETUP, "VSVD", 0.8, warm_start=earlier, warm_start_mode="policy")
    assert again.iterations == 0 and again.cost == earlier.cost
    with pytest.raises(rd.InvalidInput, match="needs an earlier Plan"):
        rd.plan(SETUP, "VSVD", 0.8, warm_start=earlier.controls, warm_start_mode="policy")
    with pytest.raises(rd.InvalidInput, match='"controls" or "policy"'):
        rd.plan(SETUP, "VSVD", 0.8, warm_start=earlier, warm_start_mode="feedback")
    import dataclasses

    cut = dataclasses.replace(earlier, gains=earlier.gains[:, :, :5])
    with pytest.raises(rd.InvalidInput, match=r"warm_start\.gains.*\(n, 3, 6\)"):
        rd.plan(SETUP, "VSVD", 0.8, warm_start=cut, warm_start_mode="policy")
    short = dataclasses.replace(earlier, gains=earlier.gains[1:])
    with pytest.raises(rd.InvalidInput, match="gains"):
        rd.plan(SETUP, "VSVD", 0.8, warm_start=short, warm_start_mode="policy")


def test_iteration_limit_is_a_status_not_an_error():
    setup = SETUP.replace({"solver.ilqr.max_iterations": 1})
    assert setup["solver.ilqr.max_iterations"] == 1
    p = rd.plan(setup, "VSVD", 1.0)
    assert p.status == "iteration_limit"
    assert np.isfinite(p.cost)
    (raw,) = _core.reach_plan_many(setup, "VSVD", X0[None, :], np.array([1.0]), 1)
    assert raw["status"] == "iteration_limit" and raw["J"] == p.cost


@pytest.mark.parametrize(
    ("call", "needle"),
    [
        (lambda: rd.plan(SETUP, "VSVD", "0.5"), "target must be numbers: got text"),
        (lambda: rd.plan(SETUP, "VSVD", 0.5, x0=np.zeros(6, dtype=complex)), "x0 must be numbers: got complex"),
        (lambda: rd.plan(SETUP, "VSVD", True), "target must be numbers: got booleans"),
        (lambda: rd.plan(SETUP, "VSVD", None), "target must be numbers: got None"),
        (lambda: rd.simulate(SETUP, np.full((75, 3), "0.5")), "must be numbers: got text"),
        (lambda: rd.simulate(rd.PendulumSetup.default(), np.zeros((50, 3)), case=3), "case must be a damping case"),
        (lambda: rd.ReachSetup.from_toml(None), r"from_toml\(\) takes a path .*got NoneType"),
        (lambda: rd.ReachSetup.from_toml(3), r"from_toml\(\) takes a path .*got int"),
        (lambda: rd.circuit_test(rd.CircuitSetup.default(), progress=1), "progress must be callable"),
        (lambda: rd.pendulum(rd.PendulumSetup.default(), sweep="yes"), "sweep must be True or False"),
    ],
)
def test_arguments_of_the_wrong_kind_are_regen_errors(call, needle):
    with pytest.raises(rd.RegenError, match=needle):
        call()
