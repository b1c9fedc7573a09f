"""The report's findings as data: each claim of the paper, whether the model reproduces
it, and the numbers that say so — computed from Table I, the scores, the circuit test and
the pendulum study. No text layout here (see `render`)."""

from __future__ import annotations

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


def reach_findings(t1: pd.DataFrame, scores: pd.DataFrame, rel: pd.DataFrame) -> list[Finding]:
    """The paper's claims about Table I, tested on the paper's (signed) accounting."""
    st, ein, er = (t1[f"{c}_mean"] for c in ("settling_time", "E_in", "E_rege"))
    os_ = 100.0 * t1["overshoot_mean"]  # as the paper prints it, 1e-2 rad²·s
    comb = scores.mean(axis=1)
    f = [
        Finding(
            "FSFD harvests the most energy",
            bool(er.idxmax() == "FSFD"),
            "E_rege: " + ", ".join(f"{c} {er[c]:.3f} J" for c in er.index) + ".",
        ),
        Finding(
            "FSFD is worst in settling time and overshoot",
            bool(st.idxmax() == "FSFD" and os_.idxmax() == "FSFD"),
            f"settling max at {st.idxmax()} ({st.max():.3f} s), "
            f"overshoot max at {os_.idxmax()} ({os_.max():.3f}e-2 rad² s).",
        ),
        Finding(
            "FSVD settles faster and overshoots less than FSFD",
            bool(st["FSVD"] < st["FSFD"] and os_["FSVD"] < os_["FSFD"]),
            f"settling {st['FSVD']:.3f} vs {st['FSFD']:.3f} s; "
            f"overshoot {os_['FSVD']:.3f} vs {os_['FSFD']:.3f}e-2 rad² s.",
        ),
        Finding(
            "FSVD regenerates the least energy",
            bool(er.idxmin() == "FSVD"),
            f"minimum E_rege at {er.idxmin()} ({er.min():.3f} J).",
        ),
        Finding(
            "FSVD's consumption is not clearly lower than FSFD's",
            bool(abs(ein["FSVD"] - ein["FSFD"]) < 0.1 * ein["FSFD"]),
            f"E_in {ein['FSVD']:.3f} vs {ein['FSFD']:.3f} J ({100 * (ein['FSVD'] / ein['FSFD'] - 1):+.1f} %).",
        ),
        Finding(
            "VSFD beats FSVD on every metric",
            bool(
                st["VSFD"] < st["FSVD"]
                and os_["VSFD"] < os_["FSVD"]
                and ein["VSFD"] < ein["FSVD"]
                and er["VSFD"] > er["FSVD"]
            ),
            f"settling {st['VSFD']:.3f}/{st['FSVD']:.3f} s, overshoot {os_['VSFD']:.3f}/{os_['FSVD']:.3f}, "
            f"E_in {ein['VSFD']:.3f}/{ein['FSVD']:.3f} J, E_rege {er['VSFD']:.3f}/{er['FSVD']:.3f} J.",
        ),
        Finding(
            "VSVD consumes the least energy",
            bool(ein.idxmin() == "VSVD"),
            "E_in: " + ", ".join(f"{c} {ein[c]:.3f} J" for c in ein.index) + ".",
        ),
        Finding(
            "VSVD regenerates more than VSFD and FSVD",
            bool(er["VSVD"] > er["VSFD"] and er["VSVD"] > er["FSVD"]),
            f"E_rege VSVD {er['VSVD']:.3f}, VSFD {er['VSFD']:.3f}, FSVD {er['FSVD']:.3f} J.",
        ),
        Finding(
            "VSVD has the lowest overshoot, with settling time close to VSFD's",
            bool(os_.idxmin() == "VSVD" and abs(st["VSVD"] - st["VSFD"]) < 0.1 * st["VSFD"]),
            f"overshoot min at {os_.idxmin()} ({os_.min():.4f}e-2 rad² s); "
            f"settling VSVD {st['VSVD']:.3f} vs VSFD {st['VSFD']:.3f} s.",
        ),
        Finding(
            "VSVD has the best combined score",
            bool(comb.idxmax() == "VSVD"),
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
