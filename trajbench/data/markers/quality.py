"""Quality of a marker trial: gaps, cluster rigidity, segment lengths, the static posture.

Checked on every trial before its angles are used (``docs/markers.md`` has the figures of the
UE-ADL trials that set the bounds):

- **gaps** of the markers the angles need: every gap is reported; a needed marker with a gap
  left unfilled refuses the trial (:func:`trajbench.data.markers.gaps.require_complete`); one
  with more than :data:`FILLED_WARN_FRACTION` of its frames interpolated warns.
- **cluster rigidity**: the distance of each cluster marker from where the rigid fit of the
  whole cluster puts it (:class:`~trajbench.data.markers.calibration.ClusterPose`). Skin motion
  keeps it at a few mm; a swapped, mislabelled or re-stuck marker moves it by a large part of the
  marker spacing. Above :data:`MARKER_RESIDUAL_WARN` a warning, above
  :data:`MARKER_RESIDUAL_MAX` the trial is refused, naming the marker and frame.
- **segment lengths**: the upper arm from the glenohumeral centre (carried by the scapula
  cluster) to the elbow centre (carried by the humerus cluster), and the forearm from the elbow
  centre (humerus cluster) to the wrist centre (forearm cluster), against their static-trial
  lengths. Each end is carried by a different cluster, so the length drifts when the clusters
  disagree about a joint. Above :data:`SEGMENT_DRIFT_WARN` of the static length a warning, above
  :data:`SEGMENT_DRIFT_MAX` the trial is refused, naming the landmarks and the frame.
- **scapula turn**: the acromion cluster's rotation from the static posture. A swap of two of
  its markers can pass the rigidity check (the cluster is nearly symmetric) but turns the fit by
  150-180 deg; above :data:`SCAPULA_TURN_MAX_DEG` the trial is refused.
- **static posture**: the largest rotation of a cluster within the static trial from its mean
  pose (the zero of every angle is that mean). Above :data:`STATIC_SPREAD_WARN_DEG` a warning.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from trajbench.errors import InputError

from .calibration import ClusterPose, cluster_pose, rigid_fit
from .gaps import GapReport
from .trajectories import MarkerTrajectories

MARKER_RESIDUAL_WARN = 0.006
"""Residual of a cluster marker [m] above which the trial warns. The 16 UE-ADL trials reach
3.7 mm (scapula, humerus and forearm clusters, filtered markers)."""

MARKER_RESIDUAL_MAX = 0.010
"""Residual of a cluster marker [m] above which the trial is refused. Two swapped markers of a
UE-ADL upper-arm or forearm cluster leave at least 11 mm (``docs/markers.md``)."""

SEGMENT_DRIFT_WARN = 0.25
"""Drift of a segment length, as a fraction of its static length, above which the trial warns.
The 16 UE-ADL trials reach 0.19 (upper arm: the acromion cluster slides over the shoulder)."""

SEGMENT_DRIFT_MAX = 0.5
"""Drift of a segment length (fraction of the static length) above which the trial is refused."""

SCAPULA_TURN_MAX_DEG = 90.0
"""Largest rotation [deg] of the scapula (acromion) cluster from the static posture before the
trial is refused. The 16 UE-ADL trials reach 45 deg; two swapped diagonal markers of the
near-square acromion cluster leave residuals of only 4-8 mm but turn its fit by 150-180 deg."""

STATIC_SPREAD_WARN_DEG = 5.0
"""Rotation of a cluster within the static trial [deg] above which the trial warns (the zero
posture is then blurred). The UE-ADL static trials reach 2.4 deg."""

STATIC_MISMATCH_SHARE = 0.9
"""Share of a trial's frames in which a cluster marker is off its fit above which the refusal
names a static trial of another subject (or session) as the likely cause: a marker that came
loose or was relabelled moves at some frame; a cluster whose markers were placed otherwise than
in the static trial is off in every frame. The 16 UE-ADL trials of ADL001 with ADL002's static
trial, and of ADL008 with ADL001's, are off in every frame."""

FILLED_WARN_FRACTION = 0.05
"""Fraction of a needed marker's frames filled by interpolation above which the trial warns."""


@dataclass(frozen=True)
class ClusterCheck:
    """The worst marker of one cluster.

    Attributes:
        cluster: the marker set's cluster name.
        marker: the marker farthest from its rigid fit.
        frame: the file's frame number where it is farthest.
        residual: that distance [m].
        turn_deg: the cluster's largest rotation from the static posture [deg].
    """

    cluster: str
    marker: str
    frame: int
    residual: float
    turn_deg: float

    def __str__(self) -> str:
        return (
            f"{self.cluster} cluster: largest marker residual {1e3 * self.residual:.1f} mm "
            f"({self.marker}, frame {self.frame}); largest turn from the static posture "
            f"{self.turn_deg:.0f} deg"
        )


