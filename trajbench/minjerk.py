"""The minimum-jerk problem through the keypoints, its feasibility screen and its solvers.

The certified jerk optimum of ``casadi-minjerk`` (:mod:`trajbench.planners.casadi_minjerk`) and
of the jerk-cost ratios (:mod:`trajbench.optimum`), which both import it from here.

Model (per joint; the joints decouple): a triple integrator on the output grid t_n = n dt,
n = 0..N-1, with state (q, v, a) and a jerk u_n held constant on [t_n, t_{n+1}]. Its position
is exactly a C² piecewise cubic with knots at the grid times, that is a uniform cubic B-spline
q(t) = Σ_i c_i B_i(t) with N + 2 coefficients, and every such spline is a triple-integrator
trajectory: the two are the same set, so the problem is posed in the coefficients c (N + 2
variables, banded matrices) instead of states and controls (4N - 1 variables and 3(N - 1)
dynamics equations). At the knots q_n = (c_{n-1} + 4c_n + c_{n+1}) / 6,
v_n = (c_{n+1} - c_{n-1}) / (2 dt), a_n = (c_{n-1} - 2c_n + c_{n+1}) / dt², and on step n the jerk
is u_n = (-c_{n-1} + 3c_n - 3c_{n+1} + c_{n+2}) / dt³.

Cost: the jerk integral Σ_j ∫ jerk_j² dt = Σ_j Σ_n u_{n,j}² dt (exact for a piecewise-constant
jerk), plus an optional tracking term w Σ_n (q_n - q_ref,n)² dt towards the reference spline
Q_ref (``planners.spline.reference_spline``), w in 1/s⁶.

Constraints: every keypoint within ``tolerance`` δ, |q(τ_k) - Q_k| <= δ, at its time τ_k on the
output grid (``planners.grid``), δ = 0 making them equalities; eq. (14): v = a = 0 at both ends
(``rest_acceleration=False`` keeps only v = 0, the boundary of the clamped spline Q_ref);
the range of motion on q_n; |v_n| <= v_max, |a_n| <= a_max, |u_n| <= j_max; the human's duration
(the grid ends at the last keypoint).

The problem is a convex QP, so its solution is the certified optimum. Two ways to solve it
(measured timings in ``docs/planners.md``):

- ``method="reduced"`` (default). Without the limits the problem is: choose keypoint values p
  within their boxes, then the spline of least cost through p. The inner problem is an
  equality-constrained QP whose solution is linear in p, c = Z p + c0, found by one sparse KKT
  factorisation per trial (shared by the joints). What is left is a K-variable box QP per joint,
  min 1/2 p'Mp + b'p with M = Z'HZ, solved with CasADi ``Opti`` and IPOPT (``qp_solver`` picks
  CasADi's OSQP or HiGHS plugin instead). If that relaxed optimum meets every limit it is the
  optimum of the full problem (optimal for a relaxation and feasible); a joint where it does not
  is re-solved by the full method.
- ``method="full"``: the whole grid problem of each joint in ``Opti`` with IPOPT.

Feasibility is decided before the full problem is solved (``screen=True``, the default): IPOPT
needs seconds to declare an infeasible problem infeasible, and a retimed plan's passage times
(``toppra``: time-optimal under v and a alone) usually give one. Two tests, both exact for what
they claim:

- a necessary condition from the keypoints alone (:func:`divided_difference_reason`, microseconds):
  for a trajectory whose (r-1)-th derivative is absolutely continuous, the divided difference of
  order r over nodes z_0..z_r is an average of its r-th derivative,
  f[z_0..z_r] = (1/r!) ∫ M(t) f^(r)(t) dt with M >= 0, ∫ M = 1 (Hermite-Genocchi; the grid
  spline is C² with a bounded piecewise-constant jerk, so r = 1, 2, 3 hold). Hence
  |f[z_0..z_r]| <= cap_r / r! for the caps v_max, a_max, j_max; the end conditions enter as
  repeated nodes (f'(0) = 0, and f''(0) = 0 with eq. 14's rest acceleration), and a keypoint
  tolerance δ lowers the least possible |f[..]| by δ Σ|w| (w the weights of the values);
- when the reduced optimum breaks a limit: the full problem's constraints alone, as a linear
  program (HiGHS, through ``scipy.optimize.linprog``, tens of milliseconds); an infeasible one is
  reported INFEASIBLE without calling IPOPT.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
import scipy.optimize as spo
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from trajbench.curves import jerk_cost, reference_spline
from trajbench.derivatives import finite_differences
from trajbench.errors import InputError, PlanFailure
from trajbench.planners.base import DEFAULT_DT
from trajbench.planners.feasibility import fixed_timing_speed_reason, range_of_motion_reason
from trajbench.planners.grid import keypoint_grid_times, plan_sample_times, sample_count
from trajbench.types import (
    JOINT_NAMES,
    N_JOINTS,
    Keypoints,
    Limits,
    Status,
    Trajectory,
)

DEFAULT_TOLERANCE = 0.01
"""Default keypoint tolerance δ [rad]."""

METHODS = ("reduced", "full")
QP_SOLVERS = ("ipopt", "osqp", "highs")

CERTIFY_RTOL = 1e-9
"""Relative slack within which the relaxed (limit-free) optimum must meet every limit to be
accepted as the optimum of the limited problem."""

BOX_QP_KKT_TOL = 1e-6
"""Largest accepted projected-gradient residual of the keypoint box QP, relative to the size of
its gradient terms (the optimality certificate checked whatever the solver said)."""

ACTIVE_SET_TOL = 1e-12
"""A bound is kept in :func:`active_set_box_qp` while its multiplier, relative to the gradient
terms as in :func:`box_qp_residual`, is above minus this."""

BOUND_ATOL = 1e-9
"""A keypoint value within this distance [rad] of its box edge counts as on it."""

ACTIVE_ATOL = 1e-7
"""When polishing the solver's answer, a keypoint value within this distance [rad] of its box
edge is fixed on it (an interior-point solver stops slightly inside the box)."""

IPOPT_WALL_TIME_S = 60.0
"""Wall-time budget of one IPOPT solve [s] (a trial's whole problem solves in well under 1 s; a
degenerate one, e.g. a keypoint at nearly every sample, may not converge at all)."""

IPOPT_OPTIONS: dict[str, Any] = {
    "print_level": 0,
    "sb": "yes",
    "max_iter": 1000,
    "tol": 1e-10,
    "constr_viol_tol": 1e-9,
    "max_wall_time": IPOPT_WALL_TIME_S,
}
"""IPOPT options (silent)."""

IPOPT_TIMEOUT = ("Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded")
"""IPOPT return statuses of a solve stopped by its time budget."""

CONIC_OPTIONS: dict[str, dict[str, Any]] = {
    "osqp": {
        "osqp": {
            "verbose": False,
            "eps_abs": 1e-10,
            "eps_rel": 1e-10,
            "polish": True,
            "max_iter": 100000,
        }
    },
    "highs": {"highs": {"output_flag": False}},
}
"""Options of the CasADi QP plugins for the keypoint box QP (tight: boxes must hold to 1e-6)."""

LP_TIME_LIMIT_S = 10.0
"""Wall-time budget [s] of the feasibility LP of one joint (HiGHS decides a trial's in about
10 ms; past the budget the answer is "undecided" and the full problem is solved as before)."""

SCREEN_RTOL = 1e-6
"""Relative slack of the divided-difference bounds: the screen declares a problem infeasible
only beyond it, so that round-off never refuses a feasible one (a plan that uses its limit)."""

DERIVATIVE_NAMES = {1: ("velocity", "rad/s"), 2: ("acceleration", "rad/s^2"),
                    3: ("jerk", "rad/s^3")}  # fmt: skip
"""Name and unit of the derivative that a divided difference of order r bounds."""

IPOPT_OK = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
IPOPT_INFEASIBLE = ("Infeasible_Problem_Detected",)

# Uniform cubic B-spline: value, first and second derivative at a knot from (c_{n-1}, c_n,
# c_{n+1}) (times 1, dt, dt^2), and the jerk on a step from (c_{n-1} .. c_{n+2}) (times dt^3).
_KNOT_STENCILS = {
    "q": np.array([1.0, 4.0, 1.0]) / 6.0,
    "v": np.array([-0.5, 0.0, 0.5]),
    "a": np.array([1.0, -2.0, 1.0]),
}
_JERK_STENCIL = np.array([-1.0, 3.0, -3.0, 1.0])


def _banded(rows: int, cols: int, stencil: NDArray, scale: float) -> sp.csr_matrix:
    """Matrix whose row r applies ``stencil`` to columns r..r+len(stencil)-1, times ``scale``."""
    offsets = np.arange(stencil.shape[0])
    data = np.repeat(stencil[None, :] * scale, rows, axis=0)
    return sp.csr_matrix(
        (data.ravel(), (np.repeat(np.arange(rows), stencil.shape[0]),
                        (np.arange(rows)[:, None] + offsets).ravel())),
        shape=(rows, cols),
    )  # fmt: skip


def knot_operator(n: int, dt: float, kind: str) -> sp.csr_matrix:
    """Map from the N + 2 coefficients to the N knot values of ``kind`` in "q", "v", "a", "u".

    Returns:
        Sparse matrix (N, N + 2), or (N - 1, N + 2) for the jerk ``"u"`` [rad/s^3] per step.
    """
    if kind == "u":
        return _banded(n - 1, n + 2, _JERK_STENCIL, dt**-3)
    return _banded(n, n + 2, _KNOT_STENCILS[kind], dt ** -{"q": 0, "v": 1, "a": 2}[kind])


def value_operator(n: int, dt: float, times: NDArray) -> sp.csr_matrix:
    """Map from the coefficients to q at arbitrary ``times`` [s] in [0, (N-1) dt], (len, N + 2)."""
    step = np.clip(np.floor(times / dt).astype(int), 0, n - 2)
    x = times / dt - step
    basis = (
        np.stack(
            [(1 - x) ** 3, 3 * x**3 - 6 * x**2 + 4, -3 * x**3 + 3 * x**2 + 3 * x + 1, x**3], axis=1
        )
        / 6.0
    )
    rows = np.repeat(np.arange(times.shape[0]), 4)
    cols = (step[:, None] + np.arange(4)).ravel()
    return sp.csr_matrix((basis.ravel(), (rows, cols)), shape=(times.shape[0], n + 2))


@dataclass(frozen=True)
class MinJerkSolution:
    """The optimal grid trajectory, with the triple integrator's states.

    Attributes:
        q: joint angles [rad], shape (N, 4).
        v: velocities [rad/s], shape (N, 4).
        a: accelerations [rad/s^2], shape (N, 4).
        u: jerks [rad/s^3] held on each step, shape (N - 1, 4).
        dt: sample period [s].
        jerk_integral: the exact jerk integral Σ_j ∫ jerk_j² dt [rad^2/s^5].
        info: solver details (method, solver status, iterations, ...).
    """

    q: NDArray
    v: NDArray
    a: NDArray
    u: NDArray
    dt: float
    jerk_integral: float
    info: dict[str, Any] = field(default_factory=dict)


@functools.lru_cache(maxsize=16)
def _box_qp(k: int, solver: str) -> ca.Function:
    """CasADi function (M, B, lo, hi, P0) -> P of min Σ_j 1/2 p_j'M p_j + b_j'p_j, lo <= P <= hi.

    Built once per keypoint count K and solver: P, B, lo, hi are (K, 4), M is (K, K).
    """
    opti = ca.Opti() if solver == "ipopt" else ca.Opti("conic")
    p = opti.variable(k, N_JOINTS)
    m = opti.parameter(k, k)
    b = opti.parameter(k, N_JOINTS)
    lo = opti.parameter(k, N_JOINTS)
    hi = opti.parameter(k, N_JOINTS)
    opti.minimize(ca.sum2(ca.sum1(0.5 * p * ca.mtimes(m, p) + b * p)))
    opti.subject_to(opti.bounded(lo, p, hi))
    if solver == "ipopt":
        opti.solver("ipopt", {"print_time": False}, dict(IPOPT_OPTIONS))
    else:
        opti.solver(solver, {"print_time": False, "error_on_fail": False, **CONIC_OPTIONS[solver]})
    return opti.to_function("min_jerk_box_qp", [m, b, lo, hi, p], [p])


def box_qp_residual(m: NDArray, b: NDArray, p: NDArray, lo: NDArray, hi: NDArray) -> float:
    """Relative projected-gradient residual of min 1/2 p'Mp + b'p over lo <= p <= hi (0: optimal).

    Args:
        m: Hessian, shape (K, K).
        b: linear terms, shape (K, J).
        p: candidate, shape (K, J), within the bounds.
        lo: lower bounds, shape (K, J).
        hi: upper bounds, shape (K, J).
    """
    grad = m @ p + b
    at_lo = p <= lo + BOUND_ATOL
    at_hi = p >= hi - BOUND_ATOL
    proj = np.where(at_lo & at_hi, 0.0, grad)
    proj = np.where(at_lo & ~at_hi, np.minimum(proj, 0.0), proj)
    proj = np.where(at_hi & ~at_lo, np.maximum(proj, 0.0), proj)
    return float(np.max(np.abs(proj) / _gradient_scale(m, b, p)))


def _gradient_scale(m: NDArray, b: NDArray, p: NDArray) -> NDArray:
    """|M|·|p| + |b| + 1, the size of the gradient's terms that the box QP's residual and
    multipliers are relative to, the shape of ``b``."""
    return np.abs(m) @ np.abs(p) + np.abs(b) + 1.0


def polish_box_qp(m: NDArray, b: NDArray, p: NDArray, lo: NDArray, hi: NDArray) -> NDArray:
    """The exact optimum on the active set the solver found (the free values solved exactly).

    Args:
        m: Hessian, shape (K, K).
        b: linear terms, shape (K, J).
        p: the solver's answer, shape (K, J).
        lo: lower bounds, shape (K, J).
        hi: upper bounds, shape (K, J).

    Returns:
        Shape (K, J): values within ACTIVE_ATOL of a bound set on it, the others from
        M_FF p_F = -(b_F + M_FA p_A).
    """
    out = np.empty_like(p)
    for j in range(p.shape[1]):
        x, at_lo, at_hi = _on_bounds(p[:, j], lo[:, j], hi[:, j])
        out[:, j] = _solve_free(m, b[:, j], x, ~(at_lo | at_hi))
    return out


def _on_bounds(x: NDArray, low: NDArray, high: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """One column's values with those within :data:`ACTIVE_ATOL` of a bound set on it, and
    which are at the lower and at the upper bound, shape (K,) each."""
    at_lo = x <= low + ACTIVE_ATOL
    at_hi = ~at_lo & (x >= high - ACTIVE_ATOL)
    return np.where(at_lo, low, np.where(at_hi, high, x)), at_lo, at_hi


def _solve_free(m: NDArray, b: NDArray, x: NDArray, free: NDArray) -> NDArray:
    """``x`` (one column, (K,)) with its ``free`` values the exact minimiser given the others:
    M_FF x_F = -(b_F + M_FA x_A), least squares where M_FF is singular."""
    out = x.copy()
    if free.any():
        rhs = -(b[free] + m[np.ix_(free, ~free)] @ x[~free])
        out[free] = np.linalg.lstsq(m[np.ix_(free, free)], rhs, rcond=None)[0]
    return out


def active_set_box_qp(
    m: NDArray, b: NDArray, p: NDArray, lo: NDArray, hi: NDArray, max_iter: int = 200
) -> NDArray:
    """The box QP's optimum by primal active-set iterations, started from a candidate.

    Used when the solver's answer, polished on its own active set (:func:`polish_box_qp`), is
    not certified: a value the solver left just off a bound, or one fixed on a bound whose
    multiplier has the wrong sign. Each iteration solves the free values exactly on the current
    active set. It then steps towards that point as far as the box allows, fixing the value
    that meets a bound. Once the step is whole, it frees the bound whose multiplier is the most
    negative, beyond :data:`ACTIVE_SET_TOL` relative to the gradient terms (far below the
    certificate's tolerance: a point far from the solver's own answers that only just meets the
    certificate can cost measurably more than the optimum). Per column (joint), as in
    :func:`box_qp_residual`.

    Args:
        m: Hessian, shape (K, K), positive semidefinite (a singular free block is solved in
            the least-squares sense, as in :func:`polish_box_qp`).
        b: linear terms, shape (K, J).
        p: the starting candidate, shape (K, J).
        lo: lower bounds, shape (K, J).
        hi: upper bounds, shape (K, J).
        max_iter: iterations per column at most.

    Returns:
        Shape (K, J), within the bounds.
    """
    out = np.empty_like(p)
    for j in range(p.shape[1]):
        low, high = lo[:, j], hi[:, j]
        x, at_lo, at_hi = _on_bounds(p[:, j], low, high)
        for _ in range(max_iter):
            free = ~(at_lo | at_hi)
            target = _solve_free(m, b[:, j], x, free)
            step = target - x
            with np.errstate(divide="ignore", invalid="ignore"):
                room = np.where(step < 0, (low - x) / step, np.where(step > 0, (high - x) / step,
                                                                      np.inf))  # fmt: skip
            room = np.where(free, room, np.inf)
            blocking = int(np.argmin(room))
            if room[blocking] < 1.0:  # a free value meets its bound first: fix it there
                x = np.clip(x + room[blocking] * step, low, high)
                at_lo[blocking] = step[blocking] < 0
                at_hi[blocking] = step[blocking] > 0
                x[blocking] = low[blocking] if at_lo[blocking] else high[blocking]
                continue
            x = target
            grad = m @ x + b[:, j]
            signed = np.where(at_lo, grad, np.where(at_hi, -grad, np.inf))
            multiplier = signed / _gradient_scale(m, b[:, j], x)
            worst = int(np.argmin(multiplier))
            if multiplier[worst] >= -ACTIVE_SET_TOL:
                break
            at_lo[worst] = at_hi[worst] = False  # the wrong-signed bound is let go
        out[:, j] = np.clip(x, low, high)
    return out


def _dm(matrix: sp.spmatrix) -> ca.DM:
    """A CasADi sparse matrix (CasADi needs compressed columns with sorted row indices)."""
    csc = sp.csc_matrix(matrix)
    csc.sort_indices()
    return ca.DM(csc)


def _solver_status(stats: dict[str, Any]) -> str:
    return str(stats.get("return_status", "unknown"))


def _failure(stats: dict[str, Any], what: str, info: dict[str, Any]) -> PlanFailure:
    status = _solver_status(stats)
    kind = Status.INFEASIBLE if status in IPOPT_INFEASIBLE else Status.SOLVER_FAILED
    kind = Status.TIMEOUT if status in IPOPT_TIMEOUT else kind
    return PlanFailure(
        kind, f"{what}: solver returned {status!r}", {**info, "solver_status": status}
    )


class _GridProblem:
    """The grid problem of one trial in B-spline coefficients (scaled by dt^5: H = 2 D'D)."""

    def __init__(
        self, keypoints: Keypoints, dt: float, tracking_weight: float, rest_acceleration: bool
    ) -> None:
        self.dt = dt
        self.n = n = sample_count(keypoints.duration, dt)
        self.k = keypoints.count
        self.tracking_weight = tracking_weight
        self.ops = {kind: knot_operator(n, dt, kind) for kind in ("q", "v", "a", "u")}
        self.tau = keypoint_grid_times(keypoints.t, keypoints.duration, dt)
        self.kp_rows = value_operator(n, dt, self.tau)
        v, a = self.ops["v"] * dt, self.ops["a"] * dt**2
        self.rest_acceleration = rest_acceleration
        rest = [v[0], a[0], v[n - 1], a[n - 1]] if rest_acceleration else [v[0], v[n - 1]]
        self.rest_rows = sp.vstack(rest).tocsr()  # eq. (14)
        jerk = self.ops["u"] * dt**3  # integer stencil: u dt^3
        self.cost_scale = dt**-5  # true cost = scaled cost / dt^5
        h = 2.0 * (jerk.T @ jerk)
        self.g = np.zeros((n + 2, N_JOINTS))
        self.q_ref = np.zeros((n, N_JOINTS))
        if tracking_weight > 0:
            w = 2.0 * tracking_weight * dt * dt**5
            h = h + w * (self.ops["q"].T @ self.ops["q"])
            self.q_ref = reference_spline(keypoints)(plan_sample_times(keypoints.duration, dt))
            self.g = -w * (self.ops["q"].T @ self.q_ref)
        self.h = sp.csc_matrix(h)

    def reduce(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """The map c = Z p + C (least-cost spline through keypoint values p), the QP's M and B.

        Returns:
            Z (N + 2, K), C (N + 2, 4), M (K, K) and B (K, 4), M and B in true cost units.
        """
        eq = sp.vstack([self.rest_rows, self.kp_rows])
        size, m = self.n + 2, eq.shape[0]
        kkt = sp.bmat([[self.h, eq.T], [eq, None]], format="csc")
        rhs = np.zeros((size + m, self.k + N_JOINTS))
        rhs[size + self.rest_rows.shape[0] + np.arange(self.k), np.arange(self.k)] = 1.0
        rhs[:size, self.k :] = -self.g
        sol = spla.splu(kkt).solve(rhs)[:size]
        z_basis, z_offset = sol[:, : self.k], sol[:, self.k :]
        hz = self.h @ z_basis
        m_red = (z_basis.T @ hz) * self.cost_scale
        b_red = (hz.T @ z_offset + z_basis.T @ self.g) * self.cost_scale
        return z_basis, z_offset, m_red, b_red

    def limit_rows(self, limits: Limits, j: int) -> tuple[sp.csr_matrix, NDArray, NDArray]:
        """Stacked rows (q, v, a at the knots; u on the steps) with joint j's bounds."""
        bounds = {"q": (limits.q_min[j], limits.q_max[j]),
                  "v": (-limits.v_max[j], limits.v_max[j]),
                  "a": (-limits.a_max[j], limits.a_max[j]),
                  "u": (-limits.j_max[j], limits.j_max[j])}  # fmt: skip
        lo = np.concatenate([np.full(self.ops[k].shape[0], bounds[k][0]) for k in bounds])
        hi = np.concatenate([np.full(self.ops[k].shape[0], bounds[k][1]) for k in bounds])
        return sp.vstack([self.ops[k] for k in bounds]).tocsr(), lo, hi

    def violates_limits(self, c: NDArray, limits: Limits, j: int) -> bool:
        """True when joint j's spline breaks a limit (beyond CERTIFY_RTOL): in its own states or
        in the derivatives of its samples as the metrics measure them (``finite_differences``)."""
        rows, lo, hi = self.limit_rows(limits, j)
        values = rows @ c
        slack = CERTIFY_RTOL * np.maximum(np.abs(lo), np.abs(hi))
        if ((values < lo - slack) | (values > hi + slack)).any():
            return True
        fd = finite_differences((self.ops["q"] @ c)[:, None], self.dt)
        return any(
            np.abs(d).max() > lim[j] * (1 + CERTIFY_RTOL)
            for d, lim in ((fd.qd, limits.v_max), (fd.qdd, limits.a_max), (fd.qddd, limits.j_max))
        )


@dataclass(frozen=True)
class _Layout:
    """Blocks of the state-space decision vector z = [q (N), v (N), a (N), u (N-1)]."""

    n: int

    @property
    def size(self) -> int:
        return 4 * self.n - 1

    def block(self, name: str) -> slice:
        start = "qvau".index(name) * self.n
        return slice(start, start + (self.n - 1 if name == "u" else self.n))


class _StateSpaceProblem:
    """One joint's whole grid problem as the triple integrator itself (states and jerks).

    Better conditioned for an interior-point solver than the B-spline coefficients, whose cost
    depends only on their tiny third differences.
    """

    def __init__(self, grid: _GridProblem, tau: NDArray) -> None:
        self.grid = grid
        self.layout = lay = _Layout(grid.n)
        dt, n, steps = grid.dt, grid.n, np.arange(grid.n - 1)
        qs, vs, as_, us = (lay.block(b).start for b in "qvau")
        rows: list[NDArray] = []
        cols: list[NDArray] = []
        vals: list[NDArray] = []

        def put(r: NDArray, c: NDArray, value: float | NDArray) -> None:
            rows.append(r)
            cols.append(c)
            vals.append(np.broadcast_to(value, r.shape).astype(float))

        row = 0
        for target, terms in (
            (qs, ((qs, 1.0), (vs, dt), (as_, dt**2 / 2), (us, dt**3 / 6))),
            (vs, ((vs, 1.0), (as_, dt), (us, dt**2 / 2))),
            (as_, ((as_, 1.0), (us, dt))),
        ):  # exact discretisation: x_{n+1} = A x_n + B u_n
            r = row + steps
            put(r, target + steps + 1, 1.0)
            for start, coef in terms:
                put(r, start + steps, -coef)
            row += n - 1
        rest = (vs, as_, vs + n - 1, as_ + n - 1) if grid.rest_acceleration else (vs, vs + n - 1)
        for col in rest:  # eq. (14): rest at both ends
            put(np.array([row]), np.array([col]), 1.0)
            row += 1
        self.n_fixed = row
        step = np.clip(np.floor(tau / dt).astype(int), 0, n - 2)
        sigma = tau - step * dt  # q(τ) inside a step: the exact cubic of state and jerk
        r = row + np.arange(tau.shape[0])
        for start, coef in ((qs, 1.0), (vs, sigma), (as_, sigma**2 / 2), (us, sigma**3 / 6)):
            put(r, start + step, coef)
        row += tau.shape[0]
        self.a = sp.csc_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(row, lay.size),
        )
        self.h = np.zeros(lay.size)
        self.h[lay.block("u")] = 2.0 * dt
        tracking = grid.tracking_weight
        self.h[lay.block("q")] = 2.0 * tracking * dt
        self.g = np.zeros((lay.size, N_JOINTS))
        if tracking > 0:
            self.g[lay.block("q")] = -2.0 * tracking * dt * grid.q_ref

    def states(self, coef: NDArray) -> NDArray:
        """The state vector z of the spline with coefficients ``coef`` (N + 2,), shape (4N - 1,)."""
        return np.concatenate([self.grid.ops[kind] @ coef for kind in "qvau"])

    def measured_limit_rows(self, limits: Limits, j: int) -> tuple[sp.csr_matrix, NDArray, NDArray]:
        """Velocity, acceleration and jerk of the samples as the metrics measure them.

        The operators are :func:`trajbench.types.finite_differences` applied to the identity,
        so they are the project's derivative rule by construction.
        """
        n, size = self.grid.n, self.layout.size
        fd = finite_differences(np.eye(n), self.grid.dt)
        ops = (fd.qd, fd.qdd, fd.qddd)  # the jerk operator has N - 1 rows (one an interval)
        measured = np.vstack(ops)
        rows = sp.hstack(
            [sp.csr_matrix(measured), sp.csr_matrix((measured.shape[0], size - n))]
        ).tocsr()
        caps = (limits.v_max, limits.a_max, limits.j_max)
        bound = np.concatenate(
            [np.full(op.shape[0], cap[j]) for op, cap in zip(ops, caps, strict=True)]
        )
        return rows, -bound, bound

    def variable_bounds(self, limits: Limits, j: int) -> tuple[NDArray, NDArray]:
        """Joint j's bounds on z: the range of motion on q, ±v_max, ±a_max, ±j_max, (4N - 1,)."""
        lay = self.layout
        z_lo, z_hi = np.empty(lay.size), np.empty(lay.size)
        for kind, bound in (("q", None), ("v", limits.v_max), ("a", limits.a_max),
                            ("u", limits.j_max)):  # fmt: skip
            block = lay.block(kind)
            z_lo[block] = limits.q_min[j] if bound is None else -bound[j]
            z_hi[block] = limits.q_max[j] if bound is None else bound[j]
        return z_lo, z_hi

    def feasible(self, j: int, lo: NDArray, hi: NDArray, limits: Limits) -> bool | None:
        """Whether joint j's full problem has any feasible point: its constraints as an LP.

        Args:
            j: the joint.
            lo: lower keypoint bounds [rad], shape (K,).
            hi: upper keypoint bounds [rad], shape (K,).
            limits: the joint limits.

        Returns:
            False when HiGHS proves the constraints infeasible, True when it finds a feasible
            point, None when it stops without deciding (time limit, numerical trouble).
        """
        at_kp = self.a[self.n_fixed :]
        measured, m_lo, m_hi = self.measured_limit_rows(limits, j)
        rows = sp.vstack([at_kp, -at_kp, measured, -measured]).tocsr()
        b_ub = np.concatenate([hi, -lo, m_hi, -m_lo])
        z_lo, z_hi = self.variable_bounds(limits, j)
        res = spo.linprog(
            np.zeros(self.layout.size), A_ub=rows, b_ub=b_ub, A_eq=self.a[: self.n_fixed],
            b_eq=np.zeros(self.n_fixed), bounds=np.stack([z_lo, z_hi], axis=1),
            method="highs", options={"time_limit": LP_TIME_LIMIT_S, "presolve": True},
        )  # fmt: skip
        return {0: True, 2: False}.get(int(res.status))

    def solve(
        self, j: int, lo: NDArray, hi: NDArray, limits: Limits, z0: NDArray
    ) -> tuple[NDArray, dict[str, Any]]:
        """Solve joint j with Opti + IPOPT, warm-started at ``z0``; returns q, v, a, u stacked."""
        lay = self.layout
        opti = ca.Opti()
        z = opti.variable(lay.size)
        opti.subject_to(ca.mtimes(_dm(self.a[: self.n_fixed]), z) == 0)
        at_kp = ca.mtimes(_dm(self.a[self.n_fixed :]), z)
        if np.array_equal(lo, hi):
            opti.subject_to(at_kp == lo)
        else:
            opti.subject_to(opti.bounded(lo, at_kp, hi))
        z_lo, z_hi = self.variable_bounds(limits, j)
        opti.subject_to(opti.bounded(z_lo, z, z_hi))
        measured, m_lo, m_hi = self.measured_limit_rows(limits, j)
        opti.subject_to(opti.bounded(m_lo, ca.mtimes(_dm(measured), z), m_hi))
        opti.minimize(0.5 * ca.dot(ca.DM(self.h) * z, z) + ca.dot(ca.DM(self.g[:, j]), z))
        opti.set_initial(z, z0)
        opti.solver("ipopt", {"print_time": False}, dict(IPOPT_OPTIONS))
        try:
            sol = opti.solve()
        except RuntimeError:
            raise _failure(dict(opti.stats()), f"{JOINT_NAMES[j]}: full problem", {}) from None
        return np.asarray(sol.value(z), dtype=float).ravel(), dict(sol.stats())


def _position_at(states: dict[str, NDArray], times: NDArray, dt: float) -> NDArray:
    """q(t) [rad] at ``times`` [s] from the grid states (the exact cubic inside a step), (M, 4)."""
    step = np.clip(np.floor(times / dt).astype(int), 0, states["u"].shape[0] - 1)
    sigma = (times - step * dt)[:, None]
    return (
        states["q"][step]
        + states["v"][step] * sigma
        + states["a"][step] * sigma**2 / 2
        + states["u"][step] * sigma**3 / 6
    )


def overconstrained_reason(n_keypoints: int, n_samples: int, rest_acceleration: bool) -> str:
    """Why a grid problem has more equality conditions than freedom, or "" when it has not.

    The plan is a cubic spline on the N-sample grid (N + 2 coefficients a joint); it must pass
    K keypoint values and meet eq. (14)'s end conditions (zero velocity, and with
    ``rest_acceleration`` zero acceleration, at both ends). With K + ends > N + 2 no plan
    exists in general, and a solver given the problem would search for minutes.

    Args:
        n_keypoints: K.
        n_samples: N.
        rest_acceleration: whether the end accelerations are fixed too.
    """
    ends = 4 if rest_acceleration else 2
    if n_keypoints + ends <= n_samples + 2:
        return ""
    return (
        f"overconstrained: {n_keypoints} keypoints and {ends} end conditions (eq. 14) on a grid "
        f"of {n_samples} samples, whose spline has {n_samples + 2} coefficients a joint; use at "
        f"most {n_samples + 2 - ends} keypoints (--keypoints) or a finer grid (--dt)"
    )


@dataclass(frozen=True)
class DividedDifferences:
    """Divided differences of one order r over consecutive nodes, as weights of the values.

    Attributes:
        weights: shape (M, r + 1), row i's weights of the keypoint values ``columns[i]``
            (a keypoint repeated as an end node has its weights summed onto one column).
        columns: keypoint indices, shape (M, r + 1), non-decreasing along a row.
    """

    weights: NDArray
    columns: NDArray

    def __call__(self, q: NDArray) -> NDArray:
        """f[z_i .. z_{i+r}] of the keypoint values q (K, J), shape (M, J)."""
        return np.einsum("ms,msj->mj", self.weights, q[self.columns])

    def abs_sum(self) -> NDArray:
        """Σ|w| of each row, shape (M,): how far a tolerance δ per value can move it, over δ."""
        return np.abs(self.weights).sum(axis=1)


def divided_differences(tau: NDArray, end_multiplicity: int) -> dict[int, DividedDifferences]:
    """The divided differences of order 1..3 over consecutive nodes, as weights of the values.

    The nodes are the keypoint times with each end repeated ``end_multiplicity`` times (the end
    conditions: f' = 0 there, and f'' = 0 too with multiplicity 3). A repeated node's divided
    difference of order r < multiplicity is f^(r)(end) / r! = 0, so every divided difference is a
    linear form in the keypoint values alone.

    Args:
        tau: keypoint times [s], shape (K,), increasing.
        end_multiplicity: 1 (no end condition), 2 (rest velocity) or 3 (rest velocity and
            acceleration).

    Returns:
        Order r -> the K + 2 (m - 1) - r divided differences of that order.
    """
    k = tau.shape[0]
    idx = np.sort(np.concatenate([np.arange(k), np.repeat([0, k - 1], end_multiplicity - 1)]))
    z = tau[idx]  # the nodes; idx: the keypoint of each
    band = np.ones((idx.shape[0], 1))  # band[i, s]: weight of node i + s in f[z_i .. z_{i+r}]
    out: dict[int, DividedDifferences] = {}
    for r in range(1, 4):
        rows = idx.shape[0] - r
        if rows <= 0:
            break
        span = z[r:] - z[:-r]
        nxt = np.zeros((rows, r + 1))
        nxt[:, 1:] += band[1 : rows + 1]
        nxt[:, :-1] -= band[:rows]
        confluent = span == 0.0  # only repeated ends: the derivative there is 0
        band = np.where(confluent[:, None], 0.0, nxt / np.where(confluent, 1.0, span)[:, None])
        cols = idx[np.arange(rows)[:, None] + np.arange(r + 1)]
        merged = band.copy()
        for s in range(r, 0, -1):  # a repeated keypoint's weights onto its first column
            same = cols[:, s] == cols[:, s - 1]
            merged[same, s - 1] += merged[same, s]
            merged[same, s] = 0.0
        out[r] = DividedDifferences(merged, cols)
    return out


def divided_difference_reason(
    tau: NDArray, q: NDArray, limits: Limits, tolerance: float, rest_acceleration: bool
) -> str | None:
    """Why no trajectory through the keypoints at these times meets the limits, or None.

    A necessary condition (see the module docstring): for every r = 1, 2, 3 and window of r + 1
    consecutive nodes, r! (|f[z_i .. z_{i+r}]| - δ Σ|w|) <= cap_r (v_max, a_max, j_max), with
    the ends at rest (velocity, and acceleration with ``rest_acceleration``). Passing it does
    not prove that a plan exists.

    Args:
        tau: keypoint times [s] on the plan's grid, shape (K,).
        q: keypoint angles [rad], shape (K, 4).
        limits: the joint limits.
        tolerance: keypoint tolerance δ [rad], >= 0.
        rest_acceleration: eq. (14)'s zero end accelerations.
    """
    weights = divided_differences(tau, 3 if rest_acceleration else 2)
    worst: tuple[float, int, int, int, float] | None = None  # (ratio, r, row, joint, need)
    for r, w in weights.items():
        caps = (limits.v_max, limits.a_max, limits.j_max)[r - 1]
        slack = tolerance * w.abs_sum()
        need = math.factorial(r) * np.maximum(np.abs(w(q)) - slack[:, None], 0.0)
        ratio = need / caps
        row, col = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        if ratio[row, col] > 1.0 + SCREEN_RTOL and (worst is None or ratio[row, col] > worst[0]):
            worst = (float(ratio[row, col]), r, int(row), int(col), float(need[row, col]))
    if worst is None:
        return None
    _, r, i, j, need = worst
    cols = weights[r].columns[i]
    first, last = int(cols.min()), int(cols.max())
    what, unit = DERIVATIVE_NAMES[r]
    cap = (limits.v_max, limits.a_max, limits.j_max)[r - 1][j]
    ends = " with the ends at rest" if first == 0 or last == tau.shape[0] - 1 else ""
    return (
        f"{JOINT_NAMES[j]}: keypoints {first}..{last} at {tau[first]:.3f}..{tau[last]:.3f} s"
        f"{ends} need a {what} of at least {need:.4g} {unit} (a divided difference of order "
        f"{r}), above the limit {cap:.4g} {unit}"
    )


def solve_min_jerk(
    keypoints: Keypoints,
    limits: Limits,
    *,
    dt: float = DEFAULT_DT,
    tolerance: float = DEFAULT_TOLERANCE,
    tracking_weight: float = 0.0,
    rest_acceleration: bool = True,
    method: str = "reduced",
    qp_solver: str = "ipopt",
    screen: bool = True,
) -> MinJerkSolution:
    """The minimum-jerk grid trajectory through the keypoints (see the module docstring).

    Args:
        keypoints: K keypoints, times [s] shape (K,), angles [rad] shape (K, 4).
        limits: the joint limits.
        dt: sample period [s].
        tolerance: keypoint tolerance δ [rad], >= 0.
        tracking_weight: weight w [1/s^6] of the tracking term towards Q_ref, >= 0.
        rest_acceleration: eq. (14)'s zero acceleration at both ends (False keeps only the zero
            end velocity, the boundary of the clamped cubic spline Q_ref).
        method: ``"reduced"`` or ``"full"``.
        qp_solver: ``"ipopt"``, ``"osqp"`` or ``"highs"``, for the reduced box QP.
        screen: decide feasibility before solving (the divided-difference bound, and the
            full problem's LP before IPOPT); False leaves it to IPOPT.

    Returns:
        The optimum.

    Raises:
        PlanFailure: INFEASIBLE when no trajectory meets the limits (a necessary condition, the
            feasibility LP or IPOPT says so; ``info["feasibility"]`` names which),
            SOLVER_FAILED when a solver stops without a certified solution.
    """
    q_kp = keypoints.q
    tau = keypoint_grid_times(keypoints.t, keypoints.duration, dt)
    reason = range_of_motion_reason(q_kp, limits, tolerance) or fixed_timing_speed_reason(
        tau, q_kp, limits, tolerance
    )
    if reason:
        raise PlanFailure(Status.INFEASIBLE, reason, {"solver_status": "not started"})
    reason = overconstrained_reason(keypoints.count, sample_count(keypoints.duration, dt),
                                    rest_acceleration)  # fmt: skip
    if reason:
        raise PlanFailure(Status.INFEASIBLE, reason, {"solver_status": "not started"})
    if screen:
        reason = divided_difference_reason(tau, q_kp, limits, tolerance, rest_acceleration)
        if reason:
            raise PlanFailure(Status.INFEASIBLE, reason,
                              {"solver_status": "not started", "feasibility": "bound"})  # fmt: skip
    problem = _GridProblem(keypoints, dt, tracking_weight, rest_acceleration)
    lo = np.maximum(q_kp - tolerance, limits.q_min)
    hi = np.minimum(q_kp + tolerance, limits.q_max)
    info: dict[str, Any] = {"method": method, "samples": problem.n}
    if method == "reduced":
        z_basis, z_offset, m_red, b_red = problem.reduce()
        if tolerance == 0.0:
            p = q_kp.copy()
            info.update(qp_solver="none (δ = 0: keypoints fixed)", solver_status="KKT solve")
            info["iterations"] = 0
        else:
            fn = _box_qp(problem.k, qp_solver)
            p = np.clip(np.asarray(fn(m_red, b_red, lo, hi, q_kp), dtype=float), lo, hi)
            stats = dict(fn.stats())
            info.update(
                qp_solver=qp_solver,
                solver_status=_solver_status(stats) if qp_solver == "ipopt" else "see kkt_residual",
                iterations=int(stats.get("iter_count", 0)),
            )
            polished = polish_box_qp(m_red, b_red, p, lo, hi)
            inside = (polished >= lo - BOUND_ATOL).all() and (polished <= hi + BOUND_ATOL).all()
            if inside and box_qp_residual(m_red, b_red, polished, lo, hi) <= box_qp_residual(
                m_red, b_red, p, lo, hi
            ):
                p = np.clip(polished, lo, hi)
            residual = box_qp_residual(m_red, b_red, p, lo, hi)
            if residual > BOX_QP_KKT_TOL:  # not certified: the active set itself is wrong
                refined = active_set_box_qp(m_red, b_red, p, lo, hi)
                refined_residual = box_qp_residual(m_red, b_red, refined, lo, hi)
                if refined_residual < residual:
                    p, residual = refined, refined_residual
                    info["active_set_refined"] = True
            info["kkt_residual"] = residual
            if residual > BOX_QP_KKT_TOL or (qp_solver == "ipopt" and not stats.get("success")):
                raise _failure(stats, f"keypoint QP (KKT residual {residual:.2g})", info)
        coef = z_basis @ p + z_offset
        redo = [j for j in range(N_JOINTS) if problem.violates_limits(coef[:, j], limits, j)]
    else:
        coef = np.zeros((problem.n + 2, N_JOINTS))
        redo = list(range(N_JOINTS))
    states = {kind: problem.ops[kind] @ coef for kind in "qvau"}
    full_iterations = []
    if redo:
        full = _StateSpaceProblem(problem, problem.tau)
        lay = full.layout
        for j in redo if screen else ():
            if full.feasible(j, lo[:, j], hi[:, j], limits) is False:
                raise PlanFailure(
                    Status.INFEASIBLE,
                    f"{JOINT_NAMES[j]}: no trajectory through the keypoints at these times meets "
                    "the limits (the full problem's constraints are infeasible: HiGHS)",
                    {**info, "solver_status": "not started", "feasibility": "lp"},
                )
        for j in redo:
            z, stats = full.solve(j, lo[:, j], hi[:, j], limits, full.states(coef[:, j]))
            for kind in "qvau":
                states[kind][:, j] = z[lay.block(kind)]
            full_iterations.append(int(stats.get("iter_count", 0)))
            info["full_solver_status"] = _solver_status(stats)
    info["full_solve_joints"] = [JOINT_NAMES[j] for j in redo]
    if method == "full":
        info.update(solver_status=info["full_solver_status"], iterations=sum(full_iterations))
    elif redo:
        info["full_iterations"] = full_iterations
    jerk_integral = float((states["u"] ** 2).sum() * dt)
    info["jerk_integral"] = jerk_integral
    if tolerance > 0:
        dist = np.abs(_position_at(states, problem.tau, dt) - q_kp)
        info["active_keypoint_bounds"] = int((dist >= tolerance - BOUND_ATOL).sum())
    return MinJerkSolution(**states, dt=dt, jerk_integral=jerk_integral, info=info)


def optimal_jerk_cost(
    keypoints: Keypoints,
    limits: Limits,
    *,
    tolerance: float = DEFAULT_TOLERANCE,
    dt: float = DEFAULT_DT,
    rest_acceleration: bool = True,
    screen: bool = True,
) -> float:
    """The least jerk cost [rad^2/s^5] of a plan through the keypoints within ``tolerance``.

    The minimum-jerk optimum for these keypoints, tolerance, limits and the human's duration,
    scored as every plan is scored: ``trajbench.curves.jerk_cost`` of the sampled
    trajectory, summed over the joints. The runner divides a run's jerk cost by it
    (``jerk_cost_ratio``).

    Args:
        keypoints: K keypoints, times [s] shape (K,), angles [rad] shape (K, 4).
        limits: the joint limits.
        tolerance: keypoint tolerance δ [rad], finite and >= 0.
        dt: sample period [s].
        rest_acceleration: eq. (14)'s zero end accelerations (False: zero end velocity only, the
            optimum to compare a plan with that does not stop its acceleration, e.g. ``spline``).
        screen: decide feasibility before solving (:func:`solve_min_jerk`).

    Raises:
        InputError: for a negative or non-finite tolerance.
        PlanFailure: when the problem is infeasible or the solver fails.
    """
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise InputError(
            f"must be a finite number >= 0, got {tolerance!r}", field="tolerance", value=tolerance
        )
    solution = solve_min_jerk(keypoints, limits, dt=dt, tolerance=float(tolerance),
                              rest_acceleration=rest_acceleration, screen=screen)  # fmt: skip
    return float(jerk_cost(Trajectory(dt, solution.q)).sum())
