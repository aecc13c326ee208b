"""The ROS 2 parts of the commands: ``trajbench export --format mcap`` (and the controller check
of ``--trajectories --format json``), ``trajbench robot ros2`` and ``trajbench robot ros2-sim``.

``trajbench.cli`` calls :func:`export_ros` and registers :data:`COMMANDS` in the ``robot``
group; the ROS packages are imported only when a command runs.
"""

from __future__ import annotations

from pathlib import Path

import click

from trajbench.ros.jtc import Controller


def _warn(line: str) -> None:
    click.echo(f"warning: {line}", err=True)


def export_ros(db: Path, fmt: str, experiment: int | None, out: str | None, release: str, *,
               refuse: bool) -> None:  # fmt: skip
    """``export --format mcap``, or ``export --trajectories --format json`` with every plan
    checked against a JointTrajectoryController of ``release``.

    Args:
        db: the results database.
        fmt: ``mcap`` or ``json``.
        experiment: the experiment (None: the newest complete one).
        out: the bag folder (mcap, new) or the trajectories folder (json); None: the default
            beside the database (``rosbag``, ``trajectories``).
        release: ``humble`` or ``jazzy``.
        refuse: write nothing when a plan breaks a rule (exit 1).
    """
    from trajbench.ros.bag import checked_plans, describe_violations, refuse_if_invalid
    from trajbench.store import ResultsStore

    controller = Controller.defaults(release)
    with ResultsStore(db, readonly=True) as store:
        eid = store.complete_experiment(experiment)
        if fmt == "json":
            from trajbench.export import export_trajectories

            folder = Path(out) if out else db.parent / "trajectories"
            plans = checked_plans(store, eid, controller)
            if refuse:
                refuse_if_invalid(plans, controller)
            written = export_trajectories(store, eid, folder, fmt)
            for line in describe_violations(plans, controller):
                _warn(line)
            click.echo(f"wrote {len(written) - 1} plans ({fmt}) and {written[-1]}")
            return
        from trajbench.ros.bag import export_mcap

        bag = Path(out) if out else db.parent / "rosbag"
        summary = export_mcap(store, eid, bag, controller, refuse=refuse, warn=_warn)
    click.echo(f"wrote {len(summary.plans)} plans and {summary.states} joint states "
               f"(rosbag2, MCAP, {release}) to {summary.path}")  # fmt: skip
