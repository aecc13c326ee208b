"""Streaming plans end to end over UDP on 127.0.0.1: tracking, metrics, loss, rates.

The lock-step runs are deterministic; the real-time ones assert only what the scheduler
guarantees (no setpoint leaves before its deadline), never wall-clock speed.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from tests.validate.link.cases import KEY, LOOPBACK, running_server, short_plan
from trajbench.errors import InputError
from trajbench.validate.link.client import (
    APPROACH_MIN_S,
    DWELL_S,
    TAIL_S,
    LinkError,
    approach,
    stream_plan,
)
from trajbench.validate.link.proxy import FaultProxy, Faults
from trajbench.validate.mujoco_model import ExoModel
from trajbench.validate.replay import replay

TRACK_BOUND = np.deg2rad(0.5)
"""Largest tracking error [rad] on every joint of the 2 s test plan over a loss-free link: the
replay's bound for a slow plan (tests/validate/test_mujoco_replay.py); measured 0.04 deg on J1-J3
and 0.36 deg on J4, which sticks and slips in its deadband."""

LOSSY_BOUND = np.deg2rad(1.0)
"""Largest tracking error [rad] at 10 % loss each way, or in real time (measured 0.10 deg)."""

REPLAY_AGREEMENT = np.deg2rad(0.02)
"""Largest difference [rad] between the executed motion over the lock-step link and the
in-process replay of the same plan from the same posture (measured 0.004 deg)."""

LOSS = 0.1
"""Loss probability the proxy injects each way."""

LOSS_SIGMAS = 4.0
"""Statistical bound of the measured loss rate, in binomial standard deviations."""


@pytest.fixture(scope="module")
def plan():
    return short_plan(2.0)


@pytest.fixture(scope="module")
def lockstep_run(plan):
    """The plan streamed twice to a fresh lock-step robot that starts 3 deg off its first
    posture (so the approach runs)."""
    home = plan.q[0] + np.deg2rad([3.0, -3.0, 3.0, 3.0])
    runs = []
    for _ in range(2):
        with running_server(lockstep=True, home=home) as server:
            runs.append(stream_plan(plan, server.url, key=KEY))
    return runs


def test_plan_runs_end_to_end(plan, lockstep_run) -> None:
    result = lockstep_run[0]
    assert result.executed.n_samples == plan.n_samples and result.executed.dt == plan.dt
    assert result.error.shape == (plan.n_samples, 4)
    assert (result.motion.max_error < TRACK_BOUND).all(), np.rad2deg(result.motion.max_error)
    assert result.ok
    stats = result.stats
    expected = (
        round(APPROACH_MIN_S / plan.dt)
        + round(DWELL_S / plan.dt)
        + plan.n_samples
        + round(TAIL_S / plan.dt)
    )
    assert stats.sent == expected
    assert stats.acked == stats.sent and stats.lost == 0 and stats.rejected == 0
    assert stats.server["applied"] == stats.sent
    assert np.all(stats.send_late_ms >= 0), "no setpoint leaves before its deadline"


def test_lockstep_is_deterministic(lockstep_run) -> None:
    first, second = lockstep_run
    assert_array_equal(first.executed.q, second.executed.q)
    assert_array_equal(first.series()["torque"], second.series()["torque"])


def test_rows_are_the_replays_plus_link_statistics(plan, lockstep_run) -> None:
    result = lockstep_run[0]
    ref = replay(plan, ExoModel())
    exec_names = {(j, n) for j, n, _ in result.rows() if n.startswith("exec_")}
    # The drive settings are the MuJoCo replay's own: over the link the robot's drive is its own.
    assert exec_names == {(j, n) for j, n, _ in ref.rows() if not n.startswith("exec_drive_")}
    assert not any(n.startswith("exec_drive_") for _, n, _ in result.rows())
    link = {n: v for j, n, v in result.rows() if n.startswith("link_")}
    for name in ("link_sent", "link_acked", "link_lost", "link_late", "link_rtt_p50_ms",
                 "link_rtt_p99_ms", "link_jitter_ms", "link_rejected"):  # fmt: skip
        assert name in link, name
    assert link["link_rtt_p50_ms"] <= link["link_rtt_p99_ms"]
    assert set(result.series()) == {"tracking_error", "torque", "power"}
    assert result.series()["tracking_error"].shape == (plan.n_samples, 4)


def test_lockstep_link_agrees_with_the_replay(plan) -> None:
    with running_server(lockstep=True, home=plan.q[0]) as server:
        link = stream_plan(plan, server.url, key=KEY)
    ref = replay(plan, ExoModel())
    diff = np.abs(link.executed.q - ref.executed.q).max(axis=0)
    assert (diff < REPLAY_AGREEMENT).all(), np.rad2deg(diff)


def test_ten_percent_loss_completes_and_is_measured(plan) -> None:
    with (
        running_server(lockstep=True, home=plan.q[0]) as server,
        FaultProxy((LOOPBACK, 0), server.address, Faults(loss=LOSS, seed=7)).start() as proxy,
    ):
        result = stream_plan(plan, proxy.url, key=KEY)
        up, down = proxy.stats["up"], proxy.stats["down"]
    stats = result.stats
    for rate, n in ((stats.lost_up / stats.sent, stats.sent),
                    (stats.lost_down / stats.states_sent, stats.states_sent)):  # fmt: skip
        sigma = np.sqrt(LOSS * (1 - LOSS) / n)
        assert abs(rate - LOSS) < LOSS_SIGMAS * sigma, (rate, n)
    extra_up = up.received - stats.sent  # HELLO and STOP datagrams
    assert stats.lost_up <= up.dropped <= stats.lost_up + extra_up
    assert stats.lost_down <= down.dropped
    assert stats.lost == stats.sent - stats.acked > stats.lost_up
    assert (result.motion.max_error < LOSSY_BOUND).all(), np.rad2deg(result.motion.max_error)
    assert stats.server["watchdog"] == 0


SCHEDULER_WATCHDOG_S = 0.5
"""Watchdog of the real-time tests that are not about the watchdog [s]: on a shared 2-core
machine a process can be descheduled for tens of milliseconds, which the default 50 ms would
rightly treat as a lost link."""

SCHEDULER_BUFFER_S = 0.1
"""Jitter buffer of the real-time tests that are not about lateness [s]: a client descheduled
for longer than the default 10 ms sends a setpoint after its period began (late, dropped)."""


def test_real_time_stream(plan) -> None:
    with running_server(lockstep=False, home=plan.q[0], watchdog_s=SCHEDULER_WATCHDOG_S,
                        buffer_s=SCHEDULER_BUFFER_S) as server:  # fmt: skip
        result = stream_plan(plan, server.url, key=KEY)
    stats = result.stats
    assert stats.acked == stats.sent
    assert np.all(stats.send_late_ms >= 0), "no setpoint leaves before its deadline"
    assert np.all(np.diff(result.feedback.t_sim) >= 0), "states in the server's order"
    assert result.executed.n_samples == plan.n_samples
    assert (result.motion.max_error < LOSSY_BOUND).all(), np.rad2deg(result.motion.max_error)


def test_stream_at_a_multiple_of_the_plan_rate() -> None:
    plan = short_plan(1.0)
    with running_server(lockstep=True, home=plan.q[0], rate_hz=500.0) as server:
        result = stream_plan(plan, server.url, key=KEY, rate_hz=500.0)
    assert result.executed.n_samples == plan.n_samples
    assert result.stats.sent == 5 * (plan.n_samples - 1) + 1 + round((DWELL_S + TAIL_S) * 500)
    assert (result.motion.max_error < TRACK_BOUND).all()


@pytest.mark.parametrize(("rate", "match"), [(150.0, "whole multiple"), (2000.0, "100-1000")])
def test_bad_rates(plan, rate, match) -> None:
    with pytest.raises(InputError, match=match):
        stream_plan(plan, f"udp://{LOOPBACK}:9", key=KEY, rate_hz=rate)


def test_rate_mismatch_is_named(plan) -> None:
    with (
        running_server(lockstep=True, rate_hz=200.0) as server,
        pytest.raises(LinkError, match="200 Hz, not 100 Hz"),
    ):
        stream_plan(plan, server.url, key=KEY, timeout_s=0.5)


def test_no_robot_is_a_link_error(plan) -> None:
    with pytest.raises(LinkError, match="no answer"):
        stream_plan(plan, f"udp://{LOOPBACK}:9", key=KEY, timeout_s=0.3)


def test_approach_is_a_rest_to_rest_quintic() -> None:
    q0, q1 = np.zeros(4), np.deg2rad([10.0, -20.0, 0.0, 5.0])
    q, qd = approach(q0, q1, 0.01)
    assert q.shape == qd.shape and q.shape[1] == 4
    np.testing.assert_allclose(q[-1], q1, atol=1e-12, err_msg="ends at the target")
    np.testing.assert_allclose(qd[-1], 0.0, atol=1e-12, err_msg="ends at rest")
    dist = np.abs(q1 - q0)
    peak = np.abs(qd).max(axis=0)
    np.testing.assert_allclose(peak, 1.875 * dist / (q.shape[0] * 0.01), rtol=1e-3,
                               err_msg="quintic peak speed 15/8 of the mean")  # fmt: skip
    assert approach(q1, q1 + 1e-6, 0.01)[0].shape == (0, 4)
