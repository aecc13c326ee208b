"""The ``ppo`` planner: the paper's method (Xu et al. 2026), trained per trial at plan time."""

from __future__ import annotations

import copy
import re
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from trajbench.planners.base import Planner, PlannerSettings, PlanOutput
from trajbench.planners.ppo.batch_training import TrainingJob, train, train_jobs
from trajbench.planners.ppo.config import PPOConfig
from trajbench.planners.ppo.kinematics import ArmLengths
from trajbench.planners.ppo.settings import PPOSettings
from trajbench.planners.ppo.training import TrainedPolicy
from trajbench.tasks import PROGRESS_INFO
from trajbench.types import Keypoints, Limits, PlanResult

SEED_BOUND = 2**31 - 1
"""Seeds drawn from the planner's ``rng`` lie in [0, SEED_BOUND)."""


def _folder_name(source: str) -> str:
    """A file-system-safe folder name for a trial id such as ``ADL001/DL1``."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", source).strip("_") or "trial"


class PPOPlanner(Planner):
    """PPO corrections of the spline reference under the multi-objective reward.

    Every :meth:`plan` trains a fresh policy on the trial (the budget of the settings' profile)
    and returns the deterministic policy on the output grid. The seed is drawn from ``rng``.

    Args:
        settings: :class:`~trajbench.planners.ppo.settings.PPOSettings` (or its fields as
            keyword overrides: ``profile``, ``ablation``, ``sampling``, ``variant``, ``reward``,
            ``paper_reward``, ``save_dir``, ``config``: a complete :class:`PPOConfig`).
        arm: segment lengths of the manipulability term (profile defaults when None); from
            Python only, not a stored setting.
    """

    name: ClassVar[str] = "ppo"
    enforced_limits: ClassVar[tuple[str, ...]] = ("q", "qd")
    keeps_duration: ClassVar[bool] = True
    deterministic: ClassVar[bool] = False  # the seed comes from rng
    Settings: ClassVar[type[PlannerSettings]] = PPOSettings

    def __init__(
        self,
        settings: PlannerSettings | None = None,
        /,
        *,
        arm: ArmLengths | None = None,
        **overrides: Any,
    ) -> None:
        super().__init__(settings, **overrides)
        assert isinstance(self.settings, PPOSettings)
        self.config: PPOConfig = self.settings.ppo_config()
        save_dir = self.settings.save_dir
        self.save_dir = Path(save_dir) if save_dir is not None else None
        self.arm = arm or ArmLengths.from_defaults()

    @property
    def keypoint_tolerance(self) -> float:
        """Stage-1 threshold of the keypoint reward (eq. 11) [rad]: what the reward aims for."""
        return self.config.keypoint_tolerance

    @staticmethod
    def load(path: str | Path) -> TrainedPolicy:
        """A trained policy saved by this planner (``save_dir``) or by :func:`train`."""
        return TrainedPolicy.load(path)

    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        seed = int(rng.integers(SEED_BOUND))
        trained = train(keypoints, limits, config=self.config, seed=seed, arm=self.arm)
        return self._output(trained, seed)

    def _output(self, trained: TrainedPolicy, seed: int) -> PlanOutput:
        """The plan of a trained policy (saved first when ``save_dir`` is set)."""
        info = trained.info()
        info[PROGRESS_INFO] = trained.progress()
        if self.save_dir is not None:
            out_dir = self.save_dir / _folder_name(trained.keypoints.source or f"seed{seed}")
            trained.save(out_dir)
            info["saved_to"] = str(out_dir)
        return PlanOutput(trained.trajectory(self.dt), info)

    def plan_many(
        self, problems: Sequence[tuple[Keypoints, Limits, np.random.Generator]]
    ) -> list[PlanResult]:
        """Plan several trials with one lockstep training of all their seeds.

        Gives the results :meth:`plan` gives one trial at a time (same seeds from the same
        generators, the same trajectories); ``plan_time_s`` of each is its own share of the
        training. If the joint training fails, every trial is planned on its own.

        Args:
            problems: (keypoints, limits, rng) per trial, as :meth:`plan` takes them.

        Returns:
            One result per trial, in order.
        """
        if len(problems) < 2 or any(kp.count < self.min_keypoints for kp, _, _ in problems):
            return [self.plan(kp, limits, rng=rng) for kp, limits, rng in problems]
        spare = [copy.deepcopy(rng) for _, _, rng in problems]
        seeds = [int(rng.integers(SEED_BOUND)) for _, _, rng in problems]
        jobs = [TrainingJob(kp, limits, self.config, seed, self.arm)
                for (kp, limits, _), seed in zip(problems, seeds, strict=True)]  # fmt: skip
        try:
            policies = train_jobs(jobs)
        except Exception:  # each trial alone, so that plan() records what fails where
            return [self.plan(kp, lim, rng=r) for (kp, lim, _), r in zip(problems, spare,
                                                                         strict=True)]  # fmt: skip
        results = []
        for (kp, limits, _), trained, seed in zip(problems, policies, seeds, strict=True):
            start = time.perf_counter()
            output = self._output(trained, seed)
            elapsed = sum(r.train_time_s for r in trained.runs) + time.perf_counter() - start
            results.append(self._check_output(output, kp, limits, elapsed))
        return results
