"""The store under crashes and concurrent readers: a run SIGKILLed inside a commit leaves a
journal from which the next writer finishes that commit (a plain rerun then completes the
folder, never asking for --force); readers that take no lock never crash on a file a
writer removes; a folder removed under a run stops its writes; Ctrl-C while the lock is
taken leaves no folder the run made."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

import regendamp as rd
from regendamp import atomic
from regendamp import store as st
from regendamp.experiments import reach
from regendamp.store import LOCK_NAME, Store

TINY = ["reach", "-c", "VSVD", "--trials", "1", "--targets", "2"]

# Installed in a fresh interpreter: SIGKILL right after the N-th os.replace from now on
# (N = 0: never; `count[0]` says how many there were): the moments inside a commit's renames.
KILL_AFTER = """
import os, signal, sys
def kill_after(n):
    real, count = os.replace, [0]
    def replace(a, b, *args, **kwargs):
        real(a, b, *args, **kwargs)
        count[0] += 1
        if count[0] == n:
            os.kill(os.getpid(), signal.SIGKILL)
    os.replace = replace
    return count
"""
# Runs a command that way (it prints the count).
KILLER = (
    KILL_AFTER
    + """
count = kill_after(int(sys.argv[1]))
from regendamp.cli import main
code = main(sys.argv[2:])
print(count[0])
sys.exit(code)
"""
)


def _killed_at(n: int, argv: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", KILLER, str(n), "-q", *argv], capture_output=True, text=True)


def _tables(folder: Path) -> dict[str, pd.DataFrame]:
    out = {}
    for p in sorted(folder.iterdir()):
        if p.suffix in (".csv", ".parquet"):
            df = pd.read_csv(p) if p.suffix == ".csv" else pd.read_parquet(p)
            out[p.name] = df.drop(columns=[c for c in df.columns if c == "solve_time"])
    return out


def test_a_run_killed_at_any_rename_of_its_commits_is_completed_by_a_plain_rerun(tmp_path):
    ref = tmp_path / "ref"
    done = _killed_at(0, [*TINY, "--out", str(ref)])
    assert done.returncode == 0, done.stderr
    renames = int(done.stdout.split()[-1])
    assert renames >= 10  # three commits (targets, reach_VSVD, summary), journal included
    for n in range(1, renames + 1):
        out = tmp_path / f"k{n}"
        killed = _killed_at(n, [*TINY, "--out", str(out)])
        assert killed.returncode == -signal.SIGKILL, (n, killed.stderr)
        # Until a writer comes, `summary` says what is pending and never crashes.
        assert rd.summary(out).markdown()
        rerun = subprocess.run(
            [sys.executable, "-m", "regendamp.cli", "-q", *TINY, "--out", str(out)], text=True, capture_output=True
        )
        assert rerun.returncode == 0, (n, rerun.stderr)
        assert not list(out.glob(".*.commit")) and not list(out.glob(".*.tmp")), n
        s = rd.summary(out)
        assert all(u["whole"] for u in s.units.values()) and not s.unlisted and not s.pending, (n, s.markdown())
        got, want = _tables(out), _tables(ref)
        assert sorted(got) == sorted(want), n
        for name in want:
            pd.testing.assert_frame_equal(got[name], want[name], check_exact=True, obj=f"{n}: {name}")


VERSIONS = (
    KILL_AFTER
    + """
from regendamp.store import Store
folder, n = sys.argv[1], int(sys.argv[2])
store = Store(folder)
with store.writing():
    with store.transaction("u", command="test", key="v1") as tx:
        for name in ("a.txt", "b.txt"):
            tx.path(name).write_text("v1 " + name)
    with store.transaction("d", command="test", key="d1", inputs={"u": "v1"}) as tx:
        tx.path("d.txt").write_text("from v1")
    count = kill_after(n)
    with store.transaction("u", command="test", key="v2") as tx:
        for name in ("a.txt", "c.txt"):
            tx.path(name).write_text("v2 " + name)
