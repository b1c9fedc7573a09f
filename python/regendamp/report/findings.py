"""The report's findings as data: each claim of the paper, whether the model reproduces
it, and the numbers that say so — computed from Table I, the scores, the circuit test and
the pendulum study. No text layout here (see `render`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd

from .. import analysis, schema
from .. import comparisons as cmp
from ..experiments.base import Finding

CONDITIONS = schema.CONDITIONS

PAPER_TABLE1 = pd.DataFrame(
    {
        "settling_time": [(1.064, 0.039), (0.923, 0.063), (0.792, 0.061), (0.780, 0.045)],
        "overshoot": [(4.980, 1.040), (1.050, 0.350), (0.650, 1.990), (0.270, 0.120)],
        "E_in": [(4.080, 0.552), (3.989, 0.541), (3.412, 0.358), (3.067, 0.338)],
        "E_rege": [(0.152, 0.019), (0.071, 0.014), (0.089, 0.006), (0.092, 0.010)],
    },
    index=list(CONDITIONS),
)


def _n(x: float, unit: str = "") -> str:
    """A number for a finding: compact, or a dash when there is none."""
    if x is None or not math.isfinite(float(x)):
        return "—"
    return f"{schema.compact(float(x))}{' ' + unit if unit else ''}"


@dataclass(frozen=True)
class Motion:
    """The settling time and overshoot that orderings of conditions compare: the paper's,
    unless some condition misses its targets (its arrived share is below 1); then the
    position-aware ones — the arrival in a band around the target and the overshoot of the
    movements that arrived — because a link that stops short also "settles" (MODEL.md §7.4)."""

    settling: pd.Series
    overshoot: pd.Series  # 1e-2 rad²·s, as the paper prints it
    aware: bool

    @property
    def words(self) -> str:
        return "arrival" if self.aware else "settling"

    @property
    def note(self) -> str:
        return (
            " (position-aware: some condition misses its targets, so settling is the arrival in the band and "
            "overshoot that of the movements that arrived)"
            if self.aware
            else ""
        )


def motion(t1: pd.DataFrame) -> Motion:
    if (t1["arrived_share"] < 1.0).any():
        return Motion(t1["arrival_time_mean"], 100.0 * t1["overshoot_arrived_mean"], True)
    return Motion(t1["settling_time_mean"], 100.0 * t1["overshoot_mean"], False)


#: The units of the per-trial metrics the findings compare.
UNITS = {
    "settling_time": "s",
    "arrival_time": "s",
    "overshoot": "rad²·s",
    "overshoot_arrived": "rad²·s",
    "E_in": "J",
    "E_in_pos": "J",
    "E_rege": "J",
    "E_net": "J",
    "score": "1",
    "gain": "1",
}
#: "About the same": a difference within this share of the reference is a tie (the paper's
#: "not clearly lower", "close to").
CLOSE = 0.10


class Evidence:
    """The paired comparisons of the report's findings over per-trial tables (one per
    condition, the same trials): each comparison is kept for comparisons.csv."""

    def __init__(self, trials: dict[str, pd.DataFrame], seed: int = 0) -> None:
        self.trials = {c: t.assign(E_net=t["E_in_pos"] - t["E_rege"]) for c, t in trials.items()}
        self.seed = seed
        self.kept: list[tuple[str, cmp.Comparison]] = []

    def compare(self, a: str, b: str, metric: str, claim: cmp.Claim, context: str = "Table I") -> cmp.Comparison:
        c = cmp.between(
            self.trials[a],
            self.trials[b],
            metric,
            a_name=a,
            b_name=b,
            claim=claim,
            unit=UNITS[metric],
            seed=self.seed,
        )
        self.kept.append((context, c))
        return c

    def series(
        self,
        a: str,
        b: str,
        x: pd.Series,
        y: pd.Series,
        metric: str,
        claim: cmp.Claim,
        context: str,
        margin: float | None = None,
    ) -> cmp.Comparison:
        """`paired` on two per-trial series (index: trial) computed from the trials."""
        common = sorted(set(x.index) & set(y.index))
        c = cmp.paired(
            x.loc[common].to_numpy(float),
            y.loc[common].to_numpy(float),
            metric=metric,
            a_name=a,
            b_name=b,
            claim=claim,
            unit=UNITS.get(metric, "1"),
            margin=margin,
            seed=self.seed,
        )
        self.kept.append((context, c))
        return c

    def per_trial_table(self) -> dict[int, pd.DataFrame]:
        """Per trial, a Table-I-like frame (index: condition, `<metric>_mean`): what the
        scores and relative gains are computed from, trial by trial."""
        out: dict[int, pd.DataFrame] = {}
        trials = sorted(set.intersection(*(set(t["trial"]) for t in self.trials.values())))
        for k in trials:
            rows = {c: t[t["trial"] == k].iloc[0] for c, t in self.trials.items()}
            out[k] = pd.DataFrame(
                {
                    f"{m}_mean": {c: float(r[m]) for c, r in rows.items()}
                    for m in UNITS
                    if m in next(iter(rows.values()))
                }
            )
        return out


def _close(ev: Evidence, a: str, b: str, metric: str, context: str = "Table I") -> tuple[str, cmp.Comparison]:
    """Whether a's metric is within CLOSE of b's (an equivalence claim): holds when the
    whole interval lies within ±CLOSE·|b|, fails when it lies wholly outside, else a tie."""
    c = ev.compare(a, b, metric, "lower", context)
    m = CLOSE * abs(c.mean_b)
    if -m <= c.low and c.high <= m:
        return "holds", c
    if c.high < -m or c.low > m:
        return "fails", c
    return "tie", c


#: How prose writes a unit: one scale per quantity in every sentence, the paper's for
#: overshoot (Table I's 1e-2 rad²·s), so that no sentence mixes `0.8221` with `2.12e-2`.
PROSE_SCALE = {"rad²·s": ("× 1e-2 rad²·s", 100.0)}


def _finding(claim: str, verdict: str, comparisons: list[cmp.Comparison], note: str = "") -> Finding:
    ev = "; ".join(c.text(*PROSE_SCALE.get(c.unit, (c.unit, 1.0))) for c in comparisons)
    return Finding(claim, verdict == "holds", ev + "." + note, verdict, tuple(comparisons))


def _all(ev: Evidence, a: str, others: list[str], metric: str, claim: cmp.Claim) -> tuple[str, list[cmp.Comparison]]:
    cs = [ev.compare(a, b, metric, claim) for b in others]
    return cmp.combined(c.verdict for c in cs), cs


def reach_findings(
    t1: pd.DataFrame, scores: pd.DataFrame, rel: pd.DataFrame, trials: dict[str, pd.DataFrame] | None = None
) -> list[Finding]:
    """The paper's claims about Table I, tested on the paper's (signed) accounting, each as
    paired per-trial comparisons of the conditions (the same targets) with its verdict; the
    claims about settling and overshoot on the measures of `motion` (said when they are
    the position-aware ones). `scores` and `rel` are Table I's (the scores of means);
    the score and headline claims are paired on the per-trial scores and gains."""
    if trials is None:
        raise ValueError("the report's findings need each condition's per-trial table")
    return _reach_findings(t1, Evidence(trials))


def _reach_findings(t1: pd.DataFrame, ev: Evidence) -> list[Finding]:
    mo = motion(t1)
    st = "arrival_time" if mo.aware else "settling_time"
    os_ = "overshoot_arrived" if mo.aware else "overshoot"
    others = list(CONDITIONS)
    f: list[Finding] = []
    v, cs = _all(ev, "FSFD", [c for c in others if c != "FSFD"], "E_rege", "higher")
    f.append(_finding("FSFD harvests the most energy", v, cs))
    v1, c1 = _all(ev, "FSFD", [c for c in others if c != "FSFD"], st, "higher")
    v2, c2 = _all(ev, "FSFD", [c for c in others if c != "FSFD"], os_, "higher")
    f.append(_finding("FSFD is worst in settling time and overshoot", cmp.combined([v1, v2]), c1 + c2, mo.note))
    a, b = ev.compare("FSVD", "FSFD", st, "lower"), ev.compare("FSVD", "FSFD", os_, "lower")
    f.append(
        _finding(
            "FSVD settles faster and overshoots less than FSFD", cmp.combined([a.verdict, b.verdict]), [a, b], mo.note
        )
    )
    v, cs = _all(ev, "FSVD", [c for c in others if c != "FSVD"], "E_rege", "lower")
    f.append(_finding("FSVD regenerates the least energy", v, cs))
    c = ev.compare("FSVD", "FSFD", "E_in", "lower")
    m = CLOSE * abs(c.mean_b)
    verdict = "fails" if c.high < -m else ("holds" if c.low >= -m else "tie")
    f.append(
        _finding(
            "FSVD's consumption is not clearly lower than FSFD's",
            verdict,
            [c],
            f" (it holds unless FSVD is lower by more than {100 * CLOSE:g} % of FSFD's, wholly)",
        )
    )
    parts = [
        ev.compare("VSFD", "FSVD", st, "lower"),
        ev.compare("VSFD", "FSVD", os_, "lower"),
        ev.compare("VSFD", "FSVD", "E_in", "lower"),
        ev.compare("VSFD", "FSVD", "E_rege", "higher"),
    ]
    f.append(_finding("VSFD beats FSVD on every metric", cmp.combined(x.verdict for x in parts), parts, mo.note))
    v, cs = _all(ev, "VSVD", [c for c in others if c != "VSVD"], "E_in", "lower")
    f.append(_finding("VSVD consumes the least energy", v, cs))
    v, cs = _all(ev, "VSVD", ["VSFD", "FSVD"], "E_rege", "higher")
    f.append(_finding("VSVD regenerates more than VSFD and FSVD", v, cs))
    v1, c1 = _all(ev, "VSVD", [c for c in others if c != "VSVD"], os_, "lower")
    v2, close = _close(ev, "VSVD", "VSFD", st)
    f.append(
        _finding(
            "VSVD has the lowest overshoot, with settling time close to VSFD's",
            cmp.combined([v1, v2]),
            [*c1, close],
            f" (close: within {100 * CLOSE:g} % of VSFD's){mo.note}",
        )
    )
    # The scores and gains, trial by trial (each trial's Table I scored on its own).
    per = ev.per_trial_table()
    axes = analysis.motion_axes(t1, analysis.SIGNED_AXES)
    combined = pd.DataFrame({k: analysis.scores(t, axes).mean(axis=1) for k, t in per.items()}).T
    cs = [
        ev.series("VSVD", c, combined["VSVD"], combined[c], "score", "higher", "combined score (signed)")
        for c in others
        if c != "VSVD"
    ]
    f.append(
        _finding(
            "VSVD has the best combined score",
            cmp.combined(x.verdict for x in cs),
            cs,
            " (each trial's combined score, min–max over the four conditions)",
        )
    )
    gains = pd.DataFrame({k: analysis.relative_gain(t, axes).set_index("vs")["mean"] for k, t in per.items()}).T
    fixed = [c for c in ("FSFD", "FSVD") if c in gains]
    quarter = pd.Series(0.25, index=gains.index)
    cs = [
        ev.series(f"gain over {c}", "25 %", gains[c], quarter, "gain", "higher", "headline", margin=0.0) for c in fixed
    ]
    f.append(
        _finding(
            "VSVD improves on the fixed-stiffness conditions by 25 % or more (paper's headline)",
            cmp.combined(x.verdict for x in cs),
            cs,
            " (VSVD's mean relative gain over the four metrics, per trial)",
        )
    )
    zero = pd.Series(0.0, index=gains.index)
    cs = [
        ev.series(f"gain over {c}", "0", gains[c], zero, "gain", "higher", "headline", margin=0.0)
        for c in gains.columns
    ]
    f.append(
        _finding(
            "VSVD improves on every other condition, VSFD included (paper's headline)",
            cmp.combined(x.verdict for x in cs),
            cs,
        )
    )
    return f


def accounting_table(
    t1: pd.DataFrame,
    signed: pd.DataFrame,
    positive: pd.DataFrame,
    rel: pd.DataFrame,
    rel_pos: pd.DataFrame,
    trials: dict[str, pd.DataFrame] | None = None,
) -> pd.DataFrame:
    """The paper's energy-dependent conclusions, tested under both accountings: the signed
    servo work `E_in` (the paper's) and the positive work `E_in_pos` (what a servo that
    cannot recover energy spends), with the net energy `E_in_pos − E_rege`; each a paired
    per-trial verdict (holds, tie, fails)."""
    if trials is None:
        raise ValueError("the accounting table needs each condition's per-trial table")
    ev = Evidence(trials)
    rows = []

    def claim(text: str, signed_v: str, positive_v: str, evidence: list[cmp.Comparison]) -> None:
        rows.append(
            {
                "claim": text,
                "signed": signed_v,
                "positive": positive_v,
                "evidence": "; ".join(f"{c.a} − {c.b} {c.metric} {c.difference_text(c.unit)}" for c in evidence),
            }
        )

    def least(a: str, metric: str, context: str) -> tuple[str, list[cmp.Comparison]]:
        cs = [ev.compare(a, b, metric, "lower", context) for b in CONDITIONS if b != a]
        return cmp.combined(c.verdict for c in cs), cs

    s_v, s_c = least("VSVD", "E_in", "accounting")
    p_v, p_c = least("VSVD", "E_in_pos", "accounting")
    claim("VSVD consumes the least energy", s_v, p_v, [*s_c, *p_c])

    def not_lower(metric: str) -> tuple[str, cmp.Comparison]:
        c = ev.compare("FSVD", "FSFD", metric, "lower", "accounting")
        m = CLOSE * abs(c.mean_b)
        return ("fails" if c.high < -m else ("holds" if c.low >= -m else "tie")), c

    (sv, sc), (pv, pc) = not_lower("E_in"), not_lower("E_in_pos")
    claim("FSVD's consumption is not clearly lower than FSFD's", sv, pv, [sc, pc])
    sc, pc = (
        ev.compare("VSFD", "FSVD", "E_in", "lower", "accounting"),
        ev.compare("VSFD", "FSVD", "E_in_pos", "lower", "accounting"),
    )
    claim("VSFD consumes less than FSVD", sc.verdict, pc.verdict, [sc, pc])
    pairs = [(v, f) for v in ("VSFD", "VSVD") for f in ("FSFD", "FSVD")]
    s_c = [ev.compare(v, f, "E_in", "lower", "accounting") for v, f in pairs]
    p_c = [ev.compare(v, f, "E_in_pos", "lower", "accounting") for v, f in pairs]
    claim(
        "variable stiffness saves energy over fixed stiffness",
        cmp.combined(c.verdict for c in s_c),
        cmp.combined(c.verdict for c in p_c),
        p_c,
    )
    per = ev.per_trial_table()
    verdicts = []
    evidence = []
    for axes in (analysis.SIGNED_AXES, analysis.POSITIVE_AXES):
        ax = analysis.motion_axes(t1, axes)
        combined = pd.DataFrame({k: analysis.scores(t, ax).mean(axis=1) for k, t in per.items()}).T
        cs = [
            ev.series("VSVD", c, combined["VSVD"], combined[c], "score", "higher", "accounting: combined score")
            for c in CONDITIONS
            if c != "VSVD"
        ]
        verdicts.append(cmp.combined(c.verdict for c in cs))
        evidence += cs
    claim("VSVD has the best combined score", verdicts[0], verdicts[1], evidence[-3:])
    verdicts, evidence = [], []
    for axes in (analysis.SIGNED_AXES, analysis.POSITIVE_AXES):
        ax = analysis.motion_axes(t1, axes)
        gains = pd.DataFrame({k: analysis.relative_gain(t, ax).set_index("vs")["mean"] for k, t in per.items()}).T
        quarter = pd.Series(0.25, index=gains.index)
        cs = [
            ev.series(f"gain over {c}", "25 %", gains[c], quarter, "gain", "higher", "accounting: headline", margin=0.0)
            for c in ("FSFD", "FSVD")
        ]
        verdicts.append(cmp.combined(c.verdict for c in cs))
        evidence += cs
    claim(
        "VSVD improves on the fixed-stiffness conditions by 25 % or more (the headline)",
        verdicts[0],
        verdicts[1],
        evidence,
    )
    net_signed = {c: t.assign(E_signed_net=t["E_in"] - t["E_rege"]) for c, t in ev.trials.items()}
    cs_signed = [
        ev.series(
            "VSVD",
            b,
            _by_trial(net_signed["VSVD"], "E_signed_net"),
            _by_trial(net_signed[b], "E_signed_net"),
            "E_net",
            "lower",
            "accounting: E_in − E_rege",
        )
        for b in CONDITIONS
        if b != "VSVD"
    ]
    p_v, p_c = least("VSVD", "E_net", "accounting")
    claim("VSVD needs the least net energy (E_in_pos − E_rege)", cmp.combined(c.verdict for c in cs_signed), p_v, p_c)
    out = pd.DataFrame(rows)
    out.attrs["comparisons"] = ev.kept
    return out


def _by_trial(t: pd.DataFrame, col: str) -> pd.Series:
    return t.set_index("trial")[col]
