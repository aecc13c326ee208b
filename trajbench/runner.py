"""Run an experiment: every task executed, each run stored in its own transaction as it finishes.

An experiment is resolved completely first (:mod:`trajbench.experiment`: data loaded, keypoints
extracted, planners constructed), before anything is written. Its tasks then run on an executor
(:mod:`trajbench.executors`: this process, a process pool or Ray), and each finished run is stored
in its own transaction. The experiment is marked ``complete`` at the end. One interrupted by
Ctrl-C or SIGTERM (or ended by an error) keeps every finished run and is marked ``interrupted``:
readers ignore it, and ``--resume`` runs only the missing runs; when no run had finished it is
deleted (with the results file, when this run created it). One killed with SIGKILL stays
``running``, is ignored by readers, and can be resumed too.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from trajbench import provenance
from trajbench.errors import InputError
from trajbench.executors import Executor, LocalExecutor, WorkerDied
from trajbench.experiment import ExperimentConfig, build_tasks, prepare_trials, resolve_planners
from trajbench.interrupts import Interrupted, handling_interrupts
from trajbench.store import RESULTS_FILE, ResultsStore
from trajbench.tasks import RunRecord, Task, TrialInput
from trajbench.types import Status
from trajbench.worker import execute_task


def results_folder(out: Path) -> Path:
    """Create the results folder ``out`` (and its parents) if needed.

    Raises:
        InputError: when a part of the path is a file, or the folder cannot be created or
            written (nothing is created then).
    """
    try:
        out.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        blocker = next((p for p in (out, *out.parents) if p.exists() and not p.is_dir()), out)
        raise InputError(
            f"cannot create the results folder: {blocker} is a file, not a folder",
            source=str(out),
            field="out",
        ) from None
    except OSError as exc:
        raise InputError(
            f"cannot create the results folder: {exc.strerror}", source=str(out), field="out"
        ) from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise InputError(
            "the results folder is not writable", source=str(out), field="out", value=str(out)
        )
    return out


def _record(task: Task, outcome: RunRecord | WorkerDied) -> RunRecord:
    """A task's record; a worker that died on every attempt is recorded as an error."""
    if isinstance(outcome, WorkerDied):
        return task.failed(Status.ERROR, outcome.message, {"attempts": outcome.attempts})
    return outcome


@dataclass
class ExperimentOutcome:
    """What :func:`run_experiment` returns."""

    experiment_id: int
    db_path: Path
    records: list[RunRecord]
    """Every run of the experiment: with ``resume``, the earlier sessions' too (plan metrics,
    without trajectories)."""
    notices: tuple[str, ...] = ()
    """What preparing the trials changed (clipped angles), one line each."""


def run_experiment(
    config: ExperimentConfig,
    out_dir: str | Path,
    *,
    executor: Executor | None = None,
    progress: bool = True,
    resume: bool = False,
    on_record: Callable[[RunRecord], None] | None = None,
    command: str = "trajbench run",
) -> ExperimentOutcome:
    """Run an experiment and store it in ``out_dir/results.sqlite``.

    Args:
        config: what to run.
        out_dir: the results folder (created only once every input is valid).
        executor: runs the tasks (default: in this process).
        progress: show a progress bar on stderr.
        resume: continue the newest unfinished experiment with this exact config, running only
            the (trial, planner, seed) runs it does not have yet.
        on_record: called with each finished run (after it is stored).
        command: the command that started it, named in the interrupt message as the one to
            repeat with ``--resume`` (``trajbench suite`` for a suite's task).

    Raises:
        InputError: for bad input (nothing has been written then), or ``resume`` with no
            unfinished experiment of this config.
    """
    from tqdm import tqdm

    planners = resolve_planners(config)  # settings and sizes refused before any data is read
    limits = config.limits
    trials = prepare_trials(config, limits)
    tasks = build_tasks(config, trials, limits, planners)
    n_total = len(tasks)
    executor = executor or LocalExecutor(1)

    out = Path(out_dir)
    db_path = out / RESULTS_FILE
    if resume and not db_path.is_file():
        raise InputError("nothing to resume: no results database", source=str(db_path))
    new_folder = not out.exists()
    results_folder(out)
    new_file = not db_path.exists()
    store = ResultsStore(db_path)
    try:
        earlier: list[RunRecord] = []
        if resume:
            eid = _resumable_experiment(store, config, trials)
            done = store.finished_tasks(eid)
            tasks = [t for t in tasks if t.key not in done]
            earlier = store.run_records(eid)
        else:
            eid = store.create_experiment(
                name=config.name or f"{config.dataset} x {','.join(config.planners)}",
                created_utc=provenance.utc_now(),
                config=config.to_dict(),
                versions=provenance.versions(),
                git_commit=provenance.git_commit(),
                host=provenance.host(),
                limits=limits,
            )
    except BaseException:
        store.close()
        raise
    records: list[RunRecord] = list(earlier)
    try:
        if not resume:
            store.add_trials(eid, (_trial_row(t) for t in trials))
        bar = tqdm(total=len(tasks), desc="planning", unit="run", disable=not progress, leave=False)
        with handling_interrupts(), bar:
            for task, outcome in executor.map(execute_task, tasks):
                record = _record(task, outcome)
                store.add_run(eid, record, provenance.utc_now())
                records.append(record)
                bar.set_postfix_str(f"{record.planner} {record.trial}", refresh=False)
                bar.update()
                if on_record:
                    on_record(record)
        store.finish_experiment(eid, provenance.utc_now())
    except BaseException as exc:
        n_runs = len(store.finished_tasks(eid))
        if n_runs:  # keep every finished run (and the earlier sessions'): resumable
            store.finish_experiment(eid, provenance.utc_now(), status="interrupted")
            kept = (
                f"experiment {eid} kept as 'interrupted' with {n_runs} of {n_total} runs; "
                f"`{command} --resume` with the same options continues it"
            )
        else:
            store.delete_experiment(eid)
            kept = "the unfinished experiment was removed; no run had finished"
        store.close()
        if not n_runs and new_file:  # the run created the file: leave no trace of it
            _remove_new_results(db_path, out if new_folder else None)
        if isinstance(exc, KeyboardInterrupt):
            raise Interrupted(f"interrupted; {kept}") from None
        raise
    finally:
        store.close()
    notices = tuple(n for t in trials for n in t.notices)
    return ExperimentOutcome(eid, db_path, records, notices)


