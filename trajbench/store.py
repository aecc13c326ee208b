"""The results database: one SQLite file, rows as in OMPL's benchmark database.

Tables (full schema and meaning in ``docs/results.md``):

- ``experiment``: config, versions, git commit, host, UTC time, status;
- ``trial``: the trials of an experiment, with their keypoints and the recorded (affected-side)
  motion;
- ``run``: one row a (trial, planner, seed): status, message, plan time, solver info;
- ``metric``: long form (run, source, joint, name, value); source is ``plan`` for the planned
  trajectory, ``mujoco``, ``mujoco-servo`` or ``link`` for an executed one;
- ``trajectory``: the planned (or executed) joint angles as a float64 blob;
- ``series``: other time series of a run (tracking errors, ...);
- ``progress``: a run's progress series, one a (name, seed): a PPO training's episode reward and
  losses per update, a PSO's best cost per iteration.

Every write is a transaction; a run and all its rows land together or not at all. The schema's
version is in ``meta``; a file of an older version is migrated when opened, one of a newer version
or without the trajbench schema is refused untouched.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from trajbench import registry
from trajbench.errors import InputError
from trajbench.metrics.catalogue import MetricRow, spec
from trajbench.tasks import RunRecord
from trajbench.types import Limits

if TYPE_CHECKING:
    from trajbench.experiment import ExperimentConfig
    from trajbench.planners.base import PlannerSettings

RESULTS_FILE = "results.sqlite"
"""The results database's file name inside a results folder."""

SCHEMA_VERSION = 6
"""Version of the schema below; 1 lacked the run's keypoint tolerance and passage times, 2 the
experiment's limits, 3 the trial's task, 4 the progress series, 5 what the run's planner saw
of its trial."""

PROGRESS_TABLE = """
CREATE TABLE IF NOT EXISTS progress (
    run_id INTEGER NOT NULL REFERENCES run(id) ON DELETE CASCADE,
    name TEXT NOT NULL,
    seed INTEGER NOT NULL,
    step TEXT NOT NULL,
    data BLOB NOT NULL,
    PRIMARY KEY (run_id, name, seed)
);
"""
"""The progress series' table (schema version 5; also the migration from 4)."""

SCHEMA = f"""
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS experiment (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL,
    created_utc TEXT NOT NULL,
    finished_utc TEXT,
    status TEXT NOT NULL CHECK (status IN ('running', 'complete', 'interrupted')),
    config_json TEXT NOT NULL,
    versions_json TEXT NOT NULL,
    git_commit TEXT,
    host TEXT NOT NULL,
    limits_json TEXT
);
CREATE TABLE IF NOT EXISTS trial (
    experiment_id INTEGER NOT NULL REFERENCES experiment(id) ON DELETE CASCADE,
    trial TEXT NOT NULL,
    subject TEXT NOT NULL,
    side TEXT NOT NULL,
    source TEXT NOT NULL,
    duration_s REAL NOT NULL,
    keypoints_json TEXT NOT NULL,
    fit_json TEXT NOT NULL,
    recorded_dt REAL,
    recorded_q BLOB,
    task TEXT NOT NULL DEFAULT '',
    PRIMARY KEY (experiment_id, trial)
);
CREATE TABLE IF NOT EXISTS run (
    id INTEGER PRIMARY KEY,
    experiment_id INTEGER NOT NULL REFERENCES experiment(id) ON DELETE CASCADE,
    trial TEXT NOT NULL,
    planner TEXT NOT NULL,
    planner_id TEXT NOT NULL,
    seed INTEGER NOT NULL,
    status TEXT NOT NULL,
    message TEXT NOT NULL,
    plan_time_s REAL,
    params_json TEXT NOT NULL,
    info_json TEXT NOT NULL,
    finished_utc TEXT NOT NULL,
    keypoint_tolerance REAL,
    passage_times_json TEXT,
    planned_from TEXT NOT NULL DEFAULT 'keypoints',
    UNIQUE (experiment_id, trial, planner_id, seed)
);
CREATE TABLE IF NOT EXISTS metric (
    run_id INTEGER NOT NULL REFERENCES run(id) ON DELETE CASCADE,
    source TEXT NOT NULL,
    joint TEXT NOT NULL,
    name TEXT NOT NULL,
    value REAL,
    PRIMARY KEY (run_id, source, joint, name)
);
CREATE TABLE IF NOT EXISTS trajectory (
    run_id INTEGER NOT NULL REFERENCES run(id) ON DELETE CASCADE,
    source TEXT NOT NULL,
    dt REAL NOT NULL,
    n_samples INTEGER NOT NULL,
    q BLOB NOT NULL,
    PRIMARY KEY (run_id, source)
);
CREATE TABLE IF NOT EXISTS series (
    run_id INTEGER NOT NULL REFERENCES run(id) ON DELETE CASCADE,
    source TEXT NOT NULL,
    name TEXT NOT NULL,
    joint TEXT NOT NULL,
    step REAL NOT NULL,
    data BLOB NOT NULL,
    PRIMARY KEY (run_id, source, name, joint)
);
{PROGRESS_TABLE}CREATE INDEX IF NOT EXISTS metric_by_name ON metric (name, joint);
CREATE INDEX IF NOT EXISTS run_by_experiment ON run (experiment_id, planner);
"""

