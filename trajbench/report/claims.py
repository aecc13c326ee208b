"""The claims check: the paper's three headline reductions, under each reading of its Tables 2/3,
beside what this run measured.

The paper (section 4) compares the SDs of its learned trajectory and of a fifth-order polynomial
without saying what motion they are SDs of (``docs/paper_notes.md``). Each claim is therefore
checked under three readings (:data:`READINGS`), each on its own run set
(:func:`trajbench.report.runset.build_run_set` of the reading's source):

- **R1**, the planned trajectory: ``std_q``, ``std_qd``, ``std_qdd``, ``std_jerk`` (source
  ``plan``);
- **R2**, the executed motion: the same SDs of the motion executed on the MuJoCo pneumatic model
  (``exec_std_*``, source ``mujoco``) or over the robot link (source ``link``);
- **R3**, the executed tracking error e = q_exec - q_plan and its derivatives
  (``exec_err_std_*``, the same sources).

Per claim and reading the measured value is the mean over the trials of each trial's mean over
J1..J4 of ``ppo``'s % change against ``quintic`` (paired per trial), with its bootstrap interval.
A reduction claim is *held* when the whole interval lies at or below the paper's figure, *not
held* when the whole interval lies above it, *undecided* when the interval contains it, and *not
measured* without a common trial (or without the reading's source). Each claim is checked
against the text's figure and against the one its own Tables 2/3 give (they differ for the jerk:
-70.65 % against -72.3 %). Beside it: ``ppo`` against its own reference (what the learning
adds), and ``ppo`` against every variant of the quintic baseline that ran (the paper does not
state the rule).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from trajbench.errors import InputError
from trajbench.metrics.catalogue import CATALOGUE, KINEMATIC_SOURCES
from trajbench.planners.ppo.settings import PPOSettings
from trajbench.report.data import BASELINE_PLANNER, JOINTS, PAPER_PLANNER
from trajbench.report.paper import (
    HEADLINE_CLAIMS,
    HEADLINE_SOURCE,
    TABLE_23_DECIMALS,
    TABLE_METRICS,
    HeadlineClaim,
    printed,
)
from trajbench.report.runset import PLAN_SOURCE, PairedComparison, RunSet, paired_comparison
from trajbench.report.stats import CONFIDENCE, ChangeSummary
from trajbench.report.tables import (
    DASH,
    Table,
    drive_note,
    fmt,
    fmt_pct,
    interval_cell,
    paper_pct,
    trials_cell,
)

HELD = "held"
NOT_HELD = "not held"
UNDECIDED = "undecided"
NOT_MEASURED = "not measured"
NO_INTERVAL = "no interval (1 trial)"
NO_CLAIM = "no claim"

REDUCTION = "fall"
INCREASE = "rise"
NO_CLEAR_CHANGE = "no clear change"

LEARNING_REFERENCE = "spline"
"""The reference the reconstructed ``ppo`` corrects (Q_ref, the clamped cubic spline): ``ppo``
against it is what the learning itself adds."""

REST_END_REFERENCE = "quintic-c4"
"""The planner whose plan is the printed method's reference (eq. 14: the quintic spline through
the keypoints at rest at both ends, the same curve as ``quintic-c4``)."""


def learning_reference(runs_settings: Iterable[object]) -> str:
    """The planner whose plan ``ppo`` corrected, from the typed settings of its runs:
    :data:`REST_END_REFERENCE` when every run had eq. 14's rest ends, else
    :data:`LEARNING_REFERENCE`."""
    rest = [isinstance(s, PPOSettings) and s.rest_ends for s in runs_settings]
    return REST_END_REFERENCE if rest and all(rest) else LEARNING_REFERENCE


BASELINE_RULES: tuple[str, ...] = (BASELINE_PLANNER, "quintic-rest", "quintic-c4")
"""The variants of the paper's fifth-order polynomial baseline (``docs/planners.md``): the slope
heuristic, at rest at every keypoint, and the C4 quintic spline (minimum-jerk interpolant)."""

EXECUTED_SOURCES: tuple[str, ...] = ("mujoco", "link", "mujoco-servo")
"""Executed sources in the order the claims check shows them (others follow, sorted)."""


@dataclass(frozen=True)
class Reading:
    """One reading of what the SDs of the paper's Tables 2/3 are SDs of.

    Attributes:
        key: ``R1``, ``R2`` or ``R3``.
        title: what is measured, in words.
        prefix: the prefix that turns a plan metric into this reading's (``exec_err_``).
        executed: True when the reading needs an executed motion (sources other than ``plan``).
    """

    key: str
    title: str
    prefix: str
    executed: bool

    def metric(self, plan_metric: str) -> str:
        """This reading's metric for a Table 2/3 column (``std_q`` -> ``exec_err_std_q``)."""
        return self.prefix + plan_metric


