"""PPO training: the eq. 6 policy, eq. 5 and the learning-rate schedule, determinism,
save/load, the planner through the registry, and a real (short and long) training run."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

pytest.importorskip("stable_baselines3")

import torch as th

from tests.planners.ppo.cases import DURATION, K, synthetic_keypoints
from trajbench.planners.ppo import (
    PROFILES,
    PPOConfig,
    PPOPlanner,
    TrainedPolicy,
    load,
    make_config,
    train,
)
from trajbench.planners.ppo.callbacks import (
    LOSS_KEYS,
    EpisodeStepDecay,
    adapted_entropy_coefficient,
)
from trajbench.planners.ppo.config import EnvConfig, PPOHyperparameters, with_variant
from trajbench.planners.ppo.env import TrajectoryCorrectionEnv
from trajbench.planners.ppo.training import build_model
from trajbench.registry import make
from trajbench.types import Keypoints, Status

DT = 0.01
TINY = PROFILES["test"].ppo


@pytest.fixture
def keypoints() -> Keypoints:
    return synthetic_keypoints()


def _tiny(sampling: str = "random", **ppo) -> PPOConfig:
    return PPOConfig(env=EnvConfig(sampling=sampling, substeps=2), ppo=replace(TINY, **ppo))


def test_learning_rate_decays_5_percent_every_200_episodes() -> None:
    schedule = EpisodeStepDecay(3e-4, 0.95, 200)
    assert [schedule.value(n) for n in (0, 199, 200, 401)] == pytest.approx(
        [3e-4, 3e-4, 3e-4 * 0.95, 3e-4 * 0.95**2], rel=1e-12
    )
    schedule.episodes = 600
    assert schedule(0.3) == pytest.approx(3e-4 * 0.95**3, rel=1e-12)


def test_entropy_coefficient_eq5_reconstructed_proportional_rule() -> None:
    bounds = (1e-4, 0.1)
    assert adapted_entropy_coefficient(0.01, -4.0, -5.0, 0.5, bounds, False) == pytest.approx(
        0.01 * math.exp(-0.5)
    )
    assert adapted_entropy_coefficient(0.01, -3.0, -5.0, 0.5, bounds, False) == pytest.approx(
        0.01 * math.exp(-1.0)
    )
    assert adapted_entropy_coefficient(0.01, -6.0, -5.0, 0.5, bounds, False) > 0.01
    assert adapted_entropy_coefficient(0.01, 100.0, -5.0, 0.5, bounds, False) == bounds[0]


def test_policy_log_std_is_base_plus_state_head_eq6(keypoints, profile_limits) -> None:
    env = TrajectoryCorrectionEnv(keypoints, profile_limits, _tiny())
    model, _ = build_model(env, _tiny(), seed=0)
    policy = model.policy
    obs = th.as_tensor(env.reference.observations(np.array([0.1, 0.9]), False))
    dist = policy.get_distribution(obs)
    assert_allclose(dist.distribution.stddev.detach().numpy(), math.exp(TINY.log_std_init),
                    rtol=1e-6, err_msg="starts at the base σ_0")  # fmt: skip
    trainable = {id(p) for p in policy.optimizer.param_groups[0]["params"]}
    assert id(policy.log_std) in trainable and id(policy.log_std_head.weight) in trainable
    with th.no_grad():
        policy.log_std_head.weight.normal_(0.0, 0.5)
    std = policy.get_distribution(obs).distribution.stddev.detach().numpy()
    assert not np.allclose(std[0], std[1]), "σ depends on the state once the head is trained"
    assert (np.log(std) >= TINY.log_std_bounds[0] - 1e-6).all()
    assert (np.log(std) <= TINY.log_std_bounds[1] + 1e-6).all()


@pytest.mark.parametrize("sampling", ["random", "ordered"])
def test_short_real_training_run(keypoints, profile_limits, sampling) -> None:
    trained = train(keypoints, profile_limits, config=_tiny(sampling), seed=3)
    info = trained.info()
    assert len(info["training_curve"]) == TINY.episodes
    assert all(np.isfinite(info["training_curve"]))
    assert info["env_steps"] >= TINY.episodes * 2 * (K - 1)
    traj = trained.trajectory(DT)
    assert traj.dt == DT and abs(traj.duration - DURATION) <= DT / 2
    assert np.isfinite(traj.q).all()
    assert (traj.q >= profile_limits.q_min).all() and (traj.q <= profile_limits.q_max).all()
    json.dumps(info)


def test_same_seed_same_trajectory(keypoints, profile_limits) -> None:
    first = train(keypoints, profile_limits, config=_tiny(), seed=11).trajectory(DT)
    second = train(keypoints, profile_limits, config=_tiny(), seed=11).trajectory(DT)
    other = train(keypoints, profile_limits, config=_tiny(), seed=12).trajectory(DT)
    assert np.array_equal(first.q, second.q), "same seed, same trajectory"
    assert not np.array_equal(first.q, other.q)


def test_save_load_round_trip(keypoints, profile_limits, tmp_path) -> None:
    trained = train(
        keypoints, profile_limits, config=_tiny(seeds=2), seed=5, out_dir=tmp_path / "p"
    )
    loaded = load(tmp_path / "p")
    assert loaded.selected == trained.selected
    assert [r.seed for r in loaded.runs] == [5, 6]
    assert loaded.info()["training_curves"] == trained.info()["training_curves"]
    for k in range(2):
        assert np.array_equal(loaded.trajectory(DT, k).q, trained.trajectory(DT, k).q)
    assert np.array_equal(PPOPlanner.load(tmp_path / "p").trajectory(DT).q,
                          trained.trajectory(DT).q)  # fmt: skip


def test_load_missing_folder_is_an_input_error(tmp_path) -> None:
    from trajbench.errors import InputError

    with pytest.raises(InputError, match=r"trained\.json"):
        TrainedPolicy.load(tmp_path)


def test_planner_through_registry(keypoints, profile_limits, tmp_path) -> None:
    planner = make("ppo", config=_tiny(), save_dir=tmp_path)
    result = planner.plan(keypoints, profile_limits, rng=np.random.default_rng(0))
    again = planner.plan(keypoints, profile_limits, rng=np.random.default_rng(0))
    assert result.trajectory is not None
    assert result.status in (Status.OK, Status.LIMIT_VIOLATION), result.message
    if result.status is Status.LIMIT_VIOLATION:
        assert "keypoint" in result.message or "velocity" in result.message
    assert len(result.info["training_curve"]) == TINY.episodes
    assert np.array_equal(result.trajectory.q, again.trajectory.q)
    assert (tmp_path / "synthetic_1" / "trained.json").is_file()
    json.dumps(dict(result.info))
    json.dumps(planner.params())


def test_profiles_and_ablations_build_configs() -> None:
    quick, paper = make_config("quick"), make_config("paper", "tracking", sampling="ordered")
    assert paper.ppo.episodes == 1000 and paper.ppo.seeds == 3 and paper.ppo.batch_size == 128
    assert paper.ppo.net_arch == (256, 256) and paper.ppo.gamma == 0.98
    assert paper.ppo.clip_range == 0.1 and paper.ppo.gae_lambda == 0.95
    assert paper.env.sampling == "ordered" and paper.reward.w_smooth == 0
    assert quick.ppo.episodes < paper.ppo.episodes
    assert PPOConfig.from_dict(json.loads(json.dumps(paper.to_dict()))) == paper


def _longer_run(variant: str) -> PPOConfig:
    return with_variant(
        PPOConfig(env=EnvConfig(substeps=4),
                  ppo=PPOHyperparameters(n_steps=512, episodes=300, seeds=1)),
        variant,
    )  # fmt: skip


@pytest.mark.slow
def test_longer_training_raises_the_episode_reward_and_keeps_the_keypoints(
    keypoints, profile_limits
) -> None:
    """The reconstruction's reward rises over training (its Fig. 8 curve)."""
    config = _longer_run("reconstructed")
    trained = train(keypoints, profile_limits, config=config, seed=2)
    curve = np.array(trained.info()["training_curve"])
    assert curve[-50:].mean() > curve[:50].mean() + 1.0, "the training curve rises (Fig. 8)"
    assert trained.best.entropy[-1] < trained.best.entropy[0], "the policy narrows"
    errors = np.abs(trained.trajectory(DT).at(keypoints.t) - keypoints.q)
    assert errors.max() <= config.reward.key_hit_tol, "keypoints within eq. 11's stage 1"


