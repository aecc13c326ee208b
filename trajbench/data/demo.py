"""The project's own generative model of the drinking task, and the bundled demo dataset.

A trial is a chain of via-point postures in joint space, joined by minimum-jerk movements
(Flash & Hogan 1985) that may overlap in time (the superposition of submovements of Flash &
Henis 1991), so that each movement has a bell-shaped velocity and the motion does not always stop
between movements:

    q(t) = P_0 + sum_i (P_i - P_{i-1}) s((t - t_i) / D_i),   s(u) = 10u³ - 15u⁴ + 6u⁵ on [0, 1]

(s = 0 before a movement starts and 1 after it ends). The task's movements, as in UE-ADL
(README of ``../shared/data/ue_adl``): reach to the cup, [grasp], transport to the mouth, tilt
the cup, [drink], tilt back, return the cup, [release], return the hand. On top of that:

- subject variability: per subject, a posture offset of each joint shared by all via points,
  a per-posture offset, and a speed factor;
- trial-to-trial variability: per trial, each via posture jittered, each movement duration scaled
  and each pause (or overlap) between movements shifted;
- physiological tremor: a sinusoid of a random frequency in 8-12 Hz and random phase per joint;
- measurement noise: white Gaussian noise on every sample;
- then the UE-ADL processing: a 4th-order 10 Hz Butterworth low-pass, run forwards and
  backwards (zero phase), at 100 Hz.

Every number is a field of :class:`DemoModel` (degrees and seconds), documented in
``docs/data.md`` with the UE-ADL figures it was chosen from. Regenerate the bundled files with::

    python -m trajbench.data.demo --seed 2026 --out data/demo
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.signal import butter, sosfiltfilt

from trajbench.robot import RobotProfile, load_profile
from trajbench.types import N_JOINTS, JointSeries

from .ue_adl import SAMPLE_RATE_HZ

DEFAULT_SEED = 2026
"""Seed of the bundled demo dataset."""

DEFAULT_OUT = "data/demo"
"""Where the bundled demo files live in the repository."""

DEMO_COMMAND = "python -m trajbench.data.demo --seed {seed} --out " + DEFAULT_OUT
"""The command that (re)generates the bundled demo files."""

Posture = tuple[float, float, float, float]


@dataclass(frozen=True)
class Movement:
    """One movement of the task.

    Attributes:
        name: what the hand does.
        target: the posture it ends in (a key of :attr:`DemoModel.postures`).
        duration: nominal duration D_i [s].
        gap: nominal pause before it starts, after the previous movement's end [s]; negative
            values overlap the two movements.
    """

    name: str
    target: str
    duration: float
    gap: float


@dataclass(frozen=True)
class DemoModel:
    """Parameters of the drinking-task model (angles in degrees, J1..J4; times in seconds).

    Attributes:
        postures: nominal via-point postures, chosen from the UE-ADL medians (``docs/data.md``).
        start: the posture the trial starts in.
        movements: the movements in order.
        lead: rest before the first movement [s] (UE-ADL trims at movement onset).
        trail: rest after the last movement [s].
        subject_offset_sd: SD of a subject's offset shared by all postures, per joint [deg].
        subject_posture_sd: SD of a subject's offset of each posture, per joint [deg].
        subject_speed_sd: SD of the log of a subject's duration factor.
        trial_posture_sd: SD of a trial's jitter of each posture, per joint [deg].
        trial_duration_sd: SD of the log of a trial's factor on each movement duration.
        trial_gap_sd: SD of a trial's shift of each pause [s].
        min_gap_fraction: a pause is never shorter than minus this fraction of the shorter of
            the two movements around it (bounded overlap).
        tremor_band: frequency range of physiological tremor [Hz].
        tremor_amplitude: tremor amplitude per joint [deg].
        noise_sd: SD of white measurement noise per joint [deg].
        filter_order: Butterworth order (UE-ADL: 4).
        filter_cutoff: Butterworth cut-off [Hz] (UE-ADL: 10).
        rate: sampling rate [Hz] (UE-ADL: 100).
    """

    postures: tuple[tuple[str, Posture], ...] = (
        ("rest", (-22.0, -38.0, 62.0, -24.0)),
        ("cup", (-8.0, -29.0, 35.0, 0.0)),
        ("mouth", (-10.0, -2.0, 100.0, -10.0)),
        ("tilt", (-6.0, 4.0, 104.0, -16.0)),
        ("mouth_back", (-10.0, -3.0, 99.0, -10.0)),
        ("cup_back", (-9.0, -29.0, 34.0, -1.0)),
        ("rest_end", (-22.0, -35.0, 59.0, -23.0)),
    )
    start: str = "rest"
    movements: tuple[Movement, ...] = (
        Movement("reach to the cup", "cup", 0.95, 0.0),
        Movement("transport to the mouth", "mouth", 1.15, 0.30),
        Movement("tilt the cup", "tilt", 0.50, -0.10),
        Movement("tilt back", "mouth_back", 0.50, 0.55),
        Movement("return the cup", "cup_back", 1.15, -0.05),
        Movement("return the hand", "rest_end", 0.95, 0.25),
    )
    lead: float = 0.10
    trail: float = 0.10
    subject_offset_sd: Posture = (5.0, 4.0, 5.0, 6.0)
    subject_posture_sd: Posture = (2.0, 2.0, 3.0, 3.0)
    subject_speed_sd: float = 0.08
    trial_posture_sd: Posture = (2.0, 2.0, 2.5, 3.0)
    trial_duration_sd: float = 0.07
    trial_gap_sd: float = 0.04
    min_gap_fraction: float = 0.25
    tremor_band: tuple[float, float] = (8.0, 12.0)
    tremor_amplitude: Posture = (0.008, 0.008, 0.010, 0.015)
    noise_sd: float = 0.015
    filter_order: int = 4
    filter_cutoff: float = 10.0
    rate: float = SAMPLE_RATE_HZ


@dataclass(frozen=True)
class DemoSubject:
    """A demo subject: id, arm, and the random draws shared by their trials."""

    subject: str
    side: str
    number: int


DEMO_SUBJECTS: tuple[DemoSubject, ...] = (
    DemoSubject("DEMO01", "R", 1),
    DemoSubject("DEMO02", "R", 2),
    DemoSubject("DEMO03", "L", 3),
)
"""The bundled subjects (3, as in the paper); two right-arm and one left-arm."""

TRIALS_PER_SUBJECT = 5
"""Trials per subject (5, as in the paper)."""


def minimum_jerk(u: NDArray) -> NDArray:
    """The minimum-jerk position profile s(u) = 10u³ - 15u⁴ + 6u⁵, u clipped to [0, 1]."""
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 + u * (-15.0 + 6.0 * u))


def superpose(
    t: NDArray, start: NDArray, targets: NDArray, onsets: NDArray, durations: NDArray
) -> NDArray:
    """Joint angles of overlapping minimum-jerk movements through via postures.

    Args:
        t: sample times [s], shape (N,).
        start: the starting posture [any angle unit], shape (4,).
        targets: the via postures each movement ends in, shape (M, 4).
        onsets: movement start times t_i [s], shape (M,).
        durations: movement durations D_i [s], shape (M,).

    Returns:
        Joint angles in the unit of ``start``, shape (N, 4).
    """
    steps = np.diff(np.vstack([start, targets]), axis=0)
    q = np.tile(start, (t.size, 1))
    for step, onset, duration in zip(steps, onsets, durations, strict=True):
        q += minimum_jerk((t - onset) / duration)[:, None] * step
    return q


def _subject_draws(model: DemoModel, rng: np.random.Generator) -> tuple[dict[str, NDArray], float]:
    """A subject's via postures [deg] (each shape (4,)) and duration factor."""
    shared = rng.normal(0.0, model.subject_offset_sd)
    postures = {
        name: np.asarray(p) + shared + rng.normal(0.0, model.subject_posture_sd)
        for name, p in model.postures
    }
    return postures, float(np.exp(rng.normal(0.0, model.subject_speed_sd)))


