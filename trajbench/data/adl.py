"""The benchmark's tasks: the four Activities of Daily Living of UE-ADL, as versioned ids.

A task id is ``SUITE/NAME/vN`` (``ue-adl/drinking/v1``), as Gymnasium versions an environment: a
task's version changes whenever what a trial of it is changes (its files, its preparation), so
results of one version compare with each other only. Version 1 of every UE-ADL task is the
database's processed angle files as published (100 Hz, degrees, trimmed and filtered), mirrored
and fitted by :func:`trajbench.data.datasets.prepare_trial`.

The tasks, as the database describes them (every one starts and ends with the hand at rest on
the start position):

- drinking (D): reach the cup, grasp, bring it to the mouth, tilt, return it, return the hand;
- comb hair (C): palm on the forehead, over the top of the head down to the neck;
- reaching forward (F): touch a target as far forward as the subject can reach, trunk still;
- reaching across (A): touch a target in front of the contralateral foot, elbow extended.
"""

from __future__ import annotations

from dataclasses import dataclass

from trajbench.errors import InputError
from trajbench.settings import near


@dataclass(frozen=True)
class AdlTask:
    """One task of the suite.

    Attributes:
        id: ``ue-adl/drinking/v1``.
        letter: the task's letter in UE-ADL file names (``D`` in ``ADL001DL1angles.csv``).
        name: ``drinking``.
        description: one line.
        default_keypoints: the number K of keypoints the task needs: the smallest K whose
            minimum-jerk curve is within 1 deg RMS of the recorded motion on 9 trials of 10
            (:func:`trajbench.data.keypoint_study.rule_keypoints`, ``docs/tasks.md``).
    """

    id: str
    letter: str
    name: str
    description: str
    default_keypoints: int

    @property
    def file_pattern(self) -> str:
        """The names of its angle files, for messages: ``<subject>D{L,R}<k>angles.csv``."""
        return f"<subject>{self.letter}{{L,R}}<k>angles.csv"


TASKS: dict[str, AdlTask] = {
    t.id: t
    for t in (
        AdlTask("ue-adl/drinking/v1", "D", "drinking", "drink from a cup and put it back", 20),
        AdlTask("ue-adl/comb-hair/v1", "C", "comb-hair", "comb the hair from forehead to neck", 20),
        AdlTask(
            "ue-adl/reach-forward/v1",
            "F",
            "reach-forward",
            "touch a target as far forward as reachable",
            5,
        ),
        AdlTask(
            "ue-adl/reach-across/v1",
            "A",
            "reach-across",
            "touch a target in front of the contralateral foot",
            5,
        ),
    )
}
"""The UE-ADL tasks by id, in the database's order."""

DRINKING = "ue-adl/drinking/v1"
"""The paper's task, and what ``ue-adl:DIR`` loads."""

DEMO_TASK = "demo/drinking/v1"
"""The task of the bundled demo trials: synthetic drinking motions, not UE-ADL recordings."""

TASK_LETTERS: dict[str, AdlTask] = {t.letter: t for t in TASKS.values()}
"""The tasks by their letter in UE-ADL file names."""


def adl_task(key: str) -> AdlTask:
    """The task of an id (``ue-adl/comb-hair/v1``) or name (``comb-hair``).

    Raises:
        InputError: an unknown task, with the known ids and the nearest.
    """
    if key in TASKS:
        return TASKS[key]
    by_name = {t.name: t for t in TASKS.values()}
    if key in by_name:
        return by_name[key]
    known = [*TASKS, *by_name]
    raise InputError(
        f"unknown task {key!r}; known tasks: {', '.join(TASKS)}{near(key, known)}",
        field="task",
        value=key,
    )