READINGS: tuple[Reading, ...] = (
    Reading("R1", "planned trajectory", "", False),
    Reading("R2", "executed motion", "exec_", True),
    Reading("R3", "executed tracking error (executed - planned)", "exec_err_", True),
)
"""The three readings of Tables 2/3, in order."""


@dataclass(frozen=True)
class ReadingSet:
    """A reading on one source, with the run set it is measured on.

    Attributes:
        reading: the reading.
        source: ``plan``, ``mujoco``, ``link``, ...
        run_set: the run set of that source (None: the source has no stored metric).
    """

    reading: Reading
    source: str
    run_set: RunSet | None

    @property
    def label(self) -> str:
        """``R2 (mujoco)``."""
        return f"{self.reading.key} ({self.source})"


def reading_sets(plan: RunSet, executed: Mapping[str, RunSet]) -> list[ReadingSet]:
    """Every reading on every source it applies to: R1 on ``plan``; R2 and R3 on each executed
    source (``mujoco`` when none was stored, with no run set: not measured)."""
    sources = [s for s in EXECUTED_SOURCES if s in executed]
    sources += sorted(s for s in executed if s not in (*EXECUTED_SOURCES, *KINEMATIC_SOURCES))
    out = [ReadingSet(READINGS[0], PLAN_SOURCE, plan)]
    for reading in READINGS[1:]:
        if not sources:
            out.append(ReadingSet(reading, EXECUTED_SOURCES[0], None))
        out += [ReadingSet(reading, s, executed[s]) for s in sources]
    return out


