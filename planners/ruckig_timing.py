"""Jerk-limited time parameterisation with Ruckig, segment by segment between the keypoints.

Each segment k -> k + 1 is one offline ``Ruckig.calculate`` from the state (Q_k, v_k, a_k) to
(Q_{k+1}, v_{k+1}, a_{k+1}) under the velocity, acceleration and jerk limits and the range of
motion, with ``minimum_duration`` the human's interval t_{k+1} - t_k (``intermediate_positions``
is never used: Ruckig sends those to a remote service). The knot velocities and accelerations
come from the reference spline Q_ref (``planners.spline.reference_spline``), zero at both ends
(eq. 14), and are clipped to what Ruckig accepts under the limits. Ruckig (community version)
does not plan around the range of motion: keypoints outside it are INFEASIBLE up front, and an
overshoot between keypoints is caught by the base class's range check (LIMIT_VIOLATION).

Timing. Ruckig may need longer than the human's interval. Then every interval is stretched by
the same factor s (and the knot velocities by 1/s, accelerations by 1/s²: the reference spline
slowed down uniformly), s growing until every segment lasts exactly s times its interval, so the
keypoints stay at the human's times scaled by s, where ``keypoint_errors`` compares them. The
plan of duration s T is sampled with ``planners.grid.plan_sample_times``. ``keeps_duration`` is
therefore False (the plan lasts s T, s = 1 when the limits allow the human's timing).

Jerk. The jerk the metrics measure on a sample interval is a positive average of the true jerk
around it, on the end intervals too (:func:`planners.grid.edge_jerk_gain` is 1), so segments
within j_max are measured within it. The ends are still checked: when the measured jerk there
exceeds the limit (a rule with a larger gain), the first (last) segment is planned again with
its jerk limit lowered by the measured overshoot; if that is not enough, by the full gain, which
guarantees it (:data:`EDGE_ROUNDS`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from ruckig import InputParameter, Result, Ruckig, RuckigError
from ruckig import Trajectory as RuckigTrajectory

from trajbench.curves import reference_spline
from trajbench.errors import PlanFailure
from trajbench.planners.base import Planner, PlannerSettings, PlanOutput
from trajbench.planners.feasibility import (
    range_of_motion_reason,
    time_scale_setting,
)
from trajbench.planners.grid import (
    EDGE_JERK_WINDOW,
    edge_jerk,
    edge_jerk_gain,
    plan_sample_times,
)
from trajbench.types import N_JOINTS, Keypoints, Limits, Status, Trajectory

TARGET_MARGIN = 1e-6
"""Relative margin kept from the velocity and acceleration limits when clipping knot states."""

DURATION_RTOL = 1e-9
"""A segment lasts its scaled interval when Ruckig's duration is within this relative error."""

KEYPOINT_TOL = 1e-4
"""Keypoint tolerance [rad]. The plan passes every keypoint exactly (to round-off); at the human's
timing (s = 1) the keypoints fall on samples. A stretched plan (s > 1) puts them between samples,
where ``Trajectory.at``'s cubic interpolation of the samples differs from the exact trajectory
by up to 3.3e-5 rad on the UE-ADL trials (Ruckig's jerk jumps; measured, docs/planners.md)."""

SCALE_STEP_GAIN = 2.0
"""After the first round (s = needed), each round moves s by this multiple of (needed - s):
slowing the knot states lowers the durations the next round needs, so plain s = needed creeps
up over 10-16 rounds; doubling the step settles in a few, at an s that may exceed the least one
by up to the last step."""

MAX_SCALE_ITERATIONS = 30
"""Most rounds of stretching the timing before giving up."""

EDGE_ROUNDS = 3
"""Rounds of lowering the jerk limit of the first and last segments: by the measured overshoot,
then (last round) by the worst-case edge gain, which guarantees the measured limit."""

EDGE_MARGIN = 0.01
"""Extra relative reduction when lowering the edge jerk limit by the measured overshoot."""

