"""Agreement of computed joint angles with published ones (UE-ADL ``*angles.csv`` files).

The published UE-ADL angles are trimmed at movement onset and offset (3 % of the peak finger
velocity), so they start later than the raw marker trial. They are aligned by the lag that
maximises the Pearson correlation between the finger speed computed from the fingertip marker
and the published ``Finger Velocity`` column (a marker-only quantity, free of angle conventions);
without a finger speed, the elbow angle J3 is used. Per joint the figures are the Pearson
correlation r, the mean offset (computed - published), the RMS difference as computed (after
the convention's constant offset, nothing fitted to the trial) and the RMS after removing the
trial's own mean offset (the shape error). A joint below :data:`TARGET_MIN_R` or above
:data:`TARGET_MAX_RMS_DEG` gives a warning, and so does a published finger speed that does not
follow the trial's fingertip (:data:`SPEED_MIN_R`: the published file holds another motion).

The published file must be of the trial's task, arm and trial number when both names tell
(``ADL001CR1.csv`` against ``ADL001CR1angles.csv``, any of the four UE-ADL tasks).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from trajbench.data.adl import TASK_LETTERS
from trajbench.data.rawtable import read_csv_table
from trajbench.data.table import normalise_name
from trajbench.data.ue_adl import FILE_PATTERN, load_ue_adl_file
from trajbench.errors import InputError
from trajbench.types import JOINT_NAMES

from .pipeline import MarkerAngles, onset_offset

FINGER_COLUMN = "Finger Velocity"
"""The UE-ADL column of the finger speed."""

ONSET_FRACTION = 0.03
"""Fraction of the peak finger speed that marks movement onset and offset (UE-ADL: 3 %)."""

ALIGN_JOINT = 2
"""Joint used for alignment when no finger speed is available (J3, elbow flexion)."""

TARGET_MIN_R = 0.95
"""Lowest Pearson r of a joint before the comparison warns."""

TARGET_MAX_RMS_DEG = 5.0
"""Largest RMS difference [deg] of a joint (after the convention's offset) before it warns."""

SPEED_MIN_R = 0.9
"""Lowest Pearson r of the aligned published finger speed with the fingertip speed before the
comparison warns that the published file holds another motion (64 UE-ADL first trials: 0.928
and above, except ADL004CR1 at 0.21, whose published angles are of the resting left arm)."""

TRIAL_PATTERN = re.compile(r"^(?P<task>[DCFA])(?P<side>[LR])(?P<number>\d+)$")
"""A UE-ADL trial id, as a marker trial's file stem gives it (``ADL001CR1.csv`` -> ``CR1``)."""


@dataclass(frozen=True)
class Agreement:
    """Agreement of one joint.

    Attributes:
        joint: the joint name.
        r: Pearson correlation.
        offset_deg: mean of computed - published [deg].
        rms_deg: RMS of computed - published [deg] (the computed angles include the marker
            set's offsets; nothing is removed).
        sd_deg: RMS of computed - published - offset_deg [deg] (the shape error).
        n: samples compared.
        range_deg: range (max - min) of the published joint [deg]: r means little when the
            joint barely moves.
    """

    joint: str
    r: float
    offset_deg: float
    rms_deg: float
    sd_deg: float
    n: int
    range_deg: float

    @property
    def meets_targets(self) -> bool:
        """True when r >= :data:`TARGET_MIN_R` and RMS <= :data:`TARGET_MAX_RMS_DEG`."""
        return self.r >= TARGET_MIN_R and self.rms_deg <= TARGET_MAX_RMS_DEG


def best_lag(reference: NDArray, signal: NDArray) -> int:
    """The shift k maximising the correlation of ``signal[k:k+M]`` with ``reference``.

    Args:
        reference: the shorter series, shape (M,).
        signal: the longer series, shape (N,), N >= M.

    Raises:
        InputError: when the reference is longer than the signal.
    """
    m, n = len(reference), len(signal)
    if m > n:
        raise InputError(
            f"the published series ({m} samples) is longer than the computed one ({n})",
            field="samples",
        )
    windows = np.lib.stride_tricks.sliding_window_view(signal, m)
    w = windows - windows.mean(axis=1, keepdims=True)
    ref = reference - reference.mean()
    r = (w @ ref) / (np.linalg.norm(w, axis=1) * np.linalg.norm(ref) + 1e-300)
    return int(np.argmax(r))


def agreement(computed: NDArray, published: NDArray, joint: str) -> Agreement:
    """Correlation, mean offset and RMS of two angle series [rad], shape (M,)."""
    a, b = np.rad2deg(computed), np.rad2deg(published)
    d = a - b
    return Agreement(
        joint,
        float(np.corrcoef(a, b)[0, 1]),
        float(d.mean()),
        float(np.sqrt(np.mean(d**2))),
        float(d.std()),
        len(d),
        float(np.ptp(b)),
    )


def published_finger_speed(path: Path) -> NDArray | None:
    """The ``Finger Velocity`` column of a UE-ADL angle file, or None when it has none."""
    table = read_csv_table(path)
    names = [normalise_name(c) for c in table.columns]
    key = normalise_name(FINGER_COLUMN)
    if key not in names:
        return None
    return table.finite_columns([names.index(key)])[:, 0]


@dataclass(frozen=True)
class Comparison:
    """The aligned comparison of a marker trial with its published angles.

    Attributes:
        published: the published file.
        lag: frame index of the raw trial at which the published series starts.
        aligned_by: ``"finger speed"`` or ``"elbow angle"``.
        onset: first frame index above 3 % of the peak finger speed (None without a finger).
        joints: per-joint agreement, J1..J4.
        speed_r: Pearson r of the aligned published finger speed with the fingertip speed
            (None when aligned by the elbow angle).
        task: the published file's task id (None when its name does not tell).
    """

    published: str
    lag: int
    aligned_by: str
    onset: int | None
    joints: tuple[Agreement, ...]
    speed_r: float | None = None
    task: str | None = None

    @property
    def meets_targets(self) -> bool:
        """True when every joint meets the targets."""
        return all(a.meets_targets for a in self.joints)

    @property
    def speed_follows(self) -> bool:
        """False when the published finger speed does not follow the fingertip's."""
        return self.speed_r is None or self.speed_r >= SPEED_MIN_R

    @property
    def warnings(self) -> tuple[str, ...]:
        """One line per joint below the agreement targets, and one for a foreign finger speed."""
        name = Path(self.published).name
        out = [] if self.speed_follows else [
            f"the Finger Velocity of {name} does not follow this trial's fingertip speed "
            f"(r = {self.speed_r:.2f} aligned, warning below {SPEED_MIN_R}): the published file "
            "seems to hold another motion (another trial, or the other arm)"
        ]  # fmt: skip
        out += [
            f"{a.joint} agrees with {name} at r = {a.r:.3f}, RMS "
            f"{a.rms_deg:.1f} deg (warning below r {TARGET_MIN_R} or above "
            f"{TARGET_MAX_RMS_DEG:g} deg)"
            for a in self.joints
            if not a.meets_targets
        ]
        return tuple(out)

    def lines(self) -> list[str]:
        """The agreement table, one line per joint."""
        speed = "" if self.speed_r is None else f", speeds r = {self.speed_r:.3f}"
        out = [
            f"agreement with {self.published} (aligned by {self.aligned_by} at frame index "
            f"{self.lag}{speed}; 3% onset at {self.onset}); {self.joints[0].n} samples:",
            f"  {'joint':<18} {'r':>6} {'offset':>8} {'RMS':>6} {'RMS-offset':>10}  [deg]",
        ]
        out += [
            f"  {a.joint:<18} {a.r:6.3f} {a.offset_deg:8.2f} {a.rms_deg:6.2f} {a.sd_deg:10.2f}"
            for a in self.joints
        ]
        return out


def published_side(path: Path) -> str | None:
    """The arm of a UE-ADL angle file from its name (``...DL1angles.csv`` -> ``"L"``), or None."""
    match = FILE_PATTERN.match(path.name)
    return match["side"] if match else None


def check_same_trial(trial: str, path: Path) -> str | None:
    """The published file's task id; refuse a file of another task or trial number.

    Args:
        trial: the marker trial's id (``"CR1"``, from its file stem).
        path: the published ``*angles.csv`` file.

    Returns:
        The task id of the published file (``ue-adl/comb-hair/v1``), None when its name does
        not follow the UE-ADL pattern.

    Raises:
        InputError: when both names tell and the task letters or the trial numbers differ.
    """
    pub = FILE_PATTERN.match(path.name)
    if pub is None:
        return None
    task = TASK_LETTERS[pub["task"]]
    own = TRIAL_PATTERN.match(trial)
    if own is None:
        return task.id
    if own["task"] != pub["task"]:
        raise InputError(
            f"the published angles are of {task.name} (by the file name), the marker trial "
            f"{trial} of {TASK_LETTERS[own['task']].name}; compare with the trial's own "
            f"...{trial}angles.csv",
            source=str(path),
            field="task",
            value=pub["task"],
        )
    if int(own["number"]) != int(pub["number"]):
        raise InputError(
            f"the published angles are of trial {pub['number']} (by the file name), the "
            f"marker trial is {trial}; compare with the trial's own ...{trial}angles.csv",
            source=str(path),
            field="trial",
            value=pub["number"],
        )
    return task.id


def compare_with_published(result: MarkerAngles, published: str | Path) -> Comparison:
    """Compare the computed angles (with the marker set's offsets) with a UE-ADL angle file.

    Args:
        result: angles computed from the whole raw trial (not trimmed).
        published: the trial's ``*angles.csv`` file.

    Returns:
        The lag and the agreement of each joint.

    Raises:
        InputError: when the file's name says it is of the other arm, task or trial (see
            :func:`check_same_trial`), or it is longer than the computed trial.
    """
    path = Path(published)
    side = published_side(path)
    if side is not None and side != result.series.side:
        raise InputError(
            f"the published angles are of the {side} arm (by the file name), the marker angles "
            f"of the {result.series.side} arm; compute the {side} arm (--side {side})",
            source=str(path),
            field="side",
            value=side,
        )
    task = check_same_trial(result.series.trial or "", path)
    pub = load_ue_adl_file(path)
    q = result.series.q
    finger = published_finger_speed(path)
    onset = speed_r = None
    if finger is not None and result.fingertip_speed is not None:
        lag = best_lag(finger, result.fingertip_speed)
        aligned_by = "finger speed"
        onset = onset_offset(result.fingertip_speed, ONSET_FRACTION)[0]
        own = result.fingertip_speed[lag : lag + len(finger)]
        speed_r = float(np.corrcoef(own, finger)[0, 1])
    else:
        lag = best_lag(pub.q[:, ALIGN_JOINT], q[:, ALIGN_JOINT])
        aligned_by = "elbow angle"
    window = q[lag : lag + len(pub.t)]
    joints = tuple(
        agreement(window[:, j], pub.q[:, j], joint) for j, joint in enumerate(JOINT_NAMES)
    )
    return Comparison(str(path), lag, aligned_by, onset, joints, speed_r, task)
