"""Known answers for the quintic baseline and the spline reference."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from trajbench.curves import evaluate_piecewise_quintic, jerk_cost, quintic_coefficients
from trajbench.planners.quintic import (
    QuinticPlanner,
    RestToRestQuinticPlanner,
    heuristic_velocities,
)
from trajbench.planners.spline import SplinePlanner
from trajbench.robot import load_profile
from trajbench.types import Keypoints

ANALYTIC_ATOL = 1e-12  # [rad] closed form vs evaluated polynomial
FD_JERK_RTOL = 1e-3  # finite-difference jerk of a quintic at dt = 1 ms


def minimum_jerk(t: np.ndarray, q0: float, q1: float, T: float) -> np.ndarray:
    """Flash-Hogan rest-to-rest profile q0 + D (10 s^3 - 15 s^4 + 6 s^5), s = t/T."""
    s = t / T
    return q0 + (q1 - q0) * (10 * s**3 - 15 * s**4 + 6 * s**5)


def test_rest_to_rest_segment_is_the_analytic_quintic() -> None:
    T, q0, q1 = 1.7, np.array([0.2]), np.array([-0.9])
    zero = np.zeros(1)
    c = quintic_coefficients(q0, zero, zero, q1, zero, zero, T)
    t = np.linspace(0, T, 101)
    q = sum(c[i] * t[:, None] ** i for i in range(6))[:, 0]
    assert_allclose(q, minimum_jerk(t, 0.2, -0.9, T), atol=ANALYTIC_ATOL, err_msg="quintic")


def test_boundary_states_are_met_for_general_conditions() -> None:
    rng = np.random.default_rng(3)
    q0, v0, a0, q1, v1, a1 = rng.normal(size=(6, 4))
    T = 0.8
    c = quintic_coefficients(q0, v0, a0, q1, v1, a1, T)
    powers = np.arange(6)
    pos = (c * T ** powers[:, None]).sum(0)
    vel = (c[1:] * (powers[1:, None] * T ** (powers[1:, None] - 1))).sum(0)
    acc = (c[2:] * (powers[2:, None] * (powers[2:, None] - 1) * T ** (powers[2:, None] - 2))).sum(0)
    assert_allclose(pos, q1, atol=1e-12, err_msg="end position")
    assert_allclose(vel, v1, atol=1e-11, err_msg="end velocity")
    assert_allclose(acc, a1, atol=1e-10, err_msg="end acceleration")


def test_heuristic_velocity_rule() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0])
    q = np.array([[0.0], [1.0], [3.0], [2.0]])
    v = heuristic_velocities(t, q)
    # slopes 1, 2, -1: same sign at knot 1 -> mean 1.5; sign change at knot 2 -> 0; ends at rest
    assert_allclose(v[:, 0], [0.0, 1.5, 0.0, 0.0])


def test_two_keypoints_give_the_minimum_jerk_profile_and_its_jerk_cost() -> None:
    dt, T, D = 0.001, 2.0, 0.8
    kp = Keypoints(np.array([0.0, T]), np.array([[0.0, 0.1, 0.5, 0.0], [D, 0.1, 0.5, -D]]))
    result = QuinticPlanner(dt=dt).plan(kp, load_profile().limits, rng=np.random.default_rng(0))
    assert result.ok, result.message
    traj = result.trajectory
    assert_allclose(traj.q[:, 0], minimum_jerk(traj.t, 0.0, D, T), atol=1e-12)
    assert_allclose(jerk_cost(traj)[0], 720 * D**2 / T**5, rtol=1e-4, err_msg="720 D^2 / T^5")


def test_eq14_boundary_conditions_and_keypoints() -> None:
    from tests.helpers import drinking_like_keypoints

    kp = drinking_like_keypoints()
    for planner in (QuinticPlanner(dt=0.001), RestToRestQuinticPlanner(dt=0.001)):
        result = planner.plan(kp, load_profile().limits, rng=np.random.default_rng(0))
        assert result.ok, result.message
        traj = result.trajectory
        assert_allclose(traj.at(kp.t), kp.q, atol=1e-9, err_msg=f"{planner.name} keypoints")
        # analytic end states: zero velocity and acceleration (eq. 14)
        t = np.array([0.0, 1e-4, kp.duration - 1e-4, kp.duration])
        v, a = planner.knot_states(kp)
        q = evaluate_piecewise_quintic(kp.t, kp.q, v, a, t)
        assert_allclose((q[1] - q[0]) / 1e-4, 0.0, atol=1e-3, err_msg="start velocity")
        assert_allclose((q[3] - q[2]) / 1e-4, 0.0, atol=1e-3, err_msg="end velocity")


def test_rest_to_rest_variant_stops_at_every_keypoint() -> None:
    from tests.helpers import drinking_like_keypoints

    kp = drinking_like_keypoints(k=6)
    v, a = RestToRestQuinticPlanner().knot_states(kp)
    assert not v.any() and not a.any()


def test_spline_reference_is_clamped_and_passes_keypoints() -> None:
    from tests.helpers import drinking_like_keypoints

    kp = drinking_like_keypoints()
    traj = SplinePlanner(dt=0.001).plan(kp, load_profile().limits, rng=np.random.default_rng(0))
    assert traj.ok
    assert_allclose(traj.trajectory.at(kp.t), kp.q, atol=1e-9)
    assert_allclose(traj.trajectory.qd[0], 0.0, atol=1e-2, err_msg="clamped start")


@pytest.mark.parametrize("rule", ["nonsense"])
def test_unknown_rule_is_an_input_error(rule: str) -> None:
    from trajbench.errors import InputError

    with pytest.raises(InputError, match="velocity_rule"):
        QuinticPlanner(velocity_rule=rule)


def test_global_quintic_is_the_c4_minimum_jerk_interpolant() -> None:
    from tests.helpers import drinking_like_keypoints
    from trajbench.minjerk import optimal_jerk_cost
    from trajbench.planners.quintic import GlobalQuinticPlanner

    kp = drinking_like_keypoints()
    limits = load_profile().limits
    planner = GlobalQuinticPlanner(dt=0.01)
    spline = planner.spline(kp)
    assert_allclose(spline(kp.t), kp.q, atol=ANALYTIC_ATOL, err_msg="passes every keypoint")
    for order in (1, 2):
        assert_allclose(spline(np.array([0.0, kp.duration]), order), 0.0, atol=1e-9,
                        err_msg=f"eq. 14: derivative {order} at the ends")  # fmt: skip
    inside = kp.t[1:-1]
    for order in range(5):  # continuous up to the fourth derivative at the keypoints
        jump = np.abs(spline(inside - 1e-7, order) - spline(inside + 1e-7, order)).max()
        assert jump < 1e-3, f"derivative {order} jumps by {jump} at a keypoint"
    costs = {
        cls.__name__: jerk_cost(cls(dt=0.01).plan(kp, limits, rng=np.random.default_rng(0))
                                .trajectory).sum()
        for cls in (GlobalQuinticPlanner, QuinticPlanner, RestToRestQuinticPlanner)
    }  # fmt: skip
    assert costs["GlobalQuinticPlanner"] < min(
        costs["QuinticPlanner"], costs["RestToRestQuinticPlanner"]
    )
    best = optimal_jerk_cost(kp, limits, tolerance=0.0, dt=0.01)
    assert_allclose(costs["GlobalQuinticPlanner"], best, rtol=0.01,
                    err_msg="continuous minimum-jerk interpolant vs grid optimum")  # fmt: skip


def test_global_quintic_through_two_keypoints_is_the_minimum_jerk_move() -> None:
    from trajbench.planners.quintic import GlobalQuinticPlanner

    dt, T, D = 0.001, 2.0, 0.8
    kp = Keypoints(np.array([0.0, T]), np.array([[0.0, 0.1, 0.5, 0.0], [D, 0.1, 0.5, -D]]))
    traj = GlobalQuinticPlanner(dt=dt).plan(kp, load_profile().limits,
                                           rng=np.random.default_rng(0)).trajectory  # fmt: skip
    assert_allclose(traj.q[:, 0], minimum_jerk(traj.t, 0.0, D, T), atol=1e-12)
