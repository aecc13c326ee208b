"""A test double: a planner whose worker process dies, to exercise the executors' retries."""

from __future__ import annotations

import os
from pathlib import Path
from typing import ClassVar

import numpy as np

from trajbench.planners.base import PlanOutput
from trajbench.planners.quintic import QuinticPlanner
from trajbench.types import Keypoints, Limits


class CrashingPlanner(QuinticPlanner):
    """Kills its own process the first ``crashes`` times it plans a trial, then plans as quintic.

    Args:
        marker_dir: a folder where each crash leaves a file (so the count survives the process).
        crashes: how many times to die per trial.
        only: crash only on trials whose id contains this text.
    """

    name: ClassVar[str] = "crash"

    def __init__(
        self, *, dt: float = 0.01, marker_dir: str = "", crashes: int = 1, only: str = ""
    ) -> None:
        super().__init__(dt=dt)
        self.marker_dir = Path(marker_dir)
        self.crashes = crashes
        self.only = only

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

    def __init__(self, *, dt: float = 0.01, delay_s: float = 0.2) -> None:
        super().__init__(dt=dt)
        self.delay_s = delay_s

    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        import time

        time.sleep(self.delay_s)
        return super()._plan(keypoints, limits, rng)


class BlockingPlanner(QuinticPlanner):
    """Spends ``seconds`` in C code that never looks at signals (PBKDF2 rounds), as a solver
    stuck in a factorisation does, then plans as quintic; and, when ``fail_after_signal``, first
    sends its own process SIGINT and reports a solver failure, as CasADi does for a Ctrl-C."""

    name: ClassVar[str] = "blocking"

    def __init__(
        self, *, dt: float = 0.01, seconds: float = 30.0, fail_after_signal: bool = False
    ) -> None:
        super().__init__(dt=dt)
        self.seconds = seconds
        self.fail_after_signal = fail_after_signal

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
