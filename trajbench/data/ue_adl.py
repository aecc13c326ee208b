"""Loader of the UE-ADL processed joint-angle files (``ADLnnn{T}{L,R}kangles.csv``).

The public UE-ADL database (Huang 2021, MiaH-kin/UE_ADLdatabase) stores one trial of a task
(``T``: D drinking, C comb hair, F reaching forward, A reaching across; :mod:`.adl`) per
file: 100 Hz, no time column, joint angles in degrees, 10 Hz Butterworth-filtered, trimmed at
movement onset and offset. The robot's four joints are read from the columns the robot profile
names (GUIDE §1; ``RobotProfile.columns``); the other columns (finger velocity, scapula, shoulder
rotation, wrist) are ignored. The angles are anatomical: left- and right-arm trials share their
signs (see ``docs/data.md``).
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from trajbench.errors import InputError
from trajbench.robot import RobotProfile, load_profile
from trajbench.types import JOINT_NAMES, JointSeries, checked_side

from .adl import DRINKING, TASK_LETTERS, TASKS, AdlTask, adl_task
from .rawtable import read_csv_table
from .units import angles_to_radians

SAMPLE_RATE_HZ = 100.0
"""UE-ADL sampling rate [Hz]; the files carry no time column."""

FILE_PATTERN = re.compile(
    r"^(?P<subject>.+?)(?P<task>[DCFA])(?P<side>[LR])(?P<number>\d+)angles\.csv$"
)
"""A trial's angle file: subject, task letter, arm (L/R) and trial number, e.g.
``ADL001DL1angles.csv`` (drinking) or ``ADL001CR3angles.csv`` (comb hair).

The raw marker export (``ADL001DR1.csv``) and the static calibration (``ADL001_static.csv``) do
not match: they are not angle files.
"""

GLOB = "*[DCFA][LR]*angles.csv"
"""Glob that preselects candidate angle files (each is then checked by :data:`FILE_PATTERN`)."""


def parse_file_name(path: str | Path) -> tuple[str, str, str, int]:
    """Subject, side, trial id and trial number of a UE-ADL angle file name.

    Example: ``ADL001DL1angles.csv`` -> ``("ADL001", "L", "DL1", 1)``; the trial id starts with
    the task's letter (``CR3`` for comb hair).

    Raises:
        InputError: when the name does not follow ``<subject>{D,C,F,A}{L,R}<k>angles.csv``.
    """
    match = _match(path)
    side, number = match["side"], int(match["number"])
    return match["subject"], side, f"{match['task']}{side}{match['number']}", number


def file_task(path: str | Path) -> AdlTask:
    """The task of a UE-ADL angle file, from its name (``ADL001CL1angles.csv``: comb hair).

    Raises:
        InputError: when the name is not a UE-ADL angle file name.
    """
    return TASK_LETTERS[_match(path)["task"]]


def _match(path: str | Path) -> re.Match[str]:
    name = Path(path).name
    match = FILE_PATTERN.match(name)
    if match is None:
        raise InputError(
            f"{name!r} is not a UE-ADL angle file name; expected "
            "<subject>{D,C,F,A}{L,R}<k>angles.csv, e.g. ADL001DL1angles.csv",
            source=str(path),
            field="file name",
            value=name,
        )
    return match


def load_ue_adl_file(path: str | Path, *, profile: RobotProfile | None = None) -> JointSeries:
    """Read one ``ADLnnnD{L,R}kangles.csv`` file.

    Args:
        path: the angle file.
        profile: the robot profile whose ``columns`` name the UE-ADL column of each joint;
            the default profile when None.

    Returns:
        The trial: t = arange(N) / 100 [s], shape (N,); q [rad], shape (N, 4), anatomical;
        subject, side and trial (``"DL1"``) parsed from the file name.

    Raises:
        InputError: for a bad file name, an empty or truncated file, missing columns (lists those
            found and needed), a non-finite value (row, column), fewer than two rows, or values
            that look like radians.
    """
    path = Path(path)
    subject, side, trial, _ = parse_file_name(path)
    profile = profile or load_profile()
    table = read_csv_table(path)
    index = {name: i for i, name in enumerate(table.columns)}
    found = [index.get(col) for col in profile.columns]
    table.require(list(profile.columns), found, "a UE-ADL angle file")
    cols = [i for i in found if i is not None]
    raw = table.finite_columns(cols)
    q = angles_to_radians(raw, ("deg",) * len(JOINT_NAMES), profile.columns, source=table.source)
    t = np.arange(table.n_rows) / SAMPLE_RATE_HZ
    return JointSeries(t, q, source=str(path), subject=subject, side=side, trial=trial,
                       task=file_task(path).id)  # fmt: skip


MIN_TASK_EXCURSION_DEG = 10.0
"""Smallest excursion [deg] of the most-moving joint that a trial of a UE-ADL task can have.

