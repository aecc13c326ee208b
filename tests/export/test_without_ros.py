"""Nothing of ROS is needed for the rest: with the ROS packages made unimportable, the CLI loads,
the JSON export runs with its controller check, and the ROS commands say which extra to install
(exit 2, nothing written)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from tests.helpers import REPO

BLOCK = """
import sys
for name in ("rosbags", "mcap", "mcap_ros2", "cyclonedds"):
    sys.modules[name] = None  # import raises ImportError
from trajbench.cli import main
sys.argv = ["trajbench", *sys.argv[1:]]
main()
"""


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", BLOCK, *args], capture_output=True, text=True,
                          cwd=REPO, timeout=120, check=False)  # fmt: skip


def test_the_rest_runs_without_the_ros_packages(replayed: Path, tmp_path: Path) -> None:
    out = tmp_path / "json"
    done = run("export", str(replayed), "--trajectories", "--format", "json", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert (out / "index.csv").is_file() and "would be refused" in done.stderr
    bag = tmp_path / "bag"
    refused = run("export", str(replayed), "--format", "mcap", "--out", str(bag))
    assert refused.returncode == 2, refused.stderr
    assert 'pip install "trajbench[ros]"' in refused.stderr and not bag.exists()
    sim = run("robot", "ros2-sim", "--duration-s", "1")
    assert sim.returncode == 2 and 'pip install "trajbench[ros]"' in sim.stderr, sim.stderr
