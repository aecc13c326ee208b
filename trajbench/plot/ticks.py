r"""Tick labels as plain Unicode text: no matplotlib mathtext.

matplotlib writes scientific notation and log-axis labels as mathtext (``$\times10^{-3}$``,
``$\mathdefault{10^{2}}$``), and parsing mathtext was the largest single cost of drawing the
report's figures. These formatters give the same labels as plain text, with Unicode
superscripts (``×10⁻³``, ``10²``, ``2×10¹``), which every backend draws like any other text.
"""

from __future__ import annotations

import math
import re

import matplotlib as mpl
from matplotlib.axis import Axis
from matplotlib.figure import Figure
from matplotlib.ticker import Formatter, LogFormatter, LogFormatterMathtext, ScalarFormatter

SUPERSCRIPTS = str.maketrans("0123456789-−+", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻⁻⁺")
"""Digits and signs to their Unicode superscripts."""

MINUS = "\N{MINUS SIGN}"

SCIENTIFIC = re.compile(r"^1e([-\N{MINUS SIGN}]?\d+)")
"""The scale part of matplotlib's plain offset text (``1e−3``)."""


def power_of_ten(exponent: int) -> str:
    """``10`` with the exponent as a Unicode superscript: ``power_of_ten(-3) == "10⁻³"``."""
    return "10" + str(int(exponent)).translate(SUPERSCRIPTS)


class PlainScalarFormatter(ScalarFormatter):
    """matplotlib's :class:`~matplotlib.ticker.ScalarFormatter` (the same ticks, offsets and
    power limits), with its offset text as plain text: ``×10⁻³`` instead of mathtext.

    Create it inside :func:`trajbench.plot.style.figure_context`, which holds the power limits.
    """

    def __init__(self) -> None:
        super().__init__(useMathText=False)

    def get_offset(self) -> str:
        """The scale and offset above the axis (``×10⁻³``, ``×10⁴+1.5``), or ``""``."""
        text = str(super().get_offset())  # without mathtext: "1e−3", "1e4+1.5", "+1.5", ""
        return SCIENTIFIC.sub(lambda m: f"×{power_of_ten(int(_ascii_minus(m.group(1))))}", text)


def _ascii_minus(text: str) -> str:
    return text.replace(MINUS, "-")


def _is_close_to_int(x: float) -> bool:
    return abs(x - round(x)) < 1e-10


class PlainLogFormatter(LogFormatter):
    """Labels of a log axis as plain text: decades ``10²``, other labelled ticks ``2×10¹``, and
    values with an exponent below ``axes.formatter.min_exponent`` as numbers (``0.5``).

    Which ticks are labelled (decades only, or some minor ticks when the axis spans few decades)
    follows matplotlib's :class:`~matplotlib.ticker.LogFormatter`.

    Args:
        base: the axis' base.
        labelOnlyBase: label the decades only.
        minor_thresholds: as :class:`~matplotlib.ticker.LogFormatter`'s.
    """

    def __init__(
        self,
        base: float = 10.0,
        labelOnlyBase: bool = True,  # matplotlib's name
        minor_thresholds: tuple[float, float] | None = None,
    ) -> None:
        super().__init__(base, labelOnlyBase, minor_thresholds)
        self.plain_base = float(base)

    def __call__(self, x: float, pos: int | None = None) -> str:
        """The label of the tick at ``x`` (``""`` for an unlabelled tick)."""
        if x == 0:
            return "0"
        sign = MINUS if x < 0 else ""
        x = abs(x)
        fx = math.log(x) / math.log(self.plain_base)
        decade = _is_close_to_int(fx)
        exponent = round(fx) if decade else math.floor(fx)
        coeff = round(self.plain_base ** (fx - exponent))
        if self.labelOnlyBase and not decade:
            return ""
        sublabels = getattr(self, "_sublabels", None)  # set by LogFormatter.set_locs
        if sublabels is not None and coeff not in sublabels:
            return ""
        base = f"{self.plain_base:g}"
        if abs(fx) < mpl.rcParams["axes.formatter.min_exponent"]:
            return f"{sign}{x:g}"
        if not decade:
            return f"{sign}{coeff:g}×{base}{str(exponent).translate(SUPERSCRIPTS)}"
        return f"{sign}{base}{str(exponent).translate(SUPERSCRIPTS)}"


def _plain(formatter: Formatter) -> Formatter | None:
    """The plain-text stand-in of a matplotlib default formatter, or None to keep it."""
    if type(formatter) is ScalarFormatter:
        return PlainScalarFormatter()
    if isinstance(formatter, LogFormatterMathtext):  # and LogFormatterSciNotation
        return PlainLogFormatter(
            float(getattr(formatter, "_base", 10.0)),
            formatter.labelOnlyBase,
            formatter.minor_thresholds,
        )
    return None


def plain_ticks(fig: Figure) -> Figure:
    """Replace matplotlib's default tick formatters of every axis of a figure by their
    plain-text stand-ins (:class:`PlainScalarFormatter`, :class:`PlainLogFormatter`); formatters
    set on purpose (a % change axis) are kept. Call it inside
    :func:`trajbench.plot.style.figure_context`, once the axes' scales are set.

    Returns:
        The same figure.
    """
    axes: list[Axis] = [axis for ax in fig.axes for axis in (ax.xaxis, ax.yaxis)]
    for axis in axes:
        if (major := _plain(axis.get_major_formatter())) is not None:
            axis.set_major_formatter(major)
        if (minor := _plain(axis.get_minor_formatter())) is not None:
            axis.set_minor_formatter(minor)
    return fig
