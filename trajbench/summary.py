"""The summary of a finished experiment, printed by ``trajbench run`` and written as
``summary.md``: per planner, its runs and its mean metrics over the run set, the same numbers as
the report's (:mod:`trajbench.report.runset`: the trials on which every compared planner ran
OK). Labels and units come from the metric catalogue (:mod:`trajbench.metrics.catalogue`).
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass
from pathlib import Path

from trajbench.metrics.catalogue import CATALOGUE, check_units
from trajbench.report.data import JOINTS, OK_STATUS, ReportData, load_report_data
from trajbench.report.runset import RunSet, build_run_set
from trajbench.report.tables import (
    DASH,
    DEFAULT_UNITS,
    JERK_RATIOS,
    Table,
    absent_ratio_counts,
    fmt,
)
from trajbench.store import ResultsStore

MEAN_METRICS: tuple[str, ...] = (
    "rmse_keypoints",
    "jerk_cost",
    "jerk_cost_ratio",
    "jerk_cost_ratio_free_end",
    "sparc",
)
"""Whole-trajectory metrics the summary shows (means over the run set), in column order."""

NOTE_WIDTH = 100
"""Width [characters] the printed notes are wrapped to."""

JERK_SD = "std_jerk"
"""The per-joint metric of the summary's last column."""


@dataclass(frozen=True)
class Summary:
    """The summary of one experiment.

    Attributes:
        experiment_id: the experiment.
        units: ``deg`` or ``rad``.
        run_set: the run set its means are over.
        table: one row a planner.
        failures: one line a planner with runs that are not OK.
        absent_ratios: one line a planner whose runs lack a jerk-cost ratio, with why.
        tasks: the tasks of its trials, ``ue-adl/drinking/v1 (15 trials)``.
        planned_from: which planners saw which data of a trial (the keypoints alone, or also
            recordings), ``quintic, spline: keypoints; promp: keypoints + other-trials``.
    """

    experiment_id: int
    units: str
    run_set: RunSet
    table: Table
    failures: tuple[str, ...]
    absent_ratios: tuple[str, ...] = ()
    tasks: str = ""
    planned_from: str = ""


def _plan_ms(data: ReportData, label: str) -> str:
    times = data.runs.loc[data.runs["label"] == label, "plan_time_s"].dropna().astype(float)
    return DASH if times.empty else f"{1e3 * float(times.median()):.1f}"


def summary_table(data: ReportData, run_set: RunSet, units: str = DEFAULT_UNITS) -> Table:
    """Per planner: runs, OK runs, runs in the comparison, median plan time, the means of
    :data:`MEAN_METRICS` and the jerk SD of J1..J4 over the run set, in ``units``."""
    check_units(units)
    jerk = CATALOGUE[JERK_SD]
    scale_jerk, unit_jerk = jerk.display(units)
    rows = []
    for label in data.planners:
        runs = data.runs[data.runs["label"] == label]
        cells = [label, str(len(runs)), str(int((runs["status"] == OK_STATUS).sum()))]
        cells += [str(run_set.ok_runs(label)), _plan_ms(data, label)]
        for name in MEAN_METRICS:
            mean = run_set.stats(label, name, "all")[0]
            cells.append(fmt(mean * CATALOGUE[name].display(units)[0]))
        cells.append(
            " ".join(fmt(run_set.stats(label, JERK_SD, j)[0] * scale_jerk) for j in JOINTS)
        )
        rows.append(tuple(cells))
    notes = " ".join(CATALOGUE[m].note for m in JERK_RATIOS)
    return Table(
        title=f"Experiment {data.experiment_id}",
        columns=(
            "planner",
            "runs",
            "ok",
            "in the comparison",
            "plan time [ms] (median)",
            *(CATALOGUE[m].labelled(units) for m in MEAN_METRICS),
            f"{jerk.label} J1..J4 [{unit_jerk}]",
        ),
        rows=tuple(rows),
        note=f"Means over the trials of the run set. {run_set.describe()} {notes}",
        id="table-summary",
    )


def summarize(
    db_path: str | Path, experiment_id: int | None = None, units: str = DEFAULT_UNITS
) -> Summary:
    """The summary of a complete experiment, read from its results database.

    Args:
        db_path: the results database.
        experiment_id: the experiment (default: the newest complete one).
        units: ``deg`` or ``rad``.

    Raises:
        InputError: no complete experiment, or bad units.
    """
    with ResultsStore(db_path, must_exist=True) as store:
        data = load_report_data(store, experiment_id)
    run_set = build_run_set(data)
    bad = data.runs[data.runs["status"] != OK_STATUS]
    failures = tuple(
        f"{label}: " + ", ".join(f"{s} x{n}" for s, n in g.groupby("status").size().items())
        for label, g in bad.groupby("label", sort=False)
    )
    absent = tuple(f"{label}: {ratio} {status} x{n} ({reason})"
                   for label, ratio, status, n, reason in absent_ratio_counts(data))  # fmt: skip
    return Summary(data.experiment_id, units, run_set, summary_table(data, run_set, units),
                   failures, absent, data.describe_tasks(),
                   data.describe_planned_from())  # fmt: skip


def text_table(summary: Summary) -> str:
    """A fixed-width table, one line a planner, then the runs not OK and the notes."""
    lines = [f"tasks: {summary.tasks}"] if summary.tasks else []
    lines += [f"planned from: {summary.planned_from}"] if summary.planned_from else []
    lines.append(summary.table.to_text())
    if summary.failures:
        lines += ["", "not ok:", *(f"  {f}" for f in summary.failures)]
    if summary.absent_ratios:
        lines += ["", "jerk-cost ratios not computed (the first run's reason):"]
        lines += [textwrap.shorten(f"  {a}", NOTE_WIDTH, placeholder=" …)")
                  for a in summary.absent_ratios]  # fmt: skip
    lines += ["", textwrap.fill(summary.table.note, NOTE_WIDTH)]
    return "\n".join(lines)


def markdown_summary(summary: Summary, db_path: Path) -> str:
    """A markdown summary for CI logs."""
    out = [f"# trajbench experiment {summary.experiment_id}", "", f"Results: `{db_path}`", ""]
    if summary.tasks:
        out += [f"Tasks: {summary.tasks}", ""]
    if summary.planned_from:
        out += [f"Planned from: {summary.planned_from}", ""]
    out += summary.table.to_markdown().splitlines()[2:]
    if summary.failures:
        out += ["", "Runs not OK: " + "; ".join(summary.failures)]
    if summary.absent_ratios:
        out += ["", "Jerk-cost ratios not computed: " + "; ".join(summary.absent_ratios)]
    return "\n".join(out) + "\n"
