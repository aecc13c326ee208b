"""Necessary conditions for a plan through the keypoints to exist under the limits.

They let a planner report ``INFEASIBLE`` with a reason a user can act on (which joint, which
keypoints, how fast) at once, instead of waiting for a solver to give up. Passing them does not
prove that a plan exists.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from trajbench.settings import setting
from trajbench.types import JOINT_NAMES, Limits

MAX_TIME_SCALE = 10.0
"""Default longest stretch s of the human's duration a retiming planner may use before it
reports INFEASIBLE."""

TIME_SCALE_BOUNDS = (1.0, 100.0)
"""Valid stretches s (1: the human's timing; 100 turns a 6 s motion into 10 minutes)."""


def time_scale_setting() -> Any:
    """The ``max_time_scale`` field of a retiming planner's settings (a new field each call)."""
    return setting(
        MAX_TIME_SCALE, bounds=TIME_SCALE_BOUNDS, doc="largest slow-down of the human's duration"
    )


def range_of_motion_reason(q: NDArray, limits: Limits, tolerance: float = 0.0) -> str | None:
    """Why keypoints cannot be reached inside the range of motion, or None.

    Args:
        q: keypoint angles [rad], shape (K, 4).
        limits: the joint limits.
        tolerance: how far [rad] a plan may pass from a keypoint.
    """
    low = q < limits.q_min - tolerance
    high = q > limits.q_max + tolerance
    bad = np.argwhere(low | high)
    if bad.size == 0:
        return None
    k, j = (int(i) for i in bad[0])
    return (
        f"{JOINT_NAMES[j]}: keypoint {k} at {q[k, j]:.4f} rad is more than {tolerance:.3g} rad "
        f"outside the range of motion [{limits.q_min[j]:.4f}, {limits.q_max[j]:.4f}] rad"
    )


def fixed_timing_speed_reason(
    t: NDArray, q: NDArray, limits: Limits, tolerance: float = 0.0
) -> str | None:
    """Why keypoints at fixed times cannot be joined under the velocity limit, or None.

    Between keypoints k and k + 1 any plan moves at least |q_{k+1} - q_k| - 2 * tolerance in
    t_{k+1} - t_k, so its peak speed is at least that over the interval.

    Args:
        t: keypoint times [s], shape (K,).
        q: keypoint angles [rad], shape (K, 4).
        limits: the joint limits.
        tolerance: how far [rad] a plan may pass from a keypoint.
    """
    need = (np.abs(np.diff(q, axis=0)) - 2 * tolerance) / np.diff(t)[:, None]
    ratio = need / limits.v_max
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    if ratio[k, j] <= 1.0:
        return None
    return (
        f"{JOINT_NAMES[j]}: keypoints {k} and {k + 1} need at least {need[k, j]:.4g} rad/s "
        f"on average over {t[k + 1] - t[k]:.3f} s, above the velocity limit "
        f"{limits.v_max[j]:.4g} rad/s"
    )


def fixed_duration_speed_reason(q: NDArray, duration: float, limits: Limits) -> str | None:
    """Why keypoints cannot all be visited within ``duration`` under the velocity limit, or None.

    Whatever the timing of the keypoints, a plan through them in order travels at least the
    summed joint distance sum_k |q_{k+1} - q_k|, so its peak speed is at least that over the
    duration.

    Args:
        q: keypoint angles [rad], shape (K, 4).
        duration: the plan's duration [s].
        limits: the joint limits.
    """
    need = np.abs(np.diff(q, axis=0)).sum(axis=0) / duration
    ratio = need / limits.v_max
    j = int(np.argmax(ratio))
    if ratio[j] <= 1.0:
        return None
    return (
        f"{JOINT_NAMES[j]}: the keypoints span {need[j] * duration:.4g} rad in {duration:.3f} s, "
        f"at least {need[j]:.4g} rad/s on average, above the velocity limit "
        f"{limits.v_max[j]:.4g} rad/s"
    )
