"""The batched training loop: stable-baselines3's PPO update, rollouts computed as one batch.

Each rollout of ``n_steps`` interactions (Algorithm 1's episode of 128 random-t interactions in
the ``paper`` profile) is collected without stepping an environment one interaction at a time:

1. the policy and value networks are evaluated once: on the M training-grid states when the
   states are grid points, else (Algorithm 1's t ~ U(0, 1)) on the rollout's own states, whose
   times are drawn before any action (``docs/ppo.md`` §2);
2. the exploration noise of the whole rollout is drawn at once from the seed's own generator, so
   the action of interaction k at state s is mean(s) + σ(s) · ε_k;
3. :class:`~trajbench.planners.ppo.batch_env.BatchedCorrectionEnv` computes the rewards of all
   interactions of every copy in a few NumPy calls;
4. the interactions go into the model's own ``RolloutBuffer`` in time order, stable-baselines3
   computes the GAE advantages (γ, λ of Table 1) and runs its ``PPO.train`` update.

Several seeds and several trials train in lockstep in one process (:func:`train_jobs`): one
batched environment computes every copy's rollout, and each model then takes its own update.
Each model keeps its own generators (exploration noise, and the NumPy global state that
stable-baselines3 shuffles minibatches with), so a seed's result does not depend on which other
seeds or trials train beside it. :func:`train` is the entry point for one trial, either loop.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import numpy as np
import torch as th
from numpy.typing import NDArray
from stable_baselines3 import PPO

from trajbench.errors import InputError
from trajbench.planners.ppo.batch_env import BatchedCorrectionEnv
from trajbench.planners.ppo.callbacks import EpisodeStepDecay, TrainingMonitor
from trajbench.planners.ppo.config import PPOConfig
from trajbench.planners.ppo.env import TrajectoryCorrectionEnv
from trajbench.planners.ppo.kinematics import ArmLengths
from trajbench.planners.ppo.policy import (
    StateDependentStdPolicy,
    gaussian_entropy,
    gaussian_log_prob,
)
from trajbench.planners.ppo.reward import ACTION_DIM, RewardFactory
from trajbench.planners.ppo.stacked import StackedUpdate, stack_key
from trajbench.planners.ppo.training import (
    SeedRun,
    TrainedPolicy,
    build_model,
    deterministic_torch,
    evaluation_returns,
    train_seed,
)
from trajbench.types import Keypoints, Limits

NOISE_STREAM = 0x5EED
"""Spawn key of a seed's exploration-noise generator (kept apart from its other streams)."""


@dataclass(frozen=True)
class TrainingJob:
    """One trial to train on: what :func:`~trajbench.planners.ppo.training.train` takes.

    Attributes:
        keypoints: the K x 4 keypoints [rad] and their times [s].
        limits: the joint limits.
        config: reward, environment and PPO settings; ``config.ppo.seeds`` seeds are trained.
        seed: base seed (seeds seed, seed + 1, ...).
        arm: segment lengths of the manipulability term (the profile's defaults unless given).
    """

    keypoints: Keypoints
    limits: Limits
    config: PPOConfig
    seed: int
    arm: ArmLengths = field(default_factory=ArmLengths.from_defaults)

    def __post_init__(self) -> None:
        if not isinstance(self.config, PPOConfig):
            raise InputError(
                f"expected a PPOConfig, got {type(self.config).__name__}", field="config"
            )
        if not (isinstance(self.seed, int | np.integer) and self.seed >= 0):
            raise InputError(f"must be an integer >= 0, got {self.seed!r}", field="seed")
        object.__setattr__(self, "seed", int(self.seed))


@dataclass
class _Learner:
    """One seed of one job in the lockstep loop."""

    problem: TrajectoryCorrectionEnv
    config: PPOConfig
    seed: int
    model: PPO
    schedule: EpisodeStepDecay
    monitor: TrainingMonitor
    noise: np.random.Generator
    shuffle: np.random.RandomState  # the state SB3 shuffles minibatches with (NumPy's global)
    obs: NDArray
    curve: list[float] = field(default_factory=list)  # return of every finished episode
    episodes_before: int = 0  # episodes finished before the latest rollout
    done: bool = False
    seconds: float = 0.0

    @property
    def policy(self) -> StateDependentStdPolicy:
        """The model's policy (``build_model`` makes it a :class:`StateDependentStdPolicy`)."""
        return cast(StateDependentStdPolicy, self.model.policy)

    @classmethod
    def build(cls, problem: TrajectoryCorrectionEnv, config: PPOConfig, seed: int) -> _Learner:
        model, schedule = build_model(problem, config, seed)  # seeds NumPy's global state
        shuffle = np.random.RandomState()  # SB3 shuffles minibatches with the global state
        shuffle.set_state(np.random.get_state())  # noqa: NPY002
        p = config.ppo
        monitor = TrainingMonitor.for_settings(schedule, config, ACTION_DIM)
        monitor.init_callback(model)
        total = p.episodes * p.n_steps
        model._setup_learn(total_timesteps=total)  # logger, counters (the env is never stepped)
        noise = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(NOISE_STREAM,)))
        return cls(problem, config, seed, model, schedule, monitor, noise, shuffle,
                   problem.grid_observations)  # fmt: skip


