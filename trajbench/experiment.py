"""What an experiment is: its configuration, and the limits, trials and tasks it expands to.

Everything here is resolved before anything is written, so that bad input (a missing file, an
unknown planner, a bad planner argument) is refused with nothing stored. The runner
(:mod:`trajbench.runner`) executes and stores what :func:`build_tasks` returns.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from typing import TYPE_CHECKING, Any

from trajbench import registry
from trajbench.bounds import MAX_KEYPOINTS, MAX_PLAN_SAMPLES, MAX_SEEDS, largest
from trajbench.data.fit import FIT_MODES
from trajbench.errors import InputError
from trajbench.planner_options import resolve
from trajbench.robot import load_patient, load_profile, resolve_limits
from trajbench.tasks import Task, TrialInput
from trajbench.types import KEYPOINTS_DATA, OTHER_TRIALS, Limits

if TYPE_CHECKING:
    from trajbench.planners.base import PlannerSettings


@dataclass(frozen=True)
class ExperimentConfig:
    """What an experiment runs (stored with it as JSON).

    Attributes:
        planners: planner ids or names; ``("all",)`` for every registered planner.
        dataset: ``demo``, ``ue-adl:DIR``, or a file/folder path.
        subjects: only these subjects (None: all).
        side: only trials of this recorded arm, ``L`` or ``R`` (None: both).
        keypoints: number of keypoints K.
        seeds: number of seeds (0..seeds-1); deterministic planners run seed 0 only.
        dt: output sample period [s].
        fit: ``reject`` (refuse the dataset), ``clamp`` (clip and record) or ``record`` (keep
            the trial as an outcome: every run of it is ``infeasible`` with the reason) for a
            trial whose angles leave the range of motion.
        robot: robot profile name or path.
        patient: patient profile path, or None.
        profile: training budget of learning planners (``quick``, ``paper``); None: each
            planner's default (``quick``).
        planner_kwargs: per planner name, the user's settings overrides (resolved by
            :func:`trajbench.planner_options.resolve`).
        name: a label for the experiment.
    """

    planners: tuple[str, ...] = ("all",)
    dataset: str = "demo"
    subjects: tuple[str, ...] | None = None
    side: str | None = None
    keypoints: int = 20
    seeds: int = 1
    dt: float = 0.01
    fit: str = "reject"
    robot: str = "rehab4dof"
    patient: str | None = None
    profile: str | None = None
    planner_kwargs: dict[str, dict[str, Any]] = field(default_factory=dict)
    name: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ExperimentConfig:
        """The inverse of :meth:`to_dict` (as stored with an experiment).

        A config stored before a field existed takes that field's default.

        Raises:
            InputError: a key that is not a field, or a value of the wrong kind.
        """
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise InputError(f"unknown experiment fields {unknown}; valid: {names}",
                             field="config")  # fmt: skip
        values = dict(data)
        for key in ("planners", "subjects"):
            if values.get(key) is not None:
                values[key] = tuple(values[key])
        return cls(**values)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The fields, in declaration order."""
        return tuple(f.name for f in fields(cls))

    @property
    def limits(self) -> Limits:
        """The robot's limits, narrowed by the patient profile if one is given."""
        return resolve_limits(self.robot, self.patient)


def prepare_trials(config: ExperimentConfig, limits: Limits) -> list[TrialInput]:
    """Load the dataset and prepare every trial (mirror, fit, keypoints).

    Raises:
        InputError: for any bad file or value, before anything is written.
    """
    from trajbench.data.datasets import dataset_keypoints, load_dataset, prepare_trial
    from trajbench.data.ue_adl import task_motion_problem

    profile = load_profile(config.robot)
    series = load_dataset(
        config.dataset, subjects=config.subjects, side=config.side, profile=profile
    )
    speed_scale = load_patient(config.patient).speed_scale if config.patient else 1.0
    trials = []
    if config.fit not in FITS:
        raise InputError(f"fit must be one of {list(FITS)}, got {config.fit!r}", field="fit",
                         value=config.fit)  # fmt: skip
    for s in series:
        k = dataset_keypoints(config.dataset, config.keypoints, len(s.t))
        infeasible = ""
        unusable = task_motion_problem(s)
        if unusable and config.fit != "record":
            raise InputError(unusable, source=s.source, field="motion", value=s.trial_id)
        try:
            prepared = prepare_trial(s, limits, k=k, fit=_fit_mode(config.fit),
                                     speed_scale=speed_scale)  # fmt: skip
        except InputError as exc:
            if config.fit != "record" or exc.field not in ("q_min", "q_max"):
                raise
            infeasible = f"{exc.joint}: {exc.detail}" if exc.joint else exc.detail
            prepared = prepare_trial(s, limits, k=k, fit="clamp", speed_scale=speed_scale)
        trials.append(
            TrialInput(
                trial=prepared.trial_id,
                keypoints=prepared.keypoints,
                recorded=prepared.affected,
                fit=asdict(prepared.fit),
                notices=tuple(prepared.fit.notices(prepared.trial_id)) if not infeasible else (),
                infeasible=infeasible,
                unusable=unusable,
            )
        )
    ids = [t.trial for t in trials]
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})
        raise InputError(f"duplicate trial ids {dup}", source=config.dataset, field="trial")
    return with_other_trials(trials)


