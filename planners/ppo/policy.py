"""The policy of eq. 6: a diagonal Gaussian whose log σ depends on the state.

``log σ(s) = log σ_0 + W · h_π(s) + b``: SB3's trainable ``log_std`` vector is the base log σ_0,
and a linear head on the actor's last hidden layer h_π (initialised to zero, so training starts
from σ_0 everywhere) adds the state-dependent part. The result is clamped to ``log_std_bounds``.

With ``share_states=True`` the update evaluates the networks once per distinct state of a
minibatch and gathers the results for its interactions, and takes the Gaussian's log-density and
entropy in closed form. The batched loop's states are training-grid points, so a minibatch of 128
random-t interactions holds at most M distinct states (about 62 of M = 77 on average): the same
values and gradients, fewer rows through the hidden layers.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.distributions import DiagGaussianDistribution, Distribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.type_aliases import Schedule
from torch import nn

from trajbench.errors import InputError

DEFAULT_LOG_STD_BOUNDS = (-5.0, 1.0)

_HALF_LOG_2PI = 0.5 * math.log(2 * math.pi)


def gaussian_log_prob(mean: th.Tensor, log_std: th.Tensor, actions: th.Tensor) -> th.Tensor:
    """Log N(a; μ, σ²) of a diagonal Gaussian, summed over the action's dimensions.

    Args:
        mean: μ, shape (batch, action_dim).
        log_std: log σ, shape (batch, action_dim).
        actions: a, shape (batch, action_dim).

    Returns:
        Shape (batch,).
    """
    z = (actions - mean) * th.exp(-log_std)
    return (-0.5 * z**2 - log_std - _HALF_LOG_2PI).sum(dim=1)


def gaussian_entropy(log_std: th.Tensor) -> th.Tensor:
    """Entropy of a diagonal Gaussian [nats], log σ of shape (batch, action_dim) -> (batch,)."""
    return (0.5 + _HALF_LOG_2PI + log_std).sum(dim=1)


def distinct_states(obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """The distinct rows of ``obs`` and, for every row, the index of its distinct row.

    States are keyed by their first component (the normalised time, of which this environment's
    state is a function); when that key does not identify the rows, all components are compared.

    Args:
        obs: states, shape (batch, obs_dim).

    Returns:
        (distinct states (D, obs_dim), inverse index (batch,)) with ``distinct[inverse] == obs``.
    """
    _, first, inverse = np.unique(obs[:, 0].numpy(), return_index=True, return_inverse=True)
    inverse_t = th.from_numpy(inverse.reshape(-1))
    distinct = obs[th.from_numpy(first)]
    if th.equal(distinct[inverse_t], obs):
        return distinct, inverse_t
    return th.unique(obs, dim=0, return_inverse=True)


class StateDependentStdPolicy(ActorCriticPolicy):
    """SB3 actor-critic policy with eq. 6's state-dependent log σ plus a trainable base.

    Args:
        *args: as :class:`stable_baselines3.common.policies.ActorCriticPolicy`.
        log_std_bounds: (min, max) of log σ in normalised action units.
        share_states: in :meth:`evaluate_actions`, run the networks once per distinct state.
        **kwargs: as :class:`stable_baselines3.common.policies.ActorCriticPolicy`.
    """

    def __init__(
        self,
        *args: Any,
        log_std_bounds: tuple[float, float] = DEFAULT_LOG_STD_BOUNDS,
        share_states: bool = False,
        **kwargs: Any,
    ) -> None:
        self.log_std_bounds = (float(log_std_bounds[0]), float(log_std_bounds[1]))
        self.share_states = bool(share_states)
        super().__init__(*args, **kwargs)
        if not isinstance(self.action_dist, DiagGaussianDistribution):
            raise InputError(
                "StateDependentStdPolicy needs a Box action space without gSDE",
                field="action_space",
            )

    def _build(self, lr_schedule: Schedule) -> None:
        super()._build(lr_schedule)
        action_dim = int(self.action_space.shape[0])  # type: ignore[index]
        self.log_std_head = nn.Linear(self.mlp_extractor.latent_dim_pi, action_dim)
        nn.init.zeros_(self.log_std_head.weight)
        nn.init.zeros_(self.log_std_head.bias)
        # Rebuild the optimizer so that it also trains the new head.
        self.optimizer = self.optimizer_class(  # type: ignore[call-arg]
            self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
        )

    def log_std_of(self, latent_pi: th.Tensor) -> th.Tensor:
        """The log σ(s) of the actor latents ``latent_pi``, shape (batch, action_dim)."""
        lo, hi = self.log_std_bounds
        return th.clamp(self.log_std + self.log_std_head(latent_pi), lo, hi)

    def _get_action_dist_from_latent(self, latent_pi: th.Tensor) -> Distribution:
        mean_actions = self.action_net(latent_pi)
        return self.action_dist.proba_distribution(mean_actions, self.log_std_of(latent_pi))

    def evaluate_actions(
        self, obs: th.Tensor | dict[str, th.Tensor], actions: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor | None]:
        """Values, log-likelihoods and entropies of ``actions`` at ``obs`` (as stable-baselines3).

        Args:
            obs: states, shape (batch, obs_dim).
            actions: actions, shape (batch, action_dim).

        Returns:
            (values (batch, 1), log π(a|s) (batch,), entropy (batch,)).
        """
        if not self.share_states or not isinstance(obs, th.Tensor):
            return super().evaluate_actions(obs, actions)
        distinct, inverse = distinct_states(obs)
        latent_pi, latent_vf = self.mlp_extractor(self.extract_features(distinct))
        mean = self.action_net(latent_pi)[inverse]
        log_std = self.log_std_of(latent_pi)[inverse]
        values = self.value_net(latent_vf)[inverse]
        return values, gaussian_log_prob(mean, log_std, actions), gaussian_entropy(log_std)

    def grid_outputs(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Mean action, log σ and value at each state, without gradients.

        Args:
            obs: states, shape (M, obs_dim).

        Returns:
            (mean (M, action_dim), log σ (M, action_dim), value (M,)).
        """
        with th.no_grad():
            latent_pi, latent_vf = self.mlp_extractor(self.extract_features(obs))
            return (self.action_net(latent_pi), self.log_std_of(latent_pi),
                    self.value_net(latent_vf).flatten())  # fmt: skip

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data["log_std_bounds"] = self.log_std_bounds
        data["share_states"] = self.share_states
        return data
