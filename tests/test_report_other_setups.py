"""The report on set-ups other than the paper's (issue #18): another damper motor, and a link
heavier than planned played open loop. Whatever the numbers, it prints no `nan` and no
`0.000 ± 0.000`, counts the plans that did not converge, and never calls a link that stopped
short of its target fast."""

import re

import pandas as pd
import pytest
from typer.testing import CliRunner

from regendamp.cli import app

runner = CliRunner()
SETUPS = {
    # Another motor: FSFD's fixed damping then stops every movement short of its target.
    "motor": "[reach.damper.circuit]\nk_t = 0.030\nr_m = 12.0\nn_d = 60.0\n",
    # A link 25 % heavier than the plans assume: the variable-stiffness plans stall short.
    "heavy": "[reach.execution.plant]\ninertia = 0.0045\n",
}


@pytest.fixture(scope="module", params=sorted(SETUPS))
def report(request, tmp_path_factory):
    d = tmp_path_factory.mktemp(request.param)
    (d / "report.toml").write_text(SETUPS[request.param])
    out = d / "out"
    r = runner.invoke(
        app, ["report", "--config", str(d / "report.toml"), "--trials", "2", "--targets", "5", "--out", str(out)]
    )
    assert r.exit_code == 0, r.output
    return request.param, out, (out / "report.md").read_text()


def test_no_number_prints_as_nan_or_a_zero_spread_of_zeros(report):
    _, _, text = report
    assert not re.search(r"\bnan\b", text, re.IGNORECASE)
    assert not re.search(r"\binf\b", text, re.IGNORECASE)
    assert "0.000 ± 0.000" not in text


def test_the_plans_are_accounted_for(report):
    _, out, text = report
    bad = sum(
        int((~pd.read_csv(out / f"reach_{c}_movements.csv")["status"].isin(("converged", "nothing_to_optimise"))).sum())
        for c in ("FSFD", "FSVD", "VSFD", "VSVD")
    )
    if bad:
        assert "**Plans that did not converge:**" in text
    else:
        assert "Every plan converged" in text


def test_a_stall_is_not_arrival_and_not_fast(report):
    name, out, text = report
    arrived_any_miss = False
    for c in ("FSFD", "FSVD", "VSFD", "VSVD"):
        m = pd.read_csv(out / f"reach_{c}_movements.csv")
        short = (m["final_error"] > m["arrival_band"]) & m["settled"]
        # The paper's test may call a stall settled; the band measure never does.
        assert not m.loc[short, "arrived"].any()
        assert m.loc[~m["arrived"], "overshoot_arrived"].isna().all()
        arrived_any_miss |= not m["arrived"].all()
    assert arrived_any_miss, f"{name}: the set-up was chosen because some condition misses its targets"
    assert "**Arrival.** Movements that never reach" in text
    # The findings that compare settling use the arrival time, and say so.
    worst = next(line for line in text.splitlines() if line.startswith("- FSFD is worst in settling time"))
    assert "position-aware" in worst and " s [" in worst
    compared = pd.read_csv(out / "comparisons.csv")
    rows = compared[compared["context"] == "Table I: FSFD is worst in settling time and overshoot"]
    assert set(rows["metric"]) == {"arrival_time", "overshoot_arrived"}
    if name == "heavy":
        m = pd.read_csv(out / "reach_VSVD_movements.csv")
        assert m["settled"].any() and not m["arrived"].any()  # stalls the paper's test calls settled
        line = next(x for x in text.splitlines() if x.startswith("- VSVD has the lowest overshoot"))
        assert "— reproduced" not in line and ("**not reproduced**" in line or "**tie**" in line)
