"""Cluster poses relative to the static calibration trial, and static-landmark transfer.

The pose of a technical cluster in each dynamic frame is the least-squares rigid fit
(Kabsch/SVD, reflections excluded) of the cluster as it was in the static trial onto the cluster
in that frame::

    R, t = argmin sum_k || R c_k + t - d_k ||^2

with ``c_k`` the static cluster markers (static frames averaged) and ``d_k`` the same markers in a
dynamic frame. ``R`` is the segment's rotation away from the static posture, the segment frame of
the joint-angle convention (:mod:`trajbench.data.markers.angles`). A landmark ``l`` seen only in
the static trial (an epicondyle, a styloid) is carried along as ``R l + t`` (the CAST idea,
Cappozzo et al. 1995). The distance of each dynamic marker from its fitted position is the
cluster's residual, which the quality checks read (:mod:`trajbench.data.markers.quality`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from trajbench.errors import InputError

from .trajectories import MarkerTrajectories

COLLINEAR_SPREAD = 1e-3
"""Smallest spread [m] of a static cluster along its second principal axis (below it the
markers are collinear and define no rotation)."""


def rigid_fit(reference: NDArray, current: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Least-squares rotation and translation taking ``reference`` onto each frame of ``current``.

    Args:
        reference: marker positions [m], shape (M, 3), M >= 3 and not collinear.
        current: the same markers over time [m], shape (N, M, 3), finite.

    Returns:
        R, shape (N, 3, 3), proper rotations; t [m], shape (N, 3); the RMS residual [m],
        shape (N,), of ``R @ reference + t`` against ``current``.
    """
    ref_c = reference.mean(axis=0)
    cur_c = current.mean(axis=1)
    a = reference - ref_c
    b = current - cur_c[:, None, :]
    h = np.einsum("mi,nmj->nij", a, b)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.einsum("nji,nkj->nik", vt, u)))
    fix = np.ones((len(d), 3))
    fix[:, 2] = d
    rot = np.einsum("nji,nj,nkj->nik", vt, fix, u)
    t = cur_c - np.einsum("nij,j->ni", rot, ref_c)
    fitted = np.einsum("nij,mj->nmi", rot, reference) + t[:, None, :]
    rms = np.sqrt(((fitted - current) ** 2).sum(axis=2).mean(axis=1))
    return rot, t, rms


def static_positions(static: MarkerTrajectories, names: Sequence[str]) -> NDArray:
    """Mean position [m] of each named marker over the static frames where all are seen.

    Args:
        static: the static calibration trial.
        names: the markers, K of them.

    Returns:
        Positions [m], shape (K, 3).

    Raises:
        InputError: naming the static file and a marker it lacks or never shows together with
            the others.
    """
    cols = np.stack([static.marker(n) for n in names], axis=1)  # (N, K, 3)
    seen = np.isfinite(cols).all(axis=(1, 2))
    if not seen.any():
        never = [n for k, n in enumerate(names) if np.isnan(cols[:, k]).all()]
        what = (
            f"marker {never[0]!r} is never seen" if never else "the markers are never seen together"
        )
        raise InputError(
            f"{what} in the static trial; the landmark transfer needs {list(names)} in at least "
            "one static frame",
            source=static.source or None,
            field=never[0] if never else ",".join(names),
        )
    return cols[seen].mean(axis=0)


def check_cluster_shape(reference: NDArray, cluster: Sequence[str], source: str) -> None:
    """Raise when the static cluster is degenerate (markers (nearly) collinear).

    Args:
        reference: static cluster positions [m], shape (M, 3).
        cluster: their names.
        source: the static file.
    """
    s = np.linalg.svd(reference - reference.mean(axis=0), compute_uv=False)
    if s[1] < COLLINEAR_SPREAD:
        raise InputError(
            f"cluster {list(cluster)} is (nearly) collinear in the static trial; a rigid fit "
            "needs three markers that span a plane",
            source=source or None,
            field=cluster[0],
        )


@dataclass(frozen=True)
class ClusterPose:
    """A cluster's rigid pose in every frame, relative to the static trial.

    Attributes:
        cluster: the marker set's cluster name (``"humerus"``...).
        markers: the cluster's marker names, M of them.
        reference: the markers in the static trial [m], shape (M, 3).
        rotation: rotation from the static posture, shape (N, 3, 3).
        translation: translation [m], shape (N, 3): a static point ``p`` is at
            ``rotation @ p + translation``.
        residual: distance of each marker from its fitted position [m], shape (N, M).
    """

    cluster: str
    markers: tuple[str, ...]
    reference: NDArray
    rotation: NDArray
    translation: NDArray
    residual: NDArray

    def __post_init__(self) -> None:
        n = self.rotation.shape[0]
        shapes = {
            "reference": (self.reference.shape, (len(self.markers), 3)),
            "rotation": (self.rotation.shape, (n, 3, 3)),
            "translation": (self.translation.shape, (n, 3)),
            "residual": (self.residual.shape, (n, len(self.markers))),
        }
        for name, (got, want) in shapes.items():
            if got != want:
                raise InputError(
                    f"{name} has shape {got}, expected {want}", field=f"{self.cluster} cluster"
                )
        for name in ("reference", "rotation", "translation", "residual"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "markers", tuple(self.markers))

    def carry(self, points: NDArray) -> NDArray:
        """Static-trial points in every frame.

        Args:
            points: positions in the static trial [m], shape (K, 3).

        Returns:
            Positions [m], shape (N, K, 3).
        """
        return np.einsum("nij,kj->nki", self.rotation, points) + self.translation[:, None, :]


def cluster_pose(
    static: MarkerTrajectories, cluster: str, markers: Sequence[str], dynamic: NDArray
) -> ClusterPose:
    """Fit the static cluster onto every dynamic frame.

    Args:
        static: the static trial (the cluster's reference positions, static frames averaged).
        cluster: the cluster's name in the marker set (for messages).
        markers: the cluster's marker names, M of them.
        dynamic: the cluster in the dynamic trial [m], shape (N, M, 3), finite.

    Returns:
        The pose and the per-marker residuals.

    Raises:
        InputError: naming the static file and a marker it lacks, or a collinear cluster.
    """
    reference = static_positions(static, markers)
    check_cluster_shape(reference, markers, static.source)
    rot, t, _ = rigid_fit(reference, dynamic)
    fitted = np.einsum("nij,mj->nmi", rot, reference) + t[:, None, :]
    residual = np.linalg.norm(fitted - dynamic, axis=2)
    return ClusterPose(cluster, tuple(markers), reference, rot, t, residual)
