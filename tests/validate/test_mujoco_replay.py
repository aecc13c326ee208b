"""Replay of plans on the MuJoCo model: servo and pneumatic tracking, saturation, metric rows."""

from __future__ import annotations

import mujoco
import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from trajbench.errors import InputError
from trajbench.registry import make
from trajbench.robot import load_profile
from trajbench.types import Keypoints, Trajectory
from trajbench.validate.controller import sample_reference
from trajbench.validate.mujoco_model import ExoModel, nominal_inertia
from trajbench.validate.replay import replay

HOLD_TOL = 1e-9
"""Largest drift [rad] of a held posture with the inverse-dynamics feed-forward on."""

SLOW_PLAN_BOUND = np.deg2rad(0.5)
"""Pneumatic mode: the largest tracking error [rad] allowed on every joint of a slow plan."""

DRINKING_BOUND = np.deg2rad(1.0)
"""Pneumatic mode: the largest tracking error [rad] allowed on a UE-ADL drinking plan."""

SERVO_STEADY_RTOL = 0.02
"""Relative tolerance of the servo's steady-state sag against gravity / kp."""


@pytest.fixture(scope="module")
def exo() -> ExoModel:
    return ExoModel()


@pytest.fixture(scope="module")
def mj_pneumatic(exo: ExoModel) -> mujoco.MjModel:
    return exo.compile("pneumatic")


@pytest.fixture(scope="module")
def mj_servo(exo: ExoModel) -> mujoco.MjModel:
    return exo.compile("servo")


def _plan(t: np.ndarray, q: np.ndarray) -> Trajectory:
    result = make("quintic").plan(
        Keypoints(t, q), load_profile().limits, rng=np.random.default_rng(0)
    )
    assert result.trajectory is not None, result.message
    return result.trajectory


@pytest.fixture(scope="module")
def slow_plan() -> Trajectory:
    """A 6 s rest-to-rest motion of all four joints (15-50 deg), through 7 keypoints."""
    t = np.linspace(0.0, 6.0, 7)
    q0, amp = np.deg2rad([-10, -20, 40, 0]), np.deg2rad([15, 30, 50, 30])
    return _plan(t, q0 + amp * np.sin(np.pi * t / 6.0)[:, None] ** 2)


@pytest.fixture(scope="module")
def fast_plan() -> Trajectory:
    """Shoulder flexion from hanging (-37 deg) by 85 deg and back in 0.7 s: beyond the J2 drive's
    36 N m."""
    q = np.deg2rad([[0, -37, 20, 0], [0, 48, 20, 0], [0, -37, 20, 0]])
    return _plan(np.array([0.0, 0.35, 0.7]), q)


@pytest.fixture(scope="module")
def held() -> Trajectory:
    """2 s at 60 deg shoulder flexion from hanging (J2 = 23 deg), 90 deg elbow flexion (gravity
    loads J2 and J3)."""
    return Trajectory(0.01, np.tile(np.deg2rad([0.0, 23.0, 90.0, 0.0]), (201, 1)))


@pytest.mark.parametrize("mode", ["servo", "pneumatic"])
def test_posture_is_held_against_gravity(exo, held, mode, mj_servo, mj_pneumatic) -> None:
    m = mj_servo if mode == "servo" else mj_pneumatic
    result = replay(held, exo, mode=mode, mj_model=m)
    assert result.max_error.max() < HOLD_TOL
    # The drives carry the arm's weight: J2 holds about 15 N m (mj_inverse at that posture).
    assert 5.0 < abs(result.torque[-1, 1]) < exo.torque_limits[1]
    assert result.totals["saturated_time"] == 0.0


def test_servo_without_feedforward_sags_by_gravity_over_kp(exo, held, mj_servo) -> None:
    """Known answer: a pure position servo settles where kp * error = gravity torque."""
    result = replay(held, exo, mode="servo", feedforward=False, mj_model=mj_servo)
    d = mujoco.MjData(mj_servo)
    d.qpos[:] = held.q[0]
    mujoco.mj_inverse(mj_servo, d)
    kp = nominal_inertia(exo) * (2 * np.pi * exo.servo_bandwidth) ** 2
    expected = np.abs(d.qfrc_inverse[1:3]) / kp[1:3]
    assert_allclose(
        np.abs(result.error[-1, 1:3]), expected, rtol=SERVO_STEADY_RTOL,
        err_msg="steady-state error = gravity torque / kp (J2, J3)",
    )  # fmt: skip


