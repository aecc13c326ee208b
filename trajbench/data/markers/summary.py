"""What ``trajbench data angles`` and ``run --dataset markers:`` print about a marker trial."""

from __future__ import annotations

import numpy as np

from trajbench.types import JOINT_NAMES

from .agreement import Comparison
from .pipeline import MarkerAngles


def describe(result: MarkerAngles, comparison: Comparison | None = None) -> list[str]:
    """The report of one trial: frames, notes, landmarks, quality, ranges, agreement.

    Args:
        result: the computed angles.
        comparison: the agreement with published angles, if any.

    Returns:
        Lines to print (without the warnings: :func:`warnings`).
    """
    s = result.series
    out = [f"{s.source}: {len(s.t)} frames, {s.duration:.2f} s, arm {s.side}"]
    out += [f"  note: {note}" for note in result.notes]
    out += [f"  landmark {lm}: {where}" for lm, where in sorted(result.landmark_sources.items())]
    out += [f"  {line}" for line in result.quality.lines()]
    q = np.rad2deg(s.q)
    out += [
        f"  {joint:<18} {q[:, j].min():8.1f} .. {q[:, j].max():8.1f} deg"
        for j, joint in enumerate(JOINT_NAMES)
    ]
    if comparison is not None:
        out += comparison.lines()
    return out


def warnings(result: MarkerAngles, comparison: Comparison | None = None) -> list[str]:
    """The warning lines of a trial (quality, then agreement), each starting ``warning:``."""
    found = [*result.warnings, *(comparison.warnings if comparison is not None else ())]
    return [f"warning: {result.series.source}: {w}" for w in found]
