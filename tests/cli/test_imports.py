"""The CLI imports what a command needs: its help imports no numerical package beyond numpy,
the catalogue of metrics imports neither pandas nor SciPy, and a report imports no planner's
solver (each checked in a fresh interpreter, as a user runs the command)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from tests.helpers import REPO
from tests.report.fakes import build_fake_db

HEAVY = ("pandas", "scipy", "matplotlib", "casadi", "toppra", "ruckig", "torch", "mujoco")
"""Packages whose import costs tenths of a second or more."""

PROBE = """
import json, sys
{code}
names = {names!r}
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in names or m in names)))
"""


def imported(code: str, names: tuple[str, ...]) -> set[str]:
    """The modules among ``names`` (packages, or exact module names) that ``code`` imports in
    a fresh interpreter."""
    done = subprocess.run([sys.executable, "-c", PROBE.format(code=code, names=names)],
                          capture_output=True, text=True, cwd=REPO, timeout=300,
                          check=True)  # fmt: skip
    return set(json.loads(done.stdout.strip().splitlines()[-1]))


def test_help_imports_no_heavy_package() -> None:
    code = (
        "from trajbench.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass"
    )
    assert imported(code, HEAVY) == set()


def test_the_metric_catalogue_imports_neither_pandas_nor_scipy() -> None:
    assert imported("import trajbench.metrics.catalogue", HEAVY) == set()
    assert imported("import trajbench.data.feasibility_cli", HEAVY) == set()


def test_a_report_imports_no_planner_module_beyond_ppo_settings(tmp_path: Path) -> None:
    db = build_fake_db(tmp_path / "results", execution=False, render=False)  # a bspline-pso run
    code = (
        "from trajbench.cli import main\n"
        f"try:\n    main(['report', {str(db)!r}, '--out', {str(tmp_path / 'out')!r}])\n"
        "except SystemExit as exit:\n    assert not exit.code, exit.code"
    )
    planners = ("trajbench.planners.bspline_pso", "trajbench.planners.quintic",
                "trajbench.planners.spline", "trajbench.minjerk", "casadi", "torch")  # fmt: skip
    assert imported(code, planners) == set()
    assert (tmp_path / "out" / "report.html").is_file()


def test_the_report_modules_import_no_scipy() -> None:
    """SciPy's statistics load when the report first tests a pair, once the figure workers have
    been forked (which so never import them)."""
    assert imported("import trajbench.report.writer", ("scipy",)) == set()
