"""Fitting to the range of motion (reject, clamp), patient narrowing and the speed scale."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from trajbench.data.fit import ClampRecord, fit_to_limits
from trajbench.data.mirror import to_lab_frame
from trajbench.derivatives import finite_differences
from trajbench.errors import InputError
from trajbench.robot import PatientProfile, load_profile
from trajbench.types import JointSeries

LIMITS = load_profile().limits
DT = 0.01


def _elbow_sweep(lo_deg: float, hi_deg: float, side: str = "R") -> JointSeries:
    """An elbow swing from lo to hi and back, other joints still, 100 Hz, 2 s."""
    t = np.arange(201) * DT
    elbow = np.deg2rad(lo_deg + (hi_deg - lo_deg) * np.sin(np.pi * t / 2.0) ** 2)
    q = np.column_stack([np.full_like(t, -0.3), np.full_like(t, -0.5), elbow, np.zeros_like(t)])
    return JointSeries(t, q, source="sweep.csv", side=side, trial="DR1")


def test_inside_the_range_is_unchanged() -> None:
    series = _elbow_sweep(30, 110)
    fitted, report = fit_to_limits(series, LIMITS)
    assert_array_equal(fitted.q, series.q)
    assert report.clamped == () and report.speed_scale == 1.0 and not report.changed


def test_reject_names_file_joint_value_and_bound() -> None:
    series = _elbow_sweep(30, 150)  # robot elbow range is [0, 145] deg
    with pytest.raises(InputError) as err:
        fit_to_limits(series, LIMITS, mode="reject")
    exc = err.value
    assert (exc.source, exc.joint, exc.field) == ("sweep.csv", "elbow_flex", "q_max")
    assert exc.value == pytest.approx(math.radians(150))
    assert "145.0 deg" in str(exc) and "150.0 deg" in str(exc) and "t = 1.00 s" in str(exc)


def test_clamp_clips_and_records() -> None:
    series = _elbow_sweep(-10, 150)
    fitted, report = fit_to_limits(series, LIMITS, mode="clamp")
    assert fitted.q[:, 2].max() == LIMITS.q_max[2] and fitted.q[:, 2].min() == LIMITS.q_min[2]
    n_above = int((series.q[:, 2] > LIMITS.q_max[2]).sum())
    n_below = int((series.q[:, 2] < LIMITS.q_min[2]).sum())
    assert report.clamped == (
        ClampRecord("elbow_flex", n_below, series.q[:, 2].min(), LIMITS.q_min[2], "min"),
        ClampRecord("elbow_flex", n_above, series.q[:, 2].max(), LIMITS.q_max[2], "max"),
    )
    assert n_above > 0 and n_below > 0
    inside = (series.q[:, 2] >= LIMITS.q_min[2]) & (series.q[:, 2] <= LIMITS.q_max[2])
    assert_array_equal(fitted.q[inside], series.q[inside])


def test_patient_narrowing_rejects_what_the_robot_accepts() -> None:
    patient = PatientProfile(
        q_min=np.array([np.nan, np.nan, math.radians(20), np.nan]),
        q_max=np.array([np.nan, np.nan, math.radians(100), np.nan]),
    )
    series = _elbow_sweep(30, 110)
    fit_to_limits(series, LIMITS)  # fine for the robot
    with pytest.raises(InputError, match="above the upper bound") as err:
        fit_to_limits(series, patient.narrow(LIMITS))
    assert err.value.joint == "elbow_flex"
    _, report = fit_to_limits(series, patient.narrow(LIMITS), mode="clamp")
    assert [r.side for r in report.clamped] == ["max"]
    assert report.clamped[0].bound == pytest.approx(math.radians(100))


def test_speed_scale_stretches_time_and_scales_derivatives() -> None:
    series = _elbow_sweep(30, 110)
    scale = 0.5
    fitted, report = fit_to_limits(series, LIMITS, speed_scale=scale)
    assert report.speed_scale == scale and report.changed
    assert_allclose(fitted.t, series.t / scale, atol=1e-12, err_msg="t' = t / s")
    assert_array_equal(fitted.q, series.q)
    assert fitted.duration == pytest.approx(series.duration / scale)
    # resampled on a uniform grid, peak velocity scales by s, acceleration by s^2
    d0 = finite_differences(series.q, DT)
    d1 = finite_differences(fitted.q, DT / scale)
    assert_allclose(
        np.abs(d1.qd).max(axis=0), scale * np.abs(d0.qd).max(axis=0), rtol=1e-9, err_msg="qd"
    )
    assert_allclose(
        np.abs(d1.qdd).max(axis=0), scale**2 * np.abs(d0.qdd).max(axis=0), rtol=1e-9, err_msg="qdd"
    )


def test_bad_speed_scale_and_mode_are_rejected() -> None:
    with pytest.raises(InputError, match="speed_scale"):
        fit_to_limits(_elbow_sweep(30, 110), LIMITS, speed_scale=1.5)
    with pytest.raises(InputError, match="unknown fit mode 'squash'"):
        fit_to_limits(_elbow_sweep(30, 110), LIMITS, mode="squash")


def test_lab_frame_series_is_fitted_in_anatomical_signs() -> None:
    # J1 = +0.9 rad anatomical on the left arm is -0.9 in the lab frame; the range is anatomical
    base = _elbow_sweep(30, 110, side="L")
    q = base.q.copy()
    q[:, 0] = math.radians(70)  # above shoulder_hadd's max of 60 deg (anatomical)
    lab = to_lab_frame(JointSeries(base.t, q, source="l.csv", side="L"))
    assert lab.q[0, 0] < 0
    with pytest.raises(InputError) as err:
        fit_to_limits(lab, LIMITS)
    assert err.value.joint == "shoulder_hadd" and err.value.field == "q_max"
    fitted, _ = fit_to_limits(lab, LIMITS, mode="clamp")
    assert fitted.frame == "lab"
    assert fitted.q[0, 0] == pytest.approx(-LIMITS.q_max[0])
