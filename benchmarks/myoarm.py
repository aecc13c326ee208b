"""What the planners' plans do to the arm's muscles: the UE-ADL suite replayed on myoArm.

Runs (or resumes) the task suite on the shared UE-ADL subjects with the project's planners
(``ppo`` left out by default: it trains per trial), replays every plan on myoArm
(:mod:`trajbench.validate.myoarm`) and prints, per task:

- per planner, the mean over the task's run set of the peak and RMS stretch (lengthening)
  velocity of the elbow flexors and of the shoulder muscles, the peak elbow torque of inverse
  dynamics and the time beyond the comfortable ranges, with each planner's rank by peak
  elbow-flexor stretch (1 = fastest stretch);
- whether the smoother plans by jerk are also the gentler ones: per trial, Spearman's rank
  correlation across the planners between the plan's jerk cost and the peak stretch velocity
  (median, quartiles and the share of trials with rho > 0), and the same over the planners'
  task means;
- the same correlations over the planners that keep the human's timing without stopping
  (``--subset``; ``toppra`` retimes to about a third of the duration, ``quintic-rest`` stops at
  every keypoint);
- how many runs left myoArm's joint ranges (joint by joint), and the replay's time per plan.

Run: ``python benchmarks/myoarm.py [--data ../shared/data/ue_adl] [--side L] [--tasks all]
[--planners quintic,spline,...] [--subjects ADL001,...] [--workers 2]
[--out reports/bench-myoarm]``. Bad input exits
with code 2 and one line.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.stats import spearmanr

from trajbench.errors import InputError
from trajbench.executors import make_executor
from trajbench.experiment import ExperimentConfig
from trajbench.report.data import load_report_data
from trajbench.report.runset import RunSet, build_run_set
from trajbench.store import ResultsStore
from trajbench.suite import SuiteConfig, run_suite, suite_tasks
from trajbench.validate.myoarm import MYO_JOINTS, SOURCE
from trajbench.validate.results import validate_results

DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "ue_adl"
PLANNERS = ("quintic", "quintic-rest", "quintic-c4", "spline", "casadi-minjerk", "ruckig",
            "toppra", "bspline-pso")  # fmt: skip
"""Every registered planner but ``ppo`` and its ablation variants."""
SAME_TIMING = ("quintic", "quintic-c4", "spline", "casadi-minjerk", "ruckig", "bspline-pso")
"""The planners that keep the keypoints' timing and pass them without stopping (``toppra``
retimes the path to its time optimum, ``quintic-rest`` stops at every keypoint)."""
STRETCH = {
    "peak elbow": "myo_peak_stretch_vel_elbow_flexors",
    "peak shoulder": "myo_peak_stretch_vel_shoulder",
    "RMS elbow": "myo_rms_stretch_vel_elbow_flexors",
}
COLUMNS = (  # (heading, source, metric, joint, scale)
    ("elbow peak [mm/s]", SOURCE, STRETCH["peak elbow"], "all", 1e3),
    ("elbow RMS [mm/s]", SOURCE, "myo_rms_stretch_vel_elbow_flexors", "all", 1e3),
    ("shoulder peak [mm/s]", SOURCE, STRETCH["peak shoulder"], "all", 1e3),
    ("shoulder RMS [mm/s]", SOURCE, "myo_rms_stretch_vel_shoulder", "all", 1e3),
    ("elbow torque peak [N m]", SOURCE, "myo_peak_torque", "3", 1.0),
    ("uncomfortable [s]", SOURCE, "myo_uncomfortable_time", "all", 1.0),
    ("jerk cost [rad^2/s^5]", "plan", "jerk_cost", "all", 1.0),
)


def _fmt(x: float) -> str:
    return "-" if not np.isfinite(x) else f"{x:.3g}"


def planner_table(plan: RunSet, myo: RunSet) -> tuple[list[str], pd.DataFrame]:
    """Per planner, the mean of each column over the run set's trials, and the rank by peak
    elbow-flexor stretch (1 = fastest)."""
    sets = {"plan": plan, SOURCE: myo}
    labels = [p for p in myo.labels if p in plan.labels]
    means = pd.DataFrame(
        {head: [sets[src].stats(p, m, j)[0] * s for p in labels]
         for head, src, m, j, s in COLUMNS}, index=labels,
    )  # fmt: skip
    means["rank"] = means[COLUMNS[0][0]].rank(ascending=False)
    heads = ["planner", *means.columns]
    lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for p, row in means.sort_values("rank").iterrows():
        lines.append("| " + " | ".join([str(p), *(_fmt(float(v)) for v in row)]) + " |")
    return lines, means


def rank_correlations(plan: RunSet, myo: RunSet, metric: str) -> dict[str, float]:
    """Per trial, Spearman's rho across planners between jerk cost and ``metric``: median,
    quartiles, share > 0, number of trials; and rho over the planners' means."""
    labels = [p for p in myo.labels if p in plan.labels]
    jerk = pd.DataFrame({p: plan.series(p, "jerk_cost", "all") for p in labels})
    stretch = pd.DataFrame({p: myo.series(p, metric, "all") for p in labels})
    trials = jerk.dropna().index.intersection(stretch.dropna().index)
    rhos = []
    for t in trials:
        x, y = jerk.loc[t].to_numpy(float), stretch.loc[t].to_numpy(float)
        if np.ptp(x) > 0 and np.ptp(y) > 0:
            rhos.append(float(spearmanr(x, y).statistic))
    r = np.asarray(rhos)
    pooled = (float(spearmanr(jerk.loc[trials].mean(), stretch.loc[trials].mean()).statistic)
              if len(trials) else np.nan)  # fmt: skip
    if not len(r):
        return {"n": 0, "median": np.nan, "q1": np.nan, "q3": np.nan, "pos": np.nan,
                "means": pooled}  # fmt: skip
    q1, med, q3 = np.percentile(r, [25, 50, 75])
    return {"n": len(r), "median": float(med), "q1": float(q1), "q3": float(q3),
            "pos": float(np.mean(r > 0)), "means": pooled}  # fmt: skip


