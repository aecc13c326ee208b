"""What the worker makes of a plan's info: its own series and its joint series become stored
series rows, and leave the stored info."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from trajbench.experiment import ExperimentConfig, build_tasks, prepare_trials
from trajbench.worker import execute_task


def test_a_plans_series_become_rows_and_leave_the_info(monkeypatch: pytest.MonkeyPatch) -> None:
    config = ExperimentConfig(planners=("quintic",), subjects=("DEMO01",))
    trial = prepare_trials(config, config.limits)[0]
    (task,) = build_tasks(config, [trial], config.limits)
    planner_class = task.spec.load()
    plan = planner_class.plan
    spread = np.arange(12.0).reshape(3, 4)

    def with_series(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        result = plan(self, *args, **kwargs)
        info = {**result.info, "series": {"cost": [3.0, 2.0, 1.0]},
                "joint_series": {"spread": spread}}  # fmt: skip
        return dataclasses.replace(result, info=info)

    monkeypatch.setattr(planner_class, "plan", with_series)
    record = execute_task(task)
    assert record.status == "ok", record.message
    rows = {(name, joint): (step, list(values)) for name, joint, step, values in record.series}
    assert rows[("cost", "all")] == (1.0, [3.0, 2.0, 1.0]), "one row, a value a step"
    for j in range(4):
        step, values = rows[("spread", str(j + 1))]
        assert step == pytest.approx(task.settings.dt) and values == list(spread[:, j])
    assert "series" not in record.info and "joint_series" not in record.info
