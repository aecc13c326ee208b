"""The paper's method as the ``ppo`` planner: PPO (stable-baselines3) corrects the spline
reference in a Gymnasium environment under the multi-objective reward (``docs/ppo.md``).

Needs the ``rl`` extra (torch, stable-baselines3, gymnasium). The names below are imported on
first use, so that :mod:`trajbench.planners.ppo.settings` and ``config`` (plain dataclasses) load
without torch.
"""

from __future__ import annotations

import importlib
from typing import Any

_HOMES = {
    "train": "batch_training",
    "ABLATIONS": "config",
    "PROFILES": "config",
    "EnvConfig": "config",
    "PPOConfig": "config",
    "PPOHyperparameters": "config",
    "RewardConfig": "config",
    "make_config": "config",
    "TrajectoryCorrectionEnv": "env",
    "PPOPlanner": "planner",
    "PPOSettings": "settings",
    "TrainedPolicy": "training",
    "load": "training",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str) -> Any:
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_HOMES[name]}"), name)
