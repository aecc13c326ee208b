"""The MuJoCo model of the 4-DOF exoskeleton with a human arm, generated from the robot profile.

:class:`ExoModel` gathers what defines one model: the robot profile (joint names, order and
range of motion), the subject (segment lengths and body mass, :mod:`.anthropometry`), the
exoskeleton links (assumed masses, :data:`DEFAULT_LINKS`) and the pneumatic drives
(:mod:`.actuators`). :func:`build_mjcf` turns it into an MJCF string and :func:`write_mjcf` writes
it to a run folder, so a different arm is a different file, not different code.

World frame: x forward, y to the subject's left, z up. The model's reference posture is the arm
hanging at the side, elbow straight, forearm neutral (palm facing the trunk, thumb forward).
Joint angles are the profile's (UE-ADL's signs, ``docs/data.md``); the MJCF joint ``ref`` holds
the profile angle of the reference posture (:data:`ZERO_OFFSETS`). Axes for a right arm (a left
arm mirrors y, which flips the J1 and J4 axes):

=====  ===================  =============  =================================================
joint  name                 MJCF axis      positive angle
=====  ===================  =============  =================================================
J1     shoulder_hadd        (0, 0, 1)      horizontal adduction (the arm's plane swings in)
J2     shoulder_flex        (0, -1, 0)     flexion; the arm hangs at -37 deg (UE-ADL's zero)
J3     elbow_flex           (0, -1, 0)     elbow flexion
J4     forearm_pronation    (0, 0, -1)     supination (about the forearm axis, proximal to
                                           distal)
=====  ===================  =============  =================================================

J1 turns the plane in which J2 raises the arm (J1 = 0: the sagittal plane), as a humerothoracic
plane-of-elevation angle does; see ``docs/validation.md`` for why these signs.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from trajbench.errors import InputError
from trajbench.robot import RobotProfile, load_profile
from trajbench.types import JOINT_NAMES, N_JOINTS, Limits
from trajbench.validate.actuators import DEFAULT_DRIVES, PneumaticDrive
from trajbench.validate.anthropometry import Subject, default_subject

TIMESTEP = 0.001
"""Physics timestep [s] (1 kHz, also the controller rate)."""

MODES = ("pneumatic", "servo")
"""Actuator sets: the robot's pneumatic drives, or ideal position/velocity servos."""

SHOULDER_HEIGHT = 1.10
"""Height of the shoulder joint centre above the floor [m] (seated adult; assumed)."""

SHOULDER_HALF_WIDTH = 0.18
"""Lateral distance of the shoulder joint centre from the mid-sagittal plane [m] (assumed)."""

EXO_LATERAL_OFFSET = 0.07
"""Lateral distance of the exoskeleton bars from the arm's long axis [m] (assumed)."""

# Axis of each joint for a right arm, in the parent body's frame at the zero posture.
RIGHT_ARM_AXES: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, 1.0),
    (0.0, -1.0, 0.0),
    (0.0, -1.0, 0.0),
    (0.0, 0.0, -1.0),
)
"""MJCF joint axes J1..J4 of a right arm (see the module docstring for the signs)."""

ZERO_OFFSETS: tuple[float, ...] = (0.0, float(np.deg2rad(-37.0)), 0.0, 0.0)
"""Profile angle [rad] of each joint in the model's reference posture (arm hanging, elbow
straight, forearm neutral), the MJCF joint ``ref``. J2: UE-ADL's shoulder flexion reads about -37
deg with the upper arm vertical (the median seated start posture, ``docs/data.md``)."""

JOINT_DAMPING = (0.2, 0.2, 0.15, 0.05)
"""Viscous damping per joint [N m s/rad]: bearings plus the human joint's soft tissue (assumed)."""


@dataclass(frozen=True)
class ExoLink:
    """An exoskeleton link's own inertia (aluminium bar, cuff, the next joint's cylinder).

    Attributes:
        mass: [kg].
        com_fraction: CoM position along the arm segment, as a fraction of its length from the
            proximal joint [-].
        lateral: CoM distance lateral of the arm's long axis [m].
        radius_of_gyration: about the two transverse axes, as a fraction of the segment length.
        axial_radius: radius of gyration about the segment's long axis [m].
    """

    mass: float
    com_fraction: float
    lateral: float
    radius_of_gyration: float
    axial_radius: float


