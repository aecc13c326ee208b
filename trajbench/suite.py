"""The task suite: every task of UE-ADL with every planner, one experiment a task in one results
file, and the leaderboard across them.

Each task's experiment is an ordinary one (``trajbench report``, ``check`` and ``export`` read
it), named ``suite:TASK_ID``; a suite is resumed task by task as a sweep is (an experiment that
completed is reused, one that was stopped is continued). Trials the robot cannot do as recorded
are kept as outcomes (``fit="record"``): every planner's run of such a trial is ``infeasible``
with the reason, so that a task's success rate counts them for every planner alike.

The leaderboard (:func:`leaderboard`) is a planner x task matrix, as OMPL's Planner Arena and
D4RL report: success rate (OK runs of all), keypoint RMSE, a normalised jerk score (0 =
``quintic``, 100 = the eq. 14 optimum of the same keypoints and times, as D4RL normalises
between a reference and an expert), SPARC, LDLJ, the executed tracking error (MuJoCo, when
validated), the peak muscle stretch velocities (myoArm, when replayed there) and the median plan
time; each figure with its paired 95 % interval against
``quintic`` at the subject level (the trials of a subject averaged first, then a bootstrap over
subjects), the failures beside it, and the mean rank over tasks.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from trajbench.data.adl import TASKS, adl_task
from trajbench.errors import InputError
from trajbench.executors import Executor
from trajbench.experiment import ExperimentConfig
from trajbench.metrics.catalogue import RAD_TO_DEG
from trajbench.report.claims import ClaimResult, change_cell, check_claims, learning_reference
from trajbench.report.data import BASELINE_PLANNER, OK_STATUS, PAPER_PLANNER, load_report_data
from trajbench.report.runset import PairedComparison, build_run_set, jerk_scores
from trajbench.report.stats import bootstrap_interval
from trajbench.report.tables import paper_pct
from trajbench.runner import run_or_reuse
from trajbench.store import RESULTS_FILE, ResultsStore

SUITE_PREFIX = "suite:"
"""Name prefix of a suite's experiments: ``suite:ue-adl/drinking/v1``."""

RANK_METRIC = "jerk_score"
"""The leaderboard's ranking column (higher is better)."""


@dataclass(frozen=True)
class Column:
    """One figure of the leaderboard.

    Attributes:
        key: the column's name.
        title: its heading, with the unit.
        metric: the stored metric it reads (``joint`` "all"), or ``""`` for a derived one.
        scale: display scale (rad -> deg).
        higher_is_better: the direction of an improvement.
        source: ``plan``, ``mujoco`` or ``myoarm``.
    """

    key: str
    title: str
    metric: str
    scale: float = 1.0
    higher_is_better: bool = False
    source: str = "plan"


COLUMNS: tuple[Column, ...] = (
    Column("keypoint_rmse", "keypoint RMSE [deg]", "rmse_keypoints", RAD_TO_DEG),
    Column("jerk_score", "jerk score (0 quintic, 100 eq. 14 optimum)", "", 1.0, True),
    Column("sparc", "SPARC", "sparc", 1.0, True),
    Column("ldlj", "LDLJ", "ldlj", 1.0, True),
    Column(
        "tracking_rms",
        "executed tracking RMS [deg] (MuJoCo)",
        "exec_rms_err",
        RAD_TO_DEG,
        False,
        "mujoco",
    ),
    Column(
        "elbow_stretch",
        "peak elbow-flexor stretch velocity [mm/s] (myoArm)",
        "myo_peak_stretch_vel_elbow_flexors",
        1e3,
        False,
        "myoarm",
    ),
    Column(
        "shoulder_stretch",
        "peak shoulder-muscle stretch velocity [mm/s] (myoArm)",
        "myo_peak_stretch_vel_shoulder",
        1e3,
        False,
        "myoarm",
    ),
)
"""The leaderboard's figures besides success rate and plan time."""


