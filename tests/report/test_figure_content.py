"""What the report's figures show, read from the figure objects and their SVG: colour-blind-safe
colours fixed per planner (a plug-in's included), per-trial dots on linear axes with the paired
tests' marks, small multiples with the baseline faint in each panel, progress series drawn with
bands across seeds; and every table as CSV and LaTeX files equal to the table."""

from __future__ import annotations

import csv
import io
import itertools
import re
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.lines import Line2D

from tests.report.fakes import build_fake_db
from trajbench.plot import (
    PALETTE,
    PLANNER_STYLES,
    Multiples,
    TrialPoints,
    band,
    band_multiples,
    planner_style,
    planner_styles,
    render,
    significance_mark,
    trial_points,
)
from trajbench.plot.style import SPARE_SLOTS
from trajbench.report.content import ReportContent, build_content
from trajbench.report.figures import FigureImage, progress_figure
from trajbench.report.table_files import (
    LATEX_SPECIALS,
    TABLE_FOLDER,
    report_tables,
    table_stems,
    write_tables,
)
from trajbench.report.writer import write_report
from trajbench.store import ResultsStore

# Machado, Oliveira & Fernandes (2009), severity 1.0, on linear RGB.
CVD = {
    "protanopia": [[0.152286, 1.052583, -0.204868], [0.114503, 0.786281, 0.099216],
                   [-0.003882, -0.048116, 1.051998]],
    "deuteranopia": [[0.367322, 0.860646, -0.227968], [0.280085, 0.672501, 0.047413],
                     [-0.011820, 0.042940, 0.968881]],
    "tritanopia": [[1.255528, -0.076749, -0.178779], [-0.078411, 0.930809, 0.147602],
                   [0.004733, 0.691367, 0.303900]],
}  # fmt: skip

MIN_DELTA_E = 9.0
"""Least CIE76 distance between two palette colours under every vision simulated."""


def _lab(hex_colour: str, matrix: list[list[float]] | None) -> np.ndarray:
    c = np.array([int(hex_colour[i : i + 2], 16) / 255 for i in (1, 3, 5)])
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    if matrix is not None:
        lin = np.clip(np.asarray(matrix) @ lin, 0, 1)
    xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722],
                    [0.0193, 0.1192, 0.9505]]) @ lin / np.array([0.9505, 1.0, 1.089])  # fmt: skip
    f = np.where(xyz > 0.008856, np.cbrt(xyz), 7.787 * xyz + 16 / 116)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def test_palette_stays_apart_for_colour_blind_readers() -> None:
    for vision, matrix in [("normal", None), *CVD.items()]:
        labs = {name: _lab(hex_, matrix) for name, hex_ in PALETTE}
        closest = min(itertools.combinations(labs, 2),
                      key=lambda p: np.linalg.norm(labs[p[0]] - labs[p[1]]))  # fmt: skip
        d = float(np.linalg.norm(labs[closest[0]] - labs[closest[1]]))
        assert d >= MIN_DELTA_E, (vision, closest, d)


def test_every_planner_keeps_its_colour_and_a_plug_in_gets_its_own() -> None:
    builtin = {s.color for s in PLANNER_STYLES.values()}
    assert len(builtin) == len(PLANNER_STYLES), "no two built-in planners share a colour"
    plug_in = planner_style("acme-planner")
    assert plug_in == planner_style("acme-planner"), "fixed by the id"
    assert plug_in.color not in builtin, "a plug-in is never a built-in planner's colour"
    assert plug_in.color in {PALETTE[i][1] for i in SPARE_SLOTS}
    labels = ["quintic", "spline", "acme-planner", "promp", "dmp", "other-x", "ppo[smooth]"]
    styles = planner_styles(labels)
    assert styles == planner_styles(list(reversed(labels))), "order does not matter"
    assert styles["quintic"] == PLANNER_STYLES["quintic"]
    colours = [s.color for s in styles.values()]
    assert len(set(colours)) == len(colours), "in one figure every label has its own colour"
    assert planner_styles(["quintic", "acme-planner"])["acme-planner"] == plug_in


