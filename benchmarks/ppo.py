"""Benchmarks of the ``ppo`` planner on UE-ADL trials: speed of the batched loop, and results.

``targets`` measures the batched training loop against stable-baselines3's own stepwise loop
(today's loop) in the same run, on the same trials, each training in a fresh worker process
(peak resident memory per worker, pinned like its parent):

- ``paper`` profile, one trial, all 3 seeds: wall time of each loop and the ratio;
- ``quick`` profile: wall time per trial of each loop and the ratio;
- the same learning: per trial and seed, the deterministic policy's return on a time-ordered
  pass, its jerk SD per joint and its keypoint RMSE, for both loops (and the batched loop with
  the stepwise profile's schedule), and whether the batched loop's mean lies within the
  stepwise loop's seed-to-seed spread; ``--reference-seed`` adds the stepwise loop with other
  seeds, which shows how often two sets of seeds of the same loop agree by that test.

``floor`` prints the time the ``paper`` profile's update needs for its arithmetic alone: Table
1's networks, forward, backward and Adam, in plain torch on one thread, times its gradient
steps, for minibatches of 62 distinct states (t drawn from the grid) and 128 (t ~ U(0, 1)).

``stacked`` trains one trial of the ``paper`` profile with the stacked update (and, with
``--loops``, the same with its large products in MKL's ``bmm``), with today's per-seed
``PPO.train``, and with the batched loop as it was before the stacked update (``--before``, a
commit of this repository, trained from its own sources in a child process on the same core),
and times the floor at the same sizes, interleaved round by round, and prints the ratios of
each round (targets: stacked at most 1.2x the floor, 0.5x the loop before the stacked update),
in wall and CPU time; ``--compile`` adds torch.compile's cold and warm compile times of the
step's loss head.

``concurrent`` trains one trial with this code and with an earlier commit's sources
(``--against``), both at once on one core, round by round, and prints the ratio of their CPU
times and whether their plans are the same bits: the A/B that holds still on a machine whose
speed drifts, for versions whose times are close (each sees the other's cache traffic, so it
is the ratio on a shared core).

``full-run`` prints the wall time of ``trajbench run --planners ppo --profile paper`` over every
trial of the dataset with 2 workers, and the peak memory of its processes.

Every figure is printed with the load average at the time and the busiest other processes.

``quality`` prints, per trial and sampling mode, the metrics against ``quintic`` (the paper's
baseline), ``spline`` (the reference PPO corrects) and ``casadi-minjerk`` (the minimum-jerk
optimum): per-joint jerk SD change against quintic (the paper claims a fall of at least 70 %),
keypoint RMSE (goal <= 0.01 rad), and the jerk-cost ratio to the casadi optimum (goal <= 1.5).

``sampling`` trains the printed method with Algorithm 1's t ~ U(0, 1) and with t drawn from
training grids of several finenesses, and prints the same figures and the training time.

``variants`` trains the printed method (``variant="paper"``) and the reconstruction on the same
trials and seeds and prints, per variant, the plan's jerk, angle and velocity SD per joint, its
keypoint RMSE and return. ``sensitivity`` varies one constant of the printed method at a time
(×0.5, ×2) on the ``quick`` profile and prints the same figures. ``clip`` prints the angle and
velocity SD per joint of the planned trajectory under each reading of Algorithm 1 line 16's
±π/2 clip.

Usage::

    taskset -c 1 python benchmarks/ppo.py targets --trials 5 --epochs 2,3,10 --reference-seed 1
    python benchmarks/ppo.py full-run
    taskset -c 1 python benchmarks/ppo.py floor
    taskset -c 1 python benchmarks/ppo.py stacked --rounds 2 --compile
    taskset -c 1 python benchmarks/ppo.py concurrent --against 31fb2ee --episodes 300
    python benchmarks/ppo.py quality --profile quick --trials 15
    python benchmarks/ppo.py quality --profile paper --trials 2 --sampling random --json out.json
    taskset -c 1 python benchmarks/ppo.py variants --profile quick --trials 6
    taskset -c 1 python benchmarks/ppo.py sampling --trials 3
    taskset -c 1 python benchmarks/ppo.py sensitivity --trials 3
    taskset -c 1 python benchmarks/ppo.py clip --trials 3
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, cast

import numpy as np

from trajbench.data.datasets import load_dataset, prepare_trial
from trajbench.errors import TrajbenchError, UnknownPlannerError
from trajbench.metrics.kinematics import jerk_cost, standard_deviations
from trajbench.metrics.tracking import keypoint_max_error, keypoint_rmse
from trajbench.planners.base import Planner
from trajbench.planners.ppo import ABLATIONS, PPOConfig, make_config, train
from trajbench.planners.ppo.batch_training import TrainingJob, train_jobs
from trajbench.planners.ppo.reward import ACTION_DIM
from trajbench.planners.ppo.training import deterministic_torch
from trajbench.registry import make
from trajbench.robot import load_profile
from trajbench.tasks import task_rng
from trajbench.types import N_JOINTS, Keypoints, Limits, PlanResult

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATASET = f"ue-adl:{REPO.parent / 'shared' / 'data' / 'ue_adl'}"
JERK_SD_GOAL = 70.0
"""The paper's claim: jerk SD of every joint falls by at least this many percent vs quintic."""
RMSE_GOAL = 0.01
"""Keypoint RMSE goal [rad]."""
RATIO_GOAL = 1.5
"""Jerk-cost ratio goal against the casadi-minjerk optimum."""
PAPER_GOAL_S = 30.0
"""Target wall time of the ``paper`` profile, one trial, all seeds, one core [s]."""
QUICK_GOAL_S = 1.0
"""Target wall time of the ``quick`` profile per trial [s]."""
MEMORY_GOAL_MIB = 1024.0
"""Target peak resident memory per worker [MiB]."""
STEPWISE_SCHEDULE = "batched-with-stepwise-schedule"
"""The ``--loop`` of a worker that runs the stepwise profile's schedule in the batched loop."""
PLANNER = "ppo"
"""Planner name the seeds are drawn for (as ``trajbench run`` draws them)."""
SEED_BOUND = 2**31 - 1
"""As the planner: seeds are drawn in [0, SEED_BOUND)."""


def pick_trials(
    dataset: str, n: int, limits: Limits, subjects: str | None = None
) -> list[Keypoints]:
    """``n`` trials spread evenly over the dataset's deterministic order, as keypoints."""
    series = load_dataset(dataset, subjects=subjects)
    index = np.unique(np.round(np.linspace(0, len(series) - 1, min(n, len(series)))).astype(int))
    return [prepare_trial(series[i], limits).keypoints for i in index]


def optimum(keypoints: Keypoints, limits: Limits, tolerance: float, dt: float) -> float | None:
    """The casadi-minjerk optimum jerk cost [rad²/s⁵], or None when it is not available."""
    try:
        from trajbench.planners.casadi_minjerk import optimal_jerk_cost
    except ImportError:
        return None
    try:
        return float(optimal_jerk_cost(keypoints, limits, tolerance=tolerance, dt=dt))
    except TrajbenchError:
        return None


def figures(result: PlanResult, keypoints: Keypoints) -> dict[str, Any]:
    """Metrics of one plan (NaN when there is no trajectory)."""
    row: dict[str, Any] = {"status": result.status.value, "plan_time_s": result.plan_time_s}
    traj = result.trajectory
    if traj is None:
        return row | {"message": result.message}
    row["jerk_sd"] = standard_deviations(traj)["std_jerk"].tolist()
    row["jerk_cost"] = float(jerk_cost(traj).sum())
    row["kp_rmse"] = keypoint_rmse(traj, keypoints)[1]
    row["kp_max"] = float(keypoint_max_error(traj, keypoints).max())
    for key in ("train_time_s", "env_steps", "env_steps_per_s", "selected_seed"):
        if key in result.info:
            row[key] = result.info[key]
    if "training_curves" in result.info:
        row["training_curves"] = result.info["training_curves"]
    if result.message:
        row["message"] = result.message
    return row


