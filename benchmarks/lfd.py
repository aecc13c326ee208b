"""Learning from demonstration against keypoints alone: promp and dmp paired with quintic,
casadi-minjerk and ppo on the UE-ADL subjects, every task.

Runs the task suite (``trajbench suite``: one experiment a task, trials the robot cannot do kept
as ``infeasible``) with the planners, replays every plan on the MuJoCo model (``--validate``),
then prints, per task and pooled over the tasks, each planner's mean of every figure and its
paired difference to ``quintic``: the per-trial difference on the trials where both ran OK,
averaged per subject, then the mean over subjects with its bootstrap 95 % interval and the SD
over subjects (the subject-level spread). Figures: keypoint RMSE and the RMSE to the recorded
(mirrored) motion over the whole trial (``rmse_recorded``: the motion between the keypoints),
jerk cost, SPARC and LDLJ of the plan, the executed tracking RMS on the MuJoCo model
(``exec_rms_err``) and the plan time.

``ppo`` (``quick``) trains a policy per trial, so it runs on ``--ppo-subjects`` only (default
two subjects); its differences are paired on those subjects' trials.

Run: ``OMP_NUM_THREADS=1 python benchmarks/lfd.py [--data ../shared/data/ue_adl]
[--subjects ADL001,...] [--side L] [--tasks drinking,...] [--ppo-subjects ADL001,ADL002]
[--no-validate] [--workers 2] [--part both] [--out reports/bench-lfd]``; a second run with the
same options reuses the complete experiments (``--part lfd`` and ``--part ppo`` in two processes
run the two suites at once; a final ``--part both`` prints them together). Bad input exits with
code 2 and one line.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from trajbench.data.adl import TASKS
from trajbench.errors import InputError
from trajbench.executors import LocalExecutor
from trajbench.experiment import ExperimentConfig
from trajbench.metrics.catalogue import RAD_TO_DEG
from trajbench.report.stats import bootstrap_interval
from trajbench.store import RESULTS_FILE, ResultsStore
from trajbench.suite import SuiteConfig, run_suite

DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "ue_adl"
BASELINE = "quintic"
PLANNERS = ("quintic", "casadi-minjerk", "promp", "dmp")
FIGURES = (  # (label, source, metric, scale)
    ("keypoint RMSE [deg]", "plan", "rmse_keypoints", RAD_TO_DEG),
    ("RMSE to recorded [deg]", "plan", "rmse_recorded", RAD_TO_DEG),
    ("jerk cost [deg^2/s^5]", "plan", "jerk_cost", RAD_TO_DEG**2),
    ("SPARC", "plan", "sparc", 1.0),
    ("LDLJ", "plan", "ldlj", 1.0),
    ("MuJoCo tracking RMS [deg]", "mujoco", "exec_rms_err", RAD_TO_DEG),
    ("plan time [ms]", "plan", "plan_time", 1e3),
)


def run(args: argparse.Namespace) -> dict[str, list[int]]:
    """Run (or reuse) the suites; per task, the experiment ids holding its runs."""
    base = ExperimentConfig(planners=PLANNERS, subjects=args.subjects, side=args.side,
                            fit="record")  # fmt: skip
    executor = LocalExecutor(args.workers)
    validate = None if args.no_validate else "mujoco"
    out: dict[str, list[int]] = {}
    if args.part in ("both", "lfd"):
        main = run_suite(SuiteConfig(str(args.data), args.tasks, base), args.out / "lfd",
                         executor=executor, progress=False, resume=True,
                         validate=validate)  # fmt: skip
        out = {t: [e] for t, e in main.experiments.items()}
    if args.ppo_subjects and args.part in ("both", "ppo"):
        ppo = replace(base, planners=(BASELINE, "ppo"), subjects=args.ppo_subjects)
        extra = run_suite(SuiteConfig(str(args.data), args.tasks, ppo), args.out / "ppo",
                          executor=executor, progress=False, resume=True,
                          validate=validate)  # fmt: skip
        for t, e in extra.experiments.items():
            out.setdefault(t, []).append(e)
    return out


def long_metrics(db: Path, experiment_id: int) -> pd.DataFrame:
    """One row a (trial, subject, planner, source, metric) of the OK runs, joint ``all``."""
    with ResultsStore(db, must_exist=True) as store:
        m = store.metrics(experiment_id, source=None)
    m = m[(m["joint"] == "all") & (m["status"] == "ok")]
    m = m.assign(subject=m["trial"].str.split("/").str[0])
    return m[["trial", "subject", "planner", "source", "metric", "value"]]


def paired(frame: pd.DataFrame, planner: str, source: str, metric: str) -> dict[str, float]:
    """The planner's mean and its subject-level paired difference to the baseline."""
    sel = frame[(frame["source"] == source) & (frame["metric"] == metric)]
    wide = sel.pivot_table(index=["subject", "trial"], columns="planner", values="value")
    if planner not in wide or BASELINE not in wide:
        return {}
    both = wide[[planner, BASELINE]].dropna()
    if both.empty:
        return {}
    per_subject = (both[planner] - both[BASELINE]).groupby(level="subject").mean()
    low, high = bootstrap_interval(per_subject.to_numpy())
    sd = float(per_subject.std(ddof=1)) if len(per_subject) > 1 else float("nan")
    return {"mean": float(both[planner].mean()), "base": float(both[BASELINE].mean()),
            "diff": float(per_subject.mean()), "low": low, "high": high, "sd": sd,
            "trials": len(both), "subjects": len(per_subject)}  # fmt: skip


