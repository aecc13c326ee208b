"""Reader of C3D files through ezc3d (``pip install trajbench[markers]``).

Only the 3D points are used; analog channels (force plates, EMG) are ignored. ezc3d marks a
point whose residual is negative (not reconstructed) as NaN; an exact ``0, 0, 0`` is a gap too.

ezc3d reads a cut-off file without complaint: it shortens the frame count to what it finds
(measured with ezc3d 1.7.2). The reader therefore checks the file's size against the frame
count of the 512-byte header, which ezc3d does not rewrite on disk, and reports a truncated
file as an error.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np

from trajbench.errors import InputError, MissingDependencyError

from .trajectories import MarkerTrajectories, length_scale, strip_subjects

BLOCK = 512
"""Bytes in a C3D block."""

_INTEL, _DEC, _MIPS = 84, 85, 86
"""Processor types in the parameter section (byte 4): they fix the byte order."""


def _ezc3d() -> Any:
    try:
        import ezc3d
    except ImportError:
        raise MissingDependencyError(
            "reading C3D files needs ezc3d: pip install 'trajbench[markers]'"
        ) from None
    return ezc3d


def _header_frames(path: Path) -> tuple[int, int, int, int, int]:
    """First frame, last frame, points, analog samples per frame and data block, from disk."""
    raw = path.read_bytes()[: 2 * BLOCK + 4]
    if len(raw) < BLOCK + 4:
        raise InputError(
            f"truncated C3D: {len(raw)} bytes, shorter than the 512-byte header",
            source=str(path),
            field="header",
        )
    param_block = raw[0]
    proc_at = (param_block - 1) * BLOCK + 3
    processor = raw[proc_at] if 0 <= proc_at < len(raw) else _INTEL
    order = ">" if processor == _MIPS else "<"
    n_points, n_analog, first, last = struct.unpack(order + "4H", raw[2:10])
    data_block = struct.unpack(order + "H", raw[16:18])[0]
    return first, last, n_points, n_analog, data_block


def _check_size(path: Path, scale: float) -> None:
    """Raise when the file is shorter than its header's frame count needs."""
    first, last, n_points, n_analog, data_block = _header_frames(path)
    n_frames = last - first + 1
    word = 4 if scale < 0 else 2
    frame_bytes = (4 * n_points + n_analog) * word
    needed = (data_block - 1) * BLOCK + n_frames * frame_bytes
    size = path.stat().st_size
    if n_frames > 0 and size < needed:
        complete = max((size - (data_block - 1) * BLOCK) // max(frame_bytes, 1), 0)
        raise InputError(
            f"truncated C3D: the header announces {n_frames} frames (needing {needed} bytes) "
            f"but the file has {size} bytes, {complete} complete frames; re-export the trial",
            source=str(path),
            field="frames",
            value=int(complete),
        )


def _param(params: dict, group: str, name: str, source: str) -> Any:
    try:
        return params[group][name]["value"]
    except KeyError:
        raise InputError(
            f"C3D parameter {group}:{name} is missing", source=source, field=f"{group}:{name}"
        ) from None


def read_c3d(path: str | Path) -> MarkerTrajectories:
    """Read the 3D points of a C3D file.

    Args:
        path: the ``.c3d`` file.

    Returns:
        Positions [m], shape (N, M, 3); rate from ``POINT:RATE``, unit from ``POINT:UNITS``,
        labels from ``POINT:LABELS`` (and ``LABELS2``...).

    Raises:
        InputError: for a missing, unreadable or truncated file, or missing point parameters.
        MissingDependencyError: when ezc3d is not installed.
    """
    path = Path(path)
    source = str(path)
    if not path.is_file():
        raise InputError("file not found", source=source)
    ezc3d = _ezc3d()
    try:
        c3d = ezc3d.c3d(source)
    except (RuntimeError, OSError, ValueError) as exc:
        raise InputError(
            f"not a readable C3D file (ezc3d: {exc}); the file may be truncated or corrupt",
            source=source,
            field="header",
        ) from None
    params = c3d["parameters"]
    scale_value = float(np.ravel(_param(params, "POINT", "SCALE", source))[0])
    _check_size(path, scale_value)
    rate = float(np.ravel(_param(params, "POINT", "RATE", source))[0])
    units = _param(params, "POINT", "UNITS", source)
    unit = units[0] if isinstance(units, list) and units else str(units)
    scale = length_scale(unit, source=source, field="POINT:UNITS")
    labels: list[str] = list(_param(params, "POINT", "LABELS", source))
    k = 2
    while f"LABELS{k}" in params["POINT"]:
        labels.extend(params["POINT"][f"LABELS{k}"]["value"])
        k += 1
    points = np.asarray(c3d["data"]["points"], dtype=float)  # (4, M, N)
    labels = labels[: points.shape[1]]
    if len(labels) != points.shape[1]:
        raise InputError(
            f"{points.shape[1]} points but {len(labels)} labels in POINT:LABELS",
            source=source,
            field="POINT:LABELS",
        )
    names, subject = strip_subjects(labels, source=source)
    xyz = np.transpose(points[:3], (2, 1, 0)).copy()
    xyz[np.all(xyz == 0.0, axis=2)] = np.nan
    first = int(c3d["header"]["points"]["first_frame"]) + 1
    notes = []
    n_analogs = int(c3d["header"]["analogs"]["size"])
    if n_analogs:
        notes.append(f"{source}: {n_analogs} analog channels ignored")
    return MarkerTrajectories(
        names, xyz * scale, rate, source, first_frame=first, subject=subject, notes=tuple(notes)
    )
