"""The Gymnasium environment: correct the reference trajectory one time sample at a time.

State s = [τ, θ̃1..θ̃4] (eq. 12), optionally with the reference's normalised velocities; action
a = [Δτ, Δθ1..Δθ4] in [-1, 1]^5 (eq. 13), scaled and clipped by
:func:`~trajbench.planners.ppo.reference.apply_action` (Algorithm 1, lines 8-17).
``"continuous"`` sampling draws the time of each step from U(0, 1) (Algorithm 1 line 8) and
``"random"`` draws a training-grid point uniformly; both end an episode by truncation after
``episode_length`` steps (M by default). ``"ordered"`` walks the grid from τ = 0 to τ = 1 and
terminates there. Exceeding V_max (eq. 10's -∞ branch) terminates the episode with a finite
penalty.

This is the reference implementation, one interaction per :meth:`step`;
:class:`~trajbench.planners.ppo.batch_env.BatchedCorrectionEnv` computes the same interactions
many at a time, and the tests check that both give the same rewards.

Derivatives inside the reward (``docs/ppo.md`` §2.1): the environment keeps the corrected
trajectory of the current episode on the training grid (reset to Q_ref, plus rest samples beyond
both ends). A step writes its corrected angles at its grid point and takes velocity, acceleration
and jerk there by finite-difference stencils of that trajectory: central over the grid points
i-2..i+2 under random sampling (neighbours hold the latest correction made there this episode,
else Q_ref), backward over i-3..i when time-ordered (the episode's own past). Under continuous
sampling a state at time τ belongs to its nearest grid point i: it writes Q_ref there plus its
own correction, and its stencil is that of i with the centre node moved to τ and holding the
state's corrected angles.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from trajbench.planners.ppo.config import PPOConfig
from trajbench.planners.ppo.kinematics import ArmLengths
from trajbench.planners.ppo.paper_reward import reward_for
from trajbench.planners.ppo.reference import (
    CENTRE,
    GHOSTS,
    VELOCITY_OBS_BOUND,
    NormalisedReference,
    apply_action,
)
from trajbench.planners.ppo.reward import ACTION_DIM, Interactions, RewardFactory
from trajbench.types import N_JOINTS, Keypoints, Limits


class TrajectoryCorrectionEnv(gym.Env):
    """PPO's environment for one trial.

    Args:
        keypoints: the K x 4 keypoints [rad] and their times [s].
        limits: the joint limits.
        config: reward and environment settings (``config.ppo`` is not used here).
        arm: segment lengths of the manipulability term (the profile defaults when None).
        reward: builds the reward from (``config.reward``, reference, arm); None: the reward of
            ``config.variant`` (:func:`~trajbench.planners.ppo.paper_reward.reward_for`).
    """

    metadata = {"render_modes": []}  # noqa: RUF012 - Gymnasium's class attribute

    def __init__(
        self,
        keypoints: Keypoints,
        limits: Limits,
        config: PPOConfig,
        arm: ArmLengths | None = None,
        reward: RewardFactory | None = None,
    ) -> None:
        super().__init__()
        self.config = config
        self.arm = arm or ArmLengths.from_defaults()
        self.reference = NormalisedReference(
            keypoints, limits, config.env.substeps, config.env.rest_ends
        )
        self.stencils = self.reference.stencils(config.env.sampling)
        self.reward_factory = reward or reward_for(config)
        self.reward = self.reward_factory(config.reward, self.reference, self.arm)
        self.ordered = config.env.sampling == "ordered"
        self.continuous = config.env.sampling == "continuous"
        self.include_velocity = include_velocity = config.env.include_velocity
        low = [0.0] * (1 + N_JOINTS) + [-VELOCITY_OBS_BOUND] * (N_JOINTS if include_velocity else 0)
        high = [1.0] * (1 + N_JOINTS) + [VELOCITY_OBS_BOUND] * (N_JOINTS if include_velocity else 0)
        self.observation_space = gym.spaces.Box(
            np.array(low, dtype=np.float32), np.array(high, dtype=np.float32), dtype=np.float32
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(ACTION_DIM,), dtype=np.float32)
        self._obs = self.reference.observations(self.reference.tau, include_velocity)
        self._trajectory = self.reference.padded()
        self._index = 0
        self._tau = 0.0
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

    def _draw(self) -> None:
        """The next state of a random-t episode: a time from U(0, 1) or a grid point."""
        if self.continuous:
            self._tau = float(self.np_random.random())
            self._index = int(self.reference.nearest_index(np.array(self._tau)))
        else:
            self._index = int(self.np_random.integers(self.reference.size))
            self._tau = float(self.reference.tau[self._index])

    def state(self) -> NDArray:
        """The pending state, float32, shape (obs_dim,)."""
        if self.continuous:
            return self.reference.observations(np.array([self._tau]), self.include_velocity)[0]
        return self._obs[self._index].copy()

    @property
    def pending_tau(self) -> float:
        """Normalised time of the pending state."""
        return self._tau

    @property
    def pending_index(self) -> int:
        """Grid index of the pending state (the nearest one under continuous sampling)."""
        return self._index

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray, dict[str, Any]]:
        """Start an episode: the trajectory back to Q_ref, the first grid point chosen.

        Args:
            seed: seeds the environment's generator (the random grid points).
            options: unused.

        Returns:
            The first state, float32, shape (obs_dim,), and ``{"grid_index": i}`` (the nearest
            grid point under continuous sampling).
        """
        super().reset(seed=seed)
        self._trajectory = self.reference.padded()
        self._steps = 0
        if self.ordered:
            self._index, self._tau = 0, 0.0
        else:
            self._draw()
        return self.state(), {"grid_index": self._index}

    def step(self, action: NDArray) -> tuple[NDArray, float, bool, bool, dict[str, Any]]:
        """Apply one correction; see the module docstring for the reward and episode end.

        Args:
            action: [Δτ, Δθ1..Δθ4] in normalised units [-1, 1], shape (5,).

        Returns:
            The next state (float32, shape (obs_dim,)), the reward, terminated, truncated, and
            ``info`` with the grid index, the state's time τ, the corrected time τ' and every
            unweighted reward term.
        """
        i = self._index
        ref = self.reference
        a = np.clip(np.asarray(action, dtype=float)[None, :], -1.0, 1.0)
        index = np.array([i])
        tau = np.array([self._tau]) if self.continuous else ref.tau[i : i + 1]
        tau_new, q = apply_action(ref, tau, a, self.config.env)
        reference_q, node_q = ref.held_correction(index, tau, q, self.continuous)
        self._trajectory[i + GHOSTS] = node_q[0]
        nodes = self._trajectory[self.stencils.index[i]]
        nodes[CENTRE] = q[0]
        vel, acc, jerk = self.stencils.apply_nodes(index, nodes[None], tau)[0]
        batch = Interactions(index, tau, tau_new, q, a, vel[None], acc[None], jerk[None],
                             reference_q, node_q)  # fmt: skip
        result = self.reward(batch)
        self._steps += 1
        terminated = bool(result.terminal[0])
        truncated = False
        if self.ordered:
            terminated = terminated or i == ref.size - 1
            self._index = min(i + 1, ref.size - 1)
            self._tau = float(ref.tau[self._index])
        else:
            truncated = self._steps >= self.episode_length
            self._draw()
        terms = {name: float(value[0]) for name, value in result.terms.items()}
        info = {"grid_index": i, "state_tau": float(tau[0]), "tau": float(tau_new[0]),
                "terms": terms}  # fmt: skip
        reward = float(result.total[0])
        return self.state(), reward, terminated, truncated, info


def episode_length(config: PPOConfig, grid_size: int) -> int:
    """Interactions of an episode not ended early (see :attr:`EnvConfig.episode_length`).

    Args:
        config: the settings.
        grid_size: the training-grid size M.
    """
    if config.env.sampling == "ordered" or config.env.episode_length is None:
        return grid_size
    return config.env.episode_length
