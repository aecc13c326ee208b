"""The report's tables, built from a run set (:mod:`trajbench.report.runset`) as plain rows of
text cells.

A :class:`Table` renders itself as fixed-width text or markdown; ``html.py`` renders it as HTML.
Every value is shown in the report's units (``deg`` or ``rad``, :data:`UNITS`), converted by the
metric catalogue, and every column names its unit.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd

from trajbench.metrics.catalogue import CATALOGUE, RAD_TO_DEG, UNITS, check_units
from trajbench.report.data import BASELINE_PLANNER, JOINTS, OK_STATUS, ReportData
from trajbench.report.paper import (
    PAPER_CITATION,
    TABLE_4,
    TABLE_4_DECIMALS,
    AblationStage,
    headline,
    printed,
    table_mean_change_pct,
    table_value,
)
from trajbench.report.runset import (
    JERK_SCORE,
    MEAN_OF_JOINTS,
    PairedComparison,
    RunSet,
    build_run_set,
    jerk_scores,
    paired_comparison,
)
from trajbench.report.stats import (
    ALPHA,
    BOOTSTRAP_SEED,
    CONFIDENCE,
    N_RESAMPLES,
    ChangeSummary,
    with_holm,
)
from trajbench.tasks import OPTIMUM_INFO
from trajbench.validate.drive import ROW_PREFIX, settings_of_rows

__all__ = ["RAD_TO_DEG", "SD_METRICS", "UNITS", "Table"]

SD_METRICS: tuple[str, ...] = ("std_q", "std_qd", "std_qdd", "std_jerk")
"""The Table 2/3 standard deviations (angle, velocity, acceleration, jerk), in the paper's order."""

DEFAULT_UNITS = "deg"
"""Units of the report and the summary unless ``--units`` says otherwise."""

TRACKING_METRICS: tuple[str, ...] = (
    "rmse_keypoints",
    "max_err_keypoints",
    "rmse_reference",
    "rmse_recorded",
    "limit_violations",
    "duration",
)
"""Whole-trajectory (``all``) metrics of the tracking table."""

SMOOTHNESS_METRICS: tuple[str, ...] = (
    "sparc",
    "ldlj",
    "jerk_cost",
    "jerk_cost_ratio",
    "jerk_cost_ratio_free_end",
)
"""Whole-trajectory (``all``) metrics of the smoothness and jerk-cost table."""

JERK_RATIOS: tuple[str, ...] = ("jerk_cost_ratio", "jerk_cost_ratio_free_end")
"""The jerk-cost ratios every table of whole-trajectory values shows, with their notes."""

RANKING_NOTE = (
    "SPARC and LDLJ rate the shape of the speed profile whatever its size and duration; the jerk"
    " cost and its ratios rate how much jerk the plan has for this motion. A plan retimed to a"
    " shorter duration (toppra) can therefore rank smoothest by SPARC while its jerk cost is far"
    " above every other: both are right about different things."
)
"""Why SPARC and the jerk cost may rank planners in opposite orders."""

EXEC_TRACKING_METRICS: tuple[str, ...] = ("exec_rms_err", "exec_max_err")
"""The executed tracking error (paper Figs. 14/15), tabled and printed first."""

MESSAGE_CHARS = 300
"""Longest failure message shown (longer ones are cut with an ellipsis)."""

DASH = "–"


@dataclass(frozen=True)
class Table:
    """A titled table of text cells.

    Attributes:
        title: the heading.
        columns: column headers.
        rows: rows of cells, each as long as ``columns``.
        note: a sentence shown under the table (may be empty).
        id: an HTML id for the table.
    """

    title: str
    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    note: str = ""
    id: str = ""
    row_classes: tuple[str, ...] = field(default=())

    def to_text(self) -> str:
        """A fixed-width table with a rule under the header."""
        grid = [list(self.columns), *[list(r) for r in self.rows]]
        widths = [max(len(line[i]) for line in grid) for i in range(len(self.columns))]
        lines = [
            "  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)).rstrip()
            for line in grid
        ]
        lines.insert(1, "  ".join("-" * w for w in widths))
        return "\n".join(lines)

    def to_markdown(self) -> str:
        """A markdown table with its title as a heading and its note below."""

        def cell(text: str) -> str:
            return text.replace("|", "\\|").replace("\n", " ")

        out = [
            f"### {self.title}",
            "",
            "| " + " | ".join(map(cell, self.columns)) + " |",
            "|" + "---|" * len(self.columns),
        ]
        out += ["| " + " | ".join(map(cell, r)) + " |" for r in self.rows]
        if self.note:
            out += ["", self.note]
        return "\n".join(out)


