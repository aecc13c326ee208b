"""The normalised reference the agent corrects, its training grid, and Algorithm 1's update.

Normalisation (``docs/ppo.md`` §2): time is t / T, T the keypoints' duration, so τ ∈ [0, 1];
an angle is (θ - q_min) / (q_max - q_min) per joint, the robot's (or patient's) range of motion
mapped to [0, 1]; a velocity is θ̇ / v_max per joint.

The reference is :func:`trajbench.curves.reference_spline` through the keypoints, or, with
eq. 14's rest ends, :func:`rest_spline` (zero velocity and acceleration at both ends). The
training grid subdivides every keypoint interval into ``substeps`` equal parts, so each keypoint
is a grid point; three rest samples beyond each end (the robot stands still at the first and
last keypoint, eq. 14) let every grid point take full derivative stencils.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BSpline

from trajbench.curves import reference_spline, rest_quintic_spline
from trajbench.derivatives import stencil_weights
from trajbench.planners.ppo.config import EnvConfig
from trajbench.types import N_JOINTS, Keypoints, Limits

GHOSTS = 3
"""Rest samples added beyond each end of the training grid (enough for a jerk stencil)."""

STENCIL_OFFSETS = np.arange(-GHOSTS, 3)
"""Grid offsets a derivative stencil may use (i-3..i+2)."""

STENCIL_NODES: dict[str, tuple[NDArray, NDArray, NDArray]] = {
    "random": (np.arange(-1, 2), np.arange(-1, 2), np.arange(-2, 3)),
    "continuous": (np.arange(-1, 2), np.arange(-1, 2), np.arange(-2, 3)),
    "ordered": (np.arange(-1, 1), np.arange(-2, 1), np.arange(-3, 1)),
}
"""Per sampling mode, the offsets of the velocity, acceleration and jerk stencils (under
continuous sampling, around the nearest grid point, whose node is the sample's own time)."""

CENTRE = int(np.flatnonzero(STENCIL_OFFSETS == 0)[0])
"""Column of offset 0 (the state's own node) in a stencil's nodes."""

LINE16_BOUND = np.pi / 2
"""Algorithm 1 line 16 clips the corrected angle to ± this bound (in the units of its reading)."""

VELOCITY_OBS_BOUND = 1.0
"""Normalised velocities θ̇ / v_max in the state are clipped to ± this bound."""


def fd_weights(nodes: NDArray, x0: float | NDArray, order: int) -> NDArray:
    """Finite-difference weights of the ``order``-th derivative at ``x0`` over ``nodes`` [s].

    :func:`trajbench.derivatives.stencil_weights` on the nodes' offsets from ``x0`` in units of
    their largest distance (so it works on the non-uniform grid of unequal keypoint intervals).

    Args:
        nodes: abscissae [s], shape (n,), distinct, n > order; or a stack (..., n) of stencils.
        x0: where the derivative is wanted [s]: a number, or shape (...) for a stack.
        order: derivative order (1 velocity, 2 acceleration, 3 jerk).

    Returns:
        Weights, the shape of ``nodes``, in units of 1/s^order.
    """
    d = np.asarray(nodes, dtype=float) - np.asarray(x0, dtype=float)[..., None]
    if d.ndim == 1:
        scale = float(np.max(np.abs(d))) or 1.0
        return stencil_weights(d / scale, order) / scale**order
    spread = np.max(np.abs(d), axis=-1, keepdims=True)
    spread = np.where(spread > 0, spread, 1.0)
    return stencil_weights(d / spread, order) / spread**order


@dataclass(frozen=True)
class Stencils:
    """Derivative stencils on the padded grid: indices (M, n) and weights (3, M, n).

    ``weights[0]`` gives velocity [1/s], ``[1]`` acceleration [1/s²], ``[2]`` jerk [1/s³].
    Under continuous sampling (``times`` given) a stencil sits on the nearest grid point's
    neighbours with its centre node moved to the state's own time, and its weights are solved
    for that time (:meth:`weights_at`).

    Attributes:
        index: padded-grid positions of each grid point's nodes, int, shape (M, 6).
        weights: the weights at the grid points themselves, shape (3, M, 6).
        times: times [s] of the padded grid, shape (M + 6,), under continuous sampling; else
            None.
        nodes: the offsets of the velocity, acceleration and jerk stencils.
        duration: the movement's duration T [s] (normalised time τ = t / T).
    """

    index: NDArray
    weights: NDArray
    times: NDArray | None = None
    nodes: tuple[NDArray, NDArray, NDArray] = STENCIL_NODES["random"]
    duration: float = 1.0

    def weights_at(self, i: NDArray, tau: NDArray | None = None) -> NDArray:
        """The weights of the stencils of states at grid points ``i``, shape S + (3, 6).

        Args:
            i: nearest grid indices (unpadded), int, any shape S.
            tau: the states' own normalised times, shape S; used under continuous sampling
                only (a grid state's time is its grid point's), and None means the grid times.
        """
        if self.times is None or tau is None:
            return np.moveaxis(self.weights[:, i, :], 0, -2)
        t = np.asarray(tau, dtype=float) * self.duration
        at = self.times[self.index[i]]  # S + (6,)
        at[..., CENTRE] = t
        out = np.zeros((*np.shape(i), 3, STENCIL_OFFSETS.size))
        for order, offsets in enumerate(self.nodes, start=1):
            cols = np.searchsorted(STENCIL_OFFSETS, offsets)
            out[..., order - 1, cols] = fd_weights(at[..., cols], t, order)
        return out

    def apply_nodes(self, i: NDArray, node_values: NDArray, tau: NDArray | None = None) -> NDArray:
        """Velocity, acceleration and jerk of many states at once, shape S + (3, 4).

        Args:
            i: grid indices (unpadded; the nearest under continuous sampling), int, shape S.
            node_values: positions [rad] at each state's stencil nodes ``index[i]`` (offsets
                :data:`STENCIL_OFFSETS`; the centre holds the state's own angles), shape
                S + (6, 4).
            tau: the states' own normalised times, shape S (see :meth:`weights_at`).
        """
        return self.weights_at(i, tau) @ node_values


def rest_spline(keypoints: Keypoints) -> BSpline:
    """The quintic spline through the keypoints with q̇ = q̈ = 0 at both ends (eq. 14): the
    curve of ``quintic-c4``, q(t) [rad] for t in [0, T] [s]."""
    return rest_quintic_spline(keypoints.t, keypoints.q)


def smoothstep5(x: NDArray) -> NDArray:
    """10x³ - 15x⁴ + 6x⁵ on x clipped to [0, 1]: 0 to 1 with zero slope and curvature at both."""
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10.0 - 15.0 * x + 6.0 * x**2)


