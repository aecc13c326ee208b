"""The figures of a comparison, as matplotlib :class:`~matplotlib.figure.Figure` objects (no
pyplot state): small multiples and bands of a motion per joint, per-trial dot plots with
significance marks, paired changes, progress curves with bands across seeds.

They take plain data (arrays, :class:`~trajbench.plot.bands.Band`), so that they serve the
report and any script alike; the report (:mod:`trajbench.report.figures`) draws every figure
with them. Every planner keeps its colour from a colour-blind-safe palette
(:func:`~trajbench.plot.style.planner_styles`). Every figure is laid out by hand
(:func:`axes_grid`: fixed margins in inches for the tick labels, titles and legend), so that no
layout engine measures its texts at each draw; the legend sits above the panels.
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
from trajbench.plot.style import (
    KEYPOINT_STYLE,
    RECORDED_STYLE,
    PlannerStyle,
    figure_context,
    planner_styles,
)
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
        order: the order of the labels (default: that of ``bands``).
        draw_sd: draw each ± SD band (else the means alone).
    """

    bands: Mapping[str, Band]
    ylabel: str
    scale: float = 1.0
    title: str = ""
    reference: Band | None = None
    reference_label: str = "recorded (original)"
    keypoints: KeypointBand | None = None
    order: Sequence[str] = field(default=())
    draw_sd: bool = True


def _legend_label(label: str, b: Band) -> str:
    return f"{label} (n={b.n}, T̄={b.duration:.1f} s)" if np.isfinite(b.duration) else label


def _style_axis(ax: Axes) -> None:
    ax.xaxis.set_major_locator(MaxNLocator(MAX_TICKS))
    ax.yaxis.set_major_locator(MaxNLocator(MAX_TICKS))
    ax.margins(x=0)


def _draw_band(
    ax: Axes,
    b: Band,
    j: int,
    scale: float,
    color: str,
    ls: str,
    alpha: float = BAND_ALPHA,
    *,
    x0: float = 0.0,
    lw: float = LINE_WIDTH,
    line_alpha: float = 1.0,
    gid: str | None = None,
) -> None:
    """Joint ``j``'s mean line and (``alpha`` > 0) ± SD band, shifted by ``x0`` in time."""
    mean, sd = b.mean[:, j] * scale, b.sd[:, j] * scale
    s = b.s + x0
    low, high = mean - sd, mean + sd
    if alpha <= 0:
        pass
    elif np.isfinite(low).all() and np.isfinite(high).all():
        # The band as one polygon: what fill_between draws here, at a fraction of its cost.
        outline = np.concatenate([np.column_stack([s, low]),
                                  np.column_stack([s[::-1], high[::-1]])])  # fmt: skip
        ax.add_collection(PolyCollection([outline], facecolors=color, edgecolors="none",
                                         alpha=alpha, linewidths=0))  # fmt: skip
    else:  # gaps: fill_between leaves them out
        ax.fill_between(s, low, high, color=color, alpha=alpha, lw=0)
    ax.plot(s, mean, color=color, ls=ls, lw=lw, alpha=line_alpha, gid=gid)


def _time_range(rows: Sequence[BandRow]) -> tuple[float, float]:
    """The normalised-time span of every band of the rows (0..1 for bands of
    :func:`~trajbench.plot.bands.band`)."""
    bands = [b for row in rows for b in (*row.bands.values(), row.reference) if b is not None]
    if not bands:
        return 0.0, 1.0
    return min(float(b.s[0]) for b in bands), max(float(b.s[-1]) for b in bands)


@dataclass(frozen=True)
class Margins:
    """A figure's fixed layout [inch]: the room around and between its panels.

    Attributes:
        left: left of the first column (y tick labels and the y label).
        right: right of the last column.
        bottom: below the last row (x tick labels and the x label).
        wgap: between two columns (the next panel's y tick labels).
        hgap: between two rows (the next panel's title).
        top_extra: above the first row, beyond the legend's and the title's room (the panels'
            titles).
    """

    left: float = 0.85
    right: float = 0.2
    bottom: float = 0.55
    wgap: float = 0.65
    hgap: float = 0.42
    top_extra: float = 0.35


LEGEND_ROW_IN = 0.26
"""Height of one row of legend entries [inch]."""

TITLE_IN = 0.35
"""Room of a figure title [inch]."""