@dataclass(frozen=True)
class ExoLinks:
    """The four moving exoskeleton links, J1..J4 (masses assumed: the paper gives none).

    Attributes:
        shoulder_bracket: turns with J1; carries the J2 cylinder beside the shoulder.
        upper_arm: turns with J2; bar, cuff and the J3 cylinder at the elbow.
        forearm: turns with J3; bar and the J4 ring actuator.
        forearm_ring: turns with J4; the ring bearing's rotor and the hand grip.
    """

    shoulder_bracket: ExoLink = ExoLink(2.0, 0.0, 0.10, 0.05, 0.05)
    upper_arm: ExoLink = ExoLink(1.7, 0.75, EXO_LATERAL_OFFSET, 0.30, 0.03)
    forearm: ExoLink = ExoLink(1.0, 0.45, EXO_LATERAL_OFFSET, 0.30, 0.03)
    forearm_ring: ExoLink = ExoLink(0.3, 0.85, 0.0, 0.15, 0.04)

    def as_tuple(self) -> tuple[ExoLink, ...]:
        """The links in joint order."""
        return (self.shoulder_bracket, self.upper_arm, self.forearm, self.forearm_ring)


DEFAULT_LINKS = ExoLinks()
"""The assumed exoskeleton links (``docs/validation.md`` lists them)."""


@dataclass(frozen=True)
class ExoModel:
    """Everything that defines one MuJoCo model of the robot with a patient's arm.

    Attributes:
        profile: the robot profile (joint order, range of motion, default arm).
        subject: the human arm; None means the profile's ``[arm]`` defaults (right arm).
        limits: range of motion to build into the joints; None means the profile's (pass a
            patient-narrowed :class:`~trajbench.types.Limits` to model a patient's stops).
        drives: the pneumatic drive of each joint, J1..J4.
        links: the exoskeleton links.
        timestep: physics timestep [s].
        servo_bandwidth: natural frequency of the ideal servo [Hz] (servo mode).
    """

    profile: RobotProfile = field(default_factory=load_profile)
    subject: Subject | None = None
    limits: Limits | None = None
    drives: tuple[PneumaticDrive, ...] = DEFAULT_DRIVES
    links: ExoLinks = DEFAULT_LINKS
    timestep: float = TIMESTEP
    servo_bandwidth: float = 40.0

    def __post_init__(self) -> None:
        if self.subject is None:
            object.__setattr__(self, "subject", default_subject(self.profile.arm))
        if self.limits is None:
            object.__setattr__(self, "limits", self.profile.limits)
        if len(self.drives) != N_JOINTS:
            raise InputError(
                f"need {N_JOINTS} drives (J1..J4), got {len(self.drives)}", field="drives"
            )
        if not (np.isfinite(self.timestep) and 0 < self.timestep <= 0.01):
            raise InputError(
                f"timestep must be in (0, 0.01] s, got {self.timestep!r}",
                field="timestep",
                value=self.timestep,
            )
        if not self.servo_bandwidth > 0:
            raise InputError("servo_bandwidth must be positive", field="servo_bandwidth")

    @property
    def arm(self) -> Subject:
        """The subject (never None after construction)."""
        assert self.subject is not None
        return self.subject

    @property
    def rom(self) -> Limits:
        """The limits built into the model (never None after construction)."""
        assert self.limits is not None
        return self.limits

    @property
    def torque_limits(self) -> np.ndarray:
        """Pressure torque limit A r p_s per joint [N m], shape (4,)."""
        return np.array([d.torque_limit for d in self.drives])

    @property
    def name(self) -> str:
        """A readable model name: profile, subject id and side."""
        who = self.arm.source.rsplit("#", 1)[-1] if "#" in self.arm.source else "default"
        return f"{self.profile.name}_{who}_{self.arm.side}"

    def with_timestep(self, timestep: float) -> ExoModel:
        """The same model with another physics timestep [s]."""
        return replace(self, timestep=timestep)

    def to_xml(self, mode: str = "pneumatic") -> str:
        """The MJCF of this model (see :func:`build_mjcf`)."""
        return build_mjcf(self, mode=mode)

    def compile(self, mode: str = "pneumatic") -> mujoco.MjModel:
        """Compile the MJCF into a MuJoCo model."""
        return mujoco.MjModel.from_xml_string(self.to_xml(mode))


