"""What the learning-from-demonstration planners share: the library import, demonstrations on a
phase grid, and the output grid."""

from __future__ import annotations

from types import ModuleType

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from trajbench.curves import uniform_grid
from trajbench.errors import MissingDependencyError
from trajbench.types import JointSeries

LFD_EXTRA = "lfd"
"""The extra that installs ``movement-primitives`` (and ``pytransform3d`` for its DMPs)."""


def import_library(module: str) -> ModuleType:
    """``movement_primitives.MODULE``, or a clear error naming the extra.

    Raises:
        MissingDependencyError: the library (or a package it needs) is not installed.
    """
    import importlib

    try:
        return importlib.import_module(f"movement_primitives.{module}")
    except ImportError as exc:
        raise MissingDependencyError(
            f"{exc.name or 'movement_primitives'} is not installed: "
            f"pip install 'trajbench[{LFD_EXTRA}]' (a C compiler and the Python headers build it)"
        ) from None


def recording_times(series: JointSeries) -> NDArray[np.float64]:
    """The series' times from 0 [s], shape (N,): a fresh writable copy the library may change."""
    return np.array(series.t - series.t[0], dtype=np.float64)


def on_phase(series: JointSeries, n: int) -> NDArray[np.float64]:
    """The series on ``n`` equidistant phases of its duration, s = t / T in [0, 1].

    Args:
        series: a recording; times [s] shape (N,), joint angles [rad] shape (N, 4).
        n: number of phase samples.

    Returns:
        Joint angles [rad], shape (n, 4), by a not-a-knot cubic spline through the samples (a
        fresh array).
    """
    t = recording_times(series)
    spline = CubicSpline(t / t[-1], series.q, axis=0)
    return np.asarray(spline(np.linspace(0.0, 1.0, n)), dtype=np.float64)


def output_grid(duration: float, dt: float) -> NDArray[np.float64]:
    """The plan's sample times [s], shape (N,), from 0 to ``duration``
    (:func:`trajbench.curves.uniform_grid`, the last sample clipped to ``duration``)."""
    return np.minimum(uniform_grid(duration, dt), duration)
