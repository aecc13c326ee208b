"""An independent check of the minimum-jerk optimum through the keypoints.

The continuous problem, min Σ_j ∫ q⃛_j² dt through the keypoints at their times with rest
(v = a = 0) at both ends, has as its solution the piecewise quintic that is C⁴ at the interior
keypoints (Euler-Lagrange: q⁽⁶⁾ = 0 between them; the free interior derivatives give C⁴): the
clamped quintic interpolating spline, scipy's ``make_interp_spline(k=5, bc_type=([(1, 0), (2, 0)],
[(1, 0), (2, 0)]))``. Here that spline is checked against a direct solve of those conditions, and
``casadi-minjerk`` with zero tolerance against the spline: its problem is the same one posed on
the output grid (a C² cubic spline with knots at the samples, ``trajbench.minjerk``), so it
equals the continuous optimum up to its discretisation error, which falls as dt².
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.interpolate import make_interp_spline

from tests.helpers import drinking_like_keypoints
from trajbench import registry
from trajbench.robot import load_profile

SPLINE_TOL = 1e-9
"""Agreement [rad] of scipy's spline with the direct solve of the optimality conditions."""

GRID_GAP_AT_10_MS = 1e-5
"""Largest gap [rad] of the grid optimum (dt = 0.01 s) to the continuous one (measured 6.0e-6)."""

RICHARDSON_TOL = 1e-7
"""Gap [rad] of the Richardson extrapolation of two grids to the continuous optimum (measured
1.9e-8 from dt = 0.01 and 0.005 s)."""

KP = drinking_like_keypoints()
REST = [(1, np.zeros(4)), (2, np.zeros(4))]


def clamped_quintic_spline(t, q):
    return make_interp_spline(t, q, k=5, bc_type=(REST, REST), axis=0)


def direct_min_jerk(t: np.ndarray, q: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The piecewise quintic through ``q`` [rad] (K, J) at ``t`` [s] (K,), C⁴ at the interior
    keypoints, v = a = 0 at both ends, by one dense linear solve; evaluated at ``times``."""
    k = len(t)
    n = 6 * (k - 1)
    a = np.zeros((n, n))
    b = np.zeros((n, q.shape[1]))

    def row(h: float, d: int) -> np.ndarray:  # d-th derivative of Σ c_i τ^i at τ = h
        out = np.zeros(6)
        for i in range(d, 6):
            out[i] = np.prod(np.arange(i, i - d, -1)) * h ** (i - d)
        return out

    r = 0
    for s in range(k - 1):
        h = t[s + 1] - t[s]
        a[r, 6 * s : 6 * s + 6], b[r] = row(0.0, 0), q[s]
        a[r + 1, 6 * s : 6 * s + 6], b[r + 1] = row(h, 0), q[s + 1]
        r += 2
        if s < k - 2:
            for d in range(1, 5):
                a[r, 6 * s : 6 * s + 6] = row(h, d)
                a[r, 6 * (s + 1) : 6 * (s + 1) + 6] = -row(0.0, d)
                r += 1
    for d in (1, 2):
        a[r, 0:6] = row(0.0, d)
        a[r + 1, n - 6 : n] = row(t[-1] - t[-2], d)
        r += 2
    c = np.linalg.solve(a, b)
    seg = np.clip(np.searchsorted(t, times, side="right") - 1, 0, k - 2)
    tau = times - t[seg]
    powers = tau[:, None] ** np.arange(6)
    return np.stack([np.einsum("ni,nij->nj", powers, c.reshape(k - 1, 6, -1)[seg])])[0]


def test_the_clamped_quintic_spline_is_the_continuous_optimum() -> None:
    times = np.linspace(0.0, KP.duration, 1201)
    direct = direct_min_jerk(KP.t, KP.q, times)
    assert_allclose(clamped_quintic_spline(KP.t, KP.q)(times), direct, rtol=0, atol=SPLINE_TOL,
                    err_msg="scipy's spline is not the minimum-jerk interpolant")  # fmt: skip


def _grid_optimum(dt: float) -> np.ndarray:
    planner = registry.make("casadi-minjerk", tolerance=0.0, dt=dt)
    result = planner.plan(KP, load_profile().limits, rng=np.random.default_rng(0))
    assert result.ok, result.message
    return np.asarray(result.trajectory.q)


def test_casadi_minjerk_at_zero_tolerance_converges_to_the_spline_as_dt_squared() -> None:
    spline = clamped_quintic_spline(KP.t, KP.q)
    gaps = {}
    for dt in (0.02, 0.01, 0.005):
        q = _grid_optimum(dt)
        gaps[dt] = float(np.abs(q - spline(np.arange(len(q)) * dt)).max())
    assert gaps[0.01] < GRID_GAP_AT_10_MS, gaps
    for coarse, fine in ((0.02, 0.01), (0.01, 0.005)):
        assert gaps[coarse] / gaps[fine] == pytest.approx(4.0, rel=0.1), f"not O(dt^2): {gaps}"
    coarse_q, fine_q = _grid_optimum(0.01), _grid_optimum(0.005)[::2]
    extrapolated = (4 * fine_q - coarse_q) / 3
    assert_allclose(extrapolated, spline(np.arange(len(coarse_q)) * 0.01), rtol=0,
                    atol=RICHARDSON_TOL, err_msg="the grid optima's limit")  # fmt: skip