def advantages(
    rewards: NDArray,
    values: NDArray,
    episode_starts: NDArray,
    last_values: NDArray,
    dones: NDArray,
    gamma: NDArray,
    gae_lambda: NDArray,
) -> NDArray:
    """GAE(λ) advantages of several copies' rollouts at once, as stable-baselines3 computes them.

    The recursion of ``RolloutBuffer.compute_returns_and_advantage``, in the same float32
    operations and order, over the copies' columns together (the tests check equality).

    Args:
        rewards: rewards (bootstrapped at truncations), float32, shape (n, copies).
        values: value estimates V(s_k), float32, shape (n, copies).
        episode_starts: 1 where an interaction starts an episode, float32, shape (n, copies).
        last_values: V of each copy's state after the rollout, float32, shape (copies,).
        dones: 1 where a copy's last interaction ended its episode, shape (copies,).
        gamma: γ of each copy, shape (copies,).
        gae_lambda: λ of each copy, shape (copies,).

    Returns:
        The advantages, float32, shape (n, copies).
    """
    g = np.asarray(gamma, dtype=float)
    discount = g.astype(np.float32)
    trace = (g * np.asarray(gae_lambda, dtype=float)).astype(np.float32)
    # The recursion's inputs at every step at once (elementwise: the same float32 operations):
    # whether the next state continues the episode, and its value.
    not_done = np.concatenate([1.0 - episode_starts[1:],
                               (1.0 - np.asarray(dones).astype(np.float32))[None]])  # fmt: skip
    following = np.concatenate([values[1:], np.asarray(last_values, dtype=np.float32)[None]])
    delta = rewards + discount * following * not_done - values
    carry = trace * not_done
    out = np.empty_like(delta)
    last = np.zeros_like(delta[0])
    for step in reversed(range(values.shape[0])):
        last = delta[step] + carry[step] * last
        out[step] = last
    return out


@dataclass(frozen=True)
class _Outputs:
    """A policy's outputs at a list of states: mean action and log σ (n, 5), values (n,), and
    the states themselves (n, obs_dim)."""

    mean: th.Tensor
    log_std: th.Tensor
    value: NDArray
    obs: NDArray


def _outputs(learner: _Learner, on_grid: _Outputs | None, grid: NDArray, tau: NDArray) -> _Outputs:
    """The learner's outputs at the states (grid index, τ): gathered from its outputs on the
    training grid (``on_grid``, grid sampling), or one network call at the states' own times
    (continuous sampling)."""
    if on_grid is not None:
        return _Outputs(on_grid.mean[grid], on_grid.log_std[grid], on_grid.value[grid],
                        on_grid.obs[grid])  # fmt: skip
    problem = learner.problem
    obs = problem.reference.observations(tau, problem.include_velocity)
    mean, log_std, value = learner.policy.grid_outputs(th.as_tensor(obs))
    return _Outputs(mean, log_std, value.numpy(), obs)


