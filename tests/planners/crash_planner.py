"""A test double: a planner whose worker process dies, to exercise the executors' retries."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from trajbench.planners.base import PlannerSettings, PlanOutput
from trajbench.planners.quintic import QuinticPlanner
from trajbench.settings import setting
from trajbench.types import Keypoints, Limits


@dataclass(frozen=True)
class CrashSettings(PlannerSettings):
    owner: ClassVar[str] = "crash"
    marker_dir: str = setting("", doc="folder of the crash markers")
    crashes: int = setting(1, bounds=(0, 100), doc="deaths per trial")
    only: str = setting("", doc="crash only on trials whose id contains this")


@dataclass(frozen=True)
class SlowSettings(PlannerSettings):
    owner: ClassVar[str] = "slow"
    delay_s: float = setting(0.2, unit="s", bounds=(0.0, 3600.0), doc="sleep before planning")


@dataclass(frozen=True)
class BlockingSettings(PlannerSettings):
    owner: ClassVar[str] = "blocking"
    seconds: float = setting(30.0, unit="s", bounds=(0.0, 3600.0), doc="time in C code")
    fail_after_signal: bool = setting(False, doc="SIGINT itself and report a solver failure")


class CrashingPlanner(QuinticPlanner):
    """Kills its own process the first ``crashes`` times it plans a trial, then plans as quintic.

    Args:
        marker_dir: a folder where each crash leaves a file (so the count survives the process).
        crashes: how many times to die per trial.
        only: crash only on trials whose id contains this text.
    """

    name: ClassVar[str] = "crash"
    Settings: ClassVar[type[PlannerSettings]] = CrashSettings

    def __init__(self, settings: PlannerSettings | None = None, /, **overrides: Any) -> None:
        super().__init__(settings, **overrides)
        assert isinstance(self.settings, CrashSettings)
        self.marker_dir = Path(self.settings.marker_dir)
        self.crashes = self.settings.crashes
        self.only = self.settings.only

    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        tag = keypoints.source.replace("/", "_")
        done = len(list(self.marker_dir.glob(f"{tag}.*")))
        if done < self.crashes and self.only in keypoints.source:
            (self.marker_dir / f"{tag}.{done}").touch()
            os._exit(17)  # the worker dies: no exception, no cleanup
        return super()._plan(keypoints, limits, rng)


class SlowPlanner(QuinticPlanner):
    """Plans as quintic after sleeping ``delay_s``, so that a test can kill a run mid-way."""

    name: ClassVar[str] = "slow"
    Settings: ClassVar[type[PlannerSettings]] = SlowSettings

    def __init__(self, settings: PlannerSettings | None = None, /, **overrides: Any) -> None:
        super().__init__(settings, **overrides)
        assert isinstance(self.settings, SlowSettings)
        self.delay_s = self.settings.delay_s

    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        import time

        time.sleep(self.delay_s)
        return super()._plan(keypoints, limits, rng)


class BlockingPlanner(QuinticPlanner):
    """Spends ``seconds`` in C code that never looks at signals (PBKDF2 rounds), as a solver
    stuck in a factorisation does, then plans as quintic; and, when ``fail_after_signal``, first
    sends its own process SIGINT and reports a solver failure, as CasADi does for a Ctrl-C."""

    name: ClassVar[str] = "blocking"
    Settings: ClassVar[type[PlannerSettings]] = BlockingSettings

    def __init__(self, settings: PlannerSettings | None = None, /, **overrides: Any) -> None:
        super().__init__(settings, **overrides)
        assert isinstance(self.settings, BlockingSettings)
        self.seconds = self.settings.seconds
        self.fail_after_signal = self.settings.fail_after_signal

    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        import hashlib
        import signal

        from trajbench.errors import PlanFailure
        from trajbench.types import Status

        if self.fail_after_signal:
            os.kill(os.getpid(), signal.SIGINT)
            raise PlanFailure(Status.SOLVER_FAILED, "solver returned 'NonIpopt_Exception_Thrown'")
        rounds_per_second = 2_000_000
        hashlib.pbkdf2_hmac("sha256", b"x", b"y", int(self.seconds * rounds_per_second))
        return super()._plan(keypoints, limits, rng)
