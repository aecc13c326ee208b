"""Marker-set definition files (TOML): which markers form which segment, and the landmarks.

A marker set names, for one laboratory marker model:

- the lab's vertical and forward axes (``vertical = "+Z"``, ``forward = "+Y"``);
- the technical **clusters** (rigid groups of >= 3 markers): ``scapula`` (acromion), ``humerus``
  and ``forearm`` are the segments of the joint angles; others (``hand``) may carry landmarks;
- the anatomical **landmarks** of the static trial (greater tubercle GT or the glenohumeral
  centre GH, the epicondyles EL and EM, the styloids RS and US), each with its marker and the
  cluster that carries it into the dynamic trial;
- the glenohumeral-centre estimate and the output offsets of the four joints.

The joint-angle convention itself is fixed (:mod:`trajbench.data.markers.angles`). ``{S}`` in a
marker name stands for the arm's side letter (``R`` or ``L``), so one file serves both arms. The
bundled files live in ``data/markersets/`` (``trajbench.resources``); the format is described
in ``docs/markers.md``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from trajbench.errors import InputError
from trajbench.inputs import check_table, read_toml
from trajbench.types import JOINT_NAMES, N_JOINTS, checked_side

REQUIRED_CLUSTERS = ("scapula", "humerus", "forearm")
"""Clusters every marker set defines: the parent of the shoulder and the two arm segments."""

REQUIRED_LANDMARKS = ("EL", "EM", "RS", "US")
"""Landmarks every marker set defines, besides GT or GH for the shoulder centre."""

TOP_LEVEL_KEYS = {
    "name": "string",
    "description": "string",
    "side": "string",
    "vertical": "string",
    "forward": "string",
    "fingertip": "string",
    "clusters": "table",
    "landmarks": "table",
    "shoulder_centre": "table",
    "angles": "table",
}
"""Keys of a marker-set file and their kinds."""

ANGLES_KEYS = {"offset_deg": "table"}
"""Keys of its ``[angles]`` table."""

GH_METHODS = ("landmark", "landmark_offset")
"""Glenohumeral centre estimates: the landmark itself, or the landmark moved medially."""

MIN_CLUSTER = 3
"""Fewest markers in a technical cluster (a rigid fit needs three non-collinear points)."""

_AXES = {"X": 0, "Y": 1, "Z": 2}


def _axis(text: str, *, source: str, field: str) -> NDArray:
    t = text.strip().upper()
    sign = -1.0 if t.startswith("-") else 1.0
    letter = t.lstrip("+-")
    if letter not in _AXES:
        raise InputError(
            f"{text!r} is not a lab axis; write +X, -X, +Y, -Y, +Z or -Z",
            source=source,
            field=field,
            value=text,
        )
    v = np.zeros(3)
    v[_AXES[letter]] = sign
    return v


@dataclass(frozen=True)
class Landmark:
    """An anatomical landmark: the marker that shows it and the cluster that carries it."""

    name: str
    marker: str
    cluster: str


@dataclass(frozen=True)
class MarkerSet:
    """A parsed marker-set file.

    Attributes:
        name: the marker set's name.
        source: the file it came from.
        description: free text.
        side: the default arm, ``"R"`` or ``"L"``.
        vertical: the lab's upward unit axis, shape (3,).
        forward: the lab axis the subject faces, shape (3,), perpendicular to ``vertical``.
        clusters: cluster name -> marker names (with ``{S}``).
        landmarks: landmark name -> :class:`Landmark` (marker names with ``{S}``).
        gh_method: ``"landmark"`` or ``"landmark_offset"``.
        gh_landmark: the landmark the glenohumeral centre comes from (``GH`` or ``GT``).
        gh_medial_offset: medial shift of that landmark [m] for ``landmark_offset``.
        offsets_deg: added to J1..J4 [deg], shape (4,).
        fingertip: marker used for the finger speed (arm detection, trimming, alignment with
            published angles), or "".
    """

    name: str
    source: str
    description: str
    side: str
    vertical: NDArray
    forward: NDArray
    clusters: Mapping[str, tuple[str, ...]]
    landmarks: Mapping[str, Landmark]
    gh_method: str
    gh_landmark: str
    gh_medial_offset: float
    offsets_deg: NDArray = field(default_factory=lambda: np.zeros(N_JOINTS))
    fingertip: str = ""

    def __post_init__(self) -> None:
        for name, shape in (("vertical", (3,)), ("forward", (3,)), ("offsets_deg", (N_JOINTS,))):
            arr = np.array(getattr(self, name), dtype=float)
            if arr.shape != shape:
                raise InputError(
                    f"{name} has shape {arr.shape}, expected {shape}",
                    source=self.source,
                    field=name,
                )
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @staticmethod
    def resolve(name: str, side: str) -> str:
        """A marker name with ``{S}`` replaced by the side letter."""
        return name.replace("{S}", side)

    def cluster(self, name: str, side: str) -> tuple[str, ...]:
        """The markers of cluster ``name`` for that arm."""
        return tuple(self.resolve(m, side) for m in self.clusters[name])

    def landmark_marker(self, name: str, side: str) -> str:
        """The marker that shows landmark ``name`` on that arm."""
        return self.resolve(self.landmarks[name].marker, side)

    def lateral(self) -> NDArray:
        """The lab axis pointing to the subject's right, shape (3,): forward x vertical."""
        return np.cross(self.forward, self.vertical)


