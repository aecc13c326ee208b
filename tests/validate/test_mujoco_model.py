"""The MuJoCo exoskeleton model: it loads, matches the profile and the subject, and its drives
behave as documented (docs/validation.md)."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest
from numpy.testing import assert_allclose

from trajbench.errors import InputError
from trajbench.robot import load_profile
from trajbench.types import JOINT_NAMES
from trajbench.validate.actuators import DEFAULT_DRIVES, SUPPLY_PRESSURE, valve_opening
from trajbench.validate.anthropometry import (
    DE_LEVA,
    Subject,
    subject_for_trial,
    subject_from_adlinfo,
)
from trajbench.validate.mujoco_model import (
    ZERO_OFFSETS,
    ExoModel,
    build_mjcf,
    nominal_inertia,
    write_mjcf,
)

GEOM_TOL = 1e-9
"""Absolute tolerance [m, kg, rad] for values copied from the profile or subject into the MJCF."""

LAG_RTOL = 1e-6
"""Relative tolerance of MuJoCo's exact first-order filter against the closed form."""


@pytest.fixture(scope="module")
def exo() -> ExoModel:
    return ExoModel()


@pytest.fixture(scope="module")
def mj(exo: ExoModel) -> mujoco.MjModel:
    return exo.compile()


def _body_pos(m: mujoco.MjModel, name: str) -> np.ndarray:
    return m.body(name).pos.copy()


def test_model_joints_match_profile(mj: mujoco.MjModel) -> None:
    profile = load_profile()
    names = [mj.joint(i).name for i in range(mj.njnt)]
    assert names == list(JOINT_NAMES)
    assert mj.nq == mj.nv == mj.nu == mj.na == 4
    assert_allclose(mj.jnt_range[:, 0], profile.limits.q_min, atol=GEOM_TOL, err_msg="q_min")
    assert_allclose(mj.jnt_range[:, 1], profile.limits.q_max, atol=GEOM_TOL, err_msg="q_max")
    assert mj.jnt_limited.all()
    assert mj.opt.timestep == pytest.approx(0.001)


def test_default_segments_follow_profile_and_de_leva(mj: mujoco.MjModel) -> None:
    arm = load_profile().arm
    assert_allclose(
        _body_pos(mj, "link3_forearm"), [0, 0, -arm.upper_arm_length], atol=GEOM_TOL,
        err_msg="elbow below the shoulder by the upper-arm length",
    )  # fmt: skip
    assert_allclose(
        _body_pos(mj, "hand_mount"), [0, 0, -arm.forearm_length], atol=GEOM_TOL,
        err_msg="wrist below the elbow by the forearm length",
    )  # fmt: skip
    male = DE_LEVA["M"]
    # Known answers: de Leva (1996) male mass fractions x the profile's 73 kg.
    assert mj.body("upper_arm").mass[0] == pytest.approx(0.0271 * 73.0)
    assert mj.body("forearm").mass[0] == pytest.approx(0.0162 * 73.0)
    assert mj.body("hand").mass[0] == pytest.approx(male["hand"].mass * arm.body_mass)
    assert_allclose(
        mj.body("upper_arm").ipos, [0, 0, -0.5772 * arm.upper_arm_length], atol=GEOM_TOL,
        err_msg="upper-arm CoM at 57.72 % from the shoulder",
    )  # fmt: skip
    r_long = 0.158 * arm.upper_arm_length
    assert mj.body("upper_arm").inertia[2] == pytest.approx(0.0271 * 73.0 * r_long**2)


def test_subject_from_adlinfo(shared_data) -> None:
    subject = subject_from_adlinfo(shared_data / "ue_adl" / "ADLinfo.xlsx", "ADL001", side="R")
    # ADLinfo.xlsx row ADL001: F, 96 kg, RUA 325 mm, RLA 255 mm.
    assert (subject.sex, subject.body_mass) == ("F", 96.0)
    assert subject.upper_arm_length == pytest.approx(0.325)
    assert subject.forearm_length == pytest.approx(0.255)
    m = ExoModel(subject=subject).compile()
    assert_allclose(_body_pos(m, "link3_forearm"), [0, 0, -0.325], atol=GEOM_TOL, err_msg="RUA")
    assert_allclose(_body_pos(m, "hand_mount"), [0, 0, -0.255], atol=GEOM_TOL, err_msg="RLA")
    assert m.body("upper_arm").mass[0] == pytest.approx(0.0255 * 96.0)  # female table


