"""The simulated robot's safety layer over real UDP on 127.0.0.1: what it refuses, counts and does.

Lock-step where the answer must be exact; real time for the watchdog, the cut-off and lateness.
Every wait is bounded (``link_cases.WAIT_S``).
"""

from __future__ import annotations

import contextlib
import logging
import socket
import threading
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest

from tests.validate.link.cases import KEY, LOOPBACK, WAIT_S, running_server, short_plan, wait_for
from trajbench.checks import LIMIT_RTOL, ROM_ATOL
from trajbench.validate.link import events, segments
from trajbench.validate.link.client import LinkClient, LinkError, stream_plan
from trajbench.validate.link.protocol import (
    MAGIC,
    NO_JOINT,
    RATE_RTOL,
    SIZES,
    TAG_SIZE,
    VERSION,
    Ack,
    AckStatus,
    Header,
    Hello,
    PacketType,
    Refusal,
    Setpoint,
    State,
    StateFlag,
    decode,
    encode,
    tag,
)
from trajbench.validate.link.proxy import FaultProxy, Faults
from trajbench.validate.link.server import MAX_WATCHDOG_S, LinkServer

HOLD_TOL = 1e-6
"""Largest drift [rad] of the held arm after a refused setpoint."""

REST_SPEED = np.deg2rad(1.0)
"""Measured speed [rad/s] below which the arm counts as stopped."""

STOP_SETTLE_S = 0.6
"""Bound [s] from the watchdog trip to every joint below REST_SPEED (measured about 0.35 s for a
stop from 74 deg/s at half a_max; docs/link.md)."""

SCHEDULER_WATCHDOG_S = 0.5
"""Watchdog [s] of the real-time tests that are not about the watchdog (a process on a shared
2-core machine can be descheduled for tens of milliseconds)."""

SCHEDULER_BUFFER_S = 0.1
"""Jitter buffer [s] of the real-time tests that are not about lateness: a test process that is
descheduled for less than this still sends every setpoint on time."""

HOME = np.deg2rad([-10.0, -20.0, 40.0, 0.0])


