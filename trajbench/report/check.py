"""The regression gate: each planner's aggregate metrics against a committed baseline file.

The aggregate of a planner (a run label) is its run count, its count per status, and the mean
over its OK runs (trials x seeds) of every metric per joint; executed-motion metrics are named
``SOURCE:NAME`` (``mujoco:exec_rms_err``) as in the export. A value *differs* when
``|new - old| > abs + rel * |old|`` under the metric's :class:`Tolerance`; a difference in the
metric's worse direction is a regression, in its better direction an improvement (reported,
passing). A metric whose better direction is ``none`` regresses on any difference. A planner,
metric or joint that the baseline has and the run lacks regresses; so do fewer runs or fewer OK
runs. The baseline is rewritten only by :func:`write_baseline` (``trajbench check --update``).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from trajbench.errors import InputError
from trajbench.experiment import ExperimentConfig
from trajbench.inputs import check_table, read_json
from trajbench.metrics.catalogue import LOWER, NONE, Tolerance, gate_tolerances
from trajbench.report.data import (
    OK_STATUS,
    ReportData,
    load_report_data,
    metric_stats,
    status_counts,
)
from trajbench.report.tables import Table
from trajbench.store import ResultsStore

BASELINE_FORMAT = "trajbench-baseline-1"
"""The ``format`` field of a baseline file."""

SIGNIFICANT_DIGITS = 6
"""Baseline values are stored with this many significant digits (well inside every tolerance)."""

CONFIG_KEYS = tuple(
    k for k in ExperimentConfig.field_names() if k not in ("planner_kwargs", "profile", "name")
)
"""Config fields recorded in the baseline; a run that differs in them gets a warning (the
training profile and the planner options are each run's settings, not the experiment's)."""

TOLERANCES: dict[str, Tolerance] = gate_tolerances()
"""Tolerance of each metric, from the catalogue (by name; ``SOURCE:NAME`` uses NAME's)."""

DEFAULT_TOLERANCE = Tolerance(0.10, 1e-6, NONE)
"""Tolerance of a metric a baseline file has no tolerance for."""


def tolerance_for(metric: str, tolerances: dict[str, Tolerance]) -> Tolerance:
    """The tolerance of a metric name (``SOURCE:NAME`` falls back to ``NAME``'s)."""
    if metric in tolerances:
        return tolerances[metric]
    base = metric.split(":", 1)[-1]
    return tolerances.get(base, tolerances.get("default", DEFAULT_TOLERANCE))


def _round(value: float) -> float | None:
    if not np.isfinite(value):
        return None
    return float(f"{value:.{SIGNIFICANT_DIGITS}g}")


def aggregates(data: ReportData) -> dict[str, dict[str, Any]]:
    """Per planner label: runs, ok, statuses and ``metrics[name][joint]`` means over OK runs."""
    counts = status_counts(data.runs)
    stats = metric_stats(data.metrics[data.metrics["status"] == OK_STATUS])
    means: dict[str, dict[str, dict[str, float | None]]] = {}
    for key, value in stats["mean"].items():
        label, source, metric, joint = (str(k) for k in key)  # type: ignore[attr-defined]
        name = metric if source == "plan" else f"{source}:{metric}"
        means.setdefault(label, {}).setdefault(name, {})[joint] = _round(float(value))
    out: dict[str, dict[str, Any]] = {}
    for label in data.labels:
        statuses = counts.get(label, {})
        metrics = means.get(label, {})
        out[label] = {
            "runs": int(sum(statuses.values())),
            "ok": int(statuses.get(OK_STATUS, 0)),
            "statuses": dict(sorted(statuses.items())),
            "metrics": {k: dict(sorted(v.items())) for k, v in sorted(metrics.items())},
        }
    return out


def make_baseline(data: ReportData) -> dict[str, Any]:
    """The baseline document of an experiment."""
    e = data.experiment
    config = ExperimentConfig.from_dict(e["config"])
    return {
        "format": BASELINE_FORMAT,
        "about": "Regression baseline of `trajbench check`: per planner, run and status counts"
        " and the mean over OK runs of every metric per joint (SI units, docs/metrics.md)."
        " Rewritten only by `trajbench check RESULTS --baseline FILE --update`. A value differs"
        " when |new - old| > abs + rel*|old|; 'better' is the direction of an improvement.",
        "source": {
            "experiment": data.experiment_id,
            "git_commit": e["git_commit"],
            "host": e["host"],
            "finished_utc": e["finished_utc"],
            "config": {k: _norm(getattr(config, k)) for k in CONFIG_KEYS},
            "tasks": data.tasks,
        },
        "tolerances": {
            **{k: asdict(v) for k, v in TOLERANCES.items()},
            "default": asdict(DEFAULT_TOLERANCE),
        },
        "planners": aggregates(data),
    }


BASELINE_KEYS = {"format": "string", "about": "string", "source": "table", "tolerances": "table",
                 "planners": "table"}  # fmt: skip
"""Top-level keys of a baseline file."""

BASELINE_PLANNER_KEYS = {"runs": "integer", "ok": "integer", "statuses": "table",
                         "metrics": "table"}  # fmt: skip
"""Keys of one planner's entry in a baseline file."""


def read_baseline(path: str | Path) -> dict[str, Any]:
    """Read and validate a baseline file.

    Raises:
        InputError: missing or binary file, bad JSON, wrong format, an unknown key or a value
            of the wrong kind (names the file and field).
    """
    p = Path(path)
    if not p.exists():
        raise InputError(
            "baseline file not found; create it from a good run with --update", source=str(p)
        )
    doc = read_json(p, "baseline file")
    if not isinstance(doc, dict) or doc.get("format") != BASELINE_FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise InputError(
            f"format must be {BASELINE_FORMAT!r}, got {got!r}", source=str(p), field="format"
        )
    check_table(doc, BASELINE_KEYS, source=str(p), required=("planners",))
    for label, entry in doc["planners"].items():
        where = f"planners.{label}"
        check_table(entry, BASELINE_PLANNER_KEYS, source=str(p), where=where,
                    required=("runs", "ok", "metrics"))  # fmt: skip
        for name, joints in entry["metrics"].items():
            check_table(joints, dict.fromkeys(("1", "2", "3", "4", "all"), "number|null"),
                        source=str(p), where=f"{where}.metrics.{name}")  # fmt: skip
    return doc


def baseline_tolerances(doc: dict[str, Any], source: str = "") -> dict[str, Tolerance]:
    """The tolerances a baseline states (the code's defaults for any it does not)."""
    out = dict(TOLERANCES)
    out["default"] = DEFAULT_TOLERANCE
    for name, spec in (doc.get("tolerances") or {}).items():
        try:
            out[name] = Tolerance(float(spec["rel"]), float(spec["abs"]), str(spec["better"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(
                f"bad tolerance {spec!r} ({exc}); expected rel, abs, better",
                source=source,
                field=f"tolerances.{name}",
            ) from None
    return out


@dataclass(frozen=True)
class Difference:
    """One line of the check's diff.

    Attributes:
        planner: the planner label.
        metric: the metric (or ``runs``, ``ok``, ``planner``).
        joint: ``"1".."4"``, ``"all"`` or ``""``.
        old: the baseline value (None when absent).
        new: this run's value (None when absent).
        tolerance: the allowed difference, in words.
        kind: ``regression``, ``improvement``, ``new`` or ``changed``.
        why: a short explanation.
    """

    planner: str
    metric: str
    joint: str
    old: float | None
    new: float | None
    tolerance: str
    kind: str
    why: str


REGRESSION, IMPROVEMENT, NEW = "regression", "improvement", "new"


def _finite(v: Any) -> bool:
    return v is not None and isinstance(v, int | float) and math.isfinite(v)


def compare_value(
    planner: str, metric: str, joint: str, old: Any, new: Any, tol: Tolerance
) -> Difference | None:
    """The difference of one value, or None when it is within tolerance (or absent in both)."""
    words = f"±({tol.abs:g} + {tol.rel:g}·|old|), {tol.better} is better"
    if not _finite(old):
        if _finite(new):
            return Difference(planner, metric, joint, None, new, words, NEW, "not in the baseline")
        return None
    if not _finite(new):
        return Difference(planner, metric, joint, old, None, words, REGRESSION, "missing")
    delta = float(new) - float(old)
    if abs(delta) <= tol.bound(float(old)):
        return None
    if tol.better == NONE:
        return Difference(planner, metric, joint, old, new, words, REGRESSION, "changed")
    worse = delta > 0 if tol.better == LOWER else delta < 0
    kind = REGRESSION if worse else IMPROVEMENT
    return Difference(planner, metric, joint, old, new, words, kind, "worse" if worse else "better")


PLAN = "plan"


def _source(metric: str) -> str:
    """The source of an aggregate's metric name: ``SOURCE:NAME`` or ``plan``."""
    return metric.split(":", 1)[0] if ":" in metric else PLAN


def _sources(metrics: dict[str, Any]) -> set[str]:
    """The executed sources among an aggregate's metric names."""
    return {_source(m) for m in metrics} - {PLAN}


def compare(
    baseline: dict[str, Any], current: dict[str, dict[str, Any]], tolerances: dict[str, Tolerance]
) -> list[Difference]:
    """Every difference between a baseline's planners and this run's aggregates.

    A source of executed motion (``mujoco``) the baseline has and this run lacks entirely is one
    regression a planner, not one a metric.
    """
    out: list[Difference] = []
    present = {s for agg in current.values() for s in _sources(agg["metrics"])}
    for planner, old in baseline["planners"].items():
        new = current.get(planner)
        if new is None:
            out.append(
                Difference(
                    planner,
                    "planner",
                    "",
                    None,
                    None,
                    "-",
                    REGRESSION,
                    "planner missing from this run",
                )
            )
            continue
        for key in ("runs", "ok"):
            if int(new[key]) < int(old.get(key, 0)):
                why = (
                    "fewer OK runs (a planner fails where it passed)"
                    if key == "ok"
                    else "fewer runs"
                )
                out.append(
                    Difference(
                        planner, key, "", old.get(key), new[key], "no decrease", REGRESSION, why
                    )
                )
            elif int(new[key]) > int(old.get(key, 0)):
                out.append(
                    Difference(
                        planner,
                        key,
                        "",
                        old.get(key),
                        new[key],
                        "no decrease",
                        IMPROVEMENT if key == "ok" else NEW,
                        "more",
                    )
                )
        if new["ok"] == 0 and old.get("ok", 0) > 0:
            continue  # every metric is missing; the 'ok' line says why
        for source in sorted(_sources(old.get("metrics", {})) - present):
            out.append(
                Difference(planner, f"{source}:*", "every joint", None, None, "-", REGRESSION,
                           f"no {source} metrics in this run: the baseline's run executed its"
                           f" plans (run with --validate {source.split('-')[0]})")
            )  # fmt: skip
        for metric, joints in old.get("metrics", {}).items():
            if _source(metric) not in present | {PLAN}:
                continue  # one line for the whole source, above
            tol = tolerance_for(metric, tolerances)
            now = new["metrics"].get(metric)
            if now is None and any(_finite(v) for v in joints.values()):
                out.append(
                    Difference(
                        planner,
                        metric,
                        "every joint",
                        None,
                        None,
                        "-",
                        REGRESSION,
                        "metric missing from this run",
                    )
                )
                continue
            for joint, value in joints.items():
                d = compare_value(planner, metric, joint, value, (now or {}).get(joint), tol)
                if d is not None:
                    out.append(d)
        for metric in sorted(set(new["metrics"]) - set(old.get("metrics", {}))):
            out.append(
                Difference(planner, metric, "", None, None, "-", NEW, "metric not in the baseline")
            )
    for planner in current:
        if planner not in baseline["planners"]:
            out.append(
                Difference(
                    planner, "planner", "", None, None, "-", NEW, "planner not in the baseline"
                )
            )
    return out


def _num(v: float | None) -> str:
    return "-" if v is None else f"{v:.6g}"


def _change(d: Difference) -> str:
    if d.old is None or d.new is None or not (_finite(d.old) and _finite(d.new)):
        return "-"
    if d.old == 0:
        return f"{d.new - d.old:+.3g}"
    return f"{100 * (d.new - d.old) / abs(d.old):+.1f}%"


def diff_table(diffs: list[Difference], title: str) -> Table:
    """The differences as a table."""
    rows = tuple(
        (
            d.kind,
            d.planner,
            d.metric,
            d.joint,
            _num(d.old),
            _num(d.new),
            _change(d),
            d.tolerance,
            d.why,
        )
        for d in diffs
    )
    return Table(
        title,
        ("kind", "planner", "metric", "joint", "baseline", "now", "change", "tolerance", "why"),
        rows,
    )


@dataclass(frozen=True)
class CheckResult:
    """What :func:`check_results` found.

    Attributes:
        differences: every difference (regressions, improvements, new).
        warnings: e.g. a config that differs from the baseline's.
        experiment_id: the experiment checked.
    """

    differences: list[Difference]
    warnings: list[str]
    experiment_id: int

    @property
    def regressions(self) -> list[Difference]:
        """The differences that fail the check."""
        return [d for d in self.differences if d.kind == REGRESSION]

    @property
    def passed(self) -> bool:
        """True when nothing regressed."""
        return not self.regressions

    def report(self) -> str:
        """A readable account: the regressions table, then the rest, then a verdict line."""
        lines = [f"warning: {w}" for w in self.warnings]
        regs = self.regressions
        others = [d for d in self.differences if d.kind != REGRESSION]
        if regs:
            lines += ["", diff_table(regs, "").to_text()]
        if others:
            lines += ["", "not failing:", diff_table(others, "").to_text()]
        improvements = sum(d.kind == IMPROVEMENT for d in others)
        verdict = "FAIL" if regs else "PASS"
        lines += [
            "",
            f"check {verdict}: experiment {self.experiment_id}, {len(regs)} regressions,"
            f" {improvements} improvements, {len(others) - improvements} new",
        ]
        return "\n".join(lines).strip("\n")


def _config_warnings(baseline: dict[str, Any], data: ReportData) -> list[str]:
    source = baseline.get("source") or {}
    old = source.get("config") or {}
    now = ExperimentConfig.from_dict(data.experiment["config"])
    warnings = [
        f"config {k!r} is {getattr(now, k)!r}, the baseline's is {old[k]!r}"
        for k in CONFIG_KEYS
        if k in old and _norm(old[k]) != _norm(getattr(now, k))
    ]
    if "tasks" in source and source["tasks"] != data.tasks:
        warnings.append(f"the tasks are {data.tasks}, the baseline's are {source['tasks']}")
    return warnings


def _norm(v: Any) -> Any:
    return list(v) if isinstance(v, tuple | list) else v


def check_results(
    db_path: str | Path, baseline_path: str | Path, experiment_id: int | None = None
) -> CheckResult:
    """Compare an experiment with a baseline file.

    Raises:
        InputError: a missing or malformed database or baseline.
    """
    baseline = read_baseline(baseline_path)
    tolerances = baseline_tolerances(baseline, str(baseline_path))
    with ResultsStore(db_path, readonly=True) as store:
        data = load_report_data(store, experiment_id)
    diffs = compare(baseline, aggregates(data), tolerances)
    return CheckResult(diffs, _config_warnings(baseline, data), data.experiment_id)


def write_baseline(
    db_path: str | Path, baseline_path: str | Path, experiment_id: int | None = None
) -> dict[str, Any]:
    """Write (or rewrite) a baseline file from an experiment; returns the document."""
    with ResultsStore(db_path, readonly=True) as store:
        doc = make_baseline(load_report_data(store, experiment_id))
    p = Path(baseline_path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(dump_baseline(doc), encoding="utf-8")
    return doc


def dump_baseline(doc: Any, indent: int = 0) -> str:
    """JSON laid out for reading and diffing: an object or list of plain values on one line
    (one metric's joints, one tolerance), everything else indented."""
    pad = "  " * (indent + 1)
    if isinstance(doc, dict) and doc and any(isinstance(v, dict | list) for v in doc.values()):
        items = [f"{pad}{json.dumps(k)}: {dump_baseline(v, indent + 1)}" for k, v in doc.items()]
        return "{\n" + ",\n".join(items) + "\n" + "  " * indent + "}" + ("\n" if not indent else "")
    return json.dumps(doc)
