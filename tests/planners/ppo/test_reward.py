"""The PPO planner's reward terms (eqs. 7-11, 16), kinematics and derivative stencils against
hand-computed values."""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import pytest
from numpy.testing import assert_allclose

pytest.importorskip("stable_baselines3")

from tests.planners.ppo.cases import synthetic_keypoints
from trajbench.planners.ppo.config import ABLATIONS, JOINT_STEP_MAX, RewardConfig
from trajbench.planners.ppo.kinematics import ArmLengths, manipulability, yoshikawa
from trajbench.planners.ppo.reference import NormalisedReference, fd_weights
from trajbench.planners.ppo.reward import (
    Interactions,
    Reward,
    RewardBatch,
    arrival_bonus,
    energy_reward,
    improved_l1,
    jerk_reward,
    keypoint_reward,
    smoothness_reward,
    tracking_reward,
    velocity_barrier,
)
from trajbench.robot import load_profile
from trajbench.types import Keypoints

TOL = 1e-12
ONES = np.ones(4)


def test_improved_l1_is_quadratic_then_linear() -> None:
    x = np.array([0.05, -0.05, 0.3, -2.0])
    assert_allclose(
        improved_l1(x, 0.1), [0.0125, 0.0125, 0.25, 1.95], rtol=TOL, err_msg="smooth L1"
    )


def test_tracking_reward_eq8() -> None:
    # errors 0.0087 rad (0.1 x scale) and 0.174 rad (2 x scale) with delta = 0.1
    err = np.array([0.0087, 0.0, -0.174, 0.0])
    expected = -(0.5 * 0.1**2 / 0.1 + 0.0 + (2.0 - 0.05) + 0.0) / 4
    assert tracking_reward(err, 0.087, 0.1) == pytest.approx(expected, rel=1e-12)
    assert tracking_reward(np.zeros(4), 0.087, 0.1) == 0.0


def test_smoothness_reward_eq9() -> None:
    acc = np.array([1.0, 0.0, 0.0, 0.0])  # (1/2)^2 / 4 = 0.0625
    jerk = np.array([0.0, 10.0, 0.0, 0.0])  # |10/20| / 4 = 0.125
    value = smoothness_reward(acc, jerk, 2 * ONES, 20 * ONES, eta=2.0)
    assert value == pytest.approx(math.exp(-(0.0625 + 2.0 * 0.125)), rel=1e-12)
    assert smoothness_reward(np.zeros(4), np.zeros(4), ONES, ONES, 1.0) == 1.0


def test_jerk_and_energy_terms() -> None:
    assert jerk_reward(np.array([10.0, 0, 0, -20.0]), 20 * ONES) == pytest.approx(-(0.25 + 1) / 4)
    assert energy_reward(np.array([0.0, 3.0, 0, 0]), 2 * ONES) == pytest.approx(-2.25 / 4)


def test_velocity_barrier_eq10_branches() -> None:
    v_safe, v_max = ONES, 3 * ONES
    assert velocity_barrier(np.array([0.5, -1.0, 0, 0]), v_safe, v_max, 50.0) == (0.0, False)
    value, exceeded = velocity_barrier(np.array([2.0, -3.0, 0, 0]), v_safe, v_max, 50.0)
    assert value == pytest.approx(-(0.25 + 1.0) / 4) and not exceeded
    assert velocity_barrier(np.array([0, 0, 3.01, 0]), v_safe, v_max, 50.0) == (-50.0, True)


def test_keypoint_reward_eq11_three_stages() -> None:
    args = {"hit_tol": 0.01, "near_tol": 0.05, "hit": 1.0, "miss": 2.0}
    assert keypoint_reward(np.array([0.005, -0.01, 0, 0]), **args) == 1.0
    # 0.03 rad is halfway through stage 2: +0.5; 0.06 rad is stage 3: -2
    assert keypoint_reward(np.array([0.03, 0.0, -0.06, 0.0]), **args) == pytest.approx(
        (0.5 + 1.0 - 2.0 + 1.0) / 4
    )