def test_slow_plan_tracks_within_bound_pneumatic(exo, slow_plan, mj_pneumatic) -> None:
    result = replay(slow_plan, exo, mode="pneumatic", mj_model=mj_pneumatic)
    assert result.executed.n_samples == slow_plan.n_samples
    assert result.executed.dt == slow_plan.dt
    assert (result.max_error < SLOW_PLAN_BOUND).all(), np.rad2deg(result.max_error)
    assert result.totals["saturated_time"] == 0.0
    assert result.totals["rom_violations"] == 0.0
    assert not result.warnings


def test_feedforward_improves_pneumatic_tracking(exo, slow_plan, mj_pneumatic) -> None:
    with_ff = replay(slow_plan, exo, mode="pneumatic", mj_model=mj_pneumatic)
    without = replay(slow_plan, exo, mode="pneumatic", feedforward=False, mj_model=mj_pneumatic)
    assert with_ff.totals["rms_err"] < 0.5 * without.totals["rms_err"]


def test_servo_tracks_closer_than_pneumatic(exo, slow_plan, mj_servo, mj_pneumatic) -> None:
    servo = replay(slow_plan, exo, mode="servo", mj_model=mj_servo)
    pneumatic = replay(slow_plan, exo, mode="pneumatic", mj_model=mj_pneumatic)
    assert servo.totals["rms_err"] < pneumatic.totals["rms_err"]


def test_plan_beyond_torque_limit_is_reported_saturated(exo, fast_plan, mj_pneumatic) -> None:
    result = replay(fast_plan, exo, mode="pneumatic", mj_model=mj_pneumatic)
    assert result.metrics["saturated_time"][1] > 0.1  # J2 saturated for more than 0.1 s
    assert result.totals["saturated_time"] >= result.metrics["saturated_time"].max()
    assert result.saturated[:, 1].any()
    assert result.max_error[1] > np.deg2rad(5.0)  # the saturated drive falls behind
    rows = {(j, n): v for j, n, v in result.rows()}
    assert rows[("2", "exec_saturated_time")] == pytest.approx(result.metrics["saturated_time"][1])
    assert rows[("all", "exec_saturated_time")] > 0.1


def test_servo_reports_torque_beyond_pneumatic_limit(exo, fast_plan, mj_servo) -> None:
    result = replay(fast_plan, exo, mode="servo", mj_model=mj_servo)
    assert result.metrics["peak_torque"][1] > exo.torque_limits[1]
    assert result.metrics["saturated_time"][1] > 0.0


def test_rows_are_long_form_with_all(exo, slow_plan, mj_pneumatic) -> None:
    result = replay(slow_plan, exo, mode="pneumatic", mj_model=mj_pneumatic)
    rows = result.rows()
    names = {n for _, n, _ in rows}
    expected = [
        "rms_err",
        "max_err",
        "std_q",
        "std_qd",
        "std_qdd",
        "std_jerk",
        "peak_torque",
        "peak_power",
        "energy",
        "saturated_time",
        "rom_violations",
        "speed_violations",
    ]
    assert {f"exec_{name}" for name in expected} <= names
    joints = {j for j, _, _ in rows}
    assert joints == {"1", "2", "3", "4", "all"}
    assert all(np.isfinite(v) for _, _, v in rows)
    by_key = {(j, n): v for j, n, v in rows}
    assert by_key[("all", "exec_energy")] == pytest.approx(result.metrics["energy"].sum())
    assert by_key[("1", "exec_std_q")] == pytest.approx(np.std(result.executed.q[:, 0]))
    series = result.series()
    assert series["tracking_error"].shape == slow_plan.q.shape
    assert_allclose(
        series["tracking_error"], result.executed.q - slow_plan.q, atol=0,
        err_msg="error = executed - planned",
    )  # fmt: skip


def test_replay_is_deterministic(exo, slow_plan, mj_pneumatic) -> None:
    a = replay(slow_plan, exo, mode="pneumatic", mj_model=mj_pneumatic)
    b = replay(slow_plan, exo, mode="pneumatic", mj_model=mj_pneumatic)
    assert np.array_equal(a.executed.q, b.executed.q)


def test_energy_matches_work_against_gravity_on_a_lift(exo, mj_servo) -> None:
    """Known answer: a slow lift needs at least the potential energy gained (servo mode)."""
    t = np.array([0.0, 4.0])
    plan = _plan(t, np.deg2rad([[0, -37, 0, 0], [0, 53, 0, 0]]))  # hanging to horizontal
    result = replay(plan, exo, mode="servo", mj_model=mj_servo)
    d = mujoco.MjData(mj_servo)
    heights = []
    for q in (plan.q[0], plan.q[-1]):
        d.qpos[:] = q
        mujoco.mj_kinematics(mj_servo, d)
        mujoco.mj_comPos(mj_servo, d)
        heights.append(float(np.sum(mj_servo.body_mass * d.xipos[:, 2])))
    potential = 9.81 * (heights[1] - heights[0])
    work = result.metrics["energy"][1]
    assert potential < work < 1.5 * potential


