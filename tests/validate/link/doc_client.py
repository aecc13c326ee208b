"""A robot-link client written from ``docs/link.md`` alone: Python's standard library only.

Nothing here comes from ``trajbench.validate.link``: the layouts below are the document's tables
(§2) typed in by hand (``tests/test_link_conformance.py`` checks them against the tables, cell
by cell), the constants are the document's lists, and the rules are its sections: the HELLO
retried every 100 ms with the same nonce until an ACK echoes it, and started over with a fresh one
after STOPPING (§4.1), every packet's
tag checked before anything is read (§3), a state taken only if its seq exceeds every one before
(§4.4). The conformance tests drive the server with it, so that the server and the document
cannot part ways unnoticed.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
import select
import socket
import struct
import time
from dataclasses import dataclass

# ------------------------------------------------------------------ §2, typed from the tables

VERSION = 3
MAGIC = b"TBLK"
JOINTS = 4
TAG = 16
HELLO, ACK, SETPOINT, STATE, STOP = 1, 2, 3, 4, 5

LAYOUTS: dict[str, list[tuple[int, int, str, str]]] = {
    "Header": [
        (0, 4, "char[4]", "magic"),
        (4, 1, "uint8", "version"),
        (5, 1, "uint8", "type"),
        (6, 1, "uint8", "joints"),
        (7, 1, "uint8", "reserved"),
        (8, 8, "uint64", "session"),
        (16, 4, "uint32", "seq"),
        (20, 4, "uint32", "reserved2"),
        (24, 8, "uint64", "t_ns"),
    ],
    "HELLO": [
        (32, 8, "uint64", "nonce"),
        (40, 8, "float64", "rate_hz"),
        (48, 16, "bytes", "tag"),
    ],
    "ACK": [
        (32, 8, "uint64", "nonce"),
        (40, 8, "float64", "rate_hz"),
        (48, 2, "uint16", "status"),
        (50, 2, "uint16", "reserved"),
        (52, 4, "uint32", "flags"),
        (56, 8, "uint64", "watchdog_ns"),
        (64, 8, "uint64", "buffer_ns"),
        (72, 32, "float64[4]", "q"),
        (104, 32, "float64[4]", "q_min"),
        (136, 32, "float64[4]", "q_max"),
        (168, 32, "float64[4]", "v_max"),
        (200, 32, "float64[4]", "stop_decel"),
        (232, 8, "float64", "q_atol"),
        (240, 8, "float64", "v_rtol"),
        (248, 28, "uint32[7]", "counters"),
        (276, 4, "uint32", "lead_ns"),
        (280, 16, "bytes", "tag"),
    ],
    "SETPOINT": [
        (32, 32, "float64[4]", "q"),
        (64, 32, "float64[4]", "qd"),
        (96, 16, "bytes", "tag"),
    ],
    "STATE": [
        (32, 4, "uint32", "ack_seq"),
        (36, 4, "uint32", "applied_seq"),
        (40, 8, "uint64", "t_echo_ns"),
        (48, 8, "uint64", "t_sim_ns"),
        (56, 8, "uint64", "t_applied_ns"),
        (64, 32, "float64[4]", "q"),
        (96, 32, "float64[4]", "qd"),
        (128, 32, "float64[4]", "torque"),
        (160, 4, "uint32", "flags"),
        (164, 1, "uint8", "refusal"),
        (165, 1, "uint8", "refusal_joint"),
        (166, 2, "uint16", "reserved"),
        (168, 28, "uint32[7]", "counters"),
        (196, 4, "uint32", "session_rx"),
        (200, 16, "bytes", "tag"),
    ],
    "STOP": [
        (32, 16, "bytes", "tag"),
    ],
}
"""Offset, size, type and field of every row of the document's packet tables."""

SIZES = {"HELLO": 64, "ACK": 296, "SETPOINT": 112, "STATE": 216, "STOP": 48}
"""Packet sizes, from the table headings."""

_STRUCT_CODES = {"uint8": "B", "uint16": "H", "uint32": "I", "uint64": "Q", "float64": "d",
                 "char": "s", "bytes": "s"}  # fmt: skip


def struct_format(rows: list[tuple[int, int, str, str]]) -> str:
    """A little-endian ``struct`` format of table rows (``char[4]`` -> ``4s``, ``float64[4]`` ->
    ``4d``, ``bytes`` of size n -> ``ns``)."""
    out = "<"
    for _, size, kind, _ in rows:
        base, _, count = kind.partition("[")
        n = int(count.rstrip("]")) if count else 1
        code = _STRUCT_CODES[base]
        out += f"{size}s" if base == "bytes" else (f"{n}{code}" if n > 1 or code == "s" else code)
    return out


def _fields(rows: list[tuple[int, int, str, str]], values: tuple) -> dict:
    """Field name -> value (arrays as tuples) from a flat ``struct`` unpacking."""
    out, i = {}, 0
    for _, _, kind, name in rows:
        base, _, count = kind.partition("[")
        n = int(count.rstrip("]")) if count and base not in ("char", "bytes") else 1
        out[name] = values[i] if n == 1 else tuple(values[i : i + n])
        i += n
    return out


