"""Stream a plan to a robot over the link at a fixed rate and record what the encoders saw.

:func:`stream_plan` opens a session, moves the arm from where it is to the plan's first posture
(a rest-to-rest quintic no faster than :data:`APPROACH_SPEED`), holds it there for
:data:`DWELL_S`, streams the plan, holds its last posture for :data:`TAIL_S` and sends STOP. Each
setpoint k leaves at deadline t0 + k P on the monotonic clock (``time.monotonic_ns``): the client
sleeps in ``select`` (reading states as they come) until :data:`SPIN_S` before the deadline and
spins the rest, so a late wake-up does not accumulate; the achieved accuracy is measured and
reported (``link_jitter_ms``, ``link_send_late_p99_ms``; ``benchmarks/link_rate.py``).

The executed motion is the encoder record put back on the plan's grid: every state carries the
simulation time of its reading and the time the newest applied setpoint's segment began, so the
client knows when the robot's reference reached each setpoint; the median of those times less
the setpoints' plan times is the link's constant latency, removed before the comparison with the
plan (``docs/link.md``). The executed-motion metrics are the MuJoCo replay's, computed by the
replay's own code; the link statistics are added.
"""

from __future__ import annotations

import contextlib
import math
import secrets
import select
import socket
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.polynomial import polynomial as poly
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from trajbench.collector import paused_collector
from trajbench.curves import quintic_coefficients
from trajbench.errors import InputError, TrajbenchError
from trajbench.types import N_JOINTS, Trajectory
from trajbench.validate.link.keys import check_key
from trajbench.validate.link.protocol import (
    COUNTER_NAMES,
    SATURATED_SHIFT,
    VERSION,
    Ack,
    AckStatus,
    Header,
    Hello,
    PacketType,
    ProtocolError,
    SequenceGuard,
    Setpoint,
    State,
    StateFlag,
    Stop,
    check_rate,
    decode,
    encode,
    foreign_ack,
    parse_address,
    period_ns,
    rate_text,
    vector,
)
from trajbench.validate.link.service import resolve
from trajbench.validate.mujoco_model import ExoModel
from trajbench.validate.replay import ReplayResult, execution_result

TIMEOUT_S = 1.0
"""Default: give up when the robot has not answered for this long [s]."""

MAX_TIMEOUT_S = 600.0
"""Longest timeout accepted [s]."""

HELLO_RETRY_S = 0.1
"""Interval between HELLO retries while waiting for the ACK [s]."""

STOP_RETRY_S = 0.1
"""Interval between STOP retries while waiting for its reply [s]."""

RECEIVE_BUFFER = 1 << 20
"""Socket receive buffer requested [bytes] (at 1 kHz a stall of 100 ms queues 200 states)."""

SPIN_S = 0.0005
"""The client sleeps until this long before a deadline, then spins [s]."""

APPROACH_SPEED = float(np.deg2rad(30.0))
"""Peak joint speed of the approach to the plan's first posture [rad/s] (half the smallest
V_safe of the default profile)."""

APPROACH_MIN_S = 0.5
"""Shortest approach [s]."""

APPROACH_ATOL = 1e-4
"""No approach when every joint is this close to the plan's first posture [rad]."""

DWELL_S = 0.3
"""Hold at the plan's first posture before it starts [s] (the pneumatic arm settles)."""

TAIL_S = 0.3
"""Hold at the plan's last posture after it ends [s] (feedback past the plan's end)."""

QUINTIC_PEAK = 1.875
"""Peak speed of a rest-to-rest quintic over its mean speed (15/8)."""

UINT32 = 1 << 32


class LinkError(TrajbenchError):
    """The link failed: no answer, the session was refused, or too little feedback came back."""


@dataclass(frozen=True)
class _ForeignAck:
    """An authentic ACK of another protocol version (what every version shares of it)."""

    version: int
    nonce: int
    status: int


