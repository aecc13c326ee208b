"""The ProMP's spread as a band: its stored ``promp_sd`` series around its planned mean.

``promp`` stores, per joint, the standard deviation of its conditioned distribution on the
output grid (zero at the keypoints, widest between them); :func:`promp_band` reads it back from a
results database and :func:`draw_band` draws mean ± ``sigmas`` standard deviations.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from trajbench.errors import InputError
from trajbench.planners.lfd.promp import SPREAD_SERIES
from trajbench.types import JOINT_NAMES, N_JOINTS

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from trajbench.store import ResultsStore

BAND_SIGMAS = 2.0
"""Half-width of the drawn band in standard deviations (about 95 % of a Gaussian)."""


@dataclass(frozen=True)
class Band:
    """A planned mean with its spread.

    Attributes:
        t: sample times [s], shape (N,).
        mean: the plan [rad], shape (N, 4).
        sd: the conditioned standard deviation [rad], shape (N, 4).
    """

    t: NDArray[np.float64]
    mean: NDArray[np.float64]
    sd: NDArray[np.float64]


def promp_band(store: ResultsStore, run_id: int) -> Band:
    """The plan and stored spread of one ``promp`` run.

    Raises:
        InputError: the run has no plan or no ``promp_sd`` series (not a promp run, or failed).
    """
    planned = store.trajectory(run_id)
    series = store.series(run_id)
    columns = [series.get((SPREAD_SERIES, str(j + 1))) for j in range(N_JOINTS)]
    if planned is None or any(c is None for c in columns):
        raise InputError(f"run {run_id} has no planned trajectory with a {SPREAD_SERIES!r} series",
                         source=str(store.path), field="run", value=run_id)  # fmt: skip
    dt, q = planned
    sd = np.column_stack([c[1] for c in columns if c is not None])
    t = np.arange(len(q), dtype=np.float64) * dt
    return Band(t, np.asarray(q, dtype=np.float64), np.asarray(sd, dtype=np.float64))


def draw_band(ax: Axes, band: Band, joint: int, *, sigmas: float = BAND_SIGMAS) -> None:
    """Draw one joint's mean and its mean ± ``sigmas`` SD band, in degrees.

    Args:
        ax: the axes.
        band: from :func:`promp_band`.
        joint: joint index 0..3.
        sigmas: half-width of the band in standard deviations.
    """
    mean, sd = np.rad2deg(band.mean[:, joint]), np.rad2deg(band.sd[:, joint])
    ax.fill_between(band.t, mean - sigmas * sd, mean + sigmas * sd, alpha=0.3,
                    label=f"± {sigmas:g} SD")  # fmt: skip
    ax.plot(band.t, mean, label="promp mean")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"{JOINT_NAMES[joint]} [deg]")