@dataclass(frozen=True)
class ClaimResult:
    """One headline claim under one reading, and what this run measured.

    Attributes:
        claim: the paper's claim.
        reading: the reading and its source.
        metric: the metric read (``exec_err_std_jerk``).
        ours_ppo: ``ppo``'s mean over the run set's trials per joint (SI units), shape (4,).
        ours_baseline: ``quintic``'s, shape (4,).
        change: ``ppo`` against ``quintic``, paired per trial (None: not measured).
        learning: ``ppo`` against its own reference, paired (None: no runs of the reference).
        learning_reference: the planner of that reference (``spline`` or ``quintic-c4``).
        rules: per variant of the quintic baseline that ran, ``ppo`` against it.
        verdict: against the text's figure.
        verdict_tables: against the figure of the printed Tables 2/3.
        family: an executed reading on ``mujoco``: the verdict against the text's figure on
            each plant of the stored plant family, in plant order (empty: no family).
    """

    claim: HeadlineClaim
    reading: ReadingSet
    metric: str
    ours_ppo: np.ndarray
    ours_baseline: np.ndarray
    change: PairedComparison | None
    learning: PairedComparison | None
    learning_reference: str
    rules: tuple[tuple[str, PairedComparison], ...]
    verdict: str
    verdict_tables: str
    family: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in ("ours_ppo", "ours_baseline"):
            arr = np.asarray(getattr(self, name), dtype=float).copy()
            if arr.shape != (len(JOINTS),):
                raise InputError(f"{name} must have shape (4,), got {arr.shape}", field=name)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def is_claim(self) -> bool:
        """False for a row of Tables 2/3 the text states no figure of (acceleration SD)."""
        return bool(np.isfinite(self.claim.change_pct))

    @property
    def mean(self) -> ChangeSummary | None:
        """The mean-of-joints summary of ``ppo`` vs ``quintic`` (None: not measured)."""
        return self.change.mean if self.change is not None else None

    @property
    def per_joint_pct(self) -> np.ndarray:
        """Measured mean % change of J1..J4, shape (4,) (NaN where not measured)."""
        if self.change is None:
            return np.full(len(JOINTS), np.nan)
        return np.array([s.mean for s in self.change.joints])

    @property
    def mean_pct(self) -> float:
        """The mean over the trials of each trial's mean % change over the joints (NaN: none)."""
        return self.mean.mean if self.mean is not None else float("nan")

    @property
    def ci(self) -> tuple[float, float]:
        """The bootstrap interval of :attr:`mean_pct` [%]."""
        return self.mean.ci if self.mean is not None else (float("nan"), float("nan"))

    @property
    def n_trials(self) -> int:
        """The paired trials with every joint defined."""
        return self.mean.n if self.mean is not None else 0

    @property
    def direction(self) -> str:
        """``fall`` when the interval lies below 0, ``rise`` above, else ``no clear change``
        (``not measured`` without an interval)."""
        return direction(self.ci, self.n_trials)

    @property
    def family_agreement(self) -> str:
        """On how many plants of the family each verdict came out: ``not held on 8 of 8
        plants``, ``held on 2, undecided on 6 of 8 plants`` (empty: no family)."""
        if not self.family:
            return ""
        counts = {v: self.family.count(v) for v in dict.fromkeys(self.family)}
        parts = ", ".join(f"{v} on {n}" for v, n in counts.items())
        same = " (as on the preset)" if set(self.family) == {self.verdict} else ""
        return f"{parts} of {len(self.family)} plants{same}"

    @property
    def reproduced(self) -> bool:
        """True when this run shows the paper's direction and size: a fall whose interval
        reaches the text's figure (held or undecided)."""
        return self.direction == REDUCTION and self.verdict in (HELD, UNDECIDED)


def verdict(ci: tuple[float, float], paper_pct: float, n_trials: int | None = None) -> str:
    """The verdict on a reduction claim from the interval of the measured change.

    Args:
        ci: the bootstrap interval (low, high) of the measured mean % change (NaN: not
            measured).
        paper_pct: the paper's % change (negative for a reduction; NaN: the paper states
            none).
        n_trials: the paired trials (1: measured, but no interval).

    Returns:
        ``held`` when ``high <= paper``, ``not held`` when ``low > paper``, ``undecided`` when
        the interval contains the paper's figure, ``no interval (1 trial)`` with one trial,
        ``not measured`` without an interval, ``no claim`` without a figure of the paper.
    """
    if not np.isfinite(paper_pct):
        return NO_CLAIM
    low, high = ci
    if not (np.isfinite(low) and np.isfinite(high)):
        return NO_INTERVAL if n_trials == 1 else NOT_MEASURED
    if high <= paper_pct:
        return HELD
    if low > paper_pct:
        return NOT_HELD
    return UNDECIDED


def direction(ci: tuple[float, float], n_trials: int | None = None) -> str:
    """``fall`` (interval below 0), ``rise`` (above 0), ``no clear change`` (across), ``no
    interval (1 trial)``, or ``not measured`` (no interval)."""
    low, high = ci
    if not (np.isfinite(low) and np.isfinite(high)):
        return NO_INTERVAL if n_trials == 1 else NOT_MEASURED
    if high < 0:
        return REDUCTION
    if low > 0:
        return INCREASE
    return NO_CLEAR_CHANGE


def _means(run_set: RunSet | None, label: str, metric: str) -> np.ndarray:
    if run_set is None:
        return np.full(len(JOINTS), np.nan)
    return np.array([run_set.stats(label, metric, j)[0] for j in JOINTS])


