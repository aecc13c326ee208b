"""The largest sizes a user may ask for, and where each bound comes from.

Every size a user controls (the sample period, the number of keypoints, seeds, a sweep's points)
is checked against these before any work starts, so that a request that cannot finish in memory
or in time is refused with the value and the largest one accepted (``docs/cli.md``).
"""

from __future__ import annotations

DT_MIN_S = 1e-3
"""Shortest output sample period [s]: the robot link's fastest stream (1 kHz) and the MuJoCo
model's time step (1 ms); a finer plan could be neither streamed nor replayed."""

DT_MAX_S = 0.05
"""Longest output sample period [s]: at 20 keypoints over the shortest UE-ADL trials (about
3 s, 0.16 s between keypoints) a plan still has 3 samples a segment."""

MAX_PLAN_SAMPLES = 20_000
"""Most samples of one planned trajectory: 20 s at the 1 kHz of :data:`DT_MIN_S`, 200 s at
100 Hz. The heaviest step a plan can reach is the whole-grid minimum-jerk problem (the
``casadi-minjerk`` planner's ``method="full"``, and the eq. 14 optimum when its reduced
solution breaks a limit); on a 6 s trial it took 2.5 s and 45 MiB at 600 samples, 30 s and
430 MiB at 3000, 102 s and 1.3 GiB at 6000 (IPOPT's factorisation grows faster than the grid).
At 20 000 samples that is some minutes and a few GiB a worker: what two workers can finish on a
2-core, 24 GiB machine."""

MAX_KEYPOINTS = 1000
"""Most keypoints K of a trial: every sample of a 10 s trial at 100 Hz (the paper uses 20). With
the minimum-jerk optimum's feasibility screen, 595 keypoints on a 6 s demo trial plan and score
in 0.33 s (``benchmarks/optimum.py``); the keypoint extraction refuses more keypoints than a
trial has samples."""

MAX_SEEDS = 100
"""Most seeds of a stochastic planner per trial (each is a full training of ``ppo``)."""

MAX_SWEEP_POINTS = 10_000
"""Most points of one sweep (each point is an experiment of its own in the results file)."""


def largest(name: str, value: float, bound: float, unit: str = "") -> str:
    """A refusal's text: ``"NAME VALUE exceeds the largest accepted, BOUND UNIT"``."""
    tail = f" {unit}" if unit else ""
    return f"{name} {value:g}{tail} is beyond the largest accepted, {bound:g}{tail}"
