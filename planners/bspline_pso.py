"""Quintic B-spline through the keypoints with PSO-optimised segment times (the paper's [11]).

The method of the paper's reference [11] (a quintic B-spline in joint space whose time intervals
a particle swarm optimises for a smooth, low-impact motion under kinematic limits), with the
total duration held at the human's.

Interpolation. For time intervals h_1..h_{K-1} (summing to the human's duration T) the keypoint
times are τ_0 = 0, τ_k = h_1 + ... + h_k, and the trajectory is the quintic interpolating spline
``scipy.interpolate.make_interp_spline(τ, Q, k=5)`` with the boundary conditions of eq. (14):
first and second derivative zero at both ends (the 2 + 2 extra conditions a quintic needs).
It passes every keypoint exactly, at τ_k.

Decision variables. x in [x_lo, x_hi]^(K-1) (``interval_bounds``, default [0.5, 2]), one weight a
segment relative to the human's interval: h_k = T x_k h_k^human / sum_m x_m h_m^human, so any x
keeps the duration T, and x = 1 is the human's timing.

Objective (minimised):  J(x) / J(1) + ρ P(x), with J the jerk integral sum_j ∫ jerk_j² dt
(exact: Gauss-Legendre with 3 nodes on every knot interval, exact for the squared quadratic
jerk), J(1) its value at the human's timing, and P the limit penalty
sum_j [max(0, max|v_j| / v_max_j - 1)² + max(0, max|a_j| / a_max_j - 1)²] + range-of-motion
overshoot (in rad, squared), evaluated from the spline's derivatives at :data:`CHECK_POINTS`
points on every knot interval; ρ = :data:`PENALTY_WEIGHT`. The planned trajectory itself is then
checked at every output sample by the base class.

Swarm. pymoo's ``PSO`` (adaptive inertia and acceleration coefficients) with
:data:`POP_SIZE` particles for :data:`N_GENERATIONS` generations; the initial swarm holds the
human's timing (x = 1) and particles drawn uniformly in the bounds. Its seed is drawn from the
``rng`` passed to ``plan``, so the same rng gives the same plan.

Keypoints. As with any retiming, the keypoints are passed at τ_k, not at the human's times;
the plan states them as ``Trajectory.keypoint_times`` (the base check and the metrics compare
there). The spline interpolates the keypoints, so the planner passes them exactly
(``EXACT_KEYPOINT_TOL``); the error at τ_k is also recorded as
``info["max_keypoint_error_at_passage"]``. A best plan that still breaks a
limit is returned and flagged by the base class (LIMIT_VIOLATION).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from pymoo.algorithms.soo.nonconvex.pso import PSO
from pymoo.core.callback import Callback
from pymoo.core.problem import Problem
from pymoo.optimize import minimize
from scipy.interpolate import BSpline

from trajbench.checks import EXACT_KEYPOINT_TOL
from trajbench.curves import rest_quintic_spline
from trajbench.errors import InputError, PlanFailure
from trajbench.planners.base import Planner, PlannerSettings, PlanOutput
from trajbench.planners.feasibility import fixed_duration_speed_reason, range_of_motion_reason
from trajbench.planners.grid import plan_sample_times
from trajbench.settings import setting
from trajbench.tasks import PROGRESS_INFO
from trajbench.types import Keypoints, Limits, Status, Trajectory

POP_SIZE = 24
"""Particles in the swarm."""

N_GENERATIONS = 60
"""Generations (swarm updates)."""

INTERVAL_BOUNDS = (0.5, 2.0)
"""Default bounds of the relative interval weights x."""

PENALTY_WEIGHT = 1e3
"""ρ: weight of the squared relative limit excess against the normalised jerk integral."""

CHECK_POINTS = 8
"""Points a knot interval (ends included) at which the swarm evaluates the limit penalty."""

_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(3)


def intervals_from_weights(x: NDArray, human: NDArray) -> NDArray:
    """Segment durations [s] h = T x h^human / sum(x h^human), shape (K - 1,).

    Args:
        x: relative weights, shape (K - 1,), > 0.
        human: the human's intervals [s], shape (K - 1,).
    """
    scaled = x * human
    return scaled * (human.sum() / scaled.sum())


def jerk_integral(spline: BSpline) -> float:
    """Σ_j ∫ jerk_j² dt [rad^2/s^5] of a quintic spline, exact (3-node Gauss-Legendre a knot
    interval)."""
    knots = np.unique(spline.t)
    half = np.diff(knots) / 2
    mid = (knots[:-1] + knots[1:]) / 2
    nodes = (mid[:, None] + half[:, None] * _GAUSS_NODES).ravel()
    jerk = spline(nodes, 3).reshape(len(mid), len(_GAUSS_NODES), -1)
    return float(np.sum(half[:, None] * _GAUSS_WEIGHTS[None, :] * np.sum(jerk**2, axis=2)))


def check_times(spline: BSpline) -> NDArray:
    """:data:`CHECK_POINTS` evenly spaced times [s] on every knot interval, ends included."""
    knots = np.unique(spline.t)
    frac = np.linspace(0.0, 1.0, CHECK_POINTS)
    return np.unique((knots[:-1, None] + np.diff(knots)[:, None] * frac).ravel())


def limit_penalty(spline: BSpline, times: NDArray, limits: Limits) -> float:
    """P: squared relative excess over the velocity and acceleration limits and squared range
    overshoot [rad²] of the spline at ``times`` [s] (0 when every limit holds)."""
    v = np.abs(spline(times, 1)).max(axis=0) / limits.v_max
    a = np.abs(spline(times, 2)).max(axis=0) / limits.a_max
    q = spline(times)
    over = np.maximum(q.max(axis=0) - limits.q_max, 0.0) + np.maximum(
        limits.q_min - q.min(axis=0), 0.0
    )
    return float(np.sum(np.maximum(v - 1, 0) ** 2 + np.maximum(a - 1, 0) ** 2 + over**2))


PSO_PROGRESS = "pso_best_cost"
"""The progress series of a run: the swarm's best objective after each iteration (generation)."""


