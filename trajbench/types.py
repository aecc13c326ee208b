"""Core data types that cross module boundaries.

Every type is a frozen dataclass, validated once in ``__post_init__``, with its arrays made
read-only. Angles are in radians, times in seconds, and joint arrays have the joint axis last,
in the order of :data:`JOINT_NAMES`.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajbench.derivatives import Derivatives, finite_differences
from trajbench.errors import InputError, InvalidTrajectoryError

FloatArray = NDArray[np.float64]
"""A float64 array (shapes are given where each is used)."""

JOINT_NAMES: tuple[str, ...] = ("shoulder_hadd", "shoulder_flex", "elbow_flex", "forearm_pronation")
"""The robot's joints, J1..J4, in the order used by every ``(..., 4)`` array."""

N_JOINTS = len(JOINT_NAMES)

DT_SLACK = 1e-9
"""Slack [s] when checking times against a trajectory's span."""

MIN_SAMPLES = 5
"""Fewest samples of a Trajectory: the jerk stencil needs five."""


def _frozen_array(value: ArrayLike, name: str, *, ndim: int, source: str | None) -> FloatArray:
    """Return ``value`` as a read-only float64 array, checking its rank and finiteness."""
    arr = np.array(value, dtype=np.float64, copy=True)
    if arr.ndim != ndim:
        raise InputError(
            f"expected a {ndim}-D array, got shape {arr.shape}", source=source, field=name
        )
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        joint = JOINT_NAMES[idx[-1]] if ndim == 2 and arr.shape[-1] == N_JOINTS else None
        raise InputError(
            f"non-finite value {arr[idx]} at index {idx[0]}; every value must be finite",
            source=source,
            field=name,
            joint=joint,
            value=float(arr[idx]),
        )
    arr.setflags(write=False)
    return arr


def _check_joint_columns(arr: FloatArray, name: str, source: str | None) -> None:
    if arr.shape[-1] != N_JOINTS:
        raise InputError(
            f"expected {N_JOINTS} joint columns {JOINT_NAMES}, got shape {arr.shape}",
            source=source,
            field=name,
        )


def _check_increasing(t: FloatArray, name: str, source: str | None) -> None:
    steps = np.diff(t)
    if steps.size and not (steps > 0).all():
        i = int(np.argmax(steps <= 0))
        kind = "duplicate" if steps[i] == 0 else "decreasing"
        raise InputError(
            f"{kind} time at index {i + 1}: {t[i + 1]!r} after {t[i]!r}; "
            "times must strictly increase",
            source=source,
            field=name,
            value=float(t[i + 1]),
        )


def _timed_angles(
    t: ArrayLike, q: ArrayLike, source: str | None, unit: str
) -> tuple[FloatArray, FloatArray]:
    """Validated, read-only times (N,) and joint angles (N, 4): finite, matching lengths, at
    least two, strictly increasing times. ``unit`` names the rows in messages."""
    t = _frozen_array(t, "t", ndim=1, source=source)
    q = _frozen_array(q, "q", ndim=2, source=source)
    _check_joint_columns(q, "q", source)
    if t.shape[0] != q.shape[0]:
        raise InputError(f"t has {t.shape[0]} {unit} but q has {q.shape[0]}", source=source)
    if t.shape[0] < 2:
        raise InputError(f"need at least 2 {unit}, got {t.shape[0]}", source=source, field="t")
    _check_increasing(t, "t", source)
    return t, q


SIDES: tuple[str, ...] = ("L", "R")
"""The arms: left and right."""


def checked_side(
    side: object, *, source: str | None = None, field: str = "side", normalise: bool = False
) -> str:
    """``side`` if it is ``"L"`` or ``"R"`` (with ``normalise``, case and spaces are ignored).

    Raises:
        InputError: for anything else, naming the source and field.
    """
    norm = side.strip().upper() if normalise and isinstance(side, str) else side
    if norm not in SIDES:
        raise InputError(
            f"side must be 'L' or 'R', got {side!r}", source=source, field=field, value=side
        )
    return str(norm)


