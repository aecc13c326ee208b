"""Paired statistics against known answers: hand-computed Wilcoxon, Holm and bootstrap values on
small arrays, and the run set's pairing rule on a database with failed runs."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from tests.report.fakes import TRIALS, build_fake_db
from trajbench.errors import InputError
from trajbench.report.data import load_report_data
from trajbench.report.runset import build_run_set, paired_comparison
from trajbench.report.stats import (
    N_RESAMPLES,
    bootstrap_interval,
    holm,
    percent_change,
    summarize_change,
    wilcoxon_signed_rank,
    with_holm,
)
from trajbench.store import ResultsStore

P_TOL = 1e-12
"""Exact p-values are ratios of small integers."""

BOOT_TOL = 0.02
"""A bootstrap percentile against the exhaustive distribution's: 9,999 resamples."""


def test_percent_change_per_trial() -> None:
    assert_allclose(percent_change([1.5, 3.0, 1.0], [1.0, 2.0, 4.0]), [50.0, 50.0, -75.0])
    assert np.isnan(percent_change([1.0], [0.0])[0]), "a zero baseline has no % change"
    with pytest.raises(InputError, match="same shape"):
        percent_change([1.0, 2.0], [1.0])


def test_wilcoxon_exact_p_values_by_hand() -> None:
    """N = 5 pairs, 2^5 = 32 equally likely sign patterns under H0."""
    # all five differences positive: W- = 0; P(W <= 0) = 1/32, two-sided 2/32
    r = wilcoxon_signed_rank([2, 4, 6, 8, 10], [1, 2, 3, 4, 5])
    assert r.statistic == 0.0 and r.n_nonzero == 5
    assert_allclose(r.p_value, 2 / 32, atol=P_TOL)
    # differences 1, -2, 3, 4, 5: W- = 2; subsets of ranks summing to <= 2: {}, {1}, {2}
    r = wilcoxon_signed_rank([1, -2, 3, 4, 5])
    assert r.statistic == 2.0
    assert_allclose(r.p_value, 2 * 3 / 32, atol=P_TOL)
    # a zero difference is dropped (Wilcoxon's rule): n = 4, W- = 0, p = 2/16
    r = wilcoxon_signed_rank([1, 2, 3, 4, 7], [0, 0, 0, 0, 7])
    assert r.n_nonzero == 4
    assert_allclose(r.p_value, 2 / 16, atol=P_TOL)


def test_wilcoxon_untestable_without_a_difference() -> None:
    r = wilcoxon_signed_rank([1.0, 2.0], [1.0, 2.0])
    assert np.isnan(r.p_value) and r.n_nonzero == 0


def test_holm_by_hand() -> None:
    # sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1 = 0.02, 0.03, 0.06, 0.04 -> running max
    assert_allclose(holm([0.01, 0.04, 0.03, 0.005]), [0.03, 0.06, 0.06, 0.02], atol=P_TOL)
    assert_allclose(holm([0.5, 0.6]), [1.0, 1.0]), "capped at 1"
    out = holm([0.01, float("nan"), 0.02])
    assert np.isnan(out[1]), "NaN is not in the family"
    assert_allclose(out[[0, 2]], [0.02, 0.02], atol=P_TOL)


def _exhaustive_percentiles(x: list[float], level: float) -> tuple[float, float]:
    """Percentiles of the mean over all n^n equally likely resamples."""
    means = np.array([np.mean(c) for c in itertools.product(x, repeat=len(x))])
    tail = 100 * (1 - level) / 2
    return float(np.percentile(means, tail)), float(np.percentile(means, 100 - tail))


def test_bootstrap_against_the_exhaustive_distribution() -> None:
    # two values: resample means 0, 0.5, 1 with probabilities 1/4, 1/2, 1/4 -> [0, 1]
    assert bootstrap_interval([0.0, 1.0], seed=1) == (0.0, 1.0)
    x = [1.0, 2.0, 4.0, 8.0]
    low, high = bootstrap_interval(x, seed=3)
    exact = _exhaustive_percentiles(x, 0.95)
    assert_allclose((low, high), exact, atol=BOOT_TOL * np.ptp(x), err_msg="n = 4, 256 resamples")


