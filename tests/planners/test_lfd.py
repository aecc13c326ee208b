"""The learning-from-demonstration planners (promp, dmp) and the demonstrations a planning problem
carries: who sees what, leave-one-out, exact conditioning, the refused weight counts, the
library's in-place rescaling kept away from the caller's arrays, the stored spread and the DMP's
honest keypoint errors."""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np
import pytest

from tests.helpers import drinking_like_demonstrations, drinking_like_keypoints
from trajbench import registry
from trajbench.checks import keypoint_errors
from trajbench.errors import InputError
from trajbench.planners.lfd.promp import PROMP_KEYPOINT_TOL, SPREAD_SERIES
from trajbench.robot import load_profile
from trajbench.types import (
    KEYPOINTS_DATA,
    OTHER_TRIALS,
    OWN_RECORDING,
    Demonstrations,
    JointSeries,
    Status,
)

pytest.importorskip("movement_primitives.promp", reason="the lfd extra is not installed")


LIMITS = load_profile().limits
KP = drinking_like_keypoints()
DEMOS = drinking_like_demonstrations()


def _plan(name: str, demos: Demonstrations = DEMOS, kp=KP, **settings):
    return registry.make(name, **settings).plan(kp, LIMITS, rng=np.random.default_rng(0),
                                                 demonstrations=demos)  # fmt: skip


def test_promp_passes_the_keypoints_to_1e_9_rad_and_learns_only_from_the_others() -> None:
    result = _plan("promp")
    assert result.ok, result.message
    err = keypoint_errors(result.trajectory, KP).max()
    assert err <= PROMP_KEYPOINT_TOL, f"keypoint error {err:.3g} rad"
    assert result.info["keypoint_error_model"] <= PROMP_KEYPOINT_TOL
    assert result.info["demonstrations"] == [o.trial_id for o in DEMOS.others]
    assert DEMOS.trial not in result.info["demonstrations"]
    assert abs(result.trajectory.duration - KP.duration) <= 1e-9, "the trial's duration"


def test_promp_follows_the_demonstrations_between_the_keypoints_better_than_with_one() -> None:
    """Learned from the others, the plan lies closer to the trial's own (unseen) motion between
    the keypoints than a ProMP whose two demonstrations are the farthest others."""
    own = DEMOS.own
    grid_q = own.q  # own recording is at 100 Hz, as the plan
    near = _plan("promp").trajectory.q
    far = _plan("promp", Demonstrations(None, DEMOS.others[::3], DEMOS.trial)).trajectory.q
    n = min(len(grid_q), len(near))
    rmse_near = np.sqrt(np.mean((near[:n] - grid_q[:n]) ** 2))
    rmse_far = np.sqrt(np.mean((far[:n] - grid_q[:n]) ** 2))
    assert rmse_near < rmse_far, (rmse_near, rmse_far)


@pytest.mark.parametrize("n_weights", [10, 20])
def test_promp_refuses_weights_that_cannot_pass_the_keypoints(n_weights: int) -> None:
    result = _plan("promp", n_weights=n_weights)
    assert result.status is Status.INVALID_INPUT
    assert f"{n_weights} weights per joint cannot pass 20 keypoints" in result.message
    assert "n_weights >= 21" in result.message


def test_the_library_conditioning_fails_silently_where_promp_refuses() -> None:
    """Why the refusal: the library's via_points with weights <= keypoints returns a mean that
    misses the keypoints, without an error."""
    from movement_primitives.promp import ProMP, via_points

    from trajbench.planners.lfd.common import on_phase

    promp = ProMP(4, 10)
    phases = np.linspace(0.0, 1.0, 100)
    promp.imitate(np.stack([phases.copy() for _ in DEMOS.others]),
                  np.stack([on_phase(o, 100) for o in DEMOS.others]))  # fmt: skip
    s = KP.t / KP.duration
    conditioned = via_points(promp, s, KP.q)
    miss = np.abs(conditioned.mean_trajectory(s.copy()) - KP.q).max()
    assert miss > 1e-3, f"the library passed 20 keypoints with 10 weights ({miss:.3g} rad)"


