"""The executed motion across drive settings: tracking error and the claims under R2 and R3.

For each point of a grid of :class:`~trajbench.validate.drive.DriveSettings`, every plan of a
planner and of the baseline (``quintic``) is replayed on the MuJoCo pneumatic model; the point's
row gives the tracking error of the replays and, paired per trial, the planner's mean-of-joints
% change against the baseline of the SDs of the executed motion (reading R2: ``exec_std_*``)
and of the executed tracking error (R3: ``exec_err_std_*``), as the report's claims check
computes them (``docs/report.md``). ``benchmarks/drive_sweep.py`` prints the table;
``docs/validation.md`` gives it for UE-ADL trials and sets it beside the tracking errors the
literature reports for pneumatic drives.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from trajbench.report.paper import HEADLINE_CLAIMS
from trajbench.report.stats import BOOTSTRAP_SEED, ChangeSummary, derived_seed, summarize_pct
from trajbench.types import Trajectory
from trajbench.validate.drive import PASCAL_PER_BAR, DriveSettings
from trajbench.validate.mujoco_model import ExoModel
from trajbench.validate.replay import ReplayResult, replay

READING_PREFIXES: dict[str, str] = {"R2": "", "R3": "err_"}
"""Per reading, the prefix of its SDs among a replay's metrics (``std_q``, ``err_std_q``)."""


@dataclass(frozen=True)
class DrivePoint:
    """One point of a drive sweep.

    Attributes:
        name: a short label.
        settings: the drive and controller settings.
    """

    name: str
    settings: DriveSettings


def grid_point(name: str, **values: float) -> DrivePoint:
    """A point from keyword values (the rest default), e.g. ``grid_point("slow", bandwidth=3)``."""
    return DrivePoint(name, DriveSettings(**values, source=f"grid point {name}"))


DEFAULT_GRID: tuple[DrivePoint, ...] = (
    grid_point("default"),
    grid_point("pid 4 Hz", bandwidth=4.0),
    grid_point("pid 2 Hz", bandwidth=2.0),
    grid_point("ff x0.8", feedforward=0.8),
    grid_point("ff x0.5", feedforward=0.5),
    grid_point("no ff", feedforward=0.0),
    grid_point("deadband 0.15", deadband=0.15),
    grid_point("supply 4 bar", supply_pressure=4.0 * PASCAL_PER_BAR),
    grid_point("valve 50 ms, pid 5 Hz", valve_time_constant=0.05, bandwidth=5.0),
    grid_point("valve 100 ms, pid 3 Hz", valve_time_constant=0.1, bandwidth=3.0),
    grid_point("valve 100 ms, pid 8 Hz", valve_time_constant=0.1, bandwidth=8.0),
    grid_point("valve 50 ms, pid 4 Hz, ff x0.5", valve_time_constant=0.05, bandwidth=4.0,
               feedforward=0.5),
    grid_point("valve 80 ms, pid 3 Hz, ff x0.5", valve_time_constant=0.08, bandwidth=3.0,
               feedforward=0.5),
    grid_point("valve 100 ms, pid 2 Hz, no ff", valve_time_constant=0.1, bandwidth=2.0,
               feedforward=0.0),
    grid_point("valve 80 ms, pid 3 Hz, ff x0.5, 4 bar", valve_time_constant=0.08, bandwidth=3.0,
               feedforward=0.5, supply_pressure=4.0 * PASCAL_PER_BAR),
)  # fmt: skip
"""The sweep of ``docs/validation.md``: the default drive, each lever alone (gains, feed-forward
share, deadband, supply pressure, valve lag with the gains retuned to it, and once not), then
combinations of a slower valve, softer gains and a controller model short of the plant."""


@dataclass(frozen=True)
class SweepRow:
    """What one drive point gives.

    Attributes:
        point: the drive point.
        rms_deg: per label (planner, baseline), the mean over its replays of the whole-motion
            RMS tracking error [deg].
        max_deg: per label, the largest tracking error of any replay [deg].
        saturated: per label, the mean share of the motion with a drive saturated [-].
        faults: replays that raised a MuJoCo warning (their metrics are void).
        changes: per (reading, claim metric), the planner's paired mean-of-joints % change
            against the baseline over the trials.
    """

    point: DrivePoint
    rms_deg: dict[str, float]
    max_deg: dict[str, float]
    saturated: dict[str, float]
    faults: int
    changes: dict[tuple[str, str], ChangeSummary]


def _sds(results: Sequence[ReplayResult], prefix: str, metric: str) -> np.ndarray:
    """The mean over seeds of one SD per joint, shape (4,)."""
    return np.mean([r.metrics[prefix + metric] for r in results], axis=0)


