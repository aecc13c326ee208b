"""Fitting a recorded motion to the robot's (or a patient's) range of motion and speed.

Two modes for angles outside ``[q_min, q_max]``:

- ``"reject"``: an :class:`~trajbench.errors.InputError` naming the file, the joint, the worst
  value, the bound and the time it occurs;
- ``"clamp"``: the angles are clipped to the range and each clipped (joint, side of the range) is
  recorded in the :class:`FitReport`.

A patient's speed scale ``s`` in (0, 1] (``PatientProfile.speed_scale``, which also scales the
velocity, acceleration and jerk limits by ``s`` in ``PatientProfile.narrow``) slows the motion:
the series is time-stretched, ``t' = t0 + (t - t0) / s``, so that velocities scale by ``s``,
accelerations by ``s²`` and jerks by ``s³``. A motion within the robot's limits therefore stays
within the patient's narrowed limits. The limits are anatomical (see ``docs/data.md``); a
lab-frame series is fitted in anatomical signs and returned in its own frame.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from trajbench.errors import InputError
from trajbench.types import JOINT_NAMES, JointSeries, Limits

from .mirror import to_anatomical, to_lab_frame

FIT_MODES = ("reject", "clamp")
"""Accepted ``mode`` values of :func:`fit_to_limits`."""

PLAUSIBLE_ANGLE_DEG = 360.0
"""No joint angle lies beyond ±360°: such a value is refused even when clamping (it is a unit
mistake or a damaged file, not a motion to clip)."""


@dataclass(frozen=True)
class ClampRecord:
    """What clamping changed on one joint at one end of its range.

    Attributes:
        joint: the joint name.
        n_samples: how many samples were outside the range at this end.
        worst_value: the value farthest outside [rad] (anatomical).
        bound: the bound it was clamped to [rad].
        side: ``"min"`` or ``"max"``: which bound.
    """

    joint: str
    n_samples: int
    worst_value: float
    bound: float
    side: str


@dataclass(frozen=True)
class FitReport:
    """The outcome of :func:`fit_to_limits`.

    Attributes:
        mode: ``"reject"`` or ``"clamp"``.
        clamped: one record per clamped (joint, bound); empty when nothing was outside.
        speed_scale: the time-stretch factor applied (1.0: none).
    """

    mode: str
    clamped: tuple[ClampRecord, ...] = ()
    speed_scale: float = 1.0

    @property
    def changed(self) -> bool:
        """True when clamping or time stretching changed the series."""
        return bool(self.clamped) or self.speed_scale != 1.0

    def notices(self, trial: str) -> list[str]:
        """One line a clamped (joint, bound), for the console: what was clipped, by how much."""
        return [
            f"{trial}: {r.joint} clipped to its {r.side} {np.rad2deg(r.bound):.1f} deg at "
            f"{r.n_samples} samples (worst {np.rad2deg(r.worst_value):.1f} deg)"
            for r in self.clamped
        ]


def _outside(q: np.ndarray, limits: Limits) -> list[ClampRecord]:
    records = []
    for j, joint in enumerate(JOINT_NAMES):
        for side, bound, mask in (
            ("min", limits.q_min[j], q[:, j] < limits.q_min[j]),
            ("max", limits.q_max[j], q[:, j] > limits.q_max[j]),
        ):
            if mask.any():
                worst = q[mask, j].min() if side == "min" else q[mask, j].max()
                records.append(
                    ClampRecord(joint, int(mask.sum()), float(worst), float(bound), side)
                )
    return records


def time_stretch(series: JointSeries, speed_scale: float) -> JointSeries:
    """Slow a motion down by ``speed_scale``: ``t' = t0 + (t - t0) / speed_scale``.

    Args:
        series: the motion; times [s], shape (N,).
        speed_scale: factor in (0, 1]; 1 returns the series unchanged.

    Raises:
        InputError: for a factor outside (0, 1].
    """
    if not (0.0 < speed_scale <= 1.0):
        raise InputError(
            f"speed_scale must be in (0, 1], got {speed_scale}",
            source=series.source or None,
            field="speed_scale",
            value=speed_scale,
        )
    if speed_scale == 1.0:
        return series
    t0 = series.t[0]
    return replace(series, t=t0 + (series.t - t0) / speed_scale)


def fit_to_limits(
    series: JointSeries, limits: Limits, *, mode: str = "reject", speed_scale: float = 1.0
) -> tuple[JointSeries, FitReport]:
    """Fit a motion to a range of motion (reject or clamp) and a patient's speed scale.

    Args:
        series: the motion; joint angles [rad], shape (N, 4); times [s], shape (N,).
        limits: the robot's limits, possibly narrowed by ``PatientProfile.narrow`` (anatomical).
        mode: ``"reject"`` or ``"clamp"``.
        speed_scale: the patient's speed scale in (0, 1]; the series is time-stretched by
            ``1 / speed_scale``.

    Returns:
        The fitted series (same frame as ``series``) and the report.

    Raises:
        InputError: in ``"reject"`` mode when an angle is outside the range (names the file,
            joint, worst value, bound and time); for an unknown mode or a bad speed scale.
    """
    if mode not in FIT_MODES:
        raise InputError(
            f"unknown fit mode {mode!r}; valid modes are {list(FIT_MODES)}", field="fit", value=mode
        )
    anatomical = to_anatomical(series)
    records = _outside(anatomical.q, limits)
    absurd = [r for r in records if abs(np.rad2deg(r.worst_value)) > PLAUSIBLE_ANGLE_DEG]
    if absurd or (records and mode == "reject"):
        rec = (absurd or records)[0]
        j = JOINT_NAMES.index(rec.joint)
        i = int(np.argmax(anatomical.q[:, j] == rec.worst_value))
        word = "below the lower" if rec.side == "min" else "above the upper"
        raise InputError(
            f"angle {rec.worst_value:.4f} rad ({np.rad2deg(rec.worst_value):.1f} deg) at "
            f"t = {anatomical.t[i]:.2f} s is {word} bound {rec.bound:.4f} rad "
            f"({np.rad2deg(rec.bound):.1f} deg) of the range of motion "
            f"[{np.rad2deg(limits.q_min[j]):.1f}, {np.rad2deg(limits.q_max[j]):.1f}] deg "
            f"({rec.n_samples} samples outside); "
            + (
                f"beyond ±{PLAUSIBLE_ANGLE_DEG:.0f} deg it is not a joint angle (degrees in a "
                "radian column, or a damaged file?)"
                if absurd
                else "use fit='clamp' to clip it"
            ),
            source=series.source or None,
            field=f"q_{rec.side}",
            joint=rec.joint,
            value=rec.worst_value,
        )
    fitted = anatomical
    if records:
        fitted = replace(anatomical, q=np.clip(anatomical.q, limits.q_min, limits.q_max))
    fitted = time_stretch(fitted, speed_scale)
    if series.frame == "lab":
        fitted = to_lab_frame(fitted)
    return fitted, FitReport(mode, tuple(records), float(speed_scale))
