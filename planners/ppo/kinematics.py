"""Manipulability of the 4-DOF arm, the R_manip term of the reward (``docs/ppo.md`` §4).

The exoskeleton is modelled as a yaw-pitch-pitch-roll chain from the segment lengths: J1
(shoulder_hadd) turns about the vertical axis z, J2 (shoulder_flex) and J3 (elbow_flex) about the
lateral axis after J1 (positive angles swing the segment forward and up from hanging straight
down), and J4 (forearm_pronation) about the forearm's own axis. The end point is the hand centre
on the forearm axis (forearm + hand length from the elbow), so J4 does not move it.

Yoshikawa's manipulability w = sqrt(det(J Jᵀ)) of the 3 x 4 position Jacobian equals
l1 · l2 · |sin θ3| · r, r the hand centre's distance from the z axis; it is divided by its upper
bound l1 · l2 · (l1 + l2) so that R_manip ∈ [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from trajbench.robot import ArmDefaults


@dataclass(frozen=True)
class ArmLengths:
    """Segment lengths of the kinematic model.

    Attributes:
        upper_arm: shoulder to elbow [m], l1.
        forearm: elbow to the hand centre [m], l2 (forearm plus hand).
    """

    upper_arm: float
    forearm: float

    @classmethod
    def from_defaults(cls, arm: ArmDefaults | None = None) -> ArmLengths:
        """Lengths from a robot profile's arm data (the de Leva defaults when None)."""
        arm = arm or ArmDefaults()
        return cls(arm.upper_arm_length, arm.forearm_length + arm.hand_length)


def _rotations(q: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Unit vectors (N, 3): the lateral joint axis, the upper-arm and the forearm directions."""
    c1, s1 = np.cos(q[:, 0]), np.sin(q[:, 0])
    lateral = np.stack([-s1, c1, np.zeros_like(c1)], axis=-1)  # R_z(q1) @ y
    forward = np.stack([c1, s1, np.zeros_like(c1)], axis=-1)  # R_z(q1) @ x
    down = np.array([0.0, 0.0, -1.0])

    def direction(angle: NDArray) -> NDArray:
        return np.sin(angle)[:, None] * forward + np.cos(angle)[:, None] * down

    return lateral, direction(q[:, 1]), direction(q[:, 1] + q[:, 2])


def position_jacobian(q: NDArray, arm: ArmLengths) -> NDArray:
    """Jacobian of the hand-centre position [m/rad], shape (N, 3, 4).

    Args:
        q: joint angles [rad], shape (N, 4).
        arm: segment lengths.
    """
    q = np.atleast_2d(q)
    lateral, upper, fore = _rotations(q)
    elbow = arm.upper_arm * upper
    hand = elbow + arm.forearm * fore
    z_axis = np.broadcast_to([0.0, 0.0, 1.0], hand.shape)
    # J2, J3 turn about -lateral so that positive angles swing the segment forward.
    cols = [
        np.cross(z_axis, hand),
        np.cross(-lateral, hand),
        np.cross(-lateral, hand - elbow),
        np.cross(fore, hand - elbow),  # zero: the hand centre is on the forearm axis
    ]
    return np.stack(cols, axis=-1)


def yoshikawa(q: NDArray, arm: ArmLengths) -> NDArray:
    """sqrt(det(J Jᵀ)) of :func:`position_jacobian` [m³/rad³], shape (N,) (q [rad], (N, 4))."""
    jac = position_jacobian(q, arm)
    return np.sqrt(np.maximum(np.linalg.det(jac @ np.swapaxes(jac, -1, -2)), 0.0))


def manipulability(q: NDArray, arm: ArmLengths) -> NDArray:
    """Normalised Yoshikawa manipulability in [0, 1], one value per pose.

    Uses the closed form l1 l2 |sin θ3| |l1 sin θ2 + l2 sin(θ2 + θ3)| of :func:`yoshikawa` (the
    tests check that they agree), divided by l1 l2 (l1 + l2); it is evaluated at every
    environment step, where the closed form is about 20 times cheaper.

    Args:
        q: joint angles [rad], shape (..., 4).
        arm: segment lengths.

    Returns:
        Shape (...) of ``q`` without its last axis.
    """
    q = np.asarray(q)
    l1, l2 = arm.upper_arm, arm.forearm
    radius = np.abs(l1 * np.sin(q[..., 1]) + l2 * np.sin(q[..., 1] + q[..., 2]))
    return np.abs(np.sin(q[..., 2])) * radius / (l1 + l2)
