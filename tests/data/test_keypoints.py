"""Keypoint extraction: K equidistant recorded samples with the human's timing."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from trajbench.data.keypoints import DEFAULT_K, extract_keypoints, keypoint_indices
from trajbench.types import JointSeries


def _series(n: int, t0: float = 3.0, dt: float = 0.01) -> JointSeries:
    t = t0 + np.arange(n) * dt
    q = np.column_stack([np.sin(t), np.cos(t), 1.0 + 0.1 * t, -0.2 * t])
    return JointSeries(t, q, subject="S1", trial="DR1")


def test_default_is_twenty_keypoints_first_and_last_kept() -> None:
    series = _series(601)
    kp = extract_keypoints(series)
    assert DEFAULT_K == 20 and kp.count == 20 and kp.q.shape == (20, 4)
    assert_array_equal(kp.q[0], series.q[0])
    assert_array_equal(kp.q[-1], series.q[-1])
    assert kp.source == "S1/DR1"


def test_timing_is_kept_and_shifted_to_zero() -> None:
    series = _series(601, t0=3.0)
    kp = extract_keypoints(series, k=7)
    assert kp.t[0] == 0.0
    assert kp.duration == pytest.approx(series.duration, abs=1e-12)
    # 600 intervals / 6 = 100 samples apart: exactly 1 s apart at 100 Hz
    assert_allclose(kp.t, np.arange(7) * 1.0, atol=1e-9, err_msg="keypoint times")
    assert_array_equal(kp.q, series.q[::100])


def test_indices_are_equidistant_within_half_a_sample() -> None:
    for n, k in [(601, 20), (555, 20), (20, 20), (21, 20), (1000, 3)]:
        idx = keypoint_indices(n, k)
        ideal = np.linspace(0, n - 1, k)
        assert idx[0] == 0 and idx[-1] == n - 1
        assert np.all(np.diff(idx) > 0), (n, k)
        assert np.abs(idx - ideal).max() <= 0.5, (n, k)


def test_as_many_keypoints_as_samples_takes_every_sample() -> None:
    series = _series(20)
    kp = extract_keypoints(series, k=20)
    assert_array_equal(kp.q, series.q)


def test_keypoints_are_recorded_samples_not_interpolated() -> None:
    series = _series(555)
    kp = extract_keypoints(series)
    rows = {tuple(r) for r in series.q}
    assert all(tuple(r) in rows for r in kp.q)
