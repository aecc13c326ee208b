"""Calibrating the pneumatic drive to the tracking the literature reports for pneumatic joints.

The measure (``docs/validation.md`` section 2c): per trial and joint, the whole-motion RMS
tracking error of the pneumatic replay over the joint's excursion in the plan (its peak-to-peak
angle), in per cent; per joint, the mean over the trials. The literature's band for pneumatic
rotary joints under model-based control is 0.5-1 % (:data:`BAND`).

The procedure (:func:`calibrate`), seeded and deterministic:

1. the drinking trials are split by a seeded permutation into a calibration set and a
   held-out set (:func:`split_trials`);
2. for each feed-forward share of a short list (a controller model that is short of the plant
   by that much), the four joints' loop bandwidths are found together by bisection on their
   logarithm, each joint's towards :data:`TARGET_PCT` on the calibration set (a joint's error
   depends on its own loop's stiffness far more than on the others', so one replay of every
   trial per step serves all four bisections);
3. the candidate whose worst joint lies nearest the target (in log ratio) is the preset; its
   per-joint figures on the held-out trials are the check.

``benchmarks/drive_calibration.py`` runs it and prints every step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from trajbench.types import N_JOINTS, Trajectory
from trajbench.validate.drive import DriveSettings
from trajbench.validate.mujoco_model import ExoModel
from trajbench.validate.replay import replay

BAND: tuple[float, float] = (0.5, 1.0)
"""The literature's whole-motion RMS tracking error of pneumatic rotary joints under model-based
control, as a share of the joint's excursion [%] (``docs/validation.md`` section 2b)."""

TARGET_PCT = 0.75
"""The calibration's aim, the middle of :data:`BAND` [%]."""

CALIBRATION_SEED = 20261221
"""Seed of the split into calibration and held-out trials."""

BANDWIDTH_RANGE: tuple[float, float] = (0.5, 10.0)
"""Bracket of the bisection on each joint's loop bandwidth [Hz] (above ~12 Hz the 25 ms valve
lag makes the loop cycle, ``docs/validation.md`` section 3)."""

FEEDFORWARD_SHARES: tuple[float, ...] = (0.5, 0.7, 0.8)
"""The feed-forward shares tried: a controller model short of the plant by 50, 30, 20 %."""

BISECTION_STEPS = 7
"""Bisection steps per candidate (the bracket's ratio 20 shrinks to 20^(1/128), 2.4 %)."""


@dataclass(frozen=True)
class Case:
    """One plan to replay.

    Attributes:
        trial: the trial id (``ADL001/DR1``).
        plan: the planned trajectory (angles [rad], shape (N, 4)).
        model: the MuJoCo model of the trial's arm.
    """

    trial: str
    plan: Trajectory
    model: ExoModel

    @property
    def excursion(self) -> NDArray:
        """Each joint's peak-to-peak angle in the plan [rad], shape (4,)."""
        return np.ptp(self.plan.q, axis=0)


def drinking_cases(
    dataset_dir: str | Path,
    *,
    subjects: Sequence[str] | None = None,
    planner: str = "quintic",
    keypoints: int = 20,
) -> list[Case]:
    """The plans of ``planner`` through the keypoints of every UE-ADL drinking trial that fits
    the robot (the trials the default ``reject`` fit refuses are left out), each with its arm.

    Args:
        dataset_dir: the UE-ADL folder.
        subjects: only these subject ids (None: all).
        planner: the planner (deterministic ones give the same cases every time).
        keypoints: K.
    """
    from trajbench.data.datasets import load_dataset, prepare_trial
    from trajbench.errors import InputError
    from trajbench.registry import make
    from trajbench.robot import load_profile
    from trajbench.validate.anthropometry import subject_for_trial

    profile = load_profile()
    series = load_dataset(f"ue-adl:{dataset_dir}", subjects=subjects, profile=profile)
    arms: dict[tuple[str, str], ExoModel] = {}
    cases = []
    for s in series:
        try:
            trial = prepare_trial(s, profile.limits, k=keypoints)
        except InputError:  # outside the robot's range as recorded
            continue
        result = make(planner).plan(trial.keypoints, profile.limits,
                                    rng=np.random.default_rng(0))  # fmt: skip
        if result.trajectory is None:
            continue
        key = (s.subject, trial.affected.side)
        if key not in arms:
            arm = subject_for_trial(str(s.source), s.subject, side=key[1], arm=profile.arm)
            arms[key] = ExoModel(profile=profile, subject=arm)
        cases.append(Case(s.trial_id, result.trajectory, arms[key]))
    return cases


