"""Subject-level inference and the report's wording, scope and numbers: the clustered bootstrap
against known answers and its coverage on constructed data, Holm's family over a whole table,
"not significant", the banners, number formats, ``--baseline`` and the common-denominator jerk
score."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from numpy.testing import assert_allclose

from tests.report.fakes import TRIALS, build_fake_db
from trajbench.cli import main
from trajbench.report.claims import NO_INTERVAL, verdict
from trajbench.report.content import SYNTHETIC_BANNER, build_content
from trajbench.report.data import load_report_data
from trajbench.report.runset import RunSet, build_run_set, jerk_scores
from trajbench.report.stats import (
    N_RESAMPLES,
    cluster_bootstrap,
    effect_size,
    holm,
    summarize_change,
)
from trajbench.report.tables import (
    NOT_SIGNIFICANT,
    compare_planners,
    design_note,
    direction_word,
    fmt,
    fmt_ci,
    fmt_pct,
    holm_family,
    interval_cell,
    mean_sd,
    quality_tables,
)
from trajbench.store import ResultsStore

COVERAGE_RESAMPLES = 999
"""Resamples per interval in the coverage study (the default's 9,999 would only be slower)."""


def test_clustered_bootstrap_known_answer() -> None:
    """Two subjects, each with three identical values 1 and 3: a resample is both subjects
    (probability 1/2, mean 2) or one twice (1/4 each, mean 1 or 3), so the 95 % interval is
    [1, 3]; trial-level resampling, blind to the subjects, gives a narrower one."""
    values = [1.0, 1.0, 1.0, 3.0, 3.0, 3.0]
    subjects = ["a", "a", "a", "b", "b", "b"]
    boot = cluster_bootstrap(values, subjects, seed=1)
    assert boot.ci == (1.0, 3.0) and boot.n_clusters == 2 and boot.n_values == 6
    assert_allclose(boot.p_value, 2 / (N_RESAMPLES + 1)), "no resample mean reaches 0"
    naive = cluster_bootstrap(values, None, seed=1)
    assert naive.ci[0] > 1.0 and naive.ci[1] < 3.0, naive.ci
    zero = cluster_bootstrap([-1.0, 1.0, -1.0, 1.0], ["a", "a", "b", "b"], seed=1)
    assert zero.p_value > 0.5, "a mean of 0 is not significant"


def test_clustered_bootstrap_is_seeded_and_order_free() -> None:
    rng = np.random.default_rng(4)
    x = rng.normal(size=12)
    who = [f"s{i // 4}" for i in range(12)]
    a = cluster_bootstrap(x, who, seed=7)
    assert a == cluster_bootstrap(x, who, seed=7)
    assert a != cluster_bootstrap(x, who, seed=8)
    order = rng.permutation(12)
    assert a == cluster_bootstrap(x[order], [who[i] for i in order], seed=7), "order-free"
    assert np.isnan(cluster_bootstrap([1.0], ["a"]).p_value)


def test_interval_and_test_agree() -> None:
    """The p-value comes from the interval's own resamples: the interval excludes 0 exactly
    when p < 0.05 (up to one resample's granularity)."""
    rng = np.random.default_rng(11)
    who = [f"s{i // 3}" for i in range(12)]
    agree = excluded = 0
    for seed in range(60):
        boot = cluster_bootstrap(rng.normal(0.4, 1.0, 12), who, seed=seed, n_resamples=1999)
        excludes = boot.ci[0] > 0 or boot.ci[1] < 0
        excluded += excludes
        agree += excludes == (boot.p_value < 0.05) or abs(boot.p_value - 0.05) <= 2e-3
    assert agree == 60 and 0 < excluded < 60, (agree, excluded)


def test_clustered_bootstrap_covers_where_trial_resampling_does_not() -> None:
    """Trials nested in subjects with a strong subject effect (SD 1 between subjects, 0.3
    within): over 200 data sets with a true mean of 0, the clustered 95 % interval covers it
    89 % of the time (the percentile bootstrap's known shortfall with 20 clusters), the
    trial-level one (100 trials taken as independent) 62 %."""
    rng = np.random.default_rng(2026)
    n_subjects, n_trials, reps = 20, 5, 200
    who = [f"s{i}" for i in range(n_subjects) for _ in range(n_trials)]
    covered = {"clustered": 0, "trials": 0}
    for rep in range(reps):
        effect = np.repeat(rng.normal(0.0, 1.0, n_subjects), n_trials)
        x = effect + rng.normal(0.0, 0.3, n_subjects * n_trials)
        for name, clusters in (("clustered", who), ("trials", None)):
            low, high = cluster_bootstrap(x, clusters, seed=rep,
                                          n_resamples=COVERAGE_RESAMPLES).ci  # fmt: skip
            covered[name] += low <= 0.0 <= high
    assert 0.85 <= covered["clustered"] / reps <= 0.99, covered
    assert covered["trials"] / reps < 0.75, covered


def test_one_subject_is_within_subject_inference(tmp_path: Path) -> None:
    s = summarize_change("1", ["A/1", "A/2", "A/3"], [1.0, 2.0, 3.3], [2.0, 2.0, 3.0],
                         subjects=["A", "A", "A"])  # fmt: skip
    assert s.n_subjects == 1 and all(np.isfinite(s.ci))
    db = build_fake_db(tmp_path, ablation=False)
    with sqlite3.connect(db) as con:
        con.execute("UPDATE trial SET subject = 'DEMO01'")
    with ResultsStore(db) as store:
        content = build_content(store)
    assert "One subject: the inference is within-subject" in content.paired_tables[0].note


def test_one_trial_says_no_interval() -> None:
    s = summarize_change("1", ["A/1"], [1.0], [2.0])
    assert s.n == 1 and interval_cell(s) == "no interval (1 trial)"
    assert verdict(s.ci, -70.65, s.n) == NO_INTERVAL
    assert verdict(s.ci, -70.65, 0) == "not measured"


def test_holm_family_is_every_comparison_of_the_table(tmp_path: Path) -> None:
    """Planners x metrics x (J1..J4 and the mean of joints), corrected together."""
    db = build_fake_db(tmp_path, ablation=False)
    with ResultsStore(db) as store:
        run_set = build_run_set(load_report_data(store))
    comparisons = compare_planners(run_set)
    others = [label for label in run_set.labels if label != "quintic"]
    assert holm_family(comparisons) == len(others) * 4 * 5 == 40
    tests = [s for c in comparisons.by_key.values() for s in (*c.joints, c.mean)]
    assert_allclose([s.p_holm for s in tests], holm([s.p_value for s in tests]))
    assert "one family of 40 tests" in design_note(comparisons)


def test_not_significant_wording(tmp_path: Path) -> None:
    db = build_fake_db(tmp_path, ablation=False)
    with ResultsStore(db) as store:
        content = build_content(store)
    words = {row[-1] for t in content.paired_tables for row in t.rows}
    assert "no difference" not in words
    spline_angle = next(r for r in content.paired_tables[0].rows if r[0] == "spline")
    assert spline_angle[3] == "0%" and spline_angle[-1] == NOT_SIGNIFICANT, spline_angle
    s = summarize_change("1", ["a/1", "b/1"], [1.0, 1.1], [1.0, 1.0])
    assert direction_word(s) == "–", "not yet corrected: untested"


def test_banners_present_and_absent(tmp_path: Path) -> None:
    plain = build_fake_db(tmp_path / "plain", planners=("quintic", "spline"), ablation=False)
    with ResultsStore(plain) as store:
        content = build_content(store)
    assert content.banners == () and content.claims_table is None
    demo = build_fake_db(tmp_path / "demo", ablation=False)
    with sqlite3.connect(demo) as con:
        con.execute("UPDATE trial SET task = 'demo/drinking/v1'")
    with ResultsStore(demo) as store:
        content = build_content(store)
    assert content.banners[0] == SYNTHETIC_BANNER
    assert "'quick'" in content.banners[1], "ppo trained with the quick profile"
    assert content.claims_table is not None
    verdicts = [r[-1] for r in content.claims_table.rows if not r[-1].startswith("not measured")]
    assert verdicts and all(v.endswith("[synthetic data; ppo profile quick]") for v in verdicts)
    assert content.claims_summary.startswith("[synthetic data; ppo profile quick] ")


@pytest.mark.parametrize(
    ("call", "text"),
    [
        (lambda: fmt(2.78e-15), "< 1e-9"),
        (lambda: fmt(2.78e-15, "deg"), "< 1e-9 deg"),
        (lambda: mean_sd(2.78e-15, 3.67e-15, 1.0, "deg"), "< 1e-9 deg"),
        (lambda: mean_sd(0.0, 0.0), "0"),
        (lambda: mean_sd(1.5, 2e-12), "1.50 ± < 1e-9"),
        (lambda: fmt(4.07e-9), "4.07e-09"),
        (lambda: fmt_pct(-0.04), "-0.04%"),
        (lambda: fmt_pct(-0.0), "0%"),
        (lambda: fmt_pct(-1e-12), "< 1e-9%"),
        (lambda: fmt_pct(-45.06), "-45.1%"),
        (lambda: fmt_ci((-0.042, 0.8)), "[-0.042, +0.80]"),
        (lambda: fmt_pct(0.35), "+0.35%"),
    ],
)
def test_number_formats(call: object, text: str) -> None:
    assert callable(call)
    out = call()
    assert out == text and "-0.0%" not in out


def test_baseline_option(tmp_path: Path) -> None:
    db = build_fake_db(tmp_path / "r", ablation=False)
    runner = CliRunner()
    out = tmp_path / "spline"
    ok = runner.invoke(main, ["report", str(db), "--out", str(out), "--baseline", "spline"])
    assert ok.exit_code == 0, ok.output
    md = (out / "report.md").read_text()
    assert "Paired change of the jerk SD against spline" in md
    assert "| quintic | J1 |" in md, "quintic is compared against spline"
    bad_out = tmp_path / "bad"
    bad = runner.invoke(main, ["report", str(db), "--out", str(bad_out), "--baseline", "nope"])
    assert bad.exit_code == 2 and "baseline 'nope' did not run" in bad.output, bad.output
    assert len(bad.output.strip().splitlines()) == 1 and not bad_out.exists()


def _run_set(values: dict[tuple[str, str], list[float]]) -> RunSet:
    trials = ("S1/1", "S1/2")
    index, data = [], []
    for (label, metric), per_trial in values.items():
        for trial, v in zip(trials, per_trial, strict=True):
            index.append((label, metric, "all", trial))
            data.append(v)
    series = pd.Series(data, index=pd.MultiIndex.from_tuples(
        index, names=["label", "metric", "joint", "trial"])).sort_index()  # fmt: skip
    labels = tuple(dict.fromkeys(label for label, _m in values))
    return RunSet("plan", labels, (), trials, trials, (), series)


def test_common_denominator_jerk_score() -> None:
    """Quintic's jerk cost 270 at ratio 1.8: the optimum at the keypoint times is 150. Two
    planners that each reach the optimum at their own passage times (ratio 1.00) but differ
    in jerk cost get different scores: 150 -> 100, 210 -> 50; 390 -> -100."""
    run_set = _run_set({
        ("quintic", "jerk_cost"): [270.0, 540.0], ("quintic", "jerk_cost_ratio"): [1.8, 1.8],
        ("a", "jerk_cost"): [150.0, 300.0], ("a", "jerk_cost_ratio"): [1.0, 1.0],
        ("b", "jerk_cost"): [210.0, 420.0], ("b", "jerk_cost_ratio"): [1.0, 1.0],
        ("c", "jerk_cost"): [390.0, 780.0],
    })  # fmt: skip
    assert_allclose(jerk_scores(run_set, "a"), [100.0, 100.0])
    assert_allclose(jerk_scores(run_set, "b"), [50.0, 50.0])
    assert_allclose(jerk_scores(run_set, "c"), [-100.0, -100.0])
    quality = quality_tables(run_set)[1]
    assert quality.columns[-1] == "jerk score (0 quintic, 100 eq. 14 optimum)"
    cells = {row[0]: row[-1] for row in quality.rows}
    assert cells == {"quintic": "0", "a": "100 ± 0", "b": "50.0 ± 0", "c": "-100 ± 0"}
    assert "its denominator differs between planners" in quality.note


def test_the_suite_uses_the_same_jerk_score() -> None:
    import trajbench.suite as suite

    assert suite.jerk_scores is jerk_scores


def test_effect_size() -> None:
    assert_allclose(effect_size([1.0, 2.0, 3.0]), 2.0)
    assert np.isnan(effect_size([1.0])) and np.isnan(effect_size([2.0, 2.0]))


def test_plan_time_in_ms_and_acceleration_rows(tmp_path: Path) -> None:
    db = build_fake_db(tmp_path, ablation=False)
    with ResultsStore(db) as store:
        content = build_content(store)
        runs = load_report_data(store).runs
    assert content.runs.columns[-1] == "plan time [ms] median (max)"
    quintic = runs.loc[runs["label"] == "quintic", "plan_time_s"].astype(float)
    row = next(r for r in content.runs.rows if r[0] == "quintic")
    assert row[-1] == f"{fmt(1e3 * quintic.median())} ({fmt(1e3 * quintic.max())})"
    r1 = next(t for t in content.claims_detail if t.id == "table-claims-r1-plan")
    claims = [r[0] for r in r1.rows]
    assert list(dict.fromkeys(claims)) == [
        "angle SD",
        "velocity SD",
        "acceleration SD",
        "jerk SD",
    ], "Tables 2/3 in full, in their order"
    rows = {(r[0], r[1]): r[2:] for r in r1.rows}
    assert rows[("acceleration SD", "paper, ppo (Table 2) [rad/s^2]")][2] == "3.16"
    assert rows[("acceleration SD", "paper, quintic (Table 3) [rad/s^2]")][2] == "11.71"
    assert len(TRIALS) == 3


def test_tracking_summary_lists_only_planners_executed(tmp_path: Path) -> None:
    """The fake's bspline-pso (failed, no plan) has no executed motion: it is named once as
    not executed, not listed as '0 of N' validated."""
    from trajbench.validate.results import ValidationSummary, tracking_summary

    db = build_fake_db(tmp_path)
    summary = ValidationSummary("mujoco", runs=1, failed=(), files=(), experiment_id=1)
    text = tracking_summary(db, summary)
    assert " 0 of " not in text, text
    assert text.splitlines()[-1] == "not executed here (mujoco): bspline-pso", text


def test_sweep_objective_is_printed_with_its_unit() -> None:
    from trajbench.sweep import PointResult, SweepConfig, report

    config = SweepConfig(name="s", planner="quintic", space={"a": [1, 2]})
    point = PointResult(0, {"a": 1}, 1, 2.5, 0.1, 3, 0)
    text = report(config, [point])
    assert "objective std_jerk[mean] [rad/s^3]" in text.splitlines()[0], text
    assert "best: #0 std_jerk[mean] [rad/s^3] = 2.5" in text, text


def test_one_common_trial_is_measured_without_an_interval(tmp_path: Path) -> None:
    """One trial of ppo: the claims check shows its change with "no interval (1 trial)", and
    the paragraph does not say that nothing could be measured."""
    db = build_fake_db(tmp_path, skip={"ppo": list(TRIALS[1:])}, ablation=False, failure=False)
    with ResultsStore(db) as store:
        content = build_content(store)
    assert content.run_set.trials == TRIALS[:1] and content.claims_table is not None
    r1 = [r for r in content.claims_table.rows if r[0] == "R1 (plan)"]
    assert all(r[5] == NO_INTERVAL and r[6] == "1 (1 subject)" for r in r1), r1
    assert all(r[-1] == f"{NO_INTERVAL} [ppo profile quick]" for r in r1), r1
    assert "No reading could be measured" not in content.claims_summary
    assert content.claims_summary.startswith("[ppo profile quick] Measured on one common trial")


def test_readings_without_executed_motion_are_not_listed(tmp_path: Path) -> None:
    """The ppo runs are not validated: the claims check lists R1 only and says in one
    sentence why R2 and R3 are missing, instead of six rows of 'not measured'."""
    db = build_fake_db(tmp_path, ablation=False, execution=False, failure=False)
    with ResultsStore(db) as store:
        content = build_content(store)
    assert content.claims_table is not None
    assert {r[0] for r in content.claims_table.rows} == {"R1 (plan)"}
    assert "Not measured, so not listed: R2 (mujoco), R3 (mujoco)" in content.claims_table.note
    assert [t.id for t in content.claims_detail] == ["table-claims-r1-plan"]
