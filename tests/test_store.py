"""The result store's guarantees: every writing command holds the lock; a unit's files
and manifest commit together and replace the previous version's; stale units go in the
same commit; cache entries are verified before use and never hold a failure of how a run
was executed."""

import fcntl
import json
import os

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import regendamp as rd
from regendamp import store as st
from regendamp.cache import Cache
from regendamp.cli import app
from regendamp.experiments import reach
from regendamp.store import CACHE_DIR, LOCK_NAME, Store
from regendamp.studies import engine

runner = CliRunner()
TINY_SWEEP = {
    "experiment": "reach",
    "conditions": ["VSVD"],
    "trials": 1,
    "targets": 2,
    "fields": [{"path": "weights.w3", "values": [50.0, 500.0]}],
}


def _write(tmp_path, data):
    f = tmp_path / "s.toml"
    lines = [f"{k} = {json.dumps(v)}" for k, v in data.items() if k != "fields"]
    for fld in data["fields"]:
        lines.append("[[fields]]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in fld.items()]
    f.write_text("\n".join(lines) + "\n")
    return f


COMMANDS = {
    "circuit-test": ["circuit-test", "--reps", "1"],
    "pendulum": ["pendulum"],
    "reach": ["reach", "-c", "FSFD", "--trials", "1", "--targets", "1"],
    "report": ["report", "--trials", "1", "--targets", "1"],
    "robustness": ["robustness", "--trials", "1", "--targets", "1"],
    "sweep": None,  # a sweep file, made in the test
}


@pytest.mark.parametrize("command", list(COMMANDS))
def test_every_writing_command_takes_the_lock(tmp_path, command):
    out = tmp_path / "o"
    out.mkdir()
    argv = COMMANDS[command] or ["sweep", str(_write(tmp_path, TINY_SWEEP))]
    fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        r = runner.invoke(app, [*argv, "--out", str(out)])
    finally:
        os.close(fd)
    assert r.exit_code == 1 and "another regendamp run" in r.output, r.output
    assert {p.name for p in out.iterdir()} == {LOCK_NAME}


def test_a_transaction_replaces_the_previous_version_and_its_dependents(tmp_path):
    s = Store(tmp_path)
    with s.writing():
        with s.transaction("a", command="t", key="k1") as tx:
            tx.text("one", "a1.txt")
            tx.text("two", "a2.txt")
        with s.transaction("b", command="t", key="kb", inputs={"a": "k1"}) as tx:
            tx.text("b", "b.txt")
        assert s.fresh("a", "k1") and s.fresh("b", "kb")
        assert s.dependents("a", "k1") == [] and s.dependents("a", "k2") == ["b"]
        with s.transaction("a", command="t", key="k2") as tx:
            tx.text("three", "a1.txt")
    names = {p.name for p in tmp_path.iterdir()} - {LOCK_NAME}
    assert names == {"a.json", "a1.txt"}  # a2.txt was the old version's; b depended on it
    assert s.fresh("a", "k2") and not s.fresh("a", "k1")
    (tmp_path / "a1.txt").write_text("changed")
    assert not s.fresh("a", "k2")  # the checksum no longer matches
    with pytest.raises(rd.InvalidInput, match="lock"):
        s.transaction("c", command="t", key="x")  # writing needs the lock


def test_an_aborted_transaction_leaves_nothing(tmp_path):
    s = Store(tmp_path)
    with s.writing():
        with pytest.raises(ZeroDivisionError), s.transaction("a", command="t", key="k") as tx:
            tx.text("x", "a.txt")
            1 / 0  # noqa: B018
    assert {p.name for p in tmp_path.iterdir()} <= {LOCK_NAME}


@pytest.mark.parametrize("where", ["sha256", "versions"])
def test_a_ctrl_c_while_a_commit_prepares_leaves_nothing(tmp_path, monkeypatch, where):
    """Before the renames (hashing the files, writing the manifest) a Ctrl-C is not held
    back; it must leave neither the new files nor their temporary copies."""

    def interrupt(*_):
        raise KeyboardInterrupt

    s = Store(tmp_path)
    with s.writing():
        with s.transaction("a", command="t", key="k1") as tx:
            tx.text("one", "a1.txt")
        monkeypatch.setattr(st, where, interrupt)
        with pytest.raises(KeyboardInterrupt), s.transaction("a", command="t", key="k2") as tx:
            tx.text("two", "a1.txt")
            tx.text("three", "a2.txt")
    monkeypatch.undo()
    assert {p.name for p in tmp_path.iterdir()} == {LOCK_NAME, "a.json", "a1.txt"}
    assert s.fresh("a", "k1") and (tmp_path / "a1.txt").read_text() == "one"


def test_leftovers_anywhere_are_cleaned_when_the_lock_is_taken(tmp_path):
    junk = [tmp_path / ".x.csv.1.tmp", tmp_path / CACHE_DIR / "study" / ".e.parquet.2.tmp"]
    for p in junk:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text("half")
    with Store(tmp_path).writing():
        pass
    assert not any(p.exists() for p in junk)


@pytest.mark.parametrize(
    "damage",
    ["zero rows", "a column less", "another key", "content changed", "not parquet"],
)
def test_a_cache_entry_that_is_not_what_it_says_is_recomputed(tmp_path, damage, caplog):
    cache = Cache(tmp_path / "t")  # the cache alone, no folder lock
    df = pd.DataFrame({"a": [1.0, 2.0], "error": [None, None]})
    cache.save("k", df)
    p = cache.folder / "k.parquet"
    if damage == "zero rows":
        cache.save("k", df.iloc[0:0])
        meta_rows = 2  # pretend the entry claimed its old size
        t = pd.read_parquet(p)
        assert len(t) == 0
        assert cache.load("k", rows=meta_rows) is None
        return
    if damage == "a column less":
        cache.save("other", df[["a"]])
        os.replace(cache.folder / "other.parquet", p)
    elif damage == "another key":
        cache.save("other", df)
        os.replace(cache.folder / "other.parquet", p)
    elif damage == "content changed":
        import pyarrow.parquet as pq

        t = pq.read_table(p)
        pd_t = t.to_pandas()
        pd_t.loc[0, "a"] = 99.0
        import pyarrow as pa

        pq.write_table(pa.Table.from_pandas(pd_t, preserve_index=False).replace_schema_metadata(t.schema.metadata), p)
    else:
        p.write_bytes(b"PAR1 nothing")
    assert cache.load("k") is None
    assert not p.exists() and "recomputing" in caplog.text


def test_a_reach_trial_entry_cut_to_zero_rows_is_rerun(tmp_path, monkeypatch):
    from regendamp import worker

    monkeypatch.setattr(worker, "POLL_SECONDS", 0.001)
    setup = rd.ReachSetup.default().replace({"targets.trials": 3, "targets.per_trial": 2})
    targets = reach.draw_targets(setup)
    cache = Cache(tmp_path / "reach")

    def stop(stage, done, total):
        if done >= 4:
            raise KeyboardInterrupt

    with pytest.raises(rd.Cancelled):
        reach.run_condition(setup, "VSVD", targets, 1, stop, cache)
    entries = sorted(cache.folder.glob("*-movements.parquet"))
    assert entries
    cut = pd.read_parquet(entries[0]).iloc[0:0]
    cache.save(entries[0].stem, cut, "reach_C_movements.csv")  # a whole entry, but empty
    r = reach.run_condition(setup, "VSVD", targets, 1, None, cache)
    assert len(r.movements) == 6 and r.trials["trial"].tolist() == [0, 1, 2]
    assert r.resumed_trials == len(entries) - 1


def test_failures_of_how_a_study_ran_are_not_cached(tmp_path):
    out = tmp_path / "o"
    with pytest.raises(rd.InvalidInput, match="jobs"):
        rd.sweep(TINY_SWEEP, out=out, jobs=100_000)
    assert not out.exists()
    r = runner.invoke(app, ["sweep", str(_write(tmp_path, TINY_SWEEP)), "--jobs", "100000", "--out", str(out)])
    assert r.exit_code == 2 and not out.exists()
    for bad in ({"workers": -2}, {"workers": 10_000}, {"scheduler": "not an address"}):
        with pytest.raises(rd.InvalidInput):
            rd.sweep(TINY_SWEEP, executor="dask", out=out, **bad)
    assert not out.exists()


def test_an_unreachable_scheduler_fails_fast_and_leaves_nothing(tmp_path):
    import time

    out = tmp_path / "results" / "study" / "o"  # nor the parents made for it
    t0 = time.monotonic()
    with pytest.raises(rd.InvalidInput, match="cannot reach the Dask scheduler"):
        rd.sweep(TINY_SWEEP, executor="dask", scheduler="tcp://127.0.0.1:9", out=out)
    assert time.monotonic() - t0 < 20 and not (tmp_path / "results").exists()
    # A parent that was there stays, with what it holds.
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "keep.txt").write_text("x")
    with pytest.raises(rd.InvalidInput, match="cannot reach the Dask scheduler"):
        rd.sweep(TINY_SWEEP, executor="dask", scheduler="tcp://127.0.0.1:9", out=out)
    assert {p.name for p in (tmp_path / "results").iterdir()} == {"keep.txt"}