class LinkClient:
    """One client end of the link: a connected UDP socket and a session.

    Args:
        address: ``udp://HOST:PORT`` of the robot.
        key: the shared key.
        timeout_s: how long :meth:`open` waits for an ACK [s].

    Raises:
        InputError: a bad or unresolvable address, a short or trivial key, a timeout that is not
            a finite time in (0, :data:`MAX_TIMEOUT_S`].
    """

    def __init__(self, address: str, key: bytes, *, timeout_s: float = TIMEOUT_S) -> None:
        check_key(key)
        if not (math.isfinite(timeout_s) and 0 < timeout_s <= MAX_TIMEOUT_S):
            raise InputError(
                f"the timeout must be a time in (0, {MAX_TIMEOUT_S:g}] s, got {timeout_s!r} s",
                field="timeout-s",
                value=timeout_s,
            )
        self.address = address
        host, port = parse_address(address)
        family, peer = resolve(host, port, "address")
        self._sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            self._sock.connect(peer)
        except OSError as exc:
            self._sock.close()
            raise InputError(
                f"cannot send to {address}: {exc.strerror or exc}", field="address", value=address
            ) from None
        with contextlib.suppress(OSError):  # room for the states of a descheduled moment
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
        self._sock.setblocking(False)
        self._key = key
        self.timeout_s = timeout_s
        self.session = 0
        self.seq = 0
        self.ack: Ack | None = None
        self.invalid = 0
        """States dropped by the client: bad tag, malformed, other session, stale or replayed."""
        self._guard = SequenceGuard()

    def __enter__(self) -> LinkClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the socket."""
        self._sock.close()

    def send_raw(self, data: bytes) -> None:
        """Send bytes as they are (tests, fuzzing)."""
        with contextlib.suppress(OSError):  # ICMP port unreachable: the robot is not up (yet)
            self._sock.send(data)

    def open(self, rate_hz: float) -> Ack:
        """HELLO until an ACK comes; the session is then open.

        One nonce, the same HELLO sent again every :data:`HELLO_RETRY_S` until an ACK echoes it
        (the robot answers every copy with the same ACK, so a retry that crosses the ACK is the
        same session); after a STOPPING answer (the arm is still stopping) a fresh nonce,
        :data:`HELLO_RETRY_S` later.

        Raises:
            InputError: a rate outside 100-1000 Hz.
            LinkError: no ACK within ``timeout_s``, or the robot refused the session.
        """
        rate_hz = check_rate(rate_hz)
        end = time.monotonic() + self.timeout_s
        stopping = False
        while time.monotonic() < end:
            nonce = secrets.randbits(64) or 1  # unpredictable: not a seeded choice
            header = Header(PacketType.HELLO, 0, 0, time.monotonic_ns())
            ack = self._ack_of(encode(Hello(header, nonce, rate_hz), self._key), nonce, end)
            if ack is None:
                break
            if ack.status is not AckStatus.STOPPING:
                return self._opened(ack, rate_hz)
            stopping = True
            time.sleep(max(0.0, min(HELLO_RETRY_S, end - time.monotonic())))
        if stopping:
            raise LinkError(
                f"the robot at {self.address} was still stopping its arm after "
                f"{self.timeout_s:g} s (STOPPING): try again when it holds"
            )
        raise LinkError(
            f"no answer from the robot at {self.address} within {self.timeout_s:g} s (a wrong key "
            "looks the same as no robot: the robot drops what it cannot authenticate, silently)"
        )

    def _ack_of(self, hello: bytes, nonce: int, end: float) -> Ack | None:
        """Send ``hello`` every :data:`HELLO_RETRY_S` until an ACK echoing ``nonce`` comes
        (None: none by ``end``, monotonic seconds)."""
        while time.monotonic() < end:
            self.send_raw(hello)
            retry = min(end, time.monotonic() + HELLO_RETRY_S)
            while (left := retry - time.monotonic()) > 0:
                for packet in self._read(left):
                    if isinstance(packet, Ack) and packet.nonce == nonce:
                        return packet
                    if isinstance(packet, _ForeignAck) and packet.nonce == nonce:
                        raise LinkError(
                            f"the robot at {self.address} speaks link protocol version "
                            f"{packet.version}; this client speaks version {VERSION}"
                        )
        return None

    def _opened(self, ack: Ack, rate_hz: float) -> Ack:
        if ack.status is AckStatus.BAD_RATE:
            raise LinkError(
                f"the robot at {self.address} streams at {rate_text(ack.rate_hz)} Hz, not "
                f"{rate_text(rate_hz)} Hz: stream at its rate (rate_hz={rate_text(ack.rate_hz)}) "
                f"or serve with --rate {rate_text(rate_hz)}"
            )
        if ack.status is not AckStatus.OK:
            why = {
                AckStatus.BUSY: "another client's session is alive",
                AckStatus.BAD_JOINTS: "it has another number of joints",
                AckStatus.BAD_VERSION: f"it speaks link protocol version {ack.header.version}",
            }.get(ack.status, "")
            raise LinkError(
                f"the robot at {self.address} refused the session: {ack.status.name}"
                + (f" ({why})" if why else "")
            )
        self.ack, self.session, self.seq = ack, ack.header.session, 0  # a session starts at 1
        self._guard = SequenceGuard()
        self._guard.fresh(ack.header.seq)
        return ack

    def send_setpoint(self, q: NDArray, qd: NDArray) -> tuple[int, int]:
        """Send the next setpoint; returns its sequence number and timestamp [ns].

        Args:
            q: joint angles [rad], shape (4,).
            qd: joint velocities [rad/s], shape (4,).
        """
        self.seq += 1
        t_ns = time.monotonic_ns()
        header = Header(PacketType.SETPOINT, self.session, self.seq, t_ns)
        self.send_raw(encode(Setpoint(header, vector(q), vector(qd)), self._key))
        return self.seq, t_ns

    def send_stop(self) -> int:
        """Send STOP; returns its sequence number."""
        self.seq += 1
        header = Header(PacketType.STOP, self.session, self.seq, time.monotonic_ns())
        self.send_raw(encode(Stop(header), self._key))
        return self.seq

    def _read(self, timeout_s: float) -> list:
        """Authentic packets that arrive within ``timeout_s`` (all that are queued after the
        first, up to an ACK), each a (receipt ns, packet) pair for states and the packet for
        ACKs."""
        out: list = []
        try:
            ready, _, _ = select.select([self._sock], [], [], max(0.0, timeout_s))
        except ValueError:  # the socket was closed
            return out
        if not ready:
            return out
        while True:
            try:
                data = self._sock.recv(4096)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:  # port unreachable: nobody listens yet
                return out
            recv_ns = time.monotonic_ns()
            try:
                packet = decode(data, self._key)
            except ProtocolError:
                foreign = foreign_ack(data, self._key)
                if foreign is not None:
                    out.append(_ForeignAck(*foreign))
                else:
                    self.invalid += 1
                continue
            if isinstance(packet, Ack):
                out.append(packet)
                return out  # the states behind it are of the session it opens: read them then
            elif isinstance(packet, State):
                if packet.header.session != self.session or not self._guard.fresh(
                    packet.header.seq
                ):
                    self.invalid += 1
                    continue
                out.append((recv_ns, packet))
            else:
                self.invalid += 1

    def receive(self, timeout_s: float = 0.0) -> list[tuple[int, State]]:
        """Valid states of this session arriving within ``timeout_s`` [s] (0: what is queued),
        each with its receipt time on the monotonic clock [ns]."""
        return [p for p in self._read(timeout_s) if isinstance(p, tuple)]


@dataclass(frozen=True)
class Feedback:
    """Every valid state the client received, in the server's order.

    Attributes:
        t_recv_ns: receipt times on the client's monotonic clock [ns], shape (R,).
        t_sim: simulation time of each reading since the session started [s], shape (R,).
        q: joint angles [rad], shape (R, 4).
        qd: joint velocities [rad/s], shape (R, 4).
        torque: drive torques [N m], shape (R, 4).
        flags: :class:`~trajbench.validate.link.protocol.StateFlag` bits, shape (R,).
        states: the packets themselves.
    """

    t_recv_ns: NDArray
    t_sim: NDArray
    q: NDArray
    qd: NDArray
    torque: NDArray
    flags: NDArray
    states: tuple[State, ...]

    @classmethod
    def of(cls, received: list[tuple[int, State]]) -> Feedback:
        """Arrays from (receipt ns, state) pairs."""
        states = tuple(s for _, s in received)
        shape = (len(states), N_JOINTS)
        return cls(
            np.array([t for t, _ in received], dtype=np.int64),
            np.array([s.t_sim_ns for s in states], dtype=float) / 1e9,
            np.array([s.q for s in states], dtype=float).reshape(shape),
            np.array([s.qd for s in states], dtype=float).reshape(shape),
            np.array([s.torque for s in states], dtype=float).reshape(shape),
            np.array([s.flags for s in states], dtype=np.int64),
            states,
        )

    def any_flag(self, flag: StateFlag) -> bool:
        """True when some state had ``flag``."""
        return bool(np.any(self.flags & int(flag)))


@dataclass(frozen=True)
class LinkStats:
    """What the link did during one stream (rows named ``link_*``, joint ``"all"``).

    Attributes:
        rate_hz: nominal stream rate [Hz].
        sent: setpoints sent (approach, dwell, plan and tail).
        acked: setpoints the robot answered.
        lost: sent - acked (lost either way, or dropped by the robot).
        lost_up: setpoints that never reached the robot authenticated (sent - its count).
        lost_down: states the robot sent that the client did not receive.
        states_sent: states the robot sent in the session (up to the last one received).
        slow_answers: answers that came more than one period after their setpoint left.
        rtt_ms: round-trip times of the answered setpoints [ms], shape (acked,).
        send_intervals_ms: intervals between consecutive sends [ms], shape (sent - 1,).
        send_late_ms: how long after its deadline each setpoint left [ms], shape (sent,).
        server: the robot's counter increments over the session (:data:`COUNTER_NAMES`).
        client_invalid: states the client dropped (bad tag, stale, other session).
    """

    rate_hz: float
    sent: int
    acked: int
    lost: int
    lost_up: int
    lost_down: int
    states_sent: int
    slow_answers: int
    rtt_ms: NDArray
    send_intervals_ms: NDArray
    send_late_ms: NDArray
    server: dict[str, int]
    client_invalid: int

    @property
    def achieved_rate_hz(self) -> float:
        """Setpoints per second between the first and the last send [Hz]."""
        total = float(np.sum(self.send_intervals_ms)) / 1e3
        return (self.sent - 1) / total if total > 0 else float("nan")

    @property
    def jitter_ms(self) -> float:
        """Standard deviation of the send intervals [ms]: of their deviations from the period."""
        return float(np.std(self.send_intervals_ms)) if self.send_intervals_ms.size else 0.0

    @property
    def rejected(self) -> int:
        """Packets the robot dropped or refused during the session: malformed, bad tag,
        replayed or stale, late, and refused setpoints (server-wide counters)."""
        s = self.server
        return s["malformed"] + s["bad_auth"] + s["replayed"] + s["late"] + s["refused"]

    def values(self) -> dict[str, float]:
        """Every statistic by its stored name (``link_*``)."""

        def pct(a: NDArray, p: float) -> float:
            return float(np.percentile(a, p)) if a.size else float("nan")

        return {
            "link_rate_hz": self.rate_hz,
            "link_achieved_rate_hz": self.achieved_rate_hz,
            "link_sent": float(self.sent),
            "link_acked": float(self.acked),
            "link_lost": float(self.lost),
            "link_loss_rate": self.lost / self.sent if self.sent else float("nan"),
            "link_lost_up": float(self.lost_up),
            "link_loss_up_rate": self.lost_up / self.sent if self.sent else float("nan"),
            "link_lost_down": float(self.lost_down),
            "link_loss_down_rate": (
                self.lost_down / self.states_sent if self.states_sent else float("nan")
            ),
            "link_late": float(self.server["late"]),
            "link_rtt_over_period": float(self.slow_answers),
            "link_rtt_p50_ms": pct(self.rtt_ms, 50),
            "link_rtt_p99_ms": pct(self.rtt_ms, 99),
            "link_rtt_max_ms": float(self.rtt_ms.max()) if self.rtt_ms.size else float("nan"),
            "link_jitter_ms": self.jitter_ms,
            "link_send_late_p50_ms": pct(self.send_late_ms, 50),
            "link_send_late_p99_ms": pct(self.send_late_ms, 99),
            "link_rejected": float(self.rejected),
            "link_refused": float(self.server["refused"]),
            "link_watchdog": float(self.server["watchdog"]),
            "link_rx_malformed": float(self.server["malformed"]),
            "link_rx_bad_auth": float(self.server["bad_auth"]),
            "link_rx_replayed": float(self.server["replayed"]),
            "link_client_invalid": float(self.client_invalid),
        }

    def rows(self) -> list[tuple[str, str, float]]:
        """Long-form rows ``("all", name, value)``."""
        return [("all", name, value) for name, value in self.values().items()]


@dataclass(frozen=True)
class LinkResult:
    """The executed motion of one plan over the link, its metrics and the link's statistics.

    Attributes:
        motion: the executed motion and the replay's metrics of it (``mode="link"``).
        stats: the link statistics.
        feedback: every state received.
    """

    motion: ReplayResult
    stats: LinkStats
    feedback: Feedback

    @property
    def executed(self) -> Trajectory:
        """Encoder angles on the plan's grid (the plan's dt and N)."""
        return self.motion.executed

    @property
    def error(self) -> NDArray:
        """Tracking error executed - planned [rad], shape (N, 4)."""
        return self.motion.error

    @property
    def ok(self) -> bool:
        """True when the robot neither refused a setpoint nor tripped its watchdog, and MuJoCo
        raised no warning."""
        return (
            self.motion.ok
            and not self.stats.server["refused"]
            and not self.stats.server["watchdog"]
        )

    def rows(self) -> list[tuple[str, str, float]]:
        """The replay's ``exec_*`` rows of the executed motion, then the ``link_*`` rows."""
        return self.motion.rows() + self.stats.rows()

    def series(self) -> dict[str, NDArray]:
        """``tracking_error`` [rad], ``torque`` [N m], ``power`` [W], each (N, 4), plan grid."""
        return self.motion.series()


