"""Drive settings of the MuJoCo pneumatic replay: defaults, parsing, what each lever does, the
stored record, validation with them, and the drive sweep."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from tests.report.fakes import build_fake_db
from trajbench.errors import InputError
from trajbench.report.content import build_content
from trajbench.store import ResultsStore
from trajbench.types import Trajectory
from trajbench.validate.actuators import DEFAULT_DRIVES, SUPPLY_PRESSURE
from trajbench.validate.drive import (
    DRIVE_KEYS,
    ROW_PREFIX,
    DriveSettings,
    parse_drive_options,
    preset,
    settings_of_rows,
)
from trajbench.validate.drive_sweep import DrivePoint, format_table, grid_point, sweep_point
from trajbench.validate.mujoco_model import ExoModel
from trajbench.validate.replay import replay
from trajbench.validate.results import validate_results

HOLD_TOL = 1e-9
"""Largest drift [rad] of a held posture when the integrator holds part of the load."""


def test_defaults_are_the_models(exo: ExoModel, plan: Trajectory) -> None:
    assert DriveSettings().drives() == DEFAULT_DRIVES
    assert DriveSettings.of_drives(DEFAULT_DRIVES) == DriveSettings()
    plain, given = replay(plan, exo), replay(plan, exo, drive=DriveSettings())
    assert_array_equal(plain.executed.q, given.executed.q, err_msg="the default replays as before")
    rows = {n: v for j, n, v in given.rows() if n.startswith(ROW_PREFIX)}
    assert set(rows) == {ROW_PREFIX + k for k in DRIVE_KEYS}
    assert rows[ROW_PREFIX + "valve_time_constant"] == 0.025
    assert settings_of_rows(rows) == DriveSettings()
    assert not [n for _j, n, _v in replay(plan, exo, mode="servo").rows() if ROW_PREFIX in n]


def test_supply_pressure_sets_the_torque_limit() -> None:
    drives = DriveSettings(supply_pressure=3.0e5).drives()
    assert_allclose([d.torque_limit for d in drives],
                    [d.torque_limit * 3.0e5 / SUPPLY_PRESSURE for d in DEFAULT_DRIVES])  # fmt: skip
    assert [d.cylinder for d in drives] == [d.cylinder for d in DEFAULT_DRIVES]


@pytest.mark.parametrize("share", [0.0, 0.5])
def test_a_partial_feed_forward_still_holds_the_start(exo: ExoModel, share: float) -> None:
    """The integrator starts at the rest of the holding torque: a held posture does not sag."""
    held = Trajectory(0.01, np.tile(np.deg2rad([0.0, 23.0, 90.0, 0.0]), (101, 1)))
    result = replay(held, exo, drive=DriveSettings(feedforward=share))
    assert np.abs(result.error).max() < HOLD_TOL, np.abs(result.error).max()


def test_each_lever_moves_the_tracking_error(exo: ExoModel, plan: Trajectory) -> None:
    rms = {name: replay(plan, exo, drive=DriveSettings(**kw)).totals["rms_err"]
           for name, kw in {"default": {}, "slow valve": {"valve_time_constant": 0.1},
                            "soft gains": {"bandwidth": 2.0}, "no ff": {"feedforward": 0.0},
                            "slow valve, soft gains": {"valve_time_constant": 0.1,
                                                       "bandwidth": 3.0}}.items()}  # fmt: skip
    assert rms["soft gains"] > 3 * rms["default"], rms
    assert rms["no ff"] > 3 * rms["default"], rms
    assert rms["slow valve"] > 10 * rms["slow valve, soft gains"], "8 Hz on a 100 ms valve cycles"


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["valve_time_constan=0.1"], "did you mean 'valve_time_constant'"),
        (["bandwidth"], "expected KEY=VALUE"),
        (["bandwidth="], "expected KEY=VALUE"),
        (["bandwidth=fast"], "must be a number [Hz]"),
        (["bandwidth=0"], "must be in (0, 50] Hz"),
        (["deadband=0.9"], "must be in [0, 0.5]"),
        (["feedforward=nan"], "must be in [0, 2]"),
        (["supply_pressure=-6e5"], "must be in (0, 1.6e+06] Pa"),
        (["bandwidth=4", "bandwidth=5"], "given twice"),
    ],
)
def test_bad_options_are_refused(options: list[str], message: str) -> None:
    with pytest.raises(InputError) as err:
        parse_drive_options(options)
    assert message in str(err.value) and "--drive" in str(err.value), str(err.value)


def test_options_and_tables_set_the_values() -> None:
    s = parse_drive_options(["valve_time_constant=0.08", "bandwidth=3", "feedforward=0.5"])
    assert s.changed() == {"valve_time_constant": 0.08, "bandwidth": 3.0, "feedforward": 0.5}
    assert not s.is_default and parse_drive_options([]).is_default
    assert "valve lag 80 ms" in s.describe() and "feed-forward x0.5" in s.describe()
    with pytest.raises(InputError, match="expected number"):
        DriveSettings.from_table({"bandwidth": "3"}, where="drive")
    with pytest.raises(InputError, match="did you mean 'deadband'"):
        DriveSettings.from_table({"deadbnd": 0.1}, where="drive")


def test_validation_stores_the_drive_it_ran(tmp_path: Path) -> None:
    db = build_fake_db(tmp_path, planners=("quintic", "spline"), ppo_seeds=1, ablation=False,
                       execution=False, render=False, failure=False)  # fmt: skip
    drive = DriveSettings(valve_time_constant=0.05, bandwidth=5.0)
    summary = validate_results(db, drive=drive, render=False, progress=False)
    assert "valve lag 50 ms" in summary.mode and summary.runs == 6
    with ResultsStore(db) as store:
        df = store.metrics(store.latest_experiment(), source="mujoco")
    stored = df[df.metric.str.startswith(ROW_PREFIX)]
    assert set(stored.joint) == {"all"} and len(stored) == 6 * len(DRIVE_KEYS)
    by_run = stored.groupby("run_id").apply(lambda g: dict(zip(g.metric, g.value, strict=True)))
    assert {settings_of_rows(r) for r in by_run} == {drive}
    xml = next(tmp_path.glob("*_pneumatic.xml")).read_text()
    assert 'dynprm="0.05"' in xml, "the written model holds the valve that ran"
    with ResultsStore(db) as store:
        note = build_content(store).execution[0].note
    assert "Drive of every execution: valve lag 50 ms" in note and "PID bandwidth 5 Hz" in note
    validate_results(db, planners=["quintic"], drive=preset("ideal"), render=False, progress=False)
    with ResultsStore(db) as store:
        note = build_content(store).execution[0].note
    assert "replayed with different drive settings (PID bandwidth 5..8 Hz" in note, note
    with pytest.raises(InputError, match="not to --mode servo"):
        validate_results(db, drive=drive, mode="servo", progress=False)


def test_sweep_point_of_a_planner_against_itself(exo: ExoModel, plan: Trajectory) -> None:
    plans = {"T1": {"a": [plan], "b": [plan]}}
    row = sweep_point(grid_point("slow", valve_time_constant=0.05, bandwidth=5.0), plans,
                      {"T1": exo}, "a", "b")  # fmt: skip
    direct = replay(plan, exo, drive=DriveSettings(valve_time_constant=0.05, bandwidth=5.0))
    assert_allclose(row.rms_deg["a"], np.rad2deg(direct.totals["rms_err"]), rtol=1e-12)
    assert {s.mean for s in row.changes.values()} == {0.0}, "the same plans: no change"
    assert {k[0] for k in row.changes} == {"R2", "R3"} and row.faults == 0
    table = format_table([row], "a", "b")
    assert table.splitlines()[2].startswith("| slow | 50 | 6 | 5 | 1 |")
    assert isinstance(row.point, DrivePoint)
