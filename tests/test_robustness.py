"""The robustness study: modes × perturbations on shared targets, resumable, reported."""

import json

import pandas as pd
import pytest
from typer.testing import CliRunner

import regendamp as rd
from regendamp.cli import app
from regendamp.executors import Local
from regendamp.store import CACHE_DIR
from regendamp.studies import engine
from regendamp.studies import robustness as rb

runner = CliRunner()
PUSH = [{"start": 0.7, "duration": 0.05, "torque": 0.05}]


def _spec(**kw):
    data = {
        "conditions": ["FSVD", "VSVD"],
        "modes": ["open", "gains", "mpc"],
        "trials": 1,
        "targets": 2,
        "perturbations": {"nominal": {}, "push": {"execution.disturbance.pulses": PUSH}},
    }
    data.update(kw)
    return rb.load(data)


@pytest.fixture(scope="module")
def small():
    return rb.run(_spec(), None, Local())


def test_the_packaged_study_is_valid():
    study = rb.load()
    assert list(study.spec.perturbations) == ["nominal", "heavy_link", "weak_spring", "warm_motor", "push", "all"]
    assert study.spec.modes == ["open", "gains", "mpc"] and len(study.points) == 18
    assert study.spec.perturbations["warm_motor"] == {"execution.damper_scale.k_t": 0.85}


def test_nominal_closed_loop_reproduces_open_loop_and_mpc_rejects_the_push(small):
    s = small.summary.set_index(["perturbation", "mode", "condition"])
    for cond in ("FSVD", "VSVD"):
        open_, gains, mpc = (s.loc[("nominal", m, cond)] for m in ("open", "gains", "mpc"))
        assert gains["final_error_mean"] == open_["final_error_mean"]  # exact: x = x* along the plan
        assert mpc["E_in_pos_mean"] == pytest.approx(open_["E_in_pos_mean"], rel=1e-3)
        assert abs(mpc["final_error_mean"] - open_["final_error_mean"]) < 1e-4
    pushed = {m: s.loc[("push", m, "VSVD"), "final_error_mean"] for m in ("open", "gains", "mpc")}
    assert pushed["mpc"] < 0.1 * pushed["open"] and pushed["gains"] < pushed["open"]
    assert s.loc[("push", "mpc", "VSVD"), "replans_mean"] == 74
    assert s.loc[("push", "open", "VSVD"), "replans_mean"] == 0


def test_every_point_replays_the_same_targets(small):
    m = small.movements
    per_point = m.groupby(["perturbation", "mode", "condition"])["target"].apply(tuple)
    assert per_point.nunique() == 1
    assert list(m.columns[:3]) == ["perturbation", "mode", "condition"]


def test_orderings_and_costs_follow_the_numbers(small):
    full = pd.concat([small.summary.assign(condition=c) for c in rd.CONDITIONS]).reset_index(drop=True)
    trials = pd.concat([small.trials.assign(condition=c) for c in rd.CONDITIONS]).reset_index(drop=True)
    # Only complete condition sets are judged; identical conditions tie on every ordering.
    assert rb.orderings(small.summary, small.trials).empty
    o = rb.orderings(full, trials)
    assert len(o) == 6 and set(o[[n for n, *_ in rb.ORDERINGS]].to_numpy().ravel()) == {"tie"}
    c = rb.closed_loop_cost(small.summary)
    assert {"E_in_pos_mpc_vs_open", "final_error_mpc"} <= set(c.columns) and len(c) == 4


def _trials_of(summary, n=5):
    """Per-trial tables whose means are the summary's: each trial the mean plus the same
    small offset in every condition (paired differences are then exactly the means')."""
    rows = []
    for _, r in summary.iterrows():
        for k in range(n):
            eps = 1e-3 * (k - (n - 1) / 2)
            rows.append(
                {
                    "perturbation": r["perturbation"],
                    "mode": r["mode"],
                    "condition": r["condition"],
                    "trial": k,
                    **{
                        m: r[f"{m}_mean"] + eps
                        for m in ("settling_time", "arrival_time", "final_error", "E_in", "E_rege", "E_in_pos")
                        if f"{m}_mean" in r
                    },
                }
            )
    return pd.DataFrame(rows)


def _pair(settling, arrival, arrived, final_error):
    conds = list(rd.CONDITIONS)
    return pd.DataFrame(
        {
            "perturbation": "heavy",
            "mode": "open",
            "condition": conds,
            "settling_time_mean": settling,
            "arrival_time_mean": arrival,
            "arrived_share": arrived,
            "final_error_mean": final_error,
            "E_in_mean": [4.0, 3.9, 3.5, 3.2],
            "E_rege_mean": [1.3, 0.6, 1.2, 1.0],
            "E_in_pos_mean": [4.1, 4.0, 7.5, 7.2],
            "error": None,
        }
    )