def generate_trial(
    model: DemoModel,
    subject_postures: dict[str, NDArray],
    subject_speed: float,
    rng: np.random.Generator,
) -> tuple[NDArray, NDArray]:
    """One trial of the model for one subject.

    Args:
        model: the model parameters.
        subject_postures: the subject's via postures [deg], each shape (4,).
        subject_speed: the subject's duration factor.
        rng: the trial's random generator.

    Returns:
        Sample times [s], shape (N,), from 0 at ``model.rate``; joint angles [deg], shape (N, 4).
    """
    postures = {
        name: p + rng.normal(0.0, model.trial_posture_sd) for name, p in subject_postures.items()
    }
    n_mov = len(model.movements)
    durations = np.array([m.duration for m in model.movements]) * subject_speed
    durations *= np.exp(rng.normal(0.0, model.trial_duration_sd, n_mov))
    gaps = np.array([m.gap for m in model.movements]) + rng.normal(0.0, model.trial_gap_sd, n_mov)
    onsets = np.empty(n_mov)
    end = model.lead
    for i in range(n_mov):
        floor = -model.min_gap_fraction * min(durations[i], durations[i - 1]) if i else 0.0
        gap = max(gaps[i], floor) if i else 0.0
        onsets[i] = end + gap
        end = onsets[i] + durations[i]
    total = end + model.trail
    t = np.arange(int(np.floor(total * model.rate)) + 1) / model.rate
    targets = np.array([postures[m.target] for m in model.movements])
    q = superpose(t, postures[model.start], targets, onsets, durations)
    freq = rng.uniform(*model.tremor_band)
    phase = rng.uniform(0.0, 2.0 * np.pi, N_JOINTS)
    q += np.asarray(model.tremor_amplitude) * np.sin(2.0 * np.pi * freq * t[:, None] + phase)
    q += rng.normal(0.0, model.noise_sd, q.shape)
    sos = butter(model.filter_order, model.filter_cutoff, btype="low", fs=model.rate, output="sos")
    return t, sosfiltfilt(sos, q, axis=0)