def fmt(values: list[float], spec: str = "7.2f") -> str:
    """Numbers joined by spaces."""
    return " ".join(format(v, spec) for v in values)


def quality(args: argparse.Namespace) -> None:
    """The planners' metrics on the trials (the ``quality`` command)."""
    limits = load_profile().limits
    trials = pick_trials(args.dataset, args.trials, limits, args.subjects)
    samplings = ["continuous", "ordered"] if args.sampling == "both" else [args.sampling]
    planners: dict[str, Planner] = {"quintic": make("quintic", dt=args.dt)}
    planners["spline"] = make("spline", dt=args.dt)
    try:
        planners["casadi-minjerk"] = make("casadi-minjerk", dt=args.dt)
    except UnknownPlannerError:
        print("casadi-minjerk: not available yet (jerk-cost ratios skipped)")
    ablations = list(ABLATIONS) if args.ablation == "all" else [args.ablation]
    for s in samplings:
        for ab in ablations:
            label = f"ppo-{s}" if len(ablations) == 1 else f"ppo-{s}-{ab}"
            planners[label] = make("ppo", dt=args.dt, profile=args.profile, ablation=ab, sampling=s)
    ppo_tol = next(p for n, p in planners.items() if n.startswith("ppo")).keypoint_tolerance
    print(f"profile={args.profile} ablation={args.ablation} trials={len(trials)} "
          f"torch threads=1 (training); started {time.strftime('%H:%M:%S')}")  # fmt: skip

    rows: list[dict[str, Any]] = []
    for kp in trials:
        opt_tol = optimum(kp, limits, ppo_tol, args.dt)
        opt_exact = optimum(kp, limits, 0.0, args.dt)
        base_sd = None
        for name, planner in planners.items():
            result = planner.plan(kp, limits, rng=task_rng(args.seed, kp.source, name))
            row = {"trial": kp.source, "planner": name, **figures(result, kp)}
            if name == "quintic":
                base_sd = np.array(row.get("jerk_sd", [np.nan] * 4))
            if "jerk_sd" in row and base_sd is not None:
                row["jerk_sd_change_pct"] = (
                    100 * (np.array(row["jerk_sd"]) / base_sd - 1)
                ).tolist()
            if "jerk_cost" in row:
                row["ratio_tol"] = row["jerk_cost"] / opt_tol if opt_tol else None
                row["ratio_exact"] = row["jerk_cost"] / opt_exact if opt_exact else None
            rows.append(row)
            print_row(row)
    summarise(rows, samplings)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1), encoding="utf-8")
        print(f"figures written to {args.json}")


def print_row(row: dict[str, Any]) -> None:
    """One line a plan."""
    if "jerk_sd" not in row:
        print(f"{row['trial']:<14} {row['planner']:<42} {row['status']}: {row.get('message')}")
        return
    train = ""
    if "train_time_s" in row:
        train = f" train {row['train_time_s']:6.1f} s, {row['env_steps_per_s']:5.0f} steps/s"
    ratio = "  ratio(tol/exact) " + " / ".join(
        "n/a" if row.get(k) is None else f"{row[k]:.2f}" for k in ("ratio_tol", "ratio_exact")
    )
    print(
        f"{row['trial']:<14} {row['planner']:<42} {row['status']:<15} "
        f"kpRMSE {row['kp_rmse']:.4f} max {row['kp_max']:.4f}  jerkSD [{fmt(row['jerk_sd'])}] "
        f"vs quintic [{fmt(row['jerk_sd_change_pct'], '+5.0f')}] %{ratio}{train}"
    )


def verdict(holds: bool | None) -> str:
    """'holds', 'does NOT hold' or 'n/a'."""
    return "n/a" if holds is None else "holds" if holds else "does NOT hold"


def summarise(rows: list[dict[str, Any]], samplings: list[str]) -> None:
    """Means over the trials and the paper's claims, per planner."""
    print("\nsummary (over trials)")
    for name in dict.fromkeys(r["planner"] for r in rows):
        mine = [r for r in rows if r["planner"] == name and "jerk_sd" in r]
        if not mine:
            continue
        change = np.array([r["jerk_sd_change_pct"] for r in mine])
        rmse = np.array([r["kp_rmse"] for r in mine])
        ratios = [r["ratio_tol"] for r in mine if r.get("ratio_tol") is not None]
        exact = [r["ratio_exact"] for r in mine if r.get("ratio_exact") is not None]
        ok = sum(r["status"] == "ok" for r in mine)
        line = (
            f"{name:<42} ok {ok}/{len(mine)}  jerkSD change mean [{fmt(change.mean(0), '+5.1f')}] "
            f"worst [{fmt(change.max(0), '+5.1f')}] %  kpRMSE mean {rmse.mean():.4f} "
            f"max {rmse.max():.4f}"
        )
        if ratios:
            line += f"  ratio mean {np.mean(ratios):.2f} (exact kp {np.mean(exact):.2f})"
        if "train_time_s" in mine[0]:
            line += (
                f"  train {np.mean([r['train_time_s'] for r in mine]):.1f} s/trial, "
                f"{np.mean([r['env_steps_per_s'] for r in mine]):.0f} steps/s"
            )
        print(line)
        if name.startswith("ppo"):
            claim = bool((change <= -JERK_SD_GOAL).all())
            print(
                f"  claim jerk SD -{JERK_SD_GOAL:.0f}% on every joint and trial: {verdict(claim)}; "
                f"RMSE <= {RMSE_GOAL}: {verdict(rmse.max() <= RMSE_GOAL)}; "
                f"ratio <= {RATIO_GOAL}: {verdict(max(ratios) <= RATIO_GOAL if ratios else None)}"
            )


def load_note() -> str:
    """The 1, 5 and 15 minute load averages, as ``uptime`` prints them."""
    return "load {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def other_processes(limit: int = 4) -> str:
    """The busiest processes that are not this benchmark or its workers (``ps``)."""
    mine = {os.getpid(), os.getppid()}
    try:
        text = subprocess.run(["ps", "-eo", "pid,ppid,pcpu,rss,args", "--sort=-pcpu"],
                              capture_output=True, text=True, check=True).stdout  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return "(ps not available)"
    rows = []
    for line in text.splitlines()[1:]:
        pid, ppid, pcpu, rss, args = line.split(None, 4)
        if int(pid) in mine or int(ppid) in mine or float(pcpu) < 1.0:
            continue
        rows.append(f"{float(pcpu):.0f}% {int(rss) // 1024} MiB {args[:70]}")
    return "; ".join(rows[:limit]) or "none above 1% CPU"


def seed_figures(trained: Any, keypoints: Keypoints, dt: float) -> list[dict[str, Any]]:
    """Per trained seed: deterministic return, jerk SD per joint [rad/s³], keypoint RMSE [rad]."""
    out = []
    for k, run in enumerate(trained.runs):
        traj = trained.trajectory(dt, k)
        out.append({
            "seed": run.seed,
            "return": run.eval_return,
            "jerk_sd": standard_deviations(traj)["std_jerk"].tolist(),
            "kp_rmse": keypoint_rmse(traj, keypoints)[1],
        })  # fmt: skip
    return out


def stepwise_schedule(profile: str) -> PPOConfig:
    """The stepwise profile's settings (its episodes, rollouts, epochs, minibatches and budget)
    trained by the batched loop: what batching changes, without Algorithm 1's schedule."""
    config = make_config(profile, loop="stepwise")
    return replace(config, ppo=replace(config.ppo, loop="batched", fused_adam=True))


