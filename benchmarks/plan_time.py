"""Plan time and honesty of the optimisation and time-parameterisation planners on UE-ADL.

For casadi-minjerk, bspline-pso, toppra and ruckig over the UE-ADL trials (all 8 subjects, both
arms, prepared as ``trajbench run`` prepares them) this prints:

- plan time per trial, median and p95, wall clock and process CPU (the machine is shared: CPU
  time shows what load did to the wall time); for toppra and ruckig also a direct library call
  on the same input beside ours, so that the wrapper's overhead shows;
- per planner the statuses, the largest keypoint error of the OK plans against the planner's
  stated tolerance, and how many OK plans break a limit the planner claims;
- whether casadi-minjerk has the lowest jerk cost (``trajbench.metrics.kinematics.jerk_cost``)
  on every trial among the plans that share its problem: keypoint tolerance no larger than its
  own and the human's duration (a plan that beats it breaks eq. 14, rest at both ends: its end
  acceleration is printed);
- with ``--casadi-variants``, the plan time of each way of solving the casadi-minjerk problem.

Run: ``python benchmarks/plan_time.py [--subjects ADL001,ADL002] [--casadi-variants]``.
"""

from __future__ import annotations

import argparse
import os
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import toppra
import toppra.algorithm as toppra_algorithm
import toppra.constraint as toppra_constraint
from ruckig import InputParameter, Ruckig
from ruckig import Trajectory as RuckigTrajectory

from trajbench import registry
from trajbench.checks import describe_limit_violations, keypoint_errors
from trajbench.curves import jerk_cost
from trajbench.experiment import ExperimentConfig, prepare_trials
from trajbench.planners.casadi_minjerk import DEFAULT_TOLERANCE, CasadiMinJerkPlanner
from trajbench.planners.grid import plan_sample_times
from trajbench.planners.ruckig_timing import reference_knot_states
from trajbench.planners.toppra_timing import GRID_PER_SECOND, gridpoints
from trajbench.robot import load_profile
from trajbench.tasks import TrialInput, task_rng
from trajbench.types import Keypoints, Limits, Trajectory

OURS = ("casadi-minjerk-v1", "bspline-pso-v1", "toppra-v1", "ruckig-v1")
BASELINES = ("quintic-v1", "quintic-rest-v1", "spline-v1")
"""Planners only compared in jerk cost (their timing is not this benchmark's subject)."""
JERK_RTOL = 1e-9
"""casadi-minjerk counts as lowest when no other cost is below its own times (1 - JERK_RTOL)."""
DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "ue_adl"