@dataclass(frozen=True)
class SuiteConfig:
    """What a suite runs.

    Attributes:
        dataset_dir: the UE-ADL folder of subject folders.
        tasks: task ids (default: every task of :data:`~trajbench.data.adl.TASKS`).
        experiment: the settings every task's experiment shares (planners, subjects, side,
            seeds, dt, robot, patient, profile, planner options); its ``dataset`` and ``name``
            are set per task.
        keypoints: K for every task, or None for each task's own default
            (:attr:`~trajbench.data.adl.AdlTask.default_keypoints`, ``docs/tasks.md``).
    """

    dataset_dir: str
    tasks: tuple[str, ...] = tuple(TASKS)
    experiment: ExperimentConfig = field(default_factory=lambda: ExperimentConfig(fit="record"))
    keypoints: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "tasks", tuple(adl_task(t).id for t in self.tasks))
        if len(set(self.tasks)) != len(self.tasks):
            raise InputError(f"a task is given twice: {list(self.tasks)}", field="tasks")
        if not Path(self.dataset_dir).is_dir():
            raise InputError("no such UE-ADL folder", source=self.dataset_dir, field="dataset")

    def task_config(self, task: str) -> ExperimentConfig:
        """The experiment of one task."""
        k = self.keypoints if self.keypoints is not None else adl_task(task).default_keypoints
        return replace(self.experiment, dataset=f"{task}:{self.dataset_dir}",
                       name=f"{SUITE_PREFIX}{task}", keypoints=k)  # fmt: skip


@dataclass(frozen=True)
class SuiteOutcome:
    """What a suite run did.

    Attributes:
        experiments: per task id, its experiment's id.
        replayed: runs whose plan the replay tried (``validate``), over every task.
        not_replayed: of those, the runs that could not be replayed.
    """

    experiments: dict[str, int]
    replayed: int = 0
    not_replayed: int = 0


def run_suite(
    config: SuiteConfig,
    out_dir: str | Path,
    *,
    executor: Executor | None = None,
    progress: bool = True,
    resume: bool = False,
    validate: str | None = None,
    plants: int = 0,
) -> SuiteOutcome:
    """Run every task's experiment (reused when complete and ``resume``), optionally replayed.

    Args:
        config: the suite.
        out_dir: the results folder (one ``results.sqlite`` for every task).
        executor: where the runs run (default: this process).
        progress: progress bars on stderr.
        resume: reuse each task's complete experiment and continue a stopped one.
        validate: ``"mujoco"`` to replay every plan of a new experiment on the MuJoCo model,
            ``"myoarm"`` on the musculoskeletal myoArm.
        plants: with ``validate="mujoco"``, also replay on a seeded family of this many plants
            (:func:`~trajbench.validate.family.plant_family`); the leaderboard then says on how
            many plants each planner's tracking differs from ``quintic``'s.

    Returns:
        The experiments, and how many runs the replay tried and could not do.
    """
    from trajbench.experiment import resolve_planners

    for task in config.tasks:  # every setting checked before the first task runs
        resolve_planners(config.task_config(task))
    db = Path(out_dir) / RESULTS_FILE
    out: dict[str, int] = {}
    replayed = not_replayed = 0
    for task in config.tasks:
        exp = config.task_config(task)
        eid, ran = run_or_reuse(exp, out_dir, executor=executor, progress=progress,
                                resume=resume, command="trajbench suite")  # fmt: skip
        if ran and validate:
            from trajbench.validate.results import validate_results

            summary = validate_results(db, source=validate, experiment_id=eid,
                                       progress=progress, render=False, plants=plants)  # fmt: skip
            replayed += summary.attempted
            not_replayed += len(summary.failed)
        out[task] = eid
    return SuiteOutcome(out, replayed, not_replayed)


@dataclass(frozen=True)
class Cell:
    """One planner's figure on one task.

    Attributes:
        mean: the mean over the task's run set (display units), NaN when none.
        low: the paired interval's low end against ``quintic`` (of the difference), or NaN.
        high: its high end, or NaN.
        n: the number of trials behind the mean.
    """

    mean: float
    low: float = math.nan
    high: float = math.nan
    n: int = 0