def train_worker(args: argparse.Namespace) -> None:
    """Train one trial in this (fresh) process and print its figures as one JSON line."""
    limits = load_profile().limits
    series = load_dataset(args.dataset)[args.trial_index]
    keypoints = prepare_trial(series, limits).keypoints
    if args.loop == STEPWISE_SCHEDULE:
        config = stepwise_schedule(args.profile)
    else:
        config = make_config(args.profile, loop=args.loop)
    if args.epochs:
        config = replace(config, ppo=replace(config.ppo, n_epochs=args.epochs))
    seed = int(task_rng(args.seed, keypoints.source, PLANNER).integers(SEED_BOUND))
    start = time.perf_counter()
    with deterministic_torch():  # a process's first call imports torch's compiler stack
        pass
    warmup = time.perf_counter() - start
    load_before = os.getloadavg()
    start = time.perf_counter()
    trained = train(keypoints, limits, config=config, seed=seed)
    seconds = time.perf_counter() - start
    row = {
        "trial": keypoints.source,
        "profile": args.profile,
        "loop": args.loop,
        "epochs": config.ppo.n_epochs,
        "updates": len(trained.best.curve),
        "seconds": seconds,
        "warmup_s": warmup,
        "seeds": seed_figures(trained, keypoints, args.dt),
        "selected": trained.best.seed,
        "peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "load_before": load_before,
        "load_after": os.getloadavg(),
    }
    print(json.dumps(row))


def lockstep_worker(args: argparse.Namespace) -> None:
    """Time, in this process, trainings one after the other against the same trainings in
    lockstep (:func:`train_jobs`), and check that they give the same trajectories."""
    limits = load_profile().limits
    series = load_dataset(args.dataset)
    trials = [prepare_trial(series[int(i)], limits).keypoints for i in args.indices.split(",")]
    config = make_config(args.profile)
    seeds = [int(task_rng(args.seed, kp.source, PLANNER).integers(SEED_BOUND)) for kp in trials]
    with deterministic_torch():  # the one-off import, outside the timings
        pass
    if args.split_seeds:  # one trial's seeds: one seed per job
        single = replace(config, ppo=replace(config.ppo, seeds=1))
        jobs = [TrainingJob(trials[0], limits, single, seeds[0] + k)
                for k in range(config.ppo.seeds)]  # fmt: skip
    else:
        jobs = [TrainingJob(kp, limits, config, s) for kp, s in zip(trials, seeds, strict=True)]
    start = time.perf_counter()
    alone = [train_jobs([job])[0] for job in jobs]
    sequential = time.perf_counter() - start
    start = time.perf_counter()
    together = train_jobs(jobs)
    lockstep = time.perf_counter() - start
    same = all(np.array_equal(a.trajectory(args.dt).q, b.trajectory(args.dt).q)
               for a, b in zip(alone, together, strict=True))  # fmt: skip
    row = {"jobs": len(jobs), "profile": args.profile, "split_seeds": args.split_seeds,
           "sequential_s": sequential, "lockstep_s": lockstep, "same": same}  # fmt: skip
    print(json.dumps(row))


def run_worker(args: argparse.Namespace, index: int, profile: str, loop: str,
               epochs: int | None = None) -> dict[str, Any]:  # fmt: skip
    """One training in a fresh process (pinned as this one, one thread); its JSON figures."""
    cmd = [sys.executable, __file__, "_train", "--dataset", args.dataset, "--trial-index",
           str(index), "--profile", profile, "--loop", loop, "--seed", str(args.seed)]  # fmt: skip
    if epochs:
        cmd += ["--epochs", str(epochs)]
    return _worker(cmd)


