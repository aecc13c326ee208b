"""A seeded family of plausible plants around a drive preset.

One drive setting is one guess at the robot. :func:`plant_family` draws ``n`` plants around it,
each lever from its own range (:data:`SPREAD`): the valve's lag and a dead time before it, the
loops' bandwidth (the gains the plant actually has against the design), the feed-forward's
mismatch, the arm's mass (the plant's arm against the controller model's, +-20 %) and noise on
the measured angles. ``trajbench validate --plants N`` replays every plan on each plant as well
(stored as sources ``mujoco-plant-1`` .. ``mujoco-plant-N``, metrics only), and the claims check
and the suite's leaderboard say of each executed verdict on how many plants it holds
(``docs/validation.md`` section 2d).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from trajbench.errors import InputError
from trajbench.validate.drive import DriveSettings

FAMILY_SEED = 2026
"""Default seed of the family's draw."""

FAMILY_SIZE = 8
"""Plants a family has when none is asked for (``--plants`` without a number is not offered)."""

PLANT_PREFIX = "mujoco-plant-"
"""Source name of the replays on plant k: ``mujoco-plant-k`` (k from 1)."""


@dataclass(frozen=True)
class Spread:
    """The range each lever is drawn from (uniform, per plant, independently).

    Attributes:
        valve_lag: factor on the valve's time constant, log-uniform in (low, high).
        valve_delay: dead time before the valves [s], uniform.
        bandwidth: factor on every loop's bandwidth, log-uniform.
        feedforward: added to the feed-forward share, uniform.
        arm_mass: the plant's arm mass over the model's, uniform.
        sensor_noise: SD of the angle noise [rad], uniform.
    """

    valve_lag: tuple[float, float] = (0.8, 1.25)
    valve_delay: tuple[float, float] = (0.0, 0.004)
    bandwidth: tuple[float, float] = (0.85, 1.15)
    feedforward: tuple[float, float] = (-0.1, 0.1)
    arm_mass: tuple[float, float] = (0.8, 1.2)
    sensor_noise: tuple[float, float] = (0.0, math.radians(0.05))


SPREAD = Spread()
"""The family's ranges (``docs/validation.md`` section 2d gives the reasons)."""


def _log_uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(np.exp(rng.uniform(np.log(bounds[0]), np.log(bounds[1]))))


def plant_family(
    base: DriveSettings, n: int = FAMILY_SIZE, *, seed: int = FAMILY_SEED, spread: Spread = SPREAD
) -> tuple[DriveSettings, ...]:
    """``n`` plants drawn around ``base``; the same seed gives the same plants.

    Args:
        base: the drive preset the family varies.
        n: the number of plants, 1..64.
        seed: the draw's seed.
        spread: the levers' ranges.

    Raises:
        InputError: ``n`` outside 1..64.
    """
    if not 1 <= n <= 64:
        raise InputError(f"a plant family has 1-64 plants, got {n}", field="plants", value=n)
    rng = np.random.default_rng(seed)
    plants = []
    for k in range(1, n + 1):
        bw = _log_uniform(rng, spread.bandwidth)
        values = {
            "valve_time_constant": base.valve_time_constant * _log_uniform(rng, spread.valve_lag),
            "valve_delay": base.valve_delay + float(rng.uniform(*spread.valve_delay)),
            "bandwidth": base.bandwidth * bw,
            **{f"bandwidth_j{j}": getattr(base, f"bandwidth_j{j}") * bw for j in range(1, 5)},
            "feedforward": float(
                np.clip(base.feedforward + rng.uniform(*spread.feedforward), 0, 2)
            ),
            "arm_mass": base.arm_mass * float(rng.uniform(*spread.arm_mass)),
            "sensor_noise": base.sensor_noise + float(rng.uniform(*spread.sensor_noise)),
            "noise_seed": float(rng.integers(0, 2**31 - 1)),
        }
        rounded = {key: float(f"{v:.4g}") if key != "noise_seed" else v
                   for key, v in values.items()}  # fmt: skip
        plants.append(replace(base, **rounded, source=f"plant {k}"))
    return tuple(plants)


def plant_source(k: int) -> str:
    """The source name of plant ``k`` (from 1): ``mujoco-plant-k``."""
    return f"{PLANT_PREFIX}{k}"


def is_plant_source(source: str) -> bool:
    """True for a family plant's source (``mujoco-plant-3``)."""
    return source.startswith(PLANT_PREFIX) and source[len(PLANT_PREFIX) :].isdigit()
