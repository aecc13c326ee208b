"""``trajbench check-planner ID``: the planner contract (:mod:`trajbench.testing`) on one
installed planner, each check's pass or fail printed (registered in ``trajbench.cli``)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from trajbench.cli_support import EXIT_FAILED, handle_errors, planner_opt_option


@click.command(name="check-planner")
@click.argument("planner_id", metavar="ID")
@planner_opt_option("A setting of the planner (repeatable), as in `trajbench run`.",
                    metavar="NAME.KEY=VALUE")  # fmt: skip
@handle_errors
def check_planner_command(planner_id: str, planner_opts: tuple[str, ...]) -> None:
    """Run the planner contract on one registered planner (built in or a plug-in's).

    ID is NAME-vN or NAME. Each check plans synthetic drinking-like keypoints under the default
    robot profile's limits with a fixed seed; exit 1 when a check fails, 2 for an unknown
    planner or a bad setting.
    """
    import trajbench
    from trajbench import registry
    from trajbench.planner_options import parse_planner_options
    from trajbench.testing import CONTRACT_CHECKS, planner_factory, run_check, shadowed_install

    spec = registry.spec(planner_id)
    settings = parse_planner_options(planner_opts, [spec.id]).get(spec.name, {})
    make = planner_factory(spec.id, **settings)
    origin = f"from {spec.distribution}" if spec.distribution else "built in"
    click.echo(f"{spec.id} ({spec.entry_point}, {origin}); trajbench {trajbench.__version__} "
               f"from {Path(trajbench.__file__).parent}")  # fmt: skip
    warning = shadowed_install()
    if warning:
        click.echo(f"warning: {warning}", err=True)
    width = max(len(c.name) for c in CONTRACT_CHECKS)
    failed = 0
    for check in CONTRACT_CHECKS:
        result = run_check(check, make)
        click.echo(f"  {'PASS' if result.passed else 'FAIL'}  {check.name:<{width}}  {check.doc}")
        for problem in result.problems:
            click.echo(f"        - {problem}")
        failed += not result.passed
    passed = len(CONTRACT_CHECKS) - failed
    click.echo(f"{passed} of {len(CONTRACT_CHECKS)} checks passed")
    if failed:
        sys.exit(EXIT_FAILED)
