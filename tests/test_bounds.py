"""Bounds on every size a study file or a set-up can ask for (issue #29, item 5): one
limit for every study's points (`files.MAX_POINTS`, as sweeps had), checked before any
point is built, with the study's estimated run time in the message; and the set-up's own
bounds on what one movement may cost (MPC re-planning, extra starts)."""

from __future__ import annotations

import time

import pytest

import regendamp as rd
from regendamp.errors import ConfigError
from regendamp.studies import energy as en
from regendamp.studies import files
from regendamp.studies import robustness as rb
from regendamp.studies import sweep as sw

TINY = {"conditions": ["VSVD"], "trials": 1, "targets": 2}


def _perturbations(n: int) -> dict[str, dict[str, float]]:
    return {f"p{i}": {"execution.plant_scale.inertia": 1.0 + 1e-6 * i} for i in range(n)}


def _refused(load, data, needle: str) -> str:
    t0 = time.perf_counter()
    with pytest.raises(ConfigError) as info:
        load(data)
    msg = str(info.value)
    assert needle in msg and f"at most {files.MAX_POINTS:,}" in msg and "of single-core work" in msg, msg
    assert len(msg.splitlines()) == 1
    # Refused before its points are built (building 21,000 set-ups takes far longer).
    assert time.perf_counter() - t0 < 30
    return msg


def test_a_robustness_study_of_too_many_points_is_refused_with_its_run_time():
    data = {**TINY, "modes": ["open", "gains", "mpc"], "perturbations": _perturbations(7_000)}
    msg = _refused(rb.load, data, "7,000 perturbations × 3 modes = 21,000 points")
    assert "study fewer perturbations" in msg
    data["perturbations"] = _perturbations(6_000)
    assert len(rb.load({**data, "modes": ["open"]}).points) == 6_000


def test_an_energy_study_of_too_many_points_is_refused_with_its_run_time():
    data = {
        **TINY,
        "modes": ["open"],
        "variants": ["paper"],
        "perturbations": _perturbations(12_000),
        "tradeoff": {"variant": "paper", "field": "weights.w_pos", "values": [float(v) for v in range(10_000)]},
    }
    _refused(en.load, data, "1 variants × 12,000 perturbations × 1 modes + 10,000 trade-off values = 22,000 points")


@pytest.mark.parametrize(
    "design, needle",
    [
        (None, "the grid's 200 values of weights.w1 × 200 values of weights.w2 = 40,000 points"),
        ({"kind": "random", "n": 30_000}, "design.n = 30,000 points"),
    ],
)
def test_a_sweep_of_too_many_points_is_refused_with_its_run_time(design, needle):
    fields = [{"path": f"weights.w{i}", "linspace": [1, 2, 200]} for i in (1, 2)]
    if design is not None:
        fields = [{"path": f"weights.w{i}", "range": [1, 2]} for i in (1, 2)]
    data = {"experiment": "reach", **TINY, "fields": fields, **({"design": design} if design else {})}
    _refused(sw.load, data, needle)


def test_the_run_time_estimate_counts_mpc_starts_and_smoothing():
    """They multiply a movement's cost; Dask chunk sizes and the size messages use it."""
    from regendamp.experiments.reach import movement_seconds

    s = rd.ReachSetup.default()
    base = movement_seconds(s)
    assert movement_seconds(s.replace({"starts.extra": [[0.2, 0.1], [0.9, 0.9]]})) == pytest.approx(3 * base)
    assert movement_seconds(s.replace({"solver.smoothing": [0.1, 0.01, 0.0]})) == pytest.approx(3 * base)
    assert movement_seconds(s.replace({"execution.mode": "mpc"})) > 3 * base
    assert movement_seconds(s.replace({"task.steps": 150})) == pytest.approx(2 * base)


def test_an_mpc_that_makes_one_movement_take_minutes_is_refused():
    s = rd.ReachSetup.default()
    with pytest.raises(ConfigError, match=r"^execution\.mpc: .*at most 100000000"):
        s.replace({"execution.mode": "mpc", "execution.mpc.horizon_steps": 100_000})
    with pytest.raises(ConfigError, match=r"^execution\.mpc: "):
        s.replace({"execution.mode": "mpc", "execution.mpc.max_iterations": 100_000})
    s.replace({"execution.mode": "mpc", "execution.mpc.horizon_steps": 150})  # a window past the end: fine
    # A perturbation may not change the controller (studies/arms.py): it is refused as such.
    data = {**TINY, "modes": ["mpc"], "perturbations": {"long": {"execution.mpc.horizon_steps": 100_000}}}
    with pytest.raises(ConfigError, match=r"perturbation 'long' sets execution\.mpc\.horizon_steps: a perturbation"):
        rb.load(data)


def test_extra_starts_are_bounded():
    with pytest.raises(ConfigError, match="at most 16"):
        rd.ReachSetup.default().replace({"starts.extra": [[0.1 + 0.01 * i, 0.5] for i in range(17)]})
