"""iLQR through the Python API: bounds, descent, determinism across threads, statuses."""

import math

import numpy as np
import pytest

from regendamp import _core
from regendamp.pendulum import PendulumConfig
from regendamp.reach import ReachConfig, plan_movements

CFG = ReachConfig()
X0 = np.array(CFG.task.x0)


@pytest.mark.parametrize("condition", ["FSFD", "FSVD", "VSFD", "VSVD"])
def test_reach_plan_respects_bounds_and_descends(condition):
    (p,) = plan_movements(CFG, condition, X0[None, :], [math.pi / 3])
    u = p["controls"]
    b = CFG.bounds
    lo, hi = np.array([b.u1[0], b.u2[0], b.u3[0]]), np.array([b.u1[1], b.u2[1], b.u3[1]])
    assert np.all(u >= lo) and np.all(u <= hi)
    if condition in ("FSFD", "FSVD"):
        assert np.all(u[:, 0] == math.pi / 3) and np.all(u[:, 1] == CFG.fixed.u2)
    if condition in ("FSFD", "VSFD"):
        assert np.all(u[:, 2] == CFG.fixed.u3)
    h = np.array(p["cost_history"])
    assert np.all(np.diff(h) <= 1e-12 * np.abs(h[:-1]))
    assert p["status"] == "converged", p["message"]
    assert p["gains"].shape == (CFG.task.steps, 3, 6)


def test_variable_impedance_lowers_the_cost():
    costs = {c: plan_movements(CFG, c, X0[None, :], [math.pi / 3])[0]["J"] for c in ("FSFD", "FSVD", "VSFD", "VSVD")}
    # Each condition's feasible set contains the fixed-impedance controls.
    assert costs["VSVD"] <= costs["VSFD"] + 1e-9 and costs["VSVD"] <= costs["FSVD"] + 1e-9
    assert costs["FSVD"] <= costs["FSFD"] + 1e-9 and costs["VSFD"] < costs["FSFD"]


def test_many_solves_are_identical_whatever_the_thread_count():
    rng = np.random.default_rng(3)
    targets = rng.uniform(-1.0, 1.0, 6)
    x0s = np.tile(X0, (6, 1))
    one = plan_movements(CFG, "VSVD", x0s, targets, threads=1)
    two = plan_movements(CFG, "VSVD", x0s, targets, threads=2)
    for a, b in zip(one, two, strict=True):
        assert a["J"] == b["J"] and a["iterations"] == b["iterations"]
        np.testing.assert_array_equal(a["controls"], b["controls"])


def test_pendulum_cases_and_thread_independence():
    cfg = PendulumConfig()
    study = cfg.study()
    cases = ["hybrid", "dynamic", "regenerative", "fixed", "critical"]
    a = _core.pendulum_run([study] * 5, cases, 1)
    b = _core.pendulum_run([study] * 5, cases, 2)
    for ra, rb in zip(a, b, strict=True):
        assert ra["J"] == rb["J"]
        np.testing.assert_array_equal(ra["controls"], rb["controls"])
    r = {x["case"]: x for x in a}
    assert r["dynamic"]["E_rege"] == 0.0
    for x in a:
        assert x["status"] == "converged"
        # A movement that ends at rest cannot regenerate more than alpha of the work.
        assert x["eta"] <= cfg.damper.alpha + 1e-3
    # The hybrid module's range contains the dynamic module's damping: it can do no worse
    # on the tracking terms, and it is rewarded for regenerating.
    assert r["hybrid"]["J"] <= r["dynamic"]["J"] + 1e-6


def test_non_finite_setup_is_reported():
    with pytest.raises(ValueError):
        plan_movements(CFG, "VSVD", np.full((1, 6), np.nan), [0.5])
    with pytest.raises(ValueError, match="unknown condition"):
        plan_movements(CFG, "XX", X0[None, :], [0.5])
    bad = CFG.setup()
    bad["solver"] = {"max_iterations": 10, "bogus": 1}
    with pytest.raises(ValueError, match="unknown solver option"):
        _core.reach_plan(bad, "VSVD", X0[None, :], np.array([0.5]))


def test_iteration_limit_is_a_status_not_an_error():
    setup = CFG.setup()
    setup["solver"] = {"max_iterations": 1}
    (p,) = _core.reach_plan(setup, "VSVD", X0[None, :], np.array([1.0]))
    assert p["status"] == "iteration_limit"
    assert np.isfinite(p["J"])
