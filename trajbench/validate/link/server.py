"""The simulated robot's link server: sessions, safety layer, watchdog, real time or lock-step.

One UDP socket, one session at a time. Every datagram goes through the same gate, and is dropped
and counted at the first check it fails (``docs/link.md`` §7 gives the order and the counters):
size and layout (malformed), HMAC tag (bad_auth), session id and a sequence number not taken
before (replayed), its tick (late: real time, it arrived after its tick began; lock-step, its
tick has run). Then a setpoint's lead (real time: refused EARLY when it arrived more than the
buffer + P + :data:`MAX_AHEAD_S` before its tick), its content: NaN, range of motion, V_max;
and the speed of the segment that would reach it from the reference at the start of its tick.
A refused setpoint **halts the session**: the arm makes a controlled stop and holds, and every
later setpoint is refused (LATCHED) until a new HELLO, as after the watchdog or a STOP.

Time is kept in whole stream periods ("ticks"), tick k covering session time [kP, (k+1)P].
Setpoint s is due in tick i0 + (s - s0), where s0 is the session's first setpoint and i0 its
tick. The reference is **planned** one tick at a time, in order, as soon as the tick's fate is
known: when its setpoint has been taken and the tick before it is planned, or (real time) when
the tick has begun without its setpoint, which can then only be late. In real time a tick is
planned only once it begins less than the jitter buffer + one period from now (the
**horizon**): a stream on schedule is answered on arrival, one sent ahead waits. The physics
**runs** the planned ticks: in real time tick k as soon as the wall clock passes (k+1)P, in
lock-step at once. So every setpoint is decided (taken, or refused with its reason) in one
place, before its tick runs, and answered with that decision: at once in the usual case that
the setpoint before it has been planned, otherwise as soon as its own tick is planned.

Real time: i0 is the first tick that begins at least the jitter buffer after s0 arrived. A STOP
ends the session promptly: its stop begins in its own tick, at the latest in the first tick
beyond the horizon when it arrived (within buffer + 2 P), and never in a tick already planned;
the setpoints taken for that tick or later are answered LATCHED. A refusal stops the same way.
A state follows every tick after a STOP until the reference is at rest. A HELLO is refused
STOPPING while the reference moves; the same HELLO again (its retry) gets the same ACK.
"""

from __future__ import annotations

import collections
import contextlib
import enum
import functools
import gc
import math
import secrets
import select
import socket
import struct
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from trajbench.checks import LIMIT_RTOL, ROM_ATOL
from trajbench.errors import InputError
from trajbench.types import Limits
from trajbench.validate.link import segments
from trajbench.validate.link.events import ServerLog, degrees, joint_label, peer_name, session_name
from trajbench.validate.link.keys import check_key
from trajbench.validate.link.protocol import (
    ACK_SEQ,
    NO_JOINT,
    RATE_RTOL,
    SATURATED_SHIFT,
    Ack,
    AckFlag,
    AckStatus,
    BadTag,
    Header,
    Hello,
    MalformedPacket,
    PacketType,
    Refusal,
    Setpoint,
    State,
    StateFlag,
    Stop,
    check_host_port,
    check_rate,
    decode,
    encode,
    hello_nonce,
    period_ns,
    rate_text,
    vector,
)
from trajbench.validate.link.service import UdpService, bound_socket, check_duration
from trajbench.validate.link.sim import SimRobot

WATCHDOG_S = 0.05
"""Default watchdog timeout W [s]: the stop begins in the first tick that begins more than W after
the tick of the newest applied setpoint began (docs/link.md §8)."""

MAX_WATCHDOG_S = 2.0
"""Longest watchdog timeout accepted [s]: beyond it an arm whose client is gone would coast on
for seconds before stopping."""

JITTER_BUFFER_S = 0.01
"""Default jitter buffer [s] in real time: setpoint s is due in the period that begins at least
this long after the session's first setpoint arrived, plus (s - s0) periods; it is late (dropped)
if it arrives after its period began. A steady stream tolerates this much arrival jitter."""

MAX_AHEAD_S = 0.1
"""Real time: how far ahead of its schedule [s] a setpoint may arrive. A stream on schedule
arrives the jitter buffer + up to one period before each tick, so the lead (``lead_ns`` in the
ACK) is buffer + P + this; a setpoint that arrives earlier before its tick is refused EARLY."""

MAX_BUFFER_S = 0.5
"""Longest jitter buffer accepted [s]."""

ALIVE_S = 1.0
"""A session is alive (and gets unsolicited states, and keeps the physics running) until this
long [s] after its last authentic packet."""

STOP_DECELERATION = 0.5
"""Deceleration of a controlled stop as a fraction of each joint's a_max [-]: the pneumatic arm
follows it with a third of the overshoot of a full-a_max stop and settles as fast
(``docs/link.md``); from V_max the reference is at rest within max(V_max / (0.5 a_max)) = 0.27 s
for the default profile."""

LOCKSTEP_HOLD_S = 0.25
"""Lock-step: after a STOP, the simulation runs the stop to rest and then holds this long [s]."""

MAX_PACKETS_PER_WAKE = 256
"""Datagrams read per wake-up before due ticks run again (a flood cannot starve the physics)."""

NONCE_MEMORY = 4096
"""HELLO nonces remembered to refuse a replayed HELLO."""

SEQ_MEMORY = 4096
"""Sequence numbers of a session remembered as taken (a number older than all of them counts as
replayed); more than the setpoints of the longest lead (buffer + P + :data:`MAX_AHEAD_S`) at
1 kHz, so every one that could still be on time is remembered."""

RECEIVE_BUFFER = 1 << 20
"""Socket receive buffer requested [bytes]."""

