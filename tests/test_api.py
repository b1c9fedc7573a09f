"""The public API end to end: the docs' example runs, in-memory runs equal the CLI's files,
callbacks and warm starts behave as documented, errors are the project's own."""

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import regendamp as rd
from regendamp import _core, schema
from regendamp.cli import app
from regendamp.experiments import reach as reaching


def _condition_files(out, cond):
    """A condition's result files (and its manifest), by kind."""
    return {**{k: out / v for k, v in reaching.files(cond).items()}, "meta": out / f"reach_{cond}.json"}


ROOT = Path(__file__).resolve().parents[1]


def test_the_api_document_runs(tmp_path, monkeypatch):
    """Every Python block of docs/api.md, in order, in one namespace."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "my_reach.toml").write_text("[plant]\nkappa = 380.0\n")
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "api.md").read_text(), re.S)
    assert len(blocks) >= 6
    ns: dict = {}
    for code in blocks:
        exec(compile(code, "docs/api.md", "exec"), ns)
    assert ns["mine"]["plant.kappa"] == 380.0
    assert ns["heavy"].differences() == [("plant.inertia", 0.0045, 0.0036)]
    assert ns["plan"].status == "converged"
    assert len(ns["rows"]) == 4
    assert (tmp_path / "gear_ratio.png").stat().st_size > 10_000
    assert sorted(p.name for p in ns["paths"]) == sorted(
        ["targets.csv", "summary.md"] + [f.name for f in _condition_files(tmp_path, "VSVD").values()]
    )


def test_issue_example():
    s = rd.ReachSetup.default().replace({"plant.inertia": 0.0045})
    plan = rd.plan(s, "VSVD", target=math.pi / 3)
    assert plan.status == "converged" and plan.iterations > 0
    assert plan.cost == plan.cost_history[-1] and plan.cost < plan.cost_history[0]
    assert plan.states.shape == (76, 6) and plan.controls.shape == (75, 3) and plan.gains.shape == (75, 3, 6)
    f = plan.to_frame()
    assert list(f.columns) == ["t", "q", "qdot", "theta1", "theta2", "theta1dot", "theta2dot", "u1", "u2", "u3"]
    assert f["q"].iloc[-1] == pytest.approx(math.pi / 3, abs=0.01)
    traj = rd.simulate(s, plan.controls)
    # The plan's states are the simulation's: the same model, integrator and controls.
    np.testing.assert_array_equal(traj.states, plan.states)
    tf = traj.to_frame()
    for c in ("qddot", "d", "P_rege", "P_in1", "E_rege", "E_in_pos"):
        assert c in tf.columns
    assert tf["E_rege"].iloc[0] == 0.0 and (np.diff(tf["E_rege"]) >= 0).all()
    res = rd.reach(s, "VSVD", trials=2, targets=5, seed=0)
    assert list(res.movements.columns) == reaching.MOVEMENTS.names
    assert list(res.trials.columns) == reaching.TRIALS.names
    assert list(res.trajectories.columns) == reaching.TRAJECTORIES.names
    assert len(res.movements) == 10 and len(res.trajectories) == 10 * 75
    both = rd.reach(s, "all", trials=1, targets=2)
    assert list(both.movements.columns) == ["condition", *reaching.MOVEMENTS.names]
    assert list(both.movements["condition"].unique()) == list(rd.CONDITIONS)
    pd.testing.assert_frame_equal(
        both["vsfd"].movements.drop(columns="solve_time"),
        both.movements[both.movements.condition == "VSFD"]
        .drop(columns=["condition", "solve_time"])
        .reset_index(drop=True),
    )
    pend = rd.pendulum(rd.PendulumSetup.default())
    assert list(pend.table["case"]) == list(_core.PENDULUM_CASES)
    assert "peak_overshoot" in pend.table.columns and "overshoot" not in pend.table.columns
    rig = rd.circuit_test(rd.CircuitSetup.default(), reps=3)
    assert len(rig.table) == 11 and rig.raw["d_hat"].shape == (11, 3)


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.suffix in (".csv", ".parquet")}


def _without_timing(name: str, data: bytes) -> pd.DataFrame | bytes:
    if name.endswith("_movements.csv"):
        from io import BytesIO

        return pd.read_csv(BytesIO(data)).drop(columns=[c for c in schema.TIMING_COLUMNS if c != "wall_time"])
    return data


def test_save_writes_what_the_command_writes(tmp_path):
    api, cli = tmp_path / "api", tmp_path / "cli"
    s = rd.ReachSetup.default()
    rd.reach(s, "all", trials=2, targets=3, seed=4).save(api)
    r = CliRunner().invoke(
        app, ["reach", "-c", "all", "--trials", "2", "--targets", "3", "--seed", "4", "--out", str(cli)]
    )
    assert r.exit_code == 0, r.output
    a, b = _files(api), _files(cli)
    assert a.keys() == b.keys() and len(a) == 1 + 3 * 4
    for name in a:
        x, y = _without_timing(name, a[name]), _without_timing(name, b[name])
        if isinstance(x, pd.DataFrame):
            pd.testing.assert_frame_equal(x, y)
        else:
            assert x == y, name
    assert sorted(p.name for p in api.iterdir()) == sorted(p.name for p in cli.iterdir())


def test_callback_sees_every_iteration_and_can_stop():
    s = rd.ReachSetup.default()
    seen = []
    full = rd.plan(s, "VSVD", target=0.7, callback=lambda info: seen.append(dict(info)))
    assert [i["iteration"] for i in seen] == list(range(1, full.iterations + 1))
    assert {"iteration", "cost", "regularization", "step", "expected_reduction"} <= seen[0].keys()
    accepted = [i["cost"] for i in seen if i["step"] > 0]
    assert accepted == full.cost_history[1:]
    # Without a callback the plan is the same.
    assert rd.plan(s, "VSVD", target=0.7).cost == full.cost
    stopped = rd.plan(s, "VSVD", target=0.7, callback=lambda info: info["iteration"] < 3)
    assert stopped.status == "stopped" and stopped.iterations == 3
    assert stopped.cost > full.cost

    def boom(info):
        raise KeyError("from the callback")

    with pytest.raises(KeyError, match="from the callback"):
        rd.plan(s, "VSVD", target=0.7, callback=boom)


def test_warm_start_from_a_plan_or_controls():
    s = rd.ReachSetup.default()
    cold = rd.plan(s, "VSVD", target=-0.9)
    warm = rd.plan(s, "VSVD", target=-0.9, warm_start=cold)
    assert warm.iterations <= 1 and warm.cost <= cold.cost * (1 + 1e-12)
    near = rd.plan(s, "VSVD", target=-0.85, warm_start=cold.controls)
    assert near.status == "converged"
    with pytest.raises(rd.InvalidInput, match="warm start"):
        rd.plan(s, "VSVD", target=0.5, warm_start=np.zeros((10, 3)))
    with pytest.raises(rd.InvalidInput):
        rd.plan(s, "VSVD", target=0.5, warm_start=np.zeros((75, 2)))


@pytest.mark.parametrize(
    ("call", "error"),
    [
        (lambda: rd.plan(rd.ReachSetup.default(), "VSVX", target=0.5), rd.InvalidInput),
        (lambda: rd.plan(rd.ReachSetup.default(), "VSVD", target=5.0), rd.InvalidParameter),
        (lambda: rd.plan(rd.ReachSetup.default(), "VSVD", target=float("nan")), rd.NonFiniteError),
        (lambda: rd.plan(rd.ReachSetup.default(), "VSVD", target=0.5, x0=np.zeros(5)), rd.InvalidInput),
        (lambda: rd.simulate(rd.ReachSetup.default(), np.zeros((0, 3))), rd.InvalidInput),
        (lambda: rd.simulate(rd.ReachSetup.default(), np.full((3, 3), np.inf)), rd.NonFiniteError),
        (lambda: rd.damping(rd.ReachSetup.default(), [np.inf]), rd.InvalidInput),
        (lambda: rd.damping(rd.ReachSetup.default(), [0.5], case="hybrid"), rd.InvalidInput),
        (lambda: rd.damping(rd.PendulumSetup.default(), [0.5], case="magic"), rd.InvalidInput),
        (lambda: rd.reach(rd.ReachSetup.default(), "VSVD", trials=10**9), rd.ConfigError),
        (
            lambda: _core.reach_plan_many(rd.ReachSetup.default(), "VSVD", np.zeros((1, 6)), np.zeros(1), 10**6),
            rd.InvalidInput,
        ),
        (lambda: rd.ReachSetup.default().replace({"task.substeps": 2**63}), rd.ConfigError),
        (lambda: rd.ReachSetup.default().replace({"targets.seed": -1}), rd.ConfigError),
    ],
)
def test_bad_calls_raise_the_projects_errors(call, error):
    with pytest.raises(error) as info:
        call()
    assert isinstance(info.value, rd.RegenError)


def test_errors_are_one_hierarchy():
    assert issubclass(rd.ConfigError, rd.RegenError) and issubclass(rd.ConfigError, ValueError)
    assert issubclass(rd.NonFiniteError, ArithmeticError) and issubclass(rd.Cancelled, rd.RegenError)
    assert rd.errors.InvalidInput is _core.InvalidInput
    assert rd.ConfigError.__module__ == "regendamp.errors"
