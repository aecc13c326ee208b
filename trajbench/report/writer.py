"""``write_report``: the HTML report, its markdown summary, every figure's files (SVG by
default; PDF and PNG on request) and every table as CSV and LaTeX, from a results database."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from trajbench.collector import paused_collector
from trajbench.report.content import build_content
from trajbench.report.data import BASELINE_PLANNER
from trajbench.report.explorer import write_explorer
from trajbench.report.figures import FigureImage
from trajbench.report.formats import DEFAULT_FORMATS, FIGURE_FORMATS, parse_formats
from trajbench.report.html import FIGURE_FOLDER, figure_files, render_html
from trajbench.report.markdown import render_markdown
from trajbench.report.table_files import write_tables
from trajbench.report.tables import DEFAULT_UNITS
from trajbench.store import ResultsStore

HTML_NAME = "report.html"
MARKDOWN_NAME = "report.md"


def write_report(
    db_path: str | Path,
    out_dir: str | Path | None = None,
    experiment_id: int | None = None,
    *,
    units: str = DEFAULT_UNITS,
    formats: str | Sequence[str] = DEFAULT_FORMATS,
    baseline: str = BASELINE_PLANNER,
) -> Path:
    """Write ``report.html`` (self-contained), ``report.md``, ``figures/`` (each figure's
    files in ``formats``), ``tables/`` (every table as CSV and LaTeX) and ``explorer.html``
    (:mod:`trajbench.report.explorer`) for one experiment.

    A figure's file in a format not asked for, left by an earlier report in ``figures/``, is
    removed, so that the folder holds this report's files only.

    Args:
        db_path: the results database (``results.sqlite``).
        out_dir: the folder to write into (default: the database's folder; created if needed).
        experiment_id: the experiment (default: the newest complete one).
        units: ``deg`` or ``rad`` for every angle-based value.
        formats: the figure files to write, from ``svg``, ``pdf`` and ``png`` (a sequence, or
            comma-separated); SVG alone by default, which is what the HTML embeds.
        baseline: the planner the others are compared against (default ``quintic``).

    Returns:
        The path of ``report.html``.

    Raises:
        InputError: the database is missing, holds no complete experiment with that id, the
            units are not ``deg`` or ``rad``, a format is unknown, or the baseline did not run
            (nothing is written).

    Python's cyclic garbage collector is paused while the report is written
    (:func:`~trajbench.collector.paused_collector`).
    """
    chosen = parse_formats(formats)
    with paused_collector():
        return _write_report(Path(db_path), out_dir, experiment_id, units, chosen, baseline)


def _write_report(
    db: Path,
    out_dir: str | Path | None,
    experiment_id: int | None,
    units: str,
    chosen: tuple[str, ...],
    baseline: str,
) -> Path:
    """:func:`write_report`'s work, its formats checked (the arguments as there)."""
    out = Path(out_dir) if out_dir is not None else db.parent
    with ResultsStore(db, readonly=True) as store:
        content = build_content(store, experiment_id, results_dir=db.parent, units=units,
                                formats=chosen, baseline=baseline)  # fmt: skip
    folder = out / FIGURE_FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    for fig in content.figures:
        if isinstance(fig, FigureImage):
            for path, data in zip(figure_files(fig, chosen), fig.files(chosen).values(),
                                  strict=True):  # fmt: skip
                (out / path).write_bytes(data)
            for fmt in set(FIGURE_FORMATS) - set(chosen):
                (folder / f"{fig.id}.{fmt}").unlink(missing_ok=True)
    html_path = out / HTML_NAME
    html_path.write_text(render_html(content, chosen), encoding="utf-8")
    (out / MARKDOWN_NAME).write_text(render_markdown(content), encoding="utf-8")
    write_tables(content, out)
    write_explorer(db, out, experiment_id, content.data)  # explorer.html, the interactive page
    return html_path