def test_arrival_bonus_eq16() -> None:
    assert arrival_bonus(np.array([0.004, -0.004, 0, 0]), 0.005, 2.0) == 2.0
    assert arrival_bonus(np.array([0.006, 0, 0, 0]), 0.005, 2.0) == 0.0


def test_manipulability_closed_form() -> None:
    arm = ArmLengths(0.3, 0.35)
    rng = np.random.default_rng(3)
    q = rng.uniform(-1.2, 1.2, size=(20, 4))
    l1, l2 = arm.upper_arm, arm.forearm
    radius = np.abs(l1 * np.sin(q[:, 1]) + l2 * np.sin(q[:, 1] + q[:, 2]))
    closed_form = l1 * l2 * np.abs(np.sin(q[:, 2])) * radius
    assert_allclose(yoshikawa(q, arm), closed_form, atol=1e-12, err_msg="sqrt(det(J J^T))")
    bound = l1 * l2 * (l1 + l2)
    assert_allclose(manipulability(q, arm), closed_form / bound, atol=1e-12, err_msg="normalised")
    # straight elbow: singular; arm horizontal with elbow at 90 degrees: known value
    assert manipulability(np.array([[0.3, 0.5, 0.0, 1.0]]), arm)[0] == pytest.approx(0, abs=1e-9)
    horiz = manipulability(np.array([[0.0, np.pi / 2, np.pi / 2, 0.0]]), arm)[0]
    assert horiz == pytest.approx(l1 / (l1 + l2), rel=1e-9)


def test_fd_weights_match_textbook_stencils() -> None:
    h = 0.05
    nodes = h * np.arange(-2, 3)
    assert_allclose(
        fd_weights(nodes, 0.0, 1) * h,
        [1 / 12, -2 / 3, 0, 2 / 3, -1 / 12],
        atol=1e-10,
        err_msg="5-point central first derivative",
    )
    assert_allclose(
        fd_weights(nodes, 0.0, 3) * h**3,
        [-0.5, 1, 0, -1, 0.5],
        atol=1e-9,
        err_msg="5-point central third derivative",
    )
    back = h * np.arange(-3, 1)
    assert_allclose(fd_weights(back, 0.0, 3) * h**3, [-1, 3, -3, 1], atol=1e-9,
                    err_msg="backward jerk")  # fmt: skip
    # exact on a cubic, on non-uniform nodes
    x = np.array([-0.3, -0.1, 0.0, 0.05, 0.2])
    assert fd_weights(x, 0.0, 3) @ (2 * x**3 - x) == pytest.approx(12.0, rel=1e-9)


def _one(reward: Reward, grid_index: int, q: np.ndarray, derivs: np.ndarray) -> RewardBatch:
    """The reward of one interaction at ``grid_index`` with angles q and (v, a, j) = derivs."""
    batch = Interactions.at_grid_points(reward.reference, np.array([grid_index]), q[None],
                                        np.zeros((1, 5)), *(d[None] for d in derivs))  # fmt: skip
    return reward(batch)


def _reference(keypoints: Keypoints) -> NormalisedReference:
    return NormalisedReference(keypoints, load_profile().limits, substeps=2)


def test_reward_weighs_terms_eq7() -> None:
    limits = load_profile().limits
    arm = ArmLengths.from_defaults()
    config = RewardConfig()
    q = (limits.q_min + limits.q_max) / 2
    error = np.array([0.0, 0.02, 0.0, 0.0])
    kps = Keypoints(np.array([0.0, 1.0, 2.0]), np.stack([q, q, q]), "rest/1")  # Q_ref = q
    reward = Reward(config, _reference(kps), arm)
    final = reward.reference.keypoint_index[-1]
    derivs = np.stack([limits.v_safe * 0.5, limits.a_max * 0.1, limits.j_max * 0.1])
    step = _one(reward, final, q + error, derivs)
    t = {name: float(v[0]) for name, v in step.terms.items()}
    assert t["track"] == pytest.approx(tracking_reward(error, JOINT_STEP_MAX, 0.1))
    assert t["key"] == pytest.approx((3 + (0.05 - 0.02) / 0.04) / 4)
    assert t["bonus"] == 0.0 and t["velocity"] == 0.0
    assert t["smooth"] == pytest.approx(math.exp(-(0.01 + 0.1)))
    assert t["manip"] == pytest.approx(manipulability(q + error, arm))
    expected = (
        config.w_track * t["track"] + config.w_hard * t["key"] + config.w_smooth * t["smooth"]
        + config.w_jerk * t["jerk"] + config.w_vel * t["velocity"] + config.w_manip * t["manip"]
        + config.w_energy * t["energy"]
    )  # fmt: skip
    assert step.total[0] == pytest.approx(expected, rel=1e-12)
    assert not step.terminal[0]
    between = _one(reward, final - 1, q, derivs)
    assert between.terms["key"][0] == 0.0 and between.terms["bonus"][0] == 0.0, "not a keypoint"


