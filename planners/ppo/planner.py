"""The ``ppo`` planner: the paper's method (Xu et al. 2026), trained per trial at plan time."""

from __future__ import annotations

import copy
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import fields, replace
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np

from trajbench.errors import InputError
from trajbench.planners.base import Planner, PlanOutput
from trajbench.planners.ppo.batch_training import TrainingJob, train, train_jobs
from trajbench.planners.ppo.config import (
    PaperRewardConfig,
    PPOConfig,
    RewardConfig,
    check_variant,
    make_config,
    with_variant,
)
from trajbench.planners.ppo.kinematics import ArmLengths
from trajbench.planners.ppo.training import TrainedPolicy
from trajbench.types import Keypoints, Limits, PlanResult

SEED_BOUND = 2**31 - 1
"""Seeds drawn from the planner's ``rng`` lie in [0, SEED_BOUND)."""


def _folder_name(source: str) -> str:
    """A file-system-safe folder name for a trial id such as ``ADL001/DL1``."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", source).strip("_") or "trial"


_Settings = TypeVar("_Settings", RewardConfig, PaperRewardConfig)


def _changed(settings: _Settings, changes: Mapping[str, float], name: str) -> _Settings:
    """``settings`` with ``changes`` applied, each a field of its class.

    Raises:
        InputError: naming ``name`` and the unknown fields.
    """
    valid = [f.name for f in fields(settings)]
    unknown = sorted(set(changes) - set(valid))
    if unknown:
        raise InputError(f"unknown {name} fields {unknown}; valid: {valid}", field=name)
    return replace(settings, **changes)


class PPOPlanner(Planner):
    """PPO corrections of the spline reference under the multi-objective reward.

    Every :meth:`plan` trains a fresh policy on the trial (the budget of ``profile``) and returns
    the deterministic policy on the output grid. The seed is drawn from ``rng``.

    Args:
        dt: output sample period [s].
        profile: ``"quick"`` (default) or ``"paper"`` (Table 1's budget, 3 seeds).
        ablation: a Table 4 reward (``"tracking"``, ``"tracking+smooth+jerk"``,
            ``"tracking+smooth+jerk+velocity"``, ``"full"``).
        sampling: ``"continuous"`` (Algorithm 1 line 8's t ~ U(0, 1)), ``"random"`` (t drawn
            from the training grid) or ``"ordered"``; None keeps the profile's (continuous for
            the printed method, grid times for the reconstruction).
        reward: reconstructed-reward weights and thresholds to change (fields of
            :class:`RewardConfig`, e.g. ``{"w_jerk": 2.0}``), applied on top of the ablation's;
            what ``trajbench sweep`` varies.
        paper_reward: constants of the printed reward to change (fields of
            :class:`PaperRewardConfig`, e.g. ``{"lam": 0.2}``).
        variant: ``"paper"`` (the printed equations, the default) or ``"reconstructed"``; with
            ``config``, switches that config to the variant.
        config: a complete config instead of profile/ablation/sampling.
        save_dir: when given, each trial's trained policy is saved in a sub-folder named after
            the trial.
        arm: segment lengths of the manipulability term (profile defaults when None).
    """

    name: ClassVar[str] = "ppo"
    enforced_limits: ClassVar[tuple[str, ...]] = ("q", "qd")
    keeps_duration: ClassVar[bool] = True
    deterministic: ClassVar[bool] = False  # the seed comes from rng
    takes_profile: ClassVar[bool] = True

    def __init__(
        self,
        *,
        dt: float = 0.01,
        profile: str = "quick",
        ablation: str = "full",
        sampling: str | None = None,
        reward: Mapping[str, float] | None = None,
        paper_reward: Mapping[str, float] | None = None,
        variant: str | None = None,
        config: PPOConfig | None = None,
        save_dir: str | Path | None = None,
        arm: ArmLengths | None = None,
    ) -> None:
        super().__init__(dt=dt)
        if variant is not None:
            check_variant(variant)
        if config is None:
            overrides = {"sampling": sampling} if sampling is not None else {}
            config = make_config(profile, ablation, variant=variant or "paper", **overrides)
        elif not isinstance(config, PPOConfig):
            raise InputError(f"expected a PPOConfig, got {type(config).__name__}", field="config")
        elif variant is not None:
            config = with_variant(config, variant)
        _check_reward_kind(config.variant, reward, paper_reward)
        if reward:
            config = replace(config, reward=_changed(config.reward, reward, "reward"))
        if paper_reward:
            config = replace(
                config, paper_reward=_changed(config.paper_reward, paper_reward, "paper_reward")
            )
        self.config = config
        self.save_dir = Path(save_dir) if save_dir is not None else None
        self.arm = arm or ArmLengths.from_defaults()

    @property
    def keypoint_tolerance(self) -> float:
        """Stage-1 threshold of the keypoint reward (eq. 11) [rad]: what the reward aims for."""
        return self.config.keypoint_tolerance

    def params(self) -> dict[str, Any]:
        """Stored parameters: dt and the whole config."""
        return {**super().params(), "config": self.config.to_dict()}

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


def _check_reward_kind(
    variant: str, reward: Mapping[str, float] | None, paper_reward: Mapping[str, float] | None
) -> None:
    """Refuse reward settings that ``variant`` would ignore (``reward`` sets the reconstructed
    reward, ``paper_reward`` the printed one).

    Raises:
        InputError: naming the option, the variant and the option that applies.
    """
    uses = (("reward", reward, "reconstructed", "the reconstructed reward"),
            ("paper_reward", paper_reward, "paper", "the printed reward"))  # fmt: skip
    for option, settings, own, what in uses:
        if settings and variant != own:
            other = next(o for o, _, v, _ in uses if v == variant)
            name = next(iter(settings))
            raise InputError(
                f"sets {what}, which variant {variant!r} does not use: set {other} or "
                f"variant={own!r}",
                field=f"{option}.{name}",
                value=settings[name],
            )