@dataclass(frozen=True)
class SegmentLength:
    """A segment's length in the static trial and through a dynamic trial's clusters.

    Attributes:
        segment: ``"upper arm"`` or ``"forearm"``.
        static_length: from the static trial's landmarks [m].
        median_length: the median over the dynamic trial's frames of the distance between its
            two ends, each carried by its cluster [m].
    """

    segment: str
    static_length: float
    median_length: float

    @property
    def difference(self) -> float:
        """``|median_length - static_length|`` [m]."""
        return abs(self.median_length - self.static_length)


def lengths_text(lengths: Sequence[SegmentLength]) -> str:
    """The segment lengths of both trials, largest difference first, for a message."""
    ordered = sorted(lengths, key=lambda s: -s.difference)
    parts = [f"{s.segment} {1e3 * s.median_length:.0f} mm here, {1e3 * s.static_length:.0f} mm "
             "in the static trial" for s in ordered]  # fmt: skip
    return (
        f"segment lengths differ by up to {1e3 * ordered[0].difference:.0f} mm ({'; '.join(parts)})"
    )


@dataclass(frozen=True)
class SegmentCheck:
    """The length drift of one segment.

    Attributes:
        segment: ``"upper arm"`` or ``"forearm"``.
        ends: what its two ends are and which cluster carries each.
        field: the markers of its ends (for messages).
        static_length: length in the static trial [m].
        drift: largest ``|length(t) - static_length|`` [m].
        frame: the file's frame number of the largest drift.
    """

    segment: str
    ends: str
    field: str
    static_length: float
    drift: float
    frame: int

    @property
    def fraction(self) -> float:
        """The drift as a fraction of the static length."""
        return self.drift / self.static_length

    def __str__(self) -> str:
        return (
            f"{self.segment} length ({self.ends}): {1e3 * self.static_length:.0f} mm in the "
            f"static trial, drift up to {1e3 * self.drift:.0f} mm ({self.fraction:.0%}, "
            f"frame {self.frame})"
        )


@dataclass(frozen=True)
class QualityReport:
    """What the checks found on one trial (none of it above a refusal bound).

    Attributes:
        gaps: gap report of the markers the angles need.
        clusters: the worst marker of each cluster.
        segments: the segment-length drifts.
        static_spread_deg: cluster name -> largest rotation within the static trial [deg].
        warnings: one line per finding above a warning bound.
    """

    gaps: GapReport
    clusters: tuple[ClusterCheck, ...]
    segments: tuple[SegmentCheck, ...]
    static_spread_deg: tuple[tuple[str, float], ...]
    warnings: tuple[str, ...]

    def __post_init__(self) -> None:
        for name in ("clusters", "segments", "static_spread_deg", "warnings"):
            object.__setattr__(self, name, tuple(getattr(self, name)))

    def lines(self) -> list[str]:
        """One readable line per finding (warnings are listed by :attr:`warnings`)."""
        out = [f"gap {g}" for g in self.gaps.gaps] or ["gaps: none in the markers used"]
        out += [str(c) for c in self.clusters]
        out += [str(s) for s in self.segments]
        spread = ", ".join(f"{name} {deg:.1f} deg" for name, deg in self.static_spread_deg)
        out.append(f"static posture: largest cluster rotation within the static trial: {spread}")
        return out


def swapped_pair(
    reference: NDArray, frames: NDArray, max_turn_deg: float | None = None
) -> tuple[int, int, NDArray] | None:
    """The two markers whose exchange makes the most frames fit the static cluster, if any.

    Args:
        reference: the cluster in the static trial [m], shape (M, 3).
        frames: the cluster in K dynamic frames [m], shape (K, M, 3).
        max_turn_deg: when given, the exchange must also bring the cluster's rotation from the
            static posture within this bound [deg].

    Returns:
        Indices (i, j) and a mask, shape (K,), of the frames that the exchange explains (every
        residual below :data:`MARKER_RESIDUAL_WARN`); None when it explains no frame.
    """
    best: tuple[int, int, NDArray] | None = None
    for i, j in combinations(range(frames.shape[1]), 2):
        swapped = frames.copy()
        swapped[:, [i, j]] = swapped[:, [j, i]]
        rot, t, _ = rigid_fit(reference, swapped)
        fitted = np.einsum("kab,mb->kma", rot, reference) + t[:, None, :]
        explained = np.linalg.norm(fitted - swapped, axis=2).max(axis=1) < MARKER_RESIDUAL_WARN
        if max_turn_deg is not None:
            explained &= turn_deg(rot) <= max_turn_deg
        if explained.any() and (best is None or explained.sum() > best[2].sum()):
            best = (i, j, explained)
    return best


