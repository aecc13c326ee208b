"""A musculoskeletal replay of a plan on MyoSuite's myoArm (``myo-sim``, MoBL-ARMS).

The plan's four joints are mapped onto myoArm's humerothoracic angles (:func:`myo_angles`): the
exoskeleton's J1 (a vertical axis turning the plane in which J2 raises the arm) and J2 become the
plane of elevation ``elv_angle_r`` and the elevation ``shoulder_elv_r``; J1 also turns the upper
arm about its long axis, which myoArm calls ``shoulder_rot_r`` (derived, not fixed: the
exoskeleton has no humeral rotation joint, so the elbow axis stays normal to the plane of
elevation); J3 is ``elbow_flexion_r`` and J4 (supination positive) is minus ``pro_sup_r``
(pronation positive). The shoulder girdle's eleven coupled joints are set by the model's own
equality constraints (polynomials of ``shoulder_elv_r`` and ``elv_angle_r``), their velocities
and accelerations by the chain rule. The model is scaled to the subject's upper-arm and forearm
lengths, its segment masses set to de Leva's; a left arm's plan is played on the right model
(the angles are anatomical, the same for both arms).

:func:`myo_replay` then reads, at every plan sample, the muscle-tendon lengths and their
velocities (the tendon Jacobian times the joint velocities), and the joint torques of inverse
dynamics (``mj_inverse``) in the plan's own joint coordinates. A posture outside myoArm's joint
ranges is reported (joint, value, range), never clipped. Equations, the comfortable ranges and
their sources: ``docs/validation.md`` §9.
"""

from __future__ import annotations

import contextlib
import functools
import math
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pandas as pd
from numpy.typing import NDArray

from trajbench.errors import InputError, MissingDependencyError
from trajbench.metrics.catalogue import (
    MYO_ELBOW_FLEXORS,
    MYO_MUSCLE_GROUPS,
    MYO_SHOULDER_MUSCLES,
    MetricRow,
)
from trajbench.robot import ArmDefaults
from trajbench.store import ResultsStore
from trajbench.types import N_JOINTS, Trajectory
from trajbench.validate.anthropometry import Subject
from trajbench.validate.mujoco_model import ZERO_OFFSETS

MYO_SIM_VERSION = "0.2.3"
"""The ``myo-sim`` release the replay is written for (its files were restructured in 2026-05)."""
MODEL_NAME = "myoarm"
"""The ``myo_sim.load_spec`` name of the right-arm model (torso scaffold and right arm)."""
METRIC_PREFIX = "myo_"
"""Prefix of every metric of the musculoskeletal replay."""

PLANE, ELEVATION, ROTATION, ELBOW, PRONATION = (
    "elv_angle_r",
    "shoulder_elv_r",
    "shoulder_rot_r",
    "elbow_flexion_r",
    "pro_sup_r",
)
MYO_JOINTS: tuple[str, ...] = (PLANE, ELEVATION, ROTATION, ELBOW, PRONATION)
"""myoArm's joints the plan sets; every other joint follows them (girdle) or stays at 0."""
PLAN_JOINT_OF: dict[str, int] = {PLANE: 0, ELEVATION: 1, ROTATION: 0, ELBOW: 2, PRONATION: 3}
"""The plan joint (0-based) each myoArm joint is reported under."""

HANGING_FLEXION = ZERO_OFFSETS[1]
"""J2 with the upper arm hanging vertically [rad] (``docs/validation.md`` §1)."""
SAGITTAL_PLANE = math.pi / 2
"""myoArm's plane of elevation for flexion in the sagittal plane (0 is abduction) [rad]."""

ELBOW_FLEXORS = MYO_ELBOW_FLEXORS
SHOULDER_MUSCLES = MYO_SHOULDER_MUSCLES
MUSCLE_GROUPS = MYO_MUSCLE_GROUPS
MUSCLES: tuple[str, ...] = (*ELBOW_FLEXORS, *SHOULDER_MUSCLES)
"""Every muscle the replay reads (the catalogue's ``MYO_*`` names, elbow flexors first)."""
STORED_SERIES_MUSCLES = ELBOW_FLEXORS
"""Muscles whose length series the store keeps (every muscle's summary is stored as metrics)."""

