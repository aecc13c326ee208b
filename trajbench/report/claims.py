"""The claims check: the paper's headline reductions against ``quintic`` beside what this run
measured for ``ppo``, each stated as held, not held, undecided or not measured.

The measured value is the mean over the trials of the run set of each trial's mean over J1..J4
of the % change (``ppo`` vs ``quintic``, paired per trial), with its bootstrap interval
(:mod:`trajbench.report.runset`). A reduction claim is *held* when the whole interval lies at or
below the paper's figure (this run shows at least the claimed reduction), *not held* when the
whole interval lies above it, and *undecided* when the interval contains it. It is *not
measured* without a common trial of both planners.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trajbench.report.data import BASELINE_PLANNER, PAPER_PLANNER
from trajbench.report.paper import HEADLINE_CLAIMS, HEADLINE_SOURCE, HeadlineClaim
from trajbench.report.stats import CONFIDENCE
from trajbench.report.tables import Comparisons, Table, fmt_ci, fmt_pct, paper_pct

HELD = "held"
NOT_HELD = "not held"
UNDECIDED = "undecided"
NOT_MEASURED = "not measured"


@dataclass(frozen=True)
class ClaimResult:
    """A headline claim and what this run measured.

    Attributes:
        claim: the paper's claim.
        per_joint_pct: measured mean % change of J1..J4, shape (4,) (NaN where not measured).
        mean_pct: the mean over the trials of each trial's mean over the joints (NaN when not
            measured).
        ci: the bootstrap interval of ``mean_pct`` (low, high) [%].
        n_trials: the paired trials.
        verdict: ``held``, ``not held``, ``undecided`` or ``not measured``.
    """

    claim: HeadlineClaim
    per_joint_pct: np.ndarray
    mean_pct: float
    ci: tuple[float, float]
    n_trials: int
    verdict: str


def verdict(ci: tuple[float, float], paper_pct: float) -> str:
    """The verdict on a reduction claim from the interval of the measured change.

    Args:
        ci: the bootstrap interval (low, high) of the measured mean % change (NaN: not
            measured).
        paper_pct: the paper's % change (negative for a reduction).

    Returns:
        ``held`` when ``high <= paper``, ``not held`` when ``low > paper``, ``undecided`` when
        the interval contains the paper's figure, ``not measured`` without an interval.
    """
    low, high = ci
    if not (np.isfinite(low) and np.isfinite(high)):
        return NOT_MEASURED
    if high <= paper_pct:
        return HELD
    if low > paper_pct:
        return NOT_HELD
    return UNDECIDED


def check_claims(comparisons: Comparisons) -> list[ClaimResult]:
    """Every headline claim checked against this run's paired ``ppo`` vs ``quintic``."""
    results = []
    for claim in HEADLINE_CLAIMS:
        c = comparisons.get(PAPER_PLANNER, claim.metric)
        if c is None or c.mean is None or comparisons.baseline != BASELINE_PLANNER:
            nan = float("nan")
            results.append(ClaimResult(claim, np.full(4, np.nan), nan, (nan, nan), 0,
                                       NOT_MEASURED))  # fmt: skip
            continue
        per_joint = np.array([s.mean for s in c.joints])
        results.append(ClaimResult(claim, per_joint, c.mean.mean, c.mean.ci, c.mean.n,
                                   verdict(c.mean.ci, claim.change_pct)))  # fmt: skip
    return results


def claims_table(results: list[ClaimResult], comparisons: Comparisons) -> Table:
    """The claims check as a table."""
    rows = tuple(
        (
            r.claim.quantity,
            paper_pct(r.claim.change_pct),
            fmt_pct(r.mean_pct),
            fmt_ci(r.ci),
            str(r.n_trials),
            *(fmt_pct(v) for v in r.per_joint_pct),
            r.verdict,
        )
        for r in results
    )
    labels = comparisons.run_set.labels
    missing = [p for p in (PAPER_PLANNER, BASELINE_PLANNER) if p not in labels]
    note = (
        f"Paper: {HEADLINE_SOURCE}. Measured: {PAPER_PLANNER} vs {BASELINE_PLANNER} on the trials"
        " of the run set, paired per trial: the mean over the trials of each trial's mean % change"
        f" over the four joints, with its {CONFIDENCE:.0%} bootstrap interval, and the mean %"
        " change per joint. Held: the whole interval at or below the paper's figure; not held:"
        " the whole interval above it; undecided: the interval contains it."
        f" {comparisons.run_set.describe()}"
    )
    if missing:
        note += f" Not measured: the comparison has no runs of {' or '.join(missing)}."
    return Table(
        title="Claims check: the paper's headline reductions",
        columns=(
            "claim",
            "paper, mean of joints [%]",
            "measured, mean of joints [%]",
            f"{CONFIDENCE:.0%} interval [%]",
            "trials",
            "J1 [%]",
            "J2 [%]",
            "J3 [%]",
            "J4 [%]",
            "verdict",
        ),
        rows=rows,
        note=note,
        id="table-claims",
        row_classes=tuple(r.verdict.replace(" ", "-") for r in results),
    )
