"""``trajbench export --format mcap``: the bag read back by two independent readers (rosbags'
AnyReader and mcap-ros2-support) holds every value of the JSON export and of the stored
executed motions, with the metadata; bad input writes nothing."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from trajbench.cli import main
from trajbench.derivatives import finite_differences
from trajbench.ros.jtc import Controller, check
from trajbench.store import ResultsStore, to_json
from trajbench.types import JOINT_NAMES

pytest.importorskip("rosbags")
pytest.importorskip("mcap_ros2")

NS = 1_000_000_000


def invoke(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, list(args), catch_exceptions=False)
    return result.exit_code, result.stdout, result.stderr


@pytest.fixture(scope="module")
def bag(replayed: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("bag") / "bag"
    code, stdout, err = invoke("export", str(replayed), "--format", "mcap", "--out", str(out))
    assert code == 0, err
    assert "wrote 2 plans" in stdout
    return out


@pytest.fixture(scope="module")
def json_export(replayed: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("json")
    code, _stdout, err = invoke("export", str(replayed), "--trajectories", "--format", "json",
                                "--out", str(out))  # fmt: skip
    assert code == 0, err
    return out


def read_rosbags(bag: Path) -> dict[str, list[tuple[int, Any]]]:
    """Topic -> [(log time, message)] by rosbags' AnyReader."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([bag]) as reader:
        for connection, timestamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append(
                (timestamp, reader.deserialize(raw, connection.msgtype))
            )
    return out


