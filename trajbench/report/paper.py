"""The paper's own figures that the report sets beside this run's, as printed.

Xu et al., "Rehabilitation robot trajectory planning method for upper limb based on healthy limb
motion using multi-objective constrained reinforcement learning", Int. J. Simul. Multidisci. Des.
Optim. 17, 1 (2026), DOI 10.1051/smdo/2025034 (full text: ``docs/paper_notes.md``).

- **Table 2**: per joint, the standard deviation of the angle [rad], angular velocity [rad/s],
  acceleration [rad/s^2] and jerk [rad/s^3] of the trajectory the PPO method learned;
- **Table 3**: the same of the fifth-order polynomial interpolation (the baseline);
- **Table 4**: the reward ablation in four stages, with the final average reward, the jerk SD of
  joint 3 [rad/s^3] and the average tracking RMSE [rad];
- section 4, below Tables 2/3: the three headline reductions the text states as the average over
  the joints (jerk SD -70.65 %, angle SD -58.1 %, velocity SD -70.35 %).

The text's jerk figure does not follow from its own tables: the mean over the joints of the
per-joint changes of Tables 2/3 is -72.3 %. Both are kept (:attr:`HeadlineClaim.change_pct` and
:attr:`HeadlineClaim.tables_pct`). Values are the printed ones, with the printed precision.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

PAPER_CITATION = (
    "Xu et al., Int. J. Simul. Multidisci. Des. Optim. 17, 1 (2026), DOI 10.1051/smdo/2025034"
)

HEADLINE_SOURCE = (
    "the average over the joints of PPO against the fifth-order polynomial: as stated in the"
    " paper's section 4, and as its Tables 2/3 give it (the mean of the per-joint changes)"
)

TABLE_METRICS: tuple[str, ...] = ("std_q", "std_qd", "std_qdd", "std_jerk")
"""The columns of Tables 2/3 as metric names (angle, velocity, acceleration, jerk SD)."""


def _frozen(values: Mapping[str, tuple[float, ...]]) -> Mapping[str, tuple[float, ...]]:
    return MappingProxyType(dict(values))


TABLE_2: Mapping[str, tuple[float, ...]] = _frozen(
    {
        "std_q": (0.03, 0.04, 0.21, 0.08),  # rad
        "std_qd": (0.11, 0.18, 0.63, 0.24),  # rad/s
        "std_qdd": (0.61, 1.00, 3.16, 1.17),  # rad/s^2
        "std_jerk": (3.47, 5.75, 18.23, 6.65),  # rad/s^3
    }
)
"""Table 2, the PPO-optimised trajectory: per metric, J1..J4 in SI units, as printed."""

TABLE_3: Mapping[str, tuple[float, ...]] = _frozen(
    {
        "std_q": (0.08, 0.09, 0.44, 0.21),  # rad
        "std_qd": (0.43, 0.43, 2.15, 1.10),  # rad/s
        "std_qdd": (2.38, 2.42, 11.71, 6.25),  # rad/s^2
        "std_jerk": (13.51, 14.37, 67.42, 36.70),  # rad/s^3
    }
)
"""Table 3, the fifth-order polynomial interpolation: per metric, J1..J4 in SI units, as
printed."""


TABLE_23_DECIMALS = 2
"""Decimals of every value printed in Tables 2 and 3."""

TABLE_4_DECIMALS = {"final_reward": 1, "jerk_sd_j3": 1, "rmse": 3}
"""Decimals of each column printed in Table 4."""


def printed(value: float, decimals: int) -> str:
    """A value of the paper as it is printed (``36.70``, ``0.008``)."""
    return f"{value:.{decimals}f}"


def table_value(table: int, metric: str) -> np.ndarray:
    """A column of Table 2 or 3, J1..J4, shape (4,) (SI units, as printed).

    Raises:
        KeyError: a table other than 2 or 3, or a metric the tables do not have.
    """
    tables = {2: TABLE_2, 3: TABLE_3}
    return np.array(tables[table][metric], dtype=float)


def table_change_pct(metric: str) -> np.ndarray:
    """Per joint, Table 2's change against Table 3, ``100 (T2 - T3) / T3`` [%], shape (4,)."""
    ppo, quintic = table_value(2, metric), table_value(3, metric)
    return np.asarray(100.0 * (ppo - quintic) / quintic, dtype=float)


