"""The JointTrajectoryController's acceptance rules on exported plans: each rule caught with the
plan and rule named, Humble's and Jazzy's defaults, the JSON export's warning and refusal; the
ROS 2 topic names."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from trajbench.cli import main
from trajbench.errors import InputError
from trajbench.ros.jtc import FLOAT_EPSILON, Controller, check
from trajbench.ros.topics import dataset_token, plan_topic, state_topic, token
from trajbench.types import JOINT_NAMES


def point(t_ns: int, v: float = 0.0) -> dict[str, Any]:
    return {"positions": [0.1, 0.2, 0.3, 0.4], "velocities": [v, 0.0, 0.0, 0.0],
            "accelerations": [0.0] * 4, "effort": [],
            "time_from_start": {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9}}  # fmt: skip


def message(n: int = 3) -> dict[str, Any]:
    return {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
            "joint_names": list(JOINT_NAMES),
            "points": [point(i * 10_000_000) for i in range(n)]}  # fmt: skip


JAZZY = Controller.defaults("jazzy")


def rules(msg: dict[str, Any], controller: Controller = JAZZY, **kw: Any) -> list[str]:
    return [v.rule for v in check(msg, controller, **kw)]


def test_a_valid_trajectory_is_accepted() -> None:
    assert rules(message()) == []
    assert rules(message(1)) == [], "one point is a trajectory"


@pytest.mark.parametrize(
    ("change", "rule"),
    [
        (lambda m: m.update(joint_names=[]), "joint_names"),
        (lambda m: m["joint_names"].__setitem__(0, "wrist"), "joint_names"),
        (lambda m: m.update(joint_names=list(JOINT_NAMES[:3])), "joint_names"),
        (lambda m: m.update(points=[]), "points"),
        (lambda m: m["points"][2].update(time_from_start={"sec": 0, "nanosec": 10_000_000}),
         "time_from_start"),
        (lambda m: m["points"][1]["positions"].pop(), "positions"),
        (lambda m: m["points"][1].update(velocities=[0.0] * 3), "velocities"),
        (lambda m: m["points"][0].update(accelerations=[0.0] * 5), "accelerations"),
        (lambda m: m["points"][0].update(effort=[1.0] * 4), "effort"),
        (lambda m: m["points"][-1]["velocities"].__setitem__(2, 2 * FLOAT_EPSILON),
         "final_velocity"),
    ],
)  # fmt: skip
def test_each_rule_is_named(change: Any, rule: str) -> None:
    msg = copy.deepcopy(message())
    change(msg)
    assert rules(msg)[0] == rule, "the broken rule is named first"


def test_empty_velocities_and_a_final_velocity_within_float_epsilon_pass() -> None:
    msg = message()
    for p in msg["points"]:
        p["velocities"], p["accelerations"] = [], []
    assert rules(msg) == []
    msg = message()
    msg["points"][-1]["velocities"][0] = FLOAT_EPSILON
    assert rules(msg) == []


def test_humble_allows_a_moving_end_and_jazzy_does_not() -> None:
    msg = message()
    msg["points"][-1]["velocities"][0] = 0.1
    assert rules(msg, Controller.defaults("humble")) == []
    assert rules(msg, Controller.defaults("jazzy")) == ["final_velocity"]
    allowed = Controller.defaults("jazzy", allow_nonzero_end_velocity=True)
    assert rules(msg, allowed) == []
    with pytest.raises(InputError, match="unknown ROS 2 release 'iron'"):
        Controller.defaults("iron")


def test_a_stamp_that_ends_in_the_past_is_refused_and_zero_means_now() -> None:
    msg = message()
    assert rules(msg, now_ns=10**18) == []
    msg["header"]["stamp"] = {"sec": 5, "nanosec": 0}
    assert rules(msg, now_ns=10**18) == ["stamp"]
    assert rules(msg, now_ns=5 * 10**9) == [], "ends 20 ms after now"


def test_the_json_export_names_refused_plans_and_can_refuse(replayed: Path,
                                                            tmp_path: Path) -> None:  # fmt: skip
    out = tmp_path / "json"
    result = CliRunner().invoke(main, ["export", str(replayed), "--trajectories", "--format",
                                       "json", "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    doc = json.loads(next(out.glob("*quintic*.json")).read_text(encoding="utf-8"))
    moving = max(abs(v) for v in doc["points"][-1]["velocities"])
    assert moving > FLOAT_EPSILON, "the stored plans end with finite-difference velocities"
    assert "DEMO01/DR1 quintic seed 0" in result.stderr and "final_velocity" in result.stderr
    assert "2 of 2 plans would be refused" in result.stderr
    humble = CliRunner().invoke(main, ["export", str(replayed), "--trajectories", "--format",
                                       "json", "--out", str(tmp_path / "h"), "--ros-release",
                                       "humble"])  # fmt: skip
    assert humble.exit_code == 0 and "refused" not in humble.stderr
    never = tmp_path / "never"
    args = ["export", str(replayed), "--trajectories", "--format", "json", "--out", str(never)]
    refused = CliRunner().invoke(main, [*args, "--ros-check", "refuse"])
    assert refused.exit_code == 1 and "nothing written" in refused.stderr
    assert not never.exists()


def test_topic_names_are_valid_ros_names() -> None:
    assert token("ppo-ablation-full") == "ppo_ablation_full"
    assert token("001") == "_001" and token("a__b") == "a_b"
    assert dataset_token("demo") == "demo"
    assert dataset_token("ue-adl:../shared/data/ue_adl") == "ue_adl"
    assert dataset_token("examples/data/drinking_keypoints.csv,units=deg") == "drinking_keypoints"
    topic = plan_topic("demo", "DEMO01/DR1", "ppo-ablation-full", 2)
    assert topic == "/trajbench/demo/DEMO01/DR1/ppo_ablation_full/s2/joint_trajectory"
    assert state_topic(topic, "mujoco-servo") == (
        "/trajbench/demo/DEMO01/DR1/ppo_ablation_full/s2/joint_states/mujoco_servo"
    )
