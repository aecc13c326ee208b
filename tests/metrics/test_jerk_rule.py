"""The jerk metrics see every frequency the grid can carry, so a rough plan cannot score smooth.

The central five-point jerk stencil at the samples cancels the odd-even zigzag q_n = (-1)^n
exactly; a plan that minimised a jerk cost measured with it could hide jerk at the limit in that
null space and score below the true optimum. The interval jerk (third differences) has no such
null space: these tests build the zigzag, and the plan that minimises the measured cost itself.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.testing import assert_allclose

from tests.helpers import drinking_like_keypoints
from trajbench.curves import jerk_cost
from trajbench.derivatives import finite_differences, stencil_weights
from trajbench.minjerk import optimal_jerk_cost
from trajbench.robot import load_profile
from trajbench.types import Keypoints, Trajectory

DT = 0.01


def _central_five_point_jerk(q: np.ndarray) -> np.ndarray:
    """The sample-centred stencil the metrics no longer use, for contrast, shape (N - 4, J)."""
    w = stencil_weights(np.arange(-2.0, 3.0), 3)
    return sum(wk * q[k : len(q) - 4 + k] for k, wk in enumerate(w)) / DT**3


def test_the_gain_of_the_interval_jerk_is_zero_only_at_zero_frequency() -> None:
    n = np.arange(400)
    mid = np.arange(1, len(n) - 2) + 0.5  # interior intervals' midpoints, in samples
    for w in np.linspace(0.05, np.pi, 40):
        q = np.cos(w * n)[:, None]
        measured = finite_differences(q, DT).qddd[1:-1, 0]
        expected = (2 * np.sin(w / 2)) ** 3 * np.sin(w * mid) / DT**3
        assert_allclose(measured, expected, rtol=1e-6, atol=1e-6 / DT**3,
                        err_msg=f"gain at w = {w:.3f} rad/sample")  # fmt: skip
    zigzag = (-1.0) ** n[:, None]
    assert np.abs(_central_five_point_jerk(zigzag)).max() < 1e-6, "the old stencil is blind to it"


def test_a_zigzag_on_a_smooth_plan_scores_rough() -> None:
    limits = load_profile().limits
    kp = drinking_like_keypoints()
    t = np.arange(round(kp.duration / DT) + 1) * DT
    smooth = np.stack([np.interp(t, kp.t, kp.q[:, j]) for j in range(4)], axis=1)
    smooth = Trajectory(DT, smooth).q  # a plan; its derivatives by the project's rule
    eps = 2e-5  # rad: 0.001 deg, invisible in the angle
    zig = smooth + eps * (-1.0) ** np.arange(len(t))[:, None]
    base, rough = Trajectory(DT, smooth), Trajectory(DT, zig)
    zig_jerk = 8 * eps / DT**3  # the zigzag's own third difference
    assert (jerk_cost(rough) > jerk_cost(base) + 0.9 * zig_jerk**2 * base.duration).all()
    assert (np.abs(rough.qddd).max(axis=0) > 0.9 * zig_jerk).all()
    assert (rough.qddd.std(axis=0) > 0.9 * zig_jerk).all()
    old = np.abs(_central_five_point_jerk(zig) - _central_five_point_jerk(smooth)).max()
    assert old < 1e-6 * zig_jerk, "what the old rule saw of the same zigzag"
    del limits


def _least_measured_cost(keypoints: Keypoints, n: int) -> float:
    """The least jerk cost the metric can give a plan of ``n`` samples through ``keypoints``
    (on samples) at rest at both ends (eq. 14): min ||D q||^2 dt subject to those equalities,
    D the metric's jerk operator. An equality-constrained QP per joint, solved by its KKT system."""
    d = sp.csr_matrix(finite_differences(np.eye(n), DT).qddd)
    fd = finite_differences(np.eye(n), DT)
    idx = np.rint(keypoints.t / DT).astype(int)
    rows = [np.eye(n)[idx], fd.qd[[0, -1]], fd.qdd[[0, -1]]]
    a = sp.csr_matrix(np.vstack(rows))
    h = 2 * DT * (d.T @ d)
    kkt = sp.bmat([[h, a.T], [a, None]], format="csc")
    total = 0.0
    for j in range(4):
        rhs = np.concatenate([np.zeros(n), keypoints.q[:, j], np.zeros(4)])
        q = spla.spsolve(kkt, rhs)[:n]
        total += float(jerk_cost(Trajectory(DT, np.repeat(q[:, None], 4, axis=1)))[0])
    return total


def test_no_plan_scores_below_the_minimum_jerk_optimum() -> None:
    """Minimising the measured jerk cost itself, over the optimum's own constraints, cannot beat
    the optimum (with the old stencil such plans scored 0.34-0.83 of it)."""
    limits = load_profile().limits
    kp = drinking_like_keypoints()
    kp = Keypoints(np.round(kp.t / DT) * DT, kp.q, source=kp.source)  # keypoints on samples
    n = round(kp.duration / DT) + 1
    gamed = _least_measured_cost(kp, n)
    best = optimal_jerk_cost(kp, limits, tolerance=0.0, dt=DT)
    assert gamed >= 0.99 * best, f"a plan scores {gamed / best:.3f} of the optimum"
