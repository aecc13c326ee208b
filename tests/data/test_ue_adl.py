"""The UE-ADL loader on the real files in ../shared/data/ue_adl."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from trajbench.data.adl import TASKS
from trajbench.data.ue_adl import (
    SAMPLE_RATE_HZ,
    find_ue_adl_files,
    load_ue_adl,
    load_ue_adl_file,
    parse_file_name,
)
from trajbench.errors import InputError
from trajbench.robot import load_profile

pytestmark = pytest.mark.shared

N_TRIALS = 81
TASK_IDS = tuple(TASKS)
SUBJECTS = [f"ADL00{i}" for i in range(1, 9)]
DEG_ATOL = 1e-12
"""Tolerance [rad] of the degree-to-radian conversion (round-off only)."""


@pytest.fixture(scope="module")
def ue_adl(shared_data: Path) -> Path:
    return shared_data / "ue_adl"


@pytest.fixture(scope="module")
def all_trials(ue_adl: Path):
    return load_ue_adl(ue_adl)


def test_all_eight_subjects_load_with_their_trial_counts(all_trials) -> None:
    assert len(all_trials) == N_TRIALS
    counts = Counter(s.subject for s in all_trials)
    assert sorted(counts) == SUBJECTS
    assert counts["ADL008"] == 11  # ADL008 has a sixth left-arm trial
    assert all(counts[s] == 10 for s in SUBJECTS if s != "ADL008")
    sides = Counter(s.side for s in all_trials)
    assert sides == {"L": 41, "R": 40}


def test_order_is_sorted_and_deterministic(ue_adl: Path, all_trials) -> None:
    keys = [(s.subject, s.side, int(s.trial[2:])) for s in all_trials]
    assert keys == sorted(keys)
    again = [s.trial_id for s in load_ue_adl(ue_adl)]
    assert again == [s.trial_id for s in all_trials]


def test_only_angle_files_are_found(ue_adl: Path) -> None:
    files = find_ue_adl_files(ue_adl / "ADL001")
    names = {f.name for f in files}
    assert len(files) == 40, "4 tasks x 2 arms x 5 trials"
    assert "ADL001DR1.csv" not in names  # the raw marker export
    assert "ADL001_static.csv" not in names
    assert all(n.endswith("angles.csv") for n in names)


def test_drinking_is_read_unless_other_tasks_are_asked(ue_adl: Path) -> None:
    drinking = load_ue_adl(ue_adl / "ADL001")
    assert len(drinking) == 10 and {s.task for s in drinking} == {"ue-adl/drinking/v1"}
    both = load_ue_adl(ue_adl / "ADL001", tasks=("comb-hair", "ue-adl/reach-across/v1"))
    assert [s.trial[0] for s in both] == ["C"] * 10 + ["A"] * 10, "in the database's task order"
    assert {s.task for s in both} == {"ue-adl/comb-hair/v1", "ue-adl/reach-across/v1"}


def test_an_unknown_task_names_the_known_ones(ue_adl: Path) -> None:
    with pytest.raises(InputError, match="did you mean 'comb-hair'") as err:
        load_ue_adl(ue_adl / "ADL001", tasks=("comb",))
    assert "ue-adl/reach-forward/v1" in str(err.value)


def test_a_folder_without_the_task_names_the_pattern(tmp_path: Path, ue_adl: Path) -> None:
    (tmp_path / "ADL001CL1angles.csv").symlink_to(ue_adl / "ADL001" / "ADL001CL1angles.csv")
    with pytest.raises(InputError, match=r"<subject>D\{L,R\}<k>angles\.csv") as err:
        load_ue_adl(tmp_path)
    assert "ue-adl/comb-hair/v1" in str(err.value), "names the tasks the folder holds"


def test_a_task_spec_refuses_a_file_of_another_task(ue_adl: Path) -> None:
    from trajbench.data.datasets import load_dataset

    path = ue_adl / "ADL001" / "ADL001CL1angles.csv"
    assert load_dataset(f"ue-adl/comb-hair/v1:{path}")[0].task == "ue-adl/comb-hair/v1"
    with pytest.raises(InputError, match="a trial of ue-adl/comb-hair/v1, not of ue-adl/drinking"):
        load_dataset(f"ue-adl:{path}")


def test_degrees_become_radians_and_time_is_100_hz(ue_adl: Path) -> None:
    path = ue_adl / "ADL001" / "ADL001DL1angles.csv"
    series = load_ue_adl_file(path)
    # first data row of the file (degrees), columns of GUIDE section 1
    first_deg = [-33.4879243501563, -36.0388479210315, 69.5244589872266, -25.0101207372164]
    assert_allclose(
        series.q[0], np.deg2rad(first_deg), atol=DEG_ATOL, err_msg="first row deg -> rad"
    )
    n_lines = len(path.read_text().splitlines())
    assert series.q.shape == (n_lines - 1, 4)
    assert_allclose(
        series.t,
        np.arange(n_lines - 1) / SAMPLE_RATE_HZ,
        atol=0,
        err_msg="t = arange(N) / 100",
    )
    assert series.frame == "anatomical"
    assert series.source == str(path)


def test_side_and_trial_come_from_the_file_name(ue_adl: Path) -> None:
    series = load_ue_adl_file(ue_adl / "ADL008" / "ADL008DL6angles.csv")
    assert (series.subject, series.side, series.trial) == ("ADL008", "L", "DL6")
    assert series.trial_id == "ADL008/DL6"
    assert parse_file_name("ADL001DR12angles.csv") == ("ADL001", "R", "DR12", 12)
    with pytest.raises(InputError, match="not a UE-ADL"):
        parse_file_name("ADL001DR1.csv")


def test_one_subject_folder_one_file_and_filters(ue_adl: Path) -> None:
    assert len(load_ue_adl(ue_adl / "ADL002")) == 10
    assert len(load_ue_adl(ue_adl / "ADL002" / "ADL002DR3angles.csv")) == 1
    right = load_ue_adl(ue_adl, side="R", subjects="ADL001,adl003")
    assert [s.trial_id for s in right] == [f"ADL00{n}/DR{k}" for n in (1, 3) for k in range(1, 6)]


def test_left_and_right_arms_share_anatomical_signs(all_trials) -> None:
    """Mirror-image motions in anatomical angles: J1 and J4 would flip in a lab frame."""
    medians = {
        side: np.median([np.median(s.q, axis=0) for s in all_trials if s.side == side], axis=0)
        for side in "LR"
    }
    assert_allclose(
        medians["L"], medians["R"], atol=math.radians(10), err_msg="L vs R median angles"
    )
    assert np.all(np.sign(medians["L"]) == np.sign(medians["R"]))


def test_shoulder_flexion_increases_towards_the_mouth(all_trials) -> None:
    """J2 is flexion-positive: at the peak of elbow flexion (cup at the mouth) it is higher."""
    rise = [s.q[np.argmax(s.q[:, 2]), 1] - s.q[0, 1] for s in all_trials]
    assert min(rise) > math.radians(5)


def test_every_trial_fits_the_robot_range_of_motion(all_trials) -> None:
    limits = load_profile().limits
    for s in all_trials:
        assert np.all(s.q >= limits.q_min) and np.all(s.q <= limits.q_max), s.trial_id


def test_a_file_whose_arm_does_not_move_contradicts_its_name(ue_adl: Path) -> None:
    from trajbench.data.ue_adl import MIN_TASK_EXCURSION_DEG, task_motion_problem

    resting = load_ue_adl_file(ue_adl / "ADL004" / "ADL004CR1angles.csv")
    problem = task_motion_problem(resting)
    assert problem.startswith("ADL004CR1angles.csv does not hold the R arm doing comb-hair")
    assert "forearm_pronation, moves 4.1 deg" in problem
    # every other file of every task moves one joint well beyond the bound
    others = [s for s in load_ue_adl(ue_adl, tasks=TASK_IDS) if s.source != resting.source]
    assert len(others) == 320
    assert all(task_motion_problem(s) == "" for s in others)
    smallest = min(np.degrees(np.ptp(s.q, axis=0)).max() for s in others)
    assert smallest > 3 * MIN_TASK_EXCURSION_DEG
    # the same motion without a UE-ADL task (a table, a .mot file) is not judged
    assert task_motion_problem(replace(resting, task="")) == ""


def test_run_refuses_the_resting_arm_file_and_writes_nothing(ue_adl: Path, tmp_path: Path) -> None:
    from click.testing import CliRunner

    from trajbench.cli import main

    out = tmp_path / "out"
    args = ["run", "--planners", "quintic", "--dataset", f"ue-adl/comb-hair/v1:{ue_adl}",
            "--subjects", "ADL004", "--side", "R", "--out", str(out), "--no-report"]  # fmt: skip
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2
    assert "ADL004CR1angles.csv" in result.output and "field motion" in result.output
    assert not out.exists()
