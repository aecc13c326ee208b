"""The server's reference segments: Hermite, coasting, stopping, clamping (known answers)."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose
from scipy.interpolate import CubicHermiteSpline

from trajbench.robot import load_profile
from trajbench.validate.link import segments

ATOL = 1e-12
"""Tolerance [rad, rad/s] of closed-form comparisons."""

LIMITS = load_profile().limits
Q0 = np.deg2rad([-10.0, -20.0, 40.0, 0.0])
V0 = np.array([0.3, -0.5, 1.0, 0.0])
PERIOD = 0.01
TAU = np.linspace(0.0, PERIOD, 11)


def test_hermite_is_scipys_cubic_hermite() -> None:
    q1, v1 = Q0 + np.array([0.004, -0.006, 0.011, 0.001]), np.array([0.5, -0.7, 1.1, 0.2])
    q, qd, qdd = segments.hermite(Q0, V0, q1, v1, PERIOD, TAU)
    ref = CubicHermiteSpline([0.0, PERIOD], np.stack([Q0, q1]), np.stack([V0, v1]), axis=0)
    assert_allclose(q, ref(TAU), atol=ATOL, err_msg="position")
    assert_allclose(qd, ref(TAU, 1), atol=1e-9, err_msg="velocity")
    assert_allclose(qdd, ref(TAU, 2), atol=1e-6, err_msg="acceleration")


def test_peak_speed_of_a_hermite_segment() -> None:
    """Known answer: from rest to rest over a distance d the cubic peaks at 1.5 d / T."""
    d = np.array([0.01, -0.02, 0.0, 0.005])
    zero = np.zeros(4)
    peak = segments.hermite_peak_speed(Q0, zero, Q0 + d, zero, PERIOD)
    assert_allclose(peak, 1.5 * np.abs(d) / PERIOD, rtol=1e-12, err_msg="rest-to-rest cubic")
    dense = np.linspace(0.0, PERIOD, 2001)
    v1 = np.array([1.0, -3.0, 0.5, 2.0])
    _, qd, _ = segments.hermite(Q0, V0, Q0 + d, v1, PERIOD, dense)
    assert_allclose(
        segments.hermite_peak_speed(Q0, V0, Q0 + d, v1, PERIOD), np.abs(qd).max(axis=0),
        rtol=1e-5, err_msg="peak against a dense sampling",
    )  # fmt: skip


def test_stop_reaches_rest_at_v_over_a_and_stops_at_v2_over_2a() -> None:
    decel = LIMITS.a_max
    t = np.linspace(0.0, 0.2, 2001)
    seg = segments.stop(Q0, V0, decel, t, LIMITS)
    t_stop = np.abs(V0) / decel
    assert_allclose(segments.stop_time(V0, decel), t_stop.max(), err_msg="stop time")
    assert_allclose(seg.q[-1], Q0 + np.sign(V0) * V0**2 / (2 * decel), atol=ATOL,
                    err_msg="stopping distance v^2 / 2a")  # fmt: skip
    assert seg.at_rest
    moving = t[:, None] < t_stop
    assert np.all(seg.qd[~moving] == 0.0)
    assert np.all(np.abs(seg.qd[1:]) <= np.abs(seg.qd[:-1]) + ATOL), "speed never grows"


def test_hold_is_a_stop_from_rest() -> None:
    seg = segments.stop(Q0, np.zeros(4), LIMITS.a_max, TAU, LIMITS)
    assert_allclose(seg.q, np.tile(Q0, (TAU.size, 1)), atol=0, err_msg="held")
    assert seg.at_rest


def test_coast_keeps_acceleration_until_the_speed_cap() -> None:
    a0 = np.array([10.0, -10.0, 0.0, 50.0])
    cap = np.array([0.4, 0.6, 5.0, 1.0])
    t = np.linspace(0.0, 0.05, 501)
    seg = segments.coast(Q0, V0, a0, t, LIMITS, cap)
    expected_qd = np.clip(V0 + a0 * t[:, None], -cap, cap)
    assert_allclose(seg.qd, expected_qd, atol=ATOL, err_msg="v0 + a t, capped")
    # position is the integral of that velocity (trapezoid on a fine grid)
    integral = Q0 + np.concatenate(
        [
            np.zeros((1, 4)),
            np.cumsum((expected_qd[1:] + expected_qd[:-1]) / 2 * np.diff(t)[:, None], 0),
        ]
    )
    assert_allclose(seg.q, integral, atol=1e-6, err_msg="position integrates the velocity")


def test_segments_never_leave_the_range_of_motion() -> None:
    edge = LIMITS.q_max - 1e-4
    outward = np.full(4, 2.0)
    for seg in (
        segments.coast(edge, outward, np.zeros(4), TAU, LIMITS, LIMITS.v_max),
        segments.stop(edge, outward, LIMITS.a_max, TAU, LIMITS),
        segments.toward(edge, outward, edge, outward, PERIOD, TAU, LIMITS),
    ):
        assert np.all(seg.q <= LIMITS.q_max) and np.all(seg.q >= LIMITS.q_min)
        assert np.all(seg.qd[seg.q == LIMITS.q_max] == 0.0), "no velocity at the stop"


def test_toward_end_is_where_the_sampled_segment_ends() -> None:
    """The planner's end state without sampling agrees with the sampled segment's last sample,
    inside the range of motion and clamped at its edge."""
    v1 = np.array([0.5, -0.7, 1.1, 0.2])
    for q1 in (Q0 + np.array([0.004, -0.006, 0.011, 0.001]),
               np.where([True, False, False, True], LIMITS.q_max + 1e-7, Q0)):  # fmt: skip
        seg = segments.toward(Q0, V0, q1, v1, PERIOD, TAU, LIMITS)
        q, qd, qdd = segments.toward_end(Q0, V0, q1, v1, PERIOD, LIMITS)
        assert_allclose(q, seg.end_q, atol=ATOL, err_msg="position")
        assert_allclose(qd, seg.end_qd, atol=1e-9, err_msg="velocity")
        assert_allclose(qdd, seg.qdd_end, rtol=1e-9, atol=1e-6, err_msg="acceleration")
