"""The multi-objective reward (eqs. 7-11 and 16), one function a term, evaluated on batches.

Every term takes arrays whose last axis holds the four joints (shape (..., 4)) and returns one value
per interaction (shape (...)); a single interaction is the shape (4,) case. :class:`Reward` weighs
the terms by a :class:`~trajbench.planners.ppo.config.RewardConfig` (eq. 7). The exact formulas,
as reconstructed, are in ``docs/ppo.md`` §3.

The environments call a reward through one interface, :class:`BatchReward`: a function of a batch
of :class:`Interactions` (time, corrected angles, action and the derivatives the environment took
there) that returns a :class:`RewardBatch`. Any reward written that way serves both the
one-interaction-at-a-time environment and the batched training loop (``docs/ppo.md`` §2.2).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from trajbench.errors import InputError
from trajbench.planners.ppo.config import RewardConfig
from trajbench.planners.ppo.kinematics import ArmLengths, manipulability
from trajbench.planners.ppo.reference import NormalisedReference
from trajbench.types import N_JOINTS

TERMS = ("track", "key", "smooth", "jerk", "velocity", "manip", "energy", "bonus")
"""Names of the reward terms, in the order of eq. 7 and eq. 16."""

ACTION_DIM = 1 + N_JOINTS
"""Action size: [Δτ, Δθ1..Δθ4] (eq. 13)."""


def _mean_over_joints(x: NDArray) -> NDArray:
    return np.mean(x, axis=-1)


def improved_l1(x: NDArray, delta: float) -> NDArray:
    """Smooth L1: x²/(2δ) for |x| < δ, |x| - δ/2 beyond (continuous slope at |x| = δ)."""
    ax = np.abs(x)
    return np.where(ax < delta, 0.5 * x**2 / delta, ax - 0.5 * delta)


def tracking_reward(error: NDArray, scale: float, delta: float) -> NDArray:
    """R_track (eq. 8): minus the mean improved L1 of the tracking error.

    Args:
        error: corrected minus reference angle [rad], shape (..., 4).
        scale: error scale [rad].
        delta: width of the quadratic zone, in units of ``scale``.

    Returns:
        One value per interaction, shape (...).
    """
    return -_mean_over_joints(improved_l1(np.asarray(error) / scale, delta))


def smoothness_reward(
    acc: NDArray, jerk: NDArray, a_max: NDArray, j_max: NDArray, eta: float
) -> NDArray:
    """R_smooth (eq. 9): exp(-(mean (a/a_max)² + η · mean |j/j_max|)).

    Args:
        acc: accelerations [rad/s²], shape (..., 4).
        jerk: jerks [rad/s³], shape (..., 4).
        a_max: acceleration limits [rad/s²], shape (4,).
        j_max: jerk limits [rad/s³], shape (4,).
        eta: weight of the jerk part.

    Returns:
        One value per interaction in (0, 1], shape (...).
    """
    a2 = _mean_over_joints((np.asarray(acc) / a_max) ** 2)
    j1 = _mean_over_joints(np.abs(np.asarray(jerk) / j_max))
    return np.exp(-(a2 + eta * j1))


def jerk_reward(jerk: NDArray, j_max: NDArray) -> NDArray:
    """R_jerk: -mean (j/j_max)², the minimum-jerk cost density (jerk [rad/s³], (..., 4))."""
    return -_mean_over_joints((np.asarray(jerk) / j_max) ** 2)


def velocity_barrier(
    vel: NDArray, v_safe: NDArray, v_max: NDArray, penalty: float
) -> tuple[NDArray, NDArray]:
    """R_velocity (eq. 10), the piecewise safety barrier, and whether V_max was exceeded.

    Per joint u = |v|: 0 for u <= V_safe; -((u - V_safe)/(V_max - V_safe))² up to V_max; the
    mean over joints is returned. Any u > V_max (eq. 10's -∞) gives -``penalty`` and True.

    Args:
        vel: velocities [rad/s], shape (..., 4).
        v_safe: comfortable speeds [rad/s], shape (4,).
        v_max: speed limits [rad/s], shape (4,).
        penalty: the finite stand-in for -∞ (positive).

    Returns:
        (values, exceeded), both of shape (...).
    """
    u = np.abs(np.asarray(vel))
    exceeded = (u > v_max).any(axis=-1)
    band = np.maximum(v_max - v_safe, np.finfo(float).tiny)
    over = np.clip((u - v_safe) / band, 0.0, None)
    return np.where(exceeded, -float(penalty), -_mean_over_joints(over**2)), exceeded


def keypoint_reward(
    error: NDArray, hit_tol: float, near_tol: float, hit: float, miss: float
) -> NDArray:
    """R_key (eq. 11), three stages per joint, averaged over joints.

    |e| <= hit_tol: +hit; hit_tol < |e| <= near_tol: linear from +hit down to 0;
    |e| > near_tol: -miss.

    Args:
        error: angle minus keypoint [rad], shape (..., 4).
        hit_tol: stage-1 threshold [rad].
        near_tol: stage-2 threshold [rad].
        hit: stage-1 reward.
        miss: stage-3 penalty (positive).

    Returns:
        One value per interaction, shape (...).
    """
    e = np.abs(np.asarray(error))
    graded = hit * (near_tol - e) / (near_tol - hit_tol)
    r = np.where(e <= hit_tol, hit, np.where(e <= near_tol, graded, -miss))
    return _mean_over_joints(r)


def energy_reward(acc: NDArray, a_max: NDArray) -> NDArray:
    """R_energy (eq. 16): -mean (a/a_max)², the acceleration energy (acc [rad/s²], (..., 4))."""
    return -_mean_over_joints((np.asarray(acc) / a_max) ** 2)


def arrival_bonus(error: NDArray, tol: float, bonus: float) -> NDArray:
    """B(s) (eq. 16): ``bonus`` when every joint is within ``tol`` [rad] of the final keypoint.

    Args:
        error: angle minus final keypoint [rad], shape (..., 4).
        tol: largest error of every joint [rad].
        bonus: the bonus.
    """
    return np.where(np.max(np.abs(error), axis=-1) <= tol, float(bonus), 0.0)


@dataclass(frozen=True)
class Interactions:
    """A batch of interactions with one trial's reference, any leading shape ``S`` (e.g. (N,)
    interactions, or (copies, N)).

    The environment fills every field: the state's grid point and times, the corrected angles of
    Algorithm 1 (lines 11-17), the clipped action, and the derivatives it took at each interaction
    by its finite-difference rule (``docs/ppo.md`` §2.1).

    Attributes:
        grid_index: training-grid index of each state (the nearest grid point under continuous
            sampling), int, shape S.
        tau: the state's normalised time t / T, shape S.
        tau_corrected: the corrected normalised time τ' = clip(τ + Δτ, 0, 1), shape S.
        q: corrected joint angles [rad], shape S + (4,).
        action: the action clipped to [-1, 1] (normalised units), shape S + (5,).
        velocity: joint velocities [rad/s], shape S + (4,).
        acceleration: joint accelerations [rad/s²], shape S + (4,).
        jerk: joint jerks [rad/s³], shape S + (4,).
        reference_q: Q_ref at the state's time [rad], shape S + (4,): what R_track compares
            ``q`` with.
        node_q: the corrected trajectory at the grid point ``grid_index`` [rad], shape S + (4,):
            ``q`` itself on the grid; under continuous sampling Q_ref there plus the state's
            correction ``q - reference_q`` (``docs/ppo.md`` §2.1). The keypoint terms use it.
    """

    grid_index: NDArray
    tau: NDArray
    tau_corrected: NDArray
    q: NDArray
    action: NDArray
    velocity: NDArray
    acceleration: NDArray
    jerk: NDArray
    reference_q: NDArray
    node_q: NDArray

    @classmethod
    def at_grid_points(
        cls,
        reference: NormalisedReference,
        grid_index: NDArray,
        q: NDArray,
        action: NDArray,
        velocity: NDArray,
        acceleration: NDArray,
        jerk: NDArray,
    ) -> Interactions:
        """Interactions whose states are grid points, with τ' = τ (shapes as the attributes)."""
        i = np.asarray(grid_index)
        tau = reference.tau[i]
        return cls(i, tau, tau, q, action, velocity, acceleration, jerk, reference.q_grid[i], q)

    def __post_init__(self) -> None:
        shape = np.shape(self.grid_index)
        expected = {
            "tau": shape,
            "tau_corrected": shape,
            "q": (*shape, N_JOINTS),
            "action": (*shape, ACTION_DIM),
            "velocity": (*shape, N_JOINTS),
            "acceleration": (*shape, N_JOINTS),
            "jerk": (*shape, N_JOINTS),
            "reference_q": (*shape, N_JOINTS),
            "node_q": (*shape, N_JOINTS),
        }
        for name, want in expected.items():
            got = np.shape(getattr(self, name))
            if got != want:
                raise InputError(f"shape {got}, expected {want}", field=f"interactions.{name}")


