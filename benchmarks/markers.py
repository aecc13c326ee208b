"""Agreement of the marker joint angles with the published UE-ADL angles, on every raw trial.

For every subject folder of the UE-ADL data (``ADLnnn/ADLnnnD{L,R}1.csv`` with the subject's
static trial and the published ``...angles.csv``) this computes the angles as
``trajbench data angles`` does (the bundled ``ue_adl`` marker set, the arm found from the
motion, no per-trial or per-subject fit) and prints:

- the agreement table: per trial and joint, Pearson r, the mean offset (computed - published)
  and the RMS difference after the convention's constant offset (zero for every joint), and
  whether the trial meets the targets (r >= 0.95, RMS <= 5 deg on all four joints);
- the spread of the per-trial mean offsets (the convention's constant offset is right when they
  scatter about zero);
- the quality figures the checks read: largest cluster-marker residual, segment-length drifts,
  cluster rotation within the static trial, filled gaps;
- with ``--alternatives``, the worst r and RMS of other choices of the convention (shoulder
  parent, elbow axes), to show why the convention is what it is;
- with ``--swaps``, per cluster the smallest largest-residual that a swap of two of its
  markers leaves (what the swap check can and cannot see);
- with ``--tasks``, instead of the drinking tables, the raw first trial of every task (drinking,
  comb hair, reaching forward, reaching across) and arm, with the same pipeline and marker set:
  per trial r / RMS, then per task and joint the median and worst r and RMS over subjects and
  arms, the counts passing the targets, the refused trials with their one-line reasons, and why
  each missing trial misses (the joint's published range, a published file of another motion).

Run: ``python benchmarks/markers.py [--data ../shared/data/ue_adl] [--alternatives] [--swaps]
[--tasks]``.
"""

from __future__ import annotations

import argparse
import sys
from itertools import combinations
from pathlib import Path

import numpy as np

from trajbench.data.markers import angles_from_files
from trajbench.data.markers.agreement import (
    TARGET_MAX_RMS_DEG,
    TARGET_MIN_R,
    agreement,
    compare_with_published,
)
from trajbench.data.markers.angles import davenport, elbow_axes, relative
from trajbench.data.markers.calibration import rigid_fit
from trajbench.data.markers.markerset import load_markerset
from trajbench.data.markers.tasks import TaskOutcome, run_trial, task_table, task_trials
from trajbench.data.ue_adl import load_ue_adl_file
from trajbench.types import JOINT_NAMES

DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "ue_adl"
SHORT = {
    "shoulder_hadd": "J1",
    "shoulder_flex": "J2",
    "elbow_flex": "J3",
    "forearm_pronation": "J4",
}


def trials(root: Path) -> list[tuple[str, str, Path, Path, Path]]:
    """(subject, side, raw trial, static trial, published angles) of every complete set."""
    out = []
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        s = folder.name
        for side in ("R", "L"):
            files = (folder / f"{s}D{side}1.csv", folder / f"{s}_static.csv",
                     folder / f"{s}D{side}1angles.csv")  # fmt: skip
            if all(f.is_file() for f in files):
                out.append((s, side, *files))
    return out


def agreement_table(rows: list[tuple[str, str, Path, Path, Path]]) -> list:
    """Print the agreement of every trial; return the results and comparisons."""
    print("Agreement with the published angles (offset = mean computed - published; RMS after")
    print(f"the convention's constant offset, 0 deg; targets r >= {TARGET_MIN_R}, RMS <= "
          f"{TARGET_MAX_RMS_DEG:g} deg)\n")  # fmt: skip
    head = " ".join(f"{SHORT[j]:>3} r / off / RMS  " for j in JOINT_NAMES)
    print(f"{'trial':<11} {'arm':<3} {'lag':>4} {'onset':>5}  {head} targets")
    done = []
    for subject, side, raw, static, published in rows:
        result = angles_from_files(raw, "ue_adl", static)
        cmp = compare_with_published(result, published)
        cells = " ".join(f"{a.r:6.3f} {a.offset_deg:5.2f} {a.rms_deg:4.2f}" for a in cmp.joints)
        ok = all(a.meets_targets for a in cmp.joints) and result.series.side == side
        print(f"{subject}D{side}1  {result.series.side:<3} {cmp.lag:4d} {cmp.onset:5d}  {cells}  "
              f"{'met' if ok else 'MISSED'}")  # fmt: skip
        done.append((subject, side, result, cmp, ok))
    met = sum(ok for *_, ok in done)
    print(f"\ntargets met on {met} of {len(done)} trials")
    print(f"{'joint':<18} {'min r':>6} {'max RMS':>8} {'offsets: mean':>14} {'sd':>5} "
          f"{'min':>6} {'max':>6}  [deg]")  # fmt: skip
    for j, joint in enumerate(JOINT_NAMES):
        r = np.array([c.joints[j].r for *_, c, _ in done])
        rms = np.array([c.joints[j].rms_deg for *_, c, _ in done])
        off = np.array([c.joints[j].offset_deg for *_, c, _ in done])
        print(f"{joint:<18} {r.min():6.3f} {rms.max():8.2f} {off.mean():14.2f} {off.std():5.2f} "
              f"{off.min():6.2f} {off.max():6.2f}")  # fmt: skip
    return done


