"""The Gymnasium environment: correct the reference trajectory one time sample at a time.

State s = [τ, θ̃1..θ̃4] (eq. 12), optionally with the reference's normalised velocities; action
a = [Δτ, Δθ1..Δθ4] in [-1, 1]^5 (eq. 13), scaled and clipped by
:func:`~trajbench.planners.ppo.reference.apply_action` (Algorithm 1, lines 8-17). An episode has
one step per training-grid point: ``"random"`` sampling draws the grid point of each step
uniformly (Algorithm 1 line 8) and ends by truncation after ``episode_length`` steps (M by
default); ``"ordered"`` walks the grid from τ = 0 to τ = 1 and terminates there. Exceeding V_max
(eq. 10's -∞ branch) terminates the episode with a finite penalty.

This is the reference implementation, one interaction per :meth:`step`;
:class:`~trajbench.planners.ppo.batch_env.BatchedCorrectionEnv` computes the same interactions
many at a time, and the tests check that both give the same rewards.

Derivatives inside the reward (``docs/ppo.md`` §2.1): the environment keeps the corrected
trajectory of the current episode on the training grid (reset to Q_ref, plus rest samples beyond
both ends). A step writes its corrected angles at its grid point and takes velocity, acceleration
and jerk there by finite-difference stencils of that trajectory: central over the grid points
i-2..i+2 under random sampling (neighbours hold the latest correction made there this episode,
else Q_ref), backward over i-3..i when time-ordered (the episode's own past).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from trajbench.planners.ppo.config import PPOConfig
from trajbench.planners.ppo.kinematics import ArmLengths
from trajbench.planners.ppo.reference import (
    GHOSTS,
    VELOCITY_OBS_BOUND,
    NormalisedReference,
    apply_action,
)
from trajbench.planners.ppo.reward import ACTION_DIM, Interactions, Reward, RewardFactory
from trajbench.types import N_JOINTS, Keypoints, Limits


class TrajectoryCorrectionEnv(gym.Env):
    """PPO's environment for one trial.

    Args:
        keypoints: the K x 4 keypoints [rad] and their times [s].
        limits: the joint limits.
        config: reward and environment settings (``config.ppo`` is not used here).
        arm: segment lengths of the manipulability term (the profile defaults when None).
        reward: builds the reward from (``config.reward``, reference, arm); :class:`Reward` (eq. 7)
            by default.
    """

    metadata = {"render_modes": []}  # noqa: RUF012 - Gymnasium's class attribute

    def __init__(
        self,
        keypoints: Keypoints,
        limits: Limits,
        config: PPOConfig,
        arm: ArmLengths | None = None,
        reward: RewardFactory = Reward,
    ) -> None:
        super().__init__()
        self.config = config
        self.arm = arm or ArmLengths.from_defaults()
        self.reference = NormalisedReference(keypoints, limits, config.env.substeps)
        self.stencils = self.reference.stencils(config.env.sampling)
        self.reward_factory = reward
        self.reward = reward(config.reward, self.reference, self.arm)
        self.ordered = config.env.sampling == "ordered"
        include_velocity = config.env.include_velocity
        low = [0.0] * (1 + N_JOINTS) + [-VELOCITY_OBS_BOUND] * (N_JOINTS if include_velocity else 0)
        high = [1.0] * (1 + N_JOINTS) + [VELOCITY_OBS_BOUND] * (N_JOINTS if include_velocity else 0)
        self.observation_space = gym.spaces.Box(
            np.array(low, dtype=np.float32), np.array(high, dtype=np.float32), dtype=np.float32
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(ACTION_DIM,), dtype=np.float32)
        self._obs = self.reference.observations(self.reference.tau, include_velocity)
        self._trajectory = self.reference.padded()
        self._index = 0
        self._steps = 0

    @property
    def grid_observations(self) -> NDArray:
        """The state at every training-grid point, float32, shape (M, obs_dim)."""
        return self._obs

    @property
    def episode_length(self) -> int:
        """Steps of an episode that is not ended early: ``config.env.episode_length`` under random
        sampling (the training-grid size M when None), M when time-ordered."""
        return episode_length(self.config, self.reference.size)

    def _next_index(self) -> int:
        if self.ordered:
            return self._index + 1
        return int(self.np_random.integers(self.reference.size))

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray, dict[str, Any]]:
        """Start an episode: the trajectory back to Q_ref, the first grid point chosen.

        Args:
            seed: seeds the environment's generator (the random grid points).
            options: unused.

        Returns:
            The first state, float32, shape (obs_dim,), and ``{"grid_index": i}``.
        """
        super().reset(seed=seed)
        self._trajectory = self.reference.padded()
        self._steps = 0
        self._index = 0 if self.ordered else int(self.np_random.integers(self.reference.size))
        return self._obs[self._index].copy(), {"grid_index": self._index}

    def step(self, action: NDArray) -> tuple[NDArray, float, bool, bool, dict[str, Any]]:
        """Apply one correction; see the module docstring for the reward and episode end.

        Args:
            action: [Δτ, Δθ1..Δθ4] in normalised units [-1, 1], shape (5,).

        Returns:
            The next state (float32, shape (obs_dim,)), the reward, terminated, truncated, and
            ``info`` with the grid index, the corrected time τ' and every unweighted reward term.
        """
        i = self._index
        ref = self.reference
        a = np.clip(np.asarray(action, dtype=float)[None, :], -1.0, 1.0)
        tau = ref.tau[i : i + 1]
        tau_new, q = apply_action(ref, tau, a, self.config.env)
        self._trajectory[i + GHOSTS] = q[0]
        vel, acc, jerk = self.stencils.apply(self._trajectory, i)
        batch = Interactions(np.array([i]), tau, tau_new, q, a, vel[None], acc[None], jerk[None])
        result = self.reward(batch)
        self._steps += 1
        terminated = bool(result.terminal[0])
        truncated = False
        if self.ordered:
            terminated = terminated or i == ref.size - 1
            self._index = min(i + 1, ref.size - 1)
        else:
            truncated = self._steps >= self.episode_length
            self._index = self._next_index()
        terms = {name: float(value[0]) for name, value in result.terms.items()}
        info = {"grid_index": i, "tau": float(tau_new[0]), "terms": terms}
        reward = float(result.total[0])
        return self._obs[self._index].copy(), reward, terminated, truncated, info


def episode_length(config: PPOConfig, grid_size: int) -> int:
    """Interactions of an episode not ended early (see :attr:`EnvConfig.episode_length`).

    Args:
        config: the settings.
        grid_size: the training-grid size M.
    """
    if config.env.sampling == "ordered" or config.env.episode_length is None:
        return grid_size
    return config.env.episode_length
