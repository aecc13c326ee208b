"""dmp: a dynamical movement primitive imitating the planned trial's own mirrored recording, its
start and goal set to the first and last keypoint.

Model (Ijspeert et al. 2013; ``movement_primitives.dmp.DMP``): per joint, the transformation
system τ² q̈ = α_y (β_y (g - q) - τ q̇) + f(z), τ the trial's duration, z the canonical phase,
f a weighted sum of ``n_weights`` Gaussian basis functions of z fitted by the library
(``imitate``) to the demonstration's forces; the plan is the library's open-loop integration
(RK4) from the first keypoint towards the goal, the last keypoint, sampled on the output grid.

Why the trial's own recording: a DMP imitates one demonstration (it holds no distribution over
several, as a ProMP does), and the recording of the trial is the healthy-limb motion that the
paper's premise asks the robot to reproduce on the affected side: the DMP keeps its shape and
timing while its start and goal come from the keypoints. The price is that the planned trial's
motion is the DMP's input, so its closeness to the recorded motion (``rmse_recorded``) is an
in-sample figure, not comparable with the leave-one-out ``promp``'s.

A DMP passes the start exactly and approaches the goal (it converges to g, and here ends near
it); it does not pass the interior keypoints: nothing in the model constrains the path there.
Its miss at every keypoint is stored (``info["keypoint_errors"]``, rad, shape (K, 4)) and
scored (``rmse_keypoints``); a miss beyond ``keypoint_tolerance`` makes the run
``limit_violation``, its plan kept and scored. The library has no DMP with via-points, and
chaining one DMP per keypoint segment joins them with a jump in acceleration: no via-point
variant is offered.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from scipy.interpolate import CubicSpline

from trajbench.checks import EXACT_KEYPOINT_TOL
from trajbench.errors import PlanFailure
from trajbench.planners.base import Planner, PlannerSettings, PlanOutput
from trajbench.planners.lfd.common import import_library, output_grid, recording_times
from trajbench.settings import setting
from trajbench.types import (
    KEYPOINTS_DATA,
    N_JOINTS,
    OWN_RECORDING,
    Demonstrations,
    Keypoints,
    Limits,
    Status,
    Trajectory,
)

DEFAULT_DMP_TOLERANCE = 0.2
"""Keypoint miss [rad] (about 11.5 deg) a ``dmp`` run accepts as OK by default: a guard against a
failed imitation, not a promise of passage. The misses come from the start at rest (eq. 14)
while the recording, trimmed at movement onset, is already moving: the DMP lags the recording
early in the motion by up to about 5 deg on UE-ADL (more weights do not change it), and the
lag decays towards the goal (``docs/planners.md``)."""


@dataclass(frozen=True)
class DMPSettings(PlannerSettings):
    """Settings of :class:`DMPPlanner`.

    Attributes:
        dt: output sample period [s].
        n_weights: basis functions of the forcing term per joint.
        keypoint_tolerance: the largest keypoint miss [rad] of an OK run (a DMP does not aim at
            the interior keypoints).
        int_dt: the library's internal integration step [s].
    """

    owner: ClassVar[str] = "dmp"
    n_weights: int = setting(30, bounds=(2, 500), doc="forcing-term basis functions per joint")
    keypoint_tolerance: float = setting(DEFAULT_DMP_TOLERANCE, unit="rad", bounds=(0.0, math.pi),
                                        doc="largest keypoint miss of an OK run")  # fmt: skip
    int_dt: float = setting(0.001, unit="s", bounds=(1e-5, 0.01),
                            doc="the library's integration step")  # fmt: skip


class DMPPlanner(Planner):
    """DMP imitating the trial's own recording, from the first keypoint to the last.

    Args:
        settings: :class:`DMPSettings` (or its fields as keyword overrides).
    """

    name: ClassVar[str] = "dmp"
    keeps_duration: ClassVar[bool] = True
    Settings: ClassVar[type[PlannerSettings]] = DMPSettings
    planned_from: ClassVar[tuple[str, ...]] = (KEYPOINTS_DATA, OWN_RECORDING)

    @property
    def keypoint_tolerance(self) -> float:
        """The largest keypoint miss [rad] of an OK run (the ``keypoint_tolerance`` setting)."""
        assert isinstance(self.settings, DMPSettings)
        return max(self.settings.keypoint_tolerance, EXACT_KEYPOINT_TOL)

    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        raise PlanFailure(Status.INVALID_INPUT, "dmp learns from the trial's recording: none given")

    def _plan_demonstrated(
        self,
        keypoints: Keypoints,
        limits: Limits,
        rng: np.random.Generator,
        demonstrations: Demonstrations,
    ) -> PlanOutput:
        s = self.settings
        assert isinstance(s, DMPSettings) and demonstrations.own is not None
        own = demonstrations.own
        duration = keypoints.duration
        library = import_library("dmp")
        dmp = library.DMP(N_JOINTS, execution_time=duration, dt=self.dt,
                          n_weights_per_dim=s.n_weights, int_dt=s.int_dt)  # fmt: skip
        t = recording_times(own) * (duration / float(own.t[-1] - own.t[0]))
        dmp.imitate(t, np.array(own.q, dtype=np.float64))
        dmp.configure(start_y=np.array(keypoints.q[0]), goal_y=np.array(keypoints.q[-1]))
        times, q = dmp.open_loop()
        times, q = np.asarray(times, dtype=float), np.asarray(q, dtype=float)
        if not np.isfinite(q).all():
            raise PlanFailure(Status.SOLVER_FAILED, "dmp: the integration diverged (non-finite)")
        grid = output_grid(duration, self.dt)
        planned = np.asarray(CubicSpline(times, q, axis=0)(np.minimum(grid, times[-1])))
        errors = np.abs(CubicSpline(times, q, axis=0)(np.minimum(keypoints.t, times[-1]))
                        - keypoints.q)  # fmt: skip
        info: dict[str, Any] = {
            "demonstration": own.trial_id,
            "keypoint_errors": errors.tolist(),
            "start_error": float(errors[0].max()),
            "goal_error": float(errors[-1].max()),
            "interior_error_max": float(errors[1:-1].max()) if len(errors) > 2 else 0.0,
        }
        return PlanOutput(Trajectory(self.dt, planned), info)