COMFORT_RANGES: dict[str, tuple[float, float]] = {
    ELEVATION: (0.0, math.radians(60.0)),
    ELBOW: (math.radians(60.0), math.radians(100.0)),
    PRONATION: (math.radians(-45.0), math.radians(45.0)),
}
"""Comfortable ranges [rad]: upper-arm elevation up to 60 deg (ISO 11226:2000), elbow flexion
60-100 deg (RULA, McAtamney & Corlett 1993), forearm rotation in the middle half of its range
(RULA's "mid-range of twist"). The plane of elevation and humeral rotation have none."""

DE_LEVA_SEGMENTS: dict[str, tuple[str, ...]] = {
    "upper_arm": ("humerus_r",),
    "forearm": ("ulna_r", "radius_r"),
}
"""myoArm bodies of each de Leva segment; the hand is every body below ``radius_r``."""
ELBOW_BODY, WRIST_BODY = "ulna_r", "lunate_r"


@dataclass(frozen=True)
class MyoArm:
    """myoArm compiled for one subject.

    Attributes:
        model: the compiled MuJoCo model (constraints and contacts disabled: the replay is
            kinematic, and the coupled joints are set exactly).
        subject: the subject it is scaled to (None: the model as published).
        scales: the upper-arm and forearm length factors applied (1, 1 unscaled).
        qpos_adr: per joint name, its qpos (= dof) address.
        couplings: (dependent joint, independent joint, polynomial coefficients c0..c4) of each
            equality constraint: q_dep = sum c_k q_ind^k.
        ranges: per joint name of :data:`MYO_JOINTS`, (low, high) [rad].
        muscle_tendons: per muscle of :data:`MUSCLES`, its tendon id.
    """

    model: mujoco.MjModel
    subject: Subject | None
    scales: tuple[float, float]
    qpos_adr: dict[str, int]
    couplings: tuple[tuple[str, str, tuple[float, ...]], ...]
    ranges: dict[str, tuple[float, float]]
    muscle_tendons: dict[str, int]


def require_myo_sim() -> Any:
    """The ``myo_sim`` module, checked before anything is planned or written.

    Raises:
        MissingDependencyError: it is not installed, or not at :data:`MYO_SIM_VERSION`.
    """
    try:
        import myo_sim
    except ImportError as exc:
        raise MissingDependencyError(
            f"the musculoskeletal replay needs myo-sim=={MYO_SIM_VERSION}: pip install "
            "'trajbench[myo]'"
        ) from exc
    if myo_sim.__version__ != MYO_SIM_VERSION:
        raise MissingDependencyError(
            f"myo-sim {myo_sim.__version__} is installed; the replay is written for "
            f"{MYO_SIM_VERSION} (pip install 'trajbench[myo]')"
        )
    return myo_sim


BENIGN_WARNING = "Attaching a spec with an empty prefix"
"""MuJoCo's warning when ``myo_sim`` attaches the arm to its torso (harmless: the model is not
saved); kept off stderr and out of ``MUJOCO_LOG.TXT``. Any other warning is passed on."""


@contextlib.contextmanager
def _quiet_attach() -> Iterator[None]:
    previous = mujoco.get_mju_user_warning()

    def handler(message: str) -> None:
        if BENIGN_WARNING not in message:
            warnings.warn(f"MuJoCo: {message}", stacklevel=2)

    mujoco.set_mju_user_warning(handler)
    try:
        with warnings.catch_warnings():  # and the Python warning myo_sim raises for it
            warnings.filterwarnings("ignore", message=f".*{BENIGN_WARNING}")
            yield
    finally:
        mujoco.set_mju_user_warning(previous)


def _spec() -> mujoco.MjSpec:
    myo_sim = require_myo_sim()
    with _quiet_attach():
        return myo_sim.load_spec(MODEL_NAME)


def _compile(spec: mujoco.MjSpec) -> mujoco.MjModel:
    with _quiet_attach():
        return spec.compile()


def _descendants(spec: mujoco.MjSpec, name: str) -> list[mujoco.MjsBody]:
    out, todo = [], list(spec.body(name).bodies)
    while todo:
        body = todo.pop()
        out.append(body)
        todo += list(body.bodies)
    return out


