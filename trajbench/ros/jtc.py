"""The rules a ros2_control JointTrajectoryController applies to an incoming trajectory, checked
on a ``trajectory_msgs/JointTrajectory`` (in the shape of :func:`trajbench.export.joint_trajectory`)
before it is exported or sent.

The controller (``joint_trajectory_controller``, ``validate_trajectory_msg``) refuses a
trajectory, whether it comes on the ``~/joint_trajectory`` topic or in a FollowJointTrajectory
goal, unless:

1. ``joint_names`` is not empty, names only the controller's joints and, as partial goals are
   off by default (``allow_partial_joints_goal``), names all of them;
2. there is at least one point;
3. ``time_from_start`` increases strictly from point to point;
4. every point has one position per joint, and velocities and accelerations either empty or one
   per joint (``allow_integration_in_goal_trajectories`` off, the default);
5. no point has efforts, unless the controller commands effort (this robot's interface is
   position);
6. the last point's velocities are all zero (``|v| <= 1.19e-7``, the controller's
   ``std::numeric_limits<float>::epsilon()``), unless ``allow_nonzero_velocity_at_trajectory_end``
   is set: true by default in Humble, false since Jazzy;
7. a non-zero ``header.stamp`` does not end in the past; a stamp of 0 means "start now", which is
   what trajbench writes.

The controller checks nothing of the values themselves (limits are the robot driver's and the
planner's business; trajbench checks them in its metrics).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from trajbench.errors import InputError, TrajbenchError
from trajbench.types import JOINT_NAMES

FLOAT_EPSILON = 1.1920928955078125e-07
"""``std::numeric_limits<float>::epsilon()``: the controller's zero final velocity [rad/s]."""

RELEASES: dict[str, bool] = {"humble": True, "jazzy": False}
"""ROS 2 release -> its default of ``allow_nonzero_velocity_at_trajectory_end``."""

DEFAULT_RELEASE = "jazzy"
"""The release whose controller defaults are checked unless another is named."""

RULES: tuple[str, ...] = ("joint_names", "points", "time_from_start", "positions", "velocities",
                          "accelerations", "effort", "final_velocity", "stamp")  # fmt: skip
"""The rule names a :class:`Violation` carries."""


@dataclass(frozen=True)
class Controller:
    """A JointTrajectoryController's configuration, as far as its acceptance depends on it.

    Attributes:
        release: the ROS 2 release (``humble``, ``jazzy``).
        joints: the controller's ``joints`` parameter.
        allow_nonzero_velocity_at_trajectory_end: the parameter of that name.
        allow_partial_joints_goal: the parameter of that name.
        effort_command: True when the controller commands effort (efforts are then allowed).
    """

    release: str = DEFAULT_RELEASE
    joints: tuple[str, ...] = JOINT_NAMES
    allow_nonzero_velocity_at_trajectory_end: bool = False
    allow_partial_joints_goal: bool = False
    effort_command: bool = False

    @classmethod
    def defaults(cls, release: str = DEFAULT_RELEASE, *,
                 allow_nonzero_end_velocity: bool | None = None) -> Controller:  # fmt: skip
        """A controller of ``release`` with that release's defaults for trajbench's joints.

        Args:
            release: ``humble`` or ``jazzy``.
            allow_nonzero_end_velocity: overrides the release's default of
                ``allow_nonzero_velocity_at_trajectory_end`` (None: keep it).

        Raises:
            InputError: an unknown release.
        """
        if release not in RELEASES:
            raise InputError(f"unknown ROS 2 release {release!r}; valid: {', '.join(RELEASES)}",
                             field="ros-release", value=release)  # fmt: skip
        allow = (
            RELEASES[release] if allow_nonzero_end_velocity is None else allow_nonzero_end_velocity
        )
        return cls(release=release, allow_nonzero_velocity_at_trajectory_end=allow)

    def describe(self) -> str:
        """The configuration in words, for messages."""
        flag = "true" if self.allow_nonzero_velocity_at_trajectory_end else "false"
        return (f"JointTrajectoryController ({self.release}, "
                f"allow_nonzero_velocity_at_trajectory_end {flag})")  # fmt: skip