class NormalisedReference:
    """The reference trajectory Q_ref of one trial, normalised, on its training grid.

    Args:
        keypoints: the K x 4 keypoints [rad] and their times [s].
        limits: the joint limits (range of motion for the normalisation, V_max for velocities).
        substeps: training-grid intervals between consecutive keypoints.
        rest_ends: eq. 14: Q_ref is :func:`rest_spline` (else the clamped cubic), and
            :meth:`correction_weight` fades corrections in and out over the end intervals.
    """

    def __init__(
        self, keypoints: Keypoints, limits: Limits, substeps: int, rest_ends: bool = False
    ) -> None:
        self.keypoints = keypoints
        self.limits = limits
        self.substeps = int(substeps)
        self.rest_ends = bool(rest_ends)
        self.duration = keypoints.duration
        self.spline = rest_spline(keypoints) if rest_ends else reference_spline(keypoints)
        self.span = limits.q_max - limits.q_min
        tau_k = keypoints.t / self.duration
        parts = [np.linspace(a, b, self.substeps + 1)[:-1] for a, b in itertools.pairwise(tau_k)]
        self.tau: NDArray = np.concatenate([*parts, [1.0]])
        """Training grid in normalised time, shape (M,)."""
        self.keypoint_index: NDArray = np.arange(keypoints.count) * self.substeps
        """Grid index of each keypoint, shape (K,)."""
        self.q_grid: NDArray = self.angles(self.tau)
        """Q_ref on the grid [rad], shape (M, 4)."""

    @property
    def size(self) -> int:
        """Number of training-grid points M."""
        return int(self.tau.size)

    def angles(self, tau: NDArray) -> NDArray:
        """Q_ref [rad] at normalised times ``tau`` (clipped to [0, 1]), shape (N, 4)."""
        return self.spline(np.clip(tau, 0.0, 1.0) * self.duration)

    def correction_weight(self, tau: NDArray) -> NDArray:
        """How much of a correction is kept at normalised times ``tau``, shape (N,).

        1 everywhere without rest ends. With them, w = S(τ / τ_2) · S((1 - τ) / (1 - τ_{K-1}))
        (S = :func:`smoothstep5`, τ_2 and τ_{K-1} the second and second-last keypoint times): w,
        w' and w'' vanish at both ends, so Q_ref + w · correction keeps eq. 14, and w = 1 at
        every keypoint but the first and last (which are Q_ref's own).
        """
        tau = np.asarray(tau, dtype=float)
        if not self.rest_ends:
            return np.ones(tau.shape)
        tau_k = self.keypoints.t / self.duration
        return smoothstep5(tau / tau_k[1]) * smoothstep5((1.0 - tau) / (1.0 - tau_k[-2]))

    def velocities(self, tau: NDArray) -> NDArray:
        """Q_ref's velocity [rad/s] at normalised times ``tau``, shape (N, 4)."""
        return self.spline(np.clip(tau, 0.0, 1.0) * self.duration, 1)

    def normalise(self, q: NDArray) -> NDArray:
        """Joint angles [rad], shape (..., 4), mapped by the range of motion to [0, 1]."""
        return (q - self.limits.q_min) / self.span

    def observations(self, tau: NDArray, include_velocity: bool) -> NDArray:
        """States s = [τ, θ̃1..θ̃4 (, θ̇̃1..θ̇̃4)] (eq. 12), float32, shape (N, 5) or (N, 9).

        Args:
            tau: normalised times, shape (N,).
            include_velocity: append the reference velocities divided by v_max.
        """
        tau = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
        parts = [tau[:, None], np.clip(self.normalise(self.angles(tau)), 0.0, 1.0)]
        if include_velocity:
            v = self.velocities(tau) / self.limits.v_max
            parts.append(np.clip(v, -VELOCITY_OBS_BOUND, VELOCITY_OBS_BOUND))
        return np.concatenate(parts, axis=1).astype(np.float32)

    def padded(self) -> NDArray:
        """Q_ref on the grid with GHOSTS rest samples at each end [rad], shape (M + 6, 4)."""
        q = self.q_grid
        return np.concatenate([np.repeat(q[:1], GHOSTS, 0), q, np.repeat(q[-1:], GHOSTS, 0)])

    @cached_property
    def padded_times(self) -> NDArray:
        """Times [s] of the padded grid, shape (M + 6,); ghosts continue the end spacings."""
        t = self.tau * self.duration
        h0, h1 = t[1] - t[0], t[-1] - t[-2]
        before = t[0] - h0 * np.arange(GHOSTS, 0, -1)
        after = t[-1] + h1 * np.arange(1, GHOSTS + 1)
        return np.concatenate([before, t, after])

    def stencils(self, sampling: str) -> Stencils:
        """Derivative stencils for each grid point: the fewest nodes for each order.

        ``"random"``: central: velocity and acceleration over i-1..i+1, jerk over i-2..i+2
        (neighbours hold the latest correction made there in the episode, else Q_ref).
        ``"ordered"``: backward over the episode's own past: velocity over i-1..i, acceleration
        over i-2..i, jerk over i-3..i. ``"continuous"``: the central stencils of the nearest
        grid point, their centre moved to the state's time (:meth:`Stencils.weights_at`).
        """
        nodes = STENCIL_NODES[sampling]
        index = np.arange(self.size)[:, None] + GHOSTS + STENCIL_OFFSETS[None, :]
        times = self.padded_times
        weights = np.zeros((3, self.size, STENCIL_OFFSETS.size))
        for order, offsets in enumerate(nodes, start=1):
            cols = np.searchsorted(STENCIL_OFFSETS, offsets)
            for i in range(self.size):
                at = times[index[i, cols]]
                weights[order - 1, i, cols] = fd_weights(at, times[i + GHOSTS], order)
        continuous = sampling == "continuous"
        return Stencils(index, weights, times if continuous else None, nodes, self.duration)

    def nearest_index(self, tau: NDArray) -> NDArray:
        """The training-grid point nearest to each normalised time (the lower one on a tie).

        Args:
            tau: normalised times in [0, 1], any shape.

        Returns:
            Grid indices, int, the shape of ``tau``.
        """
        tau = np.asarray(tau, dtype=float)
        upper = np.clip(np.searchsorted(self.tau, tau), 1, self.size - 1)
        lower = upper - 1
        closer_up = np.abs(self.tau[upper] - tau) < np.abs(tau - self.tau[lower])
        return np.where(closer_up, upper, lower).astype(np.int64)

    def held_correction(
        self, i: NDArray, tau: NDArray, q: NDArray, continuous: bool
    ) -> tuple[NDArray, NDArray]:
        """Q_ref at the states and the corrected trajectory at their grid points (``docs/ppo.md``
        §2.1): the states' correction q - Q_ref(τ) held over their cells.

        Args:
            i: the states' grid points (nearest, under continuous sampling), int, shape S.
            tau: the states' normalised times, shape S.
            q: the states' corrected angles [rad], shape S + (4,).
            continuous: the states are at their own times; else at the grid points ``i``.

        Returns:
            (Q_ref at the states, Q_ref at ``i`` plus the correction), both [rad], shape
            S + (4,); on the grid the second is ``q`` itself.
        """
        if continuous:
            tau = np.asarray(tau, dtype=float)
            reference_q = self.angles(tau.ravel()).reshape((*tau.shape, N_JOINTS))
        else:
            reference_q = self.q_grid[i]
        return reference_q, q + (self.q_grid[i] - reference_q)


