"""The report's figures, like the paper's but across the trials of the run set, drawn with the
public plotting API (:mod:`trajbench.plot`) from the results database alone.

- ``fig-sd``: the Table 2/3 standard deviations as bars per joint and planner;
- ``fig-change``: each planner's paired % change against the baseline with its interval;
- ``fig-angles``, ``fig-velocity``, ``fig-acceleration``, ``fig-jerk`` (paper Figs. 9-11):
  mean ± SD over the trials on normalised time, per planner and joint, with the recorded motion
  and (angles) the keypoints; a planner whose plans last another time than the human's
  (``toppra``'s retimed plans) is drawn in a row of its own;
- ``fig-subject-SUBJECT``: the same four quantities for one subject's trials;
- ``fig-tracking-SOURCE`` (Figs. 14/15): the executed tracking error, per planner and joint;
- ``fig-reward`` (Fig. 8): PPO episode-reward curves, when stored;
- ``fig-render``: the MuJoCo render(s) found in the results folder.

Every figure is drawn once: its layout is computed while its SVG is rendered (the SVG the HTML
embeds and the file ``figures/ID.svg``), then fixed, so that a PDF or PNG file asked for
(``--formats``) is rendered from the same figure without laying it out again.
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray

from trajbench.metrics.catalogue import CATALOGUE, MYO_GROUP_NAMES, QUANTITIES
from trajbench.plot import (
    Band,
    BandRow,
    KeypointBand,
    Multiples,
    ProgressPanel,
    TrialPoints,
    band,
    band_grid,
    band_multiples,
    derivative,
    fix_layout,
    image,
    paired_changes,
    progress_bands,
    render,
    resample,
    reward_curves,
    significance_mark,
    trial_points,
)
from trajbench.plot.bands import N_POINTS
from trajbench.plot.figures import OFFSCALE
from trajbench.report.data import JOINTS, ReportData
from trajbench.report.formats import DEFAULT_FORMATS
from trajbench.report.runset import MEAN_OF_JOINTS, RunSet
from trajbench.report.tables import SD_METRICS, Comparisons
from trajbench.store import ResultsStore
from trajbench.types import MIN_SAMPLES

MAX_RENDERS = 4
"""Most MuJoCo render images embedded."""

RENDER_GLOB = "render*.png"
"""File names of MuJoCo renders in the results folder (searched down to RENDER_DEPTH)."""

RENDER_DEPTH = 3
"""How many folder levels below the results folder renders are looked for."""

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

TRACKING_SERIES = "tracking_error"
"""Series name of an executed run's per-joint tracking error [rad]."""

RETIMED_TOLERANCE = 0.02
"""A planner whose plans last more than 2 % longer or shorter than the human's motion, on
average over the run set, is drawn in a row of its own."""

EMBEDDED_FORMAT = "svg"
"""The format of a drawn figure in the HTML (a render is embedded as the PNG it is)."""

MIME_TYPES: dict[str, str] = {"svg": "image/svg+xml", "png": "image/png"}
"""Media type of an embedded image, per format."""

SUBJECT_GROUP = "subject"
"""The group of the per-subject figures (shown folded in the HTML)."""

RECORDED_LABEL = "recorded (original)"

MOTION_FIGURES: tuple[tuple[str, str, str, bool], ...] = (
    ("fig-angles", "q", "Joint angles with the keypoints (paper Fig. 9)", True),
    ("fig-velocity", "qd", "Joint velocity against the original motion (paper Fig. 10)", True),
    ("fig-acceleration", "qdd", "Joint acceleration against the original motion (paper Fig. 11)",
     True),
    ("fig-jerk", "qddd", "Joint jerk", False),
)  # fmt: skip
"""The pooled motion figures: id, quantity, title, whether the recorded motion is drawn (its
finite-difference jerk is mostly measurement noise, so the jerk figure leaves it out)."""


