"""The core types validate their input once and are immutable."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from trajbench.errors import InputError
from trajbench.types import JointSeries, Keypoints, Limits, PlanResult, Status, Trajectory

EXACT_ATOL = 1e-9  # round-off of an exact stencil on values of order 1


def test_trajectory_arrays_are_read_only() -> None:
    traj = Trajectory(0.01, np.zeros((10, 4)))
    with pytest.raises(ValueError):
        traj.q[0, 0] = 1.0
    with pytest.raises(ValueError):
        traj.qd[0, 0] = 1.0


def test_derivative_stencils_are_exact_for_low_degree_polynomials() -> None:
    dt = 0.01
    t = np.arange(301) * dt
    q = np.stack([t**2, 2 * t**2, t**3, t**4], axis=-1)
    traj = Trajectory(dt, q)
    # 3-point velocity and 3/4-point acceleration stencils are exact up to degree 2, at the ends as
    # well as inside; the interval jerk (third difference at the interval midpoints) up to degree
    # 4 inside, the end intervals taking their neighbour's value.
    assert_allclose(traj.qd[:, 0], 2 * t, atol=EXACT_ATOL, err_msg="velocity of t^2")
    assert_allclose(traj.qdd[:, 1], 4.0, atol=EXACT_ATOL * 1e2, err_msg="acceleration of 2t^2")
    assert traj.qddd.shape == (300, 4) and traj.jerk_times.shape == (300,)
    assert_allclose(traj.qddd[:, 2], 6.0, atol=EXACT_ATOL * 1e4, err_msg="jerk of t^3")
    assert_allclose(traj.qddd[1:-1, 3], 24 * traj.jerk_times[1:-1], atol=EXACT_ATOL * 1e4,
                    err_msg="jerk of t^4")  # fmt: skip
    assert_allclose(traj.qddd[[0, -1], 3], traj.qddd[[1, -2], 3], err_msg="end intervals")
    assert_allclose(traj.duration, 3.0)


def test_derivatives_converge_at_second_order() -> None:
    errors = []
    for dt in (0.01, 0.005):
        t = np.arange(round(1 / dt) + 1) * dt
        q = np.repeat(np.sin(3 * t)[:, None], 4, axis=1)
        traj = Trajectory(dt, q)
        inner = slice(1, -1)  # the end intervals are first order (the jerk 1.5 samples in)
        errors.append(np.abs(traj.qddd[inner, 0] + 27 * np.cos(3 * traj.jerk_times[inner])).max())
    assert 3.5 < errors[0] / errors[1] < 4.5, f"halving dt should quarter the jerk error: {errors}"


@pytest.mark.parametrize(
    ("t", "match"),
    [([0.0, 0.1, 0.1], "duplicate time"), ([0.0, 0.2, 0.1], "decreasing time")],
)
def test_keypoint_times_must_increase(t: list[float], match: str) -> None:
    with pytest.raises(InputError, match=match):
        Keypoints(np.array(t), np.zeros((3, 4)), source="kp.csv")


def test_non_finite_value_names_the_joint() -> None:
    q = np.zeros((3, 4))
    q[1, 2] = np.nan
    with pytest.raises(InputError, match="elbow_flex") as info:
        JointSeries(np.arange(3.0), q, source="trial.csv")
    assert "trial.csv" in str(info.value)


def test_wrong_joint_count_is_rejected() -> None:
    with pytest.raises(InputError, match="expected 4 joint columns"):
        Keypoints(np.arange(3.0), np.zeros((3, 3)))


def test_limits_reject_inverted_range() -> None:
    ones = np.ones(4)
    with pytest.raises(InputError, match="shoulder_flex"):
        Limits(q_min=np.array([0, 2, 0, 0.0]), q_max=ones, v_max=ones, a_max=ones, j_max=ones,
               v_safe=ones)  # fmt: skip


def test_plan_result_status_coerced_and_info_frozen() -> None:
    result = PlanResult("ok", None, info={"a": 1})
    assert result.status is Status.OK and result.ok
    with pytest.raises(TypeError):
        result.info["b"] = 2  # type: ignore[index]


def test_keypoint_times_must_lie_on_the_trajectory() -> None:
    with pytest.raises(InputError, match="leave the trajectory"):
        Trajectory(0.1, np.zeros((6, 4)), keypoint_times=np.array([0.0, 0.7]))
    with pytest.raises(InputError, match="keypoint_times"):
        Trajectory(0.1, np.zeros((6, 4)), keypoint_times=np.array([0.3, 0.2]))
    traj = Trajectory(0.1, np.zeros((6, 4)), keypoint_times=np.array([0.0, 0.25, 0.5]))
    assert traj.keypoint_times.flags.writeable is False