def test_adlinfo_bad_subject_names_file_and_id(shared_data) -> None:
    path = shared_data / "ue_adl" / "ADLinfo.xlsx"
    with pytest.raises(InputError, match="ADL999"):
        subject_from_adlinfo(path, "ADL999")
    # ADL017 is in the sheet but has no measurements.
    with pytest.raises(InputError, match="Weight"):
        subject_from_adlinfo(path, "ADL017")


def test_subject_for_trial_finds_the_table_or_falls_back(shared_data, tmp_path) -> None:
    arm = load_profile().arm
    trial = shared_data / "ue_adl" / "ADL003" / "ADL003DL2angles.csv"
    subject = subject_for_trial(trial, "ADL003", side="L", arm=arm)
    # ADLinfo.xlsx row ADL003: M, 100 kg, LUA 310 mm, LLA 260 mm.
    assert (subject.sex, subject.body_mass, subject.side) == ("M", 100.0, "L")
    assert (subject.upper_arm_length, subject.forearm_length) == pytest.approx((0.31, 0.26))
    fallback = subject_for_trial(tmp_path / "trial.csv", "ADL003", side="R", arm=arm)
    assert fallback.source == "profile defaults"
    assert fallback.upper_arm_length == arm.upper_arm_length


def test_subject_rejects_implausible_values() -> None:
    with pytest.raises(InputError, match="forearm_length"):
        Subject(sex="M", body_mass=70, upper_arm_length=0.3, forearm_length=2.5, hand_length=0.08)
    with pytest.raises(InputError, match="sex"):
        Subject(sex="X", body_mass=70, upper_arm_length=0.3, forearm_length=0.25, hand_length=0.08)


def test_joint_signs_move_the_hand_as_documented(mj: mujoco.MjModel) -> None:
    """UE-ADL signs (docs/data.md): J2 flexion positive with the arm hanging at -37 deg, J3
    flexion positive, J1 horizontal adduction positive (right arm: towards +y), J4 supination
    positive (the thumb turns laterally)."""
    d = mujoco.MjData(mj)
    hang = np.rad2deg(ZERO_OFFSETS[1])

    def hand(q: list[float]) -> np.ndarray:
        d.qpos[:] = np.deg2rad(q)
        mujoco.mj_kinematics(mj, d)
        return d.site("hand_tip").xpos - d.body("exo_base").xpos

    assert hang == pytest.approx(-37.0)
    rest = hand([0, hang, 0, 0])
    assert rest[2] < -0.5 and abs(rest[0]) < 1e-9  # hanging straight down
    flexed = hand([0, hang + 90, 0, 0])
    assert flexed[0] > 0.5 and abs(flexed[2]) < 1e-9  # arm horizontal, pointing forward
    elbow = hand([0, hang, 90, 0])
    assert elbow[0] > 0.2  # forearm points forward
    adducted = hand([30, hang + 90, 0, 0])
    assert adducted[1] > 0.25  # right arm swings towards the midline
    d.qpos[:] = np.deg2rad([0, hang, 90, 90])
    mujoco.mj_kinematics(mj, d)
    # Forearm forward; the thumb (body +x in the reference posture, up with the elbow at 90 deg)
    # turns laterally (-y for a right arm) with 90 deg of supination.
    thumb = d.body("link4_forearm_ring").xmat.reshape(3, 3) @ np.array([1.0, 0.0, 0.0])
    assert thumb[1] < -0.99


