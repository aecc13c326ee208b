"""The robot-link wire protocol, version 3: fixed-size little-endian UDP packets with an HMAC tag.

Every packet is a 32-byte header, a body whose size depends on the packet type, and a 16-byte
tag: HMAC-SHA256 over every byte before it with the shared key, truncated to its first 16 bytes
(HMAC-SHA-256-128, as in RFC 4868). The layouts, byte for byte, are in ``docs/link.md``; the
``struct`` formats below are the single source of them.

Decoding checks, in this order, and raises :class:`MalformedPacket` or :class:`BadTag`: length at
least header + tag, magic, version, known type, joint count, reserved bytes zero, the exact size
of the type, then the tag (constant-time comparison). Only then are the fields read. What the
fields mean (is a sequence number fresh, is a setpoint safe) is the receiver's business:
:class:`SequenceGuard` implements the "strictly increasing" rule the client applies to the
server's states.

Three things hold for every version (``docs/link.md``, versioning): the magic, version and type
bytes at offsets 0-5; the tag as the last 16 bytes over all the bytes before it; and, in a HELLO
and an ACK, the nonce as the uint64 at offset 32 (and in an ACK the status as the uint16 at
offset 48). So a server answers a HELLO of another version with BAD_VERSION and its nonce
(:func:`hello_nonce`), and a client recognises that answer (:func:`foreign_ack`).
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import struct
from dataclasses import dataclass
from typing import Any
from urllib.parse import SplitResult, urlsplit

from trajbench.errors import InputError, TrajbenchError
from trajbench.types import N_JOINTS

VERSION = 3
"""Protocol version carried in every header (3: the ACK carries the lead a setpoint may have;
STOP and refusals are prompt; a HELLO is retried with its nonce; see ``docs/link.md``)."""

MAGIC = b"TBLK"
"""First four bytes of every packet."""

TAG_SIZE = 16
"""Bytes of the truncated HMAC-SHA256 tag at the end of every packet."""

MIN_RATE_HZ = 100.0
"""Slowest stream rate [Hz] the link supports."""

MAX_RATE_HZ = 1000.0
"""Fastest stream rate [Hz] the link supports."""

RATE_RTOL = 1e-6
"""A HELLO's rate is the server's when they differ by at most this fraction of the server's."""

URL_SCHEME = "udp"
"""Scheme of a link address, ``udp://HOST:PORT``."""

MAX_PORT = 65535
"""Largest UDP port."""

NO_JOINT = 255
"""``refusal_joint`` value when a refusal concerns no single joint."""


class PacketType(enum.IntEnum):
    """The ``type`` byte of the header."""

    HELLO = 1
    ACK = 2
    SETPOINT = 3
    STATE = 4
    STOP = 5


class StateFlag(enum.IntFlag):
    """Bits of a STATE packet's ``flags`` (bits 16-19: drive J1..J4 saturated in the last
    period)."""

    ACTIVE = 1 << 0  # the session is open and the robot follows its setpoints
    HOLDING = 1 << 1  # the reference is a hold (no setpoint yet, or stopped after a refusal)
    STOPPING = 1 << 2  # a controlled stop is decelerating the arm
    WATCHDOG = 1 << 3  # the watchdog tripped (latched until a new session)
    STOPPED = 1 << 4  # the client sent STOP (latched until a new session)
    REFUSED = 1 << 5  # REPLY: this setpoint was refused; else: the newest answered one was
    LOCKSTEP = 1 << 6  # the server runs lock-step
    REPLY = 1 << 7  # this state answers the setpoint or stop ack_seq
    SIM_WARNING = 1 << 8  # MuJoCo raised a warning (diverging simulation)
    COASTING = 1 << 9  # no new setpoint this period: the reference coasts on the last one
    HALTED = 1 << 10  # a refused setpoint stopped the session (latched until a new session)
    SATURATED_J1 = 1 << 16
    SATURATED_J2 = 1 << 17
    SATURATED_J3 = 1 << 18
    SATURATED_J4 = 1 << 19


