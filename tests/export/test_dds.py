"""JointTrajectory and JointState over DDS (cyclonedds, loopback only): the bytes equal rosbags'
ROS 2 serializer, an independent process (the ``cyclonedds subscribe`` CLI) decodes a plan sent
on ``rt/<topic>``, and ``trajbench robot ros2`` against the simulated robot (the MuJoCo model in
another process) stores the executed reading the model gives."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from trajbench.cli import main
from trajbench.derivatives import finite_differences
from trajbench.export import joint_trajectory, stored_plans
from trajbench.robot import load_profile
from trajbench.ros.jtc import Controller
from trajbench.store import ResultsStore
from trajbench.types import JOINT_NAMES, Trajectory
from trajbench.validate.mujoco_model import ExoModel
from trajbench.validate.replay import replay

pytest.importorskip("cyclonedds")
pytest.importorskip("rosbags")

from trajbench.ros import dds, messages

CLI_TIMEOUT_S = 60.0
REPLAY_ATOL = 1e-12
"""The same replay in two processes agrees to rounding (a few ulp) [rad, N m]."""
DOMAIN = 100 + os.getpid() % 100
"""A domain of this test process's own (loopback, unicast)."""


def plans(replayed: Path) -> dict[str, object]:
    with ResultsStore(replayed / "results.sqlite", readonly=True) as store:
        return {p.planner: p for p in stored_plans(store, 1)}


@pytest.mark.parametrize("release", ["humble", "jazzy"])
def test_dds_bytes_equal_rosbags_ros2_serializer(replayed: Path, release: str) -> None:
    types = messages.typestore(release)
    for plan in plans(replayed).values():
        doc = joint_trajectory(plan)  # type: ignore[arg-type]
        ours = dds.to_ros_bytes(dds.trajectory_sample(doc))
        assert ours == messages.serialize(messages.joint_trajectory(doc, types), types)
        assert dds.trajectory_document(dds.types().JointTrajectory.deserialize(ours)) == doc
        q, qd = plan.q[7], plan.qd[7]  # type: ignore[attr-defined]
        state = dds.state_sample(1_700_000_000_123_456_789, list(JOINT_NAMES), q, qd, [1.5] * 4)
        want = messages.joint_state(1_700_000_000_123_456_789, JOINT_NAMES, q, qd, [1.5] * 4,
                                    types)  # fmt: skip
        assert dds.to_ros_bytes(state) == messages.serialize(want, types)


def test_the_domain_binds_the_loopback_only() -> None:
    xml = dds.config_xml()
    assert '<NetworkInterface address="127.0.0.1"/>' in xml
    assert "<AllowMulticast>false</AllowMulticast>" in xml and '<Peer address="127.0.0.1"/>' in xml
    with pytest.raises(Exception, match="IPv4"):
        dds.config_xml("eth0")
    assert dds.dds_topic("/joint_states") == "rt/joint_states"
    with pytest.raises(Exception, match="ROS 2 topic"):
        dds.dds_topic("joint states")


def _cyclonedds_cli() -> str:
    cli = Path(sys.executable).with_name("cyclonedds")
    if not cli.exists():
        pytest.skip("the cyclonedds CLI is not beside this Python")
    return str(cli)


def test_cyclonedds_subscribe_decodes_a_plan_in_another_process(replayed: Path) -> None:
    plan = plans(replayed)["toppra"]
    doc = joint_trajectory(plan)  # type: ignore[arg-type]
    topic = "/joint_trajectory_controller/joint_trajectory"
    env = {**os.environ, "CYCLONEDDS_URI": dds.config_xml(), "COLUMNS": "400"}
    sub = subprocess.Popen([_cyclonedds_cli(), "subscribe", "-i", str(DOMAIN + 1), "--color",
                            "none", dds.dds_topic(topic)], stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, env=env)  # fmt: skip
    lines: list[str] = []
    done = threading.Event()

    def read() -> None:
        assert sub.stdout is not None
        for line in sub.stdout:
            lines.append(line)
            if line.startswith(")"):  # the end of one JointTrajectory_(...) sample
                done.set()
                return

    threading.Thread(target=read, daemon=True).start()
    node = dds.Node(DOMAIN + 1)
    writer = node.writer(topic, dds.types().JointTrajectory)
    deadline = time.monotonic() + CLI_TIMEOUT_S
    try:
        while not done.is_set() and time.monotonic() < deadline:
            writer.write(dds.trajectory_sample(doc))  # until the CLI has discovered the type
            done.wait(0.5)
    finally:
        sub.terminate()
        sub.communicate(timeout=10)
    text = "".join(lines)
    assert done.is_set(), text[-2000:]
    assert "JointTrajectory_(" in text
    flat = " ".join(text.split())
    positions = [[float(v) for v in m.split(",") if v.strip()]
                 for m in re.findall(r"positions=\[([^\]]*)\]", flat)]  # fmt: skip
    velocities = [[float(v) for v in m.split(",") if v.strip()]
                  for m in re.findall(r"velocities=\[([^\]]*)\]", flat)]  # fmt: skip
    assert len(positions) == len(doc["points"]) == len(velocities)
    for i, (p, v, want) in enumerate(zip(positions, velocities, doc["points"], strict=True)):
        assert p == want["positions"] and v == want["velocities"], f"point {i}"
    assert re.findall(r"joint_names=\[([^\]]*)\]", flat)[0].replace("'", "").replace(" ", "") \
        == ",".join(JOINT_NAMES)  # fmt: skip


