"""From a marker recording and its static trial to the robot's four joint angles.

Steps (``docs/markers.md``): pick the arm (the one whose fingertip travels); report gaps and
fill those of at most ``max_gap`` frames; mirror a left arm onto a right arm; check that every
marker the marker set needs is complete; low-pass the needed markers (Butterworth, zero lag);
fit each cluster's pose from the static trial; check the clusters' rigidity, the segment lengths
and the static posture (refuse or warn, :mod:`trajbench.data.markers.quality`); decompose the
joint rotations (:mod:`trajbench.data.markers.angles`); add the marker set's offsets.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray

from trajbench.errors import InputError
from trajbench.types import SIDES, JointSeries, checked_side

from . import quality as qc
from .angles import JointAngles, joint_angles
from .calibration import ClusterPose, cluster_pose, static_positions
from .defaults import DEFAULT_CUTOFF_HZ, DEFAULT_MAX_GAP_FRAMES, DEFAULT_ORDER
from .filtering import butterworth_lowpass
from .frames import StaticLandmarks, static_landmarks
from .gaps import GapReport, fill_gaps, require_complete
from .markerset import REQUIRED_CLUSTERS, REQUIRED_LANDMARKS, MarkerSet, load_markerset
from .readers import read_markers
from .trajectories import MarkerTrajectories

SIDE_PATH_RATIO = 3.0
"""How many times farther one fingertip must travel than the other for that arm to be taken as
the moving one (UE-ADL: 38 to 216 times; the other hand rests on the table)."""


@dataclass(frozen=True)
class MarkerAngles:
    """Joint angles computed from markers, with what was done and found on the way.

    Attributes:
        series: the trial; t [s], shape (N,), from 0; q [rad], shape (N, 4), anatomical, with
            the marker set's offsets added.
        raw: the angles before the offsets (see :mod:`trajbench.data.markers.angles`).
        rotations: cluster name -> its rotation from the static posture, shape (N, 3, 3).
        landmarks: the static trial's joint centres and elbow axis (as a right arm).
        quality: gaps, cluster residuals, segment lengths, static posture, and the warnings.
        static_gaps: gap report of the static trial.
        fingertip_speed: speed of the fingertip marker [m/s], shape (N,), filtered, or None.
        landmark_sources: landmark -> where it came from.
        notes: remarks for the user (reader notes, the arm, trimming).
    """

    series: JointSeries
    raw: JointAngles
    rotations: Mapping[str, NDArray]
    landmarks: StaticLandmarks
    quality: qc.QualityReport
    static_gaps: GapReport
    fingertip_speed: NDArray | None
    landmark_sources: dict[str, str]
    notes: tuple[str, ...]

    @property
    def gaps(self) -> GapReport:
        """Gap report of the markers the angles use."""
        return self.quality.gaps

    @property
    def warnings(self) -> tuple[str, ...]:
        """Findings above a warning bound."""
        return self.quality.warnings


def onset_offset(speed: NDArray, fraction: float) -> tuple[int, int]:
    """First and last frame index at which ``speed`` exceeds ``fraction`` of its peak.

    Args:
        speed: fingertip speed [m/s], shape (N,).
        fraction: threshold as a fraction of the peak, e.g. 0.03.
    """
    above = np.flatnonzero(speed > fraction * speed.max())
    return int(above[0]), int(above[-1])


def path_length(xyz: NDArray) -> float:
    """Distance [m] travelled by a marker, positions [m] shape (N, 3), over its seen steps."""
    steps = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    return float(np.nansum(steps))


def fingertip_paths(data: MarkerTrajectories, markerset: MarkerSet) -> dict[str, float]:
    """Path length [m] of each arm's fingertip marker that the recording has."""
    if not markerset.fingertip:
        return {}
    names = {s: markerset.resolve(markerset.fingertip, s) for s in SIDES}
    return {s: path_length(data.marker(n)) for s, n in names.items() if data.has(n)}