def legend_rows(n_entries: int, ncol: int) -> int:
    """Rows a legend of ``n_entries`` in ``ncol`` columns takes."""
    return int(np.ceil(n_entries / max(1, ncol))) if n_entries else 0


def top_margin(n_legend_rows: int, title: str, margins: Margins) -> float:
    """The room above the first row [inch]: title, legend rows and the panels' titles."""
    return 0.1 + (TITLE_IN if title else 0.0) + LEGEND_ROW_IN * n_legend_rows + margins.top_extra


def axes_grid(
    fig: Figure,
    n_rows: int,
    n_cols: int,
    top: float,
    margins: Margins = Margins(),
    widths: Sequence[float] | None = None,
) -> list[list[Axes]]:
    """Panels at fixed positions: a manual layout, computed once from the figure's size, so that
    no layout engine measures the figure's texts at each draw.

    Args:
        fig: the figure (its size set).
        n_rows: rows of panels.
        n_cols: panels a row.
        top: room above the first row [inch] (:func:`top_margin`).
        margins: the room around and between the panels.
        widths: relative widths of the columns (equal by default).

    Returns:
        The panels, row by row.
    """
    w_in, h_in = (float(v) for v in fig.get_size_inches())
    rel = np.asarray(widths if widths is not None else [1.0] * n_cols, dtype=float)
    avail_w = w_in - margins.left - margins.right - margins.wgap * (n_cols - 1)
    col_w = avail_w * rel / rel.sum()
    row_h = (h_in - top - margins.bottom - margins.hgap * (n_rows - 1)) / n_rows
    grid = []
    for r in range(n_rows):
        y = h_in - top - (r + 1) * row_h - r * margins.hgap
        row = []
        x = margins.left
        for c in range(n_cols):
            row.append(fig.add_axes((x / w_in, y / h_in, col_w[c] / w_in, row_h / h_in)))
            x += col_w[c] + margins.wgap
        grid.append(row)
    return grid


def figure_height(n_rows: int, row_height: float, top: float, margins: Margins) -> float:
    """A figure's height [inch] for ``n_rows`` panels of ``row_height`` and the room above."""
    return top + margins.bottom + n_rows * row_height + margins.hgap * max(n_rows - 1, 0)


def _legend(fig: Figure, handles: Mapping[str, Any], ncol: int, title: str) -> None:
    """The legend centred at the top, under the title (if any); plain-text tick labels."""
    plain_ticks(fig)
    h_in = float(fig.get_size_inches()[1])
    if title:
        fig.suptitle(title, y=1 - 0.08 / h_in, va="top")
    if handles:
        y = 1 - (0.08 + (TITLE_IN if title else 0.0)) / h_in
        fig.legend(list(handles.values()), list(handles), loc="upper center",
                   bbox_to_anchor=(0.5, y), ncol=min(ncol, max(1, len(handles))),
                   frameon=False, borderaxespad=0.0, handlelength=2.2,
                   columnspacing=1.2)  # fmt: skip


def band_grid(rows: Sequence[BandRow], title: str = "") -> Figure:
    """Rows of four joint panels (J1..J4), each planner's mean ± SD band on normalised time
    (or its mean alone, for a row with ``draw_sd`` off).

    Args:
        rows: the rows, top to bottom; each has its own y-axis scale, so that a planner drawn in
            a row of its own (a plan retimed to another duration) does not flatten the others.
        title: the figure's title (none by default: a paper's caption carries it).

    Returns:
        The figure, :data:`WIDTH_IN` wide, laid out by hand (:func:`axes_grid`).
    """
    labels = list(dict.fromkeys(lab for row in rows for lab in (row.order or row.bands)))
    styles = planner_styles(labels)
    n_handles = len(labels) + any(r.reference for r in rows) + any(r.keypoints for r in rows)
    margins = Margins()
    top = top_margin(legend_rows(n_handles, 4), title, margins)
    with figure_context():
        fig = Figure(figsize=(WIDTH_IN, figure_height(len(rows), ROW_HEIGHT_IN - 0.4, top,
                                                      margins)))  # fmt: skip
        grid = axes_grid(fig, len(rows), N_JOINTS, top, margins)
        s_lo, s_hi = _time_range(rows)
        handles: dict[str, Line2D] = {}
        for r, row in enumerate(rows):
            order = list(row.order) or list(row.bands)
            alpha = BAND_ALPHA if row.draw_sd else 0.0
            for j in range(N_JOINTS):
                ax = grid[r][j]
                ax.set_xlim(s_lo, s_hi)  # and no autoscaling of x
                if r < len(rows) - 1:
                    ax.tick_params(labelbottom=False)
                if row.reference is not None:
                    st = RECORDED_STYLE
                    _draw_band(ax, row.reference, j, row.scale, st.color, st.linestyle,
                               REFERENCE_ALPHA if row.draw_sd else 0.0)  # fmt: skip
                    handles.setdefault(row.reference_label, Line2D([], [], color=st.color,
                                       ls=st.linestyle, lw=LINE_WIDTH))  # fmt: skip
                for label in order:
                    if label not in row.bands:
                        continue
                    st = styles[label]
                    _draw_band(ax, row.bands[label], j, row.scale, st.color, st.linestyle, alpha,
                               gid=f"mean-{gid_part(label)}-J{j + 1}")  # fmt: skip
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
        _legend(fig, handles, 4, title)
    return fig