def with_other_trials(trials: Sequence[TrialInput]) -> list[TrialInput]:
    """The trials, each with the recordings of the other trials of its subject, task and arm.

    A trial whose source names no subject or no task has none (its group is unknown), and a
    trial the robot cannot do as recorded (``infeasible``) is nobody's demonstration.
    """
    groups: dict[tuple[str, str, str], list[TrialInput]] = {}
    for t in trials:
        rec = t.recorded
        if rec.subject and rec.task and not t.infeasible:
            groups.setdefault((rec.subject, rec.task, rec.side), []).append(t)
    out = []
    for t in trials:
        rec = t.recorded
        group = groups.get((rec.subject, rec.task, rec.side), [])
        others = tuple(o.recorded for o in group if o.trial != t.trial)
        out.append(replace(t, others=others) if others else t)
    return out


FITS = (*FIT_MODES, "record")
"""What :class:`ExperimentConfig`'s ``fit`` may be."""


def _fit_mode(fit: str) -> str:
    """The range-of-motion fit of one trial: ``record`` first tries ``reject``."""
    return "reject" if fit == "record" else fit


def with_ablation(planners: Sequence[str]) -> tuple[str, ...]:
    """The planner list with ``ppo`` replaced by Table 4's ablation variants.

    Raises:
        InputError: when ``ppo`` is not among the planners.
    """
    names = [s.name for s in registry.resolve(list(planners))]
    if "ppo" not in names:
        raise InputError(
            f"--ablation needs ppo among the planners, got {list(planners)}", field="ablation"
        )
    out: list[str] = []
    for name in names:
        out += list(registry.PPO_ABLATIONS) if name == "ppo" else [name]
    return tuple(out)


@dataclass(frozen=True)
class PlannerRun:
    """A planner as an experiment runs it: its registry entry and resolved settings.

    Attributes:
        spec: the registry entry.
        settings: the settings every run of the planner uses.
        seeds: the seeds it runs (one for a deterministic planner).
        planned_from: what of a trial it sees (``Planner.planned_from``).
    """

    spec: registry.PlannerSpec
    settings: PlannerSettings
    seeds: tuple[int, ...]
    planned_from: tuple[str, ...] = (KEYPOINTS_DATA,)


def resolve_planners(config: ExperimentConfig) -> list[PlannerRun]:
    """Every planner of the experiment with its settings, resolved once (no data is read).

    Raises:
        InputError: an unknown planner, a bad setting or a size beyond its bound.
    """
    check_sizes(config)
    out = []
    for spec in registry.resolve(list(config.planners)):
        overrides = config.planner_kwargs.get(spec.name, {})
        settings = resolve(spec, dt=config.dt, profile=config.profile, overrides=overrides)
        planned_from: tuple[str, ...] = (KEYPOINTS_DATA,)
        try:
            planner_class = spec.load()
            deterministic = planner_class.deterministic
            planned_from = tuple(planner_class.planned_from)
        except ImportError:  # recorded per run as MISSING_DEPENDENCY when the task runs
            deterministic = False
        seeds = (0,) if deterministic else tuple(range(config.seeds))
        out.append(PlannerRun(spec, settings, seeds, planned_from))
    return out


def build_tasks(
    config: ExperimentConfig,
    trials: Sequence[TrialInput],
    limits: Limits,
    planners: Sequence[PlannerRun] | None = None,
) -> list[Task]:
    """Every (trial, planner, seed) task; deterministic planners get seed 0 only.

    Args:
        config: the experiment.
        trials: its prepared trials.
        limits: its joint limits.
        planners: :func:`resolve_planners` of ``config``, when already resolved.

    Raises:
        InputError: a bad planner or setting, or a plan beyond the size bound.
    """
    planners = resolve_planners(config) if planners is None else planners
    # A planner that does not learn from the other trials gets tasks without them.
    alone = {t.trial: replace(t, others=()) if t.others else t for t in trials}
    tasks: list[Task] = []
    for run in planners:
        for trial in trials:
            check_samples(trial, run.settings.dt)
            given = trial if OTHER_TRIALS in run.planned_from else alone[trial.trial]
            tasks.extend(Task(given, run.spec, run.settings, seed, limits, run.planned_from)
                         for seed in run.seeds)  # fmt: skip
    return tasks


def check_sizes(config: ExperimentConfig) -> None:
    """Refuse sizes that cannot finish (:mod:`trajbench.bounds`), before any work.

    Raises:
        InputError: naming the field, the value and the largest accepted.
    """
    if isinstance(config.seeds, bool) or not isinstance(config.seeds, int) or config.seeds < 1:
        raise InputError(f"seeds must be at least 1, got {config.seeds}", field="seeds")
    if config.seeds > MAX_SEEDS:
        raise InputError(largest("seeds", config.seeds, MAX_SEEDS), field="seeds",
                         value=config.seeds)  # fmt: skip
    if config.keypoints is not None and config.keypoints > MAX_KEYPOINTS:
        raise InputError(largest("keypoints", config.keypoints, MAX_KEYPOINTS),
                         field="keypoints", value=config.keypoints)  # fmt: skip


def check_samples(trial: TrialInput, dt: float) -> None:
    """Refuse a plan of more than :data:`~trajbench.bounds.MAX_PLAN_SAMPLES` samples.

    Raises:
        InputError: naming the trial, its duration and the shortest ``dt`` accepted for it.
    """
    duration = trial.keypoints.duration
    if duration / dt + 1 > MAX_PLAN_SAMPLES:
        shortest = duration / (MAX_PLAN_SAMPLES - 1)
        raise InputError(
            f"a plan of {duration:g} s at dt {dt:g} s has {duration / dt + 1:.0f} samples, beyond "
            f"the largest accepted, {MAX_PLAN_SAMPLES}: use dt >= {shortest:.3g} s",
            source=trial.trial,
            field="dt",
            value=dt,
        )