FLOOR = 1e-9
"""Magnitudes below this (in the unit shown) are printed as ``< 1e-9``: they are zero to the
precision of the solvers and of floating point, and their digits mean nothing."""


FLOOR_TEXT = "< 1e-9"
"""How a magnitude below :data:`FLOOR` is printed."""


def _floor(unit: str = "") -> str:
    return FLOOR_TEXT + (f" {unit}" if unit else "")


def fmt(value: float | None, unit: str = "") -> str:
    """A number with about three significant figures, no exponent for everyday magnitudes;
    a magnitude below :data:`FLOOR` is ``< 1e-9`` (with ``unit`` when given)."""
    if value is None or not np.isfinite(value):
        return DASH
    a = abs(value)
    if a == 0:
        return "0"
    if a < FLOOR:
        return _floor(unit)
    if a >= 1e5 or (0 < a < 1e-3):
        return f"{value:.2e}"
    if a >= 100:
        return f"{value:,.0f}"
    if a >= 10:
        return f"{value:.1f}"
    if a >= 1:
        return f"{value:.2f}"
    return f"{value:.3f}"


def _signed(value: float) -> str:
    """A signed % figure: one decimal from 1 up (``-45.1``, ``+2.4``), two significant figures
    below (``+0.35``, ``-0.0073``; never ``-0.0``); below :data:`FLOOR` ``< 1e-9``."""
    a = abs(value)
    if a == 0:
        return "0"
    if a < FLOOR:
        return _floor()
    if a >= 0.995:
        return f"{value:+.1f}"
    if a >= 0.0995:
        return f"{value:+.2f}"
    return f"{value:+.2g}"


def fmt_pct(value: float | None) -> str:
    """A signed percentage (``-45.1%``, ``-0.042%``, never ``-0.0%``), or a dash."""
    if value is None or not np.isfinite(value):
        return DASH
    return f"{_signed(value)}%"


def paper_pct(value: float) -> str:
    """A figure of the paper, with the precision the paper gives (``-70.65%``)."""
    return f"{value:+g}%"


def mean_sd(mean: float, sd: float, scale: float = 1.0, unit: str = "") -> str:
    """``mean ± sd`` (just the mean when the SD is undefined); ``< 1e-9`` when both are below
    :data:`FLOOR`, so that numerical zeros do not print as ``2.78e-15 ± 3.67e-15``."""
    if not np.isfinite(mean):
        return DASH
    if not np.isfinite(sd):
        return fmt(mean * scale, unit)
    if mean == 0 and sd == 0:
        return "0"
    if abs(mean * scale) < FLOOR and abs(sd * scale) < FLOOR:
        return _floor(unit)
    return f"{fmt(mean * scale, unit)} ± {fmt(sd * scale, unit)}"


def fmt_ci(ci: tuple[float, float]) -> str:
    """A % interval ``[-50.2, -40.3]``, or a dash."""
    low, high = ci
    if not (np.isfinite(low) and np.isfinite(high)):
        return DASH
    return f"[{_signed(low)}, {_signed(high)}]"


NO_INTERVAL = "no interval (1 trial)"
"""What an interval cell says when only one trial is paired."""


def interval_cell(s: ChangeSummary | None) -> str:
    """The interval of a summary, ``no interval (1 trial)`` for one trial, or a dash."""
    if s is not None and s.n == 1:
        return NO_INTERVAL
    return fmt_ci(s.ci) if s is not None else DASH


def fmt_p(p: float) -> str:
    """A p-value with two significant figures (``<0.001`` below a thousandth), or a dash."""
    if not np.isfinite(p):
        return DASH
    return "<0.001" if p < 1e-3 else f"{p:.2g}"


def trials_cell(s: ChangeSummary | None) -> str:
    """``15 (3 subjects)``: the paired trials and the subjects they come from."""
    if s is None or not s.n:
        return "0"
    k = s.n_subjects
    return f"{s.n} ({k} subject{'' if k == 1 else 's'})"


def labelled(metric: str, units: str) -> str:
    """A metric's column header: its catalogue label and unit in ``units``."""
    return CATALOGUE[metric].labelled(units)


def value_cell(run_set: RunSet, label: str, metric: str, joint: str, units: str) -> str:
    """``mean ± SD`` of a metric over the run set's trials, in ``units``."""
    mean, sd, _n = run_set.stats(label, metric, joint)
    scale, unit = CATALOGUE[metric].display(units)
    return mean_sd(mean, sd, scale, "" if unit == "1" else unit)


