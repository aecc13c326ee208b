"""Executor benchmark: speed-up of 2 workers over 1, and per-task overhead of Ray vs the pool.

    python benchmarks/executors.py [--planners all] [--dataset demo] [--skip-ray]
    python benchmarks/executors.py --small-only [--repeats 7]

Prints:
- a small job (quintic on one demo subject, 5 runs, as `trajbench run` with 1 or 2 workers):
  median wall time in this process, with one isolated worker, with 2 workers started as the
  work asks (the pool's policy) and with 2 workers started at once (the policy before it), the
  executors interleaved in each repeat;
- wall time of the same experiment with 1 and 2 local workers, and the speed-up (target: at
  least 1.7x on a 2-core machine), plus Ray with 2 CPUs;
- the machine's own ceiling for that work: two independent serial copies run at once;
- per-task overhead: a batch of near-instant tasks (the spline planner) through the serial loop,
  the 2-process pool and Ray, with each executor's start-up measured apart.

Results of the 1- and 2-worker runs are also compared for equality (same seeds, same results).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from trajbench.executors import Executor, Growth, LocalExecutor, RayExecutor
from trajbench.experiment import ExperimentConfig
from trajbench.runner import run_experiment
from trajbench.store import ResultsStore


def timed_run(config: ExperimentConfig, executor: Executor) -> tuple[float, Path, int]:
    """Wall time [s] of one experiment, its database, and its number of runs."""
    out = Path(tempfile.mkdtemp(prefix="tb-bench-"))
    start = time.perf_counter()
    outcome = run_experiment(config, out, executor=executor, progress=False)
    return time.perf_counter() - start, outcome.db_path, len(outcome.records)


def _serial_copy(config: ExperimentConfig) -> float:
    return timed_run(config, LocalExecutor(1))[0]


def concurrent_serial_runs(config: ExperimentConfig, copies: int) -> float:
    """Wall time [s] of the slowest of ``copies`` serial runs of the experiment started at once in
    separate processes: what the cores deliver to independent jobs (cache, memory bandwidth and
    the hypervisor shared), the ceiling of any executor's speed-up."""
    import concurrent.futures as cf
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(copies, mp_context=ctx) as pool:
        return max(pool.map(_serial_copy, [config] * copies))


def trajectories(db: Path) -> dict[tuple[str, str, int], np.ndarray]:
    """Every stored plan of the newest experiment."""
    with ResultsStore(db) as store:
        runs = store.runs(store.latest_experiment())
        return {
            (r.trial, r.planner, r.seed): store.trajectory(int(r.id))[1]
            for r in runs.itertuples()
            if store.trajectory(int(r.id)) is not None
        }


class AtOnce(Growth):
    """The pool's policy before workers were started as the work asks: every worker at once."""

    def worth_another(
        self, workers: int, starting: int, waiting: int, running: Sequence[float]
    ) -> bool:
        """Always, while a task waits."""
        return waiting > 0


class EagerPool(LocalExecutor):
    """A pool that starts all its workers at once."""

    growth = AtOnce