def _collect(
    learners: list[_Learner],
    env: BatchedCorrectionEnv,
    n: int,
    stacks: Sequence[tuple[StackedUpdate, list[int]]] = (),
) -> None:
    """One rollout of ``n`` interactions for every copy, into the buffers of the learners that
    are still training (``env`` holds one copy per learner, in order).

    Under continuous sampling, the learners of each stacked update in ``stacks`` (the stack and
    the learners' indices, in its order) are evaluated by that stack
    (:meth:`~trajbench.planners.ppo.stacked.StackedUpdate.rollout_outputs`): one pass for all
    of them, which the update's first minibatch then reuses.
    """
    start = time.perf_counter()
    on_grid: list[_Outputs | None] = []
    for learner in learners:
        if learner.problem.continuous:
            on_grid.append(None)
            continue
        mean, log_std, value = learner.policy.grid_outputs(th.as_tensor(learner.obs))
        on_grid.append(_Outputs(mean, log_std, value.numpy(), learner.obs))
    noise = [lr.noise.standard_normal((n, ACTION_DIM), dtype=np.float32) for lr in learners]
    at: list[_Outputs] = []

    fused = [(stack, members) for stack, members in stacks
             if all(on_grid[c] is None for c in members)]  # fmt: skip

    def act(grid: NDArray, tau: NDArray) -> NDArray:
        outs: list[_Outputs | None] = [None] * len(learners)
        for stack, members in fused:
            obs = np.stack([learners[c].problem.reference.observations(
                tau[c], learners[c].problem.include_velocity) for c in members])  # fmt: skip
            mean, log_std, value = stack.rollout_outputs(th.from_numpy(obs))
            for k, c in enumerate(members):
                outs[c] = _Outputs(mean[k], log_std[k], value[k].numpy(), obs[k])
        at[:] = [_outputs(lr, o, g, t) if out is None else out
                 for lr, o, g, t, out in zip(learners, on_grid, grid, tau, outs,
                                             strict=True)]  # fmt: skip
        return np.stack(
            [o.mean.numpy() + th.exp(o.log_std).numpy() * e for o, e in zip(at, noise, strict=True)]
        )

    rollout = env.run(n, act)
    value_at = np.stack([o.value for o in at])  # (copies, n)
    rewards = rollout.rewards.astype(np.float32)
    last_values = np.empty(len(learners), dtype=np.float32)
    bootstraps = [rollout.truncated[c] & ~rollout.terminated[c]  # SB3's time-limit rule
                  for c in range(len(learners))]  # fmt: skip
    taus = [np.append(rollout.next_tau[c][b], rollout.next_state_tau[c])
            for c, b in enumerate(bootstraps)]  # fmt: skip
    following: dict[int, NDArray] = {}
    for stack, members in fused:  # the values after the rollout: one pass a stack
        obs = [th.from_numpy(learners[c].problem.reference.observations(
            taus[c], learners[c].problem.include_velocity)) for c in members]  # fmt: skip
        following |= {c: v.numpy() for c, v in zip(members, stack.values(obs), strict=True)}
    for c, learner in enumerate(learners):
        bootstrap = bootstraps[c]
        if c not in following:
            grid = np.append(rollout.next_grid_index[c][bootstrap], rollout.next_index[c])
            following[c] = _outputs(learner, on_grid[c], grid, taus[c]).value
        rewards[c, bootstrap] += learner.model.gamma * following[c][:-1]
        last_values[c] = following[c][-1]
    advantage = advantages(
        rewards.T,
        value_at.T,
        rollout.episode_start.T.astype(np.float32),
        last_values,
        rollout.done,
        np.array([lr.model.gamma for lr in learners]),
        np.array([lr.model.gae_lambda for lr in learners]),
    )
    active = [c for c, learner in enumerate(learners) if not learner.done]
    shared = (time.perf_counter() - start) / max(len(active), 1)
    for c in active:
        learner = learners[c]
        begin = time.perf_counter()
        model, here = learner.model, at[c]
        actions = rollout.actions[c].astype(np.float32)
        log_prob = gaussian_log_prob(here.mean, here.log_std, th.as_tensor(actions))
        mean_entropy = float(gaussian_entropy(here.log_std).mean())
        buffer = model.rollout_buffer
        buffer.reset()
        buffer.observations[:, 0] = here.obs
        buffer.actions[:, 0] = actions
        buffer.rewards[:, 0] = rewards[c]
        buffer.episode_starts[:, 0] = rollout.episode_start[c]
        buffer.values[:, 0] = value_at[c]
        buffer.log_probs[:, 0] = log_prob.numpy()
        buffer.advantages[:, 0] = advantage[:, c]
        buffer.returns = buffer.advantages + buffer.values
        buffer.pos, buffer.full = n, True
        learner.episodes_before = len(learner.curve)
        learner.curve.extend(rollout.episode_rewards[c])
        learner.monitor.adapt_entropy(mean_entropy)  # eq. 5, before the update as SB3's hook
        model.num_timesteps += n
        learner.seconds += time.perf_counter() - begin + shared


