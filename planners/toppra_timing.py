"""Time-optimal parameterisation (TOPP-RA) of the spline path through the keypoints.

The path is the reference spline Q_ref (the clamped cubic through the keypoints of
``planners.spline.reference_spline``), parameterised by the human's time s in [0, T]; toppra's
``SplineInterpolator`` with ``bc_type="clamped"`` is the same spline. TOPP-RA (Pham & Pham 2018)
finds the fastest traversal s(t) under the joint velocity and acceleration limits, starting and
ending at rest (eq. 14: the path's own velocity is zero at both ends, so the joint velocity and
acceleration are zero there too), with toppra's ``ParametrizeConstAccel`` (constant path
acceleration between gridpoints).

Gridpoints: uniform in s, :data:`GRID_PER_SECOND` per second of the human's time (at least
:data:`MIN_GRIDPOINTS`), plus every keypoint time, so that the times at which the plan passes
the keypoints are known exactly (``info["keypoint_times"]``). TOPP-RA enforces the limits at the
gridpoints only; toppra is given the limits times :data:`LIMIT_MARGIN`, and after solving the
sampled plan is checked; if it breaks a limit the grid is refined (twice as dense, up to
:data:`MAX_REFINEMENTS` times).

The ends. The time-optimal acceleration switches sign within a few samples where the plan
leaves and reaches rest, and the project's derivative rule measures the first and the last
sample with a one-sided stencil whose Peano kernel changes sign: the measured acceleration there
is up to :func:`edge_acceleration_gain` (7/3) times the largest true one over the three end
intervals (on UE-ADL reach trials 1.5-2.1 times the limit, recorded as LIMIT_VIOLATION, while
the true peak stayed at 0.99 of it). When the final plan's measured end acceleration or velocity
exceeds its limit, it is parameterised again on the same grid with the acceleration limit divided
by that gain at the gridpoints within :data:`END_SAMPLES` samples of either end, which bounds the
measured value by the limit times :data:`LIMIT_MARGIN` (a margin in the parameterisation, only
where the rule needs it; plans whose ends meet their limits are unchanged).

Modes. By default the plan is time-optimal (``keeps_duration`` False; on UE-ADL it takes about a
third of the human's time). With ``hold_duration=True`` the time-optimal plan is slowed down
uniformly to the human's duration T: q(t) = q_opt(t T_min / T), which scales velocities by
T_min / T <= 1 and accelerations by its square, so the limits still hold; when T_min > T the
human's duration cannot be held and the status is INFEASIBLE.

Keypoints. The plan passes every keypoint (they are on its path) at its own times, which it
states as ``Trajectory.keypoint_times`` (the base check and the metrics compare there). The
keypoints are TOPP-RA gridpoints, so the only error is the sampling of the time-parameterised
path at dt: ``KEYPOINT_TOL`` (measured at most 1.2e-4 rad on the UE-ADL trials). The error is
also recorded as ``info["max_keypoint_error_at_passage"]``.
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import toppra
import toppra.algorithm as toppra_algorithm
import toppra.constraint as toppra_constraint
from numpy.typing import NDArray

from trajbench.checks import describe_limit_violations
from trajbench.derivatives import finite_differences
from trajbench.errors import PlanFailure
from trajbench.planners.base import Planner, PlannerSettings, PlanOutput
from trajbench.planners.feasibility import (
    range_of_motion_reason,
    time_scale_setting,
)
from trajbench.planners.grid import plan_sample_times
from trajbench.settings import setting
from trajbench.types import Keypoints, Limits, Status, Trajectory

GRID_PER_SECOND = 50.0
"""Uniform gridpoints per second of the human's time (the path parameter)."""

MIN_GRIDPOINTS = 100
"""Fewest uniform gridpoints."""

LIMIT_MARGIN = 0.98
"""Fraction of the velocity and acceleration limits given to toppra (limits hold only at the
gridpoints; this keeps the sampled plan within them)."""

