"""The jerk-cost ratios: a plan's jerk cost over the minimum-jerk optimum of its own problem.

The problem: the same keypoints passed at the same times (the plan's own passage times when it
retimes the motion), the same keypoint tolerance and duration; the optimum is
:func:`trajbench.minjerk.optimal_jerk_cost`, computed once per problem and process. Two rows
(joint ``all``, ``docs/metrics.md``):

- ``jerk_cost_ratio``: against the eq. (14) optimum (rest in velocity and acceleration at both
  ends); a plan that does not stop its acceleration at the ends (``spline``) can score below 1;
- ``jerk_cost_ratio_free_end``: against the optimum with free end accelerations, a lower bound of
  every plan at rest in velocity at the ends, so >= 1 for all of them.

Every run with a jerk cost also gets ``info["jerk_cost_optimum"]``: per ratio, the status of its
optimum (``ok``, ``infeasible``, ``solver_failed``, ``timeout``) and, when there is no ratio, the
reason in words (:data:`OPTIMUM_INFO`). Feasibility is decided before IPOPT runs
(:mod:`trajbench.minjerk`: a divided-difference bound, then an LP), so an infeasible problem
costs milliseconds, and answers, failures included, are cached by the problem's content.
"""

from __future__ import annotations

import dataclasses
import hashlib
from typing import Any

import numpy as np

from trajbench.checks import EXACT_KEYPOINT_TOL
from trajbench.errors import PlanFailure, TrajbenchError
from trajbench.interrupts import raise_if_pending
from trajbench.metrics.catalogue import MetricRow
from trajbench.minjerk import optimal_jerk_cost
from trajbench.tasks import OPTIMUM_INFO, RunRecord
from trajbench.types import Keypoints, Limits, Status

RATIO_ROWS = (("jerk_cost_ratio", True), ("jerk_cost_ratio_free_end", False))
"""(metric name, rest acceleration at the ends) of each ratio."""


@dataclasses.dataclass(frozen=True)
class Optimum:
    """The answer to one minimum-jerk problem.

    Attributes:
        status: ``ok``, or the :class:`~trajbench.types.Status` value of the failure
            (``infeasible``, ``solver_failed``, ``timeout``).
        cost: the least jerk cost [rad^2/s^5] when ``ok``, else None.
        reason: why there is no optimum ("" when ``ok``).
    """

    status: str
    cost: float | None = None
    reason: str = ""

    def to_info(self) -> dict[str, Any]:
        """The stored form: status, and the optimum or the reason."""
        if self.cost is not None:
            return {"status": self.status, "optimum": self.cost}
        return {"status": self.status, "reason": self.reason}


def problem_key(keypoints: Keypoints, tolerance: float, rest_acceleration: bool) -> str:
    """A digest of a problem's content (times, angles, tolerance, end conditions).

    The limits and the sample period are the cache's own (:class:`JerkCostRatios`), so two runs
    with the same key pose the same problem whatever their trial or planner.
    """
    digest = hashlib.sha256()
    for array in (keypoints.t, keypoints.q):
        digest.update(np.ascontiguousarray(array, dtype=np.float64).tobytes())
    digest.update(repr((round(tolerance, 12), bool(rest_acceleration))).encode())
    return digest.hexdigest()


class JerkCostRatios:
    """The optima of one set of limits and one sample period, cached by problem content.

    Args:
        limits: the joint limits of the problems.
        dt: the sample period [s] the optima are sampled at (the plans').
    """

    def __init__(self, limits: Limits, dt: float) -> None:
        self.limits = limits
        self.dt = dt
        self._cache: dict[str, Optimum] = {}

    def solve(self, keypoints: Keypoints, tolerance: float, rest_acceleration: bool) -> Optimum:
        """The optimum of a problem, or why there is none (cached, failures too)."""
        key = problem_key(keypoints, tolerance, rest_acceleration)
        if key not in self._cache:
            try:
                cost = optimal_jerk_cost(
                    keypoints, self.limits, tolerance=tolerance, dt=self.dt,
                    rest_acceleration=rest_acceleration,
                )  # fmt: skip
            except TrajbenchError as exc:
                raise_if_pending()  # an interrupted solve is not an infeasible problem
                status = exc.status if isinstance(exc, PlanFailure) else Status.ERROR
                value = status.value if isinstance(status, Status) else str(status)
                self._cache[key] = Optimum(value, reason=str(exc))
            else:
                self._cache[key] = Optimum(Status.OK.value, cost=cost)
        return self._cache[key]

    def optimum(
        self, keypoints: Keypoints, tolerance: float, rest_acceleration: bool
    ) -> float | None:
        """The optimum jerk cost [rad^2/s^5] of a problem, or None."""
        return self.solve(keypoints, tolerance, rest_acceleration).cost

    def add_to(self, record: RunRecord, keypoints: Keypoints) -> RunRecord:
        """The record with its ratio rows and :data:`OPTIMUM_INFO` when it has a jerk cost and
        a keypoint tolerance."""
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
        rows, statuses = [], {}
        for name, rest in RATIO_ROWS:
            answer = self.solve(keypoints, tolerance, rest)
            if answer.cost is not None and answer.cost <= 0:
                answer = Optimum("zero", reason="the optimum's jerk cost is 0 (no motion)")
            statuses[name] = answer.to_info()
            if answer.cost is not None:
                rows.append(MetricRow("all", name, cost / answer.cost))
        return dataclasses.replace(
            record,
            metrics=(*record.metrics, *rows),
            info={**record.info, OPTIMUM_INFO: statuses},
        )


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