print(count[0])
"""
)


def test_a_killed_commit_of_a_new_version_is_finished_with_its_removals(tmp_path):
    """Killed while replacing a unit (the old manifest is gone first), at every rename:
    the next writer installs the new version whole, removes the old version's file that
    the new one does not write, and the unit computed from the old version."""
    full = subprocess.run([sys.executable, "-c", VERSIONS, str(tmp_path / "full"), "0"], capture_output=True, text=True)
    assert full.returncode == 0, full.stderr
    renames = int(full.stdout.split()[-1])
    assert renames == 4  # the journal, a.txt, c.txt, the manifest
    for n in range(1, renames + 1):
        folder = tmp_path / f"k{n}"
        killed = subprocess.run([sys.executable, "-c", VERSIONS, str(folder), str(n)], capture_output=True, text=True)
        assert killed.returncode == -signal.SIGKILL, killed.stderr
        assert (folder / ".u.commit").is_file()
        pending = rd.summary(folder)
        assert pending.pending == ["u"] and not pending.unlisted and not pending.unreadable, pending.markdown()
        store = Store(folder)
        with store.writing():
            pass
        assert store.fresh("u", "v2") is not None, n
        assert {p.name for p in folder.iterdir()} == {LOCK_NAME, "u.json", "a.txt", "c.txt"}, n
        assert (folder / "a.txt").read_text() == "v2 a.txt"


def test_a_journal_that_is_not_ours_is_dropped_and_nothing_else_touched(tmp_path):
    store = Store(tmp_path)
    (tmp_path / "keep.txt").write_text("mine")
    bad = {
        ".u.commit": "not json",
        ".v.commit": json.dumps(
            {"schema": st.JOURNAL_SCHEMA, "unit": "v", "manifest": "../x.tmp", "files": {}, "dropped": [], "stale": []}
        ),
        ".w.commit": json.dumps(
            {
                "schema": st.JOURNAL_SCHEMA,
                "unit": "w",
                "manifest": ".w.json.1.tmp",
                "files": {},
                "dropped": ["keep.txt/../keep.txt"],
                "stale": [],
            }
        ),
        ".x.commit": json.dumps(
            {
                "schema": st.JOURNAL_SCHEMA,
                "unit": "other",
                "manifest": ".x.json.1.tmp",
                "files": {},
                "dropped": ["keep.txt"],
                "stale": [],
            }
        ),
    }
    for name, text in bad.items():
        (tmp_path / name).write_text(text)
    with store.writing():
        pass
    assert {p.name for p in tmp_path.iterdir()} == {LOCK_NAME, "keep.txt"}


def test_journals_of_other_shapes_or_naming_other_units_files_are_dropped(tmp_path):
    """Fields of the wrong type (a string is no list of names), a journal that would drop
    another unit's file or remove a unit not computed from its own, and entries that are
    no regular file (a folder, a FIFO that would block the read): nothing is touched but
    the journal files themselves, and the writer neither fails nor hangs."""
    import threading

    store = Store(tmp_path)
    with store.writing():
        with store.transaction("other", command="test", key="o") as tx:
            tx.path("o.txt").write_text("other's")
    for name in ("t", "x", "keep.txt"):
        (tmp_path / name).write_text("mine")

    def journal(unit, **fields):
        rec = {
            "schema": st.JOURNAL_SCHEMA,
            "unit": unit,
            "manifest": f".{unit}.json.1.tmp",
            "files": {},
            "dropped": [],
            "stale": [],
            **fields,
        }
        (tmp_path / f".{unit}.commit").write_text(json.dumps(rec))

    journal("a", dropped="tx")
    journal("b", stale="tx")
    journal("c", dropped=["o.txt"])
    journal("d", stale=["other"])
    (tmp_path / ".dir.commit").mkdir()
    os.mkfifo(tmp_path / ".fifo.commit")
    before = {p.name for p in tmp_path.iterdir()}
    finished = []

    def write():
        with store.writing():
            pass
        finished.append(True)

    t = threading.Thread(target=write, daemon=True)  # (a daemon: one that hangs must not hold pytest)
    t.start()
    t.join(20)
    assert finished, "a writer hung, or failed, on a journal that is no regular file"
    assert {p.name for p in tmp_path.iterdir()} == before - {".a.commit", ".b.commit", ".c.commit", ".d.commit"}
    assert store.fresh("other", "o") is not None and (tmp_path / "t").read_text() == "mine"


def test_a_folder_removed_as_a_file_is_made_names_the_cause(tmp_path, monkeypatch):
    """Removed between the lock's check and a temporary file: the message says what
    happened (the folder went), not an errno."""
    real = st._temporary
    folder = tmp_path / "out"

    def after_removal(target):
        shutil.rmtree(folder, ignore_errors=True)
        return real(target)

    for where in ("path", "commit"):
        store = Store(folder)
        with store.writing():
            tx = store.transaction("u", command="test", key="k")
            if where == "commit":
                tx.path("a.txt").write_text("x")
            monkeypatch.setattr(st, "_temporary", after_removal)
            with pytest.raises(rd.InvalidInput, match="removed or replaced"):
                tx.path("b.txt") if where == "path" else tx.commit()
            monkeypatch.setattr(st, "_temporary", real)


def test_summary_does_not_call_a_manifest_a_commit_replaces_unreadable(tmp_path, monkeypatch):
    r = rd.reach(rd.ReachSetup.default(), "VSVD", trials=1, targets=2, seed=0, jobs=1)
    r.save(tmp_path)
    real, gone = Store.manifest, []

    def replaced_meanwhile(self, unit):
        if unit == "targets" and not gone:  # listed, then removed by a commit's first step
            gone.append(unit)
            (self.folder / "targets.json").unlink()
        return real(self, unit)

    monkeypatch.setattr(Store, "manifest", replaced_meanwhile)
    assert rd.summary(tmp_path).unreadable == []


def test_a_reader_never_crashes_on_a_file_a_writer_removes(tmp_path, monkeypatch):
    r = rd.reach(rd.ReachSetup.default(), "VSVD", trials=1, targets=2, seed=0, jobs=1)
    r.save(tmp_path)
    real = st.sha256

    def removed_first(path, *args, **kwargs):
        Path(path).unlink(missing_ok=True)  # as a concurrent commit dropping it would
        return real(path, *args, **kwargs)

    monkeypatch.setattr(st, "sha256", removed_first)
    monkeypatch.setattr(atomic, "sha256", removed_first)  # (the manifest's file checks live there)
    assert Store(tmp_path).fresh("reach_VSVD", Store(tmp_path).manifest("reach_VSVD")["key"]) is None
    with pytest.raises(rd.DamagedTable):
        Store(tmp_path).read_table("reach_VSVD", "reach_VSVD_trials.csv")
    s = rd.summary(tmp_path)  # every file is now gone
    assert not any(u["whole"] for u in s.units.values())


def test_summary_names_the_files_no_manifest_lists(tmp_path):
    r = rd.reach(rd.ReachSetup.default(), "VSVD", trials=1, targets=2, seed=0, jobs=1)
    r.save(tmp_path)
    (tmp_path / "reach_VSVD.json").unlink()
    (tmp_path / "notes.txt").write_text("mine")
    s = rd.summary(tmp_path)
    assert s.unlisted == sorted(["notes.txt", *reach.files("VSVD").values()])
    assert "Files no manifest lists" in s.markdown()


def test_a_folder_removed_or_replaced_under_a_run_stops_its_writes(tmp_path):
    for how in ("removed", "replaced"):
        folder = tmp_path / how
        store = Store(folder)
        with store.writing():
            cache = store.cache("t")
            shutil.rmtree(folder)
            if how == "removed":  # a cache entry is not written into a folder made again
                with pytest.raises(rd.InvalidInput, match="cannot write the cache entry"):
                    cache.save("k", pd.DataFrame({"a": [1.0]}))
                assert not folder.exists()
            if how == "replaced":
                folder.mkdir()
                (folder / LOCK_NAME).write_text("")  # another run's lock file now
            with pytest.raises(rd.InvalidInput, match="removed or replaced while this run wrote"):
                store.transaction("u", command="test", key="k")
            with pytest.raises(rd.InvalidInput, match="removed or replaced"):
                store.cache("t")
        assert not (folder / "u.json").exists()
    # And a commit begun before the folder went writes nothing into the recreated one.
    folder = tmp_path / "late"
    store = Store(folder)
    with store.writing():
        tx = store.transaction("u", command="test", key="k")
        tx.path("a.txt").write_text("x")
        shutil.rmtree(folder)
        folder.mkdir()
        with pytest.raises(rd.InvalidInput, match="removed or replaced"):
            tx.commit()
    assert {p.name for p in folder.iterdir()} <= {LOCK_NAME}


def test_ctrl_c_while_the_lock_is_taken_leaves_no_folder_the_run_made(tmp_path, monkeypatch):
    """A SIGINT that lands while the folder is made and its lock taken (here: as killed
    runs' leftovers are looked for) is delivered once the lock is held, where the run
    removes the folders it made."""
    real = Store.complete_commits

    def interrupted(self):
        os.kill(os.getpid(), signal.SIGINT)
        return real(self)

    monkeypatch.setattr(Store, "complete_commits", interrupted)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            with Store(tmp_path / "p" / "q" / "out").writing():
                pytest.fail("the interrupt comes before the body")
    finally:
        signal.signal(signal.SIGINT, previous)
    assert not (tmp_path / "p").exists()
