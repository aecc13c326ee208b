"""score(): every metric of a real plan, the joint labels, the "all" rows and the table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from trajbench.checks import EXACT_KEYPOINT_TOL
from trajbench.data.datasets import prepare_trial
from trajbench.data.ue_adl import load_ue_adl
from trajbench.errors import InputError
from trajbench.metrics import (
    CATALOGUE,
    JOINT_LABELS,
    PLAN_METRICS,
    MetricRow,
    log_dimensionless_jerk,
    metrics_table,
    score,
    sparc,
)
from trajbench.planners.quintic import QuinticPlanner
from trajbench.planners.spline import SplinePlanner
from trajbench.robot import load_profile
from trajbench.types import JointSeries, Keypoints, PlanResult, Trajectory

EXACT_ATOL = 1e-12

LDLJ_RATE_ATOL = 0.05
"""LDLJ of one reversing joint at 100 Hz and at 400 Hz (the signed-velocity convention)."""

REAL_RMSE_RECORDED_MAX = 0.035
"""Q_ref through 20 keypoints of a real drinking trial stays within 2 deg RMS of the recording
(largest over all 81 UE-ADL trials: 0.021 rad)."""

DT = 0.01
DURATION = 3.8  # s, 20 keypoints 0.2 s apart


def drinking_like_motion(t: np.ndarray) -> np.ndarray:
    """A reach-and-return on every joint [rad], shape (len(t), 4), within rehab4dof's limits."""
    s = np.sin(np.pi * t / DURATION)
    return np.stack(
        [
            -0.3 * s**2,
            -0.6 * s**2 + 0.1 * np.sin(2 * np.pi * t / DURATION),
            0.4 + 1.0 * s**2,
            0.3 * np.sin(2 * np.pi * t / DURATION),
        ],
        axis=1,
    )


@pytest.fixture(scope="module")
def keypoints() -> Keypoints:
    t = np.arange(20) * 0.2
    return Keypoints(t, drinking_like_motion(t), source="synthetic")


@pytest.fixture(scope="module")
def recorded() -> JointSeries:
    t = 1.5 + np.arange(381) * DT  # trimmed at onset: starts at 1.5 s
    return JointSeries(t, drinking_like_motion(t - 1.5), source="synthetic")


def plan(planner_cls: type, keypoints: Keypoints) -> PlanResult:
    limits = load_profile().limits
    result = planner_cls(dt=DT).plan(keypoints, limits, rng=np.random.default_rng(0))
    assert result.trajectory is not None, result.message
    return result


RATIOS = ("jerk_cost_ratio", "jerk_cost_ratio_free_end")
"""Plan metrics added after scoring, against the optimum of the same problem."""


def expected_pairs(*, plan_time: bool, recorded: bool) -> set[tuple[str, str]]:
    pairs = set()
    for name in PLAN_METRICS:
        if (name == "plan_time" and not plan_time) or (name == "rmse_recorded" and not recorded):
            continue
        if name in RATIOS:
            continue
        if CATALOGUE[name].rows != "all":
            pairs |= {(j, name) for j in JOINT_LABELS[:-1]}
        if CATALOGUE[name].rows != "joints":
            pairs.add(("all", name))
    return pairs


@pytest.mark.parametrize("planner_cls", [SplinePlanner, QuinticPlanner], ids=["spline", "quintic"])
def test_every_metric_for_every_joint(
    planner_cls: type, keypoints: Keypoints, recorded: JointSeries
) -> None:
    result = plan(planner_cls, keypoints)
    rows = score(
        result.trajectory,
        keypoints,
        load_profile().limits,
        recorded=recorded,
        plan_time_s=result.plan_time_s,
    )
    pairs = [(r.joint, r.name) for r in rows]
    assert len(pairs) == len(set(pairs)), "one row per (joint, name)"
    assert set(pairs) == expected_pairs(plan_time=True, recorded=True)
    assert {r.joint for r in rows} == set(JOINT_LABELS)
    bad = [(r.joint, r.name, r.value) for r in rows if not np.isfinite(r.value)]
    assert bad == [], f"non-finite metrics: {bad}"
    order = [(PLAN_METRICS.index(r.name), JOINT_LABELS.index(r.joint)) for r in rows]
    assert order == sorted(order), "rows in the catalogue's order, joints 1..4 then all"