def turn_deg(rotation: NDArray) -> NDArray:
    """Rotation angle [deg] of each rotation, shape (N, 3, 3) -> (N,)."""
    return np.degrees(Rotation.from_matrix(rotation).magnitude())


def _swap_text(
    pose: ClusterPose, pair: tuple[int, int, NDArray], over: NDArray, data: MarkerTrajectories
) -> str:
    a, b = pose.markers[pair[0]], pose.markers[pair[1]]
    since = data.frame_number(int(over[np.argmax(pair[2])]))
    return f"markers {a!r} and {b!r} look swapped at frame {since}"


def check_turn(
    pose: ClusterPose, dynamic: NDArray, data: MarkerTrajectories, limit_deg: float
) -> None:
    """Refuse a cluster that turns more than ``limit_deg`` from the static posture.

    Args:
        pose: the cluster's fitted pose.
        dynamic: the cluster in the dynamic trial [m], shape (N, M, 3).
        data: the dynamic trial (for the file and frame numbers).
        limit_deg: the bound [deg].

    Raises:
        InputError: naming the file, the markers that look swapped (else the cluster's first
            marker), the first frame above the bound and the angle.
    """
    turn = turn_deg(pose.rotation)
    over = np.flatnonzero(turn > limit_deg)
    if not len(over):
        return
    first = int(over[0])
    pair = swapped_pair(pose.reference, dynamic[over], limit_deg)
    cause = (
        f"{_swap_text(pose, pair, over, data)}: exchanging them brings it back"
        if pair is not None
        else "a mislabelled cluster, or a static trial of another session"
    )
    raise InputError(
        f"the {pose.cluster} cluster is turned {turn[first]:.0f} deg from the static posture at "
        f"frame {data.frame_number(first)} ({len(over)} frames above {limit_deg:.0f} deg, more "
        f"than the segment turns): {cause}; fix the labels in the capture software",
        source=data.source or None,
        field=pose.markers[pair[0]] if pair is not None else pose.markers[0],
        value=round(float(turn[first]), 1),
    )


def check_cluster(
    pose: ClusterPose,
    dynamic: NDArray,
    data: MarkerTrajectories,
    lengths: Sequence[SegmentLength] = (),
) -> ClusterCheck:
    """The worst marker of a cluster; refuse above :data:`MARKER_RESIDUAL_MAX`.

    Args:
        pose: the cluster's fitted pose and residuals.
        dynamic: the cluster in the dynamic trial [m], shape (N, M, 3).
        data: the dynamic trial (for the file and frame numbers).
        lengths: the segment lengths of both trials, told when the likely cause is a static
            trial of another subject (:data:`STATIC_MISMATCH_SHARE`).

    Raises:
        InputError: naming the file, the marker (or the two that look swapped), the first frame
            above the bound and the distance.
    """
    res, markers = pose.residual, pose.markers
    i, m = np.unravel_index(int(np.argmax(res)), res.shape)
    turn = float(turn_deg(pose.rotation).max())
    check = ClusterCheck(
        pose.cluster, markers[m], data.frame_number(int(i)), float(res[i, m]), turn
    )
    if check.residual <= MARKER_RESIDUAL_MAX:
        return check
    over = np.flatnonzero((res > MARKER_RESIDUAL_MAX).any(axis=1))
    first = int(over[0])
    worst = int(np.argmax(res[first]))
    pair = swapped_pair(pose.reference, dynamic[over])
    frame = data.frame_number(first)
    extent = (
        f"{len(over)} frames with a marker over {1e3 * MARKER_RESIDUAL_MAX:.0f} mm from the fit; "
        f"largest {1e3 * check.residual:.0f} mm, {check.marker} at frame {check.frame}"
    )
    if pair is not None:
        field = markers[pair[0]]
        message = (
            f"{_swap_text(pose, pair, over, data)}: the {pose.cluster} cluster fits its static "
            f"shape only with them exchanged, in {int(pair[2].sum())} frames ({extent}, the "
            f"first at frame {frame})"
        )
    else:
        field = markers[worst]
        message = (
            f"marker {field!r} is {1e3 * res[first, worst]:.0f} mm from where the rest of the "
            f"{pose.cluster} cluster puts it at frame {frame} ({extent})"
        )
        if len(over) >= STATIC_MISMATCH_SHARE * len(res):  # off everywhere, not from a frame on
            evidence = f"; {lengths_text(lengths)}" if lengths else ""
            raise InputError(
                f"{message}: the cluster is off in {len(over)} of {len(res)} frames, so the "
                f"static trial is likely of another subject (or session){evidence}; pass this "
                "subject's static trial of the same session",
                source=data.source or None,
                field=field,
                value=round(1e3 * float(res[first, worst]), 1),
            )
        message += ": a swapped or mislabelled marker, or one that moved after the static trial"
    raise InputError(
        f"{message}; fix the labels in the capture software",
        source=data.source or None,
        field=field,
        value=round(1e3 * float(res[first, worst]), 1),
    )


