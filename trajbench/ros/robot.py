"""``trajbench robot ros2``: send a stored plan to a ROS 2 robot as ``JointTrajectory`` and record
its ``sensor_msgs/JointState`` into the results as the executed reading ``ros2``.

The plan goes to ``/<controller>/joint_trajectory`` (the JointTrajectoryController's topic)
stamped ``now + lead`` so that the robot starts it at a known time; the joint states stamped
from that time to its end (plus half a sample) are the executed motion, taken as they are when
they lie on the plan's grid and otherwise interpolated linearly onto it. Before it is sent the
plan is checked against the controller's rules (:mod:`trajbench.ros.jtc`): one the controller
would refuse is not sent.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from trajbench.errors import InputError, TrajbenchError
from trajbench.export import ExportedPlan, joint_trajectory, stored_plans
from trajbench.ros import dds
from trajbench.ros.jtc import Controller, TrajectoryRefused, check
from trajbench.store import ResultsStore
from trajbench.types import JOINT_NAMES, Trajectory

SOURCE = "ros2"
"""The store's source of a reading recorded over ROS 2."""


@dataclass(frozen=True)
class Recording:
    """The joint states recorded while a plan ran.

    Attributes:
        start_ns: the plan's start [ns since the epoch].
        stamps: every sample's stamp in the window [ns], shape (M,).
        q: joint angles on the plan's grid [rad], shape (N, 4).
        effort: joint torques on the plan's grid [N m], shape (N, 4), or None when the robot
            sent none.
        received: joint-state samples received in all.
        on_grid: True when the samples were the plan's grid (no interpolation).
    """

    start_ns: int
    stamps: NDArray[np.int64]
    q: NDArray[np.float64]
    effort: NDArray[np.float64] | None
    received: int
    on_grid: bool


def select_plan(store: ResultsStore, experiment_id: int, *, run: int | None = None,
                trial: str | None = None, planner: str | None = None,
                seed: int = 0) -> ExportedPlan:  # fmt: skip
    """The stored plan of ``run``, or of (``trial``, ``planner``, ``seed``).

    Raises:
        InputError: no such plan (naming what there is).
    """
    plans = list(stored_plans(store, experiment_id))
    if run is not None:
        found = [p for p in plans if p.run_id == run]
        what = f"run {run}"
    else:
        if trial is None or planner is None:
            raise InputError("name the plan: --run ID, or --trial and --planner", field="run")
        found = [p for p in plans if (p.trial, p.planner, p.seed) == (trial, planner, seed)]
        what = f"{trial} {planner} seed {seed}"
    if not found:
        have = ", ".join(f"{p.run_id} ({p.trial} {p.planner} s{p.seed})" for p in plans[:8])
        raise InputError(f"experiment {experiment_id} has no stored plan of {what}; plans: "
                         f"{have or 'none'}", source=str(store.path), field="run")  # fmt: skip
    return found[0]


def refuse_if_invalid(plan: ExportedPlan, controller: Controller) -> dict[str, Any]:
    """The plan's JointTrajectory document, when the controller would accept it.

    Raises:
        TrajectoryRefused: naming the plan and the rules it breaks.
    """
    document = joint_trajectory(plan)
    violations = check(document, controller)
    if violations:
        rules = "; ".join(f"{v.rule}: {v.detail}" for v in violations)
        raise TrajectoryRefused(f"{plan.trial} {plan.planner} seed {plan.seed} would be refused "
                                f"by a {controller.describe()}: {rules}; not sent")  # fmt: skip
    return document


def send_and_record(plan: ExportedPlan, node: dds.Node, controller: Controller, *,
                    controller_name: str = "joint_trajectory_controller",
                    state_topic: str = "/joint_states", lead_s: float = 0.5,
                    timeout_s: float = 10.0) -> Recording:  # fmt: skip
    """Send one plan and record the joint states of its execution.

    Args:
        plan: the stored plan.
        node: the DDS node.
        controller: the controller whose rules the plan must meet.
        controller_name: the JointTrajectoryController's name.
        state_topic: the joint-state topic.
        lead_s: the plan starts this long after it is sent [s].
        timeout_s: wait this long for the robot to appear, and past the plan's end for its
            last joint states [s].

    Raises:
        TrajectoryRefused: the controller would refuse the plan (it is not sent).
        InputError: nothing on the domain takes the plan or publishes joint states.
        TrajbenchError: the joint states do not cover the plan.
    """
    document = refuse_if_invalid(plan, controller)
    ty = dds.types()
    reader = node.reader(state_topic, ty.JointState, keep_all=True)
    writer = node.writer(f"/{controller_name}/joint_trajectory", ty.JointTrajectory)
    dds.wait_matched(writer, timeout_s, f"/{controller_name}/joint_trajectory")
    dds.wait_matched(reader, timeout_s, state_topic)
    dt = float(plan.t[1] - plan.t[0])
    dt_ns = round(dt * dds.NANOSECONDS)
    n = len(plan.t)
    start = time.time_ns() + round(lead_s * dds.NANOSECONDS)
    end = start + (n - 1) * dt_ns
    document["header"]["stamp"] = {"sec": start // dds.NANOSECONDS,
                                   "nanosec": start % dds.NANOSECONDS}  # fmt: skip
    writer.write(dds.trajectory_sample(document))
    samples: list[tuple[int, list[float], list[float]]] = []
    received = 0
    deadline = end + round(timeout_s * dds.NANOSECONDS)
    last = 0
    while time.time_ns() < deadline and last < end:
        for s in reader.take(N=1000):
            received += 1
            stamp = s.header.stamp.sec * dds.NANOSECONDS + s.header.stamp.nanosec
            order = [list(s.name).index(j) for j in JOINT_NAMES]
            if start - dt_ns // 2 <= stamp <= end + dt_ns // 2:
                effort = [s.effort[i] for i in order] if len(s.effort) == len(s.name) else []
                samples.append((stamp, [s.position[i] for i in order], effort))
                last = max(last, stamp)
        time.sleep(0.005)
    return _on_grid(samples, start, dt_ns, n, received)