def quality_table(done: list) -> None:
    print("\nQuality figures (the checks' bounds are in trajbench.data.markers.quality)\n")
    print(f"{'trial':<11} {'residual [mm]: sca hum for':>27} {'drift: upper forearm':>21} "
          f"{'static spread [deg]: sca hum for':>33} {'filled frames':>14}")  # fmt: skip
    for subject, side, result, _, _ in done:
        q = result.quality
        res = " ".join(f"{1e3 * c.residual:4.1f}" for c in q.clusters[:3])
        drift = " ".join(f"{s.fraction:6.0%}" for s in q.segments)
        spread = " ".join(f"{deg:4.1f}" for _, deg in q.static_spread_deg[:3])
        filled = sum(g.length for g in q.gaps.gaps if g.filled)
        print(f"{subject}D{side}1  {res:>27} {drift:>21} {spread:>33} {filled:14d}")


def _worst(done: list, variant) -> tuple[float, float]:
    """Worst r and RMS over the trials of one joint computed by ``variant(result) -> (N,)``."""
    rs, rms = [], []
    for *_, result, cmp, _ in done:
        pub = load_ue_adl_file(cmp.published)
        joint, series = variant(result)
        j = JOINT_NAMES.index(joint)
        window = series[cmp.lag : cmp.lag + len(pub.t)]
        a = agreement(window, pub.q[:, j], joint)
        rs.append(a.r)
        rms.append(a.rms_deg)
    return min(rs), max(rms)


def alternatives(done: list) -> None:
    """Worst r / RMS over all trials of other choices for each part of the convention."""
    ms = load_markerset("ue_adl")
    lat, fwd, up = ms.lateral(), ms.forward, ms.vertical

    def shoulder(parent: str | None, k: int):
        def f(result):
            rot = result.rotations
            base = rot["scapula"] if parent else np.broadcast_to(np.eye(3), rot["humerus"].shape)
            return JOINT_NAMES[k], davenport(
                relative(base, rot["humerus"]), np.stack([up, lat, fwd])
            )[:, k]

        return f

    def elbow(axis_of, third_of, k: int):
        def f(result):
            rot, lms = result.rotations, result.landmarks
            axes = elbow_axes(axis_of(lms), third_of(lms), source=None)
            return JOINT_NAMES[2 + k // 2], davenport(
                relative(rot["humerus"], rot["forearm"]), axes
            )[:, k]

        return f

    def epicondylar(lms):
        return lms.flexion_axis

    def lab_lateral(lms):
        return lat

    def forward(lms):
        return fwd

    def forearm_dir(lms):
        return (lms.wrist - lms.elbow) / np.linalg.norm(lms.wrist - lms.elbow)

    print("\nAlternatives (worst r / worst RMS [deg] over the trials)\n")
    cases = [
        ("J1, humerus in the acromion cluster (used)", shoulder("scapula", 0)),
        ("J1, humerus in the lab (no scapula)", shoulder(None, 0)),
        ("J2, humerus in the acromion cluster (used)", shoulder("scapula", 1)),
        ("J2, humerus in the lab (no scapula)", shoulder(None, 1)),
        ("J3, epicondylar axis, forward axis (used)", elbow(epicondylar, forward, 0)),
        ("J3, lab lateral axis, forward axis", elbow(lab_lateral, forward, 0)),
        ("J3, epicondylar axis, static forearm direction", elbow(epicondylar, forearm_dir, 0)),
        ("J4, epicondylar axis, forward axis (used)", elbow(epicondylar, forward, 2)),
        ("J4, lab lateral axis, forward axis", elbow(lab_lateral, forward, 2)),
        ("J4, epicondylar axis, static forearm direction", elbow(epicondylar, forearm_dir, 2)),
    ]
    for label, variant in cases:
        r, rms = _worst(done, variant)
        print(f"  {label:<50} {r:7.3f} {rms:7.2f}")


def swaps(rows: list) -> None:
    """Per cluster, what a swap of two markers leaves for the residual and the turn checks."""
    from trajbench.data.markers import fill_gaps, read_markers
    from trajbench.data.markers.calibration import static_positions
    from trajbench.data.markers.quality import MARKER_RESIDUAL_MAX, turn_deg

    ms = load_markerset("ue_adl")
    print("\nSwap sensitivity, over all trials and pairs of markers (raw markers): the smallest")
    print("per-frame largest residual a swap leaves, and for the swaps that stay under the")
    print(f"{1e3 * MARKER_RESIDUAL_MAX:.0f} mm residual bound the smallest turn of the fit "
          "from the static posture\n")  # fmt: skip
    for cluster in ("scapula", "humerus", "forearm"):
        least, hidden, turn = np.inf, 0, np.inf
        for _, side, raw, static, _ in rows:
            names = ms.cluster(cluster, side)
            dyn = fill_gaps(read_markers(raw))[0]
            ref = static_positions(read_markers(static), names)
            cur = np.stack([dyn.marker(n) for n in names], axis=1)
            for a, b in combinations(range(len(names)), 2):
                sw = cur.copy()
                sw[:, [a, b]] = sw[:, [b, a]]
                rot, t, _ = rigid_fit(ref, sw)
                fitted = np.einsum("nij,mj->nmi", rot, ref) + t[:, None, :]
                worst = np.linalg.norm(fitted - sw, axis=2).max(axis=1)
                least = min(least, float(worst.min()))
                if worst.max() <= MARKER_RESIDUAL_MAX:
                    hidden += 1
                    turn = min(turn, float(turn_deg(rot).min()))
        tail = f"; {hidden} swaps under it, turning the fit by >= {turn:.0f} deg" if hidden else ""
        print(f"  {cluster:<8} smallest residual {1e3 * least:5.1f} mm{tail}")