MAX_REFINEMENTS = 2
"""Times the grid is doubled when the sampled plan breaks a limit."""


END_SAMPLES = 3
"""Samples at either end of the plan whose gridpoints get the end margin: the one-sided stencil
reads samples 0..3, plus one for the interval that crosses into them."""

KEYPOINT_TOL = 5e-4
"""Keypoint tolerance [rad] at the plan's passage times (sampling of the retimed path at dt)."""

_RETURN_STATUS = {
    "FailUncontrollable": Status.INFEASIBLE,
    "ErrShortPath": Status.INVALID_INPUT,
}

logging.getLogger("toppra").setLevel(logging.ERROR)  # toppra logs every solve at INFO


@functools.cache
def edge_acceleration_gain() -> float:
    """Worst-case ratio of the measured acceleration at an end sample to the largest true one
    over the samples its stencil reads.

    The measured value is sum_m w_m q_m = the integral of K(s) a(s) ds with the Peano kernel
    K(s) = sum_m w_m (m - s)_+ of the weights w_m (per unit step) on samples m; the integral of
    |K| is the largest amplification. The rule's one-sided end stencil (2, -5, 4, -1) has a
    kernel that changes sign: 7/3. Computed from :func:`trajbench.types.finite_differences`
    applied to unit samples, so that a change of the rule shows here.
    """
    weights = finite_differences(np.eye(8), 1.0).qdd[0]
    reach = int(np.flatnonzero(weights).max())
    s = np.linspace(0.0, float(reach), 30_001)
    kernel = sum(w * np.maximum(m - s, 0.0) for m, w in enumerate(weights[: reach + 1]))
    return float(np.trapezoid(np.abs(kernel), s))


class _ScaledPath:
    """A path whose derivatives are multiplied by ``gain(s)``: a joint acceleration constraint
    on it is the constraint with its limit divided by the gain (toppra reads only ``dof`` and
    the derivatives at the gridpoints)."""

    def __init__(self, path: toppra.SplineInterpolator, grid: NDArray, gain: NDArray) -> None:
        self.path, self.grid, self.gain = path, grid, gain
        self.dof = path.dof

    def __call__(self, s: NDArray, order: int = 0) -> NDArray:
        values = np.asarray(self.path(s, order))
        if order == 0:
            return values
        return values * np.interp(s, self.grid, self.gain)[..., None]


class _EndMarginAcceleration(toppra_constraint.JointAccelerationConstraint):
    """toppra's joint acceleration constraint with the limit divided by ``gain[i]`` at
    gridpoint i.

    Args:
        alim: acceleration bounds [rad/s^2], shape (4, 2).
        grid: the gridpoints [s of the path], shape (M,).
        gain: divisor of the limit at each gridpoint, shape (M,), >= 1.
    """

    def __init__(self, alim: NDArray, grid: NDArray, gain: NDArray) -> None:
        super().__init__(alim)
        self._grid, self._gain = grid, gain

    def compute_constraint_params(self, path: Any, gridpoints: NDArray, *args: Any,
                                  **kwargs: Any) -> Any:  # fmt: skip
        scaled = _ScaledPath(path, self._grid, self._gain)
        return super().compute_constraint_params(scaled, gridpoints, *args, **kwargs)


def end_limit_reason(trajectory: Trajectory, limits: Limits) -> str | None:
    """Which limit the first or last sample breaks as measured (no slack), or None."""
    for label, values, caps in (("velocity", trajectory.qd, limits.v_max),
                                ("acceleration", trajectory.qdd, limits.a_max)):  # fmt: skip
        ends = np.abs(values[[0, -1]]) / caps
        if (ends > 1.0).any():
            return f"measured end {label} {ends.max():.4g} of its limit"
    return None


