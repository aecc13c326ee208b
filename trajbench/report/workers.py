"""The report's costliest figures (the pooled motion figures and the per-subject sheets) drawn
in forked worker processes while the report's process computes its statistics, tables and other
figures.

A worker is forked once the plans are read (it inherits them, and every module, so it imports
and reads nothing), draws its share of the figures, renders each to every format asked for and
sends the files back; the figures come back in report order, byte for byte what the report's own
process renders (each figure's files depend on the figure alone: fixed layout, fixed SVG ids).
Forking needs Linux (``fork`` is unsafe or absent elsewhere) and two CPUs; otherwise, with
``TRAJBENCH_REPORT_WORKERS=0``, or when a worker fails, the figures are drawn in the report's
own process (a worker's failure so shows as that of the serial code, with its traceback).
"""

from __future__ import annotations

import functools
import multiprocessing
import os
import pickle
import sys
import traceback
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection
from types import TracebackType
from typing import Any

from matplotlib.figure import Figure

from trajbench.errors import InputError
from trajbench.report.figures import (
    MOTION_FIGURES,
    FigureImage,
    Motions,
    ReportFigure,
    motion_figure,
    subject_figure,
    subjects_of,
)
from trajbench.report.runset import RunSet

WORKERS_ENV = "TRAJBENCH_REPORT_WORKERS"
"""Environment variable: worker processes that draw the report's figures (0: none)."""

DEFAULT_WORKERS = 2
"""Workers by default (on Linux with at least two CPUs)."""


@dataclass(frozen=True)
class FigureJob:
    """Figures one call draws.

    Attributes:
        cost: its relative cost (the jobs are shared out by it).
        draw: draws its figures.
    """

    cost: float
    draw: Callable[[], Sequence[ReportFigure]]


SHEET_COST = 24.0
"""The cost of a subject's sheet beyond one a planner (16 panels); a pooled figure costs 4 a
planner (a panel a joint): their measured times, roughly, for 3 to 9 planners."""


def motion_jobs(motions: Motions, run_set: RunSet, units: str, baseline: str) -> list[FigureJob]:
    """The pooled motion figures and the per-subject sheets, in report order, as jobs (none
    without a trial in the run set)."""
    if not run_set.trials:
        return []
    n = len(run_set.labels)
    jobs = []
    for spec in MOTION_FIGURES:

        def pooled(spec: tuple[str, str, str, bool] = spec) -> list[ReportFigure]:
            return [motion_figure(motions, run_set, units, baseline, spec)]

        jobs.append(FigureJob(4.0 * n, pooled))
    for subject in subjects_of(motions, run_set):

        def sheet(subject: str = subject) -> list[ReportFigure]:
            drawn = subject_figure(motions, run_set, units, subject)
            return [drawn] if drawn is not None else []

        jobs.append(FigureJob(SHEET_COST + n, sheet))
    return jobs


def figure_workers() -> int:
    """The number of worker processes: :data:`WORKERS_ENV` if set, else
    :data:`DEFAULT_WORKERS` on Linux with two CPUs or more, else 0.

    Raises:
        InputError: :data:`WORKERS_ENV` is not a whole number >= 0.
    """
    text = os.environ.get(WORKERS_ENV, "").strip()
    if text:
        if not text.isdigit():
            raise InputError(f"{WORKERS_ENV}={text!r} is not a whole number >= 0 (0: the report's"
                             " figures drawn in its own process)", field=WORKERS_ENV,
                             value=text)  # fmt: skip
        workers = int(text)
    else:
        workers = DEFAULT_WORKERS if (os.cpu_count() or 1) >= 2 else 0
    return workers if sys.platform == "linux" else 0


def share_out(costs: Sequence[float], n: int) -> list[list[int]]:
    """Job indices per worker, the costliest first to the least loaded (each list in job
    order; empty lists dropped)."""
    shares: list[list[int]] = [[] for _ in range(max(n, 1))]
    loads = [0.0] * len(shares)
    for i in sorted(range(len(costs)), key=lambda i: (-costs[i], i)):
        least = loads.index(min(loads))
        shares[least].append(i)
        loads[least] += costs[i]
    return [sorted(share) for share in shares if share]