def _scale_body(body: mujoco.MjsBody, s: float) -> None:
    """Scale a body's contents (sites, geoms, joints, child positions, CoM) by ``s``."""
    for site in body.sites:
        site.pos = np.asarray(site.pos) * s
    for geom in body.geoms:
        geom.pos = np.asarray(geom.pos) * s
        geom.size = np.asarray(geom.size) * s
        if np.all(np.isfinite(geom.fromto)):
            geom.fromto = np.asarray(geom.fromto) * s
    for joint in body.joints:
        joint.pos = np.asarray(joint.pos) * s
    for child in body.bodies:
        child.pos = np.asarray(child.pos) * s
    body.ipos = np.asarray(body.ipos) * s


def _set_mass(bodies: list[mujoco.MjsBody], mass: float, s: float) -> None:
    """Give a group of bodies a total ``mass`` [kg] (shares kept), inertias scaled by the mass
    ratio and ``s`` squared."""
    total = sum(float(b.mass) for b in bodies)
    for body in bodies:
        ratio = mass / total
        body.mass = float(body.mass) * ratio
        body.inertia = np.asarray(body.inertia) * ratio * s**2


def segment_lengths(model: mujoco.MjModel) -> tuple[float, float]:
    """The model's upper-arm (shoulder to elbow joint centre) and forearm (elbow to wrist)
    lengths [m], from the body positions at the reference posture."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    pos = {n: data.xpos[model.body(n).id] for n in ("humerus_r", ELBOW_BODY, WRIST_BODY)}
    return (
        float(np.linalg.norm(pos[ELBOW_BODY] - pos["humerus_r"])),
        float(np.linalg.norm(pos[WRIST_BODY] - pos[ELBOW_BODY])),
    )


@functools.lru_cache(maxsize=1)
def _published_lengths() -> tuple[float, float]:
    return segment_lengths(_compile(_spec()))


@functools.lru_cache(maxsize=32)
def load_myoarm(subject: Subject | None = None) -> MyoArm:
    """The myoArm model scaled to a subject (cached per subject: compiling takes about 2 s).

    The humerus is scaled by the subject's upper arm over myoArm's (0.291 m), the forearm and
    hand by the forearm over myoArm's (0.258 m): positions of sites (muscle path points), wrap
    geoms (positions and sizes), joints and child bodies. Segment masses become de Leva's for the
    subject (shares between bodies kept), inertias scaled by the mass ratio and the length
    factor squared. Muscle force parameters are left as published (the replay reads geometry).

    Args:
        subject: the subject; None for the model as published.

    Raises:
        MissingDependencyError: ``myo-sim`` is not installed at the pinned version.
    """
    spec = _spec()
    scales = (1.0, 1.0)
    if subject is not None:
        upper, fore = _published_lengths()
        scales = (subject.upper_arm_length / upper, subject.forearm_length / fore)
        groups = {
            "upper_arm": [spec.body(n) for n in DE_LEVA_SEGMENTS["upper_arm"]],
            "forearm": [spec.body(n) for n in DE_LEVA_SEGMENTS["forearm"]],
            "hand": _descendants(spec, "radius_r"),
        }
        for name, bodies in groups.items():
            s = scales[0] if name == "upper_arm" else scales[1]
            for body in bodies:
                _scale_body(body, s)
            _set_mass(bodies, subject.segment(name).mass, s)
    model = _compile(spec)
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    names = [model.joint(j).name for j in range(model.njnt)]
    adr = {n: int(model.jnt_qposadr[j]) for j, n in enumerate(names)}
    couplings = []
    for e in range(model.neq):
        if model.eq_type[e] != mujoco.mjtEq.mjEQ_JOINT:
            continue
        dep, ind = names[model.eq_obj1id[e]], names[model.eq_obj2id[e]]
        couplings.append((dep, ind, tuple(float(c) for c in model.eq_data[e][:5])))
    ranges = {n: (float(model.joint(n).range[0]), float(model.joint(n).range[1]))
              for n in MYO_JOINTS}  # fmt: skip
    tendons = {m: int(model.actuator(m).trnid[0]) for m in MUSCLES}
    return MyoArm(model, subject, scales, adr, tuple(couplings), ranges, tendons)


def myo_angles(q: NDArray) -> tuple[NDArray, NDArray]:
    """The mapped joints' angles on myoArm, and their Jacobian with respect to the plan's.

    With e = J2 - :data:`HANGING_FLEXION` the humeral elevation in the plane set by J1: for
    e >= 0 (flexion) the plane of elevation is pi/2 + J1, the elevation e; for e < 0 (the arm
    behind the trunk) the same posture is the plane J1 - pi/2 and the elevation -e (the other
    solution of the Y-X-Y sequence). Humeral rotation is J1 in both, elbow flexion J3, and
    ``pro_sup_r`` (pronation positive) is -J4.

    Args:
        q: the plan's joint angles [rad], shape (N, 4).

    Returns:
        Angles of :data:`MYO_JOINTS` [rad], shape (N, 5), and d(angles)/dq, shape (N, 5, 4).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    e = q[:, 1] - HANGING_FLEXION
    sign = np.where(e >= 0.0, 1.0, -1.0)
    angles = np.stack(
        [q[:, 0] + sign * SAGITTAL_PLANE, sign * e, q[:, 0], q[:, 2], -q[:, 3]], axis=1
    )
    jac = np.zeros((len(q), len(MYO_JOINTS), N_JOINTS))
    jac[:, 0, 0] = 1.0
    jac[:, 1, 1] = sign
    jac[:, 2, 0] = 1.0
    jac[:, 3, 2] = 1.0
    jac[:, 4, 3] = -1.0
    return angles, jac