def _svg(fig) -> str:
    return render(fig, "svg").decode()


def test_trial_points_draw_every_trial_on_linear_axes_with_marks() -> None:
    rng = np.random.default_rng(1)
    quintic = TrialPoints(1.0 + 0.1 * rng.random((4, 6)))
    spline = TrialPoints(0.5 + 0.1 * rng.random((4, 6)), ("***", "", "*", ""))
    toppra = TrialPoints(50.0 + rng.random((4, 6)))  # far off the others' scale
    fig = trial_points({"jerk SD [deg/s³]": {"quintic": quintic, "spline": spline,
                                               "toppra": toppra}})  # fmt: skip
    (ax,) = fig.axes
    assert ax.get_yscale() == "linear" and ax.get_ylim()[0] == 0.0
    assert ax.get_ylim()[1] < 5.0, "the off-scale planner does not flatten the others"
    svg = _svg(fig)
    for j in range(1, 5):
        dots = [ln for ln in ax.lines if ln.get_gid() == f"points-spline-J{j}"]
        assert len(dots) == 1 and len(dots[0].get_xdata()) == 6, "a dot per trial"
        assert f'id="offscale-toppra-J{j}"' in svg
    assert 'id="mark-spline-J1"' in svg and 'id="mark-spline-J3"' in svg
    assert 'id="mark-spline-J2"' not in svg and 'id="mark-quintic-J1"' not in svg
    colours = {ln.get_color() for ln in ax.lines if ln.get_gid() == "points-spline-J1"}
    assert colours == {PLANNER_STYLES["spline"].color}
    assert [significance_mark(p) for p in (0.0004, 0.004, 0.04, 0.06, float("nan"))] == [
        "***", "**", "*", "", ""]  # fmt: skip


def test_a_points_panel_may_name_its_own_groups() -> None:
    """A panel of two muscle groups beside one of four joints: each its own ticks and ids."""
    rng = np.random.default_rng(2)
    groups = {"stretch [mm/s]": ["elbow flexors", "shoulder"]}
    fig = trial_points({"stretch [mm/s]": {"quintic": TrialPoints(rng.random((2, 5)))},
                        "torque [N m]": {"quintic": TrialPoints(rng.random((4, 5)))}},
                       groups=groups)  # fmt: skip
    stretch, torque = fig.axes
    svg = _svg(fig)
    assert stretch.get_xlim() == (-0.5, 1.5) and torque.get_xlim() == (-0.5, 3.5)
    assert 'id="points-quintic-elbow_flexors"' in svg and 'id="points-quintic-shoulder"' in svg
    assert 'id="points-quintic-J4"' in svg
    fig.canvas.draw()
    assert [t.get_text() for t in stretch.get_xticklabels()] == groups["stretch [mm/s]"]


def test_small_multiples_one_panel_per_planner_with_the_baseline_faint() -> None:
    s = np.linspace(0, 1, 40)[:, None] * np.ones((1, 4))
    bands = {name: band([k * s, (k + 0.5) * s]) for k, name in
             enumerate(["quintic", "spline", "acme-planner", "toppra"], 1)}  # fmt: skip
    assert all(bands.values())
    fig = band_multiples(Multiples({k: v for k, v in bands.items() if v}, "angle [deg]",
                                   baseline="quintic", separate=["toppra"]))  # fmt: skip
    assert len(fig.axes) == 8, "per joint a row: the planners' axis and the retimed one's"
    svg = _svg(fig)
    styles = planner_styles(list(bands))
    for j in range(1, 5):
        for name in bands:
            assert f'id="mean-{name.replace("-", "-")}-J{j}"' in svg
            faint = f'id="baseline-{name}-J{j}"' in svg
            assert faint == (name != "quintic"), (name, j)
    main, side = fig.axes[0], fig.axes[1]
    means = [ln for ln in main.lines if (ln.get_gid() or "").startswith("mean-")]
    assert [ln.get_color() for ln in means] == [
        styles[n].color for n in ("quintic", "spline", "acme-planner")
    ]
    assert all(ln.get_alpha() in (None, 1.0) for ln in means)
    faint_lines = [ln for ln in main.lines if (ln.get_gid() or "").startswith("baseline-")]
    assert faint_lines and all(ln.get_alpha() < 0.5 for ln in faint_lines)
    assert {ln.get_color() for ln in faint_lines} == {PLANNER_STYLES["quintic"].color}
    assert [ln.get_gid() for ln in side.lines if (ln.get_gid() or "").startswith("mean-")] == [
        "mean-toppra-J1"]  # fmt: skip
    assert sum(isinstance(c, PolyCollection) for c in main.collections) >= 5, "bands drawn"