@dataclass(frozen=True)
class RewardBatch:
    """The reward of every interaction of a batch (leading shape ``S`` of the input).

    Attributes:
        total: the weighted reward, shape S.
        terms: every unweighted term by name, each of shape S.
        terminal: True where the interaction ends its episode (eq. 10's -∞ branch), shape S.
    """

    total: NDArray
    terms: dict[str, NDArray]
    terminal: NDArray

    def __post_init__(self) -> None:
        shape = np.shape(self.total)
        for name, values in {**self.terms, "terminal": self.terminal}.items():
            if np.shape(values) != shape:
                raise InputError(
                    f"shape {np.shape(values)}, expected {shape}", field=f"reward.{name}"
                )


class BatchReward(Protocol):
    """A reward evaluated on a whole batch of interactions in one call."""

    def __call__(self, batch: Interactions) -> RewardBatch:
        """The reward of every interaction in ``batch``, of the batch's leading shape."""
        ...


RewardFactory = Callable[[RewardConfig, NormalisedReference, ArmLengths], BatchReward]
"""Builds a trial's reward from its settings, reference (keypoints, limits, grid) and arm."""


class KeypointTable:
    """Which training-grid points are keypoints, and the keypoint pose at each of them.

    Args:
        reference: the trial's reference (its keypoints and their grid points).
    """

    def __init__(self, reference: NormalisedReference) -> None:
        size = reference.size
        self.is_keypoint = np.zeros(size, dtype=bool)
        """True at a keypoint's grid point, shape (M,)."""
        self.is_keypoint[reference.keypoint_index] = True
        self.q = np.zeros((size, N_JOINTS))
        """The keypoint pose [rad] at a keypoint's grid point (0 elsewhere), shape (M, 4)."""
        self.q[reference.keypoint_index] = reference.keypoints.q
        self.final = int(reference.keypoint_index[-1])
        """Grid index of the final keypoint."""


