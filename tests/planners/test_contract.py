"""One contract over every registered planner (Gymnasium's test_envs.py, SB3's determinism test).

The checks live in :mod:`trajbench.testing`, so that ``trajbench check-planner`` and a plug-in's
own tests run the same ones. Each planner, on reasonable keypoints: returns OK, a uniform-dt
trajectory without NaN, passes every keypoint within its stated tolerance, respects the limits it
claims, keeps the duration if it says so, and gives the same trajectory for the same seed. On
hopeless input it returns a status instead of raising. Every plan is offered the trial's
demonstrations (its own recording and other trials); only a planner that declares them
(``planned_from``) sees them (the ``demonstrations`` check).
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import drinking_like_demonstrations
from trajbench import registry
from trajbench.robot import load_profile
from trajbench.testing import (
    CONTRACT_CHECKS,
    ContractCheck,
    drinking_like_keypoints,
    planner_factory,
    run_check,
)
from trajbench.types import Keypoints, Status

# Planner-specific settings that keep the contract test fast (a short real budget).
FAST_SETTINGS: dict[str, dict] = {"ppo": {"profile": "test"}, "bspline-pso": {"n_generations": 10}}

SPECS = registry.specs()
IDS = [s.id for s in SPECS]


@pytest.fixture(scope="module")
def limits():
    return load_profile().limits


@pytest.fixture(scope="module")
def keypoints() -> Keypoints:
    return drinking_like_keypoints()


@pytest.mark.parametrize("check", CONTRACT_CHECKS, ids=[c.name for c in CONTRACT_CHECKS])
@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_planner_contract(spec, check: ContractCheck, keypoints, limits) -> None:
    """The checks of trajbench.testing (what `trajbench check-planner` runs) on every planner."""
    try:
        make = planner_factory(spec.id, **FAST_SETTINGS.get(spec.name, {}))
    except ImportError as exc:  # an optional extra that is not installed
        pytest.skip(f"{spec.id}: {exc}")
    result = run_check(check, make, keypoints, limits)
    assert result.passed, f"{spec.id}: {check.name}: {result.problems}"


DEMOS = drinking_like_demonstrations()
"""The recordings behind the keypoints."""


def _learns_from_demonstrations(spec) -> bool:
    try:
        return spec.load().wants_demonstrations()
    except ImportError:  # an optional extra that is not installed: the contract test skips it
        return False


LFD_SPECS = [s for s in SPECS if _learns_from_demonstrations(s)]


@pytest.mark.parametrize("spec", LFD_SPECS, ids=[s.id for s in LFD_SPECS])
def test_a_planner_that_declares_demonstrations_says_it_has_none_without_them(
    spec, keypoints, limits
) -> None:
    """Beside the ``demonstrations`` check: the refusal's message says what is missing."""
    planner = planner_factory(spec.id, **FAST_SETTINGS.get(spec.name, {}))()
    bare = planner.plan(keypoints, limits, rng=np.random.default_rng(0))
    assert bare.status is Status.INVALID_INPUT and "has none" in bare.message, spec.id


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
