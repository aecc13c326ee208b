"""The checks every plan gets, shared by the planner base class, the metrics and the robot link.

One rule for each: where a plan is compared with its keypoints (:func:`keypoint_errors`), and
when a sample breaks a limit (:func:`limit_violation_masks`, with the slack constants below). The
planner base class turns the masks into messages (:func:`describe_limit_violations`), the metrics
count them, the link's safety layer applies the same slack to each setpoint.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from trajbench.errors import InputError
from trajbench.types import JOINT_NAMES, Keypoints, Limits, Trajectory

EXACT_KEYPOINT_TOL = 1e-6
"""Keypoint tolerance [rad] of planners that pass the keypoints exactly (up to round-off)."""

LIMIT_RTOL = 0.02
"""Relative slack when checking finite-difference derivatives against the limits."""

ROM_ATOL = 1e-6
"""Absolute slack [rad] when checking the range of motion."""

LIMIT_KINDS = ("q", "qd", "qdd", "qddd")
"""Kinds of limit: range of motion, velocity, acceleration, jerk."""

_LIMIT_LABELS = {
    "qd": ("velocity", "rad/s"),
    "qdd": ("acceleration", "rad/s^2"),
    "qddd": ("jerk", "rad/s^3"),
}


def keypoint_errors(trajectory: Trajectory, keypoints: Keypoints) -> NDArray[np.float64]:
    """Absolute error [rad] of the trajectory at the keypoints, shape (K, 4).

    Compared where the plan says it passes them (``trajectory.keypoint_times``, set by planners
    that retime the motion); otherwise at the keypoints' times scaled onto the trajectory's
    duration (equal to them when the planner keeps the duration).

    Raises:
        InputError: when the trajectory states a different number of keypoint times.
    """
    if trajectory.keypoint_times is not None:
        if trajectory.keypoint_times.shape != keypoints.t.shape:
            raise InputError(
                f"{trajectory.keypoint_times.size} keypoint times for {keypoints.count} keypoints",
                field="keypoint_times",
            )
        return np.abs(trajectory.at(trajectory.keypoint_times) - keypoints.q)
    scale = trajectory.duration / keypoints.duration if keypoints.duration > 0 else 1.0
    return np.abs(trajectory.at(keypoints.t * scale) - keypoints.q)


def _series(trajectory: Trajectory, kind: str) -> NDArray[np.float64]:
    """Angle [rad], velocity [rad/s], acceleration [rad/s^2], shape (N, 4), or jerk [rad/s^3]
    on the sample intervals, shape (N - 1, 4)."""
    return {
        "q": trajectory.q,
        "qd": trajectory.qd,
        "qdd": trajectory.qdd,
        "qddd": trajectory.qddd,
    }[kind]


def _bound(limits: Limits, kind: str) -> NDArray[np.float64]:
    return {"qd": limits.v_max, "qdd": limits.a_max, "qddd": limits.j_max}[kind]


def limit_violation_masks(
    trajectory: Trajectory, limits: Limits, kinds: tuple[str, ...] = LIMIT_KINDS
) -> dict[str, NDArray[np.bool_]]:
    """Where each joint breaks each kind of limit, sample by sample.

    A sample breaks the range of motion when ``q < q_min - ROM_ATOL`` or ``q > q_max + ROM_ATOL``,
    and the velocity (acceleration) limit when ``|qd| > v_max * (1 + LIMIT_RTOL)`` (likewise
    ``a_max``). The jerk is measured on the sample intervals: a sample breaks the jerk limit when
    an interval it bounds has ``|qddd| > j_max * (1 + LIMIT_RTOL)``. The velocity limit is the
    hard limit V_max, not the comfort speed V_safe.

    Args:
        trajectory: the trajectory (angles [rad], shape (N, 4), uniform dt [s]).
        limits: the joint limits.
        kinds: the kinds to check, from :data:`LIMIT_KINDS`.

    Returns:
        For each kind, a boolean array of shape (N, 4), True where the limit is broken.
    """
    masks: dict[str, NDArray[np.bool_]] = {}
    for kind in kinds:
        values = _series(trajectory, kind)
        if kind == "q":
            masks[kind] = (values < limits.q_min - ROM_ATOL) | (values > limits.q_max + ROM_ATOL)
            continue
        over = np.abs(values) > _bound(limits, kind) * (1 + LIMIT_RTOL)
        if kind == "qddd":  # interval values: flag the samples at both ends of an interval
            at_samples = np.zeros((trajectory.n_samples, over.shape[1]), dtype=bool)
            at_samples[:-1] |= over
            at_samples[1:] |= over
            over = at_samples
        masks[kind] = over
    return masks


def describe_limit_violations(
    trajectory: Trajectory, limits: Limits, kinds: tuple[str, ...]
) -> list[str]:
    """Readable descriptions of every limit of ``kinds`` the trajectory breaks (empty if none).

    The rule is :func:`limit_violation_masks`'; a message gives the joint, the range or peak
    reached and the limit.
    """
    masks = limit_violation_masks(trajectory, limits, kinds)
    found: list[str] = []
    for kind in kinds:
        values = _series(trajectory, kind)
        for j, joint in enumerate(JOINT_NAMES):
            if not masks[kind][:, j].any():
                continue
            if kind == "q":
                lo, hi = values[:, j].min(), values[:, j].max()
                found.append(
                    f"{joint}: angle range [{lo:.4f}, {hi:.4f}] rad leaves the range of motion "
                    f"[{limits.q_min[j]:.4f}, {limits.q_max[j]:.4f}] rad"
                )
            else:
                label, unit = _LIMIT_LABELS[kind]
                peak, limit = np.abs(values[:, j]).max(), _bound(limits, kind)[j]
                found.append(f"{joint}: peak {label} {peak:.4g} {unit} > limit {limit:.4g}")
    return found
