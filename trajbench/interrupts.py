"""Ctrl-C and SIGTERM, honoured wherever the work is.

While :func:`handling_interrupts` is active (the runner, the validator), SIGINT and SIGTERM set a
pending flag and raise :class:`KeyboardInterrupt` (:class:`Terminated` for SIGTERM) in the main
thread. Solvers written in C++ see the signal too: CasADi checks for a pending Python signal
between IPOPT iterations and stops, but it reports the stop as an ordinary solver failure. Every
place that turns exceptions into a status (the planner base class, the worker, the jerk optimum)
therefore calls :func:`raise_if_pending` first, so that an interrupt is never recorded as a failed
run and never lets an experiment be stored as complete.

Pool workers ignore both signals and die with their parent (:func:`die_with_parent`); the parent
stops them when it is interrupted.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from types import FrameType

PARENT_POLL_S = 0.5
"""How often a worker checks that its parent is alive, where the kernel cannot tell it [s]."""

_PR_SET_PDEATHSIG = 1
"""Linux prctl(2) option: the signal a process gets when its parent dies."""

_pending: int | None = None


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised as an interrupt so that unfinished work is cleaned up."""


class Interrupted(KeyboardInterrupt):
    """An interrupt after the interrupted work was cleaned up; says what was kept.

    Args:
        message: one line for the user (what was removed or kept, how to continue).
    """

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


def _handler(signum: int, frame: FrameType | None) -> None:
    global _pending
    first = _pending is None
    _pending = signum
    if first or signum == signal.SIGINT:
        raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def pending() -> int | None:
    """The signal number of an interrupt that arrived and was not handled yet, or None."""
    return _pending


def raise_if_pending() -> None:
    """Raise the pending interrupt again (call it before turning an exception into a status).

    Raises:
        KeyboardInterrupt: :class:`Terminated` for SIGTERM, when an interrupt is pending.
    """
    if _pending is not None:
        raise Terminated() if _pending == signal.SIGTERM else KeyboardInterrupt()


@contextlib.contextmanager
def handling_interrupts() -> Iterator[None]:
    """SIGINT and SIGTERM raise in the main thread and stay pending until the block ends.

    Outside the main thread (where Python cannot set handlers) the block changes nothing.
    """
    global _pending
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    _pending = None
    for s in previous:
        signal.signal(s, _handler)
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        _pending = None


def die_with_parent(parent: int | None = None) -> None:
    """For a worker process: ignore Ctrl-C (the parent decides; it ends workers with SIGTERM),
    and exit at once when the parent dies, even by SIGKILL.

    On Linux the kernel sends SIGKILL on the parent's death (``prctl(PR_SET_PDEATHSIG)``);
    elsewhere a daemon thread polls the parent's pid every :data:`PARENT_POLL_S`.

    Args:
        parent: the pid of the process that started this one, as that process knew it. A worker
            called while it was still starting cannot tell its parent from the process it was
            handed to when the parent died (``os.getppid()`` is then that process); with
            ``parent`` it exits at once instead of outliving it. Default: ``os.getppid()``.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    parent = os.getppid() if parent is None else parent
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # the parent died before the kernel was told
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="trajbench-parent-watch", daemon=True).start()
