"""What the simulated robot's server logs: sessions, refused HELLOs, refusals and watchdog trips.

One line per event on the ``trajbench.validate.link.events`` logger at INFO (``trajbench robot
serve`` prints them as ``robot: HH:MM:SS.mmm ...``). Events that come in bursts are logged once
when the burst starts and summarised when it ends: a refused setpoint halts its session, and the
client's later setpoints are then refused as LATCHED, often hundreds of them; a client with the
wrong rate retries its HELLO ten times a second. A burst ends after :data:`BURST_GAP_S` without
another event of its kind, or with its session.

Logging must not stall the server's real-time loop: the lines are few (a burst is two lines),
formatted only when logged, and written by the handler the application installs.
"""

from __future__ import annotations

import collections
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from trajbench.types import JOINT_NAMES

log = logging.getLogger(__name__)

BURST_GAP_S = 1.0
"""A burst of events of one kind ends after this long without another [s]."""


def session_name(session_id: int) -> str:
    """How the log names a session: its 64-bit id in hex."""
    return f"{session_id:016x}"


def peer_name(peer: Sequence) -> str:
    """``host:port`` of a socket address (IPv6 hosts in brackets)."""
    host, port = peer[0], peer[1]
    return f"[{host}]:{port}" if ":" in str(host) else f"{host}:{port}"


@dataclass
class _Burst:
    label: str
    first_ns: int
    last_ns: int
    suppressed: collections.Counter = field(default_factory=collections.Counter)


class ServerLog:
    """The server's event log, with bursts of one kind summarised.

    Args:
        emit: where lines go (default: :data:`log` at INFO).
    """

    def __init__(self, emit: Callable[[str], None] | None = None) -> None:
        self._emit = emit or log.info
        self._bursts: dict[tuple, _Burst] = {}

    def line(self, message: str) -> None:
        """Log one line now."""
        self._emit(message)

    def burst(
        self, key: tuple, now_ns: int, what: str, first: Callable[[], str], label: str
    ) -> None:
        """One event of a burst: logged (``first()``) when it starts a burst, else counted.

        Args:
            key: the burst's identity (kind, then session or peer).
            now_ns: monotonic time of the event [ns].
            what: the name it is counted under in the summary (e.g. a refusal code).
            first: the line to log when the event starts a burst.
            label: what the summary line starts with (e.g. ``session ID: setpoints refused``).
        """
        b = self._bursts.get(key)
        if b is not None and now_ns - b.last_ns > BURST_GAP_S * 1e9:
            self._end(key)
            b = None
        if b is None:
            self._bursts[key] = _Burst(label, now_ns, now_ns)
            self._emit(first())
        else:
            b.last_ns = now_ns
            b.suppressed[what] += 1

    def flush(self, now_ns: int, *, key_prefix: tuple | None = None) -> None:
        """End the bursts that have been quiet for :data:`BURST_GAP_S` (and, with
        ``key_prefix``, every burst whose key starts with it, quiet or not)."""
        for key in list(self._bursts):
            quiet = now_ns - self._bursts[key].last_ns > BURST_GAP_S * 1e9
            if quiet or (key_prefix is not None and key[: len(key_prefix)] == key_prefix):
                self._end(key)

    def _end(self, key: tuple) -> None:
        b = self._bursts.pop(key)
        n = sum(b.suppressed.values())
        if n:
            kinds = ", ".join(f"{what} {count}" for what, count in sorted(b.suppressed.items()))
            span = (b.last_ns - b.first_ns) / 1e9
            self._emit(f"{b.label}: {n} more in {span:.2f} s ({kinds})")


def joint_label(joint: int) -> str:
    """``J3 elbow_flex`` for joint index 2."""
    return f"J{joint + 1} {JOINT_NAMES[joint]}" if 0 <= joint < len(JOINT_NAMES) else "all joints"


def degrees(values: Sequence[float] | np.ndarray) -> str:
    """Joint values in degrees, 2 decimals, comma-separated."""
    return ", ".join(f"{v:.2f}" for v in np.rad2deg(np.asarray(values, dtype=float)))