def _end_zone(grid: NDArray, t_grid: NDArray, window: float) -> tuple[float, float]:
    """The path parameters [s] up to and from which a plan is within ``window`` [s] of an end.

    Args:
        grid: gridpoints [s of the path], shape (M,).
        t_grid: the plan's times at the gridpoints [s], shape (M,), increasing.
        window: plan time [s] from either end.

    Returns:
        (s_lo, s_hi): the first gridpoint past ``window`` from the start and the last before
        it from the end, so that the interval crossing into the window is inside the zone.
    """
    last = grid.shape[0] - 1
    lo = min(int(np.searchsorted(t_grid, window, side="right")), last)
    hi = max(int(np.searchsorted(t_grid, t_grid[-1] - window, side="left")) - 1, 0)
    return float(grid[lo]), float(grid[hi])


def clamped_path(keypoints: Keypoints) -> toppra.SplineInterpolator:
    """The reference spline Q_ref as a toppra path, parameterised by the human's time [s]."""
    return toppra.SplineInterpolator(keypoints.t, keypoints.q, bc_type="clamped")


def gridpoints(keypoints: Keypoints, density: float) -> NDArray:
    """Uniform gridpoints [s] at ``density`` per second, merged with the keypoint times, (M,)."""
    n = max(MIN_GRIDPOINTS, math.ceil(density * keypoints.duration)) + 1
    return np.union1d(np.linspace(0.0, keypoints.duration, n), keypoints.t)


def passage_times(grid: NDArray, sd: NDArray) -> NDArray:
    """Plan times [s] at the gridpoints of a constant-path-acceleration parameterisation.

    Args:
        grid: gridpoints s_i [s of the path], shape (M,).
        sd: path velocities ds/dt at the gridpoints, shape (M,), >= 0.

    Returns:
        t_i, shape (M,): with constant path acceleration on each interval,
        t_{i+1} - t_i = 2 (s_{i+1} - s_i) / (sd_i + sd_{i+1}).
    """
    steps = 2.0 * np.diff(grid) / (sd[:-1] + sd[1:])
    return np.concatenate([[0.0], np.cumsum(steps)])


@dataclass(frozen=True)
class ToppraSettings(PlannerSettings):
    """Settings of :class:`ToppraPlanner`.

    Attributes:
        dt: output sample period [s].
        hold_duration: slow the time-optimal plan down to the human's duration.
        max_time_scale: longest plan, in multiples of the human's duration.
    """

    owner: ClassVar[str] = "toppra"
    hold_duration: bool = setting(False, doc="slow the time-optimal plan to the human's duration")
    max_time_scale: float = time_scale_setting()


