"""Planner plug-ins: the template installs and meets the contract (``check-planner``, its own
pytest), an entry point with a bad id is refused naming its distribution and the id rule, a
broken plug-in fails ``check-planner`` with exit 1, and an install shadowed by another
environment's editable-install hook is detected.

Plug-ins are real distributions: the template is installed by pip into a folder, the others are
``*.dist-info`` folders written here (what pip writes), put on ``PYTHONPATH`` of a ``trajbench``
subprocess so that the registry of this process is left alone.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import REPO
from trajbench.testing import CONTRACT_CHECKS, check_planner, shadowed_install

TRAJBENCH = [sys.executable, "-m", "trajbench.cli"]

NOISY_PLANNER = '''
import numpy as np
from trajbench.curves import uniform_grid
from trajbench.planners.base import Planner, PlanOutput
from trajbench.types import Trajectory


class NoisyPlanner(Planner):
    """Linear between keypoints plus noise from the global numpy state (not the rng given)."""

    name = "noisy"
    enforced_limits = ("q", "qd")

    def _plan(self, keypoints, limits, rng):
        t = np.minimum(uniform_grid(keypoints.duration, self.dt), keypoints.duration)
        q = np.stack([np.interp(t, keypoints.t, keypoints.q[:, j]) for j in range(4)], -1)
        return PlanOutput(Trajectory(self.dt, q + 1e-3 * np.random.standard_normal(q.shape)))
'''


def _dist(site: Path, name: str, version: str, entry_points: dict[str, str],
          modules: dict[str, str] | None = None) -> None:  # fmt: skip
    """Write an installed distribution (its dist-info and modules) into ``site``."""
    info = site / f"{name.replace('-', '_')}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    lines = "".join(f"{k} = {v}\n" for k, v in entry_points.items())
    (info / "entry_points.txt").write_text(f"[trajbench.planners]\n{lines}")
    for module, text in (modules or {}).items():
        (site / f"{module}.py").write_text(text)


def _trajbench(site: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(REPO)])}
    return subprocess.run([*TRAJBENCH, *args], capture_output=True, text=True, env=env,
                          cwd=cwd, timeout=300)  # fmt: skip


def test_the_template_planner_meets_the_contract_in_process(monkeypatch) -> None:
    """The template's class through the same checks, without installing it (the default suite)."""
    monkeypatch.syspath_prepend(str(REPO / "examples" / "planner_template"))
    from my_planner import MyPlanner, MySettings

    results = check_planner(lambda: MyPlanner(MySettings(hold_s=0.3)))
    assert [(r.name, r.problems) for r in results if not r.passed] == []


@pytest.mark.slow
def test_the_template_installs_lists_its_description_and_meets_the_contract(tmp_path: Path) -> None:
    site = tmp_path / "site"
    template = REPO / "examples" / "planner_template"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps",
                    "--no-build-isolation", "--target", str(site), str(template)],
                   check=True, capture_output=True, timeout=300, cwd=tmp_path)  # fmt: skip
    listed = _trajbench(site, "list", "planners", cwd=tmp_path)
    assert listed.returncode == 0, listed.stderr
    (line,) = [x for x in listed.stdout.splitlines() if x.startswith("my-planner ")]
    assert "my-planner-v1" in line and "rest-to-rest quintic segments" in line, line
    assert "[from my-trajbench-planner 0.1.0]" in line, line
    checked = _trajbench(site, "check-planner", "my-planner",
                         "--planner-opt", "my-planner.hold_s=0.2", cwd=tmp_path)  # fmt: skip
    assert checked.returncode == 0, checked.stdout + checked.stderr
    assert checked.stdout.count("PASS") == 5 and "5 of 5 checks passed" in checked.stdout
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(REPO)])}
    own = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          str(template / "tests")], capture_output=True, text=True, env=env,
                         cwd=tmp_path, timeout=300)  # fmt: skip
    assert own.returncode == 0, own.stdout[-2000:]
    assert "2 passed" in own.stdout


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("My_Planner", "is not a valid id: a planner id is NAME-vN"),
        ("my-planner", "is not a valid id: a planner id is NAME-vN"),
        ("quintic-v1", "id 'quintic-v1' is already registered by trajbench itself"),
    ],
)
def test_a_bad_entry_point_is_refused_naming_the_distribution(
    tmp_path: Path, name: str, expected: str
) -> None:
    site = tmp_path / "site"
    _dist(site, "bad-plugin", "0.3", {name: "bad_plugin:Planner"})
    result = _trajbench(site, "list", "planners", cwd=tmp_path)
    assert result.returncode == 2, result.stdout
    (line,) = result.stderr.strip().splitlines()
    assert f"entry point {name} = 'bad_plugin:Planner' of bad-plugin 0.3" in line, line
    assert expected in line, line


def test_check_planner_fails_a_broken_plug_in_and_names_what_broke(tmp_path: Path) -> None:
    site = tmp_path / "site"
    _dist(site, "noisy-plugin", "1.0", {"noisy-v1": "noisy_planner:NoisyPlanner"},
          {"noisy_planner": NOISY_PLANNER})  # fmt: skip
    listed = _trajbench(site, "list", "planners", cwd=tmp_path)
    assert "Linear between keypoints plus noise" in listed.stdout, "the docstring's first line"
    result = _trajbench(site, "check-planner", "noisy", cwd=tmp_path)
    assert result.returncode == 1, result.stdout + result.stderr
    out = result.stdout
    assert "FAIL  deterministic" in out and "the same seed gave different trajectories" in out
    assert "FAIL  plans" in out and re.search(r"keypoint \d+ missed by", out), "noise: any one"
    assert "PASS  hopeless-limits" in out, "a limit_violation status is a status"
    assert "from noisy-plugin 1.0" in out and "2 of 5 checks passed" in out


def test_check_planner_reports_an_exception_as_a_failed_check() -> None:
    def broken():
        raise RuntimeError("constructor bug")

    results = check_planner(broken)
    assert [r.passed for r in results] == [False] * len(CONTRACT_CHECKS)
    assert all("raised RuntimeError: constructor bug" in r.problems[0] for r in results)


def _trajbench_dist(site: Path, direct_url: dict) -> Path:
    info = site / "trajbench-0.1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: trajbench\nVersion: 0.1.0\n")
    (info / "direct_url.json").write_text(json.dumps(direct_url))
    return site


def test_an_install_shadowed_by_another_environments_hook_is_detected(tmp_path: Path) -> None:
    import trajbench

    source = Path(trajbench.__file__).resolve().parents[1]
    elsewhere = _trajbench_dist(tmp_path / "a", {"url": "file:///elsewhere/checkout",
                                                 "dir_info": {"editable": True}})  # fmt: skip
    warning = shadowed_install(elsewhere)
    assert warning is not None
    assert f"imported from {source / 'trajbench'}" in warning
    assert "editable mode from /elsewhere/checkout" in warning and "editable_mode=strict" in warning
    here = _trajbench_dist(tmp_path / "b", {"url": source.as_uri(), "dir_info": {"editable": True}})
    assert shadowed_install(here) is None
    assert shadowed_install(tmp_path / "empty") is None, "no trajbench of its own: nothing to say"
