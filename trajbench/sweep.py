"""Parameter sweeps: a grid or random search over a planner's parameters.

A sweep file (TOML) names one planner, the data, the parameter space and the objective::

    name = "ppo-reward-weights"
    planner = "ppo"
    dataset = "demo"
    subjects = ["DEMO01"]
    seeds = 3
    objective = "std_jerk"        # a metric name (docs/metrics.md)
    objective_joint = "mean"      # "1".."4", "all", or "mean" (mean over joints 1-4)
    direction = "minimize"        # or "maximize"
    search = "grid"               # or "random" (then: samples = N, seed = S)

    [space]                       # dotted names become nested planner arguments
    "paper_reward.w_smooth" = [0.5, 1.0, 2.0]    # grid: values; random: a list is a choice
    "paper_reward.lam" = { low = 0.01, high = 1.0, log = true }   # random only: a range

    [fixed]                       # planner arguments every point shares
    profile = "quick"

Every point is an experiment (a set of runs) in the same results database, named
``sweep:NAME:INDEX``; the best point is reported with its spread over trials and seeds.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from trajbench.bounds import MAX_SWEEP_POINTS, largest
from trajbench.errors import InputError
from trajbench.executors import Executor
from trajbench.experiment import ExperimentConfig
from trajbench.inputs import check_table, read_toml
from trajbench.metrics.catalogue import spec
from trajbench.runner import run_or_reuse
from trajbench.store import RESULTS_FILE, ResultsStore

SEARCHES = ("grid", "random")
DIRECTIONS = ("minimize", "maximize")


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep file (see the module docstring)."""

    name: str
    planner: str
    space: Mapping[str, Any]
    dataset: str = "demo"
    subjects: tuple[str, ...] | None = None
    side: str | None = None
    seeds: int = 1
    keypoints: int = 20
    profile: str | None = None
    objective: str = "std_jerk"
    objective_joint: str = "mean"
    direction: str = "minimize"
    search: str = "grid"
    samples: int = 10
    seed: int = 0
    fixed: Mapping[str, Any] = field(default_factory=dict)
    source: str = ""


SWEEP_KEYS = {
    "name": "string", "planner": "string", "space": "table", "dataset": "string",
    "subjects": "array", "side": "string", "seeds": "integer", "keypoints": "integer",
    "profile": "string", "objective": "string", "objective_joint": "string|integer",
    "direction": "string", "search": "string", "samples": "integer", "seed": "integer",
    "fixed": "table",
}  # fmt: skip
"""The keys of a sweep file and their kinds."""


def load_sweep(path: str | Path) -> SweepConfig:
    """Read and validate a sweep file.

    Raises:
        InputError: naming the file, the field and the bad value.
    """
    path = Path(path)
    src = str(path)
    doc = check_table(read_toml(path, "sweep file"), SWEEP_KEYS, source=src,
                      required=("name", "planner", "space"))  # fmt: skip
    if not doc["space"]:
        raise InputError("must be a non-empty table", source=src, field="space")
    try:
        spec(str(doc.get("objective", "std_jerk")))  # a metric of the catalogue
    except InputError as exc:
        raise InputError(exc.detail, source=src, field="objective") from None
    if "subjects" in doc:
        doc["subjects"] = tuple(doc["subjects"])
    config = SweepConfig(**doc, source=src)
    for key, valid in (("search", SEARCHES), ("direction", DIRECTIONS)):
        if getattr(config, key) not in valid:
            raise InputError(
                f"{getattr(config, key)!r} is not one of {valid}", source=src, field=key
            )
    for name, values in config.space.items():
        _check_dimension(config, name, values)
    if config.search == "random" and config.samples < 1:
        raise InputError("must be at least 1", source=src, field="samples", value=config.samples)
    count = point_count(config)
    if count > MAX_SWEEP_POINTS:
        field_name = "samples" if config.search == "random" else "space"
        raise InputError(largest("points", count, MAX_SWEEP_POINTS), source=src,
                         field=field_name, value=count)  # fmt: skip
    check_points(config)
    return config


def point_count(config: SweepConfig) -> int:
    """How many points the sweep has (without listing them)."""
    if config.search == "random":
        return config.samples
    return math.prod(len(v) for v in config.space.values())


def check_points(config: SweepConfig) -> None:
    """Resolve the planner's settings of every point, so that a bad name or value is refused
    before the first point runs.

    Raises:
        InputError: naming the file, the ``space``/``fixed`` key and the value.
    """
    from trajbench import registry
    from trajbench.planner_options import resolve

    try:
        spec = registry.spec(config.planner)
    except InputError as exc:
        raise InputError(exc.detail, source=config.source, field="planner") from None
    for index, point in enumerate(points(config)):
        exp = experiment_config(config, index, point)
        try:
            resolve(spec, dt=exp.dt, profile=exp.profile,
                    overrides=exp.planner_kwargs.get(spec.name, {}))  # fmt: skip
        except InputError as exc:
            key = (exc.field or "").removeprefix(f"{spec.name}.")
            table = "space" if key.split(".")[0] in {k.split(".")[0] for k in point} else "fixed"
            raise InputError(exc.detail, source=config.source, field=f"{table}.{key}",
                             value=exc.value) from None  # fmt: skip


