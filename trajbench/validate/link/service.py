"""What the link's UDP services (the simulated robot, the fault proxy) share: an address, a
background thread, and a clean stop."""

from __future__ import annotations

import math
import socket
import threading
from abc import ABC, abstractmethod
from typing import Self

from trajbench.errors import InputError

MAX_DURATION_S = 366 * 86400.0
"""Longest ``--duration-s`` [s]: 366 days (serving longer is serving until stopped, the default;
a time beyond the clock's range, such as 1e308 s, cannot be scheduled)."""


def check_duration(duration_s: float | None) -> float | None:
    """``duration_s`` [s] of :meth:`UdpService.serve` when it is None or a time in
    [0, :data:`MAX_DURATION_S`].

    Raises:
        InputError: NaN, infinite, negative or beyond :data:`MAX_DURATION_S`.
    """
    if duration_s is None:
        return None
    value = float(duration_s)
    if not (math.isfinite(value) and 0 <= value <= MAX_DURATION_S):
        raise InputError(
            f"must be a time from 0 to {MAX_DURATION_S:.0f} s (366 days), got {duration_s!r} "
            "(leave it out to serve until stopped)",
            field="duration-s",
            value=duration_s,
        )
    return value


def resolve(host: str, port: int, field: str) -> tuple[int, tuple]:
    """The address family and socket address of ``host:port`` for a UDP socket.

    Raises:
        InputError: the host does not resolve.
    """
    try:
        info = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
    except (OSError, UnicodeError) as exc:
        raise InputError(
            f"cannot resolve host {host!r}: {getattr(exc, 'strerror', None) or exc}",
            field=field,
            value=host,
        ) from None
    return info[0], info[4]


def bound_socket(host: str, port: int, field: str) -> socket.socket:
    """A non-blocking UDP socket bound to ``host:port`` (port 0: any free port).

    Raises:
        InputError: the host does not resolve or the address cannot be bound.
    """
    family, address = resolve(host, port, field)
    sock = socket.socket(family, socket.SOCK_DGRAM)
    try:
        sock.bind(address)
    except OSError as exc:
        sock.close()
        shown = f"[{host}]" if ":" in host else host
        raise InputError(
            f"cannot bind {shown}:{port}: {exc.strerror or exc}", field=field, value=host
        ) from None
    sock.setblocking(False)
    return sock


class UdpService(ABC):
    """A UDP service that serves in the caller's thread or a background one.

    A subclass calls ``super().__init__()``, binds the socket clients send to and returns it from
    :meth:`_bound_socket`, lists every socket it owns in :meth:`_sockets`, and implements
    :meth:`serve`, which returns once ``self._stop`` is set.
    """

    thread_name = "trajbench-udp"

    def __init__(self) -> None:
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @abstractmethod
    def serve(self, duration_s: float | None = None) -> None:
        """Serve until :meth:`close` (or for ``duration_s`` seconds)."""

    @abstractmethod
    def _bound_socket(self) -> socket.socket:
        """The socket clients send to."""

    @abstractmethod
    def _sockets(self) -> tuple[socket.socket, ...]:
        """Every socket the service owns (closed by :meth:`close`)."""

    @property
    def address(self) -> tuple[str, int]:
        """The bound host and port clients send to."""
        host, port = self._bound_socket().getsockname()[:2]
        return host, port

    @property
    def url(self) -> str:
        """The link address clients use, ``udp://HOST:PORT`` (IPv6 hosts in brackets)."""
        host, port = self.address
        return f"udp://[{host}]:{port}" if ":" in host else f"udp://{host}:{port}"

    def start(self) -> Self:
        """Serve in a background thread (returns self, for ``with service.start():``)."""
        self._thread = threading.Thread(target=self.serve, name=self.thread_name, daemon=True)
        self._thread.start()
        return self

    def request_stop(self) -> None:
        """Ask :meth:`serve` to return (safe from a signal handler or another thread)."""
        self._stop.set()

    def close(self, timeout_s: float = 5.0) -> None:
        """Stop serving and close the sockets."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
        for sock in self._sockets():
            sock.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