def _cells(cmp) -> str:
    return "  ".join(f"{a.r:6.3f} {a.rms_deg:5.2f}" for a in cmp.joints)


def _why(o: TaskOutcome) -> str:
    """Why a computed trial misses the targets, from the figures."""
    c = o.comparison
    assert c is not None
    if not c.speed_follows:
        other = o.other_arm
        told = ""
        if other is not None:
            worst_r = min(a.r for a in other.joints)
            worst_rms = max(a.rms_deg for a in other.joints)
            told = (f"; against the other arm of the recording: worst r {worst_r:.3f}, "
                    f"worst RMS {worst_rms:.2f} deg")  # fmt: skip
        return f"published finger speed r {c.speed_r:.2f} with the fingertip's{told}"
    return "; ".join(
        f"{SHORT[a.joint]} r {a.r:.4f} (published range {a.range_deg:.1f} deg, RMS "
        f"{a.rms_deg:.2f}, after offset {a.sd_deg:.2f})"
        for a in c.joints
        if not a.meets_targets
    )


def tasks_table(root: Path) -> bool:
    """Print the agreement on every task's raw first trials; True when every trial meets it."""
    outcomes = [run_trial(t) for t in task_trials(root)]
    print("Agreement of the raw first trial of every task and arm with its published angles")
    print(f"(marker set ue_adl, arm from the motion, no per-task fit; targets r >= "
          f"{TARGET_MIN_R}, RMS <= {TARGET_MAX_RMS_DEG:g} deg)\n")  # fmt: skip
    head = "  ".join(f"{SHORT[j]:>3} r  RMS " for j in JOINT_NAMES)
    print(f"{'trial':<10} {'arm':<3} {'spd r':>5}  {head}  targets")
    for o in outcomes:
        c = o.comparison
        if c is None:
            print(f"{o.trial.name:<10} REFUSED")
            continue
        ok = "met" if o.meets_targets else "MISSED"
        print(f"{o.trial.name:<10} {o.side_found:<3} {c.speed_r:5.2f}  {_cells(c)}  {ok}")
    print(f"\n{'task':<24} {'joint':<4} {'n':>2} {'r median':>8} {'worst':>6} "
          f"{'RMS median':>10} {'worst':>6}  {'r ok':>4} {'RMS ok':>6} {'both':>4}")  # fmt: skip
    for row in task_table(outcomes):
        print(f"{row.task.id:<24} {SHORT[row.joint]:<4} {row.n:2d} {row.median_r:8.3f} "
              f"{row.worst_r:6.3f} {row.median_rms_deg:10.2f} {row.worst_rms_deg:6.2f}  "
              f"{row.passing_r:4d} {row.passing_rms:6d} {row.passing:4d}")  # fmt: skip
    print()
    for task in dict.fromkeys(o.trial.task for o in outcomes):
        mine = [o for o in outcomes if o.trial.task == task]
        met = sum(o.meets_targets for o in mine)
        refused = sum(o.refused is not None for o in mine)
        print(f"{task.id}: {met} of {len(mine)} trials meet the targets on all four joints, "
              f"{refused} refused")  # fmt: skip
    refused = [o for o in outcomes if o.refused is not None]
    print(f"\nrefused trials: {len(refused)}")
    for o in refused:
        print(f"  {o.trial.name}: {o.refused}")
    missed = [o for o in outcomes if o.comparison is not None and not o.meets_targets]
    print(f"\ntrials computed that miss a target: {len(missed)}")
    for o in missed:
        print(f"  {o.trial.name}: {_why(o)}")
    return not missed and not refused


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="UE-ADL folder")
    parser.add_argument("--alternatives", action="store_true", help="other convention choices")
    parser.add_argument("--swaps", action="store_true", help="what a swap of two markers leaves")
    parser.add_argument("--tasks", action="store_true", help="every task's raw first trials")
    args = parser.parse_args()
    if not args.data.is_dir():
        print(f"no UE-ADL data at {args.data}", file=sys.stderr)
        return 2
    if args.tasks:
        return 0 if tasks_table(args.data) else 1
    rows = trials(args.data)
    done = agreement_table(rows)
    quality_table(done)
    if args.alternatives:
        alternatives(done)
    if args.swaps:
        swaps(rows)
    return 0 if all(ok for *_, ok in done) else 1


if __name__ == "__main__":
    sys.exit(main())
