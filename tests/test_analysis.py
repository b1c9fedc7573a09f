"""The numbers the report states, on small tables whose answers are known by hand."""

import re

import numpy as np
import pandas as pd
import pytest

from regendamp import analysis
from regendamp.experiments.reach import summarise_trials
from regendamp.report import findings as report


def _moves(cond_shift=0.0):
    """Two trials of three movements, each settling twice."""
    return pd.DataFrame(
        {
            "trial": [0, 0, 0, 1, 1, 1],
            "settling_time": [0.5, 0.7, 1.5, 0.6, 0.8, 1.5],
            "settled": [True, True, False, True, True, False],
            "overshoot": [0.01, 0.02, 0.03, 0.0, 0.06, 0.0],
            "E_in": [1.0, 2.0, 3.0, 1.0, 1.0, 1.0],
            "E_in_pos": [2.0, 2.0, 4.0 + cond_shift, 1.0, 1.0, 2.0],
            "E_rege": [0.5, 0.5, 0.5, 0.2, 0.2, 0.2],
            "F_s_sq": [10.0, 20.0, 30.0, 10.0, 10.0, 10.0],
            "tau_s_sq": [0.1, 0.2, 0.3, 0.1, 0.1, 0.1],
            # The third movement of trial 0 stopped short (it 'settled' in the paper's
            # sense only in trial 1's copy); its overshoot does not count in overshoot_arrived.
            "arrival_time": [0.4, 0.6, 1.5, 0.5, 0.7, 1.2],
            "arrived": [True, True, False, True, True, True],
            "overshoot_arrived": [0.01, 0.02, np.nan, 0.0, 0.06, 0.0],
            "final_error": [0.001, 0.002, 0.1, 0.0, 0.001, 0.002],
            "status": ["converged"] * 5 + ["iteration_limit"],
        }
    )


def test_trial_summary_sums_energies_and_averages_the_rest():
    t = summarise_trials(_moves())
    assert list(t["settled_share"]) == pytest.approx([2 / 3, 2 / 3])
    assert list(t["settling_time"]) == pytest.approx([0.9, 2.9 / 3])
    assert list(t["E_in_pos"]) == [8.0, 4.0]
    assert list(t["E_rege"]) == pytest.approx([1.5, 0.6])
    assert list(t["overshoot"]) == pytest.approx([0.02, 0.02])
    assert list(t["arrived_share"]) == pytest.approx([2 / 3, 1.0])
    assert list(t["overshoot_arrived"]) == pytest.approx([0.015, 0.02])  # the one that missed skipped
    assert list(t["arrival_time"]) == pytest.approx([2.5 / 3, 0.8])
    assert list(t["final_error"]) == pytest.approx([0.103 / 3, 0.001])
    assert list(t["F_s_sq"]) == [60.0, 30.0] and list(t["tau_s_sq"]) == pytest.approx([0.6, 0.3])


def test_table1_statistics():
    m = _moves()
    t1 = analysis.table1({"X": summarise_trials(m)}, {"X": m}).loc["X"]
    assert t1["trials"] == 2 and t1["movements"] == 6
    assert t1["settled_share"] == pytest.approx(2 / 3)
    assert t1["settling_time_median"] == pytest.approx(0.75)  # of 0.5 0.6 0.7 0.8 1.5 1.5
    assert t1["settling_time_settled_mean"] == pytest.approx(0.65)
    assert t1["E_in_pos_mean"] == pytest.approx(6.0)
    assert t1["E_in_pos_std"] == pytest.approx(np.std([8.0, 4.0], ddof=1))
    assert t1["E_net_mean"] == pytest.approx(6.0 - 1.05)
    f = analysis.table1_file(analysis.table1({"X": summarise_trials(m)}, {"X": m}))
    assert f.loc[0, "overshoot_mean"] == pytest.approx(0.02)
    assert t1["arrived_share"] == pytest.approx(5 / 6)
    assert t1["overshoot_arrived_mean"] == pytest.approx(0.0175)
    assert t1["overshoot_arrived_std"] == pytest.approx(np.std([0.015, 0.02], ddof=1))
    assert t1["unconverged"] == 1


def _t1(ein, epos, erege, settling=(1.47, 1.46, 0.55, 0.546), overshoot=(0.021, 0.008, 9e-5, 1e-4)):
    return pd.DataFrame(
        {
            "settling_time_mean": settling,
            "overshoot_mean": overshoot,
            "E_in_mean": ein,
            "E_in_pos_mean": epos,
            "E_rege_mean": erege,
            "E_net_mean": [p - r for p, r in zip(epos, erege, strict=True)],
            "arrived_share": [1.0] * 4,
        },
        index=["FSFD", "FSVD", "VSFD", "VSVD"],
    )


def _trials(t1, n=5):
    """Per-trial tables whose means are Table I's: each trial the mean plus the same offset in
    every condition, so that the paired differences are exactly the means' differences."""
    out = {}
    for c, r in t1.iterrows():
        eps = 1e-3 * (np.arange(n) - (n - 1) / 2)
        out[c] = pd.DataFrame(
            {
                "trial": np.arange(n),
                **{m: r[f"{m}_mean"] + eps for m in ("settling_time", "overshoot", "E_in", "E_in_pos", "E_rege")},
            }
        )
    return out


