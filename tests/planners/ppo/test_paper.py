"""The printed method (variant ``paper``): each reward term against hand-computed values at and
across its thresholds, eq. 5's sign rule, Algorithm 1's clips, eq. 14's rest ends, and how the
variant is chosen, checked and saved."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

pytest.importorskip("stable_baselines3")

from tests.planners.ppo.cases import synthetic_keypoints
from trajbench.errors import InputError
from trajbench.planner_options import parse_planner_options
from trajbench.planners.ppo import PPOConfig, TrainedPolicy, make_config, train
from trajbench.planners.ppo.callbacks import adapted_entropy_coefficient
from trajbench.planners.ppo.config import JOINT_STEP_MAX, EnvConfig, with_variant
from trajbench.planners.ppo.paper_reward import (
    key_three_stage,
    mean_speed_barrier,
    smooth_exp,
    track_l1,
)
from trajbench.planners.ppo.reference import LINE16_BOUND, NormalisedReference, apply_action
from trajbench.registry import make

BOUNDS = (1e-6, 1.0)
"""Entropy-coefficient bounds wide enough not to bind in the eq. 5 tests."""


def test_track_is_alpha1_times_one_minus_the_mean_l1_error_eq8() -> None:
    error = np.array([[0.1, -0.2, 0.0, 0.3], [0.0, 0.0, 0.0, 0.0]])
    assert_allclose(track_l1(error, 2.0), [2.0 * (1 - 0.15), 2.0], rtol=0, atol=1e-15)


def test_smooth_is_an_exponential_of_mean_acceleration_squared_and_jerk_eq9() -> None:
    acc = np.array([1.0, 2.0, 0.0, 0.0])
    jerk = np.array([10.0, 0.0, 0.0, -10.0])
    # mean(1 + 0.1·10, 4, 0, 0.1·10) = 7 / 4
    assert smooth_exp(acc, jerk, 3.0, 0.1, 0.1) == pytest.approx(3.0 * math.exp(-0.1 * 1.75))
    assert smooth_exp(np.zeros(4), np.zeros(4), 3.0, 0.1, 0.1) == 3.0


def test_velocity_is_piecewise_linear_in_the_mean_speed_eq10() -> None:
    speeds = np.array([0.5, 1.0, 1.5, 2.0, 2.1])  # below, at V_safe, between, at V_max, over
    vel = np.repeat(speeds[:, None], 4, axis=1) * np.array([1, -1, 1, -1])
    values, exceeded = mean_speed_barrier(vel, 1.0, 2.0, 1.0, 2.0, 50.0)
    assert_allclose(values, [1.0, 1.0, 0.0, -1.0, -50.0], rtol=0, atol=1e-15)
    assert_array_equal(exceeded, [False, False, False, False, True])
    one_fast_joint, over = mean_speed_barrier(np.array([0.0, 0.0, 0.0, 4.0]), 1, 2, 1, 2, 50)
    assert (one_fast_joint, over) == (1.0, False), "the mean speed counts, not the fastest joint"


def test_keypoint_reward_has_three_stages_eq11() -> None:
    dq = np.array([0.0, 0.01, 0.03, 0.05, 0.06])  # 0, at δ1, between, at δ2, beyond
    got = key_three_stage(dq, 1.0, 2000.0, 0.5, 100.0, 0.01, 0.05)
    want = [1.0, math.exp(-2000 * 1e-4), 0.5, 0.0, -100 * 0.06**2]
    assert_allclose(got, want, rtol=0, atol=1e-15)


@pytest.mark.parametrize(
    ("entropy", "factor"),
    [
        (-4.0, math.exp(-0.05)),
        (5.0, math.exp(-0.05)),
        (-6.0, math.exp(0.05)),
        (-5.0, 1.0),
    ],
    ids=["above", "far-above", "below", "equal"],
)
def test_entropy_coefficient_follows_the_sign_rule_eq5(entropy, factor) -> None:
    got = adapted_entropy_coefficient(0.01, entropy, -5.0, 0.05, BOUNDS, sign_rule=True)
    assert got == pytest.approx(0.01 * factor, rel=1e-14)


def _reference(rest_ends: bool = False) -> NormalisedReference:
    from trajbench.robot import load_profile

    return NormalisedReference(synthetic_keypoints(), load_profile().limits, 2, rest_ends)


def test_time_correction_is_clipped_to_zero_one() -> None:
    ref = _reference()
    tau = np.array([0.0, 0.995, 0.5])
    action = np.array([[-1, 0, 0, 0, 0], [1, 0, 0, 0, 0], [0.5, 0, 0, 0, 0.0]])
    tau_new, _ = apply_action(ref, tau, action, EnvConfig(time_step_max=0.01, rest_ends=False))
    assert_allclose(tau_new, [0.0, 1.0, 0.505], rtol=0, atol=1e-15)


def test_the_printed_method_draws_t_from_the_unit_interval() -> None:
    """Algorithm 1 line 8: t ~ U(0, 1) under the printed method, in both loops; the
    reconstruction keeps grid times; an explicit sampling wins."""
    assert make_config("paper").env.sampling == "continuous"
    assert make_config("quick", loop="stepwise").env.sampling == "continuous"
    assert make_config("quick", variant="reconstructed").env.sampling == "random"
    assert make_config("paper", sampling="random").env.sampling == "random"
    planner = make("ppo", profile="test", sampling="ordered")
    assert planner.config.env.sampling == "ordered"
    with pytest.raises(InputError, match="unknown sampling"):
        EnvConfig(sampling="uniform")


def test_joint_correction_is_clipped_to_0_087_rad() -> None:
    ref = _reference()
    env = EnvConfig(angle_amp=0.2, rest_ends=False, angle_clip="range")
    tau = np.full(3, 0.3)
    action = np.array([[0, 1, -1, 0.3, 0.0], [0, 0.4, -0.2, 0, 0], [0, 0, 0, 0, 0.0]])
    _, q = apply_action(ref, tau, action, env)
    dq = q - ref.angles(tau)
    assert_allclose(dq[0], [JOINT_STEP_MAX, -JOINT_STEP_MAX, 0.06, 0.0], rtol=0, atol=1e-12)
    assert_allclose(dq[1], [0.08, -0.04, 0.0, 0.0], rtol=0, atol=1e-12)


def test_line16_clip_under_each_reading() -> None:
    ref = _reference()
    tau = np.linspace(0, 1, 201)
    peak = ref.angles(tau)[:, 2]
    assert peak.max() > LINE16_BOUND + 0.1, "the synthetic elbow flexes beyond 90°"
    action = np.zeros((tau.size, 5))
    got = {}
    for reading in ("normalised", "radians", "range"):
        _, q = apply_action(ref, tau, action, EnvConfig(angle_clip=reading, rest_ends=False))
        got[reading] = q
    assert_allclose(got["normalised"], got["range"], rtol=0, atol=1e-12)
    assert_allclose(got["range"], ref.angles(tau), rtol=0, atol=1e-12)
    assert got["radians"][:, 2].max() == LINE16_BOUND
    assert_allclose(got["radians"][:, 2], np.minimum(peak, LINE16_BOUND), rtol=0, atol=1e-12)


def _end_derivatives(q: np.ndarray, h: float) -> np.ndarray:
    """|velocity| and |acceleration| by forward/backward differences at both ends, (2, 2, 4)."""
    ends = [q[:3], q[::-1][:3]]
    return np.array([[np.abs(e[1] - e[0]) / h, np.abs(e[2] - 2 * e[1] + e[0]) / h**2]
                     for e in ends])  # fmt: skip


def test_rest_ends_keep_eq14_under_any_correction() -> None:
    h = 1e-4
    tau = np.linspace(0.0, 1.0, round(synthetic_keypoints().duration / h) + 1)
    s = tau[:, None]
    action = np.hstack([0.5 + 0 * s, np.sin(3 * s), np.cos(2 * s), 0.3 + 0 * s, -0.7 + s])
    rest = _reference(rest_ends=True)
    _, q = apply_action(rest, tau, action, EnvConfig(rest_ends=True))
    d = _end_derivatives(q, h)
    assert d[:, 0].max() < 1e-4, "zero velocity at both ends [rad/s]"
    assert d[:, 1].max() < 0.05, "zero acceleration at both ends [rad/s²]"
    plain = _reference(rest_ends=False)
    _, q_plain = apply_action(plain, tau, action, EnvConfig(rest_ends=False))
    assert _end_derivatives(q_plain, h)[:, 1].max() > 1.0, "without them the ends accelerate"
    kp = synthetic_keypoints()
    assert_allclose(rest.spline(kp.t), kp.q, rtol=0, atol=1e-12), "Q_ref still interpolates"


def test_trained_paper_policy_keeps_eq14_and_round_trips(profile_limits, tmp_path) -> None:
    kp = synthetic_keypoints()
    trained = train(kp, profile_limits, config=make_config("test"), seed=3)
    dt = 1e-4
    d = _end_derivatives(trained.trajectory(dt).q, dt)
    assert d[:, 0].max() < 1e-4 and d[:, 1].max() < 0.05
    trained.save(tmp_path / "p")
    loaded = TrainedPolicy.load(tmp_path / "p")
    assert loaded.config == trained.config and loaded.config.variant == "paper"
    assert_array_equal(loaded.trajectory(0.01).q, trained.trajectory(0.01).q)


@pytest.mark.parametrize("variant", ["paper", "reconstructed"])
def test_config_round_trips_the_variant(variant) -> None:
    config = make_config("quick", variant=variant)
    assert PPOConfig.from_dict(config.to_dict()) == config
    assert config.variant == variant
    assert config.env.rest_ends is (variant == "paper")


def test_a_config_written_before_the_variants_is_the_reconstruction() -> None:
    old = make_config("quick", variant="reconstructed").to_dict()
    for key in ("variant", "paper_reward"):
        del old[key]
    for key in ("angle_clip", "rest_ends", "angle_amp"):
        del old["env"][key]
    assert PPOConfig.from_dict(old) == make_config("quick", variant="reconstructed")


def test_the_variant_reaches_the_planner_from_the_command_line() -> None:
    options = parse_planner_options(["ppo.variant=reconstructed"], ["ppo"])
    planner = make("ppo", **options["ppo"])
    assert planner.config.variant == "reconstructed" and not planner.config.env.rest_ends
    assert make("ppo").config.variant == "paper"
    switched = make("ppo", config=make_config("test"), variant="reconstructed")
    assert switched.config == with_variant(make_config("test"), "reconstructed")


@pytest.mark.parametrize(
    "build",
    [
        lambda: make_config("quick", variant="printed"),
        lambda: make("ppo", variant="printed"),
        lambda: replace(PPOConfig(), variant="printed"),
        lambda: PPOConfig.from_dict({"variant": "printed"}),
    ],
    ids=["make_config", "planner", "config", "from_dict"],
)
def test_a_bad_variant_is_an_input_error_naming_it(build) -> None:
    with pytest.raises(InputError) as info:
        build()
    assert info.value.field in ("variant", "ppo.variant") and info.value.value == "printed"
    assert "printed" in str(info.value) and "reconstructed" in str(info.value)
