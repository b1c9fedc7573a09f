"""The report's findings as data: each claim of the paper, whether the model reproduces
it, and the numbers that say so — computed from Table I, the scores, the circuit test and
the pendulum study. No text layout here (see `render`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd

from .. import schema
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


#: Overshoot in prose: one scale for every number, the paper's (1e-2 rad²·s, three decimals).
OVERSHOOT_UNIT = "× 1e-2 rad²·s"


def _os(x: float) -> str:
    """An overshoot (already in 1e-2 rad²·s) as every finding writes it: `0.822`, `0.009`."""
    return "—" if x is None or not math.isfinite(float(x)) else f"{float(x):.3f}"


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


def _argmin(s: pd.Series) -> str:
    v = s.dropna()
    return str(v.idxmin()) if len(v) else "—"


def _argmax(s: pd.Series) -> str:
    v = s.dropna()
    return str(v.idxmax()) if len(v) else "—"


def reach_findings(t1: pd.DataFrame, scores: pd.DataFrame, rel: pd.DataFrame) -> list[Finding]:
    """The paper's claims about Table I, tested on the paper's (signed) accounting; the
    claims about settling and overshoot on the measures of `motion` (said when they are
    the position-aware ones)."""
    mo = motion(t1)
    st, os_ = mo.settling, mo.overshoot
    ein, er = t1["E_in_mean"], t1["E_rege_mean"]
    comb = scores.mean(axis=1)

    def lt(a: float, b: float) -> bool:
        return bool(math.isfinite(a) and math.isfinite(b) and a < b)

    f = [
        Finding(
            "FSFD harvests the most energy",
            bool(_argmax(er) == "FSFD"),
            "E_rege: " + ", ".join(f"{c} {_n(er[c], 'J')}" for c in er.index) + ".",
        ),
        Finding(
            "FSFD is worst in settling time and overshoot",
            bool(_argmax(st) == "FSFD" and _argmax(os_) == "FSFD"),
            f"{mo.words} max at {_argmax(st)} ({_n(st.max(), 's')}), "
            f"overshoot max at {_argmax(os_)} ({_os(os_.max())} {OVERSHOOT_UNIT}){mo.note}.",
        ),
        Finding(
            "FSVD settles faster and overshoots less than FSFD",
            lt(st["FSVD"], st["FSFD"]) and lt(os_["FSVD"], os_["FSFD"]),
            f"{mo.words} {_n(st['FSVD'])} vs {_n(st['FSFD'], 's')}; "
            f"overshoot {_os(os_['FSVD'])} vs {_os(os_['FSFD'])} ({OVERSHOOT_UNIT}){mo.note}.",
        ),
        Finding(
            "FSVD regenerates the least energy",
            bool(_argmin(er) == "FSVD"),
            f"minimum E_rege at {_argmin(er)} ({_n(er.min(), 'J')}).",
        ),
        Finding(
            "FSVD's consumption is not clearly lower than FSFD's",
            bool(abs(ein["FSVD"] - ein["FSFD"]) < 0.1 * abs(ein["FSFD"])),
            f"E_in {_n(ein['FSVD'])} vs {_n(ein['FSFD'], 'J')} ({100 * (ein['FSVD'] / ein['FSFD'] - 1):+.1f} %).",
        ),
        Finding(
            "VSFD beats FSVD on every metric",
            lt(st["VSFD"], st["FSVD"])
            and lt(os_["VSFD"], os_["FSVD"])
            and lt(ein["VSFD"], ein["FSVD"])
            and lt(er["FSVD"], er["VSFD"]),
            f"{mo.words} {_n(st['VSFD'])}/{_n(st['FSVD'], 's')}, "
            f"overshoot {_os(os_['VSFD'])}/{_os(os_['FSVD'])} ({OVERSHOOT_UNIT}), "
            f"E_in {_n(ein['VSFD'])}/{_n(ein['FSVD'], 'J')}, E_rege {_n(er['VSFD'])}/{_n(er['FSVD'], 'J')}{mo.note}.",
        ),
        Finding(
            "VSVD consumes the least energy",
            bool(_argmin(ein) == "VSVD"),
            "E_in: " + ", ".join(f"{c} {_n(ein[c], 'J')}" for c in ein.index) + ".",
        ),
        Finding(
            "VSVD regenerates more than VSFD and FSVD",
            lt(er["VSFD"], er["VSVD"]) and lt(er["FSVD"], er["VSVD"]),
            f"E_rege VSVD {_n(er['VSVD'])}, VSFD {_n(er['VSFD'])}, FSVD {_n(er['FSVD'], 'J')}.",
        ),
        Finding(
            "VSVD has the lowest overshoot, with settling time close to VSFD's",
            bool(_argmin(os_) == "VSVD" and abs(st["VSVD"] - st["VSFD"]) < 0.1 * st["VSFD"]),
            f"overshoot min at {_argmin(os_)} ({_os(os_.min())} {OVERSHOOT_UNIT}); "
            f"{mo.words} VSVD {_n(st['VSVD'])} vs VSFD {_n(st['VSFD'], 's')}{mo.note}.",
        ),
        Finding(
            "VSVD has the best combined score",
            bool(_argmax(comb) == "VSVD"),
            "combined: " + ", ".join(f"{c} {comb[c]:.2f}" for c in comb.index) + ".",
        ),
    ]
    r = rel.set_index("vs")["mean"]
    gains = ", ".join(f"{c} {100 * r[c]:+.1f} %" for c in r.index)
    fixed_stiffness = [c for c in ("FSFD", "FSVD") if c in r.index]
    f.append(
        Finding(
            "VSVD improves on the fixed-stiffness conditions by 25 % or more (paper's headline)",
            bool(min(r[c] for c in fixed_stiffness) >= 0.25),
            f"mean relative gain of VSVD over the four metrics: {gains}.",
        )
    )
    f.append(
        Finding(
            "VSVD improves on every other condition, VSFD included (paper's headline)",
            bool(r.min() > 0),
            f"smallest mean relative gain: {r.idxmin()} {100 * r.min():+.1f} %.",
        )
    )
    return f


def accounting_table(
    t1: pd.DataFrame, signed: pd.DataFrame, positive: pd.DataFrame, rel: pd.DataFrame, rel_pos: pd.DataFrame
) -> pd.DataFrame:
    """The paper's energy-dependent conclusions, tested under both accountings: the signed
    servo work `E_in` (the paper's) and the positive work `E_in_pos` (what a servo that
    cannot recover energy spends), with the net energy `E_in_pos − E_rege`."""
    rows = []

    def claim(text: str, signed_holds: bool, positive_holds: bool, evidence: str) -> None:
        rows.append(
            {"claim": text, "signed": bool(signed_holds), "positive": bool(positive_holds), "evidence": evidence}
        )

    ein, epos, enet = t1["E_in_mean"], t1["E_in_pos_mean"], t1["E_net_mean"]
    claim(
        "VSVD consumes the least energy",
        ein.idxmin() == "VSVD",
        epos.idxmin() == "VSVD",
        f"least E_in: {ein.idxmin()} ({ein.min():.2f} J); least E_in_pos: {epos.idxmin()} ({epos.min():.2f} J)",
    )
    claim(
        "FSVD's consumption is not clearly lower than FSFD's",
        abs(ein["FSVD"] - ein["FSFD"]) < 0.1 * ein["FSFD"],
        abs(epos["FSVD"] - epos["FSFD"]) < 0.1 * epos["FSFD"],
        f"FSVD/FSFD: E_in {ein['FSVD']:.2f}/{ein['FSFD']:.2f} J, E_in_pos {epos['FSVD']:.2f}/{epos['FSFD']:.2f} J",
    )
    claim(
        "VSFD consumes less than FSVD",
        ein["VSFD"] < ein["FSVD"],
        epos["VSFD"] < epos["FSVD"],
        f"VSFD/FSVD: E_in {ein['VSFD']:.2f}/{ein['FSVD']:.2f} J, E_in_pos {epos['VSFD']:.2f}/{epos['FSVD']:.2f} J",
    )
    vs, fs = epos[["VSFD", "VSVD"]], epos[["FSFD", "FSVD"]]
    claim(
        "variable stiffness saves energy over fixed stiffness",
        max(ein["VSFD"], ein["VSVD"]) < min(ein["FSFD"], ein["FSVD"]),
        vs.max() < fs.min(),
        f"E_in_pos VSFD/VSVD {vs['VSFD']:.2f}/{vs['VSVD']:.2f} J vs FSFD/FSVD {fs['FSFD']:.2f}/{fs['FSVD']:.2f} J "
        f"(×{vs.min() / epos['FSFD']:.2f}–{vs.max() / epos['FSFD']:.2f} of FSFD)",
    )
    sc, pc = signed.mean(axis=1), positive.mean(axis=1)
    claim(
        "VSVD has the best combined score",
        sc.idxmax() == "VSVD",
        pc.idxmax() == "VSVD",
        f"best combined: {sc.idxmax()} ({sc.max():.2f}) signed, {pc.idxmax()} ({pc.max():.2f}) positive",
    )
    r, rp = rel.set_index("vs")["mean"], rel_pos.set_index("vs")["mean"]
    fixed = [c for c in ("FSFD", "FSVD") if c in r.index]
    claim(
        "VSVD improves on the fixed-stiffness conditions by 25 % or more (the headline)",
        min(r[c] for c in fixed) >= 0.25,
        min(rp[c] for c in fixed) >= 0.25,
        "mean relative gain over " + ", ".join(f"{c}: {100 * r[c]:+.0f} % / {100 * rp[c]:+.0f} %" for c in fixed),
    )
    claim(
        "VSVD needs the least net energy (E_in_pos − E_rege)",
        (ein - t1["E_rege_mean"]).idxmin() == "VSVD",
        enet.idxmin() == "VSVD",
        "E_in_pos − E_rege: " + ", ".join(f"{c} {enet[c]:.2f} J" for c in enet.index),
    )
    return pd.DataFrame(rows)
