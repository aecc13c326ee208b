"""``trajbench export --format mcap``: an experiment's plans and executed motions as a rosbag2
(MCAP storage) that ROS 2 tools, Foxglove and PlotJuggler open without a ROS install here.

One ``trajectory_msgs/JointTrajectory`` per stored plan on :func:`~trajbench.ros.topics.plan_topic`
(the JSON export's message, value for value), logged at the experiment's start; and for every
executed motion stored for that run (``mujoco``, ``mujoco-servo``, ``link``, ``ros2``) one
``sensor_msgs/JointState`` per sample at the replay's rate on
:func:`~trajbench.ros.topics.state_topic`: positions [rad], velocities [rad/s] (the one
finite-difference rule of every metric), efforts [N m] where the execution stored its drive
torques. ``metadata.yaml``'s ``custom_data`` (also inside the MCAP file's ``rosbag2`` metadata
record) holds ``trajbench``: a JSON document with the experiment's provenance, config and limits,
the units, each plan's typed planner settings with their units, and the controller check.
"""

from __future__ import annotations

import datetime as dt_
import json
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from trajbench.derivatives import finite_differences
from trajbench.errors import InputError
from trajbench.export import ExportedPlan, joint_trajectory, stored_plans
from trajbench.ros import require
from trajbench.ros.jtc import Controller, TrajectoryRefused, Violation, check
from trajbench.ros.messages import JOINT_STATE, JOINT_TRAJECTORY, joint_state, serialize, typestore
from trajbench.ros.messages import joint_trajectory as trajectory_message
from trajbench.ros.topics import plan_topic, state_topic
from trajbench.store import ResultsStore, to_json
from trajbench.types import JOINT_NAMES

BAG_VERSION = 9
"""The rosbag2 metadata version written (rosbags writes 8 or 9; 9 is Jazzy's)."""

METADATA_KEY = "trajbench"
"""The ``custom_data`` key of the metadata document."""

UNITS = {"time": "s", "position": "rad", "velocity": "rad/s", "acceleration": "rad/s^2",
         "effort": "N m", "stamp": "ns since the epoch (UTC)"}  # fmt: skip
"""The units of the bag's values."""

TORQUE_SERIES = "torque"
"""The stored series of an execution that fills ``JointState.effort``."""


@dataclass(frozen=True)
class CheckedPlan:
    """A plan with its JointTrajectory document and the controller rules it breaks.

    Attributes:
        plan: the stored plan.
        document: its JointTrajectory (:func:`trajbench.export.joint_trajectory`).
        violations: the rules it breaks (empty: the controller accepts it).
    """

    plan: ExportedPlan
    document: dict[str, Any]
    violations: tuple[Violation, ...]

    @property
    def label(self) -> str:
        """``TRIAL PLANNER seed S (run N)``, for messages."""
        p = self.plan
        return f"{p.trial} {p.planner} seed {p.seed} (run {p.run_id})"


@dataclass(frozen=True)
class BagSummary:
    """What an MCAP export wrote.

    Attributes:
        path: the bag folder.
        files: the files in it (``metadata.yaml`` and the MCAP file).
        plans: the plans written, with their check.
        states: number of JointState messages written.
        controller: the controller configuration checked.
    """

    path: Path
    files: tuple[Path, ...]
    plans: tuple[CheckedPlan, ...]
    states: int
    controller: Controller

    @property
    def refused(self) -> list[CheckedPlan]:
        """The plans the controller would refuse."""
        return [c for c in self.plans if c.violations]


def checked_plans(store: ResultsStore, experiment_id: int,
                  controller: Controller) -> list[CheckedPlan]:  # fmt: skip
    """Every stored plan of an experiment with its JointTrajectory and the rules it breaks."""
    out = []
    for plan in stored_plans(store, experiment_id):
        document = joint_trajectory(plan)
        out.append(CheckedPlan(plan, document, tuple(check(document, controller))))
    return out


