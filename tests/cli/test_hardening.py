"""What an adversarial user found, each case reproduced: every failure is told (one line, the
documented exit code), no input is ignored, and nothing that is not ours is touched."""

from __future__ import annotations

import os
import re
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from tests.helpers import REPO
from trajbench import interrupts
from trajbench.cli import main
from trajbench.errors import InputError
from trajbench.experiment import ExperimentConfig
from trajbench.planners.casadi_minjerk import overconstrained_reason, solve_min_jerk
from trajbench.robot import load_profile
from trajbench.runner import run_experiment
from trajbench.store import ResultsStore
from trajbench.types import Keypoints, Status

Q = ("run", "--planners", "quintic", "--subjects", "DEMO01", "--no-progress", "--no-report")
"""The adversarial pass's short run: one planner, one demo subject."""

INTERRUPT_GRACE_S = 2.0
"""How soon an interrupted `trajbench run` must have exited [s] (the promise is one second;
the margin is for a loaded 2-core machine)."""

START_TIMEOUT_S = 60.0
"""How long a subprocess may take to reach the state a test waits for [s]."""

RAY_REAP_S = 120.0
"""How long Ray's own processes may outlive a killed driver [s] (measured: about 60 s)."""


def invoke(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(main, list(args))
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        f"a traceback reached the user: {result.exception!r}"
    )
    return result.exit_code, result.stderr


def assert_refused(args: tuple[str, ...], out: Path, *words: str) -> str:
    """Exit 2, one line on stderr containing ``words``, and nothing written in ``out``."""
    code, err = invoke(*args, "--out", str(out))
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("trajbench: error:"), err
    for word in words:
        assert word in lines[0], err
    assert not out.exists(), "nothing is written for bad input"
    return lines[0]


# -- interrupts ------------------------------------------------------------------------------

RUN_BLOCKING = """
import sys
from trajbench import registry
from trajbench.cli import main
registry.register("blocking-v1", "tests.planners.crash_planner:BlockingPlanner")
sys.argv = ["trajbench", *sys.argv[1:]]
main()
"""


def _children(pid: int) -> set[int]:
    """Every descendant of a process, from /proc."""
    found, frontier = set(), {pid}
    while frontier:
        parent = frontier.pop()
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                fields = stat.read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            child = int(stat.parent.name)
            if int(fields[1]) == parent and child not in found:
                found.add(child)
                frontier.add(child)
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _start_blocking_run(out: Path, *extra: str) -> subprocess.Popen[str]:
    proc = subprocess.Popen(
        [sys.executable, "-c", RUN_BLOCKING, "run", "--planners", "blocking", "--subjects",
         "DEMO01", "--no-progress", "--no-report", "--out", str(out), *extra],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline and proc.poll() is None:  # until a worker plans
        if len(_children(proc.pid)) >= 2 and (out / "results.sqlite").exists():
            time.sleep(1.0)
            return proc
        time.sleep(0.1)
    proc.kill()
    raise AssertionError(f"the run did not start: {proc.communicate()}")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupt_is_honoured_at_once_while_a_solver_runs_in_c(
    tmp_path: Path, signum: int
) -> None:
    out = tmp_path / "res"
    proc = _start_blocking_run(out)
    workers = _children(proc.pid)
    sent = time.monotonic()
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=30)
    took = time.monotonic() - sent
    assert took < INTERRUPT_GRACE_S, f"exited {took:.1f} s after the signal"
    assert proc.returncode == 130, err
    assert "interrupted; the unfinished experiment was removed" in err and "Traceback" not in err
    assert not out.exists(), "the run created the results folder: nothing of it is left"
    time.sleep(0.5)
    assert not [p for p in workers if _alive(p)], "the workers stopped with the run"