def test_optional_rows(keypoints: Keypoints) -> None:
    traj = plan(SplinePlanner, keypoints).trajectory
    rows = score(traj, keypoints, load_profile().limits)
    assert {(r.joint, r.name) for r in rows} == expected_pairs(plan_time=False, recorded=False)


def test_all_rows_and_known_values(keypoints: Keypoints, recorded: JointSeries) -> None:
    result = plan(QuinticPlanner, keypoints)
    traj = result.trajectory
    table = metrics_table(
        score(traj, keypoints, load_profile().limits, recorded=recorded, plan_time_s=0.25)
    )
    per_joint = table.loc[list(JOINT_LABELS[:-1])]
    for name in ("jerk_cost", "limit_violations"):
        assert_allclose(
            table.loc["all", name], per_joint[name].sum(), rtol=EXACT_ATOL, err_msg=f"{name}: sum"
        )
    for name in ("rmse_keypoints", "rmse_reference", "rmse_recorded"):
        assert_allclose(
            table.loc["all", name],
            np.sqrt(np.mean(per_joint[name] ** 2)),
            rtol=EXACT_ATOL,
            err_msg=f"{name}: RMSE over all joints",
        )
    assert table.loc["all", "max_err_keypoints"] == per_joint["max_err_keypoints"].max()
    assert_allclose(
        table.loc["all", "sparc"],
        sparc(np.linalg.norm(traj.qd, axis=1), 1 / DT),
        rtol=EXACT_ATOL,
        err_msg="SPARC of ||qd||",
    )
    assert_allclose(
        per_joint["sparc"],
        [sparc(np.abs(traj.qd[:, j]), 1 / DT) for j in range(4)],
        rtol=EXACT_ATOL,
        err_msg="SPARC of |qd_j|",
    )
    assert_allclose(
        table.loc["all", "duration"], (traj.n_samples - 1) * DT, rtol=EXACT_ATOL, err_msg="duration"
    )
    assert table.loc["all", "plan_time"] == 0.25
    assert table.loc["all", "std_q"] != table.loc["all", "std_q"], "no 'all' row for std_q"
    assert_allclose(per_joint["std_q"], np.std(traj.q, axis=0), rtol=EXACT_ATOL, err_msg="std_q")


def test_the_reference_planner_scores_zero_against_the_reference(keypoints: Keypoints) -> None:
    limits = load_profile().limits
    spline = metrics_table(score(plan(SplinePlanner, keypoints).trajectory, keypoints, limits))
    quintic = metrics_table(score(plan(QuinticPlanner, keypoints).trajectory, keypoints, limits))
    assert_allclose(spline.loc["all", "rmse_reference"], 0.0, atol=EXACT_ATOL, err_msg="Q_ref")
    assert quintic.loc["all", "rmse_reference"] > 1e-4, "the quintic is another curve"
    for table in (spline, quintic):
        assert table.loc["all", "max_err_keypoints"] < EXACT_KEYPOINT_TOL, "both interpolate"


def test_a_given_reference_replaces_q_ref(keypoints: Keypoints) -> None:
    traj = plan(SplinePlanner, keypoints).trajectory
    rows = score(traj, keypoints, load_profile().limits, reference=traj.q - 0.02)
    got = {(r.joint, r.name): r.value for r in rows}
    assert_allclose(
        [got[(j, "rmse_reference")] for j in JOINT_LABELS],
        0.02,
        rtol=EXACT_ATOL,
        err_msg="constant 0.02 rad offset",
    )


def test_a_motionless_joint_has_undefined_smoothness(keypoints: Keypoints) -> None:
    traj = plan(SplinePlanner, keypoints).trajectory
    q = np.array(traj.q)
    q[:, 3] = 0.1
    still = Trajectory(DT, q)
    kp = Keypoints(keypoints.t, np.column_stack([keypoints.q[:, :3], np.full(20, 0.1)]))
    got = {(r.joint, r.name): r.value for r in score(still, kp, load_profile().limits)}
    assert np.isnan(got[("4", "sparc")]) and np.isnan(got[("4", "ldlj")])
    others = {k: v for k, v in got.items() if k not in {("4", "sparc"), ("4", "ldlj")}}
    assert all(np.isfinite(v) for v in others.values())


