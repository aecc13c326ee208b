"""The interactive explorer: one self-contained, offline HTML file (``explorer.html``) in which a
user picks a task, subject, trial, planners and a joint, sees the plans' angle, velocity,
acceleration and jerk overlaid with the recorded motion and the keypoints, and plays the plans on
a stick arm.

The page holds its data as JSON (:func:`explorer_data`) and a small hand-written SVG renderer
(``explorer.js`` beside this module, inlined): no library, no URL, nothing fetched. The
derivatives are computed here, at each trajectory's stored rate, by the project's one rule
(:func:`trajbench.derivatives.finite_differences`), then every curve is thinned to at most
:data:`MAX_POINTS` points (every k-th sample, the last one kept) and stored as float32 (7
significant digits), so that the file stays bounded: :data:`VALUE_BUDGET` numbers at most, about
5 MB. ``docs/report.md`` ("The explorer") describes the page.
"""

from __future__ import annotations

import base64
import html
import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from trajbench.derivatives import finite_differences
from trajbench.report.data import ReportData, load_report_data
from trajbench.store import ResultsStore, results_db
from trajbench.types import JOINT_NAMES

EXPLORER_NAME = "explorer.html"
"""The explorer's file name (beside ``report.html``)."""

MAX_POINTS = 400
"""Most points a curve keeps [samples] (the plans' 100 Hz grid of a 6 s trial has 601)."""

MIN_POINTS = 60
"""Fewest points a curve keeps when the budget is tight [samples]."""

VALUE_BUDGET = 1_000_000
"""Most numbers the page embeds over every curve (float32, 4 bytes each before base64)."""

KINDS = ("q", "qd", "qdd", "jerk")
"""The embedded series of every motion: angle, velocity, acceleration, jerk."""

ZERO_POSTURE_DEG = (0.0, -37.0, 0.0, 0.0)
"""Profile angle [deg] of each joint with the arm hanging (the MuJoCo model's reference posture,
:data:`trajbench.validate.mujoco_model.ZERO_OFFSETS`); the stick arm starts from it."""


@dataclass(frozen=True)
class Thinning:
    """How curves are thinned.

    Attributes:
        cap: the most points a curve keeps.
        motions: the number of motions (plans and recorded trials) embedded.
    """

    cap: int
    motions: int

    def stride(self, n: int) -> int:
        """Every ``stride``-th sample of a series of ``n`` samples is kept (and the last)."""
        return max(1, math.ceil(n / self.cap))


def thinning(motions: int) -> Thinning:
    """The cap of points a curve that keeps every motion's 4 series x 4 joints in the budget."""
    per_curve = VALUE_BUDGET // max(1, motions * len(KINDS) * len(JOINT_NAMES))
    return Thinning(max(MIN_POINTS, min(MAX_POINTS, per_curve)), motions)


def kept_indices(n: int, stride: int) -> NDArray[np.intp]:
    """Sample indices kept: 0, stride, 2 stride, ... and the last (n - 1)."""
    idx = np.arange(0, n, stride)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def _encode(values: NDArray[np.float64]) -> str:
    """Base64 of little-endian float32, row-major (the page decodes it)."""
    return base64.b64encode(np.ascontiguousarray(values, dtype="<f4").tobytes()).decode("ascii")


def motion_series(dt: float, q: NDArray[np.float64], plan: Thinning) -> dict[str, Any]:
    """One motion's thinned series.

    Args:
        dt: sample period [s].
        q: joint angles [rad], shape (N, 4), N >= 5.
        plan: the thinning.

    Returns:
        ``{"dt", "n", "stride", "series": {kind: base64 float32 of shape (M, 4)}}``; the jerk
        (on the N - 1 sample intervals, at their midpoints) is thinned by the same rule.
    """
    d = finite_differences(q, dt)
    n = len(q)
    stride = plan.stride(n)
    at_samples = kept_indices(n, stride)
    on_intervals = kept_indices(n - 1, stride)
    series = {"q": q[at_samples], "qd": d.qd[at_samples], "qdd": d.qdd[at_samples],
              "jerk": d.qddd[on_intervals]}  # fmt: skip
    return {"dt": dt, "n": n, "stride": stride,
            "series": {k: _encode(v) for k, v in series.items()}}  # fmt: skip