@dataclass(frozen=True)
class FigureImage:
    """A drawn figure.

    Attributes:
        id: HTML id (``fig-angles``), also the stem of its files.
        title: heading.
        caption: what it shows.
        image: the bytes the HTML embeds: the SVG of a drawn figure, a render's PNG.
        image_format: their format (``svg`` or ``png``).
        figure: the drawn figure (its layout fixed), for its other files; None for an image
            without one.
        group: ``""``, or :data:`SUBJECT_GROUP` for a per-subject figure.
        rendered: its files but the embedded image, already rendered per format (by a worker
            process, which keeps the figure itself: :mod:`trajbench.report.workers`); None when
            they are rendered from :attr:`figure`.
        redraw: draws the figure again, for a file in a format not :attr:`rendered` (set by
            the report's process for a worker's figure).
    """

    id: str
    title: str
    caption: str
    image: bytes
    image_format: str = EMBEDDED_FORMAT
    figure: Figure | None = field(default=None, compare=False, repr=False)
    group: str = ""
    rendered: Mapping[str, bytes] | None = field(default=None, compare=False, repr=False)
    redraw: Callable[[], Figure | None] | None = field(default=None, compare=False, repr=False)

    @property
    def mime_type(self) -> str:
        """The media type of :attr:`image` (``image/svg+xml``, ``image/png``)."""
        return MIME_TYPES[self.image_format]

    def files(self, formats: Sequence[str] = DEFAULT_FORMATS) -> dict[str, bytes]:
        """Per format asked for (``svg``, ``pdf``, ``png``), the file's bytes: the embedded
        image itself in its own format, any other rendered from the figure (whose layout is
        fixed, so it is not computed again), or as already :attr:`rendered`. Empty for an image
        without a figure."""
        if not self.has_files:
            return {}
        return {fmt: self._file(fmt) for fmt in formats}

    @property
    def has_files(self) -> bool:
        """Whether it has files (a drawn figure; not an image without one)."""
        return self.figure is not None or self.rendered is not None

    def _file(self, fmt: str) -> bytes:
        if fmt == self.image_format:
            return self.image
        figure = self.figure
        if figure is None:
            if fmt in (self.rendered or {}) or self.redraw is None:
                return (self.rendered or {})[fmt]
            figure = self.redraw()
            if figure is None:
                raise ValueError(f"figure {self.id!r} could not be drawn again")
        return render(figure, fmt)

    def finished(self, formats: Sequence[str]) -> FigureImage:
        """This image with every file in ``formats`` rendered and without its figure (what a
        worker process sends back)."""
        if not self.has_files:
            return self
        files = {fmt: self._file(fmt) for fmt in formats if fmt != self.image_format}
        return replace(self, figure=None, rendered=files)


@dataclass(frozen=True)
class AbsentFigure:
    """A figure the data did not allow, with the reason."""

    id: str
    title: str
    reason: str


ReportFigure = FigureImage | AbsentFigure


def drawn(fig_id: str, title: str, caption: str, fig: Figure, group: str = "") -> FigureImage:
    """A figure laid out once (:func:`~trajbench.plot.fix_layout`) and rendered to SVG; its
    other files (rendered when written) are one draw each, with the same layout."""
    svg = render(fix_layout(fig), EMBEDDED_FORMAT)
    return FigureImage(fig_id, title, caption, svg, EMBEDDED_FORMAT, fig, group)


def _units_label(quantity: str, units: str) -> tuple[str, float]:
    q = QUANTITIES[quantity]
    return q.labelled(units), q.display(units)[0]


