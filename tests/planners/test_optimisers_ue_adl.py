"""casadi-minjerk, bspline-pso, toppra and ruckig on the real UE-ADL trials.

On every trial each planner meets its stated keypoint tolerance and the limits it claims, or
records an honest failure status with a reason. The trials go through the runner's own
preparation (mirroring to the affected arm, fitting, 20 keypoints). The full sweep over all
subjects and both arms is marked slow; a short real version runs three trials.
"""

from __future__ import annotations

import numpy as np
import pytest

from trajbench import registry
from trajbench.checks import describe_limit_violations, keypoint_errors
from trajbench.experiment import ExperimentConfig, prepare_trials
from trajbench.robot import load_profile
from trajbench.tasks import task_rng
from trajbench.types import Status

PLANNERS = ("casadi-minjerk-v1", "bspline-pso-v1", "toppra-v1", "ruckig-v1")
HONEST_FAILURES = {Status.INFEASIBLE, Status.SOLVER_FAILED, Status.LIMIT_VIOLATION}
"""Failure statuses a planner may report for a hard trial (with a message)."""
SHORT_TRIALS = ("ADL001/DR1", "ADL004/DL3", "ADL008/DR5")


def ue_adl_trials(shared_data, subjects=None):
    config = ExperimentConfig(dataset=f"ue-adl:{shared_data / 'ue_adl'}", subjects=subjects)
    return prepare_trials(config, load_profile().limits)


def check_planner_on_trials(planner_id: str, trials) -> dict[str, int]:
    """Plan every trial; assert OK plans meet their claims and failures say why."""
    limits = load_profile().limits
    planner = registry.make(planner_id)
    counts: dict[str, int] = {}
    for trial in trials:
        result = planner.plan(trial.keypoints, limits, rng=task_rng(0, trial.trial, planner_id))
        counts[result.status.value] = counts.get(result.status.value, 0) + 1
        where = f"{planner_id} on {trial.trial}"
        if result.status is not Status.OK:
            assert result.status in HONEST_FAILURES, f"{where}: {result.status}: {result.message}"
            assert result.message, f"{where}: a failure needs a reason"
            continue
        traj = result.trajectory
        err = keypoint_errors(traj, trial.keypoints).max()
        assert err <= planner.keypoint_tolerance + 1e-6, f"{where}: keypoint error {err:.3g}"
        assert not describe_limit_violations(traj, limits, planner.enforced_limits), where
        assert np.isfinite(traj.q).all(), where
        if planner.keeps_duration:
            assert abs(traj.duration - trial.keypoints.duration) <= planner.dt / 2 + 1e-9, where
    return counts


@pytest.mark.parametrize("planner_id", PLANNERS)
def test_a_few_ue_adl_trials(shared_data, planner_id) -> None:
    trials = [t for t in ue_adl_trials(shared_data, ["ADL001", "ADL004", "ADL008"])
              if t.trial in SHORT_TRIALS]  # fmt: skip
    assert len(trials) == len(SHORT_TRIALS)
    counts = check_planner_on_trials(planner_id, trials)
    assert counts.get("ok", 0) == len(trials), counts


@pytest.mark.slow
@pytest.mark.parametrize("planner_id", PLANNERS)
def test_every_ue_adl_trial(shared_data, planner_id) -> None:
    trials = ue_adl_trials(shared_data)
    assert len(trials) == 81, "8 subjects, both arms"
    check_planner_on_trials(planner_id, trials)
