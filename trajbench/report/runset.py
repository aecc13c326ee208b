"""One run set: the trials on which every compared planner ran OK, and the paired comparisons
made on them.

Every table, figure and verdict of the report, and the summary of ``trajbench run``, compares
planners on the same trials (``docs/report.md``):

- a planner (a run label) is *compared* when it has at least one OK run; one without any is left
  out and named;
- a trial *enters* the run set when every run of every compared planner on it is OK (for an
  executed source, ``mujoco`` or ``link``, also validated: it has metrics of that source);
- each planner's value on a trial is the mean over its seeds; statistics are over the trials;
- every run that does not contribute is an :class:`ExcludedRun`, with the reason.

:func:`paired_comparison` then gives, for any metric and source, a planner's per-trial % change
against the baseline planner per joint, with mean, SD, the subject-clustered bootstrap interval
and its p-value, Holm-corrected over the joints asked (:mod:`trajbench.report.stats`; the report
corrects over a wider family, :func:`trajbench.report.tables.compare_planners`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from trajbench.errors import InputError
from trajbench.report.data import BASELINE_PLANNER, JOINTS, OK_STATUS, ReportData
from trajbench.report.stats import (
    BOOTSTRAP_SEED,
    CONFIDENCE,
    N_RESAMPLES,
    ChangeSummary,
    derived_seed,
    percent_change,
    summarize_change,
    summarize_pct,
    with_holm,
)

PLAN_SOURCE = "plan"
"""The source of a planned trajectory's metrics."""

MEAN_OF_JOINTS = "mean"
"""The joint label of the mean over J1..J4 of each trial's % change."""


@dataclass(frozen=True)
class ExcludedRun:
    """A run that does not enter the comparison.

    Attributes:
        label: its planner label.
        trial: its trial.
        seed: its seed.
        status: its status.
        reason: why it is out (its own status, not validated, or another planner's failure on
            the same trial).
    """

    label: str
    trial: str
    seed: int
    status: str
    reason: str