@dataclass(frozen=True)
class Motions:
    """The motions of the run set's trials, on normalised time.

    Attributes:
        curves: per (label, quantity), per trial, the curve (mean over the trial's seeds),
            shape (P, 4) in SI units.
        durations: per label, per trial, the plan's duration [s].
        recorded: per quantity, per trial, the recorded motion's curve, shape (P, 4).
        trial_durations: per trial, the recorded motion's duration [s].
        keypoints: per trial, (normalised times (K,), angles (K, 4)).
        subjects: per trial, its subject.
    """

    curves: dict[tuple[str, str], dict[str, NDArray[np.float64]]]
    durations: dict[str, dict[str, float]]
    recorded: dict[str, dict[str, NDArray[np.float64]]]
    trial_durations: dict[str, float]
    keypoints: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]
    subjects: dict[str, str]

    def retimed(self, labels: Sequence[str]) -> list[str]:
        """Labels whose plans last another time than the human's (beyond the tolerance)."""
        out = []
        for label in labels:
            ratios = [
                d / self.trial_durations[t]
                for t, d in self.durations.get(label, {}).items()
                if self.trial_durations.get(t, 0) > 0
            ]
            if ratios and abs(float(np.mean(ratios)) - 1.0) > RETIMED_TOLERANCE:
                out.append(label)
        return out

    def band_of(self, label: str, quantity: str, trials: Sequence[str]) -> Band | None:
        """A label's band over some trials."""
        by_trial = self.curves.get((label, quantity), {})
        kept = [t for t in trials if t in by_trial]
        durations = [self.durations[label][t] for t in kept]
        return band([by_trial[t] for t in kept], durations, N_POINTS)

    def recorded_band(self, quantity: str, trials: Sequence[str]) -> Band | None:
        """The recorded motion's band over some trials."""
        by_trial = self.recorded.get(quantity, {})
        kept = [t for t in trials if t in by_trial]
        return band([by_trial[t] for t in kept], [self.trial_durations[t] for t in kept])

    def keypoint_band(self, trials: Sequence[str]) -> KeypointBand | None:
        """The keypoints' mean ± SD over some trials (trials with the most common K)."""
        items = [self.keypoints[t] for t in trials if t in self.keypoints]
        if not items:
            return None
        k = max({len(s) for s, _q in items}, key=[len(s) for s, _q in items].count)
        s = np.stack([s for s, _q in items if len(s) == k])
        q = np.stack([q for s, q in items if len(s) == k])
        sd = q.std(axis=0, ddof=1) if len(q) > 1 else np.zeros(q.shape[1:])
        return KeypointBand(s.mean(axis=0), q.mean(axis=0), sd)


def _curve(dt: float, q: NDArray[np.float64], quantity: str) -> NDArray[np.float64]:
    return resample(derivative(dt, q, quantity), N_POINTS)


def load_motions(store: ResultsStore, data: ReportData, run_set: RunSet) -> Motions:
    """Read every plan of the run set, the recorded motions and the keypoints."""
    curves: dict[tuple[str, str], dict[str, NDArray[np.float64]]] = {}
    durations: dict[str, dict[str, float]] = {}
    for (label, trial), run_ids in run_set.run_ids.items():
        per_seed: dict[str, list[NDArray[np.float64]]] = {}
        lengths = []
        for run_id in run_ids:
            traj = store.trajectory(run_id, "plan")
            if traj is None or len(traj[1]) < MIN_SAMPLES:
                continue
            dt, q = traj
            lengths.append(dt * (len(q) - 1))
            for quantity in QUANTITY_ORDER:
                per_seed.setdefault(quantity, []).append(_curve(dt, q, quantity))
        for quantity, items in per_seed.items():
            curves.setdefault((label, quantity), {})[trial] = np.mean(items, axis=0)
        if lengths:
            durations.setdefault(label, {})[trial] = float(np.mean(lengths))
    trials = data.trials.set_index("trial")
    recorded: dict[str, dict[str, NDArray[np.float64]]] = {}
    trial_durations: dict[str, float] = {}
    keypoints: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
    for trial in run_set.trials:
        rec = store.recorded(data.experiment_id, trial)
        if rec is not None and len(rec[1]) >= MIN_SAMPLES:
            for quantity in QUANTITY_ORDER:
                recorded.setdefault(quantity, {})[trial] = _curve(rec[0], rec[1], quantity)
        row: Any = trials.loc[trial]
        trial_durations[trial] = float(row["duration_s"])
        kp = json.loads(str(row["keypoints_json"]))
        t, q = np.asarray(kp["t"], float), np.asarray(kp["q"], float)
        if len(t) > 1 and t[-1] > 0:
            keypoints[trial] = (t / t[-1], q)
    subjects = {str(t): str(s) for t, s in zip(trials.index, trials["subject"], strict=True)}
    return Motions(curves, durations, recorded, trial_durations, keypoints, subjects)


QUANTITY_ORDER: tuple[str, ...] = ("q", "qd", "qdd", "qddd")
"""Quantities of a motion, in derivative order."""


def _rows(
    motions: Motions,
    labels: Sequence[str],
    retimed: Sequence[str],
    quantity: str,
    trials: Sequence[str],
    units: str,
    *,
    with_recorded: bool,
    title: str = "",
    draw_sd: bool = True,
) -> list[BandRow]:
    ylabel, scale = _units_label(quantity, units)
    reference = motions.recorded_band(quantity, trials) if with_recorded else None
    kp = motions.keypoint_band(trials) if quantity == "q" else None
    main = [lab for lab in labels if lab not in retimed]
    rows = []
    for group, row_title in ((main, title), (list(retimed), "retimed plans")):
        bands = {lab: b for lab in group if (b := motions.band_of(lab, quantity, trials))}
        if bands:
            rows.append(BandRow(bands, ylabel, scale, row_title, reference, RECORDED_LABEL, kp,
                                order=list(bands), draw_sd=draw_sd))  # fmt: skip
    return rows


