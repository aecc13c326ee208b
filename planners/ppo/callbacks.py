"""Training-time schedules of Table 1 and eq. 5, and the training-curve recorder (Fig. 8).

- :class:`EpisodeStepDecay`: the learning rate lr_0 · decay^⌊episodes / every⌋ (5 % every 200
  episodes), a schedule SB3 evaluates before each update; the callback counts the episodes.
- :class:`TrainingMonitor`: records each episode's reward, advances the episode count, stops
  training after the episode budget, and after every rollout adapts the entropy coefficient
  toward the target entropy (eq. 5): α ← clip(α · exp(-κ (H - H_target)), α_min, α_max), with H
  the mean entropy of the policy over the rollout's states.
"""

from __future__ import annotations

import math
from typing import Any

import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from trajbench.planners.ppo.config import PPOHyperparameters


class EpisodeStepDecay:
    """Learning rate that decays by a factor every ``every`` episodes (picklable).

    Args:
        initial: learning rate at episode 0.
        decay: factor applied every ``every`` episodes, in (0, 1].
        every: episodes between two decays.
    """

    def __init__(self, initial: float, decay: float, every: int) -> None:
        self.initial = float(initial)
        self.decay = float(decay)
        self.every = int(every)
        self.episodes = 0

    def value(self, episodes: int) -> float:
        """The learning rate after ``episodes`` episodes."""
        return self.initial * self.decay ** (episodes // self.every)

    def __call__(self, progress_remaining: float) -> float:
        """SB3's schedule interface; the value depends on the episode count, not on progress."""
        return self.value(self.episodes)


def adapted_entropy_coefficient(
    coef: float, entropy: float, target: float, rate: float, bounds: tuple[float, float]
) -> float:
    """Eq. 5: α · exp(-κ (H - H_target)), clipped to ``bounds``.

    Args:
        coef: current α.
        entropy: mean policy entropy H [nats].
        target: target entropy H_target [nats].
        rate: κ.
        bounds: (α_min, α_max).
    """
    return float(min(max(coef * math.exp(-rate * (entropy - target)), bounds[0]), bounds[1]))


class TrainingMonitor(BaseCallback):
    """Episode rewards, episode-count schedule, episode budget and eq. 5's entropy adaptation.

    Args:
        schedule: the learning-rate schedule whose episode count this callback advances.
        episodes: stop after this many episodes.
        target_entropy: H_target [nats] (for the whole action vector).
        rate: κ of eq. 5.
        bounds: (α_min, α_max).
    """

    def __init__(
        self,
        schedule: EpisodeStepDecay,
        episodes: int,
        target_entropy: float,
        rate: float,
        bounds: tuple[float, float],
    ) -> None:
        super().__init__(verbose=0)
        self.schedule = schedule
        self.episodes = episodes
        self.target_entropy = target_entropy
        self.rate = rate
        self.bounds = bounds
        self.episode_rewards: list[float] = []
        self.episode_lengths: list[int] = []
        self.entropy_history: list[float] = []
        self.ent_coef_history: list[float] = []

    @classmethod
    def for_settings(
        cls, schedule: EpisodeStepDecay, ppo: PPOHyperparameters, action_dim: int
    ) -> TrainingMonitor:
        """The monitor of ``ppo``'s budget and eq. 5 settings for an action of ``action_dim``."""
        return cls(schedule, ppo.episodes, ppo.target_entropy_per_dim * action_dim,
                   ppo.ent_adapt_rate, ppo.ent_coef_bounds)  # fmt: skip

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            episode = info.get("episode")
            if episode is not None:
                self.episode_rewards.append(float(episode["r"]))
                self.episode_lengths.append(int(episode["l"]))
        self.schedule.episodes = len(self.episode_rewards)
        return len(self.episode_rewards) < self.episodes

    def _on_rollout_end(self) -> None:
        model: Any = self.model  # an on-policy algorithm (PPO): rollout buffer, ent_coef
        obs = model.rollout_buffer.observations
        policy = model.policy
        with th.no_grad():
            tensor = th.as_tensor(obs.reshape(-1, obs.shape[-1]), device=policy.device)
            entropy = float(policy.get_distribution(tensor).entropy().mean())
        self.adapt_entropy(entropy)

    def adapt_entropy(self, entropy: float) -> None:
        """Eq. 5 after a rollout whose states have mean policy entropy ``entropy`` [nats]."""
        model: Any = self.model  # an on-policy algorithm (PPO): ent_coef
        coef = adapted_entropy_coefficient(
            float(model.ent_coef), entropy, self.target_entropy, self.rate, self.bounds
        )
        model.ent_coef = coef
        self.entropy_history.append(entropy)
        self.ent_coef_history.append(coef)