MIGRATIONS: dict[int, str] = {
    1: """
    ALTER TABLE run ADD COLUMN keypoint_tolerance REAL;
    ALTER TABLE run ADD COLUMN passage_times_json TEXT;
    UPDATE run SET keypoint_tolerance = json_extract(info_json, '$.keypoint_tolerance'),
                   passage_times_json = json_extract(info_json, '$.passage_times');
    """,
    2: """
    ALTER TABLE experiment ADD COLUMN limits_json TEXT;
    """,
    3: """
    ALTER TABLE trial ADD COLUMN task TEXT NOT NULL DEFAULT '';
    """,
    4: PROGRESS_TABLE,
    5: """
    ALTER TABLE run ADD COLUMN planned_from TEXT NOT NULL DEFAULT 'keypoints';
    """,
}
"""SQL that brings a database of version N to version N + 1."""

PLANNED_FROM_SEPARATOR = ","
"""Joins a run's ``planned_from`` kinds in its column (``keypoints,other-trials``)."""

EXPORT_COLUMNS = (
    "experiment", "task", "trial", "planner", "seed", "status", "joint", "metric", "value",
    "unit",
)  # fmt: skip


def stored_settings(planner_id: str, params: Mapping[str, Any]) -> PlannerSettings | None:
    """The typed settings a stored run planned with (its ``params_json``).

    Args:
        planner_id: the run's versioned planner id.
        params: its stored settings.

    Returns:
        The planner's settings object, or None when the planner is not registered in this
        installation or the row cannot be read as its settings (written by another version).
    """
    try:
        spec = registry.spec(planner_id)
        return spec.settings_type().from_dict(dict(params), owner=spec.name)
    except (InputError, ImportError):
        return None


def results_db(path: str | Path) -> Path:
    """A results database path: the file itself, or :data:`RESULTS_FILE` inside a folder."""
    p = Path(path)
    return p / RESULTS_FILE if p.is_dir() else p


def _blob(values: np.ndarray) -> bytes:
    return np.ascontiguousarray(values, dtype="<f8").tobytes()


def _unblob(data: bytes, cols: int | None = None) -> np.ndarray:
    arr = np.frombuffer(data, dtype="<f8").copy()
    return arr.reshape(-1, cols) if cols else arr


def to_json(obj: Any) -> str:
    """JSON with numpy scalars and arrays converted (NaN and inf as null)."""

    def default(o: Any) -> Any:
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, Path):
            return str(o)
        if hasattr(o, "value"):  # enums
            return o.value
        return str(o)

    def clean(o: Any) -> Any:
        if isinstance(o, float) and not np.isfinite(o):
            return None
        if isinstance(o, dict):
            return {str(k): clean(v) for k, v in o.items()}
        if isinstance(o, list | tuple):
            return [clean(v) for v in o]
        return o

    return json.dumps(clean(json.loads(json.dumps(obj, default=default))), sort_keys=True)


