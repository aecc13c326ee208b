"""The batched training loop: the batched environment against the one-at-a-time one, the
advantages against stable-baselines3's, the shared-state policy evaluation, lockstep training,
and a reward written as a batched function."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

pytest.importorskip("stable_baselines3")

import torch as th
from stable_baselines3.common.buffers import RolloutBuffer

from tests.planners.ppo.cases import synthetic_keypoints
from trajbench.errors import InputError
from trajbench.planners.ppo import PROFILES, make_config, train
from trajbench.planners.ppo.batch_env import BatchedCorrectionEnv
from trajbench.planners.ppo.batch_training import (
    TrainingJob,
    _collect,
    _Learner,
    advantages,
    train_jobs,
)
from trajbench.planners.ppo.config import ALGORITHM1_BATCH, EnvConfig, PPOConfig, with_variant
from trajbench.planners.ppo.env import TrajectoryCorrectionEnv
from trajbench.planners.ppo.policy import distinct_states
from trajbench.planners.ppo.reward import Interactions, RewardBatch
from trajbench.planners.ppo.training import deterministic_torch
from trajbench.types import Keypoints

REWARD_TOL = 1e-12
"""Batched and one-at-a-time rewards agree to this (absolute)."""

POLICY_TOL = 1e-5
"""float32 network outputs computed on different batch layouts agree to this."""

DT = 0.01


def _other_keypoints() -> Keypoints:
    """A second trial: the synthetic one, faster and shifted (another grid, other spline)."""
    kp = synthetic_keypoints()
    return Keypoints(kp.t * 0.7, kp.q[::-1] + 0.05, "synthetic/2")


def _one_at_a_time(env: TrajectoryCorrectionEnv, seed: int, actions: np.ndarray) -> dict:
    """Step ``env`` through ``actions`` with stable-baselines3's automatic reset."""
    env.reset(seed=seed)
    out: dict[str, list] = {"grid": [], "tau": [], "next": [], "next_tau": [], "reward": [],
                            "terminated": [], "truncated": [], "start": [],
                            "terms": []}  # fmt: skip
    start = True
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        out["grid"].append(info["grid_index"])
        out["tau"].append(info["state_tau"])
        out["next"].append(env.pending_index)
        out["next_tau"].append(env.pending_tau)
        assert_array_equal(obs, env.state())
        out["reward"].append(reward)
        out["terminated"].append(terminated)
        out["truncated"].append(truncated)
        out["start"].append(start)
        out["terms"].append(info["terms"])
        start = terminated or truncated
        if start:
            env.reset()
    return out