_RESULT_STATUS = {
    Result.ErrorInvalidInput: Status.INVALID_INPUT,
    Result.ErrorPositionalLimits: Status.INFEASIBLE,
    Result.ErrorExecutionTimeCalculation: Status.SOLVER_FAILED,
    Result.ErrorSynchronizationCalculation: Status.SOLVER_FAILED,
    Result.Error: Status.SOLVER_FAILED,
}


def segment_jerk_limits(n_segments: int, limits: Limits, edge: NDArray) -> NDArray:
    """Jerk limit [rad/s^3] given to Ruckig per segment, shape (S, 4).

    Args:
        n_segments: number of segments S.
        limits: the joint limits.
        edge: divisors of j_max in the first and the last segment, shape (2, 4), each in
            [1, edge_jerk_gain()].
    """
    j = np.tile(limits.j_max, (n_segments, 1))
    j[0] /= edge[0]
    j[-1] /= edge[1]
    return j


def reference_knot_states(keypoints: Keypoints) -> tuple[NDArray, NDArray]:
    """Q_ref's velocities [rad/s] and accelerations [rad/s^2] at the keypoints, shape (K, 4),
    zero at both ends (eq. 14)."""
    spline = reference_spline(keypoints)
    v, a = spline(keypoints.t, 1), spline(keypoints.t, 2)
    v[[0, -1]] = 0.0
    a[[0, -1]] = 0.0
    return v, a


def knot_states(
    reference: tuple[NDArray, NDArray], limits: Limits, scale: float, jerk: NDArray
) -> tuple[NDArray, NDArray]:
    """Velocities [rad/s] and accelerations [rad/s^2] Ruckig gets at the keypoints, (K, 4) each.

    The reference states (``reference_knot_states``) slowed down by ``scale`` (v / s, a / s²),
    clipped to the limits and to |v| + a²/(2 j) <= v_max, with j the smaller jerk limit of the
    two segments meeting there: a state Ruckig can reach and leave without breaking the
    velocity limit (``jerk``: per-segment jerk limits [rad/s^3], shape (K - 1, 4)).
    """
    v = reference[0] / scale
    a = reference[1] / scale**2
    v_lim = limits.v_max * (1 - TARGET_MARGIN)
    v = np.clip(v, -v_lim, v_lim)
    j_knot = np.minimum(np.vstack([jerk[:1], jerk]), np.vstack([jerk, jerk[-1:]]))
    room = np.sqrt(2 * j_knot * np.maximum(v_lim - np.abs(v), 0.0))
    a_lim = np.minimum(limits.a_max * (1 - TARGET_MARGIN), room)
    return v, np.clip(a, -a_lim, a_lim)


@dataclass(frozen=True)
class RuckigSettings(PlannerSettings):
    """Settings of :class:`RuckigPlanner`.

    Attributes:
        dt: output sample period [s].
        max_time_scale: largest uniform slow-down s >= 1 before reporting INFEASIBLE.
    """

    owner: ClassVar[str] = "ruckig"
    max_time_scale: float = time_scale_setting()


