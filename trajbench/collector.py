"""Python's cyclic garbage collector paused over work that makes many objects and frees few
cycles: a report (its imports, its tables, its matplotlib figures), or the robot link's
streaming (where a full collection stalled the sender beyond the robot's watchdog).

Each full collection walks every live object, and a report keeps many alive (the modules of
pandas, SciPy and matplotlib; every figure's artists until its files are written), so the
collector's passes cost about a quarter of a report's CPU time while freeing almost nothing
(measured in ``docs/report.md``, "Speed"). Paused, the report's peak memory grew by under 2 %
(a 9-planner demo report: 323 MB against 318 MB). Reference counting still frees every object
without cycles at once; cycles made meanwhile are collected after the pause.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def paused_collector() -> Iterator[None]:
    """Pause the cyclic garbage collector inside the block; restore its state after (nested
    pauses leave it paused until the outermost one ends)."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
