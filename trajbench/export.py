"""``trajbench export --trajectories``: every stored plan as a file, with its positions,
velocities, accelerations and the time from the start.

Formats (one file a run, named ``TRIAL__PLANNER__sSEED.EXT``, plus ``index.csv`` listing them):

- ``csv``: ``time_from_start [s]``, then per joint ``NAME [rad]``, ``NAME velocity [rad/s]``,
  ``NAME acceleration [rad/s^2]``;
- ``json``: the shape of a ROS ``trajectory_msgs/JointTrajectory`` message (``header``,
  ``joint_names``, ``points`` with ``positions``, ``velocities``, ``accelerations``, ``effort``
  and ``time_from_start`` as ``{sec, nanosec}``), SI units;
- ``mot``: an OpenSim coordinates file in degrees (``inDegrees=yes``) with the coordinates of the
  affected arm (``arm_add_r``, ``arm_flex_r``, ``elbow_flex_r``, ``pro_sup_r``, or ``_l``), as
  :func:`trajbench.data.mot.load_mot` reads them, and ``_speed`` and ``_accel`` columns.

Derivatives are :func:`trajbench.derivatives.finite_differences` of the stored plan, the one rule of
every metric.
"""

from __future__ import annotations

import csv
import json
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from trajbench.data.mot import DEFAULT_COORDINATES
from trajbench.derivatives import finite_differences
from trajbench.errors import InputError
from trajbench.store import ResultsStore
from trajbench.types import JOINT_NAMES

TRAJECTORY_FORMATS: tuple[str, ...] = ("csv", "json", "mot")
"""Formats of ``trajbench export --trajectories``."""

INDEX_NAME = "index.csv"
"""The list of exported files, one row a run."""

NANOSECONDS = 1_000_000_000


@dataclass(frozen=True)
class ExportedPlan:
    """One stored plan with its derivatives.

    Attributes:
        run_id: the run.
        trial: its trial.
        planner: its planner.
        seed: its seed.
        status: its status.
        side: the affected arm the plan is for (``L`` or ``R``).
        t: time from the start [s], shape (N,).
        q: joint angles [rad], shape (N, 4).
        qd: joint velocities [rad/s], shape (N, 4).
        qdd: joint accelerations [rad/s^2], shape (N, 4).
    """

    run_id: int
    trial: str
    planner: str
    seed: int
    status: str
    side: str
    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    qdd: NDArray[np.float64]

    @property
    def stem(self) -> str:
        """A file name stem unique in the experiment."""
        return "__".join(re.sub(r"[^A-Za-z0-9_.-]+", "_", p) for p in
                         (self.trial, self.planner, f"s{self.seed}"))  # fmt: skip


def stored_plans(store: ResultsStore, experiment_id: int) -> Iterator[ExportedPlan]:
    """Every run of an experiment that has a stored plan, in run order."""
    trials = store.trials(experiment_id)
    recorded_side = {str(t): str(s) for t, s in zip(trials["trial"], trials["side"], strict=True)}
    runs = store.runs(experiment_id)
    for run_id, trial, planner, seed, status in zip(
        runs["id"], runs["trial"], runs["planner"], runs["seed"], runs["status"], strict=True
    ):
        stored = store.trajectory(int(run_id), "plan")
        if stored is None:
            continue
        dt, q = stored
        d = finite_differences(q, dt)
        affected = "L" if recorded_side.get(str(trial), "L") == "R" else "R"
        t = np.arange(len(q), dtype=float) * dt
        yield ExportedPlan(int(run_id), str(trial), str(planner), int(seed), str(status),
                           affected, t, q, d.qd, d.qdd)  # fmt: skip