def test_many_small_multiples_label_the_first_panel_and_shrink_the_headings() -> None:
    """Eleven panels in a row: the 1 of one panel and the 0 of the next would read as "10"."""
    s = np.linspace(0, 1, 40)[:, None] * np.ones((1, 4))
    names = [f"planner-{k}" for k in range(11)]
    bands = {name: band([k * s, (k + 0.5) * s]) for k, name in enumerate(names, 1)}
    few = {n: bands[n] for n in names[:3]}
    for chosen, first_only in ((bands, True), (few, False)):
        fig = band_multiples(Multiples(chosen, "angle [deg]"))  # type: ignore[arg-type]
        fig.canvas.draw()
        bottom = fig.axes[-1]
        labels = [t.get_text() for t in bottom.get_xticklabels()]
        assert labels[:2] == ["0", "1"]
        assert (set(labels[2:]) == {""}) == first_only, labels
        headings = [t for t in fig.axes[0].texts if t.get_text().startswith("planner-")]
        assert len(headings) == len(chosen)
        size = headings[0].get_fontsize()
        assert (size < 8.5) == first_only, size


@pytest.fixture(scope="module")
def fake_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_fake_db(tmp_path_factory.mktemp("results"))


@pytest.fixture(scope="module")
def content(fake_db: Path) -> ReportContent:
    with ResultsStore(fake_db, readonly=True) as store:
        return build_content(store)


def test_report_sd_figure_is_linear_and_marks_the_paired_tests(content: ReportContent) -> None:
    sd = next(f for f in content.figures if f.id == "fig-sd")
    assert isinstance(sd, FigureImage) and sd.figure is not None
    assert all(ax.get_yscale() == "linear" for ax in sd.figure.axes)
    assert "Holm-corrected over every comparison" in sd.caption and "p < 0.05" in sd.caption
    assert "subject-clustered bootstrap" in sd.caption
    n_trials = len(content.run_set.trials)
    dots = [ln for ax in sd.figure.axes for ln in ax.lines if (ln.get_gid() or "").startswith(
        "points-")]  # fmt: skip
    assert dots and all(len(ln.get_xdata()) == n_trials for ln in dots)
    expected = {
        f"mark-{label}-J{j}"
        for (label, metric), c in content.comparisons.by_key.items()
        if metric == "std_q"
        for j in range(1, 5)
        if c.joint(str(j)).p_holm < 0.05
    }
    svg = sd.image.decode()
    first_panel = {t.get_gid() for t in sd.figure.axes[0].texts if t.get_gid()}
    assert first_panel == expected, "a mark exactly where the angle SD's test is significant"
    assert all(f'id="{gid}"' in svg for gid in expected)