class Reward:
    """The reconstructed reward: the weighted sum of eq. 7 (with eq. 16's terms), on batches.

    Args:
        config: weights and thresholds.
        reference: the trial's reference: its limits (a_max, j_max normalise; V_safe, V_max form
            the barrier), its keypoints and their grid points, Q_ref on the grid.
        arm: segment lengths for the manipulability term.
    """

    def __init__(
        self, config: RewardConfig, reference: NormalisedReference, arm: ArmLengths
    ) -> None:
        self.config = config
        self.reference = reference
        self.limits = reference.limits
        self.arm = arm
        self.weights = {
            "track": config.w_track,
            "key": config.w_hard,
            "smooth": config.w_smooth,
            "jerk": config.w_jerk,
            "velocity": config.w_vel,
            "manip": config.w_manip,
            "energy": config.w_energy,
            "bonus": 1.0 if config.arrival_bonus > 0 else 0.0,
        }
        self.keys = KeypointTable(reference)

    def __call__(self, batch: Interactions) -> RewardBatch:
        """The reward of every interaction (see :class:`BatchReward`)."""
        c, lim = self.config, self.limits
        i = np.asarray(batch.grid_index)
        q = batch.q
        barrier, exceeded = velocity_barrier(batch.velocity, lim.v_safe, lim.v_max,
                                             c.velocity_penalty)  # fmt: skip
        err = batch.node_q - self.keys.q[i]
        on_key = self.keys.is_keypoint[i]
        key = keypoint_reward(err, c.key_hit_tol, c.key_near_tol, c.key_hit, c.key_miss)
        bonus = arrival_bonus(err, c.arrival_tol, c.arrival_bonus)
        zeros = np.zeros(i.shape)
        terms = {
            "track": tracking_reward(q - batch.reference_q, c.track_scale, c.track_delta),
            "key": np.where(on_key, key, 0.0),
            "smooth": smoothness_reward(
                batch.acceleration, batch.jerk, lim.a_max, lim.j_max, c.eta
            ),
            "jerk": jerk_reward(batch.jerk, lim.j_max),
            "velocity": barrier,
            "manip": manipulability(q, self.arm) if c.w_manip else zeros,
            "energy": energy_reward(batch.acceleration, lim.a_max),
            "bonus": np.where(i == self.keys.final, bonus, 0.0),
        }
        total = zeros.copy()
        for name in TERMS:
            total = total + self.weights[name] * terms[name]
        # The barrier's -∞ branch ends the episode only when the barrier is part of the reward.
        return RewardBatch(total, terms, exceeded & (c.w_vel > 0))
