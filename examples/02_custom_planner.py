"""02: write a planner of your own, register it, and run it through the contract checks.

    python examples/02_custom_planner.py

A planner implements ``_plan``; the base class times it, turns failures into statuses and checks
the output (uniform dt, keypoints within tolerance, the limits it claims). Third-party packages
register planners in the ``trajbench.planners`` entry-point group instead of calling register().
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from trajbench import registry
from trajbench.curves import uniform_grid
from trajbench.planners.base import Planner, PlanOutput
from trajbench.robot import load_profile
from trajbench.types import Keypoints, Limits, Trajectory


class LinearPlanner(Planner):
    """Straight lines between keypoints: passes them exactly, but its jerk is unbounded."""

    name: ClassVar[str] = "linear"

    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        grid = np.minimum(uniform_grid(keypoints.duration, self.dt), keypoints.duration)
        q = np.stack([np.interp(grid, keypoints.t, keypoints.q[:, j]) for j in range(4)], -1)
        return PlanOutput(Trajectory(self.dt, q), {"segments": keypoints.count - 1})


def main() -> None:
    """Register the planner and plan a small motion."""
    registry.register("linear-v1", "__main__:LinearPlanner", description="piecewise linear")
    q = np.deg2rad([[-10, -20, 60, 0], [-20, -30, 100, -20], [-10, -20, 60, 0]])
    kp = Keypoints(np.array([0.0, 1.0, 2.0]), q)
    result = registry.make("linear").plan(kp, load_profile().limits, rng=np.random.default_rng(0))
    print(f"status {result.status.value}, {result.trajectory.n_samples} samples, "
          f"plan time {1e3 * result.plan_time_s:.2f} ms, info {dict(result.info)}")  # fmt: skip


if __name__ == "__main__":
    main()
