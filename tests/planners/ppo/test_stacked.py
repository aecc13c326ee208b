"""The stacked PPO step against stable-baselines3's ``PPO.train``: the same rollout and
parameters give the same losses, clipped ratios, value losses, entropies, clipped gradients,
parameters and Adam state, seed by seed."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

pytest.importorskip("stable_baselines3")

import torch as th

from tests.planners.ppo.cases import synthetic_keypoints
from trajbench.planners.ppo import make_config, train
from trajbench.planners.ppo.batch_env import BatchedCorrectionEnv
from trajbench.planners.ppo.batch_training import (
    _collect,
    _Learner,
    _update,
    _update_stacked,
)
from trajbench.planners.ppo.env import TrajectoryCorrectionEnv
from trajbench.planners.ppo.stacked import StackedUpdate, stack_key
from trajbench.planners.ppo.training import deterministic_torch

TOL = 1e-6
"""The stacked step and ``PPO.train`` agree to this, relative or absolute (float32: the value
loss of unscaled returns is of order 1e4, an unclipped gradient of order 10)."""

SEEDS = (3, 4, 5)
ENT_COEF = (0.01, 0.05, 0.0)
"""Each seed its own entropy coefficient (eq. 5 adapts them apart)."""
MAX_GRAD_NORM = (0.5, 1e-3, 1e6)
"""Each seed its own gradient clip: SB3's 0.5, one that always binds, one that never does."""
EPISODES = (0, 200, 400)
"""Each seed its own learning rate (episodes before the update: 0, 1 and 2 decays): one Adam
call per seed; with one learning rate, one call on the stacked tensors."""

BUFFER_FIELDS = ("observations", "actions", "rewards", "episode_starts", "values", "log_probs",
                 "advantages", "returns")  # fmt: skip
LOGGED = ("train/entropy_loss", "train/policy_gradient_loss", "train/value_loss",
          "train/approx_kl", "train/clip_fraction", "train/loss", "train/explained_variance",
          "train/std", "train/n_updates", "train/clip_range", "train/learning_rate")  # fmt: skip


BINDING_LOG_STD = (-1.1, -0.9)
"""log σ bounds that the clamp meets in some rows once training moves log σ (from -1)."""


def _group(
    limits, sampling: str, log_std_bounds=(-5.0, 1.0)
) -> tuple[list[_Learner], BatchedCorrectionEnv]:
    config = make_config("test", sampling=sampling)
    # two minibatches per epoch, two epochs; a learning rate at which the ratio clip binds
    ppo = replace(config.ppo, n_steps=32, batch_size=16, n_epochs=2, learning_rate=3e-3,
                  log_std_bounds=log_std_bounds)  # fmt: skip
    config = replace(config, ppo=ppo)
    problem = TrajectoryCorrectionEnv(synthetic_keypoints(), limits, config)
    learners = [_Learner.build(problem, config, s) for s in SEEDS]
    return learners, BatchedCorrectionEnv([problem] * len(SEEDS), list(SEEDS))


def _per_seed_settings(learners: list[_Learner], episodes_before=EPISODES) -> None:
    for learner, ent, norm, episodes in zip(learners, ENT_COEF, MAX_GRAD_NORM, episodes_before,
                                            strict=True):  # fmt: skip
        learner.model.ent_coef = ent
        learner.model.max_grad_norm = norm
        learner.episodes_before = episodes