@dataclass(frozen=True)
class RangeViolation:
    """A mapped posture outside one of myoArm's joint ranges.

    Attributes:
        joint: the myoArm joint.
        value: the value farthest outside [rad].
        low: the range's low end [rad]; ``high``: its high end.
        time: the time spent outside [s].
        first: the time it first left the range [s].
    """

    joint: str
    value: float
    low: float
    high: float
    time: float
    first: float

    def describe(self) -> str:
        """``elv_angle_r -106.2 deg outside [-95.0, 130.0] deg for 0.42 s from t = 0.00 s``."""
        return (
            f"{self.joint} {math.degrees(self.value):.1f} deg outside "
            f"[{math.degrees(self.low):.1f}, {math.degrees(self.high):.1f}] deg for "
            f"{self.time:.2f} s from t = {self.first:.2f} s"
        )


def range_violations(angles: NDArray, arm: MyoArm, dt: float) -> tuple[RangeViolation, ...]:
    """Each mapped joint whose angles leave myoArm's range (nothing is clipped).

    Args:
        angles: angles of :data:`MYO_JOINTS` [rad], shape (N, 5).
        arm: the model (its ranges).
        dt: sample period [s].
    """
    out = []
    for k, name in enumerate(MYO_JOINTS):
        low, high = arm.ranges[name]
        outside = (angles[:, k] < low - 1e-9) | (angles[:, k] > high + 1e-9)
        if outside.any():
            beyond = np.maximum(low - angles[:, k], angles[:, k] - high)
            worst = float(angles[int(np.argmax(beyond)), k])
            time, first = float(outside.sum() * dt), float(np.argmax(outside) * dt)
            out.append(RangeViolation(name, worst, low, high, time, first))
    return tuple(out)


