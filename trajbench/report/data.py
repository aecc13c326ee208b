"""What a report reads from the results database: one complete experiment's runs, trials and
metrics, each run labelled for display, and per-planner statistics of its metrics.

A run's *label* is its planner name, except for a Table 4 ablation variant run under the same
planner name, which is labelled ``NAME[ABLATION]`` (``docs/report.md``). The comparisons are made
on a run set (:mod:`trajbench.report.runset`); :func:`metric_stats` pools OK runs for the
regression gate.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from trajbench import registry
from trajbench.errors import InputError
from trajbench.planners.ppo.settings import PPOSettings
from trajbench.registry import split_id
from trajbench.store import ResultsStore, stored_settings
from trajbench.validate.family import is_plant_source

if TYPE_CHECKING:
    from trajbench.planners.base import PlannerSettings

BASELINE_PLANNER = "quintic"
"""The planner every other is compared against (the paper's fifth-order polynomial)."""

PAPER_PLANNER = "ppo"
"""The paper's method, whose measured reductions the claims check reads."""

FULL_ABLATION = "full"
"""The ablation name of the complete reward (the ``ppo`` planner itself)."""

JOINTS: tuple[str, ...] = ("1", "2", "3", "4")
"""Per-joint metric labels J1..J4."""

OK_STATUS = "ok"


def ablation_of(settings: PlannerSettings | None) -> str | None:
    """The Table 4 reward a run trained with (``full`` for the paper's method), or None for a
    run of a planner without one."""
    return settings.table4_ablation if isinstance(settings, PPOSettings) else None


def run_label(planner_id: str, settings: PlannerSettings | None) -> str:
    """The display label of a run: the planner name, or ``NAME[ABLATION]`` for a Table 4
    reward other than the full one set on a planner that does not fix it. The full reward's own
    ablation planner (``ppo-ablation-full``, what ``--ablation`` runs in place of ``ppo``) is the
    method itself and is labelled ``ppo``."""
    name = split_id(planner_id)[0]
    ablation = ablation_of(settings)
    if ablation is None:
        return name
    try:
        fixed = "ablation" in registry.spec(planner_id).kwargs
    except InputError:  # a planner not registered here
        fixed = False
    if fixed:
        return PAPER_PLANNER if ablation == FULL_ABLATION else name
    return name if ablation == FULL_ABLATION else f"{name}[{ablation}]"


def _decode(text: str | None) -> dict[str, Any]:
    try:
        value = json.loads(text) if text else {}
    except json.JSONDecodeError:
        return {}
    return value if isinstance(value, dict) else {}


@dataclass(frozen=True)
class ReportData:
    """One complete experiment, as the report and the check read it.

    Attributes:
        db_path: the results database.
        experiment_id: the experiment's id.
        experiment: its row (``config`` and ``versions`` decoded).
        runs: the runs, with the extra columns ``label``, ``ablation`` (str or None),
            ``variant`` (an ablation run other than the full method), ``params`` and ``info``
            (decoded dicts).
        trials: the trials (keypoints as JSON in ``keypoints_json``).
        metrics: the long metric table of every source, with the run's ``label``.
    """

    db_path: Path
    experiment_id: int
    experiment: dict[str, Any]
    runs: pd.DataFrame
    trials: pd.DataFrame

    @property
    def tasks(self) -> dict[str, int]:
        """Per task id (``""``: the source named none), its number of trials, in first order."""
        counts: dict[str, int] = {}
        for task in self.trials["task"]:
            counts[str(task)] = counts.get(str(task), 0) + 1
        return counts

    def describe_tasks(self) -> str:
        """``ue-adl/drinking/v1 (15 trials)``, one entry a task."""
        return ", ".join(f"{t or 'task not named'} ({n} trials)" for t, n in self.tasks.items())

    def describe_planned_from(self) -> str:
        """Which planners saw which data of a trial, one entry a kind of input:
        ``quintic, spline: keypoints; promp: keypoints + other-trials``."""
        seen: dict[str, list[str]] = {}
        column = self.runs.get("planned_from", pd.Series(["keypoints"] * len(self.runs)))
        for label, kinds in zip(self.runs["label"], column, strict=True):
            labels = seen.setdefault(" + ".join(str(kinds).split(",")), [])
            if label not in labels:
                labels.append(str(label))
        return "; ".join(f"{', '.join(labels)}: {kinds}" for kinds, labels in seen.items())

    metrics: pd.DataFrame

    @property
    def labels(self) -> list[str]:
        """Every label, the baseline planner first, then in the order the runs were stored."""
        labels = list(dict.fromkeys(self.runs["label"]))
        if BASELINE_PLANNER in labels:
            labels.remove(BASELINE_PLANNER)
            labels.insert(0, BASELINE_PLANNER)
        return labels

    @property
    def planners(self) -> list[str]:
        """The labels of the main comparison (ablation variants excluded)."""
        variants = set(self.runs.loc[self.runs["variant"], "label"])
        return [label for label in self.labels if label not in variants]

    @property
    def ablation_labels(self) -> list[str]:
        """Labels of the Table 4 ablation, or [] when the experiment ran no ablation variant."""
        if not self.runs["variant"].any():
            return []
        labels = set(self.runs.loc[self.runs["ablation"].notna(), "label"])
        return [label for label in self.labels if label in labels]

    @property
    def sources(self) -> list[str]:
        """Sources of executed motion (``mujoco``, ``link``) that have metrics (the plants of a
        family are :attr:`family_sources`)."""
        return [s for s in sorted(set(self.metrics["source"]) - {"plan"}) if not is_plant_source(s)]

    @property
    def family_sources(self) -> list[str]:
        """The plant family's sources (``mujoco-plant-1`` ...), in plant order."""
        found = [s for s in set(self.metrics["source"]) if is_plant_source(s)]
        return sorted(found, key=lambda s: int(s.rsplit("-", 1)[1]))

    def ok_metrics(self, source: str = "plan") -> pd.DataFrame:
        """The metric rows of OK runs of one source."""
        m = self.metrics
        return m[(m["source"] == source) & (m["status"] == OK_STATUS)]


def _read_settings(planner_id: str, params: dict[str, Any]) -> PlannerSettings | None:
    """A run's typed settings, as far as a report reads them (a PPO's reward ablation): None
    for a built-in planner whose settings class is its planner's (a report never reads them,
    and reading them would import the planner's solver: CasADi, TOPP-RA, Ruckig)."""
    try:
        spec = registry.spec(planner_id)
    except InputError:
        return None
    if spec.settings is None and spec.distribution is None:
        return None
    return stored_settings(planner_id, params)


def load_report_data(store: ResultsStore, experiment_id: int | None = None) -> ReportData:
    """Read one complete experiment.

    Args:
        store: the open results database.
        experiment_id: the experiment (default: the newest complete one).

    Raises:
        InputError: no such experiment, or it is not complete (running or interrupted).
    """
    eid = store.complete_experiment(experiment_id)
    experiment = store.experiment(eid)
    runs = store.runs(eid)
    runs["params"] = pd.Series([_decode(p) for p in runs["params_json"]], index=runs.index)
    runs["info"] = pd.Series([_decode(i) for i in runs["info_json"]], index=runs.index)
    settings = [_read_settings(i, p) for i, p in zip(runs["planner_id"], runs["params"],
                                                     strict=True)]  # fmt: skip
    runs["settings"] = pd.Series(settings, index=runs.index, dtype=object)
    ablations = [ablation_of(s) for s in settings]
    runs["label"] = [run_label(i, s) for i, s in zip(runs["planner_id"], settings, strict=True)]
    runs["variant"] = [a is not None and a != FULL_ABLATION for a in ablations]
    runs["ablation"] = pd.Series(ablations, index=runs.index, dtype=object)
    metrics = store.metrics(eid, source=None)
    metrics["label"] = metrics["run_id"].map(dict(zip(runs["id"], runs["label"], strict=True)))
    return ReportData(store.path, eid, experiment, runs, store.trials(eid), metrics)


def metric_stats(metrics: pd.DataFrame) -> pd.DataFrame:
    """Mean, sample SD and count of each (label, source, metric, joint) over runs.

    Args:
        metrics: long metric rows (columns label, source, metric, joint, value); NaN values
            are left out.

    Returns:
        A frame indexed by (label, source, metric, joint) with columns ``mean``, ``sd``
        (ddof 1; NaN for fewer than two values) and ``n``.
    """
    finite = metrics[np.isfinite(metrics["value"].astype(float))]
    grouped = finite.groupby(["label", "source", "metric", "joint"])["value"]
    return pd.DataFrame({"mean": grouped.mean(), "sd": grouped.std(ddof=1), "n": grouped.count()})


def status_counts(runs: pd.DataFrame) -> dict[str, dict[str, int]]:
    """Per label, the number of runs of each status."""
    out: dict[str, dict[str, int]] = {}
    for key, n in runs.groupby(["label", "status"]).size().items():
        label, status = (str(k) for k in key)  # type: ignore[attr-defined]
        out.setdefault(label, {})[status] = int(n)
    return out
