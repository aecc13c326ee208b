"""A results database with known numbers, for the report and check tests.

Trajectories are real plans (the ``quintic`` and ``spline`` planners on drinking-like keypoints);
the metric values are made up with exact ratios between planners, so that % changes and claim
verdicts have known answers:

- ``ppo`` vs ``quintic``: jerk SD x0.25 (-75%, held), angle SD x0.5 (-50%, not held), velocity SD
  x0.3 (-70%, not held: the paper claims -70.35%).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from tests.helpers import drinking_like_keypoints
from trajbench import registry
from trajbench.metrics.catalogue import MetricRow
from trajbench.planner_options import resolve
from trajbench.robot import load_profile
from trajbench.store import ResultsStore
from trajbench.tasks import RunRecord
from trajbench.types import Keypoints

TRIALS = ("DEMO01/DR1", "DEMO01/DR2", "DEMO02/DR1")

QUINTIC_PER_JOINT: dict[str, tuple[float, ...]] = {
    "std_q": (0.20, 0.25, 0.40, 0.30),  # rad
    "std_qd": (0.30, 0.35, 0.60, 0.45),  # rad/s
    "std_qdd": (0.8, 1.0, 1.6, 1.2),  # rad/s^2
    "std_jerk": (2.0, 4.0, 6.0, 8.0),  # rad/s^3
    "peak_qd": (0.9, 1.0, 1.5, 1.2),
    "peak_qdd": (2.0, 2.5, 4.0, 3.0),
    "peak_jerk": (8.0, 12.0, 20.0, 25.0),
    "jerk_cost": (20.0, 40.0, 90.0, 120.0),
    "limit_violations": (0.0, 0.0, 0.0, 0.0),
    "rmse_keypoints": (1e-7, 1e-7, 1e-7, 1e-7),
    "max_err_keypoints": (2e-7, 2e-7, 2e-7, 2e-7),
    "rmse_reference": (0.010, 0.012, 0.020, 0.015),
    "rmse_recorded": (0.02, 0.03, 0.04, 0.03),
    "sparc": (-1.6, -1.7, -1.5, -1.9),
    "ldlj": (-6.0, -6.5, -5.5, -7.0),
}
"""Made-up per-joint metric values of ``quintic`` on every trial (SI units)."""

QUINTIC_ALL: dict[str, float] = {
    "jerk_cost": 270.0,
    "limit_violations": 0.0,
    "rmse_keypoints": 1e-7,
    "max_err_keypoints": 2e-7,
    "rmse_reference": 0.015,
    "rmse_recorded": 0.03,
    "sparc": -1.55,
    "ldlj": -6.2,
    "duration": 6.0,
    "plan_time": 0.002,
    "jerk_cost_ratio": 1.8,
}
"""Made-up whole-trajectory values of ``quintic``."""

FACTORS: dict[str, dict[str, float]] = {
    "quintic": {},
    "spline": {"std_jerk": 1.5, "std_q": 1.0, "std_qd": 1.02, "jerk_cost_ratio": 1.2},
    "ppo": {
        "std_jerk": 0.25,
        "std_q": 0.5,
        "std_qd": 0.3,
        "std_qdd": 0.4,
        "rmse_keypoints": 5e4,
        "jerk_cost_ratio": 0.7,
        "plan_time": 20000.0,
        "sparc": 0.9,
        "ldlj": 0.9,
    },
    "ppo-ablation-tracking": {
        "std_jerk": 0.8,
        "std_q": 0.9,
        "std_qd": 0.8,
        "rmse_keypoints": 3e4,
        "plan_time": 15000.0,
    },
}
"""Per planner, the factor on quintic's value of each metric (1 when absent)."""

EXPECTED_CLAIMS = {"std_jerk": "held", "std_q": "not held", "std_qd": "not held"}
"""Verdicts of the claims check on the fake database."""