IDLE_WAIT_S = 0.1
"""Longest sleep of the server loop [s] (how fast it notices a stop request)."""

SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35 if sys.platform.startswith("linux") else None)
"""Socket option for kernel receive timestamps (``CLOCK_REALTIME``, ns; Linux: 35). With them a
datagram's arrival time is when the kernel got it, not when the server read it, so a server that
computes late still applies each setpoint at the tick it arrived for."""

_TIMESPEC = struct.Struct("@qq")


class Motion(enum.Enum):
    """What the reference does in one tick."""

    HOLD = "hold"
    TRACK = "track"
    COAST = "coast"
    STOP = "stop"


_MOTION_FLAG = {
    Motion.HOLD: int(StateFlag.HOLDING),
    Motion.STOP: int(StateFlag.STOPPING),
    Motion.COAST: int(StateFlag.COASTING),
    Motion.TRACK: 0,
}
_ACTIVE, _REFUSED, _REPLY = int(StateFlag.ACTIVE), int(StateFlag.REFUSED), int(StateFlag.REPLY)
_LOCKSTEP, _SIM_WARNING = int(StateFlag.LOCKSTEP), int(StateFlag.SIM_WARNING)
_STOPPED, _WATCHDOG = int(StateFlag.STOPPED), int(StateFlag.WATCHDOG)
_HALTED = int(StateFlag.HALTED)


@dataclass
class Counters:
    """Server-wide cumulative counters (sent in every ACK and STATE, in this order)."""

    applied: int = 0
    malformed: int = 0
    bad_auth: int = 0
    replayed: int = 0
    late: int = 0
    refused: int = 0
    watchdog: int = 0

    def wire(self) -> tuple[int, ...]:
        """The counters as uint32 values (wrapping), in :data:`COUNTER_NAMES` order."""
        m = 0xFFFFFFFF
        return (self.applied & m, self.malformed & m, self.bad_auth & m, self.replayed & m,
                self.late & m, self.refused & m, self.watchdog & m)  # fmt: skip


@dataclass(frozen=True)
class TraceRecord:
    """The robot at the end of one tick (kept when the server is built with ``trace=True``).

    Attributes:
        t_sim_ns: session time at the end of the tick [ns].
        q: joint angles [rad], shape (4,).
        qd: joint velocities [rad/s], shape (4,).
        q_ref: reference joint angles [rad], shape (4,).
        qd_ref: reference joint velocities [rad/s], shape (4,).
        flags: :class:`StateFlag` bits of the tick.
        applied_seq: the setpoint this tick moved toward (0: none).
        session: the session id.
        last_valid_ns: session time at which the period of the newest applied setpoint began
            (the watchdog's reference) [ns], or -1 before the first.
    """

    t_sim_ns: int
    q: NDArray
    qd: NDArray
    q_ref: NDArray
    qd_ref: NDArray
    flags: int
    applied_seq: int
    session: int
    last_valid_ns: int


class _Reference(NamedTuple):
    """The reference at the end of a tick, where the next one starts from: joint angles [rad],
    velocities [rad/s] and accelerations [rad/s^2], 4 floats each (plain floats: the server
    plans with them as each setpoint arrives)."""

    q: list[float]
    qd: list[float]
    qdd: list[float]
    motion: Motion

    @classmethod
    def end_of(cls, segment: segments.Segment, motion: Motion) -> _Reference:
        """Where ``segment`` ends."""
        return cls(segment.end_q.tolist(), segment.end_qd.tolist(), segment.qdd_end.tolist(),
                   motion)  # fmt: skip


class _Tick(NamedTuple):
    """One planned period of the reference, waiting for the physics (which samples it then:
    a setpoint is answered before its segment is computed)."""

    number: int  # the period's number since the session began
    segment: Callable[[], segments.Segment]
    motion: Motion
    applied_seq: int  # 0: no setpoint applied in this tick
    latched: int  # STOPPED | WATCHDOG | HALTED in force during this tick
    last_valid_ns: int  # the watchdog's reference after this tick, -1 before the first


class _Answer(NamedTuple):
    """The decision on one setpoint or stop, to be sent as a REPLY state."""

    seq: int
    t_echo_ns: int
    refusal: Refusal
    joint: int


class _Answered(NamedTuple):
    """A HELLO answered: who sent it, the ACK's bytes, and the session it opened (0: refused)."""

    peer: tuple
    ack: bytes
    session: int


class _SeqMemory:
    """The sequence numbers of one session seen so far (the last :data:`SEQ_MEMORY` of them);
    a number below every one remembered counts as seen."""

    def __init__(self) -> None:
        self._order: collections.deque[int] = collections.deque()
        self._set: set[int] = set()
        self._floor = 0

    def __contains__(self, seq: int) -> bool:
        return seq <= self._floor or seq in self._set

    def add(self, seq: int) -> None:
        """Remember ``seq`` (forgetting the oldest beyond :data:`SEQ_MEMORY`)."""
        self._order.append(seq)
        self._set.add(seq)
        if len(self._order) > SEQ_MEMORY:
            old = self._order.popleft()
            self._set.discard(old)
            self._floor = max(self._floor, old)