def _stop(sim: subprocess.Popen[str], reader: threading.Thread) -> None:
    sim.terminate()
    sim.wait(timeout=10)
    reader.join(timeout=10)


def _start_sim(
    domain: int, *args: str
) -> tuple[subprocess.Popen[str], list[str], threading.Thread]:
    cmd = [sys.executable, "-m", "trajbench.cli", "robot", "ros2-sim", "--domain-id",
           str(domain), "--pace", "fast", "--duration-s", "120", *args]  # fmt: skip
    sim = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []

    def read() -> None:
        assert sim.stdout is not None
        lines.extend(sim.stdout)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    deadline = time.monotonic() + CLI_TIMEOUT_S
    while not any("joint_trajectory in" in line for line in lines):
        assert time.monotonic() < deadline and sim.poll() is None, "".join(lines)
        time.sleep(0.1)
    return sim, lines, reader


def test_robot_ros2_closes_the_loop_with_the_simulated_robot(replayed: Path,
                                                            tmp_path: Path) -> None:  # fmt: skip
    import shutil

    results = tmp_path / "results"
    shutil.copytree(replayed, results)
    plan = plans(results)["toppra"]
    sim, lines, reader = _start_sim(DOMAIN + 2, "--ros-release", "humble")
    try:
        result = CliRunner().invoke(main, ["robot", "ros2", str(results), "--run",
                                           str(plan.run_id), "--domain-id", str(DOMAIN + 2),  # type: ignore[attr-defined]
                                           "--ros-release", "humble"])  # fmt: skip
    finally:
        _stop(sim, reader)
    assert result.exit_code == 0, result.output + "".join(lines)
    assert "on the plan's grid" in result.output and "stored as 'ros2'" in result.output
    with ResultsStore(results / "results.sqlite", readonly=True) as store:
        dt, q = store.trajectory(plan.run_id, "ros2")  # type: ignore[attr-defined,misc]
        torque = store.series(plan.run_id, "ros2")  # type: ignore[attr-defined]
        metrics = store.metrics(1, source="ros2")
        model = ExoModel(profile=load_profile("rehab4dof"), limits=store.limits(1))
    want = replay(Trajectory(dt, plan.q), model, mode="pneumatic")  # type: ignore[attr-defined]
    np.testing.assert_allclose(q, want.executed.q, rtol=0, atol=REPLAY_ATOL,
                               err_msg="the model's motion, sample for sample")  # fmt: skip
    for j in range(4):
        np.testing.assert_allclose(torque[("torque", str(j + 1))][1], want.torque[:, j], rtol=0,
                                   atol=REPLAY_ATOL * 1e3)  # fmt: skip
    rms = metrics[(metrics.metric == "exec_rms_err") & (metrics.joint == "all")].value.item()
    assert rms == pytest.approx(float(np.sqrt(np.mean((want.executed.q - plan.q) ** 2))))  # type: ignore[attr-defined]
    assert "exec_saturated_time" not in set(metrics.metric), "JointState carries no saturation"
    bag = tmp_path / "bag"
    export = CliRunner().invoke(main, ["export", str(results), "--format", "mcap", "--out",
                                       str(bag), "--ros-release", "humble"])  # fmt: skip
    assert export.exit_code == 0, export.output
    from trajbench.ros.bag import read_metadata

    (entry,) = [p for p in read_metadata(bag)["plans"] if p["run"] == plan.run_id]  # type: ignore[attr-defined]
    assert [e["source"] for e in entry["executed"]] == ["mujoco", "ros2"]
    assert entry["executed"][1]["topic"].endswith("/joint_states/ros2")
    assert finite_differences(q, dt).qd.shape == q.shape


def test_a_plan_the_controller_refuses_is_refused_by_both_ends(replayed: Path) -> None:
    plan = plans(replayed)["toppra"]
    doc = joint_trajectory(plan)  # type: ignore[arg-type]
    refused = CliRunner().invoke(main, ["robot", "ros2", str(replayed), "--run",
                                        str(plan.run_id), "--domain-id", str(DOMAIN + 3)])  # type: ignore[attr-defined]  # fmt: skip
    assert refused.exit_code == 1 and "final_velocity" in refused.output
    assert "not sent" in refused.output
    sim, lines, reader = _start_sim(DOMAIN + 3)  # Jazzy's defaults
    try:
        node = dds.Node(DOMAIN + 3)
        writer = node.writer("/joint_trajectory_controller/joint_trajectory",
                             dds.types().JointTrajectory)  # fmt: skip
        dds.wait_matched(writer, CLI_TIMEOUT_S, "the simulated robot")
        writer.write(dds.trajectory_sample(doc))
        deadline = time.monotonic() + CLI_TIMEOUT_S
        while not any("refused" in line for line in lines) and time.monotonic() < deadline:
            time.sleep(0.1)
    finally:
        _stop(sim, reader)
    text = "".join(lines)
    assert "refused a trajectory of" in text and "final_velocity" in text, text
    assert "0 executed, 1 refused" in text
    assert Controller.defaults("jazzy").allow_nonzero_velocity_at_trajectory_end is False
