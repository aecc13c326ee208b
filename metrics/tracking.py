"""Tracking metrics: how closely a trajectory passes the keypoints and follows a reference.

Every comparison is made at matching *phase*: when the two series last equally long this is plain
time; when a planner changed the duration, times are scaled onto each other's span, as the planner
base class compares keypoints (:func:`trajbench.checks.keypoint_errors`). Equations and
conventions: ``docs/metrics.md``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from trajbench.checks import keypoint_errors
from trajbench.curves import sample_reference
from trajbench.errors import InputError
from trajbench.types import N_JOINTS, FloatArray, JointSeries, Keypoints, Trajectory


def rmse(errors: FloatArray) -> tuple[FloatArray, float]:
    """Root-mean-square of errors, per joint and over all joints.

    Args:
        errors: errors [rad], shape (M, 4).

    Returns:
        The RMSE per joint [rad], shape (4,), and over all M x 4 values [rad].
    """
    return np.sqrt(np.mean(errors**2, axis=0)), float(np.sqrt(np.mean(errors**2)))


def keypoint_rmse(trajectory: Trajectory, keypoints: Keypoints) -> tuple[FloatArray, float]:
    """RMSE of the trajectory at the keypoints (linearly interpolated at the keypoint times).

    Args:
        trajectory: the plan (angles [rad], shape (N, 4)).
        keypoints: the K x 4 keypoints [rad] with their times [s].

    Returns:
        The RMSE per joint over the K keypoints [rad], shape (4,), and over all K x 4 [rad].
    """
    return rmse(keypoint_errors(trajectory, keypoints))


def keypoint_max_error(trajectory: Trajectory, keypoints: Keypoints) -> FloatArray:
    """Largest absolute error [rad] of the trajectory at the keypoints, per joint, shape (4,)."""
    return np.asarray(keypoint_errors(trajectory, keypoints).max(axis=0), dtype=np.float64)


def reference_on_grid(trajectory: Trajectory, reference: ArrayLike | Trajectory) -> FloatArray:
    """A reference trajectory at the trajectory's samples, matched by phase.

    Args:
        trajectory: the plan (angles [rad], shape (N, 4), period dt [s]).
        reference: joint angles [rad] of shape (N, 4) on the same grid; or of shape (M, 4),
            M >= 3, taken as uniform samples over the trajectory's duration (first and last
            sample at its start and end); or a :class:`Trajectory`, whose times are scaled by
            ``reference.duration / trajectory.duration`` (plain time when the durations agree).

    Returns:
        The reference [rad] at the trajectory's sample times, shape (N, 4), linearly interpolated.

    Raises:
        InputError: when an array reference is not (M, 4) with M >= 3 or holds non-finite values.
    """
    if isinstance(reference, Trajectory):
        return reference.at(trajectory.t * (reference.duration / trajectory.duration))
    ref = np.asarray(reference, dtype=float)
    if ref.ndim != 2 or ref.shape[1] != N_JOINTS or ref.shape[0] < 3:
        raise InputError(
            f"expected joint angles of shape (M, {N_JOINTS}) with M >= 3, got {ref.shape}",
            field="reference",
        )
    if not np.isfinite(ref).all():
        raise InputError(
            "reference holds non-finite values; every value must be finite", field="reference"
        )
    if ref.shape[0] == trajectory.n_samples:
        return ref
    spanning = Trajectory(trajectory.duration / (ref.shape[0] - 1), ref)
    return spanning.at(trajectory.t)


def reference_errors(
    trajectory: Trajectory, keypoints: Keypoints, reference: ArrayLike | Trajectory | None = None
) -> FloatArray:
    """Signed error [rad] of the trajectory against a reference, at its samples, shape (N, 4).

    Args:
        trajectory: the plan (angles [rad], shape (N, 4)).
        keypoints: the keypoints; used only when ``reference`` is None.
        reference: see :func:`reference_on_grid`; None means Q_ref, the clamped cubic spline
            through the keypoints (:func:`trajbench.curves.sample_reference`) sampled at
            the trajectory's period.
    """
    if reference is None:
        reference = sample_reference(keypoints, trajectory.dt)
    return trajectory.q - reference_on_grid(trajectory, reference)


def recorded_errors(trajectory: Trajectory, recorded: JointSeries) -> FloatArray:
    """Signed error [rad] of the trajectory against a recorded motion, at the recorded samples.

    The recording's times are shifted to start at 0 and scaled by
    ``trajectory.duration / recorded.duration`` (plain time when the durations agree); the
    trajectory is interpolated linearly there.

    Args:
        trajectory: the plan (angles [rad], shape (N, 4)).
        recorded: the human's recorded (mirrored) motion: times [s], shape (M,), angles [rad],
            shape (M, 4).

    Returns:
        Errors [rad], shape (M, 4).
    """
    times = (recorded.t - recorded.t[0]) * (trajectory.duration / recorded.duration)
    return trajectory.at(times) - recorded.q