def metric_notes(metrics: Sequence[str]) -> str:
    """The catalogue's one-line notes of the metrics that have one, as one paragraph."""
    return " ".join(CATALOGUE[m].note for m in metrics if CATALOGUE[m].note)


@dataclass(frozen=True)
class Comparisons:
    """Every planner's paired comparison against the baseline on the Table 2/3 metrics.

    Attributes:
        run_set: the run set they are made on.
        baseline: the baseline planner (absent from the run set: no comparisons).
        by_key: per (label, metric), the comparison.
    """

    run_set: RunSet
    baseline: str
    by_key: Mapping[tuple[str, str], PairedComparison]

    def get(self, label: str, metric: str) -> PairedComparison | None:
        """The comparison of a planner on a metric, or None (the baseline, or no baseline)."""
        return self.by_key.get((label, metric))


def compare_planners(
    run_set: RunSet,
    metrics: Sequence[str] = SD_METRICS,
    baseline: str = BASELINE_PLANNER,
    seed: int = BOOTSTRAP_SEED,
) -> Comparisons:
    """The paired comparison of every compared planner but the baseline, on each metric.

    Holm's correction runs over one family: every test of the result (each planner, metric and
    joint J1..J4, and each mean of joints), so ``ChangeSummary.holm_family`` is the same for
    all of them.
    """
    by_key: dict[tuple[str, str], PairedComparison] = {}
    if baseline in run_set.labels:
        for label in run_set.labels:
            if label == baseline:
                continue
            for metric in metrics:
                by_key[(label, metric)] = paired_comparison(
                    run_set, label, metric, baseline=baseline, seed=seed
                )
    return Comparisons(run_set, baseline, holm_over_all(by_key))


def holm_over_all(
    by_key: Mapping[tuple[str, str], PairedComparison],
) -> dict[tuple[str, str], PairedComparison]:
    """The comparisons with Holm's correction redone over all their tests together (every
    joint and every mean of joints of every comparison: one family)."""
    flat = [s for c in by_key.values() for s in (*c.joints, *([c.mean] if c.mean else []))]
    corrected = iter(with_holm(flat))
    out = {}
    for key, c in by_key.items():
        joints = tuple(next(corrected) for _ in c.joints)
        mean = next(corrected) if c.mean else None
        out[key] = replace(c, joints=joints, mean=mean)
    return out


def holm_family(comparisons: Comparisons) -> int:
    """The number of tests in the family Holm's correction ran over (0: none)."""
    return max((s.holm_family for c in comparisons.by_key.values() for s in c.joints), default=0)


def _set_note(run_set: RunSet) -> str:
    return run_set.describe() + " Excluded runs are listed under Failures."


def sd_tables(comparisons: Comparisons, units: str = DEFAULT_UNITS) -> list[Table]:
    """The paper's Table 2/3 layout: per SD metric, J1..J4 of each planner as mean ± SD over the
    run set's trials, with the mean paired % change against the baseline, and the paper's
    figures."""
    check_units(units)
    run_set, base = comparisons.run_set, comparisons.baseline
    tables = []
    for metric in SD_METRICS:
        spec = CATALOGUE[metric]
        scale, unit = spec.display(units)
        rows = []
        for label in run_set.labels:
            cells = [label]
            n_trials = 0
            comparison = comparisons.get(label, metric)
            for joint in JOINTS:
                mean, sd, n = run_set.stats(label, metric, joint)
                n_trials = max(n_trials, n)
                cell = mean_sd(mean, sd, scale)
                if comparison is not None and np.isfinite(mean):
                    cell += f" ({fmt_pct(comparison.joint(joint).mean)})"
                cells.append(cell)
            avg = comparison.mean if comparison is not None else None
            tail = (fmt_pct(avg.mean), interval_cell(avg)) if avg is not None else (DASH, DASH)
            rows.append((cells[0], str(n_trials), *cells[1:], *tail))
        claim = headline(metric)
        paper_avg = paper_pct(claim.change_pct) if claim else "not stated"
        paper_avg += f" (text); {fmt_pct(table_mean_change_pct(metric))} (Tables 2/3)"
        rows.append(("paper, ppo (Table 2)", DASH,
                     *(fmt(v * scale) for v in table_value(2, metric)), paper_avg,
                     DASH))  # fmt: skip
        rows.append(("paper, quintic (Table 3)", DASH,
                     *(fmt(v * scale) for v in table_value(3, metric)), DASH, DASH))  # fmt: skip
        note = (
            f"Mean ± SD over the trials of the run set [{unit}] (a trial's value is the mean over"
            f" its seeds); in brackets the mean of the per-trial % changes against {base}; last"
            f" columns their mean over the four joints with its {CONFIDENCE:.0%} subject-clustered"
            f" bootstrap interval (paired statistics below). {_set_note(run_set)}"
        )
        if base not in run_set.labels:
            note += f" No {base} runs in the comparison: no % changes."
        note += (
            f" Last two rows: the paper's Tables 2 and 3 ({PAPER_CITATION}) in the report's"
            " units; in the mean-of-joints column of Table 2's row the average change the"
            " paper's text states and the one its Tables 2/3 give (the paper gives no interval)."
        )
        tables.append(
            Table(
                title=f"{spec.label} per joint [{unit}]",
                columns=(
                    "planner",
                    "trials",
                    *(f"J{j} [{unit}]" for j in JOINTS),
                    f"mean of joints vs {base} [%]",
                    f"{CONFIDENCE:.0%} interval [%]",
                ),
                rows=tuple(rows),
                note=note,
                id=f"table-{metric}",
                row_classes=(*([""] * (len(rows) - 2)), "paper", "paper"),
            )
        )
    return tables