def check_segment(
    segment: str,
    ends: str,
    field: str,
    proximal: NDArray,
    distal: NDArray,
    static_length: float,
    data: MarkerTrajectories,
) -> SegmentCheck:
    """The length drift of a segment; refuse above :data:`SEGMENT_DRIFT_MAX`.

    Args:
        segment: ``"upper arm"`` or ``"forearm"``.
        ends: its two ends and the clusters that carry them (for messages).
        field: the markers of its ends (for messages).
        proximal: the proximal end in every frame [m], shape (N, 3).
        distal: the distal end in every frame [m], shape (N, 3).
        static_length: the length in the static trial [m].
        data: the dynamic trial (for the file and frame numbers).

    Raises:
        InputError: naming the file, the segment's markers, the frame and the lengths.
    """
    length = np.linalg.norm(distal - proximal, axis=1)
    drift = np.abs(length - static_length)
    i = int(np.argmax(drift))
    check = SegmentCheck(
        segment, ends, field, static_length, float(drift[i]), data.frame_number(int(i))
    )
    if check.fraction > SEGMENT_DRIFT_MAX:
        first = int(np.flatnonzero(drift > SEGMENT_DRIFT_MAX * static_length)[0])
        raise InputError(
            f"the {segment} ({ends}) is {1e3 * length[first]:.0f} mm long at frame "
            f"{data.frame_number(first)} against {1e3 * static_length:.0f} mm in the static "
            f"trial (drift {drift[first] / static_length:.0%}, bound {SEGMENT_DRIFT_MAX:.0%}; "
            f"largest {check.fraction:.0%} at frame {check.frame}): a cluster is mislabelled or "
            "the static trial is not of this session",
            source=data.source or None,
            field=field,
            value=round(1e3 * float(length[first]), 1),
        )
    return check


def static_spread_deg(static: MarkerTrajectories, markers: Sequence[str]) -> float:
    """Largest rotation [deg] of a cluster within the static trial, from its mean pose.

    Args:
        static: the static trial.
        markers: the cluster's marker names.
    """
    cols = np.stack([static.marker(n) for n in markers], axis=1)
    seen = np.isfinite(cols).all(axis=(1, 2))
    pose = cluster_pose(static, "static", markers, cols[seen])
    return float(np.degrees(Rotation.from_matrix(pose.rotation).magnitude().max()))


def gap_warnings(gaps: GapReport, n_frames: int) -> list[str]:
    """A warning per needed marker with more than :data:`FILLED_WARN_FRACTION` interpolated.

    Args:
        gaps: gap report of the needed markers.
        n_frames: frames in the trial.
    """
    filled: dict[str, int] = {}
    for g in gaps.gaps:
        if g.filled:
            filled[g.marker] = filled.get(g.marker, 0) + g.length
    return [
        f"marker {name}: {count} of {n_frames} frames ({count / n_frames:.1%}) filled by "
        f"interpolation (warning above {FILLED_WARN_FRACTION:.0%})"
        for name, count in sorted(filled.items())
        if count > FILLED_WARN_FRACTION * n_frames
    ]


def quality_warnings(
    clusters: Sequence[ClusterCheck],
    segments: Sequence[SegmentCheck],
    spread: Sequence[tuple[str, float]],
) -> list[str]:
    """The warning lines of the cluster, segment and static-posture checks."""
    out = [
        f"{c} is above {1e3 * MARKER_RESIDUAL_WARN:.0f} mm: the cluster deforms (skin motion, "
        "a loose marker)"
        for c in clusters
        if c.residual > MARKER_RESIDUAL_WARN
    ]
    out += [
        f"{s} is above {SEGMENT_DRIFT_WARN:.0%}: the clusters disagree about a joint"
        for s in segments
        if s.fraction > SEGMENT_DRIFT_WARN
    ]
    out += [
        f"the {name} cluster turns {deg:.1f} deg within the static trial (warning above "
        f"{STATIC_SPREAD_WARN_DEG:.0f} deg): the zero posture is blurred"
        for name, deg in spread
        if deg > STATIC_SPREAD_WARN_DEG
    ]
    return out