class BestCost(Callback):
    """The swarm's best objective after each iteration (its convergence curve)."""

    def __init__(self) -> None:
        super().__init__()
        self.costs: list[float] = []

    def notify(self, algorithm: Any) -> None:
        """Record the best objective so far (pymoo calls it after every generation)."""
        self.costs.append(float(np.min(algorithm.opt.get("F"))))


class _TimingProblem(Problem):
    """pymoo problem: the interval weights x -> normalised jerk integral + ρ limit penalty."""

    def __init__(
        self, keypoints: Keypoints, limits: Limits, dt: float, bounds: tuple[float, float]
    ):
        self.keypoints = keypoints
        self.limits = limits
        self.human = np.diff(keypoints.t)
        self.reference = jerk_integral(rest_quintic_spline(keypoints.t, keypoints.q))
        super().__init__(n_var=self.human.shape[0], n_obj=1, xl=bounds[0], xu=bounds[1])

    def spline(self, x: NDArray) -> tuple[BSpline, NDArray]:
        """The spline for weights x and its keypoint times τ [s], shape (K,)."""
        tau = np.concatenate([[0.0], np.cumsum(intervals_from_weights(x, self.human))])
        tau[-1] = self.keypoints.duration  # exact end despite round-off
        return rest_quintic_spline(tau, self.keypoints.q), tau

    def terms(self, x: NDArray) -> tuple[float, float]:
        """(J(x) / J(1), P(x))."""
        spline, _ = self.spline(x)
        penalty = limit_penalty(spline, check_times(spline), self.limits)
        return jerk_integral(spline) / self.reference, penalty

    def _evaluate(self, X: NDArray, out: dict[str, Any], *args: Any, **kwargs: Any) -> None:
        values = [self.terms(x) for x in X]
        out["F"] = np.array([[j + PENALTY_WEIGHT * p] for j, p in values])


MAX_EVALUATIONS = 200_000
"""Most objective evaluations (``pop_size * n_generations``) of one plan: each evaluates a spline
and its limits, 1.5 ms measured on a drinking trial (the default 1440 take about 2 s), so the
bound keeps one plan within about 5 minutes."""


