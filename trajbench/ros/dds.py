"""ROS 2 messages over DDS with cyclonedds and no ROS install: the IDL types as ROS 2 names
them, the QoS ros2_control uses, and a domain confined to one network interface.

ROS 2 (any rmw) maps the topic ``/a/b`` to the DDS topic ``rt/a/b`` and the message
``pkg/msg/Name`` to the DDS type ``pkg::msg::dds_::Name_``, serialized as XCDR1 little-endian
(the bytes rosbags' ROS 2 serializer writes; :func:`to_ros_bytes` is checked against it in the
tests). ros2_control's JointTrajectoryController subscribes to ``/<controller>/joint_trajectory``
and joint_state_broadcaster publishes ``/joint_states``, both with the system-default QoS:
reliable, volatile, keep last. The FollowJointTrajectory action is left out on purpose: its
request carries rmw_cyclonedds's own 16-byte header and its layout differs by release, so only
a ROS 2 node on rmw_cyclonedds could answer it.

The domain binds one interface (default the loopback, 127.0.0.1), with multicast off and the
peers given as unicast addresses on it, so nothing leaves the machine unless another interface is
named.
"""

from __future__ import annotations

import functools
import re
import time
from types import SimpleNamespace
from typing import Any

from trajbench.errors import InputError
from trajbench.ros import require

LOOPBACK = "127.0.0.1"
"""The interface a domain binds by default."""

TRAJECTORY_TYPE = "trajectory_msgs::msg::dds_::JointTrajectory_"
"""The DDS type name of ``trajectory_msgs/msg/JointTrajectory``."""

STATE_TYPE = "sensor_msgs::msg::dds_::JointState_"
"""The DDS type name of ``sensor_msgs/msg/JointState``."""

MAX_PARTICIPANTS = 16
"""Participants per domain on the interface (unicast discovery probes each one's port)."""


def dds_topic(ros_topic: str) -> str:
    """The DDS topic of a ROS 2 topic: ``/joint_states`` -> ``rt/joint_states``.

    Raises:
        InputError: not an absolute ROS 2 topic name.
    """
    if not re.fullmatch(r"(/[A-Za-z_][A-Za-z0-9_]*)+", ros_topic):
        raise InputError("a ROS 2 topic is /TOKEN[/TOKEN...] (letters, digits, underscores; a "
                         "token does not start with a digit)", field="topic",
                         value=ros_topic)  # fmt: skip
    return "rt" + ros_topic


@functools.cache
def types() -> Any:
    """The IDL structs of :mod:`trajbench.ros.idl` (``Time``, ``Duration``, ``Header``,
    ``JointTrajectoryPoint``, ``JointTrajectory``, ``JointState``), imported on first use.

    Raises:
        MissingDependencyError: cyclonedds is not installed.
    """
    require("cyclonedds.idl", "ROS 2 over DDS")
    from trajbench.ros import idl

    return idl


NANOSECONDS = 1_000_000_000


