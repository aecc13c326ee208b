"""What an experiment is: its configuration, and the limits, trials and tasks it expands to.

Everything here is resolved before anything is written, so that bad input (a missing file, an
unknown planner, a bad planner argument) is refused with nothing stored. The runner
(:mod:`trajbench.runner`) executes and stores what :func:`build_tasks` returns.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from trajbench import registry
from trajbench.errors import InputError
from trajbench.robot import load_patient, load_profile, resolve_limits
from trajbench.tasks import Task, TrialInput
from trajbench.types import Limits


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
        fit: ``reject`` or ``clamp`` angles outside the range of motion.
        robot: robot profile name or path.
        patient: patient profile path, or None.
        profile: training budget of learning planners, ``quick`` or ``paper``.
        planner_kwargs: per planner name, constructor arguments.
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
    profile: str = "quick"
    planner_kwargs: dict[str, dict[str, Any]] = field(default_factory=dict)
    name: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return asdict(self)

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

    profile = load_profile(config.robot)
    series = load_dataset(
        config.dataset, subjects=config.subjects, side=config.side, profile=profile
    )
    speed_scale = load_patient(config.patient).speed_scale if config.patient else 1.0
    trials = []
    for s in series:
        k = dataset_keypoints(config.dataset, config.keypoints, len(s.t))
        prepared = prepare_trial(s, limits, k=k, fit=config.fit, speed_scale=speed_scale)
        trials.append(
            TrialInput(
                trial=prepared.trial_id,
                keypoints=prepared.keypoints,
                recorded=prepared.affected,
                fit=asdict(prepared.fit),
                notices=tuple(prepared.fit.notices(prepared.trial_id)),
            )
        )
    ids = [t.trial for t in trials]
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})
        raise InputError(f"duplicate trial ids {dup}", source=config.dataset, field="trial")
    return trials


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


def planner_kwargs(config: ExperimentConfig, spec: registry.PlannerSpec) -> dict[str, Any]:
    """Constructor arguments of a planner in this experiment (dt, profile, user overrides)."""
    kwargs: dict[str, Any] = {"dt": config.dt}
    if spec.load().takes_profile:
        kwargs["profile"] = config.profile
    kwargs.update(config.planner_kwargs.get(spec.name, {}))
    return kwargs


def build_tasks(
    config: ExperimentConfig, trials: Sequence[TrialInput], limits: Limits
) -> list[Task]:
    """Every (trial, planner, seed) task; deterministic planners get seed 0 only.

    Raises:
        InputError: an unknown planner id or bad planner arguments (checked by constructing each
            planner once).
    """
    specs = registry.resolve(list(config.planners))
    if config.seeds < 1:
        raise InputError(f"seeds must be at least 1, got {config.seeds}", field="seeds")
    tasks = []
    for spec in specs:
        try:
            kwargs = planner_kwargs(config, spec)
            planner = registry.make(spec.id, **kwargs)
        except ImportError:  # recorded per run as MISSING_DEPENDENCY when the task runs
            kwargs, planner = {"dt": config.dt}, None
        seeds = range(config.seeds) if planner is None or not planner.deterministic else range(1)
        for trial in trials:
            for seed in seeds:
                tasks.append(Task(trial, spec, kwargs, seed, limits))
    return tasks