class Status(enum.StrEnum):
    """Outcome of planning one trial (stored as its string value)."""

    OK = "ok"
    INFEASIBLE = "infeasible"  # the problem has no solution under the limits
    SOLVER_FAILED = "solver_failed"  # the solver stopped without a solution
    TIMEOUT = "timeout"
    LIMIT_VIOLATION = "limit_violation"  # a trajectory was produced but breaks the limits
    INVALID_INPUT = "invalid_input"  # keypoints the planner cannot use (too few, ...)
    INVALID_OUTPUT = "invalid_output"  # wrong shape, NaN, non-uniform dt
    MISSING_DEPENDENCY = "missing_dependency"
    ERROR = "error"  # an unexpected exception inside the planner


@dataclass(frozen=True)
class JointSeries:
    """A recorded joint-angle time series.

    Attributes:
        t: sample times [s], shape (N,), strictly increasing.
        q: joint angles [rad], shape (N, 4), joint order of :data:`JOINT_NAMES`.
        source: where the data came from (file path or generator id).
        subject: subject id, e.g. ``"ADL001"``.
        side: the arm, ``"L"`` or ``"R"``.
        trial: trial id within the subject, e.g. ``"DL1"``.
        frame: ``"anatomical"`` (clinical, side-independent signs) or ``"lab"`` (signs of a
            frame fixed to the robot base); see ``docs/data.md``.
        task: the task id (``ue-adl/drinking/v1``, :mod:`trajbench.data.adl`), or ``""`` when
            the source does not say (a table, a ``.mot`` file).
    """

    t: FloatArray
    q: FloatArray
    source: str = ""
    subject: str = ""
    side: str = "R"
    trial: str = ""
    frame: str = "anatomical"
    task: str = ""

    def __post_init__(self) -> None:
        src = self.source or None
        t, q = _timed_angles(self.t, self.q, src, "samples")
        checked_side(self.side, source=src)
        if self.frame not in ("anatomical", "lab"):
            raise InputError(
                f"frame must be 'anatomical' or 'lab', got {self.frame!r}",
                source=src,
                field="frame",
            )
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "q", q)

    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def trial_id(self) -> str:
        """A unique, readable id: ``subject/trial`` (e.g. ``ADL001/DL1``)."""
        return f"{self.subject}/{self.trial}" if self.subject else self.trial


@dataclass(frozen=True)
class Keypoints:
    """Keypoints a planner must pass: the paper's K x 4 matrix, with the human's timing.

    Attributes:
        t: keypoint times [s], shape (K,), strictly increasing, ``t[0] == 0``.
        q: joint angles [rad], shape (K, 4).
        source: the trial the keypoints came from (a readable id).
    """

    t: FloatArray
    q: FloatArray
    source: str = ""

    def __post_init__(self) -> None:
        src = self.source or None
        t, q = _timed_angles(self.t, self.q, src, "keypoints")
        if t[0] != 0.0:
            raise InputError(f"keypoint times must start at 0, got {t[0]!r}", source=src, field="t")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "q", q)

    @property
    def count(self) -> int:
        """Number of keypoints K."""
        return int(self.t.shape[0])

    @property
    def duration(self) -> float:
        """Time of the last keypoint [s]."""
        return float(self.t[-1])


