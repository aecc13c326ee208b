"""Loader of OpenSim ``.mot`` joint-angle (coordinate) files.

A ``.mot`` file is a header of ``key=value`` lines closed by ``endheader``, then a tab-separated
table with a ``time`` column [s] and one column per model coordinate. ``inDegrees=yes`` or
``inDegrees=no`` states the angle unit and is required (a guess could be wrong by a factor of 57).

The robot's joints are read from the shoulder, elbow and forearm coordinates of the OpenSim
full-body models that name them ``arm_flex``, ``arm_add``, ``elbow_flex`` and ``pro_sup`` (the
gait2392 / Rajagopal 2015 family), each with the arm suffix ``_r`` or ``_l``:

- ``shoulder_hadd`` <- ``arm_add_*`` (sign +1: adduction positive in both);
- ``shoulder_flex`` <- ``arm_flex_*`` (sign +1: flexion positive in both);
- ``elbow_flex`` <- ``elbow_flex_*`` (sign +1: flexion positive in both);
- ``forearm_pronation`` <- ``pro_sup_*`` (sign +1: supination positive, assumed for OpenSim).

OpenSim defines the left-arm coordinates with the same anatomical meaning as the right-arm ones,
so the angles are anatomical (``frame="anatomical"``) and no side changes a sign. Other models
(e.g. MoBL-ARMS: ``elv_angle``, ``shoulder_elv``, ``elbow_flexion``, ``pro_sup``) are read by
passing ``coordinates``. See ``docs/data.md`` for why the signs are +1, and for the zero offsets
this mapping does not remove.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from trajbench.errors import InputError
from trajbench.types import JOINT_NAMES, SIDES, JointSeries

from .mirror import to_anatomical
from .rawtable import check_times, parse_delimited, read_text_lines
from .ue_adl import check_side
from .units import angles_to_radians

MOT_SUFFIXES = (".mot", ".sto")
"""File types :func:`load_mot` reads."""

DEFAULT_COORDINATES: Mapping[str, tuple[str, float]] = {
    "shoulder_hadd": ("arm_add", 1.0),
    "shoulder_flex": ("arm_flex", 1.0),
    "elbow_flex": ("elbow_flex", 1.0),
    "forearm_pronation": ("pro_sup", 1.0),
}
"""Per joint: the OpenSim coordinate name (without ``_r``/``_l``) and the sign applied to it."""

TIME_COLUMN = "time"


def _header(lines: list[str], source: str) -> tuple[dict[str, str], int]:
    """The header's key=value pairs (keys lower case) and the index of the ``endheader`` line."""
    for i, line in enumerate(lines):
        if line.strip().lower() == "endheader":
            pairs = {}
            for entry in lines[:i]:
                key, sep, value = entry.partition("=")
                if sep:
                    pairs[key.strip().lower()] = value.strip()
            return pairs, i
    if not any(line.strip() for line in lines):
        raise InputError("empty file", source=source, field="header")
    raise InputError(
        "no 'endheader' line: not an OpenSim .mot/.sto file (expected key=value header lines, "
        "'endheader', then the column names)",
        source=source,
        field="header",
    )


def mot_sides(columns: tuple[str, ...], coordinates: Mapping[str, tuple[str, float]]) -> list[str]:
    """The arms (``"L"``, ``"R"``) whose four coordinates are all among ``columns``."""
    present = set(columns)
    return [
        side
        for side in SIDES
        if all(f"{base}_{side.lower()}" in present for base, _ in coordinates.values())
    ]


