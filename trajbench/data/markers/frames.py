"""Joint centres and axes from the anatomical landmarks of the static trial.

The landmarks (greater tubercle GT, lateral and medial epicondyles EL/EM, radial and ulnar
styloids RS/US) are only seen in the static calibration trial. From them:

- the elbow's flexion axis: EM to EL (medial to lateral), the first axis of the elbow
  decomposition (:mod:`trajbench.data.markers.angles`);
- the elbow centre E = (EL + EM)/2 and the wrist centre W = (RS + US)/2;
- the glenohumeral centre GH: GT itself (marker-set method ``landmark``) or GT moved medially
  by one humeral-head radius along the epicondylar axis (``landmark_offset``).

E, W and GH are the ends of the segment lengths that the quality checks follow
(:mod:`trajbench.data.markers.quality`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from trajbench.errors import InputError

DEGENERATE_LENGTH = 1e-6
"""Shortest vector [m] taken as defining a direction."""


def unit(v: NDArray, what: str, *, source: str | None = None) -> NDArray:
    """Unit vectors along the last axis, shape (..., 3).

    Raises:
        InputError: when a vector is (nearly) zero, e.g. two landmarks coincide; names ``what``.
    """
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    if (norm < DEGENERATE_LENGTH).any():
        raise InputError(
            f"cannot build the {what}: two landmarks coincide", source=source, field=what
        )
    return v / norm


def medial_offset(gt: NDArray, el: NDArray, em: NDArray, offset: float) -> NDArray:
    """A glenohumeral-centre estimate: the greater tubercle moved medially.

    Args:
        gt: greater tubercle [m], shape (..., 3).
        el: lateral epicondyle [m], shape (..., 3).
        em: medial epicondyle [m], shape (..., 3).
        offset: medial distance [m].

    Returns:
        The estimate [m], shape (..., 3).
    """
    return gt + offset * unit(em - el, "epicondylar axis")


@dataclass(frozen=True)
class StaticLandmarks:
    """The joint centres and the flexion axis of the static trial (one arm, as a right arm).

    Attributes:
        gh: glenohumeral centre [m], shape (3,).
        elbow: elbow centre (EL + EM)/2 [m], shape (3,).
        wrist: wrist centre (RS + US)/2 [m], shape (3,).
        flexion_axis: unit axis from EM to EL, shape (3,).
    """

    gh: NDArray
    elbow: NDArray
    wrist: NDArray
    flexion_axis: NDArray

    def __post_init__(self) -> None:
        for name in ("gh", "elbow", "wrist", "flexion_axis"):
            arr = np.array(getattr(self, name), dtype=float)
            if arr.shape != (3,):
                raise InputError(f"{name} has shape {arr.shape}, expected (3,)", field=name)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


def static_landmarks(
    points: dict[str, NDArray], gh_offset: float | None, *, source: str | None = None
) -> StaticLandmarks:
    """Joint centres and flexion axis from the static landmark positions.

    Args:
        points: ``GT`` (or ``GH``), ``EL``, ``EM``, ``RS``, ``US`` -> position [m], shape (3,).
        gh_offset: medial offset [m] of GT for the glenohumeral centre, or None to take the
            shoulder landmark itself (``points["GH"]`` if present, else ``points["GT"]``).
        source: the static trial (for messages).
    """
    el, em = points["EL"], points["EM"]
    axis = unit(el - em, "epicondylar axis", source=source)
    if gh_offset is None:
        gh = points["GH"] if "GH" in points else points["GT"]
    else:
        gh = medial_offset(points["GT"], el, em, gh_offset)
    return StaticLandmarks(gh, (el + em) / 2.0, (points["RS"] + points["US"]) / 2.0, axis)
