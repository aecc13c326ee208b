"""Datasets: a ``--dataset`` spec turned into trials, and a trial prepared for the planners.

Specs (:func:`load_dataset`):

- ``demo``: the bundled demo dataset (``data/demo``, installed as ``trajbench.resources/demo``);
- ``ue-adl:DIR``: a UE-ADL folder of subject folders, one subject folder or one angle file;
- ``PREFIX:ARG`` for a prefix registered with :func:`register_prefix` (``markers:...`` is the
  marker-based loader, ``trajbench.data.markers``);
- a path, auto-detected: a UE-ADL angle file (by its name, ``*D{L,R}kangles.csv``), a generic
  ``.csv``/``.xlsx`` table, an OpenSim ``.mot``; a folder holding UE-ADL angle files (directly or
  in subject folders), else every table and ``.mot`` file directly in it;
- a table (or a folder of tables) with options: ``PATH,units=deg,sheet=NAME,keypoints=all``
  (:data:`TABLE_OPTIONS`): ``units`` for joint columns whose names state none, ``sheet`` of a
  workbook, ``keypoints`` the number K of keypoints (``all``: every row is a keypoint, the table
  is used as is). A table of exactly K rows is used as is in any case.

:func:`prepare_trial` then takes one recorded (healthy-arm) trial to the affected side: mirror,
fit to the range of motion and the patient's speed, extract the keypoints.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from importlib import metadata, resources
from pathlib import Path
from typing import ClassVar

from trajbench.bounds import MAX_KEYPOINTS
from trajbench.entry_points import load_entry_point
from trajbench.errors import InputError
from trajbench.robot import RobotProfile
from trajbench.settings import Settings, near, setting
from trajbench.types import JointSeries, Keypoints, Limits

from .adl import DEMO_TASK, DRINKING, TASKS
from .fit import FitReport, fit_to_limits
from .keypoints import DEFAULT_K, MIN_K, extract_keypoints
from .mirror import mirror, to_anatomical
from .mot import MOT_SUFFIXES, load_mot
from .table import TABLE_SUFFIXES, load_table
from .ue_adl import FILE_PATTERN, check_side, find_ue_adl_files, load_ue_adl, normalise_subjects

DatasetLoader = Callable[..., list[JointSeries]]
"""``loader(arg, *, subjects, side, profile) -> list[JointSeries]`` for a ``PREFIX:arg`` spec."""

ENTRY_POINT_GROUP = "trajbench.datasets"
"""Entry-point group in which other packages register dataset kinds (``PREFIX = "mod:fn"``)."""


@dataclass(frozen=True)
class DatasetKind:
    """A registered ``PREFIX:ARG`` dataset spec, as a planner is a registered id.

    Attributes:
        prefix: the spec's prefix (``ue-adl``, ``markers``).
        loader: ``loader(arg, *, subjects, side, profile)``, or its ``"module:function"``
            entry point, imported on first use.
        description: one line for ``trajbench list datasets``.
    """

    prefix: str
    loader: str | DatasetLoader
    description: str = ""

    def load(self) -> DatasetLoader:
        """The loader function.

        Raises:
            InputError: its module is not available.
            MissingDependencyError: a dependency outside trajbench is not installed.
        """
        if callable(self.loader):
            return self.loader
        found: DatasetLoader = load_entry_point(
            self.loader, what=f"dataset prefix {self.prefix!r}", extra="markers"
        )
        return found


@dataclass(frozen=True)
class _UeAdlLoader:
    """``ue-adl:DIR`` (drinking) or ``TASK_ID:DIR``: the trials of one task in a UE-ADL folder of
    subject folders, a subject folder or an angle file."""

    task: str

    def __call__(
        self, arg: str, *, subjects: object, side: str | None, profile: RobotProfile | None
    ) -> list[JointSeries]:
        if not Path(arg).exists():
            raise InputError("no such UE-ADL file or folder", source=arg, field="dataset")
        found = load_ue_adl(arg, profile=profile, tasks=(self.task,))
        wrong = [s for s in found if s.task != self.task]
        if wrong:  # one file given as the path: its name says its task
            raise InputError(f"the file is a trial of {wrong[0].task}, not of {self.task}",
                             source=arg, field="dataset")  # fmt: skip
        return found


_PREFIXES: dict[str, DatasetKind] = {
    "ue-adl": DatasetKind(
        "ue-adl",
        _UeAdlLoader(DRINKING),
        f"drinking trials of a UE-ADL folder (the paper's task; {DRINKING})",
    ),
    **{
        task.id: DatasetKind(
            task.id, _UeAdlLoader(task.id), f"UE-ADL {task.name}: {task.description}"
        )
        for task in TASKS.values()
    },
    "markers": DatasetKind(
        "markers",
        "trajbench.data.markers:load_markers_dataset",
        "raw marker trajectories (C3D, TRC, Vicon CSV) with their static trial",
    ),
}
"""Registered spec prefixes (:func:`register_prefix`, the ``trajbench.datasets`` entry points)."""
_ENTRY_POINTS_LOADED = False


def dataset_kinds() -> list[DatasetKind]:
    """Every registered dataset kind, built-in first."""
    global _ENTRY_POINTS_LOADED
    if not _ENTRY_POINTS_LOADED:
        _ENTRY_POINTS_LOADED = True
        for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
            if ep.name not in _PREFIXES:
                register_prefix(ep.name, ep.value, description=f"third-party ({ep.value})")
    return list(_PREFIXES.values())


DEMO_SPEC = "demo"

TABLE_OPTIONS: tuple[str, ...] = ("units", "sheet", "keypoints")
"""Options of a table spec ``PATH,KEY=VALUE,...`` (the fields of :class:`TableOptions`)."""

ALL_ROWS = "all"
"""``keypoints=all``: every row of the table is a keypoint."""


@dataclass(frozen=True)
class TableSpec:
    """A table path with its options.

    Attributes:
        path: the table file or a folder of tables.
        units: ``deg`` or ``rad`` for joint columns without a unit, or None.
        sheet: the workbook sheet (name, or 0-based index), or None for the first.
        keypoints: the number of keypoints, ``"all"`` (every row), or None (``--keypoints``).
    """

    path: Path
    units: str | None = None
    sheet: str | int | None = None
    keypoints: int | str | None = None


ANGLE_OPTION_UNITS: tuple[str, ...] = ("deg", "rad")
"""Values of a table spec's ``units`` option."""