@dataclass(frozen=True)
class RunSet:
    """The trials every compared planner ran OK, with each planner's per-trial values.

    Attributes:
        source: ``plan``, or an executed source (``mujoco``, ``mujoco-servo``, ``link``).
        labels: the compared planner labels, in report order.
        left_out: labels without a single OK (validated) run, left out of the comparison.
        trials: the trials of the set, sorted.
        all_trials: every trial of the experiment.
        excluded: the runs that do not contribute.
        values: metric values averaged over the seeds of each trial, indexed by (label, metric,
            joint, trial), set trials and compared labels only (SI units; NaN values left out).
        run_ids: per (label, trial) of the set, the ids of its runs, by seed.
        runs_total: per label, its number of runs (any status).
        subjects: per trial of the experiment, its subject (the unit of inference).
        comparisons: the paired comparisons made on the set so far, by their arguments
            (:func:`paired_comparison` makes each once: the tables, figures and claims check
            ask for many of the same).
    """

    source: str
    labels: tuple[str, ...]
    left_out: tuple[str, ...]
    trials: tuple[str, ...]
    all_trials: tuple[str, ...]
    excluded: tuple[ExcludedRun, ...]
    values: pd.Series
    run_ids: dict[tuple[str, str], tuple[int, ...]] = field(default_factory=dict)
    runs_total: dict[str, int] = field(default_factory=dict)
    subjects: dict[str, str] = field(default_factory=dict)

    def subject_of(self, trial: str) -> str:
        """The subject of a trial: the stored one, else the trial id's part before ``/``."""
        return self.subjects.get(trial) or trial.split("/", 1)[0]

    @property
    def n_subjects(self) -> int:
        """The subjects of the set's trials."""
        return len({self.subject_of(t) for t in self.trials})

    comparisons: dict[tuple[Any, ...], PairedComparison] = field(
        default_factory=dict, compare=False, repr=False
    )

    def series(self, label: str, metric: str, joint: str) -> pd.Series:
        """One metric of one planner on the set's trials (indexed by trial; finite values)."""
        try:
            out = self.values.loc[(label, metric, joint)]
        except KeyError:
            return pd.Series(dtype=float)
        return out if isinstance(out, pd.Series) else pd.Series(dtype=float)

    def stats(self, label: str, metric: str, joint: str) -> tuple[float, float, int]:
        """(mean, sample SD, n) of one metric over the set's trials (NaN when undefined)."""
        s = self.series(label, metric, joint)
        n = len(s)
        mean = float(s.mean()) if n else float("nan")
        sd = float(s.std(ddof=1)) if n > 1 else float("nan")
        return mean, sd, n

    def pairs(
        self, label: str, baseline: str, metric: str, joint: str
    ) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        """(trials, planner values (n,), baseline values (n,)) where both have a finite value."""
        mine = self.series(label, metric, joint)
        base = self.series(baseline, metric, joint)
        common = sorted(mine.index.intersection(base.index))
        return tuple(common), mine[common].to_numpy(float), base[common].to_numpy(float)

    def ok_runs(self, label: str) -> int:
        """The number of runs of a label that enter the set."""
        return sum(len(ids) for (lab, _t), ids in self.run_ids.items() if lab == label)

    def excluded_of(self, label: str) -> list[ExcludedRun]:
        """The excluded runs of one label."""
        return [e for e in self.excluded if e.label == label]

    def describe(self) -> str:
        """One sentence: trials in the set, runs excluded, planners left out."""
        text = (
            f"{len(self.trials)} of {len(self.all_trials)} trials enter the comparison"
            f" ({self.source}, {_count(self.n_subjects, 'subject')}): those on which every run"
            " of every compared planner is OK"
        )
        if self.source != PLAN_SOURCE:
            text += " and validated"
        text += f"; {len(self.excluded)} runs excluded"
        if self.left_out:
            text += f"; left out (no OK run): {', '.join(self.left_out)}"
        return text + "."


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def build_run_set(
    data: ReportData, labels: Sequence[str] | None = None, source: str = PLAN_SOURCE
) -> RunSet:
    """The run set of some planners of an experiment.

    Args:
        data: the experiment.
        labels: the planner labels to compare (default: the main comparison, ``data.planners``).
        source: ``plan`` or an executed source.
    """
    labels = list(data.planners if labels is None else labels)
    runs = data.runs[data.runs["label"].isin(labels)]
    all_trials = tuple(sorted(str(t) for t in data.trials["trial"]))
    metrics = data.metrics[data.metrics["source"] == source]
    validated = set(metrics["run_id"].astype(int)) if source != PLAN_SOURCE else None

    def run_ok(run: pd.Series) -> bool:
        if run["status"] != OK_STATUS:
            return False
        return validated is None or int(run["id"]) in validated

    ok = runs.apply(run_ok, axis=1) if len(runs) else pd.Series(dtype=bool)
    compared = [lab for lab in labels if bool(ok[runs["label"] == lab].any())]
    left_out = tuple(lab for lab in labels if lab not in compared)
    broken: dict[str, list[str]] = {}  # trial -> what keeps it out
    for trial in all_trials:
        for lab in compared:
            mask = (runs["trial"] == trial) & (runs["label"] == lab)
            if not mask.any():
                broken.setdefault(trial, []).append(f"{lab} has no run")
            elif not ok[mask].all():
                bad = runs[mask & ~ok]
                states = sorted({_state(r, validated) for _, r in bad.iterrows()})
                broken.setdefault(trial, []).append(f"{lab} {'/'.join(states)}")
    trials = tuple(t for t in all_trials if t not in broken)
    excluded = []
    run_ids: dict[tuple[str, str], tuple[int, ...]] = {}
    for _, run in runs.sort_values(["label", "trial", "seed"]).iterrows():
        lab, trial = str(run["label"]), str(run["trial"])
        if lab in left_out or not run_ok(run):
            reason = "no OK run of this planner" if lab in left_out else _state(run, validated)
        elif trial in broken:
            reason = "trial left out: " + "; ".join(broken[trial])
        else:
            run_ids[(lab, trial)] = (*run_ids.get((lab, trial), ()), int(run["id"]))
            continue
        excluded.append(ExcludedRun(lab, trial, int(run["seed"]), str(run["status"]), reason))
    kept = {i for ids in run_ids.values() for i in ids}
    rows = metrics[metrics["run_id"].astype(int).isin(kept)]
    rows = rows[np.isfinite(rows["value"].astype(float))]
    values = rows.groupby(["label", "metric", "joint", "trial"])["value"].mean()
    totals = {lab: int((runs["label"] == lab).sum()) for lab in labels}
    subjects = {str(t): str(s) for t, s in zip(data.trials["trial"], data.trials["subject"],
                                               strict=True) if s}  # fmt: skip
    return RunSet(source, tuple(compared), left_out, trials, all_trials, tuple(excluded), values,
                  run_ids, totals, subjects)  # fmt: skip


def _state(run: pd.Series, validated: set[int] | None) -> str:
    if run["status"] != OK_STATUS:
        return str(run["status"])
    if validated is not None and int(run["id"]) not in validated:
        return "not validated"
    return OK_STATUS


@dataclass(frozen=True)
class PairedComparison:
    """A planner against the baseline planner on one metric, paired per trial of a run set.

    Attributes:
        label: the planner.
        baseline: the baseline planner.
        metric: the metric name (catalogue).
        source: ``plan``, ``mujoco``, ``link``, ...
        joints: per joint (in the order asked), its :class:`ChangeSummary`; ``p_holm`` is
            corrected across these joints.
        mean: the mean over the joints of each trial's % change (trials with every joint
            defined), with its own interval and one-sample Wilcoxon test; None unless every
            joint asked is a per-joint label.
        seed: the bootstrap seed the intervals derive from.
        level: the intervals' confidence level.
    """

    label: str
    baseline: str
    metric: str
    source: str
    joints: tuple[ChangeSummary, ...]
    mean: ChangeSummary | None
    seed: int
    level: float

    def joint(self, joint: str) -> ChangeSummary:
        """The summary of one joint (``"1".."4"``, ``"all"`` or ``"mean"``)."""
        if joint == MEAN_OF_JOINTS and self.mean is not None:
            return self.mean
        for s in self.joints:
            if s.joint == joint:
                return s
        raise InputError(
            f"no joint {joint!r} in this comparison; it has {[s.joint for s in self.joints]}",
            field="joint",
            value=joint,
        )


