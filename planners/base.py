"""The planner interface and the checks every planner gets for free.

A planner subclasses :class:`Planner`, sets ``name`` and implements ``_plan``. The public
:meth:`Planner.plan` checks the inputs, times the call, turns :class:`PlanFailure` (and any
unexpected exception) into a status, and checks the output (shape, uniform dt, finite values, the
limits the planner claims to respect, the keypoints within its stated tolerance). A ``_plan`` that
builds an impossible :class:`~trajbench.types.Trajectory` (NaN, wrong shape) is recorded as
``invalid_output``.
"""

from __future__ import annotations

import time
import traceback
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from trajbench.bounds import DT_MAX_S, DT_MIN_S
from trajbench.checks import EXACT_KEYPOINT_TOL, describe_limit_violations, keypoint_errors
from trajbench.errors import (
    InputError,
    InvalidTrajectoryError,
    MissingDependencyError,
    PlanFailure,
)
from trajbench.interrupts import raise_if_pending
from trajbench.settings import Settings, setting
from trajbench.types import (
    JOINT_NAMES,
    KEYPOINTS_DATA,
    OTHER_TRIALS,
    OWN_RECORDING,
    PLAN_DATA,
    Demonstrations,
    Keypoints,
    Limits,
    PlanResult,
    Status,
    Trajectory,
)

DEFAULT_DT = 0.01
"""Default sample period of planned trajectories [s] (100 Hz, the UE-ADL rate)."""


@dataclass(frozen=True)
class PlannerSettings(Settings):
    """What every planner is set with; a planner's own settings subclass this.

    Attributes:
        dt: output sample period [s], in [:data:`~trajbench.bounds.DT_MIN_S`,
            :data:`~trajbench.bounds.DT_MAX_S`].
    """

    owner: ClassVar[str] = "planner"
    dt: float = setting(DEFAULT_DT, unit="s", bounds=(DT_MIN_S, DT_MAX_S),
                        doc="output sample period")  # fmt: skip


@dataclass(frozen=True)
class PlanOutput:
    """What ``_plan`` returns: the trajectory and solver details for the store."""

    trajectory: Trajectory
    info: Mapping[str, Any] = field(default_factory=dict)


