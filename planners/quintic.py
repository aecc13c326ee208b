"""Fifth-order polynomial interpolation through the keypoints: the paper's comparison baseline.

Each segment [t_k, t_{k+1}] is the unique quintic with given position, velocity and acceleration
at both ends. Boundary conditions follow eq. (14): zero velocity and acceleration at the first
and last keypoint. Interior velocities and accelerations follow a documented rule
(``docs/planners.md``):

- ``velocity_rule="heuristic"`` (default): v_k = (s_{k-1} + s_k) / 2 when the neighbouring
  segment slopes s = dq/dt have the same sign, else 0 (Biagiotti & Melchiorri, *Trajectory
  Planning for Automatic Machines and Robots*, 2008, eq. 4.9), so the plan never overshoots a
  local extremum of the keypoints;
- ``acceleration_rule="difference"`` (default): a_k = (v_{k+1} - v_{k-1}) / (t_{k+1} - t_{k-1}),
  the central difference of those velocities; ``"zero"`` sets every a_k = 0.

:class:`RestToRestQuinticPlanner` stops at every keypoint (v_k = a_k = 0).
:class:`GlobalQuinticPlanner` is the C⁴ quintic spline through the keypoints: knots at the
keypoints, continuous up to the fourth derivative, eq. (14)'s rest at both ends. Its interior
velocities and accelerations are not chosen by a rule but by that continuity; it is the
minimum-jerk interpolant of the keypoints at their times (the variational solution of
min ∫ q⃛² dt through the points), so it is the smoothest of the three readings of the paper's
"fifth-order polynomial interpolation".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BSpline

from trajbench.curves import evaluate_piecewise_quintic, rest_quintic_spline, uniform_grid
from trajbench.planners.base import Planner, PlannerSettings, PlanOutput
from trajbench.settings import setting
from trajbench.types import Keypoints, Limits, Trajectory

VELOCITY_RULES = ("heuristic", "zero")
ACCELERATION_RULES = ("difference", "zero")


def heuristic_velocities(t: NDArray, q: NDArray) -> NDArray:
    """Interior keypoint velocities [rad/s] by the slope-sign rule, zero at the ends; (K, J)."""
    slopes = np.diff(q, axis=0) / np.diff(t)[:, None]
    v = np.zeros_like(q)
    same_sign = np.sign(slopes[:-1]) == np.sign(slopes[1:])
    v[1:-1] = np.where(same_sign, (slopes[:-1] + slopes[1:]) / 2, 0.0)
    return v


def central_difference(t: NDArray, v: NDArray) -> NDArray:
    """Interior accelerations [rad/s^2] as the central difference of ``v``; zero at both ends."""
    a = np.zeros_like(v)
    a[1:-1] = (v[2:] - v[:-2]) / (t[2:] - t[:-2])[:, None]
    return a


@dataclass(frozen=True)
class QuinticSettings(PlannerSettings):
    """Settings of :class:`QuinticPlanner`.

    Attributes:
        dt: output sample period [s].
        velocity_rule: ``"heuristic"`` or ``"zero"`` (interior keypoint velocities).
        acceleration_rule: ``"difference"`` or ``"zero"`` (interior keypoint accelerations).
    """

    owner: ClassVar[str] = "quintic"
    velocity_rule: str = setting("heuristic", choices=VELOCITY_RULES,
                                 doc="interior keypoint velocities")  # fmt: skip
    acceleration_rule: str = setting("difference", choices=ACCELERATION_RULES,
                                     doc="interior keypoint accelerations")  # fmt: skip


class QuinticPlanner(Planner):
    """Piecewise fifth-order polynomial through every keypoint at the human's timing.

    Args:
        settings: :class:`QuinticSettings` (or its fields as keyword overrides).
    """

    name: ClassVar[str] = "quintic"
    Settings: ClassVar[type[PlannerSettings]] = QuinticSettings

    def __init__(self, settings: PlannerSettings | None = None, /, **overrides: Any) -> None:
        super().__init__(settings, **overrides)
        rules = self.settings if isinstance(self.settings, QuinticSettings) else QuinticSettings()
        self.velocity_rule = rules.velocity_rule
        self.acceleration_rule = rules.acceleration_rule

    def knot_states(self, keypoints: Keypoints) -> tuple[NDArray, NDArray]:
        """Velocities [rad/s] and accelerations [rad/s^2] at the keypoints, each shape (K, 4)."""
        t, q = keypoints.t, keypoints.q
        v = heuristic_velocities(t, q) if self.velocity_rule == "heuristic" else np.zeros_like(q)
        a = central_difference(t, v) if self.acceleration_rule == "difference" else np.zeros_like(q)
        return v, a

    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        v, a = self.knot_states(keypoints)
        grid = np.minimum(uniform_grid(keypoints.duration, self.dt), keypoints.duration)
        q = evaluate_piecewise_quintic(keypoints.t, keypoints.q, v, a, grid)
        return PlanOutput(Trajectory(self.dt, q), {"segments": keypoints.count - 1})


class RestToRestQuinticPlanner(QuinticPlanner):
    """Piecewise quintic that comes to rest (zero velocity and acceleration) at every keypoint."""

    name: ClassVar[str] = "quintic-rest"
    Settings: ClassVar[type[PlannerSettings]] = PlannerSettings  # its rules are fixed: zero

    def __init__(self, settings: PlannerSettings | None = None, /, **overrides: Any) -> None:
        super().__init__(settings, **overrides)
        self.velocity_rule = self.acceleration_rule = "zero"


class GlobalQuinticPlanner(Planner):
    """The C⁴ quintic spline through every keypoint, at rest at both ends (eq. 14)."""

    name: ClassVar[str] = "quintic-c4"

    def spline(self, keypoints: Keypoints) -> BSpline:
        """The spline q(t) [rad], t in [0, T] [s]: degree 5, knots at the keypoints."""
        return rest_quintic_spline(keypoints.t, keypoints.q)

    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        grid = np.minimum(uniform_grid(keypoints.duration, self.dt), keypoints.duration)
        q = np.asarray(self.spline(keypoints)(grid), dtype=float)
        return PlanOutput(Trajectory(self.dt, q), {"continuity": "C4", "knots": keypoints.count})
