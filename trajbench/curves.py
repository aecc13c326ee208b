"""Sampled curves that planners, metrics and the robot link share.

- the uniform output grid every trajectory is sampled on (:func:`uniform_grid`);
- the reference trajectory Q_ref, the clamped cubic spline through the keypoints
  (:func:`reference_spline`, :func:`sample_reference`);
- the quintic spline through the keypoints at rest at both ends (:func:`rest_quintic_spline`,
  eq. 14): ``quintic-c4``, the B-spline planner's curve and the printed PPO method's reference;
- quintic segments with given boundary states (:func:`quintic_coefficients`,
  :func:`evaluate_piecewise_quintic`): the paper's baseline interpolation and the link's approach
  move;
- the jerk cost, the integral of the squared jerk of a sampled trajectory (:func:`jerk_cost`).

These sit below ``trajbench.planners`` and ``trajbench.metrics`` so that neither imports the other.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from trajbench.types import MIN_SAMPLES, Keypoints, Trajectory

if TYPE_CHECKING:  # SciPy's interpolation is imported where it is used
    from scipy.interpolate import BSpline, CubicSpline


def uniform_grid(duration: float, dt: float) -> NDArray[np.float64]:
    """Sample times [s] from 0 to ``duration`` at period ``dt``, shape (N,).

    The last sample is at ``round(duration / dt) * dt``; planners whose time grid must end exactly
    at ``duration`` pick ``dt`` so that it divides it, or accept a half-step difference.

    Args:
        duration: the motion's duration [s].
        dt: sample period [s].
    """
    n = round(duration / dt) + 1
    return np.arange(max(n, MIN_SAMPLES), dtype=np.float64) * dt


def reference_spline(keypoints: Keypoints) -> CubicSpline:
    """Q_ref: the clamped cubic spline through the keypoints, q(t) [rad] for t in [0, T] [s].

    C² at the human's timing, zero velocity at both ends (eq. 14's rest start and stop; a cubic
    cannot also set both end accelerations, see ``docs/planners.md``).
    """
    from scipy.interpolate import CubicSpline

    return CubicSpline(keypoints.t, keypoints.q, axis=0, bc_type="clamped")


def sample_reference(keypoints: Keypoints, dt: float) -> NDArray[np.float64]:
    """Q_ref sampled on the uniform grid of period ``dt`` [s]: joint angles [rad], shape (N, 4)."""
    grid = np.minimum(uniform_grid(keypoints.duration, dt), keypoints.duration)
    return np.asarray(reference_spline(keypoints)(grid), dtype=np.float64)


def rest_quintic_spline(times: NDArray, q: NDArray) -> BSpline:
    """The quintic spline through ``q`` [rad], shape (K, J), at ``times`` [s], shape (K,), with
    zero velocity and acceleration at both ends (eq. 14); knots at the keypoints, so it is C⁴.

    Returns:
        q(t) [rad] for t in [times[0], times[-1]]; ``spline(t, nu)`` gives the nu-th derivative.
    """
    q = np.asarray(q, dtype=float)
    rest = [(1, np.zeros(q.shape[1])), (2, np.zeros(q.shape[1]))]
    from scipy.interpolate import make_interp_spline

    return make_interp_spline(times, q, k=5, bc_type=(rest, rest), axis=0)


def quintic_coefficients(
    q0: NDArray, v0: NDArray, a0: NDArray, q1: NDArray, v1: NDArray, a1: NDArray, T: float
) -> NDArray[np.float64]:
    """Coefficients c_0..c_5 of q(τ) = Σ c_i τ^i on τ ∈ [0, T] with the given boundary states.

    Args:
        q0: position at τ = 0 [rad], shape (J,).
        v0: velocity at τ = 0 [rad/s], shape (J,).
        a0: acceleration at τ = 0 [rad/s^2], shape (J,).
        q1: position at τ = T [rad], shape (J,).
        v1: velocity at τ = T [rad/s], shape (J,).
        a1: acceleration at τ = T [rad/s^2], shape (J,).
        T: segment duration [s], > 0.

    Returns:
        Coefficients, shape (6, J).
    """
    h = q1 - q0
    c3 = (20 * h - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T**2) / (2 * T**3)
    c4 = (-30 * h + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T**2) / (2 * T**4)
    c5 = (12 * h - 6 * (v1 + v0) * T + (a1 - a0) * T**2) / (2 * T**5)
    return np.stack([q0, v0, a0 / 2, c3, c4, c5])


def evaluate_piecewise_quintic(
    t_knots: NDArray, q: NDArray, v: NDArray, a: NDArray, times: NDArray
) -> NDArray[np.float64]:
    """Positions [rad] of the piecewise quintic with knot states (q, v, a) at ``times`` [s].

    Args:
        t_knots: knot times [s], shape (K,).
        q: knot positions [rad], shape (K, J).
        v: knot velocities [rad/s], shape (K, J).
        a: knot accelerations [rad/s^2], shape (K, J).
        times: evaluation times [s] within [t_knots[0], t_knots[-1]], shape (N,).

    Returns:
        Positions, shape (N, J).
    """
    seg = np.clip(np.searchsorted(t_knots, times, side="right") - 1, 0, len(t_knots) - 2)
    out = np.empty((len(times), q.shape[1]))
    for k in np.unique(seg):
        T = t_knots[k + 1] - t_knots[k]
        c = quintic_coefficients(q[k], v[k], a[k], q[k + 1], v[k + 1], a[k + 1], T)
        mask = seg == k
        tau = (times[mask] - t_knots[k])[:, None]
        out[mask] = sum(c[i] * tau**i for i in range(6))
    return out


def jerk_cost(trajectory: Trajectory) -> NDArray[np.float64]:
    """Integral of the squared jerk over the trajectory.

    ``J_j = integral_0^T qddd_j(t)^2 dt`` (the minimum-jerk cost; 720 D^2 / T^5 for the
    rest-to-rest minimum-jerk quintic of displacement D over T), with the jerk of
    :func:`trajbench.derivatives.finite_differences` (one value a sample interval), so the
    integral is the sum of the squared interval jerks times dt.

    Args:
        trajectory: the trajectory (angles [rad], shape (N, 4), uniform dt [s]).

    Returns:
        The jerk cost per joint [rad^2/s^5], shape (4,).
    """
    return np.asarray((trajectory.qddd**2).sum(axis=0) * trajectory.dt, dtype=np.float64)