def test_the_library_rescales_a_time_array_in_place_and_promp_never_hands_it_one() -> None:
    from movement_primitives.promp import ProMP

    t = np.linspace(0.0, 6.0, 50)
    ProMP(4, 5).weights(t, np.zeros((50, 4)))
    assert t[-1] == pytest.approx(1.0), "the library no longer rescales in place (0.9.1 did)"
    writable = [JointSeries(o.t.copy(), o.q.copy(), subject="S", trial=o.trial, task="x")
                for o in DEMOS.others]  # fmt: skip
    before = [(s.t.copy(), s.q.copy()) for s in writable]
    t_kp = KP.t.copy()
    result = _plan("promp", Demonstrations(None, tuple(writable), "S/DR1"))
    assert result.ok, result.message
    for s, (t0, q0) in zip(writable, before, strict=True):
        assert np.array_equal(s.t, t0) and np.array_equal(s.q, q0)
    assert np.array_equal(KP.t, t_kp)


def test_promp_needs_two_other_trials() -> None:
    result = _plan("promp", Demonstrations(DEMOS.own, DEMOS.others[:1], DEMOS.trial))
    assert result.status is Status.INVALID_INPUT and "at least 2 other trials" in result.message


def test_promp_spread_is_zero_at_the_keypoints_and_open_between() -> None:
    """With 25 weights for 20 keypoints (5 free per joint); the default K + 1 leaves one."""
    result = _plan("promp", n_weights=25)
    sd = np.asarray(result.info["joint_series"][SPREAD_SERIES])
    traj = result.trajectory
    assert sd.shape == traj.q.shape
    at_kp = np.rint(KP.t / traj.dt).astype(int)
    between = np.rint((KP.t[:-1] + KP.t[1:]) / 2 / traj.dt).astype(int)
    assert sd[at_kp].max() < 1e-8, "conditioned on the keypoints: no spread there"
    assert sd[between].min() > 1e3 * sd[at_kp].max(), "spread between the keypoints"


def test_dmp_imitates_its_own_recording_from_the_first_to_the_last_keypoint() -> None:
    result = _plan("dmp")
    assert result.ok, result.message
    info = result.info
    assert info["demonstration"] == DEMOS.own.trial_id
    errors = np.asarray(info["keypoint_errors"])
    assert errors.shape == (KP.count, 4)
    assert errors[0].max() < 1e-12, "a DMP starts exactly at its start"
    assert info["goal_error"] < 1e-2
    measured = keypoint_errors(result.trajectory, KP)
    np.testing.assert_allclose(errors, measured, atol=1e-6, err_msg="stored errors are the plan's")
    assert info["interior_error_max"] > 1e-6, "a DMP does not pass the interior keypoints"


def test_dmp_beyond_its_keypoint_tolerance_is_a_limit_violation_with_the_miss() -> None:
    result = _plan("dmp", keypoint_tolerance=1e-6)
    assert result.status is Status.LIMIT_VIOLATION
    assert "missed by" in result.message and result.trajectory is not None


def test_the_planners_need_the_data_they_declare() -> None:
    assert registry.make("promp").planned_from == (KEYPOINTS_DATA, OTHER_TRIALS)
    assert registry.make("dmp").planned_from == (KEYPOINTS_DATA, OWN_RECORDING)
    result = _plan("dmp", Demonstrations(None, DEMOS.others, DEMOS.trial))
    assert result.status is Status.INVALID_INPUT and "own mirrored recording" in result.message
    result = _plan("promp", Demonstrations(DEMOS.own, (), DEMOS.trial))
    assert result.status is Status.INVALID_INPUT and "other trials" in result.message


