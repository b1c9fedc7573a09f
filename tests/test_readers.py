"""Readers that cannot be made to hang or fill memory (issue #29, item 4): whatever a
results folder holds under a name the store reads — a FIFO, a link to an endless device,
a huge sparse file — every writer and reader goes on, and a manifest is only ever a
regular file of bounded size.

Each case runs in a child process with a time limit and an address-space limit, so that
the code before the fix (which blocked on the FIFO and read /dev/zero until memory ran
out) fails the test instead of hanging it or the machine."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from regendamp import atomic
from regendamp.cache import Cache
from regendamp.store import CACHE_DIR, Store

#: Seconds a child may take (its imports included; the machine is shared and slow).
LIMIT = 90
#: Address space a child may use: far more than it needs, far less than /dev/zero gives.
MEMORY = 3 << 30
#: A sparse file's apparent size: more than MEMORY, nothing on disk.
HUGE = 8 << 30

WRITER = textwrap.dedent(
    """
    import resource, sys
    resource.setrlimit(resource.RLIMIT_AS, ({memory}, {memory}))
    import regendamp as rd
    from regendamp.store import Store

    folder = sys.argv[1]
    s = Store(folder)
    with s.writing():  # takes the lock: finishes journals, reads every manifest
        try:
            with s.transaction("a", command="t", key="k") as tx:
                tx.text("x", "a.txt")
            assert s.fresh("a", "k"), "the unit just written is not fresh"
            assert set(s.manifests()) == {{"a"}}, s.manifests()
        except rd.InvalidInput as exc:  # something not a file where its manifest belongs
            print("REFUSED", exc)
        s.cache("study").load("entry")
    print(rd.summary(folder).markdown())
    print("DONE")
    """
).format(memory=MEMORY)


def _hostile(folder: Path, kind: str, name: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / name
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "dev-zero":
        p.symlink_to("/dev/zero")
    elif kind == "huge":
        with open(p, "wb") as f:
            f.truncate(HUGE)
    else:  # pragma: no cover
        raise AssertionError(kind)


def _run_child(script: str, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    try:
        return subprocess.run(
            [sys.executable, "-c", script, *args], capture_output=True, text=True, timeout=LIMIT, env=env
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"the writer hung: still running after {LIMIT} s")


@pytest.mark.parametrize("kind", ["fifo", "dev-zero", "huge"])
@pytest.mark.parametrize("name", ["other.json", "a.json", ".a.commit"])
def test_a_special_or_huge_file_in_a_results_folder_cannot_hang_or_fill_a_writer(tmp_path, kind, name):
    folder = tmp_path / "out"
    _hostile(folder, kind, name)
    r = _run_child(WRITER, str(folder))
    assert r.returncode == 0 and "DONE" in r.stdout, r.stderr[-3000:]
    # Only a FIFO or a link where the unit's own manifest belongs stops its commit, with
    # the store's refusal of anything in the way (a huge file there is replaced).
    refused = name == "a.json" and kind != "huge"
    assert ("REFUSED" in r.stdout) == refused, r.stdout
    if refused:
        assert "something other than a file is in the way" in r.stdout
    if name == "other.json":  # not a manifest: summary names it, the writer left it alone
        assert "`other.json`" in r.stdout
        assert os.path.lexists(folder / name)


@pytest.mark.parametrize("kind", ["fifo", "dev-zero", "huge"])
def test_a_special_or_huge_file_in_a_results_folder_cannot_hang_a_command(tmp_path, kind):
    """A whole command (a reach run, then `summary`) into a folder holding one."""
    folder = tmp_path / "out"
    _hostile(folder, kind, "reach_FSFD.json")  # another unit's manifest name
    script = textwrap.dedent(
        f"""
        import resource, sys
        resource.setrlimit(resource.RLIMIT_AS, ({MEMORY}, {MEMORY}))
        from regendamp.cli import main
        argv = ["-q", "reach", "-c", "VSVD", "--trials", "1", "--targets", "1", "--jobs", "1", "--out", sys.argv[1]]
        print("reach", main(argv))
        print("summary", main(["summary", sys.argv[1]]))
        """
    )
    r = _run_child(script, str(folder))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "reach 0" in r.stdout and "summary 0" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
    assert Store(folder).manifest("reach_VSVD") is not None
    assert "`reach_FSFD.json`" in r.stdout  # named by summary, left where it was
    assert os.path.lexists(folder / "reach_FSFD.json")


def test_a_file_not_what_its_manifest_records_is_not_hashed(tmp_path, monkeypatch):
    """A listed file replaced by a huge one is no match by its size alone: a reader never
    hashes gigabytes to find that out."""
    s = Store(tmp_path)
    with s.writing(), s.transaction("a", command="t", key="k") as tx:
        tx.text("x", "a.txt")
    (tmp_path / "a.txt").unlink()
    with open(tmp_path / "a.txt", "wb") as f:
        f.truncate(256 << 20)
    hashed = []
    real = atomic.hashlib.sha256

    class Counting:
        def __init__(self):
            self.h = real()

        def update(self, block):
            hashed.append(len(block))
            self.h.update(block)

        def hexdigest(self):
            return self.h.hexdigest()

    monkeypatch.setattr(atomic.hashlib, "sha256", Counting)
    assert s.fresh("a", "k") is None
    assert sum(hashed) == 0


@pytest.mark.parametrize("kind", ["fifo", "dev-zero", "huge"])
def test_the_regular_file_reader_refuses_what_is_not_one(tmp_path, kind):
    _hostile(tmp_path, kind, "x.json")
    with pytest.raises(OSError):
        atomic.read_regular(tmp_path / "x.json")
    with pytest.raises(OSError):
        atomic.sha256(tmp_path / "x.json", size=1)


@pytest.mark.parametrize("kind", ["fifo", "dev-zero"])
def test_a_cache_entry_that_is_a_special_file_is_recomputed(tmp_path, kind):
    s = Store(tmp_path)
    with s.writing():
        _hostile(tmp_path / CACHE_DIR / "study", kind, "entry.parquet")
        assert s.cache("study").load("entry") is None
        import pandas as pd

        Cache(tmp_path / CACHE_DIR / "study").save("entry", pd.DataFrame({"a": [1.0]}))
        assert s.cache("study").load("entry") is not None


@pytest.mark.parametrize("name", ["x.json", "a.json", ".a.commit"])
def test_a_manifest_or_journal_nested_too_deeply_is_no_unit_not_a_recursion_error(tmp_path, name):
    (tmp_path / name).write_text("[" * 100_000 + "]" * 100_000)
    s = Store(tmp_path)
    with s.writing(), s.transaction("a", command="t", key="k") as tx:
        tx.text("x", "a.txt")
    assert s.fresh("a", "k") is not None
    import regendamp as rd

    assert rd.summary(tmp_path).units["a"]["whole"]


READ_USER_FILE = textwrap.dedent(
    f"""
    import resource, sys
    resource.setrlimit(resource.RLIMIT_AS, ({MEMORY}, {MEMORY}))
    from regendamp.cli import main
    sys.exit(main(sys.argv[1:]))
    """
)


@pytest.mark.parametrize("kind", ["dev-zero", "huge"])
@pytest.mark.parametrize("what", ["--config", "--targets-file", "sweep"])
def test_a_file_a_user_names_is_read_to_a_bound_not_until_memory_runs_out(tmp_path, kind, what):
    """A set-up file, a targets file or a study file that is /dev/zero or huge: refused
    after a bounded read, one line naming the file (before, /dev/zero filled memory)."""
    _hostile(tmp_path, kind, "f.toml")
    f = str(tmp_path / "f.toml")
    argv = ["sweep", f] if what == "sweep" else ["reach", "-c", "VSVD", what, f]
    r = _run_child(READ_USER_FILE, *argv, "--out", str(tmp_path / "o"))
    assert r.returncode == 1, r.stderr[-2000:]
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    bounded = "more than" in lines[-1] and "bytes" in lines[-1]
    assert len(lines) == 1 and (bounded or "is not a file" in lines[0]), r.stderr[-2000:]
    assert "memory" not in r.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "field, value",
    [("inputs", ["targets"]), ("inputs", {"targets": 5}), ("details", [1]), ("units", [1]), ("units", {"a.txt": [1]})],
)
def test_a_manifest_of_another_shape_is_no_unit_not_a_foreign_exception(tmp_path, field, value):
    """A list where a manifest has a table made the next commit raise TypeError and
    summary AttributeError."""
    import json

    import regendamp as rd

    s = Store(tmp_path)
    with s.writing():
        with s.transaction("targets", command="t", key="k0") as tx:
            tx.text("x", "t.txt")
        with s.transaction("a", command="t", key="k1", inputs={"targets": "k0"}) as tx:
            tx.text("x", "a.txt")
    meta = json.loads((tmp_path / "a.json").read_text())
    meta[field] = value
    (tmp_path / "a.json").write_text(json.dumps(meta))
    assert s.manifest("a") is None
    assert "`a.json`" in rd.summary(tmp_path).markdown()  # named unreadable
    with s.writing(), s.transaction("targets", command="t", key="k2") as tx:
        tx.text("y", "t.txt")
    assert s.fresh("targets", "k2") is not None


@pytest.mark.parametrize("link", [".cache", ".cache/study"])
def test_a_cache_folder_that_is_a_link_is_refused_and_its_target_left_alone(tmp_path, link):
    """A `.cache` linked to a folder elsewhere: every writer removed the `.*.tmp` files
    anywhere under it (as a killed run's leftovers) and wrote its cache entries there."""
    victim, out = tmp_path / "victim", tmp_path / "out"
    (victim / "deep").mkdir(parents=True)
    for name in (".precious.tmp", "deep/.other.tmp", "x.parquet"):
        (victim / name).write_text("keep")
    (out / link).parent.mkdir(parents=True, exist_ok=True)
    (out / link).symlink_to(victim)
    s = Store(out)
    with s.writing():  # cleaning leftovers does not go through the link
        import regendamp as rd

        with pytest.raises(rd.InvalidInput, match=r"\.cache.* is a link or not a folder"):
            s.cache("study")
        s.prune_cache()
    assert sorted(str(p.relative_to(victim)) for p in victim.rglob("*") if p.is_file()) == [
        ".precious.tmp",
        "deep/.other.tmp",
        "x.parquet",
    ]
    assert (out / link).is_symlink()
