"""One fixed colour and line style per planner, the same in every report and figure.

The built-in planners have their own entries (:data:`PLANNER_STYLES`); any other label (a
third-party planner, a ``ppo[ABLATION]`` variant) gets one derived from its name by CRC-32, so
that it too keeps its style from one report to the next, whatever else was run. The recorded
motion and the keypoints are drawn in black.
"""

from __future__ import annotations

import zlib
from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import Any

import matplotlib as mpl


@dataclass(frozen=True)
class PlannerStyle:
    """How a planner is drawn.

    Attributes:
        color: a matplotlib colour (``#rrggbb``).
        linestyle: a matplotlib line style (``-``, ``--``, ``-.``, ``:``).
        marker: the marker of its points in point plots.
    """

    color: str
    linestyle: str = "-"
    marker: str = "o"


PLANNER_STYLES: dict[str, PlannerStyle] = {
    "quintic": PlannerStyle("#1f77b4", "-", "o"),
    "quintic-rest": PlannerStyle("#17becf", "--", "v"),
    "spline": PlannerStyle("#2ca02c", "-", "s"),
    "ppo": PlannerStyle("#d62728", "-", "D"),
    "casadi-minjerk": PlannerStyle("#9467bd", "-.", "^"),
    "ruckig": PlannerStyle("#ff7f0e", "--", "P"),
    "toppra": PlannerStyle("#8c564b", ":", "X"),
    "bspline-pso": PlannerStyle("#e377c2", "-.", "h"),
    "ppo-ablation-tracking": PlannerStyle("#fcae91", "--", "v"),
    "ppo-ablation-smooth": PlannerStyle("#fb6a4a", "-.", "s"),
    "ppo-ablation-velocity": PlannerStyle("#de2d26", ":", "^"),
    "ppo-ablation-full": PlannerStyle("#a50f15", "-", "D"),
}
"""The style of every built-in planner (and of Table 4's ablation variants)."""

RECORDED_STYLE = PlannerStyle("#000000", "--", "")
"""The recorded (original) motion."""

KEYPOINT_STYLE = PlannerStyle("#000000", "", "o")
"""The keypoints."""

_FALLBACK_COLORS: tuple[str, ...] = (
    "#7f7f7f", "#bcbd22", "#393b79", "#637939", "#8c6d31", "#843c39", "#7b4173", "#3182bd",
    "#e6550d", "#31a354", "#756bb1", "#636363",
)  # fmt: skip
"""Colours for labels without an entry (none of them is a built-in planner's)."""

_FALLBACK_LINES: tuple[str, ...] = ("-", "--", "-.", ":")
_FALLBACK_MARKERS: tuple[str, ...] = ("o", "s", "^", "v", "D", "P", "X", "h")


def planner_style(label: str) -> PlannerStyle:
    """The style of a planner label: its own entry, else one fixed by the label's CRC-32."""
    if label in PLANNER_STYLES:
        return PLANNER_STYLES[label]
    h = zlib.crc32(label.encode("utf-8"))
    return PlannerStyle(
        _FALLBACK_COLORS[h % len(_FALLBACK_COLORS)],
        _FALLBACK_LINES[(h // len(_FALLBACK_COLORS)) % len(_FALLBACK_LINES)],
        _FALLBACK_MARKERS[(h // 7) % len(_FALLBACK_MARKERS)],
    )


FONT_SIZE = 10.0
"""Base font size [pt] of every figure (about 14 px at the report's 100 dpi)."""

FIGURE_RC: dict[Any, Any] = {
    "font.size": FONT_SIZE,
    "axes.titlesize": FONT_SIZE + 0.5,
    "axes.titley": 1.0,
    "axes.labelsize": FONT_SIZE,
    "xtick.labelsize": FONT_SIZE - 1,
    "ytick.labelsize": FONT_SIZE - 1,
    "legend.fontsize": FONT_SIZE,
    "axes.formatter.limits": (-3, 4),
    "axes.formatter.use_mathtext": False,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "svg.fonttype": "none",
    "svg.hashsalt": "trajbench",
    "pdf.fonttype": 42,
}
"""matplotlib settings of every figure: readable sizes, scientific notation outside 1e-3..1e4
(as plain text, :mod:`trajbench.plot.ticks`: no mathtext), text kept as text in SVG and PDF;
panel titles at a fixed height above the panel (``axes.titley``; matplotlib would otherwise
search, at every draw, for tick labels above the panel to clear)."""


def figure_context() -> AbstractContextManager[None]:
    """A context in which figures get :data:`FIGURE_RC`."""
    context: AbstractContextManager[None] = mpl.rc_context(FIGURE_RC)
    return context
