"""ROS 2 messages as rosbags builds and serializes them: ``trajectory_msgs/JointTrajectory`` from
a plan (the JSON export's document) and ``sensor_msgs/JointState`` from an executed sample.

The bytes are ROS 2's CDR (little-endian, with the 4-byte encapsulation header), as a ROS 2
node and ``rosbag2`` write them; :mod:`trajbench.ros.dds` checks that its DDS types give the
same bytes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from trajbench.ros import require
from trajbench.ros.jtc import RELEASES

JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
"""The plan's message type."""

JOINT_STATE = "sensor_msgs/msg/JointState"
"""An executed sample's message type."""

NANOSECONDS = 1_000_000_000


def typestore(release: str) -> Any:
    """The rosbags type store of a ROS 2 release (``humble``, ``jazzy``).

    Raises:
        MissingDependencyError: rosbags is not installed.
    """
    typesys = require("rosbags.typesys", "ROS 2 messages")
    if release not in RELEASES:  # checked by the callers; a guard for Python use
        raise ValueError(f"unknown ROS 2 release {release!r}")
    return typesys.get_typestore(getattr(typesys.Stores, f"ROS2_{release.upper()}"))


def _time(store: Any, ns: int, kind: str) -> Any:
    cls = store.types[f"builtin_interfaces/msg/{kind}"]
    return cls(sec=int(ns // NANOSECONDS), nanosec=int(ns % NANOSECONDS))


def _floats(values: Sequence[float]) -> NDArray[np.float64]:
    return np.asarray(values, dtype=np.float64).reshape(-1)


def joint_trajectory(document: Mapping[str, Any], store: Any) -> Any:
    """A ``JointTrajectory`` message of a JSON export document.

    Args:
        document: ``header``, ``joint_names`` and ``points``, as
            :func:`trajbench.export.joint_trajectory` makes them (SI units).
        store: a type store (:func:`typestore`).
    """
    header = store.types["std_msgs/msg/Header"]
    point = store.types["trajectory_msgs/msg/JointTrajectoryPoint"]
    stamp = document["header"]["stamp"]
    points = [
        point(positions=_floats(p["positions"]), velocities=_floats(p["velocities"]),
              accelerations=_floats(p["accelerations"]), effort=_floats(p["effort"]),
              time_from_start=_time(store, p["time_from_start"]["sec"] * NANOSECONDS
                                    + p["time_from_start"]["nanosec"], "Duration"))
        for p in document["points"]
    ]  # fmt: skip
    stamp_ns = int(stamp["sec"]) * NANOSECONDS + int(stamp["nanosec"])
    return store.types[JOINT_TRAJECTORY](
        header=header(stamp=_time(store, stamp_ns, "Time"),
                      frame_id=str(document["header"]["frame_id"])),
        joint_names=list(document["joint_names"]),
        points=points,
    )  # fmt: skip


def joint_state(stamp_ns: int, names: Sequence[str], position: Sequence[float],
                velocity: Sequence[float], effort: Sequence[float], store: Any) -> Any:  # fmt: skip
    """A ``JointState`` message.

    Args:
        stamp_ns: the sample's time [ns since the epoch].
        names: the joints.
        position: joint angles [rad], shape (J,).
        velocity: joint velocities [rad/s], shape (J,) or (0,).
        effort: joint torques [N m], shape (J,) or (0,).
        store: a type store (:func:`typestore`).
    """
    header = store.types["std_msgs/msg/Header"]
    return store.types[JOINT_STATE](
        header=header(stamp=_time(store, stamp_ns, "Time"), frame_id=""),
        name=list(names),
        position=_floats(position),
        velocity=_floats(velocity),
        effort=_floats(effort),
    )


def serialize(message: Any, store: Any) -> bytes:
    """A message's ROS 2 CDR bytes."""
    return bytes(store.serialize_cdr(message, message.__msgtype__))
