"""casadi-minjerk: the Flash-Hogan known answers, optimality, limits and failure statuses."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from tests.helpers import drinking_like_keypoints
from trajbench import minjerk
from trajbench.checks import describe_limit_violations, keypoint_errors
from trajbench.curves import jerk_cost, reference_spline
from trajbench.errors import InputError, PlanFailure
from trajbench.minjerk import (
    QP_SOLVERS,
    active_set_box_qp,
    box_qp_residual,
    optimal_jerk_cost,
    polish_box_qp,
    solve_min_jerk,
)
from trajbench.planners.casadi_minjerk import CasadiMinJerkPlanner
from trajbench.planners.quintic import QuinticPlanner, RestToRestQuinticPlanner
from trajbench.planners.spline import SplinePlanner
from trajbench.types import Keypoints, Status, Trajectory

DT = 0.01
MOVE_T = 1.0  # rest-to-rest duration [s]
Q0 = np.deg2rad([-10.0, -20.0, 60.0, 0.0])
DISPLACEMENT = np.deg2rad([20.0, -30.0, 40.0, 10.0])

# The grid solution converges to the continuous quintic as O(dt^2): at dt = 0.01 s the measured
# position error is 2.7e-5 of the displacement and the jerk integral 5.0e-4 above 720 D^2/T^5.
FLASH_HOGAN_POS_RTOL = 5e-5
"""Largest position error of the rest-to-rest plan, relative to the displacement."""
FLASH_HOGAN_COST_RTOL = 1e-3
"""Relative error of the jerk integral against 720 D^2 / T^5."""
FD_COST_RTOL = 1.5e-2
"""Relative error of the metrics' jerk cost against 720 D^2 / T^5 for a 1 s move at 100 Hz: the
end intervals measure the jerk 1.5 samples in, about 120 (dt / T)^2 = 1.2 % low."""
SOLVER_AGREEMENT_RTOL = 1e-6
"""Two solvers (or methods) of the same convex QP agree on the optimum to this relative error."""
FULL_METHOD_RTOL = 1e-5
"""The full method's IPOPT relaxes bounds by 1e-8 (bound_relax_factor): optimum agrees to this."""
DYNAMICS_ATOL = 1e-9
"""Residual [rad, rad/s, rad/s^2] of the exact triple-integrator step in the returned states."""


@pytest.fixture(scope="module")
def limits(profile_limits):
    return profile_limits


def rest_to_rest() -> Keypoints:
    return Keypoints(np.array([0.0, MOVE_T]), np.stack([Q0, Q0 + DISPLACEMENT]))


def flash_hogan(t: np.ndarray) -> np.ndarray:
    """The minimum-jerk rest-to-rest quintic (Flash & Hogan 1985) [rad], shape (N, 4)."""
    s = (t / MOVE_T)[:, None]
    return Q0 + DISPLACEMENT * (10 * s**3 - 15 * s**4 + 6 * s**5)


def small_keypoints() -> Keypoints:
    """A 2 s, 6-keypoint drinking-like motion: quick enough for the full IPOPT problem."""
    return drinking_like_keypoints(k=6, duration=2.0)


def test_rest_to_rest_is_the_flash_hogan_quintic(limits) -> None:
    sol = solve_min_jerk(rest_to_rest(), limits, dt=DT, tolerance=0.0)
    t = np.arange(sol.q.shape[0]) * DT
    err = np.abs(sol.q - flash_hogan(t)).max(axis=0) / np.abs(DISPLACEMENT)
    assert (err < FLASH_HOGAN_POS_RTOL).all(), f"relative position error {err}"
    expected = 720 * np.sum(DISPLACEMENT**2) / MOVE_T**5
    assert_allclose(sol.jerk_integral, expected, rtol=FLASH_HOGAN_COST_RTOL,
                    err_msg="jerk integral vs 720 D^2/T^5")  # fmt: skip
    measured = jerk_cost(Trajectory(DT, sol.q)).sum()
    assert_allclose(measured, expected, rtol=FD_COST_RTOL, err_msg="metrics jerk cost")


def test_tolerance_shortens_the_move_by_two_deltas(limits) -> None:
    """With δ the optimum starts δ late and stops δ short: cost 720 (|D| - 2δ)^2 / T^5."""
    delta = 0.01
    sol = solve_min_jerk(rest_to_rest(), limits, dt=DT, tolerance=delta)
    expected = 720 * np.sum((np.abs(DISPLACEMENT) - 2 * delta) ** 2) / MOVE_T**5
    assert_allclose(sol.jerk_integral, expected, rtol=FLASH_HOGAN_COST_RTOL,
                    err_msg="jerk integral with keypoint tolerance")  # fmt: skip
    assert sol.info["active_keypoint_bounds"] == 8, sol.info


