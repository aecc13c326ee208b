"""The jerk-cost ratios: a plan's jerk cost over the minimum-jerk optimum of its own problem.

The problem: the same keypoints passed at the same times (the plan's own passage times when it
retimes the motion), the same keypoint tolerance and duration; the optimum is
``casadi-minjerk``'s :func:`~trajbench.planners.casadi_minjerk.optimal_jerk_cost`, computed once
per problem and process. Two rows (joint ``all``, ``docs/metrics.md``):

- ``jerk_cost_ratio``: against the eq. (14) optimum (rest in velocity and acceleration at both
  ends); a plan that does not stop its acceleration at the ends (``spline``) can score below 1;
- ``jerk_cost_ratio_free_end``: against the optimum with free end accelerations, a lower bound of
  every plan at rest in velocity at the ends, so >= 1 for all of them.

No row is added when ``casadi-minjerk`` is unavailable or the problem is infeasible.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from trajbench.checks import EXACT_KEYPOINT_TOL
from trajbench.errors import TrajbenchError
from trajbench.interrupts import raise_if_pending
from trajbench.metrics.catalogue import MetricRow
from trajbench.tasks import RunRecord
from trajbench.types import Keypoints, Limits

RATIO_ROWS = (("jerk_cost_ratio", True), ("jerk_cost_ratio_free_end", False))
"""(metric name, rest acceleration at the ends) of each ratio."""


class JerkCostRatios:
    """The optima of one set of limits and one sample period, cached by problem.

    Args:
        limits: the joint limits of the problems.
        dt: the sample period [s] the optima are sampled at (the plans').
    """

    def __init__(self, limits: Limits, dt: float) -> None:
        self.limits = limits
        self.dt = dt
        self._cache: dict[tuple[Any, ...], float | None] = {}

    def optimum(
        self, keypoints: Keypoints, tolerance: float, rest_acceleration: bool
    ) -> float | None:
        """The optimum jerk cost [rad^2/s^5] of a problem, or None."""
        key = (keypoints.source, keypoints.t.tobytes(), round(tolerance, 9), rest_acceleration)
        if key not in self._cache:
            try:
                from trajbench.planners.casadi_minjerk import optimal_jerk_cost
            except ImportError:
                self._cache[key] = None
            else:
                try:
                    self._cache[key] = optimal_jerk_cost(
                        keypoints, self.limits, tolerance=tolerance, dt=self.dt,
                        rest_acceleration=rest_acceleration,
                    )  # fmt: skip
                except TrajbenchError:
                    raise_if_pending()  # an interrupted solve is not an infeasible problem
                    self._cache[key] = None
        return self._cache[key]

    def add_to(self, record: RunRecord, keypoints: Keypoints) -> RunRecord:
        """The record with its ratio rows when it has a jerk cost and a keypoint tolerance."""
        cost = record.metric("jerk_cost")
        if cost is None or record.keypoint_tolerance is None:
            return record
        if record.passage_times is not None:
            keypoints = Keypoints(
                np.asarray(record.passage_times), keypoints.q, source=keypoints.source
            )
        # an exact planner's problem is the optimum's at δ = 0
        tol = record.keypoint_tolerance
        tolerance = tol if tol > EXACT_KEYPOINT_TOL else 0.0
        rows = []
        for name, rest in RATIO_ROWS:
            best = self.optimum(keypoints, tolerance, rest)
            if best and best > 0:
                rows.append(MetricRow("all", name, cost / best))
        return dataclasses.replace(record, metrics=(*record.metrics, *rows))


_PER_PROCESS: dict[tuple[bytes, float], JerkCostRatios] = {}
"""The optima this process has computed, by (limits, dt)."""


def with_jerk_cost_ratios(record: RunRecord, keypoints: Keypoints, limits: Limits) -> RunRecord:
    """The record with its ratio rows, reusing this process's optima of the same limits and dt."""
    bounds = b"".join(
        a.tobytes() for a in (limits.q_min, limits.q_max, limits.v_max, limits.a_max, limits.j_max)
    )
    key = (bounds, float(record.dt or 0.0))
    if key not in _PER_PROCESS:
        _PER_PROCESS[key] = JerkCostRatios(limits, key[1])
    return _PER_PROCESS[key].add_to(record, keypoints)