def _on_grid(samples: list[tuple[int, list[float], list[float]]], start: int, dt_ns: int, n: int,
             received: int) -> Recording:  # fmt: skip
    """The recorded samples on the plan's grid ``start + k dt`` (k < n)."""
    samples.sort(key=lambda s: s[0])
    stamps = np.array([s[0] for s in samples], dtype=np.int64)
    grid = start + dt_ns * np.arange(n, dtype=np.int64)
    half = dt_ns // 2
    if len(stamps) < 2 or stamps[0] > grid[0] + half or stamps[-1] < grid[-1] - half:
        covered = (stamps[-1] - stamps[0]) / dds.NANOSECONDS if len(stamps) > 1 else 0.0
        raise TrajbenchError(f"the robot's joint states cover {covered:.3f} s of the plan's "
                             f"{(n - 1) * dt_ns / dds.NANOSECONDS:.3f} s ({len(stamps)} samples "
                             f"in the plan's time, {received} received)")  # fmt: skip
    q = np.array([s[1] for s in samples], dtype=float)
    with_effort = all(len(s[2]) == len(JOINT_NAMES) for s in samples)
    effort = np.array([s[2] for s in samples], dtype=float) if with_effort else None
    on_grid = len(stamps) == n and bool(np.all(stamps == grid))
    if not on_grid:
        q = np.column_stack([np.interp(grid, stamps, q[:, j]) for j in range(q.shape[1])])
        if effort is not None:
            effort = np.column_stack([np.interp(grid, stamps, effort[:, j])
                                      for j in range(effort.shape[1])])  # fmt: skip
    return Recording(start, stamps, q, effort, received, on_grid)


def store_reading(store: ResultsStore, experiment_id: int, plan: ExportedPlan,
                  recording: Recording) -> list[Any]:  # fmt: skip
    """Store a recording as the run's executed reading ``ros2``, with the metrics of every
    executed motion (tracking error, SDs, range-of-motion and speed violations, and the torque
    figures when the robot sent efforts; no saturation figure, which JointState does not carry).

    Returns:
        The metric rows stored.
    """
    from trajbench.metrics.catalogue import MetricRow
    from trajbench.robot import load_profile
    from trajbench.validate.mujoco_model import ExoModel
    from trajbench.validate.replay import execution_result

    config = store.experiment_config(experiment_id)
    model = ExoModel(profile=load_profile(config.robot), limits=store.limits(experiment_id))
    dt = float(plan.t[1] - plan.t[0])
    planned = Trajectory(dt, plan.q)
    executed = Trajectory(dt, recording.q)
    effort = recording.effort if recording.effort is not None else np.zeros_like(recording.q)
    from trajbench.derivatives import finite_differences

    vel = finite_differences(recording.q, dt).qd
    result = execution_result(SOURCE, planned, executed, model, dt, 1, vel, effort,
                              np.zeros_like(recording.q, dtype=bool), 0.0, ())  # fmt: skip
    skip = {"saturated_time"} | (set() if recording.effort is not None else
                                 {"peak_torque", "peak_power", "energy"})  # fmt: skip
    rows = [MetricRow(j, n, v) for j, n, v in result.rows()
            if n.removeprefix("exec_") not in skip]  # fmt: skip
    series = [("tracking_error", str(j + 1), dt, result.error[:, j]) for j in range(4)]
    if recording.effort is not None:
        series += [("torque", str(j + 1), dt, recording.effort[:, j]) for j in range(4)]
    store.add_execution(plan.run_id, SOURCE, rows, q=recording.q, dt=dt, series=series)
    return rows
