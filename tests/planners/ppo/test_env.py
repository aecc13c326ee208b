"""The PPO planner's Gymnasium environment: check_env, Algorithm 1's clipping, episodes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

pytest.importorskip("stable_baselines3")

from gymnasium.utils.env_checker import check_env

from tests.planners.ppo.cases import DURATION, K, synthetic_keypoints
from trajbench.curves import reference_spline
from trajbench.planners.ppo.config import JOINT_STEP_MAX, EnvConfig, PPOConfig, with_variant
from trajbench.planners.ppo.env import TrajectoryCorrectionEnv
from trajbench.planners.ppo.reference import CENTRE, NormalisedReference, apply_action
from trajbench.types import Keypoints


@pytest.fixture
def keypoints() -> Keypoints:
    return synthetic_keypoints()


def _config(sampling: str, include_velocity: bool = False, variant: str = "paper") -> PPOConfig:
    env = EnvConfig(sampling=sampling, include_velocity=include_velocity)
    return with_variant(PPOConfig(env=env), variant)


@pytest.mark.parametrize("sampling", ["continuous", "random", "ordered"])
@pytest.mark.parametrize("include_velocity", [False, True])
def test_check_env_passes(keypoints, profile_limits, sampling, include_velocity) -> None:
    env = TrajectoryCorrectionEnv(keypoints, profile_limits, _config(sampling, include_velocity))
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == ((9,) if include_velocity else (5,))
    assert env.action_space.shape == (5,)


def test_state_is_normalised_time_and_angles_eq12(keypoints, profile_limits) -> None:
    ref = NormalisedReference(keypoints, profile_limits, substeps=4)
    assert ref.size == (K - 1) * 4 + 1
    assert_allclose(ref.tau[ref.keypoint_index], keypoints.t / DURATION, atol=1e-12,
                    err_msg="every keypoint is a grid point")  # fmt: skip
    obs = ref.observations(ref.tau[ref.keypoint_index], include_velocity=False)
    expected = (keypoints.q - profile_limits.q_min) / (profile_limits.q_max - profile_limits.q_min)
    assert_allclose(obs[:, 1:], expected, atol=1e-6, err_msg="angles min-max by range of motion")
    assert_allclose(obs[:, 0], keypoints.t / DURATION, atol=1e-6, err_msg="time in [0, 1]")


def test_action_clipping_algorithm1(keypoints, profile_limits) -> None:
    env_cfg = EnvConfig(time_step_max=0.05)
    ref = NormalisedReference(keypoints, profile_limits, substeps=2)
    tau = np.array([0.0, 0.5, 1.0, 0.5])
    action = np.array([[-1.0, 3.0, -3.0, 0.5, 0.0],  # over-range joint actions
                       [0.4, 0.0, 0.0, 0.0, 0.0],
                       [1.0, 0.0, 0.0, 0.0, 0.0],  # time pushed beyond 1
                       [0.0, 0.0, 0.0, 0.0, 0.0]])  # fmt: skip
    tau_new, q = apply_action(ref, tau, action, env_cfg)
    assert_allclose(tau_new, [0.0, 0.52, 1.0, 0.5], atol=1e-12, err_msg="t' = clip(t + dt, 0, 1)")
    dq = q[0] - ref.angles(np.array([0.0]))[0]
    assert_allclose(dq, [JOINT_STEP_MAX, -JOINT_STEP_MAX, 0.5 * JOINT_STEP_MAX, 0.0], atol=1e-12,
                    err_msg="joint corrections clipped to ±0.087 rad")  # fmt: skip
    spline = reference_spline(keypoints)
    assert_allclose(q[1], spline(0.52 * DURATION), atol=1e-12, err_msg="time correction")
    # a joint correction past the range of motion is clipped to it
    narrow = replace(profile_limits, q_max=keypoints.q[-1] + 0.01)  # the final pose near the limit
    ref_n = NormalisedReference(keypoints, narrow, substeps=2)
    _, q_n = apply_action(ref_n, np.array([1.0]), np.array([[0, 1, 1, 1, 1.0]]), env_cfg)
    assert (q_n <= narrow.q_max + 1e-12).all()
    assert_allclose(q_n[0], narrow.q_max, atol=1e-12, err_msg="angles clipped to the ROM")


def test_ordered_episode_walks_the_grid(keypoints, profile_limits) -> None:
    env = TrajectoryCorrectionEnv(keypoints, profile_limits, _config("ordered"))
    env.reset(seed=1)
    seen, terms = [], []
    for _ in range(env.episode_length):
        _, _, terminated, truncated, info = env.step(np.zeros(5, dtype=np.float32))
        seen.append(info["grid_index"])
        terms.append(info["terms"])
    assert seen == list(range(env.episode_length))
    assert terminated and not truncated
    # zero actions reproduce Q_ref: keypoints hit (stage 1) and the final arrival bonus earned
    keys = [terms[i]["key"] for i in env.reference.keypoint_index]
    assert keys == [1.0] * K
    assert terms[-1]["bonus"] == env.config.reward.arrival_bonus


def test_random_episode_truncates_after_m_steps(keypoints, profile_limits) -> None:
    env = TrajectoryCorrectionEnv(keypoints, profile_limits, _config("random"))
    env.reset(seed=7)
    indices = []
    for step in range(env.episode_length):
        _, _, terminated, truncated, info = env.step(np.zeros(5, dtype=np.float32))
        indices.append(info["grid_index"])
        assert not terminated
        assert truncated == (step == env.episode_length - 1)
    assert len(set(indices)) > 1
    env.reset(seed=7)
    again = [env.step(np.zeros(5, dtype=np.float32))[4]["grid_index"] for _ in range(5)]
    assert again == indices[:5], "the same seed visits the same grid points"


def test_reward_derivatives_see_the_corrections(keypoints, profile_limits) -> None:
    config = _config("ordered", variant="reconstructed")  # its own jerk term
    env = TrajectoryCorrectionEnv(keypoints, profile_limits, config)
    env.reset(seed=0)
    zero = [env.step(np.zeros(5, dtype=np.float32))[4]["terms"]["jerk"] for _ in range(6)]
    env.reset(seed=0)
    kick = np.array([0, 1, 1, 1, 1], dtype=np.float32)
    bumped = [env.step(kick if i == 3 else np.zeros(5, dtype=np.float32))[4]["terms"]["jerk"]
              for i in range(6)]  # fmt: skip
    assert bumped[:3] == zero[:3]
    later = zip(bumped[3:], zero[3:], strict=True)
    assert all(b < z for b, z in later), "a kick adds jerk at and after it"


def test_exceeding_v_max_terminates(keypoints, profile_limits) -> None:
    slow = replace(
        profile_limits, v_max=profile_limits.v_max * 0.05, v_safe=profile_limits.v_max * 0.01
    )
    env = TrajectoryCorrectionEnv(keypoints, slow, _config("ordered"))
    env.reset(seed=0)
    for _ in range(env.episode_length):
        _, reward, terminated, _, info = env.step(np.zeros(5, dtype=np.float32))
        if terminated:
            break
    assert terminated and info["grid_index"] < env.episode_length - 1
    assert info["terms"]["velocity"] == -env.config.reward.velocity_penalty
    assert reward < -env.config.reward.velocity_penalty / 2


@pytest.mark.parametrize("sampling", ["random", "ordered"])
def test_stencils_are_minimal_and_exact_on_polynomials(keypoints, profile_limits, sampling) -> None:
    ref = NormalisedReference(keypoints, profile_limits, substeps=3)
    stencils = ref.stencils(sampling)
    t = ref.padded_times

    def column(values: np.ndarray) -> np.ndarray:
        return np.repeat(values[:, None], 4, axis=1)

    # fewest nodes: v over i-1..i+1 (central) or i-1..i, a over 3 nodes, j over 5 or 4 nodes
    allowed = {"random": ((-1, 0, 1), (-1, 0, 1), (-2, -1, 0, 1, 2)),
               "ordered": ((-1, 0), (-2, -1, 0), (-3, -2, -1, 0))}[sampling]  # fmt: skip
    offsets = list(range(-3, 3))
    for order, keep in enumerate(allowed):
        outside = [offsets.index(o) for o in offsets if o not in keep]
        assert (stencils.weights[order][:, outside] == 0).all(), f"order {order + 1} stencil"
    for i in (0, 5, ref.size - 1):
        assert _derivatives(stencils, column(3 * t - 1), i)[0] == pytest.approx(np.full(4, 3.0))
        assert _derivatives(stencils, column(t**2 / 2), i)[1] == pytest.approx(np.ones(4), rel=1e-7)
        assert _derivatives(stencils, column(t**3 / 6), i)[2] == pytest.approx(np.ones(4), rel=1e-6)


def _derivatives(stencils, values: np.ndarray, i: int) -> np.ndarray:
    """Velocity, acceleration and jerk (3, 4) at grid point i of padded-grid values (M + 6, 4)."""
    return stencils.apply_nodes(np.array([i]), values[stencils.index[i]][None])[0]


def test_continuous_stencils_sit_at_the_states_own_time(keypoints, profile_limits) -> None:
    """Under t ~ U(0, 1) a stencil is its nearest grid point's with the centre node at the
    state's time: exact on polynomials there, and the grid stencil at a grid time."""
    ref = NormalisedReference(keypoints, profile_limits, substeps=3)
    stencils = ref.stencils("continuous")
    grid = ref.stencils("random")
    tau = np.array([0.0, 0.013, 0.2571, 0.5, 0.77777, 0.999, 1.0])
    i = ref.nearest_index(tau)
    assert (np.abs(ref.tau[i] - tau) <= np.diff(ref.tau).max() / 2 + 1e-12).all()
    t = tau * ref.duration
    at = ref.padded_times[stencils.index[i]]
    at[:, CENTRE] = t
    for order, poly in enumerate((lambda x: 3 * x - 1, lambda x: x**2 / 2, lambda x: x**3 / 6)):
        values = np.repeat(poly(at)[..., None], 4, axis=-1)
        got = stencils.apply_nodes(i, values, tau)[:, order]
        assert_allclose(got, np.full((tau.size, 4), [3.0, 1.0, 1.0][order]), rtol=1e-6,
                        err_msg=f"order {order + 1}")  # fmt: skip
    on_grid = np.array([0, 4, ref.size - 1])
    assert_allclose(stencils.weights_at(on_grid, ref.tau[on_grid]),
                    grid.weights_at(on_grid), rtol=1e-9, atol=1e-6)  # fmt: skip


