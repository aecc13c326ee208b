"""Which recorded trials the robot can do as recorded, and which limit stops the others.

A trial is checked as the pipeline prepares it (:func:`~trajbench.data.datasets.prepare_trial`):
mirrored to the affected arm, in anatomical signs, time-stretched by the patient's speed scale.
Against every joint's range of motion ``[q_min, q_max]`` and its velocity, acceleration and
jerk limits ``v_max``, ``a_max``, ``j_max`` (:class:`~trajbench.types.Limits`), with the
derivatives of the recorded motion by :func:`~trajbench.derivatives.finite_differences`
(velocity and acceleration at the samples, jerk on the sample intervals), the worst sample of
each (limit, joint) is recorded as a :class:`LimitExcess`:

- range: ``excess = q_min - min q`` and ``excess = max q - q_max`` [rad];
- derivatives: ``excess = max |q^(n)| - limit`` [rad/s^n].

A positive excess breaks the limit. The trial fits when no excess is positive. The same checks
on the motion fitted with ``fit="clamp"`` (the range clipped, :mod:`.fit`) show what clamping
does: it removes the range excess, leaves the speeds as they were, and may add jerk at the
clipped corners. A :class:`TrialFeasibility` is a trial the robot cannot do with its reason
(:attr:`TrialFeasibility.reason`); :class:`TaskFeasibility` counts them per task.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from trajbench.derivatives import finite_differences
from trajbench.errors import InputError
from trajbench.types import JOINT_NAMES, JointSeries, Limits

from .adl import TASKS, adl_task
from .datasets import prepare_trial
from .fit import FitReport, time_stretch
from .mirror import mirror, to_anatomical

LIMIT_NAMES: tuple[str, ...] = ("q_min", "q_max", "v_max", "a_max", "j_max")
"""The limits checked, as fields of :class:`~trajbench.types.Limits`."""

LIMIT_UNITS: dict[str, str] = {
    "q_min": "deg",
    "q_max": "deg",
    "v_max": "deg/s",
    "a_max": "deg/s^2",
    "j_max": "deg/s^3",
}
"""The unit each limit is printed in (values are stored in radians)."""

LIMIT_GROUPS: dict[str, tuple[str, ...]] = {
    "range": ("q_min", "q_max"),
    "velocity": ("v_max",),
    "acceleration": ("a_max",),
    "jerk": ("j_max",),
}
"""The limits by kind, for the per-task counts."""

UNIFORM_TOLERANCE = 1e-6
"""Largest relative spread of the sample intervals of a motion taken as uniformly sampled."""


@dataclass(frozen=True)
class LimitExcess:
    """The worst sample of one joint against one limit.

    Attributes:
        limit: ``q_min``, ``q_max``, ``v_max``, ``a_max`` or ``j_max``.
        joint: the joint name.
        value: the worst value [rad, rad/s, rad/s^2, rad/s^3]: the smallest angle for ``q_min``,
            the largest for ``q_max``, the signed derivative of largest magnitude otherwise.
        bound: the limit [same unit].
        t: when it occurs [s], from the trial's start (jerk: the middle of its sample interval).
    """

    limit: str
    joint: str
    value: float
    bound: float
    t: float

    @property
    def excess(self) -> float:
        """How far the value is beyond the limit [limit's unit]; <= 0 when within it."""
        if self.limit == "q_min":
            return self.bound - self.value
        if self.limit == "q_max":
            return self.value - self.bound
        return abs(self.value) - self.bound

    @property
    def broken(self) -> bool:
        """True when the value is beyond the limit."""
        return self.excess > 0.0

    def describe(self) -> str:
        """One line in degrees: value, limit, excess and time of the worst sample."""
        unit = LIMIT_UNITS[self.limit]
        value, bound, excess = (float(np.rad2deg(x)) for x in (self.value, self.bound, self.excess))
        word = {"q_min": "<"}.get(self.limit, ">") if self.broken else "within"
        shown = abs(value) if self.limit not in ("q_min", "q_max") else value
        return (
            f"{self.joint} {self.limit}: {shown:.1f} {unit} {word} {bound:.1f} "
            f"({excess:+.1f}) at t = {self.t:.2f} s"
        )


def sample_period(series: JointSeries) -> float:
    """The sample period [s] of a uniformly sampled series.

    Raises:
        InputError: for non-uniform sample times (names the source).
    """
    steps = np.diff(series.t)
    dt = float(steps.mean())
    if float(np.ptp(steps)) > UNIFORM_TOLERANCE * dt:
        raise InputError(
            f"sample times are not uniform (intervals {steps.min():.6g} to {steps.max():.6g} s);"
            " derivatives need a uniform grid",
            source=series.source or None,
            field="t",
        )
    return dt


def limit_excesses(series: JointSeries, limits: Limits) -> tuple[LimitExcess, ...]:
    """The worst sample of every joint against every limit (:data:`LIMIT_NAMES`).

    Args:
        series: the motion, anatomical; joint angles [rad], shape (N, 4), N >= 5, uniform times
            [s], shape (N,).
        limits: the limits (anatomical range of motion).

    Returns:
        One record per (limit, joint), limits in :data:`LIMIT_NAMES` order, joints in
        :data:`~trajbench.types.JOINT_NAMES` order.

    Raises:
        InputError: for non-uniform sample times.
    """
    dt = sample_period(series)
    q = series.q
    d = finite_differences(q, dt)
    t = series.t - series.t[0]
    derivatives = {"v_max": (d.qd, t), "a_max": (d.qdd, t), "j_max": (d.qddd, t[:-1] + dt / 2)}
    records = []
    for limit in LIMIT_NAMES:
        for j, joint in enumerate(JOINT_NAMES):
            bound = float(getattr(limits, limit)[j])
            if limit in derivatives:
                values, times = derivatives[limit]
                i = int(np.argmax(np.abs(values[:, j])))
            else:
                values, times = q, t
                i = int(np.argmin(q[:, j]) if limit == "q_min" else np.argmax(q[:, j]))
            records.append(LimitExcess(limit, joint, float(values[i, j]), bound, float(times[i])))
    return tuple(records)


def _broken(checks: Sequence[LimitExcess]) -> tuple[LimitExcess, ...]:
    return tuple(c for c in checks if c.broken)


@dataclass(frozen=True)
class TrialFeasibility:
    """Whether the robot can do one trial as recorded, and what clamping the range does to it.

    Attributes:
        trial_id: ``subject/trial`` of the recording (``ADL001/CL1``).
        task: the task id.
        side: the affected arm the trial was mirrored to.
        checks: every (limit, joint) of the motion as recorded (:func:`limit_excesses`).
        clamp: what ``fit="clamp"`` clipped.
        clamped_checks: every (limit, joint) of the clamped motion.
    """

    trial_id: str
    task: str
    side: str
    checks: tuple[LimitExcess, ...]
    clamp: FitReport
    clamped_checks: tuple[LimitExcess, ...]

    @property
    def fits(self) -> bool:
        """True when the motion as recorded breaks no limit."""
        return not _broken(self.checks)

    @property
    def broken(self) -> tuple[LimitExcess, ...]:
        """The (limit, joint) the recorded motion breaks."""
        return _broken(self.checks)

    @property
    def fits_after_clamp(self) -> bool:
        """True when the motion clamped to the range of motion breaks no limit."""
        return not _broken(self.clamped_checks)

    @property
    def reason(self) -> str | None:
        """Why the robot cannot do the trial as recorded (every limit broken), or None."""
        broken = self.broken
        return "; ".join(c.describe() for c in broken) if broken else None

    def worst(self, limit: str) -> LimitExcess:
        """The joint with the largest excess of ``limit`` (in the limit's unit)."""
        return max((c for c in self.checks if c.limit == limit), key=lambda c: c.excess)

    @property
    def samples_clipped(self) -> int:
        """Samples clamping clipped, summed over joints and both ends of their range."""
        return sum(r.n_samples for r in self.clamp.clamped)

    @property
    def largest_clip(self) -> float:
        """The largest distance a sample was moved by clamping [rad]; 0 when none."""
        return max((abs(r.worst_value - r.bound) for r in self.clamp.clamped), default=0.0)


def trial_feasibility(
    series: JointSeries, limits: Limits, *, speed_scale: float = 1.0
) -> TrialFeasibility:
    """Check one recorded (healthy-arm) trial against the robot's limits, as prepared.

    Args:
        series: the recorded trial; joint angles [rad], shape (N, 4), N >= 5, uniform times [s].
        limits: the robot's limits, possibly narrowed by ``PatientProfile.narrow``.
        speed_scale: the patient's speed scale in (0, 1] (time stretch, :mod:`.fit`).

    Raises:
        InputError: non-uniform sample times, a bad speed scale, or angles beyond any joint's
            plausible range (:data:`~trajbench.data.fit.PLAUSIBLE_ANGLE_DEG`).
    """
    recorded = time_stretch(to_anatomical(mirror(series)), speed_scale)
    clamped = prepare_trial(series, limits, k=2, fit="clamp", speed_scale=speed_scale)
    return TrialFeasibility(
        trial_id=series.trial_id,
        task=series.task,
        side=recorded.side,
        checks=limit_excesses(recorded, limits),
        clamp=clamped.fit,
        clamped_checks=limit_excesses(clamped.affected, limits),
    )


@dataclass(frozen=True)
class TaskFeasibility:
    """The feasibility of every trial of one task.

    Attributes:
        task: the task id.
        trials: one record a trial, in the loader's order.
    """

    task: str
    trials: tuple[TrialFeasibility, ...]

    @property
    def n_trials(self) -> int:
        """Number of trials."""
        return len(self.trials)

    @property
    def n_fit(self) -> int:
        """Trials the robot can do as recorded."""
        return sum(t.fits for t in self.trials)

    @property
    def n_fit_after_clamp(self) -> int:
        """Trials that break no limit once clamped to the range of motion."""
        return sum(t.fits_after_clamp for t in self.trials)

    def n_breaking(
        self, limits: Iterable[str], joint: str | None = None, *, clamped: bool = False
    ) -> int:
        """Trials that break any of ``limits`` (on ``joint``, or on any joint), as recorded or
        (``clamped``) once clamped to the range of motion."""
        wanted = set(limits)
        return sum(
            any(c.limit in wanted and (joint is None or c.joint == joint) for c in _broken(
                t.clamped_checks if clamped else t.checks))
            for t in self.trials
        )  # fmt: skip

    def _excesses(self, limit: str, joint: str, clamped: bool) -> list[LimitExcess]:
        return [
            next(c for c in (t.clamped_checks if clamped else t.checks)
                 if (c.limit, c.joint) == (limit, joint))
            for t in self.trials
        ]  # fmt: skip

    def worst(self, limit: str, joint: str, *, clamped: bool = False) -> LimitExcess:
        """The largest excess of (``limit``, ``joint``) over the trials."""
        return max(self._excesses(limit, joint, clamped), key=lambda c: c.excess)

    def worst_trial(self, limit: str, joint: str, *, clamped: bool = False) -> TrialFeasibility:
        """The trial of :meth:`worst`."""
        excess = [c.excess for c in self._excesses(limit, joint, clamped)]
        return self.trials[int(np.argmax(excess))]

    def binding(self, *, clamped: bool = False) -> list[tuple[str, str, int]]:
        """(limit, joint, trials breaking it) for every (limit, joint) some trial breaks, as
        recorded or once clamped, the most often broken first."""
        counts = [
            (limit, joint, self.n_breaking((limit,), joint, clamped=clamped))
            for limit in LIMIT_NAMES
            for joint in JOINT_NAMES
        ]
        return sorted((c for c in counts if c[2]), key=lambda c: -c[2])

    @property
    def n_clipped(self) -> int:
        """Trials clamping changed."""
        return sum(bool(t.clamp.clamped) for t in self.trials)

    @property
    def samples_clipped(self) -> int:
        """Samples clipped over all trials."""
        return sum(t.samples_clipped for t in self.trials)

    @property
    def largest_clip(self) -> float:
        """The largest clip of any trial [rad]."""
        return max((t.largest_clip for t in self.trials), default=0.0)


def task_feasibility(
    series: Sequence[JointSeries], limits: Limits, *, task: str, speed_scale: float = 1.0
) -> TaskFeasibility:
    """:func:`trial_feasibility` of every trial of one task.

    Args:
        series: the task's recorded trials.
        limits: the robot's limits.
        task: the task id or name (:func:`~trajbench.data.adl.adl_task`).
        speed_scale: the patient's speed scale in (0, 1].

    Raises:
        InputError: an unknown task (did-you-mean), a trial of another task (names its file),
            or a bad trial.
    """
    task_id = adl_task(task).id
    for s in series:
        if s.task and s.task != task_id:
            raise InputError(f"a trial of {s.task}, not of {task_id}", source=s.source or None,
                             field="task", value=s.task)  # fmt: skip
    return TaskFeasibility(
        task_id, tuple(trial_feasibility(s, limits, speed_scale=speed_scale) for s in series)
    )


def resolve_tasks(tasks: Iterable[str] | None) -> list[str]:
    """Task ids of ids or names (all tasks when None), in the suite's order, without repeats.

    Raises:
        InputError: an unknown task, with the known ids and the nearest.
    """
    if tasks is None:
        return list(TASKS)
    ids = {adl_task(t).id for t in tasks}
    return [t for t in TASKS if t in ids]


def dataset_feasibility(
    dataset_dir: str | Path,
    limits: Limits,
    *,
    tasks: Iterable[str] | None = None,
    subjects: Iterable[str] | str | None = None,
) -> list[TaskFeasibility]:
    """The feasibility of every trial of each task in a UE-ADL folder.

    Args:
        dataset_dir: a UE-ADL folder of subject folders, or one subject folder.
        limits: the robot's limits.
        tasks: task ids or names; all four when None.
        subjects: keep only these subjects.

    Raises:
        InputError: an unknown task; a folder without files of a task asked (names the
            pattern); a bad file.
    """
    from .ue_adl import load_ue_adl

    out = []
    for task in resolve_tasks(tasks):
        series = load_ue_adl(dataset_dir, tasks=(task,), subjects=subjects)
        out.append(task_feasibility(series, limits, task=task))
    return out


def _deg(x: float) -> float:
    return float(np.rad2deg(x))


def feasibility_table(results: Sequence[TaskFeasibility]) -> list[str]:
    """The per-task tables (Markdown): trials, how many fit and which limit kind they break, as
    recorded and once clamped; what clamping clipped; then every broken (limit, joint) with its
    count and worst excess, as recorded and once clamped."""
    kinds = list(LIMIT_GROUPS)
    lines = [
        f"| task | trials | fit | {' | '.join(kinds)} | clamped trials | samples clipped | "
        f"largest clip [deg] | fit after clamp | {' | '.join(k + ' (clamped)' for k in kinds)} |",
        "|---" * (7 + 2 * len(kinds)) + "|",
    ]
    for r in results:
        counts, after = (
            " | ".join(str(r.n_breaking(LIMIT_GROUPS[k], clamped=c)) for k in kinds)
            for c in (False, True)
        )
        lines.append(
            f"| {r.task} | {r.n_trials} | {r.n_fit} | {counts} | {r.n_clipped} | "
            f"{r.samples_clipped} | {_deg(r.largest_clip):.1f} | {r.n_fit_after_clamp} | {after} |"
        )
    for clamped in (False, True):
        lines += [
            "",
            f"| task | limit | joint | trials breaking{' after clamp' if clamped else ''} | "
            "worst value | limit | excess | worst trial |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in results:
            binding = r.binding(clamped=clamped)
            if not binding:
                lines.append(f"| {r.task} | none | | 0 | | | | |")
            for limit, joint, n in binding:
                w = r.worst(limit, joint, clamped=clamped)
                value = w.value if limit in ("q_min", "q_max") else abs(w.value)
                lines.append(
                    f"| {r.task} | {limit} | {joint} | {n} | {_deg(value):.1f} "
                    f"{LIMIT_UNITS[limit]} | {_deg(w.bound):.1f} | {_deg(w.excess):+.1f} | "
                    f"{r.worst_trial(limit, joint, clamped=clamped).trial_id} |"
                )
    return lines


def infeasible_trials(results: Sequence[TaskFeasibility]) -> list[str]:
    """One line a trial the robot cannot do as recorded: its id, side and reason."""
    return [
        f"{t.task} {t.trial_id} (affected {t.side}): {t.reason}"
        for r in results
        for t in r.trials
        if not t.fits
    ]