EXPECTED_PCT = {"std_jerk": -75.0, "std_q": -50.0, "std_qd": -70.0}
"""ppo's % change against quintic, every joint, on the fake database."""

REWARD_EPISODES = 40


def _keypoints(i: int) -> Keypoints:
    kp = drinking_like_keypoints()
    return Keypoints(kp.t, kp.q + np.deg2rad(2.0 * i), source=TRIALS[i])


def _plan(planner_id: str, kp: Keypoints) -> np.ndarray:
    limits = load_profile().limits
    result = registry.make(planner_id).plan(kp, limits, rng=np.random.default_rng(0))
    assert result.trajectory is not None, result.message
    return np.array(result.trajectory.q)


def write_render(path: Path) -> Path:
    """A small real PNG standing in for a MuJoCo render."""
    fig = Figure(figsize=(2, 2))
    fig.subplots().plot([0, 1], [0, 1])
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png", dpi=50)
    return path


FAILURE_MESSAGE = "PSO did not converge in 200 iterations"


def _recorded(kp: Keypoints) -> np.ndarray:
    """A recorded-like motion: the spline through the keypoints plus a 1.3 Hz wobble [rad]."""
    t = np.arange(0.0, kp.duration + 1e-9, 0.01)
    return _plan("spline", kp) + np.deg2rad(1.5) * np.sin(2 * np.pi * 1.3 * t)[:, None]


def _trial_row(i: int) -> dict[str, object]:
    kp = _keypoints(i)
    return {
        "trial": TRIALS[i],
        "subject": TRIALS[i].split("/")[0],
        "side": "L",
        "source": f"demo/{TRIALS[i]}.csv",
        "duration_s": kp.duration,
        "keypoints": {"t": kp.t, "q": kp.q},
        "fit": {"clamped": []},
        "recorded_dt": 0.01,
        "recorded_q": _recorded(kp),
    }


def _run(
    name: str, i: int, seed: int, n_seeds: int, f: dict[str, float], drop: Sequence[str]
) -> RunRecord:
    """An OK run with a real plan and made-up metrics."""
    kp = _keypoints(i)
    ppo = name.startswith("ppo")
    q = _plan("spline-v1" if ppo else f"{name}-v1", kp)
    params = resolve(registry.spec(f"{name}-v1")).to_dict()
    series: tuple[tuple[str, str, float, np.ndarray], ...] = ()
    if ppo:
        q = q + np.deg2rad(0.3) * np.sin(np.linspace(0, 3 * np.pi, len(q)))[:, None]
        curve = -50 + 45 * (1 - np.exp(-np.arange(REWARD_EPISODES) / 10.0)) + seed
        series = (("episode_reward", "all", 1.0, curve),)
    metrics = tuple(m for m in _scaled(f, i, seed, n_seeds) if m.name not in drop)
    return RunRecord(
        TRIALS[i],
        name,
        f"{name}-v1",
        seed,
        "ok",
        "",
        0.002,
        params,
        {},
        metrics,
        q=q,
        dt=0.01,
        series=series,
    )


def _failed(name: str, i: int) -> RunRecord:
    return RunRecord(
        TRIALS[i],
        name,
        f"{name}-v1",
        0,
        "solver_failed",
        FAILURE_MESSAGE,
        1.5,
        {"dt": 0.01},
        {},
        (MetricRow("all", "plan_time", 1.5),),
    )


def _add_execution(store: ResultsStore, run_id: int, q: np.ndarray) -> None:
    """MuJoCo-like executed motion: a known sinusoidal tracking error per joint."""
    err = np.deg2rad(0.5) * np.sin(np.linspace(0, 6 * np.pi, len(q)))
    store.add_execution(
        run_id,
        "mujoco",
        [MetricRow(str(j + 1), "exec_rms_err", 0.01 * (j + 1)) for j in range(4)],
        q=q + err[:, None],
        dt=0.01,
        series=[("tracking_error", str(j + 1), 0.01, err * (j + 1)) for j in range(4)],
    )


