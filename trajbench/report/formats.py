"""The formats of a report's figure files (``--formats``), checked without loading matplotlib, so
that ``trajbench run`` refuses a bad value before it plans anything."""

from __future__ import annotations

from collections.abc import Sequence

from trajbench.errors import InputError

FIGURE_FORMATS: tuple[str, ...] = ("svg", "pdf", "png")
"""The formats a report can write its figures in (those of :data:`trajbench.plot.FORMATS`)."""

DEFAULT_FORMATS: tuple[str, ...] = ("svg",)
"""The figure files a report writes unless asked for others: the SVG the HTML embeds."""


def parse_formats(text: str | Sequence[str], field: str = "formats") -> tuple[str, ...]:
    """Figure formats from ``"svg,pdf,png"`` (or a sequence of names), checked strictly.

    Args:
        text: comma-separated format names, or the names.
        field: the option or argument named in an error.

    Returns:
        The formats in the order given.

    Raises:
        InputError: an empty list, an empty or unknown name, or a name given twice.
    """
    items = [t.strip() for t in text.split(",")] if isinstance(text, str) else list(text)
    valid = ",".join(FIGURE_FORMATS)
    if not items or items == [""]:
        raise InputError(f"no figure format given; valid: {valid} (comma-separated)", field=field)
    seen: list[str] = []
    for item in items:
        if item not in FIGURE_FORMATS:
            raise InputError(
                f"unknown figure format {item!r}; valid: {valid} (comma-separated)",
                field=field,
                value=item,
            )
        if item in seen:
            raise InputError(f"figure format {item!r} given twice", field=field, value=item)
        seen.append(item)
    return tuple(seen)
