"""Comparisons of two arms (conditions, designs, cost variants) measured on the same
targets: the one statistics layer every finding uses (report, robustness, energy, sweep).

The unit of evidence is the trial. Both arms replay the same trials (the same targets,
drawn once per study), so a comparison is the paired per-trial difference `d = a − b`:
its mean, a 95 % interval and the number of trials. The interval is a seeded BCa bootstrap
over trials (`scipy.stats.bootstrap`) from `BOOTSTRAP_MIN_TRIALS` trials on, and a Student
t interval on the differences below that (a bootstrap of a handful of trials covers too
little; a trial's metrics are means or sums over its movements, close enough to normal for
t). Constant differences (identical arms) have the point itself as their interval.

A claim ("a is lower than b") gets one of three verdicts:

- **tie**: the interval contains zero, or lies inside the practical margin `±margin`
  (differences too small to matter, however certain);
- **holds**: the interval lies on the claimed side of zero, not inside the margin;
- **fails**: it lies on the other side.

The margin of a metric is `max(MARGIN_RELATIVE · |mean of b|, MARGIN_FLOOR[unit])`: 1 %
of the reference, with a floor per unit (1 ms for times, 1 mJ for energies, …) so that a
reference near zero does not make every difference matter.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np
import pandas as pd

from .schema import compact

#: The verdicts, in the order tables list them.
VERDICTS = ("holds", "tie", "fails")
CONFIDENCE = 0.95
#: From this many trials on the interval is a BCa bootstrap; below, a t interval.
BOOTSTRAP_MIN_TRIALS = 10
#: Bootstrap resamples (scipy's default).
RESAMPLES = 9999
#: The practical margin, relative to the reference arm's mean ...
MARGIN_RELATIVE = 0.01
#: ... and its floor per unit: differences below these do not matter in this model.
MARGIN_FLOOR = {
    "s": 1e-3,
    "J": 1e-3,
    "rad": 1e-4,
    "rad²·s": 1e-6,
    "1": 5e-3,  # shares
    "W": 1e-3,
    "N²·s": 1e-3,
    "N²·m²·s": 1e-6,
}

Claim = Literal["lower", "higher"]


@dataclass(frozen=True)
class Comparison:
    """One paired comparison of `metric` between arm `a` and arm `b` over `n` trials:
    `difference` = mean of a − b per trial, `[low, high]` its 95 % interval (`method`),
    the claim that a is `claim` than b, and its verdict."""

    metric: str
    unit: str
    a: str
    b: str
    claim: str
    n: int
    mean_a: float
    mean_b: float
    difference: float
    low: float
    high: float
    margin: float
    method: str
    verdict: str

    @property
    def relative(self) -> float:
        """The difference relative to b's mean (NaN where b's mean is 0)."""
        return self.difference / abs(self.mean_b) if self.mean_b else math.nan

    @property
    def relative_interval(self) -> tuple[float, float]:
        """The interval relative to b's mean (b's mean taken as known)."""
        s = abs(self.mean_b)
        return (self.low / s, self.high / s) if s else (math.nan, math.nan)

    def difference_text(self, unit: str = "", scale: float = 1.0, percent: bool = True) -> str:
        """`−0.23 J [−0.31, −0.15] (−6.1 %)`: the difference and its interval in `unit`
        (values times `scale`), with the relative change."""
        u = f" {unit}" if unit and unit != "1" else ""
        text = f"{_signed(scale * self.difference)}{u} [{_signed(scale * self.low)}, {_signed(scale * self.high)}]"
        rel = self.relative
        if percent and math.isfinite(rel):
            text += f" ({100 * rel:+.1f} %)"
        return text

    def text(self, unit: str = "", scale: float = 1.0, percent: bool = True) -> str:
        """The difference, its interval and the verdict: `a − b = … [… , …] (…, n = 20): holds`."""
        return (
            f"{self.a} − {self.b} = {self.difference_text(unit, scale, percent)}, "
            f"95 % CI, {self.n} trials: **{self.verdict}**"
        )

    @classmethod
    def from_row(cls, row: Any) -> Comparison:
        """A comparison read back from a row of a comparisons table."""
        return cls(
            str(row["metric"]),
            str(row["unit"]),
            str(row["a"]),
            str(row["b"]),
            str(row["claim"]),
            int(row["n"]),
            float(row["mean_a"]),
            float(row["mean_b"]),
            float(row["difference"]),
            float(row["low"]),
            float(row["high"]),
            float(row["margin"]),
            str(row["method"]),
            str(row["verdict"]),
        )

    def row(self, context: str = "") -> dict[str, Any]:
        """As a row of a comparisons table (schema `comparisons.csv`)."""
        lo, hi = self.relative_interval
        return {
            "context": context,
            **asdict(self),
            "relative": self.relative,
            "relative_low": lo,
            "relative_high": hi,
        }


def _signed(x: float) -> str:
    return "—" if not math.isfinite(x) else ("+" if x > 0 else "") + compact(x)


def margin_for(unit: str, reference: float) -> float:
    """The practical margin of a metric in `unit` whose reference mean is `reference`."""
    floor = MARGIN_FLOOR.get(unit, 0.0)
    return max(MARGIN_RELATIVE * abs(reference), floor) if math.isfinite(reference) else floor


def interval(d: np.ndarray, seed: int = 0) -> tuple[float, float, str]:
    """The 95 % interval of the mean of `d` (finite values), and the method's name."""
    n = len(d)
    if n == 0:
        return math.nan, math.nan, "none"
    # Differences equal to round-off (identical arms, a shift by a constant) have no spread
    # to estimate: the interval is the mean itself.
    if np.ptp(d) <= 1e-12 * max(1.0, float(np.max(np.abs(d)))):
        return float(d.mean()), float(d.mean()), "constant"
    if n < 2:
        return -math.inf, math.inf, "none"
    from scipy import stats

    if n < BOOTSTRAP_MIN_TRIALS:
        lo, hi = stats.ttest_1samp(d, 0.0).confidence_interval(CONFIDENCE)
        return float(lo), float(hi), "t"

    def resampled(method: str) -> tuple[float, float]:
        res = stats.bootstrap(
            (d,),
            np.mean,
            confidence_level=CONFIDENCE,
            n_resamples=RESAMPLES,
            method=method,
            rng=np.random.default_rng(seed),
        )
        return float(res.confidence_interval.low), float(res.confidence_interval.high)

    with warnings.catch_warnings():
        # BCa on a few distinct values can be degenerate: scipy warns and gives NaN; the
        # percentile interval stands in then.
        warnings.simplefilter("ignore")
        lo, hi = resampled("BCa")
        if not (math.isfinite(lo) and math.isfinite(hi)):
            lo, hi = resampled("percentile")
            return lo, hi, "bootstrap-percentile"
    return lo, hi, "bootstrap-BCa"


