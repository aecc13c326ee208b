"""Every metric of one plan, as long-form rows ``(joint, name, value)``.

The names, units, and the meaning of each ``"all"`` row are the plan metrics of
:mod:`trajbench.metrics.catalogue`; their equations are in ``docs/metrics.md``. Joints are
``"1".."4"`` (J1..J4 in the order of :data:`trajbench.types.JOINT_NAMES`) or ``"all"`` for a
whole-trajectory value.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from trajbench.errors import InputError
from trajbench.metrics import kinematics, smoothness, tracking
from trajbench.metrics.catalogue import CATALOGUE, JOINT_LABELS, MetricRow
from trajbench.types import N_JOINTS, FloatArray, JointSeries, Keypoints, Limits, Trajectory

if TYPE_CHECKING:  # pandas is imported where a table is made
    import pandas as pd

MOTIONLESS_SPEED = 1e-9
"""Peak speed [rad/s] at or below which a joint counts as not moving: its SPARC and LDLJ are NaN."""


def _rows(name: str, per_joint: ArrayLike | None, whole: float | None = None) -> list[MetricRow]:
    rows = []
    if per_joint is not None:
        rows = [MetricRow(str(j + 1), name, v) for j, v in enumerate(np.asarray(per_joint))]
    if whole is not None:
        rows.append(MetricRow("all", name, whole))
    return rows


def _smoothness(qd: FloatArray, fs: float) -> tuple[FloatArray, FloatArray, float, float]:
    """SPARC of each joint's speed |qd_j| and of ||qd||; LDLJ of each qd_j and of the vector qd."""
    sparc_j = np.full(N_JOINTS, np.nan)
    ldlj_j = np.full(N_JOINTS, np.nan)
    for j in range(N_JOINTS):
        if np.abs(qd[:, j]).max() > MOTIONLESS_SPEED:
            sparc_j[j] = smoothness.sparc(np.abs(qd[:, j]), fs)
            ldlj_j[j] = smoothness.log_dimensionless_jerk(qd[:, j], fs, "speed")
    speed = np.linalg.norm(qd, axis=1)
    if speed.max() <= MOTIONLESS_SPEED:
        return sparc_j, ldlj_j, float("nan"), float("nan")
    return (
        sparc_j,
        ldlj_j,
        smoothness.sparc(speed, fs),
        smoothness.log_dimensionless_jerk(qd, fs, "speed"),
    )


def score(
    trajectory: Trajectory,
    keypoints: Keypoints,
    limits: Limits,
    *,
    reference: ArrayLike | Trajectory | None = None,
    recorded: JointSeries | None = None,
    plan_time_s: float | None = None,
) -> list[MetricRow]:
    """Every metric of one plan, in long form.

    Args:
        trajectory: the plan (angles [rad], shape (N, 4), period dt [s]).
        keypoints: the K x 4 keypoints [rad] with their times [s] the plan was made from.
        limits: the limits to count violations against.
        reference: the reference trajectory for ``rmse_reference``: angles [rad] of shape (N, 4)
            on the trajectory's grid, (M, 4) spanning its duration, or a :class:`Trajectory`
            (see :func:`trajbench.metrics.tracking.reference_on_grid`); None computes Q_ref, the
            clamped cubic spline through the keypoints, at the trajectory's period.
        recorded: the human's recorded (mirrored) motion; when given, ``rmse_recorded`` rows
            are added.
        plan_time_s: wall time of planning [s]; when given, a ``plan_time`` row is added.

    Returns:
        Rows in the order of :data:`~trajbench.metrics.catalogue.CATALOGUE`, joints
        ``"1".."4"`` then ``"all"``, as the catalogue's ``rows`` says for each metric; the jerk
        cost ratios are added later, against the optimum of the same problem. SPARC and LDLJ of
        a joint that does not move are NaN.

    Raises:
        InputError: for a bad ``reference`` or a negative or non-finite ``plan_time_s``.
    """
    if plan_time_s is not None and not (np.isfinite(plan_time_s) and plan_time_s >= 0):
        raise InputError(
            f"plan time must be a finite number of seconds >= 0, got {plan_time_s!r}",
            field="plan_time_s",
            value=plan_time_s,
        )
    stds = kinematics.standard_deviations(trajectory)
    peaks = kinematics.peaks(trajectory)
    cost = kinematics.jerk_cost(trajectory)
    violations = kinematics.limit_violations(trajectory, limits)
    kp_rmse, kp_rmse_all = tracking.keypoint_rmse(trajectory, keypoints)
    kp_max = tracking.keypoint_max_error(trajectory, keypoints)
    ref_rmse, ref_rmse_all = tracking.rmse(
        tracking.reference_errors(trajectory, keypoints, reference)
    )
    sparc_j, ldlj_j, sparc_all, ldlj_all = _smoothness(trajectory.qd, 1.0 / trajectory.dt)

    rows: list[MetricRow] = []
    for name, values in (*stds.items(), *peaks.items()):
        rows += _rows(name, values)
    rows += _rows("jerk_cost", cost, float(cost.sum()))
    rows += _rows("limit_violations", violations, float(violations.sum()))
    rows += _rows("rmse_keypoints", kp_rmse, kp_rmse_all)
    rows += _rows("max_err_keypoints", kp_max, float(kp_max.max()))
    rows += _rows("rmse_reference", ref_rmse, ref_rmse_all)
    rows += _rows("sparc", sparc_j, sparc_all)
    rows += _rows("ldlj", ldlj_j, ldlj_all)
    rows += _rows("duration", None, trajectory.duration)
    if plan_time_s is not None:
        rows += _rows("plan_time", None, float(plan_time_s))
    if recorded is not None:
        rec_rmse, rec_rmse_all = tracking.rmse(tracking.recorded_errors(trajectory, recorded))
        rows += _rows("rmse_recorded", rec_rmse, rec_rmse_all)
    return rows


def metrics_table(rows: Iterable[MetricRow]) -> pd.DataFrame:
    """Rows as a table: one row a joint (``"1".."4"``, ``"all"``), one column a metric.

    Args:
        rows: metric rows, e.g. from :func:`score`; at most one per (joint, name).

    Returns:
        A DataFrame indexed by joint label, columns in the order of the catalogue (only the
        metrics present), NaN where a joint has no value for a metric.
    """
    import pandas as pd

    frame = pd.DataFrame(
        [(r.joint, r.name, r.value) for r in rows], columns=["joint", "name", "value"]
    )
    table = frame.pivot(index="joint", columns="name", values="value")
    joints = [j for j in JOINT_LABELS if j in table.index]
    names = [n for n in CATALOGUE if n in table.columns]
    table = table.reindex(index=joints, columns=names)
    table.columns.name = None
    return table