def test_progress_series_are_drawn_with_bands_across_seeds(fake_db: Path, tmp_path: Path) -> None:
    db = tmp_path / "results.sqlite"
    db.write_bytes(fake_db.read_bytes())
    conn = sqlite3.connect(db)
    ppo_runs = [r for (r,) in conn.execute("SELECT id FROM run WHERE planner = 'ppo'")]
    with conn:
        for run_id in ppo_runs:
            for seed in (0, 1):
                loss = np.linspace(5.0, 1.0, 7) + seed
                conn.execute("INSERT INTO progress VALUES (?, 'ppo_value_loss', ?, 'update', ?)",
                             (run_id, seed, loss.astype(np.float64).tobytes()))  # fmt: skip
    conn.close()
    with ResultsStore(db, readonly=True) as store:
        content = build_content(store)
        fig = progress_figure(store, content.data, content.run_set)
    assert isinstance(fig, FigureImage) and fig.figure is not None
    (ax,) = [a for a in fig.figure.axes if a.get_visible()]
    assert ax.get_title() == "PPO value loss" and ax.get_yscale() == "log"
    (mean,) = [ln for ln in ax.lines if ln.get_gid() == "progress-PPO_value_loss-ppo"]
    np.testing.assert_allclose(mean.get_ydata(), np.linspace(5.0, 1.0, 7) + 0.5)
    thin = [ln for ln in ax.lines if ln.get_gid() is None and isinstance(ln, Line2D)]
    n_in_set = sum(len(ids) for (lab, _t), ids in content.run_set.run_ids.items() if lab == "ppo")
    assert len(thin) == 2 * n_in_set, "each seed of each run"
    assert any(isinstance(c, PolyCollection) for c in ax.collections), "the band across seeds"
    html = write_report(db, tmp_path / "out").read_text(encoding="utf-8")
    assert 'id="fig-progress"' in html
    assert (tmp_path / "out" / TABLE_FOLDER / "table-runs.csv").is_file(), "tables/ written"


def _unlatex(cell: str) -> str:
    back = {v: k for k, v in LATEX_SPECIALS.items()}
    return re.sub("|".join(re.escape(v) for v in back), lambda m: back[m.group(0)], cell)


def test_every_table_is_written_as_csv_and_latex_equal_to_it(
    content: ReportContent, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    write_tables(content, out)
    tables = list(report_tables(content))
    stems = table_stems(tables)
    assert len(tables) > 10 and len(set(stems)) == len(stems)
    assert {p.stem for p in (out / TABLE_FOLDER).glob("*.csv")} == set(stems)
    for table, stem in zip(tables, stems, strict=True):
        with (out / TABLE_FOLDER / f"{stem}.csv").open(encoding="utf-8", newline="") as fh:
            got = list(csv.reader(fh))
        assert got == [list(table.columns), *map(list, table.rows)], stem
        tex = (out / TABLE_FOLDER / f"{stem}.tex").read_text(encoding="utf-8")
        body = tex.split("\\midrule\n", 1)[1].split("\n\\bottomrule", 1)[0]
        rows = [[_unlatex(c) for c in line.removesuffix(" \\\\").split(" & ")]
                for line in body.splitlines()] if table.rows else []  # fmt: skip
        assert rows == [[c.replace("\n", " ") for c in r] for r in table.rows], stem
        assert f"\\label{{{stem}}}" in tex
    (out / TABLE_FOLDER / "stale.csv").write_text("x")
    write_tables(content, out)
    assert not (out / TABLE_FOLDER / "stale.csv").exists(), "the folder matches the report"


def test_csv_quotes_cells_with_commas() -> None:
    from trajbench.report.table_files import to_csv, to_latex
    from trajbench.report.tables import Table

    t = Table("A, B & C", ("x", "y"), (("1,5", 'say "hi"'), ("50 %", "a_b")), id="table-t")
    assert list(csv.reader(io.StringIO(to_csv(t)))) == [["x", "y"], ["1,5", 'say "hi"'],
                                                         ["50 %", "a_b"]]  # fmt: skip
    tex = to_latex(t, "table-t")
    assert r"50 \% & a\_b \\" in tex and r"\caption{A, B \& C}" in tex
