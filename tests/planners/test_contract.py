"""One contract over every registered planner (Gymnasium's test_envs.py, SB3's determinism test).

Each planner, on reasonable keypoints: returns OK, a uniform-dt trajectory without NaN, passes
every keypoint within its stated tolerance, respects the limits it claims, keeps the duration if it
says so, and gives the same trajectory for the same seed. On hopeless input it returns a status
instead of raising. Every plan is offered the trial's demonstrations (its own recording and other
trials); only a planner that declares them (``planned_from``) sees them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tests.helpers import drinking_like_demonstrations, drinking_like_keypoints
from trajbench import registry
from trajbench.checks import describe_limit_violations, keypoint_errors
from trajbench.robot import load_profile
from trajbench.types import Keypoints, Status

# Planner-specific constructor arguments that keep the contract test fast (a short real budget).
FAST_KWARGS: dict[str, dict] = {"ppo": {"profile": "test"}, "bspline-pso": {"n_generations": 10}}

SPECS = registry.specs()
IDS = [s.id for s in SPECS]


def make(spec: registry.PlannerSpec):
    try:
        return registry.make(spec.id, **FAST_KWARGS.get(spec.name, {}))
    except ImportError as exc:  # an optional extra that is not installed
        pytest.skip(f"{spec.id}: {exc}")


@pytest.fixture(scope="module")
def limits():
    return load_profile().limits


@pytest.fixture(scope="module")
def keypoints() -> Keypoints:
    return drinking_like_keypoints()


DEMOS = drinking_like_demonstrations()
"""The recordings behind the keypoints, offered to every planner."""


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_plans_reasonable_keypoints(spec, keypoints, limits) -> None:
    planner = make(spec)
    result = planner.plan(keypoints, limits, rng=np.random.default_rng(0), demonstrations=DEMOS)
    assert result.status is Status.OK, f"{spec.id}: {result.status.value}: {result.message}"
    traj = result.trajectory
    assert traj is not None
    assert traj.dt == planner.dt
    assert np.isfinite(traj.q).all(), f"{spec.id}: NaN in trajectory"
    if planner.keeps_duration:
        assert abs(traj.duration - keypoints.duration) <= planner.dt / 2 + 1e-9
    err = keypoint_errors(traj, keypoints).max()
    assert err <= planner.keypoint_tolerance + 1e-6, f"{spec.id}: keypoint error {err:.3g} rad"
    broken = describe_limit_violations(traj, limits, planner.enforced_limits)
    assert not broken, f"{spec.id}: {broken}"
    assert result.plan_time_s > 0


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_same_seed_same_trajectory(spec, keypoints, limits) -> None:
    planner = make(spec)
    a = planner.plan(keypoints, limits, rng=np.random.default_rng(7), demonstrations=DEMOS)
    b = make(spec).plan(keypoints, limits, rng=np.random.default_rng(7), demonstrations=DEMOS)
    assert a.status == b.status
    assert a.trajectory is not None and b.trajectory is not None
    assert np.array_equal(a.trajectory.q, b.trajectory.q), f"{spec.id}: not deterministic"


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_hopeless_limits_give_a_status_not_an_exception(spec, keypoints, limits) -> None:
    planner = make(spec)
    tiny = replace(limits, v_max=limits.v_max * 1e-3, v_safe=limits.v_safe * 1e-3,
                   a_max=limits.a_max * 1e-3, j_max=limits.j_max * 1e-3)  # fmt: skip
    result = planner.plan(keypoints, tiny, rng=np.random.default_rng(0), demonstrations=DEMOS)
    assert isinstance(result.status, Status)
    if result.status is Status.OK:
        # only a planner that claims no derivative limit may succeed here
        assert not set(planner.enforced_limits) & {"qd", "qdd", "qddd"}, spec.id
        assert planner.keeps_duration
    else:
        assert result.message, f"{spec.id}: a failure needs a message"


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_too_few_keypoints_is_a_status(spec, limits) -> None:
    planner = make(spec)
    kp = Keypoints(np.array([0.0, 1.0]), np.deg2rad([[-10, -20, 60, 0], [-20, -30, 90, -10.0]]))
    result = planner.plan(kp, limits, rng=np.random.default_rng(0), demonstrations=DEMOS)
    assert result.status in (Status.OK, Status.INVALID_INPUT), f"{spec.id}: {result.message}"
    if result.status is Status.INVALID_INPUT:
        assert str(planner.min_keypoints) in result.message


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_only_a_planner_that_declares_demonstrations_sees_them(spec, keypoints, limits) -> None:
    planner = make(spec)
    if planner.wants_demonstrations():
        bare = planner.plan(keypoints, limits, rng=np.random.default_rng(0))
        assert bare.status is Status.INVALID_INPUT and "has none" in bare.message, spec.id
        return
    offered = planner.plan(keypoints, limits, rng=np.random.default_rng(3), demonstrations=DEMOS)
    bare = make(spec).plan(keypoints, limits, rng=np.random.default_rng(3))
    assert offered.status == bare.status
    assert offered.trajectory is not None and bare.trajectory is not None
    assert np.array_equal(offered.trajectory.q, bare.trajectory.q), spec.id


def test_retiming_planners_state_where_they_pass_the_keypoints(keypoints, limits) -> None:
    from trajbench.checks import keypoint_errors

    for name, kwargs in (("toppra", {}), ("bspline-pso", {"n_generations": 10})):
        planner = registry.make(name, **kwargs)
        result = planner.plan(keypoints, limits, rng=np.random.default_rng(0), demonstrations=DEMOS)
        traj = result.trajectory
        assert traj.keypoint_times is not None, name
        assert keypoint_errors(traj, keypoints).max() <= planner.keypoint_tolerance + 1e-6, name
        assert not np.allclose(
            traj.keypoint_times, keypoints.t * traj.duration / keypoints.duration
        )


def test_non_finite_plan_is_invalid_output(keypoints, limits) -> None:
    """A planner whose trajectory holds NaN is recorded as ``invalid_output``, not an error."""
    from trajbench.planners.base import Planner, PlanOutput
    from trajbench.types import Trajectory

    class NaNPlanner(Planner):
        name = "nan-planner"

        def _plan(self, keypoints, limits, rng):
            q = np.zeros((round(keypoints.duration / self.dt) + 1, 4))
            q[7, 2] = np.nan
            return PlanOutput(Trajectory(self.dt, q))

    result = NaNPlanner().plan(keypoints, limits, rng=np.random.default_rng(0))
    assert result.status is Status.INVALID_OUTPUT, result.message
    assert "non-finite" in result.message and "elbow_flex" in result.message
    assert result.trajectory is None
