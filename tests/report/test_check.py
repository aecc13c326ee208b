"""The regression gate: ``trajbench check RESULTS --baseline FILE [--update]``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from tests.report.fakes import FACTORS, TRIALS, build_fake_db
from trajbench.errors import InputError
from trajbench.metrics.catalogue import HIGHER, LOWER, NONE, Tolerance
from trajbench.report.check import (
    BASELINE_FORMAT,
    IMPROVEMENT,
    REGRESSION,
    TOLERANCES,
    check_results,
    compare_value,
    read_baseline,
    write_baseline,
)
from trajbench.report.cli import check_command

FAST = {"ablation": False, "render": False, "execution": False}
"""Builder options for a smaller database (the gate does not need figures)."""


@pytest.fixture(scope="module")
def baseline(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A baseline written from the default fake database."""
    folder = tmp_path_factory.mktemp("good")
    db = build_fake_db(folder, execution=True, ablation=False, render=False)
    path = folder / "baseline.json"
    write_baseline(db, path)
    return path


def _check(db: Path, baseline: Path, *extra: str) -> tuple[int, str]:
    result = CliRunner().invoke(check_command, [str(db), "--baseline", str(baseline), *extra])
    return result.exit_code, result.output


def test_baseline_is_readable_json_with_tolerances(baseline: Path) -> None:
    doc = json.loads(baseline.read_text())
    assert doc["format"] == BASELINE_FORMAT
    assert doc["tolerances"]["std_jerk"] == {"rel": 0.05, "abs": 0.01, "better": "lower"}
    assert doc["tolerances"]["sparc"]["better"] == "higher"
    quintic = doc["planners"]["quintic"]
    assert quintic["runs"] == quintic["ok"] == len(TRIALS)
    assert quintic["statuses"] == {"ok": len(TRIALS)}
    mean_jerk_j1 = 2.0 * (1.0 + 1.1 + 1.2) / 3
    assert quintic["metrics"]["std_jerk"]["1"] == pytest.approx(mean_jerk_j1, rel=1e-6)
    assert "mujoco:exec_rms_err" in quintic["metrics"], "executed metrics as SOURCE:NAME"
    assert doc["planners"]["bspline-pso"]["statuses"] == {"solver_failed": 1}
    assert baseline.read_text().count("\n") > 50, "indented, one value a line"


def test_same_results_pass(tmp_path: Path, baseline: Path) -> None:
    db = build_fake_db(tmp_path, execution=True, ablation=False, render=False)
    before = baseline.read_text()
    code, out = _check(db, baseline)
    assert code == 0, out
    assert "check PASS" in out and "0 regressions" in out
    assert baseline.read_text() == before, "the baseline is only rewritten with --update"


def test_regression_is_caught_with_a_readable_diff(tmp_path: Path, baseline: Path) -> None:
    worse = {"ppo": {**FACTORS["ppo"], "std_jerk": 0.25 * 1.2}}  # 20% more jerk, tolerance 5%
    db = build_fake_db(tmp_path, factors=worse, execution=True, ablation=False, render=False)
    code, out = _check(db, baseline)
    assert code == 1, out
    lines = [line for line in out.splitlines() if line.startswith("regression")]
    assert len(lines) == 4, out
    j1 = next(line for line in lines if " std_jerk " in line and " 1 " in line)
    old = 0.25 * 2.0 * 1.1
    for text in (
        "ppo",
        "std_jerk",
        f"{old:.6g}",
        f"{old * 1.2:.6g}",
        "+20.0%",
        "±(0.01 + 0.05·|old|)",
        "worse",
    ):
        assert text in j1, f"{text!r} not in {j1!r}"
    assert "check FAIL" in out


def test_within_tolerance_passes_and_improvement_is_reported(
    tmp_path: Path, baseline: Path
) -> None:
    near = {"ppo": {**FACTORS["ppo"], "std_jerk": 0.25 * 1.03}}  # +3%, tolerance 5%
    db = build_fake_db(
        tmp_path / "near", factors=near, execution=True, ablation=False, render=False
    )
    assert _check(db, baseline)[0] == 0
    better = {"spline": {**FACTORS["spline"], "std_jerk": 1.0}}  # -33%: an improvement
    db = build_fake_db(
        tmp_path / "better", factors=better, execution=True, ablation=False, render=False
    )
    code, out = _check(db, baseline)
    assert code == 0, out
    assert sum(line.startswith("improvement") for line in out.splitlines()) == 4
    assert "4 improvements" in out


