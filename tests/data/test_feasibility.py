"""Feasibility of recorded trials against the robot's limits: known answers, the shared data."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from trajbench.cli import main
from trajbench.data.adl import TASKS
from trajbench.data.datasets import prepare_trial
from trajbench.data.feasibility import (
    LIMIT_GROUPS,
    LIMIT_NAMES,
    dataset_feasibility,
    feasibility_table,
    limit_excesses,
    task_feasibility,
    trial_feasibility,
)
from trajbench.data.ue_adl import load_ue_adl
from trajbench.errors import InputError
from trajbench.robot import load_profile
from trajbench.types import JOINT_NAMES, JointSeries

LIMITS = load_profile().limits
DT = 0.01
ELBOW = JOINT_NAMES.index("elbow_flex")


def _elbow_wave(amplitude_deg: float, omega: float, centre_deg: float = 70.0) -> JointSeries:
    """One period of ``centre - A cos(omega t)`` on the elbow, the other joints still (inside
    their range), 100 Hz: peak speed A omega at t = pi / (2 omega) and 3 pi / (2 omega)."""
    n = round(2 * math.pi / omega / DT) + 1
    t = np.arange(n) * DT
    elbow = np.deg2rad(centre_deg - amplitude_deg * np.cos(omega * t))
    q = np.column_stack([np.full(n, -0.3), np.full(n, -0.5), elbow, np.zeros(n)])
    return JointSeries(t, q, source="wave.csv", subject="S1", side="R", trial="CR1",
                       task="ue-adl/comb-hair/v1")  # fmt: skip


def test_a_trial_breaking_only_the_elbow_speed_by_a_known_amount() -> None:
    # A omega = 260 deg/s > 240 (v_max); A omega^2 = 1820 < 1900 (a_max); A omega^3 < 17000.
    omega = 7.0
    wave = _elbow_wave(260.0 / omega, omega)
    result = trial_feasibility(wave, LIMITS)
    assert not result.fits and result.side == "L"  # mirrored to the affected arm
    (broken,) = result.broken
    assert (broken.limit, broken.joint) == ("v_max", "elbow_flex")
    assert math.degrees(broken.excess) == pytest.approx(20.0, abs=0.3)
    peaks = np.array([0.5, 1.5]) * math.pi / omega  # +A omega and -A omega
    assert np.abs(peaks - broken.t).min() <= DT
    assert (result.reason or "").startswith("elbow_flex v_max: 259.")  # sampled peak
    acc = result.worst("a_max")
    assert acc.joint == "elbow_flex" and not acc.broken
    # the peak is at the ends, where the one-sided stencil errs by (11/12) dt^2 A omega^4 ~ 8
    assert math.degrees(acc.excess) == pytest.approx(1820.0 - 1900.0, abs=10.0)
    # clamping touches only the range: the speed is still too high
    assert result.clamp.clamped == () and not result.fits_after_clamp


def test_a_trial_inside_every_limit_fits() -> None:
    wave = _elbow_wave(20.0, 3.0)
    result = trial_feasibility(wave, LIMITS)
    assert result.fits and result.fits_after_clamp and result.reason is None
    assert len(result.checks) == len(LIMIT_NAMES) * len(JOINT_NAMES)


def test_a_trial_below_the_elbow_range_by_a_known_amount_and_its_clamping() -> None:
    # centre 25, amplitude 30: the elbow reaches -5 deg at t = 0 and at the end (range starts at 0)
    wave = _elbow_wave(30.0, 2.0, centre_deg=25.0)
    result = trial_feasibility(wave, LIMITS)
    assert [(c.limit, c.joint) for c in result.broken] == [("q_min", "elbow_flex")]
    assert math.degrees(result.broken[0].excess) == pytest.approx(5.0, abs=1e-3)
    below = int((wave.q[:, ELBOW] < 0.0).sum())
    assert below > 0 and result.samples_clipped == below
    assert math.degrees(result.largest_clip) == pytest.approx(5.0, abs=1e-3)
    assert not any(c.limit in LIMIT_GROUPS["range"] for c in result.clamped_checks if c.broken)


def test_non_uniform_times_are_refused() -> None:
    wave = _elbow_wave(20.0, 3.0)
    t = wave.t.copy()
    t[5:] += 0.004
    bad = JointSeries(t, wave.q, source="uneven.csv", side="R", trial="CR1")
    with pytest.raises(InputError) as err:
        limit_excesses(bad, LIMITS)
    assert err.value.source == "uneven.csv" and err.value.field == "t"


def test_unknown_task_gets_the_known_ids_and_the_nearest() -> None:
    with pytest.raises(InputError) as err:
        task_feasibility([_elbow_wave(20.0, 3.0)], LIMITS, task="comb-hiar")
    assert "did you mean 'comb-hair'" in str(err.value)
    assert all(t in str(err.value) for t in TASKS)


def test_a_trial_of_another_task_is_refused_with_its_file() -> None:
    with pytest.raises(InputError) as err:
        task_feasibility([_elbow_wave(20.0, 3.0)], LIMITS, task="drinking")
    assert err.value.source == "wave.csv" and "ue-adl/comb-hair/v1" in str(err.value)


def test_shared_data_counts_are_reproducible_and_agree_with_reject(shared_data: Path) -> None:
    root = shared_data / "ue_adl"
    first = dataset_feasibility(root, LIMITS)
    second = dataset_feasibility(root, LIMITS)
    assert feasibility_table(first) == feasibility_table(second)
    assert [r.task for r in first] == list(TASKS)
    for result in first:
        # the range check agrees with the pipeline's own fit="reject", trial by trial
        rejected = 0
        for s in load_ue_adl(root, tasks=(result.task,)):
            try:
                prepare_trial(s, LIMITS, k=2, fit="reject")
            except InputError:
                rejected += 1
        assert result.n_breaking(LIMIT_GROUPS["range"]) == rejected == result.n_clipped
        assert result.n_trials > 0 and result.n_fit <= result.n_trials
        # clamping leaves no range excess
        assert result.n_breaking(LIMIT_GROUPS["range"], clamped=True) == 0
    assert first[0].n_fit == first[0].n_trials  # drinking: the paper's task fits the robot


def test_cli_prints_the_table_and_refuses_an_unknown_task(shared_data: Path) -> None:
    root = str(shared_data / "ue_adl")
    ok = CliRunner().invoke(main, ["data", "feasibility", "--dataset-dir", root,
                                   "--tasks", "reach-forward", "--subjects", "ADL001"])  # fmt: skip
    assert ok.exit_code == 0, ok.output
    assert "| ue-adl/reach-forward/v1 | 10 |" in ok.output
    bad = CliRunner().invoke(main, ["data", "feasibility", "--dataset-dir", root,
                                    "--tasks", "reach-foward"])  # fmt: skip
    assert bad.exit_code == 2
    assert "did you mean 'reach-forward'" in bad.output
