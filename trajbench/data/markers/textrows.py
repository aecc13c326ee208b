"""Numeric rows of text marker files (TRC, Vicon CSV): ``frame, (time | sub frame), x, y, z, ...``.

Both text formats share this row layout, so both share these checks: a cut-off last line, a
line with the wrong number of fields, a cell that is not a number, frame numbers that do not
count up by one. An empty cell is a gap (NaN); so is an exact ``0, 0, 0`` triple, which Vicon
and several TRC exporters write for a marker that was not seen (a real marker exactly at the
laboratory origin is taken to be a gap: documented in ``docs/markers.md``).
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from trajbench.data.rawtable import read_text_lines
from trajbench.errors import InputError

LEADING_COLUMNS = 2
"""Columns before the first coordinate: the frame number and the time (TRC) or sub frame (Vicon)."""


def split_line(line: str, delimiter: str) -> list[str]:
    """The fields of one line (CSV quoting rules)."""
    return next(csv.reader([line], delimiter=delimiter)) if line else []


def _cell(text: str, *, source: str, line_no: int, column: str) -> float:
    stripped = text.strip()
    if not stripped:
        return float("nan")
    try:
        return float(stripped)
    except ValueError:
        raise InputError(
            f"line {line_no}: {stripped!r} is not a number",
            source=source,
            field=column,
            value=stripped,
        ) from None


def parse_xyz_rows(
    rows: Sequence[tuple[int, str]],
    labels: Sequence[str],
    *,
    delimiter: str,
    source: str,
    ends_with_newline: bool = True,
) -> tuple[NDArray, NDArray]:
    """Frame numbers and marker positions of the data lines.

    Args:
        rows: (file line number, line text) of each data line, blank lines removed.
        labels: the M marker names, in column order (for messages).
        delimiter: the field separator.
        source: the file (for messages).
        ends_with_newline: whether the file's last line ended with a newline; a short last line
            without one is reported as a cut-off file.

    Returns:
        Frame numbers, shape (N,), and positions in the file's unit, shape (N, M, 3), NaN for
        empty cells and for ``0, 0, 0`` triples.

    Raises:
        InputError: for no data lines, a truncated or malformed line, a cell that is not a
            number, or frame numbers that do not count up by one.
    """
    n_markers = len(labels)
    width = LEADING_COLUMNS + 3 * n_markers
    if not rows:
        raise InputError("no data lines after the header", source=source, field="rows", value=0)
    frames = np.empty(len(rows))
    xyz = np.empty((len(rows), n_markers * 3))
    for r, (line_no, line) in enumerate(rows):
        cells = split_line(line, delimiter)
        if len(cells) > width and any(c.strip() for c in cells[width:]):
            raise InputError(
                f"line {line_no} has {len(cells)} fields, more than the {width} of "
                f"{n_markers} markers (frame, time, x/y/z per marker)",
                source=source,
                field="rows",
                value=len(cells),
            )
        if len(cells) < width:
            last = r == len(rows) - 1
            cut = " (the file seems cut off)" if last and not ends_with_newline else ""
            raise InputError(
                f"{'truncated file: the last ' if last else ''}line {line_no} has {len(cells)} "
                f"of {width} fields{cut}",
                source=source,
                field="rows",
                value=len(cells),
            )
        frames[r] = _cell(cells[0], source=source, line_no=line_no, column="frame")
        for c in range(3 * n_markers):
            marker = labels[c // 3]
            xyz[r, c] = _cell(
                cells[LEADING_COLUMNS + c], source=source, line_no=line_no, column=marker
            )
    if np.isnan(frames).any():
        r = int(np.argmax(np.isnan(frames)))
        raise InputError(f"line {rows[r][0]}: empty frame number", source=source, field="frame")
    steps = np.diff(frames)
    if steps.size and not np.all(steps == 1):
        r = int(np.argmax(steps != 1)) + 1
        raise InputError(
            f"line {rows[r][0]}: frame {frames[r]:g} follows frame {frames[r - 1]:g}; frames must "
            "count up by one (a recording with dropped frames has no uniform time base)",
            source=source,
            field="frame",
            value=float(frames[r]),
        )
    per_marker = xyz.reshape(len(rows), n_markers, 3)
    per_marker[np.all(per_marker == 0.0, axis=2)] = np.nan
    return frames, per_marker


def data_rows(lines: Sequence[str], start: int) -> list[tuple[int, str]]:
    """(1-based line number, text) of the lines from 0-based index ``start`` on that hold
    anything but separators (TRC files often have a line of bare commas or tabs before the data)."""
    return [(i + 1, line) for i, line in enumerate(lines) if i >= start and line.strip(" ,\t")]


def read_lines(path: Path) -> tuple[list[str], bool]:
    """The lines of a text marker file and whether its last line ends with a newline.

    Raises:
        InputError: when the file is missing or not text.
    """
    lines = read_text_lines(path)
    with path.open("rb") as fh:
        fh.seek(0, 2)
        size = fh.tell()
        if size:
            fh.seek(size - 1)
        ends = not size or fh.read(1) in (b"\n", b"\r")
    return lines, ends