@dataclass(frozen=True)
class TaskResult:
    """One task's leaderboard rows.

    Attributes:
        task: the task id.
        experiment_id: its experiment.
        trials: its number of trials; ``subjects``: of subjects.
        runs: per planner, its number of runs; ``ok``: of OK runs.
        failures: per planner, ``status x count`` of the runs not OK.
        cells: per (planner, column key), the figure.
        plan_time_ms: per planner, the median plan time [ms].
        claims: the paper's headline claims on this task, every reading, as the task's report
            checks them (``ppo`` against ``quintic``, and against the reference it corrected:
            what the learning adds); empty without runs of both.
        versions: the package versions the experiment ran with (as stored with it).
        family: per planner, on how many plants of the stored plant family its executed
            tracking RMS is lower or higher than ``quintic``'s (empty: no family).
    """

    task: str
    experiment_id: int
    trials: int
    subjects: int
    runs: Mapping[str, int]
    ok: Mapping[str, int]
    failures: Mapping[str, str]
    cells: Mapping[tuple[str, str], Cell]
    plan_time_ms: Mapping[str, float]
    claims: tuple[ClaimResult, ...] = ()
    family: Mapping[str, str] = field(default_factory=dict)
    versions: Mapping[str, str] = field(default_factory=dict)

    def success(self, planner: str) -> float:
        """OK runs of all runs [%]."""
        runs = self.runs.get(planner, 0)
        return 100.0 * self.ok.get(planner, 0) / runs if runs else math.nan


def _subject(trial: str) -> str:
    return trial.split("/", 1)[0]


def _paired_subject_interval(diff: pd.Series) -> tuple[float, float]:
    """The bootstrap interval of the mean over subjects of each subject's mean difference."""
    per_subject = diff.groupby([_subject(str(t)) for t in diff.index]).mean()
    return bootstrap_interval(per_subject.to_numpy(dtype=float))


def task_result(store: ResultsStore, task: str, experiment_id: int) -> TaskResult:
    """The leaderboard rows of one task's experiment."""
    data = load_report_data(store, experiment_id)
    plan_set = build_run_set(data)
    sets = {"plan": plan_set}
    for source in dict.fromkeys(c.source for c in COLUMNS if c.source in data.sources):
        sets[source] = build_run_set(data, source=source)
    runs = data.runs
    cells: dict[tuple[str, str], Cell] = {}
    for label in data.planners:
        for col in COLUMNS:
            run_set = sets.get(col.source)
            if run_set is None or label not in run_set.labels:
                continue
            if col.key == "jerk_score":
                values = (
                    jerk_scores(run_set, label)
                    if BASELINE_PLANNER in run_set.labels
                    else pd.Series(dtype=float)
                )
                base = pd.Series(0.0, index=values.index)  # fmt: skip
            else:
                values = run_set.series(label, col.metric, "all") * col.scale
                base = run_set.series(BASELINE_PLANNER, col.metric, "all") * col.scale
            if values.empty:
                continue
            low = high = math.nan
            if label != BASELINE_PLANNER and not base.empty:
                diff = (values - base).dropna()
                if len(diff):
                    low, high = _paired_subject_interval(diff)
            cells[(label, col.key)] = Cell(float(values.mean()), low, high, len(values))
    family = _family_tracking(data, [str(p) for p in data.planners])
    failures: dict[str, str] = {}
    for name, group in runs[runs["status"] != OK_STATUS].groupby("label", sort=False):
        counts = group.groupby("status").size()
        failures[str(name)] = ", ".join(f"{s} x{n}" for s, n in counts.items())
    times = runs.groupby("label")["plan_time_s"].median()
    claims: tuple[ClaimResult, ...] = ()
    if {PAPER_PLANNER, BASELINE_PLANNER} <= set(plan_set.labels):
        reference = learning_reference(runs[runs["label"] == PAPER_PLANNER]["settings"])
        executed = {source: build_run_set(data, source=source) for source in data.sources}
        plants = [build_run_set(data, source=source) for source in data.family_sources]
        claims = tuple(check_claims(plan_set, executed, reference, family=plants))
    return TaskResult(
        task=task,
        experiment_id=experiment_id,
        trials=len(data.trials),
        subjects=len({_subject(str(t)) for t in data.trials["trial"]}),
        runs={str(k): int(v) for k, v in runs.groupby("label").size().items()},
        ok={
            str(k): int(v)
            for k, v in runs[runs["status"] == OK_STATUS].groupby("label").size().items()
        },
        failures=failures,
        cells=cells,
        plan_time_ms={str(k): 1e3 * float(v) for k, v in times.items() if np.isfinite(v)},
        claims=claims,
        family=family,
        versions={str(k): str(v) for k, v in data.experiment["versions"].items()},
    )