RUN_SLOW = RUN_BLOCKING.replace("blocking-v1", "slow-v1").replace("BlockingPlanner", "SlowPlanner")
"""The CLI with the ``slow`` test planner (0.2 s a plan) registered."""


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_stopped_fresh_run_keeps_its_finished_runs_for_resume(
    tmp_path: Path, signum: int
) -> None:
    """Stopped after some runs: they are kept, the experiment is 'interrupted', the message
    says how to continue, and --resume runs only the missing ones."""
    out = tmp_path / "res"
    db = out / "results.sqlite"
    args = ["run", "--planners", "slow", "--subjects", "DEMO01,DEMO02", "--no-progress",
            "--no-report", "--out", str(out)]  # fmt: skip
    proc = subprocess.Popen([sys.executable, "-c", RUN_SLOW, *args], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    deadline = time.monotonic() + START_TIMEOUT_S
    while _run_count(db) < 3 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    with ResultsStore(db) as store:
        exps = store.experiments(include_incomplete=True)
        stored = len(store.runs(int(exps.id[0])))
    assert exps.status.tolist() == ["interrupted"]
    assert 3 <= stored < 10, f"the signal should land mid-run: {stored} of 10 runs stored"
    lines = err.strip().splitlines()
    assert lines == [
        f"trajbench: error: interrupted; experiment 1 kept as 'interrupted' with {stored} of 10 "
        "runs; `trajbench run --resume` with the same options continues it"
    ], err
    resumed = subprocess.run([sys.executable, "-c", RUN_SLOW, *args, "--resume"], cwd=REPO,
                             capture_output=True, text=True, timeout=120)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    with ResultsStore(db) as store:
        runs = store.runs(store.latest_experiment())
        assert store.experiments(include_incomplete=True).status.tolist() == ["complete"]
    assert len(runs) == 10 and not runs.duplicated(["trial", "planner", "seed"]).any()


def test_an_interrupt_reported_as_a_solver_failure_is_not_recorded_as_a_status() -> None:
    """CasADi turns a Ctrl-C into a failed solve; the planner base class re-raises it."""
    from tests.planners.crash_planner import BlockingPlanner

    planner = BlockingPlanner(fail_after_signal=True)
    t = np.linspace(0.0, 2.0, 5)
    keypoints = Keypoints(t, np.outer(np.sin(t), np.full(4, 0.2)), source="s")
    with interrupts.handling_interrupts(), pytest.raises(KeyboardInterrupt):
        planner.plan(keypoints, load_profile().limits, rng=np.random.default_rng(0))


def _killed_midway(config: ExperimentConfig, out: Path, keep: int) -> Path:
    """A results file as a run killed with SIGKILL leaves it: 'running', ``keep`` runs stored."""
    db = run_experiment(config, out, progress=False).db_path
    with ResultsStore(db) as store:
        store.conn.execute("UPDATE experiment SET status = 'running', finished_utc = NULL")
        store.conn.execute("DELETE FROM run WHERE id > ?", (keep,))
        store.conn.commit()
    return db


def test_an_interrupted_resume_says_the_experiment_is_kept(tmp_path: Path) -> None:
    config = ExperimentConfig(planners=("quintic",), subjects=("DEMO01",))
    db = _killed_midway(config, tmp_path, keep=2)

    def stop(record: object) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt, match="kept as 'interrupted' with 3 of 5 runs") as info:
        run_experiment(config, tmp_path, progress=False, resume=True, on_record=stop)
    assert "removed" not in str(info.value)
    with ResultsStore(db) as store:
        assert store.experiments(include_incomplete=True).status.tolist() == ["interrupted"]