def _reply(link: LinkClient, seq: int, timeout_s: float = WAIT_S) -> State | None:
    """The state answering ``seq``, or None when none comes within the timeout."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        for _, s in link.receive(min(0.05, end - time.monotonic())):
            if s.flags & StateFlag.REPLY and s.ack_seq == seq:
                return s
    return None


def _hold(link: LinkClient, n: int, q: np.ndarray = HOME) -> State:
    """``n`` setpoints at ``q`` at rest, each answered; the last answer."""
    state = None
    for _ in range(n):
        seq, _ = link.send_setpoint(q, np.zeros(4))
        state = _reply(link, seq)
        assert state is not None, f"no answer to setpoint {seq}"
    return state


def _setpoint_bytes(link: LinkClient, seq: int, q, qd=(0.0,) * 4, *, session=None, key=KEY,
                    t_ns=None) -> bytes:  # fmt: skip
    header = Header(PacketType.SETPOINT, link.session if session is None else session, seq,
                    time.monotonic_ns() if t_ns is None else t_ns)  # fmt: skip
    return encode(Setpoint(header, tuple(q), tuple(qd)), key)


def test_session_answers_every_setpoint_in_lockstep() -> None:
    with running_server(lockstep=True, home=HOME) as server, LinkClient(server.url, KEY) as link:
        ack = link.open(100.0)
        np.testing.assert_allclose(ack.q, HOME, atol=0, err_msg="ACK carries the robot's q")
        for k in range(1, 6):
            seq, t_ns = link.send_setpoint(HOME, np.zeros(4))
            s = _reply(link, seq)
            assert s is not None
            assert (s.ack_seq, s.applied_seq, s.t_echo_ns) == (seq, seq, t_ns)
            assert s.t_sim_ns == k * server.period_ns, "lock-step: one period per setpoint"
            assert s.flags & StateFlag.LOCKSTEP and s.flags & StateFlag.ACTIVE
        assert server.counters.applied == 5


def test_corrupted_unauthenticated_and_replayed_packets_are_refused_and_counted() -> None:
    with running_server(lockstep=True, home=HOME) as server, LinkClient(server.url, KEY) as link:
        link.open(100.0)
        _hold(link, 3)
        applied = server.counters.applied
        good = _setpoint_bytes(link, 4, HOME)  # consecutive: a gap would be simulated time
        link.send_raw(good)
        assert _reply(link, 4) is not None
        link.seq = 4
        corrupted = bytearray(_setpoint_bytes(link, 5, HOME))
        corrupted[40] ^= 0x04
        sends = {
            "replayed": [
                good,
                _setpoint_bytes(link, 3, HOME),  # a replay, a stale (reordered)
                _setpoint_bytes(link, 5, HOME, session=link.session ^ 1),
            ],
            "bad_auth": [bytes(corrupted), _setpoint_bytes(link, 5, HOME, key=bytes(32))],
            "malformed": [good[:-1], b"", b"TBLK", good + b"\0"],
        }
        for packets in sends.values():
            for data in packets:
                link.send_raw(data)
        expected = {name: len(p) for name, p in sends.items()}
        got = lambda: {n: getattr(server.counters, n) for n in expected}  # noqa: E731
        assert wait_for(lambda: got() == expected), got()
        assert server.counters.applied == applied + 1, "only the good setpoint moved the robot"
        state = _hold(link, 1)
        wire = (expected["malformed"], expected["bad_auth"], expected["replayed"])
        assert state.counters[1:4] == wire, "counters reach the client"


def test_replayed_hello_does_not_replace_the_session() -> None:
    """A copy of the HELLO from its address (a retry) is answered with the same ACK, byte for
    byte; from another address it is counted replayed, unanswered. Neither opens a session."""
    hello = encode(Hello(Header(PacketType.HELLO, 0, 0, time.monotonic_ns()), 77, 100.0), KEY)
    with (
        running_server(lockstep=True, home=HOME) as server,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other,
    ):
        sock.settimeout(WAIT_S)
        sock.sendto(hello, server.address)
        first = sock.recv(4096)
        session = server.session.id
        sock.sendto(hello, server.address)
        assert sock.recv(4096) == first, "the same ACK again"
        other.settimeout(0.3)
        other.sendto(hello, server.address)
        with pytest.raises(TimeoutError):
            other.recv(4096)
        assert server.counters.replayed == 1
        assert server.session.id == session == decode(first, KEY).header.session


def test_hello_retry_through_a_delay_is_one_session() -> None:
    """A 60 ms delay each way: the client's HELLO is retried (100 ms) before its ACK is back
    (120 ms); the retry is the same session, whose setpoints are answered."""
    with (
        running_server(lockstep=True, home=HOME) as server,
        FaultProxy(("127.0.0.1", 0), server.address, Faults(delay_s=0.06)).start() as proxy,
        LinkClient(proxy.url, KEY) as link,
    ):
        link.open(100.0)
        assert link.session == server.session.id
        assert _hold(link, 3).applied_seq == 3
        assert proxy.stats["up"].forwarded >= 2, "the HELLO was retried"


def test_reflected_state_is_malformed() -> None:
    """An authentic server packet sent back to the server is not a client packet."""
    with running_server(lockstep=True, home=HOME) as server, LinkClient(server.url, KEY) as link:
        link.open(100.0)
        seq, _ = link.send_setpoint(HOME, np.zeros(4))
        assert _reply(link, seq) is not None
        header = Header(PacketType.STATE, link.session, 99, 0)
        state = State(header, 1, 1, 0, 0, 0, (0.0,) * 4, (0.0,) * 4, (0.0,) * 4, 0, 0, 0,
                      (0,) * 7, 0)  # fmt: skip
        link.send_raw(encode(state, KEY))
        assert wait_for(lambda: server.counters.malformed == 1)


def _bad_setpoint(kind: str, q_max: np.ndarray, v_max: np.ndarray) -> tuple:
    q, qd = HOME.copy(), np.zeros(4)
    if kind == "range":
        q[2] = q_max[2] + np.deg2rad(1.0)
    elif kind == "nan":
        qd[3] = np.nan
    elif kind == "velocity":
        qd[0] = 1.5 * v_max[0]
    else:  # "segment": 20 deg in one 10 ms period
        q[1] += np.deg2rad(20.0)
    return q, qd


@pytest.mark.parametrize(
    ("kind", "reason", "joint"),
    [
        ("range", Refusal.RANGE, 2),
        ("nan", Refusal.NOT_FINITE, 3),
        ("velocity", Refusal.VELOCITY, 0),
        ("segment", Refusal.SEGMENT_SPEED, 1),
    ],
)
def test_unsafe_setpoint_is_refused_and_halts_the_session(kind, reason, joint) -> None:
    """At rest: refused with the code and joint, nothing moves, and the session is halted: later
    setpoints, valid or not, are refused LATCHED until a new session."""
    with running_server(lockstep=True, home=HOME) as server, LinkClient(server.url, KEY) as link:
        link.open(100.0)
        _hold(link, 5)
        lim = server.robot.model.rom
        q, qd = _bad_setpoint(kind, lim.q_max, lim.v_max)
        seq, _ = link.send_setpoint(q, qd)
        state = _reply(link, seq)
        assert state is not None
        assert state.flags & StateFlag.REFUSED
        assert (state.refusal, state.refusal_joint) == (reason, joint)
        assert state.applied_seq == seq - 1, "the refused setpoint was not applied"
        after = _hold(link, 10)
        assert after.refusal == Refusal.LATCHED and after.flags & StateFlag.HALTED
        assert not after.flags & StateFlag.ACTIVE
        assert after.applied_seq == seq - 1, "no valid setpoint moves a halted session"
        assert server.counters.refused == 11
        q_trace = np.array([r.q for r in server.trace])
        assert np.abs(q_trace - HOME).max() < HOLD_TOL, "the arm never moved toward it"
        link.open(100.0)  # a new session moves again
        assert _hold(link, 3).refusal == Refusal.NONE


def _ramp(k: int, v: np.ndarray, ramp: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """Setpoint k (1, 2, ...) of a motion from HOME that speeds up to ``v`` [rad/s] over ``ramp``
    periods of 10 ms at constant acceleration, then cruises."""
    t, t_ramp = 0.01 * k, 0.01 * ramp
    if k <= ramp:
        return HOME + 0.5 * v * t * t / t_ramp, v * t / t_ramp
    return HOME + v * (t - 0.5 * t_ramp), v.copy()


def _check_stop_after_refusal(server, refused_seq: int) -> None:
    """The trace after a refusal in motion: no setpoint is applied from the refused one's tick
    on; the reference decelerates at the stop's rate to rest and holds there."""
    trace = list(server.trace)
    k_ref = next(i for i, r in enumerate(trace) if r.flags & StateFlag.HALTED)
    assert all(r.applied_seq < refused_seq for r in trace), "nothing after it was applied"
    assert all(not r.applied_seq for r in trace[k_ref:]), "the refusal stopped the stream"
    before = trace[k_ref - 1]
    assert np.abs(before.qd_ref).max() > np.deg2rad(10.0), "the arm was moving"
    stop_q = before.q_ref + np.sign(before.qd_ref) * before.qd_ref**2 / (
        2 * server.stop_deceleration
    )
    np.testing.assert_allclose(trace[-1].q_ref, stop_q, atol=1e-9,
                               err_msg="the reference stops after v^2 / 2a")  # fmt: skip
    t_stop = segments.stop_time(before.qd_ref, server.stop_deceleration)
    k_rest = k_ref + int(np.ceil(t_stop / 0.01))
    assert all(not np.any(r.qd_ref) for r in trace[k_rest:]), "then holds"
    assert all(r.flags & StateFlag.HALTED for r in trace[k_ref:]), "latched"
    assert np.abs(trace[-1].qd).max() < REST_SPEED