@dataclass(frozen=True)
class Limits:
    """Joint limits of the robot (optionally narrowed for a patient), per joint.

    Attributes:
        q_min: lower range of motion [rad], shape (4,).
        q_max: upper range of motion [rad], shape (4,).
        v_max: velocity limit [rad/s], shape (4,) (the paper's V_max, eq. 10).
        a_max: acceleration limit [rad/s^2], shape (4,).
        j_max: jerk limit [rad/s^3], shape (4,).
        v_safe: comfortable velocity [rad/s], shape (4,), ``v_safe <= v_max`` (eq. 10's V_safe).
    """

    q_min: FloatArray
    q_max: FloatArray
    v_max: FloatArray
    a_max: FloatArray
    j_max: FloatArray
    v_safe: FloatArray

    def __post_init__(self) -> None:
        for name in ("q_min", "q_max", "v_max", "a_max", "j_max", "v_safe"):
            arr = _frozen_array(getattr(self, name), name, ndim=1, source=None)
            if arr.shape != (N_JOINTS,):
                raise InputError(f"expected shape ({N_JOINTS},), got {arr.shape}", field=name)
            object.__setattr__(self, name, arr)
        for j, joint in enumerate(JOINT_NAMES):
            if not self.q_min[j] < self.q_max[j]:
                raise InputError(
                    f"q_min {self.q_min[j]} must be below q_max {self.q_max[j]}",
                    field="q_min",
                    joint=joint,
                )
            for name in ("v_max", "a_max", "j_max", "v_safe"):
                if not getattr(self, name)[j] > 0:
                    raise InputError(
                        f"must be positive, got {getattr(self, name)[j]}", field=name, joint=joint
                    )
            if self.v_safe[j] > self.v_max[j]:
                raise InputError(
                    f"v_safe {self.v_safe[j]} exceeds v_max {self.v_max[j]}",
                    field="v_safe",
                    joint=joint,
                )

    def to_dict(self) -> dict[str, list[float]]:
        """Per field, its 4 values (SI units) as a list."""
        return {name: [float(v) for v in getattr(self, name)] for name in LIMIT_FIELDS}

    @classmethod
    def from_dict(cls, data: Mapping[str, Sequence[float]]) -> Limits:
        """The inverse of :meth:`to_dict`.

        Raises:
            InputError: a missing field or a value :class:`Limits` refuses.
        """
        missing = [name for name in LIMIT_FIELDS if name not in data]
        if missing:
            raise InputError(f"limits lack {missing}", field="limits")
        return cls(**{name: np.asarray(data[name], dtype=float) for name in LIMIT_FIELDS})


LIMIT_FIELDS = ("q_min", "q_max", "v_max", "a_max", "j_max", "v_safe")
"""The fields of :class:`Limits`, in order."""


@dataclass(frozen=True)
class Trajectory:
    """A joint trajectory sampled at a uniform period, starting at t = 0.

    Attributes:
        dt: sample period [s].
        q: joint angles [rad], shape (N, 4), N >= 5.
        keypoint_times: when the plan passes each keypoint [s], shape (K,), for a planner that
            retimes the motion; None means at the keypoints' own times (scaled to the duration).
    """

    dt: float
    q: FloatArray
    keypoint_times: FloatArray | None = None

    def __post_init__(self) -> None:
        try:
            self._validate()
        except InvalidTrajectoryError:
            raise
        except InputError as exc:
            raise InvalidTrajectoryError(
                exc.detail, source=exc.source, field=exc.field, joint=exc.joint, value=exc.value
            ) from None

    def _validate(self) -> None:
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise InputError(f"dt must be a positive finite number, got {self.dt!r}", field="dt")
        q = _frozen_array(self.q, "q", ndim=2, source=None)
        _check_joint_columns(q, "q", None)
        if q.shape[0] < MIN_SAMPLES:
            raise InputError(f"need at least {MIN_SAMPLES} samples, got {q.shape[0]}", field="q")
        object.__setattr__(self, "dt", float(self.dt))
        object.__setattr__(self, "q", q)
        if self.keypoint_times is not None:
            marks = _frozen_array(self.keypoint_times, "keypoint_times", ndim=1, source=None)
            _check_increasing(marks, "keypoint_times", None)
            end = (q.shape[0] - 1) * self.dt
            if marks[0] < -DT_SLACK or marks[-1] > end + DT_SLACK:
                raise InputError(
                    f"keypoint times [{marks[0]}, {marks[-1]}] s leave the trajectory [0, {end}] s",
                    field="keypoint_times",
                )
            object.__setattr__(self, "keypoint_times", marks)

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.q.shape[0])

    @property
    def duration(self) -> float:
        """(N - 1) * dt [s]."""
        return (self.n_samples - 1) * self.dt

    @cached_property
    def t(self) -> FloatArray:
        """Sample times [s], shape (N,)."""
        t = np.arange(self.n_samples, dtype=np.float64) * self.dt
        t.setflags(write=False)
        return t

    @cached_property
    def derivatives(self) -> Derivatives:
        """Velocity, acceleration and jerk by :func:`trajbench.derivatives.finite_differences`."""
        return finite_differences(self.q, self.dt)

    @property
    def qd(self) -> FloatArray:
        """Joint velocities [rad/s], shape (N, 4)."""
        return self.derivatives.qd

    @property
    def qdd(self) -> FloatArray:
        """Joint accelerations [rad/s^2], shape (N, 4)."""
        return self.derivatives.qdd

    @property
    def qddd(self) -> FloatArray:
        """Joint jerks [rad/s^3] on the sample intervals, shape (N - 1, 4)."""
        return self.derivatives.qddd

    @cached_property
    def jerk_times(self) -> FloatArray:
        """Midpoints of the sample intervals [s], shape (N - 1,): where :attr:`qddd` applies."""
        t = (np.arange(self.n_samples - 1, dtype=np.float64) + 0.5) * self.dt
        t.setflags(write=False)
        return t

    def at(self, times: ArrayLike) -> FloatArray:
        """Joint angles [rad] at ``times`` [s] (clipped to [0, duration]), shape (M, 4).

        Interpolated by a not-a-knot cubic spline through the samples, so that a keypoint
        between two samples is compared with O(dt^4) interpolation error instead of the O(dt^2)
        of linear interpolation.
        """
        from scipy.interpolate import CubicSpline

        times = np.clip(np.asarray(times, dtype=float), 0.0, self.duration)
        return np.asarray(CubicSpline(self.t, self.q, axis=0)(times), dtype=np.float64)