FLAGS = {"ACTIVE": 0, "HOLDING": 1, "STOPPING": 2, "WATCHDOG": 3, "STOPPED": 4, "REFUSED": 5,
         "LOCKSTEP": 6, "REPLY": 7, "SIM_WARNING": 8, "COASTING": 9, "HALTED": 10}  # fmt: skip
"""STATE flag bits, from the flags table (16-19: SATURATED J1..J4)."""

REFUSALS = {"NONE": 0, "NOT_FINITE": 1, "RANGE": 2, "VELOCITY": 3, "SEGMENT_SPEED": 4,
            "LATCHED": 5, "EARLY": 6}  # fmt: skip
"""Refusal codes."""

STATUS = {"OK": 0, "BAD_VERSION": 1, "BAD_RATE": 2, "BAD_JOINTS": 3, "BUSY": 4, "STOPPING": 5}
"""ACK status codes."""

COUNTERS = ("applied", "malformed", "bad_auth", "replayed", "late", "refused", "watchdog")
"""The counters, in wire order."""

NO_JOINT = 255
RATE_RTOL = 1e-6  # §1
MAX_AHEAD_S = 0.1  # §5: lead_ns = buffer + P + this
HELLO_RETRY_S = 0.1  # §4.1


def flag(name: str) -> int:
    """The bit of STATE flag ``name``."""
    return 1 << FLAGS[name]


def tag(key: bytes, data: bytes) -> bytes:
    """§3: the first 16 bytes of HMAC-SHA256(key, data)."""
    return hmac.new(key, data, hashlib.sha256).digest()[:TAG]


def header(kind: int, session: int, seq: int, *, version: int = VERSION,
           joints: int = JOINTS) -> bytes:  # fmt: skip
    """The 32-byte header, t_ns = now."""
    fmt = struct_format(LAYOUTS["Header"])
    return struct.pack(fmt, MAGIC, version, kind, joints, 0, session, seq, 0, time.monotonic_ns())


def sealed(key: bytes, body: bytes) -> bytes:
    """``body`` with its tag."""
    return body + tag(key, body)


def parse(key: bytes, data: bytes) -> tuple[dict, dict] | None:
    """(header, body fields) of an authentic ACK or STATE of this version, else None (also for
    another version: see :func:`foreign_ack`)."""
    if len(data) < 32 + TAG or not hmac.compare_digest(data[-TAG:], tag(key, data[:-TAG])):
        return None
    h = _fields(LAYOUTS["Header"], struct.unpack_from(struct_format(LAYOUTS["Header"]), data))
    name = {ACK: "ACK", STATE: "STATE"}.get(h["type"])
    if h["magic"] != MAGIC or h["version"] != VERSION or name is None:
        return None
    if len(data) != SIZES[name]:
        return None
    rows = LAYOUTS[name][:-1]  # the tag is checked
    body = _fields(rows, struct.unpack_from(struct_format(rows), data, 32))
    return h, body


def foreign_ack(key: bytes, data: bytes) -> dict | None:
    """§2 versioning: the version, nonce (offset 32) and status (offset 48) of an authentic ACK
    of any version."""
    if len(data) < 50 + TAG or data[:4] != MAGIC or data[5] != ACK:
        return None
    if not hmac.compare_digest(data[-TAG:], tag(key, data[:-TAG])):
        return None
    return {"version": data[4], "nonce": struct.unpack_from("<Q", data, 32)[0],
            "status": struct.unpack_from("<H", data, 48)[0]}  # fmt: skip


@dataclass
class Received:
    """A state as received: its header and fields, and when it came [ns, monotonic]."""

    head: dict
    body: dict
    recv_ns: int

    def has(self, *names: str) -> bool:
        """True when every flag in ``names`` is set."""
        return all(self.body["flags"] & flag(n) for n in names)


