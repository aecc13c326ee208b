"""Shared test fixtures.

Tests that read ../shared/data take the ``shared_data`` fixture: they skip with a clear reason when
the folder is absent, and fail instead when ``TRAJBENCH_REQUIRE_SHARED=1`` (set by ``.ci/run``).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from trajbench.validate.glbackend import choose_backend

# MuJoCo's offscreen backend, chosen as trajbench.validate chooses it (EGL, then OSMesa) unless
# MUJOCO_GL is set, before any test module imports mujoco itself.
choose_backend()
REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("TRAJBENCH_SHARED_DATA", REPO_ROOT.parent / "shared" / "data"))


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--update-golden",
        action="store_true",
        default=False,
        help="rewrite golden files under tests/golden instead of comparing against them",
    )


@pytest.fixture
def update_golden(request: pytest.FixtureRequest) -> bool:
    """True when the run was started with --update-golden."""
    return bool(request.config.getoption("--update-golden"))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Path of ../shared/data (skips, or fails under TRAJBENCH_REQUIRE_SHARED=1, when absent)."""
    if not (SHARED_DATA / "ue_adl").is_dir():
        message = f"shared data not found at {SHARED_DATA}"
        if os.environ.get("TRAJBENCH_REQUIRE_SHARED") == "1":
            pytest.fail(message + " and TRAJBENCH_REQUIRE_SHARED=1")
        pytest.skip(message)
    return SHARED_DATA


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator."""
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def profile_limits():
    """The default robot profile's limits (radians)."""
    from trajbench.robot import load_profile

    return load_profile().limits


@pytest.fixture(scope="session")
def drinking_keypoints():
    """The synthetic 20-keypoint drinking-like motion of ``tests.helpers``."""
    from tests.helpers import drinking_like_keypoints

    return drinking_like_keypoints()
