"""Learning from demonstration against keypoints alone: promp and dmp paired with quintic,
casadi-minjerk and ppo on the UE-ADL subjects, every task.

Runs the task suite (``trajbench suite``: one experiment a task, trials the robot cannot do kept
as ``infeasible``) with the planners on every subject, again on ``--exec-subjects`` with every
plan replayed on the MuJoCo model (a replay costs seconds: the executed tracking is measured on
a subset), then prints, per task and pooled over the tasks, each planner's mean of every figure
and its paired difference to ``quintic``: the per-trial difference on the trials where both ran OK,
averaged per subject, then the mean over subjects with its bootstrap 95 % interval and the SD
over subjects (the subject-level spread). Figures: keypoint RMSE and the RMSE to the recorded
(mirrored) motion over the whole trial (``rmse_recorded``: the motion between the keypoints),
jerk cost, SPARC and LDLJ of the plan, the executed tracking RMS on the MuJoCo model
(``exec_rms_err``) and the plan time.

``ppo`` (``quick``) trains a policy per trial, so it runs on ``--ppo-subjects`` only (default
two subjects); its differences are paired on those subjects' trials.

Run: ``OMP_NUM_THREADS=1 python benchmarks/lfd.py [--data ../shared/data/ue_adl]
[--subjects ADL001,...] [--side L] [--tasks drinking,...] [--ppo-subjects ADL001,ADL002]
[--exec-subjects ADL001] [--exec-side L] [--no-validate] [--workers 2] [--part all]
[--out reports/bench-lfd]``; a second run with the same options reuses the complete experiments
(``--part lfd|exec|ppo`` in separate processes run the suites at once; a final ``--part all``
prints them together). Bad input exits with code 2 and one line.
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


PARTS = ("lfd", "exec", "ppo")
"""The suites: every planner but ppo on every subject (plan figures), the same on the
``--exec-subjects`` replayed on MuJoCo (executed tracking), and ppo with quintic on
``--ppo-subjects``."""


def run(args: argparse.Namespace) -> dict[str, list[tuple[Path, int]]]:
    """Run (or reuse) the suites; per task, (database, experiment id) of each part run."""
    base = ExperimentConfig(planners=PLANNERS, subjects=args.subjects, side=args.side,
                            fit="record")  # fmt: skip
    configs = {
        "lfd": (base, None),
        "exec": (replace(base, subjects=args.exec_subjects, side=args.exec_side), "mujoco"),
        "ppo": (replace(base, planners=(BASELINE, "ppo"), subjects=args.ppo_subjects), None),
    }
    executor = LocalExecutor(args.workers)
    out: dict[str, list[tuple[Path, int]]] = {}
    for part in PARTS:
        config, validate = configs[part]
        if args.part not in ("all", part) or (part == "exec" and args.no_validate):
            continue
        if part == "ppo" and not args.ppo_subjects:
            continue
        suite = run_suite(SuiteConfig(str(args.data), args.tasks, config), args.out / part,
                          executor=executor, progress=False, resume=True,
                          validate=validate)  # fmt: skip
        for task, eid in suite.experiments.items():
            out.setdefault(task, []).append((args.out / part / RESULTS_FILE, eid))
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
        choices=("all", *PARTS),
        default="all",
        help="run one suite only (processes may run the parts at once)",
    )
    parser.add_argument("--exec-subjects", default="ADL001", help="subjects replayed on MuJoCo")
    parser.add_argument("--exec-side", default="L", choices=("L", "R"), help="their arm")
    parser.add_argument("--out", type=Path, default=Path("reports/bench-lfd"))
    args = parser.parse_args(argv)

    def split(text: str | None) -> tuple[str, ...] | None:
        return tuple(s.strip() for s in text.split(",") if s.strip()) if text else None

    args.subjects, args.ppo_subjects = split(args.subjects), split(args.ppo_subjects)
    args.exec_subjects = split(args.exec_subjects)
    args.tasks = split(args.tasks) or tuple(TASKS)
    try:
        start = time.perf_counter()
        experiments = run(args)
        elapsed = time.perf_counter() - start
        frames = []
        print("## Learning from demonstration against keypoints alone\n")
        for task, found in experiments.items():
            # executed figures from the replayed part only, plan figures from the others
            parts = []
            for db, e in found:
                m = long_metrics(db, e).assign(task=task)
                parts.append(m[(m["source"] == "mujoco") == (db.parent.name == "exec")])
            # the parts repeat planners on their subjects: one row a (trial, planner, figure)
            frame = pd.concat(parts).drop_duplicates(["trial", "planner", "source", "metric"])
            frames.append(frame)
            print(f"runs of {task}:")
            for db, e in found:
                print(f"{db.parent.name}:")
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