def load_mot(
    path: str | Path,
    *,
    side: str | None = None,
    coordinates: Mapping[str, tuple[str, float]] | None = None,
) -> JointSeries:
    """Read an OpenSim ``.mot`` coordinates file.

    Args:
        path: the ``.mot`` (or ``.sto``) file.
        side: ``"L"`` or ``"R"``: which arm's coordinates to read; None reads the one arm whose
            four coordinates are present (an error when both are).
        coordinates: per joint name, ``(coordinate base name, sign)``; defaults to
            :data:`DEFAULT_COORDINATES`.

    Returns:
        The series: t [s], shape (N,), from the ``time`` column; q [rad], shape (N, 4),
        anatomical; trial id the file's stem.

    Raises:
        InputError: for a missing header, ``inDegrees`` missing or not yes/no, an empty or
            truncated table, missing coordinates (lists those found and needed), both arms
            present without ``side``, non-finite values, times that do not strictly increase, or
            an apparent degree/radian mix-up.
    """
    path = Path(path)
    source = str(path)
    side = check_side(side, source=source)
    mapping = dict(coordinates or DEFAULT_COORDINATES)
    if sorted(mapping) != sorted(JOINT_NAMES):
        raise InputError(
            f"coordinates must map every joint {list(JOINT_NAMES)}, got {sorted(mapping)}",
            field="coordinates",
        )
    lines = read_text_lines(path)
    header, end = _header(lines, source)
    in_degrees = header.get("indegrees", "").lower()
    if in_degrees not in ("yes", "no"):
        raise InputError(
            f"header needs inDegrees=yes or inDegrees=no, found {header.get('indegrees')!r}",
            source=source,
            field="inDegrees",
            value=header.get("indegrees"),
        )
    body = lines[end + 1 :]
    first = next((line for line in body if line.strip()), "")
    table = parse_delimited(
        body, source=source, first_line=end + 2, delimiter="\t" if "\t" in first else None
    )
    if side is None:
        sides = mot_sides(table.columns, mapping)
        if len(sides) > 1:
            raise InputError(
                "both arms' coordinates are present; choose one with side='L' or side='R'",
                source=source,
                field="side",
            )
        side = sides[0] if sides else "R"
    suffix = f"_{side.lower()}"
    needed = [TIME_COLUMN] + [mapping[joint][0] + suffix for joint in JOINT_NAMES]
    index = {name: i for i, name in enumerate(table.columns)}
    found = [index.get(name) for name in needed]
    table.require(needed, found, f"an OpenSim .mot file ({side} arm)")
    values = table.finite_columns([i for i in found if i is not None])
    t = values[:, 0]
    check_times(table, t, TIME_COLUMN)
    unit = "deg" if in_degrees == "yes" else "rad"
    q = angles_to_radians(values[:, 1:], (unit,) * len(JOINT_NAMES), needed[1:], source=source)
    signs = [mapping[joint][1] for joint in JOINT_NAMES]
    return JointSeries(t, q * signs, source=source, side=side, trial=path.stem)


def write_mot(series: JointSeries, path: str | Path, *, in_degrees: bool = True) -> Path:
    """Write a series as an OpenSim ``.mot`` file with the default coordinates of its arm.

    Args:
        series: the motion, written with anatomical signs; times [s], shape (N,); joint
            angles [rad], shape (N, 4).
        path: the ``.mot`` file.
        in_degrees: write degrees (``inDegrees=yes``) or radians.

    Returns:
        The path written.
    """
    path = Path(path)
    suffix = f"_{series.side.lower()}"
    names = [DEFAULT_COORDINATES[joint][0] + suffix for joint in JOINT_NAMES]
    signs = np.array([DEFAULT_COORDINATES[joint][1] for joint in JOINT_NAMES])
    q = to_anatomical(series).q * signs
    data = np.column_stack([series.t, np.rad2deg(q) if in_degrees else q])
    header = "\n".join(
        [
            path.stem,
            "version=1",
            f"nRows={data.shape[0]}",
            f"nColumns={data.shape[1]}",
            f"inDegrees={'yes' if in_degrees else 'no'}",
            "endheader",
            "\t".join([TIME_COLUMN, *names]),
        ]
    )
    with path.open("w", encoding="utf-8", newline="\n") as fh:
        np.savetxt(fh, data, fmt="%.10g", delimiter="\t", header=header, comments="")
    return path