SATURATED_SHIFT = 16
"""Bit of J1's saturation flag; J2..J4 follow."""


class Refusal(enum.IntEnum):
    """Why the server refused a setpoint (``refusal`` byte of a STATE packet)."""

    NONE = 0
    NOT_FINITE = 1  # q or qd is NaN or infinite
    RANGE = 2  # q outside the range of motion
    VELOCITY = 3  # |qd| above V_max
    SEGMENT_SPEED = 4  # reaching q within one period from the current reference exceeds V_max
    LATCHED = 5  # the session is stopped (refusal, watchdog or STOP): no motion until a new one
    EARLY = 6  # real time: it arrived more than the ACK's lead_ns before its tick began


class AckStatus(enum.IntEnum):
    """``status`` of an ACK packet; anything but OK means no session was opened."""

    OK = 0
    BAD_VERSION = 1  # the server speaks another protocol version (the ACK's header says which)
    BAD_RATE = 2  # the requested rate is not the server's (the ACK's rate_hz says which)
    BAD_JOINTS = 3  # the joint count is not the server's
    BUSY = 4  # another client's session is alive
    STOPPING = 5  # the arm is still stopping: a HELLO is answered OK once the reference holds


class AckFlag(enum.IntFlag):
    """Bits of an ACK packet's ``flags``."""

    LOCKSTEP = 1 << 0


COUNTER_NAMES = ("applied", "malformed", "bad_auth", "replayed", "late", "refused", "watchdog")
"""The server-wide cumulative counters carried by ACK and STATE packets, in wire order."""

HEADER = struct.Struct("<4sBBBBQIIQ")
"""magic, version, type, n_joints, reserved, session id, seq, reserved, t_ns: 32 bytes."""

_Q = f"{N_JOINTS}d"
_COUNTERS = f"{len(COUNTER_NAMES)}I"
BODIES: dict[PacketType, struct.Struct] = {
    PacketType.HELLO: struct.Struct("<Qd"),
    PacketType.ACK: struct.Struct(f"<QdHHIQQ{_Q}{_Q}{_Q}{_Q}{_Q}dd{_COUNTERS}I"),
    PacketType.SETPOINT: struct.Struct(f"<{_Q}{_Q}"),
    PacketType.STATE: struct.Struct(f"<IIQQQ{_Q}{_Q}{_Q}IBBH{_COUNTERS}I"),
    PacketType.STOP: struct.Struct("<"),
}
"""Body layout of each packet type (after the header, before the tag)."""

SIZES: dict[PacketType, int] = {t: HEADER.size + b.size + TAG_SIZE for t, b in BODIES.items()}
"""Total size [bytes] of each packet type: HELLO 64, ACK 296, SETPOINT 112, STATE 216, STOP 48."""

MIN_SIZE = HEADER.size + TAG_SIZE

NONCE_OFFSET = 32
"""Offset of the uint64 nonce in a HELLO and an ACK, in every protocol version."""

ACK_STATUS_OFFSET = 48
"""Offset of the uint16 status in an ACK, in every protocol version."""

ACK_SEQ = 1
"""The seq of every ACK (the server's first packet of a session, or its only one when refused)."""

Vector = tuple[float, float, float, float]


class ProtocolError(TrajbenchError):
    """A datagram that is not a valid packet of this protocol and key."""


class MalformedPacket(ProtocolError):
    """Wrong length, magic, type, joint count, reserved bytes or size for its type.

    Attributes:
        version: the header's version byte when the packet was long enough to have one.
        packet_type: the header's type byte when there was one.
        check: the check that failed: ``length``, ``magic``, ``version``, ``type``, ``joints``,
            ``reserved``, ``size`` or ``field``.
    """

    def __init__(
        self,
        message: str,
        version: int | None = None,
        packet_type: int | None = None,
        check: str = "field",
    ) -> None:
        super().__init__(message)
        self.version = version
        self.packet_type = packet_type
        self.check = check