@dataclass(frozen=True)
class _Stream:
    q: NDArray  # (S, 4)
    qd: NDArray  # (S, 4)
    plan_start: int  # stream index of the plan's first sample


def approach(q_from: NDArray, q_to: NDArray, period: float) -> tuple[NDArray, NDArray]:
    """A rest-to-rest quintic from ``q_from`` to ``q_to``, sampled every ``period`` after the
    start (the last sample is ``q_to``).

    Its duration is the longer of :data:`APPROACH_MIN_S` and the time at which the farthest joint
    peaks at :data:`APPROACH_SPEED`, in whole periods; no samples when every joint is within
    :data:`APPROACH_ATOL`.

    Args:
        q_from: joint angles at the start [rad], shape (4,).
        q_to: joint angles at the end [rad], shape (4,).
        period: sample period [s].

    Returns:
        Joint angles [rad] and velocities [rad/s], each shape (A, 4).
    """
    dist = float(np.abs(q_to - q_from).max())
    if dist < APPROACH_ATOL:
        return np.empty((0, N_JOINTS)), np.empty((0, N_JOINTS))
    n = math.ceil(max(APPROACH_MIN_S, QUINTIC_PEAK * dist / APPROACH_SPEED) / period - 1e-9)
    zero = np.zeros(N_JOINTS)
    c = quintic_coefficients(q_from, zero, zero, q_to, zero, zero, n * period)
    tau = np.arange(1, n + 1) * period
    return poly.polyval(tau, c).T, poly.polyval(tau, poly.polyder(c, axis=0)).T


