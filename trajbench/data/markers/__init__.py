"""Motion-capture markers to joint angles: C3D, TRC and Vicon CSV readers, gaps, marker sets,
segment rotations from the static posture, quality checks, the Butterworth filter, the
agreement with published angles, and the ``markers:`` dataset spec.

The names below are imported on first use (PEP 562), so that ``trajbench --help``, which loads
the ``data`` command, does not pay for scipy. See ``docs/markers.md``.
"""

from __future__ import annotations

import importlib
from typing import Any

from .defaults import DEFAULT_CUTOFF_HZ, DEFAULT_MAX_GAP_FRAMES, DEFAULT_ORDER

_EXPORTS = {
    "Gap": "gaps",
    "GapReport": "gaps",
    "fill_gaps": "gaps",
    "JointAngles": "angles",
    "joint_angles": "angles",
    "MarkerAngles": "pipeline",
    "angles_from_files": "pipeline",
    "compute_angles": "pipeline",
    "trim_to_movement": "pipeline",
    "QualityReport": "quality",
    "compare_with_published": "agreement",
    "MarkerSet": "markerset",
    "bundled_markerset_path": "markerset",
    "load_markerset": "markerset",
    "MarkerTrajectories": "trajectories",
    "butterworth_lowpass": "filtering",
    "load_markers_dataset": "spec",
    "parse_markers_spec": "spec",
    "read_c3d": "c3d",
    "read_markers": "readers",
    "read_trc": "trc",
    "read_vicon_csv": "vicon_csv",
}

__all__ = ["DEFAULT_CUTOFF_HZ", "DEFAULT_MAX_GAP_FRAMES", "DEFAULT_ORDER", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
