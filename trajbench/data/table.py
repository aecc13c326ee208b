"""Loader of generic joint-angle or keypoint tables in CSV and XLSX.

Like the paper's Excel keypoint input: one time column and four joint columns, one row per sample
(or per keypoint), extra columns ignored. Columns are found by name, case-insensitively, with
``_`` and runs of spaces treated alike:

- time: ``t``, ``time`` or ``times``; in seconds unless its unit says milliseconds;
- each joint: its GUIDE name (``shoulder_hadd``, ``shoulder_flex``, ``elbow_flex``,
  ``forearm_pronation``), ``J1``..``J4``, or its UE-ADL column name (``RobotProfile.columns``).

A unit is written after the name in brackets or parentheses, ``elbow_flex [deg]``,
``J3 (rad)``, ``time [ms]``, or as a suffix, ``elbow_flex_deg``, ``time_ms``. Joint columns
without a unit take the ``units`` option; without either the table is rejected (a guess could be
wrong by a factor of 57). A table carries no arm side: the ``side`` option labels it (default R).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from trajbench.errors import InputError
from trajbench.robot import RobotProfile, load_profile
from trajbench.types import JOINT_NAMES, N_JOINTS, JointSeries

from .mirror import to_anatomical
from .rawtable import RawTable, check_times, read_csv_table, read_excel_table
from .ue_adl import check_side
from .units import ANGLE_UNITS, TIME_SCALE, TIME_UNITS, angles_to_radians, canonical_unit

TABLE_SUFFIXES = (".csv", ".xlsx", ".xlsm")
"""File types :func:`load_table` reads."""

TIME_NAMES = ("t", "time", "times")
"""Accepted names of the time column (after normalisation)."""

_BRACKET = re.compile(r"^(?P<name>.*?)\s*[\[(]\s*(?P<unit>[^\])]*?)\s*[\])]$")
_SUFFIX = re.compile(
    r"^(?P<name>.+?) (?P<unit>" + "|".join(sorted(ANGLE_UNITS | TIME_UNITS, key=len)[::-1]) + ")$"
)


def normalise_name(name: str) -> str:
    """Lower case, ``_`` as a space, whitespace collapsed: ``"Elbow_Flex "`` -> ``"elbow flex"``."""
    return " ".join(name.replace("_", " ").casefold().split())


@dataclass(frozen=True)
class ColumnName:
    """A column name split into its base name and its unit (None when it states none)."""

    base: str
    unit: str | None


def split_column_name(name: str, known: set[str]) -> ColumnName:
    """Split ``name`` into a base name and a unit, preferring a split whose base is ``known``.

    Args:
        name: the column name as in the file.
        known: normalised names the caller is looking for.
    """
    norm = normalise_name(name)
    for pattern in (_BRACKET, _SUFFIX):
        match = pattern.match(norm)
        if match and (match["name"] in known or pattern is _BRACKET):
            return ColumnName(match["name"], match["unit"])
    return ColumnName(norm, None)


def joint_aliases(profile: RobotProfile) -> dict[str, int]:
    """Normalised accepted names of each joint column -> joint index."""
    aliases: dict[str, int] = {}
    for j, joint in enumerate(JOINT_NAMES):
        for name in (joint, f"J{j + 1}", profile.columns[j]):
            aliases[normalise_name(name)] = j
    return aliases


def _needed(profile: RobotProfile) -> list[str]:
    return ["time (t | time, in s or [ms])"] + [
        f"{joint} (or J{j + 1} | {profile.columns[j]!r}) with [deg] or [rad]"
        for j, joint in enumerate(JOINT_NAMES)
    ]


def series_from_table(
    table: RawTable,
    *,
    units: str | None = None,
    profile: RobotProfile | None = None,
    side: str | None = None,
    trial: str = "",
) -> JointSeries:
    """Turn a raw table with a time column and four joint columns into a JointSeries.

    Args:
        table: the raw table.
        units: ``"deg"`` or ``"rad"`` for joint columns whose names state no unit.
        profile: the robot profile (UE-ADL column names); the default profile when None.
        side: the arm, ``"L"`` or ``"R"`` (default R).
        trial: the trial id (the file's stem by default in :func:`load_table`).

    Raises:
        InputError: for missing or duplicate columns, an unknown or missing unit, a unit that
            conflicts with ``units``, non-finite values, times that do not strictly increase, or
            an apparent degree/radian mix-up.
    """
    profile = profile or load_profile()
    source = table.source
    default_unit = None if units is None else canonical_unit(units, kind="angle", field="units")
    aliases = joint_aliases(profile)
    known = set(aliases) | set(TIME_NAMES)
    joint_cols: list[int | None] = [None] * N_JOINTS
    joint_units: list[str | None] = [None] * N_JOINTS
    time_col: int | None = None
    time_unit = "s"
    for c, raw_name in enumerate(table.columns):
        name = split_column_name(raw_name, known)
        if name.base in TIME_NAMES:
            if time_col is not None:
                raise InputError(
                    f"two time columns: {table.columns[time_col]!r} and {raw_name!r}",
                    source=source,
                    field=raw_name,
                )
            time_col = c
            if name.unit is not None:
                time_unit = canonical_unit(name.unit, kind="time", source=source, field=raw_name)
        elif name.base in aliases:
            j = aliases[name.base]
            taken = joint_cols[j]
            if taken is not None:
                raise InputError(
                    f"two columns for joint {JOINT_NAMES[j]}: "
                    f"{table.columns[taken]!r} and {raw_name!r}",
                    source=source,
                    field=raw_name,
                    joint=JOINT_NAMES[j],
                )
            joint_cols[j] = c
            if name.unit is not None:
                joint_units[j] = canonical_unit(
                    name.unit, kind="angle", source=source, field=raw_name
                )
    table.require(_needed(profile), [time_col, *joint_cols], "a joint-angle table")
    cols = [c for c in joint_cols if c is not None]
    names = [table.columns[c] for c in cols]
    resolved: list[str] = []
    for j, unit in enumerate(joint_units):
        if unit is not None and default_unit is not None and unit != default_unit:
            raise InputError(
                f"column states {unit!r} but units={default_unit!r} was given",
                source=source,
                field=names[j],
                joint=JOINT_NAMES[j],
            )
        if unit is None and default_unit is None:
            raise InputError(
                "no angle unit: name the column like 'elbow_flex [deg]' or 'elbow_flex (rad)', "
                "or pass units='deg' or 'rad'",
                source=source,
                field=names[j],
                joint=JOINT_NAMES[j],
            )
        resolved.append(unit or default_unit or "")
    assert time_col is not None  # checked by require
    values = table.finite_columns([time_col, *cols])
    t = values[:, 0] * TIME_SCALE[time_unit]
    check_times(table, t, table.columns[time_col])
    q = angles_to_radians(values[:, 1:], resolved, names, source=source)
    return JointSeries(t, q, source=source, side=check_side(side) or "R", trial=trial)


def load_table(
    path: str | Path,
    *,
    units: str | None = None,
    sheet: str | int | None = None,
    profile: RobotProfile | None = None,
    side: str | None = None,
) -> JointSeries:
    """Read a CSV or XLSX joint-angle (or keypoint) table.

    Args:
        path: a ``.csv`` or ``.xlsx`` file.
        units: ``"deg"`` or ``"rad"`` for joint columns whose names state no unit.
        sheet: XLSX sheet name or 0-based index (first sheet by default); ignored for CSV.
        profile: the robot profile (UE-ADL column names); the default profile when None.
        side: the arm the table was recorded on, ``"L"`` or ``"R"`` (default R).

    Returns:
        The series: t [s], shape (N,), as in the file; q [rad], shape (N, 4), anatomical. Its
        trial id is the file's stem (with ``-SHEET`` when a sheet was chosen).

    Raises:
        InputError: for an unknown file type and every bad input of :func:`series_from_table`.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        table = read_csv_table(path)
    elif suffix in (".xlsx", ".xlsm"):
        table = read_excel_table(path, sheet)
    else:
        raise InputError(
            f"unknown table type {path.suffix!r}; load_table reads {list(TABLE_SUFFIXES)}",
            source=str(path),
            field="file type",
            value=path.suffix,
        )
    trial = path.stem if sheet is None or suffix == ".csv" else f"{path.stem}-{sheet}"
    return series_from_table(table, units=units, profile=profile, side=side, trial=trial)


def write_table(series: JointSeries, path: str | Path, *, units: str = "deg") -> Path:
    """Write a series as a table :func:`load_table` reads back (CSV or XLSX by the suffix).

    Columns: ``time [s]`` and ``<joint> [<units>]`` for the four joints, anatomical angles.

    Args:
        series: the motion; times [s], shape (N,); joint angles [rad], shape (N, 4).
        path: a ``.csv`` or ``.xlsx`` file.
        units: ``"deg"`` or ``"rad"``.

    Returns:
        The path written.
    """
    path = check_table_output(path)
    unit = canonical_unit(units, kind="angle", field="units")
    q = to_anatomical(series).q
    q = np.rad2deg(q) if unit == "deg" else q
    columns = ["time [s]", *(f"{joint} [{unit}]" for joint in JOINT_NAMES)]
    data = np.column_stack([series.t, q])
    tmp = path.with_name(f".{path.name}.tmp")  # written whole, then renamed into place
    try:
        if path.suffix.lower() == ".csv":
            with tmp.open("w", encoding="utf-8", newline="\n") as fh:
                np.savetxt(fh, data, fmt="%.10g", delimiter=",", header=",".join(columns),
                           comments="")  # fmt: skip
        else:
            pd.DataFrame(data, columns=columns).to_excel(tmp, index=False, engine="openpyxl")
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise InputError(f"cannot write: {exc.strerror}", source=str(path), field="out") from None
    return path


WRITE_SUFFIXES = (".csv", ".xlsx")
"""File types :func:`write_table` writes."""


def check_table_output(path: str | Path) -> Path:
    """``path`` as a file :func:`write_table` can write (checked before any work).

    Raises:
        InputError: for another suffix than :data:`WRITE_SUFFIXES`.
    """
    path = Path(path)
    if path.suffix.lower() not in WRITE_SUFFIXES:
        raise InputError(
            f"a table is written as .csv or .xlsx, not {path.suffix or 'no suffix'!r}",
            source=str(path),
            field="out",
        )
    return path
