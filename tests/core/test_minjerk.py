"""The minimum-jerk problem's feasibility screen: exact for what it claims, in both directions.

The divided-difference bound is a necessary condition (it never refuses a feasible problem,
Hermite-Genocchi), the LP decides the full problem's constraints; each is checked against a
closed-form answer and against IPOPT on the same problem.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from tests.helpers import drinking_like_keypoints
from trajbench.errors import PlanFailure
from trajbench.minjerk import divided_difference_reason, divided_differences, solve_min_jerk
from trajbench.robot import load_profile
from trajbench.types import Keypoints, Limits, Status

DT = 0.01
T = 1.0
"""Duration [s] of the rest-to-rest moves."""


def rest_to_rest(distance: float) -> Keypoints:
    """Every joint moves ``distance`` [rad] from rest to rest in :data:`T`."""
    q0 = np.array([-0.3, -0.3, 1.0, 0.0])
    return Keypoints(np.array([0.0, T]), np.stack([q0, q0 + distance]), source="move")


def quintic(t: np.ndarray) -> np.ndarray:
    """The minimum-jerk rest-to-rest shape s(t / T) (Flash & Hogan), shape like ``t``."""
    s = t / T
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def uniform_limits(v: float, a: float, j: float) -> Limits:
    base = load_profile().limits
    return replace(base, v_max=np.full(4, v), a_max=np.full(4, a), j_max=np.full(4, j),
                   v_safe=np.full(4, v))  # fmt: skip


def test_divided_differences_of_a_cubic_are_its_leading_coefficient() -> None:
    """Order 3 over any four distinct nodes is the cubic's leading coefficient; orders 1 and 2
    are exact divided differences of the values (no end condition: multiplicity 1)."""
    tau = np.array([0.0, 0.13, 0.4, 0.41, 0.9, 1.3])
    f = 2.5 * tau**3 - tau**2 + 0.5 * tau + 3.0
    w = divided_differences(tau, 1)
    assert_allclose(w[3](f[:, None]), 2.5, rtol=1e-12, err_msg="third divided difference")
    assert_allclose(w[1](f[:, None])[:, 0], np.diff(f) / np.diff(tau), rtol=1e-12,
                    err_msg="first")  # fmt: skip


def test_repeated_ends_use_the_rest_conditions() -> None:
    """With the ends at rest (v = a = 0: multiplicity 3) the divided differences of the
    rest-to-rest quintic lie within the range of f^(r) / r! over their nodes."""
    tau = np.array([0.0, 0.2, 0.45, 0.5, 0.8, T])
    dense = np.linspace(0.0, T, 20001)
    derivs = {1: 30 * (dense**2 - 2 * dense**3 + dense**4),
              2: 60 * dense - 180 * dense**2 + 120 * dense**3,
              3: 60 - 360 * dense + 360 * dense**2}  # fmt: skip
    w = divided_differences(tau, 3)
    for r in (1, 2, 3):
        values = w[r](quintic(tau)[:, None])[:, 0] * math.factorial(r)
        for row, value in enumerate(values):
            cols = w[r].columns[row]
            inside = (dense >= tau[cols.min()]) & (dense <= tau[cols.max()])
            lo, hi = derivs[r][inside].min(), derivs[r][inside].max()
            assert lo - 1e-9 <= value <= hi + 1e-9, (r, row, value, lo, hi)


@pytest.mark.parametrize(("scale", "infeasible"), [(1.01, True), (0.99, False)])
def test_the_jerk_bound_of_a_rest_to_rest_move(scale: float, infeasible: bool) -> None:
    """From rest to rest in T under |jerk| <= J the move cannot exceed J T^3 / 12 by the bound
    (f[0, 0, T, T] = -2 D / T^3); just below it the bound says nothing."""
    jerk = 100.0
    distance = scale * jerk * T**3 / 12
    limits = uniform_limits(10.0, 100.0, jerk)
    kp = rest_to_rest(distance)
    reason = divided_difference_reason(kp.t, kp.q, limits, 0.0, rest_acceleration=True)
    assert (reason is not None) == infeasible, reason
    if infeasible:
        assert "jerk of at least" in reason and "ends at rest" in reason, reason
        assert f"{12 * distance / T**3:.4g} rad/s^3" in reason, reason


def test_a_tolerance_relaxes_the_bound() -> None:
    """δ moves each end value δ towards the other: the move shrinks by 2 δ."""
    jerk, delta = 100.0, 0.01
    limits = uniform_limits(10.0, 100.0, jerk)
    kp = rest_to_rest(jerk * T**3 / 12 + delta)  # infeasible exactly, feasible with δ
    assert divided_difference_reason(kp.t, kp.q, limits, 0.0, True) is not None
    assert divided_difference_reason(kp.t, kp.q, limits, delta, True) is None


def test_the_bound_never_refuses_a_solved_problem() -> None:
    """Each optimum the solver finds passes the screen: at the limits themselves too."""
    kp = drinking_like_keypoints()
    limits = load_profile().limits
    for rest in (True, False):
        sol = solve_min_jerk(kp, limits, dt=DT, tolerance=0.0, rest_acceleration=rest)
        tight = replace(limits, j_max=np.abs(sol.u).max(axis=0))  # the optimum's own jerk
        assert divided_difference_reason(kp.t, kp.q, tight, 0.0, rest) is None


def velocity_acceleration_limits() -> Limits:
    """v_max 0.5 rad/s, a_max 1 rad/s^2, a jerk limit far away: from rest to rest in 1 s a
    joint moves at most v T - v^2 / a = 0.25 rad, while the divided differences allow
    min(v T, a T^2 / 2) = 0.5 rad."""
    return uniform_limits(0.5, 1.0, 1e4)


def test_the_lp_refuses_what_the_bound_lets_through() -> None:
    limits = velocity_acceleration_limits()
    kp = rest_to_rest(0.375)
    assert divided_difference_reason(kp.t, kp.q, limits, 0.0, True) is None
    with pytest.raises(PlanFailure) as screened:
        solve_min_jerk(kp, limits, dt=DT, tolerance=0.0)
    assert screened.value.status is Status.INFEASIBLE
    assert screened.value.info["feasibility"] == "lp", screened.value.info
    assert "HiGHS" in str(screened.value)
    with pytest.raises(PlanFailure) as unscreened:
        solve_min_jerk(kp, limits, dt=DT, tolerance=0.0, screen=False)
    assert unscreened.value.status is Status.INFEASIBLE, "IPOPT agrees"
    assert "Infeasible_Problem_Detected" in str(unscreened.value)


def test_the_lp_lets_a_feasible_full_problem_through_unchanged() -> None:
    """0.2 rad is reachable, but the quintic's peak acceleration 5.77 D / T^2 = 1.15 rad/s^2 is
    not: the full problem is solved, with the same answer screened or not."""
    limits = velocity_acceleration_limits()
    kp = rest_to_rest(0.2)
    screened = solve_min_jerk(kp, limits, dt=DT, tolerance=0.0)
    plain = solve_min_jerk(kp, limits, dt=DT, tolerance=0.0, screen=False)
    assert screened.info["full_solve_joints"], "the relaxed optimum breaks a limit"
    assert_allclose(screened.q, plain.q, rtol=0, atol=0, err_msg="screening changed the plan")
    assert np.abs(screened.a).max() <= 1.0 + 1e-6
