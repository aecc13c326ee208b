"""ROS 2 names of the topics a plan and its executed motions are written or sent on.

A name is ``/trajbench/DATASET/SUBJECT/TRIAL/PLANNER/sSEED/joint_trajectory`` for a plan and
``.../joint_states/SOURCE`` for an executed motion (``mujoco``, ``mujoco_servo``, ``link``,
``ros2``). The project's trials are named ``SUBJECT/TRIAL`` and the trial's id holds the task
letter (``DR1``: drinking, trial 1); a task's dataset spec (``ue-adl/comb-hair/v1:DIR``) gives
the dataset token ``ue_adl_comb_hair_v1``, so the task id is part of the name too.
Every token is made a valid ROS 2 name token: letters, digits and single underscores, not
starting with a digit.
"""

from __future__ import annotations

import re
from pathlib import PurePath

PREFIX = "/trajbench"
"""The namespace of every topic trajbench writes."""

PLAN_TOPIC = "joint_trajectory"
"""Last token of a plan's topic (as a JointTrajectoryController's ``~/joint_trajectory``)."""

STATE_TOPIC = "joint_states"
"""Token before the source of an executed motion's topic (as ``joint_state_broadcaster``)."""


def token(text: str) -> str:
    """``text`` as one ROS 2 name token (``ppo-ablation-full`` -> ``ppo_ablation_full``)."""
    out = re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9_]", "_", text)).strip("_") or "x"
    return f"_{out}" if out[0].isdigit() else out


def dataset_token(spec: str) -> str:
    """The token of an experiment's dataset spec: its kind (``ue-adl:PATH`` -> ``ue_adl``),
    ``demo``, or a file's stem (``examples/data/drinking_keypoints.csv,units=deg`` ->
    ``drinking_keypoints``)."""
    first = spec.split(",", 1)[0]
    kind, sep, _rest = first.partition(":")
    if sep and len(kind) > 1:  # a kind prefix, not a drive letter
        return token(kind)
    return token(PurePath(first).stem or first)


def plan_topic(dataset: str, trial: str, planner: str, seed: int) -> str:
    """The topic of one plan.

    Args:
        dataset: the experiment's dataset spec.
        trial: the trial id (``DEMO01/DR1``).
        planner: the planner's name.
        seed: the run's seed.
    """
    parts = [dataset_token(dataset), *(token(p) for p in trial.split("/")), token(planner),
             f"s{seed}", PLAN_TOPIC]  # fmt: skip
    return "/".join([PREFIX, *parts])


def state_topic(plan: str, source: str) -> str:
    """The topic of an executed motion of the plan on topic ``plan`` (source ``mujoco``...)."""
    base = plan.rsplit("/", 1)[0]
    return f"{base}/{STATE_TOPIC}/{token(source)}"