def table(frame: pd.DataFrame, title: str, planners: list[str]) -> list[str]:
    """A markdown table: per planner and figure, its mean, the difference to quintic
    [95 % interval] and the SD over subjects."""
    lines = [f"### {title}", "", "| planner | figure | mean | quintic | difference [95 % CI] | "
             "SD over subjects | trials / subjects |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for planner in planners:
        for label, source, metric, scale in FIGURES:
            p = paired(frame, planner, source, metric)
            if not p:
                continue
            lines.append(
                f"| {planner} | {label} | {p['mean'] * scale:.4g} | {p['base'] * scale:.4g} | "
                f"{p['diff'] * scale:+.3g} [{p['low'] * scale:+.3g}, {p['high'] * scale:+.3g}] | "
                f"{p['sd'] * scale:.3g} | {p['trials']} / {p['subjects']} |"
            )
    return [*lines, ""]


def status_lines(db: Path, experiment_id: int) -> list[str]:
    """Per planner, its runs by status."""
    with ResultsStore(db, must_exist=True) as store:
        runs = store.runs(experiment_id)
    counts = runs.groupby(["planner", "status"]).size()
    return [f"- {p}: " + ", ".join(f"{s} {n}" for (q, s), n in counts.items() if q == p)
            for p in dict.fromkeys(runs["planner"])]  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its tables; exit code 2 on bad input."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="UE-ADL folder")
    parser.add_argument("--subjects", default=None, help="comma-separated subjects (all)")
    parser.add_argument("--side", default=None, choices=("L", "R"), help="one arm (both)")
    parser.add_argument("--tasks", default=",".join(TASKS), help="comma-separated task ids")
    parser.add_argument("--ppo-subjects", default="ADL001,ADL002",
                        help="subjects ppo runs on ('' for none)")  # fmt: skip
    parser.add_argument("--no-validate", action="store_true", help="skip the MuJoCo replay")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument(
        "--part",
        choices=("both", "lfd", "ppo"),
        default="both",
        help="run one suite only (two processes may run the two at once)",
    )
    parser.add_argument("--out", type=Path, default=Path("reports/bench-lfd"))
    args = parser.parse_args(argv)

    def split(text: str | None) -> tuple[str, ...] | None:
        return tuple(s.strip() for s in text.split(",") if s.strip()) if text else None

    args.subjects, args.ppo_subjects = split(args.subjects), split(args.ppo_subjects)
    args.tasks = split(args.tasks) or tuple(TASKS)
    try:
        start = time.perf_counter()
        experiments = run(args)
        elapsed = time.perf_counter() - start
        frames = []
        print("## Learning from demonstration against keypoints alone\n")
        for task, ids in experiments.items():
            dbs = [
                args.out / part / RESULTS_FILE
                for part in ("lfd", "ppo")
                if args.part in ("both", part) and (part == "lfd" or args.ppo_subjects)
            ]
            parts = [long_metrics(db, e).assign(task=task) for db, e in zip(dbs, ids, strict=True)]
            # ppo's suite repeats quintic on its subjects: keep one quintic row a trial
            frame = pd.concat(parts).drop_duplicates(["trial", "planner", "source", "metric"])
            frames.append(frame)
            print(f"runs of {task}:")
            for db, e in zip(dbs, ids, strict=True):
                print("\n".join(status_lines(db, e)))
            print()
            print("\n".join(table(frame, task, ["casadi-minjerk", "promp", "dmp", "ppo"])))
        pooled = pd.concat(frames)
        pooled["trial"] = pooled["task"] + "|" + pooled["trial"]
        print("\n".join(table(pooled, "every task pooled", ["casadi-minjerk", "promp", "dmp",
                                                              "ppo"])))  # fmt: skip
        print(f"{elapsed:.0f} s for the runs (reused experiments cost nothing)")
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