def describe_violations(
    plans: list[CheckedPlan], controller: Controller, limit: int = 10
) -> list[str]:
    """One line per refused plan (at most ``limit``, then a count), naming the plan and rules."""
    refused = [c for c in plans if c.violations]
    lines = [f"{c.label}: " + "; ".join(f"{v.rule}: {v.detail}" for v in c.violations)
             for c in refused[:limit]]  # fmt: skip
    if len(refused) > limit:
        lines.append(f"... and {len(refused) - limit} more")
    if refused:
        lines.append(f"{len(refused)} of {len(plans)} plans would be refused by a "
                     f"{controller.describe()}")  # fmt: skip
    return lines


def refuse_if_invalid(plans: list[CheckedPlan], controller: Controller) -> None:
    """Raise when any plan breaks a rule (the export's ``--ros-check refuse``).

    Raises:
        TrajectoryRefused: naming the first plan and its rules, and the count.
    """
    refused = [c for c in plans if c.violations]
    if refused:
        first = refused[0]
        rules = "; ".join(f"{v.rule}: {v.detail}" for v in first.violations)
        raise TrajectoryRefused(f"{len(refused)} of {len(plans)} plans would be refused by a "
                                f"{controller.describe()}; first {first.label}: {rules}; "
                                "nothing written")  # fmt: skip


def _start_ns(created_utc: str) -> int:
    """An experiment's ISO start time as ns since the epoch (the bag's first stamp)."""
    when = dt_.datetime.fromisoformat(created_utc)
    if when.tzinfo is None:
        when = when.replace(tzinfo=dt_.UTC)
    return round(when.timestamp()) * 1_000_000_000


def executed_sources(store: ResultsStore, experiment_id: int) -> dict[int, list[str]]:
    """Run id -> the sources of its stored executed motions (metrics of a source other than
    ``plan``), in the order they appear."""
    df = store.metrics(experiment_id, source=None)
    out: dict[int, list[str]] = {}
    for run_id, source in zip(df["run_id"], df["source"], strict=True):
        if source != "plan" and source not in out.setdefault(int(run_id), []):
            out[int(run_id)].append(str(source))
    return out


def _settings(store: ResultsStore, run_id: int) -> dict[str, Any] | None:
    """A run's typed settings as ``{name: {value, unit}}`` (None: not readable here)."""
    settings = store.run_settings(run_id)
    if settings is None:
        return None
    units = {row["name"]: row["unit"] for row in settings.describe()}
    return {k: {"value": v, "unit": units.get(k, "")} for k, v in settings.to_dict().items()}


def _effort(store: ResultsStore, run_id: int, source: str, n: int) -> np.ndarray | None:
    """The drive torques [N m] of an execution, shape (n, 4), or None when not stored."""
    series = store.series(run_id, source)
    columns = [series.get((TORQUE_SERIES, str(j + 1))) for j in range(len(JOINT_NAMES))]
    if any(c is None or len(c[1]) != n for c in columns):
        return None
    return np.column_stack([c[1] for c in columns if c is not None])


