"""Everything a report shows, gathered once from the results database; ``html.py`` and
``markdown.py`` only lay it out."""

from __future__ import annotations

import datetime as dt_
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from trajbench import __version__
from trajbench.data.adl import DEMO_TASK
from trajbench.errors import InputError
from trajbench.metrics.catalogue import check_units
from trajbench.planners.ppo.settings import PPOSettings
from trajbench.report.claims import (
    TABLE_ROWS,
    ClaimResult,
    check_claims,
    claims_table,
    detail_tables,
    learning_reference,
    reproduction_summary,
    rules_table,
)
from trajbench.report.data import BASELINE_PLANNER, PAPER_PLANNER, ReportData, load_report_data
from trajbench.report.figures import (
    Motions,
    ReportFigure,
    build_figures,
    load_motions,
    reward_curves_by_label,
)
from trajbench.report.formats import DEFAULT_FORMATS
from trajbench.report.runset import RunSet, build_run_set
from trajbench.report.tables import (
    DEFAULT_UNITS,
    SD_METRICS,
    Comparisons,
    Table,
    ablation_table,
    absent_ratios_table,
    compare_planners,
    excluded_table,
    execution_tables,
    failures_table,
    key_value_table,
    paired_table,
    quality_tables,
    runs_table,
    sd_tables,
    table4_table,
)
from trajbench.report.workers import FigureWork, figure_workers, motion_jobs
from trajbench.store import ResultsStore


@dataclass(frozen=True)
class ReportContent:
    """The report's sections.

    Attributes:
        title: the report's title.
        data: the experiment read.
        units: ``deg`` or ``rad``.
        run_set: the planned motion's run set.
        exec_sets: per executed source, its run set.
        comparisons: every planner's paired comparison against the baseline.
        claims: the claims check, per reading (R1, R2, R3) and row of Tables 2/3 ([] when no
            ``ppo`` run exists: no claims check).
        claims_table: the claims check as a table (None without ``ppo`` runs).
        claims_rules: each claim against every variant of the quintic baseline that ran (None
            without ``ppo`` runs).
        claims_detail: per reading, the rows of Tables 2/3 per joint beside the paper's.
        claims_summary: which reading, if any, reproduces the paper, in one paragraph (empty
            without ``ppo`` runs).
        banners: what every verdict must be read with (synthetic data, a training profile
            other than the paper's), one sentence each; empty when none applies.
        runs: runs, OK runs and runs in the comparison per planner.
        sd_tables: Table 2/3 layout, one table per SD metric.
        paired_tables: the paired statistics, one table per SD metric.
        quality: the tracking table and the smoothness and jerk-cost table.
        ablation: Table 4 layout, or None when no ablation ran.
        table4: the paper's Table 4 beside this run's ablation, or None when no ablation ran.
        execution: executed-motion tables (one a validation source).
        excluded: the runs excluded from each run set.
        failures: runs not OK.
        absent_ratios: the jerk-cost ratios that could not be computed, and why.
        provenance: experiment, commit, host, dates.
        versions: package versions.
        config_json: the experiment's config, pretty-printed.
        figures: the figures (absent ones with their reason).
        generated_utc: when the report was written.
    """

    title: str
    data: ReportData
    units: str
    run_set: RunSet
    exec_sets: dict[str, RunSet]
    comparisons: Comparisons
    claims: list[ClaimResult]
    claims_table: Table | None
    claims_rules: Table | None
    claims_detail: list[Table]
    claims_summary: str
    banners: tuple[str, ...]
    runs: Table
    sd_tables: list[Table]
    paired_tables: list[Table]
    quality: list[Table]
    ablation: Table | None
    table4: Table | None
    execution: list[Table]
    excluded: list[Table]
    failures: Table
    absent_ratios: Table
    provenance: Table
    versions: Table
    config_json: str
    figures: list[ReportFigure]
    generated_utc: str


def provenance_table(data: ReportData, generated_utc: str) -> Table:
    """Where the results came from: experiment, commit, host and dates."""
    e = data.experiment
    items = [
        ("experiment", f"{data.experiment_id}: {e['name']}"),
        ("status", str(e["status"])),
        ("started (UTC)", str(e["created_utc"])),
        ("finished (UTC)", str(e["finished_utc"])),
        ("git commit", str(e["git_commit"] or "unknown")),
        ("host", str(e["host"])),
        ("results database", str(data.db_path)),
        ("trials", str(len(data.trials))),
        ("tasks", data.describe_tasks() or "none"),
        ("planned from", data.describe_planned_from() or "none"),
        ("runs", str(len(data.runs))),
        ("report written (UTC)", f"{generated_utc} by trajbench {__version__}"),
    ]
    return key_value_table("Provenance", items, "table-provenance")


SYNTHETIC_BANNER = (
    "Synthetic data: the trials are the bundled demo's generated drinking motions, not"
    " recordings of people; no verdict here is evidence about the paper's method on patients."
)


def is_synthetic(data: ReportData) -> bool:
    """True when the experiment's trials are the bundled synthetic demo's."""
    return any(task == DEMO_TASK or task.startswith("demo/") for task in data.tasks)


def training_profiles(data: ReportData) -> list[str]:
    """The training profiles (``quick``, ``paper``, ``test``) of the experiment's ``ppo``-family
    runs, sorted (empty: none ran)."""
    return sorted({s.training_profile for s in data.runs["settings"] if isinstance(s, PPOSettings)})