def test_a_planner_is_given_only_what_it_declares() -> None:
    seen = []
    from trajbench.planners.lfd.dmp import DMPPlanner

    class Spy(DMPPlanner):
        def _plan_demonstrated(self, keypoints, limits, rng, demonstrations):
            seen.append(demonstrations)
            return super()._plan_demonstrated(keypoints, limits, rng, demonstrations)

    Spy().plan(KP, LIMITS, rng=np.random.default_rng(0), demonstrations=DEMOS)
    assert seen[0].own is DEMOS.own and seen[0].others == ()


def test_the_planned_trial_cannot_be_its_own_other_trial() -> None:
    with pytest.raises(InputError, match="among its own other trials"):
        Demonstrations(DEMOS.own, (DEMOS.own,), DEMOS.own.trial_id)


def test_without_the_library_a_run_is_missing_dependency(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "movement_primitives.promp", None)
    result = _plan("promp")
    assert result.status is Status.MISSING_DEPENDENCY and "trajbench[lfd]" in result.message


def test_promp_takes_one_weight_more_than_keypoints_by_default() -> None:
    assert _plan("promp").info["n_weights"] == KP.count + 1
    assert _plan("promp", n_weights=30).info["n_weights"] == 30


def test_fixed_seed_gives_the_same_promp_plan() -> None:
    a, b = _plan("promp"), _plan("promp")
    assert np.array_equal(a.trajectory.q, b.trajectory.q)


def test_other_trials_are_grouped_by_subject_task_and_arm() -> None:
    from trajbench.experiment import with_other_trials
    from trajbench.tasks import TrialInput

    def trial(subject: str, task: str, side: str, n: int) -> TrialInput:
        s = replace(DEMOS.own, subject=subject, task=task, side=side, trial=f"T{n}")
        return TrialInput(s.trial_id, KP, s, {})

    trials = [trial("A", "d", "L", 1), trial("A", "d", "L", 2), trial("A", "d", "R", 3),
              trial("A", "c", "L", 4), trial("B", "d", "L", 5), trial("A", "d", "L", 6),
              replace(trial("A", "d", "L", 7), infeasible="beyond the range")]  # fmt: skip
    out = {t.trial: [o.trial_id for o in t.others] for t in with_other_trials(trials)}
    assert out["A/T1"] == ["A/T2", "A/T6"], "same subject, task and arm; never itself"
    assert out["A/T3"] == [] and out["A/T4"] == [] and out["B/T5"] == []
    assert out["A/T7"] == ["A/T1", "A/T2", "A/T6"], "an infeasible trial is nobody's demo"