def test_the_two_accountings_can_disagree_and_are_told_apart():
    # Signed: VSVD least; positive: FSVD least.
    t1 = _t1(ein=[3.7, 3.6, 3.4, 3.2], epos=[3.7, 3.6, 7.6, 7.4], erege=[1.3, 0.6, 1.2, 1.0])
    signed, positive = analysis.scores(t1, analysis.SIGNED_AXES), analysis.scores(t1, analysis.POSITIVE_AXES)
    rel = analysis.relative_gain(t1, analysis.SIGNED_AXES)
    rel_pos = analysis.relative_gain(t1, analysis.POSITIVE_AXES)
    acc = report.accounting_table(t1, signed, positive, rel, rel_pos, _trials(t1)).set_index("claim")
    least = acc.loc["VSVD consumes the least energy"]
    assert (least["signed"], least["positive"]) == ("holds", "fails")
    vs = acc.loc["variable stiffness saves energy over fixed stiffness"]
    assert (vs["signed"], vs["positive"]) == ("holds", "fails")
    assert "VSVD − FSFD E_in_pos +3.7 J [+3.7, +3.7]" in least["evidence"]
    # When both agree, both say so.
    same = _t1(ein=[3.7, 3.6, 3.4, 3.2], epos=[3.7, 3.6, 3.5, 3.3], erege=[1.3, 0.6, 1.2, 1.0])
    acc = report.accounting_table(
        same,
        analysis.scores(same, analysis.SIGNED_AXES),
        analysis.scores(same, analysis.POSITIVE_AXES),
        analysis.relative_gain(same, analysis.SIGNED_AXES),
        analysis.relative_gain(same, analysis.POSITIVE_AXES),
        _trials(same),
    ).set_index("claim")
    assert acc.loc["VSVD consumes the least energy", "positive"] == "holds"


def test_findings_are_paired_differences_with_their_interval_and_verdict():
    t1 = _t1(
        ein=[3.7, 3.6, 3.4, 3.2],
        epos=[3.7, 3.6, 7.6, 7.4],
        erege=[1.3, 0.6, 1.2, 1.0],
        settling=(1.49, 1.46, 0.55, 0.546),
    )
    f = report.reach_findings(
        t1, analysis.scores(t1, analysis.SIGNED_AXES), analysis.relative_gain(t1, analysis.SIGNED_AXES), _trials(t1)
    )
    worst = next(x for x in f if x.claim.startswith("FSFD is worst"))
    assert worst.verdict == "holds" and worst.reproduced
    # 10 ms apart at 1.46 s is inside the practical margin (1 %): a tie, not a finding.
    close = _t1(ein=[3.7, 3.6, 3.4, 3.2], epos=[3.7, 3.6, 7.6, 7.4], erege=[1.3, 0.6, 1.2, 1.0])
    tied = report.reach_findings(
        close,
        analysis.scores(close, analysis.SIGNED_AXES),
        analysis.relative_gain(close, analysis.SIGNED_AXES),
        _trials(close),
    )
    assert next(x for x in tied if x.claim.startswith("FSFD is worst")).verdict == "tie"
    assert "FSFD − FSVD = +1.3 × 1e-2 rad²·s [+1.3, +1.3]" in worst.evidence and "5 trials: **holds**" in worst.evidence
    # VSVD regenerates less than VSFD here: the claim fails; its settling is within 1 % of
    # VSFD's (a tie) but its overshoot is not the lowest (VSFD's 9e-5 < 1e-4): fails.
    more = next(x for x in f if x.claim.startswith("VSVD regenerates more"))
    assert more.verdict == "fails" and not more.reproduced
    # FSVD's consumption 3.6 against FSFD's 3.7: within 10 %, "not clearly lower" holds.
    assert next(x for x in f if x.claim.startswith("FSVD's consumption")).verdict == "holds"


def test_findings_write_overshoot_in_one_scale_as_the_paper_does():
    t1 = _t1(ein=[3.7, 3.6, 3.4, 3.2], epos=[3.7, 3.6, 7.6, 7.4], erege=[1.3, 0.6, 1.2, 1.0])
    f = report.reach_findings(
        t1, analysis.scores(t1, analysis.SIGNED_AXES), analysis.relative_gain(t1, analysis.SIGNED_AXES), _trials(t1)
    )
    # Overshoot differences in Table I's scale (1e-2 rad²·s) in every sentence: never a raw
    # rad²·s number beside a 1e-2 one ("0.8221 vs 2.12e-2", "0.009016e-2").
    pair = next(x for x in f if x.claim.startswith("FSVD settles faster"))
    assert "FSVD − FSFD = -1.3 × 1e-2 rad²·s [-1.3, -1.3]" in pair.evidence
    assert not re.search(r"(?<!× )\b\d+(?:\.\d+)?e-\d+ rad²·s|e-2 rad² s", pair.evidence)
