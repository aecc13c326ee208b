"""Drive presets, the calibrated drive on UE-ADL drinking trials, the new plant levers, the seeded
plant family, and the claims check's verdicts over the family."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from tests.report.fakes import build_fake_db
from trajbench.errors import InputError
from trajbench.report.claims import NOT_MEASURED, claims_table
from trajbench.report.content import build_content
from trajbench.report.data import load_report_data
from trajbench.store import ResultsStore
from trajbench.types import Trajectory
from trajbench.validate.calibration import (
    BAND,
    drinking_cases,
    split_trials,
    tracking_pct,
)
from trajbench.validate.drive import (
    DEFAULT_PRESET,
    PRESETS,
    DriveSettings,
    default_drive,
    parse_drive_options,
    preset,
)
from trajbench.validate.family import SPREAD, is_plant_source, plant_family, plant_source
from trajbench.validate.mujoco_model import ExoModel
from trajbench.validate.replay import replay
from trajbench.validate.results import validate_results


def test_ideal_is_todays_drive_and_replays_as_before(exo: ExoModel, plan: Trajectory) -> None:
    assert preset("ideal").values() == DriveSettings().values()
    plain = replay(plan, exo)
    ideal = replay(plan, exo, drive=preset("ideal"))
    assert_array_equal(plain.executed.q, ideal.executed.q)
    assert DEFAULT_PRESET == "calibrated" and default_drive() is PRESETS["calibrated"]
    assert default_drive().preset == "calibrated" and DriveSettings().preset == "ideal"
    calibrated = replay(plan, exo, drive=default_drive())
    assert (calibrated.rms_error[:3] > 10 * plain.rms_error[:3]).all(), "a softer drive"
    assert calibrated.rms_error[3] > plain.rms_error[3]


def test_preset_on_the_command_line() -> None:
    assert parse_drive_options(["preset=ideal"]) == preset("ideal")
    changed = parse_drive_options(["preset=calibrated", "feedforward=0.9"])
    assert changed.feedforward == 0.9 and changed.bandwidth_j4 == preset("calibrated").bandwidth_j4
    assert changed.preset is None and "feed-forward x0.9" in changed.describe()
    assert preset("calibrated").describe().startswith("preset calibrated: ")
    with pytest.raises(InputError, match=r"unknown drive preset 'idael'.*did you mean 'ideal'"):
        parse_drive_options(["preset=idael"])
    with pytest.raises(InputError, match="noise seed must be a whole number"):
        DriveSettings(noise_seed=1.5)
    with pytest.raises(InputError, match="arm_mass"):
        parse_drive_options(["arm_mass=3"])


def test_calibrated_preset_tracks_within_the_band_on_drinking_trials(shared_data: Path) -> None:
    """The held-out trials of two subjects: each joint's mean whole-motion RMS error is 0.5-1 %
    of its excursion (the ideal drive stays far below on J1-J3)."""
    cases = drinking_cases(shared_data / "ue_adl", subjects=["ADL004", "ADL007"])
    _, held = split_trials(cases, 4)
    pct = np.nanmean(tracking_pct(default_drive(), held), axis=0)
    assert ((pct >= BAND[0]) & (pct <= BAND[1])).all(), pct
    ideal = np.nanmean(tracking_pct(preset("ideal"), held[:4]), axis=0)
    assert (ideal[:3] < 0.2).all(), ideal


def test_each_new_lever_moves_the_replay(exo: ExoModel, plan: Trajectory) -> None:
    base = replace(preset("ideal"), feedforward=0.8)
    ref = replay(plan, exo, drive=base)
    heavy = replay(plan, exo, drive=replace(base, arm_mass=1.2))
    light = replay(plan, exo, drive=replace(base, arm_mass=0.8))
    assert heavy.rms_error[1] > ref.rms_error[1] > light.rms_error[1], "J2 lifts the arm"
    assert abs(heavy.executed.q[0] - plan.q[0]).max() < 1e-6, "held at the start"
    noisy = replace(base, sensor_noise=np.deg2rad(0.05), noise_seed=3)
    a, b = replay(plan, exo, drive=noisy), replay(plan, exo, drive=noisy)
    assert_array_equal(a.executed.q, b.executed.q, err_msg="seeded noise: the same replay")
    other = replay(plan, exo, drive=replace(noisy, noise_seed=4))
    assert not np.array_equal(a.executed.q, other.executed.q)
    late = replay(plan, exo, drive=replace(base, valve_delay=0.01))
    assert (late.rms_error > ref.rms_error).any() and late.ok
    assert {"exec_drive_arm_mass", "exec_drive_valve_delay"} <= {n for _, n, _ in late.rows()}


def test_the_family_is_seeded_and_within_its_ranges() -> None:
    base = default_drive()
    family = plant_family(base, 8, seed=11)
    assert family == plant_family(base, 8, seed=11)
    assert family != plant_family(base, 8, seed=12)
    assert len(set(family)) == 8
    masses = np.array([p.arm_mass for p in family])
    assert ((masses >= SPREAD.arm_mass[0]) & (masses <= SPREAD.arm_mass[1])).all()
    for p in family:
        ratio = p.bandwidth_j4 / base.bandwidth_j4
        assert SPREAD.bandwidth[0] - 1e-3 <= ratio <= SPREAD.bandwidth[1] + 1e-3
        assert p.bandwidth_j1 / base.bandwidth_j1 == pytest.approx(ratio, rel=1e-3)
        assert 0 <= p.valve_delay <= SPREAD.valve_delay[1] and p.sensor_noise >= 0
    with pytest.raises(InputError, match="1-64 plants"):
        plant_family(base, 0)
    assert is_plant_source(plant_source(3)) and not is_plant_source("mujoco-servo")


@pytest.mark.slow
def test_claims_check_reports_the_familys_agreement(tmp_path: Path) -> None:
    db = build_fake_db(tmp_path, planners=("quintic", "ppo"), ppo_seeds=1,
                       ablation=False, execution=False, render=False, failure=False)  # fmt: skip
    summary = validate_results(db, plants=2, render=False, progress=False)
    assert "preset calibrated" in summary.mode
    with ResultsStore(db) as store:
        data = load_report_data(store)
        assert data.sources == ["mujoco"]
        assert data.family_sources == ["mujoco-plant-1", "mujoco-plant-2"]
        claims = build_content(store).claims
    executed = [c for c in claims if c.reading.reading.executed]
    assert executed and all(len(c.family) == 2 for c in executed)
    assert all(not c.family for c in claims if not c.reading.reading.executed)
    for c in executed:
        assert NOT_MEASURED not in c.family
        assert c.family_agreement.endswith("of 2 plants") or "of 2 plants (as" in c.family_agreement
    table = claims_table(claims)
    assert table.columns[-1] == "verdict (text) across 2 plants"
    assert {row[-1] for row in table.rows if row[0].startswith("R1")} == {"–"}
    with pytest.raises(InputError, match="drop --plants"):
        validate_results(db, plants=2, mode="servo", progress=False)