def banners(data: ReportData) -> tuple[tuple[str, ...], str]:
    """The banners every verdict must be read with, and their short form for a verdict cell.

    Returns:
        (sentences, short): e.g. the synthetic-data banner and a non-paper training profile's,
        and ``synthetic data; ppo profile quick``; both empty when none applies.
    """
    long: list[str] = []
    short: list[str] = []
    if is_synthetic(data):
        long.append(SYNTHETIC_BANNER)
        short.append("synthetic data")
    other = [p for p in training_profiles(data) if p != "paper"]
    if other:
        names = ", ".join(repr(p) for p in other)
        long.append(
            f"Training profile {names}, not the paper's ('paper', Table 1's budget): the learned"
            f" planners ({PAPER_PLANNER} and its ablation) trained for far fewer steps than the"
            " paper's, so their figures are not the paper's method at full strength."
        )
        short.append(f"{PAPER_PLANNER} profile {'/'.join(other)}")
    return tuple(long), "; ".join(short)


def check_baseline(data: ReportData, baseline: str) -> None:
    """Refuse a baseline that is not a planner of the experiment's main comparison.

    Raises:
        InputError: naming the baseline and the planners that ran.
    """
    if baseline not in data.planners:
        raise InputError(
            f"baseline {baseline!r} did not run in experiment {data.experiment_id}; planners:"
            f" {', '.join(data.planners) or 'none'}",
            field="baseline",
            value=baseline,
        )


def build_content(
    store: ResultsStore,
    experiment_id: int | None = None,
    results_dir: Path | None = None,
    units: str = DEFAULT_UNITS,
    baseline: str = BASELINE_PLANNER,
    formats: Sequence[str] = DEFAULT_FORMATS,
) -> ReportContent:
    """Read an experiment and build every table and figure of its report.

    Args:
        store: the open results database.
        experiment_id: the experiment (default: the newest complete one).
        results_dir: where to look for MuJoCo renders (default: the database's folder).
        units: ``deg`` or ``rad`` for every angle-based value.
        baseline: the planner every other is compared against in the Tables 2/3 layout and
            the paired statistics (the claims check keeps the paper's, ``quintic``).
        formats: the figure files the report writes (the pooled motion figures and subject
            sheets are drawn and rendered to them in worker processes,
            :mod:`trajbench.report.workers`, while the rest is built).

    Raises:
        InputError: no complete experiment with that id, bad units, or a baseline that did
            not run.
    """
    check_units(units)
    data = load_report_data(store, experiment_id)
    if baseline != BASELINE_PLANNER:
        check_baseline(data, baseline)
    run_set = build_run_set(data)
    motions = load_motions(store, data, run_set)
    jobs = motion_jobs(motions, run_set, units, baseline)
    with FigureWork(jobs, formats, figure_workers()) as work:  # drawn meanwhile
        return _content(store, data, run_set, motions, work, results_dir, units, baseline)


def _content(
    store: ResultsStore,
    data: ReportData,
    run_set: RunSet,
    motions: Motions,
    work: FigureWork,
    results_dir: Path | None,
    units: str,
    baseline: str,
) -> ReportContent:
    """:func:`build_content` once the plans are read and their figures under way."""
    generated = dt_.datetime.now(dt_.UTC).isoformat(timespec="seconds")
    exec_sets = {source: build_run_set(data, source=source) for source in data.sources}
    comparisons = compare_planners(run_set, baseline=baseline)
    ppo_runs = data.runs[data.runs["label"] == PAPER_PLANNER]
    family = [build_run_set(data, source=source) for source in data.family_sources]
    has_claims = len(ppo_runs) > 0
    table_rows = (
        check_claims(
            run_set, exec_sets, learning_reference(ppo_runs["settings"]), TABLE_ROWS, family
        )
        if has_claims
        else []
    )
    claims = [r for r in table_rows if r.is_claim]
    notes, caveat = banners(data)
    versions = sorted(data.experiment["versions"].items())
    excluded = [excluded_table(run_set)]
    excluded += [excluded_table(s, f"table-excluded-{src}") for src, s in exec_sets.items()]
    return ReportContent(
        title=f"trajbench report: experiment {data.experiment_id} ({data.experiment['name']})",
        data=data,
        units=units,
        run_set=run_set,
        exec_sets=exec_sets,
        comparisons=comparisons,
        claims=claims,
        claims_table=claims_table(claims, caveat) if has_claims else None,
        claims_rules=rules_table(claims, caveat) if has_claims else None,
        claims_detail=detail_tables(table_rows),
        claims_summary=reproduction_summary(claims, caveat) if has_claims else "",
        banners=notes,
        runs=runs_table(data, run_set),
        sd_tables=sd_tables(comparisons, units),
        paired_tables=[paired_table(comparisons, m) for m in SD_METRICS],
        quality=quality_tables(run_set, units),
        ablation=ablation_table(data, units),
        table4=table4_table(data, reward_curves_by_label(store, data), units)
        if data.ablation_labels
        else None,
        execution=execution_tables(exec_sets, units),
        excluded=excluded,
        failures=failures_table(data),
        absent_ratios=absent_ratios_table(data),
        provenance=provenance_table(data, generated),
        versions=key_value_table("Versions", [(k, str(v)) for k, v in versions], "table-versions"),
        config_json=json.dumps(data.experiment["config"], indent=2, sort_keys=True),
        figures=build_figures(
            store,
            data,
            run_set,
            exec_sets,
            comparisons,
            results_dir or store.path.parent,
            units,
            motions=motions,
            motion_part=work.results(),
        ),
        generated_utc=generated,
    )