def _update(learner: _Learner, total_timesteps: int) -> None:
    """Stable-baselines3's PPO update on the learner's buffer, with its own NumPy state."""
    begin = time.perf_counter()
    model = learner.model
    _progress(learner, total_timesteps)
    outer = np.random.get_state()  # noqa: NPY002 - the state SB3 shuffles with
    np.random.set_state(learner.shuffle.get_state())  # noqa: NPY002
    try:
        model.train()
    finally:
        learner.shuffle.set_state(np.random.get_state())  # noqa: NPY002
        np.random.set_state(outer)  # noqa: NPY002
    learner.seconds += time.perf_counter() - begin


def _progress(learner: _Learner, total_timesteps: int) -> None:
    """The schedules' inputs before an update: the episodes before the rollout (Algorithm 1:
    decay after the update) and SB3's progress."""
    learner.schedule.episodes = learner.episodes_before
    learner.model._update_current_progress_remaining(learner.model.num_timesteps, total_timesteps)


def _update_stacked(learners: list[_Learner], stack: StackedUpdate, total_timesteps: int) -> None:
    """The PPO update of ``learners`` (the models of ``stack``, in order) as one stacked step,
    each minibatch order drawn from the learner's own NumPy state as ``RolloutBuffer.get``
    draws it."""
    begin = time.perf_counter()
    orders = []
    for learner in learners:
        _progress(learner, total_timesteps)
        model = learner.model
        n = model.rollout_buffer.buffer_size * model.rollout_buffer.n_envs
        orders.append([learner.shuffle.permutation(n) for _ in range(model.n_epochs)])
    stack.train(orders)
    share = (time.perf_counter() - begin) / len(learners)
    for learner in learners:
        learner.seconds += share


class _Updates:
    """The PPO updates of the lockstep loop: stacked steps over the learners that can share
    one (``ppo.stacked_update`` and the same :func:`stack_key`), ``PPO.train`` for the rest.

    A stack is rebuilt when the set of learners still training changes.
    """

    def __init__(self) -> None:
        self.stacks: dict[tuple[int, ...], StackedUpdate] = {}
        self._keys: dict[int, tuple[object, ...] | None] = {}  # stack_key by id(model)

    def _key(self, learner: _Learner) -> tuple[object, ...] | None:
        """The learner's :func:`stack_key` (None: not stacked), found once per model (its
        policy, optimizer and options do not change while it trains)."""
        if not learner.config.ppo.stacked_update:
            return None
        model = learner.model
        if id(model) not in self._keys:
            self._keys[id(model)] = stack_key(model)
        return self._keys[id(model)]

    def prepare(self, learners: list[_Learner]) -> list[tuple[StackedUpdate, list[int]]]:
        """The stacks of the learners that are not done (built or rebuilt as needed), each
        with its learners' indices; the learners that are in none train by ``PPO.train``."""
        groups: dict[object, list[int]] = {}
        for c, learner in enumerate(learners):
            key = self._key(learner)
            if not learner.done and key is not None:
                groups.setdefault(key, []).append(c)
        wanted = {tuple(members) for members in groups.values()}
        for members in [m for m in self.stacks if m not in wanted]:
            self.stacks.pop(members).release()
        for members in wanted:
            if members not in self.stacks:
                self.stacks[members] = StackedUpdate([learners[c].model for c in members])
        return [(self.stacks[m], list(m)) for m in sorted(wanted)]

    def run(self, learners: list[_Learner], total_timesteps: int) -> None:
        """One update of every learner that is not done."""
        stacks = self.prepare(learners)
        stacked = {c for _, members in stacks for c in members}
        for c, learner in enumerate(learners):
            if not learner.done and c not in stacked:
                _update(learner, total_timesteps)
        for stack, members in stacks:
            _update_stacked([learners[c] for c in members], stack, total_timesteps)

    def release(self) -> None:
        """Every model back on its own parameters."""
        for stack in self.stacks.values():
            stack.release()
        self.stacks.clear()


