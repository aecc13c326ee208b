"""The executed motion across the pneumatic drive's parameters: tracking error and the claims'
sizes under readings R2 and R3.

Replays every plan of a planner and of the ``quintic`` baseline on the MuJoCo pneumatic model at
each point of a grid of drive settings (valve time constant, supply pressure, PID bandwidth,
feed-forward share, deadband; ``trajbench.validate.drive_sweep.DEFAULT_GRID``) and prints, per
point, the RMS and largest tracking error, the time saturated, and the planner's paired
mean-of-joints % change against quintic of the jerk, angle and velocity SDs of the executed
motion (R2) and of the executed tracking error (R3). ``docs/validation.md`` sets the table beside
the tracking errors the literature reports for pneumatic drives.

Usage::

    python benchmarks/drive_sweep.py                      # spline vs quintic, UE-ADL ADL001
    python benchmarks/drive_sweep.py --results /tmp/r14 --planner ppo   # stored plans
    python benchmarks/drive_sweep.py --subjects ADL001,ADL002 --points 4

Without ``--results`` the planner and quintic are planned first (``trajbench.compare``) into a
temporary folder; with it, the newest complete experiment's stored plans are read (every seed of
a stochastic planner, averaged per trial as the report does).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from trajbench.robot import load_profile
from trajbench.store import ResultsStore, results_db
from trajbench.types import Trajectory
from trajbench.validate.anthropometry import subject_for_trial
from trajbench.validate.drive_sweep import DEFAULT_GRID, DrivePoint, format_table, sweep
from trajbench.validate.mujoco_model import ExoModel

REPO = Path(__file__).resolve().parents[1]
UE_ADL = REPO.parent / "shared" / "data" / "ue_adl"
BASELINE = "quintic"


def load_plans(
    db: Path, planner: str
) -> tuple[dict[str, dict[str, list[Trajectory]]], dict[str, ExoModel]]:
    """The stored plans of ``planner`` and the baseline, and each trial's arm model."""
    plans: dict[str, dict[str, list[Trajectory]]] = defaultdict(lambda: defaultdict(list))
    models: dict[str, ExoModel] = {}
    with ResultsStore(db, readonly=True) as store:
        eid = store.latest_experiment()
        config = store.experiment(eid)["config"]
        profile = load_profile(config.get("robot", "rehab4dof"))
        trials = store.trials(eid).set_index("trial")
        runs = store.runs(eid)
        runs = runs[runs["planner"].isin([planner, BASELINE]) & (runs["status"] == "ok")]
        arms: dict[tuple[str, str], ExoModel] = {}
        for run in runs.itertuples():
            stored = store.trajectory(int(run.id))
            if stored is None:
                continue
            trial = trials.loc[run.trial]
            key = (str(trial.subject), str(trial.side))
            if key not in arms:
                subject = subject_for_trial(str(trial.source), key[0], side=key[1], arm=profile.arm)
                arms[key] = ExoModel(profile=profile, subject=subject)
            models[str(run.trial)] = arms[key]
            plans[str(run.trial)][str(run.planner)].append(Trajectory(*stored))
    both = {t: dict(p) for t, p in plans.items() if planner in p and BASELINE in p}
    return both, {t: models[t] for t in both}


def plan_first(dataset: str, subjects: list[str] | None, planner: str, folder: Path) -> Path:
    """Plan the dataset with the planner and the baseline; the results database."""
    import trajbench

    result = trajbench.compare(dataset, planners=[BASELINE, planner], subjects=subjects,
                               out=folder)  # fmt: skip
    return result.db_path


def main() -> None:
    """Run the sweep and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", help="a results folder or database with stored plans")
    parser.add_argument("--planner", default="spline", help="compared with quintic")
    default_dataset = f"ue-adl:{UE_ADL}" if UE_ADL.is_dir() else "demo"
    parser.add_argument("--dataset", default=default_dataset, help="when planning first")
    parser.add_argument("--subjects", default="ADL001" if UE_ADL.is_dir() else None)
    parser.add_argument("--points", type=int, default=None, help="only the first N grid points")
    parser.add_argument("--json", help="also write the rows as JSON here")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        if args.results:
            db = results_db(args.results)
        else:
            subjects = args.subjects.split(",") if args.subjects else None
            print(f"planning {args.planner} and {BASELINE} on {args.dataset} ...", file=sys.stderr)
            db = plan_first(args.dataset, subjects, args.planner, Path(tmp))
        plans, models = load_plans(db, args.planner)
        if not plans:
            sys.exit(f"no trial with OK plans of both {args.planner} and {BASELINE} in {db}")
        points: list[DrivePoint] = list(DEFAULT_GRID[: args.points or None])
        n_replays = sum(len(v) for p in plans.values() for v in p.values())
        print(f"{len(plans)} trials, {n_replays} plans, {len(points)} points", file=sys.stderr)
        start = time.perf_counter()
        rows = sweep(points, plans, models, args.planner, BASELINE,
                     progress=lambda p: print(f"  {p.name}", file=sys.stderr))  # fmt: skip
        elapsed = time.perf_counter() - start
    print(format_table(rows, args.planner, BASELINE))
    print(f"\n{len(points)} points x {n_replays} replays in {elapsed:.0f} s")
    if args.json:
        out = [
            {
                "point": r.point.name,
                "settings": r.point.settings.values(),
                "rms_deg": r.rms_deg,
                "max_deg": r.max_deg,
                "saturated": r.saturated,
                "faults": r.faults,
                "changes": {
                    f"{reading}:{metric}": {"mean": s.mean, "ci": list(s.ci), "n": s.n}
                    for (reading, metric), s in r.changes.items()
                },
            }
            for r in rows
        ]
        Path(args.json).write_text(json.dumps(out, indent=1, default=float), encoding="utf-8")


if __name__ == "__main__":
    main()