def setpoints(trajectory: Trajectory, per_sample: int) -> tuple[NDArray, NDArray]:
    """The plan at the stream rate: positions and velocities of the not-a-knot cubic spline
    through its samples (the interpolant of :meth:`~trajbench.types.Trajectory.at`).

    Its acceleration is continuous, so the robot's period-by-period feed-forward, which cannot
    look ahead, sees no steps; the finite-difference velocities with their cubic Hermite
    interpolant (the replay's reference) have an acceleration step at every sample, and tracked
    a 1 s plan 5 times worse at 100 Hz, 6 times worse at 500 Hz (``docs/link.md``).

    Args:
        trajectory: the plan (angles [rad], shape (N, 4)).
        per_sample: setpoints per plan sample (stream rate times dt).

    Returns:
        Joint angles [rad] and velocities [rad/s], each shape ((N - 1) * per_sample + 1, 4); every
        per_sample-th angle is a plan sample.
    """
    spline = CubicSpline(trajectory.t, trajectory.q, axis=0)
    t = np.arange((trajectory.n_samples - 1) * per_sample + 1) * (trajectory.dt / per_sample)
    return spline(t), spline(t, 1)


def _stream(start: NDArray, q: NDArray, qd: NDArray, period: float) -> _Stream:
    aq, aqd = approach(start, q[0], period)
    dwell = np.tile(q[0], (round(DWELL_S / period), 1))
    tail = np.tile(q[-1], (round(TAIL_S / period), 1))
    parts_q = [aq, dwell, q, tail]
    parts_qd = [aqd, np.zeros_like(dwell), qd, np.zeros_like(tail)]
    return _Stream(np.concatenate(parts_q), np.concatenate(parts_qd), len(aq) + len(dwell))