def test_states_follow_the_exact_triple_integrator(limits) -> None:
    sol = solve_min_jerk(drinking_like_keypoints(), limits, dt=DT)
    q, v, a, u = sol.q, sol.v, sol.a, sol.u
    for name, lhs, rhs in (
        ("q", q[1:], q[:-1] + v[:-1] * DT + a[:-1] * DT**2 / 2 + u * DT**3 / 6),
        ("v", v[1:], v[:-1] + a[:-1] * DT + u * DT**2 / 2),
        ("a", a[1:], a[:-1] + u * DT),
    ):
        assert_allclose(lhs, rhs, atol=DYNAMICS_ATOL, err_msg=f"{name} dynamics")
    for name, state in (("v", v), ("a", a)):  # eq. (14)
        assert_allclose(state[[0, -1]], 0.0, atol=DYNAMICS_ATOL, err_msg=f"{name} at the ends")
    assert_allclose(sol.jerk_integral, np.sum(u**2) * DT, rtol=1e-12, err_msg="jerk integral")


@pytest.mark.parametrize("tolerance", [0.0, 0.01])
def test_passes_keypoints_within_tolerance(limits, tolerance) -> None:
    kp = drinking_like_keypoints()
    planner = CasadiMinJerkPlanner(tolerance=tolerance)
    result = planner.plan(kp, limits, rng=np.random.default_rng(0))
    assert result.ok, result.message
    err = keypoint_errors(result.trajectory, kp).max()
    assert err <= planner.keypoint_tolerance + 1e-9, err
    if tolerance:
        assert err == pytest.approx(tolerance, abs=1e-8), "the tolerance should be used"


def test_off_grid_keypoint_times_are_met(limits) -> None:
    """Keypoint times between samples (dt = 0.013 s): the constraint holds at the exact time."""
    kp = Keypoints(np.array([0.0, 0.503, 1.2, 2.0071]),
                   np.stack([Q0, Q0 + DISPLACEMENT, Q0, Q0 + DISPLACEMENT / 2]))  # fmt: skip
    planner = CasadiMinJerkPlanner(dt=0.013, tolerance=0.0)
    result = planner.plan(kp, limits, rng=np.random.default_rng(0))
    assert result.ok, result.message
    assert keypoint_errors(result.trajectory, kp).max() <= planner.keypoint_tolerance


def test_lower_jerk_cost_than_interpolating_planners(limits) -> None:
    """Against planners with the same boundary conditions (eq. 14); the clamped cubic spline
    has non-zero end accelerations, so it is outside the problem (docs/planners.md)."""
    kp = drinking_like_keypoints()
    best = optimal_jerk_cost(kp, limits, tolerance=0.0)
    for planner in (QuinticPlanner(), RestToRestQuinticPlanner()):
        traj = planner.plan(kp, limits, rng=np.random.default_rng(0)).trajectory
        cost = jerk_cost(traj).sum()
        assert cost > best, f"{planner.name}: {cost} <= optimum {best}"
    assert optimal_jerk_cost(kp, limits, tolerance=0.01) < best, "a tolerance must lower it"


def test_free_end_acceleration_is_below_the_clamped_spline(limits) -> None:
    """Without eq. (14)'s zero end acceleration the clamped cubic Q_ref is a feasible point, so
    the optimum must not exceed its jerk cost; with it the optimum is higher."""
    kp = drinking_like_keypoints()
    spline = SplinePlanner().plan(kp, limits, rng=np.random.default_rng(0)).trajectory
    free = solve_min_jerk(kp, limits, tolerance=0.0, rest_acceleration=False)
    rest = solve_min_jerk(kp, limits, tolerance=0.0)
    assert np.abs(free.a[[0, -1]]).max() > 1.0, "the free ends should use their acceleration"
    measured = jerk_cost(Trajectory(DT, free.q)).sum()
    assert measured <= jerk_cost(spline).sum(), "the metrics' jerk cost, as the benchmark compares"
    assert free.jerk_integral < rest.jerk_integral
    assert optimal_jerk_cost(kp, limits, tolerance=0.0, rest_acceleration=False) == measured


def test_optimal_jerk_cost_is_the_metric_of_the_plan(limits) -> None:
    kp = drinking_like_keypoints()
    result = CasadiMinJerkPlanner().plan(kp, limits, rng=np.random.default_rng(0))
    assert_allclose(optimal_jerk_cost(kp, limits), jerk_cost(result.trajectory).sum(),
                    rtol=1e-12, err_msg="optimum vs metrics.jerk_cost")  # fmt: skip