def test_a_stall_does_not_settle_fast():
    """The heavy link open loop, in miniature (MODEL.md §7.4): the variable-stiffness plans
    stop short and 'settle' at 0.8 s, the fixed ones arrive late; the orderings compare by
    arrival there, and say so, while a pair where all arrive keeps the paper's measure."""
    stall = _pair([1.5, 1.5, 0.8, 0.75], [1.2, 1.1, 1.5, 1.5], [1.0, 1.0, 0.0, 0.0], [0.01, 0.006, 0.12, 0.12])
    o = rb.orderings(stall, _trials_of(stall)).iloc[0]
    assert o["settling by"] == "arrival"
    # VSVD and VSFD both never arrive (1.5 s): a tie between them; slower than fixed: fails.
    assert o["VSVD settles fastest"] == "fails" and o["variable stiffness settles faster than fixed"] == "fails"
    assert o["VSVD ends closest to its targets"] == "fails"
    fine = _pair([1.5, 1.5, 0.8, 0.75], [1.2, 1.1, 0.5, 0.45], [1.0] * 4, [0.01, 0.006, 0.001, 0.00095])
    o = rb.orderings(fine, _trials_of(fine)).iloc[0]
    assert o["settling by"] == "settling time" and o["VSVD settles fastest"] == "holds"
    # VSVD ends 0.05 mrad closer than VSFD: inside the practical margin (1e-4 rad), a tie.
    assert o["VSVD ends closest to its targets"] == "tie"
    assert any("compared by arrival time in 1 of 1" in line for line in rb.findings_text(stall, _trials_of(stall)))


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        ({"modes": ["closed"]}, "modes"),
        ({"perturbations": {"bad": {"execution.plant_scale.inertia": -1.0}}}, "perturbation = bad"),
        ({"perturbations": {"bad": {"execution.plant_scale.mass": 2.0}}}, "mass"),
        ({"trials": 0}, "trials"),
        ({"typo": 1}, "typo"),
        ({"conditions": ["XX"]}, "XX"),
    ],
)
def test_a_bad_study_is_refused_before_it_runs(data, needle):
    with pytest.raises(rd.RegenError, match=needle):
        _spec(**data)


def test_the_command_resumes_and_reuses(tmp_path, monkeypatch):
    study = tmp_path / "study.toml"
    study.write_text(
        'conditions = ["VSVD"]\nmodes = ["open", "mpc"]\ntrials = 1\ntargets = 2\n'
        '[perturbations.nominal]\n[perturbations.heavy]\n"execution.plant_scale.inertia" = 1.25\n'
    )
    out = tmp_path / "o"
    calls = []
    real = engine.run_task

    def interrupt_third(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise rd.Cancelled("stop")
        return real(*args, **kwargs)

    monkeypatch.setattr(engine, "run_task", interrupt_third)
    r = runner.invoke(app, ["robustness", str(study), "--out", str(out)])
    assert r.exit_code == 130
    assert len(list((out / CACHE_DIR).rglob("*-row.parquet"))) == 2  # the finished runs are kept
    monkeypatch.setattr(engine, "run_task", real)
    calls.clear()
    r = runner.invoke(app, ["robustness", str(study), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert not (out / CACHE_DIR).exists()
    summary = pd.read_parquet(out / "robustness.parquet")
    assert len(summary) == 4 and (out / "robustness.png").stat().st_size > 10_000
    meta = json.loads((out / "robustness.json").read_text())
    assert meta["units"]["robustness.parquet"]["final_error_mean"] == "rad"
    # A finished study is reused, not rerun.
    monkeypatch.setattr(engine, "run_task", lambda *a, **k: pytest.fail("reran a finished study"))
    r = runner.invoke(app, ["robustness", str(study), "--out", str(out)])
    assert r.exit_code == 0, r.output


def test_the_report_gains_a_section(tmp_path, monkeypatch):
    small = _spec(conditions=list(rd.CONDITIONS), modes=["open", "mpc"])
    monkeypatch.setattr(rb, "load", lambda *a, **k: small)
    out = tmp_path / "r"
    r = runner.invoke(app, ["report", "--trials", "1", "--targets", "2", "--with-robustness", "--out", str(out)])
    assert r.exit_code == 0, r.output
    text = (out / "report.md").read_text()
    assert "## Closed loop under model error" in text and "robustness.png" in text
    assert "VSVD settles fastest" in text and "What the closed loop costs" in text


def test_findings_say_why_no_ordering_is_checked():
    """With fewer than four conditions the orderings cannot be checked: robustness.md says
    so instead of holding its title alone."""
    pair = _pair([1.5, 1.5, 0.8, 0.75], [1.2, 1.1, 0.5, 0.45], [1.0] * 4, [0.01, 0.006, 0.001, 0.0009])
    two = pair[pair["condition"].isin(["FSFD", "VSVD"])]
    assert rb.orderings(two, _trials_of(two)).empty
    text = rb.findings_text(two, _trials_of(two))
    assert text and text[0].startswith("No ordering of the paper's is checked: each needs all four conditions"), text
    assert not rb.findings_text(pair, _trials_of(pair))[0].startswith("No ordering")


def test_a_name_with_markdown_is_shown_as_written():
    """A perturbation named with Markdown or HTML (`*x*`, `<b>`, a link) is escaped in
    robustness.md, so it renders as its name; the study's own markup (**fails**) stays."""
    name = "*bold* <b>x</b> [l](u) _lone_ heavy_link"
    stall = _pair([1.5, 1.5, 0.8, 0.75], [1.2, 1.1, 1.5, 1.5], [1.0, 1.0, 0.0, 0.0], [0.01, 0.006, 0.12, 0.12])
    named = stall.assign(perturbation=name)
    text = "\n".join(rb.findings_text(named, _trials_of(named)))
    shown = r"\*bold\* \<b\>x\</b\> \[l\](u) \_lone\_ heavy_link"
    assert f"| {shown} | open |" in text and f"fails under {shown}/open" in text
    assert name not in text and "<b>" not in text
    assert "| **fails** |" in text
    # A failed row's message names the point, and so the perturbation: escaped too.
    failed = named.assign(error=f"point 0 (perturbation = {name}): boom")
    first = rb.findings_text(
        failed, _trials_of(failed), rb.failures(failed, _trials_of(failed).assign(status="converged"))
    )[0]
    assert first.startswith("**4 of 4 rows are no result**") and "point 0 (perturbation = " + shown in first
    assert "<b>" not in first
