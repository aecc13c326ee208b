"""The cubic-spline reference trajectory Q_ref through the keypoints.

A C² cubic spline (``scipy.interpolate.CubicSpline``) at the human's timing, clamped to zero
velocity at both ends (eq. 14's rest start and stop; a cubic cannot also set both end
accelerations, see ``docs/planners.md``). The same spline is the reference other planners track.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from trajbench.curves import sample_reference
from trajbench.planners.base import Planner, PlanOutput
from trajbench.types import Keypoints, Limits, Trajectory


class SplinePlanner(Planner):
    """The reference trajectory Q_ref as a planner (clamped cubic spline)."""

    name: ClassVar[str] = "spline"

    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        return PlanOutput(Trajectory(self.dt, sample_reference(keypoints, self.dt)))
