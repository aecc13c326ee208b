"""Reports: HTML and markdown comparison from a results database, and the regression check.

``write_report(db_path, out_dir, experiment_id)`` is the entry point of ``trajbench report`` and of
``trajbench run`` (which writes the report when it ends).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from trajbench.report.formats import DEFAULT_FORMATS


def write_report(
    db_path: str | Path,
    out_dir: str | Path | None = None,
    experiment_id: int | None = None,
    *,
    units: str = "deg",
    formats: str | Sequence[str] = DEFAULT_FORMATS,
    baseline: str = "quintic",
) -> Path:
    """Write ``report.html``, ``report.md`` and the figure files (SVG unless ``formats`` asks
    for others, e.g. ``"svg,pdf,png"``), comparing every planner against ``baseline``; see
    :func:`trajbench.report.writer.write_report`."""
    from trajbench.collector import paused_collector

    with paused_collector():  # over the imports too
        from trajbench.report.writer import write_report as _write  # matplotlib loads now

        return _write(db_path, out_dir, experiment_id, units=units, formats=formats,
                      baseline=baseline)  # fmt: skip


__all__ = ["write_report"]
