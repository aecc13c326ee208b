"""The printed reward (eqs. 7-11 and 16), one function a term, evaluated on batches.

Eq. 7 sums four shaped terms, R = Σ w_i φ_i(f_i): R_track (eq. 8), R_smooth (eq. 9),
R_velocity (eq. 10) and R_key (eq. 11). Eq. 16, R = Φ_base - Σ λ_i C_i + B, states the same
reward as a base minus five costs (tracking MAE, jerk, acceleration energy, speed overrun,
must-pass points) plus the arrival bonus B(s): the four terms hold the five costs (R_smooth's
exponent holds both jerk and acceleration), so :class:`PaperReward` is eq. 7 plus B(s)
(``docs/ppo.md`` §3). Every term takes arrays whose last axis holds the four joints (shape
(..., 4)) and returns one value per interaction (shape (...)).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from trajbench.planners.ppo.config import PaperRewardConfig, PPOConfig, RewardConfig
from trajbench.planners.ppo.kinematics import ArmLengths
from trajbench.planners.ppo.reference import NormalisedReference
from trajbench.planners.ppo.reward import (
    Interactions,
    KeypointTable,
    Reward,
    RewardBatch,
    RewardFactory,
    arrival_bonus,
)

PAPER_TERMS = ("track", "smooth", "velocity", "key", "bonus")
"""Names of the printed reward's terms: eq. 7's four, then eq. 16's B(s)."""


def track_l1(error: NDArray, alpha1: float) -> NDArray:
    """R_track (eq. 8): α₁ (1 - mean_i |e_i|), e the tracking error [rad], shape (..., 4)."""
    return alpha1 * (1.0 - np.mean(np.abs(error), axis=-1))


def smooth_exp(acc: NDArray, jerk: NDArray, alpha2: float, lam: float, eta: float) -> NDArray:
    """R_smooth (eq. 9): α₂ exp(-λ mean_i(q̈_i² + η |q⃛_i|)).

    Args:
        acc: accelerations [rad/s²], shape (..., 4).
        jerk: jerks [rad/s³], shape (..., 4).
        alpha2: the largest value.
        lam: λ [s⁴/rad²].
        eta: η [rad/s].
    """
    density = np.mean(np.asarray(acc) ** 2 + eta * np.abs(jerk), axis=-1)
    return alpha2 * np.exp(-lam * density)


def mean_speed_barrier(
    vel: NDArray, alpha3: float, beta: float, v_safe: float, v_max: float, penalty: float
) -> tuple[NDArray, NDArray]:
    """R_velocity (eq. 10), piecewise linear in the mean joint speed v̄ = mean_i |q̇_i|.

    α₃ for v̄ <= V_safe; α₃ - β (v̄ - V_safe) for V_safe < v̄ <= V_max; beyond V_max (the
    printed -∞) -``penalty`` and the episode ends.

    Args:
        vel: velocities [rad/s], shape (..., 4).
        alpha3: the reward at safe speeds.
        beta: the slope [s/rad].
        v_safe: V_safe [rad/s].
        v_max: V_max [rad/s].
        penalty: the finite stand-in for -∞ (positive).

    Returns:
        (values, exceeded), both of shape (...).
    """
    v_bar = np.mean(np.abs(vel), axis=-1)
    exceeded = v_bar > v_max
    linear = alpha3 - beta * np.maximum(v_bar - v_safe, 0.0)
    return np.where(exceeded, -float(penalty), linear), exceeded


def key_three_stage(
    dq: NDArray, gamma1: float, k1: float, gamma2: float, gamma3: float, delta1: float,
    delta2: float,
) -> NDArray:  # fmt: skip
    """R_key (eq. 11) of the pose deviation Δq [rad] at a keypoint, any shape.

    γ₁ exp(-k₁ Δq²) for Δq <= δ₁; γ₂ sign(δ₂ - Δq) for δ₁ < Δq <= δ₂ (so γ₂ inside, 0 at δ₂);
    -γ₃ Δq² beyond δ₂.
    """
    dq = np.asarray(dq, dtype=float)
    gauss = gamma1 * np.exp(-k1 * dq**2)
    band = gamma2 * np.sign(delta2 - dq)
    return np.where(dq <= delta1, gauss, np.where(dq <= delta2, band, -gamma3 * dq**2))


class PaperReward:
    """The printed reward of one trial on batches: eq. 7's four terms plus B(s) of eq. 16.

    R_key applies at a keypoint's grid point (the training grid holds every keypoint; under
    continuous sampling, a state whose nearest grid point is the keypoint's), with Δq the
    Euclidean norm of the corrected pose there (``Interactions.node_q``) minus the keypoint
    [rad]; elsewhere it is 0. B(s) applies at the final keypoint's grid point. V_safe and V_max
    are the means over joints of the limits' per-joint values times ``v_safe_scale`` and
    ``v_max_scale``.

    Args:
        config: the printed reward's constants.
        reference: the trial's reference (Q_ref on the grid, keypoints, limits).
    """

    def __init__(self, config: PaperRewardConfig, reference: NormalisedReference) -> None:
        self.config = config
        self.reference = reference
        self.keys = KeypointTable(reference)
        self.v_safe = float(np.mean(reference.limits.v_safe)) * config.v_safe_scale
        self.v_max = float(np.mean(reference.limits.v_max)) * config.v_max_scale
        self.weights = {"track": config.w_track, "smooth": config.w_smooth,
                        "velocity": config.w_velocity, "key": config.w_key,
                        "bonus": 1.0 if config.arrival_bonus > 0 else 0.0}  # fmt: skip

    def __call__(self, batch: Interactions) -> RewardBatch:
        """The reward of every interaction (see :class:`~.reward.BatchReward`)."""
        c = self.config
        i = np.asarray(batch.grid_index)
        q = batch.q
        err = batch.node_q - self.keys.q[i]
        speed, exceeded = mean_speed_barrier(batch.velocity, c.alpha3, c.beta, self.v_safe,
                                             self.v_max, c.velocity_penalty)  # fmt: skip
        key = key_three_stage(np.linalg.norm(err, axis=-1), c.gamma1, c.k1, c.gamma2, c.gamma3,
                              c.delta1, c.delta2)  # fmt: skip
        terms = {
            "track": track_l1(q - batch.reference_q, c.alpha1),
            "smooth": smooth_exp(batch.acceleration, batch.jerk, c.alpha2, c.lam, c.eta),
            "velocity": speed,
            "key": np.where(self.keys.is_keypoint[i], key, 0.0),
            "bonus": np.where(i == self.keys.final,
                              arrival_bonus(err, c.arrival_tol, c.arrival_bonus), 0.0),
        }  # fmt: skip
        total = np.zeros(i.shape)
        for name in PAPER_TERMS:
            total = total + self.weights[name] * terms[name]
        return RewardBatch(total, terms, exceeded & (c.w_velocity > 0))


def reward_for(config: PPOConfig) -> RewardFactory:
    """The reward factory of ``config``'s variant, with its constants."""
    if config.variant == "reconstructed":
        return Reward

    def factory(_: RewardConfig, reference: NormalisedReference, arm: ArmLengths) -> PaperReward:
        return PaperReward(config.paper_reward, reference)

    return factory