def export_mcap(
    store: ResultsStore,
    experiment_id: int,
    out: str | Path,
    controller: Controller,
    *,
    refuse: bool = False,
    warn: Callable[[str], None] | None = None,
) -> BagSummary:
    """Write an experiment's plans and executed motions as a rosbag2 with MCAP storage.

    Args:
        store: the open results database.
        experiment_id: the experiment.
        out: the bag folder to create (it must not exist); written beside it first and
            renamed into place, so a failed export leaves nothing.
        controller: the JointTrajectoryController whose rules every plan is checked against.
        refuse: write nothing when any plan breaks a rule.
        warn: called with each line of the check's report (None: not reported).

    Returns:
        What was written.

    Raises:
        InputError: ``out`` exists.
        TrajectoryRefused: with ``refuse``, a plan the controller would refuse.
        MissingDependencyError: rosbags is not installed.
    """
    rosbag2 = require("rosbags.rosbag2", "export --format mcap")
    path = Path(out)
    if path.exists() or path.is_symlink():
        raise InputError("exists: a bag is written into a new folder; remove it or give another "
                         "--out", source=str(path), field="out")  # fmt: skip
    if not path.parent.is_dir():
        raise InputError(f"the folder {path.parent} does not exist", source=str(path), field="out")
    plans = checked_plans(store, experiment_id, controller)
    if refuse:
        refuse_if_invalid(plans, controller)
    if warn is not None:
        for line in describe_violations(plans, controller):
            warn(line)
    experiment = store.experiment(experiment_id)
    config = store.experiment_config(experiment_id)
    limits = store.limits(experiment_id)
    sources = executed_sources(store, experiment_id)
    types = typestore(controller.release)
    t0 = _start_ns(str(experiment["created_utc"]))
    staging = path.with_name(f".{path.name}.tmp")  # the bag is named after its folder
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    tmp = staging / path.name
    meta_plans = []
    states = 0
    try:
        writer = rosbag2.Writer(tmp, version=BAG_VERSION, storage_plugin=rosbag2.StoragePlugin.MCAP)
        with writer:
            for checked in plans:
                plan = checked.plan
                topic = plan_topic(config.dataset, plan.trial, plan.planner, plan.seed)
                connection = writer.add_connection(topic, JOINT_TRAJECTORY, typestore=types)
                message = trajectory_message(checked.document, types)
                writer.write(connection, t0, serialize(message, types))
                executions = []
                for source in sources.get(plan.run_id, []):
                    stored = store.trajectory(plan.run_id, source)
                    if stored is None:
                        continue
                    dt, q = stored
                    s_topic = state_topic(topic, source)
                    s_conn = writer.add_connection(s_topic, JOINT_STATE, typestore=types)
                    qd = finite_differences(q, dt).qd
                    effort = _effort(store, plan.run_id, source, len(q))
                    for k in range(len(q)):
                        stamp = t0 + round(k * dt * 1e9)
                        msg = joint_state(stamp, JOINT_NAMES, q[k], qd[k],
                                          () if effort is None else effort[k], types)  # fmt: skip
                        writer.write(s_conn, stamp, serialize(msg, types))
                    states += len(q)
                    executions.append({"source": source, "topic": s_topic, "rate_hz": 1.0 / dt,
                                       "dt_s": dt, "samples": len(q),
                                       "effort": effort is not None})  # fmt: skip
                meta_plans.append({
                    "topic": topic, "run": plan.run_id, "trial": plan.trial,
                    "planner": plan.planner, "seed": plan.seed, "status": plan.status,
                    "side": plan.side, "samples": len(plan.t),
                    "dt_s": float(plan.t[1] - plan.t[0]) if len(plan.t) > 1 else None,
                    "settings": _settings(store, plan.run_id),
                    "controller_violations": [{"rule": v.rule, "detail": v.detail}
                                              for v in checked.violations],
                    "executed": executions,
                })  # fmt: skip
            document = {
                "experiment": {k: experiment[k] for k in ("id", "name", "created_utc",
                               "finished_utc", "git_commit", "host", "versions")},
                "config": config.to_dict(),
                "limits": limits.to_dict(),
                "units": UNITS,
                "joint_names": list(JOINT_NAMES),
                "task": "trial ids are SUBJECT/TRIAL; the trial id holds the task letter",
                "controller": {"release": controller.release,
                               "allow_nonzero_velocity_at_trajectory_end":
                                   controller.allow_nonzero_velocity_at_trajectory_end},
                "plans": meta_plans,
            }  # fmt: skip
            writer.set_custom_data(METADATA_KEY, to_json(document))
        os.replace(tmp, path)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    files = tuple(sorted(p for p in path.iterdir()))
    return BagSummary(path, files, tuple(plans), states, controller)


def read_metadata(bag: str | Path) -> dict[str, Any]:
    """The ``trajbench`` metadata document of a bag written by :func:`export_mcap`.

    Raises:
        InputError: the folder holds no such document.
    """
    rosbag2 = require("rosbags.rosbag2", "reading a bag")
    with rosbag2.Reader(Path(bag)) as reader:
        data = reader.storage.metadata.custom  # the folder's metadata.yaml
    if not data or METADATA_KEY not in data:
        raise InputError(f"no {METADATA_KEY!r} custom_data", source=str(bag))
    return dict(json.loads(data[METADATA_KEY]))
