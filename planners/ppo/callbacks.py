"""Training-time schedules of Table 1 and eq. 5, and the training-curve recorder (Fig. 8).

- :class:`EpisodeStepDecay`: the learning rate lr_0 · decay^⌊episodes / every⌋ (5 % every 200
  episodes), a schedule SB3 evaluates before each update; the callback counts the episodes.
- :class:`TrainingMonitor`: records each episode's reward, advances the episode count, stops
  training after the episode budget, and after every rollout adapts the entropy coefficient β
  toward the target entropy (eq. 5), H the mean entropy of the policy over the rollout's states:
  the printed sign rule β ← β · exp(-α sign(H - H_target)) (variant ``paper``), or the
  reconstructed proportional rule β ← β · exp(-α (H - H_target)); either clipped to the bounds.
"""

from __future__ import annotations

import math
from typing import Any

import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from trajbench.planners.ppo.config import PPOConfig

LOSS_KEYS: dict[str, str] = {
    "policy_loss": "train/policy_gradient_loss",
    "value_loss": "train/value_loss",
    "entropy_loss": "train/entropy_loss",
}
"""The losses kept per update: name -> stable-baselines3's logger key."""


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
    coef: float,
    entropy: float,
    target: float,
    rate: float,
    bounds: tuple[float, float],
    sign_rule: bool = True,
) -> float:
    """Eq. 5: β · exp(-α sign(H - H_target)) (``sign_rule``), else β · exp(-α (H - H_target)),
    clipped to ``bounds``.

    Args:
        coef: current β.
        entropy: mean policy entropy H [nats].
        target: target entropy H_target [nats].
        rate: α of eq. 5.
        bounds: (β_min, β_max).
        sign_rule: the printed rule; False gives the reconstructed proportional one.
    """
    gap = entropy - target
    step = float(math.copysign(1.0, gap)) if gap else 0.0
    exponent = -rate * (step if sign_rule else gap)
    return float(min(max(coef * math.exp(exponent), bounds[0]), bounds[1]))


class TrainingMonitor(BaseCallback):
    """Episode rewards, episode-count schedule, episode budget and eq. 5's entropy adaptation.

    Args:
        schedule: the learning-rate schedule whose episode count this callback advances.
        episodes: stop after this many episodes.
        target_entropy: H_target [nats] (for the whole action vector).
        rate: α of eq. 5.
        bounds: (β_min, β_max).
        sign_rule: eq. 5's printed sign rule (else the reconstructed proportional rule).
    """

    def __init__(
        self,
        schedule: EpisodeStepDecay,
        episodes: int,
        target_entropy: float,
        rate: float,
        bounds: tuple[float, float],
        sign_rule: bool = True,
    ) -> None:
        super().__init__(verbose=0)
        self.sign_rule = sign_rule
        self.schedule = schedule
        self.episodes = episodes
        self.target_entropy = target_entropy
        self.rate = rate
        self.bounds = bounds
        self.episode_rewards: list[float] = []
        self.episode_lengths: list[int] = []
        self.entropy_history: list[float] = []
        self.ent_coef_history: list[float] = []
        self.loss_history: dict[str, list[float]] = {name: [] for name in LOSS_KEYS}
        self._logged_updates = 0.0

    @classmethod
    def for_settings(
        cls, schedule: EpisodeStepDecay, config: PPOConfig, action_dim: int
    ) -> TrainingMonitor:
        """The monitor of ``config``'s budget and eq. 5 rule for an action of ``action_dim``."""
        ppo = config.ppo
        return cls(schedule, ppo.episodes, ppo.target_entropy_per_dim * action_dim,
                   ppo.ent_adapt_rate, ppo.ent_coef_bounds,
                   sign_rule=config.variant == "paper")  # fmt: skip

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
            float(model.ent_coef),
            entropy,
            self.target_entropy,
            self.rate,
            self.bounds,
            self.sign_rule,
        )
        model.ent_coef = coef
        self.entropy_history.append(entropy)
        self.ent_coef_history.append(coef)
        self.record_update()

    def record_update(self) -> None:
        """Keep the losses of the latest PPO update from the model's logger (what ``PPO.train``
        and the stacked update record), once per update: called after every rollout (the update
        before it) and once when training ends (the last update)."""
        model: Any = self.model
        logged = getattr(getattr(model, "logger", None), "name_to_value", {})
        updates = float(logged.get("train/n_updates", 0.0))
        if updates > self._logged_updates and all(key in logged for key in LOSS_KEYS.values()):
            for name, key in LOSS_KEYS.items():
                self.loss_history[name].append(float(logged[key]))
            self._logged_updates = updates

    def losses(self) -> dict[str, list[float]]:
        """Per loss name (:data:`LOSS_KEYS`), its value after each update, the last included."""
        self.record_update()
        return {name: list(values) for name, values in self.loss_history.items()}
