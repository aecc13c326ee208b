"""A planner's settings take one path from every route (``--profile``, ``--planner-opt``,
``--ablation``, a sweep file, ``trajbench.compare``): a bad or doubled value is one line, exit 2,
nothing written; what is stored is the typed object that planned."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

import trajbench
from trajbench import registry
from trajbench.bounds import DT_MIN_S, MAX_KEYPOINTS, MAX_PLAN_SAMPLES, MAX_SEEDS
from trajbench.cli import main
from trajbench.errors import InputError
from trajbench.experiment import resolve_planners
from trajbench.planners.ppo.settings import PPOSettings
from trajbench.planners.toppra_timing import ToppraSettings
from trajbench.store import ResultsStore

QUICK_RUN = ["run", "--subjects", "DEMO01", "--no-progress", "--no-report"]


def refused(args: list[str], message: str, out: Path) -> str:
    """Run the CLI; assert exit 2, one error line containing ``message``, nothing written."""
    result = CliRunner().invoke(main, [*args, "--out", str(out)])
    assert result.exit_code == 2, (result.exit_code, result.output)
    err = result.stderr
    assert err.startswith("trajbench: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in result.output
    assert message in err, err
    assert not out.exists(), "bad input must write nothing"
    return err


def test_profile_given_twice_is_refused(tmp_path: Path) -> None:
    refused([*QUICK_RUN, "--planners", "ppo", "--profile", "quick",
             "--planner-opt", "ppo.profile=paper"], "training budget is given twice",
            tmp_path / "o")  # fmt: skip


def test_ablation_stage_cannot_be_overridden(tmp_path: Path) -> None:
    refused([*QUICK_RUN, "--planners", "ppo", "--ablation", "--planner-opt",
             "ppo.ablation=tracking"], "fixes ablation", tmp_path / "o")  # fmt: skip


@pytest.mark.parametrize(
    ("option", "message"),
    [
        ("toppra.hold_duration=no", "toppra.hold_duration: must be true or false, got 'no'"),
        ("quintic.dt=abc", "quintic.dt: must be a number [s], got 'abc'"),
        ("casadi-minjerk.tolerance=abc", "casadi-minjerk.tolerance: must be a number [rad]"),
        ("ruckig.max_time_scale=[1,2]", "ruckig.max_time_scale: must be a number, got [1, 2]"),
        ("quintic.velocity_rule=zer", "did you mean 'zero'"),
        ("quintic.dt=1e-7", "must be between 0.001 and 0.05 [s]"),
    ],
)
def test_bad_planner_values_are_one_line(tmp_path: Path, option: str, message: str) -> None:
    planner = option.split(".")[0]
    refused([*QUICK_RUN, "--planners", planner, "--planner-opt", option], message,
            tmp_path / "o")  # fmt: skip


def test_compare_names_the_bad_setting(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"quintic\.dt: must be a number"):
        trajbench.compare("demo", planners=["quintic"], subjects=["DEMO01"], out=tmp_path / "o",
                          planner_options={"quintic": {"dt": "abc"}})  # fmt: skip
    assert not (tmp_path / "o").exists()


def test_sweep_space_key_gets_a_did_you_mean(tmp_path: Path) -> None:
    sweep = tmp_path / "s.toml"
    sweep.write_text('name = "s"\nplanner = "quintic"\n[space]\nvelocity_rul = ["zero"]\n')
    result = CliRunner().invoke(main, ["sweep", str(sweep), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2, result.output
    assert "did you mean 'velocity_rule'" in result.stderr and "space.velocity_rul" in result.stderr
    assert "Traceback" not in result.output and not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--dt", "1e-7"], f"must be between {DT_MIN_S:g}"),
        (["--keypoints", str(MAX_KEYPOINTS + 1)], f"largest accepted, {MAX_KEYPOINTS}"),
        (["--seeds", str(MAX_SEEDS + 1)], f"largest accepted, {MAX_SEEDS}"),
    ],
)
def test_sizes_beyond_their_bound_are_refused_before_work(
    tmp_path: Path, args: list[str], message: str
) -> None:
    start = time.perf_counter()
    refused([*QUICK_RUN, "--planners", "quintic", *args], message, tmp_path / "o")
    assert time.perf_counter() - start < 60, "refused before any work"  # generous: no planning


def test_a_plan_too_long_for_its_dt_is_refused() -> None:
    from trajbench.experiment import check_samples
    from trajbench.tasks import TrialInput
    from trajbench.types import JointSeries, Keypoints

    duration = MAX_PLAN_SAMPLES * DT_MIN_S * 1.5
    kp = Keypoints([0.0, duration], [[0.0] * 4, [0.1] * 4], source="long")
    trial = TrialInput("long", kp, JointSeries([0.0, duration], kp.q), {})
    with pytest.raises(InputError, match="use dt >= ") as err:
        check_samples(trial, DT_MIN_S)
    assert err.value.source == "long" and err.value.field == "dt"


def test_stored_settings_read_back_as_the_object_that_planned(tmp_path: Path) -> None:
    result = CliRunner().invoke(main, [*QUICK_RUN, "--planners", "quintic,toppra,spline",
                                       "--planner-opt", "toppra.hold_duration=true",
                                       "--planner-opt", "quintic.velocity_rule=zero",
                                       "--out", str(tmp_path / "o")])  # fmt: skip
    assert result.exit_code == 0, result.output
    with ResultsStore(tmp_path / "o" / "results.sqlite") as store:
        eid = store.latest_experiment()
        runs = store.runs(eid)
        settings = {r.planner: store.run_settings(int(r.id)) for r in runs.itertuples()}
        assert settings["toppra"] == ToppraSettings(hold_duration=True)
        assert type(settings["toppra"]) is ToppraSettings
        assert dataclasses.asdict(settings["quintic"])["velocity_rule"] == "zero"
        config = store.experiment_config(eid)
        assert config.planners == ("quintic", "toppra", "spline")
        planned = {run.spec.name: run.settings for run in resolve_planners(config)}
        for run in runs.itertuples():  # every run: the very object that planned it
            assert store.run_settings(int(run.id)) == planned[run.planner], run.planner
        limits = store.limits(eid)
        assert limits.to_dict() == config.limits.to_dict()


def test_the_training_profile_stored_is_the_one_that_trained(tmp_path: Path) -> None:
    out = tmp_path / "o"
    comparison = trajbench.compare("demo", planners=["ppo"], subjects=["DEMO01"], out=out,
                                   planner_options={"ppo": {"profile": "test"}})  # fmt: skip
    with ResultsStore(comparison.db_path) as store:
        runs = store.runs(comparison.experiment_id)
        for run in runs.itertuples():
            settings = store.run_settings(int(run.id))
            assert isinstance(settings, PPOSettings) and settings.training_profile == "test"


def test_list_planners_prints_every_setting() -> None:
    result = CliRunner().invoke(main, ["list", "planners", "--settings", "toppra"])
    assert result.exit_code == 0, result.output
    for name in ToppraSettings.names():
        assert name in result.output
    assert "[0.001, 0.05]" in result.output and "[1, 100]" in result.output


def test_a_plugin_planner_is_set_through_its_own_settings(tmp_path: Path) -> None:
    spec = registry.register("slow-v1", "tests.planners.crash_planner:SlowPlanner")
    result = CliRunner().invoke(main, ["list", "planners", "--settings", "slow"])
    assert result.exit_code == 0 and "delay_s" in result.output and "[0, 3600]" in result.output
    refused([*QUICK_RUN, "--planners", "slow", "--planner-opt", "slow.delay_s=fast"],
            "slow.delay_s: must be a number [s]", tmp_path / "o")  # fmt: skip
    refused([*QUICK_RUN, "--planners", "slow", "--planner-opt", "slow.delay=1"],
            "did you mean 'delay_s'", tmp_path / "o")  # fmt: skip
    assert spec.settings_type().names() == ["dt", "delay_s"]
