"""A figure's files: SVG (what the HTML report embeds), PDF and PNG."""

from __future__ import annotations

import io
from pathlib import Path

from matplotlib.figure import Figure

from trajbench.errors import InputError
from trajbench.plot.style import figure_context

PNG_DPI = 100
"""Resolution of a figure's PNG [dots per inch]: a 12-inch figure is 1200 px wide."""

FORMATS: tuple[str, ...] = ("png", "svg", "pdf")
"""The file formats a figure is rendered to."""


def render(fig: Figure, fmt: str) -> bytes:
    """A figure's file in one format (``png``, ``svg`` or ``pdf``).

    Raises:
        InputError: for another format.
    """
    if fmt not in FORMATS:
        raise InputError(f"unknown figure format {fmt!r}; valid: {list(FORMATS)}", field="format")
    buf = io.BytesIO()
    with figure_context():
        fig.savefig(buf, format=fmt, dpi=PNG_DPI, metadata=_metadata(fmt))
    return buf.getvalue()


def fix_layout(fig: Figure) -> Figure:
    """Lay a figure out once (its constrained layout) and keep that layout: the layout engine is
    removed, so that each file rendered afterwards is one draw of the figure, without laying it
    out again (matplotlib otherwise lays out, or with a placeholder engine still pre-draws, at
    every ``savefig``).

    Returns:
        The same figure.
    """
    engine = fig.get_layout_engine()
    if engine is not None:
        with figure_context():
            engine.execute(fig)
        fig.set_layout_engine(None)
    return fig


def _metadata(fmt: str) -> dict[str, str | None]:
    """File metadata without a creation date, so that the same figure gives the same bytes."""
    if fmt == "svg":
        return {"Date": None}
    if fmt == "pdf":
        return {"CreationDate": None}
    return {}


def save(
    fig: Figure, folder: str | Path, stem: str, formats: tuple[str, ...] = FORMATS
) -> list[Path]:
    """Write a figure as ``folder/stem.FORMAT`` for each format; returns the paths."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = out / f"{stem}.{fmt}"
        path.write_bytes(render(fig, fmt))
        paths.append(path)
    return paths
