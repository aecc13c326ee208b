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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from trajbench.metrics.catalogue import CATALOGUE, QUANTITIES
from trajbench.plot import (
    Band,
    BandRow,
    KeypointBand,
    band,
    band_grid,
    derivative,
    fix_layout,
    image,
    paired_changes,
    render,
    resample,
    reward_curves,
    sd_bars,
)
from trajbench.plot.bands import N_POINTS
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
    """

    id: str
    title: str
    caption: str
    image: bytes
    image_format: str = EMBEDDED_FORMAT
    figure: Figure | None = field(default=None, compare=False, repr=False)
    group: str = ""

    @property
    def mime_type(self) -> str:
        """The media type of :attr:`image` (``image/svg+xml``, ``image/png``)."""
        return MIME_TYPES[self.image_format]

    def files(self, formats: Sequence[str] = DEFAULT_FORMATS) -> dict[str, bytes]:
        """Per format asked for (``svg``, ``pdf``, ``png``), the file's bytes: the embedded
        image itself in its own format, any other rendered from the figure (whose layout is
        fixed, so it is not computed again). Empty for an image without a figure."""
        if self.figure is None:
            return {}
        return {
            fmt: self.image if fmt == self.image_format else render(self.figure, fmt)
            for fmt in formats
        }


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
                                order=list(bands)))  # fmt: skip
    return rows


def motion_figures(motions: Motions, run_set: RunSet, units: str) -> list[ReportFigure]:
    """The pooled figures of angle, velocity, acceleration and jerk (paper Figs. 9-11)."""
    labels = list(run_set.labels)
    retimed = motions.retimed(labels)
    trials = list(run_set.trials)
    out: list[ReportFigure] = []
    own_row = (
        f" Plans retimed to another duration ({', '.join(retimed)}) are in a row of their own"
        " with their own scale, so that they do not flatten the others."
        if retimed
        else ""
    )
    for fig_id, quantity, title, with_recorded in MOTION_FIGURES:
        rows = _rows(motions, labels, retimed, quantity, trials, units, with_recorded=with_recorded)
        if not rows:
            out.append(AbsentFigure(fig_id, title, "no plan in the run set"))
            continue
        recorded = " and of the recorded motion (black, dashed)" if with_recorded else ""
        keypoints = "; black dots: the keypoints (mean)" if quantity == "q" else ""
        caption = (
            f"Mean ± SD over the {len(trials)} trials of the run set of each planner's plan"
            f"{recorded}, per joint, on normalised time t / T (legend: n trials, mean duration"
            f" T̄){keypoints}.{own_row}"
        )
        fig = band_grid(rows)
        out.append(drawn(fig_id, title, caption, fig))
    return out


def subject_figures(motions: Motions, run_set: RunSet, units: str) -> list[ReportFigure]:
    """Per subject, one sheet: angle, velocity, acceleration and jerk bands of its trials."""
    labels = list(run_set.labels)
    retimed = motions.retimed(labels)
    keep = [lab for lab in labels if lab not in retimed]
    out: list[ReportFigure] = []
    for subject in sorted({motions.subjects[t] for t in run_set.trials}):
        trials = [t for t in run_set.trials if motions.subjects[t] == subject]
        rows = []
        for _fig_id, quantity, _title, with_recorded in MOTION_FIGURES:
            rows += _rows(motions, keep, (), quantity, trials, units,
                          with_recorded=with_recorded,
                          title=QUANTITIES[quantity].label)  # fmt: skip
        if not rows:
            continue
        left_out = (
            f" Retimed plans ({', '.join(retimed)}) are in the pooled figures." if retimed else ""
        )
        title = f"Subject {subject}"
        caption = (
            f"{len(trials)} trials of {subject} in the run set: mean ± SD of angle, velocity,"
            f" acceleration and jerk per planner and joint, on normalised time; recorded motion"
            f" dashed.{left_out}"
        )
        fig = band_grid(rows)
        out.append(drawn(f"fig-subject-{_safe(subject)}", title, caption, fig, SUBJECT_GROUP))
    return out


def _safe(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in text)


def sd_figure(run_set: RunSet, units: str) -> ReportFigure:
    """The Table 2/3 SDs as grouped bars (mean ± SD over the run set's trials)."""
    title = "Standard deviations per joint (paper Tables 2/3)"
    if not run_set.trials:
        return AbsentFigure("fig-sd", title, "no trial in the run set")
    panels = {}
    for metric in SD_METRICS:
        spec = CATALOGUE[metric]
        scale = spec.display(units)[0]
        by_label = {}
        for label in run_set.labels:
            stats = [run_set.stats(label, metric, j) for j in JOINTS]
            by_label[label] = (np.array([s[0] for s in stats]) * scale,
                               np.array([s[1] for s in stats]) * scale)  # fmt: skip
        panels[spec.labelled(units)] = by_label
    fig = sd_bars(panels)
    caption = (
        "Mean ± SD over the trials of the run set of each planner's SD of angle, velocity,"
        " acceleration and jerk, per joint (a log axis where bars differ by more than 30×)."
    )
    return drawn("fig-sd", title, caption, fig)


def change_figure(comparisons: Comparisons) -> ReportFigure:
    """The paired % changes against the baseline with their intervals (a forest plot)."""
    title = f"Paired change against {comparisons.baseline}"
    if not comparisons.by_key:
        return AbsentFigure("fig-change", title, f"no {comparisons.baseline} in the run set")
    panels: dict[str, dict[str, list[tuple[str, float, float, float]]]] = {}
    for metric in SD_METRICS:
        by_label = {}
        for label in comparisons.run_set.labels:
            c = comparisons.get(label, metric)
            if c is None:
                continue
            items = [*c.joints, *([c.mean] if c.mean else [])]
            by_label[label] = [
                ("mean" if s.joint == MEAN_OF_JOINTS else f"J{s.joint}", s.mean, *s.ci)
                for s in items
            ]
        panels[CATALOGUE[metric].label] = by_label
    fig = paired_changes(panels, comparisons.baseline)
    caption = (
        f"Per planner and joint, the mean over the trials of the run set of the per-trial % change"
        f" against {comparisons.baseline} (marker) and its 95 % bootstrap interval (line); last"
        " of each planner: the mean over the joints. Log-ratio axis: −50 % and +100 % lie"
        " equally far from 0."
    )
    return drawn("fig-change", title, caption, fig)


def reward_curves_by_label(store: ResultsStore, data: ReportData) -> dict[str, list[np.ndarray]]:
    """Per label of a PPO planner, the episode-reward curve of each run that stored one."""
    runs = data.runs[data.runs["ablation"].notna()]  # every run of a PPO planner
    out: dict[str, list[np.ndarray]] = {}
    for run in runs.itertuples():
        run_id: int = run.id  # type: ignore[assignment]
        series = store.series(int(run_id), "plan")
        curves = [v for (name, _j), (_s, v) in sorted(series.items()) if "reward" in name]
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
    """PPO episode rewards against episode, every run thin and their mean bold (Fig. 8)."""
    title = "PPO training: episode reward (paper Fig. 8)"
    curves = reward_curves_by_label(store, data)
    if not curves:
        return AbsentFigure("fig-reward", title, "no PPO runs with a stored reward curve")
    caption = (
        "Episode reward of every PPO training run (thin) and their mean over runs (bold), per"
        " planner."
    )
    return drawn("fig-reward", title, caption, reward_curves(curves))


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
    store: ResultsStore, exec_sets: Mapping[str, RunSet], retimed: Sequence[str], units: str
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
        rows = []
        for group, row_title in (([lab for lab in run_set.labels if lab not in retimed], ""),
                                 (list(retimed), "retimed plans")):  # fmt: skip
            bands = {
                lab: b
                for lab in group
                if lab in by_label
                and (b := band(list(by_label[lab].values()), list(lengths[lab].values())))
            }
            if bands:
                rows.append(BandRow(bands, ylabel, scale, row_title, order=list(bands)))
        if not rows:
            continue
        n = len(run_set.trials)
        out.append(
            drawn(
                f"fig-tracking-{source}",
                f"{title}: {source}",
                f"Executed minus planned joint angle on {source}, mean ± SD over the {n} trials"
                " of this source's run set, per planner and joint, on normalised time.",
                band_grid(rows),
            )
        )
    if not out:
        out.append(
            AbsentFigure(
                "fig-tracking", title, "no executed motion stored (validation did not run)"
            )
        )
    return out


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
) -> list[ReportFigure]:
    """Every figure of the report, in report order (absent ones with the reason)."""
    out: list[ReportFigure] = [sd_figure(run_set, units), change_figure(comparisons)]
    motions = load_motions(store, data, run_set)
    if run_set.trials:
        out += motion_figures(motions, run_set, units)
        out += subject_figures(motions, run_set, units)
    else:
        out += [AbsentFigure(fid, title, "no trial in the run set")
                for fid, _q, title, _r in MOTION_FIGURES]  # fmt: skip
    out.append(reward_figure(store, data))
    out += tracking_figures(store, exec_sets, motions.retimed(list(run_set.labels)), units)
    out += render_figures(results_dir)
    return out