def choose_side(
    data: MarkerTrajectories, markerset: MarkerSet, side: str | None
) -> tuple[str, list[str], list[str]]:
    """The arm to compute, and the notes and warnings about that choice.

    Without ``side``, the arm whose fingertip travels at least :data:`SIDE_PATH_RATIO` times
    farther than the other's; the marker set's default when the fingertips do not tell. With
    ``side``, a warning when the other arm is the moving one.

    Raises:
        InputError: for a side that is not ``"R"`` or ``"L"``.
    """
    if side is not None:
        checked_side(side)
    paths = fingertip_paths(data, markerset)
    moving = None
    if len(paths) == len(SIDES):
        a, b = sorted(SIDES, key=lambda s: -paths[s])
        if paths[a] > SIDE_PATH_RATIO * paths[b]:
            moving = a
    told = ", ".join(f"{s} {paths[s]:.2f} m" for s in SIDES if s in paths)
    src = data.source
    if side is None:
        if moving is not None:
            return moving, [f"{src}: arm {moving}, the moving one (fingertip paths: {told})"], []
        why = f"fingertip paths: {told}" if paths else "no fingertip marker"
        return markerset.side, [f"{src}: arm {markerset.side}, the marker set's ({why})"], []
    if moving is not None and moving != side:
        return (
            side,
            [],
            [
                f"arm {side} asked for, but the {moving} fingertip is the one that moves "
                f"(paths: {told}): is this an {moving}-arm trial (--side {moving})?"
            ],
        )
    return side, [], []


def _mirror(data: MarkerTrajectories, lateral: NDArray) -> MarkerTrajectories:
    """Reflect positions through the lab's sagittal plane (a left arm becomes a right arm)."""
    xyz = data.xyz - 2.0 * (data.xyz @ lateral)[..., None] * lateral
    return data.replace(xyz, [f"{data.source}: mirrored through the sagittal plane (left arm)"])


def _complete(data: MarkerTrajectories, name: str) -> bool:
    return data.has(name) and bool(np.isfinite(data.marker(name)).all())


def _segments(
    poses: dict[str, ClusterPose], lms: StaticLandmarks, markerset: MarkerSet, side: str
) -> list[tuple[str, str, str, NDArray, NDArray, float]]:
    """The upper arm and the forearm: name, ends, markers, each end in every frame carried by
    its landmark's cluster [m] (shape (N, 3)), and the static-trial length [m]."""
    ms = markerset
    gh_cluster = ms.landmarks[ms.gh_landmark].cluster
    el_cluster, rs_cluster = ms.landmarks["EL"].cluster, ms.landmarks["RS"].cluster
    marker = {lm: ms.landmark_marker(lm, side) for lm in (ms.gh_landmark, *REQUIRED_LANDMARKS)}
    elbow_markers = f"{marker['EL']}/{marker['EM']}"
    wrist_markers = f"{marker['RS']}/{marker['US']}"
    gh_name = "GH" if ms.gh_method == "landmark_offset" else ms.gh_landmark
    ends = {  # name, cluster, static point, markers
        "gh": (gh_name, gh_cluster, lms.gh, marker[ms.gh_landmark]),
        "elbow": ("the elbow centre", el_cluster, lms.elbow, elbow_markers),
        "wrist": ("the wrist centre", rs_cluster, lms.wrist, wrist_markers),
    }
    segments = []
    for segment, (a, b) in (("upper arm", ("gh", "elbow")), ("forearm", ("elbow", "wrist"))):
        (name_a, cl_a, pt_a, mk_a), (name_b, cl_b, pt_b, mk_b) = ends[a], ends[b]
        segments.append((
            segment,
            f"{name_a} by the {cl_a} cluster to {name_b} by the {cl_b} cluster",
            f"{mk_a}-{mk_b}",
            poses[cl_a].carry(pt_a[None])[:, 0],
            poses[cl_b].carry(pt_b[None])[:, 0],
            float(np.linalg.norm(pt_b - pt_a)),
        ))  # fmt: skip
    return segments


def _segment_lengths(
    segments: list[tuple[str, str, str, NDArray, NDArray, float]],
) -> list[qc.SegmentLength]:
    """Each segment's static length and its median length through the dynamic trial."""
    return [
        qc.SegmentLength(name, static, float(np.median(np.linalg.norm(b - a, axis=1))))
        for name, _, _, a, b, static in segments
    ]