class BadTag(ProtocolError):
    """A well-formed packet whose HMAC tag does not match the key."""


@dataclass(frozen=True)
class Header:
    """The fields every packet carries.

    Attributes:
        type: the packet type.
        session: session id (0 in HELLO).
        seq: sequence number: the client's setpoint/stop counter, or the server's packet counter.
        t_ns: the sender's monotonic clock when it built the packet [ns].
        version: protocol version.
    """

    type: PacketType
    session: int
    seq: int
    t_ns: int
    version: int = VERSION


@dataclass(frozen=True)
class Hello:
    """Client -> server: open a session.

    Attributes:
        nonce: the client's random 64-bit nonce, echoed in the ACK.
        rate_hz: the stream rate the client will send at [Hz].
    """

    header: Header
    nonce: int
    rate_hz: float


@dataclass(frozen=True)
class Ack:
    """Server -> client: the answer to a HELLO.

    Attributes:
        nonce: the HELLO's nonce.
        rate_hz: the server's stream rate [Hz].
        status: OK, or why no session was opened.
        flags: :class:`AckFlag` bits.
        watchdog_ns: the watchdog timeout [ns].
        buffer_ns: the server's jitter buffer [ns] (0: lock-step, no deadlines).
        q: where the robot's reference holds [rad], 4 values, within [q_min, q_max]: a setpoint
            (q, 0) is taken as a session's first.
        q_min: lower end of the range of motion it enforces [rad], 4 values.
        q_max: upper end of the range of motion [rad], 4 values.
        v_max: speed limit V_max [rad/s], 4 values.
        stop_decel: deceleration of its controlled stop [rad/s^2], 4 values.
        q_atol: tolerance of the range check [rad] (q in [q_min - q_atol, q_max + q_atol]).
        v_rtol: relative tolerance of the speed checks [-] (speeds up to V_max (1 + v_rtol)).
        counters: the server-wide counters (:data:`COUNTER_NAMES`).
        lead_ns: real time: the longest a setpoint may arrive before its tick begins [ns] (the
            jitter buffer + one period + 100 ms; 0 in lock-step, where there is no wall clock).
    """

    header: Header
    nonce: int
    rate_hz: float
    status: AckStatus
    flags: int
    watchdog_ns: int
    buffer_ns: int
    q: Vector
    q_min: Vector
    q_max: Vector
    v_max: Vector
    stop_decel: Vector
    q_atol: float
    v_rtol: float
    counters: tuple[int, ...]
    lead_ns: int = 0


@dataclass(frozen=True)
class Setpoint:
    """Client -> server: the joint target for one stream period.

    Attributes:
        q: joint angles [rad], 4 values.
        qd: joint velocities [rad/s], 4 values.
    """

    header: Header
    q: Vector
    qd: Vector


@dataclass(frozen=True)
class State:
    """Server -> client: what the encoders saw.

    Attributes:
        ack_seq: sequence number of the setpoint (or stop) this state answers; with
            ``StateFlag.REPLY`` unset, the newest one accepted.
        applied_seq: the setpoint whose segment the physics ran last (0: none yet).
        t_echo_ns: the client's ``t_ns`` of setpoint ``ack_seq``, echoed [ns].
        t_sim_ns: simulation time of this reading since the session started [ns].
        t_applied_ns: simulation time at which setpoint ``applied_seq``'s segment began [ns].
        q: joint angles [rad], 4 values.
        qd: joint velocities [rad/s], 4 values.
        torque: drive torques [N m], 4 values.
        flags: :class:`StateFlag` bits.
        refusal: the newest refusal of the session (:class:`Refusal`).
        refusal_joint: the joint (0..3) that refusal concerns, or :data:`NO_JOINT`.
        counters: the server-wide counters (:data:`COUNTER_NAMES`).
        session_rx: authenticated setpoints of this session the server has received.
    """

    header: Header
    ack_seq: int
    applied_seq: int
    t_echo_ns: int
    t_sim_ns: int
    t_applied_ns: int
    q: Vector
    qd: Vector
    torque: Vector
    flags: int
    refusal: int
    refusal_joint: int
    counters: tuple[int, ...]
    session_rx: int


