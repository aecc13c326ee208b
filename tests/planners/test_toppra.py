"""toppra: the reference path, time-optimality, the hold-duration mode and statuses."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from trajbench.checks import describe_limit_violations
from trajbench.curves import reference_spline
from trajbench.derivatives import finite_differences
from trajbench.errors import InputError
from trajbench.experiment import ExperimentConfig, prepare_trials
from trajbench.planners.toppra_timing import (
    LIMIT_MARGIN,
    ToppraPlanner,
    clamped_path,
    edge_acceleration_gain,
    passage_times,
)
from trajbench.types import Status

PASSAGE_TOL = 1e-3
"""Error [rad] of the sampled plan at its own keypoint passage times (keypoints off the grid)."""
ACTIVE_RATIO = 0.95
"""A time-optimal plan runs some joint at no less than this fraction of a limit."""


@pytest.fixture(scope="module")
def limits(profile_limits):
    return profile_limits


@pytest.fixture(scope="module")
def keypoints(drinking_keypoints):
    return drinking_keypoints


def test_path_is_the_reference_spline(keypoints) -> None:
    s = np.linspace(0.0, keypoints.duration, 301)
    assert_allclose(clamped_path(keypoints)(s), reference_spline(keypoints)(s), atol=1e-12,
                    err_msg="toppra path vs Q_ref")  # fmt: skip


def test_passage_times_of_constant_path_acceleration() -> None:
    """From rest with s'' = 1: s = t^2 / 2 and s' = t, so s = 0.5 and 2 are reached at 1 and 2."""
    t = passage_times(np.array([0.0, 0.5, 2.0]), np.array([0.0, 1.0, 2.0]))
    assert_allclose(t, [0.0, 1.0, 2.0], atol=1e-12, err_msg="passage times")


def test_time_optimal_plan_is_fast_and_within_limits(keypoints, limits) -> None:
    planner = ToppraPlanner()
    result = planner.plan(keypoints, limits, rng=np.random.default_rng(0))
    assert result.ok, result.message
    traj = result.trajectory
    assert not planner.keeps_duration
    assert traj.duration < keypoints.duration
    assert not describe_limit_violations(traj, limits, ("q", "qd", "qdd"))
    ratio = max((np.abs(traj.qd).max(axis=0) / limits.v_max).max(),
                (np.abs(traj.qdd).max(axis=0) / limits.a_max).max())  # fmt: skip
    assert ratio >= ACTIVE_RATIO * LIMIT_MARGIN, f"no limit is active: {ratio:.3f}"
    assert_allclose(traj.q[[0, -1]], keypoints.q[[0, -1]], atol=1e-9, err_msg="end points")


def test_keypoints_are_passed_at_the_recorded_times(keypoints, limits) -> None:
    result = ToppraPlanner().plan(keypoints, limits, rng=np.random.default_rng(0))
    times = np.array(result.info["keypoint_times"])
    assert (np.diff(times) > 0).all() and times[0] == 0.0
    assert times[-1] == pytest.approx(result.info["minimum_time"], rel=1e-9)
    assert result.info["max_keypoint_error_at_passage"] <= PASSAGE_TOL


def test_hold_duration_slows_the_optimum_uniformly(keypoints, limits) -> None:
    fast = ToppraPlanner().plan(keypoints, limits, rng=np.random.default_rng(0))
    planner = ToppraPlanner(hold_duration=True)
    held = planner.plan(keypoints, limits, rng=np.random.default_rng(0))
    assert held.ok, held.message
    assert planner.keeps_duration
    assert abs(held.trajectory.duration - keypoints.duration) <= planner.dt / 2
    slow = held.info["minimum_time"] / keypoints.duration
    peak_fast = np.abs(fast.trajectory.qd).max(axis=0)
    assert_allclose(np.abs(held.trajectory.qd).max(axis=0), peak_fast * slow, rtol=0.02,
                    err_msg="velocities scale by T_min / T")  # fmt: skip