def full_state(
    arm: MyoArm, q: NDArray, qd: NDArray, qdd: NDArray
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """The model's qpos, qvel and qacc along a plan, and the Jacobian d(qpos)/d(plan q).

    The coupled joints follow their equality constraints q_dep = P(q_ind): velocity
    P'(q_ind) qd_ind, acceleration P''(q_ind) qd_ind^2 + P'(q_ind) qdd_ind. Joints the plan
    does not move (wrist, fingers) stay at 0.

    Args:
        arm: the model.
        q: the plan's angles [rad], shape (N, 4).
        qd: their velocities [rad/s], shape (N, 4).
        qdd: their accelerations [rad/s^2], shape (N, 4).

    Returns:
        qpos, qvel, qacc, each shape (N, nv), and the Jacobian, shape (N, nv, 4).
    """
    angles, jac = myo_angles(q)
    n, nv = len(angles), arm.model.nv
    pos, vel, acc = np.zeros((n, nv)), np.zeros((n, nv)), np.zeros((n, nv))
    full_jac = np.zeros((n, nv, N_JOINTS))
    for k, name in enumerate(MYO_JOINTS):
        a = arm.qpos_adr[name]
        full_jac[:, a] = jac[:, k]
        pos[:, a] = angles[:, k]
        vel[:, a] = np.einsum("nj,nj->n", jac[:, k], qd)
        acc[:, a] = np.einsum("nj,nj->n", jac[:, k], qdd)  # the map is linear on each branch
    for dep, ind, c in arm.couplings:
        d, i = arm.qpos_adr[dep], arm.qpos_adr[ind]
        x = pos[:, i]
        p0 = np.polynomial.polynomial.polyval(x, c)
        p1 = np.polynomial.polynomial.polyval(x, np.polynomial.polynomial.polyder(c))
        p2 = np.polynomial.polynomial.polyval(x, np.polynomial.polynomial.polyder(c, 2))
        pos[:, d] = p0
        vel[:, d] = p1 * vel[:, i]
        acc[:, d] = p2 * vel[:, i] ** 2 + p1 * acc[:, i]
        full_jac[:, d] = p1[:, None] * full_jac[:, i]
    return pos, vel, acc, full_jac


def comfort_excess(angles: NDArray, dt: float) -> NDArray:
    """Time beyond the comfortable range (:data:`COMFORT_RANGES`) per plan joint [s], shape
    (4,), NaN for a joint without one; angles of :data:`MYO_JOINTS` [rad], shape (N, 5)."""
    out = np.full(N_JOINTS, np.nan)
    for name, (low, high) in COMFORT_RANGES.items():
        x = angles[:, MYO_JOINTS.index(name)]
        out[PLAN_JOINT_OF[name]] = float(((x < low) | (x > high)).sum() * dt)
    return out


@dataclass(frozen=True)
class MyoReplayResult:
    """What a plan does to the arm on myoArm.

    Attributes:
        planned: the plan replayed.
        angles: angles of :data:`MYO_JOINTS` [rad], shape (N, 5).
        lengths: muscle-tendon lengths of :data:`MUSCLES` [m], shape (N, 14).
        velocities: their rates of change [m/s] (positive: lengthening), shape (N, 14).
        torque: joint torques of inverse dynamics in the plan's joints [N m], shape (N, 4).
        violations: the joints that left myoArm's ranges.
        scales: the upper-arm and forearm length factors of the model.
    """

    planned: Trajectory
    angles: NDArray
    lengths: NDArray
    velocities: NDArray
    torque: NDArray
    violations: tuple[RangeViolation, ...] = ()
    scales: tuple[float, float] = (1.0, 1.0)

    @property
    def ok(self) -> bool:
        """True when every mapped posture is inside myoArm's ranges."""
        return not self.violations

    def muscle(self, name: str) -> tuple[NDArray, NDArray]:
        """(length [m], velocity [m/s]) of one muscle, each shape (N,)."""
        k = MUSCLES.index(name)
        return self.lengths[:, k], self.velocities[:, k]

    def stretch(self) -> tuple[NDArray, NDArray]:
        """Peak and RMS lengthening velocity of each muscle [m/s], each shape (14,): of the
        positive part of the velocity, RMS over the whole motion."""
        v = np.maximum(self.velocities, 0.0)
        return v.max(axis=0), np.sqrt(np.mean(v**2, axis=0))

    def rows(self) -> list[tuple[str, str, float]]:
        """Long-form rows ``(joint, name, value)``, names prefixed ``myo_`` (catalogue)."""
        p = METRIC_PREFIX
        peak, rms = self.stretch()
        out: list[tuple[str, str, float]] = []
        for k, m in enumerate(MUSCLES):
            out += [("all", f"{p}peak_stretch_vel_{m}", float(peak[k])),
                    ("all", f"{p}rms_stretch_vel_{m}", float(rms[k])),
                    ("all", f"{p}max_length_{m}", float(self.lengths[:, k].max()))]  # fmt: skip
        for group, members in MUSCLE_GROUPS.items():
            idx = [MUSCLES.index(m) for m in members]
            out += [("all", f"{p}peak_stretch_vel_{group}", float(peak[idx].max())),
                    ("all", f"{p}rms_stretch_vel_{group}",
                     float(np.sqrt(np.mean(rms[idx] ** 2))))]  # fmt: skip
        tau = np.abs(self.torque)
        rms_tau = np.sqrt(np.mean(tau**2, axis=0))
        for j in range(N_JOINTS):
            out += [(str(j + 1), f"{p}peak_torque", float(tau[:, j].max())),
                    (str(j + 1), f"{p}rms_torque", float(rms_tau[j]))]  # fmt: skip
        dt = self.planned.dt
        excess = comfort_excess(self.angles, dt)
        out += [(str(j + 1), f"{p}uncomfortable_time", float(excess[j]))
                for j in range(N_JOINTS) if np.isfinite(excess[j])]  # fmt: skip
        any_out = np.zeros(len(self.angles), dtype=bool)
        for name, (low, high) in COMFORT_RANGES.items():
            x = self.angles[:, MYO_JOINTS.index(name)]
            any_out |= (x < low) | (x > high)
        out.append(("all", f"{p}uncomfortable_time", float(any_out.sum() * dt)))
        outside = np.zeros(N_JOINTS)
        for v in self.violations:
            j = PLAN_JOINT_OF[v.joint]
            outside[j] = max(outside[j], v.time)
        out += [(str(j + 1), f"{p}outside_range_time", float(outside[j])) for j in range(N_JOINTS)]
        out.append(("all", f"{p}outside_range_time", float(outside.max())))
        out.append(("all", f"{p}ok", float(self.ok)))
        return out

    def series(self) -> dict[str, NDArray]:
        """Time series for the store, on the plan's grid: ``myo_torque`` [N m] (N, 4) and
        ``mtu_length_MUSCLE`` [m] (N,) of :data:`STORED_SERIES_MUSCLES`."""
        out: dict[str, NDArray] = {"myo_torque": self.torque}
        for m in STORED_SERIES_MUSCLES:
            out[f"mtu_length_{m}"] = self.muscle(m)[0]
        return out

    def metric_rows(self) -> list[MetricRow]:
        """:meth:`rows` as catalogue rows."""
        return [MetricRow(j, n, v) for j, n, v in self.rows()]


def myo_replay(trajectory: Trajectory, arm: MyoArm | None = None) -> MyoReplayResult:
    """Play a plan on myoArm: muscle-tendon lengths and velocities, and inverse dynamics.

    At every sample the model is posed (:func:`full_state`), ``mj_inverse`` gives the
    generalised force that produces the plan's accelerations (M qacc + bias - passive joint
    damping; muscles inactive, constraints off), and the plan joints' torques are its projection
    onto the plan's coordinates, tau = (d qpos / d q)^T qfrc_inverse (virtual work over the
    coupled joints). Muscle-tendon velocity is the tendon Jacobian times qvel.

    Args:
        trajectory: the plan (angles [rad], shape (N, 4), uniform dt [s]).
        arm: the model (default: myoArm as published).

    Raises:
        InputError: a plan with non-finite angles.
    """
    arm = arm or load_myoarm()
    q, qd, qdd = trajectory.q, trajectory.qd, trajectory.qdd
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))):
        raise InputError("the plan has non-finite angles or derivatives", field="q")
    pos, vel, acc, jac = full_state(arm, q, qd, qdd)
    model = arm.model
    data = mujoco.MjData(model)
    tendons = list(arm.muscle_tendons.values())
    n = len(pos)
    lengths = np.empty((n, len(tendons)))
    velocities = np.empty((n, len(tendons)))
    torque = np.empty((n, N_JOINTS))
    for i in range(n):
        data.qpos[:] = pos[i]
        data.qvel[:] = vel[i]
        data.qacc[:] = acc[i]
        mujoco.mj_inverse(model, data)
        lengths[i] = data.ten_length[tendons]
        velocities[i] = data.ten_velocity[tendons]
        torque[i] = jac[i].T @ data.qfrc_inverse
    angles = np.stack([pos[:, arm.qpos_adr[name]] for name in MYO_JOINTS], axis=1)
    violations = range_violations(angles, arm, trajectory.dt)
    return MyoReplayResult(trajectory, angles, lengths, velocities, torque, violations,
                           arm.scales)  # fmt: skip