def _train_lockstep(
    jobs: Sequence[TrainingJob], reward: RewardFactory | None
) -> list[list[SeedRun]]:
    """Train every seed of ``jobs`` (same ``n_steps`` and budget) side by side.

    A seed trains on every rollout until ``config.ppo.episodes`` of its episodes have ended,
    including the rollout in which the last of them ends; seeds that are done sit out while the
    others finish (their copies are still computed, and not used).
    """
    learners: list[_Learner] = []
    owner: list[int] = []
    for j, job in enumerate(jobs):
        problem = TrajectoryCorrectionEnv(job.keypoints, job.limits, job.config, job.arm, reward)
        for k in range(job.config.ppo.seeds):
            learners.append(_Learner.build(problem, job.config, job.seed + k))
            owner.append(j)
    p = jobs[0].config.ppo
    env = BatchedCorrectionEnv([lr.problem for lr in learners], [lr.seed for lr in learners])
    total = p.episodes * max(lr.problem.episode_length for lr in learners)
    updates = _Updates()
    try:
        while not all(lr.done for lr in learners):
            _collect(learners, env, p.n_steps, updates.prepare(learners))
            updates.run(learners, total)  # every full rollout, the one that ends the budget too
            for learner in learners:
                if not learner.done and len(learner.curve) >= p.episodes:
                    learner.done = True
                    del learner.curve[p.episodes :]
    finally:
        updates.release()
    returns = evaluation_returns([lr.problem for lr in learners], [lr.model for lr in learners])
    runs: list[list[SeedRun]] = [[] for _ in jobs]
    for j, learner, eval_return in zip(owner, learners, returns, strict=True):
        runs[j].append(
            SeedRun(
                seed=learner.seed,
                model=learner.model,
                curve=learner.curve,
                eval_return=eval_return,
                env_steps=int(learner.model.num_timesteps),
                train_time_s=learner.seconds,
                entropy=learner.monitor.entropy_history,
                ent_coef=learner.monitor.ent_coef_history,
                losses=learner.monitor.losses(),
            )
        )
    return runs


def train_jobs(
    jobs: Sequence[TrainingJob], *, reward: RewardFactory | None = None
) -> list[TrainedPolicy]:
    """Train several trials (each with its ``config.ppo.seeds`` seeds) in one process.

    Jobs with ``loop="batched"`` and the same ``n_steps`` and budget train in lockstep: one
    batched environment for all their seeds, then one PPO update per seed. Stepwise jobs train
    one seed after the other. A seed's result is the same whichever jobs it is trained with.

    Args:
        jobs: the trials.
        reward: builds each trial's reward; None: the reward of each job's ``config.variant``
            (:func:`~trajbench.planners.ppo.paper_reward.reward_for`); any
            :class:`~trajbench.planners.ppo.reward.BatchReward` serves.

    Returns:
        One trained policy per job, in order.
    """
    runs: dict[int, list[SeedRun]] = {}
    groups: dict[tuple[int, int], list[int]] = {}
    with deterministic_torch():
        for j, job in enumerate(jobs):
            p = job.config.ppo
            if p.loop == "batched":
                groups.setdefault((p.n_steps, p.episodes), []).append(j)
            else:
                seeds = range(job.seed, job.seed + p.seeds)
                runs[j] = [train_seed(job.keypoints, job.limits, job.config, s, job.arm, reward)
                           for s in seeds]  # fmt: skip
        for members in groups.values():
            for j, seed_runs in zip(members, _train_lockstep([jobs[j] for j in members], reward),
                                    strict=True):  # fmt: skip
                runs[j] = seed_runs
    return [
        TrainedPolicy(job.keypoints, job.limits, job.config, job.arm, runs[j])
        for j, job in enumerate(jobs)
    ]


def train(
    keypoints: Keypoints,
    limits: Limits,
    *,
    config: PPOConfig,
    seed: int,
    out_dir: str | Path | None = None,
    arm: ArmLengths | None = None,
    reward: RewardFactory | None = None,
) -> TrainedPolicy:
    """Train PPO on one trial without planning (``trajbench train-ppo``).

    The ``config.ppo.seeds`` seeds train side by side in one batched loop (``loop="batched"``)
    or one after the other in stable-baselines3's own loop (``loop="stepwise"``); see
    :func:`~trajbench.planners.ppo.batch_training.train_jobs` for several trials at once.

    Args:
        keypoints: the K x 4 keypoints [rad] and their times [s].
        limits: the joint limits.
        config: reward, environment and PPO settings (see :func:`make_config`).
        seed: base seed; ``config.ppo.seeds`` seeds seed, seed + 1, ... are trained.
        out_dir: when given, the trained policy is saved there (:meth:`TrainedPolicy.save`).
        arm: segment lengths of the manipulability term (profile defaults when None).
        reward: builds the trial's reward; None: the reward of ``config.variant``.

    Returns:
        The trained policy; ``.trajectory(dt)`` plans, ``.save(path)`` stores it.
    """
    job = TrainingJob(keypoints, limits, config, int(seed), arm or ArmLengths.from_defaults())
    trained = train_jobs([job], reward=reward)[0]
    if out_dir is not None:
        trained.save(out_dir)
    return trained
