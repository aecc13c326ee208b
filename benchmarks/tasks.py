"""The UE-ADL task suite, per task: feasibility on the robot and the keypoint study.

- ``feasibility``: per task, how many trials fit the 4-DOF robot as recorded (mirrored to the
  affected arm), which joint and limit binds and by how much, and what clamping to the range of
  motion does (:mod:`trajbench.data.feasibility`);
- ``keypoints``: per task and K = 5..40, the RMS and largest error of the minimum-jerk curve
  through K keypoints against the recorded motion (fitted with ``fit="clamp"`` so that every
  trial counts), median and spread over the trials, per joint and overall; the K the rule gives
  (:mod:`trajbench.data.keypoint_study`), the sensitivity of the rule, and the K each task
  declares (``AdlTask.default_keypoints``).

Run: ``python benchmarks/tasks.py {feasibility,keypoints} [--data ../shared/data/ue_adl]
[--tasks drinking,comb-hair]``. Bad input exits with code 2 and one line.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from trajbench.data.adl import adl_task
from trajbench.data.feasibility import dataset_feasibility, feasibility_table, infeasible_trials
from trajbench.data.keypoint_study import (
    KEYPOINT_RANGE,
    RULE_QUANTILE,
    RULE_THRESHOLD_DEG,
    KeypointStudy,
    dataset_keypoint_studies,
    rule_keypoints,
)
from trajbench.errors import InputError
from trajbench.robot import load_profile
from trajbench.types import JOINT_NAMES

DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "ue_adl"
SHOWN_K = (5, 8, 10, 12, 15, 18, 20, 25, 30, 40)
"""The K printed in the per-task tables (every K is computed; the rule reads them all)."""
SENSITIVITY = ((0.5, 0.5), (0.5, 0.9), (1.0, 0.5), (1.0, 0.9), (2.0, 0.5), (2.0, 0.9))
"""(threshold [deg], fraction of trials) pairs of the sensitivity table."""


def feasibility(data: Path, tasks: list[str] | None, list_trials: bool) -> None:
    """Print the per-task feasibility tables."""
    start = time.perf_counter()
    results = dataset_feasibility(data, load_profile().limits, tasks=tasks)
    for line in feasibility_table(results):
        print(line)
    if list_trials:
        print()
        for line in infeasible_trials(results):
            print(line)
    print(f"\n{sum(r.n_trials for r in results)} trials in {time.perf_counter() - start:.1f} s")


def _study_table(study: KeypointStudy) -> list[str]:
    deg = np.rad2deg
    med, p25, p75, p90 = (deg(study.quantile(q)) for q in (0.5, 0.25, 0.75, 0.9))
    max_med, max_p90 = deg(study.quantile(0.5, stat="max")), deg(study.quantile(0.9, stat="max"))
    joint = deg(study.joint_median())
    short = " | ".join(f"{j} RMS" for j in JOINT_NAMES)
    lines = [
        f"{study.task}: {len(study.trials)} trials ({study.n_clamped} clamped to the range)",
        "",
        f"| K | RMS median | RMS IQR | RMS p90 | max median | max p90 | {short} |",
        "|---" * (6 + len(JOINT_NAMES)) + "|",
    ]
    for m, k in enumerate(study.ks):
        if k not in SHOWN_K:
            continue
        joints = " | ".join(f"{v:.2f}" for v in joint[m])
        lines.append(
            f"| {k} | {med[m]:.2f} | {p25[m]:.2f}–{p75[m]:.2f} | {p90[m]:.2f} | "
            f"{max_med[m]:.2f} | {max_p90[m]:.2f} | {joints} |"
        )
    return lines


def keypoints(data: Path, tasks: list[str] | None) -> None:
    """Print the keypoint study of each task, the rule's K and its sensitivity."""
    start = time.perf_counter()
    studies = dataset_keypoint_studies(data, load_profile().limits, tasks=tasks)
    elapsed = time.perf_counter() - start
    first, last = KEYPOINT_RANGE[0], KEYPOINT_RANGE[-1]
    print(f"Error of the minimum-jerk curve through K keypoints [deg]; K = {first}..{last}; "
          "statistics over the trials (per-joint columns: median)\n")  # fmt: skip
    for study in studies:
        for line in _study_table(study):
            print(line)
        print()
    print(f"Rule: the smallest K whose overall RMS error is <= {RULE_THRESHOLD_DEG:g} deg on "
          f"{RULE_QUANTILE:.0%} of the trials\n")  # fmt: skip
    head = " | ".join(f"{th:g} deg on {q:.0%}" for th, q in SENSITIVITY)
    print(f"| task | rule K | declared K | {head} |")
    print("|---" * (3 + len(SENSITIVITY)) + "|")
    for study in studies:
        cells = " | ".join(
            str(rule_keypoints(study, threshold_deg=th, quantile=q)) for th, q in SENSITIVITY
        )
        declared = adl_task(study.task).default_keypoints
        print(f"| {study.task} | {rule_keypoints(study)} | {declared} | {cells} |")
    n = sum(len(s.trials) for s in studies)
    print(f"\n{n} trials x {len(KEYPOINT_RANGE)} K in {elapsed:.1f} s")


def main(argv: list[str] | None = None) -> int:
    """Run one study; exit code 2 on bad input."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", choices=("feasibility", "keypoints"))
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="UE-ADL folder")
    parser.add_argument("--tasks", default=None, help="comma-separated task ids or names")
    parser.add_argument("--trials", action="store_true", help="list the trials that do not fit")
    args = parser.parse_args(argv)
    tasks = [t.strip() for t in args.tasks.split(",") if t.strip()] if args.tasks else None
    try:
        if args.study == "feasibility":
            feasibility(args.data, tasks, args.trials)
        else:
            keypoints(args.data, tasks)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
