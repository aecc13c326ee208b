"""Raw numeric tables read from CSV, whitespace-delimited text or XLSX, with the shared checks.

Every loader reads its file into a :class:`RawTable` and asks it for the columns it needs. The
checks that all file formats share live here, so that each bad input gets the same clear
:class:`~trajbench.errors.InputError` whatever the format:

- an empty file (no header, or a header and no data rows);
- a truncated file (the last line cut off, with fewer fields than the header) or a malformed line;
- a cell that is not a number in a column that is used (names the row, the column and the text);
- missing columns (lists the columns found and the ones needed);
- NaN, an empty cell or ±inf (names the row and the column);
- times that do not strictly increase (names the row, the column and both times).

Rows are reported the way a person finds them: ``line N`` of a text file (1-based, counting the
header) or ``row N`` of a spreadsheet sheet (as Excel numbers it).
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from trajbench.errors import InputError

MIN_SAMPLES = 2
"""Fewest data rows a recording may have (a JointSeries needs two samples)."""

MAX_TABLE_BYTES = 64 * 2**20
"""Largest file read as a table or a text marker file [bytes], checked before it is read: 64 MiB,
about 300 times UE-ADL's largest angle file (219 kB) and 37 times its largest raw marker file
(1.7 MB); a 100 Hz joint-angle table of that size holds about three hours. A larger file is
refused at once instead of being read whole (a 1 GB file took 26-32 s before failing)."""


def _size_text(n: int) -> str:
    return f"{n / 2**30:.1f} GiB" if n >= 2**30 else f"{n / 2**20:.1f} MiB"


def check_size(path: Path, limit: int = MAX_TABLE_BYTES) -> None:
    """Refuse a file larger than ``limit`` bytes before it is read.

    Raises:
        InputError: naming the file, its size and the largest accepted.
    """
    try:
        size = path.stat().st_size
    except OSError:
        return  # missing or unreadable: the reader says which
    if size > limit:
        raise InputError(
            f"{_size_text(size)} ({size} bytes) is larger than the largest table accepted, "
            f"{_size_text(limit)} ({limit} bytes); is this the right file?",
            source=str(path),
            field="size",
            value=size,
        )


@dataclass(frozen=True)
class RawTable:
    """A numeric table as read from a file.

    Attributes:
        source: the file it came from.
        columns: the column names, stripped of surrounding whitespace.
        values: the cells, shape (N, C); NaN where a cell was empty.
        first_row: the file's number (line of a text file, row of a sheet) of the first data row.
        row_word: ``"line"`` for text files, ``"row"`` for spreadsheet rows.
        text_cells: per column index, the first cell that is not a number: (data row, text).
            Its value is NaN; it is an error only when the column is used.
    """

    source: str
    columns: tuple[str, ...]
    values: NDArray
    first_row: int
    row_word: str = "line"
    text_cells: Mapping[int, tuple[int, str]] = field(default_factory=dict)

    @property
    def n_rows(self) -> int:
        """Number of data rows N."""
        return int(self.values.shape[0])

    def where(self, i: int) -> str:
        """Where data row ``i`` (0-based) is in the file, e.g. ``"line 14 (data row 13)"``."""
        return f"{self.row_word} {self.first_row + i} (data row {i + 1})"

    def require(self, needed: Sequence[str], found: Sequence[int | None], what: str) -> None:
        """Raise a missing-columns error unless every needed column was found.

        Args:
            needed: a description of each needed column (e.g. its accepted names).
            found: the column index found for each needed column, or None.
            what: what kind of file needs them (for the message).
        """
        missing = [n for n, f in zip(needed, found, strict=True) if f is None]
        if missing:
            raise InputError(
                f"missing columns {missing} ({what} needs {len(needed)} columns); "
                f"found columns {list(self.columns)}",
                source=self.source,
                field="columns",
            )

    def finite_columns(self, indices: Sequence[int]) -> NDArray:
        """The given columns as an (N, len(indices)) array, checked to be finite.

        Raises:
            InputError: naming the row and column of the first NaN, empty cell or ±inf, or when
                there are fewer than :data:`MIN_SAMPLES` rows.
        """
        if self.n_rows < MIN_SAMPLES:
            raise InputError(
                f"only {self.n_rows} data row(s); a recording needs at least {MIN_SAMPLES}",
                source=self.source,
                field="rows",
                value=self.n_rows,
            )
        for c in indices:
            if c in self.text_cells:
                i, text = self.text_cells[c]
                raise InputError(
                    f"{text!r} at {self.where(i)} is not a number",
                    source=self.source,
                    field=self.columns[c],
                    value=text,
                )
        block = self.values[:, list(indices)]
        bad = ~np.isfinite(block)
        if bad.any():
            i, c = (int(x) for x in np.argwhere(bad)[0])
            value = float(block[i, c])
            kind = "an empty or NaN cell" if np.isnan(value) else f"the value {value}"
            raise InputError(
                f"{kind} at {self.where(i)}; every value must be a finite number",
                source=self.source,
                field=self.columns[indices[c]],
                value=value,
            )
        return block


def _to_float(text: str) -> float:
    stripped = text.strip()
    return float(stripped) if stripped else float("nan")


def parse_delimited(
    lines: Sequence[str], *, source: str, first_line: int = 1, delimiter: str | None = ","
) -> RawTable:
    """Parse a header line and numeric data lines.

    Args:
        lines: the header line and the data lines (blank lines are skipped).
        source: the file the lines came from.
        first_line: the file's line number of ``lines[0]`` (1-based).
        delimiter: the field separator; None splits on runs of whitespace (OpenSim files).

    Raises:
        InputError: for an empty file, a truncated last line or a malformed line. A cell that is
            not a number is recorded in ``text_cells`` (an error once its column is used).
    """
    numbered = [(first_line + i, line) for i, line in enumerate(lines) if line.strip()]
    if not numbered:
        raise InputError("empty file: no header and no data", source=source, field="header")

    def split(line_no: int, line: str) -> list[str]:
        if delimiter is None:
            return line.split()
        try:
            return next(csv.reader([line], delimiter=delimiter))
        except csv.Error as exc:  # e.g. a field beyond the csv module's limit (binary data)
            raise InputError(
                f"line {line_no} is not a line of a CSV table ({exc})", source=source, field="rows"
            ) from None

    header_no, header_line = numbered[0]
    columns = tuple(c.strip() for c in split(header_no, header_line))
    rows = numbered[1:]
    if not rows:
        raise InputError(
            f"no data rows after the header on line {header_no}",
            source=source,
            field="rows",
            value=0,
        )
    fields = [split(line_no, line) for line_no, line in rows]
    for k, ((line_no, _), cells) in enumerate(zip(rows, fields, strict=True)):
        if len(cells) == len(columns):
            continue
        if k == len(rows) - 1 and len(cells) < len(columns):
            raise InputError(
                f"truncated file: the last line {line_no} has {len(cells)} of the header's "
                f"{len(columns)} fields (the file seems cut off)",
                source=source,
                field="rows",
                value=len(cells),
            )
        raise InputError(
            f"line {line_no} has {len(cells)} fields but the header has {len(columns)}",
            source=source,
            field="rows",
            value=len(cells),
        )
    text_cells: dict[int, tuple[int, str]] = {}
    try:
        values = np.array(fields, dtype=np.float64)
    except ValueError:
        values = np.empty((len(fields), len(columns)))
        for r, cells in enumerate(fields):
            for c, cell in enumerate(cells):
                try:
                    values[r, c] = _to_float(cell)
                except ValueError:
                    values[r, c] = np.nan
                    text_cells.setdefault(c, (r, cell.strip()))
    return RawTable(source, columns, values, first_row=rows[0][0], text_cells=text_cells)


def read_text_lines(path: Path) -> list[str]:
    """The lines of a text file (UTF-8, a byte-order mark dropped).

    Raises:
        InputError: when the file is missing, not text, or larger than
            :data:`MAX_TABLE_BYTES`.
    """
    check_size(path)
    try:
        return path.read_text(encoding="utf-8-sig").splitlines()
    except FileNotFoundError:
        raise InputError("file not found", source=str(path)) from None
    except (UnicodeDecodeError, IsADirectoryError) as exc:
        raise InputError(f"not a readable text file ({exc})", source=str(path)) from None


def read_csv_table(path: str | Path) -> RawTable:
    """Read a comma-separated file with one header line (see :func:`parse_delimited`)."""
    path = Path(path)
    return parse_delimited(read_text_lines(path), source=str(path))


def read_excel_table(path: str | Path, sheet: str | int | None = None) -> RawTable:
    """Read one sheet of an XLSX workbook whose first row holds the column names.

    Args:
        path: the workbook.
        sheet: sheet name or 0-based index; None reads the first sheet.

    Raises:
        InputError: for an unreadable workbook, an unknown sheet (lists the sheets) or an empty
            sheet. Text cells are recorded in ``text_cells`` as for CSV.
    """
    path = Path(path)
    source = str(path)
    check_size(path)
    try:
        book = pd.ExcelFile(path, engine="openpyxl")
    except FileNotFoundError:
        raise InputError("file not found", source=source) from None
    except Exception as exc:  # openpyxl raises several types for a corrupt or truncated zip
        raise InputError(f"not a readable XLSX workbook ({exc})", source=source) from None
    with book:
        names = list(book.sheet_names)
        chosen = names[0] if sheet is None else sheet
        if (isinstance(chosen, int) and not 0 <= chosen < len(names)) or (
            isinstance(chosen, str) and chosen not in names
        ):
            raise InputError(
                f"no sheet {chosen!r}; the workbook has sheets {names}",
                source=source,
                field="sheet",
                value=chosen,
            )
        frame = pd.read_excel(book, sheet_name=chosen, header=0, dtype=object)
    label = f"{source}[{chosen if isinstance(chosen, str) else names[chosen]}]"
    columns = tuple(str(c).strip() for c in frame.columns)
    if not columns or frame.shape[0] == 0:
        raise InputError("empty sheet: no header or no data rows", source=label, field="rows")
    values = np.empty(frame.shape, dtype=np.float64)
    text_cells: dict[int, tuple[int, str]] = {}
    for c in range(len(columns)):
        cells = frame.iloc[:, c]
        numeric = pd.to_numeric(cells, errors="coerce").to_numpy(dtype=np.float64)
        text = cells.map(lambda v: isinstance(v, str) and v.strip() != "").to_numpy(dtype=bool)
        not_number = np.isnan(numeric) & text
        if not_number.any():
            r = int(np.argmax(not_number))
            text_cells[c] = (r, str(cells.iloc[r]).strip())
        values[:, c] = numeric
    return RawTable(label, columns, values, first_row=2, row_word="row", text_cells=text_cells)


def check_times(table: RawTable, t: NDArray, column: str) -> None:
    """Check that times strictly increase, naming the row and both times when they do not.

    Args:
        table: the table the times came from (for row numbers).
        t: sample times [s], shape (N,).
        column: the time column's name.

    Raises:
        InputError: at the first duplicate or decreasing time.
    """
    steps = np.diff(t)
    if steps.size and not (steps > 0).all():
        i = int(np.argmax(steps <= 0)) + 1
        kind = "duplicate" if steps[i - 1] == 0 else "decreasing (non-monotonic)"
        raise InputError(
            f"{kind} time {float(t[i]):g} s at {table.where(i)} after {float(t[i - 1]):g} s; "
            "times must strictly increase",
            source=table.source,
            field=column,
            value=float(t[i]),
        )