def motion_figure(
    motions: Motions,
    run_set: RunSet,
    units: str,
    baseline: str | None,
    spec: tuple[str, str, str, bool],
) -> ReportFigure:
    """One pooled figure of :data:`MOTION_FIGURES` (``spec``: id, quantity, title, whether the
    recorded motion is drawn), as small multiples: per joint a row, per planner a panel, the
    baseline faint in each."""
    fig_id, quantity, title, with_recorded = spec
    labels = list(run_set.labels)
    retimed = motions.retimed(labels)
    trials = list(run_set.trials)
    own_row = (
        f" Plans retimed to another duration ({', '.join(retimed)}) are at the right of each"
        " row with their own scale, so that they do not flatten the others."
        if retimed
        else ""
    )
    bands = {lab: b for lab in labels if (b := motions.band_of(lab, quantity, trials))}
    if not bands:
        return AbsentFigure(fig_id, title, "no plan in the run set")
    ylabel, scale = _units_label(quantity, units)
    reference = motions.recorded_band(quantity, trials) if with_recorded else None
    kp = motions.keypoint_band(trials) if quantity == "q" else None
    recorded = "; the recorded motion's mean dashed black" if with_recorded else ""
    keypoints = "; black dots: the keypoints (mean)" if quantity == "q" else ""
    base = baseline if baseline in bands else None
    faint = f"; {base}'s mean and band drawn faintly in every other panel" if base else ""
    caption = (
        f"Small multiples: per joint (row) and planner (panel), the mean (line) ± SD (band)"
        f" over the {len(trials)} trials of the run set of the planner's plan on normalised"
        f" time t / T (heading: n trials, mean duration){faint}{recorded}{keypoints}."
        f" The panels of a row share its y scale.{own_row}"
    )
    fig = band_multiples(Multiples(bands, ylabel, scale, base, reference, RECORDED_LABEL, kp,
                                   separate=retimed))  # fmt: skip
    return drawn(fig_id, title, caption, fig)


def motion_figures(
    motions: Motions, run_set: RunSet, units: str, baseline: str | None = None
) -> list[ReportFigure]:
    """The pooled figures of angle, velocity, acceleration and jerk (paper Figs. 9-11), as
    small multiples: per joint a row, per planner a panel, the baseline faint in each."""
    return [motion_figure(motions, run_set, units, baseline, spec) for spec in MOTION_FIGURES]


def subjects_of(motions: Motions, run_set: RunSet) -> list[str]:
    """The subjects of the run set's trials, sorted."""
    return sorted({motions.subjects[t] for t in run_set.trials})


def subject_figure(
    motions: Motions, run_set: RunSet, units: str, subject: str
) -> ReportFigure | None:
    """One subject's sheet: angle, velocity, acceleration and jerk bands of its trials (None
    when no planner has a plan of them)."""
    labels = list(run_set.labels)
    retimed = motions.retimed(labels)
    keep = [lab for lab in labels if lab not in retimed]
    trials = [t for t in run_set.trials if motions.subjects[t] == subject]
    rows = []
    for _fig_id, quantity, _title, with_recorded in MOTION_FIGURES:
        rows += _rows(motions, keep, (), quantity, trials, units,
                      with_recorded=with_recorded, title=QUANTITIES[quantity].label,
                      draw_sd=False)  # fmt: skip
    if not rows:
        return None
    left_out = (
        f" Retimed plans ({', '.join(retimed)}) are in the pooled figures." if retimed else ""
    )
    title = f"Subject {subject}"
    caption = (
        f"{len(trials)} trials of {subject} in the run set: the mean over them of angle,"
        f" velocity, acceleration and jerk per planner and joint, on normalised time (means"
        f" only: the pooled figures give each planner's band); recorded motion"
        f" dashed.{left_out}"
    )
    fig = band_grid(rows)
    return drawn(f"fig-subject-{_safe(subject)}", title, caption, fig, SUBJECT_GROUP)