def _compare(run_set: RunSet | None, metric: str, baseline: str) -> PairedComparison | None:
    if run_set is None or not {PAPER_PLANNER, baseline} <= set(run_set.labels):
        return None
    c = paired_comparison(run_set, PAPER_PLANNER, metric, baseline=baseline)
    return c if c.mean is not None and c.mean.n else None


ACCELERATION_ROW = HeadlineClaim("std_qdd", "acceleration SD", float("nan"))
"""Tables 2/3's acceleration rows, which the text states no reduction of: shown beside the
claims per joint (so that the printed tables appear in full), with no verdict."""


TABLE_ROWS: tuple[HeadlineClaim, ...] = (*HEADLINE_CLAIMS, ACCELERATION_ROW)
"""Every row of Tables 2/3: the headline claims and the acceleration row."""


def check_claims(
    plan: RunSet,
    executed: Mapping[str, RunSet] | None = None,
    reference: str = LEARNING_REFERENCE,
    rows: Sequence[HeadlineClaim] = HEADLINE_CLAIMS,
    family: Sequence[RunSet] = (),
) -> list[ClaimResult]:
    """Every headline claim under every reading (R1 on the plan, R2 and R3 on each executed
    source), reading by reading.

    Args:
        plan: the planned motion's run set.
        executed: per executed source (``mujoco``, ``link``), its run set.
        reference: the planner whose plan ``ppo`` corrected (:func:`learning_reference`).
        rows: the claims checked; :data:`TABLE_ROWS` adds the acceleration row, measured
            without a verdict (``ClaimResult.is_claim`` tells them apart).
        family: the run sets of a plant family's replays (``mujoco-plant-k``), in plant order;
            each ``mujoco`` verdict is also given on every plant.
    """
    results = []
    for rs in reading_sets(plan, executed or {}):
        for claim in rows:
            metric = rs.reading.metric(claim.metric)
            change = _compare(rs.run_set, metric, BASELINE_PLANNER)
            ci = change.mean.ci if change is not None and change.mean else (np.nan, np.nan)
            n = change.mean.n if change is not None and change.mean else 0
            rules = tuple(
                (rule, c)
                for rule in (BASELINE_RULES if np.isfinite(claim.change_pct) else ())
                if (c := _compare(rs.run_set, metric, rule)) is not None
            )
            results.append(
                ClaimResult(
                    claim=claim,
                    reading=rs,
                    metric=metric,
                    ours_ppo=_means(rs.run_set, PAPER_PLANNER, metric),
                    ours_baseline=_means(rs.run_set, BASELINE_PLANNER, metric),
                    change=change,
                    learning=_compare(rs.run_set, metric, reference),
                    learning_reference=reference,
                    rules=rules,
                    verdict=verdict(ci, claim.change_pct, n),
                    verdict_tables=verdict(ci, claim.tables_pct, n)
                    if np.isfinite(claim.change_pct)
                    else NO_CLAIM,
                    family=_family_verdicts(rs, family, metric, claim.change_pct)
                    if np.isfinite(claim.change_pct)
                    else (),
                )
            )
    return results


def _family_verdicts(
    rs: ReadingSet, family: Sequence[RunSet], metric: str, paper_pct: float
) -> tuple[str, ...]:
    """The verdict against ``paper_pct`` on each plant (an executed reading on ``mujoco``)."""
    if not rs.reading.executed or rs.source != EXECUTED_SOURCES[0]:
        return ()
    out = []
    for run_set in family:
        c = _compare(run_set, metric, BASELINE_PLANNER)
        out.append(
            verdict(c.mean.ci, paper_pct, c.mean.n) if c is not None and c.mean else NOT_MEASURED
        )
    return tuple(out)


def _mean_cell(s: ChangeSummary | None, *, with_sd: bool = True) -> str:
    if s is None or not s.n:
        return DASH
    text = fmt_pct(s.mean)
    return f"{text} ± {fmt(s.sd)}" if with_sd and np.isfinite(s.sd) else text