def _fmt(values: ArrayLike) -> str:
    return " ".join(f"{float(v):.10g}" for v in np.ravel(values))


def joint_axes(side: str) -> tuple[tuple[float, float, float], ...]:
    """MJCF axes J1..J4 for a right (``"R"``) or left (``"L"``) arm.

    Mirroring the right arm through the sagittal plane (y -> -y) keeps the axes along y and
    reverses those along z (J1, J4), so the anatomical signs hold for both arms.
    """
    if side == "R":
        return RIGHT_ARM_AXES
    return tuple((x, y, -z) for x, y, z in RIGHT_ARM_AXES)


def _inertial(mass: float, pos: np.ndarray, diag: np.ndarray) -> str:
    return f'<inertial pos="{_fmt(pos)}" mass="{mass:.10g}" diaginertia="{_fmt(diag)}"/>'


def _link_inertial(link: ExoLink, length: float, lateral_sign: float) -> str:
    pos = np.array([0.0, lateral_sign * link.lateral, -link.com_fraction * length])
    r_t = max(link.radius_of_gyration * length, 0.02)
    diag = link.mass * np.array([r_t**2, r_t**2, link.axial_radius**2])
    return _inertial(link.mass, pos, diag)


def _segment_body(name: str, subject: Subject, *, neutral_forearm: bool, rgba: str) -> str:
    """A welded child body carrying one de Leva segment and its visual capsule."""
    seg = subject.segment(name)
    sag, trans, long_ = seg.moments
    # Axes at the zero posture: the upper arm's anatomical antero-posterior axis is x; the
    # forearm and hand in the neutral forearm posture are turned 90 deg from the anatomical
    # (supinated) posture, so their antero-posterior axis is y.
    diag = np.array([trans, sag, long_]) if neutral_forearm else np.array([sag, trans, long_])
    radius = {"upper_arm": 0.045, "forearm": 0.035, "hand": 0.03}[name]
    tip = -seg.length if name != "hand" else -seg.length * 1.6
    return (
        f'<body name="{name}">'
        + _inertial(seg.mass, np.array([0.0, 0.0, -seg.com_distance]), diag)
        + f'<geom name="{name}_skin" type="capsule" fromto="0 0 0 0 0 {tip:.6g}" '
        f'size="{radius}" rgba="{rgba}" mass="0" group="1"/>' + "</body>"
    )