@dataclass
class _Session:
    id: int
    peer: tuple
    t0_ns: int  # monotonic clock at session start (shifted when a paused session resumes)
    last_packet_ns: int
    tick_flags: int  # ACTIVE | latched | motion flag of the last tick the physics ran
    tx_seq: int = ACK_SEQ
    ticks: int = 0  # ticks the physics has run
    plan_next: int = 0  # the next tick to plan
    paused: bool = False
    planned: collections.deque = field(default_factory=collections.deque)  # _Tick, not yet run
    pending: dict = field(default_factory=dict)  # tick -> (seq, Setpoint) taken, not yet planned
    base: tuple[int, int] | None = None  # (first setpoint's seq, the tick it is due in)
    taken: _SeqMemory = field(default_factory=_SeqMemory)
    received: _SeqMemory = field(default_factory=_SeqMemory)
    latches: dict = field(default_factory=dict)  # STOPPED / WATCHDOG / HALTED -> from which tick
    plan_valid_ns: int | None = None  # start of the planned tick of the newest applied setpoint
    answers: list = field(default_factory=list)  # _Answer, to be sent
    ack_seq: int = 0  # newest setpoint or stop answered, and its t_ns
    t_echo_ns: int = 0
    refusal: Refusal = Refusal.NONE  # of the newest answer
    refusal_joint: int = NO_JOINT
    applied_seq: int = 0  # newest setpoint whose tick the physics ran, and that tick's start
    t_applied_ns: int = 0
    final_sent: bool = False  # STOP: the last state (at rest) has been sent
    ended: bool = False  # logged as ended
    rx: int = 0  # distinct authentic setpoints received
    n_applied: int = 0
    n_late: int = 0
    n_refused: int = 0

    def latched_at(self, tick: int) -> int:
        """The latch flags in force during ``tick``."""
        flags = 0
        for flag, start in self.latches.items():
            if start <= tick:
                flags |= flag
        return flags


def _same(segment: segments.Segment) -> segments.Segment:
    return segment


def _toward(
    q0: segments.Joints,
    v0: segments.Joints,
    q1: segments.Joints,
    v1: segments.Joints,
    period: float,
    tau: NDArray,
    limits: Limits,
) -> segments.Segment:
    """:func:`segments.toward` of plain joint values (sampled when the tick runs)."""
    return segments.toward(np.array(q0), np.array(v0), np.array(q1), np.array(v1), period, tau,
                           limits)  # fmt: skip


