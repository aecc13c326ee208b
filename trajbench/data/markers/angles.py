"""The joint-angle convention: segment rotations from the static posture, J1-J4.

Segment frames: each segment (scapula, humerus, forearm) is followed by its technical cluster;
its rotation ``R_s(t)`` is the rigid rotation that takes the cluster from the static calibration
trial to frame t (:func:`trajbench.data.markers.calibration.cluster_pose`). Every segment frame
therefore coincides with the lab's axes in the static posture, and every joint angle is zero
there: the static posture is the zero of all four joints. Joint rotations are
``R_joint = R_parent^T R_child``, in lab coordinates of the static posture.

With the lab's unit axes ``lateral`` (to the subject's right; a left arm is mirrored onto a
right arm first), ``forward`` and ``vertical`` (up), both decompositions are intrinsic
(Davenport) sequences about axes given in those coordinates, first axis fixed in the parent,
last fixed in the child, middle axis floating:

- shoulder (humerus in the scapula/acromion cluster): ``vertical, lateral, forward``, i.e. the
  intrinsic Cardan sequence Z-X-Y of the lab. **J1** = the angle about the vertical (horizontal
  adduction positive: the arm swings from forward towards the midline), **J2** = the angle about
  the lateral axis (flexion positive: the arm rises forwards); the third is axial rotation.
- elbow (forearm in humerus): ``flexion axis, floating, forward`` with the flexion axis the
  epicondylar axis (medial to lateral epicondyle) of the static trial and the floating axis
  ``flexion x forward`` normalised. **J3** = the first angle (flexion positive), **J4** = the
  third, about the forearm's forward axis of the static posture (supination positive: the thumb,
  up in the static posture, turns laterally); the second is the carrying angle.

Right-hand rule throughout. ``docs/markers.md`` gives the reasons and the measured agreement.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from trajbench.errors import InputError
from trajbench.types import N_JOINTS

MIN_AXIS_SINE = 0.1
"""Smallest sine of the angle between the elbow's flexion axis and the forward axis (below it
the floating axis is undefined: the epicondyles line up with the forearm)."""


def relative(parent: NDArray, child: NDArray) -> NDArray:
    """Child rotation in parent coordinates, ``R_p^T R_c``; both (N, 3, 3). Returns (N, 3, 3)."""
    return np.einsum("nji,njk->nik", parent, child)


def davenport(rotation: NDArray, axes: NDArray) -> NDArray:
    """Intrinsic angles about three axes [rad], shape (N, 3), unwrapped over time.

    ``rotation = R_{a0}(θ0) R_{a1}(θ1) R_{a2}(θ2)``, the axes given in the coordinates of the
    rotation (``scipy.spatial.transform.Rotation.as_davenport``, intrinsic).

    Args:
        rotation: joint rotations, shape (N, 3, 3).
        axes: unit axes, shape (3, 3), one per row; row 1 perpendicular to rows 0 and 2.

    Returns:
        The three angles [rad], continuous in time (no 2π jumps).
    """
    angles = Rotation.from_matrix(rotation).as_davenport(axes, "intrinsic")
    return np.unwrap(np.atleast_2d(angles), axis=0)


def elbow_axes(flexion_axis: NDArray, forward: NDArray, *, source: str | None = None) -> NDArray:
    """The elbow's decomposition axes: flexion, floating, forward, shape (3, 3) (rows).

    Args:
        flexion_axis: medial-to-lateral epicondylar axis in the static trial, shape (3,).
        forward: the lab's forward unit axis, shape (3,).
        source: the static trial (for messages).

    Raises:
        InputError: when the epicondylar axis is (nearly) along the forward axis.
    """
    e1 = flexion_axis / np.linalg.norm(flexion_axis)
    floating = np.cross(e1, forward)
    sine = float(np.linalg.norm(floating))
    if sine < MIN_AXIS_SINE:
        raise InputError(
            f"the epicondylar axis of the static trial is within "
            f"{np.degrees(np.arcsin(sine)):.0f} deg of the forward axis; the elbow's flexion and "
            "forearm axes must differ (check the epicondyle markers and the marker set's forward "
            "axis)",
            source=source,
            field="EL/EM",
        )
    return np.stack([e1, floating / sine, forward])


@dataclass(frozen=True)
class JointAngles:
    """Angles of one trial before the marker set's output offsets.

    Attributes:
        q: J1..J4 [rad], shape (N, 4), in the conventions of the module docstring.
        shoulder: horizontal adduction, flexion, axial rotation [rad], shape (N, 3).
        elbow: flexion, carrying angle, supination [rad], shape (N, 3).
    """

    q: NDArray
    shoulder: NDArray
    elbow: NDArray

    def __post_init__(self) -> None:
        n = np.asarray(self.q).shape[0]
        for name, width in (("q", N_JOINTS), ("shoulder", 3), ("elbow", 3)):
            arr = np.array(getattr(self, name), dtype=float)
            if arr.shape != (n, width):
                raise InputError(f"{name} has shape {arr.shape}, expected ({n}, {width})")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def window(self, keep: slice) -> JointAngles:
        """The angles of the frames ``keep``."""
        return JointAngles(self.q[keep], self.shoulder[keep], self.elbow[keep])


def joint_angles(
    scapula: NDArray,
    humerus: NDArray,
    forearm: NDArray,
    *,
    lateral: NDArray,
    forward: NDArray,
    vertical: NDArray,
    flexion_axis: NDArray,
    source: str | None = None,
) -> JointAngles:
    """The robot's four joint angles from the segment rotations.

    Args:
        scapula: acromion-cluster rotations from the static posture, shape (N, 3, 3).
        humerus: upper-arm-cluster rotations from the static posture, shape (N, 3, 3).
        forearm: forearm-cluster rotations from the static posture, shape (N, 3, 3).
        lateral: the lab's unit axis to the subject's right, shape (3,).
        forward: the lab's forward unit axis, shape (3,).
        vertical: the lab's upward unit axis, shape (3,).
        flexion_axis: medial-to-lateral epicondylar axis of the static trial, shape (3,).
        source: the static trial (for messages).

    Returns:
        The angles; ``q`` [rad], shape (N, 4): J1 = ``shoulder[:, 0]``, J2 = ``shoulder[:, 1]``,
        J3 = ``elbow[:, 0]``, J4 = ``elbow[:, 2]``.
    """
    shoulder = davenport(relative(scapula, humerus), np.stack([vertical, lateral, forward]))
    axes = elbow_axes(flexion_axis, forward, source=source)
    elbow = davenport(relative(humerus, forearm), axes)
    q = np.stack([shoulder[:, 0], shoulder[:, 1], elbow[:, 0], elbow[:, 2]], axis=1)
    return JointAngles(q, shoulder, elbow)