def timed(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> tuple[Any, float, float]:
    """(result, wall [s], process CPU [s]) of one call fn(*args, **kwargs)."""
    cpu, wall = time.process_time(), time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - wall, time.process_time() - cpu


def direct_ruckig(keypoints: Keypoints, limits: Limits, dt: float) -> np.ndarray:
    """Ruckig used directly: one calculate per segment from the reference knot states at the
    human's timing, sampled with ``at_time`` on the output grid; positions [rad], (N, 4)."""
    v, a = reference_knot_states(keypoints)
    otg = Ruckig(4)
    trajs = []
    for k in range(keypoints.count - 1):
        inp = InputParameter(4)
        inp.current_position, inp.target_position = keypoints.q[k], keypoints.q[k + 1]
        inp.current_velocity, inp.target_velocity = v[k], v[k + 1]
        inp.current_acceleration, inp.target_acceleration = a[k], a[k + 1]
        inp.max_velocity, inp.max_acceleration = limits.v_max, limits.a_max
        inp.max_jerk = limits.j_max
        inp.minimum_duration = float(keypoints.t[k + 1] - keypoints.t[k])
        traj = RuckigTrajectory(4)
        otg.calculate(inp, traj)
        trajs.append(traj)
    ends = np.cumsum([tr.duration for tr in trajs])
    times = plan_sample_times(float(ends[-1]), dt)
    seg = np.minimum(np.searchsorted(ends, times), len(trajs) - 1)
    starts = ends - [tr.duration for tr in trajs]
    return np.array(
        [trajs[k].at_time(float(t - starts[k]))[0] for k, t in zip(seg, times, strict=True)]
    )


def direct_toppra(keypoints: Keypoints, limits: Limits, dt: float) -> np.ndarray:
    """TOPP-RA used directly on the same path and gridpoints as ours, sampled on the output
    grid; positions [rad], (N, 4)."""
    path = toppra.SplineInterpolator(keypoints.t, keypoints.q, bc_type="clamped")
    constraints = [
        toppra_constraint.JointVelocityConstraint(np.stack([-limits.v_max, limits.v_max], 1)),
        toppra_constraint.JointAccelerationConstraint(np.stack([-limits.a_max, limits.a_max], 1)),
    ]
    instance = toppra_algorithm.TOPPRA(constraints, path,
                                       gridpoints=gridpoints(keypoints, GRID_PER_SECOND),
                                       parametrizer="ParametrizeConstAccel")  # fmt: skip
    traj = instance.compute_trajectory(0.0, 0.0)
    return traj(plan_sample_times(float(traj.duration), dt))


DIRECT = {"toppra-v1": direct_toppra, "ruckig-v1": direct_ruckig}


def end_acceleration(traj: Any) -> float:
    """Largest measured |acceleration| [rad/s^2] at the first and last samples (eq. 14 wants 0)."""
    return float(np.abs(traj.qdd[[0, -1]]).max())


def percentiles(values: list[float]) -> str:
    """'median / p95' in ms."""
    if not values:
        return "-"
    arr = np.asarray(values) * 1e3
    return f"{np.median(arr):8.2f} / {np.percentile(arr, 95):8.2f}"


def run_planners(
    trials: list[TrialInput], limits: Limits, planner_ids: tuple[str, ...]
) -> dict[str, dict[str, Any]]:
    """Plan every trial with every planner; per planner its timings, statuses and checks."""
    report: dict[str, dict[str, Any]] = {}
    for pid in planner_ids:
        planner = registry.make(pid)
        rec: dict[str, Any] = {"planner": planner, "status": Counter(), "kp_err": 0.0,
                               "broken": 0, "messages": []}  # fmt: skip
        rec.update({k: [] for k in ("wall", "cpu", "direct_wall", "direct_cpu")})
        rec.update({k: {} for k in ("jerk", "end_acc", "fits")})
        for trial in trials:
            rng = task_rng(0, trial.trial, pid)
            result, _, cpu = timed(planner.plan, trial.keypoints, limits, rng=rng)
            rec["wall"].append(result.plan_time_s)
            rec["cpu"].append(cpu)
            rec["status"][result.status.value] += 1
            if pid in DIRECT:
                _, d_wall, d_cpu = timed(DIRECT[pid], trial.keypoints, limits, planner.dt)
                rec["direct_wall"].append(d_wall)
                rec["direct_cpu"].append(d_cpu)
            if not result.ok:
                rec["messages"].append(f"{trial.trial}: {result.status.value}: {result.message}")
                continue
            traj = result.trajectory
            rec["kp_err"] = max(rec["kp_err"], float(keypoint_errors(traj, trial.keypoints).max()))
            rec["broken"] += bool(describe_limit_violations(traj, limits, planner.enforced_limits))
            rec["jerk"][trial.trial] = float(jerk_cost(traj).sum())
            rec["end_acc"][trial.trial] = end_acceleration(traj)
            at_human_times = Trajectory(traj.dt, traj.q)  # casadi-minjerk's keypoints are pinned
            rec["fits"][trial.trial] = (  # there: the error at the human's times, and the duration
                float(keypoint_errors(at_human_times, trial.keypoints).max()),
                abs(traj.duration - trial.keypoints.duration) <= planner.dt / 2 + 1e-9,
            )
        report[pid] = rec
    return report


def print_times(report: dict[str, dict[str, Any]]) -> None:
    print("\nPlan time per trial [ms], median / p95 (wall = PlanResult.plan_time_s)")
    print(f"{'planner':20s} {'wall':>19s} {'cpu':>19s} {'direct wall':>19s} {'direct cpu':>19s}")
    for pid, rec in report.items():
        cols = [percentiles(rec[k]) for k in ("wall", "cpu", "direct_wall", "direct_cpu")]
        print(f"{pid:20s} " + " ".join(f"{c:>19s}" for c in cols))


def print_checks(report: dict[str, dict[str, Any]], n_trials: int) -> None:
    print("\nStatuses and checks of the OK plans")
    print(f"{'planner':20s} {'statuses':34s} {'max kp err [rad]':>17s} {'tolerance':>10s} "
          f"{'breaks claim':>12s}")  # fmt: skip
    for pid, rec in report.items():
        statuses = ", ".join(f"{k} {v}" for k, v in sorted(rec["status"].items()))
        tol = rec["planner"].keypoint_tolerance
        n_ok = sum(rec["status"].values()) - len(rec["messages"])
        print(f"{pid:20s} {statuses:34s} {rec['kp_err']:17.3g} {tol:10.3g} "
              f"{rec['broken']:>6d} / {n_ok}")  # fmt: skip
        for message in rec["messages"][:5]:
            print(f"    {message[:150]}")
    del n_trials


def shares(rec: dict[str, Any], trial: str, tolerance: float) -> bool:
    """The plan of this trial is a feasible point of casadi-minjerk's problem at ``tolerance``
    as measured: keypoint error <= tolerance (+1e-6) and the human's duration."""
    if trial not in rec["fits"]:
        return False
    err, held = rec["fits"][trial]
    return err <= tolerance + 1e-6 and held


def print_jerk_comparison(
    report: dict[str, dict[str, Any]], trials: list[TrialInput], limits: Limits
) -> None:
    ref = report["casadi-minjerk-v1"]
    delta = ref["planner"].keypoint_tolerance
    others = [pid for pid in report if pid != "casadi-minjerk-v1"]
    print(f"\nJerk cost (metrics.kinematics.jerk_cost): casadi-minjerk (δ = {delta:g} rad) against "
          "every plan that shares its problem on the trial (measured keypoint error <= δ, the "
          "human's duration)")  # fmt: skip
    lowest, compared, lower, shared = 0, 0, Counter(), Counter()
    for trial in (t.trial for t in trials):
        mine = ref["jerk"].get(trial)
        if mine is None:
            continue
        compared += 1
        rivals = [pid for pid in others if shares(report[pid], trial, delta)]
        shared.update(rivals)
        beaten = [pid for pid in rivals if report[pid]["jerk"][trial] < mine * (1 - JERK_RTOL)]
        lower.update(beaten)
        lowest += not beaten
    print(f"  lowest on {lowest} of {compared} trials; compared with: "
          + ", ".join(f"{pid} ({n})" for pid, n in shared.items()))  # fmt: skip
    for pid, n in lower.items():
        acc = np.median(list(report[pid]["end_acc"].values()))
        print(f"  {pid} lower on {n} trials: it breaks eq. (14) (median end |acceleration| "
              f"{acc:.3g} rad/s^2; casadi-minjerk "
              f"{np.median(list(ref['end_acc'].values())):.2g})")  # fmt: skip
    print("  jerk cost / casadi-minjerk's over all trials (the retimed ones do not share δ):")
    for pid in others:
        rec = report[pid]
        ratios = [rec["jerk"][t] / ref["jerk"][t] for t in rec["jerk"] if t in ref["jerk"]]
        if ratios:
            print(f"    {pid:20s} median {np.median(ratios):8.3g}, min {np.min(ratios):8.3g}")
    print("\n  Certificate at δ = 0 (plans with measured keypoint error <= 1e-6 and the human's "
          "duration): above the optimum with eq. (14), and with free end accelerations (a lower "
          "bound for any plan at rest in velocity)?")  # fmt: skip
    optima = {"eq14": CasadiMinJerkPlanner(tolerance=0.0),
              "free": CasadiMinJerkPlanner(tolerance=0.0, rest_acceleration=False)}  # fmt: skip
    counts = {pid: Counter() for pid in others}
    for trial in trials:
        bounds = {}
        for name, planner in optima.items():
            result = planner.plan(trial.keypoints, limits, rng=None)
            bounds[name] = float(jerk_cost(result.trajectory).sum()) if result.ok else np.nan
        for pid in others:
            if not shares(report[pid], trial.trial, 0.0):
                continue
            cost = report[pid]["jerk"][trial.trial]
            counts[pid]["trials"] += 1
            for name, bound in bounds.items():
                counts[pid][name] += bool(cost >= bound * (1 - JERK_RTOL))
    for pid, c in counts.items():
        if c["trials"]:
            print(f"    {pid:20s} of {c['trials']} trials: above the eq. (14) optimum on "
                  f"{c['eq14']}, above the free-end optimum on {c['free']}")  # fmt: skip


def print_casadi_variants(trials: list[TrialInput], limits: Limits, full_trials: int) -> None:
    print(
        "\ncasadi-minjerk: ways of solving the same problem, plan time per trial [ms], "
        "median / p95 (wall, cpu); jerk integral relative to the default"
    )
    variants = {
        "reduced + IPOPT (default)": {},
        "reduced + OSQP": {"qp_solver": "osqp"},
        "reduced + HiGHS": {"qp_solver": "highs"},
        "δ = 0 (KKT solve only)": {"tolerance": 0.0},
        f"full IPOPT ({full_trials} trials)": {"method": "full"},
    }
    base: dict[str, float] = {}
    for name, kwargs in variants.items():
        planner = CasadiMinJerkPlanner(**kwargs)
        subset = trials[:full_trials] if kwargs.get("method") == "full" else trials
        walls, cpus, rel = [], [], []
        for trial in subset:
            result, _, cpu = timed(planner.plan, trial.keypoints, limits, rng=None)
            walls.append(result.plan_time_s)
            cpus.append(cpu)
            j = result.info.get("jerk_integral", np.nan)
            if not kwargs:
                base[trial.trial] = j
            elif kwargs.get("tolerance", DEFAULT_TOLERANCE) == DEFAULT_TOLERANCE:
                rel.append(abs(j / base[trial.trial] - 1))
        dev = f"max |ΔJ/J| {max(rel):.1e}" if rel else ""
        print(f"  {name:28s} {percentiles(walls)}  {percentiles(cpus)}  {dev}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="UE-ADL folder")
    parser.add_argument("--subjects", default=None, help="comma-separated, e.g. ADL001,ADL002")
    parser.add_argument("--casadi-variants", action="store_true",
                        help="also time every casadi-minjerk solution method")  # fmt: skip
    parser.add_argument("--full-trials", type=int, default=5,
                        help="trials for the slow full-IPOPT variant")  # fmt: skip
    args = parser.parse_args()
    limits = load_profile().limits
    subjects = tuple(args.subjects.split(",")) if args.subjects else None
    config = ExperimentConfig(dataset=f"ue-adl:{args.data}", subjects=subjects)
    trials = prepare_trials(config, limits)
    load = os.getloadavg()
    print(f"{len(trials)} UE-ADL trials from {args.data}; {os.cpu_count()} CPUs, load average "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at the start")  # fmt: skip
    report = run_planners(trials, limits, OURS + BASELINES)
    print_times({pid: report[pid] for pid in OURS})
    print_checks(report, len(trials))
    print_jerk_comparison(report, trials, limits)
    if args.casadi_variants:
        print_casadi_variants(trials, limits, args.full_trials)
    load = os.getloadavg()
    print(f"\nload average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at the end")


if __name__ == "__main__":
    main()