def test_a_sweep_whose_points_all_fail_writes_its_errors_and_exits_3(tmp_path):
    data = {**TINY_SWEEP, "fields": [{"path": "plant.beta", "values": [1.0e6, 2.0e6]}]}
    out = tmp_path / "o"
    r = runner.invoke(app, ["sweep", str(_write(tmp_path, data)), "--out", str(out)])
    assert r.exit_code == 3 and "2 of 2 rows are no result" in r.output
    t = pd.read_parquet(out / "sweep.parquet")
    assert t["error"].str.contains("NonFiniteError").all() and t["E_net_mean"].isna().all()
    assert "Rows that are no result: 2 of 2" in (out / "sweep.md").read_text()
    meta = json.loads((out / "sweep.json").read_text())
    # no figure of nothing; the (empty) per-trial, comparison and held-out tables are written
    assert set(meta["files"]) == {
        "sweep.parquet",
        "sweep.md",
        "sweep_trials.parquet",
        "sweep_comparisons.csv",
        "sweep_holdout.parquet",
    }


def test_a_one_dimensional_sweep_replaces_a_two_dimensional_one(tmp_path):
    out = tmp_path / "o"
    two = {**TINY_SWEEP, "fields": [*TINY_SWEEP["fields"], {"path": "weights.w2", "values": [1.0, 2.0]}]}
    rd.sweep(two, out=out)
    assert list(out.glob("sweep_heatmap_*.png"))
    rd.sweep(TINY_SWEEP, out=out)
    assert not list(out.glob("sweep_heatmap_*.png")) and (out / "sweep_metrics.png").exists()
    assert set(json.loads((out / "sweep.json").read_text())["files"]) == {
        "sweep.parquet",
        "sweep.md",
        "sweep_metrics.png",
        "sweep_pareto.png",
        "sweep_trials.parquet",
        "sweep_comparisons.csv",
        "sweep_holdout.parquet",
    }


