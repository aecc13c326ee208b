"""Test helpers: synthetic keypoints that any planner should handle."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trajbench.types import Keypoints

REPO = Path(__file__).resolve().parents[1]
"""The repository's root folder."""

DRINK_DURATION_S = 6.0
"""Duration of the synthetic drinking-like keypoints [s] (UE-ADL trials last 5.5-7 s)."""


def drinking_like_keypoints(k: int = 20, duration: float = DRINK_DURATION_S) -> Keypoints:
    """K keypoints of a smooth reach-drink-return motion inside the default range of motion.

    Times are the 100 Hz samples nearest to K equidistant points, as the keypoint extractor gives.

    Returns:
        Keypoints with t (K,) [s] and q (K, 4) [rad].
    """
    t = np.round(np.linspace(0.0, duration, k) * 100) / 100
    s = t / duration
    bump = np.sin(np.pi * s) ** 2  # out to the mouth and back
    q = np.deg2rad(
        np.stack(
            [
                -15 - 20 * bump + 5 * np.sin(2 * np.pi * s),  # shoulder horizontal ab/adduction
                -20 - 25 * bump,  # shoulder flexion (UE-ADL sign)
                70 + 45 * bump,  # elbow flexion
                -5 - 30 * np.sin(np.pi * s) ** 4,  # forearm pronation
            ],
            axis=-1,
        )
    )
    return Keypoints(t, q, source="synthetic/drinking")
