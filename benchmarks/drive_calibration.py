"""Calibrate the pneumatic drive to the literature's band: whole-motion RMS tracking error 0.5-1 %
of each joint's excursion on the UE-ADL drinking trials.

Plans ``quintic`` through 20 keypoints of every drinking trial of the shared UE-ADL data that
fits the robot, splits the trials by a seeded permutation into a calibration set and a held-out
set, bisects the four joints' loop bandwidths for each feed-forward share of
``trajbench.validate.calibration.FEEDFORWARD_SHARES`` on the calibration set, and prints every
step, the chosen settings and their per-joint figures on both sets beside the presets'
(``docs/validation.md`` section 2c gives the output).

Usage::

    python benchmarks/drive_calibration.py                    # all subjects, 16 calibration trials
    python benchmarks/drive_calibration.py --subjects ADL001,ADL002 --calibration 6
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from trajbench.validate.calibration import (
    BAND,
    CALIBRATION_SEED,
    Case,
    calibrate,
    drinking_cases,
    split_trials,
    tracking_pct,
)
from trajbench.validate.drive import PRESETS, DriveSettings

REPO = Path(__file__).resolve().parents[1]
UE_ADL = REPO.parent / "shared" / "data" / "ue_adl"


def figures(name: str, settings: DriveSettings, cases: list[Case]) -> str:
    """One table row: per joint the mean [%] (10th-90th percentile over the trials) and the mean
    RMS [deg]."""
    pct = tracking_pct(settings, cases)
    deg = pct / 100.0 * np.rad2deg(np.array([c.excursion for c in cases]))
    cells = []
    for j in range(4):
        p10, p90 = np.nanpercentile(pct[:, j], [10, 90])
        cells.append(
            f"{np.nanmean(pct[:, j]):.2f} ({p10:.2f}-{p90:.2f}) / {np.nanmean(deg[:, j]):.3f}"
        )
    inside = all(BAND[0] <= np.nanmean(pct[:, j]) <= BAND[1] for j in range(4))
    return f"| {name} | {len(cases)} | " + " | ".join(cells) + f" | {'yes' if inside else 'no'} |"


def main() -> None:
    """Calibrate and print."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", default=str(UE_ADL), help="the UE-ADL folder")
    parser.add_argument("--subjects", default=None, help="comma-separated ids (default: all)")
    parser.add_argument("--calibration", type=int, default=16, help="calibration trials")
    parser.add_argument("--seed", type=int, default=CALIBRATION_SEED, help="seed of the split")
    args = parser.parse_args()
    if not Path(args.data).is_dir():
        sys.exit(f"no UE-ADL folder at {args.data}")
    start = time.perf_counter()
    cases = drinking_cases(args.data, subjects=args.subjects.split(",") if args.subjects else None)
    calib, held = split_trials(cases, args.calibration, seed=args.seed)
    print(f"{len(cases)} drinking trials: {len(calib)} to calibrate on (seed {args.seed}),"
          f" {len(held)} held out", file=sys.stderr)  # fmt: skip
    best, candidates = calibrate(calib, progress=lambda s: print(s, file=sys.stderr))
    print("| feed-forward | bandwidths J1..J4 [Hz] | mean % of excursion J1..J4 | worst miss |")
    print("|---|---|---|---|")
    for c in candidates:
        bw = "/".join(f"{b:g}" for b in c.settings.bandwidths)
        pct = ", ".join(f"{p:.2f}" for p in c.pct)
        print(f"| x{c.settings.feedforward:g} | {bw} | {pct} | {c.miss:.3f} |")
    print(f"\nchosen: {best.settings.describe()}\n")
    print("| settings | trials | J1 % (p10-p90) / deg | J2 | J3 | J4 | all in 0.5-1 % |")
    print("|---|---|---|---|---|---|---|")
    print(figures("chosen, calibration trials", best.settings, calib))
    print(figures("chosen, held-out trials", best.settings, held))
    for name, settings in PRESETS.items():
        print(figures(f"preset {name}, held-out trials", settings, held))
    print(f"\n{time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