@dataclass(frozen=True)
class PlanResult:
    """What a planner returns for one trial.

    Attributes:
        status: the outcome; a trajectory may be present with a non-OK status (e.g. a plan that
            breaks the limits is kept so that its metrics show by how much).
        trajectory: the plan, or None when there is none.
        plan_time_s: wall time of the ``plan`` call [s].
        message: a human-readable explanation (empty when OK).
        info: solver details (status strings, iterations, objective values, ...), JSON-serialisable.
    """

    status: Status
    trajectory: Trajectory | None
    plan_time_s: float = 0.0
    message: str = ""
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", Status(self.status))
        object.__setattr__(self, "info", MappingProxyType(dict(self.info)))

    @property
    def ok(self) -> bool:
        """True when the status is OK."""
        return self.status is Status.OK


KEYPOINTS_DATA = "keypoints"
"""What every planner plans from: the trial's keypoints and their times."""

OWN_RECORDING = "own-recording"
"""The planned trial's own mirrored recording (the motion its keypoints were sampled from)."""

OTHER_TRIALS = "other-trials"
"""The mirrored recordings of the other trials of the same subject, task and arm."""

PLAN_DATA: tuple[str, ...] = (KEYPOINTS_DATA, OWN_RECORDING, OTHER_TRIALS)
"""What a planner may see of a trial, in the order :attr:`Planner.planned_from` lists it."""


@dataclass(frozen=True)
class Demonstrations:
    """Recorded motions a learning-from-demonstration planner learns from, beside the keypoints.

    Every series is on the affected side (mirrored, fitted to the range of motion as the trial
    was), with its own times [s] and joint angles [rad], shape (N_i, 4).

    Attributes:
        own: the planned trial's own mirrored recording, or None when the planner may not see it.
        others: the other trials of the same subject, task and arm; never the planned trial.
        trial: the planned trial's id, for messages.
    """

    own: JointSeries | None = None
    others: tuple[JointSeries, ...] = ()
    trial: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "others", tuple(self.others))
        for series in (*((self.own,) if self.own is not None else ()), *self.others):
            if not isinstance(series, JointSeries):
                raise InputError(
                    f"a demonstration must be a JointSeries, got {type(series).__name__}",
                    source=self.trial or None,
                    field="demonstrations",
                )
        if self.trial and any(s.trial_id == self.trial for s in self.others):
            raise InputError(
                f"the planned trial {self.trial!r} is among its own other trials",
                source=self.trial,
                field="demonstrations",
            )

    @property
    def kinds(self) -> tuple[str, ...]:
        """What they hold, from :data:`PLAN_DATA` (always starting with the keypoints)."""
        held = [KEYPOINTS_DATA]
        if self.own is not None:
            held.append(OWN_RECORDING)
        if self.others:
            held.append(OTHER_TRIALS)
        return tuple(held)

    def only(self, kinds: Sequence[str]) -> Demonstrations:
        """These demonstrations reduced to ``kinds`` (what one planner declared it sees)."""
        return Demonstrations(
            self.own if OWN_RECORDING in kinds else None,
            self.others if OTHER_TRIALS in kinds else (),
            self.trial,
        )