class ResultsStore:
    """A results database file.

    Args:
        path: the SQLite file; created with the schema if it does not exist.
        must_exist: raise :class:`InputError` instead of creating a missing file.
        readonly: open for reading only (``export``, ``report``, ``check``): nothing in the
            file or beside it is changed, not even the journal mode, and a file on read-only
            media can be read. An older schema is read as it is, without migrating.
    """

    def __init__(
        self, path: str | Path, *, must_exist: bool = False, readonly: bool = False
    ) -> None:
        self.path = Path(path)
        self.readonly = readonly
        if (must_exist or readonly) and not self.path.is_file():
            what = "is a folder, not a results database" if self.path.is_dir() else "not found"
            raise InputError(f"results database {what}", source=str(self.path))
        self.conn = self._connect()
        try:
            version = self._check_schema()
            if readonly:
                if version is None:
                    raise InputError("not a trajbench results database: it is empty",
                                     source=str(self.path))  # fmt: skip
                return
            self.conn.execute("PRAGMA foreign_keys = ON")
            self.conn.execute("PRAGMA journal_mode = WAL")
            with self.conn:
                if version is None:
                    self.conn.executescript(SCHEMA)
                    self.conn.execute(
                        "INSERT INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),)
                    )
                else:
                    self._migrate(version)
        except sqlite3.DatabaseError as exc:
            self.conn.close()
            raise InputError(f"not a trajbench results database: {exc}", source=str(path)) from None
        except BaseException:
            self.conn.close()
            raise

    def _connect(self) -> sqlite3.Connection:
        """A connection; read-only ones never write, and fall back to SQLite's immutable mode
        for a file on read-only media (where even a reader's shared-memory file cannot be
        made)."""
        if not self.readonly:
            try:
                return sqlite3.connect(self.path, timeout=30.0)
            except sqlite3.OperationalError as exc:
                raise InputError(
                    f"cannot open or create the results database: {exc}", source=str(self.path)
                ) from None
        uri = self.path.resolve().as_uri()
        conn = sqlite3.connect(f"{uri}?mode=ro", uri=True, timeout=30.0)
        try:
            conn.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()
            return conn
        except sqlite3.OperationalError:
            conn.close()
            return sqlite3.connect(f"{uri}?mode=ro&immutable=1", uri=True, timeout=30.0)
        except sqlite3.DatabaseError:
            conn.close()
            raise

    def _check_schema(self) -> int | None:
        """The file's schema version, None for an empty file; refuses a foreign or newer file
        before anything is written to it."""
        tables = {
            str(r[0])
            for r in self.conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
        }
        if not tables:
            return None
        row = None
        if "meta" in tables:
            row = self.conn.execute(
                "SELECT value FROM meta WHERE key = 'schema_version'"
            ).fetchone()
        if row is None or not str(row[0]).isdigit():
            raise InputError(
                f"not a trajbench results database: it holds other tables "
                f"({', '.join(sorted(tables)[:5])}) and no trajbench schema version; "
                "left untouched",
                source=str(self.path),
            )
        version = int(row[0])
        if version > SCHEMA_VERSION:
            raise InputError(
                f"written by a newer trajbench (schema version {version}); this version reads "
                f"up to {SCHEMA_VERSION}: upgrade trajbench",
                source=str(self.path),
                field="schema_version",
                value=version,
            )
        return version

    def _migrate(self, version: int) -> None:
        """Bring an older schema up to :data:`SCHEMA_VERSION` (inside the open transaction)."""
        for v in range(version, SCHEMA_VERSION):
            for statement in MIGRATIONS[v].split(";"):
                if statement.strip():
                    self.conn.execute(statement)
        if version < SCHEMA_VERSION:
            self.conn.execute(
                "UPDATE meta SET value = ? WHERE key = 'schema_version'", (str(SCHEMA_VERSION),)
            )

    def _frame(self, sql: str, params: tuple[Any, ...] = ()) -> pd.DataFrame:
        """A query's rows as a table.

        Raises:
            InputError: when the file cannot be read (damaged pages, a foreign layout).
        """
        try:
            return pd.read_sql_query(sql, self.conn, params=params)
        except (sqlite3.DatabaseError, pd.errors.DatabaseError) as exc:
            raise InputError(
                f"the results database cannot be read ({exc}); it may be damaged",
                source=str(self.path),
            ) from None

    def close(self) -> None:
        """Close the connection."""
        self.conn.close()

    def __enter__(self) -> ResultsStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """A transaction: committed on success, rolled back on any exception."""
        with self.conn:
            yield self.conn

    # -- writing ---------------------------------------------------------------------------

    def create_experiment(
        self,
        *,
        name: str,
        created_utc: str,
        config: dict[str, Any],
        versions: dict[str, str],
        git_commit: str | None,
        host: str,
        limits: Limits | None = None,
    ) -> int:
        """Insert an experiment in status ``running``; returns its id.

        Args:
            name: a label.
            created_utc: ISO time.
            config: the experiment's config (``ExperimentConfig.to_dict``).
            versions: package versions.
            git_commit: the source's commit, if known.
            host: the machine.
            limits: the joint limits every run planned under (read back by :meth:`limits`).
        """
        limits_json = to_json(limits.to_dict()) if limits is not None else None
        with self.transaction() as c:
            cur = c.execute(
                "INSERT INTO experiment (name, created_utc, status, config_json, versions_json,"
                " git_commit, host, limits_json) VALUES (?, ?, 'running', ?, ?, ?, ?, ?)",
                (name, created_utc, to_json(config), to_json(versions), git_commit, host,
                 limits_json),
            )  # fmt: skip
            return int(cur.lastrowid or 0)

    def add_trials(self, experiment_id: int, trials: Iterable[dict[str, Any]]) -> None:
        """Insert trial rows: dicts with trial, subject, side, source, duration_s, keypoints,
        fit, and optionally task (``""``: unknown), recorded_dt and recorded_q (shape (N, 4))."""
        rows = [
            (
                experiment_id,
                t["trial"],
                t["subject"],
                t["side"],
                t["source"],
                float(t["duration_s"]),
                to_json(t["keypoints"]),
                to_json(t["fit"]),
                t.get("recorded_dt"),
                _blob(t["recorded_q"]) if t.get("recorded_q") is not None else None,
                str(t.get("task", "")),
            )
            for t in trials
        ]
        with self.transaction() as c:
            c.executemany(
                "INSERT INTO trial (experiment_id, trial, subject, side, source, duration_s,"
                " keypoints_json, fit_json, recorded_dt, recorded_q, task)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                rows,
            )

    def add_run(self, experiment_id: int, record: RunRecord, finished_utc: str) -> int:
        """Insert one run with its metrics, trajectory and series, atomically; returns its id."""
        with self.transaction() as c:
            passage = record.passage_times
            cur = c.execute(
                "INSERT INTO run (experiment_id, trial, planner, planner_id, seed, status, message,"
                " plan_time_s, params_json, info_json, finished_utc, keypoint_tolerance,"
                " passage_times_json, planned_from) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?,"
                " ?)",
                (
                    experiment_id,
                    record.trial,
                    record.planner,
                    record.planner_id,
                    record.seed,
                    record.status,
                    record.message,
                    record.plan_time_s,
                    to_json(record.params),
                    to_json(record.info),
                    finished_utc,
                    record.keypoint_tolerance,
                    None if passage is None else to_json(list(passage)),
                    PLANNED_FROM_SEPARATOR.join(record.planned_from),
                ),
            )
            run_id = int(cur.lastrowid or 0)
            self._insert_metrics(c, run_id, "plan", record.metrics)
            if record.q is not None and record.dt is not None:
                c.execute(
                    "INSERT INTO trajectory VALUES (?, 'plan', ?, ?, ?)",
                    (run_id, record.dt, len(record.q), _blob(record.q)),
                )
            c.executemany(
                "INSERT INTO series VALUES (?, 'plan', ?, ?, ?, ?)",
                [(run_id, n, j, float(s), _blob(np.asarray(v))) for n, j, s, v in record.series],
            )
            c.executemany(
                "INSERT INTO progress VALUES (?, ?, ?, ?, ?)",
                [(run_id, n, int(seed), step, _blob(np.asarray(v, dtype=float)))
                 for n, seed, step, v in record.progress],
            )  # fmt: skip
            return run_id

    @staticmethod
    def _insert_metrics(
        c: sqlite3.Connection, run_id: int, source: str, metrics: Iterable[MetricRow]
    ) -> None:
        c.executemany(
            "INSERT OR REPLACE INTO metric VALUES (?, ?, ?, ?, ?)",
            [
                (run_id, source, m.joint, m.name, float(m.value) if np.isfinite(m.value) else None)
                for m in metrics
            ],
        )

    def add_execution(
        self,
        run_id: int,
        source: str,
        metrics: Iterable[MetricRow],
        *,
        q: np.ndarray | None = None,
        dt: float | None = None,
        series: Sequence[tuple[str, str, float, np.ndarray]] = (),
    ) -> None:
        """Store an executed motion of a run (``source`` is ``mujoco`` or ``link``), replacing
        any earlier one of that source."""
        if source == "plan":
            raise InputError(
                "source 'plan' is reserved for planned trajectories", field="source", value=source
            )
        with self.transaction() as c:
            for table in ("metric", "trajectory", "series"):
                c.execute(f"DELETE FROM {table} WHERE run_id = ? AND source = ?", (run_id, source))
            self._insert_metrics(c, run_id, source, metrics)
            if q is not None and dt is not None:
                c.execute(
                    "INSERT INTO trajectory VALUES (?, ?, ?, ?, ?)",
                    (run_id, source, dt, len(q), _blob(q)),
                )
            c.executemany(
                "INSERT INTO series VALUES (?, ?, ?, ?, ?, ?)",
                [(run_id, source, n, j, float(s), _blob(np.asarray(v))) for n, j, s, v in series],
            )

    def finish_experiment(
        self, experiment_id: int, finished_utc: str, status: str = "complete"
    ) -> None:
        """Mark an experiment ``complete`` (or ``interrupted``)."""
        with self.transaction() as c:
            c.execute(
                "UPDATE experiment SET status = ?, finished_utc = ? WHERE id = ?",
                (status, finished_utc, experiment_id),
            )

    def delete_experiment(self, experiment_id: int) -> None:
        """Remove an experiment and every row that belongs to it."""
        with self.transaction() as c:
            c.execute("DELETE FROM experiment WHERE id = ?", (experiment_id,))

    # -- reading ---------------------------------------------------------------------------

    def experiments(self, *, include_incomplete: bool = False) -> pd.DataFrame:
        """The experiments, newest last."""
        where = "" if include_incomplete else "WHERE status = 'complete'"
        return self._frame(f"SELECT * FROM experiment {where} ORDER BY id")

    def latest_experiment(self) -> int:
        """Id of the newest complete experiment.

        Raises:
            InputError: when the database holds no complete experiment.
        """
        row = self.conn.execute(
            "SELECT MAX(id) FROM experiment WHERE status = 'complete'"
        ).fetchone()
        if row is None or row[0] is None:
            raise InputError("no complete experiment in the database", source=str(self.path))
        return int(row[0])

    def complete_experiment(self, experiment_id: int | None = None) -> int:
        """The id of a complete experiment: ``experiment_id`` (checked) or the newest.

        Raises:
            InputError: when there is no such experiment, or it is still running or was
                interrupted (its results are partial).
        """
        eid = self.latest_experiment() if experiment_id is None else int(experiment_id)
        status = self.experiment(eid)["status"]
        if status != "complete":
            raise InputError(
                f"experiment {eid} is {status!r}, not 'complete': its results are partial "
                "(`trajbench run --resume` with its options completes it)",
                source=str(self.path),
                field="experiment",
                value=eid,
            )
        return eid

    def experiment(self, experiment_id: int) -> dict[str, Any]:
        """One experiment row as a dict, with ``config`` and ``versions`` decoded."""
        cur = self.conn.execute("SELECT * FROM experiment WHERE id = ?", (experiment_id,))
        row = cur.fetchone()
        if row is None:
            raise InputError(f"no experiment {experiment_id}", source=str(self.path))
        out = dict(zip([d[0] for d in cur.description], row, strict=True))
        out["config"] = json.loads(out.pop("config_json"))
        out["versions"] = json.loads(out.pop("versions_json"))
        limits = out.pop("limits_json", None)
        out["limits"] = json.loads(limits) if limits else None
        return out

    def experiment_config(self, experiment_id: int) -> ExperimentConfig:
        """The typed config an experiment ran with.

        Raises:
            InputError: no such experiment, or a config this version cannot read.
        """
        from trajbench.experiment import ExperimentConfig

        try:
            return ExperimentConfig.from_dict(self.experiment(experiment_id)["config"])
        except (InputError, TypeError) as exc:
            raise InputError(f"experiment {experiment_id}: unreadable config: {exc}",
                             source=str(self.path), field="config") from None  # fmt: skip

    def limits(self, experiment_id: int) -> Limits:
        """The joint limits an experiment planned under (resolved again from its robot and
        patient profiles for a file written before they were stored).

        Raises:
            InputError: no such experiment, or limits that cannot be read or resolved.
        """
        stored = self.experiment(experiment_id)["limits"]
        if stored is not None:
            return Limits.from_dict(stored)
        return self.experiment_config(experiment_id).limits

    def run_settings(self, run_id: int) -> PlannerSettings | None:
        """The typed settings one run planned with (:func:`stored_settings`)."""
        row = self.conn.execute(
            "SELECT planner_id, params_json FROM run WHERE id = ?", (run_id,)
        ).fetchone()
        if row is None:
            raise InputError(f"no run {run_id}", source=str(self.path), field="run")
        return stored_settings(str(row[0]), json.loads(row[1]))

    def runs(self, experiment_id: int) -> pd.DataFrame:
        """The runs of an experiment."""
        return self._frame(
            "SELECT * FROM run WHERE experiment_id = ? ORDER BY id",
            params=(experiment_id,),
        )

    def trials(self, experiment_id: int) -> pd.DataFrame:
        """The trials of an experiment (without the recorded blobs)."""
        return self._frame(
            "SELECT experiment_id, trial, subject, side, source, duration_s, keypoints_json,"
            " fit_json, task FROM trial WHERE experiment_id = ? ORDER BY trial",
            params=(experiment_id,),
        )

    def recorded(self, experiment_id: int, trial: str) -> tuple[float, np.ndarray] | None:
        """The recorded (affected-side) motion of a trial: (dt [s], q [rad] shape (N, 4))."""
        row = self.conn.execute(
            "SELECT recorded_dt, recorded_q FROM trial WHERE experiment_id = ? AND trial = ?",
            (experiment_id, trial),
        ).fetchone()
        if row is None or row[1] is None:
            return None
        return float(row[0]), _unblob(row[1], 4)

    def metrics(self, experiment_id: int, *, source: str | None = "plan") -> pd.DataFrame:
        """Long metric table.

        Columns: experiment, task, trial, planner, seed, status, source, joint, metric, value,
        run_id (``task`` is ``""`` for a trial whose source does not name one).
        """
        where = "" if source is None else "AND m.source = ?"
        params: tuple[Any, ...] = (experiment_id,) if source is None else (experiment_id, source)
        return self._frame(
            "SELECT r.experiment_id AS experiment, COALESCE(t.task, '') AS task, r.trial,"
            " r.planner, r.seed, r.status, m.source, m.joint, m.name AS metric, m.value,"
            " r.id AS run_id FROM metric m JOIN run r ON r.id = m.run_id"
            " LEFT JOIN trial t ON t.experiment_id = r.experiment_id AND t.trial = r.trial"
            f" WHERE r.experiment_id = ? {where} ORDER BY r.id, m.source, m.name, m.joint",
            params=params,
        )

    def run_records(self, experiment_id: int) -> list[RunRecord]:
        """The runs of an experiment as records with their plan metrics (no trajectories or
        series), in the order they were stored."""
        metrics: dict[int, list[MetricRow]] = {}
        for run_id, joint, name, value in self.conn.execute(
            "SELECT m.run_id, m.joint, m.name, m.value FROM metric m JOIN run r ON r.id = m.run_id"
            " WHERE r.experiment_id = ? AND m.source = 'plan' ORDER BY m.rowid",
            (experiment_id,),
        ):
            value = float("nan") if value is None else float(value)
            metrics.setdefault(int(run_id), []).append(MetricRow(str(joint), str(name), value))
        out = []
        cur = self.conn.execute(
            "SELECT id, trial, planner, planner_id, seed, status, message, plan_time_s,"
            " params_json, info_json, keypoint_tolerance, passage_times_json, planned_from FROM run"
            " WHERE experiment_id = ? ORDER BY id",
            (experiment_id,),
        )
        names = [d[0] for d in cur.description]
        for values in cur:
            r = dict(zip(names, values, strict=True))
            plan_time, tol, passage = r["plan_time_s"], r["keypoint_tolerance"], r[
                "passage_times_json"]  # fmt: skip
            out.append(RunRecord(
                trial=str(r["trial"]), planner=str(r["planner"]), planner_id=str(r["planner_id"]),
                seed=int(r["seed"]), status=str(r["status"]), message=str(r["message"]),
                plan_time_s=None if plan_time is None else float(plan_time),
                params=json.loads(r["params_json"]), info=json.loads(r["info_json"]),
                metrics=tuple(metrics.get(int(r["id"]), ())),
                keypoint_tolerance=None if tol is None else float(tol),
                passage_times=None if passage is None else tuple(json.loads(passage)),
                planned_from=tuple(str(r["planned_from"]).split(PLANNED_FROM_SEPARATOR)),
            ))  # fmt: skip
        return out

    def trajectory(self, run_id: int, source: str = "plan") -> tuple[float, np.ndarray] | None:
        """A stored trajectory: (dt [s], q [rad] shape (N, 4)), or None."""
        row = self.conn.execute(
            "SELECT dt, q FROM trajectory WHERE run_id = ? AND source = ?", (run_id, source)
        ).fetchone()
        return None if row is None else (float(row[0]), _unblob(row[1], 4))

    def series(
        self, run_id: int, source: str = "plan"
    ) -> dict[tuple[str, str], tuple[float, np.ndarray]]:
        """The time series of a run: ``{(name, joint): (step, values)}``."""
        rows = self.conn.execute(
            "SELECT name, joint, step, data FROM series WHERE run_id = ? AND source = ?",
            (run_id, source),
        ).fetchall()
        return {(n, j): (float(s), _unblob(d)) for n, j, s, d in rows}

    def progress(self, run_id: int) -> dict[str, tuple[str, dict[int, np.ndarray]]]:
        """The progress series of a run: ``{name: (step, {seed: values (M,)})}``, seeds in
        order; empty for a run without any (or a file older than schema version 5, read as it
        is)."""
        try:
            rows = self.conn.execute(
                "SELECT name, seed, step, data FROM progress WHERE run_id = ? ORDER BY name, seed",
                (run_id,),
            ).fetchall()
        except sqlite3.OperationalError:  # a read-only file of an older schema: no such table
            return {}
        out: dict[str, tuple[str, dict[int, np.ndarray]]] = {}
        for name, seed, step, data in rows:
            out.setdefault(str(name), (str(step), {}))[1][int(seed)] = _unblob(data)
        return out

    def newest_with_config(
        self, config: dict[str, Any], statuses: Sequence[str] | None = None
    ) -> tuple[int, str] | None:
        """(id, status) of the newest experiment stored with exactly this config (compared as
        canonical JSON), optionally only among ``statuses``; None when there is none."""
        wanted = to_json(config)
        for eid, status, stored in self.conn.execute(
            "SELECT id, status, config_json FROM experiment ORDER BY id DESC"
        ).fetchall():
            if (statuses is None or status in statuses) and to_json(json.loads(stored)) == wanted:
                return int(eid), str(status)
        return None

    def finished_tasks(self, experiment_id: int) -> set[tuple[str, str, int]]:
        """(trial, planner_id, seed) of every run already stored for an experiment."""
        rows = self.conn.execute(
            "SELECT trial, planner_id, seed FROM run WHERE experiment_id = ?", (experiment_id,)
        ).fetchall()
        return {(t, p, int(s)) for t, p, s in rows}


def export_rows(store: ResultsStore, experiment_id: int) -> pd.DataFrame:
    """The long metric table with the export columns of ``trajbench export``: an executed
    motion's metrics are named ``SOURCE:NAME``; ``unit`` is the catalogue's (SI)."""
    df = store.metrics(experiment_id, source=None)
    df["unit"] = [spec(name).unit for name in df["metric"]]
    df["metric"] = np.where(df["source"] == "plan", df["metric"], df["source"] + ":" + df["metric"])
    return df[list(EXPORT_COLUMNS)]