def gid_part(label: str) -> str:
    """A label as a part of an SVG element id (``ppo[smooth]`` -> ``ppo_smooth_``)."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in label)


SEGMENT_GAP = 0.12
"""Gap between two planners' panels of a small-multiples row, in units of normalised time."""

BASELINE_ALPHA = 0.35
"""Opacity of the baseline's mean line drawn faintly in every other planner's panel."""

BASELINE_BAND_ALPHA = 0.06
"""Opacity of the baseline's ± SD band in every other planner's panel."""


@dataclass(frozen=True)
class Multiples:
    """The data of a small-multiples figure: one panel per planner and joint.

    Attributes:
        bands: per planner label, its band (SI units), in panel order.
        ylabel: the y-axis label with its unit.
        scale: the factor from SI to the displayed unit.
        baseline: the label drawn faintly in every other planner's panel (None: none).
        reference: the recorded motion's band, dashed black in every panel, or None.
        reference_label: its legend label.
        keypoints: keypoints to mark in every panel, or None.
        separate: labels drawn at the right of each row on a y scale of their own (plans
            retimed to another duration), with the baseline faint there too.
    """

    bands: Mapping[str, Band]
    ylabel: str
    scale: float = 1.0
    baseline: str | None = None
    reference: Band | None = None
    reference_label: str = "recorded (original)"
    keypoints: KeypointBand | None = None
    separate: Sequence[str] = ()


def _segment_x(k: int) -> float:
    return k * (1.0 + SEGMENT_GAP)


def _draw_segments(
    ax: Axes,
    m: Multiples,
    labels: Sequence[str],
    j: int,
    styles: Mapping[str, PlannerStyle],
    *,
    heading: bool,
    bottom: bool,
    total: int,
) -> None:
    """One joint's panels of some planners, side by side on one axis (shared y scale): each
    panel the planner's band, the baseline faint, the recorded motion and keypoints; ``total``
    is the number of panels in the figure's row (headings and tick labels shrink with it)."""
    base = m.bands.get(m.baseline) if m.baseline is not None else None
    for k, label in enumerate(labels):
        x0 = _segment_x(k)
        if base is not None and label != m.baseline:
            bst = styles.get(str(m.baseline), RECORDED_STYLE)
            _draw_band(ax, base, j, m.scale, bst.color, "-", BASELINE_BAND_ALPHA, x0=x0,
                       lw=1.0, line_alpha=BASELINE_ALPHA,
                       gid=f"baseline-{gid_part(label)}-J{j + 1}")  # fmt: skip
        if m.reference is not None:
            _draw_band(ax, m.reference, j, m.scale, RECORDED_STYLE.color,
                       RECORDED_STYLE.linestyle, 0.0, x0=x0, lw=0.9)  # fmt: skip
        st = styles[label]
        _draw_band(ax, m.bands[label], j, m.scale, st.color, st.linestyle, 2 * BAND_ALPHA,
                   x0=x0, gid=f"mean-{gid_part(label)}-J{j + 1}")  # fmt: skip
        if m.keypoints is not None:
            kp = m.keypoints
            ax.plot(x0 + kp.s, kp.mean[:, j] * m.scale, ls="", marker=KEYPOINT_STYLE.marker,
                    color=KEYPOINT_STYLE.color, ms=2.5, zorder=5)  # fmt: skip
        if k:
            ax.axvspan(x0 - SEGMENT_GAP, x0, color="white", zorder=4, lw=0)
            for edge in (x0 - SEGMENT_GAP, x0):
                ax.axvline(edge, color="#9a9a9a", lw=0.8, zorder=4.5)
        if heading:
            b = m.bands[label]
            text = f"{label}\nn={b.n}" + (f", {b.duration:.1f} s" if np.isfinite(b.duration)
                                          else "")  # fmt: skip
            size = FONT_SMALL * min(1.0, (HEADINGS_AT_FULL_SIZE / max(total, 1)) ** 0.5)
            ax.text(x0 + 0.5, 1.02, text, transform=ax.get_xaxis_transform(), ha="center",
                    va="bottom", fontsize=size, color=st.color,
                    fontweight="bold")  # fmt: skip
    ax.set_xlim(-0.02, _segment_x(len(labels) - 1) + 1.02)
    ax.yaxis.set_major_locator(MaxNLocator(MAX_TICKS))
    if bottom:
        ticks = [x for k in range(len(labels)) for x in (_segment_x(k), _segment_x(k) + 1)]
        ax.xaxis.set_major_locator(FixedLocator(ticks))
        # every panel's 0 and 1 ticked; labelled on the first panel only when panels are narrow
        # (the 1 of one and the 0 of the next would read as "10")
        first_only = total > HEADINGS_AT_FULL_SIZE
        ax.xaxis.set_major_formatter(FuncFormatter(
            lambda v, _p: "" if first_only and v > 1.0 + 1e-9 else _unit_tick(v)))  # fmt: skip
    else:
        ax.xaxis.set_major_locator(NullLocator())
    ax.xaxis.set_minor_locator(NullLocator())
    ax.grid(axis="x", visible=False)


