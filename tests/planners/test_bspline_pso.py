"""bspline-pso: the quintic spline's known answers, the swarm's improvement, seeds and statuses."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import trapezoid

from trajbench.checks import describe_limit_violations
from trajbench.curves import rest_quintic_spline
from trajbench.errors import InputError
from trajbench.planners.bspline_pso import (
    BSplinePSOPlanner,
    check_times,
    intervals_from_weights,
    jerk_integral,
    limit_penalty,
)
from trajbench.types import Keypoints, Status

FAST = {"pop_size": 10, "n_generations": 8}
"""A short real swarm for the unit tests."""
EXACT_RTOL = 1e-9
"""Closed-form quantities of the quintic spline."""
PASSAGE_ATOL = 1e-6
"""Error [rad] of the sampled plan at the optimised keypoint times."""


@pytest.fixture(scope="module")
def limits(profile_limits):
    return profile_limits


@pytest.fixture(scope="module")
def keypoints(drinking_keypoints):
    return drinking_keypoints


def test_two_point_spline_is_the_minimum_jerk_quintic() -> None:
    """The only quintic at rest at both ends: Flash-Hogan, jerk integral 720 D^2 / T^5."""
    duration = 1.5
    q0, q1 = np.deg2rad([-10.0, -20.0, 60.0, 0.0]), np.deg2rad([10.0, -50.0, 100.0, 10.0])
    spline = rest_quintic_spline(np.array([0.0, duration]), np.stack([q0, q1]))
    s = np.linspace(0.0, 1.0, 51)[:, None]
    expected = q0 + (q1 - q0) * (10 * s**3 - 15 * s**4 + 6 * s**5)
    assert_allclose(spline(s[:, 0] * duration), expected, atol=1e-12, err_msg="positions")
    assert_allclose(jerk_integral(spline), 720 * np.sum((q1 - q0) ** 2) / duration**5,
                    rtol=EXACT_RTOL, err_msg="jerk integral")  # fmt: skip


def test_spline_passes_keypoints_at_rest_at_both_ends(keypoints) -> None:
    spline = rest_quintic_spline(keypoints.t, keypoints.q)
    assert_allclose(spline(keypoints.t), keypoints.q, atol=1e-12, err_msg="keypoints")
    for order in (1, 2):
        assert_allclose(spline(keypoints.t[[0, -1]], order), 0.0, atol=1e-9,
                        err_msg=f"derivative {order} at the ends (eq. 14)")  # fmt: skip


def test_jerk_integral_is_exact(keypoints) -> None:
    spline = rest_quintic_spline(keypoints.t, keypoints.q)
    t = np.linspace(0.0, keypoints.duration, 400_001)
    dense = trapezoid(np.sum(spline(t, 3) ** 2, axis=1), t)
    assert_allclose(jerk_integral(spline), dense, rtol=1e-6, err_msg="Gauss-Legendre vs dense")


def test_interval_weights_keep_the_duration() -> None:
    human = np.array([0.3, 0.4, 0.3])
    assert_allclose(intervals_from_weights(np.ones(3), human), human, rtol=EXACT_RTOL,
                    err_msg="x = 1 is the human's timing")  # fmt: skip
    h = intervals_from_weights(np.array([0.5, 2.0, 1.0]), human)
    assert_allclose(h.sum(), human.sum(), rtol=EXACT_RTOL, err_msg="duration")
    assert h[1] > h[0]


def test_swarm_lowers_the_jerk_within_limits(keypoints, limits) -> None:
    planner = BSplinePSOPlanner(**FAST)
    result = planner.plan(keypoints, limits, rng=np.random.default_rng(0))
    assert result.ok, result.message
    info = result.info
    assert info["jerk_ratio_to_human_timing"] < 1.0, "no better than the human's timing"
    assert info["limit_penalty"] == 0.0
    assert info["evaluations"] == FAST["pop_size"] * FAST["n_generations"]
    assert abs(result.trajectory.duration - keypoints.duration) <= planner.dt / 2
    assert info["max_keypoint_error_at_passage"] <= PASSAGE_ATOL
    assert not describe_limit_violations(result.trajectory, limits, planner.enforced_limits)


def test_same_rng_same_plan_other_rng_other_swarm(keypoints, limits) -> None:
    planner = BSplinePSOPlanner(**FAST)
    a = planner.plan(keypoints, limits, rng=np.random.default_rng(5))
    b = planner.plan(keypoints, limits, rng=np.random.default_rng(5))
    c = planner.plan(keypoints, limits, rng=np.random.default_rng(6))
    assert np.array_equal(a.trajectory.q, b.trajectory.q)
    assert a.info["pso_seed"] != c.info["pso_seed"]


def test_tight_acceleration_limit_is_traded_against_jerk(keypoints, limits) -> None:
    """Under an acceleration limit the human's timing breaks; the swarm lowers the excess, and a
    remaining excess is reported as LIMIT_VIOLATION, not OK."""
    spline = rest_quintic_spline(keypoints.t, keypoints.q)
    peak = np.abs(spline(np.linspace(0, keypoints.duration, 601), 2)).max(axis=0)
    tight = replace(limits, a_max=peak * 0.7)
    human = limit_penalty(spline, check_times(spline), tight)
    result = BSplinePSOPlanner(pop_size=16, n_generations=20).plan(
        keypoints, tight, rng=np.random.default_rng(0)
    )
    assert human > 0.0
    assert result.info["limit_penalty"] < 0.75 * human
    if result.info["limit_penalty"] > 1e-6:
        assert result.status is Status.LIMIT_VIOLATION, result.message
        assert "acceleration" in result.message


def test_hopeless_limits_are_infeasible(keypoints, limits) -> None:
    tiny = replace(limits, v_max=limits.v_max * 1e-3, v_safe=limits.v_safe * 1e-3)
    result = BSplinePSOPlanner(**FAST).plan(keypoints, tiny, rng=np.random.default_rng(0))
    assert result.status is Status.INFEASIBLE
    assert "velocity limit" in result.message


def test_two_keypoints_are_too_few(limits) -> None:
    kp = Keypoints(np.array([0.0, 1.0]), np.deg2rad([[-10, -20, 60, 0], [-20, -30, 90, -10.0]]))
    result = BSplinePSOPlanner(**FAST).plan(kp, limits, rng=np.random.default_rng(0))
    assert result.status is Status.INVALID_INPUT and "3" in result.message


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"pop_size": 0}, "pop_size"), ({"n_generations": 2.5}, "n_generations"),
     ({"interval_bounds": (1.5, 2.0)}, "interval_bounds")],
)  # fmt: skip
def test_bad_options_raise_input_error(kwargs, field) -> None:
    with pytest.raises(InputError) as err:
        BSplinePSOPlanner(**kwargs)
    assert err.value.field == f"bspline-pso.{field}"


def test_convergence_is_handed_to_the_store(keypoints, limits) -> None:
    """The swarm's best objective after each iteration: one value a generation, never rising,
    ending at the objective of the plan."""
    from trajbench.planners.bspline_pso import PSO_PROGRESS
    from trajbench.tasks import PROGRESS_INFO

    result = BSplinePSOPlanner(**FAST).plan(keypoints, limits, rng=np.random.default_rng(0))
    assert result.ok, result.message
    [(name, seed, step, costs)] = result.info[PROGRESS_INFO]
    assert (name, step, seed) == (PSO_PROGRESS, "iteration", result.info["pso_seed"])
    assert len(costs) == FAST["n_generations"]
    assert np.all(np.diff(costs) <= 1e-12), "a global best never gets worse"
    assert costs[-1] == pytest.approx(result.info["objective"])