@contextlib.contextmanager
def _lockstep_session(**kwargs: float) -> Iterator[tuple[LinkServer, LinkClient]]:
    """A lock-step server at HOME and an open session with it."""
    with (
        running_server(lockstep=True, home=HOME, **kwargs) as server,
        LinkClient(server.url, KEY) as link,
    ):
        link.open(100.0)
        yield server, link


def _refused_in_motion(link: LinkClient, v: np.ndarray, n: int, elbow: float) -> int:
    """Setpoints 1..n of the ramp to ``v`` [rad/s], then n + 1 with the elbow at ``elbow``
    [rad] (out of range, or NaN); the refused one's seq."""
    for k in range(1, n + 1):
        link.send_setpoint(*_ramp(k, v))
    q, qd = _ramp(n + 1, v)
    q[2] = elbow
    return link.send_setpoint(q, qd)[0]


def test_refusal_in_motion_stops_the_arm_and_holds() -> None:
    """Lock-step at 18.7 deg/s: an out-of-range setpoint is refused, the valid setpoints after it
    are refused LATCHED (the motion does not go on), the arm stops at half a_max and holds."""
    v = np.deg2rad([18.7, 0.0, 0.0, 0.0])
    with _lockstep_session(watchdog_s=MAX_WATCHDOG_S) as (server, link):
        refused = _refused_in_motion(link, v, 40, server.robot.model.rom.q_max[2] + np.deg2rad(1.0))
        state = _reply(link, refused)
        assert (state.refusal, state.refusal_joint) == (Refusal.RANGE, 2)
        for k in range(42, 102):  # the motion goes on for 0.6 s: the robot must not follow
            seq, _ = link.send_setpoint(*_ramp(k, v))
            assert _reply(link, seq).refusal == Refusal.LATCHED
        _check_stop_after_refusal(server, refused)


@contextlib.contextmanager
def _real_time_session() -> Iterator[tuple[LinkServer, LinkClient]]:
    """A real-time server (watchdog and buffer generous for a loaded machine) and an open
    session with it."""
    with (
        running_server(lockstep=False, home=HOME, watchdog_s=SCHEDULER_WATCHDOG_S,
                       buffer_s=SCHEDULER_BUFFER_S) as server,
        LinkClient(server.url, KEY) as link,
    ):  # fmt: skip
        link.open(100.0)
        yield server, link


def _stream(
    link: LinkClient, setpoints: list, before: Callable[[int], None] | None = None
) -> dict[int, State]:
    """Send setpoint k (1, 2, ...) of ``setpoints`` ((q, qd) pairs) k periods after the start
    (calling ``before(k)`` first), then listen 0.5 s; the REPLY states by the seq answered."""
    answers: dict[int, State] = {}
    t0 = time.monotonic()
    for k, (q, qd) in enumerate(setpoints, start=1):
        if before is not None:
            before(k)
        link.send_setpoint(q, qd)
        answers |= _replies(link, t0 + k * 0.01)
    return answers | _replies(link, time.monotonic() + 0.5)


def test_refusal_in_motion_stops_the_arm_in_real_time() -> None:
    """The same in real time, with setpoints in the jitter buffer when the refusal comes: those
    already taken run, nothing after the refused one does, the arm stops and holds."""
    v = np.deg2rad([18.7, 0.0, 0.0, 0.0])
    with _real_time_session() as (server, link):
        setpoints = [_ramp(k, v) for k in range(1, 102)]
        setpoints[40][0][2] = server.robot.model.rom.q_max[2] + np.deg2rad(1.0)
        answers = _stream(link, setpoints)
        assert wait_for(lambda: server.trace[-1].flags & StateFlag.HOLDING)
    assert (answers[41].refusal, answers[41].refusal_joint) == (Refusal.RANGE, 2)
    assert {answers[k].refusal for k in answers if k > 41} == {Refusal.LATCHED}
    _check_stop_after_refusal(server, 41)


