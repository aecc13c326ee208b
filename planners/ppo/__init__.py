"""The paper's method as the ``ppo`` planner: PPO (stable-baselines3) corrects the spline
reference in a Gymnasium environment under the multi-objective reward (``docs/ppo.md``).

Needs the ``rl`` extra (torch, stable-baselines3, gymnasium).
"""

from trajbench.planners.ppo.batch_training import train
from trajbench.planners.ppo.config import (
    ABLATIONS,
    PROFILES,
    EnvConfig,
    PPOConfig,
    PPOHyperparameters,
    RewardConfig,
    make_config,
)
from trajbench.planners.ppo.env import TrajectoryCorrectionEnv
from trajbench.planners.ppo.planner import PPOPlanner
from trajbench.planners.ppo.training import TrainedPolicy, load

__all__ = [
    "ABLATIONS",
    "PROFILES",
    "EnvConfig",
    "PPOConfig",
    "PPOHyperparameters",
    "PPOPlanner",
    "RewardConfig",
    "TrainedPolicy",
    "TrajectoryCorrectionEnv",
    "load",
    "make_config",
    "train",
]