NOT_SIGNIFICANT = "not significant"
"""The wording of a change whose Holm-corrected p is not below :data:`ALPHA` (not "no
difference": a small study cannot show the absence of one)."""


def direction_word(s: ChangeSummary) -> str:
    """``lower`` / ``higher`` when the Holm-corrected test is significant, else ``not
    significant`` (``–`` when untested)."""
    if not np.isfinite(s.p_holm):
        return DASH
    if not s.significant:
        return NOT_SIGNIFICANT
    return "lower" if s.mean < 0 else "higher"


FEW_SUBJECTS = 5
"""Fewer subjects than this get a caveat on the clustered bootstrap's coverage."""


def design_note(comparisons: Comparisons) -> str:
    """The statistical design of the paired statistics in words, with the Holm family and what
    the subjects allow (within-subject inference with one subject)."""
    run_set = comparisons.run_set
    k = run_set.n_subjects
    m = holm_family(comparisons)
    planners = len({label for label, _m in comparisons.by_key})
    metrics = len({metric for _l, metric in comparisons.by_key})
    text = (
        f"Per trial, 100 (x − b) / b with x the planner's and b {comparisons.baseline}'s value"
        " (each the mean over its seeds); mean and SD over the trials; d_z: mean over SD."
        f" {CONFIDENCE:.0%} interval: percentile bootstrap of the mean, subject-clustered"
        f" (the subjects resampled with replacement, then the trials within each; {N_RESAMPLES}"
        f" resamples, seeded from {BOOTSTRAP_SEED}); p: the same bootstrap's two-sided p of the"
        f" mean against 0, so that the interval excludes 0 when p < {1 - CONFIDENCE:.2g}."
        f" Holm: corrected over one family of {m} tests (the {planners} planners x {metrics}"
        " metrics x J1..J4 and the mean of joints of these tables); 'lower'/'higher': Holm p"
        f" below {ALPHA:g}, else '{NOT_SIGNIFICANT}'. The interval is not corrected, so an"
        " interval that excludes 0 beside a Holm p above the level is significant before the"
        " correction only."
    )
    if k == 1:
        text += (
            " One subject: the inference is within-subject (over that subject's trials) and"
            " says nothing of other subjects."
        )
    elif k < FEW_SUBJECTS:
        text += (
            f" Only {k} subjects: a bootstrap over so few clusters gives intervals narrower"
            " than their level promises; read them as descriptive."
        )
    return text


def paired_table(comparisons: Comparisons, metric: str) -> Table:
    """The paired statistics of one metric: per planner and joint, n trials and subjects, mean
    and SD of the per-trial % change, d_z, the clustered bootstrap interval and p-value, and
    Holm's correction over the report's family."""
    spec = CATALOGUE[metric]
    rows = []
    for label in comparisons.run_set.labels:
        comparison = comparisons.get(label, metric)
        if comparison is None:
            continue
        summaries = [*comparison.joints, *([comparison.mean] if comparison.mean else [])]
        for s in summaries:
            joint = "mean of joints" if s.joint == MEAN_OF_JOINTS else f"J{s.joint}"
            rows.append((label, joint, trials_cell(s), fmt_pct(s.mean), fmt(s.sd),
                         fmt(s.effect_size), interval_cell(s), fmt_p(s.p_value),
                         fmt_p(s.p_holm), direction_word(s)))  # fmt: skip
    base = comparisons.baseline
    return Table(
        title=f"Paired change of the {spec.label} against {base}",
        columns=(
            "planner",
            "joint",
            "trials (subjects)",
            "mean [%]",
            "SD [%]",
            "d_z",
            f"{CONFIDENCE:.0%} interval [%]",
            "p",
            f"Holm p (of {holm_family(comparisons)})",
            f"at {ALPHA:g}",
        ),
        rows=tuple(rows),
        note=design_note(comparisons)
        if rows
        else f"No comparison: {base} or the other planners have no trial in the run set.",
        id=f"table-paired-{metric}",
    )


