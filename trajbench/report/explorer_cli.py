"""``trajbench explore RESULTS``: write the interactive explorer (registered in
``trajbench.cli``)."""

from __future__ import annotations

import click

from trajbench.cli_support import handle_errors, results_arguments


@click.command(name="explore")
@results_arguments
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False),
    default=None,
    help="Folder for explorer.html (default: the results folder).",
)
@handle_errors
def explore_command(results: str, experiment: int | None, out_dir: str | None) -> None:
    """Write explorer.html: one offline page to pick a trial, planners and a joint, overlay the
    plans' angle, velocity, acceleration and jerk, and play them on a stick arm.

    RESULTS is a results folder or its results.sqlite. `trajbench report` writes the same page.
    """
    from trajbench.report.explorer import write_explorer

    path = write_explorer(results, out_dir, experiment)
    click.echo(f"explorer: {path} ({path.stat().st_size / 1e6:.1f} MB)")
