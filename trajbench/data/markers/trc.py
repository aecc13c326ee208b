"""Reader of TRC marker files (Motion Analysis / OpenSim), as plain text.

Layout (tab-separated as written by most tools; comma-separated files are read too)::

    PathFileType  4  (X/Y/Z)  name.trc
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  ...
    100       100         652        51          mm     100           1                   ...
    Frame#  Time  ASISl  <blank>  <blank>  ASISr ...
    <blank> <blank>  X1  Y1  Z1  X2 ...
    1  0.000  733.70  80.98  191.87 ...

The frame rate is ``DataRate`` and the unit is ``Units``. ``NumMarkers`` must match the marker
names. A ``NumFrames`` that disagrees with the rows present is recorded as a note, not an error
(pyomeca's test file announces 652 frames and holds 93 complete rows); a cut-off last row is an
error.
"""

from __future__ import annotations

from pathlib import Path

from trajbench.errors import InputError

from .textrows import data_rows, parse_xyz_rows, read_lines, split_line
from .trajectories import MarkerTrajectories, length_scale, strip_subjects

_REQUIRED_KEYS = ("DataRate", "NumMarkers", "Units")
"""Header keys the reader needs."""

_NAMES_LINE = 3
"""0-based index of the ``Frame#  Time  marker ...`` line."""


def read_trc(path: str | Path) -> MarkerTrajectories:
    """Read a TRC file.

    Args:
        path: the ``.trc`` file.

    Returns:
        Positions [m], shape (N, M, 3); rate and units from the header.

    Raises:
        InputError: for a missing header key, a bad rate or unit, a marker count that does not
            match the names, and every row error of
            :func:`~trajbench.data.markers.textrows.parse_xyz_rows`.
    """
    path = Path(path)
    source = str(path)
    lines, ends = read_lines(path)
    if not lines or not lines[0].startswith("PathFileType"):
        raise InputError(
            "not a TRC file: the first line must start with 'PathFileType'",
            source=source,
            field="header",
        )
    delimiter = "\t" if "\t" in lines[0] else ","
    if len(lines) < _NAMES_LINE + 2:
        raise InputError(
            "truncated header: a TRC file has 5 header lines before the data",
            source=source,
            field="header",
        )
    keys = [k.strip() for k in split_line(lines[1], delimiter)]
    values = [v.strip() for v in split_line(lines[2], delimiter)]
    header = dict(zip(keys, values, strict=False))
    missing = [k for k in _REQUIRED_KEYS if not header.get(k)]
    if missing:
        raise InputError(
            f"header lines 2-3 lack {missing}; a TRC header names {list(_REQUIRED_KEYS)} "
            f"(found {[k for k in keys if k]})",
            source=source,
            field="header",
        )
    try:
        rate = float(header["DataRate"])
        n_markers = int(header["NumMarkers"])
    except ValueError:
        raise InputError(
            f"DataRate {header['DataRate']!r} and NumMarkers {header['NumMarkers']!r} must be "
            "numbers",
            source=source,
            field="header",
        ) from None
    scale = length_scale(header["Units"], source=source, field="Units")
    name_cells = split_line(lines[_NAMES_LINE], delimiter)
    labels = [c.strip() for c in name_cells[2:] if c.strip()]
    if len(labels) != n_markers:
        raise InputError(
            f"NumMarkers is {n_markers} but line {_NAMES_LINE + 1} names {len(labels)} markers",
            source=source,
            field="NumMarkers",
            value=n_markers,
        )
    rows = data_rows(lines, _NAMES_LINE + 2)
    names, subject = strip_subjects(labels, source=source)
    frames, xyz = parse_xyz_rows(
        rows, names, delimiter=delimiter, source=source, ends_with_newline=ends
    )
    notes: list[str] = []
    announced = header.get("NumFrames", "")
    if announced and announced.isdigit() and int(announced) != len(rows):
        notes.append(
            f"{source}: header NumFrames is {announced} but the file holds {len(rows)} rows; "
            "the rows present were read"
        )
    return MarkerTrajectories(
        names,
        xyz * scale,
        rate,
        source,
        first_frame=int(frames[0]),
        subject=subject,
        notes=tuple(notes),
    )