class RuckigPlanner(Planner):
    """Ruckig segments between the keypoints, at the human's timing when the limits allow.

    Args:
        settings: :class:`RuckigSettings` (or its fields as keyword overrides).
    """

    name: ClassVar[str] = "ruckig"
    enforced_limits: ClassVar[tuple[str, ...]] = ("q", "qd", "qdd", "qddd")
    keeps_duration: ClassVar[bool] = False  # stretched by s when the limits need it
    Settings: ClassVar[type[PlannerSettings]] = RuckigSettings

    def __init__(self, settings: PlannerSettings | None = None, /, **overrides: Any) -> None:
        super().__init__(settings, **overrides)
        assert isinstance(self.settings, RuckigSettings)
        self.max_time_scale = self.settings.max_time_scale

    @property
    def keypoint_tolerance(self) -> float:
        """:data:`KEYPOINT_TOL` [rad]."""
        return KEYPOINT_TOL

    def segments(
        self,
        keypoints: Keypoints,
        limits: Limits,
        scale: float,
        edge: NDArray,
        memo: dict[Any, Any] | None = None,
    ) -> list[RuckigTrajectory]:
        """One Ruckig trajectory per segment at time scale ``scale`` (raises PlanFailure).

        Args:
            keypoints: the keypoints; times [s] (K,), angles [rad] (K, 4).
            limits: the joint limits.
            scale: the time scale s >= 1.
            edge: divisors of the jerk limit in the first and last segment, shape (2, 4).
            memo: this plan's reference knot states and the segments already calculated, by
                their input (reused as is).
        """
        intervals = np.diff(keypoints.t) * scale
        jerk = segment_jerk_limits(len(intervals), limits, edge)
        memo = {} if memo is None else memo
        if "reference" not in memo:
            memo["reference"] = reference_knot_states(keypoints)
        v, a = knot_states(memo["reference"], limits, scale, jerk)
        otg = Ruckig(N_JOINTS)
        out = []
        for k, interval in enumerate(intervals):
            key = np.concatenate([[k, interval], v[k : k + 2].ravel(), a[k : k + 2].ravel(),
                                  jerk[k]]).tobytes()  # fmt: skip
            if key in memo:
                out.append(memo[key])
                continue
            inp = InputParameter(N_JOINTS)
            inp.current_position = keypoints.q[k]
            inp.current_velocity = v[k]
            inp.current_acceleration = a[k]
            inp.target_position = keypoints.q[k + 1]
            inp.target_velocity = v[k + 1]
            inp.target_acceleration = a[k + 1]
            inp.max_velocity = limits.v_max
            inp.max_acceleration = limits.a_max
            inp.max_jerk = jerk[k]
            inp.minimum_duration = float(interval)
            traj = RuckigTrajectory(N_JOINTS)
            try:
                result = otg.calculate(inp, traj)
            except RuckigError as exc:  # raised for input it rejects
                raise PlanFailure(
                    Status.INVALID_INPUT,
                    f"segment {k}: ruckig rejected the input: {str(exc).strip()}",
                    {"ruckig_result": "exception", "segment": k, "time_scale": scale},
                ) from None
            if result not in (Result.Working, Result.Finished):
                raise PlanFailure(
                    _RESULT_STATUS.get(result, Status.SOLVER_FAILED),
                    f"segment {k}: ruckig returned {result.name}",
                    {"ruckig_result": result.name, "segment": k, "time_scale": scale},
                )
            memo[key] = traj
            out.append(traj)
        return out

    def timed_segments(
        self,
        keypoints: Keypoints,
        limits: Limits,
        edge: NDArray,
        memo: dict[Any, Any] | None = None,
    ) -> tuple[list[RuckigTrajectory], float, int]:
        """Segments at the smallest common time scale s >= 1 every segment can keep.

        Returns:
            The segments, s, and the number of rounds it took.
        """
        human = np.diff(keypoints.t)
        scale = 1.0
        for rounds in range(1, MAX_SCALE_ITERATIONS + 1):
            trajs = self.segments(keypoints, limits, scale, edge, memo)
            ratio = np.array([tr.duration for tr in trajs]) / human
            needed = float(ratio.max())
            if needed <= scale * (1 + DURATION_RTOL):
                return trajs, scale, rounds
            if needed > self.max_time_scale:
                raise PlanFailure(
                    Status.INFEASIBLE,
                    f"the limits need the motion slowed down {needed:.3g}x (segment "
                    f"{int(np.argmax(ratio))}), more than max_time_scale {self.max_time_scale:g}",
                    {"time_scale": needed, "rounds": rounds},
                )
            scale = needed if rounds == 1 else scale + SCALE_STEP_GAIN * (needed - scale)
        raise PlanFailure(
            Status.SOLVER_FAILED,
            f"no common time scale after {MAX_SCALE_ITERATIONS} rounds (last {scale:.6g})",
            {"time_scale": scale, "rounds": MAX_SCALE_ITERATIONS},
        )

    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        reason = range_of_motion_reason(keypoints.q, limits)
        if reason:
            raise PlanFailure(Status.INFEASIBLE, reason, {"ruckig_result": "not started"})
        gain = edge_jerk_gain()
        edge = np.ones((2, N_JOINTS))
        memo: dict[Any, Any] = {}
        for attempt in range(1, EDGE_ROUNDS + 1):
            trajs, scale, rounds = self.timed_segments(keypoints, limits, edge, memo)
            duration = float(sum(tr.duration for tr in trajs))
            times = plan_sample_times(duration, self.dt)
            over = measured_edge_jerk(trajs, times, self.dt) / limits.j_max
            if (over <= 1.0).all() or (edge >= gain).all():
                break
            if attempt == EDGE_ROUNDS - 1:
                edge = np.full_like(edge, gain)  # the guaranteed bound
            else:
                edge = np.minimum(edge * np.maximum(over, 1.0) * (1 + EDGE_MARGIN), gain)
        q = sample_segments(trajs, times)
        info = {"ruckig_result": "Working", "time_scale": scale, "rounds": rounds,
                "edge_rounds": attempt, "edge_jerk_divisor": float(edge.max()),
                "segments": len(trajs), "duration": duration}  # fmt: skip
        return PlanOutput(Trajectory(self.dt, q), info)


