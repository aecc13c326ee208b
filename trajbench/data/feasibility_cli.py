"""``trajbench data feasibility``: which trials of each task the robot can do as recorded
(registered in the ``data`` group by trajbench.cli)."""

from __future__ import annotations

import click

from trajbench.cli_support import handle_errors, split_list


@click.command(name="feasibility")
@click.option(
    "--dataset-dir",
    type=click.Path(file_okay=False),
    required=True,
    help="A UE-ADL folder of subject folders (or one subject folder).",
)
@click.option(
    "--tasks",
    default=None,
    help="Comma-separated task ids or names (default: every task; `trajbench list datasets`).",
)
@click.option("--subjects", default=None, help="Comma-separated subject ids (default: all).")
@click.option("--robot", default=None, help="Robot profile TOML (default: the bundled one).")
@click.option("--trials", "list_trials", is_flag=True, help="Also list every trial that does "
              "not fit, with its reason.")  # fmt: skip
@handle_errors
def feasibility(
    dataset_dir: str, tasks: str | None, subjects: str | None, robot: str | None, list_trials: bool
) -> None:
    """Per task: how many trials fit the robot as recorded (mirrored to the affected arm), which
    joint and limit (range, velocity, acceleration, jerk) binds and by how much, and what
    clamping to the range of motion does. Bad input exits with code 2."""
    from pathlib import Path

    from trajbench.errors import InputError
    from trajbench.robot import load_profile

    from .feasibility import (
        dataset_feasibility,
        feasibility_table,
        infeasible_trials,
        resolve_tasks,
    )

    if not Path(dataset_dir).is_dir():
        raise InputError("no such folder", source=dataset_dir, field="dataset-dir")
    wanted = resolve_tasks(split_list(tasks))  # an unknown task is refused before any file is read
    limits = (load_profile(robot) if robot else load_profile()).limits
    results = dataset_feasibility(dataset_dir, limits, tasks=wanted, subjects=split_list(subjects))
    for line in feasibility_table(results):
        click.echo(line)
    if list_trials:
        click.echo("")
        for line in infeasible_trials(results):
            click.echo(line)
