"""The ROS 2 parts of the commands: ``trajbench export --format mcap`` (and the controller check
of ``--trajectories --format json``), ``trajbench robot ros2`` and ``trajbench robot ros2-sim``.

``trajbench.cli`` calls :func:`export_ros` and registers :data:`COMMANDS` in the ``robot``
group; the ROS packages are imported only when a command runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click
import numpy as np

from trajbench.cli_support import handle_errors
from trajbench.errors import InputError
from trajbench.ros.jtc import Controller

LOOPBACK = "127.0.0.1"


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


def _ros_options(fn: Any) -> Any:
    """The options shared by ``robot ros2`` and ``robot ros2-sim``."""
    options = [
        click.option("--domain-id", type=int, default=0, show_default=True,
                     help="ROS_DOMAIN_ID (0-232)."),
        click.option("--interface", default=LOOPBACK, show_default=True,
                     help="IPv4 address of the one network interface DDS uses."),
        click.option("--controller", "controller_name", default="joint_trajectory_controller",
                     show_default=True, help="JointTrajectoryController name (its topic is "
                     "/NAME/joint_trajectory)."),
        click.option("--joint-states", "state_topic", default="/joint_states",
                     show_default=True, help="JointState topic."),
        click.option("--ros-release", type=click.Choice(["humble", "jazzy"]), default="jazzy",
                     show_default=True, help="The controller's release (its defaults)."),
        click.option("--allow-nonzero-end-velocity", is_flag=True, default=False,
                     help="The controller's allow_nonzero_velocity_at_trajectory_end is true "
                     "(Humble's default)."),
    ]  # fmt: skip
    for option in reversed(options):
        fn = option(fn)
    return fn


def _controller(release: str, allow: bool) -> Controller:
    return Controller.defaults(release, allow_nonzero_end_velocity=True if allow else None)


@click.command(name="ros2")
@click.argument("results", type=click.Path())
@click.option("--run", "run_id", type=int, default=None, help="The run whose plan is sent.")
@click.option("--trial", default=None, help="Or the plan of this trial ...")
@click.option("--planner", default=None, help="... and planner ...")
@click.option("--seed", type=int, default=0, show_default=True, help="... and seed.")
@click.option("--experiment", type=int, default=None, help="Experiment id (default: newest).")
@_ros_options
@click.option("--lead-s", type=float, default=0.5, show_default=True,
              help="The plan starts this long after it is sent [s].")  # fmt: skip
@click.option("--timeout-s", type=float, default=10.0, show_default=True,
              help="Wait this long for the robot, and past the plan's end [s].")  # fmt: skip
@click.option("--record/--no-record", default=True, show_default=True,
              help="Store the joint states as the run's executed reading 'ros2'.")  # fmt: skip
@handle_errors
def ros2(results: str, run_id: int | None, trial: str | None, planner: str | None, seed: int,
         experiment: int | None, domain_id: int, interface: str, controller_name: str,
         state_topic: str, ros_release: str, allow_nonzero_end_velocity: bool, lead_s: float,
         timeout_s: float, record: bool) -> None:  # fmt: skip
    """Send a stored plan as JointTrajectory over ROS 2 (DDS) and record the JointState reply."""
    from trajbench.ros.dds import Node, dds_topic
    from trajbench.ros.robot import (
        SOURCE,
        refuse_if_invalid,
        select_plan,
        send_and_record,
        store_reading,
    )
    from trajbench.store import ResultsStore, results_db

    controller = _controller(ros_release, allow_nonzero_end_velocity)
    dds_topic(state_topic)  # checked before anything is opened
    if not 0.0 <= lead_s <= 60.0 or not 0.0 < timeout_s <= 3600.0:
        raise InputError("--lead-s is 0-60 s and --timeout-s 0-3600 s", field="lead-s",
                         value=(lead_s, timeout_s))  # fmt: skip
    db = results_db(results)
    with ResultsStore(db, must_exist=True, readonly=not record) as store:
        eid = store.complete_experiment(experiment)
        plan = select_plan(store, eid, run=run_id, trial=trial, planner=planner, seed=seed)
        refuse_if_invalid(plan, controller)  # before anything joins the domain
        node = Node(domain_id, interface)
        recording = send_and_record(plan, node, controller, controller_name=controller_name,
                                    state_topic=state_topic, lead_s=lead_s,
                                    timeout_s=timeout_s)  # fmt: skip
        grid = "on the plan's grid" if recording.on_grid else "interpolated onto the plan's grid"
        click.echo(f"ros2: run {plan.run_id} ({plan.trial} {plan.planner} seed {plan.seed}): "
                   f"{len(plan.t)} points sent to /{controller_name}/joint_trajectory; "
                   f"{len(recording.stamps)} joint states {grid} ({recording.received} "
                   "received)")  # fmt: skip
        if record:
            rows = store_reading(store, eid, plan, recording)
            rms = next(r.value for r in rows if r.joint == "all" and r.name == "exec_rms_err")
            click.echo(f"ros2: stored as {SOURCE!r}; tracking RMSE {np.rad2deg(rms):.3f} deg")


@click.command(name="ros2-sim")
@_ros_options
@click.option("--rate", type=float, default=100.0, show_default=True,
              help="Joint-state rate between motions [Hz], 1-1000.")  # fmt: skip
@click.option("--pace", type=click.Choice(["realtime", "fast"]), default="realtime",
              show_default=True, help="Publish a motion's joint states at their stamps, or at "
              "once (same stamps).")  # fmt: skip
@click.option("--mode", type=click.Choice(["pneumatic", "servo"]), default="pneumatic",
              show_default=True, help="MuJoCo actuation.")  # fmt: skip
@click.option("--profile", default="rehab4dof", show_default=True, help="Robot profile.")
@click.option("--patient", type=click.Path(dir_okay=False), default=None,
              help="Patient profile TOML.")  # fmt: skip
@click.option("--duration-s", type=float, default=None, help="Exit after this long [s].")
@handle_errors
def ros2_sim(domain_id: int, interface: str, controller_name: str, state_topic: str,
             ros_release: str, allow_nonzero_end_velocity: bool, rate: float, pace: str,
             mode: str, profile: str, patient: str | None,
             duration_s: float | None) -> None:  # fmt: skip
    """Run the MuJoCo model as a ROS 2 robot: a JointTrajectoryController's topic in, JointState
    out, until Ctrl-C (or SIGTERM)."""
    import contextlib
    import signal
    import sys

    from trajbench.robot import load_profile, resolve_limits
    from trajbench.ros.dds import Node, dds_topic
    from trajbench.ros.sim import SimulatedRobot
    from trajbench.validate.link.service import check_duration
    from trajbench.validate.mujoco_model import ExoModel

    controller = _controller(ros_release, allow_nonzero_end_velocity)
    duration_s = check_duration(duration_s)
    dds_topic(state_topic)
    if not 1.0 <= rate <= 1000.0:
        raise InputError("--rate is 1-1000 Hz", field="rate", value=rate)
    model = ExoModel(profile=load_profile(profile), limits=resolve_limits(profile, patient))
    node = Node(domain_id, interface)

    def log(line: str) -> None:
        click.echo(f"ros2-sim: {line}")
        sys.stdout.flush()

    robot = SimulatedRobot(model, node, controller, controller_name=controller_name,
                           state_topic=state_topic, rate_hz=rate, pace=pace, mode=mode,
                           log=log)  # fmt: skip
    signal.signal(signal.SIGTERM, lambda *_: robot.request_stop())
    log(f"{mode} MuJoCo model on domain {domain_id} ({interface}): /{controller_name}/"
        f"joint_trajectory in, {state_topic} out; {controller.describe()}")  # fmt: skip
    with contextlib.suppress(KeyboardInterrupt):
        robot.serve(duration_s)
    log(f"stopped; {robot.executed} executed, {robot.refused} refused")


COMMANDS = (ros2, ros2_sim)
"""The ``robot`` sub-commands of this module."""
