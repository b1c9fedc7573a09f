"""Figures and files that follow the data (issue #29, item 6): a study draws the
conditions it has; a finished study whose figure or findings are missing (or asked for in
another format) is redrawn from its tables, never recomputed; and the cache entries of a
finished study go, even when a kill came between its commit and their removal."""

from __future__ import annotations

import pytest

from regendamp.executors import Local
from regendamp.store import CACHE_DIR, Store
from regendamp.studies import energy as en
from regendamp.studies import engine
from regendamp.studies import robustness as rb
from regendamp.studies import sweep as sw

ENERGY = {
    "conditions": ["FSFD"],  # no VSVD: the figure drew VSVD's bars only, and failed
    "trials": 1,
    "targets": 2,
    "variants": ["paper", "both"],
    "modes": ["open"],
    "perturbations": {"nominal": {}},
    "tradeoff": {"variant": "paper", "field": "weights.w_pos", "values": [0.0, 1.0]},
}
ROBUST = {"conditions": ["FSVD"], "modes": ["open"], "trials": 1, "targets": 2, "perturbations": {"nominal": {}}}
SWEEP = {
    "experiment": "reach",
    "conditions": ["FSFD"],
    "trials": 1,
    "targets": 2,
    "fields": [{"path": "weights.w3", "values": [50.0, 500.0]}],
}
STUDIES = {
    "energy": (en, ENERGY, "energy.md", "energy.png"),
    "robustness": (rb, ROBUST, "robustness.md", "robustness.png"),
    "sweep": (sw, SWEEP, "sweep.md", "sweep_metrics.png"),
}


def _run(name, folder, formats=("png",)):
    module, data, _, _ = STUDIES[name]
    store = Store(folder)
    with store.writing():
        return module.run(module.load(data), store, Local(jobs=1), formats=formats)


def _no_task_may_run(monkeypatch):
    def refuse(task, jobs=0):
        raise AssertionError(f"task {task.where} recomputed")

    monkeypatch.setattr(engine, "run_task", refuse)


def _entries(folder):
    cache = folder / CACHE_DIR
    return sorted(p.name for p in cache.rglob("*.parquet")) if cache.exists() else []


@pytest.mark.parametrize("name", list(STUDIES))
def test_a_study_without_vsvd_draws_what_it_has(tmp_path, name):
    _run(name, tmp_path)
    _, _, md, png = STUDIES[name]
    assert (tmp_path / md).is_file() and (tmp_path / png).stat().st_size > 0
    assert Store(tmp_path).fresh(name, Store(tmp_path).manifest(name)["key"]) is not None


@pytest.mark.parametrize("name", list(STUDIES))
@pytest.mark.parametrize("lost", ["md", "figure", "svg asked later"])
def test_a_missing_figure_or_text_is_redrawn_from_the_table_not_recomputed(tmp_path, monkeypatch, name, lost):
    _run(name, tmp_path, formats=("png", "pdf"))
    _, _, md, png = STUDIES[name]
    before = Store(tmp_path).manifest(name)
    table = f"{name}.parquet"
    if lost == "md":
        (tmp_path / md).unlink()
    elif lost == "figure":
        (tmp_path / png).unlink()
    _no_task_may_run(monkeypatch)
    _run(name, tmp_path, formats=("png", "svg") if lost == "svg asked later" else ("png",))
    after = Store(tmp_path).manifest(name)
    assert (tmp_path / md).is_file() and (tmp_path / png).is_file()
    assert (tmp_path / png.replace(".png", ".pdf")).is_file()  # a format it had is kept
    if lost == "svg asked later":
        assert (tmp_path / png.replace(".png", ".svg")).is_file()
    assert after["key"] == before["key"] and Store(tmp_path).fresh(name, after["key"]) is not None
    assert after["files"][table]["sha256"] == before["files"][table]["sha256"]  # the same numbers
    assert after["details"].get("resumed_tasks") == before["details"].get("resumed_tasks")