def range_counts(metrics: pd.DataFrame) -> str:
    """How many replayed runs left myoArm's ranges, per plan joint (J1: plane or rotation)."""
    mine = metrics[(metrics["source"] == SOURCE) & (metrics["metric"] == "myo_outside_range_time")]
    per_joint = [f"J{j} {int((mine[mine['joint'] == j]['value'] > 0).sum())}" for j in "1234"]
    outside = int((mine[mine["joint"] == "all"]["value"] > 0).sum())
    return f"{outside} of {mine['run_id'].nunique()} runs outside a range ({', '.join(per_joint)})"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--side", choices=("L", "R"), default=None)
    parser.add_argument("--subjects", default=None, help="only these (comma-separated)")
    parser.add_argument("--tasks", default="all")
    parser.add_argument("--planners", default=",".join(PLANNERS))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("reports/bench-myoarm"))
    parser.add_argument(
        "--subset",
        default=",".join(SAME_TIMING),
        help="the correlations again over these planners only ('' for none)",
    )
    args = parser.parse_args(argv)
    try:
        planners = tuple(p.strip() for p in args.planners.split(","))
        subjects = tuple(args.subjects.split(",")) if args.subjects else None
        experiment = ExperimentConfig(planners=planners, side=args.side, fit="record",
                                      subjects=subjects)  # fmt: skip
        config = SuiteConfig(str(args.data), suite_tasks(args.tasks), experiment)
    except InputError as exc:
        print(f"myoarm: error: {exc}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    outcome = run_suite(config, args.out, executor=make_executor("local", workers=args.workers),
                        progress=False, resume=True)  # fmt: skip
    planned = time.perf_counter() - start
    db = args.out / "results.sqlite"
    replay_s, replayed = 0.0, 0
    print(f"# myoArm replay of the UE-ADL suite ({', '.join(planners)}; side "
          f"{args.side or 'both'})\n\nsuite planned or reused in {planned:.0f} s\n")  # fmt: skip
    for task, eid in outcome.experiments.items():
        with ResultsStore(db) as store:
            done = SOURCE in set(store.metrics(eid)["source"])
        if not done:
            t0 = time.process_time()
            summary = validate_results(db, source=SOURCE, experiment_id=eid, progress=False)
            replay_s += time.process_time() - t0
            replayed += summary.runs
            for note in summary.notes:
                print(f"note ({task}): {note}")
        with ResultsStore(db) as store:
            data = load_report_data(store, eid)
        plan, myo = build_run_set(data), build_run_set(data, source=SOURCE)
        lines, _ = planner_table(plan, myo)
        print(f"\n## {task} (experiment {eid}): {len(myo.trials)} trials in the run set\n")
        print("\n".join(lines))
        for part, metric in STRETCH.items():
            c = rank_correlations(plan, myo, metric)
            print(f"\nSpearman rho (jerk cost vs {part} stretch), per trial across planners:"
                  f" median {_fmt(c['median'])} [IQR {_fmt(c['q1'])}, {_fmt(c['q3'])}], > 0 in"
                  f" {_fmt(100 * c['pos'])} % of {c['n']} trials; over the planners' means"
                  f" {_fmt(c['means'])}")  # fmt: skip
        subset = [p for p in args.subset.split(",") if p in plan.labels]
        if len(subset) > 2:
            sub_plan, sub_myo = build_run_set(data, subset), build_run_set(data, subset, SOURCE)
            for part, metric in STRETCH.items():
                c = rank_correlations(sub_plan, sub_myo, metric)
                print(f"  over {', '.join(subset)} only ({part}): median {_fmt(c['median'])}"
                      f" [IQR {_fmt(c['q1'])}, {_fmt(c['q3'])}], > 0 in {_fmt(100 * c['pos'])} %"
                      f" of {c['n']} trials; over the means {_fmt(c['means'])}")  # fmt: skip
        print(f"\nrange: {range_counts(data.metrics)}")
    if replayed:
        print(
            f"\nreplay: {replayed} plans in {replay_s:.0f} s CPU,"
            f" {1e3 * replay_s / replayed:.0f} ms a plan (joints {', '.join(MYO_JOINTS)})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