def subject_figures(motions: Motions, run_set: RunSet, units: str) -> list[ReportFigure]:
    """Per subject, one sheet: angle, velocity, acceleration and jerk bands of its trials."""
    sheets = [subject_figure(motions, run_set, units, s) for s in subjects_of(motions, run_set)]
    return [sheet for sheet in sheets if sheet is not None]


def _safe(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in text)


SIGNIFICANCE_NOTE = (
    "* / ** / ***: the paired test against {baseline} on the run set's trials (the"
    " subject-clustered bootstrap that gives the interval: subjects resampled, then trials within"
    " them), Holm-corrected over every comparison of the paired statistics tables, p < 0.05 /"
    " 0.01 / 0.001; no mark: not significant at 0.05."
)
"""The definition of the significance marks, in every caption that shows them."""


def _marks(comparisons: Comparisons, label: str, metric: str) -> tuple[str, ...]:
    """Per joint, the significance mark of a planner's paired test against the baseline."""
    c = comparisons.get(label, metric)
    if c is None:
        return ("",) * len(JOINTS)
    return tuple(significance_mark(c.joint(j).p_holm) for j in JOINTS)


def _per_trial(series: Sequence[ArrayLike], n: int) -> NDArray[np.float64]:
    """A points column's values: per group (joint), its values over the run set's trials,
    shape (G, n), NaN past a group's last value."""
    values = np.full((len(series), n), np.nan)
    for g, per_trial in enumerate(series):
        row = np.asarray(per_trial, dtype=float)
        values[g, : row.size] = row
    return values


def sd_figure(run_set: RunSet, units: str, comparisons: Comparisons | None = None) -> ReportFigure:
    """The Table 2/3 SDs as per-trial dot plots on linear axes: each trial's value, the mean ±
    SD over the trials, and the paired test's significance mark against the baseline."""
    title = "Standard deviations per joint (paper Tables 2/3)"
    if not run_set.trials:
        return AbsentFigure("fig-sd", title, "no trial in the run set")
    panels = {}
    for metric in SD_METRICS:
        spec = CATALOGUE[metric]
        scale = spec.display(units)[0]
        by_label = {}
        for label in run_set.labels:
            values = _per_trial([run_set.series(label, metric, joint) * scale for joint in JOINTS],
                                len(run_set.trials))  # fmt: skip
            marks = _marks(comparisons, label, metric) if comparisons else ("",) * len(JOINTS)
            by_label[label] = TrialPoints(values, marks)
        panels[spec.labelled(units)] = by_label
    fig = trial_points(panels)
    baseline = comparisons.baseline if comparisons else "the baseline"
    caption = (
        f"Each planner's SD of angle, velocity, acceleration and jerk per joint on linear axes:"
        f" a dot per trial of the run set ({len(run_set.trials)} trials), the mean over them"
        f" (bar) ± SD (whisker). A planner whose mean exceeds {OFFSCALE:g}× the panel's median"
        f" is off the scale: an arrow at the top with its mean. "
        + SIGNIFICANCE_NOTE.format(baseline=baseline)
    )
    return drawn("fig-sd", title, caption, fig)


def change_figure(comparisons: Comparisons) -> ReportFigure:
    """The paired % changes against the baseline with their intervals (a forest plot), each
    with its significance mark."""
    title = f"Paired change against {comparisons.baseline}"
    if not comparisons.by_key:
        return AbsentFigure("fig-change", title, f"no {comparisons.baseline} in the run set")
    panels: dict[str, dict[str, list[tuple[str, float, float, float, str]]]] = {}
    for metric in SD_METRICS:
        by_label = {}
        for label in comparisons.run_set.labels:
            c = comparisons.get(label, metric)
            if c is None:
                continue
            items = [*c.joints, *([c.mean] if c.mean else [])]
            by_label[label] = [
                ("mean" if s.joint == MEAN_OF_JOINTS else f"J{s.joint}", s.mean, *s.ci,
                 significance_mark(s.p_holm))
                for s in items
            ]  # fmt: skip
        panels[CATALOGUE[metric].label] = by_label
    fig = paired_changes(panels, comparisons.baseline)
    caption = (
        f"Per planner and joint, the mean over the trials of the run set of the per-trial % change"
        f" against {comparisons.baseline} (marker) and its 95 % subject-clustered bootstrap"
        " interval (line, not corrected for multiplicity); last of each planner: the mean over"
        " the joints. Log-ratio axis: −50 % and +100 % lie equally far from 0. "
        + SIGNIFICANCE_NOTE.format(baseline=comparisons.baseline)
    )
    return drawn("fig-change", title, caption, fig)