def test_an_experiment_stores_what_each_planner_saw_and_the_promp_band(tmp_path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trajbench.experiment import ExperimentConfig, build_tasks, prepare_trials
    from trajbench.planners.lfd.band import draw_band, promp_band
    from trajbench.runner import run_experiment
    from trajbench.store import ResultsStore
    from trajbench.summary import summarize, text_table

    config = ExperimentConfig(planners=("quintic", "promp", "dmp"), subjects=("DEMO01",))
    trials = prepare_trials(config, config.limits)
    tasks = build_tasks(config, trials, config.limits)
    given = {(t.spec.name, t.trial.trial): len(t.trial.others) for t in tasks}
    assert given[("promp", "DEMO01/DR1")] == 4, "the other four trials of the subject"
    assert given[("quintic", "DEMO01/DR1")] == 0 and given[("dmp", "DEMO01/DR1")] == 0
    outcome = run_experiment(config, tmp_path, progress=False)
    assert {r.status for r in outcome.records} == {"ok"}, [r.message for r in outcome.records]
    with ResultsStore(outcome.db_path) as store:
        records = store.run_records(outcome.experiment_id)
        seen = {r.planner: r.planned_from for r in records}
        assert seen == {"quintic": ("keypoints",), "promp": ("keypoints", "other-trials"),
                        "dmp": ("keypoints", "own-recording")}  # fmt: skip
        runs = store.runs(outcome.experiment_id)
        run_id = int(runs.loc[runs["planner"] == "promp", "id"].iloc[0])
        band = promp_band(store, run_id)
        assert band.sd.shape == band.mean.shape and band.sd.max() > 0
        with pytest.raises(InputError, match="promp_sd"):
            promp_band(store, int(runs.loc[runs["planner"] == "quintic", "id"].iloc[0]))
    fig, ax = plt.subplots()
    draw_band(ax, band, 2)
    assert len(ax.collections) == 1 and len(ax.lines) == 1
    plt.close(fig)
    text = text_table(summarize(outcome.db_path))
    assert ("planned from: quintic: keypoints; promp: keypoints + other-trials; "
            "dmp: keypoints + own-recording") in text  # fmt: skip


def test_the_lfd_planners_are_part_of_all_with_their_extra() -> None:
    chosen = {s.name: s for s in registry.resolve("all")}
    assert {"promp", "dmp"} <= set(chosen)
    assert chosen["promp"].extra == chosen["dmp"].extra == "lfd"


@pytest.mark.shared
def test_promp_passes_the_keypoints_of_an_ill_conditioned_trial(shared_data) -> None:
    """ADL004/CR3: Φ Σ Φᵀ has a condition number of ~4.5e8, and one conditioning update missed
    a keypoint by 1.5e-9 rad; iterative refinement brings it to round-off."""
    from trajbench.experiment import ExperimentConfig, prepare_trials

    config = ExperimentConfig(dataset=f"ue-adl/comb-hair/v1:{shared_data / 'ue_adl'}",
                              subjects=("ADL004",), side="R", fit="record")  # fmt: skip
    trial = next(t for t in prepare_trials(config, config.limits) if t.trial == "ADL004/CR3")
    result = registry.make("promp").plan(trial.keypoints, config.limits,
                                         rng=np.random.default_rng(0),
                                         demonstrations=trial.demonstrations())  # fmt: skip
    assert result.ok, result.message
    assert result.info["gram_condition"] > 1e8
    assert result.info["keypoint_error_model"] < 1e-12


def test_promp_default_weights_keep_a_few_keypoints_smooth() -> None:
    """Five keypoints: K + 1 weights stay below quintic's jerk cost (0.53 of it), 25 weights
    leave 20 free per joint that the demonstrations barely constrain (13 times)."""
    from trajbench.curves import jerk_cost

    kp = drinking_like_keypoints(k=5)
    quintic = jerk_cost(
        registry.make("quintic").plan(kp, LIMITS, rng=np.random.default_rng(0)).trajectory
    )
    default = jerk_cost(_plan("promp", kp=kp).trajectory)
    many = jerk_cost(_plan("promp", kp=kp, n_weights=25).trajectory)
    assert default.sum() < quintic.sum() < many.sum()


@pytest.mark.shared
def test_the_lfd_planners_in_the_task_suite_and_the_report(shared_data, tmp_path) -> None:
    from click.testing import CliRunner

    from trajbench.cli import main
    from trajbench.report.content import build_content
    from trajbench.store import ResultsStore

    out = tmp_path / "suite"
    args = ["suite", "--dataset-dir", str(shared_data / "ue_adl"), "--subjects", "ADL001",
            "--side", "L", "--planners", "quintic,promp,dmp", "--tasks", "drinking",
            "--out", str(out), "--no-progress"]  # fmt: skip
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    board = (out / "leaderboard.md").read_text(encoding="utf-8")
    assert "| promp | 5/5" in board and "| dmp |" in board
    with ResultsStore(out / "results.sqlite") as store:
        content = build_content(store)
    rows = dict(content.provenance.rows)
    assert rows["planned from"] == ("quintic: keypoints; promp: keypoints + other-trials; "
                                    "dmp: keypoints + own-recording")  # fmt: skip
