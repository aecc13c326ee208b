"""Executors give identical results; dead workers are retried, then recorded; kill -9 resumes."""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.helpers import REPO
from trajbench import registry
from trajbench.executors import Growth, LocalExecutor, RayExecutor
from trajbench.experiment import ExperimentConfig
from trajbench.runner import run_experiment
from trajbench.store import ResultsStore

FAST = ("quintic", "spline")
RESUME_TIMEOUT_S = 120.0  # bound on the kill-and-resume test's subprocess


def _results(db: Path) -> tuple[pd.DataFrame, dict[tuple[str, str], np.ndarray]]:
    with ResultsStore(db) as store:
        eid = store.latest_experiment()
        metrics = store.metrics(eid).drop(columns=["run_id", "experiment"])
        metrics = metrics[metrics.metric != "plan_time"]
        runs = store.runs(eid)
        trajs = {(r.trial, r.planner): store.trajectory(int(r.id))[1] for r in runs.itertuples()}
    keys = ["trial", "planner", "seed", "joint", "metric"]
    return metrics.sort_values(keys).reset_index(drop=True), trajs


def _assert_same(a: Path, b: Path) -> None:
    ma, ta = _results(a)
    mb, tb = _results(b)
    pd.testing.assert_frame_equal(ma, mb)
    assert ta.keys() == tb.keys()
    for key in ta:
        assert np.array_equal(ta[key], tb[key]), key


@pytest.fixture(scope="module")
def serial_results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("serial")
    config = ExperimentConfig(planners=FAST, subjects=("DEMO01", "DEMO02"))
    return run_experiment(config, out, progress=False).db_path


def test_process_pool_matches_serial(serial_results: Path, tmp_path: Path) -> None:
    config = ExperimentConfig(planners=FAST, subjects=("DEMO01", "DEMO02"))
    db = run_experiment(config, tmp_path, executor=LocalExecutor(2), progress=False).db_path
    _assert_same(serial_results, db)


def test_ray_on_a_local_two_cpu_instance_matches_the_local_pool(
    serial_results: Path, tmp_path: Path
) -> None:
    pytest.importorskip("ray")
    config = ExperimentConfig(planners=FAST, subjects=("DEMO01", "DEMO02"))
    db = run_experiment(config, tmp_path, executor=RayExecutor(2), progress=False).db_path
    _assert_same(serial_results, db)


def _pid_after(seconds: float) -> int:
    """A task for the pool: sleeps, then says which worker ran it."""
    time.sleep(seconds)
    return os.getpid()


def test_a_small_job_on_two_workers_starts_one() -> None:
    """Ten tasks of 5 ms end before a second worker could start: it is not started."""
    results = list(LocalExecutor(2).map(_pid_after, [0.005] * 10))
    assert len(results) == 10
    assert len({pid for _, pid in results}) == 1, "one worker did the small job"


def test_long_tasks_start_the_second_worker_before_the_first_task_ends() -> None:
    results = list(LocalExecutor(2).map(_pid_after, [0.6] * 6))
    assert len({pid for _, pid in results}) == 2


def test_another_worker_is_started_exactly_when_it_ends_the_batch_sooner() -> None:
    """R > S w: waiting tasks x mean task time against the start-up times the workers."""
    growth = Growth()
    assert not growth.worth_another(1, 0, 10, [5.0]), "start-up not measured yet"
    growth.started(0.5)
    growth.started(9.0)  # the first worker's start-up is the estimate
    growth.finished(0.1)
    assert not growth.worth_another(1, 0, 4, [0.1])  # 0.4 s of work < 0.5 s
    assert growth.worth_another(1, 0, 6, [0.1])  # 0.6 s > 0.5 s
    assert not growth.worth_another(2, 1, 6, [0.1]), "one worker starts at a time"
    assert not growth.worth_another(2, 0, 9, [0.1])  # 0.9 s < 1.0 s with two workers
    assert growth.worth_another(1, 0, 2, [0.9])  # a running task counts at its elapsed time
    assert not growth.worth_another(1, 0, 0, [9.9]), "nothing waits"


