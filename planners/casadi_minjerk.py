"""casadi-minjerk: the minimum-jerk optimal control plan through the keypoints (CasADi + IPOPT).

The problem, its two solution methods and the feasibility screen before them live in
:mod:`trajbench.minjerk`, below both this planner and the jerk-cost ratios
(:mod:`trajbench.optimum`); this module is the planner's settings and its plan.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from trajbench.checks import EXACT_KEYPOINT_TOL
from trajbench.errors import InputError
from trajbench.minjerk import (
    DEFAULT_TOLERANCE,
    METHODS,
    QP_SOLVERS,
    MinJerkSolution,
    optimal_jerk_cost,
    overconstrained_reason,
    solve_min_jerk,
)
from trajbench.planners.base import DEFAULT_DT, Planner, PlanOutput
from trajbench.types import Keypoints, Limits, Trajectory

__all__ = [
    "DEFAULT_TOLERANCE",
    "METHODS",
    "QP_SOLVERS",
    "CasadiMinJerkPlanner",
    "MinJerkSolution",
    "optimal_jerk_cost",
    "overconstrained_reason",
    "solve_min_jerk",
]


class CasadiMinJerkPlanner(Planner):
    """Minimum-jerk optimal control through the keypoints (CasADi Opti + IPOPT).

    Args:
        dt: output sample period [s].
        tolerance: keypoint tolerance δ [rad] (0 passes the keypoints exactly).
        tracking_weight: weight w [1/s^6] of the optional tracking term towards Q_ref.
        rest_acceleration: zero acceleration at both ends (eq. 14; False: zero velocity only).
        method: ``"reduced"`` (default, exact and fast) or ``"full"`` (the whole grid QP).
        qp_solver: ``"ipopt"`` (default), ``"osqp"`` or ``"highs"``, for the reduced QP.
    """

    name: ClassVar[str] = "casadi-minjerk"
    enforced_limits: ClassVar[tuple[str, ...]] = ("q", "qd", "qdd", "qddd")
    keeps_duration: ClassVar[bool] = True

    def __init__(
        self,
        *,
        dt: float = DEFAULT_DT,
        tolerance: float = DEFAULT_TOLERANCE,
        tracking_weight: float = 0.0,
        rest_acceleration: bool = True,
        method: str = "reduced",
        qp_solver: str = "ipopt",
    ) -> None:
        super().__init__(dt=dt)
        for label, value in (("tolerance", tolerance), ("tracking_weight", tracking_weight)):
            if not (np.isfinite(value) and value >= 0):
                raise InputError(
                    f"must be a finite number >= 0, got {value!r}", field=label, value=value
                )
        if method not in METHODS:
            raise InputError(f"unknown method {method!r}; valid: {METHODS}", field="method")
        if qp_solver not in QP_SOLVERS:
            raise InputError(
                f"unknown QP solver {qp_solver!r}; valid: {QP_SOLVERS}", field="qp_solver"
            )
        self.tolerance = float(tolerance)
        self.tracking_weight = float(tracking_weight)
        self.rest_acceleration = bool(rest_acceleration)
        self.method = method
        self.qp_solver = qp_solver

    @property
    def keypoint_tolerance(self) -> float:
        """δ [rad] (the keypoint constraints hold it; 1e-6 when δ = 0)."""
        return max(self.tolerance, EXACT_KEYPOINT_TOL)

    def params(self) -> dict[str, Any]:
        """Stored parameters."""
        return {
            **super().params(),
            "tolerance": self.tolerance,
            "tracking_weight": self.tracking_weight,
            "rest_acceleration": self.rest_acceleration,
            "method": self.method,
            "qp_solver": self.qp_solver,
        }

    def solve(self, keypoints: Keypoints, limits: Limits) -> MinJerkSolution:
        """The optimum with this planner's settings (raises PlanFailure on failure)."""
        return solve_min_jerk(
            keypoints,
            limits,
            dt=self.dt,
            tolerance=self.tolerance,
            tracking_weight=self.tracking_weight,
            rest_acceleration=self.rest_acceleration,
            method=self.method,
            qp_solver=self.qp_solver,
        )

    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        solution = self.solve(keypoints, limits)
        return PlanOutput(Trajectory(self.dt, solution.q), solution.info)
