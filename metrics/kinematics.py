"""Kinematic metrics of one trajectory, per joint: spreads, peaks, jerk cost and limit violations.

Velocity, acceleration and jerk come only from :attr:`trajbench.types.Trajectory.qd`, ``.qdd``
and ``.qddd`` (:func:`trajbench.derivatives.finite_differences`), so every planner is measured the
same way.
Equations and conventions: ``docs/metrics.md``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from trajbench.checks import limit_violation_masks
from trajbench.curves import jerk_cost
from trajbench.types import FloatArray, Limits, Trajectory

__all__ = ["jerk_cost", "limit_violation_masks", "limit_violations", "peaks", "standard_deviations"]

STD_DDOF = 0
"""Degrees of freedom removed in the standard deviations: 0, the population SD over the samples."""


def _series(trajectory: Trajectory) -> dict[str, FloatArray]:
    """Angle [rad], velocity [rad/s], acceleration [rad/s^2], jerk [rad/s^3], each (N, 4)."""
    return {"q": trajectory.q, "qd": trajectory.qd, "qdd": trajectory.qdd, "qddd": trajectory.qddd}


def standard_deviations(trajectory: Trajectory) -> dict[str, FloatArray]:
    """Population standard deviation over the samples of angle, velocity, acceleration and jerk.

    Args:
        trajectory: the trajectory (angles [rad], shape (N, 4), uniform dt [s]).

    Returns:
        ``{"std_q": [rad], "std_qd": [rad/s], "std_qdd": [rad/s^2], "std_jerk": [rad/s^3]}``,
        each of shape (4,).
    """
    s = _series(trajectory)
    return {
        "std_q": np.std(s["q"], axis=0, ddof=STD_DDOF),
        "std_qd": np.std(s["qd"], axis=0, ddof=STD_DDOF),
        "std_qdd": np.std(s["qdd"], axis=0, ddof=STD_DDOF),
        "std_jerk": np.std(s["qddd"], axis=0, ddof=STD_DDOF),
    }


def peaks(trajectory: Trajectory) -> dict[str, FloatArray]:
    """Largest absolute velocity, acceleration and jerk over the samples.

    Args:
        trajectory: the trajectory (angles [rad], shape (N, 4), uniform dt [s]).

    Returns:
        ``{"peak_qd": [rad/s], "peak_qdd": [rad/s^2], "peak_jerk": [rad/s^3]}``, each (4,).
    """
    s = _series(trajectory)
    return {
        "peak_qd": np.abs(s["qd"]).max(axis=0),
        "peak_qdd": np.abs(s["qdd"]).max(axis=0),
        "peak_jerk": np.abs(s["qddd"]).max(axis=0),
    }


def limit_violations(trajectory: Trajectory, limits: Limits) -> NDArray[np.int64]:
    """Number of samples at which each joint breaks at least one of its limits.

    A sample counts once for a joint however many of its limits (range of motion, V_max, a_max,
    j_max) it breaks there, by the rule of :func:`trajbench.checks.limit_violation_masks`, the
    same slack as the planner base class's output check: a plan the base class accepts for a kind
    scores zero violations of that kind.

    Args:
        trajectory: the trajectory (angles [rad], shape (N, 4), uniform dt [s]).
        limits: the joint limits.

    Returns:
        Sample counts per joint, shape (4,), integers 0..N.
    """
    masks = limit_violation_masks(trajectory, limits)
    return np.asarray(np.logical_or.reduce(list(masks.values())).sum(axis=0), dtype=np.int64)