def sweep_point(
    point: DrivePoint,
    plans: Mapping[str, Mapping[str, Sequence[Trajectory]]],
    models: Mapping[str, ExoModel],
    planner: str,
    baseline: str,
    *,
    seed: int = BOOTSTRAP_SEED,
) -> SweepRow:
    """Replay every plan at one drive point and compare ``planner`` with ``baseline``.

    Args:
        point: the drive settings.
        plans: per trial, per label, its plans (one a seed).
        models: per trial, the model of its arm.
        planner: the planner compared.
        baseline: the baseline planner.
        seed: bootstrap seed of the intervals.
    """
    by_trial: dict[str, dict[str, list[ReplayResult]]] = {}
    for trial, labels in plans.items():
        for label in (planner, baseline):
            by_trial.setdefault(trial, {})[label] = [
                replay(plan, models[trial], drive=point.settings) for plan in labels.get(label, ())
            ]
    flat = [(label, r) for runs in by_trial.values() for label, rs in runs.items() for r in rs]
    faults = sum(not r.ok for _label, r in flat)

    def per_label(
        value: Callable[[ReplayResult], float], reduce: Callable[[list[float]], float]
    ) -> dict[str, float]:
        out = {}
        for label in (planner, baseline):
            vals = [value(r) for lab, r in flat if lab == label and r.ok]
            out[label] = float(reduce(vals)) if vals else float("nan")
        return out

    rms = per_label(lambda r: float(np.rad2deg(r.totals["rms_err"])), np.mean)
    top = per_label(lambda r: float(np.rad2deg(r.totals["max_err"])), np.max)
    sat = per_label(lambda r: r.totals["saturated_time"] / r.planned.duration, np.mean)
    trials = sorted(t for t, runs in by_trial.items()
                    if all(runs[lab] and all(r.ok for r in runs[lab]) for lab in runs))  # fmt: skip
    changes = {}
    for reading, prefix in READING_PREFIXES.items():
        for claim in HEADLINE_CLAIMS:
            pct = []
            for trial in trials:
                x = _sds(by_trial[trial][planner], prefix, claim.metric)
                b = _sds(by_trial[trial][baseline], prefix, claim.metric)
                pct.append(float(np.mean(100.0 * (x - b) / b)))
            s = derived_seed(seed, planner, baseline, claim.metric, reading, point.name)
            changes[(reading, claim.metric)] = summarize_pct("mean", trials, pct, seed=s)
    return SweepRow(point, rms, top, sat, faults, changes)


def sweep(
    points: Sequence[DrivePoint],
    plans: Mapping[str, Mapping[str, Sequence[Trajectory]]],
    models: Mapping[str, ExoModel],
    planner: str,
    baseline: str,
    *,
    progress: Callable[[DrivePoint], None] | None = None,
) -> list[SweepRow]:
    """:func:`sweep_point` at every point, in order (``progress`` is called before each)."""
    rows = []
    for point in points:
        if progress is not None:
            progress(point)
        rows.append(sweep_point(point, plans, models, planner, baseline))
    return rows


def _pct(s: ChangeSummary) -> str:
    return f"{s.mean:+.1f}" if s.n else "–"


def format_table(rows: Sequence[SweepRow], planner: str, baseline: str) -> str:
    """The sweep as a markdown table: settings, tracking error, saturation, and the claims'
    sizes under R2 and R3 (planner vs baseline, mean of joints over the trials)."""
    claims = [c.metric for c in HEADLINE_CLAIMS]
    names = {c.metric: c.quantity.replace(" SD", "") for c in HEADLINE_CLAIMS}
    head = [
        "point", "valve [ms]", "supply [bar]", "PID [Hz]", "ff",
        f"RMS {baseline} [deg]", f"RMS {planner} [deg]", "max [deg]", "saturated [%]",
        *(f"{r} {names[m]} [%]" for r in READING_PREFIXES for m in claims),
    ]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        v = row.point.settings.values()
        cells = [
            row.point.name + (f" ({row.faults} faults)" if row.faults else ""),
            f"{v['valve_time_constant'] * 1e3:g}",
            f"{v['supply_pressure'] / PASCAL_PER_BAR:g}",
            f"{v['bandwidth']:g}",
            f"{v['feedforward']:g}",
            f"{row.rms_deg[baseline]:.3g}",
            f"{row.rms_deg[planner]:.3g}",
            f"{max(row.max_deg.values()):.3g}",
            f"{100 * max(row.saturated.values()):.1f}",
            *(_pct(row.changes[(r, m)]) for r in READING_PREFIXES for m in claims),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    n = max((s.n for row in rows for s in row.changes.values()), default=0)
    paper = ", ".join(f"{c.quantity} {c.change_pct:+g} %" for c in HEADLINE_CLAIMS)
    lines += [
        "",
        f"{planner} vs {baseline}: per trial the mean over J1..J4 of the % change of each SD,"
        f" mean over {n} trials. R2: SDs of the executed motion; R3: SDs of the executed"
        f" tracking error and its derivatives. The paper's claims: {paper}. RMS: whole-motion"
        " RMS tracking error, mean over replays; max: the largest error of any replay;"
        " saturated: the largest mean share of the motion with a drive saturated.",
    ]
    return "\n".join(lines)