FONT_SMALL = 8.5
"""Font size of a small-multiples panel's heading [pt]."""

HEADINGS_AT_FULL_SIZE = 7
"""Panels in a row up to which the headings keep :data:`FONT_SMALL` and every panel's time axis
is labelled; beyond it the headings shrink as the square root of the ratio and only the first
panel's time axis is labelled."""


def _unit_tick(v: float) -> str:
    frac = v - np.floor(v / (1.0 + SEGMENT_GAP) + 1e-9) * (1.0 + SEGMENT_GAP)
    return "0" if frac < 0.5 else "1"


def band_multiples(m: Multiples, title: str = "") -> Figure:
    """Small multiples of a motion: a row per joint, in each row one panel per planner with its
    mean ± SD band on normalised time, the baseline's drawn faintly behind it, the recorded
    motion dashed and the keypoints as dots; a row's panels share its y scale.

    The panels of a row are drawn on one axis, side by side with a gap (one set of ticks a row,
    not one a panel); planners in ``m.separate`` get a second axis at the right of the row, with
    a y scale of their own.

    Args:
        m: the bands and what to draw with them.
        title: the figure's title.

    Returns:
        The figure, :data:`WIDTH_IN` wide. Each mean line has the SVG id
        ``mean-LABEL-J<joint>`` and each faint baseline ``baseline-LABEL-J<joint>``.
    """
    main = [lab for lab in m.bands if lab not in m.separate]
    side = [lab for lab in m.bands if lab in m.separate]
    styles = planner_styles(list(m.bands))
    groups = [g for g in (main, side) if g]
    margins = Margins(left=1.05, wgap=0.7, hgap=0.18, top_extra=0.5)
    handles: dict[str, Any] = {}
    if m.baseline in m.bands and len(m.bands) > 1:
        bst = styles[str(m.baseline)]
        handles[f"{m.baseline} (faint, in every panel)"] = Line2D(
            [], [], color=bst.color, alpha=BASELINE_ALPHA, lw=1.0
        )
    if m.reference is not None:
        handles[m.reference_label] = Line2D([], [], color="#000000", ls="--", lw=0.9)
    if m.keypoints is not None:
        handles["keypoints (mean)"] = Line2D([], [], color="#000000", marker="o", ls="", ms=4)
    top = top_margin(legend_rows(len(handles), 4), title, margins)
    with figure_context():
        fig = Figure(figsize=(WIDTH_IN, figure_height(N_JOINTS, 1.75, top, margins)))
        grid = axes_grid(fig, N_JOINTS, len(groups), top, margins,
                         widths=[len(g) + 0.3 for g in groups])  # fmt: skip
        for j in range(N_JOINTS):
            for c, group in enumerate(groups):
                ax = grid[j][c]
                _draw_segments(ax, m, group, j, styles, heading=j == 0,
                               bottom=j == N_JOINTS - 1, total=len(m.bands))  # fmt: skip
                if c == 0:
                    ax.set_ylabel(f"J{j + 1} {JOINT_NAMES[j]}\n{m.ylabel}", fontsize=FONT_SMALL)
            if j == N_JOINTS - 1:
                for c, _group in enumerate(groups):
                    grid[j][c].set_xlabel("t / T, own scale" if c else TIME_LABEL)
        _legend(fig, handles, 4, title)
    return fig