def test_a_point_failure_is_cached_but_an_execution_failure_is_not(tmp_path, monkeypatch):
    out = tmp_path / "o"
    real = engine.run_task
    calls = []

    def broken(task, jobs=0):
        calls.append(task.point)
        if task.point == 1:
            raise MemoryError("the machine ran out")  # not the point's fault
        return real(task, jobs)

    monkeypatch.setattr(engine, "run_task", broken)
    with pytest.raises(MemoryError):
        rd.sweep(TINY_SWEEP, out=out)
    rows = list((out / CACHE_DIR / "study").glob("*-row.parquet"))
    assert len(rows) == 1  # point 0 only; point 1's failure was not recorded as its result
    monkeypatch.setattr(engine, "run_task", real)
    t = rd.sweep(TINY_SWEEP, out=out)
    assert t["error"].isna().all()


def test_a_manifest_of_another_layout_is_no_unit(tmp_path):
    (tmp_path / "reach_VSVD.json").write_text(json.dumps({"parameters": {"settings_key": "x"}}))
    s = Store(tmp_path)
    assert s.manifest("reach_VSVD") is None and s.manifests() == {}


def test_sha256_of_a_file(tmp_path):
    p = tmp_path / "x"
    p.write_bytes(b"abc")
    assert st.sha256(p) == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"


def test_rd_simulate_refuses_a_duty_cycle_outside_0_1():
    s = rd.ReachSetup.default()
    u = np.zeros((3, 3))
    u[1, 2] = 100.0
    with pytest.raises(rd.InvalidInput, match=r"controls\[1, 2\] = u3 = 100: must lie in \[0, 1\]"):
        rd.simulate(s, u)


@pytest.mark.parametrize(
    ("folder", "needle"),
    [(3, "got int"), (None, "got NoneType"), (b"d", "got bytes"), ("", "needs a name"), ("  ", "needs a name")],
)
def test_a_results_folder_is_a_named_path(tmp_path, monkeypatch, folder, needle):
    monkeypatch.chdir(tmp_path)
    res = rd.pendulum(rd.PendulumSetup.default(), cases="fixed")  # one name is one case
    assert list(res.table["case"]) == ["fixed"]
    with pytest.raises(rd.InvalidInput, match=needle):
        res.save(folder)
    assert list(tmp_path.iterdir()) == []  # nothing written into the current folder
