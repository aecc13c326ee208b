"""Test helpers: the repository folder, and the synthetic keypoints any planner should handle
(:mod:`trajbench.testing`, where the planner contract lives)."""

from __future__ import annotations

from pathlib import Path

from trajbench.testing import (
    DRINK_DURATION_S,
    drinking_like_demonstrations,
    drinking_like_keypoints,
)

__all__ = ["DRINK_DURATION_S", "REPO", "drinking_like_demonstrations", "drinking_like_keypoints"]

REPO = Path(__file__).resolve().parents[1]
"""The repository's root folder."""