def _table(doc: Mapping[str, Any], key: str, source: str) -> Mapping[str, Any]:
    value = doc.get(key)
    if not isinstance(value, Mapping):
        raise InputError(f"missing table [{key}]", source=source, field=key)
    return value


def _names(value: Any, *, source: str, field: str) -> tuple[str, ...]:
    if not (isinstance(value, list) and all(isinstance(v, str) and v for v in value)):
        raise InputError(
            f"must be a list of marker names, got {value!r}", source=source, field=field
        )
    return tuple(value)


def _parse(doc: Mapping[str, Any], source: str) -> MarkerSet:
    check_table(doc, TOP_LEVEL_KEYS, source=source)
    side = str(doc.get("side", "R"))
    checked_side(side, source=source)
    vertical = _axis(str(doc.get("vertical", "+Z")), source=source, field="vertical")
    forward = _axis(str(doc.get("forward", "+Y")), source=source, field="forward")
    if abs(float(vertical @ forward)) > 0:
        raise InputError(
            "forward must be perpendicular to vertical", source=source, field="forward"
        )
    clusters = {
        k: _names(v, source=source, field=f"clusters.{k}")
        for k, v in _table(doc, "clusters", source).items()
    }
    for name, markers in clusters.items():
        if len(markers) < MIN_CLUSTER:
            raise InputError(
                f"cluster {name!r} has {len(markers)} markers; a rigid fit needs at least "
                f"{MIN_CLUSTER}",
                source=source,
                field=f"clusters.{name}",
            )
    for name in REQUIRED_CLUSTERS:
        if name not in clusters:
            raise InputError(
                f"missing cluster {name!r}; a marker set defines {list(REQUIRED_CLUSTERS)}",
                source=source,
                field="clusters",
            )
    landmarks: dict[str, Landmark] = {}
    for name, spec in _table(doc, "landmarks", source).items():
        if not isinstance(spec, Mapping) or "marker" not in spec or "cluster" not in spec:
            raise InputError(
                "a landmark is { marker = NAME, cluster = CLUSTER }",
                source=source,
                field=f"landmarks.{name}",
            )
        if spec["cluster"] not in clusters:
            raise InputError(
                f"cluster {spec['cluster']!r} is not defined; clusters are {sorted(clusters)}",
                source=source,
                field=f"landmarks.{name}.cluster",
                value=spec["cluster"],
            )
        landmarks[name] = Landmark(name, str(spec["marker"]), str(spec["cluster"]))
    shoulder = _table(doc, "shoulder_centre", source)
    gh_method = str(shoulder.get("method", "landmark"))
    if gh_method not in GH_METHODS:
        raise InputError(
            f"unknown method {gh_method!r}; valid are {list(GH_METHODS)}",
            source=source,
            field="shoulder_centre.method",
            value=gh_method,
        )
    gh_landmark = str(shoulder.get("landmark", "GH"))
    for name in (*REQUIRED_LANDMARKS, gh_landmark):
        if name not in landmarks:
            raise InputError(
                f"missing landmark {name!r}; the elbow axis and the segment lengths need "
                f"{[*REQUIRED_LANDMARKS, 'GH|GT']}",
                source=source,
                field="landmarks",
            )
    angles = check_table(doc.get("angles", {}), ANGLES_KEYS, source=source, where="angles")
    offsets_table = check_table(angles.get("offset_deg", {}), dict.fromkeys(JOINT_NAMES, "number"),
                                source=source, where="angles.offset_deg")  # fmt: skip
    offsets = np.array([float(offsets_table.get(j, 0.0)) for j in JOINT_NAMES])
    return MarkerSet(
        name=str(doc.get("name", Path(source).stem)),
        source=source,
        description=str(doc.get("description", "")),
        side=side,
        vertical=vertical,
        forward=forward,
        clusters=MappingProxyType(clusters),
        landmarks=MappingProxyType(landmarks),
        gh_method=gh_method,
        gh_landmark=gh_landmark,
        gh_medial_offset=float(shoulder.get("medial_offset_mm", 0.0)) * 1e-3,
        offsets_deg=offsets,
        fingertip=str(doc.get("fingertip", "")),
    )


def bundled_markerset_path(name: str) -> Path:
    """The path of a bundled marker set, e.g. ``"ue_adl"`` -> ``.../markersets/ue_adl.toml``."""
    return Path(str(resources.files("trajbench.resources") / "markersets" / f"{name}.toml"))


def load_markerset(path_or_name: str | Path) -> MarkerSet:
    """Read a marker-set TOML file, or a bundled one by name (``"ue_adl"``).

    Raises:
        InputError: for a missing file, bad TOML, or any bad entry (names the key).
    """
    path = Path(path_or_name)
    if not path.is_file() and path.suffix == "" and bundled_markerset_path(str(path)).is_file():
        path = bundled_markerset_path(str(path))
    source = str(path)
    doc = read_toml(path, "marker-set file (give a TOML path or a bundled name, e.g. 'ue_adl')")
    return _parse(doc, source)