@pytest.mark.parametrize("variant", ["paper", "reconstructed"])
@pytest.mark.parametrize("sampling", ["continuous", "random", "ordered"])
@pytest.mark.parametrize("v_scale", [1.0, 0.12], ids=["limits", "slow-v_max"])
def test_batched_env_gives_the_one_at_a_time_rewards(
    profile_limits, sampling, v_scale, variant
) -> None:
    limits = replace(
        profile_limits, v_max=profile_limits.v_max * v_scale, v_safe=profile_limits.v_safe * v_scale
    )
    length = None if sampling == "ordered" else 23
    env = EnvConfig(sampling=sampling, substeps=2, episode_length=length)
    config = with_variant(PPOConfig(env=env), variant)
    trials = [synthetic_keypoints(), _other_keypoints()]
    problems = [TrajectoryCorrectionEnv(kp, limits, config) for kp in trials]
    copies = [(problems[0], 3), (problems[0], 4), (problems[1], 3)]  # two seeds share a trial
    chunks = [5, 9, 64, 3, 89]  # rollouts end mid-episode, episodes span several rollouts
    n_total = sum(chunks)
    rng = np.random.default_rng(5)
    actions = rng.uniform(-1.4, 1.4, size=(len(copies), n_total, 5)).astype(np.float32)
    batched = BatchedCorrectionEnv([p for p, _ in copies], [s for _, s in copies])
    parts = []
    for begin, n in zip(np.cumsum([0, *chunks[:-1]]), chunks, strict=True):
        parts.append(batched.run(n, lambda g, t, b=begin, n=n: actions[:, b : b + n]))
    got = {
        "grid": np.concatenate([p.grid_index for p in parts], 1),
        "tau": np.concatenate([p.tau for p in parts], 1),
        "next": np.concatenate([p.next_grid_index for p in parts], 1),
        "next_tau": np.concatenate([p.next_tau for p in parts], 1),
        "reward": np.concatenate([p.rewards for p in parts], 1),
        "terminated": np.concatenate([p.terminated for p in parts], 1),
        "truncated": np.concatenate([p.truncated for p in parts], 1),
        "start": np.concatenate([p.episode_start for p in parts], 1),
    }
    ended = 0
    for c, (problem, seed) in enumerate(copies):
        fresh = TrajectoryCorrectionEnv(problem.reference.keypoints, limits, config)
        want = _one_at_a_time(fresh, seed, actions[c])
        for key in ("grid", "tau", "next", "next_tau", "terminated", "truncated", "start"):
            assert_array_equal(got[key][c], want[key], err_msg=f"copy {c}: {key}")
        assert_allclose(got["reward"][c], want["reward"], rtol=0, atol=REWARD_TOL,
                        err_msg=f"copy {c}: rewards")  # fmt: skip
        for name in want["terms"][0]:
            batched_term = np.concatenate([p.terms[name][c] for p in parts])
            assert_allclose(batched_term, [t[name] for t in want["terms"]], rtol=0,
                            atol=REWARD_TOL, err_msg=f"copy {c}: term {name}")  # fmt: skip
        ended += int(np.sum(want["terminated"]))
    if v_scale < 1:
        assert ended > 10, "the slow limits end episodes early (V_max), in every rollout"


def test_batched_env_checks_its_inputs(profile_limits) -> None:
    env = TrajectoryCorrectionEnv(synthetic_keypoints(), profile_limits, PPOConfig())
    with pytest.raises(InputError, match="one seed per problem"):
        BatchedCorrectionEnv([env], [1, 2])
    batched = BatchedCorrectionEnv([env], [1])
    with pytest.raises(InputError, match="expected"):
        batched.run(4, lambda g, t: np.zeros((1, 3, 5)))


def test_advantages_are_stable_baselines3s() -> None:
    rng = np.random.default_rng(0)
    n, copies = 40, 3
    rewards = rng.normal(size=(n, copies)).astype(np.float32)
    values = rng.normal(size=(n, copies)).astype(np.float32)
    starts = (rng.uniform(size=(n, copies)) < 0.1).astype(np.float32)
    last, dones = rng.normal(size=copies).astype(np.float32), np.array([0.0, 1.0, 0.0])
    gamma, lam = np.array([0.98, 0.98, 0.9]), np.array([0.95, 0.95, 0.8])
    got = advantages(rewards, values, starts, last, dones, gamma, lam)
    import gymnasium as gym

    space = gym.spaces.Box(-1, 1, (1,))
    for c in range(copies):
        buffer = RolloutBuffer(n, space, space, gamma=float(gamma[c]), gae_lambda=float(lam[c]))
        buffer.rewards[:, 0], buffer.values[:, 0] = rewards[:, c], values[:, c]
        buffer.episode_starts[:, 0] = starts[:, c]
        buffer.compute_returns_and_advantage(th.tensor([last[c]]), dones[c : c + 1])
        assert_array_equal(got[:, c], buffer.advantages[:, 0], err_msg=f"copy {c}")


def _learners(
    profile_limits, seeds=(0, 1), sampling="continuous"
) -> tuple[list[_Learner], BatchedCorrectionEnv]:
    config = make_config("test", sampling=sampling)
    problem = TrajectoryCorrectionEnv(synthetic_keypoints(), profile_limits, config)
    learners = [_Learner.build(problem, config, s) for s in seeds]
    return learners, BatchedCorrectionEnv([problem] * len(seeds), list(seeds))