def test_reward_of_a_batch_is_the_reward_of_each_interaction() -> None:
    limits = load_profile().limits
    reward = Reward(RewardConfig(), _reference(synthetic_keypoints()), ArmLengths.from_defaults())
    rng = np.random.default_rng(4)
    shape = (3, 7)
    grid = rng.integers(reward.reference.size, size=shape)
    q = reward.reference.q_grid[grid] + rng.normal(0, 0.02, (*shape, 4))
    derivs = [rng.normal(0, 1, (*shape, 4)) * s for s in (limits.v_max, limits.a_max, limits.j_max)]
    batch = reward(Interactions.at_grid_points(reward.reference, grid, q, np.zeros((*shape, 5)),
                                               *derivs))  # fmt: skip
    assert batch.total.shape == shape and batch.terminal.any() and not batch.terminal.all()
    for i, j in np.ndindex(*shape):
        one = _one(reward, int(grid[i, j]), q[i, j], np.stack([d[i, j] for d in derivs]))
        assert_allclose(batch.total[i, j], one.total[0], rtol=TOL, err_msg=f"interaction {i, j}")
        assert batch.terminal[i, j] == one.terminal[0]


def _active(config: RewardConfig) -> set[str]:
    names = {"w_track", "w_hard", "w_smooth", "w_jerk", "w_vel", "w_manip", "w_energy"}
    on = {f.name for f in fields(config) if f.name in names and getattr(config, f.name) > 0}
    return on | ({"arrival_bonus"} if config.arrival_bonus > 0 else set())


def test_ablations_switch_the_right_terms_off() -> None:
    tracking = {"w_track", "w_hard"}
    smooth = tracking | {"w_smooth", "w_jerk"}
    velocity = smooth | {"w_vel"}
    full = velocity | {"w_manip", "w_energy", "arrival_bonus"}
    assert _active(ABLATIONS["tracking"]) == tracking
    assert _active(ABLATIONS["tracking+smooth+jerk"]) == smooth
    assert _active(ABLATIONS["tracking+smooth+jerk+velocity"]) == velocity
    assert _active(ABLATIONS["full"]) == full


def test_v_max_ends_the_episode_only_with_the_barrier() -> None:
    limits = load_profile().limits
    ref = _reference(synthetic_keypoints())
    q = ref.q_grid[1]
    derivs = np.stack([limits.v_max * 1.5, np.zeros(4), np.zeros(4)])
    arm = ArmLengths.from_defaults()
    on = _one(Reward(ABLATIONS["full"], ref, arm), 1, q, derivs)
    off = _one(Reward(ABLATIONS["tracking+smooth+jerk"], ref, arm), 1, q, derivs)
    assert on.terminal[0] and on.terms["velocity"][0] == -ABLATIONS["full"].velocity_penalty
    assert not off.terminal[0]


def test_reward_batches_check_their_shapes() -> None:
    from trajbench.errors import InputError

    with pytest.raises(InputError, match=r"interactions\.q"):
        Interactions(np.zeros(3, int), np.zeros(3), np.zeros(3), np.zeros((3, 3)),
                     np.zeros((3, 5)), *(np.zeros((3, 4)),) * 5)  # fmt: skip
    with pytest.raises(InputError, match=r"reward\.terminal"):
        RewardBatch(np.zeros(3), {"track": np.zeros(3)}, np.zeros(2, bool))