OFFSCALE = 8.0
"""A planner whose mean in a points panel exceeds this many times the panel's median mean is
drawn off the scale (an arrow at the top with its value), so that it does not flatten the
others on the linear axis."""

SIGNIFICANCE: tuple[tuple[float, str], ...] = ((0.001, "***"), (0.01, "**"), (0.05, "*"))
"""Marks of a significant paired test: p below each threshold, the first that holds."""


def significance_mark(p: float) -> str:
    """``***``, ``**``, ``*`` for p below 0.001, 0.01, 0.05; ``""`` otherwise (or NaN)."""
    if not np.isfinite(p):
        return ""
    return next((mark for limit, mark in SIGNIFICANCE if p < limit), "")


@dataclass(frozen=True)
class TrialPoints:
    """One planner's per-trial values of a metric per group (a points panel's column).

    Attributes:
        values: per group (joint), the trials' values in the displayed unit, shape (G, n),
            G = 4 joints unless the panel names its groups (NaN: none).
        marks: per group, a significance mark (``*``) or ``""``; none when empty.
    """

    values: NDArray[np.float64]
    marks: tuple[str, ...] = ()


JOINT_GROUPS: tuple[str, ...] = tuple(f"J{j + 1}" for j in range(N_JOINTS))
"""The groups of a points panel that names none: the four joints."""


def trial_points(
    panels: Mapping[str, Mapping[str, TrialPoints]],
    title: str = "",
    groups: Mapping[str, Sequence[str]] | None = None,
) -> Figure:
    """Per-trial dot plots of a value per group (joint) on linear axes: per panel (metric), per
    group a cluster of columns, one per planner, each trial a dot, the mean a bar with ± SD
    whiskers, and the planner's significance mark above it.

    A planner whose mean lies more than :data:`OFFSCALE` times the panel's median mean is off
    the scale: an arrow at the top of its column with its mean written beside it.

    Args:
        panels: per panel title (with unit), per planner label, its :class:`TrialPoints`.
        title: the figure's title.
        groups: per panel title, the names of its groups (tick labels); a panel not named has
            the four joints, :data:`JOINT_GROUPS`.

    Returns:
        The figure; each column's dots have the SVG id ``points-LABEL-GROUP`` (GROUP ``J1`` to
        ``J4`` for the joints), an off-scale column's arrow ``offscale-LABEL-GROUP``.
    """
    labels = list(dict.fromkeys(lab for p in panels.values() for lab in p))
    styles = planner_styles(labels)
    margins = Margins(hgap=0.45)
    top = top_margin(legend_rows(len(labels), 5), title, margins)
    rng = np.random.default_rng(0)  # jitter of the dots, fixed: the same figure every time
    with figure_context():
        fig = Figure(figsize=(WIDTH_IN, figure_height(len(panels), 2.3, top, margins)))
        grid = axes_grid(fig, max(1, len(panels)), 1, top, margins)
        handles: dict[str, Any] = {}
        width = 0.8 / max(len(labels), 1)
        for (ax,), (panel, by_label) in zip(grid, panels.items(), strict=False):
            names = list((groups or {}).get(panel, JOINT_GROUPS))
            tags = [gid_part(name) for name in names]
            means = {(lab, j): float(np.nanmean(tp.values[j]))
                     for lab, tp in by_label.items() for j in range(len(names))
                     if np.isfinite(tp.values[j]).any()}  # fmt: skip
            median = float(np.median(list(means.values()))) if means else float("nan")
            on = [v for (lab, j), mu in means.items() if not mu > OFFSCALE * abs(median)
                  for v in by_label[lab].values[j] if np.isfinite(v)]  # fmt: skip
            top_y = max(on, default=1.0) * 1.18 if on else 1.0
            low_y = min(0.0, min(on, default=0.0))
            for i, label in enumerate(labels):
                if label not in by_label:
                    continue
                st, tp = styles[label], by_label[label]
                handles.setdefault(label, Line2D([], [], color=st.color, marker=st.marker,
                                                 ls="", ms=6))  # fmt: skip
                for j in range(len(names)):
                    vals = tp.values[j][np.isfinite(tp.values[j])]
                    if not len(vals):
                        continue
                    x = j + (i - (len(labels) - 1) / 2) * width
                    mu = means[(label, j)]
                    sd = float(np.std(vals, ddof=1)) if len(vals) > 1 else 0.0
                    if mu > OFFSCALE * abs(median):
                        ax.annotate(_number(mu), (x, top_y), xytext=(x, top_y * 0.8),
                                    ha="center", va="top", fontsize=7, color=st.color,
                                    rotation=90, arrowprops={"arrowstyle": "->",
                                                             "color": st.color},
                                    gid=f"offscale-{gid_part(label)}-{tags[j]}")  # fmt: skip
                        continue
                    jitter = (rng.random(len(vals)) - 0.5) * width * 0.6
                    ax.plot(x + jitter, vals, ls="", marker=st.marker, ms=3, color=st.color,
                            alpha=0.55, mec="none",
                            gid=f"points-{gid_part(label)}-{tags[j]}")  # fmt: skip
                    ax.plot([x - width * 0.4, x + width * 0.4], [mu, mu], color=st.color, lw=2)
                    ax.plot([x, x], [mu - sd, mu + sd], color=st.color, lw=1)
                    if j < len(tp.marks) and tp.marks[j]:
                        ax.text(x, max(vals.max(), mu + sd), tp.marks[j], ha="center",
                                va="bottom", fontsize=8, color="#000000",
                                gid=f"mark-{gid_part(label)}-{tags[j]}")  # fmt: skip
            ax.set_ylim(low_y, top_y)
            ax.set_xlim(-0.5, len(names) - 0.5)
            ax.xaxis.set_major_locator(FixedLocator(list(range(len(names)))))
            ax.xaxis.set_major_formatter(FuncFormatter(
                lambda v, _p, names=names: names[round(v)] if 0 <= round(v) < len(names) else ""
            ))  # fmt: skip
            ax.xaxis.set_minor_locator(NullLocator())
            ax.yaxis.set_major_locator(MaxNLocator(MAX_TICKS))
            for sep in np.arange(0.5, len(names) - 1):
                ax.axvline(float(sep), color="#cccccc", lw=0.8)
            ax.grid(axis="x", visible=False)
            ax.set_ylabel(panel, fontsize=FONT_SMALL)
        _legend(fig, handles, 5, title)
    return fig