def build_fake_db(
    folder: Path,
    *,
    planners: Sequence[str] = ("quintic", "spline", "ppo"),
    ppo_seeds: int = 2,
    ablation: bool = True,
    execution: bool = True,
    render: bool = True,
    failure: bool = True,
    factors: Mapping[str, dict[str, float]] | None = None,
    skip: Mapping[str, Sequence[str]] | None = None,
    fail: Mapping[str, Sequence[str]] | None = None,
    drop_metrics: Sequence[str] = (),
) -> Path:
    """Write ``folder/results.sqlite`` with one complete experiment; returns its path.

    Args:
        folder: the results folder (created).
        planners: planners with runs (``quintic``, ``spline``, ``ppo``).
        ppo_seeds: seeds of ppo (and ablation) runs.
        ablation: add ``ppo-ablation-tracking`` runs.
        execution: add ``mujoco`` executed motion (metrics, trajectory, tracking error).
        render: write ``render_keypoints.png`` into the folder.
        failure: add a ``bspline-pso`` run that failed (``solver_failed``) on one trial.
        factors: overrides of :data:`FACTORS` per planner.
        skip: per planner, trials it has no run of.
        fail: per planner, trials whose run failed (``solver_failed``, no plan).
        drop_metrics: metric names left out of every run.
    """
    folder.mkdir(parents=True, exist_ok=True)
    all_factors = {**FACTORS, **(factors or {})}
    skip, fail = skip or {}, fail or {}
    db = folder / "results.sqlite"
    names = list(planners) + (["ppo-ablation-tracking"] if ablation else [])
    config = {
        "planners": names,
        "dataset": "demo",
        "keypoints": 20,
        "seeds": ppo_seeds,
        "dt": 0.01,
        "profile": "quick",
    }
    with ResultsStore(db) as store:
        eid = store.create_experiment(
            name="fake",
            created_utc="2026-03-01T10:00:00+00:00",
            config=config,
            versions={"python": "3.12", "trajbench": "0.1.0", "numpy": "2.4"},
            git_commit="0123abc",
            host="testhost (x86_64, 2 CPUs)",
        )
        store.add_trials(eid, [_trial_row(i) for i in range(len(TRIALS))])
        for i, trial in enumerate(TRIALS):
            for name in names:
                if trial in skip.get(name, ()):
                    continue
                if trial in fail.get(name, ()):
                    store.add_run(eid, _failed(name, i), FINISHED)
                    continue
                n_seeds = ppo_seeds if name.startswith("ppo") else 1
                for seed in range(n_seeds):
                    record = _run(name, i, seed, n_seeds, all_factors[name], drop_metrics)
                    run_id = store.add_run(eid, record, FINISHED)
                    if execution:
                        _add_execution(store, run_id, record.q)
        if failure:
            store.add_run(eid, _failed("bspline-pso", 0), FINISHED)
        store.finish_experiment(eid, "2026-03-01T10:05:00+00:00")
    if render:
        write_render(folder / "render_keypoints.png")
    return db


FINISHED = "2026-03-01T10:01:00+00:00"


def _scaled(
    f: dict[str, float], trial_index: int, seed: int, n_seeds: int
) -> tuple[MetricRow, ...]:
    """Quintic's values times the planner's factors; trials differ by 10%, seeds by +-0.5%
    around the trial's value (so the mean over seeds keeps the exact ratio)."""
    scale = (1.0 + 0.1 * trial_index) * (1.0 + 0.01 * (seed - (n_seeds - 1) / 2))
    rows = []
    for metric, values in QUINTIC_PER_JOINT.items():
        for j, v in enumerate(values):
            rows.append(MetricRow(str(j + 1), metric, v * f.get(metric, 1.0) * scale))
    for metric, v in QUINTIC_ALL.items():
        rows.append(
            MetricRow(
                "all", metric, v * f.get(metric, 1.0) * (1.0 if metric == "duration" else scale)
            )
        )
    return tuple(rows)