@dataclass(frozen=True)
class BSplinePSOSettings(PlannerSettings):
    """Settings of :class:`BSplinePSOPlanner`.

    Attributes:
        dt: output sample period [s].
        pop_size: particles in the swarm.
        n_generations: swarm updates.
        interval_bounds: bounds (lo, hi), 0 < lo <= 1 <= hi, of the relative interval weights.
    """

    owner: ClassVar[str] = "bspline-pso"
    pop_size: int = setting(POP_SIZE, bounds=(1, 10_000), doc="particles in the swarm")
    n_generations: int = setting(N_GENERATIONS, bounds=(1, 100_000), doc="swarm updates")
    interval_bounds: tuple[float, float] = setting(
        INTERVAL_BOUNDS, bounds=(1e-3, 1e3), doc="bounds (lo <= 1 <= hi) of the interval weights"
    )

    def check(self) -> None:
        """Lo <= 1 <= hi, and at most :data:`MAX_EVALUATIONS` evaluations."""
        lo, hi = self.interval_bounds
        if not lo <= 1 <= hi:
            bounds = list(self.interval_bounds)
            raise InputError(f"need lo <= 1 <= hi, got {bounds}",
                             field=self.where("interval_bounds"), value=bounds)  # fmt: skip
        evaluations = self.pop_size * self.n_generations
        if evaluations > MAX_EVALUATIONS:
            raise InputError(
                f"pop_size x n_generations = {evaluations} evaluations is beyond the largest "
                f"accepted, {MAX_EVALUATIONS}",
                field=self.where("n_generations"),
                value=self.n_generations,
            )


class BSplinePSOPlanner(Planner):
    """Quintic B-spline through the keypoints with PSO-optimised segment times.

    Args:
        settings: :class:`BSplinePSOSettings` (or its fields as keyword overrides).
    """

    name: ClassVar[str] = "bspline-pso"
    enforced_limits: ClassVar[tuple[str, ...]] = ("q", "qd", "qdd")
    keeps_duration: ClassVar[bool] = True
    deterministic: ClassVar[bool] = False  # the swarm's seed comes from rng
    min_keypoints: ClassVar[int] = 3  # at least two intervals to share the time between
    Settings: ClassVar[type[PlannerSettings]] = BSplinePSOSettings

    def __init__(self, settings: PlannerSettings | None = None, /, **overrides: Any) -> None:
        super().__init__(settings, **overrides)
        s = self.settings
        assert isinstance(s, BSplinePSOSettings)
        self.pop_size = s.pop_size
        self.n_generations = s.n_generations
        self.interval_bounds = s.interval_bounds

    @property
    def keypoint_tolerance(self) -> float:
        """Exact (:data:`~trajbench.planners.base.EXACT_KEYPOINT_TOL`), at the optimised times."""
        return EXACT_KEYPOINT_TOL

    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        reason = range_of_motion_reason(keypoints.q, limits) or fixed_duration_speed_reason(
            keypoints.q, keypoints.duration, limits
        )
        if reason:
            raise PlanFailure(Status.INFEASIBLE, reason, {"pso": "not started"})
        seed = int(rng.integers(2**31 - 1))
        problem = _TimingProblem(keypoints, limits, self.dt, self.interval_bounds)
        lo, hi = self.interval_bounds
        start = np.random.default_rng(seed).uniform(lo, hi, (self.pop_size, problem.n_var))
        start[0] = 1.0  # the human's timing
        algorithm = PSO(pop_size=self.pop_size, sampling=start)
        best = BestCost()
        result = minimize(problem, algorithm, ("n_gen", self.n_generations), seed=seed,
                          verbose=False, callback=best)  # fmt: skip
        if result.X is None:
            raise PlanFailure(Status.SOLVER_FAILED, "PSO returned no solution", {"seed": seed})
        x = np.asarray(result.X, dtype=float).ravel()
        spline, tau = problem.spline(x)
        jerk_ratio, penalty = problem.terms(x)
        times = plan_sample_times(keypoints.duration, self.dt)
        q = spline(times)
        scale = (len(times) - 1) * self.dt / keypoints.duration
        traj = Trajectory(self.dt, q, keypoint_times=tau * scale)
        passage = np.abs(traj.at(tau * scale) - keypoints.q).max()
        info = {"pso_seed": seed, "generations": self.n_generations,
                "evaluations": int(result.algorithm.evaluator.n_eval),
                "objective": float(np.asarray(result.F).ravel()[0]),
                "jerk_ratio_to_human_timing": jerk_ratio, "limit_penalty": penalty,
                "keypoint_times": tau.tolist(), "interval_weights": x.tolist(),
                "max_keypoint_error_at_passage": float(passage),
                PROGRESS_INFO: [(PSO_PROGRESS, seed, "iteration", list(best.costs))]}  # fmt: skip
        return PlanOutput(traj, info)
