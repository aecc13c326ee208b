"""The work of one task: construct the planner, plan, score, add the jerk-cost ratios.

:func:`execute_task` is the pure function every executor runs; it never raises (a failure anywhere
becomes a status in the record), so one bad run cannot end an experiment.
"""

from __future__ import annotations

import traceback

import numpy as np

from trajbench.errors import TrajbenchError
from trajbench.interrupts import raise_if_pending
from trajbench.metrics.catalogue import MetricRow
from trajbench.optimum import with_jerk_cost_ratios
from trajbench.tasks import PROGRESS_INFO, ProgressRow, RunRecord, Task, series_rows, task_rng
from trajbench.types import Status


def execute_task(task: Task) -> RunRecord:
    """Plan and score one run. Never raises: a failure anywhere becomes a status."""
    try:
        return _plan_and_score(task)
    except Exception as exc:  # scoring or bookkeeping bug: record it, keep the experiment going
        raise_if_pending()
        return task.failed(Status.ERROR, f"{type(exc).__name__}: {exc}",
                           {"traceback": traceback.format_exc(limit=8)})  # fmt: skip


def _plan_and_score(task: Task) -> RunRecord:
    from trajbench.metrics.score import score  # imported here: workers import lazily

    spec = task.spec
    if task.trial.unusable:  # kept as an outcome: the file is not what its name says
        return task.failed(Status.INVALID_INPUT, task.trial.unusable)
    if task.trial.infeasible:  # kept as an outcome: no planner can do what the robot cannot
        return task.failed(Status.INFEASIBLE, "the recorded motion leaves the robot's range of "
                           f"motion: {task.trial.infeasible}")  # fmt: skip
    try:
        planner = spec.load()(task.settings)
    except TrajbenchError as exc:
        status = Status.MISSING_DEPENDENCY if isinstance(exc, ImportError) else Status.INVALID_INPUT
        return task.failed(status, str(exc))
    rng = task_rng(task.seed, task.trial.trial, spec.name)
    demonstrations = task.trial.demonstrations() if planner.wants_demonstrations() else None
    result = planner.plan(task.trial.keypoints, task.limits, rng=rng,
                          demonstrations=demonstrations)  # fmt: skip
    info = dict(result.info)
    # a planner's own series (``info["series"]``: name to values, one a step; "all" joints)
    series = series_rows(info.pop("series", {}), 1.0)
    progress: tuple[ProgressRow, ...] = tuple(
        (str(name), int(seed), str(step), np.asarray(values, dtype=float).ravel())
        for name, seed, step, values in info.pop(PROGRESS_INFO, ())
    )
    # a planner's (N, 4) time series on its output grid (promp's spread): one a joint, step dt
    series += series_rows(info.pop("joint_series", {}), float(task.settings.dt))
    traj = result.trajectory
    if traj is not None:
        metrics = tuple(
            score(traj, task.trial.keypoints, task.limits, recorded=task.trial.recorded,
                  plan_time_s=result.plan_time_s)
        )  # fmt: skip
    else:
        metrics = (MetricRow("all", "plan_time", result.plan_time_s),)
    passage = None
    if traj is not None and traj.keypoint_times is not None:
        passage = tuple(float(t) for t in traj.keypoint_times)
    record = RunRecord(
        trial=task.trial.trial,
        planner=spec.name,
        planner_id=spec.id,
        seed=task.seed,
        status=result.status.value,
        message=result.message,
        plan_time_s=result.plan_time_s,
        params=planner.params(),
        info=info,
        metrics=metrics,
        q=None if traj is None else np.array(traj.q),
        dt=None if traj is None else traj.dt,
        series=series,
        keypoint_tolerance=float(planner.keypoint_tolerance),
        passage_times=passage,
        progress=progress,
        planned_from=tuple(planner.planned_from),
    )
    return with_jerk_cost_ratios(record, task.trial.keypoints, task.limits)