def test_continuous_episode_draws_times_from_the_unit_interval(keypoints, profile_limits) -> None:
    env = TrajectoryCorrectionEnv(keypoints, profile_limits, _config("continuous"))
    env.reset(seed=3)
    taus, terms = [], []
    for _ in range(400):
        state = env.state()
        _, _, terminated, truncated, info = env.step(np.zeros(5, dtype=np.float32))
        assert state[0] == np.float32(info["state_tau"]), "the state holds its own time"
        assert info["grid_index"] == env.reference.nearest_index(info["state_tau"])
        taus.append(info["state_tau"])
        terms.append(info["terms"])
        if terminated or truncated:
            env.reset()
    assert len(set(taus)) == len(taus) and min(taus) >= 0 and max(taus) < 1
    on_key = [tm["key"] for tm, tau in zip(terms, taus, strict=True)
              if env.reference.nearest_index(tau) in env.reference.keypoint_index]  # fmt: skip
    assert on_key and min(on_key) == pytest.approx(env.config.paper_reward.gamma1), (
        "a zero correction held over a keypoint's cell hits the keypoint"
    )
    env.reset(seed=3)
    again = [env.step(np.zeros(5, dtype=np.float32))[4]["state_tau"] for _ in range(5)]
    assert again == taus[:5], "the same seed draws the same times"