@dataclass(frozen=True)
class Stop:
    """Client -> server: end the session with a controlled stop."""

    header: Header


Packet = Hello | Ack | Setpoint | State | Stop


def tag(key: bytes, data: bytes) -> bytes:
    """The 16-byte tag of ``data``: HMAC-SHA256(key, data) truncated to :data:`TAG_SIZE`."""
    return hmac.new(key, data, hashlib.sha256).digest()[:TAG_SIZE]


def _fields(packet: Packet) -> tuple:
    if isinstance(packet, Hello):
        return (packet.nonce, packet.rate_hz)
    if isinstance(packet, Ack):
        return (packet.nonce, packet.rate_hz, int(packet.status), 0, int(packet.flags),
                packet.watchdog_ns, packet.buffer_ns, *packet.q, *packet.q_min, *packet.q_max,
                *packet.v_max, *packet.stop_decel, packet.q_atol, packet.v_rtol,
                *packet.counters, packet.lead_ns)  # fmt: skip
    if isinstance(packet, Setpoint):
        return (*packet.q, *packet.qd)
    if isinstance(packet, State):
        return (packet.ack_seq, packet.applied_seq, packet.t_echo_ns, packet.t_sim_ns,
                packet.t_applied_ns, *packet.q, *packet.qd, *packet.torque, int(packet.flags),
                packet.refusal, packet.refusal_joint, 0, *packet.counters,
                packet.session_rx)  # fmt: skip
    return ()


def encode(packet: Packet, key: bytes) -> bytes:
    """The bytes of ``packet`` with its tag.

    Raises:
        struct.error: a field does not fit its type (e.g. a negative or > 2^32 sequence number).
    """
    h = packet.header
    head = HEADER.pack(MAGIC, h.version, int(h.type), N_JOINTS, 0, h.session, h.seq, 0, h.t_ns)
    data = head + BODIES[h.type].pack(*_fields(packet))
    return data + tag(key, data)


def decode(data: bytes, key: bytes) -> Packet:
    """Check and parse one datagram.

    Args:
        data: the datagram as received.
        key: the shared key.

    Raises:
        MalformedPacket: length, magic, version, type, joint count, reserved bytes or size.
        BadTag: the tag does not match (corrupted, forged, or another key).
    """
    n = len(data)
    if n < MIN_SIZE:
        raise MalformedPacket(
            f"{n} bytes, shorter than the {MIN_SIZE}-byte header and tag", check="length"
        )
    magic, version, ptype, n_joints, rsv1, session, seq, rsv2, t_ns = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise MalformedPacket(f"magic {magic!r}, expected {MAGIC!r}", check="magic")
    if version != VERSION:
        raise MalformedPacket(f"version {version}, expected {VERSION}", version, ptype, "version")
    try:
        kind = PacketType(ptype)
    except ValueError:
        raise MalformedPacket(f"unknown packet type {ptype}", version, ptype, "type") from None
    if n_joints != N_JOINTS:
        raise MalformedPacket(f"joint count {n_joints}, expected {N_JOINTS}", version, ptype,
                              "joints")  # fmt: skip
    if rsv1 or rsv2:
        raise MalformedPacket("header reserved bytes", version, ptype, "reserved")
    if kind is PacketType.HELLO and (session or seq):
        raise MalformedPacket(f"HELLO with session {session} and seq {seq}, expected 0 and 0",
                              version, ptype, "reserved")  # fmt: skip
    if n != SIZES[kind]:
        raise MalformedPacket(f"{kind.name} of {n} bytes, expected {SIZES[kind]}", version, ptype,
                              "size")  # fmt: skip
    check_tag(data, key)
    header = Header(kind, session, seq, t_ns, version)
    f = BODIES[kind].unpack_from(data, HEADER.size)
    return _build(header, f)