@dataclass(frozen=True)
class TableOptions(Settings):
    """The options of a table spec ``PATH,KEY=VALUE,...`` (:data:`TABLE_OPTIONS`).

    Attributes:
        units: ``deg`` or ``rad`` for joint columns whose names state no unit.
        sheet: the workbook sheet (name, or 0-based index as digits).
        keypoints: the number K of keypoints, or ``all`` (every row).
    """

    owner: ClassVar[str] = "dataset"
    noun: ClassVar[str] = "table option"
    units: str | None = setting(None, choices=ANGLE_OPTION_UNITS, doc="unit of the joint columns")
    sheet: str | None = setting(None, doc="workbook sheet: name or 0-based index")
    keypoints: str | None = setting(None, doc=f"number of keypoints, or {ALL_ROWS!r}")

    def check(self) -> None:
        """``keypoints`` is ``all`` or an integer in [MIN_K, MAX_KEYPOINTS]."""
        k = self.keypoints
        if k is None or k == ALL_ROWS:
            return
        if not k.isdigit() or not MIN_K <= int(k) <= MAX_KEYPOINTS:
            raise InputError(
                f"keypoints must be an integer in [{MIN_K}, {MAX_KEYPOINTS}] or {ALL_ROWS!r}",
                field=self.where("keypoints"),
                value=k,
            )


def parse_table_spec(spec: str) -> TableSpec | None:
    """The table spec ``PATH,KEY=VALUE,...``, or None when ``spec`` has no options.

    Raises:
        InputError: a missing path, an option not in :data:`TABLE_OPTIONS` (with the nearest),
            a bad value, or an option given twice.
    """
    path_text, sep, rest = spec.partition(",")
    if not sep:
        return None
    path = Path(path_text)
    if not path.exists():
        raise InputError("no such table file or folder", source=path_text, field="dataset")
    values: dict[str, str] = {}
    for item in rest.split(","):
        key, eq, value = (part.strip() for part in item.partition("="))
        if not eq or not key or not value:
            raise InputError(
                f"expected KEY=VALUE after the path, got {item!r} (options: {TABLE_OPTIONS})",
                source=path_text,
                field="dataset",
                value=item,
            )
        if key in values:
            raise InputError("option given twice", source=path_text, field=key, value=value)
        values[key] = value
    try:
        options = TableOptions.from_dict(values)
    except InputError as exc:
        raise InputError(exc.detail, source=path_text, field=exc.field, value=exc.value) from None
    sheet = options.sheet
    k = options.keypoints
    return TableSpec(
        path,
        units=options.units,
        sheet=int(sheet) if sheet is not None and sheet.isdigit() else sheet,
        keypoints=int(k) if k is not None and k.isdigit() else k,
    )


