"""Paired statistics of a planner against a baseline over the same trials.

Pure functions on arrays, used by the report's tables, the claims check and
:func:`trajbench.report.runset.paired_comparison` (which pairs the values of a run set):

- :func:`percent_change`: the per-trial % change ``100 (x - b) / b``;
- :func:`bootstrap_interval`: a seeded percentile bootstrap interval of a mean;
- :func:`wilcoxon_signed_rank`: the paired (or one-sample) Wilcoxon signed-rank test
  (``scipy.stats.wilcoxon``);
- :func:`holm`: Holm's step-down correction of a family of p-values;
- :func:`summarize_change`: all of it for one joint, as a :class:`ChangeSummary`.

The choices (``docs/report.md``): the interval is the percentile bootstrap of the mean of the
per-trial % changes (trials resampled with replacement, :data:`N_RESAMPLES` resamples, a fixed
seed); the test is two-sided on the paired metric values, zero differences dropped (Wilcoxon's
rule), the exact null distribution when scipy can use it (fewer than 50 pairs without ties) and
the normal approximation otherwise; Holm's correction runs over the four joints of one planner,
one metric and one source.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajbench.errors import InputError

CONFIDENCE = 0.95
"""Level of the bootstrap interval."""

N_RESAMPLES = 9999
"""Bootstrap resamples of an interval."""

BOOTSTRAP_SEED = 15
"""The default seed of every bootstrap interval (combined with what the interval is about)."""

ALPHA = 0.05
"""Significance level of the Holm-corrected Wilcoxon tests (what the report calls significant)."""

MIN_PAIRS = 2
"""Fewest pairs with which an SD, an interval or a test is computed."""


def percent_change(values: ArrayLike, base: ArrayLike) -> NDArray[np.float64]:
    """The per-trial % change of paired values against a baseline.

    Args:
        values: the planner's values, shape (n,).
        base: the baseline's values of the same trials, shape (n,).

    Returns:
        ``100 (values - base) / base``, shape (n,); NaN where ``base`` is 0 or a value is NaN.

    Raises:
        InputError: arrays of different shapes.
    """
    x = np.asarray(values, dtype=float)
    b = np.asarray(base, dtype=float)
    if x.shape != b.shape:
        raise InputError(
            f"paired values need the same shape, got {x.shape} and {b.shape}", field="values"
        )
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.asarray(100.0 * (x - b) / b, dtype=np.float64)
    out[~np.isfinite(out)] = np.nan
    return out


def derived_seed(seed: int, *about: str) -> int:
    """A seed for one interval: ``seed`` combined with what the interval is about (planner,
    metric, source, joint), so that an interval does not depend on the order of computation."""
    key = zlib.crc32("\x1f".join(about).encode("utf-8"))
    return int(np.random.SeedSequence([int(seed), key]).generate_state(1)[0])


def bootstrap_interval(
    values: ArrayLike,
    *,
    seed: int = BOOTSTRAP_SEED,
    level: float = CONFIDENCE,
    n_resamples: int = N_RESAMPLES,
) -> tuple[float, float]:
    """A percentile bootstrap interval of the mean.

    Args:
        values: the sample, shape (n,); NaN values are left out.
        seed: the seed of the resampling (the same seed gives the same interval).
        level: the confidence level, in (0, 1).
        n_resamples: number of resamples.

    Returns:
        (low, high); (NaN, NaN) for fewer than :data:`MIN_PAIRS` values.

    Raises:
        InputError: a level outside (0, 1) or fewer than one resample.
    """
    if not 0.0 < level < 1.0:
        raise InputError(f"level must be in (0, 1), got {level!r}", field="level", value=level)
    if n_resamples < 1:
        raise InputError("n_resamples must be >= 1", field="n_resamples", value=n_resamples)
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < MIN_PAIRS:
        return float("nan"), float("nan")
    if np.all(x == x[0]):
        return float(x[0]), float(x[0])
    from scipy import stats as sps  # on first use: once the figure workers have started

    result = sps.bootstrap(
        (x,),
        np.mean,
        n_resamples=n_resamples,
        confidence_level=level,
        method="percentile",
        rng=np.random.default_rng(seed),
    )
    ci = result.confidence_interval
    return float(ci.low), float(ci.high)


@dataclass(frozen=True)
class WilcoxonResult:
    """A Wilcoxon signed-rank test.

    Attributes:
        statistic: scipy's statistic (the smaller of the signed-rank sums, two-sided).
        p_value: the two-sided p-value; NaN when untestable.
        n_nonzero: pairs with a non-zero difference (the test's sample size).
    """

    statistic: float
    p_value: float
    n_nonzero: int


def wilcoxon_signed_rank(x: ArrayLike, y: ArrayLike | None = None) -> WilcoxonResult:
    """The two-sided Wilcoxon signed-rank test of paired values (or of one sample against 0).

    Args:
        x: the planner's values, shape (n,).
        y: the baseline's values, shape (n,), or None to test ``x`` against 0.

    Returns:
        The result; p NaN when fewer than one pair differs (or there are NaNs only).
    """
    a = np.asarray(x, dtype=float)
    d = a - np.asarray(y, dtype=float) if y is not None else a
    d = d[np.isfinite(d)]
    nonzero = int(np.count_nonzero(d))
    if nonzero < 1:
        return WilcoxonResult(float("nan"), float("nan"), nonzero)
    from scipy import stats as sps

    res = sps.wilcoxon(d)
    return WilcoxonResult(float(res.statistic), float(res.pvalue), nonzero)


def holm(p_values: Sequence[float] | NDArray[np.float64]) -> NDArray[np.float64]:
    """Holm's step-down correction (family-wise error rate) of a family of p-values.

    The m finite p-values, sorted ascending, are multiplied by m, m - 1, ..., 1; a running
    maximum keeps the order, and values are capped at 1. NaN p-values are not in the family and
    stay NaN.

    Args:
        p_values: the family's p-values, shape (m,).

    Returns:
        The adjusted p-values, shape (m,), in the input order.
    """
    p = np.asarray(p_values, dtype=float)
    out = np.full(p.shape, np.nan)
    finite = np.flatnonzero(np.isfinite(p))
    m = finite.size
    running = 0.0
    for rank, i in enumerate(finite[np.argsort(p[finite], kind="stable")]):
        running = max(running, (m - rank) * p[i])
        out[i] = min(1.0, running)
    return out


@dataclass(frozen=True)
class ChangeSummary:
    """The paired % change of one joint (or of the mean of the joints) over the trials.

    Attributes:
        joint: ``"1".."4"``, ``"all"`` or ``"mean"`` (the mean over the joints of each trial's
            % change).
        trials: the paired trials, shape (n,).
        values: the planner's values, shape (n,), in the metric's SI unit (NaN for ``mean``).
        base: the baseline's values, shape (n,) (NaN for ``mean``).
        pct: the per-trial % change, shape (n,).
        mean: mean of ``pct`` [%].
        sd: sample SD of ``pct`` (ddof 1) [%].
        ci: the bootstrap interval of ``mean`` (low, high) [%].
        p_value: the two-sided Wilcoxon p-value (paired values; ``pct`` against 0 for ``mean``).
        p_holm: ``p_value`` after Holm's correction across the joints (NaN for ``mean``).
    """

    joint: str
    trials: tuple[str, ...]
    values: NDArray[np.float64]
    base: NDArray[np.float64]
    pct: NDArray[np.float64]
    mean: float
    sd: float
    ci: tuple[float, float]
    p_value: float
    p_holm: float = float("nan")

    def __post_init__(self) -> None:
        n = len(self.trials)
        for name in ("values", "base", "pct"):
            arr = np.asarray(getattr(self, name), dtype=float).copy()
            if arr.shape != (n,):
                raise InputError(
                    f"{name} must have shape ({n},), got {arr.shape}", field=name, value=self.joint
                )
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def n(self) -> int:
        """Number of paired trials."""
        return len(self.trials)

    def side_of(self, threshold_pct: float) -> str:
        """Where the interval lies against a threshold [%]: ``below``, ``above``, ``across``
        (it contains the threshold) or ``unknown`` (no interval)."""
        low, high = self.ci
        if not (math.isfinite(low) and math.isfinite(high)):
            return "unknown"
        if high < threshold_pct:
            return "below"
        if low > threshold_pct:
            return "above"
        return "across"


def summarize_change(
    joint: str,
    trials: Sequence[str],
    values: ArrayLike,
    base: ArrayLike,
    *,
    seed: int = BOOTSTRAP_SEED,
    level: float = CONFIDENCE,
    n_resamples: int = N_RESAMPLES,
) -> ChangeSummary:
    """Per-trial % changes of paired values and their mean, SD, interval and Wilcoxon test.

    Pairs with a NaN value or a zero baseline are left out.

    Args:
        joint: the joint label.
        trials: trial ids, shape (n,).
        values: the planner's values, shape (n,).
        base: the baseline's values, shape (n,).
        seed: the bootstrap's seed.
        level: the interval's confidence level.
        n_resamples: bootstrap resamples.
    """
    pct = percent_change(values, base)
    keep = np.isfinite(pct)
    x = np.asarray(values, dtype=float)[keep]
    b = np.asarray(base, dtype=float)[keep]
    kept = tuple(t for t, k in zip(trials, keep, strict=True) if k)
    return _summary(joint, kept, x, b, pct[keep], wilcoxon_signed_rank(x, b), seed, level,
                    n_resamples)  # fmt: skip


def summarize_pct(
    joint: str,
    trials: Sequence[str],
    pct: ArrayLike,
    *,
    seed: int = BOOTSTRAP_SEED,
    level: float = CONFIDENCE,
    n_resamples: int = N_RESAMPLES,
) -> ChangeSummary:
    """The statistics of per-trial % changes given directly (the mean of the joints): the
    Wilcoxon test is one-sample, against 0. NaN values are left out."""
    p = np.asarray(pct, dtype=float)
    keep = np.isfinite(p)
    kept = tuple(t for t, k in zip(trials, keep, strict=True) if k)
    nan = np.full(len(kept), np.nan)
    return _summary(joint, kept, nan, nan, p[keep], wilcoxon_signed_rank(p[keep]), seed, level,
                    n_resamples)  # fmt: skip


def _summary(
    joint: str,
    trials: tuple[str, ...],
    x: NDArray[np.float64],
    b: NDArray[np.float64],
    pct: NDArray[np.float64],
    test: WilcoxonResult,
    seed: int,
    level: float,
    n_resamples: int,
) -> ChangeSummary:
    n = pct.size
    return ChangeSummary(
        joint=joint,
        trials=trials,
        values=x,
        base=b,
        pct=pct,
        mean=float(pct.mean()) if n else float("nan"),
        sd=float(pct.std(ddof=1)) if n >= MIN_PAIRS else float("nan"),
        ci=bootstrap_interval(pct, seed=seed, level=level, n_resamples=n_resamples),
        p_value=test.p_value,
    )


def with_holm(summaries: Sequence[ChangeSummary]) -> list[ChangeSummary]:
    """The summaries with ``p_holm`` set by Holm's correction over them (one family)."""
    adjusted = holm([s.p_value for s in summaries])
    return [replace(s, p_holm=float(p)) for s, p in zip(summaries, adjusted, strict=True)]