def _stamp(ns: int, cls: Any) -> Any:
    return cls(sec=int(ns // NANOSECONDS), nanosec=int(ns % NANOSECONDS))


def trajectory_sample(document: dict[str, Any]) -> Any:
    """A ``JointTrajectory`` DDS sample of a JSON export document (``header``, ``joint_names``,
    ``points``; :func:`trajbench.export.joint_trajectory`)."""
    ty = types()
    stamp = document["header"]["stamp"]
    points = [
        ty.JointTrajectoryPoint(
            positions=[float(v) for v in p["positions"]],
            velocities=[float(v) for v in p["velocities"]],
            accelerations=[float(v) for v in p["accelerations"]],
            effort=[float(v) for v in p["effort"]],
            time_from_start=ty.Duration(sec=int(p["time_from_start"]["sec"]),
                                        nanosec=int(p["time_from_start"]["nanosec"])),
        )
        for p in document["points"]
    ]  # fmt: skip
    header = ty.Header(stamp=ty.Time(sec=int(stamp["sec"]), nanosec=int(stamp["nanosec"])),
                       frame_id=str(document["header"]["frame_id"]))  # fmt: skip
    return ty.JointTrajectory(header=header, joint_names=list(document["joint_names"]),
                              points=points)  # fmt: skip


def trajectory_document(sample: Any) -> dict[str, Any]:
    """A received ``JointTrajectory`` sample as a JSON export document (the inverse of
    :func:`trajectory_sample`)."""
    return {
        "header": {"stamp": {"sec": sample.header.stamp.sec,
                             "nanosec": sample.header.stamp.nanosec},
                   "frame_id": sample.header.frame_id},
        "joint_names": list(sample.joint_names),
        "points": [{"positions": list(p.positions), "velocities": list(p.velocities),
                    "accelerations": list(p.accelerations), "effort": list(p.effort),
                    "time_from_start": {"sec": p.time_from_start.sec,
                                        "nanosec": p.time_from_start.nanosec}}
                   for p in sample.points],
    }  # fmt: skip


def state_sample(stamp_ns: int, names: list[str], position: Any, velocity: Any,
                 effort: Any) -> Any:  # fmt: skip
    """A ``JointState`` DDS sample (angles [rad], velocities [rad/s], torques [N m])."""
    ty = types()
    return ty.JointState(header=ty.Header(stamp=_stamp(stamp_ns, ty.Time), frame_id=""),
                         name=list(names), position=[float(v) for v in position],
                         velocity=[float(v) for v in velocity],
                         effort=[float(v) for v in effort])  # fmt: skip


def to_ros_bytes(sample: Any) -> bytes:
    """A sample's serialized bytes (XCDR1 little-endian with its 4-byte header)."""
    return bytes(sample.serialize())


def config_xml(interface: str = LOOPBACK) -> str:
    """A cyclonedds configuration bound to one interface address, multicast off, unicast peers
    on that address (``CYCLONEDDS_URI`` takes it as text, as the ``cyclonedds`` CLI does)."""
    if not re.fullmatch(r"[0-9]{1,3}(\.[0-9]{1,3}){3}", interface):
        raise InputError("an interface is an IPv4 address", field="interface", value=interface)
    return ("<CycloneDDS><Domain Id=\"any\"><General><Interfaces>"
            f"<NetworkInterface address=\"{interface}\"/></Interfaces>"
            "<AllowMulticast>false</AllowMulticast></General><Discovery>"
            "<ParticipantIndex>auto</ParticipantIndex>"
            f"<MaxAutoParticipantIndex>{MAX_PARTICIPANTS}</MaxAutoParticipantIndex>"
            f"<Peers><Peer address=\"{interface}\"/></Peers></Discovery>"
            "</Domain></CycloneDDS>")  # fmt: skip


_DOMAINS: dict[tuple[int, str], Any] = {}
"""The domains configured in this process, by (id, interface)."""


class Node:
    """A DDS participant on one domain, bound to one interface, with ROS 2 topics.

    Args:
        domain_id: the ROS_DOMAIN_ID (0-232).
        interface: the IPv4 address of the interface to bind (default the loopback).
    """

    def __init__(self, domain_id: int = 0, interface: str = LOOPBACK) -> None:
        if not 0 <= domain_id <= 232:
            raise InputError("a ROS 2 domain id is 0-232", field="domain-id", value=domain_id)
        domain = require("cyclonedds.domain", "ROS 2 over DDS")
        self._dds = SimpleNamespace(
            core=require("cyclonedds.core", "ROS 2 over DDS"),
            topic=require("cyclonedds.topic", "ROS 2 over DDS"),
            pub=require("cyclonedds.pub", "ROS 2 over DDS"),
            sub=require("cyclonedds.sub", "ROS 2 over DDS"),
        )
        key = (domain_id, interface)
        if domain_id in {d for d, _i in _DOMAINS} and key not in _DOMAINS:
            raise InputError(f"domain {domain_id} is already open on another interface in this "
                             "process", field="interface", value=interface)  # fmt: skip
        if key not in _DOMAINS:  # cyclonedds configures a domain once per process
            _DOMAINS[key] = domain.Domain(domain_id, config_xml(interface))
        self.participant = domain.DomainParticipant(domain_id)
        self._topics: dict[str, Any] = {}

    def _qos(self, keep_all: bool) -> Any:
        core = self._dds.core
        history = core.Policy.History.KeepAll if keep_all else core.Policy.History.KeepLast(1)
        return core.Qos(core.Policy.Reliability.Reliable(max_blocking_time=NANOSECONDS),
                        core.Policy.Durability.Volatile, history)  # fmt: skip

    def _topic(self, ros_topic: str, kind: Any) -> Any:
        name = dds_topic(ros_topic)
        if name not in self._topics:
            self._topics[name] = self._dds.topic.Topic(self.participant, name, kind)
        return self._topics[name]

    def writer(self, ros_topic: str, kind: Any, *, keep_all: bool = False) -> Any:
        """A reliable, volatile writer (keep last 1, or keep all for a stream)."""
        return self._dds.pub.DataWriter(self.participant, self._topic(ros_topic, kind),
                                        qos=self._qos(keep_all))  # fmt: skip

    def reader(self, ros_topic: str, kind: Any, *, keep_all: bool = False) -> Any:
        """A reliable, volatile reader (keep last 1, or keep all for a stream)."""
        return self._dds.sub.DataReader(self.participant, self._topic(ros_topic, kind),
                                        qos=self._qos(keep_all))  # fmt: skip


def wait_matched(entity: Any, timeout_s: float, what: str) -> None:
    """Wait until a writer or reader has matched a peer.

    Raises:
        InputError: none within ``timeout_s`` (nothing on the domain answers).
    """
    deadline = time.monotonic() + timeout_s
    status = (entity.get_publication_matched_status if hasattr(entity, "write")
              else entity.get_subscription_matched_status)  # fmt: skip
    while time.monotonic() < deadline:
        if status().current_count > 0:
            return
        time.sleep(0.01)
    raise InputError(f"nothing on the domain matched {what} within {timeout_s:g} s",
                     field="topic", value=what)  # fmt: skip