@pytest.mark.shared
def test_an_interrupted_suite_names_the_suite_command_to_resume(
    shared_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The interrupt is injected after the first stored run (on_record), as Ctrl-C would land."""
    from trajbench import runner
    from trajbench.suite import SuiteConfig, run_suite

    real = runner.run_experiment

    def stop(record: object) -> None:
        raise KeyboardInterrupt

    def interrupted(*args: object, **kwargs: object):  # type: ignore[no-untyped-def]
        return real(*args, **{**kwargs, "on_record": stop})  # type: ignore[arg-type]

    monkeypatch.setattr(runner, "run_experiment", interrupted)
    config = SuiteConfig(str(shared_data / "ue_adl"), tasks=("drinking",), experiment=
                         ExperimentConfig(planners=("quintic",), subjects=("ADL001",), side="L",
                                          fit="record"))  # fmt: skip
    with pytest.raises(KeyboardInterrupt, match=r"`trajbench suite --resume` with the same"):
        run_suite(config, tmp_path, progress=False)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_die_with_a_killed_parent(tmp_path: Path) -> None:
    proc = _start_blocking_run(tmp_path / "res", "--workers", "2")
    workers = _children(proc.pid)
    assert len(workers) >= 2
    proc.kill()
    proc.communicate(timeout=10)
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and any(_alive(p) for p in workers):
        time.sleep(0.1)
    assert not [p for p in workers if _alive(p)], "pool workers outlived their parent"


def _run_count(db: Path) -> int:
    try:
        with sqlite3.connect(db, timeout=1) as conn:
            return int(conn.execute("SELECT COUNT(*) FROM run").fetchone()[0])
    except sqlite3.Error:
        return 0


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("workers", ["1", "2"])
def test_workers_die_with_a_parent_killed_while_they_start(tmp_path: Path, workers: str) -> None:
    """SIGKILL while the first worker is still importing, before any run is stored: the worker
    and multiprocessing's resource tracker end within a few seconds, not minutes."""
    out = tmp_path / "res"
    proc = subprocess.Popen([sys.executable, "-m", "trajbench.cli", *Q, "--workers", workers,
                             "--out", str(out)], cwd=REPO, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    family: set[int] = set()
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline and proc.poll() is None:
        family |= _children(proc.pid)
        spawned = [p for p in family if b"spawn_main" in _cmdline(p)]
        if spawned:
            break
        time.sleep(0.01)
    proc.kill()
    proc.wait(timeout=10)
    assert spawned, "no worker was started"
    assert _run_count(out / "results.sqlite") == 0, "killed before the first run was stored"
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and any(_alive(p) for p in family):
        time.sleep(0.1)
    left = [_cmdline(p).decode(errors="replace") for p in family if _alive(p)]
    for pid in (p for p in family if _alive(p)):  # leave no process behind a failed test
        os.kill(pid, signal.SIGKILL)
    assert not left, f"outlived their killed parent: {left}"


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")
    except OSError:
        return b""


def test_an_overconstrained_optimum_is_refused_before_it_is_solved() -> None:
    limits = load_profile().limits
    t = np.arange(60) * 0.01  # 60 keypoints, one at every sample of a 60-sample grid
    keypoints = Keypoints(t, np.outer(np.sin(3 * t), np.full(4, 0.3)), source="every-sample")
    assert "overconstrained" in overconstrained_reason(60, 60, rest_acceleration=True)
    assert overconstrained_reason(56, 60, rest_acceleration=True) == ""
    started = time.monotonic()
    with pytest.raises(Exception, match="overconstrained") as info:
        solve_min_jerk(keypoints, limits, dt=0.01, tolerance=0.0)
    assert info.value.status == Status.INFEASIBLE  # type: ignore[attr-defined]
    assert time.monotonic() - started < 1.0, "refused, not attempted"


# -- input that must not be ignored ------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("[rom.elbow_flex]\nmn = 20.0\nmx = 60.0\n", ("mn", "did you mean 'min'")),
        ("[rom.elbow_flx]\nmin = 20.0\n", ("elbow_flx", "did you mean 'elbow_flex'")),
        ('[rom.elbow_flex]\nmin = "abc"\n', ("rom.elbow_flex.min", "expected number")),
        ("speed_scal = 0.5\n", ("speed_scal", "did you mean 'speed_scale'")),
        ("[rom.elbow_flex]\nmin = nan\n", ("finite",)),
    ],
    ids=["misspelt-min-max", "misspelt-joint", "text-angle", "misspelt-speed", "nan"],
)
def test_a_patient_file_is_read_strictly(tmp_path: Path, text: str, words: tuple[str]) -> None:
    patient = tmp_path / "patient.toml"
    patient.write_text(text)
    assert_refused((*Q, "--patient", str(patient)), tmp_path / "out", "patient.toml", *words)


def test_a_binary_patient_file_is_an_input_error(tmp_path: Path) -> None:
    patient = tmp_path / "patient.toml"
    patient.write_bytes(bytes(range(256)) * 4)
    assert_refused((*Q, "--patient", str(patient)), tmp_path / "out", "not a text file")


def test_a_robot_profile_with_an_unknown_key_is_refused(tmp_path: Path) -> None:
    profile = tmp_path / "robot.toml"
    text = (REPO / "data" / "robots" / "rehab4dof.toml").read_text()
    profile.write_text(text.replace("v_safe = 60.0", "v_saf = 60.0", 1))
    assert_refused((*Q, "--robot", str(profile)), tmp_path / "out", "v_saf", "'v_safe'")