def check_tag(data: bytes, key: bytes) -> None:
    """Raise :class:`BadTag` unless the last :data:`TAG_SIZE` bytes tag the rest with ``key``.

    The rule holds for every protocol version, so a server can authenticate a HELLO of a version
    it does not speak before answering it.
    """
    if not hmac.compare_digest(data[-TAG_SIZE:], tag(key, data[:-TAG_SIZE])):
        raise BadTag("HMAC tag does not match the key")


def hello_nonce(data: bytes, key: bytes) -> int | None:
    """The nonce of an authentic HELLO of any protocol version, else None.

    Reads only what every version shares (the magic, the type byte, the nonce at
    :data:`NONCE_OFFSET`, the tag at the end), so that a HELLO this version cannot decode (another
    version, another joint count) can be answered with its own nonce.
    """
    if len(data) < NONCE_OFFSET + 8 + TAG_SIZE or data[:4] != MAGIC:
        return None
    if data[5] != PacketType.HELLO:
        return None
    try:
        check_tag(data, key)
    except BadTag:
        return None
    return int.from_bytes(data[NONCE_OFFSET : NONCE_OFFSET + 8], "little")


def foreign_ack(data: bytes, key: bytes) -> tuple[int, int, int] | None:
    """(version, nonce, status) of an authentic ACK of another protocol version, else None."""
    if len(data) < ACK_STATUS_OFFSET + 2 + TAG_SIZE or data[:4] != MAGIC:
        return None
    if data[4] == VERSION or data[5] != PacketType.ACK:
        return None
    try:
        check_tag(data, key)
    except BadTag:
        return None
    nonce = int.from_bytes(data[NONCE_OFFSET : NONCE_OFFSET + 8], "little")
    status = int.from_bytes(data[ACK_STATUS_OFFSET : ACK_STATUS_OFFSET + 2], "little")
    return data[4], nonce, status


def vector(values: Any) -> Vector:
    """Four joint values (a sequence or an array of shape (4,)) as a tuple of floats."""
    v = values
    return (float(v[0]), float(v[1]), float(v[2]), float(v[3]))


def _build(header: Header, f: tuple) -> Packet:
    j, c = N_JOINTS, len(COUNTER_NAMES)
    kind = header.type
    if kind is PacketType.HELLO:
        return Hello(header, f[0], f[1])
    if kind is PacketType.ACK:
        if f[3]:
            raise MalformedPacket("ACK reserved bytes", header.version, int(kind), "reserved")
        try:
            status = AckStatus(f[2])
        except ValueError:
            raise MalformedPacket(f"unknown ACK status {f[2]}", header.version, 2) from None
        v = [vector(f[7 + i * j : 7 + (i + 1) * j]) for i in range(5)]
        k = 7 + 5 * j
        return Ack(header, f[0], f[1], status, f[4], f[5], f[6], v[0], v[1], v[2], v[3], v[4],
                   f[k], f[k + 1], tuple(f[k + 2 : k + 2 + c]), f[k + 2 + c])  # fmt: skip
    if kind is PacketType.SETPOINT:
        return Setpoint(header, vector(f[:j]), vector(f[j : 2 * j]))
    if kind is PacketType.STATE:
        k = 5 + 3 * j
        if f[k + 3]:
            raise MalformedPacket("STATE reserved bytes", header.version, int(kind), "reserved")
        return State(header, f[0], f[1], f[2], f[3], f[4], vector(f[5 : 5 + j]),
                     vector(f[5 + j : 5 + 2 * j]), vector(f[5 + 2 * j : k]), f[k], f[k + 1],
                     f[k + 2], tuple(f[k + 4 : k + 4 + c]), f[k + 4 + c])  # fmt: skip
    return Stop(header)


