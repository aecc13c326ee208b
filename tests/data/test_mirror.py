"""Healthy-to-affected mirroring and the anatomical/lab frames."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.testing import assert_allclose, assert_array_equal

from trajbench.data.mirror import MIRROR_SIGNS, mirror, to_anatomical, to_lab_frame
from trajbench.types import JointSeries

angles = arrays(np.float64, (6, 4), elements=st.floats(-3.0, 3.0, allow_nan=False))


def _series(q: np.ndarray, side: str = "R", frame: str = "anatomical") -> JointSeries:
    return JointSeries(np.arange(q.shape[0]) * 0.01, q, side=side, frame=frame, trial="DR1")


@settings(max_examples=50, deadline=None)
@given(q=angles, side=st.sampled_from("LR"), frame=st.sampled_from(["anatomical", "lab"]))
def test_mirroring_twice_is_the_identity(q: np.ndarray, side: str, frame: str) -> None:
    x = _series(q, side, frame)
    twice = mirror(mirror(x))
    assert_array_equal(twice.q, x.q)
    assert (twice.side, twice.frame) == (x.side, x.frame)


@settings(max_examples=50, deadline=None)
@given(q=angles, side=st.sampled_from("LR"))
def test_mirroring_commutes_with_the_lab_frame(q: np.ndarray, side: str) -> None:
    x = _series(q, side)
    assert_array_equal(mirror(to_lab_frame(x)).q, to_lab_frame(mirror(x)).q)
    assert_array_equal(to_anatomical(to_lab_frame(x)).q, x.q)


def test_anatomical_mirror_keeps_the_angles_and_flips_the_side() -> None:
    q = np.array([[0.1, -0.5, 1.2, -0.3], [0.2, -0.4, 1.3, -0.2]])
    m = mirror(_series(q, "L"))
    assert m.side == "R"
    assert_array_equal(m.q, q)
    assert m.trial_id == "DR1"


def test_lab_left_is_sign_flipped_lab_right_of_the_same_anatomical_motion() -> None:
    q = np.array([[0.1, -0.5, 1.2, -0.3], [0.2, -0.4, 1.3, -0.2]])
    right = to_lab_frame(_series(q, "R"))
    left = to_lab_frame(_series(q, "L"))
    assert_array_equal(right.q, q)  # the lab frame is defined on the right arm
    # J1 (vertical axis) and J4 (forearm axis) lie in the mirror plane: they flip
    assert_array_equal(left.q[:, [0, 3]], -right.q[:, [0, 3]])
    # J2 and J3 (medio-lateral axes, normal to the plane) keep their sign
    assert_array_equal(left.q[:, [1, 2]], right.q[:, [1, 2]])
    assert_array_equal(MIRROR_SIGNS, [-1, 1, 1, -1])


@pytest.mark.parametrize("axis", [0, 1, 2, 3])
def test_reflection_of_a_rotation_matches_the_mirror_signs(axis: int) -> None:
    """M R_n(θ) M = R_{Mn}(-θ): axes in the sagittal plane flip, the normal axis keeps θ."""
    theta = 0.7
    # lab axes at the zero posture: x medio-lateral (mirror normal), y anterior, z up
    axes = {0: [0, 0, 1], 1: [1, 0, 0], 2: [1, 0, 0], 3: [0, 1, 0]}  # J1 z, J2/J3 x, J4 y
    n = np.array(axes[axis], dtype=float)
    reflect = np.diag([-1.0, 1.0, 1.0])

    def rot(a: np.ndarray, ang: float) -> np.ndarray:
        k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        return np.eye(3) + np.sin(ang) * k + (1 - np.cos(ang)) * k @ k

    mirrored = reflect @ rot(n, theta) @ reflect
    # the same lab axis n, with the angle times the mirror sign
    assert_allclose(
        mirrored, rot(n, MIRROR_SIGNS[axis] * theta), atol=1e-12, err_msg=f"J{axis + 1}"
    )