def build_mjcf(model: ExoModel, *, mode: str = "pneumatic") -> str:
    """The MJCF XML of the exoskeleton with the subject's arm.

    Args:
        model: the model definition.
        mode: ``"pneumatic"`` (the robot's drives) or ``"servo"`` (ideal position + velocity
            servos of unlimited torque, for comparison).

    Returns:
        The MJCF document as a string (angles in radians).

    Raises:
        InputError: unknown mode.
    """
    if mode not in MODES:
        raise InputError(f"unknown mode {mode!r}; valid: {MODES}", field="mode", value=mode)
    subj = model.arm
    side_sign = -1.0 if subj.side == "R" else 1.0  # +y is the subject's left
    lateral = side_sign  # the exoskeleton sits lateral of the arm
    axes = joint_axes(subj.side)
    rom = model.rom
    lu, lf = subj.upper_arm_length, subj.forearm_length
    shoulder = np.array([0.0, side_sign * SHOULDER_HALF_WIDTH, SHOULDER_HEIGHT])
    links = model.links.as_tuple()

    def joint(j: int) -> str:
        drive = model.drives[j]
        return (
            f'<joint name="{JOINT_NAMES[j]}" type="hinge" axis="{_fmt(axes[j])}" '
            f'ref="{ZERO_OFFSETS[j]:.17g}" '
            f'range="{rom.q_min[j]:.9g} {rom.q_max[j]:.9g}" limited="true" '
            f'damping="{JOINT_DAMPING[j]:.6g}" frictionloss="{drive.cylinder.seal_friction:.6g}" '
            f'armature="{drive.cylinder.rotor_inertia:.6g}"/>'
        )

    exo_rgba = "0.55 0.6 0.68 1"
    cyl_rgba = "0.2 0.35 0.7 1"
    y_lat = lateral * EXO_LATERAL_OFFSET
    body = [
        f'<body name="exo_base" pos="{_fmt(shoulder)}">',
        f'<geom name="j1_housing" type="cylinder" pos="0 0 0.16" size="0.045 0.03" '
        f'rgba="{cyl_rgba}" group="2"/>',
        f'<geom name="base_arm" type="capsule" fromto="0 0 0.16 -0.18 0 0.16" size="0.02" '
        f'rgba="{exo_rgba}" group="2"/>',
        '<body name="link1_shoulder_bracket">',
        joint(0),
        _link_inertial(links[0], 1.0, lateral),
        f'<geom name="bracket" type="capsule" fromto="0 0 0.16 0 {lateral * 0.1:.6g} 0.16" '
        f'size="0.018" rgba="{exo_rgba}" group="2"/>',
        f'<geom name="bracket_drop" type="capsule" fromto="0 {lateral * 0.1:.6g} 0.16 '
        f'0 {lateral * 0.1:.6g} 0" size="0.018" rgba="{exo_rgba}" group="2"/>',
        f'<geom name="j2_housing" type="cylinder" pos="0 {lateral * 0.1:.6g} 0" '
        f'zaxis="0 1 0" size="0.055 0.03" rgba="{cyl_rgba}" group="2"/>',
        '<body name="link2_upper_arm">',
        joint(1),
        _link_inertial(links[1], lu, lateral),
        f'<geom name="upper_bar" type="capsule" fromto="0 {y_lat:.6g} 0 0 {y_lat:.6g} {-lu:.10g}" '
        f'size="0.015" rgba="{exo_rgba}" group="2"/>',
        f'<geom name="j3_housing" type="cylinder" pos="0 {y_lat:.6g} {-lu:.10g}" zaxis="0 1 0" '
        f'size="0.045 0.025" rgba="{cyl_rgba}" group="2"/>',
        '<geom name="shoulder_skin" type="sphere" size="0.05" rgba="0.85 0.7 0.6 1" '
        'mass="0" group="1"/>',
        _segment_body("upper_arm", subj, neutral_forearm=False, rgba="0.85 0.7 0.6 1"),
        f'<body name="link3_forearm" pos="0 0 {-lu:.10g}">',
        joint(2),
        _link_inertial(links[2], lf, lateral),
        f'<geom name="fore_bar" type="capsule" fromto="0 {y_lat:.6g} 0 0 {y_lat:.6g} '
        f'{-0.8 * lf:.6g}" size="0.013" rgba="{exo_rgba}" group="2"/>',
        f'<geom name="j4_ring" type="cylinder" pos="0 0 {-0.55 * lf:.6g}" size="0.055 0.015" '
        f'rgba="{cyl_rgba}" group="2"/>',
        '<body name="link4_forearm_ring">',
        joint(3),
        _link_inertial(links[3], lf, lateral),
        f'<geom name="grip" type="capsule" fromto="0.04 0 {-lf - 0.03:.6g} -0.04 0 '
        f'{-lf - 0.03:.6g}" size="0.012" rgba="0.15 0.15 0.15 1" group="2"/>',
        _segment_body("forearm", subj, neutral_forearm=True, rgba="0.88 0.73 0.62 1"),
        f'<body name="hand_mount" pos="0 0 {-lf:.10g}">',
        _segment_body("hand", subj, neutral_forearm=True, rgba="0.9 0.75 0.64 1"),
        f'<site name="hand_tip" pos="0 0 {-subj.hand_length:.10g}" size="0.01"/>',
        "</body></body></body></body></body></body>",
    ]
    actuators = _actuators(model, mode)
    trunk_y = 0.0
    scene = [
        '<light name="key" pos="1.2 -1.0 2.6" dir="-0.4 0.35 -1" diffuse="0.8 0.8 0.8"/>',
        '<light name="fill" pos="-1 1 2.5" dir="0.3 -0.3 -1" diffuse="0.35 0.35 0.35"/>',
        '<geom name="floor" type="plane" size="2 2 0.05" rgba="0.92 0.92 0.9 1"/>',
        f'<geom name="trunk" type="capsule" fromto="0 {trunk_y} 0.62 0 {trunk_y} 1.02" '
        'size="0.15" rgba="0.55 0.65 0.75 1" group="1"/>',
        '<geom name="head" type="sphere" pos="0 0 1.32" size="0.1" rgba="0.85 0.7 0.6 1" '
        'group="1"/>',
        '<geom name="seat" type="box" pos="-0.05 0 0.45" size="0.22 0.22 0.03" '
        'rgba="0.4 0.3 0.25 1" group="1"/>',
        '<geom name="table" type="box" pos="0.47 0 0.64" size="0.25 0.45 0.02" '
        'rgba="0.75 0.6 0.45 1" group="1"/>',
        f'<geom name="exo_post" type="capsule" fromto="-0.18 {shoulder[1]:.6g} 0.5 -0.18 '
        f'{shoulder[1]:.6g} {SHOULDER_HEIGHT + 0.16:.6g}" size="0.03" rgba="{exo_rgba}" '
        'group="2"/>',
    ]
    return "\n".join(
        [
            f'<mujoco model="{model.name}_{mode}">',
            '<compiler angle="radian" autolimits="true" inertiafromgeom="false"/>',
            f'<option timestep="{model.timestep:.9g}" integrator="implicitfast">',
            '<flag contact="disable"/>',
            "</option>",
            '<visual><global offwidth="1280" offheight="960"/><quality shadowsize="2048"/>'
            '<headlight ambient="0.35 0.35 0.35" diffuse="0.4 0.4 0.4"/></visual>',
            '<asset><texture name="sky" type="skybox" builtin="gradient" rgb1="1 1 1" '
            'rgb2="0.78 0.84 0.9" width="64" height="64"/></asset>',
            '<default><geom contype="0" conaffinity="0"/></default>',
            "<worldbody>",
            *scene,
            *body,
            "</worldbody>",
            "<actuator>",
            *actuators,
            "</actuator>",
            "</mujoco>",
            "",
        ]
    )