def _worker(cmd: list[str]) -> dict[str, Any]:
    """Run a worker command (one thread) and read the JSON line it prints."""
    env = os.environ | {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"worker failed ({' '.join(cmd)}):\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def replace_seed(args: argparse.Namespace, seed: int) -> argparse.Namespace:
    """A copy of the parsed options with another run seed."""
    return argparse.Namespace(**(vars(args) | {"seed": seed}))


def describe(row: dict[str, Any]) -> str:
    """One line: the run, its wall time, memory and the load around it."""
    before, after = row["load_before"], row["load_after"]
    return (f"{row['trial']:<12} {row['profile']:<5} {row['loop']:<8} epochs {row['epochs']:>2}: "
            f"{row['seconds']:7.1f} s  peak {row['peak_mib']:4.0f} MiB  "
            f"load {before[0]:.2f} -> {after[0]:.2f}")  # fmt: skip


def spread_table(pairs: list[tuple[dict[str, Any], dict[str, Any]]]) -> None:
    """Per trial: each loop's seeds (min / mean / max) and whether the batched mean is inside
    the stepwise loop's seed-to-seed spread."""
    metrics = [("return", lambda s: s["return"])]
    metrics += [(f"jerk SD J{j + 1}", lambda s, j=j: s["jerk_sd"][j]) for j in range(4)]
    metrics += [("kp RMSE", lambda s: s["kp_rmse"])]
    inside = total = 0
    print(f"\n{'trial':<12} {'metric':<10} {'stepwise min / mean / max':>33}   "
          f"{'batched min / mean / max':>33}  inside")  # fmt: skip
    for step, fast in pairs:
        for name, get in metrics:
            a = np.array([get(s) for s in step["seeds"]])
            b = np.array([get(s) for s in fast["seeds"]])
            ok = bool(a.min() <= b.mean() <= a.max())
            inside, total = inside + ok, total + 1
            print(f"{step['trial']:<12} {name:<10} {a.min():10.4g} {a.mean():10.4g} "
                  f"{a.max():10.4g}   {b.min():10.4g} {b.mean():10.4g} {b.max():10.4g}  "
                  f"{'yes' if ok else 'NO'}")  # fmt: skip
    print(f"batched mean inside the stepwise seed spread: {inside} of {total} (trial, metric)")
    print("the seed each plan uses (highest return): return, jerk SD J1..J4, kp RMSE")
    for step, fast in pairs:
        for row in (step, fast):
            s = next(x for x in row["seeds"] if x["seed"] == row["selected"])
            print(f"  {row['trial']:<12} {row['loop']:<30} {s['return']:7.2f}  "
                  f"[{fmt(s['jerk_sd'], '6.2f')}]  {s['kp_rmse']:.4f}")  # fmt: skip


def targets(args: argparse.Namespace) -> None:
    """The batched loop against the stepwise loop (the ``targets`` command)."""
    limits = load_profile().limits
    series = load_dataset(args.dataset)
    count = len(series)
    picks = np.unique(np.round(np.linspace(0, count - 1, args.trials)).astype(int)).tolist()
    names = [prepare_trial(series[i], limits).keypoints.source for i in picks]
    print(f"targets: {len(picks)} trials of {count} ({', '.join(names)}); affinity "
          f"{sorted(os.sched_getaffinity(0))}; one torch thread per worker")  # fmt: skip
    print(f"at start: {load_note()}; other processes: {other_processes()}")
    extra = [int(e) for e in args.epochs.split(",")] if args.epochs else []

    print("\n[quick profile] per trial")
    quick = []
    for i in picks[: args.quick_trials]:
        step = run_worker(args, i, "quick", "stepwise")
        fast = run_worker(args, i, "quick", "batched")
        quick.append((step, fast))
        print(describe(step))
        print(describe(fast) + f"  ratio {step['seconds'] / fast['seconds']:.1f}x")

    print("\n[paper profile] per trial, all seeds (the first trial is the speed target)")
    paper, variants, schedule = [], [], []
    for n, i in enumerate(picks):
        step = run_worker(args, i, "paper", "stepwise")
        fast = run_worker(args, i, "paper", "batched")
        same = run_worker(args, i, "paper", STEPWISE_SCHEDULE)
        paper.append((step, fast))
        schedule.append((step, same))
        print(describe(step))
        print(describe(fast) + f"  ratio {step['seconds'] / fast['seconds']:.1f}x")
        print(describe(same) + f"  ratio {step['seconds'] / same['seconds']:.1f}x")
        for e in extra if n == 0 else []:
            row = run_worker(args, i, "paper", "batched", e)
            variants.append(row)
            print(describe(row) + f"  ratio {step['seconds'] / row['seconds']:.1f}x")
        print(f"  after this trial: {load_note()}; other processes: {other_processes()}")

    print("\nbatched loop, Algorithm 1's schedule (the paper profile), against the stepwise loop")
    spread_table(paper)
    print("\nbatched loop with the stepwise profile's schedule, against the stepwise loop")
    spread_table(schedule)
    if args.reference_seed is not None:
        print(f"\nthe null reference: the stepwise loop with run seed {args.reference_seed} "
              "(other seeds), against the stepwise loop")  # fmt: skip
        again = [run_worker(replace_seed(args, args.reference_seed), i, "paper", "stepwise")
                 for i in picks]  # fmt: skip
        spread_table([(pair[0], row) for pair, row in zip(paper, again, strict=True)])
    if variants:
        print("\nother epoch counts on the first trial, against the same stepwise seeds")
        spread_table([(paper[0][0], row) for row in variants])

    print("\n[one process] trainings one after the other vs in lockstep (same trajectories)")
    base = [sys.executable, __file__, "_lockstep", "--dataset", args.dataset,
            "--seed", str(args.seed)]  # fmt: skip
    quick_set = ",".join(str(i) for i in picks[: args.quick_trials])
    commands = [
        [*base, "--indices", quick_set, "--profile", "quick"],
        [*base, "--indices", str(picks[0]), "--profile", "paper", "--split-seeds"],
    ]
    for cmd in commands:
        row = _worker(cmd)
        what = "seeds of one trial" if row["split_seeds"] else "trials"
        print(f"{row['profile']}, {row['jobs']} {what}: one after the other "
              f"{row['sequential_s']:.1f} s, lockstep {row['lockstep_s']:.1f} s, ratio "
              f"{row['sequential_s'] / row['lockstep_s']:.2f}x; same trajectories: {row['same']}; "
              f"{load_note()}")  # fmt: skip

    step, fast = paper[0]
    peak = max(r["peak_mib"] for pair in paper + quick + schedule for r in pair)
    quick_fast = [f["seconds"] for _, f in quick]
    quick_ratio = [s["seconds"] / f["seconds"] for s, f in quick]
    print("\nsummary")
    print(f"paper, {fast['trial']}, {len(fast['seeds'])} seeds: batched {fast['seconds']:.1f} s "
          f"(goal <= {PAPER_GOAL_S:.0f} s: {verdict(fast['seconds'] <= PAPER_GOAL_S)}), stepwise "
          f"{step['seconds']:.1f} s, ratio {step['seconds'] / fast['seconds']:.1f}x")  # fmt: skip
    for row in variants:
        print(f"  batched with {row['epochs']} epochs per update: {row['seconds']:.1f} s, ratio "
              f"{step['seconds'] / row['seconds']:.1f}x")  # fmt: skip
    same = schedule[0][1]
    print(f"  batched with the stepwise schedule: {same['seconds']:.1f} s, ratio "
          f"{step['seconds'] / same['seconds']:.1f}x")  # fmt: skip
    if quick:
        print(f"quick: batched median {np.median(quick_fast):.2f} s, max {max(quick_fast):.2f} s "
              f"per trial (goal <= {QUICK_GOAL_S:.0f} s: "
              f"{verdict(max(quick_fast) <= QUICK_GOAL_S)}); ratio median "
              f"{np.median(quick_ratio):.1f}x")  # fmt: skip
    print(f"peak resident memory of a worker: {peak:.0f} MiB (goal <= {MEMORY_GOAL_MIB:.0f} MiB: "
          f"{verdict(peak <= MEMORY_GOAL_MIB)})")  # fmt: skip
    print(f"at end: {load_note()}; other processes: {other_processes()}")
    if args.json:
        rows = {"quick": quick, "paper": paper, "variants": variants, "schedule": schedule}
        args.json.write_text(json.dumps(rows, indent=1), encoding="utf-8")
        print(f"figures written to {args.json}")


def full_run(args: argparse.Namespace) -> None:
    """``trajbench run --planners ppo --profile paper`` over the whole dataset (the ``full-run``
    command): wall time and the peak memory of its processes."""
    trajbench = shutil.which("trajbench", path=str(Path(sys.executable).parent)) or "trajbench"
    out = Path(args.out or tempfile.mkdtemp(prefix="ppo-full-run-"))
    cmd = [trajbench, "run", "--planners", "ppo", "--profile", "paper", "--dataset", args.dataset,
           "--workers", str(args.workers), "--out", str(out), "--no-progress"]  # fmt: skip
    print(f"full run: {' '.join(cmd)}")
    print(f"at start: {load_note()}; other processes: {other_processes()}")
    start = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(done.stdout[-3000:])
    if done.returncode != 0:
        print(done.stderr[-3000:])
    print(f"exit code {done.returncode}; wall time {seconds:.0f} s ({seconds / 60:.1f} min); "
          f"largest process of the run (main or worker): {peak:.0f} MiB")  # fmt: skip
    print(f"at end: {load_note()}; other processes: {other_processes()}")


SENSITIVITY: dict[str, tuple[str, str]] = {
    "alpha1": ("paper_reward", "α₁ eq. 8"),
    "alpha2": ("paper_reward", "α₂ eq. 9"),
    "lam": ("paper_reward", "λ eq. 9"),
    "eta": ("paper_reward", "η eq. 9"),
    "alpha3": ("paper_reward", "α₃ eq. 10"),
    "beta": ("paper_reward", "β eq. 10"),
    "v_safe_scale": ("paper_reward", "V_safe eq. 10"),
    "v_max_scale": ("paper_reward", "V_max eq. 10"),
    "gamma1": ("paper_reward", "γ₁ eq. 11"),
    "gamma2": ("paper_reward", "γ₂ eq. 11"),
    "gamma3": ("paper_reward", "γ₃ eq. 11"),
    "k1": ("paper_reward", "k₁ eq. 11"),
    "delta1": ("paper_reward", "δ₁ eq. 11"),
    "delta2": ("paper_reward", "δ₂ eq. 11"),
    "time_step_max": ("env", "Amp_time Alg. 1"),
    "angle_amp": ("env", "Amp_angle Alg. 1"),
    "target_entropy_per_dim": ("ppo", "H_target eq. 5"),
    "ent_adapt_rate": ("ppo", "α eq. 5"),
}
"""The printed method's unstated constants: the part of the config each lives in, its label."""


def scaled(config: PPOConfig, name: str, factor: float) -> PPOConfig:
    """``config`` with the constant ``name`` (a key of :data:`SENSITIVITY`) times ``factor``."""
    part = SENSITIVITY[name][0]
    settings = getattr(config, part)
    value = config.env.amp_angle if name == "angle_amp" else getattr(settings, name)
    if name == "delta2":  # keep δ₂ > δ₁
        value = max(value, config.paper_reward.delta1 / factor * 1.0001)
    return replace(config, **{part: replace(settings, **{name: value * factor})})


def plan_figures(trained: Any, keypoints: Keypoints, dt: float) -> dict[str, Any]:
    """The plan's SDs per joint (jerk, angle, velocity), keypoint RMSE [rad] and return."""
    traj = trained.trajectory(dt)
    sd = standard_deviations(traj)
    return {"jerk_sd": sd["std_jerk"].tolist(), "q_sd": sd["std_q"].tolist(),
            "qd_sd": sd["std_qd"].tolist(), "kp_rmse": keypoint_rmse(traj, keypoints)[1],
            "return": trained.best.eval_return}  # fmt: skip


def mean_figures(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The mean over trials of every figure of :func:`plan_figures`."""
    return {key: np.mean([r[key] for r in rows], axis=0).tolist() for key in rows[0]}


def print_figures(label: str, m: dict[str, Any]) -> None:
    """One line: jerk SD, angle SD, velocity SD per joint, keypoint RMSE [mrad], return."""
    sds = f"{fmt(m['jerk_sd'], '.2f')} | {fmt(m['q_sd'], '.4f')} | {fmt(m['qd_sd'], '.4f')}"
    print(f"| {label} | {sds} | {1000 * m['kp_rmse']:.2f} | {m['return']:.2f} |")


FIGURES_HEADER = (
    "| setting | jerk SD J1..J4 [rad/s³] | angle SD J1..J4 [rad] | velocity SD J1..J4 [rad/s] "
    "| kp RMSE [mrad] | return |\n|---|---|---|---|---|---|"
)


def train_trials(
    trials: list[Keypoints], limits: Limits, config: PPOConfig, args: argparse.Namespace
) -> list[dict[str, Any]]:
    """Train ``config`` on every trial (seeds from ``task_rng``, as ``trajbench run``)."""
    rows = []
    for kp in trials:
        seed = int(task_rng(args.seed, kp.source, PLANNER).integers(SEED_BOUND))
        rows.append(plan_figures(train(kp, limits, config=config, seed=seed), kp, args.dt))
    return rows


def compare_configs(args: argparse.Namespace, configs: dict[str, PPOConfig]) -> None:
    """Train each config on the same trials and seeds; print the mean figures and the time."""
    limits = load_profile().limits
    trials = pick_trials(args.dataset, args.trials, limits)
    print(f"{args.profile}, {len(trials)} trials: {', '.join(k.source for k in trials)}; "
          f"{load_note()}; other processes: {other_processes()}")  # fmt: skip
    print(FIGURES_HEADER)
    per: dict[str, list[dict[str, Any]]] = {}
    for label, config in configs.items():
        start = time.perf_counter()
        per[label] = train_trials(trials, limits, config, args)
        print_figures(f"{label} ({time.perf_counter() - start:.0f} s)", mean_figures(per[label]))
    if args.per_trial:
        for k, kp in enumerate(trials):
            for label, rows in per.items():
                print_figures(f"{kp.source} {label}", rows[k])
    print(f"at end: {load_note()}")


def variants(args: argparse.Namespace) -> None:
    """The printed method against the reconstruction, same trials and seeds (``variants``)."""
    compare_configs(
        args, {v: make_config(args.profile, variant=v) for v in ("paper", "reconstructed")}
    )


def sampling_modes(args: argparse.Namespace) -> None:
    """The printed method with Algorithm 1's t ~ U(0, 1) against t drawn from the training grid
    of each fineness in ``--substeps`` (``sampling``)."""
    configs = {"continuous": make_config(args.profile, sampling="continuous")}
    for substeps in (int(n) for n in args.substeps.split(",")):
        configs[f"grid, substeps {substeps}"] = make_config(
            args.profile, sampling="random", substeps=substeps
        )
    compare_configs(args, configs)


def sensitivity(args: argparse.Namespace) -> None:
    """One constant of the printed method at a time, ×0.5 and ×2, ``quick`` (``sensitivity``)."""
    limits = load_profile().limits
    trials = pick_trials(args.dataset, args.trials, limits)
    base = make_config("quick")
    print(f"quick, {len(trials)} trials: {', '.join(k.source for k in trials)}; means over them; "
          f"{load_note()}; other processes: {other_processes()}")  # fmt: skip
    print(FIGURES_HEADER)
    print_figures("defaults", mean_figures(train_trials(trials, limits, base, args)))
    names = args.only.split(",") if args.only else list(SENSITIVITY)
    for name in names:
        for factor in (0.5, 2.0):
            rows = train_trials(trials, limits, scaled(base, name, factor), args)
            print_figures(f"{SENSITIVITY[name][1]} ×{factor:g}", mean_figures(rows))
    print(f"at end: {load_note()}")


def clip_readings(args: argparse.Namespace) -> None:
    """Angle and velocity SD per joint under each reading of line 16's clip (``clip``)."""
    limits = load_profile().limits
    trials = pick_trials(args.dataset, args.trials, limits)
    print(f"{args.profile}, {load_note()}")
    print("| trial | reading | angle SD J1..J4 [rad] | velocity SD J1..J4 [rad/s] | "
          "J3 max [rad] | kp RMSE [mrad] |\n|---|---|---|---|---|---|")  # fmt: skip
    for kp in trials:
        seed = int(task_rng(args.seed, kp.source, PLANNER).integers(SEED_BOUND))
        for reading in ("normalised", "radians"):
            config = make_config(args.profile, angle_clip=reading)
            traj = train(kp, limits, config=config, seed=seed).trajectory(args.dt)
            sd = standard_deviations(traj)
            print(f"| {kp.source} | {reading} | {fmt(sd['std_q'].tolist(), '.4f')} | "
                  f"{fmt(sd['std_qd'].tolist(), '.4f')} | {traj.q[:, 2].max():.3f} | "
                  f"{1000 * keypoint_rmse(traj, kp)[1]:.1f} |")  # fmt: skip


def seconds_per_step(nets: list[Any], optimiser: Any, x: Any, target: Any, repeats: int) -> float:
    """Mean wall time [s] of one gradient step (forward of ``nets`` on ``x``, squared error to
    ``target``, backward, ``optimiser.step``), after 50 steps of warm-up."""
    import torch as th

    def step() -> None:
        loss = ((th.cat([net(x) for net in nets], dim=1) - target) ** 2).mean()
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()

    for _ in range(50):
        step()
    start = time.perf_counter()
    for _ in range(repeats):
        step()
    return (time.perf_counter() - start) / repeats


def arithmetic_floor(args: argparse.Namespace) -> None:
    """The time Table 1's update needs for its arithmetic alone (``floor``): the actor and critic
    MLPs of the ``paper`` profile, forward, backward and fused Adam on minibatches of ``rows``
    states, in plain torch on one thread (no SB3, no rollouts), times the profile's gradient
    steps (updates × seeds × epochs)."""
    import torch as th

    p = make_config("paper").ppo
    steps = p.episodes * p.seeds * p.n_epochs * (p.n_steps // p.batch_size)
    activation = {"relu": th.nn.ReLU, "tanh": th.nn.Tanh}[p.activation]

    def mlp(width_in: int, width_out: int) -> th.nn.Sequential:
        layers: list[th.nn.Module] = []
        for width in p.net_arch:
            layers += [th.nn.Linear(width_in, width), activation()]
            width_in = width
        return th.nn.Sequential(*layers, th.nn.Linear(width_in, width_out))

    print(f"paper profile: net {p.net_arch} {p.activation}, {p.episodes} updates x {p.seeds} "
          f"seeds x {p.n_epochs} epochs = {steps} gradient steps; {load_note()}")  # fmt: skip
    with deterministic_torch():
        for rows in (int(r) for r in args.rows.split(",")):
            gen = th.Generator().manual_seed(args.seed)
            state = 1 + N_JOINTS  # eq. 12: τ and the four angles
            actor, critic = mlp(state, 2 * ACTION_DIM), mlp(state, 1)  # mean and log σ; V
            x = th.rand(rows, state, generator=gen)
            target = th.rand(rows, 2 * ACTION_DIM + 1, generator=gen)
            params = [*actor.parameters(), *critic.parameters()]
            optimiser = th.optim.Adam(params, lr=p.learning_rate, fused=True)
            per = seconds_per_step([actor, critic], optimiser, x, target, args.repeats)
            print(f"  {rows:4d} states per minibatch: {1e3 * per:.2f} ms per gradient step, "
                  f"x {steps} = {per * steps:.1f} s")  # fmt: skip
    print(f"at end: {load_note()}")


def _floor_seconds(config: PPOConfig, rows: int, seed: int) -> float:
    """Wall time [s] of the profile's gradient steps in plain torch (:func:`arithmetic_floor`'s
    loop: one seed's actor and critic, forward, backward, fused Adam, one thread, no SB3), all
    steps of all seeds, with torch's filling of uninitialised memory off (the arithmetic
    alone)."""
    import torch as th

    p = config.ppo
    steps = p.episodes * p.n_epochs * -(-p.n_steps // p.batch_size)
    activation = {"relu": th.nn.ReLU, "tanh": th.nn.Tanh}[p.activation]
    state = 1 + N_JOINTS

    def mlp(width_in: int, width_out: int) -> th.nn.Sequential:
        layers: list[th.nn.Module] = []
        for width in p.net_arch:
            layers += [th.nn.Linear(width_in, width), activation()]
            width_in = width
        return th.nn.Sequential(*layers, th.nn.Linear(width_in, width_out))

    fill = th.utils.deterministic.fill_uninitialized_memory  # type: ignore[attr-defined]
    th.utils.deterministic.fill_uninitialized_memory = False  # type: ignore[attr-defined]
    try:
        start = time.perf_counter()
        for k in range(p.seeds):
            gen = th.Generator().manual_seed(seed + k)
            actor, critic = mlp(state, 2 * ACTION_DIM), mlp(state, 1)
            x = th.rand(rows, state, generator=gen)
            target = th.rand(rows, 2 * ACTION_DIM + 1, generator=gen)
            params = [*actor.parameters(), *critic.parameters()]
            optimiser = th.optim.Adam(params, lr=p.learning_rate, fused=True)
            for _ in range(steps):
                loss = ((th.cat([actor(x), critic(x)], dim=1) - target) ** 2).mean()
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
        return time.perf_counter() - start
    finally:
        th.utils.deterministic.fill_uninitialized_memory = fill  # type: ignore[attr-defined]


STACKED_LOOPS = ("stacked", "stacked-bmm", "today", "before", "floor")
"""What ``stacked`` can time each round: the stacked step, the same without oneDNN's products,
today's per-seed ``PPO.train``, the batched loop before the stacked update (``--before``), and
the plain-torch floor."""

BEFORE_STACKED = "fa009c8"
"""The commit of the batched loop before the stacked update: one ``PPO.train`` per seed, and
the rollouts, rewards and advantages as they were then."""

TRAIN_WORKER = """
import json, os, sys, time
from dataclasses import replace
from trajbench.data.datasets import load_dataset, prepare_trial
from trajbench.planners.ppo import make_config, train
from trajbench.planners.ppo.training import deterministic_torch
from trajbench.robot import load_profile
dataset, index, profile = sys.argv[1], int(sys.argv[2]), sys.argv[3]
seed, dt, episodes, cpu = int(sys.argv[4]), float(sys.argv[5]), int(sys.argv[6]), int(sys.argv[7])
if cpu >= 0:
    os.sched_setaffinity(0, {cpu})
limits = load_profile().limits
keypoints = prepare_trial(load_dataset(dataset)[index], limits).keypoints
config = make_config(profile)
if episodes:
    config = replace(config, ppo=replace(config.ppo, episodes=episodes))
with deterministic_torch():
    pass
start, cpu = time.perf_counter(), time.process_time()
trained = train(keypoints, limits, config=config, seed=seed)
wall, cpu = time.perf_counter() - start, time.process_time() - cpu
print(json.dumps({"wall": wall, "cpu": cpu, "q": trained.trajectory(dt).q.tolist()}))
"""
"""Trains one trial in a child process (on an earlier commit's sources when they are on its
``PYTHONPATH``): arguments dataset, trial index, profile, seed, dt, updates a seed (0: the
profile's) and the CPU to pin it to (-1: as inherited). Prints its wall and CPU time of
``train`` and its plan, as one JSON line."""


def checkout(commit: str, folder: Path) -> Path:
    """The package of ``commit`` laid out under ``folder`` as the installed package maps it
    (``trajbench``, with ``planners``, ``metrics`` and ``data`` as its sub-packages); returns
    the folder to put on ``PYTHONPATH``."""
    done = subprocess.run(["git", "-C", str(REPO), "archive", commit, "trajbench", "planners",
                           "metrics", "data"], capture_output=True, check=False)  # fmt: skip
    if done.returncode != 0:
        tail = (done.stderr.decode(errors="replace").strip().splitlines() or ["?"])[-1]
        raise SystemExit(f"--before {commit}: git archive failed ({tail}); leave 'before' out "
                         "of --loops where the repository's history is not at hand")  # fmt: skip
    archive = done.stdout
    source = folder / "source"
    source.mkdir()
    subprocess.run(["tar", "-x", "-C", str(source)], input=archive, check=True)
    package = folder / "site" / "trajbench"
    package.mkdir(parents=True)
    for entry in (source / "trajbench").iterdir():
        (package / entry.name).symlink_to(entry)
    for name, target in (("planners", "planners"), ("metrics", "metrics"), ("resources", "data")):
        (package / name).symlink_to(source / target)
    return folder / "site"


def _train_before(site: Path, args: argparse.Namespace, seed: int) -> dict[str, Any]:
    """Train the trial on the earlier sources at ``site`` (:data:`TRAIN_WORKER`)."""
    env = os.environ | {"PYTHONPATH": str(site), "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-c", TRAIN_WORKER, args.dataset, str(args.trial_index),
           args.profile, str(seed), str(args.dt), "0", "-1"]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False, cwd=site)
    if done.returncode != 0:
        raise SystemExit(f"the loop of {args.before} failed: {done.stderr.strip()[-2000:]}")
    return cast(dict[str, Any], json.loads(done.stdout.strip().splitlines()[-1]))


def _train_timed(name: str, keypoints: Keypoints, limits: Limits, config: PPOConfig,
                 seed: int) -> Any:  # fmt: skip
    """Train one trial as loop ``name`` of :data:`STACKED_LOOPS` (not the floor)."""
    from trajbench.planners.ppo import stacked

    if name == "today":
        return train(keypoints, limits, config=replace(config, ppo=replace(
            config.ppo, stacked_update=False)), seed=seed)  # fmt: skip
    if name == "stacked-bmm":
        available = stacked.onednn_available
        stacked.onednn_available = lambda: False  # type: ignore[assignment]
        try:
            return train(keypoints, limits, config=config, seed=seed)
        finally:
            stacked.onednn_available = available  # type: ignore[assignment]
    return train(keypoints, limits, config=config, seed=seed)


def stacked_speed(args: argparse.Namespace) -> None:
    """The stacked update against the loops before it and the arithmetic floor (``stacked``).

    Interleaved round by round, one trial of the ``paper`` profile (all seeds) trained by each
    loop of ``--loops`` (:data:`STACKED_LOOPS`): the batched loop with the stacked step (as
    shipped, and with its large products batched in MKL instead of oneDNN), the batched loop
    with stable-baselines3's ``PPO.train`` per seed (today's loop), the batched loop as it was
    before the stacked update (the sources of ``--before``, in a child process pinned like this
    one), and the floor (:func:`_floor_seconds` at the profile's sizes: ``n_steps`` distinct
    states per minibatch, as under Algorithm 1's t ~ U(0, 1)). Prints each time (wall and the
    CPU time of the training: on a loaded machine the CPU time, one torch thread, is the
    steadier), the ratios within each round against the targets (every second round runs the
    loops in reverse order, so that a drift of the machine's speed cancels over a pair), the
    load and the busiest other processes, and whether each loop gave the same plan in every
    round and how far the loops' plans are apart. ``--compile`` then measures torch.compile of
    the step's loss head in fresh processes (:func:`compile_figures`).
    """
    limits = load_profile().limits
    series = load_dataset(args.dataset)[args.trial_index]
    keypoints = prepare_trial(series, limits).keypoints
    config = make_config(args.profile)
    seed = int(task_rng(args.seed, keypoints.source, PLANNER).integers(SEED_BOUND))
    p = config.ppo
    loops = [name.strip() for name in args.loops.split(",")]
    unknown = sorted(set(loops) - set(STACKED_LOOPS))
    if unknown or "stacked" not in loops:
        raise SystemExit(f"--loops: needs stacked, and only {', '.join(STACKED_LOOPS)}; got "
                         f"{args.loops!r}")  # fmt: skip
    print(f"stacked: {keypoints.source}, profile {args.profile} ({p.seeds} seeds x "
          f"{p.episodes} updates x {p.n_epochs} epochs, net {p.net_arch}), {args.rounds} "
          f"round(s); affinity {sorted(os.sched_getaffinity(0))}; one torch thread; before: "
          f"{args.before}")  # fmt: skip
    print(f"at start: {load_note()}; other processes: {other_processes()}")
    with deterministic_torch():  # the one-off import, outside the timings
        pass
    plans: dict[str, list[np.ndarray]] = {n: [] for n in loops if n != "floor"}
    rows: list[dict[str, tuple[float, float]]] = []
    with tempfile.TemporaryDirectory(prefix="trajbench-before-") as folder:
        site = checkout(args.before, Path(folder)) if "before" in loops else None
        for r in range(args.rounds):
            row: dict[str, tuple[float, float]] = {}
            # Odd rounds run the loops in reverse: a machine whose speed drifts over a round
            # then favours no loop across a pair of rounds.
            for name in loops if r % 2 == 0 else loops[::-1]:
                start, cpu = time.perf_counter(), time.process_time()
                if name == "floor":
                    with deterministic_torch():
                        _floor_seconds(config, p.n_steps, args.seed)
                elif name == "before":
                    assert site is not None
                    got = _train_before(site, args, seed)
                    plans[name].append(np.asarray(got["q"]))
                else:
                    trained = _train_timed(name, keypoints, limits, config, seed)
                    plans[name].append(trained.trajectory(args.dt).q)
                row[name] = (time.perf_counter() - start, time.process_time() - cpu)
                if name == "before":  # the child's own timing of train
                    row[name] = (got["wall"], got["cpu"])
                print(f"  round {r + 1}: {name:<11} wall {row[name][0]:6.1f} s, CPU "
                      f"{row[name][1]:6.1f} s  {load_note()}", flush=True)  # fmt: skip
            rows.append(row)
            for k, what in enumerate(("wall", "CPU")):
                print(f"  round {r + 1}, {what:<4} time: {_ratios({n: row[n][k] for n in row})}")
            print(f"  other processes: {other_processes()}")
    same = {k: all(np.array_equal(v[0], q) for q in v) for k, v in plans.items()}
    reference = "before" if "before" in plans else "today" if "today" in plans else "stacked"
    apart = {k: float(np.abs(v[0] - plans[reference][0]).max()) for k, v in plans.items()
             if k != reference}  # fmt: skip
    print(f"same plan in every round: {same}; largest difference from the plan of {reference}: "
          + ", ".join(f"{k} {v:.2e} rad" for k, v in apart.items()))  # fmt: skip
    for k, what in enumerate(("wall", "CPU")):
        med = {n: float(np.median([row[n][k] for row in rows])) for n in loops}
        print(f"median {what} time: " + ", ".join(f"{n} {v:.1f} s" for n, v in med.items())
              + f"; {_ratios(med)}")  # fmt: skip
    print(f"at end: {load_note()}")
    if args.compile:
        compile_figures(args, p.episodes * p.n_epochs * -(-p.n_steps // p.batch_size))


def concurrent_speed(args: argparse.Namespace) -> None:
    """This code's training against an earlier commit's, both at once on one core
    (``concurrent``).

    Round by round, one trial trained by this code and by the sources of ``--against``, each
    in its own process, started together and pinned to the same CPU (the lowest of this
    process's affinity). Sharing the core, both see the same drift of the machine's speed, so
    the ratio of their CPU times holds still where sequential timings move by ±20 % (docs/ppo.md
    §8.1.1); but each also runs beside the other's cache and memory traffic, so the ratio is
    that of the shared core, not of a quiet one. It is meant for versions whose times are close:
    the faster of two runs beside the other for all its time, the slower for part of its, which
    biases the ratio against the faster. Prints each round's CPU times, their ratio and whether
    the two plans are the same bits, then the median ratio.
    """
    limits = load_profile().limits
    series = load_dataset(args.dataset)[args.trial_index]
    keypoints = prepare_trial(series, limits).keypoints
    seed = int(task_rng(args.seed, keypoints.source, PLANNER).integers(SEED_BOUND))
    cpu = min(os.sched_getaffinity(0))
    updates = args.episodes or make_config(args.profile).ppo.episodes
    print(f"concurrent: {keypoints.source}, profile {args.profile}, {updates} updates a seed, "
          f"this code and {args.against} at once on CPU {cpu}, {args.rounds} round(s)")  # fmt: skip
    print(f"at start: {load_note()}; other processes: {other_processes()}")
    ratios = []
    with tempfile.TemporaryDirectory(prefix="trajbench-against-") as folder:
        site = checkout(args.against, Path(folder))
        command = [sys.executable, "-c", TRAIN_WORKER, args.dataset, str(args.trial_index),
                   args.profile, str(seed), str(args.dt), str(args.episodes), str(cpu)]  # fmt: skip
        base = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {
            "OMP_NUM_THREADS": "1"}  # fmt: skip
        for r in range(args.rounds):
            children = {
                "this": subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                         text=True, env=base, cwd=folder),
                "against": subprocess.Popen(command, stdout=subprocess.PIPE,
                                            stderr=subprocess.PIPE, text=True,
                                            env=base | {"PYTHONPATH": str(site)}, cwd=site),
            }  # fmt: skip
            got = {}
            for name, child in children.items():
                out, err = child.communicate()
                if child.returncode != 0:
                    raise SystemExit(f"the training of {name} failed: {err.strip()[-2000:]}")
                got[name] = json.loads(out.strip().splitlines()[-1])
            ratio = got["this"]["cpu"] / got["against"]["cpu"]
            ratios.append(ratio)
            same = np.array_equal(np.asarray(got["this"]["q"]), np.asarray(got["against"]["q"]))
            print(f"  round {r + 1}: this {got['this']['cpu']:6.1f} s, {args.against} "
                  f"{got['against']['cpu']:6.1f} s CPU; this / {args.against} {ratio:.3f}; "
                  f"same plan: {same}  {load_note()}", flush=True)  # fmt: skip
    print(f"median this / {args.against}: {float(np.median(ratios)):.3f} over {len(ratios)} "
          f"round(s); at end: {load_note()}")  # fmt: skip


def _ratios(times: dict[str, float]) -> str:
    """The target ratios of one set of times (stacked against the floor and the loop before
    the stacked update), and the others' against the floor, of the loops that ran."""
    stacked, parts = times["stacked"], []
    for name, goal in (("floor", 1.2), ("before", 0.5)):
        if name in times:
            verdict = "met" if stacked <= goal * times[name] else "missed"
            parts.append(f"stacked / {name} {stacked / times[name]:.2f} (target <= {goal}: "
                         f"{verdict})")  # fmt: skip
    if "today" in times:
        parts.append(f"stacked / today {stacked / times['today']:.2f}")
    if "floor" in times:
        parts += [f"{n} / floor {times[n] / times['floor']:.2f}" for n in times
                  if n not in ("stacked", "floor")]  # fmt: skip
    return ", ".join(parts)


def compile_figures(args: argparse.Namespace, steps: int) -> None:
    """torch.compile of the stacked step's loss head (inductor, ``dynamic=False``): the compile
    time in a fresh process with an empty cache (cold) and again in another fresh process on
    that cache (warm: inductor's FX graph and AOTAutograd caches on disk), the time per call
    eager and compiled, and what it would save over the trial's ``steps`` minibatch steps.
    The cache is a temporary folder (``TORCHINDUCTOR_CACHE_DIR``), removed after."""
    cache = tempfile.mkdtemp(prefix="trajbench-inductor-")
    try:
        env = os.environ | {"TORCHINDUCTOR_CACHE_DIR": cache, "OMP_NUM_THREADS": "1"}
        cmd = [sys.executable, __file__, "_compile_head"]
        for label in ("cold", "warm"):
            done = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
            if done.returncode != 0:
                tail = (done.stderr.strip().splitlines() or ["?"])[-1]
                print(f"torch.compile ({label}) failed: {tail}")
                return
            row = json.loads(done.stdout.strip().splitlines()[-1])
            saved = (row["eager_us"] - row["compiled_us"]) * 1e-6 * steps
            print(f"torch.compile of the loss head, {label} cache: compile wall "
                  f"{row['compile_wall_s']:.1f} s (CPU {row['compile_cpu_s']:.1f} s here, "
                  f"{row['compiler_cpu_s']:.1f} s in compiler processes); per call eager "
                  f"{row['eager_us']:.0f} us, compiled {row['compiled_us']:.0f} us: saves "
                  f"{saved:.2f} s over {steps} steps, net {saved - row['compile_wall_s']:+.1f} s "
                  f"(wall) per trial; {load_note()}")  # fmt: skip
    finally:
        shutil.rmtree(cache, ignore_errors=True)


def compile_head_worker(args: argparse.Namespace) -> None:
    """Compile the stacked step's loss head in this fresh process; one JSON line of figures."""
    import torch as th

    from trajbench.planners.ppo import stacked

    th.set_num_threads(1)
    gen = th.Generator().manual_seed(args.seed)
    tensors = [th.randn(3, 128, generator=gen) for _ in range(6)]
    coefs = stacked._Coefficients(th.full((3, 1), 0.1), th.full((3,), 0.01), th.full((3,), 0.5))

    def head(*a: Any) -> Any:
        return stacked._head(*a, coefs)

    def per_call(fn: Any, repeats: int = 2000) -> float:
        for _ in range(50):
            fn(*tensors)
        cpu = time.process_time()
        for _ in range(repeats):
            fn(*tensors)
        return (time.process_time() - cpu) / repeats * 1e6

    eager = per_call(head)
    start, cpu = time.perf_counter(), time.process_time()
    compiled = th.compile(head, dynamic=False)
    compiled(*tensors)
    row = {"compile_wall_s": time.perf_counter() - start,
           "compile_cpu_s": time.process_time() - cpu,
           "compiler_cpu_s": resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime,
           "eager_us": eager, "compiled_us": per_call(compiled)}  # fmt: skip
    print(json.dumps(row))


def main() -> None:
    """Parse the command line and run one benchmark."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--dataset", default=DEFAULT_DATASET)
    common.add_argument("--seed", type=int, default=0, help="the run's seed (as trajbench run)")
    common.add_argument("--dt", type=float, default=0.01)

    q = sub.add_parser("quality", parents=[common], help="metrics against the other planners")
    q.add_argument("--profile", choices=["quick", "paper"], default="quick")
    q.add_argument("--trials", type=int, default=3, help="number of UE-ADL trials")
    q.add_argument(
        "--sampling",
        choices=["continuous", "random", "ordered", "both"],
        default="both",
        help="both: continuous (Algorithm 1) and ordered",
    )
    q.add_argument(
        "--ablation", default="full", help=f"a Table 4 reward ablation {sorted(ABLATIONS)} or all"
    )
    q.add_argument("--subjects", default=None, help="comma-separated subject ids")
    q.add_argument("--json", type=Path, default=None, help="write every figure here")

    t = sub.add_parser("targets", parents=[common], help="batched loop vs stepwise loop")
    t.add_argument("--trials", type=int, default=5, help="trials of the learning comparison")
    t.add_argument("--quick-trials", type=int, default=5, help="trials timed with quick")
    t.add_argument("--epochs", default="", help="extra epoch counts timed on the first trial")
    t.add_argument(
        "--reference-seed",
        type=int,
        default=None,
        help="also train the stepwise loop with this run seed (the null reference)",
    )
    t.add_argument("--json", type=Path, default=None, help="write every figure here")

    f = sub.add_parser("full-run", parents=[common], help="trajbench run over every trial")
    f.add_argument("--workers", type=int, default=2)
    f.add_argument("--out", default=None, help="results folder (a temporary one by default)")

    v = sub.add_parser("variants", parents=[common], help="printed method vs reconstruction")
    v.add_argument("--profile", choices=["quick", "paper"], default="quick")
    v.add_argument("--trials", type=int, default=6)
    v.add_argument("--per-trial", action="store_true", help="also print every trial")
    sm = sub.add_parser("sampling", parents=[common], help="continuous t against grid times")
    sm.add_argument("--profile", choices=["quick", "paper"], default="quick")
    sm.add_argument("--trials", type=int, default=3)
    sm.add_argument("--substeps", default="2,4,8", help="grid finenesses to compare")
    sm.add_argument("--per-trial", action="store_true", help="also print every trial")
    sn = sub.add_parser("sensitivity", parents=[common], help="each printed constant ×0.5, ×2")
    sn.add_argument("--trials", type=int, default=3)
    sn.add_argument("--only", default="", help="comma-separated constants (default: all)")
    c = sub.add_parser("clip", parents=[common], help="line 16's clip under each reading")
    c.add_argument("--profile", choices=["quick", "paper"], default="quick")
    c.add_argument("--trials", type=int, default=3)

    fl = sub.add_parser("floor", parents=[common], help="the update's arithmetic alone")
    fl.add_argument("--rows", default="62,128", help="states per minibatch (distinct states)")
    fl.add_argument("--repeats", type=int, default=1000)

    st = sub.add_parser("stacked", parents=[common], help="stacked update vs today vs floor")
    st.add_argument("--profile", choices=["quick", "paper"], default="paper")
    st.add_argument("--trial-index", type=int, default=0, help="the trial (ADL001/DL1 first)")
    st.add_argument("--rounds", type=int, default=1)
    st.add_argument("--compile", action="store_true", help="also time torch.compile of the step")
    st.add_argument("--loops", default="stacked,today,before,floor",
                    help=f"comma-separated, of {', '.join(STACKED_LOOPS)}")  # fmt: skip
    st.add_argument("--before", default=BEFORE_STACKED,
                    help="the commit whose batched loop is 'before' (default: the one before "
                         "the stacked update)")  # fmt: skip
    cc = sub.add_parser("concurrent", parents=[common],
                        help="this code against a commit's, both at once on one core")  # fmt: skip
    cc.add_argument("--against", default=BEFORE_STACKED, help="the commit to compare with")
    cc.add_argument("--profile", choices=["quick", "paper"], default="paper")
    cc.add_argument("--trial-index", type=int, default=0, help="the trial (ADL001/DL1 first)")
    cc.add_argument("--episodes", type=int, default=0, help="updates a seed (0: the profile's)")
    cc.add_argument("--rounds", type=int, default=3)
    sub.add_parser("_compile_head", parents=[common], help=argparse.SUPPRESS)

    lk = sub.add_parser("_lockstep", parents=[common], help=argparse.SUPPRESS)
    lk.add_argument("--indices", required=True)
    lk.add_argument("--profile", required=True)
    lk.add_argument("--split-seeds", action="store_true")

    w = sub.add_parser("_train", parents=[common], help=argparse.SUPPRESS)
    w.add_argument("--trial-index", type=int, required=True)
    w.add_argument("--profile", required=True)
    w.add_argument("--loop", required=True, help=f"batched, stepwise or {STEPWISE_SCHEDULE}")
    w.add_argument("--epochs", type=int, default=None)

    args = parser.parse_args()
    commands = {"quality": quality, "targets": targets, "full-run": full_run,
                "variants": variants, "sampling": sampling_modes, "sensitivity": sensitivity,
                "clip": clip_readings, "floor": arithmetic_floor, "stacked": stacked_speed,
                "concurrent": concurrent_speed,
                "_train": train_worker, "_lockstep": lockstep_worker,
                "_compile_head": compile_head_worker}  # fmt: skip
    commands[args.command](args)


if __name__ == "__main__":
    main()