def _number(v: float) -> str:
    return f"{v:.3g}"


def sd_bars(
    panels: Mapping[str, Mapping[str, tuple[NDArray[np.float64], NDArray[np.float64]]]],
    title: str = "",
) -> Figure:
    """Grouped bars of a per-joint value on linear axes: per panel (metric), per planner,
    mean ± SD of J1..J4 (bar length is the value: no log axis).

    Args:
        panels: per panel title (with unit), per planner label, (mean (4,), sd (4,)) in the
            displayed unit.
        title: the figure's title.
    """
    labels = list(dict.fromkeys(lab for p in panels.values() for lab in p))
    styles = planner_styles(labels)
    n = len(panels)
    cols = 2 if n > 1 else 1
    rows = int(np.ceil(n / cols))
    margins = Margins()
    top = top_margin(legend_rows(len(labels), 5), title, margins)
    with figure_context():
        fig = Figure(figsize=(WIDTH_IN, figure_height(rows, 2.6, top, margins)))
        axes = [ax for row in axes_grid(fig, rows, cols, top, margins) for ax in row]
        handles: dict[str, Any] = {}
        x = np.arange(N_JOINTS)
        for ax, (panel, by_label) in zip(axes, panels.items(), strict=False):
            width = 0.8 / max(len(by_label), 1)
            for i, label in enumerate(by_label):
                mean, sd = by_label[label]
                bars = ax.bar(x + (i - (len(by_label) - 1) / 2) * width, mean, width,
                              yerr=np.nan_to_num(sd), color=styles[label].color, capsize=2,
                              error_kw={"lw": 0.8})  # fmt: skip
                handles.setdefault(label, bars)
            ax.yaxis.set_major_locator(MaxNLocator(MAX_TICKS))
            ax.set_xticks(x, [f"J{j + 1}" for j in range(N_JOINTS)])
            ax.set_title(panel)
            ax.grid(axis="x", visible=False)
        for ax in axes[n:]:
            ax.set_visible(False)
        _legend(fig, handles, 5, title)
    return fig