def _actuators(model: ExoModel, mode: str) -> list[str]:
    if mode == "pneumatic":
        return [d.mjcf_actuator(JOINT_NAMES[j]) for j, d in enumerate(model.drives)]
    kp, kv = servo_gains(model)
    out = []
    for j, name in enumerate(JOINT_NAMES):
        out.append(f'<position name="servo_q_{name}" joint="{name}" kp="{kp[j]:.17g}"/>')
        out.append(f'<velocity name="servo_qd_{name}" joint="{name}" kv="{kv[j]:.17g}"/>')
    return out


def servo_gains(
    model: ExoModel, mj_model: mujoco.MjModel | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness kp [N m/rad] and damping kv [N m s/rad] of the ideal servos, each shape (4,).

    ``kp = I w^2``, ``kv = 2 I w`` (critically damped), ``w = 2 pi servo_bandwidth``, ``I`` the
    nominal joint-space inertia (:func:`nominal_inertia`; ``mj_model`` reuses a compiled model).
    """
    inertia = nominal_inertia(model, mj_model)
    w = 2 * np.pi * model.servo_bandwidth
    return inertia * w**2, 2.0 * inertia * w


def nominal_posture(model: ExoModel) -> np.ndarray:
    """The posture at which gains are designed [rad], shape (4,): mid range of motion."""
    return 0.5 * (model.rom.q_min + model.rom.q_max)


def nominal_inertia(model: ExoModel, mj_model: mujoco.MjModel | None = None) -> np.ndarray:
    """Diagonal of the joint-space inertia matrix at :func:`nominal_posture` [kg m^2], shape (4,).

    Args:
        model: the model definition.
        mj_model: the compiled model to use (either mode); None compiles the pneumatic one.
    """
    m = mj_model or mujoco.MjModel.from_xml_string(build_mjcf(model, mode="pneumatic"))
    d = mujoco.MjData(m)
    d.qpos[:] = nominal_posture(model)
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    return np.diag(full).copy()


def write_mjcf(
    model: ExoModel, folder: str | Path, *, mode: str = "pneumatic", filename: str | None = None
) -> Path:
    """Write the model's MJCF into ``folder`` (created if needed) and return its path.

    Args:
        model: the model definition.
        folder: the run folder.
        mode: ``"pneumatic"`` or ``"servo"``.
        filename: file name; default ``<model name>_<mode>.xml``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / (filename or f"{model.name}_{mode}.xml")
    path.write_text(build_mjcf(model, mode=mode), encoding="utf-8")
    return path
