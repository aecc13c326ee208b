"""Tasks are versioned ids in the dataset spec, carried on every trial and run, and shown in the
summary, the report, the export and the regression gate's baseline."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from trajbench.cli import main
from trajbench.report.check import check_results, make_baseline
from trajbench.report.data import load_report_data
from trajbench.store import ResultsStore

pytestmark = pytest.mark.shared


def _run(args: list[str]) -> str:
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    return result.output


def test_a_task_id_spec_runs_that_task_and_stores_it(shared_data: Path, tmp_path: Path) -> None:
    out = tmp_path / "comb"
    text = _run(["run", "--dataset", f"ue-adl/comb-hair/v1:{shared_data}/ue_adl/ADL001",
                 "--side", "L", "--planners", "quintic", "--no-report", "--no-progress",
                 "--out", str(out)])  # fmt: skip
    assert "tasks: ue-adl/comb-hair/v1 (5 trials)" in text
    with ResultsStore(out / "results.sqlite") as store:
        eid = store.latest_experiment()
        trials = store.trials(eid)
        assert set(trials["task"]) == {"ue-adl/comb-hair/v1"}
        assert all(t.startswith("ADL001/CL") for t in trials["trial"])
        assert "tasks: ue-adl/comb-hair/v1 (5 trials)" in (out / "summary.md").read_text().lower()
        baseline = make_baseline(load_report_data(store, eid))
    assert baseline["source"]["tasks"] == {"ue-adl/comb-hair/v1": 5}
    _run(["export", str(out), "--format", "csv", "--out", str(tmp_path / "m.csv")])
    table = pd.read_csv(tmp_path / "m.csv")
    assert list(table.columns[:3]) == ["experiment", "task", "trial"]
    assert set(table["task"]) == {"ue-adl/comb-hair/v1"}


def test_the_gate_warns_when_the_tasks_differ(shared_data: Path, tmp_path: Path) -> None:
    base = ["--side", "L", "--subjects", "ADL001", "--planners", "quintic", "--no-report",
            "--no-progress"]  # fmt: skip
    drink, comb = tmp_path / "d", tmp_path / "c"
    _run(["run", "--dataset", f"ue-adl:{shared_data}/ue_adl", *base, "--out", str(drink)])
    _run(["run", "--dataset", f"ue-adl/comb-hair/v1:{shared_data}/ue_adl", *base,
          "--out", str(comb)])  # fmt: skip
    _run(["check", str(drink), "--baseline", str(tmp_path / "b.json"), "--update"])
    result = check_results(comb / "results.sqlite", tmp_path / "b.json")
    assert any("the tasks are {'ue-adl/comb-hair/v1': 5}" in w for w in result.warnings), (
        result.warnings
    )