def _family_tracking(data: Any, planners: Sequence[str]) -> dict[str, str]:
    """Per planner but ``quintic``: on how many plants its executed tracking RMS is lower than
    ``quintic``'s (the paired subject-level interval of the difference below 0), higher (above
    0), or neither (across 0), as ``lower on 8 of 8 plants``."""
    col = next(c for c in COLUMNS if c.source == "mujoco")
    sets = [build_run_set(data, source=s) for s in data.family_sources]
    out: dict[str, str] = {}
    for label in planners:
        if label == BASELINE_PLANNER or not sets:
            continue
        found = []
        for run_set in sets:
            if not {label, BASELINE_PLANNER} <= set(run_set.labels):
                continue
            diff = (run_set.series(label, col.metric, "all")
                    - run_set.series(BASELINE_PLANNER, col.metric, "all")).dropna()  # fmt: skip
            if len(diff) < 2:
                continue
            low, high = _paired_subject_interval(diff)
            found.append("lower" if high < 0 else "higher" if low > 0 else "no clear difference")
        counts = {v: found.count(v) for v in dict.fromkeys(found)}
        out[label] = ", ".join(f"{v} on {n}" for v, n in counts.items()) + f" of {len(sets)} plants"
    return out


@dataclass(frozen=True)
class Leaderboard:
    """Every task's rows and the mean rank over tasks.

    Attributes:
        tasks: per task, its result, in suite order.
        planners: every planner label, in first order.
        mean_rank: per planner, its mean rank by :data:`RANK_METRIC` over the tasks it ran on
            (1 is best; ties share the mean rank).
    """

    tasks: tuple[TaskResult, ...]
    planners: tuple[str, ...]
    mean_rank: Mapping[str, float]


def leaderboard(db_path: str | Path, experiments: Mapping[str, int]) -> Leaderboard:
    """The leaderboard of a suite's experiments (task id -> experiment id)."""
    with ResultsStore(db_path, must_exist=True) as store:
        results = tuple(task_result(store, t, e) for t, e in experiments.items())
    planners: list[str] = []
    for r in results:
        planners += [p for p in r.runs if p not in planners]
    ranks: dict[str, list[float]] = {p: [] for p in planners}
    for r in results:
        scores = pd.Series({p: r.cells[(p, RANK_METRIC)].mean for p in planners
                            if (p, RANK_METRIC) in r.cells})  # fmt: skip
        for p, rank in scores.rank(ascending=False, method="average").items():
            ranks[str(p)].append(float(rank))
    mean_rank = {p: float(np.mean(v)) for p, v in ranks.items() if v}
    return Leaderboard(results, tuple(planners), mean_rank)


ZERO = 1e-9
"""Figures smaller than this in size print as 0 (round-off of exact interpolants)."""


def _fmt(value: float, digits: int = 3) -> str:
    if not np.isfinite(value):
        return "–"
    return "0" if abs(value) < ZERO else f"{value:.{digits}g}"


def _cell(cell: Cell | None) -> str:
    if cell is None:
        return "–"
    text = f"{_fmt(cell.mean)}"
    if np.isfinite(cell.low):
        text += f" [{_fmt(cell.low, 2)}, {_fmt(cell.high, 2)}]"
    return text