def change_cell(c: PairedComparison | None) -> str:
    """``-66.0% [-66.9, -65.3]`` of a comparison's mean of joints."""
    if c is None or c.mean is None:
        return DASH
    return f"{fmt_pct(c.mean.mean)} {interval_cell(c.mean)}"


def _why_not_measured(rs: ReadingSet, metric: str) -> str:
    if rs.run_set is None:
        return f"no {rs.source} metrics stored (trajbench validate)"
    missing = [p for p in (PAPER_PLANNER, BASELINE_PLANNER) if p not in rs.run_set.labels]
    if missing:
        return f"no runs of {' or '.join(missing)} in the comparison"
    if all(rs.run_set.series(PAPER_PLANNER, metric, j).empty for j in JOINTS):
        return f"no {metric} values stored for {PAPER_PLANNER}"
    return "no common trial"


def _caveated(text: str, caveat: str) -> str:
    return f"{text} [{caveat}]" if caveat else text


def claims_table(results: Sequence[ClaimResult], caveat: str = "") -> Table:
    """The claims check as one table: a row per reading and claim (the acceleration rows,
    which the text claims nothing of, are in the per-joint tables only).

    Args:
        results: :func:`check_claims`'s.
        caveat: what every verdict must be read with (synthetic data, a non-paper training
            profile), set beside each verdict; empty: none.
    """
    unstored = sorted({r.reading.label for r in results if r.reading.run_set is None})
    results = [r for r in results if r.is_claim and r.reading.run_set is not None]
    reference = results[0].learning_reference if results else LEARNING_REFERENCE
    family = max((len(r.family) for r in results), default=0)
    rows = []
    for r in results:
        v, vt = r.verdict, r.verdict_tables
        if v == NOT_MEASURED:
            v = f"{NOT_MEASURED}: {_why_not_measured(r.reading, r.metric)}"
        else:
            v, vt = _caveated(v, caveat), _caveated(vt, caveat)
        rows.append(
            (
                r.reading.label,
                r.claim.quantity,
                paper_pct(r.claim.change_pct),
                fmt_pct(r.claim.tables_pct),
                _mean_cell(r.mean),
                interval_cell(r.mean),
                trials_cell(r.mean),
                r.direction,
                change_cell(r.learning),
                vt,
                v,
                *((r.family_agreement or DASH,) if family else ()),
            )
        )
    note = (
        f"Paper: {HEADLINE_SOURCE}. Readings of Tables 2/3: "
        + "; ".join(f"{rd.key}, the SDs of the {rd.title}" for rd in READINGS)
        + f". Measured: {PAPER_PLANNER} vs {BASELINE_PLANNER} on the trials of the reading's run"
        " set, paired per trial: the mean over the trials of each trial's mean % change over the"
        f" four joints ± its SD over the trials, with its {CONFIDENCE:.0%} subject-clustered"
        " bootstrap interval (subjects resampled, then trials within them; docs/report.md)."
        " Held: the whole interval at or below the paper's figure; not held: the whole interval"
        " above it; undecided: the interval contains it. Direction: the interval below 0 (fall),"
        " above 0 (rise) or across it. Learning: what the learning adds,"
        f" {PAPER_PLANNER} against its own reference {reference} under the same"
        " reading. Values per joint: the tables below."
    )
    if family:
        note += (
            f" Across the plants: the verdict (text) of each executed reading on mujoco, replayed"
            f" again on each of {family} plausible plants drawn around its drive (valve lag and"
            " dead time, loop bandwidth, feed-forward share, arm mass, sensor noise;"
            " docs/validation.md)."
        )
    if unstored:
        note += (
            f" Not measured, so not listed: {', '.join(unstored)} (no executed motion stored;"
            " trajbench validate)."
        )
    return Table(
        title="Claims check: the paper's headline reductions under each reading",
        columns=(
            "reading",
            "claim",
            "paper, text [%]",
            "paper, Tables 2/3 [%]",
            f"{PAPER_PLANNER} vs {BASELINE_PLANNER}, mean of joints ± SD [%]",
            f"{CONFIDENCE:.0%} interval [%]",
            "trials (subjects)",
            "direction",
            f"learning: {PAPER_PLANNER} vs {reference} [%] [interval]",
            "verdict (Tables 2/3)",
            "verdict (text)",
            *((f"verdict (text) across {family} plants",) if family else ()),
        ),
        rows=tuple(rows),
        note=note,
        id="table-claims",
        row_classes=tuple(r.verdict.replace(" ", "-") for r in results),
    )


