"""Real-time factor of the MuJoCo replay, both modes, on one core.

    python benchmarks/replay_rtf.py [--duration 10] [--repeats 5] [--timestep 0.001]

Plans a smooth 4-joint drinking-like motion with the quintic planner (20 keypoints, dt 0.01 s),
replays it in pneumatic mode (controller at 500 Hz, the default, and at 1 kHz) and in servo
mode, and prints the real-time factor (simulated time / elapsed time) of each, by wall clock and
by the process's CPU time. The time covers everything ``replay`` does after compiling the model:
resampling the plan, the inverse-dynamics feed-forward, the control and physics loop (physics at
the model's 1 ms timestep) and the metrics. Target: at least 50x on one core.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from trajbench.registry import make
from trajbench.robot import load_profile
from trajbench.types import Keypoints, Trajectory
from trajbench.validate.controller import CONTROL_PERIOD
from trajbench.validate.mujoco_model import ExoModel
from trajbench.validate.replay import replay

TARGET_RTF = 50.0
"""The target real-time factor of the replay [-] (docs/validation.md)."""


def drinking_like_plan(duration: float, n_keypoints: int = 20) -> Trajectory:
    """A reach-lift-return motion of all four joints over ``duration`` [s] (angles in rad)."""
    t = np.linspace(0.0, duration, n_keypoints)
    phase = np.sin(np.pi * t / duration) ** 2
    q = np.deg2rad([-25.0, -35.0, 70.0, -15.0]) + np.outer(phase, np.deg2rad([15, 35, 45, 25]))
    result = make("quintic").plan(
        Keypoints(t, q), load_profile().limits, rng=np.random.default_rng(0)
    )
    assert result.trajectory is not None, result.message
    return result.trajectory


def _measure(plan: Trajectory, model: ExoModel, mode: str, repeats: int, **kwargs: float) -> str:
    """One line: wall-clock and CPU-time real-time factors of ``repeats`` replays."""
    start = time.perf_counter()
    mj = model.compile(mode)
    compile_ms = (time.perf_counter() - start) * 1e3
    replay(plan, model, mode=mode, mj_model=mj, **kwargs)  # warm-up
    wall, cpu = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        replay(plan, model, mode=mode, mj_model=mj, **kwargs)
        wall.append(plan.duration / (time.perf_counter() - w0))
        cpu.append(plan.duration / (time.process_time() - c0))
    verdict = "meets" if np.median(cpu) >= TARGET_RTF else "below"
    return (
        f"wall {np.median(wall):6.1f}x (best {max(wall):6.1f}x), "
        f"CPU time {np.median(cpu):6.1f}x (best {max(cpu):6.1f}x); compile {compile_ms:.0f} ms "
        f"-> {verdict} the {TARGET_RTF:.0f}x target on one core"
    )


def main() -> None:
    """Print the real-time factor of each mode."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="plan duration [s]")
    parser.add_argument("--repeats", type=int, default=5, help="replays per mode")
    parser.add_argument("--timestep", type=float, default=0.001, help="physics timestep [s]")
    args = parser.parse_args()

    model = ExoModel().with_timestep(args.timestep)
    plan = drinking_like_plan(args.duration)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"host: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"1-min load average {load:.2f}; the replay is single-threaded, so CPU time is what one "
        "dedicated core would take (wall time includes waiting for a shared core)"
    )
    print(
        f"plan: {plan.duration:.2f} s at dt {plan.dt} s; physics timestep "
        f"{args.timestep * 1e3:g} ms; medians of {args.repeats} replays (after a warm-up)"
    )
    period = max(CONTROL_PERIOD, args.timestep)
    print(
        f"pneumatic, controller {1 / period:4.0f} Hz (default): "
        + _measure(plan, model, "pneumatic", args.repeats, control_period=period)
    )
    print(
        f"pneumatic, controller {1 / args.timestep:4.0f} Hz:           "
        + _measure(plan, model, "pneumatic", args.repeats, control_period=args.timestep)
    )
    print("servo (mujoco.rollout):              " + _measure(plan, model, "servo", args.repeats))


if __name__ == "__main__":
    main()
