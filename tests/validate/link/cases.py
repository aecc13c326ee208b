"""Shared pieces of the robot-link tests: a key, short plans, a server on 127.0.0.1 in a thread."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator

import numpy as np

from trajbench.registry import make
from trajbench.robot import load_profile
from trajbench.types import Keypoints, Trajectory
from trajbench.validate.link.server import LinkServer
from trajbench.validate.link.sim import SimRobot
from trajbench.validate.mujoco_model import ExoModel

KEY = bytes(range(32))
"""The shared key of the tests (never a real one)."""

LOOPBACK = "127.0.0.1"

WAIT_S = 10.0
"""Longest a test waits for the server to catch up with what it was sent [s]."""


def short_plan(duration: float = 2.0) -> Trajectory:
    """A rest-to-rest quintic plan of all four joints (15-50 deg), 10 ms samples."""
    t = np.linspace(0.0, duration, 5)
    q0, amp = np.deg2rad([-10, -20, 40, 0]), np.deg2rad([15, 30, 50, 30])
    q = q0 + amp * np.sin(np.pi * t / duration)[:, None] ** 2
    result = make("quintic").plan(
        Keypoints(t, q), load_profile().limits, rng=np.random.default_rng(0)
    )
    assert result.trajectory is not None, result.message
    return result.trajectory


@contextlib.contextmanager
def running_server(
    *, lockstep: bool, home: np.ndarray | None = None, rate_hz: float = 100.0, **kwargs: object
) -> Iterator[LinkServer]:
    """A :class:`LinkServer` with tracing on, serving in a thread on 127.0.0.1 until the block
    ends."""
    robot = SimRobot(ExoModel(), 1.0 / rate_hz, home=home)
    server = LinkServer(robot, KEY, host=LOOPBACK, lockstep=lockstep, trace=True, **kwargs)
    server.start()
    try:
        yield server
    finally:
        server.close()


def wait_for(condition: Callable[[], bool], timeout_s: float = WAIT_S) -> bool:
    """Poll ``condition`` every millisecond until it holds or ``timeout_s`` passes."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.001)
    return condition()