PLAN_TIME_COLUMN = "plan time [ms] median (max)"
"""Plan times are in ms in the report, as in the summary of ``trajbench run``."""


def _plan_times(runs: pd.DataFrame, label: str) -> str:
    times = 1e3 * runs.loc[runs["label"] == label, "plan_time_s"].dropna().astype(float)
    if times.empty:
        return DASH
    return f"{fmt(float(times.median()))} ({fmt(float(times.max()))})"


def runs_table(data: ReportData, run_set: RunSet) -> Table:
    """Per planner: its runs, OK runs, runs in the comparison, excluded runs, plan time."""
    rows = []
    for label in data.planners:
        runs = data.runs[data.runs["label"] == label]
        ok = int((runs["status"] == OK_STATUS).sum())
        counts = (len(runs), ok, run_set.ok_runs(label), len(run_set.excluded_of(label)))
        rows.append((label, *(str(c) for c in counts), _plan_times(data.runs, label)))
    return Table(
        title="Runs and the run set",
        columns=(
            "planner",
            "runs",
            "ok",
            "in the comparison",
            "excluded",
            PLAN_TIME_COLUMN,
        ),
        rows=tuple(rows),
        note=_set_note(run_set) + " Plan time over every run.",
        id="table-runs",
    )


def whole_table(
    run_set: RunSet, metrics: Sequence[str], units: str, *, title: str, table_id: str, note: str
) -> Table:
    """Whole-trajectory (``all``) metrics per planner: mean ± SD over the run set's trials."""
    rows = tuple(
        (label, *(value_cell(run_set, label, m, "all", units) for m in metrics))
        for label in run_set.labels
    )
    return Table(
        title=title,
        columns=("planner", *(labelled(m, units) for m in metrics)),
        rows=rows,
        note=f"Mean ± SD over the {len(run_set.trials)} trials of the run set. {note}".strip(),
        id=table_id,
    )


JERK_SCORE_NOTE = (
    "Two jerk figures against the eq. 14 optimum: 'jerk cost / eq. 14 optimum' divides each"
    " plan's jerk cost by the optimum at that plan's own passage times (its denominator differs"
    " between planners, so planners that reach their own optimum all read 1.00 whatever their"
    " jerk cost); the jerk score has one denominator per trial for every planner, the optimum"
    f" at the recorded keypoint times: 100 (J_{BASELINE_PLANNER} − J) /"
    f" (J_{BASELINE_PLANNER} − J_opt), 0 = {BASELINE_PLANNER}, 100 = that optimum, negative ="
    f" more jerk than {BASELINE_PLANNER}; the suite's leaderboard ranks by it."
)
"""What the per-planner ratio and the common-denominator score are, for the caption."""


def jerk_score_cell(run_set: RunSet, label: str) -> str:
    """Mean ± SD over the trials of the normalised jerk score (``–`` without quintic runs)."""
    if BASELINE_PLANNER not in run_set.labels:
        return DASH
    scores = jerk_scores(run_set, label)
    if scores.empty:
        return DASH
    return mean_sd(float(scores.mean()), float(scores.std(ddof=1)) if len(scores) > 1
                   else float("nan"))  # fmt: skip


def quality_tables(run_set: RunSet, units: str = DEFAULT_UNITS) -> list[Table]:
    """The tracking table and the smoothness and jerk-cost table (with the common-denominator
    jerk score beside the per-planner ratios)."""
    quality = whole_table(
        run_set,
        SMOOTHNESS_METRICS,
        units,
        title="Smoothness and jerk cost",
        table_id="table-quality",
        note=f"{metric_notes(SMOOTHNESS_METRICS)} {JERK_SCORE_NOTE} {RANKING_NOTE}",
    )
    quality = replace(
        quality,
        columns=(*quality.columns, f"{JERK_SCORE} (0 {BASELINE_PLANNER}, 100 eq. 14 optimum)"),
        rows=tuple((*row, jerk_score_cell(run_set, row[0])) for row in quality.rows),
    )
    return [
        whole_table(
            run_set,
            TRACKING_METRICS,
            units,
            title="Tracking of the keypoints and the reference",
            table_id="table-tracking",
            note="Whole-trajectory values: keypoint errors over the K x 4 keypoints, RMSE to"
            " Q_ref and to the recorded motion over every sample.",
        ),
        quality,
    ]


