"""The report and the gate on a real (tiny) experiment: the demo data planned by real planners,
scored by the real metrics, stored in a real SQLite file."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from trajbench.experiment import ExperimentConfig
from trajbench.report import write_report
from trajbench.report.check import check_results, write_baseline
from trajbench.report.cli import check_command
from trajbench.report.content import build_content
from trajbench.report.figures import FigureImage
from trajbench.runner import run_experiment
from trajbench.store import ResultsStore

PLANNERS = ("quintic", "spline")
SUBJECT = "DEMO01"


@pytest.fixture(scope="module")
def experiment(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The quintic and spline planners on one demo subject's trials."""
    out = tmp_path_factory.mktemp("demo")
    config = ExperimentConfig(planners=PLANNERS, dataset="demo", subjects=(SUBJECT,))
    return run_experiment(config, out, progress=False).db_path


def test_report_of_a_real_experiment(experiment: Path, tmp_path: Path) -> None:
    with ResultsStore(experiment) as store:
        content = build_content(store)
    assert content.data.planners == list(PLANNERS)
    drawn = {f.id for f in content.figures if isinstance(f, FigureImage)}
    assert {"fig-sd", "fig-angles", "fig-velocity", "fig-acceleration", "fig-jerk"} <= drawn
    jerk = next(t for t in content.sd_tables if t.id == "table-std_jerk")
    spline = next(r for r in jerk.rows if r[0] == "spline")
    assert spline[-2].startswith("-"), "the cubic spline has less jerk than the quintic baseline"
    _low, high = (float(v) for v in spline[-1].strip("[]").split(","))
    assert high < 0, "and the whole interval says so"
    assert content.claims == [] and content.claims_table is None, "no ppo: no claims check"
    html = write_report(experiment, tmp_path).read_text()
    assert "jerk SD per joint [deg/s^3]" in html and SUBJECT in html
    assert 'id="claims"' not in html and "not measured" not in html


def test_gate_on_a_real_experiment(experiment: Path, tmp_path: Path) -> None:
    baseline = tmp_path / "baseline.json"
    write_baseline(experiment, baseline)
    result = check_results(experiment, baseline)
    assert result.passed and result.differences == [], result.report()
    code = CliRunner().invoke(check_command, [str(experiment), "--baseline", str(baseline)])
    assert code.exit_code == 0, code.output
