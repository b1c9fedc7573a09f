"""The smaller cases of the hostile trial of issue #29 (item 7): each was mishandled when
it was written — a traceback, a silent acceptance, or a result that is not one."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math
import shutil
from pathlib import Path

import pytest

import regendamp as rd
from regendamp.cli import main
from regendamp.errors import ConfigError, InvalidInput
from regendamp.executors import Local
from regendamp.store import Store
from regendamp.studies import energy as en
from regendamp.studies import engine
from regendamp.studies import robustness as rb
from regendamp.studies import sweep as sw

TINY = ["--trials", "1", "--targets", "2", "--jobs", "1"]
W3 = [{"path": "weights.w3", "values": [50.0, 500.0]}]


def cli(argv: list[str]) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, err.getvalue()


def one_line(err: str) -> bool:
    return len([ln for ln in err.splitlines() if ln.strip()]) == 1


# ------------------------------------------------------------------ --out ''


@pytest.mark.parametrize("out", ["", " "])
def test_an_empty_out_is_refused_on_the_command_line_as_by_the_api(tmp_path, monkeypatch, out):
    monkeypatch.chdir(tmp_path)
    code, err = cli(["pendulum", "--out", out])
    assert code == 2 and "a results folder needs a name" in err, err
    assert list(tmp_path.iterdir()) == []  # nothing written into the current folder
    code, err = cli(["summary", out])
    assert code == 2 and "a results folder needs a name" in err, err


# ------------------------------------------------------------------ deep nesting


def _deep(kind: str, depth: int) -> str:
    value = "[" * depth + "]" * depth
    return {
        "sweep": f'experiment = "reach"\n[[fields]]\npath = "weights.w3"\nvalues = {value}\n',
        "robustness": f"[perturbations.a]\n'execution.plant_scale.inertia' = {value}\n",
        "energy": f'variants = ["paper"]\n[perturbations]\na = {"{b = " * depth + "1" + "}" * depth}\n',
        "report": f"[reach]\nx = {value}\n",
    }[kind]


@pytest.mark.parametrize("kind", ["sweep", "robustness", "energy", "report"])
@pytest.mark.parametrize("depth", [100, 5000])  # one tomllib reads, one it cannot
def test_a_deeply_nested_value_in_a_study_or_report_file_is_one_line(tmp_path, kind, depth):
    f = tmp_path / "s.toml"
    f.write_text(_deep(kind, depth))
    argv = ["report", "--config", str(f)] if kind == "report" else [kind, str(f)]
    code, err = cli([*argv, "--out", str(tmp_path / "o")])
    assert code == 1 and one_line(err) and "nest" in err, err
    assert "Traceback" not in err and "RecursionError" not in err
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------ Dask chunks


def test_chunks_are_sized_by_the_costliest_point_mpc_included():
    """A chunk's results come back only when all of it is done: sized by the open loop, a
    chunk of MPC tasks ran for minutes and a Ctrl-C dropped all of it."""
    from regendamp.experiments.reach import movement_seconds

    r = rb.load(
        {"conditions": ["VSVD"], "modes": ["open", "mpc"], "trials": 1, "targets": 2, "perturbations": {"n": {}}}
    )
    seen = []

    class Recording(Local):
        def run(self, tasks, fn, done, seconds):
            seen.append(seconds)
            return super().run(tasks, fn, done, seconds)

    rb.run(r, None, Recording(jobs=1))
    mpc = next(p.setup for p in r.points if p.labels["mode"] == "mpc")
    assert seen == [pytest.approx(2 * movement_seconds(mpc))]
    assert seen[0] > 3 * 2 * movement_seconds(r.base)


# ------------------------------------------------------------------ summary


def test_summary_does_not_certify_reach_results_whose_targets_were_copied_from_another_run(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for folder, seed in ((a, "0"), (b, "1")):
        assert cli(["-q", "reach", "-c", "VSVD", *TINY, "--seed", seed, "--out", str(folder)])[0] == 0
    assert rd.summary(a).units["reach_VSVD"]["whole"]
    for name in ("targets.csv", "targets.json"):
        shutil.copy(b / name, a / name)
    s = rd.summary(a)
    assert s.units["targets"]["whole"]  # the copy is whole: its own files match
    assert not s.units["reach_VSVD"]["whole"]
    assert "another version of targets" in s.units["reach_VSVD"]["problem"]
    assert "**no**" in s.markdown()


# ------------------------------------------------------------------ one name, not a list


@pytest.mark.parametrize(
    "load, data, where",
    [
        (sw.load, {"experiment": ["reach"], "fields": W3}, "experiment"),
        (sw.load, {"experiment": "reach", "base": ["packaged"], "fields": W3}, "base"),
        (sw.load, {"experiment": "reach", "fields": [{"path": ["weights.w3"], "values": [1.0]}]}, r"fields\[0\]\.path"),
        (
            en.load,
            {
                "variants": ["paper"],
                "perturbations": {"n": {}},
                "tradeoff": {"variant": ["paper"], "field": "weights.w_pos", "values": [1.0]},
            },
            r"tradeoff\.variant",
        ),
    ],
)
def test_a_list_where_one_name_belongs_is_named_as_a_list(load, data, where):
    with pytest.raises(ConfigError, match=where + r": takes one name, not an array of them \(write '"):
        load(data)


# ------------------------------------------------------------------ duplicates


@pytest.mark.parametrize(
    "load, data, needle",
    [
        (
            en.load,
            {"variants": ["both", "variants/both"], "perturbations": {"n": {}}, "trials": 1, "targets": 1},
            "variants 'both' and 'variants/both' are the same cost variant",
        ),
        (
            sw.load,
            {"experiment": "reach", "fields": [{"path": "weights.w3", "values": [50.0, 500, 50]}]},
            r"fields[0] (weights.w3): the value 50 is given twice",
        ),
        (
            sw.load,
            {"experiment": "reach", "fields": [{"path": "task.steps", "values": [75, 75.0]}]},
            "fields[0] (task.steps): the value 75 is given twice",
        ),
        (
            sw.load,
            {"experiment": "reach", "fields": [{"path": "weights.w3", "linspace": [5, 5, 3]}]},
            "lo = hi gives 3 equal values",
        ),
        (
            en.load,
            {
                "variants": ["paper"],
                "perturbations": {"n": {}},
                "tradeoff": {"variant": "paper", "field": "weights.w_pos", "values": [0.5, 1, 1.0]},
            },
            "tradeoff: the value 1 is given twice",
        ),
        (
            rb.load,
            {
                "perturbations": {
                    "heavy": {"execution.plant_scale.inertia": 1.5},
                    "h": {"execution.plant_scale.inertia": 1.5},
                }
            },
            "perturbations 'heavy' and 'h' are the same plant",
        ),
    ],
)
def test_duplicates_are_refused_not_run_twice(load, data, needle):
    with pytest.raises(ConfigError) as info:
        load(data)
    assert needle in str(info.value)


def test_an_extra_start_given_twice_is_refused():
    with pytest.raises(ConfigError, match=r"starts\.extra\[1\]: \[0.5, 0.2\] is starts\.extra\[0\] again"):
        rd.ReachSetup.default().replace({"starts.extra": [[0.5, 0.2], [0.5, 0.2]]})


# ------------------------------------------------------------------ the arrival band


@pytest.mark.parametrize("band", [1e300, 0.6])
def test_an_arrival_band_wider_than_the_smallest_step_is_refused(band):
    """With band_abs = 1e300 every movement "arrived", a link that never moved included."""
    with pytest.raises(ConfigError, match=r"metrics\.band_abs = .*below targets\.s_min"):
        rd.ReachSetup.default().replace({"metrics.band_abs": band})


# ------------------------------------------------------------------ a Plan rebuilt


@pytest.mark.parametrize("missing", ["gains", "states", "controls"])
def test_a_plan_without_gains_as_a_policy_warm_start_is_named(missing):
    s = rd.ReachSetup.default()
    p = rd.plan(s, "VSVD", target=0.5)
    q = dataclasses.replace(p, **{missing: None})
    with pytest.raises(InvalidInput, match=rf"warm_start\.{missing} must be numbers: got None"):
        rd.plan(s, "VSVD", target=0.5, warm_start=q, warm_start_mode="policy")
    with pytest.raises(InvalidInput, match=r"warm_start\.gains must have 3 dimension"):
        rd.plan(s, "VSVD", target=0.5, warm_start=dataclasses.replace(p, gains=p.gains[0]), warm_start_mode="policy")


# ------------------------------------------------------------------ descriptions


@pytest.mark.parametrize("char", ["\x1b", "\x00", "\r", "\u202e"])
def test_control_characters_in_a_description_are_refused(tmp_path, char):
    data = {"experiment": "reach", "description": f"red{char}[31m", "fields": W3}
    with pytest.raises(ConfigError, match="description: must be text"):
        sw.load(data)
    assert sw.load({**data, "description": "two lines\n\tand a tab"}).spec.description


# ------------------------------------------------------------------ reach.toml


def test_reach_toml_says_what_the_validator_does_with_extra_starts():
    text = (Path(__file__).parents[1] / "experiments" / "reach.toml").read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("extra = "))
    assert "refused" in line and "clamped" not in line, line
    with pytest.raises(ConfigError, match=r"starts\.extra\[0\]"):
        rd.ReachSetup.default().replace({"starts.extra": [[0.5, 1.5]]})


# ------------------------------------------------------------------ the study that could not be written


def test_a_study_without_vsvd_is_written_and_a_rerun_recomputes_nothing(tmp_path, monkeypatch):
    e = en.load(
        {
            "conditions": ["FSVD"],
            "trials": 1,
            "targets": 1,
            "variants": ["paper"],
            "modes": ["open"],
            "perturbations": {"n": {}},
        }
    )
    store = Store(tmp_path)
    with store.writing():
        table = en.run(e, store, Local(jobs=1)).table
    assert (tmp_path / "energy.png").is_file() and not math.isnan(float(table["E_net_mean"].iloc[0]))
    monkeypatch.setattr(engine, "run_task", lambda *a: pytest.fail("recomputed"))
    with store.writing():
        en.run(e, store, Local(jobs=1))


# ------------------------------------------------------------------ set-up values through the API


def test_a_set_up_value_nested_too_deeply_is_a_config_error_not_a_crash():
    """A list 100,000 deep (or one that holds itself) overflowed the extension's stack:
    the process died with SIGSEGV. Run in a child, so that such a death fails the test."""
    import subprocess
    import sys
    import textwrap

    script = textwrap.dedent(
        """
        import regendamp as rd
        deep = []
        for _ in range(100_000):
            deep = [deep]
        itself = []
        itself.append(itself)
        table = {}
        node = table
        for _ in range(100_000):
            node["a"] = {}
            node = node["a"]
        for call in (
            lambda: rd.ReachSetup.default().replace({"plant.kappa": deep}),
            lambda: rd.ReachSetup.default().replace({"plant.kappa": itself}),
            lambda: rd.ReachSetup.from_dict({"plant": table}),
            lambda: rd.PendulumSetup.default().replace({"task.tf": deep}),
        ):
            try:
                call()
                print("accepted")
            except rd.ConfigError as exc:
                print("refused", exc)
        """
    )
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    lines = r.stdout.splitlines()
    assert len(lines) == 4 and all(ln.startswith("refused") and "nest more than 32 deep" in ln for ln in lines), lines
