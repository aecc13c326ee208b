"""The figures of a comparison, as matplotlib :class:`~matplotlib.figure.Figure` objects (no
pyplot state): bands of a motion per joint, SD bars, paired changes, training curves.

They take plain data (arrays, :class:`~trajbench.plot.bands.Band`), so that they serve the
report and any script alike; the report (:mod:`trajbench.report.figures`) draws every figure
with them. Every planner keeps its style (:func:`~trajbench.plot.style.planner_style`); every
figure is laid out by matplotlib's constrained layout, so that no tick label runs into the next
panel, with the legend above the panels.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import FixedLocator, FuncFormatter, MaxNLocator, NullLocator
from numpy.typing import NDArray

from trajbench.plot.bands import Band
from trajbench.plot.style import KEYPOINT_STYLE, RECORDED_STYLE, figure_context, planner_style
from trajbench.plot.ticks import plain_ticks
from trajbench.types import JOINT_NAMES, N_JOINTS

WIDTH_IN = 12.0
"""Width of every figure [inch] (1200 px at the report's 100 dpi)."""

ROW_HEIGHT_IN = 2.7
"""Height of one row of joint panels [inch]."""

LEGEND_HEIGHT_IN = 0.9
"""Room for the title and the legend above the panels [inch]."""

BAND_ALPHA = 0.12
"""Opacity of a planner's ± SD band."""

REFERENCE_ALPHA = 0.10
"""Opacity of the recorded motion's ± SD band."""

LINE_WIDTH = 1.7
"""Width of a mean line [pt]."""

MAX_TICKS = 5
"""Most major ticks on an axis."""

LOG_RATIO = 30.0
"""Bar panels whose largest and smallest bars differ by more than this use a log axis."""

TIME_LABEL = "normalised time t / T"

PCT_TICKS: tuple[float, ...] = (
    -99.0, -95.0, -90.0, -80.0, -50.0, -20.0, -10.0, -5.0, -2.0, -1.0, 0.0, 1.0, 2.0, 5.0, 10.0,
    20.0, 50.0, 100.0, 200.0, 500.0, 1000.0, 2000.0, 5000.0, 10000.0,
)  # fmt: skip
"""Candidate ticks of a log-ratio axis [% change]; those in the axis' range are shown."""

MAX_PCT_TICKS = 7
"""Most ticks of a log-ratio axis."""


def pct_ticks(low_ratio: float, high_ratio: float) -> list[float]:
    """The ratios (1 + % / 100) of the :data:`PCT_TICKS` within an axis range, spaced at least
    1 / :data:`MAX_PCT_TICKS` of the range apart on the log axis, outwards from 0 %."""
    inside = sorted(1 + p / 100 for p in PCT_TICKS if low_ratio <= 1 + p / 100 <= high_ratio)
    if not inside:
        return []
    gap = (np.log(high_ratio) - np.log(low_ratio)) / MAX_PCT_TICKS
    start = min(inside, key=lambda r: abs(np.log(r)))
    kept = [start]
    for side in (sorted(r for r in inside if r > start), sorted((r for r in inside if r < start),
                                                                 reverse=True)):  # fmt: skip
        last = start
        for r in side:
            if abs(np.log(r) - np.log(last)) >= gap:
                kept.append(r)
                last = r
    return sorted(kept)


@dataclass(frozen=True)
class KeypointBand:
    """Keypoints across trials: mean ± SD at their mean normalised times.

    Attributes:
        s: normalised times, shape (K,).
        mean: mean angle of each keypoint, shape (K, 4) (SI).
        sd: SD over trials, shape (K, 4).
    """

    s: NDArray[np.float64]
    mean: NDArray[np.float64]
    sd: NDArray[np.float64]


@dataclass(frozen=True)
class BandRow:
    """One row of joint panels of a band figure.

    Attributes:
        bands: per planner label, its band (SI units).
        ylabel: the y-axis label with its unit (``velocity [deg/s]``).
        scale: the factor from SI to the displayed unit.
        title: a title of the row (shown above its first panel), e.g. ``retimed plans``.
        reference: the recorded motion's band, drawn dashed in black, or None.
        reference_label: its legend label.
        keypoints: keypoints to mark, or None.
    """

    bands: Mapping[str, Band]
    ylabel: str
    scale: float = 1.0
    title: str = ""
    reference: Band | None = None
    reference_label: str = "recorded (original)"
    keypoints: KeypointBand | None = None
    order: Sequence[str] = field(default=())


def _legend_label(label: str, b: Band) -> str:
    return f"{label} (n={b.n}, T̄={b.duration:.1f} s)" if np.isfinite(b.duration) else label


def _style_axis(ax: Axes) -> None:
    ax.xaxis.set_major_locator(MaxNLocator(MAX_TICKS))
    ax.yaxis.set_major_locator(MaxNLocator(MAX_TICKS))
    ax.margins(x=0)


def _draw_band(
    ax: Axes, b: Band, j: int, scale: float, color: str, ls: str, alpha: float = BAND_ALPHA
) -> None:
    mean, sd = b.mean[:, j] * scale, b.sd[:, j] * scale
    low, high = mean - sd, mean + sd
    if np.isfinite(low).all() and np.isfinite(high).all():
        # The band as one polygon: what fill_between draws here, at a fraction of its cost.
        outline = np.concatenate([np.column_stack([b.s, low]),
                                  np.column_stack([b.s[::-1], high[::-1]])])  # fmt: skip
        ax.add_collection(PolyCollection([outline], facecolors=color, edgecolors="none",
                                         alpha=alpha, linewidths=0))  # fmt: skip
    else:  # gaps: fill_between leaves them out
        ax.fill_between(b.s, low, high, color=color, alpha=alpha, lw=0)
    ax.plot(b.s, mean, color=color, ls=ls, lw=LINE_WIDTH)


def _finish(fig: Figure, title: str, handles: Mapping[str, Any], ncol: int) -> None:
    """The legend above the panels, the title (if any) above the legend, and plain-text tick
    labels."""
    plain_ticks(fig)
    if title:
        fig.suptitle(title)
    fig.legend(list(handles.values()), list(handles), loc="outside upper center",
               ncol=min(ncol, max(1, len(handles))), frameon=False)  # fmt: skip


def _time_range(rows: Sequence[BandRow]) -> tuple[float, float]:
    """The normalised-time span of every band of the rows (0..1 for bands of
    :func:`~trajbench.plot.bands.band`)."""
    bands = [b for row in rows for b in (*row.bands.values(), row.reference) if b is not None]
    if not bands:
        return 0.0, 1.0
    return min(float(b.s[0]) for b in bands), max(float(b.s[-1]) for b in bands)


def band_grid(rows: Sequence[BandRow], title: str = "") -> Figure:
    """Rows of four joint panels (J1..J4), each planner's mean ± SD band on normalised time.

    Args:
        rows: the rows, top to bottom; each has its own y-axis scale, so that a planner drawn in
            a row of its own (a plan retimed to another duration) does not flatten the others.
        title: the figure's title (none by default: a paper's caption carries it).

    Returns:
        The figure, :data:`WIDTH_IN` wide.
    """
    with figure_context():
        fig = Figure(
            figsize=(WIDTH_IN, LEGEND_HEIGHT_IN + ROW_HEIGHT_IN * len(rows)), layout="constrained"
        )
        # One time axis for every panel, set before drawing: sharing the x axis instead would
        # rescale every panel of the grid at each band drawn (most of the figure's build time).
        grid = fig.subplots(len(rows), N_JOINTS, squeeze=False)
        s_lo, s_hi = _time_range(rows)
        handles: dict[str, Line2D] = {}
        for r, row in enumerate(rows):
            order = list(row.order) or list(row.bands)
            for j in range(N_JOINTS):
                ax = grid[r][j]
                ax.set_xlim(s_lo, s_hi)  # and no autoscaling of x
                if r < len(rows) - 1:
                    ax.tick_params(labelbottom=False)
                if row.reference is not None:
                    st = RECORDED_STYLE
                    _draw_band(ax, row.reference, j, row.scale, st.color, st.linestyle,
                               REFERENCE_ALPHA)  # fmt: skip
                    handles.setdefault(row.reference_label, Line2D([], [], color=st.color,
                                       ls=st.linestyle, lw=LINE_WIDTH))  # fmt: skip
                for label in order:
                    if label not in row.bands:
                        continue
                    st = planner_style(label)
                    _draw_band(ax, row.bands[label], j, row.scale, st.color, st.linestyle)
                    handles.setdefault(
                        _legend_label(label, row.bands[label]),
                        Line2D([], [], color=st.color, ls=st.linestyle, lw=LINE_WIDTH),
                    )
                if row.keypoints is not None:
                    kp = row.keypoints
                    ax.plot(kp.s, kp.mean[:, j] * row.scale, ls="", marker=KEYPOINT_STYLE.marker,
                            color=KEYPOINT_STYLE.color, ms=3.5, zorder=5)  # fmt: skip
                    marker = Line2D([], [], color=KEYPOINT_STYLE.color, marker="o", ls="", ms=4)
                    handles.setdefault("keypoints (mean)", marker)
                heading = f"J{j + 1} {JOINT_NAMES[j]}"
                ax.set_title(f"{row.title}: {heading}" if row.title and j == 0 else heading)
                if j == 0:
                    ax.set_ylabel(row.ylabel)
                if r == len(rows) - 1:
                    ax.set_xlabel(TIME_LABEL)
                _style_axis(ax)
        _finish(fig, title, handles, 4)
    return fig


def sd_bars(
    panels: Mapping[str, Mapping[str, tuple[NDArray[np.float64], NDArray[np.float64]]]],
    title: str = "",
) -> Figure:
    """Grouped bars of a per-joint value: per panel (metric), per planner, mean ± SD of J1..J4.

    Args:
        panels: per panel title (with unit), per planner label, (mean (4,), sd (4,)) in the
            displayed unit.
        title: the figure's title.
    """
    with figure_context():
        n = len(panels)
        cols = 2 if n > 1 else 1
        rows = int(np.ceil(n / cols))
        fig = Figure(figsize=(WIDTH_IN, LEGEND_HEIGHT_IN + 3.0 * rows), layout="constrained")
        axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
        handles: dict[str, Any] = {}
        x = np.arange(N_JOINTS)
        for ax, (panel, by_label) in zip(axes, panels.items(), strict=False):
            labels = list(by_label)
            width = 0.8 / max(len(labels), 1)
            tops = []
            for i, label in enumerate(labels):
                mean, sd = by_label[label]
                st = planner_style(label)
                bars = ax.bar(x + (i - (len(labels) - 1) / 2) * width, mean, width,
                              yerr=np.nan_to_num(sd), color=st.color, capsize=2,
                              error_kw={"lw": 0.8})  # fmt: skip
                handles.setdefault(label, bars)
                tops += [float(v) for v in mean if np.isfinite(v) and v > 0]
            if tops and max(tops) / min(tops) > LOG_RATIO:
                ax.set_yscale("log")
            else:
                ax.yaxis.set_major_locator(MaxNLocator(MAX_TICKS))
            ax.set_xticks(x, [f"J{j + 1}" for j in range(N_JOINTS)])
            ax.set_title(panel)
            ax.grid(axis="x", visible=False)
        for ax in axes[n:]:
            ax.set_visible(False)
        _finish(fig, title, handles, 5)
    return fig


def _pct_tick(ratio: float, _pos: object) -> str:
    return f"{100.0 * (ratio - 1.0):+.0f}%"


def paired_changes(
    panels: Mapping[str, Mapping[str, Sequence[tuple[str, float, float, float]]]],
    baseline: str,
    title: str = "",
) -> Figure:
    """Forest plot of paired % changes against the baseline with their intervals.

    The x-axis is the ratio to the baseline on a log scale, labelled as a % change, so that a
    halving (-50%) and a doubling (+100%) lie equally far from 0.

    Args:
        panels: per panel title (metric), per planner label, (joint label, mean %, low %,
            high %) rows, drawn top to bottom.
        title: the figure's title.
        baseline: the baseline planner's label (for the axis label).
    """
    with figure_context():
        n = len(panels)
        cols = 2 if n > 1 else 1
        rows = int(np.ceil(n / cols))
        n_items = max((sum(len(v) for v in p.values()) for p in panels.values()), default=1)
        height = LEGEND_HEIGHT_IN + rows * max(2.5, 0.16 * n_items + 0.8)
        fig = Figure(figsize=(WIDTH_IN, height), layout="constrained")
        axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
        handles: dict[str, Line2D] = {}
        for ax, (panel, by_label) in zip(axes, panels.items(), strict=False):
            y = 0.0
            ticks: list[float] = []
            names: list[str] = []
            for label, items in by_label.items():
                st = planner_style(label)
                for k, (joint, mean, low, high) in enumerate(items):
                    if np.isfinite(mean):
                        r, lo, hi = (1 + v / 100 for v in (mean, low, high))
                        if np.isfinite(lo) and np.isfinite(hi) and lo > 0:
                            ax.plot([lo, hi], [y, y], color=st.color, lw=1.4)
                        if r > 0:
                            ax.plot([r], [y], marker=st.marker, color=st.color, ms=5, ls="")
                    ticks.append(y)
                    names.append(f"{label} {joint}" if k == 0 else joint)
                    y -= 1
                handles.setdefault(label, Line2D([], [], color=st.color, marker=st.marker, lw=1.4))
                y -= 0.6
            ax.axvline(1.0, color="#444444", lw=0.8)
            ax.set_xscale("log")
            ax.xaxis.set_major_locator(FixedLocator(pct_ticks(*ax.get_xlim())))
            ax.xaxis.set_major_formatter(FuncFormatter(_pct_tick))
            ax.xaxis.set_minor_locator(NullLocator())
            ax.set_yticks(ticks, names, fontsize=8)
            ax.grid(axis="y", visible=False)
            ax.set_title(panel)
            ax.set_xlabel(f"change against {baseline} (log scale)")
        for ax in axes[n:]:
            ax.set_visible(False)
        _finish(fig, title, handles, 5)
    return fig


def reward_curves(curves: Mapping[str, Sequence[NDArray[np.float64]]], title: str = "") -> Figure:
    """Episode reward against episode: every run thin, the mean over runs bold, a panel a label.

    Args:
        curves: per label, one reward curve a run, shape (episodes,).
        title: the figure's title.
    """
    with figure_context():
        fig = Figure(figsize=(WIDTH_IN, 3.8), layout="constrained")
        axes = np.atleast_1d(fig.subplots(1, max(1, len(curves)), sharey=True, squeeze=False))
        for ax, (label, runs) in zip(axes.ravel(), curves.items(), strict=False):
            color = planner_style(label).color
            for c in runs:
                ax.plot(np.arange(1, len(c) + 1), c, color=color, lw=0.6, alpha=0.35)
            n = min(len(c) for c in runs)
            ax.plot(np.arange(1, n + 1), np.mean([c[:n] for c in runs], axis=0), color=color,
                    lw=2, label=f"mean of {len(runs)} runs")  # fmt: skip
            ax.set_title(label)
            ax.set_xlabel("episode")
            ax.legend()
            _style_axis(ax)
        axes.ravel()[0].set_ylabel("episode reward")
        if title:
            fig.suptitle(title)
        plain_ticks(fig)
    return fig


def image(pixels: NDArray[np.uint8] | NDArray[np.float64], title: str = "") -> Figure:
    """A raster image (a MuJoCo render) as a figure, for its SVG and PDF files.

    Args:
        pixels: the image, shape (H, W, 3 or 4).
        title: an optional title.
    """
    with figure_context():
        h, w = pixels.shape[:2]
        fig = Figure(figsize=(WIDTH_IN, WIDTH_IN * h / w), layout="constrained")
        ax = fig.subplots()
        ax.imshow(pixels)
        ax.axis("off")
        if title:
            ax.set_title(title)
    return fig