Measured on the 321 angle files of ADL001-ADL008 (``docs/data.md``): every trial of every task
moves its most-moving joint by 37.9 deg or more, except ``ADL004CR1angles.csv`` (4.1 deg, a
finger speed peaking at 0.03 against 6.9 or more elsewhere), which holds the resting other arm.
"""


def task_motion_problem(series: JointSeries) -> str:
    """Why a UE-ADL trial's content contradicts its name (the arm it names does not move), or "".

    A file named for a task and an arm must hold that arm doing the task; a recording whose
    joints all stay within :data:`MIN_TASK_EXCURSION_DEG` is not (another arm, at rest).

    Args:
        series: a trial read by :func:`load_ue_adl_file`; angles [rad], shape (N, 4).

    Returns:
        One line naming the file, the joint that moves most and its excursion; ``""`` when the
        trial moves, or when it is not of a UE-ADL task (:data:`~.adl.TASKS`).
    """
    if series.task not in TASKS:
        return ""
    excursion = np.degrees(np.ptp(series.q, axis=0))
    j = int(np.argmax(excursion))
    if excursion[j] >= MIN_TASK_EXCURSION_DEG:
        return ""
    name = Path(series.source).name or series.trial_id
    return (
        f"{name} does not hold the {series.side} arm doing {adl_task(series.task).name}: its "
        f"most-moving joint, {JOINT_NAMES[j]}, moves {excursion[j]:.1f} deg in all (every trial "
        f"of the task moves one joint {MIN_TASK_EXCURSION_DEG:g} deg or more): a resting arm?"
    )


def _angle_files(folder: Path) -> list[Path]:
    return [p for p in folder.glob(GLOB) if p.is_file() and FILE_PATTERN.match(p.name)]


def find_ue_adl_files(path: str | Path) -> list[Path]:
    """The angle files under ``path``: one file, one subject folder, or a folder of subjects.

    Returns:
        The files sorted by (subject, side, trial number): a deterministic order.

    Raises:
        InputError: when ``path`` does not exist.
    """
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise InputError("no such file or folder", source=str(path))
    files = _angle_files(path)
    for sub in sorted(p for p in path.iterdir() if p.is_dir()):
        files.extend(_angle_files(sub))

    def key(p: Path) -> tuple[str, str, int, str]:
        subject, side, _, number = parse_file_name(p)
        return subject, side, number, str(p)

    return sorted(files, key=key)


def normalise_subjects(values: Iterable[str] | str | None) -> set[str] | None:
    """Subject ids upper-cased as a set (a comma-separated string is split); None keeps all."""
    if values is None:
        return None
    items = values.split(",") if isinstance(values, str) else list(values)
    return {v.strip().upper() for v in items if v.strip()}


def check_side(side: str | None, *, source: str | None = None) -> str | None:
    """``side`` upper-cased, checked to be ``"L"``, ``"R"`` or None.

    Raises:
        InputError: for any other value.
    """
    if side is None:
        return None
    return checked_side(side, source=source, normalise=True)


def load_ue_adl(
    path: str | Path,
    *,
    subjects: Iterable[str] | str | None = None,
    side: str | None = None,
    profile: RobotProfile | None = None,
    tasks: Iterable[str] = (DRINKING,),
) -> list[JointSeries]:
    """Read every trial of the given tasks under ``path`` (see :func:`find_ue_adl_files`).

    Args:
        path: a folder of subject folders, one subject folder, or one angle file.
        subjects: keep only these subject ids (``["ADL001", "ADL002"]`` or ``"ADL001,ADL002"``).
        side: keep only this arm, ``"L"`` or ``"R"``.
        profile: the robot profile (column names); the default profile when None.
        tasks: task ids or names (:mod:`.adl`); drinking by default, the paper's task. One file
            given as ``path`` is read whatever its task.

    Returns:
        The trials in (subject, task, side, trial number) order; empty when nothing matches.

    Raises:
        InputError: an unknown task (with the known ids); a folder with angle files but none
            of the tasks asked (names the file pattern looked for and the tasks found).
    """
    side = check_side(side, source=str(path))
    wanted = normalise_subjects(subjects)
    letters = {adl_task(t).letter for t in tasks}
    profile = profile or load_profile()
    files = find_ue_adl_files(path)
    single = Path(path).is_file()
    chosen = files if single else [f for f in files if file_task(f).letter in letters]
    if files and not chosen:
        found = sorted({file_task(f).id for f in files})
        patterns = ", ".join(t.file_pattern for t in TASKS.values() if t.letter in letters)
        raise InputError(
            f"no angle files of the tasks asked ({patterns}); the folder holds {found}",
            source=str(path),
            field="task",
        )
    series = []
    for file in chosen:
        subject, file_side, _, _ = parse_file_name(file)
        if wanted is not None and subject.upper() not in wanted:
            continue
        if side is not None and file_side != side:
            continue
        series.append(load_ue_adl_file(file, profile=profile))
    order = list(TASKS)
    return sorted(series, key=lambda s: (s.subject, order.index(s.task)))
