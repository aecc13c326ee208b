"""casadi-minjerk: the minimum-jerk optimal control plan through the keypoints (CasADi + IPOPT).

The problem, its two solution methods and the feasibility screen before them live in
:mod:`trajbench.minjerk`, below both this planner and the jerk-cost ratios
(:mod:`trajbench.optimum`); this module is the planner's settings and its plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from trajbench.checks import EXACT_KEYPOINT_TOL
from trajbench.minjerk import (
    DEFAULT_TOLERANCE,
    METHODS,
    QP_SOLVERS,
    MinJerkSolution,
    optimal_jerk_cost,
    overconstrained_reason,
    solve_min_jerk,
)
from trajbench.planners.base import Planner, PlannerSettings, PlanOutput
from trajbench.settings import setting
from trajbench.types import Keypoints, Limits, Trajectory

__all__ = [
    "DEFAULT_TOLERANCE",
    "METHODS",
    "QP_SOLVERS",
    "CasadiMinJerkPlanner",
    "CasadiMinJerkSettings",
    "MinJerkSolution",
    "optimal_jerk_cost",
    "overconstrained_reason",
    "solve_min_jerk",
]


@dataclass(frozen=True)
class CasadiMinJerkSettings(PlannerSettings):
    """Settings of :class:`CasadiMinJerkPlanner`, the keywords of
    :func:`~trajbench.minjerk.solve_min_jerk`.

    Attributes:
        dt: output sample period [s].
        tolerance: keypoint tolerance δ [rad] (0 passes the keypoints exactly).
        tracking_weight: weight w [1/s^6] of the optional tracking term towards Q_ref.
        rest_acceleration: zero acceleration at both ends (eq. 14; False: zero velocity only).
        method: ``"reduced"`` (default, exact and fast) or ``"full"`` (the whole grid QP).
        qp_solver: ``"ipopt"`` (default), ``"osqp"`` or ``"highs"``, for the reduced QP.
    """

    owner: ClassVar[str] = "casadi-minjerk"
    tolerance: float = setting(DEFAULT_TOLERANCE, unit="rad", bounds=(0.0, math.pi),
                               doc="keypoint tolerance delta (0: exact)")  # fmt: skip
    tracking_weight: float = setting(0.0, unit="1/s^6", bounds=(0.0, 1e12),
                                     doc="weight of the tracking term towards Q_ref")  # fmt: skip
    rest_acceleration: bool = setting(True, doc="zero acceleration at both ends (eq. 14)")
    method: str = setting("reduced", choices=METHODS, doc="reduced QP or the whole grid QP")
    qp_solver: str = setting("ipopt", choices=QP_SOLVERS, doc="solver of the reduced QP")


class CasadiMinJerkPlanner(Planner):
    """Minimum-jerk optimal control through the keypoints (CasADi Opti + IPOPT).

    Args:
        settings: :class:`CasadiMinJerkSettings` (or its fields as keyword overrides).
    """

    name: ClassVar[str] = "casadi-minjerk"
    enforced_limits: ClassVar[tuple[str, ...]] = ("q", "qd", "qdd", "qddd")
    keeps_duration: ClassVar[bool] = True
    Settings: ClassVar[type[PlannerSettings]] = CasadiMinJerkSettings

    def __init__(self, settings: PlannerSettings | None = None, /, **overrides: Any) -> None:
        super().__init__(settings, **overrides)
        assert isinstance(self.settings, CasadiMinJerkSettings)
        self.tolerance = self.settings.tolerance

    @property
    def keypoint_tolerance(self) -> float:
        """δ [rad] (the keypoint constraints hold it; 1e-6 when δ = 0)."""
        return max(self.tolerance, EXACT_KEYPOINT_TOL)

    def solve(self, keypoints: Keypoints, limits: Limits) -> MinJerkSolution:
        """The optimum with this planner's settings (raises PlanFailure on failure)."""
        return solve_min_jerk(keypoints, limits, **self.settings.to_dict())

    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        solution = self.solve(keypoints, limits)
        return PlanOutput(Trajectory(self.dt, solution.q), solution.info)
