"""Human-arm segment parameters: de Leva (1996) tables, scaled to a subject.

De Leva, P. (1996). Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters. *Journal of
Biomechanics* 29(9), 1223-1230, Table 4 (joint-centre endpoints). Per segment the table gives the
mass as a fraction of body mass, the centre of mass (CoM) as a fraction of the segment length from
the proximal endpoint, and three radii of gyration as fractions of the segment length. A subject
is described by sex, body mass and segment lengths, read from UE-ADL's ``ADLinfo.xlsx`` with
:func:`subject_from_adlinfo` or taken from the robot profile's ``[arm]`` defaults with
:func:`default_subject`. See ``docs/validation.md`` for the axis conventions.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from trajbench.errors import InputError
from trajbench.robot import ArmDefaults
from trajbench.types import checked_side

SEXES = ("M", "F")


@dataclass(frozen=True)
class SegmentFractions:
    """One row of de Leva (1996) Table 4 for one sex.

    Attributes:
        mass: segment mass / body mass [-].
        com: CoM distance from the proximal joint centre / segment length [-].
        r_sagittal: radius of gyration about the sagittal (antero-posterior) axis / length [-].
        r_transverse: radius of gyration about the transverse (medio-lateral) axis / length [-].
        r_longitudinal: radius of gyration about the segment's long axis / length [-].
        length: the reference sample's mean segment length [m] (de Leva's Table 1/4 lengths).
    """

    mass: float
    com: float
    r_sagittal: float
    r_transverse: float
    r_longitudinal: float
    length: float


# de Leva (1996) Table 4. Upper arm: shoulder to elbow joint centre (SJC-EJC); forearm: elbow to
# wrist joint centre (EJC-WJC); hand: wrist joint centre to the third metacarpale (WJC-MET3).
DE_LEVA: dict[str, dict[str, SegmentFractions]] = {
    "M": {
        "upper_arm": SegmentFractions(0.0271, 0.5772, 0.285, 0.269, 0.158, 0.2817),
        "forearm": SegmentFractions(0.0162, 0.4574, 0.276, 0.265, 0.121, 0.2689),
        "hand": SegmentFractions(0.0061, 0.7900, 0.628, 0.513, 0.401, 0.0862),
    },
    "F": {
        "upper_arm": SegmentFractions(0.0255, 0.5754, 0.278, 0.260, 0.148, 0.2751),
        "forearm": SegmentFractions(0.0138, 0.4559, 0.261, 0.257, 0.094, 0.2643),
        "hand": SegmentFractions(0.0056, 0.7474, 0.531, 0.454, 0.335, 0.0780),
    },
}
"""de Leva (1996) Table 4 values used by the model (male ``"M"``, female ``"F"``)."""

ARM_SEGMENTS = ("upper_arm", "forearm", "hand")

MIN_SEGMENT_LENGTH = 0.05
"""Shortest plausible arm segment [m]; shorter values are rejected as input errors."""

MAX_SEGMENT_LENGTH = 0.6
"""Longest plausible arm segment [m]."""


@dataclass(frozen=True)
class Subject:
    """The human whose arm is strapped into the exoskeleton.

    Attributes:
        sex: ``"M"``, ``"F"``, or ``""`` when unknown (the male table is used then).
        body_mass: body mass [kg].
        upper_arm_length: shoulder to elbow joint centre [m].
        forearm_length: elbow to wrist joint centre [m].
        hand_length: wrist joint centre to the third metacarpale [m].
        side: the arm in the robot, ``"R"`` or ``"L"``.
        source: where the values came from (file and subject id, or ``"profile defaults"``).
    """

    sex: str
    body_mass: float
    upper_arm_length: float
    forearm_length: float
    hand_length: float
    side: str = "R"
    source: str = "profile defaults"

    def __post_init__(self) -> None:
        src = self.source or None
        if self.sex not in (*SEXES, ""):
            raise InputError(
                f"sex must be 'M', 'F' or '' (unknown), got {self.sex!r}", source=src, field="sex"
            )
        checked_side(self.side, source=src)
        if not (np.isfinite(self.body_mass) and 20.0 <= self.body_mass <= 250.0):
            raise InputError(
                f"body mass {self.body_mass!r} kg is not plausible; expected 20-250 kg",
                source=src,
                field="body_mass",
                value=self.body_mass,
            )
        for name in ("upper_arm_length", "forearm_length", "hand_length"):
            value = getattr(self, name)
            if not (np.isfinite(value) and MIN_SEGMENT_LENGTH <= value <= MAX_SEGMENT_LENGTH):
                raise InputError(
                    f"{value!r} m is not a plausible segment length; expected "
                    f"{MIN_SEGMENT_LENGTH}-{MAX_SEGMENT_LENGTH} m",
                    source=src,
                    field=name,
                    value=value,
                )

    @property
    def table(self) -> dict[str, SegmentFractions]:
        """The de Leva rows for this subject's sex (male when unknown)."""
        return DE_LEVA[self.sex or "M"]

    def segment(self, name: str) -> SegmentInertia:
        """Mass, CoM and principal moments of one arm segment.

        Args:
            name: ``"upper_arm"``, ``"forearm"`` or ``"hand"``.
        """
        row = self.table[name]
        length = {
            "upper_arm": self.upper_arm_length,
            "forearm": self.forearm_length,
            "hand": self.hand_length,
        }[name]
        mass = row.mass * self.body_mass
        radii = np.array([row.r_sagittal, row.r_transverse, row.r_longitudinal]) * length
        return SegmentInertia(name, mass, length, row.com * length, mass * radii**2)


