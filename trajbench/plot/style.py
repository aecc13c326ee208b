"""One fixed colour, line style and marker per planner, the same in every report and figure.

Colours come from one colour-blind-safe palette (:data:`PALETTE`: the Okabe-Ito colours and
Paul Tol's muted ones, chosen so that every two stay apart under normal vision and simulated
protanopia, deuteranopia and tritanopia; ``tests/report/test_plot.py`` measures it). Each
built-in planner has its own slot (:data:`BUILTIN_SLOTS`); any other label (a plug-in planner, a
``ppo[ABLATION]`` variant) gets one of the spare slots, chosen by its name's CRC-32, so that it
keeps its colour from one report to the next whatever else was run, and is never a shade of a
built-in planner's colour. Within one figure, :func:`planner_styles` gives every label a colour
of its own: a label whose hashed slot is taken moves to the next free slot (spare slots first,
then the slots of built-in planners absent from the figure), in a fixed order. The recorded
motion and the keypoints are drawn in black.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterable
from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import Any

import matplotlib as mpl


@dataclass(frozen=True)
class PlannerStyle:
    """How a planner is drawn.

    Attributes:
        color: a matplotlib colour (``#rrggbb``).
        linestyle: a matplotlib line style (``-``, ``--``, ``-.``, ``:``).
        marker: the marker of its points in point plots.
    """

    color: str
    linestyle: str = "-"
    marker: str = "o"


PALETTE: tuple[tuple[str, str], ...] = (
    ("blue", "#0072B2"),  # Okabe-Ito
    ("sky blue", "#56B4E9"),  # Okabe-Ito
    ("indigo", "#332288"),  # Tol muted
    ("bluish green", "#009E73"),  # Okabe-Ito
    ("reddish purple", "#CC79A7"),  # Okabe-Ito
    ("orange", "#E69F00"),  # Okabe-Ito
    ("wine", "#882255"),  # Tol muted
    ("olive", "#999933"),  # Tol muted
    ("rose", "#EE6677"),  # Tol bright
    ("sand", "#DDCC77"),  # Tol muted
    ("green", "#117733"),  # Tol muted
    ("vermillion", "#D55E00"),  # Okabe-Ito
)
"""The colour-blind-safe palette (name, ``#rrggbb``), in slot order."""

COLORS: tuple[str, ...] = tuple(hex_ for _name, hex_ in PALETTE)
"""The palette's colours, in slot order."""

BUILTIN_SLOTS: dict[str, tuple[int, str, str]] = {
    "quintic": (0, "-", "o"),
    "quintic-rest": (1, "--", "v"),
    "quintic-c4": (2, "-.", "<"),
    "spline": (3, "-", "s"),
    "casadi-minjerk": (4, "-.", "^"),
    "ruckig": (5, "--", "P"),
    "toppra": (6, ":", "X"),
    "bspline-pso": (7, "-.", "h"),
    "ppo": (8, "-", "D"),
}
"""Per built-in planner: its palette slot, line style and marker."""

SPARE_SLOTS: tuple[int, ...] = tuple(
    i for i in range(len(PALETTE)) if i not in {s for s, _l, _m in BUILTIN_SLOTS.values()}
)
"""The slots no built-in planner holds: where any other label's colour comes from."""

PLANNER_STYLES: dict[str, PlannerStyle] = {
    label: PlannerStyle(COLORS[slot], line, marker)
    for label, (slot, line, marker) in BUILTIN_SLOTS.items()
}
"""The style of every built-in planner."""

RECORDED_STYLE = PlannerStyle("#000000", "--", "")
"""The recorded (original) motion."""

KEYPOINT_STYLE = PlannerStyle("#000000", "", "o")
"""The keypoints."""

_OTHER_LINES: tuple[str, ...] = ("-", "--", "-.", ":")
_OTHER_MARKERS: tuple[str, ...] = ("o", "s", "^", "v", "D", "P", "X", "h", "*", "p")


def _hash(label: str) -> int:
    return zlib.crc32(label.encode("utf-8"))


def _other_style(label: str, slot: int) -> PlannerStyle:
    h = _hash(label)
    return PlannerStyle(
        COLORS[slot],
        _OTHER_LINES[(h // 7) % len(_OTHER_LINES)],
        _OTHER_MARKERS[(h // 31) % len(_OTHER_MARKERS)],
    )


def planner_style(label: str) -> PlannerStyle:
    """The style of a planner label on its own: a built-in planner's entry, else a spare slot
    fixed by the label's CRC-32 (with a line style and marker fixed by it too)."""
    if label in PLANNER_STYLES:
        return PLANNER_STYLES[label]
    return _other_style(label, SPARE_SLOTS[_hash(label) % len(SPARE_SLOTS)])


def planner_styles(labels: Iterable[str]) -> dict[str, PlannerStyle]:
    """The styles of the labels of one figure, every label with a colour of its own while the
    palette lasts.

    Built-in planners keep their slots. The other labels, in the order of their CRC-32 (then
    their name), take their own :func:`planner_style` slot when it is free, else the next free
    one: the spare slots first, then the slots of built-in planners not among ``labels``. Past
    :data:`PALETTE`'s size colours repeat (the line style and marker still tell labels apart).

    Args:
        labels: the figure's labels (any order, repeats ignored).

    Returns:
        Per label, its style, in the order given.
    """
    ordered = list(dict.fromkeys(labels))
    out = {label: PLANNER_STYLES[label] for label in ordered if label in PLANNER_STYLES}
    taken = {BUILTIN_SLOTS[label][0] for label in out}
    free = [*SPARE_SLOTS, *(s for s, _l, _m in BUILTIN_SLOTS.values() if s not in taken)]
    for label in sorted((lab for lab in ordered if lab not in out), key=lambda x: (_hash(x), x)):
        own = SPARE_SLOTS[_hash(label) % len(SPARE_SLOTS)]
        start = free.index(own) if own in free else 0
        slot = free.pop(start) if free else own
        out[label] = _other_style(label, slot)
    return {label: out[label] for label in ordered}


FONT_SIZE = 10.0
"""Base font size [pt] of every figure (about 14 px at the report's 100 dpi)."""

FIGURE_RC: dict[Any, Any] = {
    "font.size": FONT_SIZE,
    "axes.titlesize": FONT_SIZE + 0.5,
    "axes.titley": 1.0,
    "axes.labelsize": FONT_SIZE,
    "xtick.labelsize": FONT_SIZE - 1,
    "ytick.labelsize": FONT_SIZE - 1,
    "legend.fontsize": FONT_SIZE,
    "axes.formatter.limits": (-3, 4),
    "axes.formatter.use_mathtext": False,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "svg.fonttype": "none",
    "svg.hashsalt": "trajbench",
    "pdf.fonttype": 42,
}
"""matplotlib settings of every figure: readable sizes, scientific notation outside 1e-3..1e4
(as plain text, :mod:`trajbench.plot.ticks`: no mathtext), text kept as text in SVG and PDF;
panel titles at a fixed height above the panel (``axes.titley``; matplotlib would otherwise
search, at every draw, for tick labels above the panel to clear)."""


def figure_context() -> AbstractContextManager[None]:
    """A context in which figures get :data:`FIGURE_RC`."""
    context: AbstractContextManager[None] = mpl.rc_context(FIGURE_RC)
    return context
