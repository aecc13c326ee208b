"""Plotting: the report's figures as a public API.

- :mod:`trajbench.plot.style`: one fixed colour (colour-blind-safe palette), line style and
  marker per planner (:func:`planner_style`, :func:`planner_styles`);
- :mod:`trajbench.plot.bands`: motions on normalised time and their mean ± SD over trials
  (:func:`motion_bands`, :class:`Band`);
- :mod:`trajbench.plot.figures`: the figures (:func:`band_multiples`, :func:`band_grid`,
  :func:`trial_points`, :func:`sd_bars`, :func:`paired_changes`, :func:`progress_bands`,
  :func:`reward_curves`, :func:`image`);
- :mod:`trajbench.plot.files`: SVG, PDF and PNG files of a figure (:func:`render`, :func:`save`,
  :func:`fix_layout`);
- :mod:`trajbench.plot.ticks`: tick labels as plain Unicode text, no mathtext
  (:func:`plain_ticks`).

Example::

    from trajbench.plot import BandRow, band_grid, motion_bands, save
    bands = motion_bands({"quintic": [(0.01, q1), (0.01, q2)]}, "qd")
    fig = band_grid([BandRow(bands, "velocity [rad/s]")], "Joint velocity")
    save(fig, "figures", "velocity")
"""

from trajbench.plot.bands import Band, band, derivative, motion_bands, normalised_time, resample
from trajbench.plot.figures import (
    BandRow,
    KeypointBand,
    Multiples,
    ProgressPanel,
    TrialPoints,
    band_grid,
    band_multiples,
    image,
    paired_changes,
    progress_bands,
    reward_curves,
    sd_bars,
    significance_mark,
    trial_points,
)
from trajbench.plot.files import FORMATS, fix_layout, render, save
from trajbench.plot.style import (
    PALETTE,
    PLANNER_STYLES,
    PlannerStyle,
    planner_style,
    planner_styles,
)
from trajbench.plot.ticks import plain_ticks

__all__ = [
    "FORMATS",
    "PALETTE",
    "PLANNER_STYLES",
    "Band",
    "BandRow",
    "KeypointBand",
    "Multiples",
    "PlannerStyle",
    "ProgressPanel",
    "TrialPoints",
    "band",
    "band_grid",
    "band_multiples",
    "derivative",
    "fix_layout",
    "image",
    "motion_bands",
    "normalised_time",
    "paired_changes",
    "plain_ticks",
    "planner_style",
    "planner_styles",
    "progress_bands",
    "render",
    "resample",
    "reward_curves",
    "save",
    "sd_bars",
    "significance_mark",
    "trial_points",
]