def _pct_tick(ratio: float, _pos: object) -> str:
    return f"{100.0 * (ratio - 1.0):+.0f}%"


def paired_changes(
    panels: Mapping[str, Mapping[str, Sequence[tuple[Any, ...]]]],
    baseline: str,
    title: str = "",
) -> Figure:
    """Forest plot of paired % changes against the baseline with their intervals.

    The x-axis is the ratio to the baseline on a log scale, labelled as a % change, so that a
    halving (-50%) and a doubling (+100%) lie equally far from 0.

    Args:
        panels: per panel title (metric), per planner label, (joint label, mean %, low %,
            high %) rows, drawn top to bottom, each optionally with a fifth item: its
            significance mark (``*``), written at the right of the interval.
        title: the figure's title.
        baseline: the baseline planner's label (for the axis label).
    """
    labels = list(dict.fromkeys(lab for p in panels.values() for lab in p))
    styles = planner_styles(labels)
    n = len(panels)
    cols = 2 if n > 1 else 1
    rows = int(np.ceil(n / cols))
    n_items = max((sum(len(v) for v in p.values()) for p in panels.values()), default=1)
    margins = Margins(left=1.75, wgap=1.75, hgap=0.75)
    top = top_margin(legend_rows(len(labels), 5), title, margins)
    with figure_context():
        fig = Figure(figsize=(WIDTH_IN, figure_height(rows, max(2.0, 0.16 * n_items + 0.3), top,
                                                      margins)))  # fmt: skip
        axes = [ax for row in axes_grid(fig, rows, cols, top, margins) for ax in row]
        handles: dict[str, Line2D] = {}
        for ax, (panel, by_label) in zip(axes, panels.items(), strict=False):
            y = 0.0
            ticks: list[float] = []
            names: list[str] = []
            marks: list[tuple[float, float, str]] = []
            for label, items in by_label.items():
                st = styles[label]
                for k, (joint, mean, low, high, *rest) in enumerate(items):
                    if np.isfinite(mean):
                        r, lo, hi = (1 + v / 100 for v in (mean, low, high))
                        if np.isfinite(lo) and np.isfinite(hi) and lo > 0:
                            ax.plot([lo, hi], [y, y], color=st.color, lw=1.4)
                        if r > 0:
                            ax.plot([r], [y], marker=st.marker, color=st.color, ms=5, ls="")
                        if rest and rest[0]:
                            right = hi if np.isfinite(hi) and hi > 0 else r
                            marks.append((right, y, str(rest[0])))
                    ticks.append(y)
                    names.append(f"{label} {joint}" if k == 0 else joint)
                    y -= 1
                handles.setdefault(label, Line2D([], [], color=st.color, marker=st.marker, lw=1.4))
                y -= 0.6
            ax.axvline(1.0, color="#444444", lw=0.8)
            ax.set_xscale("log")
            ax.set_ylim(y + 0.3, 0.8)
            for right, yy, mark in marks:
                ax.annotate(mark, (right, yy), xytext=(3, 0), textcoords="offset points",
                            va="center", ha="left", fontsize=8)  # fmt: skip
            ax.xaxis.set_major_locator(FixedLocator(pct_ticks(*ax.get_xlim())))
            ax.xaxis.set_major_formatter(FuncFormatter(_pct_tick))
            ax.xaxis.set_minor_locator(NullLocator())
            ax.set_yticks(ticks, names, fontsize=8)
            ax.grid(axis="y", visible=False)
            ax.set_title(panel)
            ax.set_xlabel(f"change against {baseline} (log scale)")
        for ax in axes[n:]:
            ax.set_visible(False)
        _legend(fig, handles, 5, title)
    return fig


