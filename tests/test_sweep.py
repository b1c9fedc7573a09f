"""Design sweeps: the sweep file, equality with point-by-point runs, the cache, failures,
and a real Dask cluster (including a worker killed mid-run)."""

import os
import signal
import time

import numpy as np
import pandas as pd
import pytest

import regendamp as rd
from regendamp.analysis import table1
from regendamp.experiments import REGISTRY
from regendamp.store import CACHE_DIR
from regendamp.studies import engine, files
from regendamp.studies import sweep as sw

TINY = {
    "experiment": "reach",
    "conditions": ["VSFD", "VSVD"],
    "trials": 1,
    "targets": 2,
    "seed": 3,
    "fields": [
        {"path": "damper.circuit.n_d", "values": [30.0, 50.0]},
        {"path": "damper.circuit.r_l", "values": [15.0, 40.0]},
    ],
}
TIMING = ["wall_time"]


def tiny(**changes):
    return {**TINY, **changes}


def same(a: pd.DataFrame, b: pd.DataFrame, check_dtype: bool = True) -> None:
    pd.testing.assert_frame_equal(a.drop(columns=TIMING), b.drop(columns=TIMING), check_dtype=check_dtype)


def points(spec):
    return [p.labels for p in sw.load(spec).points]


# ------------------------------------------------------------------ the sweep file