def _wait_until(link: LinkClient, deadline_ns: int, received: list) -> None:
    """Sleep in select (reading states) until SPIN_S before the deadline, then spin (polling)."""
    spin_ns = round(SPIN_S * 1e9)
    while (left := deadline_ns - time.monotonic_ns()) > spin_ns:
        received.extend(link.receive((left - spin_ns) / 1e9))
    while time.monotonic_ns() < deadline_ns:
        received.extend(link.receive(0.0))


def stream_plan(
    trajectory: Trajectory,
    address: str,
    *,
    key: bytes,
    rate_hz: float | None = None,
    timeout_s: float = TIMEOUT_S,
    model: ExoModel | None = None,
) -> LinkResult:
    """Stream a plan to the robot at ``address`` and measure what it executed.

    Args:
        trajectory: the plan (angles [rad], shape (N, 4), uniform dt [s]).
        address: ``udp://HOST:PORT`` of the robot (``trajbench robot serve``).
        key: the shared key (:func:`~trajbench.validate.link.keys.load_key`).
        rate_hz: stream rate [Hz], 100-1000, a whole multiple of 1/dt (the plan is resampled by
            :func:`setpoints`); None streams at 1/dt. It must be the robot's.
        timeout_s: give up when the robot has not answered for this long [s].
        model: the robot model whose range of motion and V_max the ``exec_*_violations``
            metrics use; None is the default profile's.

    Returns:
        The executed motion, its metrics and the link statistics.

    Raises:
        InputError: a bad address, key or rate.
        LinkError: no answer, a refused session, or too little feedback to cover the plan.
    """
    rate = check_rate(rate_hz if rate_hz is not None else 1.0 / trajectory.dt)
    per_sample = round(trajectory.dt * rate)
    if per_sample < 1 or abs(per_sample / rate - trajectory.dt) > 1e-9 * trajectory.dt * rate:
        raise InputError(
            f"stream rate {rate:g} Hz is not a whole multiple of the plan's 1/dt = "
            f"{1 / trajectory.dt:g} Hz",
            field="rate",
            value=rate,
        )
    p_ns = period_ns(rate)
    q, qd = setpoints(trajectory, per_sample)
    with LinkClient(address, key, timeout_s=timeout_s) as link:
        ack = link.open(rate)
        stream = _stream(np.array(ack.q), q, qd, trajectory.dt / per_sample)
        received: list[tuple[int, State]] = []
        # The collector off while streaming: a full collection walks every state received so
        # far (tens of thousands at 1 kHz) and stalled the sender by up to 140 ms, beyond the
        # robot's watchdog. Streaming makes no reference cycles.
        with paused_collector():
            sends, deadlines = _send_all(link, stream, p_ns, received)
        _stop(link, received)
        invalid = link.invalid
    feedback = Feedback.of(received)
    seq0 = stream.plan_start + 1  # setpoint sequence numbers start at 1
    stats = _stats(ack, feedback, received, sends, deadlines, rate, p_ns, invalid)
    return _result_of(trajectory, feedback, stats, seq0, per_sample, p_ns, model, sends)