@pytest.mark.parametrize("sampling", ["continuous", "random"])
def test_rollout_buffer_holds_the_policys_log_probs_and_values(profile_limits, sampling) -> None:
    with deterministic_torch():
        learners, env = _learners(profile_limits, sampling=sampling)
        _collect(learners, env, 32)
        for learner in learners:
            buffer, policy = learner.model.rollout_buffer, learner.model.policy
            obs = th.as_tensor(buffer.observations[:, 0])
            actions = th.as_tensor(buffer.actions[:, 0])
            with th.no_grad():
                values, log_prob, _ = policy.evaluate_actions(obs, actions)
            assert_allclose(log_prob.numpy(), buffer.log_probs[:, 0], atol=POLICY_TOL,
                            err_msg="the first epoch's ratio is 1")  # fmt: skip
            assert_allclose(values.numpy()[:, 0], buffer.values[:, 0], atol=POLICY_TOL)
            distinct = len(np.unique(buffer.observations[:, 0, 0]))
            if sampling == "random":
                assert distinct < buffer.buffer_size, "grid times repeat"
            else:
                assert distinct == buffer.buffer_size, "times from U(0, 1) do not"


def test_shared_state_evaluation_equals_the_plain_one(profile_limits) -> None:
    with deterministic_torch():
        learners, env = _learners(profile_limits, seeds=(2,), sampling="random")
        _collect(learners, env, 32)
        policy = learners[0].model.policy
        buffer = learners[0].model.rollout_buffer
        obs = th.as_tensor(buffer.observations[:, 0])
        actions = th.as_tensor(buffer.actions[:, 0])
        with th.no_grad():
            policy.log_std_head.weight.normal_(0.0, 0.3)  # a state-dependent σ
        results = {}
        for share in (True, False):
            policy.share_states = share
            policy.zero_grad()
            values, log_prob, entropy = policy.evaluate_actions(obs, actions)
            (values.sum() + log_prob.sum() + entropy.sum()).backward()
            grads = [p.grad.clone() for p in policy.parameters()]
            results[share] = (values.detach(), log_prob.detach(), entropy.detach(), grads)
    for a, b in zip(results[True][:3], results[False][:3], strict=True):
        assert_allclose(a.numpy(), b.numpy(), rtol=POLICY_TOL, atol=POLICY_TOL)
    for a, b in zip(results[True][3], results[False][3], strict=True):
        assert_allclose(a.numpy(), b.numpy(), rtol=1e-4, atol=POLICY_TOL, err_msg="gradients")


def test_distinct_states_compare_whole_rows_when_time_is_no_key() -> None:
    obs = th.tensor([[0.1, 0.2], [0.1, 0.3], [0.2, 0.2], [0.1, 0.2]])
    distinct, inverse = distinct_states(obs)
    assert distinct.shape[0] == 3
    assert th.equal(distinct[inverse], obs)


def _job(keypoints, limits, seed, **ppo) -> TrainingJob:
    config = make_config("test")
    return TrainingJob(keypoints, limits, replace(config, ppo=replace(config.ppo, **ppo)), seed)


def test_lockstep_training_does_not_change_a_seeds_result(profile_limits) -> None:
    alone = train_jobs([_job(synthetic_keypoints(), profile_limits, 4)])[0]
    together = train_jobs(
        [_job(_other_keypoints(), profile_limits, 9, seeds=2),
         _job(synthetic_keypoints(), profile_limits, 4)]
    )  # fmt: skip
    assert np.array_equal(alone.trajectory(DT).q, together[1].trajectory(DT).q)
    assert alone.info()["training_curve"] == together[1].info()["training_curve"]
    assert [r.seed for r in together[0].runs] == [9, 10]
    assert not np.array_equal(together[0].trajectory(DT, 0).q, together[0].trajectory(DT, 1).q)


def test_batched_training_takes_one_update_per_rollout(profile_limits) -> None:
    config = make_config("test")
    trained = train(synthetic_keypoints(), profile_limits, config=config, seed=1)
    info = trained.info()
    assert len(info["training_curve"]) == config.ppo.episodes
    assert info["env_steps"] == config.ppo.episodes * config.ppo.n_steps
    assert trained.runs[0].model._n_updates == config.ppo.episodes * config.ppo.n_epochs
    assert info["loop"] == "batched"
    # shorter episodes: the budget counts finished episodes, every full rollout is trained
    short = replace(config, env=replace(config.env, episode_length=8),
                    ppo=replace(config.ppo, episodes=10))  # fmt: skip
    trained = train(synthetic_keypoints(), profile_limits, config=short, seed=1)
    assert len(trained.info()["training_curve"]) == 10
    assert trained.runs[0].model._n_updates == 3 * config.ppo.n_epochs  # 4, 8, then 12 episodes