def test_left_arm_mirrors_the_right() -> None:
    right = ExoModel()
    left = ExoModel(subject=replace(right.arm, side="L"))
    mr, ml = right.compile(), left.compile()
    dr, dl = mujoco.MjData(mr), mujoco.MjData(ml)
    q = np.deg2rad([20, 10, 70, 30])
    for m, d in ((mr, dr), (ml, dl)):
        d.qpos[:] = q
        mujoco.mj_inverse(m, d)
    assert_allclose(
        dl.qfrc_inverse, dr.qfrc_inverse, atol=1e-9,
        err_msg="same anatomical posture: same gravity torques on both arms",
    )  # fmt: skip
    hand_r, hand_l = dr.site("hand_tip").xpos, dl.site("hand_tip").xpos
    assert_allclose(hand_l, hand_r * [1, -1, 1], atol=1e-9, err_msg="mirror image in y")


def test_write_mjcf_round_trips(tmp_path, exo: ExoModel) -> None:
    path = write_mjcf(exo, tmp_path / "run")
    assert path.read_text(encoding="utf-8") == build_mjcf(exo)
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.nu == 4
    servo = write_mjcf(exo, tmp_path / "run", mode="servo")
    assert servo != path and mujoco.MjModel.from_xml_path(str(servo)).nu == 8
    with pytest.raises(InputError, match="mode"):
        build_mjcf(exo, mode="hydraulic")


def test_nominal_inertia_is_positive_and_uses_the_arm(exo: ExoModel) -> None:
    heavy = ExoModel(subject=replace(exo.arm, body_mass=120.0))
    light, big = nominal_inertia(exo), nominal_inertia(heavy)
    assert (light > 0).all()
    assert (big[:3] > light[:3]).all()


def test_valve_deadband_known_values() -> None:
    assert valve_opening(0.03, 0.05) == 0.0
    assert valve_opening(-0.05, 0.05) == 0.0
    assert valve_opening(1.0, 0.05) == pytest.approx(1.0)
    assert valve_opening(0.525, 0.05) == pytest.approx(0.5)
    assert valve_opening(-0.525, 0.05) == pytest.approx(-0.5)


def test_drive_torque_limit_is_area_arm_pressure() -> None:
    j2 = DEFAULT_DRIVES[1]
    assert j2.torque_limit == pytest.approx(2.0e-3 * 0.030 * SUPPLY_PRESSURE)  # 36 N m
    assert j2.flow_damping == pytest.approx(2 * (2.0e-3 * 0.030) ** 2 / 1.6e-9)


def test_pressure_lag_and_torque_in_mujoco(exo: ExoModel, mj: mujoco.MjModel) -> None:
    """A valve step: MuJoCo's activation follows 1 - exp(-t / tau_p); the torque is
    T_max * act - c_q * qd, and never more than T_max from pressure."""
    d = mujoco.MjData(mj)
    d.qpos[:] = np.deg2rad([0, 0, 60, 0])
    mujoco.mj_forward(mj, d)
    opening = 0.5
    d.ctrl[:] = opening
    tau = exo.drives[0].valve.time_constant
    n = 50
    for _ in range(n):
        mujoco.mj_step(mj, d)
    t = n * mj.opt.timestep
    assert_allclose(
        d.act, opening * (1 - np.exp(-t / tau)), rtol=LAG_RTOL, err_msg="first-order pressure lag"
    )
    mujoco.mj_forward(mj, d)
    c_q = np.array([drive.flow_damping for drive in exo.drives])
    assert_allclose(
        d.actuator_force, exo.torque_limits * d.act - c_q * d.qvel, rtol=1e-9, atol=1e-12,
        err_msg="torque = A r p_s * (dp / p_s) - c_q * qd",
    )  # fmt: skip
    d.ctrl[:] = 1.0
    for _ in range(1000):
        mujoco.mj_step(mj, d)
    assert (np.abs(d.act) <= 1.0).all()


def test_model_rejects_bad_settings() -> None:
    with pytest.raises(InputError, match="drives"):
        ExoModel(drives=DEFAULT_DRIVES[:3])
    with pytest.raises(InputError, match="timestep"):
        ExoModel(timestep=0.05)
