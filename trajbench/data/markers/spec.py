"""The ``markers:`` dataset spec of ``trajbench run --dataset``.

Syntax::

    markers:FILE,static=FILE[,markerset=FILE|NAME][,side=R|L][,cutoff=HZ][,max_gap=FRAMES]
            [,trim=PERCENT][,compare=FILE]

``FILE`` is a marker trial (``.c3d``, ``.trc``, Vicon ``.csv``). ``static`` is its static
calibration trial (needed: the zero posture of every angle); a relative path (``static`` or
``compare``) that does not exist from the working folder is looked up beside ``FILE``.
``markerset`` defaults to the bundled ``ue_adl``. The other keys are the options of
:func:`~trajbench.data.markers.pipeline.compute_angles`; ``trim=3`` keeps the frames between
movement onset and offset at 3 % of the peak fingertip speed, as the UE-ADL processing did;
``compare`` is the published angle file of the same trial. The loader prints the trial's
quality report (and the agreement) on stderr, with a ``warning:`` line for each finding above
its bound; a trial that cannot be used raises :class:`~trajbench.errors.InputError`. Paths may
not contain commas.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import click

from trajbench.errors import InputError
from trajbench.robot import RobotProfile
from trajbench.types import JointSeries, checked_side

from .agreement import compare_with_published
from .defaults import DEFAULT_CUTOFF_HZ, DEFAULT_MAX_GAP_FRAMES
from .pipeline import angles_from_files, trim_to_movement
from .summary import describe, warnings

DEFAULT_MARKERSET = "ue_adl"
"""Marker set used when a spec names none."""

SPEC_KEYS = ("static", "markerset", "side", "cutoff", "max_gap", "trim", "compare")
"""Keys a ``markers:`` spec accepts after the file."""

SPEC_SYNTAX = (
    "markers:FILE,static=FILE[,markerset=FILE|NAME][,side=R|L][,cutoff=HZ][,max_gap=N]"
    "[,trim=PERCENT][,compare=FILE]"
)


@dataclass(frozen=True)
class MarkersSpec:
    """A parsed ``markers:`` spec."""

    markers: Path
    static: Path | None = None
    markerset: str = DEFAULT_MARKERSET
    side: str | None = None
    cutoff: float = DEFAULT_CUTOFF_HZ
    max_gap: int = DEFAULT_MAX_GAP_FRAMES
    trim_percent: float | None = None
    compare: Path | None = None


def _beside(path: str, anchor: Path) -> Path:
    p = Path(path)
    if p.exists() or p.is_absolute():
        return p
    near = anchor.parent / p
    return near if near.exists() else p


def parse_markers_spec(arg: str) -> MarkersSpec:
    """Parse what follows ``markers:`` (see the module docstring).

    Raises:
        InputError: for an empty file, an unknown key, a key without ``=``, or a bad number.
    """
    parts = [p.strip() for p in arg.split(",")]
    spec = f"markers:{arg}"
    if not parts[0]:
        raise InputError(f"no marker file; write {SPEC_SYNTAX}", source=spec, field="dataset")
    markers = Path(parts[0])
    values: dict[str, str] = {}
    for part in parts[1:]:
        key, sep, value = part.partition("=")
        key = key.strip()
        if not sep or key not in SPEC_KEYS or not value.strip():
            raise InputError(
                f"bad option {part!r}; after the file come key=value options {list(SPEC_KEYS)} "
                f"({SPEC_SYNTAX})",
                source=spec,
                field="dataset",
                value=part,
            )
        values[key] = value.strip()
    try:
        cutoff = float(values.get("cutoff", DEFAULT_CUTOFF_HZ))
        max_gap = int(values.get("max_gap", DEFAULT_MAX_GAP_FRAMES))
        trim = float(values["trim"]) if "trim" in values else None
    except ValueError:
        raise InputError(
            "cutoff must be a number [Hz], max_gap a whole number of frames, trim a percentage",
            source=spec,
            field="dataset",
        ) from None
    side = values.get("side")
    if side is not None:
        side = checked_side(side, source=spec, normalise=True)
    return MarkersSpec(
        markers=markers,
        static=_beside(values["static"], markers) if "static" in values else None,
        markerset=values.get("markerset", DEFAULT_MARKERSET),
        side=side,
        cutoff=cutoff,
        max_gap=max_gap,
        trim_percent=trim,
        compare=_beside(values["compare"], markers) if "compare" in values else None,
    )


def load_markers_dataset(
    arg: str,
    *,
    subjects: Iterable[str] | str | None = None,
    side: str | None = None,
    profile: RobotProfile | None = None,
) -> list[JointSeries]:
    """The loader of ``--dataset markers:...`` (registered in ``trajbench.data.datasets``).

    Args:
        arg: the spec after ``markers:``.
        subjects: unused here (``load_dataset`` filters by subject afterwards).
        side: the arm, when the spec names none (the marker set's default otherwise).
        profile: unused (marker trials carry no column names).

    Returns:
        One trial: joint angles [rad], shape (N, 4), anatomical.

    Raises:
        InputError: for a bad spec and for a trial that cannot be used (see
            :func:`~trajbench.data.markers.pipeline.compute_angles`).
    """
    del subjects, profile
    spec = parse_markers_spec(arg)
    result = angles_from_files(
        spec.markers,
        spec.markerset,
        spec.static,
        side=spec.side or side,
        cutoff=spec.cutoff,
        max_gap=spec.max_gap,
    )
    comparison = compare_with_published(result, spec.compare) if spec.compare else None
    if spec.trim_percent is not None:
        result = trim_to_movement(result, spec.trim_percent / 100.0)
    for line in [*describe(result, comparison), *warnings(result, comparison)]:
        click.echo(line, err=True)
    return [result.series]