@pytest.mark.parametrize("qp_solver", [s for s in QP_SOLVERS if s != "ipopt"])
def test_qp_solvers_agree(limits, qp_solver) -> None:
    kp = drinking_like_keypoints()
    ref = solve_min_jerk(kp, limits, qp_solver="ipopt")
    other = solve_min_jerk(kp, limits, qp_solver=qp_solver)
    assert_allclose(other.jerk_integral, ref.jerk_integral, rtol=SOLVER_AGREEMENT_RTOL,
                    err_msg=f"{qp_solver} vs ipopt")  # fmt: skip
    assert other.info["kkt_residual"] < 1e-6


def test_full_method_finds_the_same_optimum(limits) -> None:
    kp = small_keypoints()
    reduced = solve_min_jerk(kp, limits)
    full = solve_min_jerk(kp, limits, method="full")
    assert full.info["solver_status"] == "Solve_Succeeded"
    assert full.info["iterations"] > 0
    assert_allclose(full.jerk_integral, reduced.jerk_integral, rtol=FULL_METHOD_RTOL,
                    err_msg="full IPOPT vs reduced")  # fmt: skip


def test_active_velocity_limit_is_solved_in_full_and_respected(limits) -> None:
    kp = small_keypoints()
    free = solve_min_jerk(kp, limits)
    peak = np.abs(free.v).max(axis=0)
    tight = replace(limits, v_max=peak * 0.97, v_safe=np.minimum(limits.v_safe, peak * 0.97))
    result = CasadiMinJerkPlanner().plan(kp, tight, rng=np.random.default_rng(0))
    assert result.ok, result.message
    assert result.info["full_solve_joints"], "the relaxed optimum breaks the limit"
    assert not describe_limit_violations(result.trajectory, tight, ("q", "qd", "qdd", "qddd"))
    assert np.abs(result.trajectory.qd).max(axis=0) == pytest.approx(tight.v_max, rel=1e-3)
    assert result.info["jerk_integral"] > free.jerk_integral


def test_active_jerk_limit_holds_as_measured(limits) -> None:
    """The jerk limit holds for the metrics' finite-difference jerk, not only for u."""
    kp = small_keypoints()
    free = solve_min_jerk(kp, limits)
    tight = replace(limits, j_max=np.abs(free.u).max(axis=0) * 0.95)
    result = CasadiMinJerkPlanner().plan(kp, tight, rng=np.random.default_rng(0))
    assert result.ok, result.message
    assert (np.abs(result.trajectory.qddd).max(axis=0) <= tight.j_max * (1 + 1e-6)).all()


def test_unreachable_speed_is_infeasible_with_a_reason(limits) -> None:
    slow = replace(limits, v_max=limits.v_max * 0.05, v_safe=limits.v_safe * 0.05)
    result = CasadiMinJerkPlanner().plan(drinking_like_keypoints(), slow, rng=None)
    assert result.status is Status.INFEASIBLE
    assert "velocity limit" in result.message and "keypoints" in result.message


def test_solver_detected_infeasibility_is_a_status(limits) -> None:
    """Velocity alone is reachable but the jerk limit is not: unscreened, IPOPT proves it."""
    kp = small_keypoints()
    free = solve_min_jerk(kp, limits)
    tight = replace(limits, j_max=np.abs(free.u).max(axis=0) * 0.05)
    with pytest.raises(PlanFailure) as err:
        solve_min_jerk(kp, tight, screen=False)
    assert err.value.status is Status.INFEASIBLE, err.value
    assert "Infeasible_Problem_Detected" in str(err.value)
    result = CasadiMinJerkPlanner().plan(kp, tight, rng=np.random.default_rng(0))
    assert result.status is Status.INFEASIBLE, result.message
    assert result.info["feasibility"] == "bound", "screened before any solver"
    assert "jerk of at least" in result.message and "divided difference" in result.message


def test_keypoint_outside_range_of_motion_is_infeasible(limits) -> None:
    kp = drinking_like_keypoints()
    narrow = replace(limits, q_max=np.minimum(limits.q_max, kp.q.max(axis=0) - 0.1))
    result = CasadiMinJerkPlanner().plan(kp, narrow, rng=None)
    assert result.status is Status.INFEASIBLE
    assert "range of motion" in result.message


def test_tracking_weight_pulls_towards_the_reference(limits) -> None:
    kp = drinking_like_keypoints()
    ref = reference_spline(kp)
    costs, errors = [], []
    for weight in (0.0, 1e6):
        sol = solve_min_jerk(kp, limits, tracking_weight=weight)
        t = np.linspace(0.0, kp.duration, sol.q.shape[0])
        errors.append(np.sqrt(np.mean((sol.q - ref(t)) ** 2)))
        costs.append(sol.jerk_integral)
    assert errors[1] < errors[0] and costs[1] > costs[0], (errors, costs)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"tolerance": -0.1}, "tolerance"), ({"tracking_weight": np.inf}, "tracking_weight"),
     ({"method": "magic"}, "method"), ({"qp_solver": "cplex"}, "qp_solver")],
)  # fmt: skip
def test_bad_options_raise_input_error(kwargs, field) -> None:
    with pytest.raises(InputError) as err:
        CasadiMinJerkPlanner(**kwargs)
    assert err.value.field == f"casadi-minjerk.{field}"