@pytest.mark.parametrize("planners", ["quintic,quintic", "quintic,quintic-v1"])
def test_a_planner_selected_twice_is_refused(tmp_path: Path, planners: str) -> None:
    args = ("run", "--planners", planners, "--subjects", "DEMO01", "--no-progress")
    assert_refused(args, tmp_path / "out", "selected twice")


@pytest.mark.parametrize("planners", ["", " ", "quintic,"])
def test_an_empty_planner_list_is_refused(tmp_path: Path, planners: str) -> None:
    args = ("run", "--planners", planners, "--subjects", "DEMO01", "--no-progress")
    assert_refused(args, tmp_path / "out", "planner")


def test_an_absurd_angle_is_refused_even_when_clamping(tmp_path: Path) -> None:
    table = tmp_path / "trial.csv"
    t = np.arange(0.0, 3.0, 0.01)
    rows = "\n".join(f"{x:.2f},0,0,{5000.0 if 1 < x < 1.5 else 60.0},0" for x in t)
    table.write_text("time [s],shoulder_hadd [deg],shoulder_flex [deg],elbow_flex [deg],"
                     "forearm_pronation [deg]\n" + rows + "\n")  # fmt: skip
    args = ("run", "--planners", "quintic", "--dataset", str(table), "--fit", "clamp",
            "--no-progress")  # fmt: skip
    assert_refused(args, tmp_path / "out", "elbow_flex", "not a joint angle")


def test_clamping_is_told_on_the_console(tmp_path: Path) -> None:
    table = tmp_path / "trial.csv"
    t = np.arange(0.0, 3.0, 0.01)
    rows = "\n".join(f"{x:.2f},0,0,{150.0 if 1 < x < 1.5 else 60.0},0" for x in t)
    table.write_text("time [s],shoulder_hadd [deg],shoulder_flex [deg],elbow_flex [deg],"
                     "forearm_pronation [deg]\n" + rows + "\n")  # fmt: skip
    code, err = invoke("run", "--planners", "quintic", "--dataset", str(table), "--fit", "clamp",
                       "--no-progress", "--no-report", "--out", str(tmp_path / "o"))  # fmt: skip
    assert code == 0, err
    assert "warning:" in err and "elbow_flex clipped to its max 145.0 deg" in err, err


# -- files that are not ours, and paths that cannot be used -----------------------------------


def _foreign_db(path: Path, ddl: str = "CREATE TABLE patients (id INTEGER, name TEXT)") -> bytes:
    conn = sqlite3.connect(path)
    with conn:
        conn.execute(ddl)
    conn.close()
    return path.read_bytes()


@pytest.mark.parametrize(
    "ddl",
    ["CREATE TABLE patients (id INTEGER, name TEXT)", "CREATE TABLE experiment (id, foo)"],
    ids=["own-table", "foreign-experiment-table"],
)
def test_export_of_a_foreign_database_is_refused_untouched(tmp_path: Path, ddl: str) -> None:
    db = tmp_path / "theirs.sqlite"
    before = _foreign_db(db, ddl)
    code, err = invoke("export", str(db))
    assert code == 2 and "no trajbench schema" in err and "Traceback" not in err, err
    assert db.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["theirs.sqlite"], "no -wal, no -shm"


def test_run_into_a_foreign_database_is_refused_untouched(tmp_path: Path) -> None:
    db = tmp_path / "results.sqlite"
    before = _foreign_db(db)
    code, err = invoke(*Q, "--out", str(tmp_path))
    assert code == 2 and "no trajbench schema" in err, err
    assert db.read_bytes() == before