def _replies(link: LinkClient, until: float) -> dict[int, State]:
    """The REPLY states that arrive until ``until`` (monotonic seconds), by the seq answered."""
    out: dict[int, State] = {}
    while (left := until - time.monotonic()) > 0:
        for _, s in link.receive(left):
            if s.flags & StateFlag.REPLY:
                out.setdefault(s.ack_seq, s)
    return out


def test_segment_speed_refusal_is_the_answer_to_that_setpoint() -> None:
    """Real time, at rest: a 5 deg jump in one period is refused in the REPLY to that very
    setpoint, not first answered as taken."""
    jump = HOME + np.deg2rad([0.0, 5.0, 0.0, 0.0])
    with _real_time_session() as (_, link):
        answers = _stream(link, [(HOME, np.zeros(4))] * 5 + [(jump, np.zeros(4))])
    first = answers[6]  # the first REPLY that names it
    assert first.flags & StateFlag.REFUSED
    assert (first.refusal, first.refusal_joint) == (Refusal.SEGMENT_SPEED, 1)
    assert all(answers[k].refusal == Refusal.NONE for k in range(1, 6))


def test_stray_setpoint_ahead_does_not_lock_the_client_out() -> None:
    """Real time: one authentic setpoint numbered 5 ahead (inside the lead: it takes its own tick
    only): the client's correctly timed setpoints go on being taken and applied."""
    with _real_time_session() as (server, link):

        def strays(k: int) -> None:
            if k == 20:
                link.send_raw(_setpoint_bytes(link, link.seq + 5, HOME))

        answers = _stream(link, [(HOME, np.zeros(4))] * 60, strays)
        lost = {19 + 5}  # the client's own setpoint for the stray's tick: taken before
        assert set(range(1, 61)) - lost <= set(answers), sorted(set(range(1, 61)) - set(answers))
        assert all(answers[k].refusal == Refusal.NONE for k in answers)
        assert server.counters.late == 0 and server.counters.watchdog == 0
        assert server.counters.replayed == 1


def test_setpoint_beyond_the_lead_is_refused_early() -> None:
    """Real time: a setpoint numbered 150 ahead (1.5 s, beyond buffer + P + 100 ms) is refused EARLY
    at once and halts the session; the client's next setpoints are LATCHED."""
    with _real_time_session() as (server, link):

        def stray(k: int) -> None:
            if k == 20:
                link.send_raw(_setpoint_bytes(link, link.seq + 150, HOME))

        answers = _stream(link, [(HOME, np.zeros(4))] * 30, stray)
        early = answers[19 + 150]
        assert (early.refusal, early.refusal_joint) == (Refusal.EARLY, NO_JOINT)
        assert early.flags & StateFlag.REFUSED
        assert {answers[k].refusal for k in range(22, 31)} == {Refusal.LATCHED}
        assert server.lead_ns == server.buffer_ns + server.period_ns + 100_000_000
        assert server.counters.late == 0


def test_stop_runs_the_setpoints_in_the_buffer_and_reports_them() -> None:
    """Real time: STOP right after the last setpoint, while the jitter buffer still holds
    several: every one is applied, the arm reaches the last, and states follow the STOP's reply
    until the arm is at rest (the last one STOPPED and HOLDING)."""
    v = np.deg2rad([18.7, -10.0, 20.0, 0.0])
    n = 60
    with _real_time_session() as (server, link):
        states: list[State] = []
        t0 = time.monotonic()
        for k in range(1, n + 1):
            link.send_setpoint(*_ramp(k, v))
            while (left := t0 + k * 0.01 - time.monotonic()) > 0:
                states += [s for _, s in link.receive(left)]
        stop_seq = link.send_stop()
        end = time.monotonic() + WAIT_S
        final = StateFlag.STOPPED | StateFlag.HOLDING
        while time.monotonic() < end and not (states and states[-1].flags & final == final):
            states += [s for _, s in link.receive(0.05)]
        applied = server.counters.applied
        trace = list(server.trace)
    k_reply = next(i for i, s in enumerate(states) if s.flags & StateFlag.REPLY
                   and s.ack_seq == stop_seq)  # fmt: skip
    after = states[k_reply + 1 :]
    assert after, "states follow the STOP's reply"
    assert after[-1].flags & final == final, "the last one: stopped, at rest"
    assert any(s.applied_seq == n for s in after), "the last setpoint's reading is sent"
    assert applied == n, f"{applied} of {n} setpoints applied"
    last = next(r for r in trace if r.applied_seq == n)
    np.testing.assert_allclose(last.q_ref, _ramp(n, v)[0], atol=1e-12,
                               err_msg="the reference reached the last setpoint")  # fmt: skip


