"""ROS 2 without a ROS install: plans and executed motions as rosbag2 (MCAP storage), the
JointTrajectoryController's acceptance rules, and ``JointTrajectory`` and
``JointState`` over DDS (``docs/ros.md``).

Modules, one concept each:

- :mod:`trajbench.ros.topics`: ROS 2 names of the topics a plan and its executions go on;
- :mod:`trajbench.ros.jtc`: the JointTrajectoryController's rules for an incoming trajectory
  (Humble, Jazzy), checked on every exported plan;
- :mod:`trajbench.ros.messages`: the ROS 2 message objects and their CDR bytes (rosbags);
- :mod:`trajbench.ros.bag`: ``trajbench export --format mcap``;
- :mod:`trajbench.ros.dds`: the DDS types, QoS and a loopback-only domain (cyclonedds);
- :mod:`trajbench.ros.sim`: a simulated robot on a DDS domain (the MuJoCo model behind a
  JointTrajectoryController's topics);
- :mod:`trajbench.ros.robot`: ``trajbench robot ros2``, which sends a plan and records the
  executed motion;
- :mod:`trajbench.ros.cli`: the commands.

Everything here but :mod:`~trajbench.ros.topics` and :mod:`~trajbench.ros.jtc` needs
``pip install "trajbench[ros]"`` (rosbags, mcap, mcap-ros2-support, cyclonedds); nothing else in
trajbench imports this package.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from trajbench.errors import MissingDependencyError

EXTRA = "ros"
"""The optional extra that installs the ROS 2 packages."""


def require(module: str, what: str) -> ModuleType:
    """Import an optional ROS package, or say which extra installs it.

    Args:
        module: the module to import (``rosbags.typesys``, ``cyclonedds.domain``).
        what: what needs it, for the message (``export --format mcap``).

    Raises:
        MissingDependencyError: the package is not installed.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingDependencyError(
            f"{what} needs the package {module.split('.')[0]!r}, which is not installed: "
            f'pip install "trajbench[{EXTRA}]"'
        ) from exc