def test_hold_duration_infeasible_when_the_human_is_too_fast(keypoints, limits) -> None:
    slow = replace(limits, v_max=limits.v_max * 0.03, v_safe=limits.v_safe * 0.03)
    result = ToppraPlanner(hold_duration=True).plan(keypoints, slow, rng=None)
    assert result.status is Status.INFEASIBLE
    assert "cannot hold" in result.message
    assert result.info["minimum_time"] > keypoints.duration


def test_hopeless_limits_are_infeasible(keypoints, limits) -> None:
    tiny = replace(limits, v_max=limits.v_max * 1e-3, v_safe=limits.v_safe * 1e-3,
                   a_max=limits.a_max * 1e-3)  # fmt: skip
    result = ToppraPlanner().plan(keypoints, tiny, rng=None)
    assert result.status is Status.INFEASIBLE
    assert "max_time_scale" in result.message


def test_keypoint_outside_range_of_motion_is_infeasible(keypoints, limits) -> None:
    narrow = replace(limits, q_min=np.maximum(limits.q_min, keypoints.q.min(axis=0) + 0.05))
    result = ToppraPlanner().plan(keypoints, narrow, rng=None)
    assert result.status is Status.INFEASIBLE and "range of motion" in result.message


def test_bad_time_scale_raises() -> None:
    with pytest.raises(InputError) as err:
        ToppraPlanner(max_time_scale=np.nan)
    assert err.value.field == "toppra.max_time_scale"


def test_edge_acceleration_gain_is_attained_by_a_bang_bang_acceleration() -> None:
    """|a| = 1 with the sign of the end stencil's Peano kernel (positive up to 5/3 steps, then
    negative) is measured as 7/3 at the first sample: the worst case, the gain."""
    switch = 5.0 / 3.0
    s = np.arange(8.0)  # samples of unit step, from rest
    late = s - switch  # a = +1 up to the switch, then -1 (the stencil reads samples 0..3)
    q = np.where(s <= switch, s**2 / 2, switch**2 / 2 + switch * late - late**2 / 2)
    measured = finite_differences(np.repeat(q[:, None], 4, axis=1), 1.0).qdd[0, 0]
    assert_allclose(measured, 7.0 / 3.0, rtol=1e-12, err_msg="bang-bang end acceleration")
    assert_allclose(edge_acceleration_gain(), 7.0 / 3.0, rtol=1e-6, err_msg="gain")


def test_plans_within_their_limits_get_no_end_margin(keypoints, limits) -> None:
    result = ToppraPlanner().plan(keypoints, limits, rng=None)
    assert result.ok and result.info["end_margin"] is False


END_VIOLATORS = ("ADL006FR5angles.csv", "ADL003FL3angles.csv", "ADL002AL1angles.csv")
"""UE-ADL reaching trials whose time-optimal plan was measured 1.5-1.8 times over
the acceleration limit at an end sample (LIMIT_VIOLATION) before the end margin."""


@pytest.mark.shared
@pytest.mark.parametrize("name", END_VIOLATORS)
def test_the_end_margin_keeps_measured_end_accelerations_within_the_limit(
    name: str, shared_data: Path, tmp_path: Path, limits
) -> None:
    """At the ends within the limit itself, elsewhere by the project's rule.

    The loader reads drinking file names only: the trial is linked under one.
    """
    subject = name[:6]
    (tmp_path / f"{name[:7]}D{name[7:]}").symlink_to(shared_data / "ue_adl" / subject / name)
    (trial,) = prepare_trials(ExperimentConfig(dataset=str(tmp_path)), limits)
    result = ToppraPlanner().plan(trial.keypoints, limits, rng=None)
    assert result.ok, result.message
    assert result.info["end_margin"] is True
    traj = result.trajectory
    ends = np.abs(traj.qdd[[0, -1]])
    assert (ends <= limits.a_max).all(), f"end accelerations {ends} over {limits.a_max}"
    assert not describe_limit_violations(traj, limits, ("q", "qd", "qdd"))
