"""Every table of a report as CSV and LaTeX files (``tables/ID.csv``, ``tables/ID.tex``), for a
paper or a spreadsheet: the same cells as the HTML, as text.

The tables are found in :class:`~trajbench.report.content.ReportContent` by type (every field
that is a :class:`~trajbench.report.tables.Table` or a list of them), so that a table added to
the report is written too. A table's file stem is its HTML id (``table-runs``), else one made
from its title; stems are made unique in report order.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import re
from collections.abc import Iterator
from pathlib import Path

from trajbench.report.content import ReportContent
from trajbench.report.tables import Table

TABLE_FOLDER = "tables"
"""The folder beside ``report.html`` that holds every table's CSV and LaTeX files."""

LATEX_SPECIALS: dict[str, str] = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
}
"""Characters LaTeX reads as commands, and how a cell writes them."""

_SPECIAL = re.compile("|".join(re.escape(c) for c in LATEX_SPECIALS))


def report_tables(content: ReportContent) -> Iterator[Table]:
    """Every table of the report, in the order of its fields."""
    for f in dataclasses.fields(content):
        value = getattr(content, f.name)
        if isinstance(value, Table):
            yield value
        elif isinstance(value, list | tuple):
            yield from (t for t in value if isinstance(t, Table))


def table_stems(tables: list[Table]) -> list[str]:
    """A unique file stem per table: its id, else ``table-`` and its title's words."""
    stems: list[str] = []
    for t in tables:
        stem = t.id or "table-" + "-".join(re.findall(r"[a-z0-9]+", t.title.lower()))[:60]
        base, k = stem, 2
        while stem in stems:
            stem, k = f"{base}-{k}", k + 1
        stems.append(stem)
    return stems


def to_csv(table: Table) -> str:
    """The table as CSV: a header row of its columns, then its rows (RFC 4180 quoting)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(table.columns)
    writer.writerows(table.rows)
    return buf.getvalue()


def latex_escape(text: str) -> str:
    """A cell's text with LaTeX's special characters escaped (Unicode left as it is: compile
    with LuaLaTeX or XeLaTeX, or ``inputenc``)."""
    return _SPECIAL.sub(lambda m: LATEX_SPECIALS[m.group(0)], text).replace("\n", " ")


def to_latex(table: Table, label: str) -> str:
    """The table as a LaTeX ``table`` float (booktabs rules): its title as the caption, its id
    as the label, its note below the rows."""
    spec = "l" * len(table.columns)
    lines = [
        r"\begin{table}[htbp]",
        r"\centering",
        rf"\caption{{{latex_escape(table.title)}}}",
        rf"\label{{{label}}}",
        rf"\begin{{tabular}}{{{spec}}}",
        r"\toprule",
        " & ".join(latex_escape(c) for c in table.columns) + r" \\",
        r"\midrule",
        *(" & ".join(latex_escape(c) for c in row) + r" \\" for row in table.rows),
        r"\bottomrule",
        r"\end{tabular}",
    ]
    if table.note:
        lines.append(rf"\par\smallskip{{\footnotesize {latex_escape(table.note)}}}")
    lines.append(r"\end{table}")
    return "\n".join(lines) + "\n"


def write_tables(content: ReportContent, out_dir: Path) -> list[Path]:
    """Write ``tables/STEM.csv`` and ``tables/STEM.tex`` for every table of the report; a file
    of an earlier report that this one does not write is removed. Returns the paths written."""
    folder = out_dir / TABLE_FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    tables = list(report_tables(content))
    written = []
    for table, stem in zip(tables, table_stems(tables), strict=True):
        for suffix, text in ((".csv", to_csv(table)), (".tex", to_latex(table, stem))):
            path = folder / f"{stem}{suffix}"
            path.write_text(text, encoding="utf-8")
            written.append(path)
    for stale in set(folder.glob("*.csv")) | set(folder.glob("*.tex")):
        if stale not in written:
            stale.unlink()
    return written