def small_job(repeats: int) -> None:
    """Median wall time [s] of a 5-run job with each local executor, interleaved per repeat."""
    config = ExperimentConfig(planners=("quintic",), subjects=("DEMO01",))
    executors: list[tuple[str, Executor]] = [
        ("in this process", LocalExecutor(1)),
        ("1 isolated worker (trajbench run)", LocalExecutor(1, isolated=True)),
        ("2 workers, started as asked", LocalExecutor(2)),
        ("2 workers, started at once", EagerPool(2)),
    ]
    times: dict[str, list[float]] = {label: [] for label, _ in executors}
    for _ in range(repeats):
        for label, executor in executors:
            times[label].append(timed_run(config, executor)[0])
    print(f"\nsmall job: quintic on DEMO01 (5 runs), median of {repeats}, interleaved")
    one = statistics.median(times["1 isolated worker (trajbench run)"])
    for label, values in times.items():
        median = statistics.median(values)
        print(f"  {label:34s}: {median:5.2f} s  ({median / one:.2f}x one isolated worker; "
              f"range {min(values):.2f}-{max(values):.2f} s)")  # fmt: skip


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--planners", default="all")
    parser.add_argument("--dataset", default="demo")
    parser.add_argument("--skip-ray", action="store_true")
    parser.add_argument("--overhead-only", action="store_true", help="only the per-task overhead")
    parser.add_argument("--small-only", action="store_true", help="only the small job")
    parser.add_argument("--repeats", type=int, default=7, help="repeats of the small job")
    shared = Path(__file__).resolve().parents[2] / "shared" / "data" / "ue_adl"
    parser.add_argument(
        "--tiny-dataset",
        default=f"ue-adl:{shared}" if shared.is_dir() else "demo",
        help="dataset of the overhead measurement (default: UE-ADL's 81 trials if present)",
    )
    args = parser.parse_args()
    config = ExperimentConfig(planners=tuple(args.planners.split(",")), dataset=args.dataset)

    if args.small_only:
        small_job(args.repeats)
        return
    if args.overhead_only:
        overhead(args.tiny_dataset, skip_ray=args.skip_ray)
        return
    print(f"experiment: planners={args.planners} dataset={args.dataset} cpus={os.cpu_count()}")
    t1, db1, _ = timed_run(config, LocalExecutor(1))
    print(f"  1 worker : {t1:8.1f} s")
    t2, db2, _ = timed_run(config, LocalExecutor(2))
    print(f"  2 workers: {t2:8.1f} s   speed-up {t1 / t2:.2f}x (target >= 1.7x)")
    t_pair = concurrent_serial_runs(config, copies=2)
    print(
        f"  ceiling  : two independent serial copies at once take {t_pair:.1f} s each, so the "
        f"machine gives at most {2 * t1 / t_pair:.2f}x for this work (no executor involved)"
    )
    a, b = trajectories(db1), trajectories(db2)
    same = a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    print(f"  identical results with 1 and 2 workers: {same}")
    if not args.skip_ray:
        tr, dbr, _ = timed_run(config, RayExecutor(2))
        r = trajectories(dbr)
        same_ray = r.keys() == a.keys() and all(np.array_equal(a[k], r[k]) for k in a)
        print(f"  ray (2)  : {tr:8.1f} s   speed-up {t1 / tr:.2f}x; identical: {same_ray}")

    overhead(args.tiny_dataset, skip_ray=args.skip_ray)
    small_job(args.repeats)


def overhead(dataset: str, *, skip_ray: bool) -> None:
    """Per-task overhead of each executor, start-up measured apart.

    Start-up is the wall time of a one-trial experiment; the overhead per task is
    (wall time of the many-task experiment - its start-up - the serial time / 2) / tasks: what
    each task costs beyond its share of the work on 2 workers.
    """
    many = ExperimentConfig(planners=("spline",), dataset=dataset)
    one = ExperimentConfig(planners=("spline",), dataset="demo", subjects=("DEMO01",))
    ts, _, n_tasks = timed_run(many, LocalExecutor(1))
    print(f"\nper-task overhead: {n_tasks} near-instant tasks (spline on {dataset})")
    print(f"  serial   : {ts:6.2f} s")
    executors: list[tuple[str, Executor]] = [("pool (2)", LocalExecutor(2))]
    if not skip_ray:
        executors.append(("ray (2)", RayExecutor(2)))
    for label, executor in executors:
        t_start, _, n_one = timed_run(one, executor)
        t_many, _, _ = timed_run(many, executor)
        ideal = ts * (n_tasks - n_one) / n_tasks / 2  # the work itself, spread over 2 workers
        per_task = (t_many - t_start - ideal) / (n_tasks - n_one)
        print(
            f"  {label:9s}: {t_many:6.2f} s; start-up {t_start:5.2f} s; "
            f"overhead {1e3 * per_task:6.1f} ms/task"
        )


if __name__ == "__main__":
    main()
