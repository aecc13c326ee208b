"""trajbench: plan, score, replay and compare rehabilitation-robot trajectories."""

from trajbench.types import (
    JOINT_NAMES,
    N_JOINTS,
    JointSeries,
    Keypoints,
    Limits,
    PlanResult,
    Status,
    Trajectory,
)

__version__ = "0.1.0"


def __getattr__(name: str) -> object:
    """``trajbench.compare``, imported on first use (it loads the runner, pandas and scipy)."""
    if name == "compare":
        from trajbench.api import compare

        return compare
    raise AttributeError(f"module 'trajbench' has no attribute {name!r}")


__all__ = [
    "JOINT_NAMES",
    "N_JOINTS",
    "JointSeries",
    "Keypoints",
    "Limits",
    "PlanResult",
    "Status",
    "Trajectory",
    "__version__",
    "compare",
]