def compute_angles(
    dynamic: MarkerTrajectories,
    markerset: MarkerSet,
    static: MarkerTrajectories | None = None,
    *,
    side: str | None = None,
    cutoff: float = DEFAULT_CUTOFF_HZ,
    order: int = DEFAULT_ORDER,
    max_gap: int = DEFAULT_MAX_GAP_FRAMES,
    apply_offsets: bool = True,
    trim: float | None = None,
) -> MarkerAngles:
    """Joint angles J1..J4 of one marker trial.

    Args:
        dynamic: the movement trial; positions [m], shape (N, M, 3).
        markerset: the marker set.
        static: the static calibration trial: the zero posture of every angle, and the
            landmarks. Required (None raises, naming what to pass).
        side: the arm, ``"R"`` or ``"L"``; None: the arm whose fingertip moves (else the marker
            set's default).
        cutoff: low-pass cutoff [Hz] of the marker positions.
        order: Butterworth design order (per pass).
        max_gap: longest gap filled by interpolation [frames].
        apply_offsets: add the marker set's ``[angles.offset_deg]``.
        trim: when given, keep only the frames from the first to the last at which the fingertip
            speed exceeds this fraction of its peak (UE-ADL: 0.03); needs the fingertip marker.

    Returns:
        The angles, the quality report and what was done.

    Raises:
        InputError: without a static trial; for a marker the marker set needs that is missing,
            never seen or has gaps left after filling (names the file and the marker); for a
            cluster marker far from its cluster's rigid fit or a segment length that drifts
            beyond its bound (names the marker and the frame); and for bad options.
    """
    if static is None:
        raise InputError(
            "every joint angle is measured from the static calibration posture; pass the "
            "subject's static trial (--static FILE, or static=FILE in a markers: spec)",
            source=dynamic.source or None,
            field="static",
        )
    side, side_notes, side_warnings = choose_side(dynamic, markerset, side)
    notes = [*dynamic.notes, *static.notes, *side_notes]
    dynamic, gaps = fill_gaps(dynamic, max_gap)
    static, static_gaps = fill_gaps(static, max_gap)
    if side == "L":
        dynamic = _mirror(dynamic, markerset.lateral())
        static = _mirror(static, markerset.lateral())
    ms = markerset
    landmark_names = (ms.gh_landmark, *REQUIRED_LANDMARKS)
    carriers = {ms.landmarks[lm].cluster for lm in landmark_names}
    cluster_names = [*REQUIRED_CLUSTERS, *sorted(carriers - set(REQUIRED_CLUSTERS))]
    members = {c: ms.cluster(c, side) for c in cluster_names}
    fingertip = ms.resolve(ms.fingertip, side) if ms.fingertip else ""
    use_fingertip = bool(fingertip) and _complete(dynamic, fingertip)
    needed = [m for c in cluster_names for m in members[c]]
    needed = list(dict.fromkeys(needed + ([fingertip] if use_fingertip else [])))
    for name in needed:
        dynamic.index(name)  # a missing marker: InputError naming file and marker
    require_complete(dynamic, needed, gaps)
    raw = np.stack([dynamic.marker(m) for m in needed], axis=1)
    smooth = butterworth_lowpass(raw, dynamic.rate, cutoff, order, source=dynamic.source)
    pos = {m: smooth[:, i] for i, m in enumerate(needed)}
    poses = {
        c: cluster_pose(static, c, members[c], np.stack([pos[m] for m in members[c]], axis=1))
        for c in cluster_names
    }
    marker_of = {lm: ms.landmark_marker(lm, side) for lm in landmark_names}
    at_rest = static_positions(static, [marker_of[lm] for lm in landmark_names])
    lms = static_landmarks(
        dict(zip(landmark_names, at_rest, strict=True)),
        ms.gh_medial_offset if ms.gh_method == "landmark_offset" else None,
        source=static.source or None,
    )
    sources = {
        lm: f"static trial ({marker_of[lm]}), carried by the {ms.landmarks[lm].cluster} cluster"
        for lm in landmark_names
    }
    cluster_xyz = {c: np.stack([pos[m] for m in p.markers], axis=1) for c, p in poses.items()}
    qc.check_turn(poses["scapula"], cluster_xyz["scapula"], dynamic, qc.SCAPULA_TURN_MAX_DEG)
    geometry = _segments(poses, lms, ms, side)
    lengths = _segment_lengths(geometry)
    clusters = [qc.check_cluster(p, cluster_xyz[c], dynamic, lengths) for c, p in poses.items()]
    segments = [qc.check_segment(*g, dynamic) for g in geometry]
    spread = [(c, qc.static_spread_deg(static, members[c])) for c in cluster_names]
    used_gaps = gaps.for_markers(needed)
    warnings = [
        *side_warnings,
        *qc.gap_warnings(used_gaps, dynamic.n_frames),
        *qc.quality_warnings(clusters, segments, spread),
    ]
    report = qc.QualityReport(
        used_gaps, tuple(clusters), tuple(segments), tuple(spread), tuple(warnings)
    )
    angles = joint_angles(
        poses["scapula"].rotation,
        poses["humerus"].rotation,
        poses["forearm"].rotation,
        lateral=ms.lateral(),
        forward=ms.forward,
        vertical=ms.vertical,
        flexion_axis=lms.flexion_axis,
        source=static.source or None,
    )
    q = angles.q + (np.deg2rad(ms.offsets_deg) if apply_offsets else 0.0)
    speed = None
    if use_fingertip:
        speed = np.linalg.norm(np.gradient(pos[fingertip], 1.0 / dynamic.rate, axis=0), axis=1)
    stem = Path(dynamic.source).stem
    subject = dynamic.subject
    trial = stem[len(subject) :] if subject and stem.startswith(subject) else stem
    series = JointSeries(
        dynamic.t, q, source=dynamic.source, subject=subject, side=side, trial=trial
    )
    rotations = MappingProxyType({c: p.rotation for c, p in poses.items()})
    result = MarkerAngles(
        series, angles, rotations, lms, report, static_gaps, speed, sources, tuple(notes)
    )
    return (
        result if trim is None else trim_to_movement(result, trim, first_frame=dynamic.first_frame)
    )