def table_mean_change_pct(metric: str) -> float:
    """The mean over the joints of :func:`table_change_pct` [%] (the text's form of average)."""
    return float(np.mean(table_change_pct(metric)))


@dataclass(frozen=True)
class HeadlineClaim:
    """One of the paper's headline reductions.

    Attributes:
        metric: the planned-motion metric it is about (``std_jerk``); the other readings use
            the same SD of the executed motion or of the tracking error.
        quantity: what it is, in words.
        change_pct: the paper's average % change over the joints as its text states it, PPO vs
            quintic (negative: a reduction).
    """

    metric: str
    quantity: str
    change_pct: float

    @property
    def tables_pct(self) -> float:
        """The same average computed from the printed Tables 2/3 [%]."""
        return table_mean_change_pct(self.metric)

    @property
    def paper_ppo(self) -> np.ndarray:
        """Table 2's per-joint values (SI units), shape (4,)."""
        return table_value(2, self.metric)

    @property
    def paper_quintic(self) -> np.ndarray:
        """Table 3's per-joint values (SI units), shape (4,)."""
        return table_value(3, self.metric)


JERK_SD_CHANGE_PCT = -70.65
"""Jerk SD, average over the joints, PPO vs fifth-order polynomial [%] (section 4's text)."""

ANGLE_SD_CHANGE_PCT = -58.1
"""Angle SD, average over the joints, PPO vs fifth-order polynomial [%] (section 4's text)."""

VELOCITY_SD_CHANGE_PCT = -70.35
"""Velocity SD, average over the joints, PPO vs fifth-order polynomial [%] (section 4's text)."""

HEADLINE_CLAIMS: tuple[HeadlineClaim, ...] = (
    HeadlineClaim("std_jerk", "jerk SD", JERK_SD_CHANGE_PCT),
    HeadlineClaim("std_q", "angle SD", ANGLE_SD_CHANGE_PCT),
    HeadlineClaim("std_qd", "velocity SD", VELOCITY_SD_CHANGE_PCT),
)
"""The paper's headline reductions, in the order the paper gives them."""


def headline(metric: str) -> HeadlineClaim | None:
    """The paper's headline claim about a metric, or None (e.g. acceleration SD has none)."""
    return next((c for c in HEADLINE_CLAIMS if c.metric == metric), None)


@dataclass(frozen=True)
class AblationStage:
    """One printed row of Table 4.

    Attributes:
        stage: the row's name in the paper.
        ablation: the name of trajbench's reward variant that corresponds to it (the
            ``ablation`` argument of the ``ppo`` planner).
        planner: the registered planner of that variant (``trajbench run --ablation``).
        final_reward: the final average reward [-] (the paper's reward scale).
        jerk_sd_j3: the jerk SD of joint 3 [rad/s^3].
        rmse: the average tracking RMSE [rad].
    """

    stage: str
    ablation: str
    planner: str
    final_reward: float
    jerk_sd_j3: float
    rmse: float


TABLE_4: tuple[AblationStage, ...] = (
    AblationStage("tracking only", "tracking", "ppo-ablation-tracking", 15.2, 45.8, 0.008),
    AblationStage("+ smoothness and jerk", "tracking+smooth+jerk", "ppo-ablation-smooth",
                  18.5, 19.5, 0.012),
    AblationStage("+ velocity barrier", "tracking+smooth+jerk+velocity", "ppo-ablation-velocity",
                  19.1, 18.9, 0.011),
    AblationStage("full model (+ keypoints)", "full", "ppo-ablation-full", 19.8, 18.2, 0.007),
)  # fmt: skip
"""Table 4's four printed rows, in the paper's order."""
