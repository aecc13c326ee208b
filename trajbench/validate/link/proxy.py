"""A fault-injecting UDP proxy between a link client and a robot, for tests and for users.

Clients talk to the proxy's listen address; the proxy forwards to the target and sends the
target's answers back to the newest client address. Each datagram, in each direction, meets the
faults in this order: the cut-off (everything after ``cutoff_after_s`` from the first datagram
is dropped, both ways), loss, corruption (one random bit flipped), delay plus uniform jitter in
[-jitter, +jitter] (never below zero), and reordering (the datagram is held back and sent right
after the next one in its direction, or after :data:`REORDER_HOLD_S` if none comes).

Every decision is drawn from one seeded generator per direction, five numbers per datagram
whatever the outcome, so datagram i of a direction meets the same faults for the same seed.
"""

from __future__ import annotations

import heapq
import itertools
import select
import socket
import time
from dataclasses import dataclass, fields

import numpy as np

from trajbench.errors import InputError
from trajbench.validate.link.service import UdpService, bound_socket, check_duration, resolve

MAX_DELAY_S = 10.0
"""Longest delay, jitter and cut-off time accepted [s]."""

REORDER_HOLD_S = 0.05
"""Longest a datagram picked for reordering waits for the next one [s]."""

IDLE_WAIT_S = 0.1
"""Longest sleep of the proxy loop [s] (how fast it notices a stop request)."""

DIRECTIONS = ("up", "down")
"""``up``: client to robot; ``down``: robot to client."""