def test_timestep_must_divide_plan_dt(exo) -> None:
    with pytest.raises(InputError, match="multiple"):
        sample_reference(Trajectory(0.0125, np.zeros((10, 4))), 0.001)
    with pytest.raises(InputError, match="mode"):
        replay(Trajectory(0.01, np.zeros((10, 4))), exo, mode="ideal")


def test_plan_periods_the_timestep_does_not_divide(exo, slow_plan) -> None:
    """At dt 5 ms the controller falls back to 1 kHz; dt 12.5 ms: the timestep becomes 12.5/12 ms
    (and the controller runs at it: two steps would exceed 2 ms)."""
    for dt, timestep, period in ((0.005, 0.001, 0.001), (0.0125, 0.0125 / 12, 0.0125 / 12)):
        t = np.arange(0.0, slow_plan.duration + 1e-9, dt)
        plan = Trajectory(dt, slow_plan.at(t))
        result = replay(plan, exo, mode="pneumatic")
        assert result.timestep == pytest.approx(timestep)
        assert result.control_period == pytest.approx(period)
        assert result.ok and result.executed.n_samples == plan.n_samples
        assert (result.max_error < SLOW_PLAN_BOUND).all(), np.rad2deg(result.max_error)
    with pytest.raises(InputError, match="control period"):
        replay(slow_plan, exo, control_period=0.003)


def test_drinking_trial_replays_within_bound(shared_data, exo, mj_pneumatic) -> None:
    """A real UE-ADL drinking trial, 20 keypoints, quintic plan, pneumatic replay."""
    profile = load_profile()
    frame = pd.read_csv(shared_data / "ue_adl" / "ADL001" / "ADL001DR1angles.csv")
    q = np.deg2rad(frame[list(profile.columns)].to_numpy())
    idx = np.linspace(0, len(q) - 1, 20).round().astype(int)
    plan = _plan(idx / 100.0, q[idx])
    result = replay(plan, exo, mode="pneumatic", mj_model=mj_pneumatic)
    assert (result.max_error < DRINKING_BOUND).all(), np.rad2deg(result.max_error)
    assert result.totals["saturated_time"] == 0.0
    assert result.totals["rom_violations"] == 0.0
    assert (result.metrics["peak_torque"] < exo.torque_limits).all()


def test_the_tracking_error_is_scored_as_a_motion_of_its_own(exo: ExoModel) -> None:
    """Reading R3 of the paper's Tables 2/3: the SDs of e = q_exec - q_plan and its derivatives,
    on a plan whose execution error is known (the executed motion is the plan plus a sine)."""
    from trajbench.metrics.kinematics import standard_deviations
    from trajbench.types import Trajectory
    from trajbench.validate.replay import execution_result

    dt, n = 0.01, 401
    t = np.arange(n) * dt
    planned = Trajectory(dt, np.stack([0.3 * np.sin(np.pi * t / 4)] * 4, axis=1))
    error = 0.002 * np.sin(2 * np.pi * 1.5 * t)[:, None] * np.array([1.0, 2.0, 0.5, 0.0])
    executed = Trajectory(dt, planned.q + error)
    zeros = np.zeros((n, 4))
    result = execution_result("servo", planned, executed, exo, dt, 1, zeros, zeros,
                              np.zeros((n, 4), dtype=bool), 0.0, ())  # fmt: skip
    expected = standard_deviations(Trajectory(dt, error))
    for name, values in expected.items():
        np.testing.assert_allclose(result.metrics[f"err_{name}"], values, rtol=1e-12,
                                   err_msg=f"err_{name}")  # fmt: skip
    w = 2 * np.pi * 1.5
    amplitude = 0.002 * np.array([1.0, 2.0, 0.5])
    np.testing.assert_allclose(result.metrics["err_std_q"][:3], amplitude / np.sqrt(2),
                               rtol=2e-3, err_msg="SD of a sine: A / sqrt 2")  # fmt: skip
    np.testing.assert_allclose(result.metrics["err_std_qd"][0], 0.002 * w / np.sqrt(2),
                               rtol=5e-3)  # fmt: skip
    assert "err_std_q" in dict.fromkeys(n for _, n, _ in result.rows("")), "stored as exec_err_*"
