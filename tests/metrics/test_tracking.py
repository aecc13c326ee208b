"""Tracking metrics against known answers: keypoint errors, RMSE to a reference and a recording."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from trajbench.errors import InputError
from trajbench.metrics.tracking import (
    keypoint_max_error,
    keypoint_rmse,
    recorded_errors,
    reference_errors,
    reference_on_grid,
    rmse,
)
from trajbench.planners.spline import SplinePlanner
from trajbench.types import JointSeries, Keypoints, Limits, Trajectory

EXACT_ATOL = 1e-12
"""Round-off [rad] where linear interpolation is exact (linear motions, samples on the grid)."""

DT = 0.01
SLOPES = np.array([0.2, -0.1, 0.05, 0.3])  # rad/s
OFFSET = np.array([0.1, 0.2, 0.3, -0.4])  # rad


def linear_trajectory(duration: float = 2.0, dt: float = DT) -> Trajectory:
    """q(t) = OFFSET + SLOPES t: linear interpolation reproduces it exactly between samples."""
    t = np.arange(round(duration / dt) + 1) * dt
    return Trajectory(dt, OFFSET + np.outer(t, SLOPES))


def test_keypoint_errors_have_known_rmse_and_max() -> None:
    traj = linear_trajectory()
    t = np.arange(5) * 0.5
    q = OFFSET + np.outer(t, SLOPES)
    q[1, 1] += 0.03  # joint 2 misses two keypoints by 3 and 4 cm-scale radians
    q[3, 1] -= 0.04
    per_joint, overall = keypoint_rmse(traj, Keypoints(t, q))
    assert_allclose(
        per_joint,
        [0, np.sqrt((0.03**2 + 0.04**2) / 5), 0, 0],
        atol=EXACT_ATOL,
        err_msg="RMSE per joint over K = 5",
    )
    assert_allclose(
        overall, np.sqrt((0.03**2 + 0.04**2) / 20), atol=EXACT_ATOL, err_msg="RMSE over K x 4"
    )
    assert_allclose(
        keypoint_max_error(traj, Keypoints(t, q)),
        [0, 0.04, 0, 0],
        atol=EXACT_ATOL,
        err_msg="max |error|",
    )


def test_keypoints_between_samples_are_interpolated() -> None:
    """Keypoint times off the grid: interpolation at the time, not the nearest sample."""
    traj = linear_trajectory()
    t = np.array([0.0, 0.333, 1.2345, 1.6789, 2.0])
    kp = Keypoints(t, OFFSET + np.outer(t, SLOPES))
    assert_allclose(keypoint_rmse(traj, kp)[0], 0.0, atol=EXACT_ATOL, err_msg="linear motion")
    nearest = traj.q[np.round(t / DT).astype(int)]
    assert np.abs(nearest - kp.q).max() > 1e-4, "the nearest sample would miss"


def test_keypoints_of_a_slower_plan_are_compared_by_phase() -> None:
    """A plan twice as long through the same path: errors at scaled times are zero."""
    slow = Trajectory(DT, OFFSET + np.outer(np.arange(401) * DT / 2, SLOPES))
    t = np.arange(5) * 0.5
    kp = Keypoints(t, OFFSET + np.outer(t, SLOPES))
    assert_allclose(keypoint_max_error(slow, kp), 0.0, atol=EXACT_ATOL, err_msg="phase matching")


def test_rmse_of_known_errors() -> None:
    errors = np.zeros((4, 4))
    errors[:, 2] = [1.0, -1.0, 1.0, -1.0]
    per_joint, overall = rmse(errors)
    assert_allclose(per_joint, [0, 0, 1, 0], atol=EXACT_ATOL, err_msg="per joint")
    assert_allclose(overall, 0.5, atol=EXACT_ATOL, err_msg="sqrt(4 / 16)")


def test_reference_on_the_same_grid() -> None:
    traj = linear_trajectory()
    shifted = traj.q + np.array([0.0, 0.05, 0.0, 0.0])
    per_joint, overall = rmse(reference_errors(traj, None, shifted))  # type: ignore[arg-type]
    assert_allclose(per_joint, [0, 0.05, 0, 0], atol=EXACT_ATOL, err_msg="constant offset")
    assert_allclose(overall, 0.025, atol=EXACT_ATOL, err_msg="sqrt(0.05^2 / 4)")


def test_reference_of_another_length_spans_the_same_duration() -> None:
    traj = linear_trajectory()
    coarse = linear_trajectory(dt=0.05).q  # 41 samples over the same 2 s
    assert_allclose(
        reference_on_grid(traj, coarse),
        traj.q,
        atol=EXACT_ATOL,
        err_msg="resampled linear reference",
    )


def test_reference_trajectory_resampled_by_time() -> None:
    traj = linear_trajectory()
    assert_allclose(
        reference_on_grid(traj, linear_trajectory(dt=0.004)),
        traj.q,
        atol=EXACT_ATOL,
        err_msg="finer reference, same duration",
    )
    slow = Trajectory(DT, OFFSET + np.outer(np.arange(401) * DT / 2, SLOPES))
    assert_allclose(
        reference_on_grid(traj, slow),
        traj.q,
        atol=EXACT_ATOL,
        err_msg="longer reference, matched by phase",
    )


def test_default_reference_is_the_spline_through_the_keypoints() -> None:
    t = np.arange(9) * 0.25
    q = np.stack([np.sin(t), np.cos(t), t**2 / 4, -t / 2], axis=1)
    kp = Keypoints(t, q)
    limits = Limits(
        np.full(4, -5.0),
        np.full(4, 5.0),
        np.full(4, 10.0),
        np.full(4, 100.0),
        np.full(4, 1e4),
        np.full(4, 5.0),
    )
    spline = SplinePlanner(dt=DT).plan(kp, limits, rng=np.random.default_rng(0)).trajectory
    assert spline is not None
    assert_allclose(reference_errors(spline, kp), 0.0, atol=EXACT_ATOL, err_msg="Q_ref itself")
    moved = Trajectory(DT, spline.q + 0.01)
    assert_allclose(
        rmse(reference_errors(moved, kp))[1], 0.01, atol=EXACT_ATOL, err_msg="Q_ref + 0.01 rad"
    )


def test_recorded_motion_is_compared_from_its_own_start() -> None:
    traj = linear_trajectory()
    t = 3.0 + np.arange(101) * 0.02  # the recording starts at 3 s (trimmed at onset)
    q = OFFSET + np.outer(t - 3.0, SLOPES) + np.array([0.0, 0.0, 0.0, 0.02])
    errors = recorded_errors(traj, JointSeries(t, q, source="test"))
    assert errors.shape == (101, 4)
    assert_allclose(rmse(errors)[0], [0, 0, 0, 0.02], atol=EXACT_ATOL, err_msg="offset joint 4")


@pytest.mark.parametrize(
    "reference",
    [np.zeros((201, 3)), np.zeros((2, 4)), np.full((201, 4), np.nan), np.zeros(201)],
    ids=["three-columns", "two-samples", "nan", "one-dimensional"],
)
def test_bad_reference(reference: np.ndarray) -> None:
    with pytest.raises(InputError) as info:
        reference_on_grid(linear_trajectory(), reference)
    assert info.value.field == "reference"
