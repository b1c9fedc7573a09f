"""The third hostile trial (issue #17, "Caches, study files and executors that cannot lie"):
the cases the earlier hostile tests let through. Each was a bug when it was written."""

from __future__ import annotations

import contextlib
import io
import json
import math

import pandas as pd
import pytest

import regendamp as rd
from regendamp.cli import main
from regendamp.store import LOCK_NAME, Store
from regendamp.studies import energy as en
from regendamp.studies import robustness as rb

TINY = ["--trials", "1", "--targets", "2", "--jobs", "1"]
SWEEP = {
    "experiment": "reach",
    "conditions": ["VSVD"],
    "trials": 1,
    "targets": 2,
    "fields": [{"path": "weights.w3", "values": [50.0, 500.0]}],
}
ROBUST = {"conditions": ["VSVD"], "modes": ["open"], "trials": 1, "targets": 2, "perturbations": {"a": {}}}
#: A push of 10 N·m for 0.5 s: valid, but it spins the link many turns.
PUSH = {"execution.disturbance.pulses": [{"start": 0.1, "duration": 0.5, "torque": 10.0}]}


def cli(argv: list[str]) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, err.getvalue()


def one_line(err: str) -> bool:
    return len([ln for ln in err.splitlines() if ln.strip()]) == 1


# ------------------------------------------------------------------ results folders


def test_a_manifest_naming_files_outside_its_folder_removes_nothing_there(tmp_path):
    """The store removes the previous version's files: a manifest (read from disk) that
    lists `../precious.txt` or the lock file must not make it delete them."""
    folder, precious = tmp_path / "out", tmp_path / "precious.txt"
    precious.write_text("keep")
    s = Store(folder)
    with s.writing(), s.transaction("a", command="t", key="k1") as tx:
        tx.text("one", "a1.txt")
    meta = json.loads((folder / "a.json").read_text())
    for name in ("../precious.txt", LOCK_NAME, str(precious)):
        meta["files"][name] = {"sha256": "0" * 64}
    (folder / "a.json").write_text(json.dumps(meta))
    assert s.manifest("a") is None and s.manifests() == {}  # not a unit of ours
    with s.writing():
        with s.transaction("a", command="t", key="k2") as tx:
            tx.text("two", "a1.txt")
        s.remove("a")
    assert precious.read_text() == "keep"


def test_a_rerun_into_a_folder_with_a_hostile_manifest_keeps_outside_files(tmp_path):
    out, precious = tmp_path / "out", tmp_path / "precious.txt"
    assert cli(["-q", "reach", "-c", "VSVD", *TINY, "--out", str(out)])[0] == 0
    precious.write_text("keep")
    meta = json.loads((out / "reach_VSVD.json").read_text())
    meta["files"]["../precious.txt"] = {"sha256": "0" * 64}
    (out / "reach_VSVD.json").write_text(json.dumps(meta))
    code, err = cli(["-q", "reach", "-c", "VSVD", *TINY, "--out", str(out), "--force"])
    assert code == 0, err
    assert precious.read_text() == "keep"


def test_a_folder_where_the_lock_file_belongs_is_one_clear_line(tmp_path):
    out = tmp_path / "out"
    (out / LOCK_NAME).mkdir(parents=True)
    code, err = cli(["-q", "reach", "-c", "VSVD", *TINY, "--out", str(out)])
    assert code == 1 and one_line(err) and "lock" in err and "Errno" not in err, err
    assert [p.name for p in out.iterdir()] == [LOCK_NAME]


# ------------------------------------------------------------------ the Python API


