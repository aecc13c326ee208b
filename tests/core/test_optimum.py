"""The jerk-cost ratios: why a ratio is absent is stored, and answers are cached by content."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from trajbench.experiment import ExperimentConfig, build_tasks, prepare_trials
from trajbench.optimum import OPTIMUM_INFO, RATIO_ROWS, JerkCostRatios, problem_key
from trajbench.tasks import RunRecord, Task
from trajbench.types import Keypoints
from trajbench.worker import execute_task

RATIOS = tuple(name for name, _ in RATIO_ROWS)


@pytest.fixture(scope="module")
def tasks() -> dict[str, Task]:
    """The first demo trial's task of toppra and of quintic."""
    config = ExperimentConfig(planners=("toppra", "quintic"), subjects=("DEMO01",))
    limits = config.limits
    trials = prepare_trials(config, limits)[:1]
    return {task.spec.name: task for task in build_tasks(config, trials, limits)}


@pytest.fixture(scope="module")
def records(tasks: dict[str, Task]) -> dict[str, RunRecord]:
    return {name: execute_task(task) for name, task in tasks.items()}


def test_a_time_optimal_plan_says_why_it_has_no_ratio(records: dict[str, RunRecord]) -> None:
    """Passage times of toppra leave no jerk-limited plan: no ratio rows, the reason stored."""
    record = records["toppra"]
    assert record.status == "ok", record.message
    assert not [m for m in record.metrics if m.name in RATIOS]
    statuses = record.info[OPTIMUM_INFO]
    assert set(statuses) == set(RATIOS)
    for name in RATIOS:
        assert statuses[name]["status"] == "infeasible", statuses
        assert "jerk" in statuses[name]["reason"] or "HiGHS" in statuses[name]["reason"]


def test_a_ratio_states_its_optimum(records: dict[str, RunRecord]) -> None:
    record = records["quintic"]
    for name in RATIOS:
        entry = record.info[OPTIMUM_INFO][name]
        assert entry["status"] == "ok", entry
        ratio = record.metric(name)
        assert ratio is not None and ratio >= 1.0
        assert ratio == pytest.approx(record.metric("jerk_cost") / entry["optimum"], rel=1e-12)


def test_answers_are_cached_by_content_failures_too(
    tasks: dict[str, Task], records: dict[str, RunRecord]
) -> None:
    """The same problem under another trial name is not solved again; an infeasible one is
    remembered as such."""
    task = tasks["toppra"]
    ratios = JerkCostRatios(task.limits, float(records["toppra"].dt))
    keypoints = task.trial.keypoints
    renamed = Keypoints(keypoints.t, keypoints.q, source="another/trial")
    plain = dataclasses.replace(records["toppra"], info={})
    first = ratios.add_to(plain, keypoints)
    assert len(ratios._cache) == len(RATIOS)
    second = ratios.add_to(dataclasses.replace(plain, trial="another/trial"), renamed)
    assert len(ratios._cache) == len(RATIOS), "a hit, not a second solve"
    assert first.info[OPTIMUM_INFO] == second.info[OPTIMUM_INFO]
    moved = Keypoints(keypoints.t, keypoints.q + 1e-3, source=keypoints.source)
    assert problem_key(moved, 5e-4, True) != problem_key(keypoints, 5e-4, True)
    assert problem_key(renamed, 5e-4, True) == problem_key(keypoints, 5e-4, True)


def test_the_stored_status_is_json(records: dict[str, RunRecord]) -> None:
    for record in records.values():
        assert json.loads(json.dumps(record.info[OPTIMUM_INFO])) == record.info[OPTIMUM_INFO]
        assert all(np.isfinite(e.get("optimum", 0.0)) for e in record.info[OPTIMUM_INFO].values())
