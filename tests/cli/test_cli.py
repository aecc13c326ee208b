"""End-to-end: the `trajbench` command, its exit codes, and that bad input writes nothing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from trajbench.cli import main
from trajbench.experiment import ExperimentConfig
from trajbench.runner import run_experiment
from trajbench.store import EXPORT_COLUMNS, ResultsStore

FAST = "quintic,spline"


def invoke(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, list(args), catch_exceptions=False)
    return result.exit_code, result.stdout, result.stderr


def test_help_on_every_command() -> None:
    for cmd in ([], ["run"], ["export"], ["list"], ["list", "planners"]):
        code, out, _ = invoke(*cmd, "--help")
        assert code == 0 and "Usage" in out, cmd


def test_list_planners_shows_the_baselines() -> None:
    code, out, _ = invoke("list", "planners")
    assert code == 0
    assert "quintic-v1" in out and "spline-v1" in out


def test_run_on_demo_then_export(tmp_path: Path) -> None:
    out = tmp_path / "res"
    code, stdout, _ = invoke("run", "--planners", FAST, "--out", str(out), "--no-progress")
    assert code == 0, stdout
    assert "quintic" in stdout and "spline" in stdout
    assert (out / "summary.md").read_text().startswith("# trajbench experiment")
    with ResultsStore(out / "results.sqlite", must_exist=True) as store:
        eid = store.latest_experiment()
        runs = store.runs(eid)
        assert len(runs) == 2 * 15, "3 demo subjects x 5 trials x 2 planners"
        assert set(runs.status) == {"ok"}
        exp = store.experiment(eid)
        assert exp["config"]["planners"] == ["quintic", "spline"]
        assert exp["versions"]["numpy"] == np.__version__
    csv_file = tmp_path / "m.csv"
    code, _, _ = invoke("export", str(out), "--format", "csv", "--out", str(csv_file))
    assert code == 0
    df = pd.read_csv(csv_file)
    assert tuple(df.columns) == EXPORT_COLUMNS
    assert {"std_jerk", "sparc", "ldlj", "rmse_keypoints", "plan_time"} <= set(df.metric)
    assert set(df.joint.astype(str)) == {"1", "2", "3", "4", "all"}
    code, text, _ = invoke("export", str(out), "--format", "json")
    rows = json.loads(text)
    assert len(rows) == len(df) and set(rows[0]) == set(EXPORT_COLUMNS)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--planners", "quintik"], "Did you mean 'quintic'"),
        (["--dataset", "nonexistent_dir_xyz"], "nonexistent_dir_xyz"),
        (["--keypoints", "1"], "keypoints"),
    ],
)
def test_bad_input_exits_2_and_writes_nothing(
    tmp_path: Path, args: list[str], message: str
) -> None:
    out = tmp_path / "never"
    code, _, err = invoke("run", *args, "--out", str(out), "--no-progress")
    assert code == 2, err
    assert message in err
    assert err.startswith("trajbench: error: ")
    assert not out.exists(), "bad input must not create the results folder"


def test_bad_file_is_named_with_field_and_value(tmp_path: Path) -> None:
    bad = tmp_path / "keypoints.csv"
    bad.write_text("time_s,shoulder_hadd [deg],shoulder_flex [deg],elbow_flex [deg]\n0,1,2,3\n")
    out = tmp_path / "never"
    code, _, err = invoke("run", "--dataset", str(bad), "--out", str(out), "--no-progress")
    assert code == 2
    assert "keypoints.csv" in err and "forearm_pronation" in err
    assert not out.exists()


def test_angles_outside_the_range_of_motion_are_rejected_or_clamped(tmp_path: Path) -> None:
    t = np.arange(0, 3, 0.01)
    table = pd.DataFrame({
        "time [s]": t,
        "shoulder_hadd [deg]": -10 + 0 * t,
        "shoulder_flex [deg]": -20 + 0 * t,
        "elbow_flex [deg]": 60 + 100 * np.sin(np.pi * t / 3),  # peaks at 160 > 145
        "forearm_pronation [deg]": 0 * t,
    })  # fmt: skip
    src = tmp_path / "reach.csv"
    table.to_csv(src, index=False)
    out = tmp_path / "res"
    code, _, err = invoke("run", "--dataset", str(src), "--planners", FAST, "--out", str(out))
    assert code == 2 and "elbow_flex" in err and not out.exists()
    code, _, err = invoke("run", "--dataset", str(src), "--planners", FAST, "--out", str(out),
                          "--fit", "clamp", "--no-progress")  # fmt: skip
    assert code == 0, err
    with ResultsStore(out / "results.sqlite") as store:
        fit = json.loads(store.trials(store.latest_experiment()).fit_json[0])
    assert any(c["joint"] == "elbow_flex" for c in fit["clamped"])


def test_export_of_missing_results_exits_2(tmp_path: Path) -> None:
    code, _, err = invoke("export", str(tmp_path / "nothing.sqlite"))
    assert code == 2 and "not found" in err


def test_an_interrupted_run_keeps_its_finished_runs_and_resume_completes_it(
    tmp_path: Path,
) -> None:
    """Ctrl-C after 3 runs, into a new folder and into a file with an earlier experiment: the 3
    runs are kept (experiment 'interrupted', ignored by readers), and --resume adds the others,
    giving what an uninterrupted run gives."""
    seen = []

    def interrupt(record: object) -> None:
        seen.append(record)
        if len(seen) == 3:
            raise KeyboardInterrupt

    config = ExperimentConfig(planners=("quintic", "spline"), dataset="demo")
    reference = run_experiment(config, tmp_path / "earlier", progress=False)  # one experiment
    total = len(reference.records)
    for out, eid in ((tmp_path / "new", 1), (tmp_path / "earlier", 2)):
        seen.clear()
        with pytest.raises(KeyboardInterrupt, match=f"experiment {eid} kept as 'interrupted' "
                           f"with 3 of {total} runs; `trajbench run --resume`"):  # fmt: skip
            run_experiment(config, out, progress=False, on_record=interrupt)
        with ResultsStore(out / "results.sqlite") as store:
            exps = store.experiments(include_incomplete=True).set_index("id")
            assert exps.status[eid] == "interrupted"
            assert len(store.runs(eid)) == 3
            if eid == 2:
                assert store.latest_experiment() == 1, "readers skip an interrupted experiment"
        resumed = run_experiment(config, out, progress=False, resume=True)
        assert resumed.experiment_id == eid and len(resumed.records) == total
        with ResultsStore(out / "results.sqlite") as store:
            assert store.experiments(include_incomplete=True).status.tolist().count("complete") == (
                eid
            )
            runs = store.runs(eid)
            assert len(runs) == total and not runs.duplicated(["trial", "planner", "seed"]).any()
            plans = {
                (r.trial, r.planner): store.trajectory(int(r.id))[1] for r in runs.itertuples()
            }
        with ResultsStore(reference.db_path) as store:
            first = store.runs(reference.experiment_id)
            expected = {(r.trial, r.planner): store.trajectory(int(r.id))[1]
                        for r in first.itertuples()}  # fmt: skip
        assert plans.keys() == expected.keys()
        assert all(np.array_equal(plans[k], expected[k]) for k in plans)


def test_run_on_every_ue_adl_subject(shared_data: Path, tmp_path: Path) -> None:
    dataset = f"ue-adl:{shared_data / 'ue_adl'}"
    code, _, err = invoke("run", "--planners", FAST, "--dataset", dataset, "--out", str(tmp_path),
                          "--no-progress")  # fmt: skip
    assert code == 0, err
    with ResultsStore(tmp_path / "results.sqlite") as store:
        eid = store.latest_experiment()
        trials = store.trials(eid)
        runs = store.runs(eid)
    assert set(trials.subject) == {f"ADL00{i}" for i in range(1, 9)}
    assert len(runs) == 2 * len(trials) and len(trials) >= 80
    assert (runs.status == "ok").all(), runs[runs.status != "ok"][["trial", "planner", "message"]]