def test_missing_planner_metric_and_failures_are_caught(tmp_path: Path, baseline: Path) -> None:
    db = build_fake_db(tmp_path / "a", planners=("quintic", "ppo"), **FAST)
    code, out = _check(db, baseline)
    assert code == 1
    assert any(
        line.startswith("regression") and "spline" in line and "planner missing" in line
        for line in out.splitlines()
    ), out
    assert "mujoco:*" in out and "--validate mujoco" in out, "no executed motion: one line"
    db = build_fake_db(
        tmp_path / "b", drop_metrics=("sparc",), execution=True, ablation=False, render=False
    )
    code, out = _check(db, baseline)
    assert code == 1 and "sparc" in out and "metric missing" in out
    db = build_fake_db(
        tmp_path / "c", fail={"quintic": [TRIALS[1]]}, execution=True, ablation=False, render=False
    )
    code, out = _check(db, baseline)
    assert code == 1
    assert "fewer OK runs" in out and "quintic" in out


def test_update_rewrites_the_baseline(tmp_path: Path, baseline: Path) -> None:
    copy = tmp_path / "baseline.json"
    copy.write_text(baseline.read_text())
    worse = {"ppo": {**FACTORS["ppo"], "std_jerk": 0.5}}
    db = build_fake_db(tmp_path / "r", factors=worse, execution=True, ablation=False, render=False)
    assert _check(db, copy)[0] == 1
    code, out = _check(db, copy, "--update")
    assert code == 0, out
    assert "baseline written" in out and "regression" in out, "--update shows what it accepts"
    assert _check(db, copy)[0] == 0
    new = json.loads(copy.read_text())["planners"]["ppo"]["metrics"]["std_jerk"]["1"]
    assert new == pytest.approx(0.5 * 2.0 * 1.1, rel=1e-6)


def test_tolerances_stated_in_the_baseline_are_used(tmp_path: Path, baseline: Path) -> None:
    doc = json.loads(baseline.read_text())
    doc["tolerances"]["std_jerk"]["rel"] = 0.5
    loose = tmp_path / "loose.json"
    loose.write_text(json.dumps(doc))
    worse = {"ppo": {**FACTORS["ppo"], "std_jerk": 0.25 * 1.2}}
    db = build_fake_db(tmp_path, factors=worse, execution=True, ablation=False, render=False)
    assert _check(db, loose)[0] == 0


def test_bad_baselines_are_input_errors(tmp_path: Path, baseline: Path) -> None:
    db = baseline.parent / "results.sqlite"
    code, out = _check(db, tmp_path / "none.json")
    assert code == 2 and "baseline file not found" in out and "--update" in out
    (tmp_path / "bad.json").write_text('{"format": "something-else", "planners": {}}')
    with pytest.raises(InputError, match="format must be"):
        read_baseline(tmp_path / "bad.json")
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(InputError, match="not valid JSON"):
        check_results(db, tmp_path / "broken.json")


def test_compare_value_directions() -> None:
    lower = TOLERANCES["std_jerk"]
    assert compare_value("p", "std_jerk", "1", 10.0, 10.4, lower) is None  # within 0.01 + 0.5
    assert compare_value("p", "std_jerk", "1", 10.0, 11.0, lower).kind == REGRESSION
    assert compare_value("p", "std_jerk", "1", 10.0, 9.0, lower).kind == IMPROVEMENT
    higher = Tolerance(0.0, 0.01, HIGHER)
    assert compare_value("p", "sparc", "all", -1.5, -1.6, higher).kind == REGRESSION
    assert compare_value("p", "sparc", "all", -1.5, -1.4, higher).kind == IMPROVEMENT
    either = Tolerance(0.0, 0.01, NONE)
    assert compare_value("p", "duration", "all", 6.0, 5.9, either).kind == REGRESSION
    assert compare_value("p", "x", "1", 1.0, None, Tolerance(0, 0, LOWER)).kind == REGRESSION
    assert compare_value("p", "x", "1", None, None, Tolerance(0, 0, LOWER)) is None
    with pytest.raises(InputError, match="better must be"):
        Tolerance(0.1, 0.1, "smaller")


def test_a_missing_executed_source_is_one_line_a_planner(tmp_path: Path) -> None:
    """A baseline with MuJoCo metrics against a run that was not validated: one clear line per
    planner saying to validate, not a line per metric and joint."""
    with_mujoco = build_fake_db(tmp_path / "a", ablation=False, render=False, failure=False)
    baseline = tmp_path / "baseline.json"
    write_baseline(with_mujoco, baseline)
    plain = build_fake_db(tmp_path / "b", ablation=False, render=False, failure=False,
                          execution=False)  # fmt: skip
    result = check_results(plain, baseline)
    regs = result.regressions
    assert sorted((d.planner, d.metric) for d in regs) == [
        ("ppo", "mujoco:*"), ("quintic", "mujoco:*"), ("spline", "mujoco:*")
    ]  # fmt: skip
    assert all("--validate mujoco" in d.why for d in regs)
