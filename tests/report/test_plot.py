"""The plotting API: fixed planner styles, bands on normalised time with known answers, log-ratio
ticks that do not crowd, and figures whose files are real SVG and PDF."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from trajbench.plot import (
    PLANNER_STYLES,
    BandRow,
    band,
    band_grid,
    motion_bands,
    planner_style,
    render,
    resample,
)
from trajbench.plot.figures import MAX_PCT_TICKS, pct_ticks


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