class LinkServer(UdpService):
    """The simulated robot behind a UDP socket.

    Args:
        robot: the simulated robot; its period is the stream period.
        key: the shared HMAC key (at least 16 bytes).
        host: address to bind.
        port: UDP port (0: any free port; see :attr:`address`).
        lockstep: advance the simulation one period per setpoint instead of with the wall clock.
        watchdog_s: watchdog timeout [s].
        buffer_s: real time: jitter buffer [s] (``None``: :data:`JITTER_BUFFER_S`).
        trace: keep a :class:`TraceRecord` per tick in :attr:`trace` (for tests).

    Raises:
        InputError: a short or trivial key, a rate outside 100-1000 Hz, a watchdog outside
            (0, :data:`MAX_WATCHDOG_S`], a buffer outside (0, :data:`MAX_BUFFER_S`], an empty
            host, a port outside 0-65535, or an address that cannot be bound.
    """

    thread_name = "trajbench-link"

    def __init__(
        self,
        robot: SimRobot,
        key: bytes,
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        lockstep: bool = False,
        watchdog_s: float = WATCHDOG_S,
        buffer_s: float | None = None,
        trace: bool = False,
    ) -> None:
        super().__init__()
        check_key(key)
        host, port = check_host_port(host, port)
        for name, value, top in (("watchdog", watchdog_s, MAX_WATCHDOG_S),
                                 ("buffer", buffer_s, MAX_BUFFER_S)):  # fmt: skip
            if value is not None and not (np.isfinite(value) and 0 < value <= top):
                raise InputError(
                    f"must be a time in (0, {top * 1e3:g}] ms, got {value * 1e3!r} ms", field=name
                )
        self.robot = robot
        self.rate_hz = check_rate(1.0 / robot.period)
        self.period_ns = period_ns(self.rate_hz)
        self.lockstep = lockstep
        self.watchdog_ns = round(watchdog_s * 1e9)
        self.buffer_ns = 0 if lockstep else round((buffer_s or JITTER_BUFFER_S) * 1e9)
        self.counters = Counters()
        self.trace: collections.deque[TraceRecord] | None = (
            collections.deque(maxlen=1_000_000) if trace else None
        )
        self.session: _Session | None = None
        self.overruns = 0
        """Ticks computed more than one period after they were due (real time)."""
        self.stop_deceleration = STOP_DECELERATION * robot.model.rom.a_max
        """Deceleration of a controlled stop per joint [rad/s^2], shape (4,)."""
        self.events = ServerLog()
        """The log of sessions, refused HELLOs, refusal bursts and watchdog trips."""
        self._key = bytes(key)
        self.lead_ns = 0 if lockstep else (self.buffer_ns + self.period_ns
                                           + round(MAX_AHEAD_S * 1e9))  # fmt: skip
        """Real time: the longest a setpoint may arrive before its tick begins [ns]."""
        self._limits = robot.model.rom
        self._v_limit = self._limits.v_max * (1 + LIMIT_RTOL)
        self._q_lo = (self._limits.q_min - ROM_ATOL).tolist()
        self._q_hi = (self._limits.q_max + ROM_ATOL).tolist()
        self._qd_hi = self._v_limit.tolist()
        zero = [0.0] * len(robot.last.q)
        self._run_ref = _Reference(robot.last.q.tolist(), zero, zero, Motion.HOLD)
        self._plan_ref = self._run_ref
        self._hellos: collections.OrderedDict[int, _Answered] = collections.OrderedDict()
        self._sock = bound_socket(host, port, "host")
        with contextlib.suppress(OSError):
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
        self._kernel_stamps = False
        if SO_TIMESTAMPNS is not None:
            with contextlib.suppress(OSError):
                self._sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
                self._kernel_stamps = True

    # ----------------------------------------------------------------- running

    def serve(self, duration_s: float | None = None) -> None:
        """Serve until :meth:`close` is called (or for ``duration_s`` seconds).

        Everything alive when serving starts is moved out of the cyclic garbage collector's
        reach (``gc.freeze``): a full collection over the objects of MuJoCo, NumPy and SciPy
        took tens of milliseconds, a stall of the watchdog's order; the collector still runs for
        what is created later.

        Raises:
            InputError: ``duration_s`` is NaN, infinite or negative.
        """
        duration_s = check_duration(duration_s)
        gc.freeze()
        end = None if duration_s is None else time.monotonic_ns() + round(duration_s * 1e9)
        sock = self._sock
        while not self._stop.is_set():
            now = time.monotonic_ns()
            if end is not None and now >= end:
                break
            wait = IDLE_WAIT_S
            s = self.session
            if not self.lockstep and s is not None and not s.paused:
                wake = s.t0_ns + (s.ticks + 1) * self.period_ns  # the next tick ends
                if s.plan_next in s.pending:  # a setpoint sent ahead comes within the horizon
                    wake = min(wake, s.t0_ns + self._release_ns(s.plan_next))
                wait = min(wait, max(0.0, (wake - now) / 1e9))
            readable, _, _ = select.select([sock], [], [], wait)
            now = time.monotonic_ns()  # every datagram that arrived before now is read next
            if readable:  # first: queued setpoints carry the times they arrived
                self._drain()
            if not self.lockstep:
                self._run_due_ticks(now)
            self.events.flush(now)
        if self.session is not None:
            self._end_session(self.session, "the server stopped")

    def _bound_socket(self) -> socket.socket:
        return self._sock

    def _sockets(self) -> tuple[socket.socket, ...]:
        return (self._sock,)

    def _drain(self) -> None:
        now = time.monotonic_ns()
        real_to_mono = now - time.time_ns()
        for _ in range(MAX_PACKETS_PER_WAKE):
            try:
                data, ancillary, _, peer = self._sock.recvmsg(4096, 64)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # e.g. an ICMP error queued on the socket
                continue
            recv_ns = now
            for level, kind, payload in ancillary:
                if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(payload) >= 16:
                    sec, nsec = _TIMESPEC.unpack_from(payload)
                    recv_ns = min(now, sec * 1_000_000_000 + nsec + real_to_mono)
            self._on_datagram(data, peer, recv_ns)

    # ------------------------------------------------------------- the gate

    def _on_datagram(self, data: bytes, peer: tuple, recv_ns: int) -> None:
        try:
            packet = decode(data, self._key)
        except BadTag:
            self.counters.bad_auth += 1
            return
        except MalformedPacket as exc:
            self.counters.malformed += 1
            if exc.packet_type == PacketType.HELLO and exc.check in ("version", "joints"):
                nonce = hello_nonce(data, self._key)  # None: not authentic, no answer
                if nonce is not None:
                    status = AckStatus.BAD_VERSION if exc.check == "version" else (
                        AckStatus.BAD_JOINTS)  # fmt: skip
                    self._refuse_hello(peer, nonce, status, recv_ns, str(exc))
            return
        if isinstance(packet, Hello):
            self._on_hello(packet, peer, recv_ns)
        elif isinstance(packet, Setpoint):
            self._on_setpoint(packet, peer, recv_ns)
        elif isinstance(packet, Stop):
            self._on_stop(packet, peer, recv_ns)
        else:  # an authentic ACK or STATE sent to the server: reflected, not ours
            self.counters.malformed += 1

    def _alive(self, s: _Session, now_ns: int) -> bool:
        return not s.latches and now_ns - s.last_packet_ns < ALIVE_S * 1e9

    def _on_hello(self, hello: Hello, peer: tuple, recv_ns: int) -> None:
        known = self._hellos.get(hello.nonce)
        if known is not None:  # a retry gets the same answer; a copy from elsewhere, none
            s = self.session
            current = known.session == 0 or (s is not None and s.id == known.session)
            if known.peer == peer and current:
                self._send_bytes(known.ack, peer)
            else:
                self.counters.replayed += 1
            return
        if not abs(hello.rate_hz - self.rate_hz) <= RATE_RTOL * self.rate_hz:
            why = (f"asked for {rate_text(hello.rate_hz)} Hz, the robot streams at "
                   f"{rate_text(self.rate_hz)} Hz")  # fmt: skip
            self._refuse_hello(peer, hello.nonce, AckStatus.BAD_RATE, recv_ns, why)
            return
        old = self.session
        if old is not None and old.peer != peer and self._alive(old, recv_ns):
            why = f"session {session_name(old.id)} of {peer_name(old.peer)} is alive"
            self._refuse_hello(peer, hello.nonce, AckStatus.BUSY, recv_ns, why)
            return
        if old is not None and self._run_ref.motion is not Motion.HOLD:
            # The arm still moves: a session starts from a reference at rest. The session the
            # HELLO would replace (its own address's, or one gone quiet) ends as with a STOP.
            if not old.latches:
                self._stop_session(old, recv_ns)
            if self.lockstep:  # no wall clock to wait for: the stop runs to rest now
                self._run_to_rest(old, recv_ns)
            else:
                speed = float(np.rad2deg(np.abs(self._run_ref.qd).max()))
                why = f"the arm stops from {speed:.1f} deg/s; a HELLO is taken once it holds"
                self._refuse_hello(peer, hello.nonce, AckStatus.STOPPING, recv_ns, why)
                return
        if old is not None:
            self._end_session(old, "replaced by a new session")
        s = _Session(id=secrets.randbits(64) or 1, peer=peer, t0_ns=recv_ns,
                     last_packet_ns=recv_ns, tick_flags=_ACTIVE)  # fmt: skip
        # The new session starts from the reference the physics last ran, at rest (the old
        # session's planned ticks are dropped).
        self._plan_ref = self._run_ref._replace(motion=Motion.STOP)
        s.tick_flags = _ACTIVE | _MOTION_FLAG[self._run_ref.motion]
        self.session = s
        q = degrees(self._run_ref.q)
        self.events.line(
            f"session {session_name(s.id)} opened by {peer_name(peer)} "
            f"({rate_text(self.rate_hz)} Hz, q = [{q}] deg)"
        )
        self._remember(hello.nonce, peer, self._send_ack(peer, hello.nonce, AckStatus.OK, s), s.id)

    def _remember(self, nonce: int, peer: tuple, ack: bytes, session: int) -> None:
        """Remember the answer to a HELLO (the last :data:`NONCE_MEMORY`)."""
        self._hellos[nonce] = _Answered(peer, ack, session)
        if len(self._hellos) > NONCE_MEMORY:
            self._hellos.popitem(last=False)

    def _refuse_hello(
        self, peer: tuple, nonce: int, status: AckStatus, recv_ns: int, why: str
    ) -> None:
        ack = self._send_ack(peer, nonce, status, None)
        if status is not AckStatus.BAD_VERSION and status is not AckStatus.BAD_JOINTS:
            self._remember(nonce, peer, ack, 0)  # those two are not HELLOs of this version
        self.events.burst(
            ("hello", peer_name(peer), status.name), recv_ns, status.name,
            lambda: f"HELLO from {peer_name(peer)} refused: {status.name} ({why})",
            f"HELLO from {peer_name(peer)} refused",
        )  # fmt: skip

    def _session_packet(self, header: Header, peer: tuple, recv_ns: int) -> _Session | None:
        """The session of an authentic setpoint or stop whose number is new (else count it
        replayed). Counts the setpoint in ``session_rx`` the first time its number comes."""
        s = self.session
        if s is None or header.session != s.id or header.seq in s.taken:
            self.counters.replayed += 1
            return None
        if header.type is PacketType.SETPOINT and header.seq not in s.received:
            s.received.add(header.seq)
            s.rx += 1
        s.peer = peer
        s.last_packet_ns = recv_ns
        if s.paused:  # the physics resumes from where it paused
            s.paused = False
            s.t0_ns = recv_ns - s.ticks * self.period_ns
        return s

    def _on_setpoint(self, sp: Setpoint, peer: tuple, recv_ns: int) -> None:
        s = self._session_packet(sp.header, peer, recv_ns)
        if s is None:
            return
        seq, p = sp.header.seq, self.period_ns
        arrived = recv_ns - s.t0_ns
        if s.base is None:  # the schedule: the first setpoint is due after the buffer
            first = s.plan_next if self.lockstep else -(-(arrived + self.buffer_ns) // p)
            s.base = (seq, max(first, s.plan_next))
            self._plan_empty(s, s.base[1], recv_ns)  # no setpoint is taken before the first
        due = s.base[1] + seq - s.base[0]  # the tick this setpoint is for
        if s.latches:  # a stopped session answers every new setpoint, whenever it comes
            s.taken.add(seq)
            self._answer(s, seq, sp.header.t_ns, Refusal.LATCHED, NO_JOINT, recv_ns)
            if self.lockstep:
                self._plan_empty(s, due + 1, recv_ns)
        elif due < s.plan_next or (not self.lockstep and due * p < arrived):
            self.counters.late += 1
            s.n_late += 1
            return
        else:
            s.taken.add(seq)
            if not self.lockstep and due * p - arrived > self.lead_ns:
                reason, joint = Refusal.EARLY, NO_JOINT
            else:
                reason, joint = self._check_content(sp)
            if reason is not Refusal.NONE:
                self._answer(s, seq, sp.header.t_ns, reason, joint, recv_ns, sp)
                self._halt(s, _HALTED, s.plan_next, recv_ns)
                if self.lockstep:
                    self._plan_empty(s, due + 1, recv_ns)
            else:
                s.pending[due] = (seq, sp)
                if self.lockstep:  # no setpoint can come for the ticks before it any more
                    self._plan_empty(s, due, recv_ns)
                self._plan_ready(s, recv_ns)
        if self.lockstep:
            self._run_planned(s)
        self._send_answers(s)

    def _on_stop(self, stop: Stop, peer: tuple, recv_ns: int) -> None:
        s = self._session_packet(stop.header, peer, recv_ns)
        if s is None:
            return
        seq = stop.header.seq
        s.taken.add(seq)
        if _STOPPED not in s.latches:
            self._stop_session(s, recv_ns, seq)
            if self.lockstep:
                self._run_to_rest(s, recv_ns, round(LOCKSTEP_HOLD_S * 1e9 / self.period_ns))
                self._end_session(s, "STOP")
        self._answer(s, seq, stop.header.t_ns, Refusal.NONE, NO_JOINT, recv_ns)
        self._send_answers(s)

    def _stop_session(self, s: _Session, recv_ns: int, seq: int | None = None) -> None:
        """Latch STOPPED: the stop begins in the tick of STOP ``seq`` (None: at once), at the
        latest in the first tick beyond the horizon when it arrived, and never in a tick
        already planned; the setpoints taken for that tick or later are answered LATCHED."""
        start = s.plan_next
        if seq is not None and not self.lockstep and s.base is not None:
            own = s.base[1] + seq - s.base[0]
            start = max(start, min(own, self._horizon(s, recv_ns)))
        self._halt(s, _STOPPED, start, recv_ns)
        self._plan_ready(s, recv_ns)

    def _run_to_rest(self, s: _Session, now_ns: int, hold_ticks: int = 0) -> None:
        """Lock-step: plan and run the stop to rest now, then ``hold_ticks`` of hold."""
        stop_s = segments.stop_time(np.array(self._plan_ref.qd), self.stop_deceleration)
        end = s.plan_next + int(np.ceil(stop_s / self.robot.period)) + hold_ticks
        self._plan_empty(s, end, now_ns)
        while self._plan_ref.motion is not Motion.HOLD and s.plan_next < end + 10:  # rounding
            self._plan_empty(s, s.plan_next + 1, now_ns)
        self._run_planned(s)

    def _horizon(self, s: _Session, t_ns: int) -> int:
        """Real time: the first tick that begins at least the jitter buffer + one period after
        monotonic time ``t_ns``; the ticks before it may be planned at ``t_ns``."""
        return -(-(t_ns - s.t0_ns + self.buffer_ns + self.period_ns) // self.period_ns)

    def _release_ns(self, tick: int) -> int:
        """Session time [ns] from which ``tick`` lies within the horizon."""
        return tick * self.period_ns - self.buffer_ns - self.period_ns + 1

    def _check_content(self, sp: Setpoint) -> tuple[Refusal, int]:
        """NaN, range of motion and V_max of one setpoint (the checks that need no context).

        Plain floats: at 1 kHz NumPy's per-call cost on four values would dominate."""
        for j, (q, qd) in enumerate(zip(sp.q, sp.qd, strict=True)):
            if not (math.isfinite(q) and math.isfinite(qd)):
                return Refusal.NOT_FINITE, j
        for j, q in enumerate(sp.q):
            if not self._q_lo[j] <= q <= self._q_hi[j]:
                return Refusal.RANGE, j
        for j, qd in enumerate(sp.qd):
            if abs(qd) > self._qd_hi[j]:
                return Refusal.VELOCITY, j
        return Refusal.NONE, NO_JOINT

    def _answer(
        self,
        s: _Session,
        seq: int,
        t_echo_ns: int,
        refusal: Refusal,
        joint: int,
        now_ns: int,
        sp: Setpoint | None = None,
    ) -> None:
        """Record the decision on setpoint (or stop) ``seq`` (sent by :meth:`_send_answers`)."""
        s.answers.append(_Answer(seq, t_echo_ns, refusal, joint))
        s.ack_seq, s.t_echo_ns = seq, t_echo_ns
        s.refusal, s.refusal_joint = refusal, joint
        if refusal is not Refusal.NONE:
            self.counters.refused += 1
            s.n_refused += 1
            self.events.burst(("refusals", s.id), now_ns, refusal.name,
                              lambda: self._refusal_line(s, seq, refusal, joint, sp),
                              f"session {session_name(s.id)}: setpoints refused")  # fmt: skip

    def _refusal_line(
        self, s: _Session, seq: int, refusal: Refusal, joint: int, sp: Setpoint | None
    ) -> str:
        lim, line = self._limits, f"session {session_name(s.id)}: setpoint {seq} refused: "
        if refusal is Refusal.LATCHED:
            return line + "LATCHED (the session is stopped until a new HELLO)"
        if refusal is Refusal.EARLY:
            line += (f"EARLY (it arrived more than the lead, {self.lead_ns / 1e6:g} ms, before "
                     "its tick)")  # fmt: skip
        else:
            line += f"{refusal.name} on {joint_label(joint)}"
        if sp is not None and refusal is Refusal.RANGE:
            lo, hi = np.rad2deg(lim.q_min[joint]), np.rad2deg(lim.q_max[joint])
            line += f" (q {np.rad2deg(sp.q[joint]):.2f} deg outside [{lo:.2f}, {hi:.2f}])"
        elif sp is not None and refusal is Refusal.VELOCITY:
            line += (f" (qd {np.rad2deg(sp.qd[joint]):.1f} deg/s, V_max "
                     f"{np.rad2deg(lim.v_max[joint]):.1f})")  # fmt: skip
        elif refusal is Refusal.SEGMENT_SPEED:
            line += f" (V_max {np.rad2deg(lim.v_max[joint]):.1f} deg/s within one period)"
        speed = float(np.rad2deg(np.abs(self._plan_ref.qd).max()))
        return line + f"; the arm stops from {speed:.1f} deg/s and holds until a new HELLO"

    def _halt(self, s: _Session, flag: int, tick: int, now_ns: int) -> None:
        """Latch ``flag`` from ``tick`` on: the reference stops there and holds; the setpoints
        taken for that tick or later are refused (LATCHED) now."""
        s.latches.setdefault(flag, tick)
        for due in sorted(t for t in s.pending if t >= tick):
            seq, sp = s.pending.pop(due)
            self._answer(s, seq, sp.header.t_ns, Refusal.LATCHED, NO_JOINT, now_ns)

    # ----------------------------------------------------------- planning

    def _plan_ready(self, s: _Session, now_ns: int) -> None:
        """Plan every tick whose setpoint has been taken, in order, from the next one to plan,
        up to the horizon at ``now_ns`` (real time)."""
        limit = None if self.lockstep else self._horizon(s, now_ns)
        while s.plan_next in s.pending and (limit is None or s.plan_next < limit):
            self._plan_tick(s, s.pending.pop(s.plan_next), now_ns)

    def _plan_empty(self, s: _Session, end: int, now_ns: int) -> None:
        """Plan the ticks before ``end`` (without setpoints, unless one is pending)."""
        while s.plan_next < end:
            self._plan_tick(s, s.pending.pop(s.plan_next, None), now_ns)

    def _plan_tick(self, s: _Session, target: tuple[int, Setpoint] | None, now_ns: int) -> None:
        """Plan tick ``s.plan_next``: toward ``target`` (check 9 first), else coast, stop or hold;
        the watchdog trips here when it is due."""
        k = s.plan_next
        start = k * self.period_ns
        ref, lim, period = self._plan_ref, self._limits, self.robot.period
        latched = s.latched_at(k)
        expired = s.plan_valid_ns is not None and start - s.plan_valid_ns > self.watchdog_ns
        if not latched and expired:  # a setpoint due in this tick does not rescue it
            self._trip_watchdog(s, k, now_ns)
            latched = s.latched_at(k)
        motion, applied = ref.motion, 0
        if target is not None:
            seq, sp = target
            if latched:
                self._answer(s, seq, sp.header.t_ns, Refusal.LATCHED, NO_JOINT, now_ns)
            else:
                peak = segments.peak_speeds(ref.q, ref.qd, sp.q, sp.qd, period)
                too_fast = [j for j, (v, top) in enumerate(zip(peak, self._qd_hi, strict=True))
                            if v > top]  # fmt: skip
                if too_fast:
                    joint = too_fast[0]
                    self._answer(s, seq, sp.header.t_ns, Refusal.SEGMENT_SPEED, joint, now_ns)
                    self._halt(s, _HALTED, k, now_ns)
                    latched = s.latched_at(k)
                else:
                    build = functools.partial(_toward, ref.q, ref.qd, sp.q, sp.qd, period,
                                              self.robot.tau, lim)  # fmt: skip
                    end = segments.toward_end(ref.q, ref.qd, sp.q, sp.qd, period, lim)
                    motion, applied, s.plan_valid_ns = Motion.TRACK, seq, start
                    self._answer(s, seq, sp.header.t_ns, Refusal.NONE, NO_JOINT, now_ns)
        if applied:
            self._plan_ref = _Reference(*end, motion)
        else:
            q0, v0, tau = np.array(ref.q), np.array(ref.qd), self.robot.tau
            coasting = not latched and ref.motion in (Motion.TRACK, Motion.COAST)
            if not coasting and not any(ref.qd):  # a hold: it ends where it starts
                motion = Motion.HOLD
                self._plan_ref = _Reference(ref.q, ref.qd, [0.0] * len(ref.q), motion)
                build = functools.partial(segments.stop, q0, v0, self.stop_deceleration, tau, lim)
            else:
                if coasting:
                    seg = segments.coast(q0, v0, np.array(ref.qdd), tau, lim, self._v_limit)
                    motion = Motion.COAST
                else:
                    seg = segments.stop(q0, v0, self.stop_deceleration, tau, lim)
                    motion = Motion.HOLD if seg.at_rest else Motion.STOP
                self._plan_ref = _Reference.end_of(seg, motion)
                build = functools.partial(_same, seg)
        valid = -1 if s.plan_valid_ns is None else s.plan_valid_ns
        s.planned.append(_Tick(k, build, motion, applied, latched, valid))
        s.plan_next = k + 1

    def _trip_watchdog(self, s: _Session, tick: int, now_ns: int) -> None:
        self.counters.watchdog += 1
        valid_ns = s.plan_valid_ns if s.plan_valid_ns is not None else tick * self.period_ns
        quiet_ms = (tick * self.period_ns - valid_ns) / 1e6
        speed = float(np.rad2deg(np.abs(self._plan_ref.qd).max()))
        self.events.line(f"session {session_name(s.id)}: watchdog tripped at t = "
                         f"{tick * self.period_ns / 1e9:.3f} s, {quiet_ms:g} ms after the tick of "
                         f"the last applied setpoint began (timeout {self.watchdog_ns / 1e6:g} "
                         f"ms); the arm stops from {speed:.1f} deg/s and holds until a new "
                         "HELLO")  # fmt: skip
        self._halt(s, _WATCHDOG, tick, now_ns)

    def _end_session(self, s: _Session, why: str) -> None:
        """Log the end of session ``s`` (once) with its figures."""
        if s.ended:
            return
        s.ended = True
        self.events.flush(time.monotonic_ns(), key_prefix=("refusals", s.id))
        self.events.line(
            f"session {session_name(s.id)} ended ({why}): {s.n_applied} setpoints applied, "
            f"{s.n_refused} refused, {s.n_late} late, {s.rx} received"
        )

    # ----------------------------------------------------------- the physics

    def _run_due_ticks(self, now_ns: int) -> None:
        """Real time: plan the ticks that have begun, and run those that have ended."""
        s = self.session
        if s is None or s.paused:
            return
        p = self.period_ns
        self._plan_begun(s, s.ticks, now_ns)
        while s.t0_ns + (s.ticks + 1) * p <= now_ns:
            if now_ns - (s.t0_ns + s.ticks * p) > 2 * p:  # catching up: read what came meanwhile
                self._drain()
                if self.session is not s:  # a HELLO among it opened another session
                    return
            self._plan_begun(s, s.ticks + 1, now_ns)  # it begins as this one ends
            if now_ns - (s.t0_ns + (s.ticks + 1) * p) > p:
                self.overruns += 1
            tick = self._run_tick(s)
            alive = now_ns - s.last_packet_ns < ALIVE_S * 1e9
            if _STOPPED in s.latches and not s.final_sent:  # every tick until at rest
                s.final_sent = tick.number >= s.latches[_STOPPED] and tick.motion is Motion.HOLD
                self._send_state(s, None)
                if s.final_sent:
                    self._end_session(s, "STOP")
            elif not tick.applied_seq and alive and not s.final_sent:
                self._send_state(s, None)
            quiet = now_ns - s.last_packet_ns > ALIVE_S * 1e9
            holds = all(t.motion is Motion.HOLD for t in s.planned)
            if quiet and not s.pending and tick.motion is Motion.HOLD and holds:
                # An idle, holding robot is a steady state: stop computing it (what is planned
                # beyond this tick is the same hold).
                s.paused = True
                s.planned.clear()
                s.plan_next = s.ticks
                self._plan_ref = self._run_ref
                if not s.latches:
                    self.events.line(f"session {session_name(s.id)} idle: no packet for "
                                     f"{ALIVE_S:g} s; the arm holds")  # fmt: skip
                return
        self._send_answers(s)

    def _plan_begun(self, s: _Session, last: int, now_ns: int) -> None:
        """Plan the ticks up to ``last`` that have begun (their setpoints can only be late now),
        then those whose setpoints are taken; send the answers decided."""
        end = min(last, (now_ns - s.t0_ns) // self.period_ns) + 1
        self._plan_empty(s, end, now_ns)
        self._plan_ready(s, now_ns)
        self._send_answers(s)

    def _run_planned(self, s: _Session) -> None:
        """Lock-step: run every planned tick now."""
        while s.planned:
            self._run_tick(s)

    def _run_tick(self, s: _Session) -> _Tick:
        """Run the physics over the next planned tick."""
        tick: _Tick = s.planned.popleft()
        seg = tick.segment()
        result = self.robot.advance(seg.q, seg.qd, seg.qdd_end)
        s.ticks = tick.number + 1
        self._run_ref = _Reference.end_of(seg, tick.motion)
        s.tick_flags = (tick.latched or _ACTIVE) | _MOTION_FLAG[tick.motion]
        if tick.applied_seq:
            s.applied_seq, s.t_applied_ns = tick.applied_seq, tick.number * self.period_ns
            self.counters.applied += 1
            s.n_applied += 1
        if self.trace is not None:
            record = TraceRecord(s.ticks * self.period_ns, result.q, result.qd, seg.end_q,
                                 seg.end_qd, self._flags(s, 0), tick.applied_seq, s.id,
                                 tick.last_valid_ns)  # fmt: skip
            self.trace.append(record)
        return tick

    # ------------------------------------------------------------- replies

    def _flags(self, s: _Session, extra: int) -> int:
        """The STATE flags now (plain ints: IntFlag arithmetic costs microseconds a bit)."""
        flags = s.tick_flags | extra
        if self.lockstep:
            flags |= _LOCKSTEP
        last = self.robot.last
        if last.warning:
            flags |= _SIM_WARNING
        for j, on in enumerate(last.saturated.tolist()):
            if on:
                flags |= 1 << (SATURATED_SHIFT + j)
        return flags

    def _send(self, packet: Ack | State, peer: tuple) -> bytes:
        data = encode(packet, self._key)
        self._send_bytes(data, peer)
        return data

    def _send_bytes(self, data: bytes, peer: tuple) -> None:
        with contextlib.suppress(OSError):  # the peer is gone; the watchdog stops the arm
            self._sock.sendto(data, peer)

    def _send_ack(self, peer: tuple, nonce: int, status: AckStatus, s: _Session | None) -> bytes:
        """Send an ACK; its bytes. Its q is where the reference is (at rest when OK), clipped
        into the range of motion: a valid setpoint."""
        flags = AckFlag.LOCKSTEP if self.lockstep else AckFlag(0)
        lim = self._limits
        header = Header(PacketType.ACK, 0 if s is None else s.id, ACK_SEQ, time.monotonic_ns())
        q = np.clip(self._run_ref.q, lim.q_min, lim.q_max)
        ack = Ack(header, nonce, self.rate_hz, status, int(flags), self.watchdog_ns,
                  self.buffer_ns, vector(q), vector(lim.q_min), vector(lim.q_max),
                  vector(lim.v_max), vector(self.stop_deceleration), ROM_ATOL, LIMIT_RTOL,
                  self.counters.wire(), self.lead_ns)  # fmt: skip
        return self._send(ack, peer)

    def _send_answers(self, s: _Session) -> None:
        """One REPLY state per decision recorded since the last call."""
        if s is not self.session:
            s.answers.clear()
            return
        answers, s.answers = s.answers, []
        for answer in answers:
            self._send_state(s, answer)

    def _send_state(self, s: _Session, answer: _Answer | None) -> None:
        """A STATE: the reading of the last tick run; a REPLY for ``answer`` when given."""
        s.tx_seq += 1
        last = self.robot.last
        if answer is None:
            seq, t_echo, refusal, joint, extra = (s.ack_seq, s.t_echo_ns, s.refusal,
                                                  s.refusal_joint, 0)  # fmt: skip
        else:
            seq, t_echo, refusal, joint, extra = (answer.seq, answer.t_echo_ns, answer.refusal,
                                                  answer.joint, _REPLY)  # fmt: skip
        if refusal is not Refusal.NONE:
            extra |= _REFUSED
        header = Header(PacketType.STATE, s.id, s.tx_seq, time.monotonic_ns())
        state = State(header, seq, s.applied_seq, t_echo, s.ticks * self.period_ns,
                      s.t_applied_ns, vector(last.q), vector(last.qd), vector(last.torque),
                      self._flags(s, extra), int(refusal), joint, self.counters.wire(),
                      s.rx & 0xFFFFFFFF)  # fmt: skip
        self._send(state, s.peer)
