"""The marker pipeline on every UE-ADL task: agreement of each raw first trial with its
published angles, per task and joint.

One pipeline and one marker set (``ue_adl``) for every task, subject and arm; nothing is fitted
to a task. A trial the pipeline refuses (a needed marker occluded beyond the gap-filling rule, a
swap, a segment drift...) is an outcome with the refusal's one line, never dropped. Used by
``benchmarks/markers.py --tasks`` and the tests; figures in ``docs/markers.md``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from trajbench.data.adl import TASKS, AdlTask
from trajbench.errors import InputError
from trajbench.types import JOINT_NAMES

from .agreement import TARGET_MAX_RMS_DEG, TARGET_MIN_R, Comparison, compare_with_published
from .pipeline import angles_from_files


@dataclass(frozen=True)
class TaskTrial:
    """The files of one raw first trial: subject, task, arm, raw, static and published."""

    subject: str
    task: AdlTask
    side: str
    raw: Path
    static: Path
    published: Path

    @property
    def name(self) -> str:
        """``ADL001CR1``."""
        return self.raw.stem


@dataclass(frozen=True)
class TaskOutcome:
    """What the pipeline made of one trial.

    Attributes:
        trial: the files.
        comparison: the agreement with the published angles (None when refused).
        refused: the refusal's one line (None when computed).
        side_found: the arm found from the motion (None when refused).
        other_arm: when the published finger speed does not follow this arm's fingertip, the
            agreement of the published file with the other arm of the same recording.
    """

    trial: TaskTrial
    comparison: Comparison | None
    refused: str | None
    side_found: str | None
    other_arm: Comparison | None = None

    @property
    def meets_targets(self) -> bool:
        """Computed, on the file's arm, and every joint within the targets."""
        c = self.comparison
        return c is not None and self.side_found == self.trial.side and c.meets_targets


def task_trials(root: str | Path, tasks: Iterable[str] = TASKS) -> list[TaskTrial]:
    """Every complete set ``ADLnnn{T}{R,L}1.csv`` + static + ``...angles.csv`` under ``root``.

    Args:
        root: the UE-ADL folder of subject folders.
        tasks: task ids, in the order wanted (default: the four, the database's order).

    Returns:
        By task, subject, then arm (R before L).
    """
    root = Path(root)
    folders = sorted(p for p in root.iterdir() if p.is_dir())
    out = []
    for task in (TASKS[t] for t in tasks):
        for folder in folders:
            s = folder.name
            for side in ("R", "L"):
                stem = f"{s}{task.letter}{side}1"
                files = (folder / f"{stem}.csv", folder / f"{s}_static.csv",
                         folder / f"{stem}angles.csv")  # fmt: skip
                if all(f.is_file() for f in files):
                    out.append(TaskTrial(s, task, side, *files))
    return out


def run_trial(trial: TaskTrial) -> TaskOutcome:
    """Compute the angles as ``trajbench data angles`` does and compare with the published.

    When the published finger speed does not follow the fingertip of the arm found, the other
    arm of the recording is compared with the published file too (a diagnosis only).
    """
    try:
        result = angles_from_files(trial.raw, "ue_adl", trial.static)
    except InputError as exc:
        return TaskOutcome(trial, None, str(exc), None)
    cmp = compare_with_published(result, trial.published)
    other = None
    if not cmp.speed_follows:
        side = "L" if result.series.side == "R" else "R"
        flipped = angles_from_files(trial.raw, "ue_adl", trial.static, side=side)
        # the file's name says the other arm: compare as if it were this one
        as_named = replace(flipped, series=replace(flipped.series, side=trial.side))
        other = compare_with_published(as_named, trial.published)
    return TaskOutcome(trial, cmp, None, result.series.side, other)


@dataclass(frozen=True)
class TaskJoint:
    """One task and joint over the trials computed: median and worst r and RMS.

    Attributes:
        task: the task.
        joint: the joint name.
        n: trials computed (not refused).
        median_r, worst_r: median and lowest Pearson r.
        median_rms_deg, worst_rms_deg: median and largest RMS difference [deg].
        passing_r, passing_rms, passing: trials with r >= 0.95, with RMS <= 5 deg, with both.
    """

    task: AdlTask
    joint: str
    n: int
    median_r: float
    worst_r: float
    median_rms_deg: float
    worst_rms_deg: float
    passing_r: int
    passing_rms: int
    passing: int


def task_table(outcomes: list[TaskOutcome]) -> list[TaskJoint]:
    """Per task (the order met) and joint (J1..J4), the figures over the computed trials."""
    tasks = list(dict.fromkeys(o.trial.task.id for o in outcomes))
    rows = []
    for task_id in tasks:
        done = [o.comparison for o in outcomes if o.trial.task.id == task_id]
        comparisons = [c for c in done if c is not None]
        for j, joint in enumerate(JOINT_NAMES):
            ags = [c.joints[j] for c in comparisons]
            r = np.array([a.r for a in ags] or [np.nan])  # nan: every trial refused
            rms = np.array([a.rms_deg for a in ags] or [np.nan])
            rows.append(
                TaskJoint(
                    TASKS[task_id], joint, len(ags),
                    float(np.median(r)), float(r.min()),
                    float(np.median(rms)), float(rms.max()),
                    sum(a.r >= TARGET_MIN_R for a in ags),
                    sum(a.rms_deg <= TARGET_MAX_RMS_DEG for a in ags),
                    sum(a.meets_targets for a in ags),
                )
            )  # fmt: skip
    return rows