def _send_all(
    link: LinkClient, stream: _Stream, p_ns: int, received: list
) -> tuple[NDArray, NDArray]:
    """Send every setpoint at its deadline; the send times and deadlines [ns], shape (S,)."""
    n = stream.q.shape[0]
    sends = np.zeros(n, dtype=np.int64)
    t0 = time.monotonic_ns() + p_ns
    deadlines = t0 + np.arange(n, dtype=np.int64) * p_ns
    silence_ns = round(link.timeout_s * 1e9)
    last_heard = time.monotonic_ns()
    for k in range(n):
        before = len(received)
        _wait_until(link, int(deadlines[k]), received)
        _, sends[k] = link.send_setpoint(stream.q[k], stream.qd[k])
        if len(received) > before:
            last_heard = received[-1][0]
        elif sends[k] - last_heard > silence_ns:
            link.send_stop()
            raise LinkError(
                f"no state from the robot at {link.address} for {link.timeout_s} s after "
                f"{k + 1} of {n} setpoints; its watchdog stops the arm"
            )
    return sends, deadlines


def _stop(link: LinkClient, received: list) -> None:
    """STOP until its reply comes, then read states until the session's last one (STOPPED and
    HOLDING: every setpoint taken has run and the reference is at rest), or until the timeout
    passes."""
    end = time.monotonic() + link.timeout_s
    replied = False
    final = int(StateFlag.STOPPED | StateFlag.HOLDING)
    while time.monotonic() < end:
        if not replied:
            seq = link.send_stop()
        retry = min(end, time.monotonic() + STOP_RETRY_S)
        while (left := retry - time.monotonic()) > 0:
            got = link.receive(left)
            received.extend(got)
            replied = replied or any(s.ack_seq == seq and s.flags & StateFlag.REPLY for _, s in got)
            if replied and any(s.flags & final == final for _, s in got):
                return


