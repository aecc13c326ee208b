"""Test helpers: synthetic keypoints that any planner should handle."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trajbench.types import Demonstrations, JointSeries, Keypoints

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
    return Keypoints(t, drinking_angles(t / duration), source="synthetic/drinking")


def drinking_angles(s: np.ndarray, reach: float = 1.0, lean: float = 0.0) -> np.ndarray:
    """Joint angles [rad], shape (N, 4), of the drinking-like motion at phases ``s`` in [0, 1];
    ``reach`` scales the excursion, ``lean`` [deg] shifts the shoulder flexion mid-motion."""
    bump = np.sin(np.pi * s) ** 2  # out to the mouth and back
    return np.deg2rad(
        np.stack(
            [
                -15 - 20 * reach * bump + 5 * np.sin(2 * np.pi * s),  # shoulder horizontal ab/add
                -20 - (25 * reach + lean) * bump,  # shoulder flexion (UE-ADL sign)
                70 + 45 * reach * bump,  # elbow flexion
                -5 - 30 * reach * np.sin(np.pi * s) ** 4,  # forearm pronation
            ],
            axis=-1,
        )
    )


def drinking_like_demonstrations(
    duration: float = DRINK_DURATION_S, n_others: int = 4
) -> Demonstrations:
    """The recordings behind :func:`drinking_like_keypoints`: the trial's own 100 Hz motion
    (its keypoints are samples of it) and ``n_others`` other trials, each with its own reach,
    lean and duration (the other trials of a subject differ a little)."""

    def series(trial: str, dur: float, reach: float, lean: float) -> JointSeries:
        t = np.arange(round(dur * 100) + 1) / 100
        return JointSeries(t, drinking_angles(t / t[-1], reach, lean), source=f"synthetic/{trial}",
                           subject="SYN01", trial=trial, task="synthetic/drinking")  # fmt: skip

    others = tuple(
        series(f"DR{i + 2}", duration * (0.9 + 0.05 * i), 0.9 + 0.06 * i, 4.0 * (i - 1.5))
        for i in range(n_others)
    )
    return Demonstrations(series("DR1", duration, 1.0, 0.0), others, trial="SYN01/DR1")
