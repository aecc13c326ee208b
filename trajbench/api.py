"""One call from Python: plan a dataset with some planners and get the plans and a metric table.

::

    import trajbench
    result = trajbench.compare("demo", planners=["quintic", "spline"], subjects=["DEMO01"])
    result.summary                      # per planner: means over the run set (pandas)
    result.metrics                      # the long metric table, with units (pandas)
    result.plans[("DEMO01/DL1", "spline", 0)]          # a Trajectory
    result.paired("spline", "std_jerk").mean.ci        # paired % change against quintic
    result.report()                     # report.html, report.md and figures/

The experiment is stored like one of ``trajbench run`` (in ``out``, or a new temporary folder),
so that ``trajbench report``, ``check`` and ``export`` read it too.
"""

from __future__ import annotations

import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from trajbench.errors import InputError
from trajbench.experiment import ExperimentConfig
from trajbench.metrics.catalogue import CATALOGUE, PLAN_METRICS, check_units
from trajbench.report.data import BASELINE_PLANNER, JOINTS, load_report_data
from trajbench.report.runset import PairedComparison, RunSet, build_run_set, paired_comparison
from trajbench.report.tables import DEFAULT_UNITS
from trajbench.runner import run_experiment
from trajbench.store import ResultsStore, export_rows
from trajbench.types import Trajectory


@dataclass(frozen=True)
class Comparison:
    """The outcome of :func:`compare`.

    Attributes:
        db_path: the results database.
        experiment_id: the experiment.
        units: ``deg`` or ``rad`` of :attr:`summary`.
        plans: per (trial, planner, seed), the planned trajectory (runs with a plan).
        metrics: the long metric table (``trajbench export``'s columns, SI units, a unit column).
        summary: per planner (index), the mean over the run set's trials of every plan metric
            per row (columns ``LABEL [UNIT] J1`` .. ``J4`` and ``all``), in :attr:`units`.
        run_sets: per source (``plan``, and ``mujoco`` or ``link`` when validated), its run set.
    """

    db_path: Path
    experiment_id: int
    units: str
    plans: Mapping[tuple[str, str, int], Trajectory]
    metrics: pd.DataFrame
    summary: pd.DataFrame
    run_sets: Mapping[str, RunSet] = field(default_factory=dict)

    @property
    def run_set(self) -> RunSet:
        """The planned motion's run set."""
        return self.run_sets["plan"]

    def paired(
        self,
        planner: str,
        metric: str,
        *,
        source: str = "plan",
        baseline: str = BASELINE_PLANNER,
        joints: Sequence[str] = JOINTS,
    ) -> PairedComparison:
        """A planner's paired per-trial % change against the baseline on one metric and source
        (:func:`trajbench.report.runset.paired_comparison`)."""
        return paired_comparison(self.run_sets[source], planner, metric, baseline=baseline,
                                 joints=joints)  # fmt: skip

    def report(self, out_dir: str | Path | None = None) -> Path:
        """Write the report (default: beside the database); returns ``report.html``."""
        from trajbench.report import write_report

        return write_report(self.db_path, out_dir, self.experiment_id, units=self.units)


def summary_frame(run_set: RunSet, units: str = DEFAULT_UNITS) -> pd.DataFrame:
    """Per compared planner, the mean over the run set of every plan metric and row."""
    check_units(units)
    columns: dict[str, dict[str, float]] = {}
    for name in PLAN_METRICS:
        spec = CATALOGUE[name]
        rows = {"joints": JOINTS, "all": ("all",), "joints+all": (*JOINTS, "all")}[spec.rows]
        scale = spec.display(units)[0]
        for joint in rows:
            column = f"{spec.labelled(units)} {'J' + joint if joint != 'all' else 'all'}"
            columns[column] = {
                label: run_set.stats(label, name, joint)[0] * scale for label in run_set.labels
            }
    frame = pd.DataFrame(columns, index=list(run_set.labels))
    frame.index.name = "planner"
    return frame.dropna(axis=1, how="all")


