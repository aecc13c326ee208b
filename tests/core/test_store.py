"""The SQLite results database: schema, atomic writes, reading back."""

from __future__ import annotations

import sqlite3
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from trajbench.errors import InputError
from trajbench.experiment import ExperimentConfig
from trajbench.metrics.catalogue import MetricRow
from trajbench.robot import load_profile
from trajbench.store import EXPORT_COLUMNS, SCHEMA_VERSION, ResultsStore, export_rows
from trajbench.tasks import RunRecord

EXPECTED_TABLES = {
    "meta", "experiment", "trial", "run", "metric", "trajectory", "series", "progress"
}  # fmt: skip


def _experiment(store: ResultsStore) -> int:
    return store.create_experiment(name="t", created_utc="2026-01-01T00:00:00+00:00",
                                   config={"a": 1}, versions={"numpy": "2"}, git_commit="abc",
                                   host="h")  # fmt: skip


def _record(trial: str = "S/T1", seed: int = 0, q: np.ndarray | None = None) -> RunRecord:
    return RunRecord(trial, "quintic", "quintic-v1", seed, "ok", "", 0.01, {"dt": 0.01},
                     {"x": np.float64(1.5)},
                     (MetricRow("1", "std_q", 0.25), MetricRow("all", "jerk_cost", np.inf)),
                     q=q, dt=0.01 if q is not None else None,
                     series=(("episode_reward", "all", 1.0, np.arange(3.0)),))  # fmt: skip


def test_schema_has_the_documented_tables(tmp_path: Path) -> None:
    ResultsStore(tmp_path / "r.sqlite").close()
    conn = sqlite3.connect(tmp_path / "r.sqlite")
    tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    assert tables >= EXPECTED_TABLES
    cols = {r[1] for r in conn.execute("PRAGMA table_info(metric)")}
    assert cols == {"run_id", "source", "joint", "name", "value"}
    version = conn.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
    assert version == (str(SCHEMA_VERSION),)


def test_run_round_trip_and_export(tmp_path: Path) -> None:
    q = np.random.default_rng(0).normal(size=(7, 4))
    with ResultsStore(tmp_path / "r.sqlite") as store:
        eid = _experiment(store)
        run_id = store.add_run(eid, _record(q=q), "2026-01-01T00:00:01+00:00")
        store.finish_experiment(eid, "2026-01-01T00:00:02+00:00")
        dt, q_back = store.trajectory(run_id)
        assert dt == 0.01 and np.array_equal(q_back, q)
        ((_, values),) = store.series(run_id).values()
        assert np.array_equal(values, np.arange(3.0))
        df = export_rows(store, eid)
        assert tuple(df.columns) == EXPORT_COLUMNS
        assert len(df) == 2
        assert df.loc[df.metric == "jerk_cost", "value"].isna().all(), "inf is stored as NULL"
        assert store.latest_experiment() == eid
        assert store.experiment(eid)["config"] == {"a": 1}


def test_failed_insert_leaves_nothing(tmp_path: Path) -> None:
    with ResultsStore(tmp_path / "r.sqlite") as store:
        eid = _experiment(store)
        store.add_run(eid, _record(), "t")
        with pytest.raises(sqlite3.IntegrityError):
            store.add_run(eid, _record(), "t")  # same (trial, planner, seed)
        assert len(store.runs(eid)) == 1
        assert len(store.metrics(eid)) == 2


def test_incomplete_experiments_are_hidden_and_deletable(tmp_path: Path) -> None:
    with ResultsStore(tmp_path / "r.sqlite") as store:
        eid = _experiment(store)
        store.add_run(eid, _record(), "t")
        assert store.experiments().empty
        with pytest.raises(InputError, match="no complete experiment"):
            store.latest_experiment()
        store.delete_experiment(eid)
        assert store.conn.execute("SELECT COUNT(*) FROM metric").fetchone() == (0,)


def test_missing_database_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        ResultsStore(tmp_path / "nope.sqlite", must_exist=True)


def test_not_a_database_is_an_input_error(tmp_path: Path) -> None:
    bogus = tmp_path / "bogus.sqlite"
    bogus.write_text("hello, I am not SQLite" * 100)
    with pytest.raises(InputError, match="not a trajbench results database"):
        ResultsStore(bogus)


def test_typed_run_fields_round_trip(tmp_path: Path) -> None:
    record = RunRecord("S/T1", "toppra", "toppra-v1", 0, "ok", "", 0.01, {}, {},
                       keypoint_tolerance=5e-4, passage_times=(0.0, 0.75, 1.5))  # fmt: skip
    with ResultsStore(tmp_path / "r.sqlite") as store:
        eid = _experiment(store)
        store.add_run(eid, record, "t")
        run = store.runs(eid).iloc[0]
    assert run["keypoint_tolerance"] == 5e-4
    assert run["passage_times_json"] == "[0.0, 0.75, 1.5]"
    assert run["info_json"] == "{}", "typed fields are columns, not info keys"