def apply_action(
    reference: NormalisedReference, tau: NDArray, action: NDArray, env: EnvConfig
) -> tuple[NDArray, NDArray]:
    """Algorithm 1, lines 8-17: the corrected time and angles for actions a = [Δτ, Δθ1..Δθ4].

    The action is in normalised units [-1, 1] (clipped): Δτ = a_0 · time_step_max (Amp_time)
    and Δθ_j = clip(a_j · Amp_angle, ±joint_step_max) (line 15, ±0.087 rad); the corrected time
    τ' = τ + Δτ is clipped to [0, 1] (line 11). The angles θ = Q_ref(τ') + Δθ go through line
    16's ±π/2 clip under ``env.angle_clip`` (:func:`line16_clip`) and then the range of motion.
    With rest ends (eq. 14) the correction θ - Q_ref(τ) is first weighted by
    :meth:`NormalisedReference.correction_weight` at τ.

    Args:
        reference: the trial's reference.
        tau: normalised times of the states, shape (N,).
        action: actions, shape (N, 5).
        env: the decision-process settings.

    Returns:
        (τ' shape (N,), joint angles [rad] shape (N, 4)).
    """
    a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
    tau_new = np.clip(np.asarray(tau, dtype=float) + a[:, 0] * env.time_step_max, 0.0, 1.0)
    dq = np.clip(a[:, 1 : 1 + N_JOINTS] * env.amp_angle, -env.joint_step_max, env.joint_step_max)
    q = reference.angles(tau_new) + dq
    if reference.rest_ends:
        base = reference.angles(tau)
        q = base + reference.correction_weight(tau)[:, None] * (q - base)
    q = line16_clip(reference, q, env.angle_clip)
    return tau_new, np.clip(q, reference.limits.q_min, reference.limits.q_max)


def line16_clip(reference: NormalisedReference, q: NDArray, reading: str) -> NDArray:
    """Algorithm 1 line 16: the angles [rad], shape (..., 4), clipped to ±π/2 under ``reading``.

    ``"normalised"``: the normalised angle (``reference.normalise``) is clipped to ±π/2, which
    never binds within the range of motion (it maps to [0, 1]); ``"radians"``: the angle itself
    is clipped to ±π/2 rad (the same as ±90° in degrees); ``"range"``: no clip.
    """
    if reading == "radians":
        return np.clip(q, -LINE16_BOUND, LINE16_BOUND)
    if reading == "normalised":
        unit = np.clip(reference.normalise(q), -LINE16_BOUND, LINE16_BOUND)
        return reference.limits.q_min + unit * reference.span
    return q