def _seed_band(
    curves: Sequence[NDArray[np.float64]],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(x 1..n, mean, SD) over curves cut to their common length n (SD 0 for one curve)."""
    n = min(len(c) for c in curves)
    stack = np.stack([np.asarray(c[:n], dtype=float) for c in curves])
    sd = stack.std(axis=0, ddof=1) if len(stack) > 1 else np.zeros(n)
    return np.arange(1, n + 1, dtype=float), stack.mean(axis=0), sd


@dataclass(frozen=True)
class ProgressPanel:
    """One panel of progress curves: a quantity against its step, per label one curve a seed.

    Attributes:
        curves: per label, one curve a seed (or run), shape (steps,).
        ylabel: the quantity (with its unit, if any).
        xlabel: the step (``update``, ``episode``, ``iteration``).
        log: a log y axis (a cost that falls by decades), else linear.
    """

    curves: Mapping[str, Sequence[NDArray[np.float64]]]
    ylabel: str
    xlabel: str
    log: bool = False


def progress_bands(panels: Mapping[str, ProgressPanel], title: str = "") -> Figure:
    """Progress of training or optimisation, one panel per quantity: per label the mean over
    its seeds (bold) with a ± SD band across seeds, and each seed's curve thin.

    Args:
        panels: per panel title, its :class:`ProgressPanel`.
        title: the figure's title.

    Returns:
        The figure; each label's mean line has the SVG id ``progress-PANEL-LABEL`` (both as
        :func:`gid_part`).
    """
    labels = list(dict.fromkeys(lab for p in panels.values() for lab in p.curves))
    styles = planner_styles(labels)
    n = max(1, len(panels))
    cols = min(3, n)
    rows = int(np.ceil(n / cols))
    margins = Margins(left=0.95, wgap=0.95, hgap=0.75)
    handles: dict[str, Any] = {}
    top = top_margin(legend_rows(len(labels), 5), title, margins)
    with figure_context():
        fig = Figure(figsize=(WIDTH_IN, figure_height(rows, 2.4, top, margins)))
        axes = [ax for row in axes_grid(fig, rows, cols, top, margins) for ax in row]
        for ax, (name, panel) in zip(axes, panels.items(), strict=False):
            for label, curves in panel.curves.items():
                kept = [np.asarray(c, dtype=float) for c in curves if len(c)]
                if not kept:
                    continue
                st = styles[label]
                for c in kept:
                    ax.plot(np.arange(1, len(c) + 1), c, color=st.color, lw=0.5, alpha=0.35)
                x, mean, sd = _seed_band(kept)
                low, high = mean - sd, mean + sd
                if panel.log:
                    low = np.where(low > 0, low, mean)
                ax.fill_between(x, low, high, color=st.color, alpha=0.18, lw=0)
                ax.plot(x, mean, color=st.color, lw=1.8, ls=st.linestyle,
                        gid=f"progress-{gid_part(name)}-{gid_part(label)}")  # fmt: skip
                handles.setdefault(f"{label} ({len(kept)} seeds)",
                                   Line2D([], [], color=st.color, ls=st.linestyle,
                                          lw=1.8))  # fmt: skip
            if panel.log:
                ax.set_yscale("log")
            else:
                ax.yaxis.set_major_locator(MaxNLocator(MAX_TICKS))
            ax.xaxis.set_major_locator(MaxNLocator(MAX_TICKS, integer=True))
            ax.set_title(name)
            ax.set_xlabel(panel.xlabel)
            ax.set_ylabel(panel.ylabel, fontsize=FONT_SMALL)
        for ax in axes[len(panels) :]:
            ax.set_visible(False)
        _legend(fig, handles, 5, title)
    return fig


def reward_curves(curves: Mapping[str, Sequence[NDArray[np.float64]]], title: str = "") -> Figure:
    """Episode reward against episode, one panel a label: every run (seed) thin, the mean over
    runs bold with a ± SD band across runs.

    Args:
        curves: per label, one reward curve a run, shape (episodes,).
        title: the figure's title.
    """
    panels = {label: ProgressPanel({label: runs}, "episode reward", "episode")
              for label, runs in curves.items()}  # fmt: skip
    return progress_bands(panels, title)


def image(pixels: NDArray[np.uint8] | NDArray[np.float64], title: str = "") -> Figure:
    """A raster image (a MuJoCo render) as a figure, for its SVG and PDF files.

    Args:
        pixels: the image, shape (H, W, 3 or 4).
        title: an optional title.
    """
    with figure_context():
        h, w = pixels.shape[:2]
        top = TITLE_IN if title else 0.0
        fig = Figure(figsize=(WIDTH_IN, WIDTH_IN * h / w + top))
        ax = fig.add_axes((0.0, 0.0, 1.0, 1.0 - top / (WIDTH_IN * h / w + top)))
        ax.imshow(pixels)
        ax.axis("off")
        if title:
            fig.suptitle(title, y=1 - 0.05 / (WIDTH_IN * h / w + top), va="top")
    return fig