def test_cutoff_stops_the_arm_within_the_watchdog_time() -> None:
    """Real time, through the proxy: the link is cut 1 s in, while the arm moves."""
    plan = short_plan(2.0)
    with (
        running_server(lockstep=False, home=plan.q[0]) as server,
        FaultProxy(("127.0.0.1", 0), server.address, Faults(cutoff_after_s=1.0)).start() as proxy,
    ):
        with pytest.raises(LinkError, match="no state from the robot"):
            stream_plan(plan, proxy.url, key=KEY, timeout_s=0.5)
        period_ns = server.period_ns
        trip_s = STOP_SETTLE_S + 0.2
        assert wait_for(lambda: server.trace[-1].t_sim_ns > _trip(server).t_sim_ns + trip_s * 1e9
                        if _trip(server) else False)  # fmt: skip
        trace = list(server.trace)
    trip = _trip_index(trace)
    start_ns = trace[trip].t_sim_ns - period_ns  # the tick that began the stop
    last_valid = trace[trip].last_valid_ns
    assert start_ns - last_valid == _trip_after_ns(server), "the documented tick"
    moving = trace[trip - 1].qd_ref
    assert np.abs(moving).max() > np.deg2rad(10.0), "the arm was moving when the link broke"
    assert all(r.flags & StateFlag.WATCHDOG for r in trace[trip:]), "the stop is latched"
    t_rest = segments.stop_time(moving, server.stop_deceleration)
    k_rest = trip + int(np.ceil(t_rest * 1e9 / period_ns))
    assert all(not np.any(r.qd_ref) for r in trace[k_rest:]), "reference at rest by v / a"
    k_settled = trip + int(np.ceil(STOP_SETTLE_S * 1e9 / period_ns))
    assert max(np.abs(r.qd).max() for r in trace[k_settled:]) < REST_SPEED
    assert server.counters.watchdog == 1