def dataset_keypoints(spec: str, default: int, n_samples: int) -> int:
    """The number of keypoints of one trial of a dataset spec.

    Args:
        spec: the ``--dataset`` spec.
        default: ``--keypoints``.
        n_samples: the trial's number of samples (rows of a table).

    Returns:
        The spec's ``keypoints`` option (``all``: ``n_samples``), else ``default``.
    """
    table = parse_table_spec(spec) if _is_table_spec(spec) else None
    if table is None or table.keypoints is None:
        if table is not None and n_samples < default:
            raise InputError(
                f"the table has {n_samples} rows, fewer than the {default} keypoints asked; add"
                f" ',keypoints={ALL_ROWS}' to use every row as a keypoint, or pass --keypoints",
                source=str(table.path),
                field="keypoints",
                value=default,
            )
        return default
    return n_samples if table.keypoints == ALL_ROWS else int(table.keypoints)


def _is_table_spec(spec: str) -> bool:
    prefix, sep, _arg = spec.partition(":")
    return "," in spec and spec != DEMO_SPEC and not (sep and prefix in _PREFIXES)


def register_prefix(prefix: str, loader: str | DatasetLoader, *, description: str = "") -> None:
    """Register a ``PREFIX:ARG`` dataset spec (re-registering a prefix replaces it).

    Args:
        prefix: the spec prefix, e.g. ``"markers"``.
        loader: ``loader(arg, *, subjects, side, profile) -> list[JointSeries]``, or its
            ``"module:function"`` entry point, imported when first used.
        description: one line for ``trajbench list datasets``.
    """
    _PREFIXES[prefix] = DatasetKind(prefix, loader, description)


def _looks_like_prefix(word: str) -> bool:
    """A word that could be a spec prefix (letters, digits, ``-``, ``_``), not a path."""
    return bool(word) and all(c.isalnum() or c in "-_" for c in word)


def demo_path() -> Path:
    """The folder of the bundled demo dataset."""
    return Path(str(resources.files("trajbench.resources") / "demo"))


def _is_ue_adl_file(path: Path) -> bool:
    return FILE_PATTERN.match(path.name) is not None


def _load_file(path: Path, side: str | None, profile: RobotProfile | None) -> list[JointSeries]:
    suffix = path.suffix.lower()
    if _is_ue_adl_file(path):
        return load_ue_adl(path, side=side, profile=profile)
    if suffix in TABLE_SUFFIXES:
        return [load_table(path, profile=profile, side=side)]
    if suffix in MOT_SUFFIXES:
        return [load_mot(path, side=side)]
    raise InputError(
        f"unknown file type {path.suffix or '(none)'!r}; readable are UE-ADL angle files "
        f"(*D{{L,R}}kangles.csv), tables {list(TABLE_SUFFIXES)} and OpenSim {list(MOT_SUFFIXES)}",
        source=str(path),
        field="file type",
        value=path.suffix,
    )


def _load_path(path: Path, side: str | None, profile: RobotProfile | None) -> list[JointSeries]:
    if path.is_file():
        return _load_file(path, side, profile)
    if find_ue_adl_files(path):
        return load_ue_adl(path, side=side, profile=profile)
    readable = TABLE_SUFFIXES + MOT_SUFFIXES
    files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in readable)
    series: list[JointSeries] = []
    for file in files:
        series.extend(_load_file(file, side, profile))
    return series


def _load_tables(
    table: TableSpec, side: str | None, profile: RobotProfile | None
) -> list[JointSeries]:
    """The tables of a table spec (one file, or every table directly in a folder)."""
    files = (
        [table.path]
        if table.path.is_file()
        else sorted(p for p in table.path.iterdir() if p.suffix.lower() in TABLE_SUFFIXES)
    )
    for file in files:
        if file.suffix.lower() not in TABLE_SUFFIXES or _is_ue_adl_file(file):
            raise InputError(
                f"table options apply to tables {list(TABLE_SUFFIXES)} only",
                source=str(file),
                field="dataset",
            )
    return [
        load_table(f, units=table.units, sheet=table.sheet, profile=profile, side=side)
        for f in files
    ]


def _select(
    series: list[JointSeries], subjects: set[str] | None, side: str | None
) -> list[JointSeries]:
    return [
        s
        for s in series
        if (subjects is None or s.subject.upper() in subjects) and (side is None or s.side == side)
    ]