def trim_to_movement(
    result: MarkerAngles, fraction: float, *, first_frame: int = 1
) -> MarkerAngles:
    """The frames from movement onset to offset: fingertip speed above ``fraction`` of its peak.

    Args:
        result: angles of a whole trial.
        fraction: threshold as a fraction of the peak fingertip speed, in (0, 1) (UE-ADL: 0.03).
        first_frame: the file's number of the trial's first frame (for the note).

    Raises:
        InputError: without a fingertip speed, or for a fraction outside (0, 1).
    """
    source = result.series.source or None
    if result.fingertip_speed is None:
        raise InputError(
            "trimming needs the marker set's fingertip marker in every frame",
            source=source,
            field="trim",
        )
    if not 0.0 < fraction < 1.0:
        raise InputError(
            f"trim must be a fraction of the peak speed in (0, 1), got {fraction}",
            source=source,
            field="trim",
            value=fraction,
        )
    start, stop = onset_offset(result.fingertip_speed, fraction)
    keep = slice(start, stop + 1)
    s = result.series
    series = JointSeries(
        s.t[: stop - start + 1], s.q[keep], source=s.source, subject=s.subject, side=s.side,
        trial=s.trial,
    )  # fmt: skip
    note = (
        f"{s.source}: trimmed to frames {first_frame + start}-{first_frame + stop} "
        f"({fraction:.0%} of peak fingertip speed)"
    )
    return replace(
        result,
        series=series,
        raw=result.raw.window(keep),
        rotations=MappingProxyType({c: r[keep] for c, r in result.rotations.items()}),
        fingertip_speed=result.fingertip_speed[keep],
        notes=(*result.notes, note),
    )


def angles_from_files(
    markers: str | Path,
    markerset: str | Path | MarkerSet = "ue_adl",
    static: str | Path | None = None,
    **options: object,
) -> MarkerAngles:
    """Read a marker file and its static trial and compute the joint angles.

    Args:
        markers: the movement trial (``.c3d``, ``.trc`` or Vicon ``.csv``).
        markerset: a marker-set TOML path, a bundled name, or a parsed :class:`MarkerSet`.
        static: the static calibration trial (required; None raises naming it).
        **options: passed to :func:`compute_angles` (side, cutoff, order, max_gap,
            apply_offsets, trim).

    Returns:
        As :func:`compute_angles`.
    """
    ms = markerset if isinstance(markerset, MarkerSet) else load_markerset(markerset)
    dynamic = read_markers(markers)
    static_data = read_markers(static) if static is not None else None
    return compute_angles(dynamic, ms, static_data, **options)  # type: ignore[arg-type]