def measured_edge_jerk(trajs: list[RuckigTrajectory], times: NDArray, dt: float) -> NDArray:
    """Largest |jerk| [rad/s^3] the metrics would measure on the first and the last two sample
    intervals (``planners.grid.edge_jerk``), evaluating only the samples those values read.

    Args:
        trajs: the consecutive segments.
        times: plan times [s] of all output samples, shape (N,), N >= 5.
        dt: sample period [s].

    Returns:
        Shape (2, 4): start, end.
    """
    n = EDGE_JERK_WINDOW
    ends = sample_segments(trajs, np.concatenate([times[:n], times[-n:]]))
    return edge_jerk(ends, dt)


def sample_segments(trajs: list[RuckigTrajectory], times: NDArray) -> NDArray:
    """Positions [rad] of consecutive Ruckig segments at plan ``times`` [s], shape (M, 4).

    Evaluates the constant-jerk phases of every joint's profiles directly, vectorised over the
    whole plan; a segment whose profile has a brake or acceleration pre-phase (not produced for
    states within the limits) is evaluated with ``Trajectory.at_time`` instead.
    """
    durations = np.array([tr.duration for tr in trajs])
    offsets = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
    seg = np.clip(np.searchsorted(offsets, times, side="right") - 1, 0, len(trajs) - 1)
    used = np.unique(seg)
    rows: list[list[list[float]]] = [[], [], [], [], []]  # per (segment, joint): t, p, v, a, j
    for k in used:
        for prof in trajs[k].profiles[0]:  # the binding copies the profiles on each access
            if prof.brake.duration > 0 or prof.accel.duration > 0:
                return _sample_with_at_time(trajs, times, offsets, seg)
            for row, value in zip(rows, (prof.t, prof.p, prof.v, prof.a, prof.j), strict=True):
                row.append(value)
    t, p, v, a, j = (np.asarray(r, dtype=float).reshape(len(used), N_JOINTS, -1) for r in rows)
    start = offsets[used][:, None, None] + np.cumsum(t, axis=2) - t  # (S, 4, 7) phase starts
    out = np.empty((times.shape[0], N_JOINTS))
    for d in range(N_JOINTS):
        starts = start[:, d].ravel()
        phase = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, starts.shape[0] - 1)
        s_, f = np.clip(times - starts[phase], 0.0, None), phase // t.shape[2]
        ph = phase % t.shape[2]
        out[:, d] = (p[f, d, ph] + v[f, d, ph] * s_ + a[f, d, ph] * s_**2 / 2
                     + j[f, d, ph] * s_**3 / 6)  # fmt: skip
    return out


def _sample_with_at_time(
    trajs: list[RuckigTrajectory], times: NDArray, offsets: NDArray, seg: NDArray
) -> NDArray:
    """``sample_segments`` by Ruckig's own ``at_time``, one sample at a time."""
    out = np.empty((times.shape[0], N_JOINTS))
    for i, (k, t) in enumerate(zip(seg, times - offsets[seg], strict=True)):
        out[i] = trajs[k].at_time(min(max(float(t), 0.0), trajs[k].duration))[0]
    return out