def verdict(low: float, high: float, margin: float, claim: Claim) -> str:
    """holds, fails or tie for the claim that a is `claim` than b, from the interval of
    a − b."""
    if math.isnan(low) or math.isnan(high):
        return "tie"  # no interval: nothing is shown
    if low <= 0.0 <= high or (-margin <= low and high <= margin):
        return "tie"
    below = high < 0.0
    return "holds" if below == (claim == "lower") else "fails"


def paired(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    *,
    metric: str,
    a_name: str,
    b_name: str,
    claim: Claim = "lower",
    unit: str = "",
    margin: float | None = None,
    seed: int = 0,
) -> Comparison:
    """The paired comparison of per-trial values `a` and `b` (the same trials, in the same
    order); trials where either is not finite are left out (and so not counted in `n`)."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"paired values of {metric} need the same trials: {x.shape} against {y.shape}")
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    d = x - y
    mean_a = float(x.mean()) if len(x) else math.nan
    mean_b = float(y.mean()) if len(y) else math.nan
    lo, hi, method = interval(d, seed)
    m = margin_for(unit, mean_b) if margin is None else margin
    return Comparison(
        metric,
        unit,
        a_name,
        b_name,
        claim,
        len(d),
        mean_a,
        mean_b,
        float(d.mean()) if len(d) else math.nan,
        lo,
        hi,
        m,
        method,
        verdict(lo, hi, m, claim) if len(d) else "tie",
    )


def values(trials: pd.DataFrame, metric: str) -> np.ndarray:
    """A per-trial metric of a trials table, in trial order (`E_net` = `E_in_pos − E_rege`)."""
    t = trials.sort_values("trial")
    if metric == "E_net":
        return (t["E_in_pos"] - t["E_rege"]).to_numpy(dtype=float)
    return t[metric].to_numpy(dtype=float)


def between(
    a: pd.DataFrame,
    b: pd.DataFrame,
    metric: str,
    *,
    a_name: str,
    b_name: str,
    claim: Claim = "lower",
    unit: str = "",
    seed: int = 0,
) -> Comparison:
    """`paired` on two trials tables (one arm each), matched by `trial`: trials that only
    one arm has are left out."""
    common = sorted(set(a["trial"]) & set(b["trial"]))
    x = a[a["trial"].isin(common)]
    y = b[b["trial"].isin(common)]
    return paired(
        values(x, metric),
        values(y, metric),
        metric=metric,
        a_name=a_name,
        b_name=b_name,
        claim=claim,
        unit=unit,
        seed=seed,
    )


def frame(rows: Iterable[tuple[str, Comparison]]) -> pd.DataFrame:
    """A comparisons table (schema `comparisons.csv`) from (context, comparison) pairs."""
    from .schema import table

    spec = table("comparisons.csv")
    out = pd.DataFrame([c.row(ctx) for ctx, c in rows], columns=spec.names)
    return spec.empty() if out.empty else out  # typed, so that an empty study's table checks


def crossover(xs: Sequence[float], found: Sequence[Comparison]) -> tuple[float, float, float] | None:
    """Where a paired difference that changes sign along a swept value `xs` (ascending) is
    zero, and the 95 % interval of that place: the zero of the difference and of each end of
    its interval, each interpolated linearly between the two values it crosses between
    (None where the difference does not change sign). An end that never crosses inside the
    range leaves that side of the interval open (±inf)."""

    def zero(values: Sequence[float]) -> float | None:
        for (x0, v0), (x1, v1) in zip(zip(xs, values, strict=True), zip(xs[1:], values[1:], strict=True), strict=False):
            if v0 == 0.0:
                return float(x0)
            if (v0 < 0.0) != (v1 < 0.0):
                return float(x0 + (x1 - x0) * (0.0 - v0) / (v1 - v0))
        return None

    mid = zero([c.difference for c in found])
    if mid is None:
        return None
    a, b = zero([c.high for c in found]), zero([c.low for c in found])
    rising = found[-1].difference > found[0].difference
    lo, hi = (a, b) if rising else (b, a)
    return mid, -math.inf if lo is None else lo, math.inf if hi is None else hi


def combined(verdicts: Iterable[str]) -> str:
    """The verdict of a claim made of several comparisons that must all hold (an ordering:
    "VSVD is the lowest" = VSVD below each other arm): fails if any fails, else a tie if
    any is a tie, else holds."""
    v = list(verdicts)
    if not v:
        return "tie"
    if "fails" in v:
        return "fails"
    return "tie" if "tie" in v else "holds"


def count(verdicts: Iterable[str]) -> dict[str, int]:
    """How many of each verdict (every verdict named, 0 where none)."""
    v = list(verdicts)
    return {k: v.count(k) for k in VERDICTS}


def counted(verdicts: Iterable[str]) -> str:
    """`11 hold, 5 ties, 2 fail`."""
    c = count(verdicts)
    return f"{c['holds']} hold, {c['tie']} {'tie' if c['tie'] == 1 else 'ties'}, {c['fails']} fail"
