"""ruckig: exact keypoints, jerk limits as measured, uniform stretching, statuses."""

from __future__ import annotations

import inspect
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from trajbench.checks import describe_limit_violations, keypoint_errors
from trajbench.errors import InputError
from trajbench.planners import ruckig_timing
from trajbench.planners.grid import plan_sample_times
from trajbench.planners.ruckig_timing import (
    KEYPOINT_TOL,
    RuckigPlanner,
    knot_states,
    reference_knot_states,
    sample_segments,
    segment_jerk_limits,
)
from trajbench.types import Status

ON_GRID_KEYPOINT_ATOL = 1e-9
"""Keypoint error [rad] when the keypoints fall on samples (Ruckig reaches its targets exactly)."""
SAMPLING_ATOL = 1e-12
"""Our vectorised phase evaluation against Ruckig's own at_time [rad]."""


@pytest.fixture(scope="module")
def limits(profile_limits):
    return profile_limits


@pytest.fixture(scope="module")
def keypoints(drinking_keypoints):
    return drinking_keypoints


def plan(keypoints, limits, **kwargs):
    return RuckigPlanner(**kwargs).plan(keypoints, limits, rng=np.random.default_rng(0))


def test_passes_every_keypoint_at_the_human_timing(keypoints, limits) -> None:
    result = plan(keypoints, limits)
    assert result.ok, result.message
    assert result.info["time_scale"] == 1.0
    assert abs(result.trajectory.duration - keypoints.duration) < 1e-9
    assert keypoint_errors(result.trajectory, keypoints).max() <= ON_GRID_KEYPOINT_ATOL


def test_measured_and_true_jerk_within_limits(keypoints, limits) -> None:
    planner = RuckigPlanner()
    result = planner.plan(keypoints, limits, rng=np.random.default_rng(0))
    assert not describe_limit_violations(result.trajectory, limits, ("q", "qd", "qdd", "qddd"))
    # the true jerk: every phase of every segment within the limit given to Ruckig
    edge = np.full((2, 4), result.info["edge_jerk_divisor"])
    trajs = planner.segments(keypoints, limits, 1.0, edge)
    jerk = segment_jerk_limits(len(trajs), limits, edge)
    for k, tr in enumerate(trajs):
        for d, prof in enumerate(tr.profiles[0]):
            assert np.abs(prof.j).max() <= jerk[k, d] * (1 + 1e-9) <= limits.j_max[d] * 1.0001


def test_knot_states_follow_the_reference_spline(keypoints, limits) -> None:
    planner = RuckigPlanner()
    trajs = planner.segments(keypoints, limits, 1.0, np.ones((2, 4)))
    ref_v, ref_a = reference_knot_states(keypoints)
    for k, tr in enumerate(trajs):
        _, v, a = tr.at_time(0.0)
        assert_allclose(v, ref_v[k], atol=1e-9, err_msg=f"velocity at keypoint {k}")
        assert_allclose(a, ref_a[k], atol=1e-9, err_msg=f"acceleration at keypoint {k}")
    assert_allclose(trajs[-1].at_time(trajs[-1].duration)[1], 0.0, atol=1e-12,
                    err_msg="eq. (14): rest at the end")  # fmt: skip


def test_knot_states_are_clipped_to_what_ruckig_accepts(keypoints, limits) -> None:
    slow = replace(limits, v_max=limits.v_max * 0.2, v_safe=limits.v_safe * 0.2)
    jerk = segment_jerk_limits(keypoints.count - 1, slow, np.ones((2, 4)))
    v, a = knot_states(reference_knot_states(keypoints), slow, 1.0, jerk)
    assert (np.abs(v) < slow.v_max).all()
    assert (np.abs(v) + a**2 / (2 * slow.j_max) <= slow.v_max * (1 + 1e-12)).all()


def test_tight_limits_stretch_the_timing_uniformly(keypoints, limits) -> None:
    free = plan(keypoints, limits).trajectory
    slow = replace(limits, v_max=np.abs(free.qd).max(axis=0) * 0.8,
                   v_safe=np.minimum(limits.v_safe, np.abs(free.qd).max(axis=0) * 0.8))  # fmt: skip
    result = plan(keypoints, slow)
    assert result.ok, result.message
    scale = result.info["time_scale"]
    assert scale > 1.0
    assert result.trajectory.duration == pytest.approx(scale * keypoints.duration, abs=0.01)
    assert keypoint_errors(result.trajectory, keypoints).max() <= KEYPOINT_TOL
    assert not describe_limit_violations(result.trajectory, slow, ("qd",))


def test_hopeless_limits_are_infeasible(keypoints, limits) -> None:
    tiny = replace(limits, v_max=limits.v_max * 1e-3, v_safe=limits.v_safe * 1e-3,
                   a_max=limits.a_max * 1e-3, j_max=limits.j_max * 1e-3)  # fmt: skip
    result = plan(keypoints, tiny)
    assert result.status is Status.INFEASIBLE
    assert "max_time_scale" in result.message


def test_keypoint_outside_range_of_motion_is_infeasible(keypoints, limits) -> None:
    narrow = replace(limits, q_max=np.minimum(limits.q_max, keypoints.q.max(axis=0) - 0.05))
    result = plan(keypoints, narrow)
    assert result.status is Status.INFEASIBLE, result.message
    assert "range of motion" in result.message


def test_vectorised_sampling_matches_at_time(keypoints, limits) -> None:
    trajs = RuckigPlanner().segments(keypoints, limits, 1.0, np.ones((2, 4)))
    times = plan_sample_times(sum(tr.duration for tr in trajs), 0.01)
    offsets = np.concatenate([[0.0], np.cumsum([tr.duration for tr in trajs])[:-1]])
    seg = np.clip(np.searchsorted(offsets, times, side="right") - 1, 0, len(trajs) - 1)
    expected = np.array(
        [trajs[k].at_time(float(t - offsets[k]))[0] for k, t in zip(seg, times, strict=True)]
    )
    assert_allclose(sample_segments(trajs, times), expected, atol=SAMPLING_ATOL,
                    err_msg="phase evaluation vs Ruckig at_time")  # fmt: skip


def test_never_uses_intermediate_positions() -> None:
    """Ruckig's intermediate waypoints call a remote service: the module must never set them."""
    source = inspect.getsource(ruckig_timing)
    assert ".intermediate_positions" not in source


def test_bad_time_scale_raises() -> None:
    with pytest.raises(InputError) as err:
        RuckigPlanner(max_time_scale=0.5)
    assert err.value.field == "ruckig.max_time_scale"
