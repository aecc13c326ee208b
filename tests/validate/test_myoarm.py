"""The musculoskeletal replay on myoArm: the joint mapping, muscle lengths, inverse dynamics,
scaling, range reporting and the store."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pandas as pd
import pytest

from trajbench.errors import InputError
from trajbench.experiment import ExperimentConfig
from trajbench.metrics.catalogue import CATALOGUE, MetricRow
from trajbench.robot import load_profile
from trajbench.runner import run_experiment
from trajbench.store import ResultsStore
from trajbench.types import Trajectory
from trajbench.validate.anthropometry import Subject
from trajbench.validate.drive import DriveSettings
from trajbench.validate.mujoco_model import ExoModel
from trajbench.validate.results import check_drive_use, validate_results

pytest.importorskip("myo_sim", reason="the musculoskeletal replay needs trajbench[myo]")

from trajbench.validate.myoarm import (
    ELEVATION,
    HANGING_FLEXION,
    MUSCLES,
    MYO_JOINTS,
    RANGES_FILE,
    RangeViolation,
    full_state,
    load_myoarm,
    myo_angles,
    myo_replay,
    range_notes,
    segment_lengths,
    write_ranges,
)

DEG = math.pi / 180
ISSUE_BICLONG_M = (0.423, 0.372)  # BIClong at 0 and 2 rad of elbow flexion, as measured on 0.2.3
BICLONG_TOL_M = 0.01
HUMERUS_TOL_DEG = 6.0  # myoArm's humerus is not exactly along its GH-elbow line
FOREARM_TOL_DEG = 12.0  # the carrying angle: the forearm is not in line with the humerus


def _plan(q_deg: np.ndarray, dt: float = 0.01) -> Trajectory:
    return Trajectory(dt, np.deg2rad(np.asarray(q_deg, dtype=float)))


def _sweep(joint: int, start: float, stop: float, n: int = 201) -> Trajectory:
    """A plan moving one joint from ``start`` to ``stop`` [rad], the arm hanging otherwise."""
    q = np.zeros((n, 4))
    q[:, 1] = HANGING_FLEXION
    q[:, joint] = np.linspace(start, stop, n)
    return Trajectory(0.01, q)


@pytest.mark.parametrize(
    ("q_deg", "expected_deg"),
    [
        ((0, -37, 0, 0), (90, 0, 0, 0, 0)),  # hanging arm: no elevation, neutral forearm
        ((0, 53, 0, 0), (90, 90, 0, 0, 0)),  # arm forward, horizontal: flexion plane
        ((30, 20, 90, 0), (120, 57, 30, 90, 0)),  # adducted plane, humerus turned with J1
        ((-20, -50, 90, 30), (-110, 13, -20, 90, -30)),  # behind the trunk, supinated
        ((10, 0, 110, -40), (100, 37, 10, 110, 40)),  # pronated 40 deg
    ],
)
def test_known_postures_give_known_myoarm_joint_values(q_deg: tuple, expected_deg: tuple) -> None:
    angles, _ = myo_angles(np.deg2rad([q_deg]))
    np.testing.assert_allclose(np.rad2deg(angles[0]), expected_deg, atol=1e-9,
                               err_msg=f"{MYO_JOINTS}")  # fmt: skip


def _directions(points: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    u = points["elbow"] - points["shoulder"]
    f = points["wrist"] - points["elbow"]
    return u / np.linalg.norm(u), f / np.linalg.norm(f)


def test_the_myoarm_posture_is_the_exoskeleton_models() -> None:
    """Upper arm and forearm point where the project's MuJoCo arm points them, with humeral
    rotation derived from J1 (fixed at 0 the forearm would miss by J1)."""
    arm = load_myoarm()
    exo = ExoModel(profile=load_profile())
    em = exo.compile()
    ed, md = mujoco.MjData(em), mujoco.MjData(arm.model)
    torso = arm.model.body("torso").id
    postures = np.deg2rad([[0, -37, 0, 0], [30, 20, 90, 0], [-20, -50, 90, 30],
                           [-16, -18, 62, -6], [10, 0, 110, -40], [-40, 10, 45, 0]])  # fmt: skip
    for q in postures:
        ed.qpos[:] = q
        mujoco.mj_kinematics(em, ed)
        # world (x forward, y left, z up) -> myoArm's torso frame (x forward, y up, z right)
        exo_pts = {k: (lambda v: np.array([v[0], v[2], -v[1]]))(ed.xpos[em.body(b).id])
                   for k, b in (("shoulder", "link2_upper_arm"), ("elbow", "link3_forearm"),
                                ("wrist", "hand_mount"))}  # fmt: skip
        pos, *_ = full_state(arm, q[None], np.zeros((1, 4)), np.zeros((1, 4)))
        md.qpos[:] = pos[0]
        mujoco.mj_kinematics(arm.model, md)
        rot = md.xmat[torso].reshape(3, 3)
        myo_pts = {k: rot.T @ md.xpos[arm.model.body(b).id]
                   for k, b in (("shoulder", "humerus_r"), ("elbow", "ulna_r"),
                                ("wrist", "lunate_r"))}  # fmt: skip
        for name, a, b, tol in zip(("upper arm", "forearm"), _directions(exo_pts),
                                   _directions(myo_pts), (HUMERUS_TOL_DEG, FOREARM_TOL_DEG),
                                   strict=True):  # fmt: skip
            angle = math.degrees(math.acos(float(np.clip(a @ b, -1, 1))))
            assert angle < tol, f"{name} {angle:.1f} deg off at {np.rad2deg(q).round()}"


def test_the_coupled_joints_satisfy_the_models_own_constraints() -> None:
    """With the equality constraints switched back on, MuJoCo finds no position or velocity
    residual in any of the eleven couplings along a moving plan."""
    arm = load_myoarm()
    model = arm.model.__copy__()
    model.opt.disableflags = 0
    data = mujoco.MjData(model)
    t = np.linspace(0, 2, 50)[:, None]
    q = np.deg2rad([20, 40, 80, 30]) * np.sin(t) + np.deg2rad([0, -10, 60, 0])
    traj = Trajectory(2 / 49, q)
    pos, vel, _, _ = full_state(arm, traj.q, traj.qd, traj.qdd)
    assert model.neq == 11
    for i in range(len(pos)):
        data.qpos[:], data.qvel[:] = pos[i], vel[i]
        mujoco.mj_forward(model, data)
        eq = data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        assert eq.sum() == 11
        assert np.abs(data.efc_pos[eq]).max() < 1e-12
        assert np.abs(data.efc_vel[eq]).max() < 1e-12


def test_biclong_length_at_0_and_2_rad_of_elbow_flexion() -> None:
    result = myo_replay(_sweep(2, 0.0, 2.0), load_myoarm())
    length, velocity = result.muscle("BIClong")
    for got, want in zip((length[0], length[-1]), ISSUE_BICLONG_M, strict=True):
        assert abs(got - want) < BICLONG_TOL_M, (got, want)
    assert length[-1] < length[0]  # elbow flexion shortens the biceps
    np.testing.assert_allclose(velocity[1:-1], np.gradient(length, 0.01)[1:-1], rtol=1e-3,
                               atol=1e-6, err_msg="tendon velocity != d(length)/dt")  # fmt: skip


def test_extending_the_elbow_stretches_the_flexors() -> None:
    result = myo_replay(_sweep(2, 2.0, 0.0), load_myoarm())
    peak, rms = result.stretch()
    for m in ("BIClong", "BICshort", "BRA", "BRD"):
        k = MUSCLES.index(m)
        assert peak[k] > 0.005 and 0 < rms[k] <= peak[k], m  # about 2.5 cm/s over 2 s
    rows = {(j, n): v for j, n, v in result.rows()}
    assert rows[("all", "myo_peak_stretch_vel_elbow_flexors")] == pytest.approx(
        max(peak[MUSCLES.index(m)] for m in ("BIClong", "BICshort", "BRA", "BRD"))
    )
    flexed = myo_replay(_sweep(2, 0.0, 2.0), load_myoarm())  # the same path the other way
    k = MUSCLES.index("BIClong")
    assert flexed.stretch()[0][k] < 0.05 * peak[k]  # it (nearly only) shortens


def test_holding_the_forearm_horizontal_takes_its_gravity_moment() -> None:
    """Inverse dynamics of a held posture is the static moment of the forearm and hand about
    the elbow axis (summed from MuJoCo's body masses and centres of mass)."""
    arm = load_myoarm()
    q = np.tile([0.0, HANGING_FLEXION, math.pi / 2, 0.0], (5, 1))
    result = myo_replay(Trajectory(0.01, q), arm)
    model, data = arm.model, mujoco.MjData(arm.model)
    pos, *_ = full_state(arm, q[:1], np.zeros((1, 4)), np.zeros((1, 4)))
    data.qpos[:] = pos[0]
    mujoco.mj_forward(model, data)
    elbow = model.joint("elbow_flexion_r")
    axis, anchor = data.xaxis[elbow.id], data.xanchor[elbow.id]
    distal = [b for b in range(model.nbody) if _below(model, b, model.body("ulna_r").id)]
    moment = sum(np.cross(data.xipos[b] - anchor, model.body_mass[b] * model.opt.gravity) @ axis
                 for b in distal)  # fmt: skip
    assert abs(moment) > 1.0  # about 2.7 N m for the published arm
    np.testing.assert_allclose(result.torque[:, 2], -moment, rtol=1e-6,
                               err_msg="elbow torque != gravity moment of the forearm")  # fmt: skip


def _below(model: mujoco.MjModel, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = int(model.body_parentid[body])
    return False


def test_the_model_is_scaled_to_the_subject() -> None:
    subject = Subject("F", 60.0, 0.30, 0.24, 0.075, side="L", source="test")
    arm = load_myoarm(subject)
    upper, fore = segment_lengths(arm.model)
    assert upper == pytest.approx(0.30, rel=1e-9) and fore == pytest.approx(0.24, rel=1e-9)
    assert arm.model.body("humerus_r").mass == pytest.approx(subject.segment("upper_arm").mass)
    forearm = sum(arm.model.body(b).mass for b in ("ulna_r", "radius_r"))
    assert forearm == pytest.approx(subject.segment("forearm").mass)
    published = myo_replay(_sweep(2, 0.0, 2.0), load_myoarm()).muscle("BRA")[0]
    scaled = myo_replay(_sweep(2, 0.0, 2.0), arm).muscle("BRA")[0]
    assert not np.allclose(published, scaled)  # the paths moved with the bones


def test_replay_is_deterministic() -> None:
    traj = _plan(np.column_stack([np.linspace(-10, 20, 80), np.linspace(-30, 30, 80),
                                  np.linspace(40, 110, 80), np.linspace(-20, 10, 80)]))  # fmt: skip
    a, b = myo_replay(traj, load_myoarm()), myo_replay(traj, load_myoarm())
    assert a.rows() == b.rows()
    np.testing.assert_array_equal(a.lengths, b.lengths)
    np.testing.assert_array_equal(a.torque, b.torque)


def test_a_plan_outside_the_ranges_is_reported_not_clipped() -> None:
    traj = _sweep(2, 100 * DEG, 140 * DEG)  # myoArm's elbow ends at 130 deg
    result = myo_replay(traj, load_myoarm())
    assert not result.ok
    (v,) = result.violations
    assert v.joint == "elbow_flexion_r" and v.value == pytest.approx(140 * DEG)
    assert (v.low, v.high) == pytest.approx((0.0, 130 * DEG), abs=1e-3)  # 2.269 rad in the XML
    assert v.time == pytest.approx(50 * 0.01, abs=0.011)  # the last quarter of 201 samples
    assert "elbow_flexion_r 140.0 deg outside [0.0, 130.0] deg" in v.describe()
    np.testing.assert_allclose(result.angles[-1, MYO_JOINTS.index("elbow_flexion_r")], 140 * DEG)
    length = result.muscle("BIClong")[0]
    assert length[-1] < length[150]  # the length keeps changing past 130 deg: not clipped
    rows = {(j, n): val for j, n, val in result.rows()}
    assert rows[("all", "myo_ok")] == 0.0 and rows[("3", "myo_outside_range_time")] == v.time
    note = range_notes([(7, "S1/DR1", "quintic", v)], runs=3)[0]
    assert "elbow_flexion_r outside myoArm's [0.0, 130.0] deg in 1 of 3 runs" in note
    assert "140.0 deg: run 7, S1/DR1, quintic" in note and RANGES_FILE in note


def test_time_beyond_the_comfortable_range() -> None:
    traj = _sweep(1, HANGING_FLEXION, HANGING_FLEXION + 90 * DEG)  # raise the arm to 90 deg
    rows = {(j, n): v for j, n, v in myo_replay(traj, load_myoarm()).rows()}
    angles = np.linspace(0, 90, 201)
    assert rows[("2", "myo_uncomfortable_time")] == pytest.approx((angles > 60).sum() * 0.01)
    assert rows[("3", "myo_uncomfortable_time")] == pytest.approx(2.01)  # elbow straight
    assert ("1", "myo_uncomfortable_time") not in rows  # no comfortable range of J1
    assert ELEVATION in MYO_JOINTS


def test_every_row_is_catalogued() -> None:
    rows = myo_replay(_sweep(2, 0.0, 1.0), load_myoarm()).rows()
    for j, n, v in rows:
        MetricRow(j, n, v)  # refuses a name or joint outside the catalogue
    stored = {n for _, n, _ in rows}
    catalogued = {m for m, s in CATALOGUE.items() if s.source == "musculoskeletal"}
    assert stored == catalogued, stored ^ catalogued


def test_drive_settings_are_refused_with_myoarm() -> None:
    with pytest.raises(InputError, match="myoarm replay has no drives"):
        check_drive_use(DriveSettings(bandwidth=4.0), source="myoarm", mode="pneumatic")


@pytest.fixture(scope="module")
def validated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("myoarm")
    config = ExperimentConfig(planners=("quintic", "spline"), subjects=("DEMO01",))
    db = run_experiment(config, out, progress=False).db_path
    summary = validate_results(db, source="myoarm", progress=False)
    assert summary.source == "myoarm" and summary.runs == 10 and not summary.failed
    return db


def test_validation_stores_the_replay_beside_the_plan(validated: Path) -> None:
    with ResultsStore(validated) as store:
        eid = store.latest_experiment()
        df = store.metrics(eid, source="myoarm")
        runs = store.runs(eid)
        assert set(df.run_id) == set(runs.id)
        assert set(df.metric) <= set(CATALOGUE)
        series = store.series(int(runs.id[0]), "myoarm")
    assert {("myo_torque", "3"), ("mtu_length_BIClong", "all")} <= set(series)
    peaks = df[df.metric == "myo_peak_stretch_vel_elbow_flexors"].value
    assert len(peaks) == 10 and (peaks > 0).all()


def test_the_leaderboard_and_report_show_the_replay(validated: Path) -> None:
    from trajbench.report import write_report
    from trajbench.suite import task_result

    with ResultsStore(validated) as store:
        result = task_result(store, "demo", store.latest_experiment())
    for planner in ("quintic", "spline"):
        cell = result.cells[(planner, "elbow_stretch")]
        assert cell.n == 5 and cell.mean > 0
    write_report(validated, validated.parent)
    text = (validated.parent / "report.md").read_text(encoding="utf-8")
    assert "Executed motion (myoarm)" in text and "BIClong peak stretch velocity" in text
    assert "R2 (myoarm)" not in text and "Executed tracking error (myoarm)" not in text
    html = (validated.parent / "report.html").read_text(encoding="utf-8")
    assert 'id="fig-myoarm"' in html and "The musculoskeletal replay (myoArm)" in html
    svg = (validated.parent / "figures" / "fig-myoarm.svg").read_text(encoding="utf-8")
    for planner in ("quintic", "spline"):
        for group in ("elbow_flexors", "shoulder_muscles", "J1", "J4"):
            assert f'id="points-{planner}-{group}"' in svg, (planner, group)


def test_the_range_violation_describes_itself() -> None:
    v = RangeViolation("elv_angle_r", -106.2 * DEG, -95 * DEG, 130 * DEG, 0.42, 0.0)
    assert v.describe() == (
        "elv_angle_r -106.2 deg outside [-95.0, 130.0] deg for 0.42 s from t = 0.00 s"
    )


def test_cli_refuses_drive_settings_and_the_link_with_myoarm(tmp_path: Path) -> None:
    from tests.cli.test_options import assert_refused

    out = tmp_path / "never"
    assert_refused(["run", "--planners", "quintic", "--subjects", "DEMO01", "--validate",
                    "myoarm", "--drive", "bandwidth=4", "--out", str(out), "--no-progress"],
                   "the myoarm replay has no drives", out)  # fmt: skip
    assert_refused(["validate", str(out), "--myoarm", "--link", "udp://127.0.0.1:9"],
                   "--myoarm replays on the model", out)  # fmt: skip


def test_cli_validate_myoarm_prints_the_figures_per_planner(validated: Path) -> None:
    from tests.cli.test_options import invoke

    code, out, err = invoke("validate", str(validated), "--myoarm", "--planners", "spline",
                            "--no-progress", "--no-report")  # fmt: skip
    assert code == 0, err
    assert "validated 5 of 5 runs on myoArm" in out
    assert "peak stretch velocity, elbow flexors [m/s] mean (max)" in out
    assert "inside myoArm's ranges" in out and out.count("spline") >= 1


def test_without_myo_sim_nothing_is_planned(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The missing package (a test double: the import fails) is one line before any planning."""
    import sys

    from tests.cli.test_options import assert_refused

    monkeypatch.setitem(sys.modules, "myo_sim", None)
    out = tmp_path / "never"
    assert_refused(["run", "--planners", "quintic", "--subjects", "DEMO01", "--validate",
                    "myoarm", "--out", str(out), "--no-progress"],
                   "pip install 'trajbench[myo]'", out)  # fmt: skip


def test_the_ranges_file_keeps_the_runs_of_earlier_validations(tmp_path: Path) -> None:
    """A suite replays one experiment after another into one folder: each keeps its rows."""
    v = RangeViolation("elv_angle_r", -106.2 * DEG, -95 * DEG, 130 * DEG, 0.42, 0.0)
    path = tmp_path / RANGES_FILE
    assert write_ranges(path, [1, 2], [(1, "S1/DR1", "quintic", v)]) == path
    write_ranges(path, [3, 4], [(4, "S1/CR1", "spline", v)])  # another experiment's runs
    assert list(pd.read_csv(path)["run"]) == [1, 4]
    write_ranges(path, [1, 2], [])  # run 1 replayed again, now inside the ranges
    assert list(pd.read_csv(path)["run"]) == [4]
    assert pd.read_csv(path)["worst_deg"].iloc[0] == pytest.approx(-106.2)
    assert write_ranges(path, [4], []) is None and not path.exists()