SOURCE = "myoarm"
"""The store's source of the musculoskeletal replay's metrics (``myoarm:myo_*``)."""
RANGES_FILE = "myoarm_ranges.csv"
"""The file, in the results folder, listing every run whose mapped posture left myoArm's ranges."""


def range_notes(rows: list[tuple[int, str, str, RangeViolation]], runs: int) -> list[str]:
    """One line per myoArm joint that was left: how many runs, the worst value, the range.

    Args:
        rows: (run id, trial, planner, violation) of every violation.
        runs: the number of runs replayed.
    """
    notes = []
    for joint in MYO_JOINTS:
        mine = [r for r in rows if r[3].joint == joint]
        if not mine:
            continue
        worst = max(mine, key=lambda r: max(r[3].low - r[3].value, r[3].value - r[3].high))
        rid, trial, planner, v = worst
        n = len({r[0] for r in mine})
        notes.append(
            f"{joint} outside myoArm's [{math.degrees(v.low):.1f}, {math.degrees(v.high):.1f}] deg"
            f" in {n} of {runs} runs, not clipped (worst {math.degrees(v.value):.1f} deg: run"
            f" {rid}, {trial}, {planner}, for {v.time:.2f} s; every run in {RANGES_FILE})"
        )
    return notes


def validate_myoarm(
    store: ResultsStore,
    runs: pd.DataFrame,
    trials: pd.DataFrame,
    *,
    arm_defaults: ArmDefaults,
    folder: Path,
    progress: bool = True,
) -> tuple[int, list[str], list[Path]]:
    """Replay every stored plan of ``runs`` on myoArm and store the rows (source ``myoarm``).

    Called by :func:`trajbench.validate.results.validate_results` (``--validate myoarm``): one
    scaled model per subject and arm, metrics and series stored with
    :meth:`~trajbench.store.ResultsStore.add_execution`, the range violations written to
    :data:`RANGES_FILE` and summarised one line a joint.

    Args:
        store: the open results store.
        runs: the runs to replay (``id``, ``trial``, ``planner``).
        trials: the experiment's trials indexed by trial (``source``, ``subject``, ``side``).
        arm_defaults: the profile's default arm, for subjects without ``ADLinfo.xlsx``.
        folder: the results folder.
        progress: show a progress bar.

    Returns:
        (runs replayed, notes, files written).
    """
    from tqdm import tqdm

    from trajbench.tasks import series_rows
    from trajbench.validate.anthropometry import subject_for_trial

    done = 0
    violations: list[tuple[int, str, str, RangeViolation]] = []
    for run in tqdm(list(runs.itertuples()), desc="validate (myoarm)", unit="run",
                    disable=not progress, leave=False):  # fmt: skip
        stored = store.trajectory(int(run.id))
        if stored is None:
            continue
        trial = trials.loc[run.trial]
        subject = subject_for_trial(str(trial.source), str(trial.subject), side=str(trial.side),
                                    arm=arm_defaults)  # fmt: skip
        result = myo_replay(Trajectory(*stored), load_myoarm(subject))
        store.add_execution(int(run.id), SOURCE, result.metric_rows(),
                            series=series_rows(result.series(), result.planned.dt))  # fmt: skip
        violations += [(int(run.id), str(run.trial), str(run.planner), v)
                       for v in result.violations]  # fmt: skip
        done += 1
    replayed = [int(r) for r in runs["id"]]
    path = write_ranges(folder / RANGES_FILE, replayed, violations)
    return done, range_notes(violations, done), [path] if path else []


