"""Robot and patient profiles: joint names, range of motion and kinematic limits.

A robot profile is a TOML file (``data/robots/rehab4dof.toml`` by default) with one
``[[joints]]`` table a joint, in degrees; a patient profile narrows it for one patient's affected
limb (their own range of motion, and a speed scale set by the therapist).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import numpy as np

from trajbench.errors import InputError
from trajbench.inputs import check_table, read_toml
from trajbench.types import JOINT_NAMES, N_JOINTS, Limits

DEFAULT_PROFILE = "rehab4dof"
_LIMIT_FIELDS = ("q_min", "q_max", "v_safe", "v_max", "a_max", "j_max")

PROFILE_KEYS = {"name": "string", "description": "string", "joints": "array", "arm": "table"}
"""Top-level keys of a robot profile."""

JOINT_KEYS = {"name": "string", "human_motion": "string", "ue_adl_column": "string",
              **dict.fromkeys(_LIMIT_FIELDS, "number")}  # fmt: skip
"""Keys of a robot profile's ``[[joints]]`` entry."""

ARM_KEYS = {"upper_arm_length": "number", "forearm_length": "number", "hand_length": "number",
            "body_mass": "number"}  # fmt: skip
"""Keys of a robot profile's ``[arm]`` table."""

PATIENT_KEYS = {"name": "string", "description": "string", "speed_scale": "number", "rom": "table"}
"""Top-level keys of a patient profile."""

ROM_KEYS = {"min": "number", "max": "number"}
"""Keys of a patient profile's ``[rom.JOINT]`` table (degrees)."""


@dataclass(frozen=True)
class ArmDefaults:
    """Default human-arm segment data used when a subject's own are unknown.

    Attributes:
        upper_arm_length: shoulder to elbow [m].
        forearm_length: elbow to wrist [m].
        hand_length: wrist to hand centre [m].
        body_mass: body mass [kg].
    """

    upper_arm_length: float = 0.2817
    forearm_length: float = 0.2689
    hand_length: float = 0.0862
    body_mass: float = 73.0


@dataclass(frozen=True)
class RobotProfile:
    """A robot: its joints and limits.

    Attributes:
        name: profile name.
        limits: the joint limits, radians.
        columns: per joint, the UE-ADL column it is read from.
        arm: default human-arm segment data.
        source: the file the profile was read from.
    """

    name: str
    limits: Limits
    columns: tuple[str, ...]
    arm: ArmDefaults = field(default_factory=ArmDefaults)
    source: str = ""