def rules_table(results: Sequence[ClaimResult], caveat: str = "") -> Table:
    """Each claim against every variant of the quintic baseline that ran (columns), per
    reading; ``caveat`` as in :func:`claims_table`."""
    results = [r for r in results if r.is_claim and r.reading.run_set is not None]
    rules = [b for b in BASELINE_RULES if any(b == name for r in results for name, _ in r.rules)]
    rows = []
    for r in results:
        by_rule = dict(r.rules)
        cells = []
        for rule in rules:
            c = by_rule.get(rule)
            if c is None or c.mean is None:
                cells.append(DASH)
                continue
            said = verdict(c.mean.ci, r.claim.change_pct, c.mean.n)
            cells.append(f"{change_cell(c)} {_caveated(said, caveat)}")
        rows.append((r.reading.label, r.claim.quantity, paper_pct(r.claim.change_pct), *cells))
    note = (
        "The paper does not say how its fifth-order polynomial sets the velocities and"
        " accelerations at the interior keypoints. Per variant that ran (docs/planners.md):"
        f" {PAPER_PLANNER}'s paired change against it, mean of joints [%] with its"
        f" {CONFIDENCE:.0%} interval, and the verdict against the text's figure."
        if rules
        else "No variant of the quintic baseline ran together with ppo."
    )
    return Table(
        title="How each claim's size depends on the quintic baseline's rule",
        columns=("reading", "claim", "paper, text [%]", *(f"vs {rule}" for rule in rules)),
        rows=tuple(rows),
        note=note,
        id="table-claims-rules",
    )


def _printed(value: float) -> str:
    return printed(value, TABLE_23_DECIMALS)


def _si_unit(metric: str) -> str:
    return CATALOGUE[metric].unit


def detail_tables(results: Sequence[ClaimResult]) -> list[Table]:
    """Per reading and source, the claims per joint: the paper's Tables 2/3 values and changes
    beside this run's means and paired changes, all in SI units (rad) as the paper prints them."""
    tables = []
    by_reading: dict[str, list[ClaimResult]] = {}
    for r in results:
        if r.reading.run_set is not None:  # no executed motion stored: nothing to show
            by_reading.setdefault(r.reading.label, []).append(r)
    for label, rows_of in by_reading.items():
        rows_of.sort(key=lambda r: TABLE_METRICS.index(r.claim.metric))
        rs = rows_of[0].reading
        rows: list[tuple[str, ...]] = []
        for r in rows_of:
            unit = _si_unit(r.claim.metric)
            q = r.claim.quantity
            paper_change = r.claim.paper_ppo / r.claim.paper_quintic * 100.0 - 100.0
            text = paper_pct(r.claim.change_pct) if r.is_claim else "not stated"
            rows += [
                (q, f"paper, ppo (Table 2) [{unit}]", *(_printed(v) for v in r.claim.paper_ppo),
                 DASH),
                (q, f"paper, quintic (Table 3) [{unit}]",
                 *(_printed(v) for v in r.claim.paper_quintic), DASH),
                (q, "paper, change [%]", *(fmt_pct(v) for v in paper_change),
                 f"{fmt_pct(r.claim.tables_pct)} (Tables 2/3); {text} (text)"),
                (q, f"ours, {PAPER_PLANNER} [{unit}]", *(fmt(v) for v in r.ours_ppo), DASH),
                (q, f"ours, {BASELINE_PLANNER} [{unit}]", *(fmt(v) for v in r.ours_baseline),
                 DASH),
                (q, "ours, paired change ± SD [%]",
                 *(_mean_cell(s) for s in (r.change.joints if r.change else [None] * 4)),
                 f"{_mean_cell(r.mean)} {interval_cell(r.mean)}, n = {trials_cell(r.mean)}"),
            ]  # fmt: skip
        what = rs.reading.title
        note = (
            f"{rs.reading.key}: the SDs of the {what}"
            + (f" ({rs.source})" if rs.reading.executed else "")
            + f", metric {rows_of[0].metric} and its kin: the rows of Tables 2/3 in full (angle,"
            " velocity, acceleration, jerk; the text claims no acceleration figure); SI units as"
            " in the paper. Ours: the"
            " mean over the trials of the run set (a trial's value is the mean over its seeds);"
            " paired change: per trial 100 (x - b) / b, mean ± SD over the trials; last column"
            f" the mean of joints with its {CONFIDENCE:.0%} subject-clustered bootstrap interval."
        )
        if rs.run_set is not None:
            note += f" {rs.run_set.describe()}"
            if rs.reading.executed and drive_note(rs.run_set):
                note += f" {drive_note(rs.run_set)}"
        else:
            note += f" Not measured: {_why_not_measured(rs, rows_of[0].metric)}."
        tables.append(
            Table(
                title=f"Claims per joint, {label}: {what}",
                columns=("claim", "row", "J1", "J2", "J3", "J4", "mean of joints"),
                rows=tuple(rows),
                note=note,
                id=f"table-claims-{rs.reading.key.lower()}-{rs.source}",
            )
        )
    return tables