def _joint_mean(run_set: RunSet, label: str, metric: str) -> pd.Series:
    """Per trial of the run set, the mean over J1..J4 of a metric (trials with all four)."""
    frame = pd.DataFrame({j: run_set.series(label, metric, j) for j in JOINTS}).dropna()
    return frame.mean(axis=1)


def ablation_table(data: ReportData, units: str = DEFAULT_UNITS) -> Table | None:
    """Table 4: the PPO reward ablation on its own run set, or None when none ran."""
    labels = data.ablation_labels
    if not labels:
        return None
    run_set = build_run_set(data, labels)
    jerk_scale, jerk_unit = CATALOGUE["std_jerk"].display(units)
    vel_scale, vel_unit = CATALOGUE["std_qd"].display(units)
    rows = []
    for label in run_set.labels:
        runs = data.runs[data.runs["label"] == label]
        cells = [label, str(runs["ablation"].dropna().iloc[0]), str(len(runs)),
                 str(run_set.ok_runs(label))]  # fmt: skip
        cells.append(value_cell(run_set, label, "std_jerk", "3", units))
        for metric, scale in (("std_jerk", jerk_scale), ("std_qd", vel_scale)):
            per_trial = _joint_mean(run_set, label, metric)
            sd = float(per_trial.std(ddof=1)) if len(per_trial) > 1 else float("nan")
            mean = float(per_trial.mean()) if len(per_trial) else float("nan")
            cells.append(mean_sd(mean, sd, scale))
        for metric in ("rmse_keypoints", *JERK_RATIOS):
            cells.append(value_cell(run_set, label, metric, "all", units))
        cells.append(_plan_times(data.runs, label))
        rows.append(tuple(cells))
    return Table(
        title="Table 4 layout: PPO reward ablation",
        columns=(
            "run",
            "reward",
            "runs",
            "in the comparison",
            f"jerk SD J3 [{jerk_unit}]",
            f"jerk SD, mean of joints [{jerk_unit}]",
            f"velocity SD, mean of joints [{vel_unit}]",
            labelled("rmse_keypoints", units),
            *(labelled(m, units) for m in JERK_RATIOS),
            PLAN_TIME_COLUMN,
        ),
        rows=tuple(rows),
        note=f"Mean ± SD over the trials of the ablation's own run set. {run_set.describe()}"
        f" {metric_notes(JERK_RATIOS)} The paper's Table 4 beside it: the next table.",
        id="table-ablation",
    )


FINAL_REWARD_FRACTION = 0.1
"""The share of a training curve's last episodes whose mean is its final reward (at least one
episode): the paper's Table 4 gives a final average reward without saying over what."""


def final_reward(curve: Sequence[float] | np.ndarray) -> float:
    """The mean reward of a curve's last :data:`FINAL_REWARD_FRACTION` of episodes (NaN when
    empty)."""
    values = np.asarray(curve, dtype=float)
    if values.size == 0:
        return float("nan")
    k = max(1, round(FINAL_REWARD_FRACTION * values.size))
    return float(values[-k:].mean())


def _label_of_stage(data: ReportData, labels: Sequence[str], stage: AblationStage) -> str | None:
    """The label of a Table 4 stage's runs: its ablation planner's, or a ``ppo`` run with its
    reward (``ablation`` parameter)."""
    runs = data.runs[data.runs["label"].isin(list(labels))]
    hits = runs.loc[(runs["planner"] == stage.planner) | (runs["ablation"] == stage.ablation),
                    "label"]  # fmt: skip
    return str(hits.iloc[0]) if len(hits) else None