def split_trials(
    cases: Sequence[Case], n_calibration: int, *, seed: int = CALIBRATION_SEED
) -> tuple[list[Case], list[Case]]:
    """A seeded split into ``n_calibration`` calibration cases and the held-out rest."""
    order = np.random.default_rng(seed).permutation(len(cases))
    chosen = sorted(order[:n_calibration].tolist())
    rest = sorted(order[n_calibration:].tolist())
    return [cases[i] for i in chosen], [cases[i] for i in rest]


def tracking_pct(settings: DriveSettings, cases: Sequence[Case]) -> NDArray:
    """Per case and joint, the whole-motion RMS tracking error over the excursion [%], shape
    (cases, 4); NaN for a replay MuJoCo flagged (diverged)."""
    out = np.full((len(cases), N_JOINTS), np.nan)
    for i, case in enumerate(cases):
        result = replay(case.plan, case.model, drive=settings)
        if result.ok:
            out[i] = 100.0 * result.rms_error / case.excursion
    return out


def band_miss(pct: NDArray) -> float:
    """How far the worst joint's mean lies from :data:`TARGET_PCT`: max |ln(pct / target)|."""
    return float(np.max(np.abs(np.log(np.asarray(pct, dtype=float) / TARGET_PCT))))


@dataclass(frozen=True)
class Candidate:
    """One feed-forward share with its bisected bandwidths.

    Attributes:
        settings: the drive settings.
        pct: each joint's mean over the calibration cases [%], shape (4,).
        miss: :func:`band_miss` of ``pct``.
        steps: per bisection step, the bandwidths tried [Hz] and the joints' means [%].
    """

    settings: DriveSettings
    pct: NDArray
    miss: float
    steps: tuple[tuple[tuple[float, ...], tuple[float, ...]], ...]


def bisect_bandwidths(
    base: DriveSettings,
    cases: Sequence[Case],
    *,
    steps: int = BISECTION_STEPS,
    progress: Callable[[str], None] | None = None,
) -> Candidate:
    """The four joints' bandwidths bisected (in log) so each joint's mean error over ``cases``
    approaches :data:`TARGET_PCT` (a stiffer loop tracks tighter)."""
    low = np.full(N_JOINTS, np.log(BANDWIDTH_RANGE[0]))
    high = np.full(N_JOINTS, np.log(BANDWIDTH_RANGE[1]))
    trace = []
    best: tuple[float, DriveSettings, NDArray] | None = None
    for _ in range(steps):
        mid = np.exp(0.5 * (low + high))
        bw = [float(f"{b:.3g}") for b in mid]
        loops: dict[str, Any] = {f"bandwidth_j{j + 1}": bw[j] for j in range(N_JOINTS)}
        settings = replace(base, bandwidth=bw[0], **loops)
        pct = np.nanmean(tracking_pct(settings, cases), axis=0)
        trace.append((tuple(bw), tuple(float(p) for p in pct)))
        if progress is not None:
            progress(f"  bandwidths {bw} Hz: {np.round(pct, 3).tolist()} %")
        miss = band_miss(pct)
        if best is None or miss < best[0]:
            best = (miss, settings, pct)
        too_loose = pct > TARGET_PCT  # these joints need a stiffer loop
        low = np.where(too_loose, np.log(bw), low)
        high = np.where(too_loose, high, np.log(bw))
    assert best is not None
    return Candidate(best[1], best[2], best[0], tuple(trace))


def calibrate(
    cases: Sequence[Case],
    *,
    shares: Sequence[float] = FEEDFORWARD_SHARES,
    base: DriveSettings | None = None,
    steps: int = BISECTION_STEPS,
    progress: Callable[[str], None] | None = None,
) -> tuple[Candidate, list[Candidate]]:
    """The best candidate over the feed-forward shares, and every candidate (in order).

    Args:
        cases: the calibration cases.
        shares: the feed-forward shares to try.
        base: the other settings (None: the ``ideal`` preset's).
        steps: bisection steps per share.
        progress: called with a line per step.
    """
    candidates = []
    for share in shares:
        if progress is not None:
            progress(f"feed-forward x{share:g}")
        start = replace(base or DriveSettings(), feedforward=share, source="calibration")
        candidates.append(bisect_bandwidths(start, cases, steps=steps, progress=progress))
    return min(candidates, key=lambda c: c.miss), candidates