def leaderboard_markdown(board: Leaderboard, settings: Mapping[str, Any] | None = None) -> str:
    """The leaderboard as markdown: one table a task, then the mean rank (and the settings)."""
    lines = ["# trajbench task suite: leaderboard", ""]
    lines += [
        "Per task and planner: success (OK runs of all), the mean of each figure over the task's"
        " run set (the trials every compared planner ran OK) and, in brackets, the paired 95 %"
        " interval of its difference to `quintic` at the subject level (each subject's trials"
        " averaged, then a bootstrap over subjects). Jerk score: 0 is `quintic`, 100 the eq. 14"
        " minimum-jerk optimum of the same keypoints and times under the robot's limits; a plan"
        " outside eq. 14's set (end accelerations not zero, as the clamped cubic `spline`) can"
        " score above 100, and the score is not defined where that optimum does not exist"
        " (its ratio row is absent: see each experiment's report).",
        "",
    ]
    with_family = any(r.family for r in board.tasks)
    heads = ["planner", "success", *(c.title for c in COLUMNS), "plan time [ms]", "not OK"]
    heads += ["executed tracking vs quintic across the plant family"] if with_family else []
    for r in board.tasks:
        lines += [f"## {r.task} (experiment {r.experiment_id}: {r.trials} trials of "
                  f"{r.subjects} subjects)", "", "| " + " | ".join(heads) + " |",
                  "|" + "---|" * len(heads)]  # fmt: skip
        for p in board.planners:
            if p not in r.runs:
                continue
            row = [p, f"{r.ok.get(p, 0)}/{r.runs[p]} ({_fmt(r.success(p), 3)} %)"]
            row += [_cell(r.cells.get((p, c.key))) for c in COLUMNS]
            row += [_fmt(r.plan_time_ms.get(p, math.nan)), r.failures.get(p, "")]
            row += [r.family.get(p, "–")] if with_family else []
            lines.append("| " + " | ".join(row) + " |")
        lines.append("")
    lines += ["## Mean rank over tasks (by jerk score; 1 is best)", "",
              "| planner | mean rank | tasks |", "|---|---|---|"]  # fmt: skip
    for p in sorted(board.mean_rank, key=lambda q: board.mean_rank[q]):
        n = sum((p, RANK_METRIC) in r.cells for r in board.tasks)
        lines.append(f"| {p} | {board.mean_rank[p]:.2f} | {n} |")
    lines += _claims_markdown(board)
    versions = _versions(board)
    if versions:
        lines += ["", "## Versions", "", "| package | version |", "|---|---|"]
        lines += [f"| {k} | {v} |" for k, v in versions.items()]
    if settings:
        lines += ["", "## Settings", "", "| planner | settings |", "|---|---|"]
        lines += [f"| {p} | `{s}` |" for p, s in settings.items()]
    return "\n".join(lines) + "\n"


def _versions(board: Leaderboard) -> dict[str, str]:
    """The package versions of the tasks' experiments; a package whose version differs between
    tasks lists them all (``1.2 (drinking), 1.3 (comb hair)``)."""
    found: dict[str, dict[str, list[str]]] = {}
    for r in board.tasks:
        for name, version in r.versions.items():
            found.setdefault(name, {}).setdefault(version, []).append(adl_task(r.task).name)
    out = {}
    for name in sorted(found):
        by_version = found[name]
        out[name] = (next(iter(by_version)) if len(by_version) == 1 else ", ".join(
            f"{v} ({', '.join(tasks)})" for v, tasks in by_version.items()))  # fmt: skip
    return out


def _change(c: PairedComparison | None) -> tuple[float, float, float, int]:
    """A paired comparison's mean of joints: mean, interval [%] and trials (NaN, 0: none)."""
    if c is None or c.mean is None:
        return math.nan, math.nan, math.nan, 0
    return c.mean.mean, c.mean.ci[0], c.mean.ci[1], int(c.mean.n)