def names(value: str | Sequence[str] | None, field: str) -> tuple[str, ...]:
    """Planner or subject ids given as a sequence of strings, or one string of comma-separated
    ids as the CLI takes them (``"quintic,spline"``); None is no ids.

    Raises:
        InputError: for another type, or a sequence holding something else than strings.
    """
    if value is None:
        return ()
    if isinstance(value, str):
        return tuple(v.strip() for v in value.split(","))
    if isinstance(value, Sequence | set | frozenset) and all(isinstance(v, str) for v in value):
        return tuple(value)
    raise InputError(
        "must be a list of ids or one comma-separated string, e.g. "
        f"['quintic', 'spline'] or 'quintic,spline'; got {value!r}",
        field=field,
    )


def compare(
    source: str | Path = "demo",
    planners: str | Sequence[str] = ("quintic", "spline"),
    *,
    subjects: str | Sequence[str] | None = None,
    side: str | None = None,
    keypoints: int = 20,
    seeds: int = 1,
    out: str | Path | None = None,
    units: str = DEFAULT_UNITS,
    planner_options: Mapping[str, Mapping[str, Any]] | None = None,
    validate: str | None = None,
    progress: bool = False,
    **config: Any,
) -> Comparison:
    """Plan every trial of a dataset with some planners, score and store them, and read back.

    Args:
        source: a ``--dataset`` spec: ``demo``, ``ue-adl:DIR``, a table (``file.xlsx,units=deg``),
            a ``.mot`` file, ``markers:...``.
        planners: planner ids or names (``["all"]`` for every planner), or one comma-separated
            string of them as on the command line (``"quintic,spline"``).
        subjects: only these subjects (a sequence, or one comma-separated string).
        side: only trials of this recorded arm (``L`` or ``R``).
        keypoints: keypoints K a trial.
        seeds: seeds of stochastic planners.
        out: the results folder (default: a new temporary folder).
        units: ``deg`` or ``rad`` of :attr:`Comparison.summary`.
        planner_options: per planner name, constructor arguments (as ``--planner-opt``).
        validate: ``"mujoco"`` to replay every plan on the MuJoCo model, or None.
        progress: progress bars on stderr.
        **config: other :class:`~trajbench.experiment.ExperimentConfig` fields (``dt``, ``fit``,
            ``robot``, ``patient``, ``profile``).

    Raises:
        InputError: bad input (planners or subjects of another type than strings, too), before
            anything is stored.
    """
    check_units(units)
    chosen = names(planners, "planners")
    if not chosen:
        raise InputError("no planner given", field="planners", value=planners)
    experiment = ExperimentConfig(
        planners=chosen,
        dataset=str(source),
        subjects=names(subjects, "subjects") or None,
        side=side,
        keypoints=keypoints,
        seeds=seeds,
        planner_kwargs={k: dict(v) for k, v in (planner_options or {}).items()},
        **config,
    )
    folder = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="trajbench-"))
    outcome = run_experiment(experiment, folder, progress=progress)
    if validate:
        from trajbench.validate.results import validate_results

        validate_results(outcome.db_path, source=validate, experiment_id=outcome.experiment_id,
                         progress=progress, render=False)  # fmt: skip
    with ResultsStore(outcome.db_path, must_exist=True) as store:
        data = load_report_data(store, outcome.experiment_id)
        plans = {}
        runs = data.runs
        for run_id, trial, planner, seed in zip(
            runs["id"], runs["trial"], runs["planner"], runs["seed"], strict=True
        ):
            stored = store.trajectory(int(run_id))
            if stored is not None:
                plans[(str(trial), str(planner), int(seed))] = Trajectory(*stored)
        metrics = export_rows(store, outcome.experiment_id)
    run_sets = {"plan": build_run_set(data)}
    run_sets.update({s: build_run_set(data, source=s) for s in data.sources})
    return Comparison(outcome.db_path, outcome.experiment_id, units, plans, metrics,
                      summary_frame(run_sets["plan"], units), run_sets)  # fmt: skip
