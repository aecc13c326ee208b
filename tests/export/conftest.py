"""A real experiment for the ROS 2 export tests: one demo trial planned by quintic and toppra and
replayed on the MuJoCo model (pneumatic drives), once per session."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from tests.helpers import REPO
from trajbench.cli import main

DEMO_FILE = REPO / "data" / "demo" / "DEMO01DR1angles.csv"


@pytest.fixture(scope="session")
def replayed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The results folder of the experiment."""
    out = tmp_path_factory.mktemp("replayed")
    result = CliRunner().invoke(main, ["run", "--planners", "quintic,toppra", "--dataset",
                                       str(DEMO_FILE), "--validate", "mujoco", "--out", str(out),
                                       "--no-report", "--no-progress"])  # fmt: skip
    assert result.exit_code == 0, result.output
    return out
