"""A template trajbench planner: rest-to-rest quintic segments between the keypoints.

Each segment [t_k, t_k+1] is q_k + (q_k+1 - q_k) s(u), u = (t - t_k) / (t_k+1 - t_k), with the
minimum-jerk profile s(u) = 10 u^3 - 15 u^4 + 6 u^5: it passes every keypoint exactly, at rest,
and stays between its two keypoints (so inside any range of motion that holds them).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from trajbench.curves import uniform_grid
from trajbench.planners.base import Planner, PlannerSettings, PlanOutput
from trajbench.settings import setting
from trajbench.types import Keypoints, Limits, Trajectory


@dataclass(frozen=True)
class MySettings(PlannerSettings):
    """What a user may set (``--planner-opt my-planner.KEY=VALUE``).

    Attributes:
        hold_s: pause at the first keypoint before moving [s] (0: none); the plan still lasts
            the keypoints' duration.
    """

    hold_s: float = setting(0.0, unit="s", bounds=(0.0, 1.0), doc="pause before moving")


class MyPlanner(Planner):
    """Rest-to-rest quintic segments between the keypoints (a template)."""

    name: ClassVar[str] = "my-planner"
    description: ClassVar[str] = "rest-to-rest quintic segments between the keypoints (template)"
    min_keypoints: ClassVar[int] = 2
    enforced_limits: ClassVar[tuple[str, ...]] = ("q",)
    keeps_duration: ClassVar[bool] = True
    deterministic: ClassVar[bool] = True
    Settings: ClassVar[type[PlannerSettings]] = MySettings

    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        """Plan on the uniform grid of ``self.dt`` (``rng`` unused: the method is deterministic)."""
        assert isinstance(self.settings, MySettings)
        t = np.minimum(uniform_grid(keypoints.duration, self.dt), keypoints.duration)
        knots = keypoints.t.astype(float).copy()
        hold = min(self.settings.hold_s, 0.5 * (knots[1] - knots[0]))
        knots[0] += hold  # the first segment starts after the pause, and still ends on time
        k = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
        u = np.clip((t - knots[k]) / (knots[k + 1] - knots[k]), 0.0, 1.0)
        s = u**3 * (10 - 15 * u + 6 * u**2)
        q = keypoints.q[k] + (keypoints.q[k + 1] - keypoints.q[k]) * s[:, None]
        return PlanOutput(Trajectory(self.dt, q), {"segments": keypoints.count - 1})