def _stats(
    ack: Ack,
    feedback: Feedback,
    received: list[tuple[int, State]],
    sends: NDArray,
    deadlines: NDArray,
    rate: float,
    p_ns: int,
    invalid: int,
) -> LinkStats:
    n_sent = int(sends.size)
    answers: dict[int, int] = {}
    for recv_ns, s in received:
        if s.flags & StateFlag.REPLY and 1 <= s.ack_seq <= n_sent and s.ack_seq not in answers:
            answers[s.ack_seq] = recv_ns - s.t_echo_ns
    rtt = np.array(sorted(answers.values()), dtype=float) / 1e6
    states = feedback.states
    last = states[-1] if states else None
    first_seq = ack.header.seq
    states_sent = (max(s.header.seq for s in states) - first_seq) if states else 0
    counters_end = last.counters if last is not None else ack.counters
    server = {
        name: (end - start) % UINT32
        for name, start, end in zip(COUNTER_NAMES, ack.counters, counters_end, strict=True)
    }
    session_rx = max((s.session_rx for s in states), default=0)
    return LinkStats(
        rate_hz=rate,
        sent=n_sent,
        acked=len(answers),
        lost=n_sent - len(answers),
        lost_up=n_sent - session_rx,
        lost_down=max(0, states_sent - len(states)),
        states_sent=states_sent,
        slow_answers=int(np.sum(rtt > p_ns / 1e6)),
        rtt_ms=rtt,
        send_intervals_ms=np.diff(sends).astype(float) / 1e6,
        send_late_ms=(sends - deadlines).astype(float) / 1e6,
        server=server,
        client_invalid=invalid,
    )