def reversal(dt: float) -> Trajectory:
    """Joint 1 goes out and back (its velocity changes sign at T/2); the others are still."""
    t = np.arange(round(2.0 / dt) + 1) * dt
    q = np.zeros((t.size, 4))
    q[:, 0] = 0.5 * np.sin(np.pi * t / 2.0) ** 2
    return Trajectory(dt, q)


def test_joint_ldlj_uses_the_signed_velocity() -> None:
    """|qd| has a kink at a reversal whose second difference grows as 1/dt; qd has none."""
    limits = load_profile().limits
    values = []
    for dt in (0.01, 0.0025):
        traj = reversal(dt)
        kp = Keypoints(np.array([0.0, 1.0, 2.0]), traj.at([0.0, 1.0, 2.0]))
        got = {(r.joint, r.name): r.value for r in score(traj, kp, limits)}
        values.append(got[("1", "ldlj")])
        assert_allclose(
            got[("1", "ldlj")],
            log_dimensionless_jerk(traj.qd[:, 0], 1 / dt),
            rtol=EXACT_ATOL,
            err_msg="LDLJ of the signed velocity",
        )
    assert abs(values[0] - values[1]) < LDLJ_RATE_ATOL, f"rate-independent: {values}"
    speed_based = [
        log_dimensionless_jerk(np.abs(reversal(dt).qd[:, 0]), 1 / dt) for dt in (0.01, 0.0025)
    ]
    assert abs(speed_based[0] - speed_based[1]) > 10 * LDLJ_RATE_ATOL, "why the speed is not used"


def test_metrics_table_layout() -> None:
    rows = [
        MetricRow("2", "std_q", 0.5),
        MetricRow("all", "duration", 3.0),
        MetricRow("1", "std_q", 0.25),
    ]
    table = metrics_table(rows)
    assert list(table.index) == ["1", "2", "all"]
    assert list(table.columns) == ["std_q", "duration"]
    assert table.loc["1", "std_q"] == 0.25 and np.isnan(table.loc["1", "duration"])


def test_bad_rows_and_plan_time(keypoints: Keypoints) -> None:
    with pytest.raises(InputError, match="unknown metric"):
        MetricRow("1", "smoothness", 0.0)
    with pytest.raises(InputError, match="joint must be one of"):
        MetricRow("5", "std_q", 0.0)
    traj = plan(SplinePlanner, keypoints).trajectory
    with pytest.raises(InputError) as info:
        score(traj, keypoints, load_profile().limits, plan_time_s=-1.0)
    assert info.value.field == "plan_time_s"


@pytest.mark.shared
def test_real_trials_score_completely(shared_data: Path) -> None:
    """Subject ADL001's ten UE-ADL drinking trials, mirrored and fitted as the runner does."""
    limits = load_profile().limits
    trials = load_ue_adl(shared_data / "ue_adl" / "ADL001")
    assert len(trials) == 10
    for series in trials:
        prepared = prepare_trial(series, limits, fit="clamp")
        human = Trajectory(DT, prepared.affected.q)  # UE-ADL is sampled at 100 Hz
        rows = score(human, prepared.keypoints, limits, recorded=prepared.affected)
        got = {(r.joint, r.name): r.value for r in rows}
        assert set(got) == expected_pairs(plan_time=False, recorded=True)
        assert all(np.isfinite(v) for v in got.values()), prepared.trial_id
        for name in ("rmse_recorded", "rmse_keypoints"):
            assert got[("all", name)] < EXACT_ATOL, f"{prepared.trial_id}: the recording itself"
        spline = plan(SplinePlanner, prepared.keypoints).trajectory
        rows = score(spline, prepared.keypoints, limits, recorded=prepared.affected)
        assert all(np.isfinite(r.value) for r in rows), prepared.trial_id
        table = metrics_table(rows)
        rmse_recorded = table.loc["all", "rmse_recorded"]
        assert 0 < rmse_recorded < REAL_RMSE_RECORDED_MAX, prepared.trial_id
