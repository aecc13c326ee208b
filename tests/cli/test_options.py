"""The comparison options of the CLI: --units, --planner-opt, table spec options, export
--trajectories; each bad input is one line on stderr, exit 2, and nothing written."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from tests.helpers import drinking_like_keypoints
from tests.report.fakes import build_fake_db
from trajbench.cli import main
from trajbench.data.mot import load_mot
from trajbench.report.content import build_content
from trajbench.store import ResultsStore
from trajbench.summary import summarize
from trajbench.types import JOINT_NAMES

FAST = "quintic,spline"


def invoke(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, list(args), catch_exceptions=False)
    return result.exit_code, result.stdout, result.stderr


def assert_refused(args: list[str], message: str, never: Path) -> None:
    code, _out, err = invoke(*args)
    assert code == 2, err
    assert err.startswith("trajbench: error: ") and err.count("\n") == 1, err
    assert message in err, err
    assert not never.exists(), "bad input must write nothing"


@pytest.fixture(scope="module")
def keypoint_table(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 20-row keypoint table in degrees whose columns state no unit (the paper's Excel)."""
    kp = drinking_like_keypoints()
    folder = tmp_path_factory.mktemp("table")
    table = pd.DataFrame({"time": kp.t, **{n: np.rad2deg(kp.q[:, j])
                                          for j, n in enumerate(JOINT_NAMES)}})  # fmt: skip
    table.to_csv(folder / "keypoints.csv", index=False)
    table.iloc[:12].to_csv(folder / "short.csv", index=False)
    return folder / "keypoints.csv"


@pytest.mark.parametrize(
    ("opt", "message"),
    [
        ("toppra.hold_duraton=true", "did you mean 'hold_duration'"),
        ("toppa.hold_duration=true", "did you mean 'toppra'"),
        ("spline.hold_duration=true", "spline has no setting 'hold_duration'"),
        ("ruckig.max_time_scale=1", "'ruckig' is not among the planners run"),
        ("toppra=true", "expected PLANNER.KEY=VALUE"),
        ("toppra.max_time_scale=-3", "max_time_scale"),
    ],
)
def test_planner_opt_bad_input(tmp_path: Path, opt: str, message: str) -> None:
    out = tmp_path / "never"
    args = ["run", "--planners", "quintic,toppra,spline", "--subjects", "DEMO01",
            "--planner-opt", opt, "--out", str(out), "--no-progress"]  # fmt: skip
    assert_refused(args, message, out)


def test_planner_opt_twice_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "never"
    args = ["run", "--planners", "toppra", "--planner-opt", "toppra.hold_duration=true",
            "--planner-opt", "toppra.hold_duration=false", "--out", str(out)]  # fmt: skip
    assert_refused(args, "given twice", out)


def test_planner_opt_reaches_the_planner(tmp_path: Path) -> None:
    out = tmp_path / "res"
    code, _o, err = invoke("run", "--planners", "toppra", "--subjects", "DEMO01",
                           "--planner-opt", "toppra.hold_duration=true", "--out", str(out),
                           "--no-progress", "--no-report")  # fmt: skip
    assert code == 0, err
    with ResultsStore(out / "results.sqlite") as store:
        eid = store.latest_experiment()
        params = json.loads(store.runs(eid).params_json.iloc[0])
        assert store.experiment(eid)["config"]["planner_kwargs"] == {
            "toppra": {"hold_duration": True}
        }
    assert params["hold_duration"] is True


DRIVE_REFUSALS = [
    (["--drive", "valve_time_constan=0.1"], "did you mean 'valve_time_constant'"),
    (["--drive", "bandwidth"], "expected KEY=VALUE"),
    (["--drive", "bandwidth=fast"], "must be a number [Hz]"),
    (["--drive", "valve_time_constant=2"], "must be in (0, 1] s"),
    (["--drive", "bandwidth=4", "--drive", "bandwidth=5"], "given twice"),
    (["--drive", "bandwidth=4", "--mode", "servo"], "not to --mode servo"),
    (["--drive", "bandwidth=4", "--link", "udp://127.0.0.1:9"], "apply to the MuJoCo replay"),
]
"""Bad ``--drive`` uses, each with a word of its one-line message."""


@pytest.mark.parametrize(("options", "message"), DRIVE_REFUSALS)
def test_run_drive_bad_input(tmp_path: Path, options: list[str], message: str) -> None:
    out = tmp_path / "never"
    args = ["run", "--planners", "quintic", "--subjects", "DEMO01", "--validate", "mujoco",
            *options, "--out", str(out), "--no-progress"]  # fmt: skip
    if "--link" in options:
        args[args.index("mujoco")] = "link"
    assert_refused(args, message, out)