def load_dataset(
    spec: str,
    *,
    subjects: Iterable[str] | str | None = None,
    side: str | None = None,
    profile: RobotProfile | None = None,
) -> list[JointSeries]:
    """Load the trials a dataset spec names (see the module docstring for the specs).

    Args:
        spec: ``demo``, ``ue-adl:DIR``, ``PREFIX:ARG`` or a file or folder path.
        subjects: keep only these subject ids (list or comma-separated string).
        side: keep only this arm, ``"L"`` or ``"R"`` (for a table, which has no side, it labels
            the table's arm; for a ``.mot`` file it chooses the arm's coordinates).
        profile: the robot profile (UE-ADL column names); the default profile when None.

    Returns:
        The trials, in a deterministic order (sorted by subject, side and trial number for UE-ADL
        folders, by file name otherwise).

    Raises:
        InputError: for an unknown spec, a missing path, an unknown file type, a bad file, or when
            nothing matches (names the subjects and sides that were found).
    """
    side = check_side(side, source=spec)
    wanted = normalise_subjects(subjects)
    prefix, sep, arg = spec.partition(":")
    kinds = {k.prefix: k for k in dataset_kinds()}
    if spec == DEMO_SPEC:
        found = [replace(s, task=DEMO_TASK) for s in load_ue_adl(demo_path(), profile=profile)]
    elif sep and prefix in kinds:
        try:
            loader = kinds[prefix].load()
        except InputError as exc:
            raise InputError(exc.detail, source=spec, field="dataset") from None
        found = loader(arg, subjects=subjects, side=side, profile=profile)
    elif _is_table_spec(spec) and (table := parse_table_spec(spec)) is not None:
        found = _load_tables(table, side, profile)
    elif Path(spec).exists():
        found = _load_path(Path(spec), side, profile)
    else:
        known = [DEMO_SPEC, *(f"{p}:..." for p in kinds)]
        hint = near(prefix, kinds) if sep and _looks_like_prefix(prefix) else ""
        raise InputError(
            f"unknown dataset {spec!r}: not a known spec and no such file or folder; valid are "
            f"{known} or a path to a UE-ADL folder or file, a .csv/.xlsx table or a .mot file"
            f"{hint}",
            source=spec,
            field="dataset",
            value=spec,
        )
    if not found:
        raise InputError(
            "no trials found: expected UE-ADL angle files (*D{L,R}kangles.csv, directly or in "
            f"subject folders), tables {list(TABLE_SUFFIXES)} or OpenSim {list(MOT_SUFFIXES)} "
            "files",
            source=spec,
            field="dataset",
        )
    selected = _select(found, wanted, side)
    if not selected:
        subjects_found = sorted({s.subject for s in found})
        sides_found = sorted({s.side for s in found})
        raise InputError(
            f"no trials match (subjects={sorted(wanted) if wanted else 'all'}, "
            f"side={side or 'both'}); the dataset has {len(found)} trials, subjects "
            f"{subjects_found}, sides {sides_found}",
            source=spec,
            field="dataset",
        )
    return selected


@dataclass(frozen=True)
class PreparedTrial:
    """One trial ready for the planners.

    Attributes:
        trial_id: ``subject/trial`` of the recording.
        recorded: the healthy arm's motion, as loaded.
        affected: the motion on the affected arm: mirrored (if asked), anatomical, fitted to the
            limits and time-stretched by the patient's speed scale.
        keypoints: the K keypoints of ``affected``.
        fit: what fitting changed.
    """

    trial_id: str
    recorded: JointSeries
    affected: JointSeries
    keypoints: Keypoints
    fit: FitReport


def prepare_trial(
    series: JointSeries,
    limits: Limits,
    *,
    k: int = DEFAULT_K,
    mirror_to_affected: bool = True,
    fit: str = "reject",
    speed_scale: float = 1.0,
) -> PreparedTrial:
    """Mirror a healthy-arm trial to the affected arm, fit it, and extract its keypoints.

    Args:
        series: the recorded trial; joint angles [rad], shape (N, 4).
        limits: the robot's limits, possibly narrowed by ``PatientProfile.narrow``.
        k: number of keypoints.
        mirror_to_affected: mirror to the other arm (the recording is of the healthy arm).
        fit: ``"reject"`` or ``"clamp"`` (see :func:`~trajbench.data.fit.fit_to_limits`).
        speed_scale: the patient's speed scale (``PatientProfile.speed_scale``) in (0, 1].

    Raises:
        InputError: for angles outside the range (reject), too few samples for ``k``, or a bad
            option.
    """
    affected = mirror(series) if mirror_to_affected else series
    fitted, report = fit_to_limits(
        to_anatomical(affected), limits, mode=fit, speed_scale=speed_scale
    )
    return PreparedTrial(
        trial_id=series.trial_id,
        recorded=series,
        affected=fitted,
        keypoints=extract_keypoints(fitted, k),
        fit=report,
    )