def read_mcap(bag: Path) -> tuple[dict[str, list[tuple[int, Any]]], dict[str, dict[str, str]]]:
    """Topic -> [(log time, message)] and the metadata records, by mcap-ros2-support."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (mcap_file,) = bag.glob("*.mcap")
    out: dict[str, list[tuple[int, Any]]] = {}
    with mcap_file.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append((message.log_time, decoded))
        fh.seek(0)
        metadata = {m.name: dict(m.metadata) for m in make_reader(fh).iter_metadata()}
    return out, metadata


def load_yaml(text: str) -> Any:
    from ruamel.yaml import YAML  # rosbags' YAML library

    return YAML(typ="safe").load(text)


def metadata_of(bag: Path) -> dict[str, Any]:
    doc = load_yaml((bag / "metadata.yaml").read_text(encoding="utf-8"))
    return dict(json.loads(doc["rosbag2_bagfile_information"]["custom_data"]["trajbench"]))


def seconds(duration: Any) -> int:
    return int(duration.sec) * NS + int(duration.nanosec)


def test_two_readers_see_every_value_of_the_json_export(bag: Path, json_export: Path) -> None:
    meta = metadata_of(bag)
    topics = {p["run"]: p["topic"] for p in meta["plans"]}
    index = pd.read_csv(json_export / "index.csv")
    assert sorted(topics) == sorted(index.run), "one topic per exported plan"
    by_reader = {"rosbags": read_rosbags(bag), "mcap-ros2-support": read_mcap(bag)[0]}
    compared = 0
    for run, file in zip(index.run, index.file, strict=True):
        doc = json.loads((json_export / file).read_text(encoding="utf-8"))
        for reader, messages in by_reader.items():
            ((_t, msg),) = messages[topics[run]]
            assert list(msg.joint_names) == doc["joint_names"] == list(JOINT_NAMES), reader
            assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (
                0, 0, ""), reader  # fmt: skip
            assert len(msg.points) == len(doc["points"]), (reader, run)
            for i, (got, want) in enumerate(zip(msg.points, doc["points"], strict=True)):
                for field in ("positions", "velocities", "accelerations", "effort"):
                    np.testing.assert_array_equal(
                        np.asarray(getattr(got, field), dtype=float),
                        np.asarray(want[field], dtype=float),
                        err_msg=f"{reader} run {run} point {i} {field}",
                    )
                t = want["time_from_start"]
                assert seconds(got.time_from_start) == t["sec"] * NS + t["nanosec"], (reader, i)
                compared += 1
    assert compared == 2 * sum(index.samples), "every point of every plan, by both readers"


def test_executed_motions_are_joint_states_at_the_replay_rate(bag: Path, replayed: Path) -> None:
    meta = metadata_of(bag)
    start = int(pd.Timestamp(meta["experiment"]["created_utc"]).timestamp()) * NS
    by_reader = {"rosbags": read_rosbags(bag), "mcap-ros2-support": read_mcap(bag)[0]}
    with ResultsStore(replayed / "results.sqlite", readonly=True) as store:
        checked = 0
        for plan in meta["plans"]:
            (execution,) = plan["executed"]  # the MuJoCo replay, the one execution stored
            assert execution["source"] == "mujoco"
            dt, q = store.trajectory(plan["run"], "mujoco")
            assert execution["rate_hz"] == pytest.approx(1.0 / dt)
            qd = finite_differences(q, dt).qd
            series = store.series(plan["run"], "mujoco")
            torque = np.column_stack([series[("torque", str(j + 1))][1] for j in range(4)])
            for reader, messages in by_reader.items():
                states = messages[execution["topic"]]
                assert len(states) == len(q) == execution["samples"], reader
                for k, (log_time, msg) in enumerate(states):
                    stamp = start + round(k * dt * 1e9)
                    assert log_time == stamp, (reader, k)
                    assert msg.header.stamp.sec * NS + msg.header.stamp.nanosec == stamp
                    assert list(msg.name) == list(JOINT_NAMES)
                    np.testing.assert_array_equal(msg.position, q[k], err_msg=f"{reader} {k}")
                    np.testing.assert_array_equal(msg.velocity, qd[k], err_msg=f"{reader} {k}")
                    np.testing.assert_array_equal(msg.effort, torque[k], err_msg=f"{reader} {k}")
                    checked += 1
    assert checked == 2 * sum(p["executed"][0]["samples"] for p in meta["plans"])


def test_metadata_holds_settings_units_and_provenance(bag: Path, replayed: Path) -> None:
    meta = metadata_of(bag)
    _messages, records = read_mcap(bag)
    inside = load_yaml(records["rosbag2"]["serialized_metadata"])
    inside = inside.get("rosbag2_bagfile_information", inside)  # rosbag2 stores the inner map
    inside_doc = inside["custom_data"]["trajbench"]
    assert json.loads(inside_doc) == meta, "the MCAP file carries the same document"
    assert meta["units"]["position"] == "rad" and meta["units"]["effort"] == "N m"
    with ResultsStore(replayed / "results.sqlite", readonly=True) as store:
        experiment = store.experiment(1)
        assert meta["experiment"]["git_commit"] == experiment["git_commit"]
        assert meta["experiment"]["versions"] == experiment["versions"]
        assert meta["config"] == json.loads(to_json(store.experiment_config(1).to_dict()))
        assert meta["limits"] == json.loads(to_json(store.limits(1).to_dict()))
        for plan in meta["plans"]:
            settings = store.run_settings(plan["run"])
            assert settings is not None
            assert {k: v["value"] for k, v in plan["settings"].items()} == settings.to_dict()
            assert plan["settings"]["dt"]["unit"] == "s"
    controller = Controller.defaults("jazzy")
    from trajbench.export import joint_trajectory, stored_plans

    with ResultsStore(replayed / "results.sqlite", readonly=True) as store:
        for stored, plan in zip(stored_plans(store, 1), meta["plans"], strict=True):
            want = [{"rule": v.rule, "detail": v.detail}
                    for v in check(joint_trajectory(stored), controller)]  # fmt: skip
            assert plan["controller_violations"] == want
            assert plan["topic"].endswith(f"/{stored.planner}/s{stored.seed}/joint_trajectory")
            assert "/DEMO01/DR1/" in plan["topic"], "the trial id (with its task letter) names it"


def test_bad_input_writes_nothing(replayed: Path, bag: Path, tmp_path: Path) -> None:
    before = sorted(p.name for p in bag.iterdir())
    code, _o, err = invoke("export", str(replayed), "--format", "mcap", "--out", str(bag))
    assert code == 2 and "exists" in err and sorted(p.name for p in bag.iterdir()) == before
    never = tmp_path / "no" / "bag"
    code, _o, err = invoke("export", str(replayed), "--format", "mcap", "--out", str(never))
    assert code == 2 and "does not exist" in err and not never.parent.exists()
    refused = tmp_path / "refused"
    code, _o, err = invoke("export", str(replayed), "--format", "mcap", "--out", str(refused),
                           "--ros-check", "refuse")  # fmt: skip
    assert code == 1 and "final_velocity" in err and "nothing written" in err
    assert list(tmp_path.iterdir()) == [], "no bag, and no staging folder left"