def _result_of(
    plan: Trajectory,
    fb: Feedback,
    stats: LinkStats,
    seq0: int,
    per_sample: int,
    p_ns: int,
    model: ExoModel | None,
    sends: NDArray,
) -> LinkResult:
    """The encoder record on the plan grid, scored by the replay's metric code."""
    applied = [s for s in fb.states if s.applied_seq]
    if not applied:
        raise LinkError("the robot applied no setpoint: no executed motion to score")
    # When the robot's reference reached plan sample 0, by each state's newest applied setpoint.
    offsets = [s.t_applied_ns + p_ns - (s.applied_seq - seq0) * p_ns for s in applied]
    offset_ns = int(np.median(offsets))
    grid_ns = offset_ns + np.arange((plan.n_samples - 1) * per_sample + 1, dtype=np.int64) * p_ns
    t_rec_ns = np.array([s.t_sim_ns for s in fb.states], dtype=np.int64)
    keep = np.concatenate([[True], np.diff(t_rec_ns) > 0])  # one reading per simulation time
    t_rec = (t_rec_ns[keep] - offset_ns) / 1e9
    t_grid = (grid_ns - offset_ns) / 1e9
    if t_rec.size < 2 or t_rec[0] > t_grid[0] or t_rec[-1] < t_grid[-1]:
        span = (t_rec[0], t_rec[-1]) if t_rec.size else (float("nan"),) * 2
        raise LinkError(
            f"the encoder record covers {span[0]:.3f}..{span[1]:.3f} s of the plan's "
            f"0..{t_grid[-1]:.3f} s: too little feedback (link loss {stats.lost} of {stats.sent})"
        )
    spline = CubicHermiteSpline(t_rec, fb.q[keep], fb.qd[keep], axis=0)
    q = spline(t_grid)
    qd = spline(t_grid, 1)
    torque = np.stack([np.interp(t_grid, t_rec, fb.torque[keep][:, j]) for j in range(N_JOINTS)], 1)
    after = np.clip(np.searchsorted(t_rec, t_grid), 0, t_rec.size - 1)  # the period holding t
    bits = fb.flags[keep][after]
    sat = np.stack([(bits >> (SATURATED_SHIFT + j)) & 1 for j in range(N_JOINTS)], 1).astype(bool)
    warnings = ("server: MuJoCo warning",) if fb.any_flag(StateFlag.SIM_WARNING) else ()
    executed = Trajectory(plan.dt, q[::per_sample])
    wall = float(sends[-1] - sends[0]) / 1e9 if sends.size > 1 else 0.0
    exo = model if model is not None else ExoModel()
    motion = execution_result(
        "link", plan, executed, exo, p_ns / 1e9, per_sample, qd, torque, sat, wall, warnings
    )
    return LinkResult(replace(motion, control_period=p_ns / 1e9), stats, fb)