def test_export_of_a_damaged_database_is_one_line(tmp_path: Path) -> None:
    out = tmp_path / "res"
    assert invoke(*Q, "--out", str(out))[0] == 0
    db = out / "results.sqlite"
    data = bytearray(db.read_bytes())
    rng = np.random.default_rng(3)
    for page in range(2, len(data) // 4096):
        data[page * 4096 + 100 : page * 4096 + 300] = rng.bytes(200)
    db.write_bytes(bytes(data))
    code, err = invoke("export", str(out))
    assert code == 2 and len(err.strip().splitlines()) == 1, err


def test_a_database_on_read_only_media_can_be_exported(tmp_path: Path) -> None:
    out = tmp_path / "res"
    assert invoke(*Q, "--out", str(out))[0] == 0
    mounted = False
    if os.geteuid() == 0:
        mounted = subprocess.run(["mount", "--bind", "-o", "ro", str(out), str(out)],
                                 capture_output=True).returncode == 0  # fmt: skip
        if mounted:
            subprocess.run(["mount", "-o", "remount,bind,ro", str(out)], check=True)
    else:
        out.chmod(0o555)
    try:
        with pytest.raises(OSError):
            (out / "probe").touch()  # the folder is really read-only
        code, err = invoke("export", str(out), "--format", "csv")
        assert code == 0, err
    finally:
        if mounted:
            subprocess.run(["umount", str(out)], check=True)
        else:
            out.chmod(0o755)


def test_export_of_an_unfinished_experiment_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "res"
    assert invoke(*Q, "--out", str(out))[0] == 0
    with ResultsStore(out / "results.sqlite") as store:
        store.conn.execute("UPDATE experiment SET status = 'running'")
        store.conn.commit()
    code, err = invoke("export", str(out), "--experiment", "1")
    assert code == 2 and "'running', not 'complete'" in err, err


def test_export_into_a_missing_folder_is_one_line(tmp_path: Path) -> None:
    out = tmp_path / "res"
    assert invoke(*Q, "--out", str(out))[0] == 0
    code, err = invoke("export", str(out), "--out", str(tmp_path / "no" / "such" / "m.csv"))
    assert code == 2 and "does not exist" in err, err
    assert not (tmp_path / "no").exists()


def test_results_folder_under_a_file_is_one_line(tmp_path: Path) -> None:
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    code, err = invoke(*Q, "--out", str(blocker / "sub"))
    assert code == 2 and "is a file, not a folder" in err, err


def test_results_folder_that_cannot_be_created_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A read-only parent (injected: the tests may run as root, who may write anywhere)."""

    def refuse(self: Path, *args: object, **kwargs: object) -> None:
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "mkdir", refuse)
    code, err = invoke(*Q, "--out", str(tmp_path / "ro" / "x"))
    assert code == 2 and "Permission denied" in err, err


@pytest.mark.parametrize(
    ("content", "words"),
    [(bytes(range(256)) * 8, "not a text file"), (None, "planners.quintic.runs")],
    ids=["binary", "runs-not-a-number"],
)
def test_a_bad_baseline_is_one_line(tmp_path: Path, content: bytes | None, words: str) -> None:
    import json

    out = tmp_path / "res"
    assert invoke(*Q, "--out", str(out))[0] == 0
    baseline = tmp_path / "baseline.json"
    if content is None:
        doc = json.loads((REPO / "reports" / "baseline" / "demo.json").read_text())
        doc["planners"]["quintic"]["runs"] = "x"
        baseline.write_text(json.dumps(doc))
    else:
        baseline.write_bytes(content)
    code, err = invoke("check", str(out), "--baseline", str(baseline))
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1, err


def test_the_summary_after_resume_counts_every_run(tmp_path: Path) -> None:
    config = ExperimentConfig(planners=("quintic", "spline"), subjects=("DEMO01",))
    _killed_midway(config, tmp_path, keep=4)
    resumed = run_experiment(config, tmp_path, progress=False, resume=True)
    assert len(resumed.records) == 10, "the experiment's records, not only this session's"
    assert sorted((r.trial, r.planner) for r in resumed.records) == sorted(
        (t, p) for t in {r.trial for r in resumed.records} for p in ("quintic", "spline")
    )


def test_store_errors_are_input_errors(tmp_path: Path) -> None:
    with ResultsStore(tmp_path / "r.sqlite") as store, pytest.raises(InputError, match="reserved"):
        store.add_execution(1, "plan", [])


def test_run_with_a_validation_that_fails_exits_1_with_a_count(tmp_path: Path) -> None:
    """`run --validate link` against no robot: the plans are stored, the exit code says that
    the validation could not be done, with a count."""
    key = tmp_path / "link.key"
    assert invoke("robot", "keygen", str(key))[0] == 0
    code, err = invoke(*Q, "--validate", "link", "--link", "udp://127.0.0.1:9", "--key-file",
                       str(key), "--out", str(tmp_path / "o"))  # fmt: skip
    assert code == 1, err
    assert "5 of 5 runs could not be validated on link" in err, err
    with ResultsStore(tmp_path / "o" / "results.sqlite") as store:
        assert len(store.runs(store.latest_experiment())) == 5, "the plans are kept"


def test_a_sweep_with_points_without_a_result_exits_1_with_a_count(tmp_path: Path) -> None:
    """The plans toppra retimes have no jerk-cost optimum: an objective no run can give."""
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('name = "s"\nplanner = "toppra"\nsubjects = ["DEMO01"]\n'
                     'objective = "jerk_cost_ratio"\nobjective_joint = "all"\n'
                     '[space]\nhold_duration = [false]\n')  # fmt: skip
    code, err = invoke("sweep", str(sweep), "--out", str(tmp_path / "o"), "--no-progress")
    assert code == 1, err
    assert "1 of 1 sweep points have no run with a result" in err, err


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_ray_workers_die_with_a_killed_parent(tmp_path: Path) -> None:
    """Ray's processes (its GCS, raylet, agents and task workers) end once the driver is killed:
    Ray's reaper notices the driver's death; measured here within about a minute."""
    pytest.importorskip("ray")
    proc = _start_blocking_run(tmp_path / "res", "--executor", "ray", "--workers", "2")
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline and len(_children(proc.pid)) < 4:
        time.sleep(0.5)  # Ray's head processes and its task workers
    family = _children(proc.pid)
    assert len(family) >= 4, f"Ray did not start its processes: {family}"
    proc.kill()
    proc.communicate(timeout=10)
    deadline = time.monotonic() + RAY_REAP_S
    while time.monotonic() < deadline and any(_alive(p) for p in family):
        time.sleep(1.0)
    assert not [p for p in family if _alive(p)], "Ray's processes outlived their driver"


# -- refused before any work -------------------------------------------------------------------

UE_ADL = Path("/work/shared/data/ue_adl")
"""The UE-ADL recordings (raw markers and static trials), where this machine has them."""

needs_ue_adl = pytest.mark.skipif(not UE_ADL.is_dir(), reason="needs the UE-ADL recordings")


def test_validate_link_without_a_link_is_refused_before_planning(tmp_path: Path) -> None:
    assert_refused((*Q, "--validate", "link"), tmp_path / "n47", "--link", "udp://")


@needs_ue_adl
@pytest.mark.parametrize(
    ("out", "words"),
    [("missing/a.csv", ("missing", "does not exist")), ("a.txt", ("a.txt", ".csv or .xlsx"))],
    ids=["missing-folder", "bad-suffix"],
)
def test_angles_into_an_unusable_out_is_one_line_before_work(
    tmp_path: Path, out: str, words: tuple[str, ...]
) -> None:
    """The output is checked first: with a marker file that does not exist either, the error
    is about the output."""
    subject = UE_ADL / "ADL001"
    for markers in (subject / "ADL001AR1.csv", tmp_path / "no-such-trial.csv"):
        code, err = invoke("data", "angles", str(markers), "--markerset", "ue_adl",
                           "--static", str(subject / "ADL001_static.csv"),
                           "--out", str(tmp_path / out))  # fmt: skip
        assert code == 2, err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("trajbench: error:"), err
        assert all(w in lines[0] for w in words) and "field out" in lines[0], err
        assert list(tmp_path.iterdir()) == [], "nothing written"


@needs_ue_adl
def test_a_static_trial_of_another_subject_is_named_as_the_likely_cause(tmp_path: Path) -> None:
    """ADL001's trial with ADL002's static trial: the forearm cluster is off in every frame."""
    out = tmp_path / "a.csv"
    code, err = invoke("data", "angles", str(UE_ADL / "ADL001" / "ADL001AR1.csv"),
                       "--markerset", "ue_adl",
                       "--static", str(UE_ADL / "ADL002" / "ADL002_static.csv"),
                       "--out", str(out))  # fmt: skip
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "static trial is likely of another subject" in lines[0], err
    found = re.search(r"segment lengths differ by up to (\d+) mm \(forearm (\d+) mm here, "
                      r"(\d+) mm in the static trial", lines[0])  # fmt: skip
    assert found, err
    assert int(found[1]) > 10 and abs(abs(int(found[2]) - int(found[3])) - int(found[1])) <= 1, err
    assert not out.exists()


def test_a_huge_table_is_refused_by_its_size_before_it_is_read(tmp_path: Path) -> None:
    from trajbench.data.rawtable import MAX_TABLE_BYTES

    big = tmp_path / "big.csv"
    with big.open("wb") as fh:
        fh.truncate(2**30)  # sparse: a gigabyte of NUL bytes, no disk used
    args = ("run", "--planners", "quintic", "--dataset", str(big), "--no-progress")
    line = assert_refused(args, tmp_path / "out", "big.csv", "1.0 GiB", "64.0 MiB")
    assert str(MAX_TABLE_BYTES) in line


def test_binary_content_in_a_table_is_one_line(tmp_path: Path) -> None:
    table = tmp_path / "nul.csv"
    table.write_bytes(b"\0" * 200_000)  # one line longer than the csv module's field limit
    args = ("run", "--planners", "quintic", "--dataset", str(table), "--no-progress")
    assert_refused(args, tmp_path / "out", "nul.csv", "line 1", "not a line of a CSV table")


@pytest.mark.parametrize("command", ["serve", "proxy"])
def test_a_link_duration_beyond_the_bound_is_one_line(tmp_path: Path, command: str) -> None:
    from trajbench.validate.link.service import MAX_DURATION_S, check_duration

    assert check_duration(MAX_DURATION_S) == MAX_DURATION_S
    with pytest.raises(InputError, match="366 days"):
        check_duration(MAX_DURATION_S + 1.0)

    key = tmp_path / "key"
    key.write_text("00" * 32)
    key.chmod(0o600)
    extra = (
        ("--key-file", str(key), "--port", "0")
        if command == "serve"
        else ("--listen", "127.0.0.1:0", "--target", "127.0.0.1:9")
    )
    code, err = invoke("robot", command, *extra, "--duration-s", "1e308")
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "duration-s" in lines[0], err
    assert f"{MAX_DURATION_S:.0f} s" in lines[0], err


def test_compare_takes_a_comma_separated_string_as_the_cli_does(tmp_path: Path) -> None:
    import trajbench

    result = trajbench.compare("demo", planners="quintic", subjects="DEMO01", out=tmp_path / "r")
    assert list(result.summary.index) == ["quintic"]
    assert {(trial.split("/")[0], planner) for trial, planner, _ in result.plans} == {
        ("DEMO01", "quintic")
    }
    two = trajbench.compare("demo", planners="quintic, spline", subjects=["DEMO01"],
                            out=tmp_path / "r2")  # fmt: skip
    assert sorted(two.summary.index) == ["quintic", "spline"]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"planners": 5}, "planners"),
        ({"planners": ["quintic", None]}, "planners"),
        ({"planners": b"quintic"}, "planners"),
        ({"planners": []}, "planners"),
        ({"subjects": 1}, "subjects"),
    ],
    ids=["int", "list-with-none", "bytes", "empty", "int-subjects"],
)
def test_compare_refuses_ids_of_another_type(
    tmp_path: Path, kwargs: dict[str, object], field: str
) -> None:
    import trajbench

    with pytest.raises(InputError, match=f"field {field}"):
        trajbench.compare("demo", out=tmp_path / "r", **kwargs)  # type: ignore[arg-type]
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    ("name", "shown"),
    [("a\nb.csv", "a\\nb.csv"), ("a\rb.csv", "a\\rb.csv"), ("a\x1b[31mb.csv", "a\\x1b[31mb.csv"),
     ("a\u2028b.csv", "a\\u2028b.csv"), ("é\tb.csv", "é\\tb.csv")],
    ids=["newline", "carriage-return", "terminal-escape", "line-separator", "tab"],
)  # fmt: skip
@pytest.mark.parametrize("command", ["run", "export", "angles"])
def test_a_path_with_control_characters_is_escaped_in_the_one_error_line(
    tmp_path: Path, name: str, shown: str, command: str
) -> None:
    missing = str(tmp_path / name)
    args = {
        "run": ("run", "--planners", "quintic", "--dataset", missing, "--no-progress",
                "--out", str(tmp_path / "o")),
        "export": ("export", missing),
        "angles": ("data", "angles", str(tmp_path / "m.csv"), "--markerset", "ue_adl",
                   "--out", str(tmp_path / name / "a.csv")),
    }[command]  # fmt: skip
    code, err = invoke(*args)
    assert code == 2, err
    assert err.endswith("\n") and err.count("\n") == 1, f"one line: {err!r}"
    assert err.startswith("trajbench: error:") and shown in err, err
    assert not any(c in err[:-1] for c in "\n\r\x1b\u2028\t"), repr(err)