def _enumerated_box_qp(m: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The box QP's optimum by trying every active set (each value free, at lo or at hi)."""
    import itertools

    best, best_cost = None, np.inf
    for choice in itertools.product((0, 1, 2), repeat=b.shape[0]):
        c = np.array(choice)
        x = np.where(c == 1, lo[:, 0], np.where(c == 2, hi[:, 0], 0.0))
        free = c == 0
        if free.any():
            rhs = -(b[free, 0] + m[np.ix_(free, ~free)] @ x[~free])
            x[free] = np.linalg.solve(m[np.ix_(free, free)], rhs)
        if (x < lo[:, 0] - 1e-12).any() or (x > hi[:, 0] + 1e-12).any():
            continue
        cost = 0.5 * x @ m @ x + b[:, 0] @ x
        if cost < best_cost:
            best, best_cost = x, cost
    assert best is not None
    return best[:, None]


@pytest.mark.parametrize("seed", range(12))
def test_the_active_set_iterations_reach_the_box_qps_optimum(seed: int) -> None:
    """From any start (inside, on every bound, a wrong active set a hair off the bounds) the
    iterations end at the optimum found by trying every active set, and certify it."""
    rng = np.random.default_rng(seed)
    k = 5
    a = rng.normal(size=(k, k))
    m = a @ a.T + 0.1 * np.eye(k)
    b = rng.normal(scale=3.0, size=(k, 1))
    lo, hi = -np.ones((k, 1)), np.ones((k, 1))
    want = _enumerated_box_qp(m, b, lo, hi)
    wrong = np.where(want > 0, lo + 5e-8, hi - 5e-8)  # every value just off the other bound
    for start in (np.zeros((k, 1)), lo.copy(), hi.copy(), wrong):
        got = active_set_box_qp(m, b, start, lo, hi)
        assert_allclose(got, want, atol=1e-9, err_msg=f"from {start.ravel()}")
        assert box_qp_residual(m, b, got, lo, hi) <= 1e-9


def test_an_answer_on_the_wrong_active_set_is_refined_and_certified(monkeypatch) -> None:
    """IPOPT made to answer a hair inside every upper bound (a fault injected: the polish then
    fixes every keypoint on its bound, the wrong active set). The active-set iterations refine
    it to the certified optimum, which the plan says; without them it is a solver failure."""
    from trajbench.robot import load_profile

    kp, limits = drinking_like_keypoints(), load_profile().limits
    honest = solve_min_jerk(kp, limits, tolerance=0.01, dt=DT)
    real = minjerk._box_qp

    def off_every_upper_bound(k: int, solver: str):  # type: ignore[no-untyped-def]
        solve = real(k, solver)

        class Answer:
            def __call__(self, m, b, lo, hi, q):  # type: ignore[no-untyped-def]
                solve(m, b, lo, hi, q)
                return np.asarray(hi) - 5e-8

            def stats(self):  # type: ignore[no-untyped-def]
                return solve.stats()

        return Answer()

    monkeypatch.setattr(minjerk, "_box_qp", off_every_upper_bound)
    refined = solve_min_jerk(kp, limits, tolerance=0.01, dt=DT)
    assert refined.info["active_set_refined"] is True
    assert refined.info["kkt_residual"] <= 1e-12, "refined to the optimum, not to the certificate"
    assert "active_set_refined" not in honest.info
    assert refined.jerk_integral == pytest.approx(honest.jerk_integral, rel=1e-9)
    monkeypatch.setattr(minjerk, "active_set_box_qp", lambda m, b, p, lo, hi: p)
    with pytest.raises(PlanFailure, match="KKT residual"):
        solve_min_jerk(kp, limits, tolerance=0.01, dt=DT)


def test_polish_and_residual_of_a_known_box_qp() -> None:
    """The box QP min 1/2 |p|^2 + b'p over [-1, 1]^2 with b = (-2, 0.5): p* = (1, -0.5)."""
    m = np.eye(2)
    b = np.array([[-2.0], [0.5]])
    lo, hi = -np.ones((2, 1)), np.ones((2, 1))
    rough = np.array([[1.0 - 5e-8], [-0.5 + 1e-4]])  # what an interior-point solver might stop at
    assert box_qp_residual(m, b, rough, lo, hi) > 1e-6
    exact = polish_box_qp(m, b, rough, lo, hi)
    assert_allclose(exact, [[1.0], [-0.5]], atol=1e-15, err_msg="polished optimum")
    assert box_qp_residual(m, b, exact, lo, hi) == 0.0
