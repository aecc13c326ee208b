"""Paired statistics of a planner against a baseline over the same trials.

Pure functions on arrays, used by the report's tables, the claims check and
:func:`trajbench.report.runset.paired_comparison` (which pairs the values of a run set):

- :func:`percent_change`: the per-trial % change ``100 (x - b) / b``;
- :func:`cluster_bootstrap`: the subject-clustered (two-stage) percentile bootstrap of a mean,
  with the two-sided p-value of the same resamples;
- :func:`bootstrap_interval`: a seeded percentile bootstrap interval of a mean (independent
  values, e.g. one value a subject);
- :func:`wilcoxon_signed_rank`: the paired (or one-sample) Wilcoxon signed-rank test
  (``scipy.stats.wilcoxon``), for checks of independent pairs;
- :func:`holm`: Holm's step-down correction of a family of p-values;
- :func:`summarize_change`: all of it for one joint, as a :class:`ChangeSummary`.

The design (``docs/report.md``): trials are nested in subjects, so the unit of inference is the
subject. The interval is the percentile bootstrap of the mean of the per-trial % changes, each
resample drawing the subjects with replacement and then, within each drawn subject, its trials
with replacement (:data:`N_RESAMPLES` resamples, a seed derived from what the interval is
about); the test is that bootstrap's own two-sided p-value, so that the interval excludes 0
exactly when p is below 1 - level (up to the resampling's granularity). With one subject the
first stage is void and the inference is within that subject. Holm's correction runs over a
family the caller names (the report: every comparison of its paired statistics).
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

CHUNK_VALUES = 2_000_000
"""Most resampled values drawn at once by :func:`cluster_bootstrap` (bounds its memory)."""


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
class ClusteredBootstrap:
    """A subject-clustered bootstrap of a mean.

    Attributes:
        ci: the percentile interval (low, high); NaN for fewer than :data:`MIN_PAIRS` values.
        p_value: the two-sided p-value of the mean against 0 from the same resamples,
            ``min(1, 2 min(1 + #{m* <= 0}, 1 + #{m* >= 0}) / (B + 1))``; NaN when untestable.
        n_values: the finite values (trials).
        n_clusters: the subjects they belong to.
    """

    ci: tuple[float, float]
    p_value: float
    n_values: int
    n_clusters: int


def _clustered_means(
    x: NDArray[np.float64], groups: NDArray[np.int64], rng: np.random.Generator, n_resamples: int
) -> NDArray[np.float64]:
    """Two-stage resample means: subjects with replacement, then trials within each drawn
    subject with replacement; each resample's mean is over all its trials.

    Args:
        x: the values, shape (n,), sorted by group.
        groups: each value's group index 0..S-1, shape (n,), non-decreasing.
        rng: the random generator.
        n_resamples: B.

    Returns:
        The B resample means, shape (B,).
    """
    counts = np.bincount(groups)
    n_groups, width = counts.size, int(counts.max())
    table = np.zeros((n_groups, width))
    starts = np.cumsum(counts) - counts
    table[groups, np.arange(x.size) - starts[groups]] = x
    per_chunk = max(1, CHUNK_VALUES // (n_groups * width))
    out = np.empty(n_resamples)
    for lo in range(0, n_resamples, per_chunk):
        b = min(per_chunk, n_resamples - lo)
        chosen = rng.integers(0, n_groups, size=(b, n_groups))
        sizes = counts[chosen]
        picks = (rng.random((b, n_groups, width)) * sizes[..., None]).astype(np.int64)
        drawn = table[chosen[..., None], picks]
        drawn[np.arange(width) >= sizes[..., None]] = 0.0
        out[lo : lo + b] = drawn.sum(axis=(1, 2)) / sizes.sum(axis=1)
    return out


def cluster_bootstrap(
    values: ArrayLike,
    clusters: Sequence[str] | None = None,
    *,
    seed: int = BOOTSTRAP_SEED,
    level: float = CONFIDENCE,
    n_resamples: int = N_RESAMPLES,
) -> ClusteredBootstrap:
    """The subject-clustered percentile bootstrap of a mean and its two-sided p against 0.

    Each resample draws the subjects with replacement, then the trials of each drawn subject
    with replacement; the statistic is the mean over the resample's trials. With every value
    its own cluster it is the ordinary bootstrap; with one cluster, the bootstrap within it.
    The values are put in a canonical order first, so the result does not depend on the order
    they are given in.

    Args:
        values: the per-trial values, shape (n,); NaN values are left out.
        clusters: each value's subject, shape (n,); None: every value its own subject.
        seed: the seed of the resampling (the same seed gives the same result).
        level: the confidence level, in (0, 1).
        n_resamples: number of resamples B.

    Returns:
        The interval, the p-value and the counts.

    Raises:
        InputError: a level outside (0, 1), fewer than one resample, or clusters of another
            length than the values.
    """
    if not 0.0 < level < 1.0:
        raise InputError(f"level must be in (0, 1), got {level!r}", field="level", value=level)
    if n_resamples < 1:
        raise InputError("n_resamples must be >= 1", field="n_resamples", value=n_resamples)
    x = np.asarray(values, dtype=float)
    labels = np.array([str(i) for i in range(x.size)] if clusters is None else list(clusters),
                      dtype=object)  # fmt: skip
    if labels.shape != x.shape:
        raise InputError(
            f"clusters must have shape {x.shape}, got {labels.shape}", field="clusters"
        )
    keep = np.isfinite(x)
    x, labels = x[keep], labels[keep]
    names, groups = np.unique(labels.astype(str), return_inverse=True)
    nan = float("nan")
    if x.size < MIN_PAIRS:
        return ClusteredBootstrap((nan, nan), nan, int(x.size), int(names.size))
    order = np.lexsort((x, groups))
    means = _clustered_means(x[order], groups[order].astype(np.int64),
                             np.random.default_rng(seed), n_resamples)  # fmt: skip
    tail = (1.0 - level) / 2.0
    low, high = np.quantile(means, [tail, 1.0 - tail])
    if np.all(x == x[0]):
        low = high = float(x[0])
    below, above = int(np.count_nonzero(means <= 0.0)), int(np.count_nonzero(means >= 0.0))
    p = min(1.0, 2.0 * (1 + min(below, above)) / (n_resamples + 1))
    return ClusteredBootstrap((float(low), float(high)), p, int(x.size), int(names.size))


def effect_size(pct: ArrayLike) -> float:
    """The standardised mean change d_z: the mean of the per-trial changes over their sample
    SD (ddof 1); NaN for fewer than :data:`MIN_PAIRS` values or a zero SD.

    Args:
        pct: the per-trial changes, shape (n,) (NaN left out).
    """
    p = np.asarray(pct, dtype=float)
    p = p[np.isfinite(p)]
    if p.size < MIN_PAIRS:
        return float("nan")
    sd = float(p.std(ddof=1))
    return float(p.mean()) / sd if sd > 0 else float("nan")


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
        ci: the subject-clustered bootstrap interval of ``mean`` (low, high) [%].
        p_value: the two-sided p-value of ``mean`` against 0 from the same bootstrap.
        p_holm: ``p_value`` after Holm's correction over its family (NaN until corrected).
        subjects: each trial's subject, shape (n,).
        effect_size: d_z, ``mean / sd`` of the per-trial changes (NaN below two trials).
        holm_family: the number of tests in the Holm family (0 until corrected).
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
    subjects: tuple[str, ...] = ()
    effect_size: float = float("nan")
    holm_family: int = 0

    def __post_init__(self) -> None:
        n = len(self.trials)
        if not self.subjects:
            object.__setattr__(self, "subjects", tuple(self.trials))
        if len(self.subjects) != n:
            raise InputError(
                f"subjects must have length {n}, got {len(self.subjects)}",
                field="subjects",
                value=self.joint,
            )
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

    @property
    def n_subjects(self) -> int:
        """Number of subjects the paired trials come from."""
        return len(set(self.subjects))

    @property
    def significant(self) -> bool:
        """True when the Holm-corrected p-value is below :data:`ALPHA`."""
        return bool(np.isfinite(self.p_holm) and self.p_holm < ALPHA)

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
    subjects: Sequence[str] | None = None,
    seed: int = BOOTSTRAP_SEED,
    level: float = CONFIDENCE,
    n_resamples: int = N_RESAMPLES,
) -> ChangeSummary:
    """Per-trial % changes of paired values and their mean, SD, clustered bootstrap interval,
    p-value and effect size.

    Pairs with a NaN value or a zero baseline are left out.

    Args:
        joint: the joint label.
        trials: trial ids, shape (n,).
        values: the planner's values, shape (n,).
        base: the baseline's values, shape (n,).
        subjects: each trial's subject, shape (n,); None: every trial its own subject.
        seed: the bootstrap's seed.
        level: the interval's confidence level.
        n_resamples: bootstrap resamples.
    """
    pct = percent_change(values, base)
    keep = np.isfinite(pct)
    x = np.asarray(values, dtype=float)[keep]
    b = np.asarray(base, dtype=float)[keep]
    return _summary(joint, trials, subjects, keep, x, b, pct[keep], seed, level, n_resamples)


def summarize_pct(
    joint: str,
    trials: Sequence[str],
    pct: ArrayLike,
    *,
    subjects: Sequence[str] | None = None,
    seed: int = BOOTSTRAP_SEED,
    level: float = CONFIDENCE,
    n_resamples: int = N_RESAMPLES,
) -> ChangeSummary:
    """The statistics of per-trial % changes given directly (the mean of the joints). NaN
    values are left out; ``subjects`` as in :func:`summarize_change`."""
    p = np.asarray(pct, dtype=float)
    keep = np.isfinite(p)
    nan = np.full(int(keep.sum()), np.nan)
    return _summary(joint, trials, subjects, keep, nan, nan, p[keep], seed, level, n_resamples)


def _summary(
    joint: str,
    trials: Sequence[str],
    subjects: Sequence[str] | None,
    keep: NDArray[np.bool_],
    x: NDArray[np.float64],
    b: NDArray[np.float64],
    pct: NDArray[np.float64],
    seed: int,
    level: float,
    n_resamples: int,
) -> ChangeSummary:
    every = list(trials) if subjects is None else list(subjects)
    if len(every) != len(trials) or len(trials) != keep.size:
        raise InputError(
            f"trials and subjects must have length {keep.size}, got {len(trials)} and {len(every)}",
            field="subjects",
            value=joint,
        )
    kept = tuple(str(t) for t, k in zip(trials, keep, strict=True) if k)
    who = tuple(str(s) for s, k in zip(every, keep, strict=True) if k)
    boot = cluster_bootstrap(pct, who, seed=seed, level=level, n_resamples=n_resamples)
    n = pct.size
    return ChangeSummary(
        joint=joint,
        trials=kept,
        values=x,
        base=b,
        pct=pct,
        mean=float(pct.mean()) if n else float("nan"),
        sd=float(pct.std(ddof=1)) if n >= MIN_PAIRS else float("nan"),
        ci=boot.ci,
        p_value=boot.p_value,
        subjects=who,
        effect_size=effect_size(pct),
    )


def with_holm(summaries: Sequence[ChangeSummary]) -> list[ChangeSummary]:
    """The summaries with ``p_holm`` set by Holm's correction over them (one family) and
    ``holm_family`` its size (the tests with a p-value)."""
    adjusted = holm([s.p_value for s in summaries])
    m = int(np.count_nonzero(np.isfinite([s.p_value for s in summaries])))
    return [replace(s, p_holm=float(p), holm_family=m if np.isfinite(p) else 0)
            for s, p in zip(summaries, adjusted, strict=True)]  # fmt: skip