def reproduction_summary(results: Sequence[ClaimResult], caveat: str = "") -> str:
    """Which reading, if any, reproduces the paper's direction and size, in one paragraph.

    A claim is reproduced under a reading when its interval lies below 0 and reaches the text's
    figure (held or undecided). The closest reading is the measured one whose changes lie, on
    average over the claims, nearest the text's figures (in percentage points). ``caveat``
    (synthetic data, a non-paper profile) opens the paragraph.
    """
    by_reading: dict[str, list[ClaimResult]] = {}
    for r in results:
        if r.is_claim:
            by_reading.setdefault(r.reading.label, []).append(r)
    parts = []
    distance: dict[str, float] = {}
    full: list[str] = []
    single: list[str] = []
    for label, rows in by_reading.items():
        measured = [r for r in rows if r.verdict not in (NOT_MEASURED, NO_INTERVAL)]
        if not measured:
            if any(r.verdict == NO_INTERVAL for r in rows):
                single.append(label)
                parts.append(f"{label}: {NO_INTERVAL}, no verdict")
            else:
                parts.append(f"{label}: not measured")
            continue
        n_ok = sum(r.reproduced for r in measured)
        if n_ok == len(HEADLINE_CLAIMS):
            full.append(label)
        distance[label] = float(np.mean([abs(r.mean_pct - r.claim.change_pct) for r in measured]))
        each = ", ".join(
            f"{r.claim.quantity} {fmt_pct(r.mean_pct)} ({r.direction}, {r.verdict})"
            for r in measured
        )
        parts.append(f"{label}: {n_ok} of {len(measured)} ({each})")
    lead = f"[{caveat}] " if caveat else ""
    if not distance:
        if single:
            return (
                f"{lead}Measured on one common trial only ({', '.join(single)}): a change but"
                " no interval, so no verdict; the per-joint tables below show the values."
            )
        return f"{lead}No reading could be measured: no ppo and quintic runs on a common trial."
    closest = min(distance, key=lambda k: distance[k])
    if full:
        head = f"Reproduced in direction and size (all three claims): {', '.join(full)}."
    else:
        head = "No reading reproduces all three claims in direction and size."
    return (
        f"{lead}{head} Claims reproduced (a fall whose interval reaches the text's figure) per"
        f" reading: {'; '.join(parts)}. Closest to the paper: {closest}, on average"
        f" {distance[closest]:.1f} percentage points from the text's figures."
    )
