"""The jerk-cost optimum step of a run: screened (the code today) against the unscreened step.

    python benchmarks/optimum.py [--planners all] [--subjects DEMO01,...] [--skip-large]
                                 [--skip-cli]

Every task of ``trajbench run --planners all`` on the demo runs once in this process, as a
worker runs it (:func:`trajbench.worker.execute_task`); its jerk-cost ratio step is run twice on
the same scored record, interleaved, so that both figures come from one run on the same load:

- ``screened``: :func:`trajbench.optimum.with_jerk_cost_ratios` (the feasibility screen of
  :mod:`trajbench.minjerk`, answers cached by content);
- ``unscreened``: the step as it was before the screen, reproduced here (IPOPT decides
  feasibility, the cache keyed by trial and passage times).

Printed: per planner the summed planning time (plan + scoring + ratio step) under each step and
their ratio; per toppra run the time spent outside the plan over the plan time (target: at most
10); whether both steps give the same ratio rows. Then the same for ``--keypoints 595`` with
``quintic`` on DEMO01 (its optimum is degenerate: a keypoint at nearly every sample), and the
wall time of that command through the CLI (target: under 10 s).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

import trajbench.worker
from trajbench.checks import EXACT_KEYPOINT_TOL
from trajbench.errors import TrajbenchError
from trajbench.experiment import ExperimentConfig, build_tasks, prepare_trials
from trajbench.metrics.catalogue import MetricRow
from trajbench.minjerk import optimal_jerk_cost
from trajbench.optimum import RATIO_ROWS, with_jerk_cost_ratios
from trajbench.tasks import RunRecord, Task
from trajbench.types import Keypoints, Limits


class UnscreenedRatios:
    """The ratio step before the screen: IPOPT decides, cache keyed by trial and times."""

    def __init__(self) -> None:
        self.cache: dict[tuple[Any, ...], float | None] = {}

    def __call__(self, record: RunRecord, keypoints: Keypoints, limits: Limits) -> RunRecord:
        cost = record.metric("jerk_cost")
        if cost is None or record.keypoint_tolerance is None:
            return record
        if record.passage_times is not None:
            keypoints = Keypoints(np.asarray(record.passage_times), keypoints.q,
                                  source=keypoints.source)  # fmt: skip
        tol = record.keypoint_tolerance
        tolerance = tol if tol > EXACT_KEYPOINT_TOL else 0.0
        rows = []
        for name, rest in RATIO_ROWS:
            key = (keypoints.source, keypoints.t.tobytes(), round(tolerance, 9), rest,
                   limits.j_max.tobytes(), record.dt)  # fmt: skip
            if key not in self.cache:
                try:
                    self.cache[key] = optimal_jerk_cost(
                        keypoints, limits, tolerance=tolerance, dt=float(record.dt or 0.0),
                        rest_acceleration=rest, screen=False,
                    )  # fmt: skip
                except TrajbenchError:
                    self.cache[key] = None
            best = self.cache[key]
            if best and best > 0:
                rows.append(MetricRow("all", name, cost / best))
        return dataclasses.replace(record, metrics=(*record.metrics, *rows))


def ratio_rows(record: RunRecord) -> dict[str, float]:
    return {m.name: m.value for m in record.metrics if m.name in dict(RATIO_ROWS)}


def measure(tasks: list[Task]) -> list[dict[str, Any]]:
    """Run every task once; time both ratio steps on each scored record."""
    unscreened = UnscreenedRatios()
    timing: dict[str, Any] = {}

    def both(record: RunRecord, keypoints: Keypoints, limits: Limits) -> RunRecord:
        out = {}
        steps = {"screened": with_jerk_cost_ratios, "unscreened": unscreened}
        order = sorted(steps, reverse=bool(timing.pop("odd")))  # alternate who goes first
        for name in order:
            start = time.perf_counter()
            out[name] = steps[name](record, keypoints, limits)
            timing[name] = time.perf_counter() - start
        timing["same"] = ratio_rows(out["screened"]) == ratio_rows(out["unscreened"])
        return out["screened"]

    trajbench.worker.with_jerk_cost_ratios = both  # the worker's own step, timed
    rows = []
    for i, task in enumerate(tasks):
        timing.clear()
        timing["odd"] = i % 2
        start = time.perf_counter()
        record = trajbench.worker.execute_task(task)
        wall = time.perf_counter() - start
        old = float(timing.get("unscreened", 0.0))
        rows.append({
            "planner": task.spec.name, "trial": task.trial.trial,
            "plan": float(record.plan_time_s or 0.0),
            "screened": wall - old, "unscreened": wall - float(timing.get("screened", 0.0)),
            "same": timing.get("same", True), "ratios": len(ratio_rows(record)),
        })  # fmt: skip
    trajbench.worker.with_jerk_cost_ratios = with_jerk_cost_ratios
    return rows


def report(rows: list[dict[str, Any]], title: str) -> None:
    print(f"\n{title}: {len(rows)} runs, planning time [s] = plan + scoring + ratio step")
    by: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        by[row["planner"]].append(row)
    print(f"{'planner':16s} {'runs':>4s} {'plan':>8s} {'unscreened':>11s} {'screened':>9s} "
          f"{'ratio':>6s} {'ratio rows':>10s}")  # fmt: skip
    for name, group in [*by.items(), ("all", rows)]:
        old = sum(r["unscreened"] for r in group)
        new = sum(r["screened"] for r in group)
        plan = sum(r["plan"] for r in group)
        print(f"{name:16s} {len(group):4d} {plan:8.2f} {old:11.2f} {new:9.2f} "
              f"{new / old:6.3f} {sum(r['ratios'] for r in group):10d}")  # fmt: skip
    differ = [f"{r['planner']} {r['trial']}" for r in rows if not r["same"]]
    print("ratio rows of both steps identical:", "yes" if not differ else f"NO: {differ}")
    toppra = [r for r in rows if r["planner"] == "toppra"]
    if toppra:
        outside = [(r["screened"] - r["plan"]) / r["plan"] for r in toppra]
        before = [(r["unscreened"] - r["plan"]) / r["plan"] for r in toppra]
        print(f"toppra, time outside the plan / plan time: screened max {max(outside):.1f} "
              f"(median {np.median(outside):.1f}), unscreened max {max(before):.0f} "
              f"(median {np.median(before):.0f}); target <= 10")  # fmt: skip


def cli_seconds(keypoints: int) -> tuple[float, int]:
    """Wall time [s] and exit code of the --keypoints command through the CLI (screened)."""
    out = Path(tempfile.mkdtemp(prefix="tb-optimum-"))
    cmd = [str(Path(sys.executable).with_name("trajbench")), "run", "--planners", "quintic",
           "--subjects", "DEMO01", "--no-progress", "--no-report", "--keypoints", str(keypoints),
           "--out", str(out)]  # fmt: skip
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    return time.perf_counter() - start, proc.returncode


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--planners", default="all")
    parser.add_argument("--subjects", default=None)
    parser.add_argument("--skip-large", action="store_true", help="skip --keypoints 595")
    parser.add_argument("--skip-cli", action="store_true", help="skip the CLI timing")
    args = parser.parse_args()
    subjects = tuple(args.subjects.split(",")) if args.subjects else None
    config = ExperimentConfig(planners=tuple(args.planners.split(",")), subjects=subjects)
    limits = config.limits
    tasks = build_tasks(config, prepare_trials(config, limits), limits)
    report(measure(tasks), f"demo, --planners {args.planners}")
    if not args.skip_large:
        large = ExperimentConfig(planners=("quintic",), subjects=("DEMO01",), keypoints=595)
        report(measure(build_tasks(large, prepare_trials(large, limits), limits)),
               "demo DEMO01, quintic, --keypoints 595")  # fmt: skip
        if not args.skip_cli:
            seconds, code = cli_seconds(595)
            print(f"\n`trajbench run --planners quintic --subjects DEMO01 --keypoints 595 "
                  f"--no-report`: {seconds:.1f} s wall, exit {code}; target < 10 s")  # fmt: skip


if __name__ == "__main__":
    main()
