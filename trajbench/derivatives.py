"""Time derivatives of a uniformly sampled motion: the one rule every planner and metric uses.

Velocity and acceleration at the samples by second-order stencils (:func:`finite_differences`),
jerk on the sample intervals (:func:`interval_jerk`), and the stencil solver they share
(:func:`stencil_weights`). ``docs/metrics.md`` gives the equations.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Derivatives:
    """Time derivatives of a trajectory.

    Attributes:
        qd: velocity [rad/s] at the samples, shape (N, 4).
        qdd: acceleration [rad/s^2] at the samples, shape (N, 4).
        qddd: jerk [rad/s^3] on the sample intervals [t_n, t_n+1], shape (N - 1, 4) (see
            :func:`interval_jerk`).
    """

    qd: FloatArray
    qdd: FloatArray
    qddd: FloatArray


def stencil_weights(offsets: FloatArray, order: int) -> FloatArray:
    """Finite-difference weights for the ``order``-th derivative at 0 from samples at ``offsets``.

    Solves the Taylor (Vandermonde) system sum_k w_k o_k^p / p! = [p == order], p < W.

    Args:
        offsets: sample positions in units of the step, shape (W,), or a stack of stencils of
            shape (..., W), each solved on its own.
        order: derivative order, < W.

    Returns:
        Weights, the shape of ``offsets``; divide the weighted sum by step**order.
    """
    offsets = np.asarray(offsets, dtype=float)
    width = offsets.shape[-1]
    powers = np.arange(width)
    vander = offsets[..., None, :] ** powers[:, None]
    rhs = np.zeros(width)
    rhs[order] = float(np.prod(np.arange(1, order + 1)))
    if offsets.ndim == 1:
        return np.asarray(np.linalg.solve(vander, rhs), dtype=np.float64)
    rhs_stack = np.broadcast_to(rhs[:, None], (*offsets.shape[:-1], width, 1))
    return np.asarray(np.linalg.solve(vander, rhs_stack)[..., 0], dtype=np.float64)


# Stencil width per derivative order: second-order accurate in the interior (central, 3 points)
# and at the ends (one-sided, 3 and 4 points).
_INTERIOR_WIDTH = {1: 3, 2: 3}
_EDGE_WIDTH = {1: 3, 2: 4}


@functools.lru_cache(maxsize=64)
def _cached_weights(offsets: tuple[int, ...], order: int) -> FloatArray:
    """:func:`stencil_weights` of integer offsets, solved once per stencil (read-only)."""
    weights = stencil_weights(np.array(offsets), order)
    weights.setflags(write=False)
    return weights


def _derivative(q: FloatArray, dt: float, order: int) -> FloatArray:
    """The ``order``-th derivative of uniformly sampled ``q`` (shape (N, J)), second-order
    accurate everywhere."""
    n = q.shape[0]
    half = _INTERIOR_WIDTH[order] // 2
    central = _cached_weights(tuple(range(-half, half + 1)), order)
    out = np.empty_like(q)
    interior = sum(w * q[k : n - 2 * half + k] for k, w in enumerate(central))
    out[half : n - half] = interior
    width = _EDGE_WIDTH[order]
    for i in (*range(half), *range(n - half, n)):
        start = min(max(i - width // 2, 0), n - width)
        offsets = np.arange(start, start + width) - i
        out[i] = _cached_weights(tuple(int(o) for o in offsets), order) @ q[start : start + width]
    return out / dt**order


def interval_jerk(q: FloatArray, dt: float) -> FloatArray:
    """The jerk of a sampled motion on each sample interval, a value an interval.

    On the interval [t_n, t_n+1] the jerk is that of the cubic through the four samples nearest
    to it: n - 1 .. n + 2, the third difference (q_n+2 - 3 q_n+1 + 3 q_n - q_n-1) / dt^3
    (second-order accurate at the interval's midpoint); the first and the last interval, which
    have no sample beyond them, take the cubic through the first (last) four samples, as their
    neighbour does. Two properties make it the measure of smoothness:

    - it sees every frequency the grid can carry: its gain is (2 sin(w/2))^3 / dt^3, zero only
      for w = 0, where every central stencil at the samples cancels the odd-even zigzag
      q_n = (-1)^n exactly;
    - each value is a positive average of the true jerk around it (its Peano kernel is the
      quadratic B-spline), so no plan can score smoother than its motion is, at the ends
      included (an extrapolated end value would have a kernel of changing sign).

    The price is first-order accuracy on the two end intervals (their value is the jerk
    1.5 samples in): ``docs/metrics.md``.

    Args:
        q: joint angles [rad], shape (N, J), N >= 5.
        dt: sample period [s].

    Returns:
        Jerk [rad/s^3], shape (N - 1, J).
    """
    q = np.asarray(q, dtype=float)
    inner = np.diff(q, n=3, axis=0) / dt**3  # intervals 1 .. N - 3
    return np.vstack([inner[:1], inner, inner[-1:]])


def finite_differences(q: FloatArray, dt: float) -> Derivatives:
    """Velocity, acceleration and jerk of uniformly sampled positions, the one way for all planners.

    Velocity and acceleration are taken at the samples directly from the positions with
    second-order accurate stencils: central in the interior (3 points) and one-sided of the same
    order at the ends (3 and 4 points), so they are not biased there as repeated differencing
    would make them. The jerk is taken on the sample intervals (:func:`interval_jerk`), so that
    it sees every frequency the grid can carry (``docs/metrics.md``).

    Args:
        q: joint angles [rad], shape (N, 4), N >= 5.
        dt: sample period [s].

    Returns:
        The derivatives: velocity and acceleration of shape (N, 4), jerk of shape (N - 1, 4).
    """
    q = np.asarray(q, dtype=float)
    qd, qdd = (_derivative(q, dt, m) for m in (1, 2))
    qddd = interval_jerk(q, dt)
    for arr in (qd, qdd, qddd):
        arr.setflags(write=False)
    return Derivatives(qd, qdd, qddd)
