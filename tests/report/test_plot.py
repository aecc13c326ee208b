"""The plotting API: fixed planner styles, bands on normalised time with known answers, log-ratio
ticks that do not crowd, tick labels as plain text (no mathtext), figures laid out once, and
files that are real SVG, PDF and PNG."""

from __future__ import annotations

import numpy as np
from matplotlib import cbook
from matplotlib.figure import Figure
from matplotlib.text import Text
from numpy.testing import assert_allclose

from trajbench.plot import (
    PLANNER_STYLES,
    BandRow,
    ProgressPanel,
    band,
    band_grid,
    fix_layout,
    motion_bands,
    planner_style,
    progress_bands,
    render,
    resample,
    sd_bars,
)
from trajbench.plot.figures import MAX_PCT_TICKS, pct_ticks
from trajbench.plot.ticks import PlainLogFormatter, power_of_ten


def test_every_planner_keeps_one_style() -> None:
    assert planner_style("quintic") == PLANNER_STYLES["quintic"]
    assert planner_style("my-planner") == planner_style("my-planner"), "fixed by the name"
    colors = [s.color for s in PLANNER_STYLES.values()]
    assert len(set(colors)) == len(colors), "no two built-in planners share a colour"


def test_band_of_known_curves() -> None:
    """Two linear ramps of different lengths: on normalised time their mean and SD are exact."""
    a = np.linspace(0.0, 1.0, 11)[:, None] * np.ones((1, 4))
    b = 3.0 * np.linspace(0.0, 1.0, 31)[:, None] * np.ones((1, 4))
    got = band([a, b], durations=[1.0, 3.0], n_points=5)
    assert got is not None and got.n == 2 and got.duration == 2.0
    s = np.linspace(0.0, 1.0, 5)
    assert_allclose(got.mean[:, 0], 2.0 * s, atol=1e-12)
    assert_allclose(got.sd[:, 0], np.sqrt(2.0) * s, atol=1e-12, err_msg="SD of s and 3s, ddof 1")
    assert_allclose(resample(a, 3)[:, 0], [0.0, 0.5, 1.0], atol=1e-12)


def test_motion_bands_take_derivatives_on_the_own_grid() -> None:
    t = np.arange(0.0, 2.0 + 1e-9, 0.01)
    q = np.stack([0.5 * t**2] * 4, axis=-1)  # acceleration 1 rad/s^2 everywhere
    bands = motion_bands({"x": [(0.01, q)]}, "qdd", n_points=21)
    assert_allclose(bands["x"].mean[2:-2, 0], 1.0, atol=1e-6)


def test_log_ratio_ticks_are_spread() -> None:
    for low, high in ((0.88, 1.17), (0.1, 25.0), (0.4, 6.0)):
        ticks = pct_ticks(low, high)
        assert 1.0 in ticks and 2 <= len(ticks) <= MAX_PCT_TICKS + 1
        gaps = np.diff(np.log(ticks))
        assert gaps.min() >= np.log(high / low) / MAX_PCT_TICKS - 1e-12, (low, high, ticks)


def test_band_grid_files() -> None:
    s = np.linspace(0, 1, 50)[:, None] * np.ones((1, 4))
    quintic, toppra = band([s, 2 * s]), band([3 * s])
    assert quintic is not None and toppra is not None
    rows = [BandRow({"quintic": quintic}, "angle [deg]"),
            BandRow({"toppra": toppra}, "angle [deg]", title="retimed")]  # fmt: skip
    fig = band_grid(rows)
    assert len(fig.axes) == 8, "two rows of four joints"
    assert render(fig, "svg").lstrip().startswith(b"<?xml")
    assert render(fig, "pdf")[:5] == b"%PDF-"
    render(fig, "png")
    fig.set_layout_engine("none")  # as the report does once the layout is made
    assert render(fig, "svg") == render(fig, "svg"), "no date: the same figure, the same bytes"


def _texts(fig: Figure) -> list[str]:
    """Every text the figure drew (tick labels, offsets, titles, legend), after a render."""
    return [t.get_text() for t in fig.findobj(Text) if t.get_visible() and t.get_text()]


def test_tick_labels_are_plain_text() -> None:
    """No text of a figure is mathtext: not the scientific offset of small values, not the
    labels of a log axis (matplotlib writes both as mathtext by default)."""
    s = np.linspace(0, 1, 50)[:, None] * np.ones((1, 4))
    tiny = band([2e-5 * s, 3e-5 * s])
    assert tiny is not None
    grid = band_grid([BandRow({"quintic": tiny}, "jerk [rad/s³]")])
    wide = np.array([1000.0, 100.0, 10.0, 1.0])  # a cost falling by decades: a log axis
    bars = progress_bands({"cost": ProgressPanel({"bspline-pso": [wide, 2 * wide]}, "cost",
                                                 "iteration", log=True)})  # fmt: skip
    for fig in (grid, bars):
        render(fix_layout(fig), "svg")
        texts = _texts(fig)
        assert texts and not [t for t in texts if cbook.is_math_text(t)], texts
    assert "×10⁻⁵" in _texts(grid), "the scale of small values, as Unicode"
    assert {"10¹", "10²", "10³"} <= set(_texts(bars)), "log-axis decades, as Unicode"


def test_plain_log_labels() -> None:
    f = PlainLogFormatter(labelOnlyBase=False)
    got = [f(v) for v in (100.0, 0.001, 1.0, 0.5, 3000.0)]
    assert got == ["10²", "10⁻³", "10⁰", "5×10⁻¹", "3×10³"], "matplotlib's labels, as Unicode"
    assert PlainLogFormatter()(200.0) == "", "decades only"
    assert power_of_ten(-12) == "10⁻¹²"


def test_a_figure_is_laid_out_once_then_drawn_once_a_file() -> None:
    """After fix_layout, each file is one draw with the same layout (matplotlib would lay the
    figure out again, or pre-draw it, at every savefig)."""
    s = np.linspace(0, 1, 50)[:, None] * np.ones((1, 4))
    quintic = band([s, 2 * s])
    assert quintic is not None
    fig = fix_layout(band_grid([BandRow({"quintic": quintic}, "angle [deg]")]))
    assert fig.get_layout_engine() is None
    positions = [ax.get_position().bounds for ax in fig.axes]
    draws: list[object] = []
    fig.canvas.mpl_connect("draw_event", draws.append)
    for fmt in ("svg", "pdf", "png"):
        render(fig, fmt)
    assert len(draws) == 3, "one draw a file"
    assert [ax.get_position().bounds for ax in fig.axes] == positions


def test_bars_are_on_linear_axes() -> None:
    """Bar length is the value: no log axis, however far apart the bars are."""
    wide = np.array([1.0, 10.0, 100.0, 1000.0])
    bars = sd_bars({"SD [deg]": {"quintic": (wide, np.ones(4)), "spline": (2 * wide, np.ones(4))}})
    assert [ax.get_yscale() for ax in bars.axes] == ["linear"]
    assert bars.axes[0].get_ylim()[0] == 0.0