@pytest.mark.parametrize(
    ("episodes", "onednn", "bounds"),
    [(EPISODES, None, (-5.0, 1.0)), ((0, 0, 0), None, (-5.0, 1.0)),
     ((0, 0, 0), False, (-5.0, 1.0)), ((0, 0, 0), None, BINDING_LOG_STD)],
    ids=["own-lr", "one-lr", "bmm-only", "log-std-clamped"],
)  # fmt: skip
@pytest.mark.parametrize("sampling", ["continuous", "random"], ids=["t~U(0,1)", "grid-t"])
def test_stacked_step_is_stable_baselines3s_update(
    profile_limits, sampling, episodes, onednn, bounds
) -> None:
    """Three updates in a row; under continuous t the stack evaluates the rollouts and the
    first minibatch of each update takes that pass."""
    with deterministic_torch():
        plain, plain_env = _group(profile_limits, sampling, bounds)
        stacked, stacked_env = _group(profile_limits, sampling, bounds)
        stack = StackedUpdate([learner.model for learner in stacked], onednn=onednn)
        total = 10 * plain[0].model.n_steps
        clipped = 0.0
        for update in range(3):
            _collect(plain, plain_env, plain[0].model.n_steps)
            _collect(stacked, stacked_env, stacked[0].model.n_steps, [(stack, [0, 1, 2])])
            for a, b in zip(plain, stacked, strict=True):  # the same rollout for both
                for name in BUFFER_FIELDS:
                    getattr(b.model.rollout_buffer, name)[:] = getattr(a.model.rollout_buffer, name)
            _per_seed_settings(plain, episodes)
            _per_seed_settings(stacked, episodes)
            for learner in plain:
                _update(learner, total)
            _update_stacked(stacked, stack, total)
            for s, (a, b) in enumerate(zip(plain, stacked, strict=True)):
                where = f"update {update}, seed {SEEDS[s]}"
                want, got = a.model.logger.name_to_value, b.model.logger.name_to_value
                for key in LOGGED:
                    assert_allclose(
                        got[key], want[key], rtol=TOL, atol=TOL, err_msg=f"{where}: {key}"
                    )
                clipped += want["train/clip_fraction"]
                assert a.model._n_updates == b.model._n_updates == (update + 1) * 2
                pa, pb = dict(a.model.policy.named_parameters()), b.model.policy.named_parameters()
                for name, param in pb:
                    assert_allclose(param.detach().numpy(), pa[name].detach().numpy(), rtol=0,
                                    atol=TOL, err_msg=f"{where}: {name}")  # fmt: skip
                    sa = a.model.policy.optimizer.state[pa[name]]
                    sb = b.model.policy.optimizer.state[param]
                    assert float(sa["step"]) == float(sb["step"]) == (update + 1) * 4
                    for moment in ("exp_avg", "exp_avg_sq"):
                        assert_allclose(sb[moment].numpy(), sa[moment].numpy(), rtol=TOL, atol=TOL,
                                        err_msg=f"{where}: Adam {moment} of {name}")  # fmt: skip
                lr_a = a.model.policy.optimizer.param_groups[0]["lr"]
                assert b.model.policy.optimizer.param_groups[0]["lr"] == lr_a
                assert a.shuffle.get_state()[2] == b.shuffle.get_state()[2], "same shuffles"
        if bounds == BINDING_LOG_STD:
            raw = stack._forward(
                th.as_tensor(
                    np.stack([lr.model.rollout_buffer.observations[:, 0] for lr in stacked])
                )
            ).log_std_raw
            assert ((raw < bounds[0]) | (raw > bounds[1])).any(), "the log σ clamp binds"
            assert ((raw >= bounds[0]) & (raw <= bounds[1])).any(), "and passes some rows"
        stack.release()
    assert stack.reused_passes == (3 if sampling == "continuous" else 0)
    assert clipped > 0, "the ratio clip binds in some minibatch"
    lrs = {a.model.policy.optimizer.param_groups[0]["lr"] for a in plain}
    assert len(lrs) == len(set(episodes)), "each seed its own learning rate, or one for all"


def test_gradient_clipping_is_per_seed(profile_limits) -> None:
    """A clip that binds on one seed leaves the others' gradients alone: the step of the seed
    whose clip never binds equals that seed's step alone."""
    with deterministic_torch():
        together, env = _group(profile_limits, "continuous")
        alone, _ = _group(profile_limits, "continuous")
        alone = alone[2:]
        _collect(together, env, 32)
        _collect(alone, BatchedCorrectionEnv([alone[0].problem], [SEEDS[2]]), 32)
        _per_seed_settings(together)
        alone[0].model.max_grad_norm = MAX_GRAD_NORM[2]
        alone[0].model.ent_coef = ENT_COEF[2]
        alone[0].episodes_before = EPISODES[2]
        stacks = [StackedUpdate([lr.model for lr in together]), StackedUpdate([alone[0].model])]
        _update_stacked(together, stacks[0], 320)
        _update_stacked(alone, stacks[1], 320)
        for stack in stacks:
            stack.release()
    norms = [lr.model.logger.name_to_value["train/loss"] for lr in together]
    assert np.isfinite(norms).all()
    for (name, a), b in zip(together[2].model.policy.named_parameters(),
                            alone[0].model.policy.parameters(), strict=True):  # fmt: skip
        assert th.equal(a, b), f"{name}: the seed's step does not depend on the others"


@pytest.mark.parametrize("sampling", ["continuous", "random"])
def test_a_seeds_training_does_not_depend_on_the_stack(profile_limits, monkeypatch,
                                                       sampling) -> None:  # fmt: skip
    """Rollouts evaluated by the stack, and with one learning rate Adam on the stacked
    tensors: seed 5's parameters and Adam state after two updates are the same bits alone,
    among 3 seeds and among 5 (batched products of other batch sizes, values of states padded
    to other counts, stacked small tensors that reach past one vector: none may show)."""
    from trajbench.planners.ppo import stacked

    calls: list[int] = []
    adam = stacked._adam
    monkeypatch.setattr(stacked, "_adam", lambda group, params, *rest: (
        calls.append(len(params)), adam(group, params, *rest)))  # fmt: skip
    config = make_config("test", sampling=sampling)
    config = replace(config, ppo=replace(config.ppo, n_steps=32, batch_size=16, n_epochs=2,
                                         learning_rate=3e-3))  # fmt: skip
    problem = TrajectoryCorrectionEnv(synthetic_keypoints(), profile_limits, config)
    results = []
    with deterministic_torch():
        for seeds in ((5,), (4, 5, 6), (3, 4, 5, 6, 7)):
            learners = [_Learner.build(problem, config, s) for s in seeds]
            env = BatchedCorrectionEnv([problem] * len(seeds), list(seeds))
            stack = StackedUpdate([lr.model for lr in learners])
            for _ in range(2):
                _collect(learners, env, 32, [(stack, list(range(len(seeds))))])
                _update_stacked(learners, stack, 320)
            stack.release()
            model = learners[seeds.index(5)].model
            state = model.policy.optimizer.state
            results.append([(name, p.detach().clone(), state[p]["exp_avg_sq"].clone(),
                             float(state[p]["step"])) for name, p in
                            model.policy.named_parameters()])  # fmt: skip
    whole = len(stack._whole)
    assert 0 < whole < len(stack._order), "some tensors stacked, some per seed"
    assert calls[:2] == [whole, 1 * (len(stack._order) - whole)], "alone: two calls"
    assert calls[-2:] == [whole, 5 * (len(stack._order) - whole)], "five seeds: two calls"
    for other in results[1:]:
        for (name, p, v, step), (_, q, w, other_step) in zip(results[0], other, strict=True):
            assert th.equal(p, q) and th.equal(v, w), name
            assert step == other_step == 8


