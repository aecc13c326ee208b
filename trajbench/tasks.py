"""What an experiment executes: one task a (trial, planner, seed), and the record it yields.

Tasks are picklable and self-contained (the prepared trial, the planner's spec and resolved
settings, the seed, the limits), so that any executor can run them in any process, in any
order, with the same result: each run draws its randomness from :func:`task_rng`, which depends
only on the task. This module sits below both the runner and the executors.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajbench.metrics.catalogue import MetricRow
from trajbench.planners.base import PlannerSettings
from trajbench.registry import PlannerSpec
from trajbench.types import KEYPOINTS_DATA, Demonstrations, JointSeries, Keypoints, Limits, Status

OPTIMUM_INFO = "jerk_cost_optimum"
"""The run-info key of the jerk-cost optima's statuses (:mod:`trajbench.optimum`): ratio name
-> {"status", "reason"}, plus "optimum" [rad^2/s^5] when the status is ok."""

SeriesRow = tuple[str, str, float, NDArray[np.float64]]
"""A stored time series: (name, joint, step [s or episodes], values, shape (M,))."""


def series_rows(series: Mapping[str, ArrayLike], step: float) -> tuple[SeriesRow, ...]:
    """Stored rows of named series: one a joint (``"1"``..``"4"``) of each (N, 4) series, one
    (``"all"``) of each 1-D series; ``step`` is their sample step [s]."""
    rows: list[SeriesRow] = []
    for name, values in series.items():
        arr = np.asarray(values, dtype=float)
        if arr.ndim == 2:
            rows += [(name, str(j + 1), step, arr[:, j]) for j in range(arr.shape[1])]
        else:
            rows.append((name, "all", step, arr))
    return tuple(rows)


ProgressRow = tuple[str, int, str, NDArray[np.float64]]
"""A stored progress series: (name, seed, step unit (``update``, ``episode``, ``iteration``),
values, shape (M,)): a PPO training's reward and losses, a PSO's best cost per iteration."""

PROGRESS_INFO = "progress"
"""The key of a plan's info under which a planner hands its progress series to the store: a
sequence of :data:`ProgressRow` (taken out of the info, stored in the ``progress`` table)."""


@dataclass(frozen=True)
class TrialInput:
    """One prepared trial as the tasks see it.

    Attributes:
        trial: trial id (``ADL001/DL1``).
        keypoints: the keypoints [rad], K x 4.
        recorded: the affected-side recorded motion (mirrored, fitted).
        fit: the fit report as a dict.
        notices: what preparing the trial changed that a user must hear of (clipped angles).
        infeasible: why the robot cannot do the trial as recorded (its angles leave the range
            of motion), or ``""``; every run of such a trial is ``infeasible`` with this reason
            and plans nothing (``fit="record"``; its keypoints are those of the clipped motion,
            kept for the record).
        unusable: why the file's content contradicts its name (the arm it names does not move,
            :func:`trajbench.data.ue_adl.task_motion_problem`), or ``""``; every run of such a
            trial is ``invalid_input`` with this reason and plans nothing (``fit="record"``;
            the other fits refuse the dataset).
        others: the mirrored, fitted recordings of the other trials of the same subject, task
            and arm in the experiment (never this trial; none of a trial the robot cannot do);
            carried only by the tasks of a planner that learns from them.
    """

    trial: str
    keypoints: Keypoints
    recorded: JointSeries
    fit: dict[str, Any]
    notices: tuple[str, ...] = ()
    infeasible: str = ""
    unusable: str = ""
    others: tuple[JointSeries, ...] = ()

    def demonstrations(self) -> Demonstrations:
        """The trial's recorded motions a learning-from-demonstration planner may see."""
        return Demonstrations(self.recorded, self.others, self.trial)

    @property
    def task(self) -> str:
        """The task id of the trial (``ue-adl/drinking/v1``), or ``""`` when its source does not
        say."""
        return self.recorded.task


@dataclass(frozen=True)
class RunRecord:
    """Everything stored for one (trial, planner, seed).

    Attributes:
        trial: trial id.
        planner: planner name (``quintic``).
        planner_id: versioned id (``quintic-v1``).
        seed: the seed of the run.
        status: the status string.
        message: the planner's message.
        plan_time_s: wall time of planning [s] (NaN or None when unknown).
        params: the planner's settings as stored (``Settings.to_dict``).
        info: solver details (JSON-serialisable).
        metrics: metric rows of the planned trajectory.
        q: planned joint angles [rad], shape (N, 4), or None.
        dt: sample period of ``q`` [s].
        series: extra time series (tracking errors, ...).
        progress: progress series (PPO training, PSO convergence), one a (name, seed).
        keypoint_tolerance: the largest keypoint error [rad] the planner allows, when known.
        passage_times: when the plan passes each keypoint [s], shape (K,), for a planner that
            retimes the motion; None when it keeps the keypoints' own times.
        planned_from: what of the trial the planner saw (``Planner.planned_from``).
    """

    trial: str
    planner: str
    planner_id: str
    seed: int
    status: str
    message: str
    plan_time_s: float | None
    params: dict[str, Any]
    info: dict[str, Any]
    metrics: tuple[MetricRow, ...] = ()
    q: NDArray[np.float64] | None = None
    dt: float | None = None
    series: tuple[SeriesRow, ...] = ()
    keypoint_tolerance: float | None = None
    passage_times: tuple[float, ...] | None = field(default=None)
    progress: tuple[ProgressRow, ...] = ()
    planned_from: tuple[str, ...] = (KEYPOINTS_DATA,)

    def metric(self, name: str, joint: str = "all") -> float | None:
        """The value of one metric row, or None when the record has none."""
        return next((m.value for m in self.metrics if m.name == name and m.joint == joint), None)


@dataclass(frozen=True)
class Task:
    """One run to execute: picklable, self-contained.

    Attributes:
        trial: the prepared trial.
        spec: the planner's registry entry (a worker needs no registration of its own).
        settings: the planner's resolved settings.
        seed: the run's seed.
        limits: the experiment's joint limits.
        planned_from: what of the trial the planner sees (``Planner.planned_from``).
    """

    trial: TrialInput
    spec: PlannerSpec
    settings: PlannerSettings
    seed: int
    limits: Limits
    planned_from: tuple[str, ...] = (KEYPOINTS_DATA,)

    @property
    def planner_id(self) -> str:
        """The versioned planner id."""
        return self.spec.id

    @property
    def key(self) -> tuple[str, str, int]:
        """(trial, planner_id, seed)."""
        return self.trial.trial, self.planner_id, self.seed

    def failed(self, status: Status, message: str, info: dict[str, Any] | None = None) -> RunRecord:
        """The record of this run when it produced no plan (its plan time is unknown: NaN)."""
        return RunRecord(
            trial=self.trial.trial,
            planner=self.spec.name,
            planner_id=self.spec.id,
            seed=self.seed,
            status=Status(status).value,
            message=message,
            plan_time_s=None,
            params=self.settings.to_dict(),
            info=dict(info or {}),
            metrics=(MetricRow("all", "plan_time", float("nan")),),
            planned_from=self.planned_from,
        )


def task_rng(seed: int, trial: str, planner: str) -> np.random.Generator:
    """The generator of one run, independent of execution order and process.

    Args:
        seed: the run's seed.
        trial: the trial id.
        planner: the planner's name.
    """
    words = [seed, zlib.crc32(trial.encode()), zlib.crc32(planner.encode())]
    return np.random.default_rng(np.random.SeedSequence(words))