def table4_table(
    data: ReportData,
    reward_curves: Mapping[str, Sequence[np.ndarray]] | None = None,
    units: str = DEFAULT_UNITS,
) -> Table | None:
    """Table 4's four printed rows beside this run's reward ablation, in the report's units;
    None when no ablation ran (nothing to set beside it).

    Args:
        data: the experiment.
        reward_curves: per label, the episode-reward curve of each PPO training run (the
            figures' curves); None or missing labels: no reward shown.
        units: ``deg`` or ``rad``.
    """
    labels = data.ablation_labels
    if not labels:
        return None
    run_set = build_run_set(data, labels)
    executed = build_run_set(data, labels, source="mujoco") if "mujoco" in data.sources else None
    jerk_scale, jerk_unit = CATALOGUE["std_jerk"].display(units)
    rmse_scale, rmse_unit = CATALOGUE["rmse_reference"].display(units)
    curves = reward_curves or {}
    rows = []
    for stage in TABLE_4:
        label = _label_of_stage(data, labels, stage)
        decimals = TABLE_4_DECIMALS
        paper_reward = printed(stage.final_reward, decimals["final_reward"])
        paper_jerk = fmt(stage.jerk_sd_j3 * jerk_scale)
        paper_rmse = fmt(stage.rmse * rmse_scale)
        if label is None:
            rows.append((stage.stage, f"no {stage.ablation!r} runs", f"{paper_reward} / {DASH}",
                         f"{paper_jerk} / {DASH}", f"{paper_rmse} / {DASH}", DASH))  # fmt: skip
            continue
        finals = np.array([final_reward(c) for c in curves.get(label, [])], dtype=float)
        finals = finals[np.isfinite(finals)]
        reward = mean_sd(float(finals.mean()), float(finals.std(ddof=1)) if finals.size > 1
                         else float("nan")) if finals.size else DASH  # fmt: skip
        rows.append((
            stage.stage,
            label,
            f"{paper_reward} / {reward}",
            f"{paper_jerk} / {value_cell(run_set, label, 'std_jerk', '3', units)}",
            f"{paper_rmse} / {value_cell(run_set, label, 'rmse_reference', 'all', units)}",
            value_cell(executed, label, "exec_rms_err", "all", units) if executed else DASH,
        ))  # fmt: skip
    note = (
        f"Each cell: the paper's Table 4 as printed ({PAPER_CITATION}), converted to the"
        " report's units, / this run's ablation, mean ± SD over the trials of the ablation's run"
        " set. The paper's reward is on its own scale (the constants of its reward are not"
        " given), so only the order of the stages compares; ours: per PPO training run the mean"
        f" episode reward of its last {FINAL_REWARD_FRACTION:.0%} of episodes, mean ± SD over"
        " the runs. The paper's 'tracking error' is read two ways: RMSE of the plan to its"
        " reference Q_ref (what eq. 8 tracks), and the executed tracking RMS on the MuJoCo"
        f" model (when validated). {run_set.describe()}"
    )
    return Table(
        title="Table 4: the paper's reward ablation beside this run's",
        columns=(
            "Table 4 stage",
            "our run",
            "final reward: paper / ours",
            f"jerk SD J3 [{jerk_unit}]: paper / ours",
            f"tracking RMSE [{rmse_unit}]: paper / ours to Q_ref",
            f"our executed RMS error (mujoco) [{rmse_unit}]",
        ),
        rows=tuple(rows),
        note=note,
        id="table-table4",
    )


def failures_table(data: ReportData) -> Table:
    """Runs that are not OK, by planner, status and message."""
    bad = data.runs[data.runs["status"] != OK_STATUS]
    rows = []
    for (label, status, message), group in bad.groupby(["label", "status", "message"], sort=False):
        text = str(message) or DASH
        if len(text) > MESSAGE_CHARS:
            text = text[: MESSAGE_CHARS - 1] + "…"
        trials = sorted(set(group["trial"]))
        shown = ", ".join(trials[:5]) + (f" (+{len(trials) - 5})" if len(trials) > 5 else "")
        rows.append((str(label), str(status), str(len(group)), shown, text))
    return Table(
        title="Failures by status",
        columns=("planner", "status", "runs", "trials", "message"),
        rows=tuple(rows),
        note="" if rows else "Every run is OK.",
        id="table-failures",
    )


def absent_ratio_counts(data: ReportData) -> list[tuple[str, str, str, int, str]]:
    """Why jerk-cost ratios are absent: per (label, ratio, status), the number of runs and the
    reason of the first (``info.jerk_cost_optimum``, written by :mod:`trajbench.optimum`).

    Returns:
        (label, ratio, status, runs, reason) rows, in the order of the runs.
    """
    counts: dict[tuple[str, str, str], list[str]] = {}
    for label, info in zip(data.runs["label"], data.runs["info"], strict=True):
        for ratio, entry in (info.get(OPTIMUM_INFO) or {}).items():
            if isinstance(entry, Mapping) and entry.get("status") != "ok":
                key = (str(label), str(ratio), str(entry.get("status")))
                counts.setdefault(key, []).append(str(entry.get("reason") or ""))
    return [(*key, len(reasons), reasons[0]) for key, reasons in counts.items()]