def reward_curves_by_label(store: ResultsStore, data: ReportData) -> dict[str, list[np.ndarray]]:
    """Per label of a PPO planner, the episode-reward curve of each run that stored one."""
    runs = data.runs[data.runs["ablation"].notna()]  # every run of a PPO planner
    out: dict[str, list[np.ndarray]] = {}
    for run in runs.itertuples():
        run_id: int = run.id  # type: ignore[assignment]
        _step, by_seed = store.progress(int(run_id)).get(REWARD_PROGRESS, ("", {}))
        curves = list(by_seed.values())
        series = store.series(int(run_id), "plan") if not curves else {}
        curves = curves or [v for (name, _j), (_s, v) in sorted(series.items()) if "reward" in name]
        if not curves:
            info: dict[str, Any] = run.info  # type: ignore[assignment]
            stored = info.get("training_curves") or {}
            curves = [np.asarray(c, float) for c in stored.values()] if stored else []
            if not curves and info.get("training_curve"):
                curves = [np.asarray(info["training_curve"], float)]
        for curve in curves:
            if len(curve):
                out.setdefault(str(run.label), []).append(np.asarray(curve, float))
    return out


def reward_figure(store: ResultsStore, data: ReportData) -> ReportFigure:
    """PPO episode rewards against episode: per label a panel, every seed's curve thin, the mean
    over seeds bold with a ± SD band across them (Fig. 8)."""
    title = "PPO training: episode reward (paper Fig. 8)"
    curves = reward_curves_by_label(store, data)
    if not curves:
        return AbsentFigure("fig-reward", title, "no PPO runs with a stored reward curve")
    caption = (
        "Episode reward of every PPO training seed of every run (thin), their mean (bold) and"
        " ± SD band across them, per planner (curves cut to the shortest)."
    )
    return drawn("fig-reward", title, caption, reward_curves(curves))


REWARD_PROGRESS = "ppo_episode_reward"
"""The progress series of a PPO seed's episode rewards."""

PROGRESS_PANELS: tuple[tuple[str, str, str, bool], ...] = (
    ("ppo_policy_loss", "PPO policy loss", "clipped-surrogate loss", False),
    ("ppo_value_loss", "PPO value loss", "value loss", True),
    ("ppo_entropy_loss", "PPO entropy loss", "entropy loss [nats]", False),
    ("pso_best_cost", "PSO convergence", "best objective (jerk ratio + penalty)", True),
)
"""The progress figure's panels: stored series name, title, y label, log y axis."""


def progress_figure(store: ResultsStore, data: ReportData, run_set: RunSet) -> ReportFigure:
    """Training and optimisation progress from the stored progress series: PPO losses per
    update and PSO's best cost per iteration, per label the mean with a ± SD band across seeds
    (every seed of every run of the label in the run set)."""
    title = "Progress: PPO losses per update, PSO convergence"
    panels: dict[str, ProgressPanel] = {}
    for name, panel_title, ylabel, log in PROGRESS_PANELS:
        curves: dict[str, list[NDArray[np.float64]]] = {}
        xlabel = ""
        for (label, _trial), run_ids in run_set.run_ids.items():
            for run_id in run_ids:
                step, by_seed = store.progress(run_id).get(name, ("", {}))
                xlabel = xlabel or step
                curves.setdefault(label, []).extend(v for v in by_seed.values() if len(v))
        curves = {lab: c for lab, c in curves.items() if c}
        if curves:
            panels[panel_title] = ProgressPanel(curves, ylabel, xlabel, log)
    if not panels:
        return AbsentFigure("fig-progress", title, "no progress series stored (no ppo or"
                            " bspline-pso run in the run set)")  # fmt: skip
    caption = (
        "Per label, the mean (bold) over every seed of every run in the run set with a ± SD band"
        " across them, and each seed's curve (thin): PPO's losses after each update (policy,"
        " value, entropy; means over the update's minibatches) and PSO's best objective after"
        " each iteration (log axis)."
    )
    return drawn("fig-progress", title, caption, progress_bands(panels))