@pytest.mark.parametrize(
    "call, needle",
    [
        (lambda out: rd.sweep(5, out=out), "spec"),
        (lambda out: rd.sweep(None, out=out), "spec"),
        (lambda out: rd.sweep([SWEEP], out=out), "spec"),
        (lambda out: rd.robustness(None, out=out), "spec"),
        (lambda out: rd.robustness(5, out=out), "spec"),
        (lambda out: rd.sweep(SWEEP, out=out, formats="gif"), "formats"),
        (lambda out: rd.sweep(SWEEP, out=out, formats=("gif",)), "formats"),
        (lambda out: rd.sweep(SWEEP, out=out, progress=5), "progress"),
        (lambda out: rd.robustness(ROBUST, out=out, progress="x"), "progress"),
        (lambda out: rd.sweep(SWEEP, executor="dask", client=object(), out=out), "client"),
        (lambda out: rd.summary(None), "folder"),
        (lambda out: rd.summary(5), "folder"),
    ],
    ids=[
        "sweep-int",
        "sweep-none",
        "sweep-list",
        "robustness-none",
        "robustness-int",
        "formats-str",
        "formats-gif",
        "progress-int",
        "robustness-progress",
        "dask-client",
        "summary-none",
        "summary-int",
    ],
)
def test_api_wrong_types_are_one_project_error_before_any_work(call, needle, tmp_path):
    out = tmp_path / "out"
    with pytest.raises(rd.InvalidInput, match=needle) as exc:
        call(out)
    assert "\n" not in str(exc.value)
    assert not out.exists()


def test_sweep_figures_always_include_png(tmp_path):
    rd.sweep(SWEEP, out=tmp_path / "o", formats=())
    assert (tmp_path / "o" / "sweep_metrics.png").exists()


@pytest.mark.parametrize("target", [True, None, False], ids=["true", "none", "false"])
def test_plan_refuses_a_bool_or_none_for_a_number(target):
    s = rd.ReachSetup.default().replace({"task.steps": 3})
    with pytest.raises(rd.InvalidInput, match="target must be numbers"):
        rd.plan(s, "VSVD", target)


def test_plan_refuses_bool_arrays():
    s = rd.ReachSetup.default().replace({"task.steps": 3})
    with pytest.raises(rd.InvalidInput, match="x0"):
        rd.plan(s, "VSVD", 0.5, x0=[True] * 6)


# ------------------------------------------------------------------ study files


@pytest.mark.parametrize(
    "fields, needle",
    [
        ({"targets.trials": 3}, r"perturbation 'a' sets targets\.trials"),
        ({"targets.seed": 7}, r"perturbation 'a' sets targets\.seed"),
        ({"execution.mode": "gains"}, r"perturbation 'a' sets execution\.mode"),
        ({"weights.w1": 10.0}, r"perturbation 'a' sets weights\.w1: a perturbation changes only the executed plant"),
        ({"plant.inertia": 0.01}, r"perturbation 'a' sets plant\.inertia"),
    ],
    ids=["targets-trials", "targets-seed", "mode", "planner-weight", "planning-plant"],
)
def test_a_perturbation_that_would_be_silently_overridden_is_refused(fields, needle):
    """The targets are drawn once from the study's own trials/targets/seed, and the mode is
    the study's: a perturbation's own value was ignored without a word."""
    with pytest.raises(rd.ConfigError, match=needle):
        rb.load({**ROBUST, "perturbations": {"a": fields}})
    energy = {**ROBUST, "variants": ["paper"], "perturbations": {"a": fields}}
    with pytest.raises(rd.ConfigError, match=needle):
        en.load(energy)


def test_a_run_that_leaves_the_tables_ranges_is_one_line_naming_the_condition(tmp_path):
    """A valid push spins the link to -214 rad: the message named the schema's placeholder
    file `reach_C_movements.csv` as if a file were damaged."""
    cfg = tmp_path / "push.toml"
    cfg.write_text(
        '[execution]\nmode = "open"\n[execution.disturbance]\n'
        "pulses = [{ start = 0.1, duration = 0.5, torque = 10.0 }]\n"
    )
    code, err = cli(["-q", "reach", "-c", "VSVD", *TINY, "--config", str(cfg), "--out", str(tmp_path / "o")])
    assert code == 1 and one_line(err), err
    assert "reach VSVD" in err and "q_start" in err and "reach_C_" not in err, err
    assert not (tmp_path / "o" / "reach_VSVD.json").exists()