def _remove_new_results(db_path: Path, folder: Path | None) -> None:
    """Delete a results database this run created (with SQLite's side files), and its folder
    when this run created that too and nothing else is in it."""
    for path in (db_path, *(db_path.with_name(db_path.name + s) for s in ("-wal", "-shm"))):
        path.unlink(missing_ok=True)
    if folder is not None and folder.is_dir() and not any(folder.iterdir()):
        folder.rmdir()


def _resumable_experiment(
    store: ResultsStore, config: ExperimentConfig, trials: Sequence[TrialInput]
) -> int:
    """The newest unfinished experiment with this config whose trials are these trials."""
    found = store.newest_with_config(config.to_dict(), statuses=("running", "interrupted"))
    if found is None:
        raise InputError(
            "nothing to resume: no unfinished experiment with this configuration "
            "(run without --resume to start one)",
            source=str(store.path),
        )
    eid = found[0]
    stored = set(store.trials(eid).trial)
    if stored != {t.trial for t in trials}:
        raise InputError(
            f"experiment {eid} has {len(stored)} trials that differ from the dataset's "
            f"{len(trials)}; the data changed since it started",
            source=str(store.path),
        )
    return eid


def _trial_row(t: TrialInput) -> dict[str, Any]:
    rec = t.recorded
    return {
        "trial": t.trial,
        "subject": rec.subject,
        "side": rec.side,
        "task": t.task,
        "source": rec.source,
        "duration_s": t.keypoints.duration,
        "keypoints": {"t": t.keypoints.t, "q": t.keypoints.q},
        "fit": t.fit,
        "recorded_dt": float(np.median(np.diff(rec.t))),
        "recorded_q": np.array(rec.q),
    }


def run_or_reuse(
    config: ExperimentConfig,
    out_dir: str | Path,
    *,
    executor: Executor | None = None,
    progress: bool = True,
    resume: bool = False,
    command: str = "trajbench run",
) -> tuple[int, bool]:
    """One experiment of a series (a sweep's point, a suite's task): with ``resume``, the newest
    complete experiment of this exact config in ``out_dir`` is reused and a stopped one continued.

    ``command`` is the series' command (``trajbench suite``), named if it is interrupted.

    Returns:
        (experiment id, whether anything ran).
    """
    db = Path(out_dir) / RESULTS_FILE
    eid, status = None, None
    if resume and db.is_file():
        with ResultsStore(db) as store:
            eid, status = store.newest_with_config(config.to_dict()) or (None, None)
    if status == "complete" and eid is not None:
        return int(eid), False
    outcome = run_experiment(config, out_dir, executor=executor, progress=progress,
                             resume=status in ("running", "interrupted"),
                             command=command)  # fmt: skip
    return outcome.experiment_id, True