@dataclass(frozen=True)
class SegmentInertia:
    """Inertial parameters of one segment, in its anatomical axes.

    Attributes:
        name: segment name.
        mass: [kg].
        length: proximal to distal endpoint [m].
        com_distance: CoM distance from the proximal endpoint along the long axis [m].
        moments: principal moments of inertia about the CoM [kg m^2], shape (3,), about the
            sagittal (antero-posterior), transverse (medio-lateral) and longitudinal axes.
    """

    name: str
    mass: float
    length: float
    com_distance: float
    moments: np.ndarray


def default_subject(arm: ArmDefaults, *, side: str = "R", sex: str = "") -> Subject:
    """A subject with the robot profile's default arm (``[arm]`` table).

    Args:
        arm: the profile's defaults (lengths [m], body mass [kg]).
        side: the arm in the robot, ``"R"`` or ``"L"``.
        sex: ``"M"``, ``"F"`` or ``""``; the profile's defaults are de Leva's male reference.
    """
    return Subject(
        sex=sex,
        body_mass=arm.body_mass,
        upper_arm_length=arm.upper_arm_length,
        forearm_length=arm.forearm_length,
        hand_length=arm.hand_length,
        side=side,
        source="profile defaults",
    )


def subject_from_adlinfo(path: str | Path, subject_id: str, *, side: str = "R") -> Subject:
    """Read one UE-ADL subject's sex, mass and arm lengths from ``ADLinfo.xlsx``.

    The sheet has one row per participant (``Participant`` = ``ADL001`` ...) with ``Gender``
    (``M``/``F``), ``Weight`` [kg], and the left/right upper-arm and forearm lengths ``LUA``,
    ``LLA``, ``RUA``, ``RLA`` [mm]. The hand is not measured there: its length is de Leva's mean
    for the subject's sex scaled by the subject's forearm length over de Leva's mean forearm.

    Args:
        path: the workbook.
        subject_id: e.g. ``"ADL001"``.
        side: which arm's lengths to use, ``"R"`` or ``"L"``.

    Raises:
        InputError: the file, the subject or one of its values is missing or not plausible.
    """
    path = Path(path)
    src = f"{path}#{subject_id}"
    checked_side(side, source=str(path))
    try:
        sheet = pd.read_excel(path, sheet_name=0, engine="openpyxl")
    except FileNotFoundError:
        raise InputError("subject table not found", source=str(path)) from None
    except (ValueError, OSError) as exc:
        raise InputError(f"not a readable .xlsx workbook: {exc}", source=str(path)) from None
    sheet.columns = [str(c).strip() for c in sheet.columns]
    needed = ("Participant", "Gender", "Weight", f"{side}UA", f"{side}LA")
    missing = [c for c in needed if c not in sheet.columns]
    if missing:
        raise InputError(
            f"missing columns {missing}; expected {list(needed)}", source=str(path), field="columns"
        )
    rows = sheet[sheet["Participant"].astype(str).str.strip() == subject_id]
    if rows.empty:
        known = ", ".join(sheet["Participant"].dropna().astype(str).head(5))
        raise InputError(
            f"subject {subject_id!r} not in the table (first ids: {known}, ...)",
            source=str(path),
            field="Participant",
            value=subject_id,
        )
    row = rows.iloc[0]
    values: dict[str, float] = {}
    for column in ("Weight", f"{side}UA", f"{side}LA"):
        raw = row[column]
        if pd.isna(raw) or not isinstance(raw, int | float):
            raise InputError(
                f"no numeric value ({raw!r}) for {subject_id}", source=src, field=column, value=raw
            )
        values[column] = float(raw)
    sex = str(row["Gender"]).strip().upper() if not pd.isna(row["Gender"]) else ""
    if sex not in SEXES:
        sex = ""
    ref = DE_LEVA[sex or "M"]
    forearm = values[f"{side}LA"] / 1000.0
    hand = ref["hand"].length * forearm / ref["forearm"].length
    return Subject(
        sex=sex,
        body_mass=values["Weight"],
        upper_arm_length=values[f"{side}UA"] / 1000.0,
        forearm_length=forearm,
        hand_length=hand,
        side=side,
        source=src,
    )


ADLINFO_NAME = "ADLinfo.xlsx"
"""File name of the UE-ADL subject table."""


def subject_for_trial(
    trial_source: str | Path, subject_id: str, *, side: str, arm: ArmDefaults
) -> Subject:
    """The subject of a recorded trial: from ``ADLinfo.xlsx`` when one is found, else defaults.

    The table is looked for beside the trial file and up to two folders above it (UE-ADL keeps it
    at the dataset root, the trials in one folder per subject).

    Args:
        trial_source: the trial's file (``JointSeries.source``).
        subject_id: e.g. ``"ADL001"`` (``JointSeries.subject``); empty means defaults.
        side: the arm in the robot, ``"R"`` or ``"L"``.
        arm: the profile's default arm, used when there is no table or no such subject.

    Raises:
        InputError: the table exists and has the subject, but its values are unusable.
    """
    folder = Path(trial_source).parent
    for candidate in (folder, folder.parent, folder.parent.parent):
        table = candidate / ADLINFO_NAME
        if subject_id and table.is_file():
            try:
                return subject_from_adlinfo(table, subject_id, side=side)
            except InputError as exc:
                if exc.field != "Participant":  # the subject is there but broken: say so
                    raise
            break
    return default_subject(arm, side=side)
