"""The statistics layer (regendamp.comparisons): paired per-trial differences, their 95 %
interval and the holds / tie / fails verdict, on cases whose answer is known."""

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from regendamp import comparisons as cmp


def _trials(values):
    return pd.DataFrame({"trial": range(len(values)), "E_in_pos": values, "E_rege": np.zeros(len(values))})


def test_two_identical_arms_are_a_tie_with_a_zero_interval():
    a = np.random.default_rng(0).normal(3.0, 0.5, 20)
    c = cmp.paired(a, a.copy(), metric="E_in", a_name="A", b_name="B", unit="J")
    assert (c.difference, c.low, c.high, c.method, c.verdict) == (0.0, 0.0, 0.0, "constant", "tie")


def test_a_shifted_copy_holds_with_the_shift_as_its_interval():
    a = np.random.default_rng(1).normal(3.0, 0.5, 20)
    c = cmp.paired(a - 0.2, a, metric="E_in", a_name="A", b_name="B", unit="J")
    assert c.difference == pytest.approx(-0.2) and c.low == pytest.approx(-0.2) and c.high == pytest.approx(-0.2)
    assert c.verdict == "holds"
    # The same claim the other way round fails.
    assert cmp.paired(a - 0.2, a, metric="E_in", a_name="A", b_name="B", claim="higher", unit="J").verdict == "fails"


def test_a_noisy_shift_is_found_by_a_seeded_bootstrap_whose_interval_covers_it():
    rng = np.random.default_rng(2)
    b = rng.normal(3.0, 0.5, 25)
    a = b - 0.1 + rng.normal(0.0, 0.02, 25)  # paired noise far below the spread between trials
    c = cmp.paired(a, b, metric="E_in", a_name="A", b_name="B", unit="J", seed=7)
    assert c.method == "bootstrap-BCa" and c.n == 25
    assert c.low < -0.1 < c.high and c.high < 0 and c.verdict == "holds"
    # Seeded: the same interval every time; the unpaired spread would have hidden the shift.
    again = cmp.paired(a, b, metric="E_in", a_name="A", b_name="B", unit="J", seed=7)
    assert (again.low, again.high) == (c.low, c.high)
    unpaired = stats.ttest_ind(a, b)
    assert unpaired.pvalue > 0.05


def test_few_trials_get_the_t_interval_of_the_differences():
    rng = np.random.default_rng(3)
    a, b = rng.normal(1.0, 0.1, 4), rng.normal(1.0, 0.1, 4)
    c = cmp.paired(a, b, metric="E_in", a_name="A", b_name="B", unit="J")
    lo, hi = stats.ttest_rel(a, b).confidence_interval(0.95)
    assert c.method == "t" and (c.low, c.high) == pytest.approx((lo, hi))


def test_a_certain_difference_inside_the_practical_margin_is_a_tie():
    b = np.linspace(1.0, 2.0, 12)
    c = cmp.paired(b - 0.001, b, metric="E_in", a_name="A", b_name="B", unit="J")
    assert c.high < 0 and c.margin == pytest.approx(0.01 * b.mean()) and c.verdict == "tie"


def test_an_interval_containing_zero_is_a_tie_and_orderings_count_ties_apart():
    rng = np.random.default_rng(4)
    a, b = rng.normal(1.0, 0.3, 15), rng.normal(1.0, 0.3, 15)
    assert cmp.paired(a, b, metric="x", a_name="A", b_name="B").verdict == "tie"
    assert cmp.combined(["holds", "holds"]) == "holds"
    assert cmp.combined(["holds", "tie"]) == "tie"
    assert cmp.combined(["tie", "fails", "holds"]) == "fails"
    assert cmp.count(["holds", "tie", "tie", "fails"]) == {"holds": 1, "tie": 2, "fails": 1}
    assert cmp.counted(["holds", "tie", "tie", "fails"]) == "1 hold, 2 ties, 1 fail"


def test_trials_pair_by_their_index_and_non_finite_trials_are_left_out():
    a = _trials([1.0, 2.0, 3.0, np.nan])
    b = _trials([1.5, 2.5, 3.5, 4.5]).iloc[::-1]  # another order: paired by `trial`, not by row
    c = cmp.between(a, b, "E_net", a_name="A", b_name="B", unit="J")
    assert c.n == 3 and c.difference == pytest.approx(-0.5) and c.method == "constant" and c.verdict == "holds"
    with pytest.raises(ValueError, match="same trials"):
        cmp.paired([1.0, 2.0], [1.0], metric="x", a_name="A", b_name="B")


def test_a_comparisons_table_has_the_schema_columns_and_units():
    c = cmp.paired([1.0, 2.0, 3.0], [2.0, 3.1, 4.0], metric="E_net", a_name="A", b_name="B", unit="J")
    t = cmp.frame([("nominal/open", c)])
    from regendamp import schema

    assert list(t.columns) == schema.table("comparisons.csv").names
    assert t.loc[0, "context"] == "nominal/open" and t.loc[0, "verdict"] == c.verdict
    assert schema.table("robustness_comparisons.csv").names == schema.table("comparisons.csv").names
    assert "[" in c.text("J") and c.text("J").endswith(f"**{c.verdict}**")


def test_a_crossover_is_interpolated_with_its_interval():
    def c(d, lo, hi):
        return cmp.Comparison("E_net", "J", "a", "b", "lower", 20, 1.0, 1.0, d, lo, hi, 0.01, "t", "tie")

    found = [c(-0.70, -0.75, -0.65), c(-0.14, -0.18, -0.11), c(0.10, 0.08, 0.13), c(0.32, 0.30, 0.34)]
    mid, lo, hi = cmp.crossover([0.0, 2.0, 3.0, 4.0], found)
    assert mid == pytest.approx(2.0 + 0.14 / 0.24) and lo == pytest.approx(2.0 + 0.11 / 0.24)
    assert hi == pytest.approx(2.0 + 0.18 / 0.26) and lo < mid < hi
    assert cmp.crossover([0.0, 1.0], [c(-1.0, -1.1, -0.9), c(-0.5, -0.6, -0.4)]) is None
    # Falling through zero: the interval's ends swap.
    down = [c(-x.difference, -x.high, -x.low) for x in found]
    assert cmp.crossover([0.0, 2.0, 3.0, 4.0], down) == pytest.approx((mid, lo, hi))
