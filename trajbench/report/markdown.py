"""The markdown summary of a report, for CI logs: claims, runs, the Table 2/3 layout with the
paired statistics, tracking and smoothness, the ablation, executed motion and the failures (no
figures)."""

from __future__ import annotations

from trajbench.report.content import ReportContent
from trajbench.report.paper import PAPER_CITATION


def _claims(content: ReportContent) -> list[str]:
    """The claims check's lines, or none when no ``ppo`` run exists."""
    if content.claims_table is None or content.claims_rules is None:
        return []
    return [
        "## Claims check",
        "",
        content.claims_summary,
        "",
        content.claims_table.to_markdown(),
        "",
        content.claims_rules.to_markdown(),
        "",
        *(line for t in content.claims_detail for line in (t.to_markdown(), "")),
    ]


def render_markdown(content: ReportContent) -> str:
    """The report as markdown."""
    data = content.data
    e = data.experiment
    out = [
        f"# {content.title}",
        "",
        f"{len(data.trials)} trials, {len(data.runs)} runs, planners: {', '.join(data.labels)}."
        f" Units: {content.units}.",
        f"Commit `{e['git_commit'] or 'unknown'}`, host {e['host']}, finished"
        f" {e['finished_utc']} UTC. Compared against: {PAPER_CITATION}.",
        "",
        content.run_set.describe(),
        "",
        *(line for b in content.banners for line in (f"> **{b}**", "")),
        *_claims(content),
        "## Runs",
        "",
        content.runs.to_markdown(),
        "",
        "## Standard deviations per joint (paper Tables 2/3)",
    ]
    for table in content.sd_tables:
        out += ["", table.to_markdown()]
    out += ["", "## Paired statistics against the baseline"]
    for table in content.paired_tables:
        out += ["", table.to_markdown()]
    out += ["", "## Tracking, smoothness and jerk cost"]
    for table in content.quality:
        out += ["", table.to_markdown()]
    out += ["", "## Reward ablation (paper Table 4)"]
    if content.ablation is not None:
        out += ["", content.ablation.to_markdown()]
    if content.table4 is not None:
        out += ["", content.table4.to_markdown()]
    for table in content.execution:
        out += ["", table.to_markdown()]
    out += ["", "## Failures and excluded runs", "", content.failures.to_markdown()]
    out += ["", content.absent_ratios.to_markdown()]
    for table in content.excluded:
        out += ["", table.to_markdown()]
    return "\n".join(out) + "\n"