def _trip_after_ns(server) -> int:
    """When the stop begins after the start of the newest applied setpoint's tick [ns]: at the
    first tick boundary more than the watchdog timeout W after it, (floor(W / P) + 1) P."""
    return (server.watchdog_ns // server.period_ns + 1) * server.period_ns


@pytest.mark.parametrize("watchdog_ms", [50.0, 55.0, 10.0])
def test_watchdog_trips_at_the_documented_tick(watchdog_ms) -> None:
    """Lock-step, exact: the setpoints after the 10th are lost (a gap); the stop begins at the
    tick that starts (floor(W / P) + 1) P after the 10th one's tick began, not a tick earlier."""
    v = np.deg2rad([18.7, 0.0, 0.0, 0.0])
    with (
        running_server(lockstep=True, home=HOME, watchdog_s=watchdog_ms / 1e3) as server,
        LinkClient(server.url, KEY) as link,
    ):
        link.open(100.0)
        for k in range(1, 11):
            link.send_setpoint(*_ramp(k, v))
        link.seq += 30
        seq, _ = link.send_setpoint(*_ramp(41, v))
        assert _reply(link, seq).refusal == Refusal.LATCHED
        trace = list(server.trace)
    last = next(r for r in reversed(trace) if r.applied_seq == 10)
    trip = _trip_index(trace)
    start_ns = trace[trip].t_sim_ns - server.period_ns
    assert start_ns - (last.t_sim_ns - server.period_ns) == _trip_after_ns(server)
    assert not any(r.flags & StateFlag.WATCHDOG for r in trace[:trip])
    assert server.counters.watchdog == 1


@pytest.mark.parametrize("watchdog_ms", [50.0, 55.0, 10.0])
def test_a_setpoint_due_in_the_trip_tick_does_not_rescue_it(watchdog_ms) -> None:
    """Lock-step: after the 10th setpoint, the next one sent is due in the trip tick itself: the
    watchdog trips there all the same, and that setpoint is answered LATCHED."""
    with (
        running_server(lockstep=True, home=HOME, watchdog_s=watchdog_ms / 1e3) as server,
        LinkClient(server.url, KEY) as link,
    ):
        link.open(100.0)
        _hold(link, 10)
        link.seq += _trip_after_ns(server) // server.period_ns - 1
        seq, _ = link.send_setpoint(HOME, np.zeros(4))
        state = _reply(link, seq)
        trace = list(server.trace)
    assert state.refusal == Refusal.LATCHED and state.flags & StateFlag.WATCHDOG
    trip = trace[_trip_index(trace)]
    assert trip.applied_seq == 0 and trip.t_sim_ns == state.t_sim_ns, "the trip is its tick"
    assert server.counters.applied == 10 and server.counters.watchdog == 1


def test_hello_while_the_arm_stops_in_lockstep_runs_the_stop_first() -> None:
    """Lock-step: a HELLO after a refusal in motion (the stop not yet run: lock-step advances
    with setpoints) runs the stop to rest, then opens the session: its ACK's q is where the
    reference rests, and a setpoint there is taken."""
    v = np.deg2rad([60.0, 0.0, 0.0, 0.0])
    with _lockstep_session(watchdog_s=MAX_WATCHDOG_S) as (server, link):
        seq = _refused_in_motion(link, v, 30, np.nan)
        assert _reply(link, seq).refusal == Refusal.NOT_FINITE
        assert np.abs(server.trace[-1].qd_ref).max() > np.deg2rad(10.0), "still moving"
        ack = link.open(100.0)
        rest = server.trace[-1]
        assert not np.any(rest.qd_ref) and rest.flags & StateFlag.HOLDING
        np.testing.assert_array_equal(ack.q, rest.q_ref)
        seq, _ = link.send_setpoint(np.array(ack.q), np.zeros(4))
        assert _reply(link, seq).refusal == Refusal.NONE


def test_hello_from_the_sessions_address_in_motion_stops_it_and_is_refused_stopping() -> None:
    """Real time: a HELLO from the streaming client's own address, mid-motion, is answered
    STOPPING and stops the session it would replace (STOPPED, prompt); the client's retry
    opens a new session once the reference holds."""
    v = np.deg2rad([60.0, 0.0, 0.0, 0.0])
    with _real_time_session() as (server, link):
        _stream(link, [_ramp(k, v) for k in range(1, 41)])
        old = server.session
        link.send_raw(_hello_bytes(31337))  # as a client restarted at the same address would
        end = time.monotonic() + WAIT_S
        answer = None
        while answer is None and time.monotonic() < end:
            answer = next((p for p in link._read(0.05) if isinstance(p, Ack)), None)
        assert answer is not None and answer.nonce == 31337
        assert (answer.status, answer.header.session) == (AckStatus.STOPPING, 0)
        assert int(StateFlag.STOPPED) in old.latches
        link.open(100.0)
        assert server.session is not old and server.session.id == link.session
        trace = [r for r in server.trace if r.session == old.id]
    stopped = [r for r in trace if r.flags & StateFlag.STOPPED]
    assert stopped and not any(r.applied_seq for r in stopped), "no setpoint after the HELLO"
    assert stopped[-1].flags & StateFlag.HOLDING


def _trip_index(trace: list) -> int:
    return next(i for i, r in enumerate(trace) if r.flags & StateFlag.WATCHDOG)


def _trip(server):
    trace = list(server.trace)
    return next((r for r in trace if r.flags & StateFlag.WATCHDOG), None)


def test_listening_client_sees_the_watchdog_and_is_latched() -> None:
    """After a trip, the client's next setpoint, whatever its number (here: the next one, long
    past its tick), is answered LATCHED."""
    with running_server(lockstep=False, home=HOME) as server, LinkClient(server.url, KEY) as link:
        link.open(100.0)
        for _ in range(20):
            link.send_setpoint(HOME, np.zeros(4))
            time.sleep(0.01)
        seen: list = []
        end = time.monotonic() + 0.5  # stop sending, keep listening
        while time.monotonic() < end:
            seen.extend(s for _, s in link.receive(0.05))
        tripped = [s for s in seen if s.flags & StateFlag.WATCHDOG]
        assert tripped, "unsolicited states report the watchdog"
        assert not tripped[-1].flags & StateFlag.ACTIVE
        seq, _ = link.send_setpoint(HOME, np.zeros(4))
        state = _reply(link, seq)
        assert state is not None and state.refusal == Refusal.LATCHED
        assert state.applied_seq < seq
        link.open(100.0)  # a new session moves again
        assert _hold(link, 3).flags & StateFlag.ACTIVE


def test_late_setpoint_is_dropped_in_real_time() -> None:
    """A setpoint that arrives after its period began is late: dropped, counted, not answered;
    the stream goes on with the setpoints that are on time."""
    with (
        running_server(lockstep=False, home=HOME, watchdog_s=SCHEDULER_WATCHDOG_S) as server,
        LinkClient(server.url, KEY) as link,
    ):
        link.open(100.0)
        period_s = server.period_ns / 1e9
        t0 = time.monotonic()
        for k in range(5):  # on schedule: setpoint k is due k periods after the first
            link.send_setpoint(HOME, np.zeros(4))
            time.sleep(max(0.0, t0 + (k + 1) * period_s - time.monotonic()))
        late_seq = link.seq + 1
        behind = server.buffer_ns / 1e9 + 5 * period_s
        time.sleep(max(0.0, t0 + 5 * period_s + behind - time.monotonic()))
        link.seq = late_seq - 1
        link.send_setpoint(HOME, np.zeros(4))  # due 5 periods ago, plus the buffer
        assert wait_for(lambda: server.counters.late == 1)
        link.seq = late_seq + round(behind / period_s) + 2  # back on schedule
        answered = set()
        for _ in range(5):
            seq, _ = link.send_setpoint(HOME, np.zeros(4))
            end = time.monotonic() + WAIT_S
            while seq not in answered and time.monotonic() < end:
                answered |= {s.ack_seq for _, s in link.receive(0.01) if s.flags & StateFlag.REPLY}
            assert seq in answered
        assert late_seq not in answered, "a late setpoint is not answered"
        assert server.counters.late == 1 and server.counters.watchdog == 0


def test_stop_latches_until_a_new_session() -> None:
    with running_server(lockstep=True, home=HOME) as server, LinkClient(server.url, KEY) as link:
        link.open(100.0)
        _hold(link, 3)
        seq = link.send_stop()
        state = _reply(link, seq)
        assert state is not None and state.flags & StateFlag.STOPPED
        seq, _ = link.send_setpoint(HOME, np.zeros(4))
        assert _reply(link, seq).refusal == Refusal.LATCHED
        link.open(100.0)
        assert _hold(link, 1).refusal_joint == NO_JOINT


def test_session_refusals() -> None:
    with running_server(lockstep=True, home=HOME) as server, LinkClient(server.url, KEY) as a:
        with (
            LinkClient(server.url, KEY, timeout_s=0.3) as b,
            pytest.raises(LinkError, match="100 Hz, not 200 Hz"),
        ):
            b.open(200.0)
        a.open(100.0)
        _hold(a, 2, HOME)
        with (
            LinkClient(server.url, KEY, timeout_s=0.3) as b,
            pytest.raises(LinkError, match="BUSY"),
        ):
            b.open(100.0)


def test_server_survives_a_fuzzed_stream() -> None:
    """Thousands of random and mutated datagrams (seeded): each is counted once as malformed or
    unauthenticated, nothing moves, and a valid session is answered afterwards."""
    rng = np.random.default_rng(20240611)
    with running_server(lockstep=True, home=HOME) as server, LinkClient(server.url, KEY) as link:
        valid = [_setpoint_bytes(link, 1, HOME),
                 encode(Hello(Header(PacketType.HELLO, 0, 0, 1), 5, 100.0), KEY)]  # fmt: skip
        n_random, n_mutated = 3000, 1000
        packets = [rng.bytes(int(n)) for n in rng.integers(0, 300, n_random)]
        for _ in range(n_mutated):
            data = bytearray(valid[int(rng.integers(len(valid)))])
            for pos in rng.integers(0, len(data), int(rng.integers(1, 4))):
                data[pos] ^= int(rng.integers(1, 256))
            packets.append(bytes(data))
        sizes = set(SIZES.values())
        for i, data in enumerate(packets):
            link.send_raw(data)
            if i % 200 == 199:  # let the server keep up (no kernel drops)
                done = i + 1
                assert wait_for(lambda d=done: _dropped(server) >= d), _dropped(server)
        assert wait_for(lambda: _dropped(server) == len(packets)), _dropped(server)
        assert any(len(p) in sizes for p in packets)
        assert server.counters.applied == 0 and server.session is None
        link.open(100.0)
        assert _hold(link, 3).flags & StateFlag.ACTIVE


def _dropped(server) -> int:
    return server.counters.malformed + server.counters.bad_auth


def _hello_bytes(nonce: int, rate_hz: float = 100.0, *, version: int = VERSION,
                 joints: int = 4) -> bytes:  # fmt: skip
    """An authentic HELLO, with another version byte or joint count when asked."""
    data = bytearray(encode(Hello(Header(PacketType.HELLO, 0, 0, 1), nonce, rate_hz), KEY))
    data[4], data[6] = version, joints
    body = bytes(data[:-TAG_SIZE])
    return body + tag(KEY, body)


def _raw_answer(server, data: bytes) -> bytes:
    """The server's answer to one datagram, as bytes."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.settimeout(WAIT_S)
        sock.sendto(data, server.address)
        return sock.recv(4096)


def test_ack_carries_the_limits_and_seq_1() -> None:
    with running_server(lockstep=True, home=HOME) as server, LinkClient(server.url, KEY) as link:
        ack = link.open(100.0)
        rom = server.robot.model.rom
        assert ack.header.seq == 1
        for name, expected in (("q_min", rom.q_min), ("q_max", rom.q_max), ("v_max", rom.v_max),
                               ("stop_decel", server.stop_deceleration)):  # fmt: skip
            np.testing.assert_array_equal(getattr(ack, name), expected, err_msg=name)
        assert (ack.q_atol, ack.v_rtol) == (ROM_ATOL, LIMIT_RTOL)


@pytest.mark.parametrize(
    ("version", "joints", "rate", "status"),
    [
        (VERSION, 4, 200.0, AckStatus.BAD_RATE),
        (VERSION, 3, 100.0, AckStatus.BAD_JOINTS),
        (1, 4, 100.0, AckStatus.BAD_VERSION),
    ],
)
def test_refused_hello_is_answered_with_its_nonce_and_seq_1(version, joints, rate, status) -> None:
    with running_server(lockstep=True) as server:
        data = _raw_answer(server, _hello_bytes(4242, rate, version=version, joints=joints))
    ack = decode(data, KEY)
    assert (ack.status, ack.nonce, ack.header.seq, ack.header.session) == (status, 4242, 1, 0)
    assert server.session is None


def test_client_names_a_robot_of_another_version() -> None:
    """An ACK of another protocol version (what every version shares: magic, type, nonce at 32,
    status at 48, tag last) is recognised, not taken for silence."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as robot:
        robot.bind((LOOPBACK, 0))
        robot.settimeout(WAIT_S)

        def answer() -> None:
            hello, peer = robot.recvfrom(4096)
            ack = bytearray(SIZES[PacketType.ACK] + 8)  # a longer ACK of a future version
            ack[0:6] = MAGIC + bytes([VERSION + 1, PacketType.ACK])
            ack[32:40], ack[48:50] = hello[32:40], int(AckStatus.BAD_VERSION).to_bytes(2, "little")
            body = bytes(ack[:-TAG_SIZE])
            robot.sendto(body + tag(KEY, body), peer)

        thread = threading.Thread(target=answer, daemon=True)
        thread.start()
        url = f"udp://{LOOPBACK}:{robot.getsockname()[1]}"
        with LinkClient(url, KEY) as link, pytest.raises(LinkError, match=f"version {VERSION + 1}"):
            link.open(100.0)
        thread.join(WAIT_S)


def test_states_queued_behind_the_ack_belong_to_the_session() -> None:
    """A client slow to read its ACK finds the session's first (unsolicited) states queued
    behind it: they are the session's, not invalid. A robot that answers the HELLO with the ACK
    and five states at once stands for the real one at 1 kHz under load."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as robot:
        robot.bind((LOOPBACK, 0))
        robot.settimeout(WAIT_S)

        def answer() -> None:
            hello, peer = robot.recvfrom(4096)
            nonce = decode(hello, KEY).nonce
            zero, counters = (0.0,) * 4, (0,) * 7
            ack = Ack(Header(PacketType.ACK, 77, 1, 1), nonce, 100.0, AckStatus.OK, 0, 50_000_000,
                      10_000_000, zero, zero, zero, zero, zero, ROM_ATOL, LIMIT_RTOL,
                      counters)  # fmt: skip
            active = int(StateFlag.ACTIVE)
            states = [State(Header(PacketType.STATE, 77, k, 1), 0, 0, 0, k, 0, zero, zero, zero,
                            active, 0, NO_JOINT, counters, 0) for k in range(2, 7)]  # fmt: skip
            packets = [encode(p, KEY) for p in [ack, *states]]
            for data in packets:
                robot.sendto(data, peer)

        thread = threading.Thread(target=answer, daemon=True)
        thread.start()
        url = f"udp://{LOOPBACK}:{robot.getsockname()[1]}"
        with LinkClient(url, KEY) as link:
            link.open(100.0)
            thread.join(WAIT_S)
            states = link.receive(0.5)
            assert [s.header.seq for _, s in states] == [2, 3, 4, 5, 6]
            assert link.invalid == 0


def test_rate_tolerance_is_the_documented_one() -> None:
    with running_server(lockstep=True) as server:
        ok = decode(_raw_answer(server, _hello_bytes(1, 100.0 * (1 + 0.5 * RATE_RTOL))), KEY)
        bad = decode(_raw_answer(server, _hello_bytes(2, 100.0 * (1 + 2 * RATE_RTOL))), KEY)
    assert (ok.status, bad.status) == (AckStatus.OK, AckStatus.BAD_RATE)


def test_session_rx_counts_each_setpoint_once() -> None:
    """Replayed copies are not received setpoints: session_rx never exceeds what was sent."""
    with running_server(lockstep=True, home=HOME) as server, LinkClient(server.url, KEY) as link:
        link.open(100.0)
        copies = [_setpoint_bytes(link, k, HOME) for k in range(1, 6)]
        for data in copies + copies[2:]:
            link.send_raw(data)
        assert wait_for(lambda: server.counters.replayed == 3)
        link.seq = len(copies)
        state = _hold(link, 1)
    assert state.session_rx == 6 and server.counters.applied == 6


def test_serve_logs_sessions_refusal_bursts_and_watchdog_trips(caplog) -> None:
    with (
        caplog.at_level(logging.INFO, logger=events.__name__),
        running_server(lockstep=True, home=HOME) as server,
        LinkClient(server.url, KEY) as link,
    ):
        with LinkClient(server.url, KEY, timeout_s=0.3) as other, pytest.raises(LinkError):
            other.open(200.0)  # retried HELLOs with the wrong rate: one line
        with LinkClient(server.url, KEY, timeout_s=0.3) as other, pytest.raises(LinkError):
            other.open(100.0002)  # outside 1e-6: named with every digit
        link.open(100.0)
        _hold(link, 3)
        link.seq += 10  # a gap beyond the 50 ms watchdog
        _hold(link, 1)
        link.open(100.0)
        _hold(link, 2)
        link.send_setpoint(np.full(4, np.nan), np.zeros(4))
        _hold(link, 20)  # refused LATCHED, one burst
        _reply(link, link.send_stop())
    lines = [r.getMessage() for r in caplog.records if r.name == events.__name__]
    text = "\n".join(lines)
    assert len([ln for ln in lines if "refused: BAD_RATE" in ln]) == 2, text
    assert any("asked for 100.0002 Hz, the robot streams at 100 Hz" in ln for ln in lines), text
    assert len([ln for ln in lines if " opened by 127.0.0.1:" in ln]) == 2, text
    assert any("watchdog tripped at t = 0.080 s, 60 ms after" in ln for ln in lines), text
    assert any("ended (replaced by a new session): 3 setpoints applied" in ln for ln in lines), text
    assert any("setpoint 3 refused: NOT_FINITE on J1 shoulder_hadd" in ln for ln in lines), text
    assert any("setpoints refused: 20 more in" in ln and "(LATCHED 20)" in ln for ln in lines), text
    assert any("ended (STOP): 2 setpoints applied, 21 refused" in ln for ln in lines), text
    assert len(lines) <= 13, text