def _finished(figures: Sequence[ReportFigure], formats: Sequence[str]) -> list[ReportFigure]:
    return [f.finished(formats) if isinstance(f, FigureImage) else f for f in figures]


def _figure_of(job: FigureJob, fig_id: str) -> Figure | None:
    """The figure ``fig_id`` of a job, drawn again in this process."""
    for fig in job.draw():
        if isinstance(fig, FigureImage) and fig.id == fig_id:
            return fig.figure
    return None


def _redrawable(fig: ReportFigure, job: FigureJob) -> ReportFigure:
    """A worker's figure that can draw itself again here (for a file in another format)."""
    if not isinstance(fig, FigureImage):
        return fig
    return replace(fig, redraw=functools.partial(_figure_of, job, fig.id))


def _work(conn: Connection, jobs: Sequence[FigureJob], formats: Sequence[str]) -> None:
    """A worker's body: draw the jobs, send ``("ok", figures per job)`` or ``("error", text)``."""
    try:
        message: tuple[str, Any] = ("ok", [_finished(job.draw(), formats) for job in jobs])
    except BaseException:  # sent back: the report's process draws them itself
        message = ("error", traceback.format_exc())
    try:
        conn.send_bytes(pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL))
    finally:
        conn.close()


class FigureWork:
    """Figure jobs under way in worker processes (a context manager: leaving it stops any
    worker still running).

    Args:
        jobs: the jobs, in report order.
        formats: the figure files the report writes (rendered by the workers).
        workers: worker processes (0: the jobs are drawn by :meth:`results` in this process).
    """

    def __init__(self, jobs: Sequence[FigureJob], formats: Sequence[str], workers: int) -> None:
        self.jobs = list(jobs)
        self.formats = tuple(formats)
        self.failures: list[str] = []
        self._running: list[tuple[Any, Connection, list[int]]] = []
        if workers <= 0 or not self.jobs:
            return
        context = multiprocessing.get_context("fork")
        for share in share_out([job.cost for job in self.jobs], workers):
            receiver, sender = context.Pipe(duplex=False)
            process = context.Process(
                target=_work,
                daemon=True,
                args=(sender, [self.jobs[i] for i in share], self.formats),
            )
            with warnings.catch_warnings():  # Python >= 3.12 warns of fork with threads (BLAS)
                warnings.simplefilter("ignore", DeprecationWarning)
                process.start()
            sender.close()
            self._running.append((process, receiver, share))

    def results(self) -> list[ReportFigure]:
        """Every job's figures in job order: the workers', else drawn here (a job whose worker
        failed is drawn here again, its error noted in :attr:`failures`)."""
        drawn: dict[int, Sequence[ReportFigure]] = {}
        for process, receiver, share in self._running:
            try:
                status, value = pickle.loads(receiver.recv_bytes())
            except (EOFError, OSError):
                status, value = "error", f"worker {process.pid} ended without its figures"
            receiver.close()
            process.join()
            if status == "ok":
                for i, figures in zip(share, value, strict=True):
                    drawn[i] = [_redrawable(f, self.jobs[i]) for f in figures]
            else:
                self.failures.append(str(value))
        self._running = []
        if self.failures:
            last = self.failures[-1].strip().splitlines()[-1]
            warnings.warn(f"a figure worker failed ({last}); its figures are drawn in the"
                          " report's process", RuntimeWarning, stacklevel=2)  # fmt: skip
        out: list[ReportFigure] = []
        for i, job in enumerate(self.jobs):
            out += drawn[i] if i in drawn else job.draw()
        return out

    def close(self) -> None:
        """Stop any worker still running (the report failed or was interrupted)."""
        for process, receiver, _share in self._running:
            receiver.close()
            if process.is_alive():
                process.terminate()
            process.join()
        self._running = []

    def __enter__(self) -> FigureWork:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