class SequenceGuard:
    """Replay protection: a sequence number is fresh only if it exceeds every one seen before.

    One guard per session and direction. Strictly increasing (no window) because a setpoint
    older than the newest one is of no use to a position loop: a reordered packet is dropped as
    stale just as a replayed one is.
    """

    def __init__(self) -> None:
        self.last = 0

    def fresh(self, seq: int) -> bool:
        """True (and remember ``seq``) when ``seq`` is newer than every accepted one."""
        if seq <= self.last:
            return False
        self.last = seq
        return True


def parse_address(address: str) -> tuple[str, int]:
    """Host and port of a link address ``udp://HOST:PORT`` (IPv6 hosts in brackets).

    Raises:
        InputError: another scheme, no host, or no valid port.
    """
    try:
        parts = urlsplit(address)
    except ValueError:  # e.g. a bracketed host that is no IPv6 address
        parts = urlsplit("")
    if parts.scheme != URL_SCHEME:
        raise InputError(
            f"link address {address!r} must look like udp://HOST:PORT, e.g. udp://127.0.0.1:9870",
            field="address",
            value=address,
        )
    return _host_port(parts, address)


def parse_host_port(
    text: str, field: str = "address", *, any_port: bool = False
) -> tuple[str, int]:
    """Host and port of ``HOST:PORT`` (the proxy's ``--listen`` and ``--target``).

    Args:
        text: ``HOST:PORT``.
        field: the option name for error messages.
        any_port: accept port 0 (bind any free port).

    Raises:
        InputError: no host or no valid port.
    """
    try:
        parts = urlsplit("//" + text)
    except ValueError:
        parts = urlsplit("")
    return _host_port(parts, text, field, 0 if any_port else 1)


def _host_port(
    parts: SplitResult, text: str, field: str = "address", lowest: int = 1
) -> tuple[str, int]:
    try:
        host, port = parts.hostname, parts.port
    except ValueError:  # a port that is no number, or a bracketed host that is no IPv6 address
        host, port = None, None
    if not host or port is None or not lowest <= port <= MAX_PORT:
        raise InputError(
            f"{text!r} needs a host and a port {lowest}-{MAX_PORT}, e.g. 127.0.0.1:9870",
            field=field,
            value=text,
        )
    return host, port


def check_host_port(host: str, port: int, *, lowest: int = 0) -> tuple[str, int]:
    """``host`` and ``port`` for binding a socket (the server's ``--host`` and ``--port``).

    Args:
        host: a host name or address (IPv6 without brackets).
        port: a UDP port, ``lowest``-65535 (0: any free port).
        lowest: the smallest port accepted.

    Raises:
        InputError: an empty host, or a port outside the range.
    """
    if not isinstance(host, str) or not host.strip():
        raise InputError(
            "needs a host to bind, e.g. 127.0.0.1 (0.0.0.0: every interface)",
            field="host",
            value=host,
        )
    if isinstance(port, bool) or not isinstance(port, int) or not lowest <= port <= MAX_PORT:
        raise InputError(
            f"port {port!r} is outside {lowest}-{MAX_PORT} (0: any free port)",
            field="port",
            value=port,
        )
    return host, port


def check_rate(rate_hz: float, field: str = "rate") -> float:
    """``rate_hz`` as a float when it lies in [:data:`MIN_RATE_HZ`, :data:`MAX_RATE_HZ`].

    Raises:
        InputError: outside that range or not finite.
    """
    rate = float(rate_hz)
    if not MIN_RATE_HZ <= rate <= MAX_RATE_HZ:
        raise InputError(
            f"stream rate {rate_hz!r} Hz is outside the link's {MIN_RATE_HZ:g}-{MAX_RATE_HZ:g} Hz",
            field=field,
            value=rate_hz,
        )
    return rate


def rate_text(rate_hz: float) -> str:
    """A rate [Hz] as messages print it: every significant digit (15), so that 100.0002 Hz is
    not printed as 100 Hz, and whole rates without a decimal point."""
    return f"{rate_hz:.15g}"


def period_ns(rate_hz: float) -> int:
    """The stream period [ns] of ``rate_hz`` [Hz], rounded to the nanosecond."""
    return round(1e9 / rate_hz)