def _claims_markdown(board: Leaderboard) -> list[str]:
    """Per task, the paper's headline claims and what the learning adds (empty without ppo)."""
    rows = [(r, c) for r in board.tasks for c in r.claims if c.reading.run_set is not None]
    if not rows:
        return []
    family = any(c.family for _, c in rows)
    lines = ["", f"## The paper's claims per task ({PAPER_PLANNER} vs {BASELINE_PLANNER})", "",
             f"Each task's claims check (`trajbench report --experiment ID`): the mean over the"
             f" joints of the per-trial % change of {PAPER_PLANNER} against {BASELINE_PLANNER}"
             f" with its 95 % interval, the paper's figure and the verdict, and beside it what"
             f" the learning adds: {PAPER_PLANNER} against the reference spline it corrected"
             f" (same trials, paired). Reading R1 is the planned trajectory, R2 the executed"
             f" motion, R3 the executed tracking error." + (" Across the plant family: each"
             " executed verdict on mujoco replayed on every plant of the stored family"
             " (docs/validation.md)." if family else ""), "",
             "| task | reading | SD of | trials | change | paper | verdict | learning adds"
             " (vs reference) |" + (" across the plant family |" if family else ""),
             "|---|---|---|---|---|---|---|---|" + ("---|" if family else "")]  # fmt: skip
    for r, c in rows:
        n = _change(c.change)[3]
        line = (f"| {r.task} | {c.reading.label} | {c.claim.quantity} | {n} | "
                f"{change_cell(c.change)} | {paper_pct(c.claim.change_pct)} | {c.verdict} | "
                f"{change_cell(c.learning)} ({c.learning_reference}) |")  # fmt: skip
        lines.append(line + (f" {c.family_agreement or '–'} |" if family else ""))
    return lines


def leaderboard_frame(board: Leaderboard) -> pd.DataFrame:
    """The leaderboard in long form: task, planner, figure, mean, low, high, n."""
    rows = []
    for r in board.tasks:
        for p in board.planners:
            if p not in r.runs:
                continue
            rows.append((r.task, p, "success_pct", r.success(p), math.nan, math.nan, r.runs[p]))
            rows.append((r.task, p, "plan_time_ms", r.plan_time_ms.get(p, math.nan), math.nan,
                         math.nan, r.runs[p]))  # fmt: skip
            for c in COLUMNS:
                cell = r.cells.get((p, c.key))
                if cell is not None:
                    rows.append((r.task, p, c.key, cell.mean, cell.low, cell.high, cell.n))
        for claim in r.claims:
            if claim.reading.run_set is None:
                continue
            tag = f"{claim.reading.reading.key}:{claim.reading.source}:{claim.metric}"
            for name, comparison in (("claim_change_pct", claim.change),
                                     ("learning_change_pct", claim.learning)):  # fmt: skip
                mean, low, high, n = _change(comparison)
                rows.append((r.task, PAPER_PLANNER, f"{name}:{tag}", mean, low, high, n))
    return pd.DataFrame(rows, columns=["task", "planner", "figure", "mean", "low", "high", "n"])


def planner_settings(db_path: str | Path, experiments: Mapping[str, int]) -> dict[str, str]:
    """Per planner id, its settings as they ran (the first task's first run), for the board."""
    out: dict[str, str] = {}
    with ResultsStore(db_path, must_exist=True) as store:
        for eid in experiments.values():
            runs = store.runs(eid)
            first = runs.drop_duplicates("planner_id")
            for run_id, planner_id, params in zip(first["id"], first["planner_id"],
                                                  first["params_json"], strict=True):  # fmt: skip
                if str(planner_id) not in out:
                    settings = store.run_settings(int(run_id))
                    out[str(planner_id)] = str(settings.to_dict() if settings else params)
    return out


def write_leaderboard(db_path: str | Path, experiments: Mapping[str, int],
                      out_dir: str | Path) -> tuple[Path, Path]:  # fmt: skip
    """Write ``leaderboard.md`` and ``leaderboard.csv`` into ``out_dir``; returns both paths."""
    board = leaderboard(db_path, experiments)
    out = Path(out_dir)
    md = out / "leaderboard.md"
    md.write_text(leaderboard_markdown(board, planner_settings(db_path, experiments)),
                  encoding="utf-8")  # fmt: skip
    csv = out / "leaderboard.csv"
    leaderboard_frame(board).to_csv(csv, index=False)
    return md, csv


def suite_tasks(values: Sequence[str] | str | None) -> tuple[str, ...]:
    """Task ids from ``all``, a comma-separated string or a list (ids or names).

    Raises:
        InputError: an unknown task, with the known ids.
    """
    if values is None or values == "all" or values == ("all",):
        return tuple(TASKS)
    items = values.split(",") if isinstance(values, str) else list(values)
    return tuple(adl_task(v.strip()).id for v in items if v.strip())