@pytest.mark.slow
def test_longer_training_of_the_printed_method_keeps_the_keypoints(
    keypoints, profile_limits
) -> None:
    """The printed reward starts near its optimum (the reference), so its curve stays flat
    within the keypoint sampling's noise (docs/ppo.md §8.7); the policy still narrows and the
    keypoints stay within eq. 11's rewarded zone."""
    config = _longer_run("paper")
    trained = train(keypoints, profile_limits, config=config, seed=2)
    curve = np.array(trained.info()["training_curve"])
    assert abs(curve[-50:].mean() - curve[:50].mean()) < 0.05 * abs(curve[:50].mean())
    assert trained.best.entropy[-1] < trained.best.entropy[0], "the policy narrows"
    errors = np.abs(trained.trajectory(DT).at(keypoints.t) - keypoints.q)
    assert errors.max() <= config.keypoint_tolerance


def test_short_version_of_the_longer_run(keypoints, profile_limits) -> None:
    trained = train(keypoints, profile_limits, config=_tiny(episodes=12), seed=2)
    assert len(trained.info()["training_curve"]) == 12
    errors = np.abs(trained.trajectory(DT).at(keypoints.t) - keypoints.q)
    assert errors.max() <= PPOConfig().reward.key_hit_tol


@pytest.mark.parametrize("loop", ["batched", "stepwise"])
def test_progress_series_per_seed(keypoints, profile_limits, loop) -> None:
    """Every seed's episode rewards and its losses after each update, from either loop: as many
    loss values as the model made updates, finite, and the rewards the training curve."""
    trained = train(keypoints, profile_limits, config=_tiny(seeds=2, loop=loop), seed=3)
    rows = {(name, seed): (step, values) for name, seed, step, values in trained.progress()}
    assert {seed for _n, seed in rows} == {3, 4}
    for run in trained.runs:
        assert rows[("ppo_episode_reward", run.seed)] == ("episode", run.curve)
        updates = {len(rows[(f"ppo_{n}", run.seed)][1]) for n in LOSS_KEYS}
        assert len(updates) == 1, "one value of each loss an update"
        n_updates = updates.pop()
        assert n_updates == run.model._n_updates // TINY.n_epochs >= 1, "every update, once"
        for name in LOSS_KEYS:
            step, values = rows[(f"ppo_{name}", run.seed)]
            assert step == "update" and np.isfinite(values).all()
        assert rows[("ppo_value_loss", run.seed)][1] != rows[("ppo_policy_loss", run.seed)][1]
    json.dumps(trained.progress())