RANGE_COLUMNS = ("run", "trial", "planner", "joint", "worst_deg", "low_deg", "high_deg",
                 "time_s", "first_s")  # fmt: skip
"""Columns of :data:`RANGES_FILE` (angles in degrees, times in seconds)."""


def write_ranges(
    path: Path, replayed: list[int], violations: list[tuple[int, str, str, RangeViolation]]
) -> Path | None:
    """Write the range violations into ``path``, keeping the rows of runs not replayed now (a
    suite validates one experiment after another into one folder).

    Args:
        path: the CSV file.
        replayed: ids of the runs just replayed (their old rows are replaced).
        violations: (run id, trial, planner, violation) of the runs just replayed.

    Returns:
        The path, or None when it holds no violation (and was not written).
    """
    new = pd.DataFrame(
        [(rid, trial, planner, v.joint, math.degrees(v.value), math.degrees(v.low),
          math.degrees(v.high), v.time, v.first) for rid, trial, planner, v in violations],
        columns=list(RANGE_COLUMNS),
    )  # fmt: skip
    if path.is_file():
        old = pd.read_csv(path)
        new = pd.concat([old[~old["run"].isin(replayed)], new], ignore_index=True)
    if new.empty:
        path.unlink(missing_ok=True)
        return None
    new.sort_values(["run", "joint"]).to_csv(path, index=False)
    return path