def test_release_gives_each_model_its_own_parameters(profile_limits) -> None:
    with deterministic_torch():
        learners, _ = _group(profile_limits, "continuous")
        models = [lr.model for lr in learners]
        stack = StackedUpdate(models)
        log_std = stack.params["log_std"]
        assert models[1].policy.log_std.data_ptr() != models[0].policy.log_std.data_ptr()
        with th.no_grad():
            log_std[1] += 1.0  # a view while stacked: the model sees the stack
        assert th.equal(models[1].policy.log_std, log_std[1])
        stack.release()
        with th.no_grad():
            log_std[1] += 1.0
        assert not th.equal(models[1].policy.log_std, log_std[1])
        with pytest.raises(RuntimeError, match="released"):
            stack.train([[np.arange(32)] * 2] * 3)


def test_a_model_the_step_does_not_implement_is_trained_by_ppo_train(profile_limits) -> None:
    with deterministic_torch():
        learners, _ = _group(profile_limits, "continuous")
    assert stack_key(learners[0].model) == stack_key(learners[1].model) is not None
    learners[0].model.target_kl = 0.01  # KL early stop: PPO.train's own loop
    assert stack_key(learners[0].model) is None
    with pytest.raises(ValueError, match="cannot share"):
        StackedUpdate([lr.model for lr in learners])


def test_the_stacked_and_the_plain_update_plan_alike(profile_limits) -> None:
    """Training with either update gives plans within float32 rounding of each other."""
    config = make_config("test")
    plain = replace(config, ppo=replace(config.ppo, stacked_update=False))
    a = train(synthetic_keypoints(), profile_limits, config=plain, seed=1).trajectory(0.01)
    b = train(synthetic_keypoints(), profile_limits, config=config, seed=1).trajectory(0.01)
    assert_allclose(b.q, a.q, rtol=0, atol=1e-5)


@pytest.mark.parametrize("change", ["parameters", "states"])
def test_the_rollouts_pass_serves_only_the_same_states_and_parameters(
    profile_limits, change
) -> None:
    """A write to a parameter after the rollout, or other states in the buffers, and the first
    minibatch runs the networks again: the step equals the one without a kept pass."""
    with deterministic_torch():
        kept, env = _group(profile_limits, "continuous")
        fresh, fresh_env = _group(profile_limits, "continuous")
        stacks = [StackedUpdate([lr.model for lr in group]) for group in (kept, fresh)]
        _collect(kept, env, 32, [(stacks[0], [0, 1, 2])])
        _collect(fresh, fresh_env, 32)
        for a, b in zip(fresh, kept, strict=True):
            for name in BUFFER_FIELDS:
                getattr(b.model.rollout_buffer, name)[:] = getattr(a.model.rollout_buffer, name)
        for group in (kept, fresh):
            if change == "parameters":
                with th.no_grad():
                    group[1].model.policy.log_std.add_(0.25)
            else:
                group[0].model.rollout_buffer.observations[0, 0, 0] += 0.125
        for group, stack in zip((kept, fresh), stacks, strict=True):
            _update_stacked(group, stack, 320)
            stack.release()
    assert stacks[0].reused_passes == stacks[1].reused_passes == 0
    for a, b in zip(kept, fresh, strict=True):
        for (name, pa), pb in zip(a.model.policy.named_parameters(), b.model.policy.parameters(),
                                  strict=True):  # fmt: skip
            assert th.equal(pa, pb), name


def test_without_onednn_the_products_are_batched(monkeypatch) -> None:
    """A oneDNN that fails (a missing or broken build) leaves the batched products."""
    from trajbench.planners.ppo import stacked

    def broken(*args, **kwargs):
        raise RuntimeError("no oneDNN here")

    stacked.onednn_available.cache_clear()
    monkeypatch.setattr(th.ops.mkldnn, "_linear_pointwise", broken)
    try:
        assert not stacked.onednn_available()
    finally:
        stacked.onednn_available.cache_clear()
