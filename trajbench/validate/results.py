"""Validate stored plans: replay them on the MuJoCo model or stream them over the robot link.

``trajbench validate RESULTS [--planners ...] [--mode pneumatic|servo] [--link udp://HOST:PORT]``
and ``trajbench run ... --validate mujoco|link`` call :func:`validate_results`. Every run with a
planned trajectory is executed; the executed motion's metrics (names ``exec_*``, plus ``link_*``
statistics over the link) are stored with source ``mujoco`` or ``link`` beside the plan's, with
the executed trajectory and the tracking-error series (ideal-servo replays are stored as
``mujoco-servo``, so both actuations can sit side by side). The generated MJCF of every arm and a
render of the arm at the keypoints are written into the results folder.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from trajbench.errors import InputError, TrajbenchError
from trajbench.metrics.catalogue import MetricRow
from trajbench.robot import load_profile
from trajbench.store import ResultsStore, results_db
from trajbench.tasks import series_rows
from trajbench.types import Trajectory
from trajbench.validate.drive import DriveSettings, default_drive
from trajbench.validate.family import plant_source

RENDER_FILE = "render_keypoints.png"
SOURCES = ("mujoco", "link", "myoarm")


@dataclass(frozen=True)
class ValidationSummary:
    """What one validation pass did.

    Attributes:
        source: where the results were stored: ``mujoco``, ``mujoco-servo`` or ``link``.
        runs: number of runs executed.
        failed: (run id, message) of runs whose execution failed.
        files: model files and renders written.
        notes: what could not be done but did not fail the validation (a render without an
            OpenGL backend).
        experiment_id: the experiment validated.
        mode: what executed the plans, in words (``MuJoCo, pneumatic drives``, ``robot link
            udp://...``).
        skipped: runs without a stored plan (failed plans), not executed.
    """

    source: str
    runs: int
    failed: tuple[tuple[int, str], ...]
    files: tuple[Path, ...]
    notes: tuple[str, ...] = ()
    experiment_id: int = 0
    mode: str = ""
    skipped: int = 0

    @property
    def attempted(self) -> int:
        """Runs with a plan that were executed or failed to be."""
        return self.runs + len(self.failed)


def check_drive_use(drive: DriveSettings | None, *, source: str, mode: str) -> None:
    """Refuse drive settings where they do not apply (before anything is run or written).

    Raises:
        InputError: drive settings with the robot link (its drives are the robot's) or with the
            ideal servos (they have no valve).
    """
    if drive is None:
        return
    if source != "mujoco":
        where = ("over the link the robot's own drives run" if source == "link"
                 else f"the {source} replay has no drives")  # fmt: skip
        raise InputError(
            f"drive settings apply to the MuJoCo replay; {where} (drop --drive, or validate on"
            " MuJoCo)",
            field="drive",
            value=source,
        )
    if mode != "pneumatic":
        raise InputError(
            f"drive settings apply to the pneumatic drives, not to --mode {mode} (ideal servos)",
            field="drive",
            value=mode,
        )


def _executor(
    source: str,
    *,
    mode: str,
    link: str | None,
    key_file: str | None,
    drive: DriveSettings | None = None,
) -> Callable[[Trajectory, Any], Any]:
    """A function (plan, model) -> result with ``executed``, ``rows()`` and ``series()``."""
    if source == "mujoco":
        from trajbench.validate.replay import replay

        return lambda traj, model: replay(traj, model, mode=mode, drive=drive)
    if not link:
        raise InputError("link validation needs an address udp://HOST:PORT", field="link")
    from trajbench.validate.link.client import stream_plan
    from trajbench.validate.link.keys import load_key

    key = load_key(key_file)
    return lambda traj, model: stream_plan(traj, link, key=key, model=model)


def validate_results(
    results: str | Path,
    *,
    source: str = "mujoco",
    experiment_id: int | None = None,
    planners: Sequence[str] | None = None,
    mode: str = "pneumatic",
    link: str | None = None,
    key_file: str | None = None,
    render: bool = True,
    progress: bool = True,
    drive: DriveSettings | None = None,
    plants: int = 0,
    plant_seed: int | None = None,
) -> ValidationSummary:
    """Execute the stored plans of an experiment and store what was executed.

    Args:
        results: the results database (or its folder).
        source: ``mujoco`` (replay on the model), ``link`` (stream to a robot) or ``myoarm``
            (the musculoskeletal replay on myoArm, :mod:`trajbench.validate.myoarm`).
        experiment_id: the experiment (default: the newest complete one).
        planners: only these planner names (default: all).
        mode: MuJoCo actuation, ``pneumatic`` or ``servo``.
        link: the robot's address ``udp://HOST:PORT`` (source ``link``).
        key_file: the link's shared-key file (else the environment variable).
        render: write the keypoint render of the first trial.
        progress: show a progress bar.
        drive: the pneumatic drive and controller settings of the MuJoCo replay (None: the
            preset :data:`~trajbench.validate.drive.DEFAULT_PRESET`); recorded with every
            execution as ``exec_drive_*`` rows.
        plants: also replay every plan on a seeded family of this many plants around the drive
            (:func:`~trajbench.validate.family.plant_family`), stored as sources
            ``mujoco-plant-1`` .. ``mujoco-plant-N`` (metrics only); 0: none.
        plant_seed: the family's seed (None: :data:`~trajbench.validate.family.FAMILY_SEED`).

    Raises:
        InputError: a missing database or experiment, an unknown source or planner, drive
            settings with the link or the servo mode.
    """
    from tqdm import tqdm

    from trajbench.validate.anthropometry import subject_for_trial
    from trajbench.validate.mujoco_model import ExoModel, write_mjcf

    if source not in SOURCES:
        raise InputError(f"unknown source {source!r}; valid: {SOURCES}", field="validate")
    check_drive_use(drive, source=source, mode=mode)
    family = _family(source, mode, drive, plants, plant_seed)
    if source == "mujoco" and mode == "pneumatic" and drive is None:
        drive = default_drive()
    db = results_db(results)
    folder = db.parent
    with ResultsStore(db, must_exist=True) as store:
        eid = experiment_id if experiment_id is not None else store.latest_experiment()
        config = store.experiment_config(eid)
        runs = store.runs(eid)
        trials = store.trials(eid).set_index("trial")
        if planners:
            unknown = sorted(set(planners) - set(runs.planner))
            if unknown:
                raise InputError(
                    f"no runs of {unknown} in experiment {eid}; it has {sorted(set(runs.planner))}",
                    source=str(db),
                    field="planners",
                )
            runs = runs[runs.planner.isin(planners)]
        profile = load_profile(config.robot)
        if source == "myoarm":
            from trajbench.validate.myoarm import validate_myoarm

            done, lines, paths = validate_myoarm(store, runs, trials, arm_defaults=profile.arm,
                                                 folder=folder, progress=progress)  # fmt: skip
            return ValidationSummary(source, done, (), tuple(paths), tuple(lines), eid,
                                     "on myoArm (musculoskeletal replay of the plans)",
                                     len(runs) - done)  # fmt: skip
        limits = store.limits(eid)
        execute = _executor(source, mode=mode, link=link, key_file=key_file, drive=drive)
        stored_as = "mujoco-servo" if source == "mujoco" and mode == "servo" else source
        models: dict[tuple[str, str], ExoModel] = {}
        files: list[Path] = []
        failed: list[tuple[int, str]] = []
        done = 0
        skipped = 0
        for run in tqdm(list(runs.itertuples()), desc=f"validate ({source})", unit="run",
                        disable=not progress, leave=False):  # fmt: skip
            stored = store.trajectory(int(run.id))
            if stored is None:
                skipped += 1
                continue
            trial = trials.loc[run.trial]
            key = (str(trial.subject), str(trial.side))  # one arm model per subject and side
            if key not in models:
                subject = subject_for_trial(str(trial.source), key[0], side=key[1], arm=profile.arm)
                models[key] = ExoModel(profile=profile, limits=limits, subject=subject)
                if drive is not None:  # the written MJCF holds the valves that ran
                    models[key] = replace(models[key], drives=drive.drives(models[key].drives))
                written = write_mjcf(models[key], folder, mode=mode)
                files += [written] if written not in files else []
            dt, q = stored
            try:
                result = execute(Trajectory(dt, q), models[key])
            except InputError:  # a bad address, key or rate: the same for every run
                raise
            except TrajbenchError as exc:  # this run failed (e.g. the link lost the robot)
                failed.append((int(run.id), str(exc)))
                continue
            metrics = [MetricRow(j, n, v) for j, n, v in result.rows()]
            metrics.append(MetricRow("all", "exec_ok", float(bool(getattr(result, "ok", True)))))
            store.add_execution(
                int(run.id),
                stored_as,
                metrics,
                q=np.asarray(result.executed.q),
                dt=result.executed.dt,
                series=series_rows(result.series(), result.executed.dt),
            )
            for k, plant in enumerate(family, start=1):
                on_plant = replay_on(Trajectory(dt, q), models[key], plant)
                rows = [MetricRow(j, n, v) for j, n, v in on_plant.rows()]
                rows.append(MetricRow("all", "exec_ok", float(on_plant.ok)))
                store.add_execution(int(run.id), plant_source(k), rows)
            done += 1
        notes: list[str] = []
        if render and models and source == "mujoco":
            rendered = _render_first_trial(trials, models, folder)
            if isinstance(rendered, Path):
                files.append(rendered)
            else:
                notes.append(rendered)
    return ValidationSummary(stored_as, done, tuple(failed), tuple(files), tuple(notes), eid,
                             _mode_words(source, mode, link, drive), skipped)  # fmt: skip


def _family(
    source: str, mode: str, drive: DriveSettings | None, plants: int, seed: int | None
) -> tuple[DriveSettings, ...]:
    """The plants to replay on besides the drive itself (checked before anything runs)."""
    from trajbench.validate.family import FAMILY_SEED, plant_family

    if not plants:
        return ()
    if source != "mujoco" or mode != "pneumatic":
        raise InputError(
            "a plant family varies the MuJoCo pneumatic drives: drop --plants, or validate on"
            " MuJoCo in pneumatic mode",
            field="plants",
            value=plants,
        )
    base = drive if drive is not None else default_drive()
    return plant_family(base, plants, seed=FAMILY_SEED if seed is None else seed)


def replay_on(plan: Trajectory, model: Any, plant: DriveSettings) -> Any:
    """The pneumatic replay of ``plan`` on one plant of a family."""
    from trajbench.validate.replay import replay

    return replay(plan, model, drive=plant)


def _mode_words(source: str, mode: str, link: str | None, drive: DriveSettings | None) -> str:
    if source == "link":
        return f"over the robot link {link}"
    if mode == "servo":
        return "on the MuJoCo model with ideal servos"
    if drive is None:
        return "on the MuJoCo model with pneumatic drives"
    return f"on the MuJoCo model with pneumatic drives ({drive.describe()})"


def _render_first_trial(trials: Any, models: dict, folder: Path) -> Path | str:
    """Render the arm at the keypoints of the experiment's first trial (or say why not)."""
    from trajbench.validate.render import RenderError, render_keypoints

    trial_id = str(trials.index[0])
    trial = trials.loc[trial_id]
    kp = json.loads(trial.keypoints_json)
    model = models.get((str(trial.subject), str(trial.side)))
    model = model or next(iter(models.values()))
    try:
        return render_keypoints(model, np.asarray(kp["q"]), folder / RENDER_FILE,
                                times=kp["t"], title=f"{trial_id}: keypoints")  # fmt: skip
    except RenderError as exc:
        return f"no render: {exc}"


def describe(summary: ValidationSummary) -> str:
    """One paragraph for the CLI: the mode, what was validated, what failed and was written."""
    lines = [
        f"validated {summary.runs} of {summary.attempted} runs {summary.mode}"
        f" (stored as {summary.source}, experiment {summary.experiment_id})"
    ]
    if summary.skipped:
        lines.append(f"  {summary.skipped} runs without a plan were not executed")
    lines += [f"  run {rid}: {msg}" for rid, msg in summary.failed]
    lines += [f"  wrote {p}" for p in summary.files]
    lines += [f"  note: {n}" for n in summary.notes]
    return "\n".join(lines)


TRACKING_METRICS: tuple[str, ...] = ("exec_rms_err", "exec_max_err")
"""The executed tracking error the summary prints (whole-motion ``all`` rows)."""
MYOARM_METRICS: tuple[str, ...] = (
    "myo_peak_stretch_vel_elbow_flexors",
    "myo_peak_stretch_vel_shoulder",
    "myo_uncomfortable_time",
)
"""What the summary prints of a myoArm replay (``all`` rows)."""


def tracking_summary(db_path: Path, summary: ValidationSummary, units: str = "deg") -> str:
    """Per planner: runs validated, and the mean (max) of the executed tracking error (of a
    myoArm replay: the peak stretch velocities and the time beyond comfortable ranges).

    Args:
        db_path: the results database.
        summary: the validation just done.
        units: ``deg`` or ``rad``.
    """
    from trajbench.metrics.catalogue import CATALOGUE, check_units

    check_units(units)
    with ResultsStore(db_path, must_exist=True) as store:
        metrics = store.metrics(summary.experiment_id, source=summary.source)
        runs = store.runs(summary.experiment_id)
    myo = summary.source == "myoarm"
    names, ok_name = (MYOARM_METRICS, "myo_ok") if myo else (TRACKING_METRICS, "exec_ok")
    rows = [["planner", "validated", *(CATALOGUE[m].labelled(units) + " mean (max)"
                                       for m in names),
             "inside myoArm's ranges" if myo else "without fault"]]  # fmt: skip
    failed = {run_id for run_id, _message in summary.failed}
    not_executed = []
    for planner in dict.fromkeys(runs["planner"]):
        of_planner = metrics[metrics["planner"] == planner]
        mine = of_planner[of_planner["joint"] == "all"]
        n = int(of_planner["run_id"].nunique())
        if n == 0 and not failed & set(runs.loc[runs["planner"] == planner, "id"].astype(int)):
            not_executed.append(str(planner))  # not asked for, or no plan: not "0 of N"
            continue
        cells = [str(planner), f"{n} of {int((runs['planner'] == planner).sum())}"]
        for name in names:
            values = mine.loc[mine["metric"] == name, "value"].astype(float).dropna()
            scale = CATALOGUE[name].display(units)[0]
            cells.append(
                f"{values.mean() * scale:.3g} ({values.max() * scale:.3g})" if len(values) else "-"
            )
        ok = mine.loc[mine["metric"] == ok_name, "value"].astype(float)
        cells.append(f"{int(ok.sum())} of {len(ok)}" if len(ok) else "-")
        rows.append(cells)
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    if not_executed:
        lines.append(f"not executed here ({summary.source}): {', '.join(not_executed)}")
    return "\n".join(lines)