class Planner(ABC):
    """Base class of every planner.

    Class attributes a subclass sets:
        name: the registry name (without version).
        description: one line for ``trajbench list planners`` when the registry entry has none
            (a plug-in's: entry points carry no description); default: the docstring's first
            line.
        min_keypoints: fewest keypoints the method can use.
        enforced_limits: the kinds in :data:`trajbench.checks.LIMIT_KINDS` the planner
            guarantees; the base class checks them and reports ``LIMIT_VIOLATION`` when one is
            broken.
        keeps_duration: True when the plan lasts exactly the keypoints' duration.
        deterministic: True when the plan does not depend on the rng (the runner then plans one
            seed only).
        Settings: the planner's settings class (:class:`PlannerSettings` or a subclass): every
            value a user may set, with its unit, default and bounds.
        planned_from: what of a trial the planner sees, from :data:`~trajbench.types.PLAN_DATA`:
            the keypoints alone (every planner but the learning-from-demonstration ones), or
            also the trial's own mirrored recording or the other trials of its subject, task
            and arm. A planner that declares more than the keypoints implements
            :meth:`_plan_demonstrated` and is given only what it declared; every run stores
            the list (``RunRecord.planned_from``) and every report shows it.

    Args:
        settings: the planner's settings (default: the defaults of :attr:`Settings`).
        **overrides: settings fields to change, checked as :meth:`Settings.from_dict` does.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    min_keypoints: ClassVar[int] = 2
    enforced_limits: ClassVar[tuple[str, ...]] = ("q",)
    keeps_duration: ClassVar[bool] = True
    deterministic: ClassVar[bool] = True
    Settings: ClassVar[type[PlannerSettings]] = PlannerSettings
    planned_from: ClassVar[tuple[str, ...]] = (KEYPOINTS_DATA,)

    def __init__(self, settings: PlannerSettings | None = None, /, **overrides: Any) -> None:
        kind = type(self).Settings
        if settings is None:
            settings = kind.from_dict(overrides, owner=self.name or None)
        elif not isinstance(settings, kind):
            raise InputError(
                f"expected {kind.__name__}, got {type(settings).__name__}", field=self.name
            )
        elif overrides:
            settings = settings.changed(**overrides)
        self.settings = settings
        self.dt = settings.dt

    @property
    def keypoint_tolerance(self) -> float:
        """The largest error [rad] this planner allows at a keypoint."""
        return EXACT_KEYPOINT_TOL

    def params(self) -> dict[str, Any]:
        """The planner's settings as stored with each run (JSON; ``Settings.from_dict`` reads
        them back)."""
        return self.settings.to_dict()

    @classmethod
    def wants_demonstrations(cls) -> bool:
        """True when the planner sees more of a trial than its keypoints."""
        return set(cls.planned_from) != {KEYPOINTS_DATA}

    @abstractmethod
    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        """Plan a trajectory; raise :class:`PlanFailure` to report a failure status."""

    def _plan_demonstrated(
        self,
        keypoints: Keypoints,
        limits: Limits,
        rng: np.random.Generator,
        demonstrations: Demonstrations,
    ) -> PlanOutput:
        """Plan from the keypoints and the demonstrations the planner declared
        (:attr:`planned_from`); only a planner that declares them implements it."""
        raise NotImplementedError(f"{self.name} declares {self.planned_from} but plans from none")

    def _missing_demonstrations(self, demonstrations: Demonstrations | None) -> str:
        """Why the demonstrations cannot serve this planner, or ``""``."""
        unknown = sorted(set(self.planned_from) - set(PLAN_DATA))
        if unknown:
            return f"{self.name} declares unknown data {unknown}; known: {list(PLAN_DATA)}"
        held = () if demonstrations is None else demonstrations.kinds
        words = {OWN_RECORDING: "the trial's own mirrored recording",
                 OTHER_TRIALS: "other trials of the same subject, task and arm"}  # fmt: skip
        lacking = [words[k] for k in self.planned_from if k in words and k not in held]
        if lacking:
            return f"{self.name} learns from {' and '.join(lacking)}, and the problem has none"
        return ""

    def plan(
        self,
        keypoints: Keypoints,
        limits: Limits,
        *,
        rng: np.random.Generator,
        demonstrations: Demonstrations | None = None,
    ) -> PlanResult:
        """Plan a trajectory through ``keypoints`` under ``limits``; never raises for a failure.

        Args:
            keypoints: the K x 4 keypoints [rad] with their times [s].
            limits: the joint limits.
            rng: the only source of randomness the planner may use.
            demonstrations: recorded motions of the trial; passed on only to a planner that
                declares them in :attr:`planned_from`, reduced to what it declared (the others
                never see them).

        Returns:
            The result, with ``plan_time_s`` measured around ``_plan``.
        """
        if keypoints.count < self.min_keypoints:
            return PlanResult(
                Status.INVALID_INPUT,
                None,
                message=f"{self.name} needs at least {self.min_keypoints} keypoints, "
                f"got {keypoints.count}",
            )
        seen = None
        if self.wants_demonstrations():
            missing = self._missing_demonstrations(demonstrations)
            if missing or demonstrations is None:
                return PlanResult(Status.INVALID_INPUT, None, message=missing)
            seen = demonstrations.only(self.planned_from)
        start = time.perf_counter()
        try:
            if seen is None:
                output = self._plan(keypoints, limits, rng)
            else:
                output = self._plan_demonstrated(keypoints, limits, rng, seen)
        except PlanFailure as exc:
            raise_if_pending()  # a solver stopped by Ctrl-C reports a failure: not a status
            elapsed = time.perf_counter() - start
            return PlanResult(Status(str(exc.status)), None, elapsed, str(exc), exc.info)
        except MissingDependencyError as exc:
            return PlanResult(
                Status.MISSING_DEPENDENCY, None, time.perf_counter() - start, str(exc)
            )
        except InvalidTrajectoryError as exc:  # NaN, wrong shape, too few samples
            elapsed = time.perf_counter() - start
            return PlanResult(Status.INVALID_OUTPUT, None, elapsed, f"invalid trajectory: {exc}")
        except Exception as exc:  # a planner bug must not end the run: record it
            raise_if_pending()
            elapsed = time.perf_counter() - start
            return PlanResult(
                Status.ERROR,
                None,
                elapsed,
                f"{type(exc).__name__}: {exc}",
                {"traceback": traceback.format_exc(limit=8)},
            )
        elapsed = time.perf_counter() - start
        return self._check_output(output, keypoints, limits, elapsed)

    def _check_output(
        self, output: PlanOutput, keypoints: Keypoints, limits: Limits, elapsed: float
    ) -> PlanResult:
        traj = output.trajectory
        info = dict(output.info)
        if not isinstance(traj, Trajectory):
            return PlanResult(Status.INVALID_OUTPUT, None, elapsed, "_plan returned no Trajectory")
        if abs(traj.dt - self.dt) > 1e-12 * self.dt:
            return PlanResult(
                Status.INVALID_OUTPUT, None, elapsed, f"dt {traj.dt} differs from {self.dt}", info
            )
        if self.keeps_duration and abs(traj.duration - keypoints.duration) > self.dt / 2 + 1e-9:
            return PlanResult(
                Status.INVALID_OUTPUT,
                None,
                elapsed,
                f"duration {traj.duration:.4f} s differs from the keypoints' "
                f"{keypoints.duration:.4f} s",
                info,
            )
        errors = keypoint_errors(traj, keypoints)
        worst = float(errors.max())
        info["max_keypoint_error"] = worst
        problems = describe_limit_violations(traj, limits, self.enforced_limits)
        if worst > self.keypoint_tolerance + EXACT_KEYPOINT_TOL:
            k, j = np.unravel_index(int(errors.argmax()), errors.shape)
            problems.insert(
                0,
                f"{JOINT_NAMES[j]}: keypoint {k} missed by {worst:.3g} rad "
                f"> tolerance {self.keypoint_tolerance:.3g}",
            )
        if problems:
            return PlanResult(Status.LIMIT_VIOLATION, traj, elapsed, "; ".join(problems), info)
        return PlanResult(Status.OK, traj, elapsed, "", info)