def absent_ratios_table(data: ReportData) -> Table:
    """The jerk-cost ratios that could not be computed, by planner, ratio and status, with why."""
    rows = []
    for label, ratio, status, n, reason in absent_ratio_counts(data):
        text = reason or DASH
        if len(text) > MESSAGE_CHARS:
            text = text[: MESSAGE_CHARS - 1] + "…"
        rows.append((label, ratio, status, str(n), text))
    return Table(
        title="Jerk-cost ratios not computed",
        columns=("planner", "ratio", "status", "runs", "why (the first run's)"),
        rows=tuple(rows),
        note="The eq. 14 optimum at a plan's own passage times has no solution (infeasible) or "
        "its solver failed: those runs have no ratio row, and their means are over the others."
        if rows
        else "Every run with a jerk cost has both ratios.",
        id="table-absent-ratios",
    )


def excluded_table(run_set: RunSet, table_id: str = "table-excluded") -> Table:
    """Every run left out of a run set, with the reason."""
    rows = tuple((e.label, e.trial, str(e.seed), e.status, e.reason) for e in run_set.excluded)
    return Table(
        title=f"Runs excluded from the comparison ({run_set.source}): {len(rows)}",
        columns=("planner", "trial", "seed", "status", "why"),
        rows=rows,
        note=run_set.describe() if rows else "No run is excluded.",
        id=table_id,
    )


def _exec_rows(run_set: RunSet, names: Sequence[str], units: str) -> tuple[tuple[str, ...], ...]:
    rows = []
    for label in run_set.labels:
        for name in names:
            joints = (*JOINTS, "all")
            if name not in CATALOGUE or all(run_set.series(label, name, j).empty for j in joints):
                continue
            cells = [label, labelled(name, units)]
            cells += [value_cell(run_set, label, name, j, units) for j in joints]
            rows.append(tuple(cells))
    return tuple(rows)


def drive_note(run_set: RunSet) -> str:
    """One sentence on the drive settings the run set's executions were replayed with: the shared
    values, or which settings differ between runs (empty when none were recorded)."""
    values = run_set.values
    if values.empty:
        return ""
    names = sorted({str(k[1]) for k in values.index if str(k[1]).startswith(ROW_PREFIX)})
    if not names:
        return ""
    shared: dict[str, float] = {}
    differ = []
    for name in names:
        v = values[values.index.get_level_values("metric") == name].to_numpy(float)
        if np.ptp(v) <= 1e-12 * max(1.0, float(np.abs(v).max())):
            shared[name] = float(v[0])
        else:
            spec = CATALOGUE[name]
            unit = "" if spec.unit == "1" else f" {spec.unit}"
            differ.append(f"{spec.label.removeprefix('drive: ')} {v.min():g}..{v.max():g}{unit}")
    if differ:
        return (
            "Warning: the executions were replayed with different drive settings ("
            + "; ".join(differ)
            + "), so the planners' executed metrics are not comparable."
        )
    settings = settings_of_rows(shared)
    if settings is None:
        return ""
    default = " (the model's default)" if settings.is_default else ""
    return f"Drive of every execution{default}: {settings.describe()}."


def execution_tables(exec_sets: Mapping[str, RunSet], units: str = DEFAULT_UNITS) -> list[Table]:
    """Executed motion per source (``mujoco``, ``link``): the tracking error per joint, then every
    other metric, mean ± SD over the source's run set."""
    tables = []
    columns = ("planner", "metric", "J1", "J2", "J3", "J4", "all")
    for source, run_set in exec_sets.items():
        names = sorted({str(k[1]) for k in run_set.values.index})
        names = [n for n in names if not n.startswith(ROW_PREFIX)]
        note = f"Mean ± SD over the trials of this source's run set. {_set_note(run_set)}"
        if drive_note(run_set):
            note += f" {drive_note(run_set)}"
        tables.append(
            Table(
                title=f"Executed tracking error ({source})",
                columns=columns,
                rows=_exec_rows(run_set, [m for m in EXEC_TRACKING_METRICS if m in names], units),
                note=note + " The error is the executed minus the planned joint angle.",
                id=f"table-exec-tracking-{source}",
            )
        )
        tables.append(
            Table(
                title=f"Executed motion ({source})",
                columns=columns,
                rows=_exec_rows(
                    run_set, [m for m in names if m not in EXEC_TRACKING_METRICS], units
                ),
                note=note + " Equations: docs/validation.md, docs/link.md.",
                id=f"table-exec-{source}",
            )
        )
    # a source that replays the plan itself (myoarm) has no tracking error: no empty table
    return [t for t in tables if t.rows or not t.id.startswith("table-exec-tracking-")]


def key_value_table(title: str, items: Sequence[tuple[str, str]], table_id: str) -> Table:
    """A two-column table of names and values."""
    return Table(title, ("item", "value"), tuple(items), id=table_id)