def profile_path(name_or_path: str | Path = DEFAULT_PROFILE) -> Path:
    """Path of a bundled profile by name, or the given path if it is a file."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return path
    bundled = resources.files("trajbench.resources") / "robots" / f"{name_or_path}.toml"
    return Path(str(bundled))


def load_profile(name_or_path: str | Path = DEFAULT_PROFILE) -> RobotProfile:
    """Read a robot profile TOML (angles in degrees) into radians.

    Raises:
        InputError: when the file is missing or unreadable, a joint is missing or out of order,
            or a value is not a number.
    """
    path = profile_path(name_or_path)
    doc = check_table(read_toml(path, "robot profile"), PROFILE_KEYS, source=str(path))
    joints = doc.get("joints")
    if not isinstance(joints, list) or [j.get("name") for j in joints] != list(JOINT_NAMES):
        found = [j.get("name") for j in joints] if isinstance(joints, list) else joints
        raise InputError(
            f"expected [[joints]] named {list(JOINT_NAMES)} in this order, found {found}",
            source=str(path),
            field="joints",
        )
    values: dict[str, list[float]] = {k: [] for k in _LIMIT_FIELDS}
    for j, joint in enumerate(joints):
        check_table(joint, JOINT_KEYS, source=str(path), where=f"joints[{j}]")
        for key in _LIMIT_FIELDS:
            raw = joint.get(key)
            if not isinstance(raw, int | float) or isinstance(raw, bool):
                raise InputError(
                    f"expected a number in degrees, got {raw!r}",
                    source=str(path),
                    field=key,
                    joint=joint["name"],
                )
            values[key].append(float(raw))
    try:
        limits = Limits(**{k: np.deg2rad(v) for k, v in values.items()})
    except InputError as exc:
        raise InputError(exc.detail, source=str(path), field=exc.field, joint=exc.joint) from None
    arm = ArmDefaults(**check_table(doc.get("arm", {}), ARM_KEYS, source=str(path), where="arm"))
    columns = tuple(str(j.get("ue_adl_column", j["name"])) for j in joints)
    return RobotProfile(
        name=str(doc.get("name", path.stem)),
        limits=limits,
        columns=columns,
        arm=arm,
        source=str(path),
    )


@dataclass(frozen=True)
class PatientProfile:
    """A patient's affected limb, as set by the therapist.

    Attributes:
        q_min: the limb's own lower range of motion [rad], shape (4,); NaN keeps the robot's.
        q_max: the limb's own upper range of motion [rad], shape (4,); NaN keeps the robot's.
        speed_scale: factor in (0, 1] applied to the velocity, acceleration and jerk limits.
        source: the file the profile was read from.
    """

    q_min: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, np.nan))
    q_max: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, np.nan))
    speed_scale: float = 1.0
    source: str = ""

    def __post_init__(self) -> None:
        if not (0.0 < self.speed_scale <= 1.0):
            raise InputError(
                f"speed_scale must be in (0, 1], got {self.speed_scale}",
                source=self.source or None,
                field="speed_scale",
                value=self.speed_scale,
            )

    def narrow(self, limits: Limits) -> Limits:
        """The robot's limits narrowed to this patient (never widened).

        Raises:
            InputError: when the patient's range does not overlap the robot's.
        """
        q_min = np.where(np.isnan(self.q_min), limits.q_min, np.maximum(limits.q_min, self.q_min))
        q_max = np.where(np.isnan(self.q_max), limits.q_max, np.minimum(limits.q_max, self.q_max))
        for j, joint in enumerate(JOINT_NAMES):
            if not q_min[j] < q_max[j]:
                raise InputError(
                    f"patient range [{np.rad2deg(q_min[j]):.1f}, {np.rad2deg(q_max[j]):.1f}] deg "
                    "is empty within the robot's range of motion",
                    source=self.source or None,
                    field="q_min/q_max",
                    joint=joint,
                )
        s = self.speed_scale
        return replace(
            limits,
            q_min=q_min,
            q_max=q_max,
            v_max=limits.v_max * s,
            v_safe=limits.v_safe * s,
            a_max=limits.a_max * s,
            j_max=limits.j_max * s,
        )


def load_patient(path: str | Path) -> PatientProfile:
    """Read a patient profile TOML: ``speed_scale`` and ``[rom.JOINT] min/max`` in degrees.

    Example::

        speed_scale = 0.6
        [rom.elbow_flex]
        min = 20.0
        max = 110.0
    """
    path = Path(path)
    doc = check_table(read_toml(path, "patient profile"), PATIENT_KEYS, source=str(path))
    q_min = np.full(N_JOINTS, np.nan)
    q_max = np.full(N_JOINTS, np.nan)
    rom = check_table(doc.get("rom", {}), dict.fromkeys(JOINT_NAMES, "table"), source=str(path),
                      where="rom")  # fmt: skip
    for name in rom:
        check_table(rom[name], ROM_KEYS, source=str(path), where=f"rom.{name}")
        j = JOINT_NAMES.index(name)
        for key, target in (("min", q_min), ("max", q_max)):
            if key in rom[name]:
                value = float(rom[name][key])
                if not np.isfinite(value):
                    raise InputError(
                        f"must be a finite angle in degrees, got {value}",
                        source=str(path), field=f"rom.{name}.{key}", joint=name, value=value,
                    )  # fmt: skip
                target[j] = np.deg2rad(value)
    speed_scale = doc.get("speed_scale", 1.0)
    return PatientProfile(
        q_min=q_min, q_max=q_max, speed_scale=float(speed_scale), source=str(path)
    )


def resolve_limits(
    robot: str | Path = DEFAULT_PROFILE, patient: str | Path | None = None
) -> Limits:
    """An experiment's limits: the robot profile's, narrowed by the patient profile if given.

    The one place where a run, a validation and the robot link turn their ``robot`` and
    ``patient`` settings into :class:`~trajbench.types.Limits`.

    Args:
        robot: robot profile name or TOML path.
        patient: patient profile TOML path, or None.

    Raises:
        InputError: for a bad profile or a patient range outside the robot's.
    """
    limits = load_profile(robot).limits
    return load_patient(patient).narrow(limits) if patient else limits