def test_a_robustness_point_that_fails_is_a_row_with_its_error(tmp_path):
    """Like a sweep's: the study writes its unit with the failed row, and exits 3. It died
    with 'robustness.parquet: column final_error_mean must hold numbers'."""
    study = {**ROBUST, "perturbations": {"a": PUSH}}
    r = rd.robustness(study, jobs=1, out=tmp_path / "o")
    row = r.summary.iloc[0]
    assert "InvalidParameter" in row["error"] and "q_start" in row["error"]
    assert math.isnan(row["final_error_mean"]) and len(r.movements) == 0
    assert (tmp_path / "o" / "robustness.json").exists()
    again = pd.read_parquet(tmp_path / "o" / "robustness.parquet")
    assert again["error"].tolist() == r.summary["error"].tolist()


def test_a_robustness_point_failure_through_the_cli_exits_3(tmp_path):
    f = tmp_path / "r.toml"
    f.write_text(
        'conditions = ["VSVD"]\nmodes = ["open"]\ntrials = 1\ntargets = 2\n[perturbations.a]\n'
        '"execution.disturbance.pulses" = [{ start = 0.1, duration = 0.5, torque = 10.0 }]\n'
    )
    code, err = cli(["-q", "robustness", str(f), "--jobs", "1", "--out", str(tmp_path / "o")])
    # 3: the study finished and wrote its files, but a row is no result (distinct from 1, bad input).
    assert code == 3 and one_line(err) and "1 of 1 rows are no result" in err, err


def test_an_energy_weight_that_overflows_the_cost_is_a_failed_row(tmp_path):
    study = {
        "conditions": ["VSVD"],
        "modes": ["open"],
        "trials": 1,
        "targets": 2,
        "variants": ["paper"],
        "perturbations": {"nominal": {}},
        "tradeoff": {"variant": "paper", "field": "weights.w_pos", "values": [1e308]},
    }
    from regendamp.executors import Local

    res = en.run(en.load(study), None, Local(1))
    errors = res.table.set_index("part")["error"]
    assert errors["variants"] is None
    assert "column J holds an infinite value" in errors["tradeoff"]


def test_summary_names_a_unit_whose_manifest_is_damaged(tmp_path):
    out = tmp_path / "out"
    assert cli(["-q", "reach", "-c", "VSVD", *TINY, "--out", str(out)])[0] == 0
    (out / "targets.json").write_text("{")
    assert "targets" in rd.summary(out).markdown()


@pytest.mark.parametrize(
    ("bad", "where"),
    [
        ({"tradeoff": {"variant": "both", "field": 5, "values": [1.0]}}, "tradeoff.field"),
        ({"tradeoff": {"variant": "both", "field": ["weights.w_pos", 3], "values": [1.0]}}, "tradeoff.field"),
        ({"perturbations": {"x": 5}}, "perturbations.x"),
    ],
)
def test_error_locations_name_fields_not_pydantic_union_members(bad, where):
    from regendamp.studies import energy as en

    study = {"conditions": ["VSVD"], "variants": ["paper"], "modes": ["open"], "trials": 1, "targets": 2}
    study["perturbations"] = {"nominal": {}}
    study.update(bad)
    with pytest.raises(rd.ConfigError) as info:
        en.load(study)
    message = str(info.value)
    assert f": {where}: " in message, message
    assert "constrained" not in message and "[str" not in message and "function-" not in message, message


def test_a_damaged_manifest_is_called_damaged_not_other_settings(tmp_path):
    out = tmp_path / "out"
    assert cli(["-q", "reach", "-c", "VSVD", *TINY, "--out", str(out)])[0] == 0
    (out / "reach_VSVD.json").write_text("{")  # cut
    code, err = cli(["-q", "reach", "-c", "VSVD", *TINY, "--out", str(out)])
    assert code == 1 and "manifest is damaged or missing" in err and "reach_VSVD_movements.csv" in err, err
    assert "other settings" not in err, err
    assert cli(["-q", "reach", "-c", "VSVD", *TINY, "--out", str(out), "--force"])[0] == 0
