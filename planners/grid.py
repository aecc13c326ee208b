"""How a continuous plan meets the uniform output grid.

A plan of duration T is sampled at N = round(T / dt) + 1 points (``uniform_grid``). The output
trajectory's sample n is at n * dt; the plan's own time at that sample is n * T / (N - 1), i.e. the
plan is uniformly rescaled by (N - 1) dt / T, a factor within dt / (2 T) of 1 (0.1 % for a 5 s
motion at 100 Hz). A keypoint at plan time t_k is therefore compared at t_k (N - 1) dt / T, which
is exactly where :func:`trajbench.planners.base.keypoint_errors` compares it.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

from trajbench.curves import uniform_grid
from trajbench.derivatives import interval_jerk


def sample_count(duration: float, dt: float) -> int:
    """Number of output samples N of a plan lasting ``duration`` [s] at period ``dt`` [s]."""
    return int(uniform_grid(duration, dt).shape[0])


def plan_sample_times(duration: float, dt: float) -> NDArray:
    """Plan times [s] of the output samples: N points spread evenly over [0, duration], shape (N,).

    Args:
        duration: the plan's duration [s].
        dt: output sample period [s].
    """
    return np.linspace(0.0, duration, sample_count(duration, dt))


def keypoint_grid_times(keypoint_times: NDArray, duration: float, dt: float) -> NDArray:
    """Times [s] on the output grid at which the keypoints are compared, shape (K,).

    Args:
        keypoint_times: the keypoints' plan times [s], shape (K,), ending at ``duration``.
        duration: the plan's duration [s].
        dt: output sample period [s].
    """
    n = sample_count(duration, dt)
    return np.asarray(keypoint_times, dtype=float) * ((n - 1) * dt / duration)


EDGE_JERK_WINDOW = 5
"""Samples the jerk of the first two sample intervals is computed from
(``trajbench.derivatives.interval_jerk``: samples 0..4; likewise at the end)."""


@functools.cache
def _edge_stencils() -> NDArray:
    """Jerk weights (per unit step) of the first two intervals over samples 0..4, shape (2, 5):
    the project's rule applied to unit samples, so the same rule by construction."""
    rows = interval_jerk(np.eye(2 * EDGE_JERK_WINDOW), 1.0)[:2, :EDGE_JERK_WINDOW]
    rows.setflags(write=False)
    return rows


def edge_jerk(q: NDArray, dt: float) -> NDArray:
    """|jerk| [rad/s^3] as ``finite_differences`` measures it on the first two and the last two
    sample intervals, computed from only the samples those values read.

    Args:
        q: sampled joint angles [rad], shape (M, 4), M >= 5: at least the first and the last
            five samples of a trajectory (rows 0..4 and M-5..M-1 are used).
        dt: sample period [s].

    Returns:
        Shape (2, 4): per joint, the larger of intervals 0 and 1, and of the last two intervals.
    """
    w = _edge_stencils() / dt**3
    head = np.abs(w @ q[:EDGE_JERK_WINDOW]).max(axis=0)
    tail = np.abs(w @ q[::-1][:EDGE_JERK_WINDOW]).max(axis=0)  # mirrored: only the sign flips
    return np.stack([head, tail])


@functools.cache
def edge_jerk_gain() -> float:
    """Worst-case ratio of the measured jerk on an end interval to the largest true jerk nearby.

    A measured jerk is the integral of K(s) j(s) ds, j the true jerk, with the Peano kernel
    K(s) = sum_m w_m (m - s)_+^2 / 2 of its weights w_m on samples m; the integral of |K| is the
    largest amplification. The interval jerk is a third difference everywhere, the end
    intervals included, whose kernel is the quadratic B-spline (K >= 0, integral 1): the gain is
    1 and the measured jerk never exceeds the true one. Computed rather than assumed, so that a
    change of the rule shows here.
    """
    s = np.linspace(0.0, EDGE_JERK_WINDOW - 1.0, 20_001)
    offsets = np.arange(EDGE_JERK_WINDOW, dtype=float)
    gains = []
    for w in _edge_stencils():
        kernel = sum(
            wm * np.maximum(xm - s, 0.0) ** 2 / 2 for wm, xm in zip(w, offsets, strict=True)
        )
        gains.append(float(np.trapezoid(np.abs(kernel), s)))
    return max(gains)
