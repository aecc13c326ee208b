"""Motions across trials on normalised time: each trial's curve resampled to s = t / T in [0, 1],
then the mean and SD over trials at each s (the bands of the report's figures).

Derivatives come from :func:`trajbench.derivatives.finite_differences`, the one rule of every
planner's trajectory, before resampling; resampling is linear interpolation onto
:data:`N_POINTS` points.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from trajbench.derivatives import finite_differences
from trajbench.errors import InputError
from trajbench.types import MIN_SAMPLES, N_JOINTS

N_POINTS = 201
"""Points of the normalised time grid s = 0, 1/200, ..., 1."""

ORDERS: dict[str, int] = {"q": 0, "qd": 1, "qdd": 2, "qddd": 3}
"""Derivative order of each quantity of :data:`trajbench.metrics.catalogue.QUANTITIES`."""


def normalised_time(n_points: int = N_POINTS) -> NDArray[np.float64]:
    """The normalised time grid s in [0, 1], shape (n_points,)."""
    return np.linspace(0.0, 1.0, n_points)


def resample(values: NDArray[np.float64], n_points: int = N_POINTS) -> NDArray[np.float64]:
    """A curve on its own uniform grid resampled onto normalised time.

    Args:
        values: the curve, shape (N, J) with N >= 2 samples on a uniform grid.
        n_points: points of the normalised grid.

    Returns:
        The curve at s = 0..1, shape (n_points, J).
    """
    v = np.asarray(values, dtype=float)
    if v.ndim != 2 or v.shape[0] < 2:
        raise InputError(f"a curve needs shape (N >= 2, J), got {v.shape}", field="values")
    s_own = np.linspace(0.0, 1.0, v.shape[0])
    s = normalised_time(n_points)
    return np.stack([np.interp(s, s_own, v[:, j]) for j in range(v.shape[1])], axis=-1)


def derivative(dt: float, q: NDArray[np.float64], quantity: str) -> NDArray[np.float64]:
    """A quantity of a sampled motion: ``q`` (angles), ``qd``, ``qdd`` or ``qddd``.

    Args:
        dt: sample period [s].
        q: joint angles [rad], shape (N, 4).
        quantity: a key of :data:`ORDERS`.

    Returns:
        The quantity in SI units (rad, rad/s, rad/s^2, rad/s^3), shape (N, 4). The jerk is
        measured on the sample intervals (N - 1 values); it is drawn at the samples, linearly
        between the intervals' midpoints.
    """
    if quantity not in ORDERS:
        raise InputError(f"unknown quantity {quantity!r}; valid: {list(ORDERS)}", field="quantity")
    if ORDERS[quantity] == 0:
        return np.asarray(q, dtype=float)
    d = finite_differences(np.asarray(q, dtype=float), float(dt))
    if quantity != "qddd":
        return np.asarray((d.qd, d.qdd)[ORDERS[quantity] - 1])
    n = d.qddd.shape[0] + 1
    at = np.arange(n, dtype=float)
    mid = np.arange(n - 1, dtype=float) + 0.5
    return np.stack([np.interp(at, mid, d.qddd[:, j]) for j in range(d.qddd.shape[1])], axis=-1)


@dataclass(frozen=True)
class Band:
    """Mean ± SD of a quantity over trials on normalised time.

    Attributes:
        s: normalised time, shape (P,).
        mean: the mean over trials, shape (P, J) (SI units).
        sd: the sample SD over trials (ddof 1; 0 for one trial), shape (P, J).
        n: the number of trials.
        duration: the mean duration of the curves [s] (NaN when not known).
    """

    s: NDArray[np.float64]
    mean: NDArray[np.float64]
    sd: NDArray[np.float64]
    n: int
    duration: float = float("nan")

    def __post_init__(self) -> None:
        for name in ("s", "mean", "sd"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.mean.shape != self.sd.shape or self.mean.shape[0] != self.s.shape[0]:
            raise InputError(
                f"band shapes differ: s {self.s.shape}, mean {self.mean.shape}, sd {self.sd.shape}",
                field="band",
            )


def band(
    curves: Sequence[NDArray[np.float64]],
    durations: Sequence[float] | None = None,
    n_points: int = N_POINTS,
) -> Band | None:
    """The band of some curves, each on its own uniform grid.

    Args:
        curves: one array a trial, shape (N_i, J); curves shorter than ``MIN_SAMPLES`` are
            left out.
        durations: each curve's duration [s] (for the band's mean duration), or None.
        n_points: points of the normalised grid.

    Returns:
        The band, or None when no curve is long enough.
    """
    kept = [i for i, c in enumerate(curves) if np.asarray(c).shape[0] >= MIN_SAMPLES]
    if not kept:
        return None
    stack = np.stack([resample(np.asarray(curves[i]), n_points) for i in kept])
    sd = stack.std(axis=0, ddof=1) if len(kept) > 1 else np.zeros(stack.shape[1:])
    duration = float(np.mean([durations[i] for i in kept])) if durations else float("nan")
    return Band(normalised_time(n_points), stack.mean(axis=0), sd, len(kept), duration)


def motion_bands(
    motions: Mapping[str, Sequence[tuple[float, NDArray[np.float64]]]],
    quantity: str,
    n_points: int = N_POINTS,
) -> dict[str, Band]:
    """Per label, the band of a quantity of its motions.

    Args:
        motions: per label, one (dt [s], q [rad] shape (N, 4)) a trial.
        quantity: ``q``, ``qd``, ``qdd`` or ``qddd``.
        n_points: points of the normalised grid.

    Returns:
        Per label with at least one long-enough motion, its band (SI units).
    """
    out = {}
    for label, items in motions.items():
        curves = [derivative(dt, q, quantity) for dt, q in items if len(q) >= MIN_SAMPLES]
        durations = [dt * (len(q) - 1) for dt, q in items if len(q) >= MIN_SAMPLES]
        b = band(curves, durations, n_points)
        if b is not None:
            if b.mean.shape[1] != N_JOINTS:
                raise InputError(f"motions of {label!r} are not 4-joint", field="q")
            out[label] = b
    return out