def test_spec_from_toml_with_grids_and_overrides(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(
        'experiment = "reach"\nconditions = ["VSVD"]\ntrials = 2\ntargets = 3\n'
        '[[fields]]\npath = "damper.circuit.n_d"\nlinspace = [20.0, 80.0, 4]\n'
        '[[fields]]\npath = "weights.w3"\nlogspace = [5.0, 500.0, 3]\n'
    )
    pts = points(f)
    assert len(pts) == 12 and pts[0] == {"damper.circuit.n_d": 20.0, "weights.w3": 5.0}
    assert [p["weights.w3"] for p in pts[:3]] == pytest.approx([5.0, 50.0, 500.0])
    s2 = sw.load(f, trials=1, targets=2, seed=7, conditions=["vsfd", "VSVD"])
    assert s2.conditions == ("VSFD", "VSVD")
    assert (s2.base["targets.trials"], s2.base["targets.per_trial"], s2.base["targets.seed"]) == (1, 2, 7)


@pytest.mark.parametrize("kind", ["random", "latin_hypercube"])
def test_sampled_designs_stay_in_range_and_repeat(kind):
    d = tiny(
        design={"kind": kind, "n": 8, "seed": 1},
        fields=[{"path": "plant.inertia", "range": [0.003, 0.005]}, {"path": "task.steps", "range": [60, 90]}],
    )
    pts = points(d)
    assert pts == points(d) and len(pts) == 8
    x = np.array([p["plant.inertia"] for p in pts])
    assert ((x >= 0.003) & (x <= 0.005)).all()
    assert all(isinstance(p["task.steps"], int) for p in pts)  # an integer field gets integers
    if kind == "latin_hypercube":  # one point in each eighth of the range
        assert sorted(np.floor((x - 0.003) / 0.002 * 8).astype(int)) == list(range(8))


@pytest.mark.parametrize(
    "data, match",
    [
        (tiny(colour="red"), "colour: unknown key"),
        (tiny(fields=[{"path": "plant.inertia", "values": [1.0], "step": 2}]), r"fields\[0\]\.step: unknown key"),
        (tiny(design={"kind": "random", "n": 3, "sed": 1}), r"design\.sed: unknown key"),
        (tiny(experiment="walk"), "experiment"),
        (tiny(fields=[{"path": "plant.inertia", "values": [1.0], "linspace": [0, 1, 2]}]), "exactly one"),
        (tiny(fields=[{"path": "plant.inertia", "logspace": [0.0, 1.0, 3]}]), "logspace"),
        (tiny(design={"kind": "random", "n": 3}), "range"),
        (tiny(conditions=["XYZ"]), "unknown condition"),
        (tiny(fields=[{"path": "targets.s_min", "values": [0.1, 0.2]}]), "targets"),
        (tiny(trials=0), "trials"),
    ],
)
def test_bad_sweep_files_are_rejected(data, match):
    with pytest.raises(rd.ConfigError, match=match):
        sw.load(data)


def test_every_point_is_validated_before_anything_runs(out):
    bad = tiny(fields=[{"path": "plant.inertia", "values": [0.0036, 0.004, -1.0]}])
    with pytest.raises(rd.ConfigError, match=r"sweep point 2 \(plant.inertia = -1\).*plant.inertia"):
        rd.sweep(bad, out=out)
    assert not out.exists()  # nothing ran, nothing was made
    with pytest.raises(rd.ConfigError, match=r"point 0 .*plant.no_such_field"):
        rd.sweep(tiny(fields=[{"path": "plant.no_such_field", "values": [1.0]}]))


def test_packaged_studies_parse_and_validate():
    assert files.packaged_sweeps() == [
        "damper_design",
        "damper_design_check",
        "damper_design_energy",
        "damper_rotor",
        "switch_over",
        "terminal_rest",
        "weights",
    ]
    sizes = {n: len(sw.load(n).points) for n in files.packaged_sweeps()}
    assert sizes == {
        "damper_design": 100,
        "damper_design_check": 9,
        "damper_design_energy": 9,
        "damper_rotor": 63,
        "switch_over": 10,
        "terminal_rest": 3,
        "weights": 9,
    }
    energy = sw.load("damper_design_energy")
    assert energy.spec.variant == "positive_work" and all(p.setup["weights.w_pos"] == 200.0 for p in energy.points)
    pts = points("damper_design")
    assert {"damper.circuit.n_d": 40.0, "damper.circuit.r_l": 25.3} in pts  # the paper's design


# ------------------------------------------------------------------ running


def test_tiny_sweep_equals_reach_point_by_point(out):
    table = rd.sweep(tiny(), out=out, jobs=1)
    assert len(table) == 8 and table["error"].isna().all()
    assert list(table.columns[:4]) == ["point", "damper.circuit.n_d", "damper.circuit.r_l", "condition"]
    base = rd.ReachSetup.default()
    for (n_d, r_l), g in table.groupby(["damper.circuit.n_d", "damper.circuit.r_l"], sort=False):
        setup = base.replace({"damper.circuit.n_d": n_d, "damper.circuit.r_l": r_l})
        res = rd.reach(setup, ["VSFD", "VSVD"], trials=1, targets=2, seed=3)
        t1 = table1({c: res[c].trials for c in ("VSFD", "VSVD")}, {c: res[c].movements for c in ("VSFD", "VSVD")})
        for _, row in g.iterrows():
            want = t1.loc[row["condition"]]
            for col in (
                "settling_time_mean",
                "E_in_mean",
                "E_in_pos_mean",
                "E_rege_mean",
                "E_net_mean",
                "settled_share",
            ):
                assert row[col] == want[col], (n_d, r_l, row["condition"], col)
            assert row["status_converged"] == (res[row["condition"]].movements["status"] == "converged").sum()
    # the files: the table, its manifest (units from the column dictionary), the figures
    assert sorted(p.name for p in out.glob("sweep*")) == sorted(
        [
            "sweep.json",
            "sweep.md",
            "sweep.parquet",
            "sweep_comparisons.csv",
            "sweep_holdout.parquet",
            "sweep_trials.parquet",
            *(f"sweep_heatmap_{m}.png" for m in REGISTRY["reach"].figure_metrics),
            "sweep_pareto.png",
        ]
    )
    same(pd.read_parquet(out / "sweep.parquet"), table, check_dtype=False)
    meta = pd.read_json(out / "sweep.json", typ="series")
    assert meta["units"]["sweep.parquet"]["E_net_mean"] == "J" and len(meta["details"]["points"]) == 4
    assert "energies are per trial" in (out / "sweep.md").read_text()
    # the in-memory run (no cache) gives the same table
    same(rd.sweep(tiny(), jobs=2), table)


def test_interrupted_sweep_resumes_and_a_finished_one_is_a_no_op(out):
    want = rd.sweep(tiny())
    seen = []

    def stop_after_two(stage, done, total):
        seen.append(done)
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(rd.Cancelled, match="2 of 8 tasks"):
        rd.sweep(tiny(), out=out, progress=stop_after_two)
    assert len(list((out / CACHE_DIR).rglob("*-row.parquet"))) == 2 and not (out / "sweep.parquet").exists()
    calls = []
    monkey = engine.run_task

    def counting(task, jobs=0):
        calls.append((task.point, task.condition))
        return monkey(task, jobs)

    engine.run_task = counting
    try:
        table = rd.sweep(tiny(), out=out)
        # Only the unfinished tasks of the sweep ran, then the held-out re-evaluation (its own
        # points, numbered from 0: the reference design first).
        held = pd.read_json(out / "sweep.json", typ="series")["details"]["holdout"]["points"]
        assert len(calls) == 6 + 2 * len(held) and (0, "VSFD") not in calls[:6]
        same(table, want)
        stamp = (out / "sweep.parquet").stat().st_mtime_ns
        calls.clear()
        again = rd.sweep(tiny(), out=out)
        assert calls == [] and (out / "sweep.parquet").stat().st_mtime_ns == stamp  # a no-op
        same(again, want)
    finally:
        engine.run_task = monkey


def test_a_failing_point_is_recorded_and_the_others_finish(out):
    # A servo bandwidth of 1e6/s passes validation but makes the dynamics blow up.
    d = tiny(fields=[{"path": "plant.beta", "values": [25.0, 1.0e6, 30.0]}], conditions=["VSVD"])
    table = rd.sweep(d, out=out)
    assert table["error"].notna().tolist() == [False, True, False]
    assert "NonFiniteError" in table.loc[1, "error"] and np.isnan(table.loc[1, "E_net_mean"])
    assert table.loc[[0, 2], "E_net_mean"].notna().all()
    assert pd.read_json(out / "sweep.json", typ="series")["details"]["errors"] == 1
    assert "point 1 (plant.beta = 1e+06)" in table.loc[1, "error"]


def test_other_experiments_sweep_too():
    p = rd.sweep(
        {
            "experiment": "pendulum",
            "conditions": ["hybrid", "fixed"],
            "fields": [{"path": "weights.w4", "values": [0.0, 0.01]}],
        }
    )
    assert p["condition"].tolist() == ["hybrid", "fixed"] * 2 and p["error"].isna().all()
    want = rd.pendulum(rd.PendulumSetup.default().replace({"weights.w4": 0.01}), cases=("hybrid",)).table
    assert p.loc[2, "E_rege"] == want.loc[0, "E_rege"]
    c = rd.sweep(
        {
            "experiment": "circuit-test",
            "seed": 1,
            "fields": [{"path": "sweep.reps", "values": [2]}, {"path": "rig.pwm_hz", "values": [490.0]}],
        }
    )
    assert c["condition"].tolist() == ["rig"] and c["d_hat_rel_err"].between(0, 1).all()


def test_cli_sweep(tmp_path):
    from typer.testing import CliRunner

    from regendamp.cli import app

    f = tmp_path / "s.toml"
    f.write_text(
        'experiment = "reach"\nconditions = ["VSVD", "FSFD"]\ntrials = 3\ntargets = 5\n'
        '[[fields]]\npath = "weights.w3"\nvalues = [50.0, 500.0]\n'
    )
    out = tmp_path / "o"
    r = CliRunner().invoke(
        app, ["sweep", str(f), "--trials", "1", "--targets", "2", "--conditions", "VSVD", "--out", str(out)]
    )
    assert r.exit_code == 0, r.output
    t = pd.read_parquet(out / "sweep.parquet")
    assert t["condition"].tolist() == ["VSVD", "VSVD"] and (t["movements"] == 2).all()
    assert (out / "sweep_metrics.png").exists()
    # An empty list names no condition (it used to run the file's, here all of them).
    for empty in ("", " , "):
        r = CliRunner().invoke(app, ["sweep", str(f), "--conditions", empty, "--out", str(tmp_path / "e")])
        assert r.exit_code == 2 and "names no condition" in r.output, r.output
        assert not (tmp_path / "e").exists()


# ------------------------------------------------------------------ Dask


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("dask.distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_dask_cluster_gives_the_local_table(client, tmp_path):
    local = rd.sweep(tiny(), jobs=1)
    remote = rd.sweep(tiny(), executor="dask", client=client, out=tmp_path / "d", chunk=1)
    same(remote, local)
    meta = pd.read_json(tmp_path / "d" / "sweep.json", typ="series")
    assert meta["run"]["executor"] == "dask" and meta["run"]["workers"] == 2


def test_a_killed_worker_costs_only_its_chunk(client, tmp_path):
    d = tiny(targets=6, fields=[{"path": "weights.w3", "values": [50.0 * (k + 1) for k in range(8)]}])
    local = rd.sweep(d, jobs=1)
    pids = client.run(os.getpid)
    killed = []

    def kill_a_busy_worker(stage, done, total):
        if killed or done < 1:
            return
        busy = [a for a, keys in client.processing().items() if keys and a in pids]
        if busy:
            os.kill(pids[busy[0]], signal.SIGKILL)
            killed.append(busy[0])

    remote = rd.sweep(d, executor="dask", client=client, out=tmp_path / "k", chunk=1, progress=kill_a_busy_worker)
    assert killed, "no worker was busy to kill"
    same(remote, local)
    # the nanny restarts the killed worker; wait so that later tests see two workers
    deadline = time.monotonic() + 30
    while len(client.scheduler_info()["workers"]) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)


def test_a_swept_boolean_is_labelled_as_the_file_writes_it():
    """Labels of points (messages, sweep.md) write booleans as TOML does, not Python's True."""
    from regendamp.schema import compact
    from regendamp.studies.engine import describe

    assert describe({"execution.delay": True, "weights.w3": 500.0, "damper.scheme": "hybrid"}) == (
        "execution.delay = true, weights.w3 = 500, damper.scheme = hybrid"
    )
    assert compact(False) == "false" and compact(3) == "3"
