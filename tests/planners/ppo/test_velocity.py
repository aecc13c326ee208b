"""The PPO plan respects V_max: the final projection of the policy's trajectory, alone and on a
trial whose plan broke the velocity limit without it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_array_equal

pytest.importorskip("stable_baselines3")

from tests.planners.ppo.cases import synthetic_keypoints
from trajbench.checks import LIMIT_RTOL, describe_limit_violations
from trajbench.planners.ppo import make_config
from trajbench.planners.ppo.reference import NormalisedReference
from trajbench.planners.ppo.training import velocity_projection
from trajbench.registry import make
from trajbench.types import Status, Trajectory

DT = 0.01


def test_projection_bounds_every_step_and_leaves_a_slow_plan_alone() -> None:
    rng = np.random.default_rng(3)
    q = np.cumsum(rng.normal(0.0, 0.02, size=(400, 4)), axis=0)
    v_max = np.array([1.0, 2.0, 50.0, 1.5])  # joint 3 never too fast
    out = velocity_projection(q, DT, v_max)
    assert (np.abs(np.diff(out, axis=0)) <= v_max * DT * (1 + 1e-12)).all()
    assert_array_equal(out[:, 2], q[:, 2])
    assert (out.min(axis=0) >= q.min(axis=0)).all() and (out.max(axis=0) <= q.max(axis=0)).all()
    velocity = Trajectory(DT, out).qd
    assert (np.abs(velocity[1:-1]) <= v_max * (1 + LIMIT_RTOL)).all(), "central differences"
    assert velocity_projection(q, DT, np.full(4, 100.0)) is q


def test_projection_changes_the_plan_only_around_the_fast_stretch() -> None:
    t = np.arange(0.0, 3.0 + DT / 2, DT)
    rest_to_rest = (1 - np.cos(np.pi * t / 3.0)) / 2
    q = np.stack([rest_to_rest * s for s in (0.5, 1.0, 1.5, 0.2)], axis=1)
    peak = np.abs(Trajectory(DT, q).qd).max(axis=0)
    v_max = peak * np.array([2.0, 2.0, 0.9, 2.0])
    out = velocity_projection(q, DT, v_max)
    changed = np.abs(out - q).max(axis=0)
    assert changed[[0, 1, 3]].max() == 0 and 0 < changed[2] < 0.05
    assert out[0, 2] == pytest.approx(q[0, 2]) and out[-1, 2] == pytest.approx(q[-1, 2])
    assert np.abs(Trajectory(DT, out).qd[:, 2]).max() <= v_max[2] * (1 + LIMIT_RTOL)


def test_a_plan_that_broke_v_max_now_meets_it(profile_limits) -> None:
    """Tight limits: V_max of the elbow just below the reference's own peak speed, so that the
    policy's trajectory, before the projection, breaks it (the case is checked)."""
    keypoints = synthetic_keypoints()
    config = make_config("test")
    reference = NormalisedReference(keypoints, profile_limits, config.env.substeps,
                                    config.env.rest_ends)  # fmt: skip
    tau = np.linspace(0.0, 1.0, 2001)
    peak = np.abs(reference.velocities(tau)).max(axis=0)
    v_max = np.minimum(profile_limits.v_max, peak * 2.0)
    v_max[2] = 0.93 * peak[2]
    limits = replace(profile_limits, v_max=v_max, v_safe=np.minimum(profile_limits.v_safe, v_max))
    planner = make("ppo", config=config)
    result = planner.plan(keypoints, limits, rng=np.random.default_rng(0))
    assert result.trajectory is not None
    # The same policy without the projection: what the planner returned before.
    from trajbench.planners.ppo import train
    from trajbench.planners.ppo.reference import apply_action
    from trajbench.planners.ppo.training import policy_actions

    seed = int(np.random.default_rng(0).integers(2**31 - 1))
    policy = train(keypoints, limits, config=config, seed=seed)
    grid = np.minimum(np.arange(0.0, keypoints.duration + DT / 2, DT), keypoints.duration)
    at = grid / keypoints.duration
    obs = policy.reference.observations(at, config.env.include_velocity)
    _, raw = apply_action(policy.reference, at, policy_actions(policy.best.model, obs), config.env)
    before = describe_limit_violations(Trajectory(DT, raw), limits, ("qd",))
    assert before, "the case breaks V_max without the projection"
    assert np.array_equal(policy.trajectory(DT).q, result.trajectory.q)
    assert describe_limit_violations(result.trajectory, limits, ("qd",)) == []
    assert result.status == Status.OK, result.message
