"""Kinematic metrics against known answers: sines over whole periods, the minimum-jerk quintic."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from trajbench.checks import LIMIT_KINDS, LIMIT_RTOL, ROM_ATOL, describe_limit_violations
from trajbench.metrics.kinematics import (
    jerk_cost,
    limit_violation_masks,
    limit_violations,
    peaks,
    standard_deviations,
)
from trajbench.types import Limits, Trajectory

EXACT_RTOL = 1e-12

ZERO_JERK_COST_ATOL = 1e-9
"""Jerk cost [rad^2/s^5] of a motion without jerk (stencil round-off: ~(1e-16 / dt^3)^2 T)."""

FD_RTOL = 1e-3
"""Velocity and acceleration, central differences at omega dt = 0.031: error ~ (omega dt)^2 / 6."""

FD_JERK_RTOL = 3e-3
"""Jerk at omega dt = 0.031: the interval jerk is second order at the interval midpoints."""

JERK_COST_RTOL = 4e-3
"""Minimum-jerk jerk cost at dt = 0.01 s, T >= 2 s: the two end intervals take the jerk 1.5
samples in, where the quintic's jerk, largest at the ends, has fallen: the cost is low by about
120 (dt / T)^2 (3e-3 at T = 2 s), second order still."""

DT = 0.01
AMPLITUDES = np.array([0.7, 0.2, 1.1, 0.05])  # rad
PHASES = np.array([0.0, 0.3, 1.0, 2.0])  # rad
OMEGA = 2 * np.pi * 0.5  # rad/s: two whole periods in 400 samples at DT


def sine_trajectory(n: int = 400) -> Trajectory:
    """q_j = A_j sin(omega t + phi_j) over whole periods: N dt = 2 periods."""
    t = np.arange(n) * DT
    return Trajectory(DT, AMPLITUDES * np.sin(OMEGA * t[:, None] + PHASES))


def minimum_jerk(distance: np.ndarray, duration: float, dt: float) -> Trajectory:
    """Rest-to-rest minimum-jerk quintics D_j (10 tau^3 - 15 tau^4 + 6 tau^5), tau = t / T."""
    tau = np.arange(round(duration / dt) + 1) * dt / duration
    return Trajectory(dt, np.outer(10 * tau**3 - 15 * tau**4 + 6 * tau**5, distance))


def wide_limits(**overrides: np.ndarray) -> Limits:
    """Limits no test trajectory reaches, except those overridden."""
    values = {
        "q_min": np.full(4, -10.0),
        "q_max": np.full(4, 10.0),
        "v_max": np.full(4, 100.0),
        "a_max": np.full(4, 1e4),
        "j_max": np.full(4, 1e6),
        "v_safe": np.full(4, 50.0),
    }
    values.update(overrides)
    return Limits(**values)


def test_standard_deviations_of_sines() -> None:
    """SD of A sin over whole periods is A / sqrt(2); each derivative multiplies by omega."""
    stds = standard_deviations(sine_trajectory())
    base = AMPLITUDES / np.sqrt(2)
    assert_allclose(
        stds["std_q"], base, rtol=EXACT_RTOL, err_msg="population SD (ddof=0) of the angle"
    )
    assert_allclose(stds["std_qd"], base * OMEGA, rtol=FD_RTOL, err_msg="SD of velocity")
    assert_allclose(stds["std_qdd"], base * OMEGA**2, rtol=FD_RTOL, err_msg="SD of acceleration")
    assert_allclose(stds["std_jerk"], base * OMEGA**3, rtol=FD_JERK_RTOL, err_msg="SD of jerk")


def test_standard_deviation_is_the_population_one() -> None:
    q = sine_trajectory().q
    sample_sd = np.std(q, axis=0, ddof=1)
    assert not np.allclose(sample_sd, AMPLITUDES / np.sqrt(2), rtol=1e-4, atol=0)
    assert_allclose(
        standard_deviations(sine_trajectory())["std_q"],
        np.std(q, axis=0),
        rtol=EXACT_RTOL,
        err_msg="ddof=0",
    )


def test_peaks_of_sines() -> None:
    got = peaks(sine_trajectory())
    assert_allclose(got["peak_qd"], AMPLITUDES * OMEGA, rtol=FD_RTOL, err_msg="peak |velocity|")
    assert_allclose(got["peak_qdd"], AMPLITUDES * OMEGA**2, rtol=FD_RTOL, err_msg="peak |accel|")
    assert_allclose(
        got["peak_jerk"],
        AMPLITUDES * OMEGA**3,
        rtol=FD_JERK_RTOL,
        err_msg="peak |jerk| (joint 1's is at the ends)",
    )


def test_peaks_of_minimum_jerk() -> None:
    """v_peak = 15 D/(8 T) at T/2; a_peak = 10 D/(sqrt(3) T^2) at T/2 -+ T/(2 sqrt(3));
    j(t) = 60 D / T^3 (1 - 6 s + 6 s^2), s = t / T, largest at the ends: measured on the first
    interval as the jerk of the cubic through samples 0..3, s = 1.5 dt / T."""
    distance = np.array([1.0, -0.5, 0.25, 2.0])
    got = peaks(minimum_jerk(distance, 2.0, DT))
    assert_allclose(
        got["peak_qd"], 15 * np.abs(distance) / (8 * 2.0), rtol=FD_RTOL, err_msg="peak velocity"
    )
    assert_allclose(
        got["peak_qdd"],
        10 * np.abs(distance) / (np.sqrt(3) * 4.0),
        rtol=FD_RTOL,
        err_msg="peak acceleration",
    )
    s = 1.5 * DT / 2.0
    assert_allclose(
        got["peak_jerk"],
        60 * np.abs(distance) / 2.0**3 * (1 - 6 * s + 6 * s**2),
        rtol=FD_JERK_RTOL,
        err_msg="peak jerk, on the end intervals",
    )


@pytest.mark.parametrize("duration", [2.0, 3.5])
def test_jerk_cost_of_minimum_jerk(duration: float) -> None:
    """The rest-to-rest minimum-jerk quintic has integral of jerk^2 = 720 D^2 / T^5."""
    distance = np.array([1.0, -0.5, 0.25, 0.0])
    got = jerk_cost(minimum_jerk(distance, duration, DT))
    assert (got <= 720 * distance**2 / duration**5).all(), "a positive kernel does not overstate"
    assert_allclose(
        got,
        720 * distance**2 / duration**5,
        rtol=JERK_COST_RTOL,
        atol=ZERO_JERK_COST_ATOL,
        err_msg="720 D^2 / T^5",
    )


def test_jerk_cost_converges_at_second_order() -> None:
    distance = np.ones(4)
    exact = 720 / 2.0**5
    errors = [abs(jerk_cost(minimum_jerk(distance, 2.0, dt))[0] / exact - 1) for dt in (4e-3, 2e-3)]
    assert 3.5 < errors[0] / errors[1] < 4.5, f"halving dt should quarter the error: {errors}"


def test_jerk_cost_of_a_uniform_motion_is_zero() -> None:
    t = np.arange(50) * DT
    traj = Trajectory(DT, np.outer(t, [0.1, -0.2, 0.0, 0.4]) + 0.3)
    assert_allclose(
        jerk_cost(traj), 0.0, atol=ZERO_JERK_COST_ATOL, err_msg="linear motion has no jerk"
    )


def bump(n: int, height: float) -> np.ndarray:
    """A slow smooth bump 0 -> height -> 0 over n samples (sin^2)."""
    return height * np.sin(np.pi * np.arange(n) / (n - 1)) ** 2


def test_one_range_of_motion_violation_on_one_joint() -> None:
    n = 201
    q = np.zeros((n, 4))
    q[:, 2] = 0.9 + bump(n, 0.2)  # elbow rises to 1.1 rad; its q_max is 1.0 rad
    q_max = np.array([10.0, 10.0, 1.0, 10.0])
    expected = int(np.count_nonzero(q[:, 2] > 1.0 + ROM_ATOL))
    assert 0 < expected < n
    counts = limit_violations(Trajectory(DT, q), wide_limits(q_max=q_max))
    assert counts.tolist() == [0, 0, expected, 0]
    masks = limit_violation_masks(Trajectory(DT, q), wide_limits(q_max=q_max))
    assert set(masks) == set(LIMIT_KINDS)
    assert not any(masks[k].any() for k in ("qd", "qdd", "qddd")), "only the range is broken"


def test_one_velocity_violation_on_one_joint() -> None:
    """Joint 1 peaks at A omega = 0.35 rad/s against v_max = 0.3 rad/s (plus the 2 % slack)."""
    traj = sine_trajectory()
    q = traj.q.copy()
    q[:, 1:] = 0.0
    q[:, 0] = 0.35 / OMEGA * np.sin(OMEGA * traj.t)
    threshold = 0.3 * (1 + LIMIT_RTOL)
    analytic = np.abs(0.35 * np.cos(OMEGA * traj.t))
    margin = np.abs(analytic - threshold).min()
    assert margin > 0.35 * FD_RTOL, "no sample lies within the finite-difference error"
    v_max = np.array([0.3, 100.0, 100.0, 100.0])
    counts = limit_violations(Trajectory(DT, q), wide_limits(v_max=v_max, v_safe=v_max / 2))
    assert counts.tolist() == [int(np.count_nonzero(analytic > threshold)), 0, 0, 0]


def test_a_sample_breaking_two_limits_counts_once() -> None:
    """Shoulder flexion leaves its range (|q| > 0.15) and its speed limit (|qd| > 0.25)."""
    traj = sine_trajectory()
    q = np.zeros_like(traj.q)
    q[:, 1] = 0.2 * np.sin(OMEGA * traj.t)  # peak speed 0.2 omega = 0.63 rad/s
    limits = wide_limits(
        q_min=np.array([-10, -0.15, -10, -10]),
        q_max=np.array([10, 0.15, 10, 10]),
        v_max=np.array([100, 0.25, 100, 100]),
        v_safe=np.full(4, 0.1),
    )
    rom = np.abs(q[:, 1]) > 0.15 + ROM_ATOL
    fast = np.abs(0.2 * OMEGA * np.cos(OMEGA * traj.t)) > 0.25 * (1 + LIMIT_RTOL)
    assert (rom & fast).any() and (rom & ~fast).any() and (fast & ~rom).any()
    counts = limit_violations(Trajectory(DT, q), limits)
    assert counts.tolist() == [0, int(np.count_nonzero(rom | fast)), 0, 0]


def test_counts_agree_with_the_planner_output_check() -> None:
    """Within the base class's slack (1 % over v_max, exactly at q_max): no violation either way."""
    traj = sine_trajectory()
    peak_speed = AMPLITUDES * OMEGA
    limits = wide_limits(
        q_min=-AMPLITUDES, q_max=AMPLITUDES, v_max=peak_speed / 1.01, v_safe=peak_speed / 2
    )
    assert describe_limit_violations(traj, limits, LIMIT_KINDS) == []
    assert limit_violations(traj, limits).tolist() == [0, 0, 0, 0]
    tight = wide_limits(v_max=peak_speed / 1.05, v_safe=peak_speed / 2)
    assert describe_limit_violations(traj, tight, LIMIT_KINDS) != []
    assert (limit_violations(traj, tight) > 0).all()