def executed_tracking_error(
    store: ResultsStore, run_id: int, source: str
) -> tuple[float, np.ndarray] | None:
    """(step [s], error [rad] shape (N, 4)) of an executed run: the stored ``tracking_error``
    series (one a joint ``1``..``4``, or one ``all`` holding the (N, 4) array row-major), else
    the executed minus the planned trajectory when both share a grid."""
    series = store.series(run_id, source)
    found = [series.get((TRACKING_SERIES, j)) for j in JOINTS]
    per_joint = [s for s in found if s is not None]
    if len(per_joint) == len(JOINTS):
        n = min(len(s[1]) for s in per_joint)
        return per_joint[0][0], np.stack([s[1][:n] for s in per_joint], axis=-1)
    whole = series.get((TRACKING_SERIES, "all"))
    if whole is not None and len(whole[1]) % len(JOINTS) == 0:  # an (N, 4) array, row-major
        return whole[0], whole[1].reshape(-1, len(JOINTS))
    executed = store.trajectory(run_id, source)
    planned = store.trajectory(run_id, "plan")
    if executed is None or planned is None or not np.isclose(executed[0], planned[0]):
        return None
    n = min(len(executed[1]), len(planned[1]))
    return executed[0], executed[1][:n] - planned[1][:n]


def tracking_figures(
    store: ResultsStore,
    exec_sets: Mapping[str, RunSet],
    retimed: Sequence[str],
    units: str,
    baseline: str | None = None,
) -> list[ReportFigure]:
    """Executed tracking error per source: bands over the source's run set (Figs. 14/15)."""
    title = "Executed tracking error (paper Figs. 14/15)"
    ylabel, scale = _units_label("tracking_error", units)
    out: list[ReportFigure] = []
    for source, run_set in exec_sets.items():
        by_label: dict[str, dict[str, NDArray[np.float64]]] = {}
        lengths: dict[str, dict[str, float]] = {}
        for (label, trial), run_ids in run_set.run_ids.items():
            errors = [e for r in run_ids if (e := executed_tracking_error(store, r, source))]
            errors = [e for e in errors if len(e[1]) >= MIN_SAMPLES]
            if errors:
                by_label.setdefault(label, {})[trial] = np.mean(
                    [resample(err, N_POINTS) for _s, err in errors], axis=0
                )
                lengths.setdefault(label, {})[trial] = float(
                    np.mean([s * (len(err) - 1) for s, err in errors])
                )
        bands = {
            lab: b
            for lab in run_set.labels
            if lab in by_label
            and (b := band(list(by_label[lab].values()), list(lengths[lab].values())))
        }
        if not bands:
            continue
        n = len(run_set.trials)
        base = baseline if baseline in bands else None
        faint = f"; {base}'s faintly in every other panel" if base else ""
        out.append(
            drawn(
                f"fig-tracking-{source}",
                f"{title}: {source}",
                f"Executed minus planned joint angle on {source}: per joint (row) and planner"
                f" (panel) the mean ± SD over the {n} trials of this source's run set on"
                f" normalised time{faint}; retimed plans at the right on their own scale.",
                band_multiples(
                    Multiples(
                        bands, ylabel, scale, base, separate=[r for r in retimed if r in bands]
                    )
                ),
            )
        )
    if not out:
        out.append(
            AbsentFigure(
                "fig-tracking", title, "no executed motion stored (validation did not run)"
            )
        )
    return out


MYOARM_SOURCE = "myoarm"
"""The execution source of the musculoskeletal replay (``--validate myoarm``)."""