# In a fresh interpreter: SIGKILL right after the unit's manifest is renamed into place
# (the commit's last rename; its removals, cache entries included, not yet done).
KILL_AT_MANIFEST = """
import os, signal, sys
real = os.replace
def replace(a, b, *args, **kwargs):
    real(a, b, *args, **kwargs)
    if os.path.basename(b) == sys.argv[1] + ".json":
        os.kill(os.getpid(), signal.SIGKILL)
os.replace = replace
from regendamp.executors import Local
from regendamp.store import Store
from regendamp.studies import energy, robustness, sweep
module = {"energy": energy, "robustness": robustness, "sweep": sweep}[sys.argv[1]]
store = Store(sys.argv[2])
with store.writing():
    module.run(module.load(eval(sys.argv[3])), store, Local(jobs=1))
"""


@pytest.mark.parametrize("name", list(STUDIES))
def test_cache_entries_left_by_a_kill_after_the_commit_are_removed(tmp_path, monkeypatch, name):
    """A SIGKILL between a study's last rename and the removal of its cache entries left
    them for good: a rerun found the study finished and returned. The commit's journal
    names them now, and the next writer finishes the commit."""
    import subprocess
    import sys

    _, data, _, _ = STUDIES[name]
    r = subprocess.run([sys.executable, "-c", KILL_AT_MANIFEST, name, str(tmp_path), repr(data)], capture_output=True)
    assert r.returncode == -9, r.stderr.decode()[-2000:]
    assert _entries(tmp_path) and (tmp_path / f".{name}.commit").exists()
    _no_task_may_run(monkeypatch)
    _run(name, tmp_path)
    assert _entries(tmp_path) == [] and not (tmp_path / CACHE_DIR).exists()
    assert not (tmp_path / f".{name}.commit").exists()
    assert Store(tmp_path).fresh(name, Store(tmp_path).manifest(name)["key"]) is not None


@pytest.mark.parametrize("name", list(STUDIES))
def test_a_finished_study_leaves_no_cache_entry(tmp_path, name):
    _run(name, tmp_path)
    assert _entries(tmp_path) == [] and not (tmp_path / CACHE_DIR).exists()


def test_a_reach_run_killed_after_a_conditions_commit_leaves_no_cache_entry(tmp_path):
    """The same for `reach`: the trials an interrupted run kept were removed after the
    condition's commit, and a kill between the two left them for good."""
    import subprocess
    import sys

    import regendamp as rd
    from regendamp.cli import main
    from regendamp.errors import Cancelled
    from regendamp.experiments import reach

    argv = ["-q", "reach", "-c", "VSVD", "--trials", "4", "--targets", "2", "--seed", "0", "--jobs", "1"]
    setup = reach.with_targets(rd.ReachSetup.default(), trials=4, per_trial=2, seed=0)

    def stop(stage, done, total):
        if done >= 2:  # once a trial is done: it is kept in the cache
            raise KeyboardInterrupt

    store = Store(tmp_path)
    with store.writing(), pytest.raises(Cancelled):
        reach.ensure(store, setup, ["VSVD"], reach.draw_targets(setup), jobs=1, progress=stop)
    assert _entries(tmp_path)
    script = KILL_AT_MANIFEST.split("from regendamp.executors")[0] + (
        "from regendamp.cli import main\nmain([*sys.argv[3:], '--out', sys.argv[2]])\n"
    )
    r = subprocess.run([sys.executable, "-c", script, "reach_VSVD", str(tmp_path), *argv], capture_output=True)
    assert r.returncode == -9, r.stderr.decode()[-2000:]
    assert _entries(tmp_path)  # the resumed run's commit was cut short before their removal
    assert main([*argv, "--out", str(tmp_path)]) == 0
    assert _entries(tmp_path) == [] and not (tmp_path / CACHE_DIR).exists()
