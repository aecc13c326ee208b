"""The ``trajbench report`` and ``trajbench check`` commands (registered in ``trajbench.cli``)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from trajbench.cli_support import handle_errors, results_arguments, units_option

EXIT_REGRESSION = 1
"""Exit code of ``trajbench check`` when something regressed."""


formats_option = click.option(
    "--formats",
    "formats",
    default="svg",
    show_default=True,
    metavar="svg[,pdf][,png]",
    help="Figure files written in figures/ (comma-separated); the HTML embeds the SVG.",
)
"""The figure files of ``report`` and ``run`` (checked by the command itself, so that a bad value
is one line and exit 2 with nothing written)."""


@click.command(name="report")
@results_arguments
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False),
    default=None,
    help="Folder for report.html, report.md and figures/ (default: the results folder).",
)
@units_option
@formats_option
@click.option(
    "--baseline",
    "baseline",
    default="quintic",
    show_default=True,
    metavar="PLANNER",
    help="The planner every other is compared against (Tables 2/3 layout, paired statistics;"
    " the claims check keeps quintic, the paper's).",
)
@handle_errors
def report_command(
    results: str,
    out_dir: str | None,
    experiment: int | None,
    units: str,
    formats: str,
    baseline: str,
) -> None:
    """Write the HTML report, its markdown summary and the figure files from a results database.

    RESULTS is a results folder or its results.sqlite.
    """
    from trajbench.collector import paused_collector
    from trajbench.metrics.catalogue import check_units
    from trajbench.report.formats import parse_formats

    check_units(units)
    chosen = parse_formats(formats)
    with paused_collector():  # over the imports too
        from trajbench.report.writer import MARKDOWN_NAME, write_report
        from trajbench.store import results_db

        path = write_report(results_db(results), out_dir, experiment, units=units,
                            formats=chosen, baseline=baseline)  # fmt: skip
    click.echo(f"report: {path}")
    click.echo(f"summary: {path.parent / MARKDOWN_NAME}")


@click.command(name="check")
@results_arguments
@click.option(
    "--baseline",
    "baseline",
    type=click.Path(dir_okay=False),
    required=True,
    help="The committed baseline JSON (e.g. reports/baseline/demo.json).",
)
@click.option(
    "--update",
    is_flag=True,
    default=False,
    help="Rewrite the baseline from this experiment instead of checking against it.",
)
@handle_errors
def check_command(results: str, baseline: str, update: bool, experiment: int | None) -> None:
    """Compare each planner's metrics with a baseline; exit 1 when something regressed.

    A regression: a metric worse than the baseline beyond its tolerance, fewer OK runs, or a
    planner or metric that is missing. Improvements are listed and pass.
    """
    from trajbench.report.check import check_results, write_baseline
    from trajbench.store import results_db

    db = results_db(results)
    if update:
        if Path(baseline).is_file():
            click.echo(check_results(db, baseline, experiment).report())
        doc = write_baseline(db, baseline, experiment)
        click.echo(
            f"\nbaseline written: {baseline} (experiment {doc['source']['experiment']},"
            f" {len(doc['planners'])} planners)"
        )
        return
    result = check_results(db, baseline, experiment)
    click.echo(result.report())
    if not result.passed:
        sys.exit(EXIT_REGRESSION)