def _version_1_file(path: Path) -> None:
    """A database as schema version 1 wrote it: the run's tolerance and passage times in its
    info JSON, no columns for them."""
    with ResultsStore(path) as store:
        eid = _experiment(store)
        store.add_run(eid, _record(), "t")
    conn = sqlite3.connect(path)
    with conn:
        conn.execute("ALTER TABLE experiment DROP COLUMN limits_json")
        conn.execute("ALTER TABLE trial DROP COLUMN task")
        conn.execute("ALTER TABLE run DROP COLUMN keypoint_tolerance")
        conn.execute("ALTER TABLE run DROP COLUMN passage_times_json")
        conn.execute("ALTER TABLE run DROP COLUMN planned_from")
        info = '{"keypoint_tolerance": 0.001, "passage_times": [0.0, 2.0]}'
        conn.execute("UPDATE run SET info_json = ?", (info,))
        conn.execute("UPDATE meta SET value = '1' WHERE key = 'schema_version'")
    conn.close()


def test_version_1_file_is_migrated(tmp_path: Path) -> None:
    path = tmp_path / "old.sqlite"
    _version_1_file(path)
    with ResultsStore(path, must_exist=True) as store:
        run = store.runs(1).iloc[0]
        version = store.conn.execute("SELECT value FROM meta WHERE key='schema_version'")
        assert version.fetchone() == (str(SCHEMA_VERSION),)
    assert run["keypoint_tolerance"] == 0.001
    assert run["passage_times_json"] == "[0.0,2.0]"


def test_version_2_file_is_migrated_and_its_limits_resolved_again(tmp_path: Path) -> None:
    path = tmp_path / "v2.sqlite"
    with ResultsStore(path) as store:
        eid = store.create_experiment(name="t", created_utc="2026-01-01T00:00:00+00:00",
                                      config=ExperimentConfig().to_dict(), versions={},
                                      git_commit=None, host="h")  # fmt: skip
    conn = sqlite3.connect(path)
    with conn:
        conn.execute("ALTER TABLE experiment DROP COLUMN limits_json")
        conn.execute("ALTER TABLE trial DROP COLUMN task")
        conn.execute("ALTER TABLE run DROP COLUMN planned_from")
        conn.execute("UPDATE meta SET value = '2' WHERE key = 'schema_version'")
    conn.close()
    with ResultsStore(path, must_exist=True) as store:
        assert store.trials(eid)["task"].tolist() == []
        assert store.experiment(eid)["limits"] is None
        assert store.limits(eid).to_dict() == load_profile().limits.to_dict()


def test_progress_series_round_trip_and_version_4_migration(tmp_path: Path) -> None:
    """Progress series (one a name and seed) land with their run; a version-4 file (no progress
    table) is migrated when opened for writing and read as it is, without one, when read-only."""
    path = tmp_path / "v4.sqlite"
    with ResultsStore(path) as store:
        eid = _experiment(store)
        old = store.add_run(eid, _record(), "2026-01-01T00:00:01+00:00")
    conn = sqlite3.connect(path)
    with conn:
        conn.execute("DROP TABLE progress")
        conn.execute("ALTER TABLE run DROP COLUMN planned_from")
        conn.execute("UPDATE meta SET value = '4' WHERE key = 'schema_version'")
    conn.close()
    with ResultsStore(path, readonly=True) as store:
        assert store.progress(old) == {}, "an old file read as it is"
    rows = (("ppo_value_loss", 3, "update", np.array([4.0, 2.0])),
            ("ppo_value_loss", 4, "update", np.array([5.0, 1.0, 0.5])),
            ("pso_best_cost", 0, "iteration", np.array([2.0, 1.5])))  # fmt: skip
    with ResultsStore(path) as store:
        version = store.conn.execute("SELECT value FROM meta WHERE key='schema_version'")
        assert version.fetchone() == (str(SCHEMA_VERSION),)
        new = store.add_run(eid, replace(_record(seed=1), progress=rows), "2026-01-01T00:00:02")
        got = store.progress(new)
        assert store.progress(old) == {}
    assert set(got) == {"ppo_value_loss", "pso_best_cost"}
    step, by_seed = got["ppo_value_loss"]
    assert step == "update" and list(by_seed) == [3, 4]
    assert np.array_equal(by_seed[4], [5.0, 1.0, 0.5])
    assert got["pso_best_cost"][0] == "iteration"


def test_newer_schema_is_refused_untouched(tmp_path: Path) -> None:
    path = tmp_path / "new.sqlite"
    ResultsStore(path).close()
    conn = sqlite3.connect(path)
    with conn:
        conn.execute("UPDATE meta SET value = '99' WHERE key = 'schema_version'")
    conn.close()
    before = path.read_bytes()
    with pytest.raises(InputError, match="newer trajbench") as info:
        ResultsStore(path)
    assert info.value.value == 99
    assert path.read_bytes() == before


def test_foreign_database_is_refused_untouched(tmp_path: Path) -> None:
    path = tmp_path / "theirs.sqlite"
    conn = sqlite3.connect(path)
    with conn:
        conn.execute("CREATE TABLE patients (id INTEGER, name TEXT)")
    conn.close()
    before = path.read_bytes()
    with pytest.raises(InputError, match="no trajbench schema"):
        ResultsStore(path)
    assert path.read_bytes() == before
    assert not path.with_name("theirs.sqlite-wal").exists()
