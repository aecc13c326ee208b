"""Fixtures of the drive tests: the exoskeleton model and one rest-to-rest plan."""

from __future__ import annotations

import numpy as np
import pytest

from trajbench.registry import make
from trajbench.robot import load_profile
from trajbench.types import Keypoints, Trajectory
from trajbench.validate.mujoco_model import ExoModel


@pytest.fixture(scope="module")
def exo() -> ExoModel:
    return ExoModel()


@pytest.fixture(scope="module")
def plan() -> Trajectory:
    """A 3 s rest-to-rest motion of all four joints through 5 keypoints."""
    t = np.linspace(0.0, 3.0, 5)
    q0, amp = np.deg2rad([-10, -20, 40, 0]), np.deg2rad([15, 30, 50, 30])
    result = make("quintic").plan(Keypoints(t, q0 + amp * np.sin(np.pi * t / 3.0)[:, None] ** 2),
                                  load_profile().limits, rng=np.random.default_rng(0))  # fmt: skip
    assert result.trajectory is not None
    return result.trajectory
