"""A simulated robot on a ROS 2 domain: the MuJoCo model behind a JointTrajectoryController's
topic and a joint_state_broadcaster's.

It takes ``trajectory_msgs/JointTrajectory`` on ``/<controller>/joint_trajectory``, refuses one
the controller of its release would refuse (with the rule named on its output, as the controller
logs it), plays an accepted one on the MuJoCo model (the replay of ``trajbench validate``, drives
as set) from ``header.stamp`` (0: now), and publishes ``sensor_msgs/JointState`` on
``/joint_states`` at the plan's rate: one sample per plan sample, stamped ``start + k dt``
(positions [rad], velocities [rad/s] by the one finite-difference rule, drive torques [N m]).
Between motions it publishes the held posture at ``rate``. ``pace="fast"`` publishes a motion's
samples as soon as they are computed instead of at their stamps (tests; the stamps are the same).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from trajbench.derivatives import finite_differences
from trajbench.ros import dds
from trajbench.ros.jtc import Controller, check
from trajbench.types import JOINT_NAMES, Trajectory

UNIFORM_TOLERANCE_NS = 1_000
"""Points closer than this to a uniform grid are taken as uniformly sampled [ns]."""

PACES = ("realtime", "fast")


def plan_of(document: dict[str, Any], controller: Controller) -> Trajectory:
    """The controller's joints' positions of an accepted trajectory on a uniform grid.

    Points on a uniform grid (within :data:`UNIFORM_TOLERANCE_NS`) are taken as they are;
    other timings are interpolated linearly onto the grid of their mean spacing.
    """
    t = np.array([p["time_from_start"]["sec"] * dds.NANOSECONDS + p["time_from_start"]["nanosec"]
                  for p in document["points"]], dtype=np.int64)  # fmt: skip
    order = [document["joint_names"].index(j) for j in controller.joints]
    q = np.array([p["positions"] for p in document["points"]], dtype=float)[:, order]
    steps = np.diff(t)
    dt_ns = round(float(np.mean(steps))) if len(steps) else 10_000_000
    grid = t[0] + dt_ns * np.arange(len(t))
    if np.abs(grid - t).max() > UNIFORM_TOLERANCE_NS:
        grid = np.arange(t[0], t[-1] + 1, dt_ns)
        q = np.column_stack([np.interp(grid, t, q[:, j]) for j in range(q.shape[1])])
    return Trajectory(dt_ns / dds.NANOSECONDS, q)


class SimulatedRobot:
    """The MuJoCo model as a ROS 2 robot with a JointTrajectoryController.

    Args:
        model: the robot model (:class:`~trajbench.validate.mujoco_model.ExoModel`).
        node: the DDS node (:class:`~trajbench.ros.dds.Node`).
        controller: the controller configuration whose rules apply.
        controller_name: the controller's name (its topic is ``/<name>/joint_trajectory``).
        state_topic: the joint-state topic.
        rate_hz: publishing rate between motions [Hz].
        pace: ``realtime`` or ``fast``.
        mode: MuJoCo actuation, ``pneumatic`` or ``servo``.
        log: called with one line per event (received, refused, executed).
    """

    def __init__(self, model: Any, node: dds.Node, controller: Controller, *,
                 controller_name: str = "joint_trajectory_controller",
                 state_topic: str = "/joint_states", rate_hz: float = 100.0,
                 pace: str = "realtime", mode: str = "pneumatic",
                 log: Callable[[str], None] = print) -> None:  # fmt: skip
        from trajbench.validate.mujoco_model import nominal_posture

        self.model = model
        self.controller = controller
        self.period_s = 1.0 / rate_hz
        self.pace = pace
        self.mode = mode
        self.log = log
        ty = dds.types()
        self.trajectories = node.reader(f"/{controller_name}/joint_trajectory", ty.JointTrajectory)
        self.states = node.writer(state_topic, ty.JointState, keep_all=True)
        self.q = np.asarray(nominal_posture(model), dtype=float)
        self.executed = 0
        self.refused = 0
        self._quiet_until_ns = 0
        self._stop = False

    def request_stop(self) -> None:
        """Stop :meth:`serve` after the current period."""
        self._stop = True

    def _publish(self, stamp_ns: int, q: Any, qd: Any, effort: Any) -> None:
        self.states.write(dds.state_sample(stamp_ns, list(JOINT_NAMES), q, qd, effort))

    def serve(self, duration_s: float | None = None) -> None:
        """Take trajectories and publish joint states until stopped or ``duration_s`` [s]."""
        end = None if duration_s is None else time.monotonic() + duration_s
        kind = dds.types().JointTrajectory
        while not self._stop and (end is None or time.monotonic() < end):
            for sample in self.trajectories.take(N=10):
                if isinstance(sample, kind):  # not a sender's disposal notice
                    self.handle(dds.trajectory_document(sample))
            now = time.time_ns()
            if now >= self._quiet_until_ns:
                self._publish(now, self.q, np.zeros(len(self.q)), ())
            time.sleep(self.period_s)

    def handle(self, document: dict[str, Any]) -> bool:
        """Refuse or execute one received trajectory; True when it was executed."""
        from trajbench.validate.replay import replay

        received = time.time_ns()
        violations = check(document, self.controller, now_ns=received)
        if violations:
            self.refused += 1
            for v in violations:
                self.log(f"refused a trajectory of {len(document['points'])} points: "
                         f"{v.rule}: {v.detail}")  # fmt: skip
            return False
        plan = plan_of(document, self.controller)
        stamp = document["header"]["stamp"]
        start = stamp["sec"] * dds.NANOSECONDS + stamp["nanosec"] or received
        start += document["points"][0]["time_from_start"]["sec"] * dds.NANOSECONDS + document[
            "points"][0]["time_from_start"]["nanosec"]  # fmt: skip
        result = replay(plan, self.model, mode=self.mode)
        q = np.asarray(result.executed.q)
        qd = finite_differences(q, plan.dt).qd
        dt_ns = round(plan.dt * dds.NANOSECONDS)
        self._quiet_until_ns = start + dt_ns * len(q)
        self.log(f"executing {len(q)} samples at {1.0 / plan.dt:g} Hz from "
                 f"{start / dds.NANOSECONDS:.3f} ({self.mode})")  # fmt: skip
        for k in range(len(q)):
            stamp_k = start + k * dt_ns
            if self.pace == "realtime":
                time.sleep(max(0.0, (stamp_k - time.time_ns()) / dds.NANOSECONDS))
            self._publish(stamp_k, q[k], qd[k], result.torque[k])
        self.q = q[-1]
        self.executed += 1
        return True
