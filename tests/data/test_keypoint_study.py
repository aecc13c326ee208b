"""The keypoint study: the error function on known answers, the rule, and the declared K."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from trajbench.curves import rest_quintic_spline
from trajbench.data.adl import TASKS, adl_task
from trajbench.data.keypoint_study import (
    KeypointStudy,
    dataset_keypoint_studies,
    keypoint_error,
    rule_keypoints,
    study_keypoints,
)
from trajbench.data.keypoints import keypoint_indices
from trajbench.errors import InputError
from trajbench.robot import load_profile
from trajbench.types import JointSeries

LIMITS = load_profile().limits
N, K = 101, 5  # (N - 1) / (K - 1) = 25: keypoints every 25 samples, exactly equidistant
T = np.arange(N) * 0.01
KNOTS_Q = np.deg2rad([[0, 10, 60, 5], [20, 30, 90, -20], [-10, 45, 120, 30],
                      [15, 20, 70, 10], [5, 15, 50, 0]])  # fmt: skip


def _spline_motion() -> np.ndarray:
    """The rest quintic spline through KNOTS_Q at the keypoint times, at every sample [rad]."""
    return np.asarray(rest_quintic_spline(T[keypoint_indices(N, K)], KNOTS_Q)(T))


def test_a_motion_that_is_its_keypoint_spline_has_no_error() -> None:
    err = keypoint_error(JointSeries(T, _spline_motion()), K)
    assert err.k == K
    assert err.overall_rms < 1e-12 and err.overall_max < 1e-12


def test_an_added_wave_through_the_keypoints_is_the_error() -> None:
    # a * sin(4 pi t / T) is zero at the five keypoints, so the curve is the spline's and the
    # error is the wave itself: RMS a * sqrt(mean sin^2), max a * max |sin| on the samples
    amp = np.deg2rad([1.0, 2.0, 0.5, 3.0])
    wave = np.sin(4 * np.pi * T / T[-1])[:, None] * amp
    err = keypoint_error(JointSeries(T, _spline_motion() + wave), K)
    np.testing.assert_allclose(err.rms, amp * math.sqrt(np.mean(wave[:, 0] ** 2) / amp[0] ** 2),
                               rtol=1e-9)  # fmt: skip
    np.testing.assert_allclose(err.max, amp * np.abs(wave[:, 0]).max() / amp[0], rtol=1e-9)
    assert err.overall_rms == pytest.approx(float(np.sqrt(np.mean(wave**2))), rel=1e-9)


def test_too_many_keypoints_are_refused() -> None:
    with pytest.raises(InputError) as err:
        keypoint_error(JointSeries(T, _spline_motion(), source="short.csv"), N + 1)
    assert err.value.field == "keypoints" and err.value.source == "short.csv"


def _study(overall_deg: list[list[float]]) -> KeypointStudy:
    """A study whose trials have the given overall RMS [deg] at K = 5, 6, 7 (equal joints)."""
    rms = np.deg2rad(np.repeat(np.array(overall_deg)[:, :, None], 4, axis=2))
    trials = tuple(f"S/{i}" for i in range(len(overall_deg)))
    return KeypointStudy("ue-adl/drinking/v1", (5, 6, 7), trials, rms, rms, 0)


def test_the_rule_takes_the_smallest_k_met_on_nine_trials_of_ten() -> None:
    # ten trials: nine at 0.5 deg from K = 6, the tenth at 6 deg until K = 7; the 90th
    # percentile of ten values is x[8] + 0.1 (x[9] - x[8]): 1.05 deg at K = 6, 0.45 at K = 7
    rows = [[2.0, 0.5, 0.4]] * 9 + [[6.0, 6.0, 0.9]]
    study = _study(rows)
    assert rule_keypoints(study) == 7
    assert rule_keypoints(study, quantile=0.5) == 6
    assert rule_keypoints(study, threshold_deg=0.1) is None


def test_unknown_task_gets_the_nearest() -> None:
    with pytest.raises(InputError) as err:
        study_keypoints([JointSeries(T, _spline_motion())], LIMITS, task="reach-acros")
    assert "did you mean 'reach-across'" in str(err.value)


def test_the_rule_gives_each_tasks_declared_keypoints(shared_data: Path) -> None:
    studies = dataset_keypoint_studies(shared_data / "ue_adl", LIMITS)
    assert [s.task for s in studies] == list(TASKS)
    found = {s.task: rule_keypoints(s) for s in studies}
    assert found == {t.id: t.default_keypoints for t in TASKS.values()}
    assert adl_task("drinking").default_keypoints == 20  # the paper's 20 x 4 matrix
    for s in studies:  # every trial counts: none dropped by the range of motion
        assert len(s.trials) == len({t for t in s.trials}) > 0
        assert np.all(np.diff(np.median(s.overall_rms, axis=0)) < 1e-3)  # more K, no worse