RAY_CLI = "from ray.scripts.scripts import main; main()"
"""Ray's ``ray`` command, run by this interpreter (so that the cluster's workers use it)."""


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _processes_mentioning(text: str) -> set[int]:
    """Pids whose command line holds ``text``, with all their descendants (from /proc)."""
    parents: dict[int, int] = {}
    found = set()
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            cmdline = (proc / "cmdline").read_bytes().decode(errors="replace")
            parents[int(proc.name)] = int((proc / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        if text in cmdline:
            found.add(int(proc.name))
    grown = True
    while grown:
        more = {pid for pid, ppid in parents.items() if ppid in found} - found
        found |= more
        grown = bool(more)
    return found


def _stop(pids: set[int]) -> None:
    """SIGTERM, then SIGKILL after 10 s, to exactly these processes."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in pids:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, sig)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and any(Path(f"/proc/{p}").exists() for p in pids):
            time.sleep(0.2)


@contextlib.contextmanager
def _local_ray_head() -> Iterator[dict[str, str]]:
    """docs/sweeps.md's recipe: a two-CPU head started with `ray start --head`; yields the
    environment with Ray's own RAY_ADDRESS set to it (no --ray-address), and stops it."""
    pytest.importorskip("ray")
    temp = tempfile.mkdtemp(prefix="tbray", dir="/tmp")  # short: Ray's socket paths are bounded
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    env.pop("RAY_ADDRESS", None)
    try:
        started = subprocess.run(
            [sys.executable, "-c", RAY_CLI, "start", "--head", f"--port={_free_port()}",
             "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats",
             f"--temp-dir={temp}", f"--ray-client-server-port={_free_port()}",
             f"--dashboard-port={_free_port()}"],
            capture_output=True, text=True, timeout=RESUME_TIMEOUT_S, env=env,
        )  # fmt: skip
        found = re.search(r"ray start --address='([^']+)'", started.stdout + started.stderr)
        assert started.returncode == 0 and found, started.stdout + started.stderr
        yield {**env, "RAY_ADDRESS": found[1]}
    finally:
        _stop(_processes_mentioning(temp))
        shutil.rmtree(temp, ignore_errors=True)


def _trajbench(args: list[str], env: dict[str, str] | None = None) -> None:
    ran = subprocess.run([sys.executable, "-m", "trajbench.cli", *args], cwd=REPO, env=env,
                         capture_output=True, text=True, timeout=RESUME_TIMEOUT_S)  # fmt: skip
    assert ran.returncode == 0, ran.stderr[-2000:]


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_the_cluster_recipe_on_a_local_ray_head(serial_results: Path, tmp_path: Path) -> None:
    """`trajbench run --executor ray` on the head: the cluster's results equal the serial ones."""
    out = tmp_path / "cluster"
    with _local_ray_head() as env:
        _trajbench(["run", "--planners", ",".join(FAST), "--subjects", "DEMO01,DEMO02",
                    "--executor", "ray", "--no-progress", "--no-report", "--out", str(out)],
                   env)  # fmt: skip
    _assert_same(serial_results, out / "results.sqlite")


@pytest.mark.slow
@pytest.mark.shared
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_the_suite_on_a_local_ray_head(shared_data: Path, tmp_path: Path) -> None:
    """`trajbench suite --executor ray` on the head gives the local suite's leaderboard."""
    args = ["suite", "--dataset-dir", str(shared_data / "ue_adl"), "--subjects", "ADL002",
            "--side", "R", "--planners", ",".join(FAST), "--tasks", "drinking,reach-across",
            "--no-progress"]  # fmt: skip
    _trajbench([*args, "--out", str(tmp_path / "local")])
    with _local_ray_head() as env:
        _trajbench([*args, "--executor", "ray", "--out", str(tmp_path / "cluster")], env)
    boards = [pd.read_csv(tmp_path / d / "leaderboard.csv") for d in ("local", "cluster")]
    boards = [b[b["figure"] != "plan_time_ms"].reset_index(drop=True) for b in boards]
    assert set(boards[0]["task"]) == {"ue-adl/drinking/v1", "ue-adl/reach-across/v1"}
    pd.testing.assert_frame_equal(*boards)


@pytest.fixture
def crash_planner():
    spec = registry.register("crash-v1", "tests.planners.crash_planner:CrashingPlanner")
    yield spec
    registry._REGISTRY.pop("crash-v1")


def test_a_dead_worker_is_retried(tmp_path: Path, crash_planner) -> None:
    kwargs = {"crash": {"marker_dir": str(tmp_path), "crashes": 1, "only": "DR2"}}
    config = ExperimentConfig(planners=("crash",), subjects=("DEMO01",), planner_kwargs=kwargs)
    outcome = run_experiment(config, tmp_path / "r", executor=LocalExecutor(2), progress=False)
    assert [r.status for r in outcome.records] == ["ok"] * 5
    assert len(list(tmp_path.glob("DEMO01_*.*"))) == 1, "the DR2 trial's worker died once"


def test_a_worker_that_always_dies_is_recorded_as_failed(tmp_path: Path, crash_planner) -> None:
    kwargs = {"crash": {"marker_dir": str(tmp_path), "crashes": 99, "only": "DR2"}}
    config = ExperimentConfig(planners=("crash", "quintic"), subjects=("DEMO01",),
                              planner_kwargs=kwargs)  # fmt: skip
    executor = LocalExecutor(2, max_retries=1)
    outcome = run_experiment(config, tmp_path / "r", executor=executor, progress=False)
    by_planner = {p: [r for r in outcome.records if r.planner == p] for p in ("crash", "quintic")}
    crashed = [r for r in by_planner["crash"] if r.trial == "DEMO01/DR2"]
    assert (
        len(crashed) == 1 and crashed[0].status == "error" and "worker died" in crashed[0].message
    )
    assert all(r.status == "ok" for r in by_planner["crash"] if r.trial != "DEMO01/DR2")
    assert all(r.status == "ok" for r in by_planner["quintic"]), "the other runs go on"
    with ResultsStore(outcome.db_path) as store:
        assert len(store.runs(store.latest_experiment())) == 10


def _run_count(db: Path) -> int:
    try:
        with sqlite3.connect(db, timeout=1) as conn:
            return conn.execute("SELECT COUNT(*) FROM run").fetchone()[0]
    except sqlite3.Error:
        return 0


SLOW_RUN = """
import sys
from trajbench import registry
from trajbench.experiment import ExperimentConfig
from trajbench.runner import run_experiment
registry.register("slow-v1", "tests.planners.crash_planner:SlowPlanner")
config = ExperimentConfig(planners=("slow", "spline"), subjects=("DEMO01", "DEMO02"))
run_experiment(config, sys.argv[1], progress=False, resume=len(sys.argv) > 2)
"""


def test_kill_minus_nine_then_resume_completes_without_duplicates(tmp_path: Path) -> None:
    registry.register("slow-v1", "tests.planners.crash_planner:SlowPlanner")
    try:
        reference = run_experiment(
            ExperimentConfig(planners=("slow", "spline"), subjects=("DEMO01", "DEMO02")),
            tmp_path / "reference",
            progress=False,
        ).db_path
    finally:
        registry._REGISTRY.pop("slow-v1")
    out = tmp_path / "killed"
    db = out / "results.sqlite"
    proc = subprocess.Popen([sys.executable, "-c", SLOW_RUN, str(out)], cwd=REPO)
    deadline = time.monotonic() + RESUME_TIMEOUT_S
    while _run_count(db) < 5 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    stored = _run_count(db)
    assert 5 <= stored < 20, f"the kill should land mid-run, {stored} of 20 runs stored"
    with ResultsStore(db) as store:
        assert store.experiments().empty, "a killed experiment is not complete"
    resumed = subprocess.run([sys.executable, "-c", SLOW_RUN, str(out), "--resume"],
                             cwd=REPO, capture_output=True, text=True,
                             timeout=RESUME_TIMEOUT_S)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    with ResultsStore(db) as store:
        exps = store.experiments(include_incomplete=True)
        assert len(exps) == 1 and exps.status[0] == "complete"
        runs = store.runs(int(exps.id[0]))
    assert len(runs) == 20
    assert not runs.duplicated(["trial", "planner_id", "seed"]).any()
    _assert_same(reference, db)


def test_resume_without_an_unfinished_experiment_is_an_input_error(tmp_path: Path) -> None:
    from trajbench.errors import InputError

    config = ExperimentConfig(planners=FAST, subjects=("DEMO01",))
    with pytest.raises(InputError, match="nothing to resume"):
        run_experiment(config, tmp_path, resume=True, progress=False)
    assert not (tmp_path / "results.sqlite").exists()
