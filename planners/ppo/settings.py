"""The ``ppo`` planner's settings: what a user sets (profile, Table 4 ablation, sampling, variant,
reward constants), typed and checked once, and the :class:`PPOConfig` they resolve to.

This module needs neither torch nor stable-baselines3, so that the report and ``trajbench list
planners --settings ppo`` read a run's settings without the ``rl`` extra.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any, ClassVar

from trajbench.errors import InputError
from trajbench.planners.base import PlannerSettings
from trajbench.planners.ppo.config import (
    ABLATIONS,
    PROFILES,
    SAMPLING_MODES,
    VARIANTS,
    PaperRewardConfig,
    PPOConfig,
    RewardConfig,
    make_config,
    with_variant,
)
from trajbench.settings import setting

DEFAULT_PROFILE = "quick"
"""The training budget when no profile (and no complete config) is given."""


def _reward_keys() -> list[str]:
    return [f.name for f in fields(RewardConfig)]


def _paper_reward_keys() -> list[str]:
    return [f.name for f in fields(PaperRewardConfig)]


@dataclass(frozen=True)
class PPOSettings(PlannerSettings):
    """Settings of the ``ppo`` planner (and of Table 4's ablation planners).

    Attributes:
        dt: output sample period [s].
        profile: training budget (``quick``, ``paper``: Table 1's, ``test``); None:
            :data:`DEFAULT_PROFILE`, or the complete ``config``'s own.
        ablation: the Table 4 reward (``full`` is the paper's complete reward).
        sampling: how Algorithm 1 draws t; None keeps the variant's (continuous for the printed
            method, grid times for the reconstruction).
        variant: ``paper`` (the printed equations) or ``reconstructed``; None: ``paper``, or
            the complete ``config``'s own.
        reward: reconstructed-reward fields to change (``{"w_jerk": 2.0}``).
        paper_reward: printed-reward constants to change (``{"lam": 0.2}``).
        save_dir: folder to save each trial's trained policy in, or None.
        config: a complete :class:`PPOConfig` as a dict (from Python), in place of profile,
            ablation and sampling.
    """

    owner: ClassVar[str] = "ppo"
    profile: str | None = setting(None, choices=tuple(sorted(PROFILES)),
                                  doc="training budget (none: quick)")  # fmt: skip
    ablation: str = setting("full", choices=tuple(ABLATIONS), doc="Table 4 reward")
    sampling: str | None = setting(None, choices=SAMPLING_MODES,
                                   doc="how t is drawn (none: the variant's)")  # fmt: skip
    variant: str | None = setting(None, choices=VARIANTS,
                                  doc="printed method or reconstruction (none: paper)")  # fmt: skip
    reward: dict[str, float] = setting(default_factory=dict, keys=_reward_keys,
                                       doc="reconstructed-reward fields to change")  # fmt: skip
    paper_reward: dict[str, float] = setting(default_factory=dict, keys=_paper_reward_keys,
                                             doc="printed-reward constants to change")  # fmt: skip
    save_dir: str | None = setting(None, doc="folder for the trained policies")
    config: dict[str, Any] | None = setting(None, doc="a complete PPOConfig (Python only)")

    def check(self) -> None:
        """One route to each field, reward settings the variant uses, a valid config."""
        if self.config is not None:
            given = [n for n in ("profile", "sampling") if getattr(self, n) is not None]
            given += ["ablation"] if self.ablation != "full" else []
            if given:
                raise InputError(
                    f"a complete config fixes {given[0]}; set it in the config or drop the config",
                    field=self.where(given[0]),
                    value=getattr(self, given[0]),
                )
        config = self.ppo_config()
        uses = (("reward", self.reward, "reconstructed", "the reconstructed reward"),
                ("paper_reward", self.paper_reward, "paper", "the printed reward"))  # fmt: skip
        for option, changes, own, what in uses:
            if changes and config.variant != own:
                other = next(o for o, _, v, _ in uses if v == config.variant)
                name = next(iter(changes))
                raise InputError(
                    f"sets {what}, which variant {config.variant!r} does not use: set {other} "
                    f"or variant={own!r}",
                    field=self.where(f"{option}.{name}"),
                    value=changes[name],
                )

    def ppo_config(self) -> PPOConfig:
        """The complete training config these settings give.

        Raises:
            InputError: a config dict that is not one, or reward fields out of range.
        """
        if self.config is not None:
            config = PPOConfig.from_dict(dict(self.config))
            if self.variant is not None:
                config = with_variant(config, self.variant)
        else:
            overrides = {"sampling": self.sampling} if self.sampling is not None else {}
            config = make_config(self.profile or DEFAULT_PROFILE, self.ablation,
                                 variant=self.variant or "paper", **overrides)  # fmt: skip
        if self.reward:
            config = replace(config, reward=replace(config.reward, **self.reward))
        if self.paper_reward:
            config = replace(config, paper_reward=replace(config.paper_reward, **self.paper_reward))
        return config

    @property
    def table4_ablation(self) -> str:
        """The Table 4 reward that trains: the complete config's own, else :attr:`ablation`."""
        return self.ppo_config().ablation if self.config is not None else self.ablation

    @property
    def rest_ends(self) -> bool:
        """Whether the reference is at rest at both ends (eq. 14; the printed method's)."""
        return bool(self.ppo_config().env.rest_ends)

    @property
    def training_profile(self) -> str:
        """The budget that trains: the profile given, the config's own, or the default."""
        if self.profile is not None:
            return self.profile
        return self.ppo_config().profile if self.config is not None else DEFAULT_PROFILE