@dataclass(frozen=True)
class Violation:
    """One rule a trajectory breaks.

    Attributes:
        rule: one of :data:`RULES`.
        detail: what is wrong, with the point, joint and value.
    """

    rule: str
    detail: str


class TrajectoryRefused(TrajbenchError):
    """A trajectory the controller would refuse, where refusing was asked for (exit 1)."""


def _seconds(duration: Mapping[str, Any]) -> int:
    """A ``{sec, nanosec}`` as integer nanoseconds."""
    return int(duration["sec"]) * 1_000_000_000 + int(duration["nanosec"])


def check(
    message: Mapping[str, Any], controller: Controller, *, now_ns: int | None = None
) -> list[Violation]:
    """Every rule of the controller that a JointTrajectory breaks (empty: it is accepted).

    Args:
        message: ``header``, ``joint_names`` and ``points`` (each with ``positions``,
            ``velocities``, ``accelerations``, ``effort`` and ``time_from_start`` as
            ``{sec, nanosec}``), as :func:`trajbench.export.joint_trajectory` makes it.
        controller: the controller's configuration.
        now_ns: the controller's clock [ns since the epoch], for rule 7 (None: not checked).

    Returns:
        The violations, at most one per rule (the first point or joint that breaks it).
    """
    out: list[Violation] = []
    names: Sequence[str] = list(message.get("joint_names", []))
    points: Sequence[Mapping[str, Any]] = list(message.get("points", []))
    if not names:
        out.append(Violation("joint_names", "joint_names is empty"))
    foreign = [n for n in names if n not in controller.joints]
    if foreign:
        out.append(Violation("joint_names", f"joint {foreign[0]!r} is not a controller joint "
                                            f"({', '.join(controller.joints)})"))  # fmt: skip
    elif len(set(names)) != len(names):
        out.append(Violation("joint_names", "a joint is named twice"))
    elif (
        names and not controller.allow_partial_joints_goal and set(names) != set(controller.joints)
    ):
        missing = [j for j in controller.joints if j not in names]
        out.append(Violation("joint_names", f"partial goal without {missing[0]!r} "
                                            "(allow_partial_joints_goal false)"))  # fmt: skip
    if not points:
        out.append(Violation("points", "the trajectory has no point"))
        return out
    n = len(names)
    previous: int | None = None
    seen: set[str] = set()
    for i, point in enumerate(points):
        t = _seconds(point["time_from_start"])
        if previous is not None and t <= previous and "time_from_start" not in seen:
            seen.add("time_from_start")
            detail = (f"point {i}: time_from_start {t * 1e-9:.9f} s is not after point {i - 1}'s "
                      f"{previous * 1e-9:.9f} s")  # fmt: skip
            out.append(Violation("time_from_start", detail))
        previous = t
        for field in ("positions", "velocities", "accelerations"):
            size = len(point.get(field, []))
            if field in seen or (size == 0 and field != "positions") or size == n:
                continue
            seen.add(field)
            want = f"{n}" if field == "positions" else f"0 or {n}"
            out.append(Violation(field, f"point {i}: {size} {field} for {n} joints (want {want})"))
        if point.get("effort") and not controller.effort_command and "effort" not in seen:
            seen.add("effort")
            out.append(Violation("effort", f"point {i}: efforts on a controller that does not "
                                           "command effort"))  # fmt: skip
    last = list(points[-1].get("velocities", []))
    if not controller.allow_nonzero_velocity_at_trajectory_end:
        moving = [(names[j] if j < n else str(j), v) for j, v in enumerate(last)
                  if abs(float(v)) > FLOAT_EPSILON]  # fmt: skip
        if moving:
            joint, v = max(moving, key=lambda m: abs(float(m[1])))
            detail = (
                f"the last point moves: {joint} at {float(v):.3g} rad/s (|v| <= "
                f"{FLOAT_EPSILON:.3g} is zero; {len(moving)} of {len(last)} joints move)"
            )
            out.append(Violation("final_velocity", detail))
    start = _seconds(message.get("header", {}).get("stamp", {"sec": 0, "nanosec": 0}))
    end = start + (previous or 0)
    if start != 0 and now_ns is not None and end < now_ns:
        out.append(Violation("stamp", f"header.stamp + the last time_from_start is "
                                      f"{(now_ns - end) * 1e-9:.3f} s in the past"))  # fmt: skip
    return out
