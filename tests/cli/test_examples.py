"""The numbered examples run (as CI runs them) and print what they promise."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import REPO

EXAMPLES = sorted((REPO / "examples").glob("[0-9][0-9]_*.py"))
EXPECTED = {
    "01_plan_one_trial.py": "jerk SD",
    "02_custom_planner.py": "status ok",
    "03_results_database.py": "jerk SD [rad/s^3]",
}
EXAMPLE_TIMEOUT_S = 300


def test_every_example_is_listed() -> None:
    assert {p.name for p in EXAMPLES} == set(EXPECTED)


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_runs(path: Path, tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, str(path)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=EXAMPLE_TIMEOUT_S)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert EXPECTED[path.name] in done.stdout


NOTEBOOKS = sorted((REPO / "examples" / "notebooks").glob("*.ipynb"))
NOTEBOOK_TIMEOUT_S = 600


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs(path: Path, tmp_path: Path) -> None:
    """Every example notebook runs top to bottom in a fresh kernel (nbclient)."""
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=NOTEBOOK_TIMEOUT_S, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()  # fmt: skip
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    text = "".join(o.get("text", "") for o in outputs)
    assert "trials enter the comparison" in text and "report.html" in text
    assert "velocity.svg" in text


def test_there_is_a_notebook() -> None:
    assert [p.name for p in NOTEBOOKS] == ["compare.ipynb"]
