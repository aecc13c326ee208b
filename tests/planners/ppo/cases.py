"""Shared inputs of the PPO planner's tests (tests/test_ppo_*.py): a short drinking-like trial."""

from __future__ import annotations

import numpy as np

from trajbench.types import Keypoints

K = 8
"""Keypoints of the synthetic trial."""

DURATION = 2.1
"""Duration of the synthetic trial [s]."""


def synthetic_keypoints() -> Keypoints:
    """K keypoints [rad] over DURATION [s]: smooth, at rest at both ends, elbow flexing and back."""
    t = np.linspace(0.0, DURATION, K)
    s = (1 - np.cos(np.pi * t / DURATION)) / 2
    q = np.stack([-0.4 + 0.3 * s, -0.6 + 0.5 * s, 1.2 + 0.6 * np.sin(np.pi * s), 0.2 * s], 1)
    return Keypoints(t, q, "synthetic/1")