@dataclass(frozen=True)
class Faults:
    """What the proxy does to the datagrams.

    Attributes:
        loss: probability that a datagram is dropped [-].
        delay_s: delay added to every datagram [s].
        jitter_s: half-width of the uniform delay jitter [s].
        reorder: probability that a datagram is sent after the next one [-].
        corrupt: probability that one bit of a datagram is flipped [-].
        cutoff_after_s: drop everything from this long after the first datagram [s]; None: never.
        seed: seed of the fault draws.
    """

    loss: float = 0.0
    delay_s: float = 0.0
    jitter_s: float = 0.0
    reorder: float = 0.0
    corrupt: float = 0.0
    cutoff_after_s: float | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("loss", "reorder", "corrupt"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise InputError(f"must be a probability in [0, 1], got {value!r}", field=name)
        for name in ("delay_s", "jitter_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0 <= value <= MAX_DELAY_S):
                raise InputError(
                    f"must be a time in [0, {MAX_DELAY_S:g}] s, got {value!r} s", field=name
                )
        if self.cutoff_after_s is not None and not (
            np.isfinite(self.cutoff_after_s) and self.cutoff_after_s >= 0
        ):
            raise InputError(
                f"must be a finite time >= 0 s, got {self.cutoff_after_s!r}", field="cutoff_after_s"
            )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"must be an integer >= 0, got {self.seed!r}", field="seed")


@dataclass
class DirectionStats:
    """Datagram counts of one direction."""

    received: int = 0
    forwarded: int = 0
    dropped: int = 0
    corrupted: int = 0
    reordered: int = 0
    cut: int = 0

    def as_dict(self) -> dict[str, int]:
        """The counts by name."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


class FaultProxy(UdpService):
    """The proxy: a listen socket for clients, one socket toward the target.

    Args:
        listen: host and port to listen on (port 0: any free port, see :attr:`address`).
        target: host and port of the robot.
        faults: the faults to inject.

    Raises:
        InputError: the listen address cannot be bound, or the target does not resolve.
    """

    thread_name = "trajbench-proxy"

    def __init__(self, listen: tuple[str, int], target: tuple[str, int], faults: Faults) -> None:
        super().__init__()
        self.faults = faults
        self.target = target
        self.stats = {d: DirectionStats() for d in DIRECTIONS}
        seeds = np.random.SeedSequence(faults.seed).spawn(len(DIRECTIONS))
        self._rng = {d: np.random.default_rng(s) for d, s in zip(DIRECTIONS, seeds, strict=True)}
        family, target_address = resolve(*target, "target")
        self._listen = bound_socket(*listen, "listen")
        self._upstream = socket.socket(family, socket.SOCK_DGRAM)
        self._upstream.setblocking(False)
        try:
            self._upstream.connect(target_address)  # the kernel passes only the target's datagrams
        except OSError as exc:
            self.close()
            raise InputError(
                f"cannot send to {target[0]}:{target[1]}: {exc.strerror or exc}", field="target"
            ) from None
        self._client: tuple | None = None
        self._first_ns: int | None = None
        self._queue: list[tuple[int, int, str, bytes]] = []  # (due ns, order, direction, data)
        self._held: dict[str, tuple[int, bytes] | None] = dict.fromkeys(DIRECTIONS)
        self._order = itertools.count()

    def _bound_socket(self) -> socket.socket:
        return self._listen

    def _sockets(self) -> tuple[socket.socket, ...]:
        return (self._listen, self._upstream)

    def serve(self, duration_s: float | None = None) -> None:
        """Forward until :meth:`close` (or for ``duration_s`` seconds)."""
        duration_s = check_duration(duration_s)
        end = None if duration_s is None else time.monotonic_ns() + round(duration_s * 1e9)
        socks = [self._listen, self._upstream]
        while not self._stop.is_set():
            now = time.monotonic_ns()
            if end is not None and now >= end:
                break
            wait = IDLE_WAIT_S
            if self._queue:
                wait = min(wait, max(0.0, (self._queue[0][0] - now) / 1e9))
            for held in self._held.values():
                if held is not None:
                    wait = min(wait, max(0.0, (held[0] - now) / 1e9))
            readable, _, _ = select.select(socks, [], [], wait)
            for sock in readable:
                self._drain(sock)
            self._release(time.monotonic_ns())

    def _drain(self, sock: socket.socket) -> None:
        while True:
            try:
                data, peer = sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                continue
            if sock is self._listen:
                self._client = peer
                self._admit("up", data)
            else:
                self._admit("down", data)

    def _admit(self, direction: str, data: bytes) -> None:
        f, st = self.faults, self.stats[direction]
        now = time.monotonic_ns()
        u_loss, u_corrupt, u_bit, u_reorder, u_jitter = self._rng[direction].random(5)
        st.received += 1
        if self._first_ns is None:
            self._first_ns = now
        if f.cutoff_after_s is not None and now - self._first_ns >= f.cutoff_after_s * 1e9:
            st.cut += 1
            return
        if u_loss < f.loss:
            st.dropped += 1
            return
        if u_corrupt < f.corrupt and data:
            bit = min(int(u_bit * len(data) * 8), len(data) * 8 - 1)
            buf = bytearray(data)
            buf[bit // 8] ^= 1 << (bit % 8)
            data = bytes(buf)
            st.corrupted += 1
        delay = max(0.0, f.delay_s + (2.0 * u_jitter - 1.0) * f.jitter_s)
        due = now + round(delay * 1e9)
        if u_reorder < f.reorder and self._held[direction] is None:
            st.reordered += 1
            self._held[direction] = (due + round(REORDER_HOLD_S * 1e9), data)
            return
        heapq.heappush(self._queue, (due, next(self._order), direction, data))
        held = self._held[direction]
        if held is not None:  # the held datagram goes right after this one
            heapq.heappush(self._queue, (due, next(self._order), direction, held[1]))
            self._held[direction] = None

    def _release(self, now: int) -> None:
        for direction, held in self._held.items():
            if held is not None and held[0] <= now:
                heapq.heappush(self._queue, (held[0], next(self._order), direction, held[1]))
                self._held[direction] = None
        while self._queue and self._queue[0][0] <= now:
            _, _, direction, data = heapq.heappop(self._queue)
            try:
                if direction == "up":
                    self._upstream.send(data)
                elif self._client is not None:
                    self._listen.sendto(data, self._client)
                else:
                    continue
            except OSError:
                continue
            self.stats[direction].forwarded += 1