def explorer_data(
    store: ResultsStore, experiment_id: int | None = None, data: ReportData | None = None
) -> dict[str, Any]:
    """Everything the page shows of one complete experiment, as JSON-ready values.

    Args:
        store: the open results database.
        experiment_id: the experiment (default: the newest complete one).
        data: the experiment as already read for the report (else it is read here).

    Raises:
        InputError: no such experiment, or it is not complete.
    """
    from trajbench.plot.style import RECORDED_STYLE, planner_style
    from trajbench.robot import load_profile

    if data is None:
        data = load_report_data(store, experiment_id)
    eid = data.experiment_id
    runs = data.runs
    stored = {int(r): store.trajectory(int(r)) for r in runs["id"]}
    recorded = {str(t): store.recorded(eid, str(t)) for t in data.trials["trial"]}
    motions = sum(v is not None for v in stored.values()) + sum(
        v is not None for v in recorded.values()
    )
    plan = thinning(motions)
    trials = []
    for trial in data.trials.to_dict("records"):
        kp = json.loads(str(trial["keypoints_json"]))
        rec = recorded[str(trial["trial"])]
        trials.append({
            "trial": str(trial["trial"]), "task": str(trial["task"]) or "task not named",
            "subject": str(trial["subject"]), "side": str(trial["side"]),
            "duration": float(trial["duration_s"]), "keypoints": {"t": kp["t"], "q": kp["q"]},
            "recorded": None if rec is None else motion_series(rec[0], rec[1], plan),
        })  # fmt: skip
    out_runs = []
    for run in runs.to_dict("records"):
        traj = stored[int(run["id"])]
        out_runs.append({
            "trial": str(run["trial"]), "label": str(run["label"]),
            "planner_id": str(run["planner_id"]), "seed": int(run["seed"]),
            "status": str(run["status"]), "message": str(run["message"]),
            "motion": None if traj is None else motion_series(traj[0], traj[1], plan),
        })  # fmt: skip
    config = store.experiment_config(eid)
    arm = load_profile(config.robot).arm
    labels = list(dict.fromkeys(data.labels))
    return {
        "experiment": {
            "id": eid,
            "name": str(data.experiment["name"]),
            "created": str(data.experiment["created_utc"]),
            "tasks": data.describe_tasks(),
        },
        "joints": list(JOINT_NAMES),
        "arm": {"upper": arm.upper_arm_length, "fore": arm.forearm_length, "hand": arm.hand_length},
        "zero_deg": list(ZERO_POSTURE_DEG),
        "labels": labels,
        "colors": {label: planner_style(label).color for label in labels},
        "recorded_color": RECORDED_STYLE.color,
        "thinning": {"cap": plan.cap, "motions": plan.motions, "budget": VALUE_BUDGET},
        "trials": trials,
        "runs": out_runs,
    }


def _asset(name: str) -> str:
    return resources.files("trajbench.report").joinpath(name).read_text(encoding="utf-8")


def render_explorer(data: dict[str, Any]) -> str:
    """The page: inline CSS, the data as JSON in a ``<script type="application/json">``, and
    the renderer (``explorer.js``)."""
    payload = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    title = html.escape(f"trajbench explorer: experiment {data['experiment']['id']}")
    return (_asset("explorer.html.in")
            .replace("@TITLE@", title)
            .replace("@CSS@", _asset("explorer.css"))
            .replace("@DATA@", payload)
            .replace("@JS@", _asset("explorer.js")))  # fmt: skip


def write_explorer(
    db_path: str | Path,
    out_dir: str | Path | None = None,
    experiment_id: int | None = None,
    data: ReportData | None = None,
) -> Path:
    """Write ``explorer.html`` for one experiment.

    Args:
        db_path: a results folder or its ``results.sqlite``.
        out_dir: the folder to write into (default: the database's folder; created if needed).
        experiment_id: the experiment (default: the newest complete one).
        data: the experiment as already read (by the report: it is not read again).

    Returns:
        The path of ``explorer.html``.

    Raises:
        InputError: no database, or no complete experiment with that id (nothing written).
    """
    db = results_db(db_path)
    with ResultsStore(db, readonly=True) as store:
        page = render_explorer(explorer_data(store, experiment_id, data))
    out = Path(out_dir) if out_dir is not None else db.parent
    out.mkdir(parents=True, exist_ok=True)
    path = out / EXPLORER_NAME
    path.write_text(page, encoding="utf-8")
    return path