class DocClient:
    """One client of the robot at ``address`` with ``key``.

    Attributes:
        session: the session id (0: none).
        seq: the client's setpoint/stop counter.
        states: every valid state received, in order.
        sent_t_ns: send time of each setpoint and stop, by seq.
    """

    def __init__(self, address: tuple[str, int], key: bytes) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect(address)
        self.key = key
        self.session = 0
        self.seq = 0
        self.last_state_seq = 0
        self.states: list[Received] = []
        self.sent_t_ns: dict[int, int] = {}
        self.hello_sent_ns = 0
        self.acks: list[bytes] = []

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()

    def __enter__(self) -> DocClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def send(self, data: bytes) -> None:
        """Send one datagram."""
        self.sock.send(data)

    def hello_bytes(self, nonce: int, rate_hz: float, *, version: int = VERSION,
                    joints: int = JOINTS, session: int = 0, seq: int = 0) -> bytes:  # fmt: skip
        """A HELLO (64 bytes; session and seq 0 unless asked otherwise)."""
        body = header(HELLO, session, seq, version=version, joints=joints)
        return sealed(self.key, body + struct.pack(struct_format(LAYOUTS["HELLO"][:-1]), nonce,
                                                   rate_hz))  # fmt: skip

    def hello(self, rate_hz: float, *, timeout_s: float = 2.0, wait_stopping: bool = True,
              **kw: int) -> dict:  # fmt: skip
        """§4.1: HELLO with a fresh nonce, the same HELLO again every 100 ms until an ACK echoes
        its nonce; after a STOPPING answer, 100 ms later a fresh nonce (unless
        ``wait_stopping`` is False). Returns the ACK's fields (with ``"head"``), or, for an ACK of
        another version, what every version shares; opens the session when the status is OK.
        ``hello_sent_ns`` is when the answered nonce was first sent."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            nonce = secrets.randbits(64) or 1
            data = self.hello_bytes(nonce, rate_hz, **kw)
            self.hello_sent_ns = time.monotonic_ns()
            ack = self._ack_of(data, nonce, end)
            if ack is None:
                break
            if ack.get("status") != STATUS["STOPPING"] or not wait_stopping:
                return ack
            time.sleep(max(0.0, min(HELLO_RETRY_S, end - time.monotonic())))
        raise TimeoutError("no ACK")

    def _ack_of(self, hello: bytes, nonce: int, end: float) -> dict | None:
        """Send ``hello`` every 100 ms until an ACK echoing ``nonce`` comes (None: ``end``)."""
        while time.monotonic() < end:
            self.send(hello)
            retry = min(end, time.monotonic() + HELLO_RETRY_S)
            while (left := retry - time.monotonic()) > 0:
                ready, _, _ = select.select([self.sock], [], [], left)
                if not ready:
                    continue
                data = self.sock.recv(4096)
                parsed = parse(self.key, data)
                if parsed is not None and parsed[0]["type"] == ACK:
                    head, ack = parsed
                    if ack["nonce"] == nonce:
                        self.acks.append(data)
                        ack["head"], ack["size"] = head, len(data)
                        if ack["status"] == STATUS["OK"]:
                            self.session, self.seq, self.last_state_seq = head["session"], 0, 1
                        return ack
                foreign = foreign_ack(self.key, data)
                if foreign is not None and foreign["nonce"] == nonce:
                    return foreign
        return None

    def setpoint_bytes(self, seq: int, q, qd) -> bytes:
        """A SETPOINT of the session numbered ``seq`` (112 bytes)."""
        body = header(SETPOINT, self.session, seq)
        fmt = struct_format(LAYOUTS["SETPOINT"][:-1])
        return sealed(self.key, body + struct.pack(fmt, *q, *qd))

    def setpoint(self, q, qd=(0.0,) * JOINTS, *, seq: int | None = None) -> int:
        """Send the next setpoint (or the one numbered ``seq``, which becomes the counter)."""
        self.seq = self.seq + 1 if seq is None else seq
        data = self.setpoint_bytes(self.seq, q, qd)
        self.sent_t_ns[self.seq] = struct.unpack_from("<Q", data, 24)[0]
        self.send(data)
        return self.seq

    def stop(self) -> int:
        """Send STOP (48 bytes)."""
        self.seq += 1
        self.send(sealed(self.key, header(STOP, self.session, self.seq)))
        return self.seq

    def receive(self, timeout_s: float) -> list[Received]:
        """The valid states arriving within ``timeout_s`` (§3 tag, this session, §4.4 seq)."""
        out: list[Received] = []
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0 or not out:
            ready, _, _ = select.select([self.sock], [], [], max(0.0, left))
            if not ready:
                break
            data = self.sock.recv(4096)
            recv_ns = time.monotonic_ns()
            parsed = parse(self.key, data)
            if parsed is None or parsed[0]["type"] != STATE:
                continue
            head, body = parsed
            if head["session"] != self.session or head["seq"] <= self.last_state_seq:
                continue
            self.last_state_seq = head["seq"]
            out.append(Received(head, body, recv_ns))
        self.states += out
        return out

    def until(self, deadline: float) -> None:
        """Read states until ``deadline`` (monotonic seconds)."""
        while (left := deadline - time.monotonic()) > 0:
            self.receive(left)

    def reply(self, seq: int, timeout_s: float = 5.0) -> Received:
        """The REPLY that answers ``seq`` (reading until it comes)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for r in self.states:
                if (
                    r.has("REPLY")
                    and r.body["ack_seq"] == seq
                    and r.head["session"] == self.session
                ):
                    return r
            self.receive(min(0.05, max(0.0, end - time.monotonic())))
        raise TimeoutError(f"no REPLY to {seq}")

    def replies(self, seq: int) -> list[Received]:
        """Every REPLY of this session received so far that answers ``seq``."""
        return [r for r in self.states if r.has("REPLY") and r.body["ack_seq"] == seq
                and r.head["session"] == self.session]  # fmt: skip