class ToppraPlanner(Planner):
    """TOPP-RA on the reference spline under the velocity and acceleration limits.

    Args:
        settings: :class:`ToppraSettings` (or its fields as keyword overrides).
    """

    name: ClassVar[str] = "toppra"
    enforced_limits: ClassVar[tuple[str, ...]] = ("q", "qd", "qdd")
    Settings: ClassVar[type[PlannerSettings]] = ToppraSettings

    def __init__(self, settings: PlannerSettings | None = None, /, **overrides: Any) -> None:
        super().__init__(settings, **overrides)
        assert isinstance(self.settings, ToppraSettings)
        self.hold_duration = self.settings.hold_duration
        self.max_time_scale = self.settings.max_time_scale

    @property
    def keeps_duration(self) -> bool:  # type: ignore[override]
        """True with ``hold_duration``; the time-optimal plan is shorter."""
        return self.hold_duration

    @property
    def keypoint_tolerance(self) -> float:
        """:data:`KEYPOINT_TOL`: the error at the plan's own passage times [rad]."""
        return KEYPOINT_TOL

    def solve(
        self, keypoints: Keypoints, limits: Limits, grid: NDArray, end_gain: NDArray | None = None
    ) -> tuple[Any, NDArray]:
        """The time-optimal parameterisation on ``grid``: toppra's trajectory and the gridpoint
        times [s] (raises PlanFailure when toppra returns None).

        Args:
            keypoints: the keypoints.
            limits: the joint limits.
            grid: gridpoints [s of the path], shape (M,).
            end_gain: divisor of the acceleration limit at each gridpoint, shape (M,); None: 1.
        """
        vlim = np.stack([-limits.v_max, limits.v_max], axis=1) * LIMIT_MARGIN
        alim = np.stack([-limits.a_max, limits.a_max], axis=1) * LIMIT_MARGIN
        accel = (
            toppra_constraint.JointAccelerationConstraint(alim)
            if end_gain is None
            else _EndMarginAcceleration(alim, grid, end_gain)
        )
        instance = toppra_algorithm.TOPPRA(
            [toppra_constraint.JointVelocityConstraint(vlim), accel],
            clamped_path(keypoints),
            gridpoints=grid,
            parametrizer="ParametrizeConstAccel",
        )  # fmt: skip
        trajectory = instance.compute_trajectory(0.0, 0.0)
        data = instance.problem_data
        if trajectory is None:
            code = data.return_code
            raise PlanFailure(
                _RETURN_STATUS.get(code.name, Status.SOLVER_FAILED),
                f"toppra found no parameterisation: {code.value}",
                {"toppra_return_code": code.name, "gridpoints": int(grid.shape[0])},
            )
        return trajectory, passage_times(grid, np.asarray(data.sd_vec, dtype=float).ravel())

    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        reason = range_of_motion_reason(keypoints.q, limits)
        if reason:
            raise PlanFailure(Status.INFEASIBLE, reason, {"toppra_return_code": "not started"})
        refinements = 0
        end_zone: tuple[float, float] | None = None  # s below / above which the margin holds
        while True:
            grid = gridpoints(keypoints, GRID_PER_SECOND * 2.0**refinements)
            gain = None
            if end_zone is not None:
                outside = (grid <= end_zone[0]) | (grid >= end_zone[1])
                gain = np.where(outside, edge_acceleration_gain(), 1.0)
            trajectory, t_grid = self.solve(keypoints, limits, grid, gain)
            t_min = float(trajectory.duration)
            if t_min > self.max_time_scale * keypoints.duration:
                raise PlanFailure(
                    Status.INFEASIBLE,
                    f"the fastest plan under the limits lasts {t_min:.4g} s, more than "
                    f"max_time_scale {self.max_time_scale:g} x the human's "
                    f"{keypoints.duration:.4g} s",
                    {"toppra_return_code": "Ok", "minimum_time": t_min},
                )
            if self.hold_duration and t_min > keypoints.duration:
                raise PlanFailure(
                    Status.INFEASIBLE,
                    f"cannot hold the human's duration {keypoints.duration:.4g} s: the fastest "
                    f"plan under the limits lasts {t_min:.4g} s",
                    {"toppra_return_code": "Ok", "minimum_time": t_min},
                )
            duration = keypoints.duration if self.hold_duration else t_min
            slow = t_min / duration  # 1 for the time-optimal plan
            q = trajectory(plan_sample_times(duration, self.dt) * slow)
            traj = Trajectory(self.dt, q)
            if refinements == MAX_REFINEMENTS or not describe_limit_violations(
                traj, limits, ("qd", "qdd")
            ):
                if end_zone is None and end_limit_reason(traj, limits):
                    end_zone = _end_zone(grid, t_grid, END_SAMPLES * self.dt * slow)
                    continue  # the same grid again, with the margin at the ends
                break
            refinements += 1
        kp_times = t_grid[np.searchsorted(grid, keypoints.t)] / slow
        traj = Trajectory(traj.dt, traj.q, keypoint_times=kp_times * traj.duration / duration)
        passage_error = np.abs(traj.at(kp_times * traj.duration / duration) - keypoints.q)
        info = {"toppra_return_code": "Ok", "minimum_time": t_min, "gridpoints": int(grid.size),
                "refinements": refinements, "end_margin": end_zone is not None,
                "keypoint_times": kp_times.tolist(),
                "max_keypoint_error_at_passage": float(passage_error.max())}  # fmt: skip
        return PlanOutput(traj, info)