def test_bootstrap_is_seeded_and_degenerate_cases() -> None:
    x = np.random.default_rng(0).normal(size=12)
    assert bootstrap_interval(x, seed=7) == bootstrap_interval(x, seed=7)
    assert bootstrap_interval(x, seed=7) != bootstrap_interval(x, seed=8)
    assert bootstrap_interval([3.0, 3.0, 3.0]) == (3.0, 3.0)
    assert all(np.isnan(bootstrap_interval([1.0])))
    with pytest.raises(InputError, match="level"):
        bootstrap_interval(x, level=1.5)


def test_summary_and_holm_family() -> None:
    trials = ("a", "b", "c", "d", "e")
    s = summarize_change("1", trials, [2, 4, 6, 8, 10], [1, 2, 3, 4, 5])
    assert s.n == 5 and s.mean == 100.0 and s.sd == 0.0 and s.ci == (100.0, 100.0)
    smallest = 2 / (N_RESAMPLES + 1)
    assert_allclose(s.p_value, smallest, atol=P_TOL, err_msg="no resample mean reaches 0")
    assert s.side_of(50.0) == "above" and s.side_of(100.0) == "across"
    t = summarize_change("2", trials, [1, 2, 3, 4, 5], [2, 4, 6, 8, 10])
    family = with_holm([s, t])
    assert_allclose([f.p_holm for f in family], [2 * smallest] * 2, atol=P_TOL)
    assert [f.holm_family for f in family] == [2, 2]


def test_run_set_pairs_only_trials_where_every_run_is_ok(tmp_path: Path) -> None:
    """Ppo fails on one trial: that trial leaves the comparison for every planner, and the
    runs left out are counted and listed with the reason."""
    db = build_fake_db(tmp_path, fail={"ppo": [TRIALS[1]]}, ablation=False, execution=False,
                       render=False)  # fmt: skip
    with ResultsStore(db) as store:
        data = load_report_data(store)
    run_set = build_run_set(data)
    assert run_set.trials == (TRIALS[0], TRIALS[2])
    assert run_set.left_out == ("bspline-pso",)
    reasons = {(e.label, e.trial): e.reason for e in run_set.excluded}
    assert reasons[("ppo", TRIALS[1])] == "solver_failed"
    assert reasons[("quintic", TRIALS[1])] == "trial left out: ppo solver_failed"
    assert reasons[("bspline-pso", TRIALS[0])] == "no OK run of this planner"
    assert len(run_set.excluded) == 4, "ppo's failure, quintic's and spline's runs, bspline-pso"
    c = paired_comparison(run_set, "ppo", "std_jerk")
    assert [s.n for s in c.joints] == [2, 2, 2, 2]
    assert c.mean is not None and c.mean.trials == (TRIALS[0], TRIALS[2])
    assert_allclose(c.mean.mean, -75.0, atol=1e-9)
    mean, _sd, n = run_set.stats("quintic", "std_jerk", "1")
    assert n == 2
    assert_allclose(mean, 2.0 * (1.0 + 1.2) / 2, err_msg="quintic's J1 jerk SD on trials 0 and 2")


def test_paired_comparison_reads_any_metric_and_source(tmp_path: Path) -> None:
    db = build_fake_db(tmp_path, ablation=False, render=False)
    with ResultsStore(db) as store:
        data = load_report_data(store)
    mujoco = build_run_set(data, source="mujoco")
    assert set(mujoco.labels) == {"quintic", "spline", "ppo"}
    c = paired_comparison(mujoco, "ppo", "exec_rms_err")
    assert [s.n for s in c.joints] == [3, 3, 3, 3]
    assert_allclose([s.mean for s in c.joints], 0.0, atol=1e-9, err_msg="same error per joint")
    plan = build_run_set(data)
    spline = paired_comparison(plan, "spline", "jerk_cost_ratio", joints=("all",))
    assert spline.mean is None and spline.joint("all").n == 3
    assert_allclose(spline.joint("all").mean, 20.0, atol=1e-9)