def _check_dimension(config: SweepConfig, name: str, values: Any) -> None:
    field_name = f"space.{name}"
    if isinstance(values, list) and values:
        return
    if isinstance(values, dict) and config.search == "random":
        low, high = values.get("low"), values.get("high")
        if not (isinstance(low, int | float) and isinstance(high, int | float) and low < high):
            raise InputError(
                f"a range needs numbers low < high, got {values}",
                source=config.source,
                field=field_name,
            )
        if values.get("log") and low <= 0:
            raise InputError(
                "a log range needs low > 0", source=config.source, field=field_name, value=low
            )
        return
    kind = "a non-empty list" if config.search == "grid" else "a non-empty list or {low, high}"
    raise InputError(f"must be {kind}, got {values!r}", source=config.source, field=field_name)


def points(config: SweepConfig) -> list[dict[str, Any]]:
    """The parameter points of a sweep, flat (dotted names), in a fixed order."""
    names = list(config.space)
    if config.search == "grid":
        return [dict(zip(names, combo, strict=True))
                for combo in itertools.product(*(config.space[n] for n in names))]  # fmt: skip
    rng = np.random.default_rng(config.seed)
    out = []
    for _ in range(config.samples):
        point = {}
        for name in names:
            dim = config.space[name]
            if isinstance(dim, list):
                point[name] = dim[int(rng.integers(len(dim)))]
            elif dim.get("log"):
                point[name] = float(
                    np.exp(rng.uniform(math.log(dim["low"]), math.log(dim["high"])))
                )
            else:
                point[name] = float(rng.uniform(dim["low"], dim["high"]))
        out.append(point)
    return out


def nested(flat: Mapping[str, Any]) -> dict[str, Any]:
    """``{"reward.w_jerk": 1}`` -> ``{"reward": {"w_jerk": 1}}``."""
    out: dict[str, Any] = {}
    for key, value in flat.items():
        node = out
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


def _merge(base: Mapping[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def experiment_config(
    config: SweepConfig, index: int, point: Mapping[str, Any]
) -> ExperimentConfig:
    """The experiment of one sweep point."""
    kwargs = _merge(nested(config.fixed), nested(point))
    return ExperimentConfig(
        planners=(config.planner,),
        dataset=config.dataset,
        subjects=config.subjects,
        side=config.side,
        keypoints=config.keypoints,
        seeds=config.seeds,
        profile=config.profile,
        planner_kwargs={config.planner: kwargs},
        name=f"sweep:{config.name}:{index}",
    )


@dataclass(frozen=True)
class PointResult:
    """One sweep point's objective over its runs."""

    index: int
    point: dict[str, Any]
    experiment_id: int
    mean: float
    sd: float
    n: int
    failed: int


def objective_values(
    store: ResultsStore, experiment_id: int, config: SweepConfig
) -> tuple[list[float], int]:
    """Objective per run of an experiment (a run without a plan counts as failed)."""
    df = store.metrics(experiment_id)
    df = df[df.metric == config.objective]
    if config.objective_joint == "mean":
        df = df[df.joint.isin(["1", "2", "3", "4"])]
    else:
        df = df[df.joint == config.objective_joint]
    per_run = df.groupby("run_id").value.mean()
    runs = store.runs(experiment_id)
    ok = runs[runs.status == "ok"].id
    values = [float(per_run[r]) for r in ok if r in per_run.index and np.isfinite(per_run[r])]
    return values, len(runs) - len(values)


def run_sweep(
    config: SweepConfig,
    out_dir: str | Path,
    *,
    executor: Executor | None = None,
    progress: bool = True,
    resume: bool = False,
) -> list[PointResult]:
    """Run every point of a sweep (points already complete are reused when ``resume``).

    Returns:
        One result a point, in point order.
    """
    from tqdm import tqdm

    db = Path(out_dir) / RESULTS_FILE
    results = []
    pts = points(config)
    for index, point in enumerate(tqdm(pts, desc="sweep", unit="point", disable=not progress)):
        exp = experiment_config(config, index, point)
        eid, _ran = run_or_reuse(exp, out_dir, executor=executor, progress=progress,
                                 resume=resume, command="trajbench sweep")  # fmt: skip
        with ResultsStore(db) as store:
            values, failed = objective_values(store, int(eid), config)
        mean = float(np.mean(values)) if values else float("nan")
        sd = float(np.std(values)) if values else float("nan")
        results.append(PointResult(index, point, int(eid), mean, sd, len(values), failed))
    return results


def best(config: SweepConfig, results: list[PointResult]) -> PointResult | None:
    """The best point by mean objective (None when no point has a value)."""
    scored = [r for r in results if np.isfinite(r.mean)]
    if not scored:
        return None
    sign = 1.0 if config.direction == "minimize" else -1.0
    return min(scored, key=lambda r: (sign * r.mean, r.index))


def report(config: SweepConfig, results: list[PointResult]) -> str:
    """A text table of every point and the best one, with spread; the objective is named with
    its SI unit (the stored values are SI)."""
    si = spec(config.objective).unit
    unit = f"{config.objective}[{config.objective_joint}]" + (f" [{si}]" if si != "1" else "")
    lines = [f"sweep {config.name}: {len(results)} points, objective {unit} ({config.direction})"]
    for r in results:
        params = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                           for k, v in r.point.items())  # fmt: skip
        lines.append(f"  #{r.index:<3} {r.mean:.4g} ± {r.sd:.2g} (n={r.n}, failed={r.failed})"
                     f"  exp {r.experiment_id}  {params}")  # fmt: skip
    top = best(config, results)
    if top is None:
        lines.append("no point produced a value")
    else:
        lines.append(f"best: #{top.index} {unit} = {top.mean:.4g} ± {top.sd:.2g} "
                     f"over {top.n} runs: {top.point}")  # fmt: skip
    return "\n".join(lines)