def write_csv(plan: ExportedPlan, path: Path) -> None:
    """One plan as a CSV table (SI units named in the header)."""
    header = ["time_from_start [s]"]
    for name in JOINT_NAMES:
        header += [f"{name} [rad]", f"{name} velocity [rad/s]", f"{name} acceleration [rad/s^2]"]
    columns = [plan.t]
    for j in range(len(JOINT_NAMES)):
        columns += [plan.q[:, j], plan.qd[:, j], plan.qdd[:, j]]
    with path.open("w", encoding="utf-8", newline="\n") as fh:
        np.savetxt(fh, np.column_stack(columns), fmt="%.10g", delimiter=",",
                   header=",".join(header), comments="")  # fmt: skip


def joint_trajectory(plan: ExportedPlan) -> dict[str, object]:
    """One plan in the shape of a ROS ``trajectory_msgs/JointTrajectory`` message."""
    points = []
    for i, t in enumerate(plan.t):
        ns = round(float(t) * NANOSECONDS)
        points.append({
            "positions": plan.q[i].tolist(),
            "velocities": plan.qd[i].tolist(),
            "accelerations": plan.qdd[i].tolist(),
            "effort": [],
            "time_from_start": {"sec": ns // NANOSECONDS, "nanosec": ns % NANOSECONDS},
        })  # fmt: skip
    return {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
        "joint_names": list(JOINT_NAMES),
        "points": points,
    }


def write_json(plan: ExportedPlan, path: Path) -> None:
    """One plan as ROS ``JointTrajectory`` JSON."""
    path.write_text(json.dumps(joint_trajectory(plan)), encoding="utf-8")


def write_mot(plan: ExportedPlan, path: Path) -> None:
    """One plan as an OpenSim coordinates file in degrees, with speed and acceleration columns."""
    suffix = plan.side.lower()
    names = [f"{DEFAULT_COORDINATES[j][0]}_{suffix}" for j in JOINT_NAMES]
    signs = np.array([DEFAULT_COORDINATES[j][1] for j in JOINT_NAMES])
    columns = ["time", *names, *(f"{n}_speed" for n in names), *(f"{n}_accel" for n in names)]
    data = np.column_stack([plan.t, *(np.rad2deg(v * signs) for v in (plan.q, plan.qd, plan.qdd))])
    header = [
        f"{plan.trial} {plan.planner} seed {plan.seed}",
        "version=1",
        f"nRows={data.shape[0]}",
        f"nColumns={data.shape[1]}",
        "inDegrees=yes",
        "endheader",
        "\t".join(columns),
    ]
    with path.open("w", encoding="utf-8", newline="\n") as fh:
        fh.write("\n".join(header) + "\n")
        np.savetxt(fh, data, fmt="%.10g", delimiter="\t")


WRITERS = {"csv": write_csv, "json": write_json, "mot": write_mot}


def export_trajectories(
    store: ResultsStore, experiment_id: int, out_dir: str | Path, fmt: str
) -> list[Path]:
    """Write every stored plan of an experiment, and ``index.csv``.

    Args:
        store: the open results database.
        experiment_id: the experiment.
        out_dir: the folder to write into (created; it must not be a file).
        fmt: ``csv``, ``json`` or ``mot``.

    Returns:
        The files written, the index last.

    Raises:
        InputError: an unknown format, or ``out_dir`` is a file.
    """
    if fmt not in WRITERS:
        raise InputError(f"unknown format {fmt!r}; valid: {list(WRITERS)}", field="format")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError("--out must be a folder for --trajectories", source=str(out),
                         field="out")  # fmt: skip
    plans = list(stored_plans(store, experiment_id))
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    rows = []
    for plan in plans:
        path = out / f"{plan.stem}.{fmt}"
        WRITERS[fmt](plan, path)
        paths.append(path)
        rows.append((plan.run_id, plan.trial, plan.planner, plan.seed, plan.status, plan.side,
                     len(plan.t), path.name))  # fmt: skip
    index = out / INDEX_NAME
    with index.open("w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(("run", "trial", "planner", "seed", "status", "side", "samples", "file"))
        writer.writerows(rows)
    return [*paths, index]