def generate_demo(seed: int = DEFAULT_SEED, model: DemoModel | None = None) -> list[JointSeries]:
    """The demo dataset: :data:`DEMO_SUBJECTS` x :data:`TRIALS_PER_SUBJECT` trials.

    Subject ``s`` draws from ``SeedSequence([seed, s])`` and its trial ``k`` from
    ``SeedSequence([seed, s, k])``: the same seed gives the same data, and one trial does not
    depend on how many others are generated.

    Returns:
        The trials (anatomical, radians), subject by subject, trial 1 first.
    """
    model = model or DemoModel()
    trials = []
    for subj in DEMO_SUBJECTS:
        postures, speed = _subject_draws(
            model, np.random.default_rng(np.random.SeedSequence([seed, subj.number]))
        )
        for k in range(1, TRIALS_PER_SUBJECT + 1):
            rng = np.random.default_rng(np.random.SeedSequence([seed, subj.number, k]))
            t, q_deg = generate_trial(model, postures, speed, rng)
            trials.append(
                JointSeries(
                    t,
                    np.deg2rad(q_deg),
                    source=f"demo:seed={seed}",
                    subject=subj.subject,
                    side=subj.side,
                    trial=f"D{subj.side}{k}",
                )
            )
    return trials


def _readme(seed: int, model: DemoModel, n_files: int) -> str:
    command = DEMO_COMMAND.format(seed=seed)
    return f"""# Demo dataset (generated)

{n_files} synthetic drinking trials ({len(DEMO_SUBJECTS)} subjects x {TRIALS_PER_SUBJECT} \
trials), the project's own data, written by trajbench's generative model of the drinking task
(`trajbench/data/demo.py`, described with its equations and parameters in `docs/data.md`).

Regenerate them exactly with:

    {command}

- seed: {seed}
- format: UE-ADL style, `<subject>D<side><trial>angles.csv`, joint angles in degrees at \
{model.rate:g} Hz, no time column; only the four columns the robot profile reads.
- subjects: {", ".join(f"{s.subject} ({s.side} arm)" for s in DEMO_SUBJECTS)}.
- `tests/data/test_demo.py` checks that this command reproduces these files byte for byte.
"""


def write_demo(
    out: str | Path, seed: int = DEFAULT_SEED, *, profile: RobotProfile | None = None
) -> list[Path]:
    """Write the demo dataset as UE-ADL-style angle files plus a README into ``out``.

    Args:
        out: the folder (created if needed).
        seed: the seed.
        profile: the robot profile whose ``columns`` name the four CSV columns.

    Returns:
        The files written, the CSV files first, then ``README.md``.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    profile = profile or load_profile()
    model = DemoModel()
    written = []
    for series in generate_demo(seed, model):
        path = out / f"{series.subject}{series.trial}angles.csv"
        with path.open("w", encoding="utf-8", newline="\n") as fh:
            np.savetxt(
                fh,
                np.rad2deg(series.q),
                fmt="%.4f",
                delimiter=",",
                header=",".join(profile.columns),
                comments="",
            )
        written.append(path)
    readme = out / "README.md"
    readme.write_text(_readme(seed, model, len(written)), encoding="utf-8", newline="\n")
    return [*written, readme]


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m trajbench.data.demo --seed 2026 --out data/demo``."""
    parser = argparse.ArgumentParser(
        prog="python -m trajbench.data.demo", description="Write the demo drinking dataset."
    )
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED, help="random seed")
    parser.add_argument("--out", default=DEFAULT_OUT, help="output folder")
    args = parser.parse_args(argv)
    files = write_demo(args.out, args.seed)
    print(f"wrote {len(files)} files to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