def test_run_drive_needs_a_mujoco_validation(tmp_path: Path) -> None:
    out = tmp_path / "never"
    args = ["run", "--planners", "quintic", "--drive", "bandwidth=4", "--out", str(out)]
    assert_refused(args, "add --validate mujoco", out)


@pytest.mark.parametrize(("options", "message"), DRIVE_REFUSALS)
def test_validate_drive_bad_input(tmp_path: Path, options: list[str], message: str) -> None:
    db = build_fake_db(tmp_path / "res", planners=("quintic",), ablation=False, execution=False,
                       render=False, failure=False)  # fmt: skip
    before = sorted(p.name for p in db.parent.iterdir())
    assert_refused(["validate", str(db), *options, "--no-progress"], message, tmp_path / "never")
    assert sorted(p.name for p in db.parent.iterdir()) == before, "no model, render or report"
    with ResultsStore(db) as store:
        assert store.metrics(store.latest_experiment(), source="mujoco").empty, "nothing stored"


@pytest.mark.parametrize("command", ["run", "report", "validate"])
def test_units_bad_input(tmp_path: Path, command: str) -> None:
    out = tmp_path / "never"
    args = {
        "run": ["run", "--planners", "quintic", "--units", "grad", "--out", str(out)],
        "report": ["report", str(tmp_path / "none"), "--units", "grad", "--out", str(out)],
        "validate": ["validate", str(tmp_path / "none"), "--units", "grad"],
    }[command]
    assert_refused(args, "units must be 'rad' or 'deg'", out)


@pytest.mark.parametrize("command", ["run", "report"])
@pytest.mark.parametrize(
    ("formats", "message"),
    [("svg,eps", "unknown figure format 'eps'"), ("pdf,pdf", "given twice"), ("", "no figure")],
)
def test_formats_bad_input(tmp_path: Path, command: str, formats: str, message: str) -> None:
    out = tmp_path / "never"
    args = {
        "run": ["run", "--planners", "quintic", "--formats", formats, "--out", str(out)],
        "report": ["report", str(tmp_path / "none"), "--formats", formats, "--out", str(out)],
    }[command]
    assert_refused(args, message, out)


def test_run_writes_the_figure_formats_asked_for(tmp_path: Path) -> None:
    out = tmp_path / "run"
    options = ["--subjects", "DEMO01", "--seeds", "1", "--no-progress", "--formats", "svg,pdf"]
    code, _out, err = invoke("run", "--planners", FAST, *options, "--out", str(out))
    assert code == 0, err
    assert sorted(p.suffix for p in (out / "figures").glob("fig-angles.*")) == [".pdf", ".svg"]
    assert 'href="figures/fig-angles.pdf"' in (out / "report.html").read_text()


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (",unit=deg", "did you mean 'units'"),
        (",units=grad", "dataset.units: must be one of deg, rad, got 'grad'"),
        (",units=deg,keypoints=1", "keypoints must be an integer in [2, 1000] or 'all'"),
        (",units=deg,keypoints=1001", "keypoints must be an integer in [2, 1000] or 'all'"),
        (",units=deg,units=rad", "option given twice"),
        (",deg", "expected KEY=VALUE"),
        ("", "no angle unit"),
    ],
)
def test_table_spec_bad_input(tmp_path: Path, keypoint_table: Path, options: str,
                              message: str) -> None:  # fmt: skip
    out = tmp_path / "never"
    args = ["run", "--dataset", f"{keypoint_table}{options}", "--planners", "quintic",
            "--out", str(out)]  # fmt: skip
    assert_refused(args, message, out)


def test_table_spec_short_table_says_how(tmp_path: Path, keypoint_table: Path) -> None:
    out = tmp_path / "never"
    short = keypoint_table.with_name("short.csv")
    args = ["run", "--dataset", f"{short},units=deg", "--planners", "quintic", "--out", str(out)]
    assert_refused(args, "keypoints=all", out)


def test_a_keypoint_table_is_used_as_is(tmp_path: Path, keypoint_table: Path) -> None:
    kp = drinking_like_keypoints()
    short = keypoint_table.with_name("short.csv")
    for spec, k in ((f"{keypoint_table},units=deg", 20),
                    (f"{short},units=deg,keypoints=all", 12)):  # fmt: skip
        out = tmp_path / f"k{k}"
        code, _o, err = invoke("run", "--dataset", spec, "--planners", "quintic", "--out",
                               str(out), "--no-progress", "--no-report")  # fmt: skip
        assert code == 0, err
        with ResultsStore(out / "results.sqlite") as store:
            stored = json.loads(store.trials(store.latest_experiment()).keypoints_json[0])
        np.testing.assert_allclose(np.asarray(stored["q"]), kp.q[:k], atol=1e-12,
                                   err_msg="the table's rows are the keypoints")  # fmt: skip
        np.testing.assert_allclose(stored["t"], kp.t[:k], atol=1e-12)


