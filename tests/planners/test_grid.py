"""Shared planner helpers: sampling a plan on the output grid, measured edge jerk, feasibility."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from tests.helpers import drinking_like_keypoints
from trajbench.checks import keypoint_errors
from trajbench.derivatives import finite_differences, interval_jerk
from trajbench.planners.feasibility import (
    fixed_duration_speed_reason,
    fixed_timing_speed_reason,
    range_of_motion_reason,
)
from trajbench.planners.grid import (
    EDGE_JERK_WINDOW,
    edge_jerk,
    edge_jerk_gain,
    keypoint_grid_times,
    plan_sample_times,
)
from trajbench.robot import load_profile
from trajbench.types import Keypoints, Trajectory

GAIN_RTOL = 1e-3
"""Quadrature error of the worst-case construction of the edge gain."""


def test_plan_sampled_at_plan_times_meets_keypoint_errors_scaling() -> None:
    """A plan linear in time, of a duration that is no multiple of dt, has zero keypoint error."""
    t = np.array([0.0, 0.4037, 1.0, 2.3333])
    slope = np.array([0.1, -0.2, 0.3, 0.05])
    kp = Keypoints(t, t[:, None] * slope)
    dt = 0.01
    times = plan_sample_times(kp.duration, dt)
    traj = Trajectory(dt, times[:, None] * slope)
    assert times[-1] == kp.duration
    assert keypoint_errors(traj, kp).max() < 1e-12
    assert_allclose(keypoint_grid_times(kp.t, kp.duration, dt)[-1], traj.duration, rtol=1e-12,
                    err_msg="the last keypoint sits on the last sample")  # fmt: skip


def test_edge_jerk_is_the_measured_jerk_at_the_ends() -> None:
    q = np.random.default_rng(3).normal(size=(40, 4)).cumsum(axis=0)
    dt = 0.01
    jerk = np.abs(finite_differences(q, dt).qddd)
    expected = np.stack([jerk[:2].max(axis=0), jerk[-2:].max(axis=0)])
    assert_allclose(edge_jerk(q, dt), expected, rtol=1e-9, err_msg="edge jerk vs metrics")


def test_edge_jerk_gain_is_attained_by_a_bang_bang_jerk() -> None:
    """The jerk sign(K(s)) on [0, 4] steps gives a measured jerk of exactly the gain on the first
    interval (the third difference of samples 0..3, whose kernel is positive: gain 1)."""
    offsets = np.arange(EDGE_JERK_WINDOW, dtype=float)
    w = interval_jerk(np.eye(2 * EDGE_JERK_WINDOW), 1.0)[0, :EDGE_JERK_WINDOW]
    assert_allclose(w, [-1.0, 3.0, -3.0, 1.0, 0.0], atol=1e-12, err_msg="first-interval rule")
    s = np.linspace(0.0, offsets[-1], 400_001)
    kernel = sum(wm * np.maximum(xm - s, 0.0) ** 2 / 2 for wm, xm in zip(w, offsets, strict=True))
    jerk = np.sign(kernel)
    q = np.array([np.trapezoid(np.maximum(x - s, 0.0) ** 2 / 2 * jerk, s) for x in offsets])
    assert_allclose(w @ q, edge_jerk_gain(), rtol=GAIN_RTOL, err_msg="worst case vs gain")
    assert_allclose(edge_jerk_gain(), 1.0, rtol=GAIN_RTOL, err_msg="a positive kernel")


def test_feasibility_reasons() -> None:
    limits = load_profile().limits
    kp = drinking_like_keypoints()
    assert range_of_motion_reason(kp.q, limits) is None
    assert fixed_timing_speed_reason(kp.t, kp.q, limits) is None
    assert fixed_duration_speed_reason(kp.q, kp.duration, limits) is None
    slow = replace(limits, v_max=limits.v_max * 0.01, v_safe=limits.v_safe * 0.01)
    assert "velocity limit" in fixed_timing_speed_reason(kp.t, kp.q, slow)
    assert "velocity limit" in fixed_duration_speed_reason(kp.q, kp.duration, slow)
    # a tolerance can make an out-of-range keypoint reachable, and a short move feasible
    outside = kp.q.copy()
    outside[3, 2] = limits.q_max[2] + 0.005
    assert "elbow_flex" in range_of_motion_reason(outside, limits)
    assert range_of_motion_reason(outside, limits, tolerance=0.01) is None


@pytest.mark.parametrize("tolerance", [0.0, 0.05])
def test_fixed_timing_bound_uses_the_tolerance(tolerance) -> None:
    limits = load_profile().limits
    t = np.array([0.0, 0.1])
    q = np.zeros((2, 4))
    q[1, 0] = limits.v_max[0] * 0.1 + 0.06  # 0.06 rad beyond what v_max allows in 0.1 s
    reason = fixed_timing_speed_reason(t, q, limits, tolerance)
    assert (reason is None) == (2 * tolerance >= 0.06)
