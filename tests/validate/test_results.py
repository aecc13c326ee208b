"""Validation of stored plans: MuJoCo replay results land in the store beside the plan's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.helpers import REPO
from trajbench.errors import InputError
from trajbench.experiment import ExperimentConfig
from trajbench.metrics.catalogue import CATALOGUE
from trajbench.runner import run_experiment
from trajbench.store import ResultsStore
from trajbench.validate.results import RENDER_FILE, validate_results

TRACKING_BOUND_RAD = np.deg2rad(1.0)  # pneumatic replay of a human-paced demo plan


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("validate")
    config = ExperimentConfig(planners=("quintic", "spline"), subjects=("DEMO01",))
    return run_experiment(config, out, progress=False).db_path


def test_replay_of_every_run_is_stored(results: Path) -> None:
    summary = validate_results(results, progress=False)
    assert summary.source == "mujoco" and summary.runs == 10 and not summary.failed
    assert (results.parent / RENDER_FILE).stat().st_size > 10_000
    assert any(p.suffix == ".xml" for p in summary.files)
    with ResultsStore(results) as store:
        eid = store.latest_experiment()
        df = store.metrics(eid, source="mujoco")
        runs = store.runs(eid)
        assert set(df.run_id) == set(runs.id)
        assert set(df.metric) <= set(CATALOGUE), set(df.metric) - set(CATALOGUE)
        executed = {m for m, spec in CATALOGUE.items() if spec.source == "execution"}
        assert executed <= set(df.metric), f"catalogued, never stored: {executed - set(df.metric)}"
        assert set(store.metrics(eid).metric) <= set(CATALOGUE)
        rms = df[(df.metric == "exec_rms_err") & (df.joint != "all")].value
        assert (rms < TRACKING_BOUND_RAD).all(), rms.max()
        run_id = int(runs.id[0])
        dt, executed = store.trajectory(run_id, "mujoco")
        _, planned = store.trajectory(run_id, "plan")
        assert executed.shape == planned.shape and dt == 0.01
        series = store.series(run_id, "mujoco")
        assert {("tracking_error", str(j)) for j in range(1, 5)} <= set(series)


def test_servo_mode_is_stored_beside_the_pneumatic_one(results: Path) -> None:
    summary = validate_results(results, mode="servo", planners=["spline"], render=False,
                               progress=False)  # fmt: skip
    assert summary.source == "mujoco-servo" and summary.runs == 5
    with ResultsStore(results) as store:
        df = store.metrics(store.latest_experiment(), source="mujoco-servo")
    assert set(df.planner) == {"spline"}


def test_unknown_planner_is_an_input_error(results: Path) -> None:
    with pytest.raises(InputError, match="no runs of"):
        validate_results(results, planners=["ppo-nonexistent"], progress=False)


def test_link_needs_an_address(results: Path) -> None:
    with pytest.raises(InputError, match="udp://"):
        validate_results(results, source="link", progress=False)


SERVER_START_TIMEOUT_S = 60.0


def test_run_validate_link_streams_every_plan_to_a_robot(tmp_path: Path) -> None:
    """`trajbench run --validate link` against `trajbench robot serve` in lock-step, on loopback."""
    import re
    import subprocess
    import sys
    import threading

    from click.testing import CliRunner

    from trajbench.cli import main

    key_file = tmp_path / "link.key"
    assert CliRunner().invoke(main, ["robot", "keygen", str(key_file)]).exit_code == 0
    server = subprocess.Popen(
        [sys.executable, "-m", "trajbench.cli", "robot", "serve", "--port", "0",
         "--key-file", str(key_file), "--lockstep", "--duration-s", "240"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    try:
        first: list[str] = []  # the server prints its address once it listens
        reader = threading.Thread(target=lambda: first.append(server.stdout.readline()))
        reader.start()
        reader.join(SERVER_START_TIMEOUT_S)
        match = re.search(r"udp://[0-9.]+:[0-9]+", first[0] if first else "")
        assert match, f"server did not start: {first}"
        demo_file = REPO / "data" / "demo" / "DEMO01DR1angles.csv"
        out = tmp_path / "res"
        result = CliRunner().invoke(main, [
            "run", "--planners", "spline", "--dataset", str(demo_file), "--out", str(out),
            "--validate", "link", "--link", match.group(0), "--key-file", str(key_file),
            "--no-progress", "--no-report"])  # fmt: skip
        assert result.exit_code == 0, result.output
        assert "validated 1 of 1 runs over the robot link udp://" in result.output, result.output
        wrong = tmp_path / "wrong.key"
        assert CliRunner().invoke(main, ["robot", "keygen", str(wrong)]).exit_code == 0
        bad = CliRunner().invoke(main, [
            "validate", str(out), "--link", match.group(0), "--key-file", str(wrong),
            "--no-progress", "--no-report"])  # fmt: skip
        assert bad.exit_code == 1, bad.output
        assert "validated 0 of 1 runs over the robot link" in bad.output, bad.output
        assert "1 of 1 runs could not be validated on link" in bad.stderr, bad.stderr
    finally:
        server.terminate()
        server.communicate(timeout=10)
    with ResultsStore(out / "results.sqlite") as store:
        df = store.metrics(store.latest_experiment(), source="link")
    assert set(df.metric) <= set(CATALOGUE), set(df.metric) - set(CATALOGUE)
    assert {m for m in CATALOGUE if m.startswith("link_")} <= set(df.metric), "catalogue is current"
    values = {(r.joint, r.metric): r.value for r in df.itertuples()}
    assert values[("all", "link_sent")] > 500 and values[("all", "link_lost")] == 0
    assert max(values[(str(j), "exec_rms_err")] for j in range(1, 5)) < TRACKING_BOUND_RAD