@pytest.fixture(scope="module")
def fake_results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_fake_db(tmp_path_factory.mktemp("fake"), ablation=False, render=False)


@pytest.mark.parametrize("fmt", ["csv", "json", "mot"])
def test_export_trajectories(tmp_path: Path, fake_results: Path, fmt: str) -> None:
    out = tmp_path / fmt
    code, stdout, err = invoke("export", str(fake_results), "--trajectories", "--format", fmt,
                               "--out", str(out))  # fmt: skip
    assert code == 0, err
    index = pd.read_csv(out / "index.csv")
    with ResultsStore(fake_results) as store:
        runs = store.runs(1)
        n_plans = sum(store.trajectory(int(r)) is not None for r in runs.id)
        dt, q = store.trajectory(int(index.run[0]))
    assert len(index) == n_plans and f"wrote {n_plans} plans" in stdout
    first = out / index.file[0]
    if fmt == "csv":
        table = pd.read_csv(first)
        assert table.columns[0] == "time_from_start [s]"
        assert "elbow_flex velocity [rad/s]" in table.columns
        np.testing.assert_allclose(table["elbow_flex [rad]"], q[:, 2], atol=1e-9)
    elif fmt == "json":
        doc = json.loads(first.read_text())
        assert doc["joint_names"] == list(JOINT_NAMES) and len(doc["points"]) == len(q)
        point = doc["points"][-1]
        assert set(point) == {"positions", "velocities", "accelerations", "effort",
                              "time_from_start"}  # fmt: skip
        t = point["time_from_start"]["sec"] + point["time_from_start"]["nanosec"] * 1e-9
        np.testing.assert_allclose(t, dt * (len(q) - 1), atol=1e-9)
        np.testing.assert_allclose(point["positions"], q[-1], atol=1e-12)
    else:
        series = load_mot(first)
        np.testing.assert_allclose(series.q, q, atol=1e-8, err_msg="mot reads back")


def test_export_bad_input(tmp_path: Path, fake_results: Path) -> None:
    never = tmp_path / "never"
    assert_refused(["export", str(fake_results), "--format", "mot", "--out", str(never)],
                   "add --trajectories", never)  # fmt: skip
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    code, _o, err = invoke("export", str(fake_results), "--trajectories", "--out", str(a_file))
    assert code == 2 and "must be a folder" in err and a_file.read_text() == "x"
    assert_refused(["export", str(tmp_path / "none"), "--trajectories", "--out", str(never)],
                   "not found", never)  # fmt: skip


def test_summary_and_report_show_the_same_numbers(tmp_path: Path) -> None:
    """With ppo failing on one trial, the summary and the report compare the other two."""
    db = build_fake_db(tmp_path, fail={"ppo": ["DEMO01/DR2"]}, ablation=False, render=False)
    summary = summarize(db, units="deg")
    with ResultsStore(db) as store:
        content = build_content(store, units="deg")
    assert summary.run_set.trials == content.run_set.trials == ("DEMO01/DR1", "DEMO02/DR1")
    report = {t.id: t for t in content.quality}["table-quality"]
    columns = {name: report.columns.index(name) for name in report.columns}
    rows = {r[0]: r for r in report.rows}
    checked = 0
    for row in summary.table.rows:
        if row[0] in content.run_set.left_out:
            assert row[3] == "0" and set(row[5:-1]) == {"–"}, "a planner left out has no means"
            continue
        for name, cell in zip(summary.table.columns, row, strict=True):
            if name in columns and name != "planner":
                assert rows[row[0]][columns[name]].split(" ± ")[0] == cell, (row[0], name)
                checked += 1
    assert checked >= 3 * 4, "SPARC, jerk cost and both ratios of every planner"
    jerk = next(t for t in content.sd_tables if t.id == "table-std_jerk")
    jerk_rows = {r[0]: r for r in jerk.rows}
    for row in summary.table.rows:
        if row[0] in content.run_set.left_out:
            continue
        means = row[-1].split()
        assert [c.split(" ± ")[0] for c in jerk_rows[row[0]][2:6]] == means, row[0]