def paired_comparison(
    run_set: RunSet,
    label: str,
    metric: str,
    *,
    baseline: str = BASELINE_PLANNER,
    joints: Sequence[str] = JOINTS,
    seed: int = BOOTSTRAP_SEED,
    level: float = CONFIDENCE,
    n_resamples: int = N_RESAMPLES,
) -> PairedComparison:
    """A planner's paired per-trial % change against the baseline on one metric.

    Args:
        run_set: the run set (its source decides which metrics are read: ``plan``, ``mujoco``,
            ``link``).
        label: the planner label.
        metric: a metric name of that source (``std_jerk``; ``exec_std_jerk`` for MuJoCo).
        baseline: the baseline planner label.
        joints: the joints compared; Holm's correction runs across them.
        seed: the bootstrap seed (each interval derives its own from it and what it is about).
        level: the confidence level of the intervals.
        n_resamples: bootstrap resamples.

    Returns:
        The comparison; joints without a common trial have n = 0 and NaN statistics. It is
        made once per run set and arguments (kept in ``run_set.comparisons``).
    """
    key = (label, metric, baseline, tuple(joints), seed, level, n_resamples)
    if key not in run_set.comparisons:
        run_set.comparisons[key] = _paired_comparison(run_set, label, metric, baseline, joints,
                                                      seed, level, n_resamples)  # fmt: skip
    return run_set.comparisons[key]


def _paired_comparison(
    run_set: RunSet,
    label: str,
    metric: str,
    baseline: str,
    joints: Sequence[str],
    seed: int,
    level: float,
    n_resamples: int,
) -> PairedComparison:
    """:func:`paired_comparison`, computed."""
    summaries = []
    for joint in joints:
        trials, x, b = run_set.pairs(label, baseline, metric, joint)
        s = derived_seed(seed, label, baseline, metric, run_set.source, joint)
        summaries.append(summarize_change(joint, trials, x, b, seed=s, level=level,
                                          subjects=[run_set.subject_of(t) for t in trials],
                                          n_resamples=n_resamples))  # fmt: skip
    summaries = with_holm(summaries)
    mean = None
    if joints and all(j in JOINTS for j in joints):
        frame = pd.DataFrame(
            {s.joint: pd.Series(s.pct, index=list(s.trials), dtype=float) for s in summaries}
        )
        frame = frame.reindex(columns=list(joints)).dropna()
        s = derived_seed(seed, label, baseline, metric, run_set.source, MEAN_OF_JOINTS)
        common = [str(t) for t in frame.index]
        mean = summarize_pct(MEAN_OF_JOINTS, common, frame.mean(axis=1).to_numpy(float),
                             subjects=[run_set.subject_of(t) for t in common], seed=s,
                             level=level, n_resamples=n_resamples)  # fmt: skip
    return PairedComparison(label, baseline, metric, run_set.source, tuple(summaries), mean,
                            seed, level)  # fmt: skip


def per_trial_change(run_set: RunSet, label: str, metric: str, joint: str,
                     baseline: str = BASELINE_PLANNER) -> pd.Series:  # fmt: skip
    """The per-trial % change of one joint against the baseline (indexed by trial)."""
    trials, x, b = run_set.pairs(label, baseline, metric, joint)
    return pd.Series(percent_change(x, b), index=list(trials), dtype=float)


JERK_SCORE = "jerk score"
"""The common-denominator jerk score's name (0 = the quintic baseline, 100 = the eq. 14
optimum of the keypoints at their recorded times)."""


def jerk_scores(run_set: RunSet, label: str, reference: str = BASELINE_PLANNER) -> pd.Series:
    """Per trial, the normalised jerk score ``100 (J_ref - J) / (J_ref - J_opt)``: 0 at the
    reference planner (``quintic``), 100 at the eq. 14 optimum of the trial's keypoints at
    their recorded times (the reference's jerk cost over its ratio), as D4RL normalises a
    score between a reference and an expert.

    Unlike ``jerk_cost_ratio``, whose optimum is taken at each plan's own passage times, the
    denominator is the same for every planner of a trial, so the scores of planners rank their
    jerk costs.

    Args:
        run_set: the run set (``jerk_cost`` and ``jerk_cost_ratio`` of ``all`` are read).
        label: the planner.
        reference: the planner that scores 0 (it keeps the recorded keypoint times).

    Returns:
        The scores indexed by trial (trials where the reference's jerk cost is, to 1e-12
        relative, its optimum have none).
    """
    j = run_set.series(label, "jerk_cost", "all")
    jq = run_set.series(reference, "jerk_cost", "all")
    ratio = run_set.series(reference, "jerk_cost_ratio", "all")
    optimum = jq / ratio
    span = jq - optimum
    score = 100.0 * (jq - j) / span.where(span.abs() > 1e-12 * jq.abs())
    return score.dropna()
