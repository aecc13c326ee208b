"""The paper's own figures that the report sets beside this run's.

Xu et al., "Rehabilitation robot trajectory planning method for upper limb based on healthy limb
motion using multi-objective constrained reinforcement learning", Int. J. Simul. Multidisci. Des.
Optim. 17, 1 (2026), DOI 10.1051/smdo/2025034.

The three headline reductions below are the paper's average reduction over the joints, PPO
against the fifth-order polynomial, as its section 4 states them below Tables 2 and 3. Its
per-joint values (Tables 2 and 3) and its Table 4 are not read into the report's tables here.
"""

from __future__ import annotations

from dataclasses import dataclass

PAPER_CITATION = (
    "Xu et al., Int. J. Simul. Multidisci. Des. Optim. 17, 1 (2026), DOI 10.1051/smdo/2025034"
)

HEADLINE_SOURCE = (
    "the paper's headline reductions, the average over the joints of PPO against the fifth-order"
    " polynomial as its section 4 states them"
)

PER_JOINT_NOTE = (
    "The paper's per-joint values (Tables 2/3) are not read into this table; only its stated"
    " average reductions are shown."
)


@dataclass(frozen=True)
class HeadlineClaim:
    """One of the paper's headline reductions.

    Attributes:
        metric: the stored metric it is about (``std_jerk``).
        quantity: what it is, in words.
        change_pct: the paper's average % change over the joints, PPO vs quintic (negative: a
            reduction).
    """

    metric: str
    quantity: str
    change_pct: float


JERK_SD_CHANGE_PCT = -70.65
"""Jerk SD, average over the joints, PPO vs fifth-order polynomial [%] (section 4)."""

ANGLE_SD_CHANGE_PCT = -58.1
"""Angle SD, average over the joints, PPO vs fifth-order polynomial [%] (section 4)."""

VELOCITY_SD_CHANGE_PCT = -70.35
"""Velocity SD, average over the joints, PPO vs fifth-order polynomial [%] (section 4)."""

HEADLINE_CLAIMS: tuple[HeadlineClaim, ...] = (
    HeadlineClaim("std_jerk", "jerk SD", JERK_SD_CHANGE_PCT),
    HeadlineClaim("std_q", "angle SD", ANGLE_SD_CHANGE_PCT),
    HeadlineClaim("std_qd", "velocity SD", VELOCITY_SD_CHANGE_PCT),
)
"""The paper's headline reductions, in the order the paper gives them."""


def headline(metric: str) -> HeadlineClaim | None:
    """The paper's headline claim about a metric, or None (e.g. acceleration SD has none)."""
    return next((c for c in HEADLINE_CLAIMS if c.metric == metric), None)
