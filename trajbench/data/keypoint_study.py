"""How many keypoints a task needs: the recorded motion against the curve through K keypoints.

For a trial q(t) (affected side, fitted to the range of motion with ``fit="clamp"`` so that
every trial counts, :func:`~trajbench.data.datasets.prepare_trial`) and K equidistant
keypoints (:func:`~trajbench.data.keypoints.extract_keypoints`), the minimum-jerk curve through
them is the quintic spline at rest at both ends, ``s_K`` (:func:`~trajbench.curves.
rest_quintic_spline`, the ``quintic-c4`` planner's curve). Its error on joint j, at the N
recorded samples, is

    e_j = q_j(t_n) - s_K,j(t_n),   RMS_j = sqrt(mean_n e_j²),   MAX_j = max_n |e_j|,

and over the joints ``RMS = sqrt(mean_j RMS_j²)`` (the RMS over every sample and joint) and
``MAX = max_j MAX_j``.

The default K of a task (:func:`rule_keypoints`, ``AdlTask.default_keypoints``) is the smallest
K in :data:`KEYPOINT_RANGE` whose overall RMS error is at most :data:`RULE_THRESHOLD_DEG` on
the fraction :data:`RULE_QUANTILE` of the task's trials (``docs/tasks.md`` gives the reasons
and the table).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from trajbench.curves import rest_quintic_spline
from trajbench.errors import InputError
from trajbench.types import JointSeries, Limits

from .adl import adl_task
from .datasets import prepare_trial
from .keypoints import extract_keypoints

FloatArray = NDArray[np.float64]

KEYPOINT_RANGE: tuple[int, ...] = tuple(range(5, 41))
"""The numbers of keypoints studied, K = 5..40."""

RULE_THRESHOLD_DEG = 1.0
"""The rule's bound on the overall RMS error of the keypoint curve [deg]."""

RULE_QUANTILE = 0.9
"""The fraction of a task's trials that must meet :data:`RULE_THRESHOLD_DEG`."""


@dataclass(frozen=True)
class KeypointError:
    """The error of the curve through K keypoints against the motion.

    Attributes:
        k: the number of keypoints.
        rms: RMS error per joint [rad], shape (4,).
        max: largest absolute error per joint [rad], shape (4,).
    """

    k: int
    rms: FloatArray
    max: FloatArray

    @property
    def overall_rms(self) -> float:
        """RMS error over every sample and joint [rad]."""
        return float(np.sqrt(np.mean(self.rms**2)))

    @property
    def overall_max(self) -> float:
        """Largest absolute error over every sample and joint [rad]."""
        return float(self.max.max())


def keypoint_error(series: JointSeries, k: int) -> KeypointError:
    """The error of the minimum-jerk curve through K keypoints of a motion, at its samples.

    Args:
        series: the motion; times [s], shape (N,); joint angles [rad], shape (N, 4).
        k: the number of keypoints, 2 <= K <= N.

    Raises:
        InputError: for a bad K (:func:`~trajbench.data.keypoints.extract_keypoints`).
    """
    keypoints = extract_keypoints(series, k)
    curve = rest_quintic_spline(keypoints.t, keypoints.q)
    error = series.q - curve(series.t - series.t[0])
    return KeypointError(int(k), np.sqrt(np.mean(error**2, axis=0)), np.abs(error).max(axis=0))


@dataclass(frozen=True)
class KeypointStudy:
    """The keypoint error of every trial of one task at every K.

    Attributes:
        task: the task id.
        ks: the numbers of keypoints, shape (M,).
        trials: the trial ids, shape (T,).
        rms: RMS error [rad], shape (T, M, 4).
        max: largest absolute error [rad], shape (T, M, 4).
        n_clamped: trials that clamping to the range of motion changed.
    """

    task: str
    ks: tuple[int, ...]
    trials: tuple[str, ...]
    rms: FloatArray
    max: FloatArray
    n_clamped: int

    @property
    def overall_rms(self) -> FloatArray:
        """RMS error over samples and joints [rad], shape (T, M)."""
        return np.asarray(np.sqrt(np.mean(self.rms**2, axis=2)), dtype=np.float64)

    @property
    def overall_max(self) -> FloatArray:
        """Largest absolute error over samples and joints [rad], shape (T, M)."""
        return np.asarray(self.max.max(axis=2), dtype=np.float64)

    def quantile(self, q: float, *, stat: str = "rms") -> FloatArray:
        """A quantile over the trials of the overall ``rms`` or ``max`` error [rad], shape (M,)."""
        values = self.overall_rms if stat == "rms" else self.overall_max
        return np.asarray(np.quantile(values, q, axis=0), dtype=np.float64)

    def joint_median(self, *, stat: str = "rms") -> FloatArray:
        """The median over the trials of each joint's ``rms`` or ``max`` error [rad], (M, 4)."""
        values = self.rms if stat == "rms" else self.max
        return np.asarray(np.median(values, axis=0), dtype=np.float64)


def study_keypoints(
    series: Sequence[JointSeries],
    limits: Limits,
    *,
    task: str,
    ks: Iterable[int] = KEYPOINT_RANGE,
) -> KeypointStudy:
    """The keypoint error of every trial of a task at every K, on the prepared motion.

    Args:
        series: the task's recorded (healthy-arm) trials; angles [rad], shape (N, 4).
        limits: the robot's limits (the range of motion the trials are clamped to).
        task: the task id or name.
        ks: the numbers of keypoints.

    Raises:
        InputError: an unknown task (did-you-mean), no trials, a trial of another task, a K
            beyond a trial's samples.
    """
    task_id = adl_task(task).id
    ks = tuple(int(k) for k in ks)
    if not series:
        raise InputError(f"no trials of {task_id} to study", field="task", value=task_id)
    rms = np.empty((len(series), len(ks), 4))
    mx = np.empty_like(rms)
    clamped = 0
    for i, s in enumerate(series):
        if s.task and s.task != task_id:
            raise InputError(f"a trial of {s.task}, not of {task_id}", source=s.source or None,
                             field="task", value=s.task)  # fmt: skip
        prepared = prepare_trial(s, limits, k=2, fit="clamp")
        clamped += bool(prepared.fit.clamped)
        for m, k in enumerate(ks):
            err = keypoint_error(prepared.affected, k)
            rms[i, m], mx[i, m] = err.rms, err.max
    return KeypointStudy(task_id, ks, tuple(s.trial_id for s in series), rms, mx, clamped)


def rule_keypoints(
    study: KeypointStudy,
    *,
    threshold_deg: float = RULE_THRESHOLD_DEG,
    quantile: float = RULE_QUANTILE,
) -> int | None:
    """The smallest K whose overall RMS error is at most ``threshold_deg`` on the fraction
    ``quantile`` of the trials; None when no K studied meets it."""
    met = study.quantile(quantile) <= np.deg2rad(threshold_deg)
    return study.ks[int(np.argmax(met))] if met.any() else None


def dataset_keypoint_studies(
    dataset_dir: str | Path,
    limits: Limits,
    *,
    tasks: Iterable[str] | None = None,
    ks: Iterable[int] = KEYPOINT_RANGE,
) -> list[KeypointStudy]:
    """:func:`study_keypoints` of each task in a UE-ADL folder (all four tasks when None).

    Raises:
        InputError: an unknown task; a folder without files of a task asked; a bad file.
    """
    from .feasibility import resolve_tasks
    from .ue_adl import load_ue_adl

    ks = tuple(ks)
    return [
        study_keypoints(load_ue_adl(dataset_dir, tasks=(t,)), limits, task=t, ks=ks)
        for t in resolve_tasks(tasks)
    ]