def myoarm_figures(exec_sets: Mapping[str, RunSet]) -> list[ReportFigure]:
    """The myoArm replay per trial, when it ran: each muscle group's peak stretch velocity
    [mm/s] and each joint's peak human joint torque [N m], as per-trial dot plots."""
    run_set = exec_sets.get(MYOARM_SOURCE)
    if run_set is None or not run_set.trials:
        return []
    stretch, torque = "peak stretch velocity [mm/s]", "peak human joint torque [N m]"
    panels: dict[str, dict[str, TrialPoints]] = {stretch: {}, torque: {}}
    n = len(run_set.trials)
    for label in run_set.labels:
        columns = {
            stretch: [run_set.series(label, f"myo_peak_stretch_vel_{g}", "all") * 1e3
                      for g in MYO_GROUP_NAMES],
            torque: [run_set.series(label, "myo_peak_torque", joint) for joint in JOINTS],
        }  # fmt: skip
        for panel, series in columns.items():
            values = _per_trial(series, n)
            if np.isfinite(values).any():
                panels[panel][label] = TrialPoints(values)
    panels = {k: v for k, v in panels.items() if v}
    if not panels:
        return []
    groups = {stretch: list(MYO_GROUP_NAMES.values())}
    caption = (
        f"The plans replayed on MyoSuite's myoArm, per trial of its run set ({n} trials): the"
        " peak stretch (lengthening) velocity of the elbow flexors (biceps, long and short"
        " head; brachialis; brachioradialis) and of ten shoulder muscles, and the peak human"
        " joint torque per joint from inverse dynamics (docs/validation.md §9). A dot per trial,"
        " the mean (bar) ± SD (whisker). A slower stretch is gentler: spastic muscles resist"
        " fast stretch."
    )
    fig = trial_points(panels, groups=groups)
    return [drawn("fig-myoarm", "The musculoskeletal replay (myoArm)", caption, fig)]


def find_renders(results_dir: Path) -> list[Path]:
    """MuJoCo render PNGs in the results folder, at most :data:`MAX_RENDERS`."""
    found = []
    for depth in range(RENDER_DEPTH + 1):
        found += sorted(results_dir.glob("/".join(["*"] * depth + [RENDER_GLOB])))
    return [p for p in found if p.is_file() and p.read_bytes()[:8] == PNG_SIGNATURE][:MAX_RENDERS]


def render_figures(results_dir: Path) -> list[ReportFigure]:
    """The MuJoCo render(s), embedded as the PNG found (their SVG and PDF files wrap it)."""
    import matplotlib.image as mpimg

    title = "MuJoCo render"
    renders = find_renders(results_dir)
    if not renders:
        return [AbsentFigure("fig-render", title, f"no {RENDER_GLOB} in {results_dir}")]
    out: list[ReportFigure] = []
    for i, p in enumerate(renders):
        png = p.read_bytes()
        fig = fix_layout(image(mpimg.imread(io.BytesIO(png), format="png")))
        fig_id = "fig-render" if i == 0 else f"fig-render-{i + 1}"
        out.append(FigureImage(fig_id, title, f"{p.relative_to(results_dir)}", png, "png", fig))
    return out


def build_figures(
    store: ResultsStore,
    data: ReportData,
    run_set: RunSet,
    exec_sets: Mapping[str, RunSet],
    comparisons: Comparisons,
    results_dir: Path,
    units: str,
    *,
    motions: Motions | None = None,
    motion_part: Sequence[ReportFigure] | None = None,
) -> list[ReportFigure]:
    """Every figure of the report, in report order (absent ones with the reason).

    Args:
        store: the open results database.
        data: the experiment read from it.
        run_set: the run set of the plans.
        exec_sets: per execution source, its run set.
        comparisons: the paired comparisons against the baseline.
        results_dir: where MuJoCo renders are looked for.
        units: ``deg`` or ``rad``.
        motions: the plans as read by :func:`load_motions` (read here if None).
        motion_part: the pooled motion figures and subject sheets, already drawn (by
            :class:`~trajbench.report.workers.FigureWork`); drawn here if None.
    """
    out: list[ReportFigure] = [sd_figure(run_set, units, comparisons), change_figure(comparisons)]
    if motions is None:
        motions = load_motions(store, data, run_set)
    if motion_part is not None and run_set.trials:
        out += motion_part
    elif run_set.trials:
        out += motion_figures(motions, run_set, units, comparisons.baseline)
        out += subject_figures(motions, run_set, units)
    else:
        out += [AbsentFigure(fid, title, "no trial in the run set")
                for fid, _q, title, _r in MOTION_FIGURES]  # fmt: skip
    out.append(reward_figure(store, data))
    out.append(progress_figure(store, data, run_set))
    out += tracking_figures(store, exec_sets, motions.retimed(list(run_set.labels)), units,
                            comparisons.baseline)  # fmt: skip
    out += myoarm_figures(exec_sets)
    out += render_figures(results_dir)
    return out
