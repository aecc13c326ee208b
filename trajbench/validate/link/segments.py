"""The simulated robot's reference motion, one stream period at a time.

Each period the server's reference is one of four segments, each starting from the end state of
the previous one (so the reference is continuous in position and velocity):

- **toward a setpoint**: the cubic Hermite segment from the current reference (q0, v0) to the
  setpoint (q1, v1) over one period. With setpoints on a plan's grid this is exactly the
  interpolant the MuJoCo replay uses (:func:`trajbench.validate.controller.sample_reference`);
- **coasting** (no new setpoint this period): second-order hold, the last acceleration kept
  (:func:`coast`);
- **stopping** (watchdog, refusal, STOP, a new session): every joint decelerates at its
  acceleration limit until its velocity is zero, then holds;
- **holding**: a stop from zero velocity.

Every segment is clamped to the range of motion: a clamped sample has zero velocity. Details and
bounds in ``docs/link.md``.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from trajbench.types import Limits


@dataclass(frozen=True)
class Segment:
    """The reference over one period at the physics steps.

    Attributes:
        q: joint angles [rad], shape (M, 4), M = physics steps per period + 1.
        qd: joint velocities [rad/s], shape (M, 4).
        qdd_end: joint accelerations at the end [rad/s^2], shape (4,) (for the feed-forward and
            for coasting on).
    """

    q: NDArray
    qd: NDArray
    qdd_end: NDArray

    @property
    def end_q(self) -> NDArray:
        """Joint angles at the end of the period [rad], shape (4,)."""
        return self.q[-1]

    @property
    def end_qd(self) -> NDArray:
        """Joint velocities at the end of the period [rad/s], shape (4,)."""
        return self.qd[-1]

    @property
    def at_rest(self) -> bool:
        """True when the reference ends at zero velocity on every joint."""
        return not np.any(self.qd[-1])


def _clamped(q: NDArray, qd: NDArray, qdd_end: NDArray, limits: Limits) -> Segment:
    """The segment with samples outside the range of motion moved onto it at zero velocity."""
    outside = (q < limits.q_min) | (q > limits.q_max)
    if outside.any():
        q = np.clip(q, limits.q_min, limits.q_max)
        qd = np.where(outside, 0.0, qd)
        qdd_end = np.where(outside[-1], 0.0, qdd_end)
    return Segment(q, qd, qdd_end)


@functools.lru_cache(maxsize=16)
def _hermite_basis(period: float, tau: bytes) -> NDArray:
    """The cubic Hermite basis at the times ``tau`` (float64 bytes) of a segment of length
    ``period``: shape (3, M, 4), for q, dq/dt and d2q/dt2, columns (q0, T v0, q1, T v1)."""
    s = np.frombuffer(tau, dtype=float)[:, None] / period
    s2, s3 = s * s, s * s * s
    one = np.ones_like(s)
    q = np.hstack([2 * s3 - 3 * s2 + one, s3 - 2 * s2 + s, 3 * s2 - 2 * s3, s3 - s2])
    dq = np.hstack([6 * s2 - 6 * s, 3 * s2 - 4 * s + one, 6 * s - 6 * s2, 3 * s2 - 2 * s])
    ddq = np.hstack([12 * s - 6 * one, 6 * s - 4 * one, 6 * one - 12 * s, 6 * s - 2 * one])
    return np.stack([q, dq / period, ddq / period**2])


def hermite(
    q0: NDArray, v0: NDArray, q1: NDArray, v1: NDArray, period: float, tau: NDArray
) -> tuple[NDArray, NDArray, NDArray]:
    """The cubic Hermite segment from (q0, v0) to (q1, v1) over ``period``.

    Args:
        q0: joint angles at the start [rad], shape (4,).
        v0: joint velocities at the start [rad/s], shape (4,).
        q1: joint angles at the end [rad], shape (4,).
        v1: joint velocities at the end [rad/s], shape (4,).
        period: segment duration T [s].
        tau: times within the segment [s], shape (M,), in [0, T].

    Returns:
        Joint angles [rad], velocities [rad/s] and accelerations [rad/s^2], each (M, 4).
    """
    basis = _hermite_basis(float(period), np.ascontiguousarray(tau, dtype=float).tobytes())
    knots = np.stack([q0, period * v0, q1, period * v1])
    q, qd, qdd = basis @ knots
    return q, qd, qdd


Joints = Sequence[float] | NDArray
"""Four joint values: an array of shape (4,) or a sequence of floats."""


def _floats(values: Joints) -> Sequence[float]:
    return values.tolist() if isinstance(values, np.ndarray) else values


def peak_speeds(q0: Joints, v0: Joints, q1: Joints, v1: Joints, period: float) -> list[float]:
    """Largest |velocity| [rad/s] of the Hermite segment on [0, T], per joint (4 floats).

    The velocity is a quadratic in s = t / T; its largest magnitude is at s = 0, s = 1 or at the
    vertex when the vertex lies inside. Plain floats: the server runs it as each setpoint
    arrives, at up to 1 kHz, and NumPy's per-call cost on four values would dominate.
    """
    out = []
    for a0, b0, a1, b1 in zip(_floats(q0), _floats(v0), _floats(q1), _floats(v1), strict=True):
        d, m0, m1 = a1 - a0, period * b0, period * b1
        a = -6 * d + 3 * m0 + 3 * m1  # dq/ds = a s^2 + b s + m0
        b = 6 * d - 4 * m0 - 2 * m1
        peak = max(abs(m0), abs(m1))
        if a != 0:
            s = -b / (2 * a)
            if 0.0 < s < 1.0:
                peak = max(peak, abs(a * s * s + b * s + m0))
        out.append(peak / period)
    return out


def hermite_peak_speed(q0: Joints, v0: Joints, q1: Joints, v1: Joints, period: float) -> NDArray:
    """:func:`peak_speeds` as an array [rad/s], shape (4,)."""
    return np.array(peak_speeds(q0, v0, q1, v1, period))


def toward_end(
    q0: Joints, v0: Joints, q1: Joints, v1: Joints, period: float, limits: Limits
) -> tuple[list[float], list[float], list[float]]:
    """Where :func:`toward` ends, without sampling the segment: the setpoint (q1, v1) and the
    cubic's end acceleration (6 (q0 - q1) + T (2 v0 + 4 v1)) / T², clamped as :func:`toward`
    clamps its last sample. The server plans with it as a setpoint arrives and samples the
    segment when its period runs (plain floats, as :func:`peak_speeds`).

    Args:
        q0: joint angles at the start [rad], 4 values.
        v0: joint velocities at the start [rad/s], 4 values.
        q1: joint angles at the end [rad], 4 values.
        v1: joint velocities at the end [rad/s], 4 values.
        period: segment duration T [s].
        limits: the range of motion.

    Returns:
        Joint angles [rad], velocities [rad/s] and accelerations [rad/s^2] at the end, 4 each.
    """
    q, qd, qdd = [], [], []
    lo, hi = limits.q_min.tolist(), limits.q_max.tolist()
    for j, (a0, b0, a1, b1) in enumerate(
        zip(_floats(q0), _floats(v0), _floats(q1), _floats(v1), strict=True)
    ):
        acc = (6.0 * (a0 - a1) + period * (2.0 * b0 + 4.0 * b1)) / (period * period)
        if a1 < lo[j] or a1 > hi[j]:
            a1, b1, acc = min(max(a1, lo[j]), hi[j]), 0.0, 0.0
        q.append(a1)
        qd.append(b1)
        qdd.append(acc)
    return q, qd, qdd


def toward(
    q0: NDArray, v0: NDArray, q1: NDArray, v1: NDArray, period: float, tau: NDArray, limits: Limits
) -> Segment:
    """The segment toward a setpoint (see :func:`hermite`), clamped to the range of motion."""
    q, qd, qdd = hermite(q0, v0, q1, v1, period, tau)
    return _clamped(q, qd, qdd[-1], limits)


def coast(
    q0: NDArray, v0: NDArray, a0: NDArray, tau: NDArray, limits: Limits, v_limit: NDArray
) -> Segment:
    """Second-order hold: constant acceleration ``a0`` from (q0, v0), the speed capped at
    ``v_limit`` (the acceleration ends there), clamped to the range of motion.

    Holding the acceleration of the last segment's end (not only its velocity) makes the segment
    that catches up with the next setpoint after a lost one smooth: for a plan of constant
    acceleration it is exact, where a first-order hold would leave the catch-up segment starting
    at 8 times and ending at -4 times the plan's acceleration.

    Args:
        q0: joint angles at the start [rad], shape (4,).
        v0: joint velocities at the start [rad/s], shape (4,).
        a0: joint accelerations to hold [rad/s^2], shape (4,).
        tau: times within the period [s], shape (M,).
        limits: the range of motion.
        v_limit: largest speed to extrapolate to [rad/s], shape (4,).
    """
    t = tau[:, None]
    v_end = np.clip(v0, -v_limit, v_limit)
    a = np.where(np.abs(v0) < v_limit, a0, 0.0)
    t_cap = np.where(a != 0, (np.sign(a) * v_limit - v_end) / np.where(a != 0, a, 1.0), np.inf)
    tt = np.minimum(t, t_cap)
    q = q0 + v_end * tt + 0.5 * a * tt * tt + (v_end + a * tt) * (t - tt)
    qd = v_end + a * tt
    return _clamped(q, qd, np.where(t[-1] < t_cap, a, 0.0), limits)


def stop(q0: NDArray, v0: NDArray, decel: NDArray, tau: NDArray, limits: Limits) -> Segment:
    """Constant deceleration ``decel`` to zero velocity, then hold (v0 = 0: a hold).

    Each joint stops after |v0| / decel; the whole stop lasts at most max(v_max / decel) once
    every setpoint velocity is bounded by V_max.

    Args:
        q0: joint angles at the start [rad], shape (4,).
        v0: joint velocities at the start [rad/s], shape (4,).
        decel: deceleration per joint [rad/s^2], shape (4,), > 0.
        tau: times within the period [s], shape (M,).
        limits: the range of motion.
    """
    t = tau[:, None]
    a = -np.sign(v0) * decel
    t_stop = np.abs(v0) / decel
    moving = t < t_stop
    tt = np.minimum(t, t_stop)
    q = q0 + v0 * tt + 0.5 * a * tt * tt
    qd = np.where(moving, v0 + a * t, 0.0)
    return _clamped(q, qd, np.where(moving[-1], a, 0.0), limits)


def stop_time(v0: NDArray, decel: NDArray) -> float:
    """Time a :func:`stop` from velocities ``v0`` [rad/s] takes to reach rest [s]."""
    return float(np.max(np.abs(v0) / decel))