@pytest.mark.parametrize("loop", ["batched", "stepwise"])
def test_same_seed_same_trajectory_in_both_loops(profile_limits, loop) -> None:
    config = make_config("test", loop=loop, sampling="ordered")
    first = train(synthetic_keypoints(), profile_limits, config=config, seed=8).trajectory(DT)
    again = train(synthetic_keypoints(), profile_limits, config=config, seed=8).trajectory(DT)
    assert np.array_equal(first.q, again.q)


def test_profiles_follow_algorithm1_and_keep_the_stepwise_loop() -> None:
    paper = PROFILES["paper"]
    assert paper.env.episode_length == ALGORITHM1_BATCH == paper.ppo.n_steps
    assert paper.ppo.batch_size == 128 and paper.ppo.episodes == 1000 and paper.ppo.seeds == 3
    assert paper.ppo.loop == "batched"
    stepwise = make_config("paper", loop="stepwise")
    assert stepwise.ppo.loop == "stepwise" and stepwise.env.episode_length is None
    assert stepwise.ppo.n_steps == 1024 and stepwise.ppo.n_epochs == 10
    assert not stepwise.ppo.fused_adam
    with pytest.raises(InputError, match="unknown loop"):
        make_config("paper", loop="fast")
    with pytest.raises(InputError, match="episode_length"):
        EnvConfig(episode_length=0)


def _correction_cost(config, reference, arm) -> object:
    """A reward written as a batched function of (t, angles, action) only: minus the squared
    normalised joint correction, plus the corrected time's distance from the state's."""

    def reward(batch: Interactions) -> RewardBatch:
        cost = np.sum((batch.q - reference.angles(batch.tau)) ** 2, axis=-1)
        total = -cost - np.abs(batch.tau_corrected - batch.tau) - 0.01 * batch.action[..., 0]
        return RewardBatch(total, {"cost": cost}, np.zeros(total.shape, dtype=bool))

    return reward


def test_a_batched_reward_serves_both_environments_and_training(profile_limits) -> None:
    config = PPOConfig(env=EnvConfig(substeps=2, episode_length=16))
    kp = synthetic_keypoints()
    actions = np.random.default_rng(2).uniform(-1, 1, size=(1, 40, 5)).astype(np.float32)
    one = TrajectoryCorrectionEnv(kp, profile_limits, config, reward=_correction_cost)
    want = _one_at_a_time(one, 6, actions[0])
    problem = TrajectoryCorrectionEnv(kp, profile_limits, config, reward=_correction_cost)
    rollout = BatchedCorrectionEnv([problem], [6]).run(40, lambda g, t: actions)
    assert_allclose(rollout.rewards[0], want["reward"], rtol=0, atol=REWARD_TOL)
    assert set(rollout.terms) == {"cost"}
    trained = train(kp, profile_limits, config=make_config("test"), seed=0, reward=_correction_cost)
    assert np.isfinite(trained.trajectory(DT).q).all()


def test_plan_many_gives_what_plan_gives_one_trial_at_a_time(profile_limits, tmp_path) -> None:
    from trajbench.registry import make

    trials = [synthetic_keypoints(), _other_keypoints()]
    planner = make("ppo", config=make_config("test"), save_dir=tmp_path)
    together = planner.plan_many([(kp, profile_limits, np.random.default_rng(i))
                                  for i, kp in enumerate(trials)])  # fmt: skip
    for i, (kp, result) in enumerate(zip(trials, together, strict=True)):
        alone = planner.plan(kp, profile_limits, rng=np.random.default_rng(i))
        assert result.status == alone.status, result.message
        assert np.array_equal(result.trajectory.q, alone.trajectory.q)
        assert result.info["selected_seed"] == alone.info["selected_seed"]
        assert result.plan_time_s > 0
    assert (tmp_path / "synthetic_2" / "trained.json").is_file()
