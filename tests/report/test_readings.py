"""The claims check's three readings on a synthetic experiment with a known execution error.

Every planner's plan of a trial is the baseline's motion scaled about its start, q_P = c + a_P
(q_B - c), and its execution has a known gain error, e_P = k_P (q_B - c) (the executed motion is
q_P + e_P, scored by the same ``execution_result`` as a MuJoCo replay). Every SD is then the
baseline's times a known factor, whatever the motion, so each reading's change has a closed form:

- R1 (plan): a_P / a_B - 1;
- R2 (executed motion): (a_P + k_P) / (a_B + k_B) - 1;
- R3 (executed tracking error): k_P / k_B - 1.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from trajbench.metrics.catalogue import MetricRow
from trajbench.metrics.kinematics import standard_deviations
from trajbench.planners.ppo.settings import PPOSettings
from trajbench.report import claims as check
from trajbench.report.claims import HELD, NOT_HELD, REDUCTION, ClaimResult
from trajbench.report.content import build_content
from trajbench.report.data import load_report_data
from trajbench.report.paper import HEADLINE_CLAIMS, TABLE_2, TABLE_3, TABLE_4
from trajbench.report.runset import build_run_set
from trajbench.store import ResultsStore, stored_settings
from trajbench.tasks import RunRecord
from trajbench.types import Trajectory
from trajbench.validate.mujoco_model import ExoModel
from trajbench.validate.replay import execution_result

PCT_TOL = 1e-6
"""Tolerance [percentage points] of changes that are exact ratios of the construction."""

DT = 0.01
TRIALS = ("SYN01/DR1", "SYN01/DR2", "SYN02/DL1", "SYN02/DL2")

SCALES: dict[str, tuple[float, float]] = {
    "quintic": (1.0, 0.25),
    "ppo": (0.6, 0.125),
    "spline": (0.62, 0.15),
    "quintic-rest": (1.3, 0.4),
}
"""Per planner, (a: the plan's scale, k: the execution's gain error), both on q_B - c."""


def _base_motion(i: int) -> tuple[np.ndarray, np.ndarray]:
    """Trial i's baseline motion q_B [rad], shape (N, 4), and its start c, shape (4,)."""
    t = np.arange(0.0, 4.0 + 0.5 * DT, DT) / 4.0
    shape = np.stack(
        [np.sin(np.pi * t) ** 2, np.sin(np.pi * t) ** 4, np.sin(np.pi * t) ** 2 * (1 + t),
         np.sin(2 * np.pi * t) * np.sin(np.pi * t)],
        axis=1,
    )  # fmt: skip
    amplitude = np.deg2rad([20.0, 40.0, 80.0, 30.0]) * (1.0 + 0.15 * i)
    start = np.deg2rad([-10.0, -30.0, 20.0, 5.0]) + 0.01 * i
    return start + amplitude * shape, start


def build_synthetic_db(folder: Path, scales: Mapping[str, tuple[float, float]] = SCALES) -> Path:
    """A complete experiment: the planners' scaled plans, each executed with its gain error."""
    db = folder / "results.sqlite"
    model = ExoModel()
    with ResultsStore(db) as store:
        eid = store.create_experiment(
            name="synthetic", created_utc="2026-03-01T10:00:00+00:00",
            config={"planners": list(scales), "dataset": "synthetic"},
            versions={"trajbench": "test"}, git_commit=None, host="test",
        )  # fmt: skip
        rows = []
        for i, trial in enumerate(TRIALS):
            q_b, _c = _base_motion(i)
            kp = np.linspace(0, len(q_b) - 1, 20).astype(int)
            rows.append({"trial": trial, "subject": trial.split("/")[0], "side": "R",
                         "source": f"synthetic/{trial}", "duration_s": (len(q_b) - 1) * DT,
                         "keypoints": {"t": kp * DT, "q": q_b[kp]}, "fit": {}})  # fmt: skip
        store.add_trials(eid, rows)
        for i, trial in enumerate(TRIALS):
            q_b, c = _base_motion(i)
            for planner, (a, k) in scales.items():
                plan = Trajectory(DT, c + a * (q_b - c))
                metrics = [
                    MetricRow(str(j + 1), name, float(v[j]))
                    for name, v in standard_deviations(plan).items()
                    for j in range(4)
                ]
                record = RunRecord(trial, planner, f"{planner}-v1", 0, "ok", "", 0.001, {}, {},
                                   (*metrics, MetricRow("all", "plan_time", 0.001)),
                                   q=np.asarray(plan.q), dt=DT)  # fmt: skip
                run_id = store.add_run(eid, record, "2026-03-01T10:01:00+00:00")
                executed = Trajectory(DT, plan.q + k * (q_b - c))
                zeros = np.zeros_like(plan.q)
                result = execution_result("pneumatic", plan, executed, model, DT, 1, executed.qd,
                                          zeros, zeros.astype(bool), 0.0, ())  # fmt: skip
                store.add_execution(run_id, "mujoco",
                                    [MetricRow(j, n, v) for j, n, v in result.rows()],
                                    q=np.asarray(executed.q), dt=DT)  # fmt: skip
        store.finish_experiment(eid, "2026-03-01T10:05:00+00:00")
    return db


def expected_pct(reading: str, planner: str, baseline: str, scales=SCALES) -> float:
    """The closed-form % change of a reading (module docstring)."""
    (a, k), (ab, kb) = scales[planner], scales[baseline]
    ratio = {"R1": a / ab, "R2": (a + k) / (ab + kb), "R3": k / kb}[reading]
    return 100.0 * (ratio - 1.0)


@pytest.fixture(scope="module")
def claims(tmp_path_factory: pytest.TempPathFactory) -> list[ClaimResult]:
    db = build_synthetic_db(tmp_path_factory.mktemp("synthetic"))
    with ResultsStore(db) as store:
        data = load_report_data(store)
        return check.check_claims(
            build_run_set(data), {"mujoco": build_run_set(data, source="mujoco")}
        )


def _by(claims: list[ClaimResult]) -> dict[tuple[str, str], ClaimResult]:
    return {(r.reading.reading.key, r.claim.metric): r for r in claims}


def test_three_readings_on_their_sources(claims: list[ClaimResult]) -> None:
    assert [(r.reading.label, r.metric) for r in claims] == [
        (label, prefix + c.metric)
        for label, prefix in (("R1 (plan)", ""), ("R2 (mujoco)", "exec_"),
                              ("R3 (mujoco)", "exec_err_"))
        for c in HEADLINE_CLAIMS
    ]  # fmt: skip


@pytest.mark.parametrize("reading", ["R1", "R2", "R3"])
def test_each_reading_gives_its_closed_form_change(claims: list[ClaimResult], reading: str) -> None:
    for claim in HEADLINE_CLAIMS:
        r = _by(claims)[(reading, claim.metric)]
        want = expected_pct(reading, "ppo", "quintic")
        assert r.n_trials == len(TRIALS)
        assert_allclose(r.per_joint_pct, np.full(4, want), atol=PCT_TOL,
                        err_msg=f"{reading} {claim.metric} per joint")  # fmt: skip
        assert_allclose(r.mean_pct, want, atol=PCT_TOL, err_msg=f"{reading} {claim.metric}")
        assert_allclose(r.ci, (want, want), atol=PCT_TOL, err_msg="exact ratios: no spread")
        assert r.learning is not None and r.learning.mean is not None
        assert_allclose(r.learning.mean.mean, expected_pct(reading, "ppo", "spline"),
                        atol=PCT_TOL, err_msg=f"{reading}: what the learning adds")  # fmt: skip
        rules = dict(r.rules)
        assert set(rules) == {"quintic", "quintic-rest"}, "quintic-c4 did not run"
        mean = rules["quintic-rest"].mean
        assert mean is not None
        assert_allclose(mean.mean, expected_pct(reading, "ppo", "quintic-rest"), atol=PCT_TOL,
                        err_msg=f"{reading} against quintic-rest")  # fmt: skip


def test_our_values_per_joint_are_the_scaled_motions(claims: list[ClaimResult]) -> None:
    """Angle SDs by hand: population SD of each trial's q_B - c times the factor, mean over
    trials."""
    spread = np.mean([np.std(_base_motion(i)[0], axis=0) for i in range(len(TRIALS))], axis=0)
    factor = {"R1": (0.6, 1.0), "R2": (0.725, 1.25), "R3": (0.125, 0.25)}
    for reading, (f_ppo, f_base) in factor.items():
        r = _by(claims)[(reading, "std_q")]
        assert_allclose(r.ours_ppo, f_ppo * spread, rtol=1e-12, err_msg=f"{reading} ppo")
        assert_allclose(r.ours_baseline, f_base * spread, rtol=1e-12, err_msg=f"{reading} quintic")


def test_verdicts_and_directions(claims: list[ClaimResult]) -> None:
    by = _by(claims)
    assert {r.direction for r in claims} == {REDUCTION}
    assert {r.verdict for r in claims} == {NOT_HELD}, "-40 %, -42 %, -50 % reach no claim"
    rest = {m: dict(by[("R3", m)].rules)["quintic-rest"] for m in ("std_jerk", "std_q", "std_qd")}
    table = check.rules_table(claims)
    row = next(r for r in table.rows if r[:2] == ("R3 (mujoco)", "angle SD"))
    assert row[-1] == "-68.8% [-68.8, -68.8] held", "-68.75 % against quintic-rest: <= -58.1 %"
    row = next(r for r in table.rows if r[:2] == ("R3 (mujoco)", "jerk SD"))
    assert row[-1].endswith("not held"), "-68.75 % is short of -70.65 %"
    assert table.columns[-2:] == ("vs quintic", "vs quintic-rest")
    assert rest["std_q"].mean is not None


def test_claims_table_rows(claims: list[ClaimResult]) -> None:
    table = check.claims_table(claims)
    r3_jerk = next(r for r in table.rows if r[:2] == ("R3 (mujoco)", "jerk SD"))
    assert r3_jerk[2:4] == ("-70.65%", "-72.3%"), "the text's and the tables' figure"
    assert r3_jerk[4].startswith("-50.0% ± ") and r3_jerk[5] == "[-50.0, -50.0]"
    assert r3_jerk[6] == f"{len(TRIALS)} (2 subjects)" and r3_jerk[7] == REDUCTION
    learning = expected_pct("R3", "ppo", "spline")
    assert r3_jerk[8] == f"{learning:+.1f}% [{learning:+.1f}, {learning:+.1f}]"
    assert r3_jerk[9:] == (NOT_HELD, NOT_HELD)


def test_the_paper_values_are_shown_as_printed(claims: list[ClaimResult]) -> None:
    tables = {t.id: t for t in check.detail_tables(claims)}
    assert set(tables) == {"table-claims-r1-plan", "table-claims-r2-mujoco",
                           "table-claims-r3-mujoco"}  # fmt: skip
    rows = {(r[0], r[1]): r[2:] for r in tables["table-claims-r3-mujoco"].rows}
    assert rows[("jerk SD", "paper, ppo (Table 2) [rad/s^3]")][:4] == (
        "3.47", "5.75", "18.23", "6.65")  # fmt: skip
    assert rows[("jerk SD", "paper, quintic (Table 3) [rad/s^3]")][:4] == (
        "13.51", "14.37", "67.42", "36.70")  # fmt: skip
    assert rows[("angle SD", "paper, ppo (Table 2) [rad]")][:4] == ("0.03", "0.04", "0.21", "0.08")
    assert rows[("velocity SD", "paper, quintic (Table 3) [rad/s]")][:4] == (
        "0.43", "0.43", "2.15", "1.10")  # fmt: skip
    assert rows[("jerk SD", "paper, change [%]")] == (
        "-74.3%", "-60.0%", "-73.0%", "-81.9%", "-72.3% (Tables 2/3); -70.65% (text)")  # fmt: skip
    ours = rows[("jerk SD", "ours, paired change ± SD [%]")]
    assert ours[-1].startswith("-50.0% ± ")
    assert ours[-1].endswith(f"n = {len(TRIALS)} (2 subjects)")


def test_printed_tables_are_the_papers() -> None:
    assert TABLE_2["std_jerk"] == (3.47, 5.75, 18.23, 6.65)
    assert TABLE_3["std_jerk"] == (13.51, 14.37, 67.42, 36.70)
    assert TABLE_2["std_qdd"] == (0.61, 1.00, 3.16, 1.17)
    assert TABLE_3["std_q"] == (0.08, 0.09, 0.44, 0.21)
    assert [(s.final_reward, s.jerk_sd_j3, s.rmse) for s in TABLE_4] == [
        (15.2, 45.8, 0.008), (18.5, 19.5, 0.012), (19.1, 18.9, 0.011), (19.8, 18.2, 0.007)
    ]  # fmt: skip
    by = {c.metric: c for c in HEADLINE_CLAIMS}
    assert round(by["std_jerk"].tables_pct, 1) == -72.3, "docs/paper_notes.md: not -70.65"
    assert round(by["std_q"].tables_pct, 1) == -58.1
    assert round(by["std_qd"].tables_pct, 1) == -70.4


def test_no_reading_reproduces_here(claims: list[ClaimResult]) -> None:
    text = check.reproduction_summary(claims)
    assert text.startswith("No reading reproduces all three claims in direction and size.")
    assert "R3 (mujoco): 0 of 3" in text
    closest = min(
        ("R1", "R2", "R3"),
        key=lambda k: np.mean(
            [abs(expected_pct(k, "ppo", "quintic") - c.change_pct) for c in HEADLINE_CLAIMS]
        ),
    )
    assert f"Closest to the paper: {closest} (" in text and closest == "R3"  # fmt: skip


def test_a_reading_that_reproduces_is_named(tmp_path: Path) -> None:
    """The learned plan is the quintic one but tracks four times better: only R3 shows the
    paper's falls."""
    scales = {"quintic": (1.0, 0.25), "ppo": (1.0, 0.0625)}
    db = build_synthetic_db(tmp_path, scales)
    with ResultsStore(db) as store:
        content = build_content(store, units="rad")
    by = _by(content.claims)
    assert {m: by[("R3", m)].verdict for m in ("std_jerk", "std_q", "std_qd")} == {
        "std_jerk": HELD, "std_q": HELD, "std_qd": HELD}  # fmt: skip
    assert_allclose(by[("R2", "std_q")].mean_pct, expected_pct("R2", "ppo", "quintic", scales),
                    atol=PCT_TOL)  # fmt: skip
    assert content.claims_summary.startswith(
        "[ppo profile quick] Reproduced in direction and size (all three claims): R3 (mujoco)."
    ), "the caveat of a non-paper profile opens the verdicts"
    assert by[("R1", "std_q")].direction == "no clear change"
    assert by[("R3", "std_q")].learning is None, "no spline ran: nothing to say on the learning"


def test_the_learning_is_measured_against_the_reference_ppo_corrected() -> None:
    rest = PPOSettings(variant="paper")
    cubic = PPOSettings(variant="reconstructed")
    assert check.learning_reference([rest, rest]) == "quintic-c4"
    assert check.learning_reference([cubic]) == "spline"
    assert check.learning_reference([rest, cubic]) == "spline", "mixed runs: the cubic default"
    old = stored_settings("ppo-v1", {"dt": 0.01, "config": {"ablation": "full"}})
    assert check.learning_reference([old]) == "spline", "a policy stored before the variants"
    assert check.learning_reference([None]) == "spline", "settings this version cannot read"
    assert check.learning_reference([]) == "spline"


def test_the_claims_table_names_the_learning_reference(tmp_path: Path) -> None:
    db = build_synthetic_db(tmp_path)
    with ResultsStore(db) as store:
        data = load_report_data(store)
        results = check.check_claims(build_run_set(data), reference="quintic")
    table = check.claims_table(results)
    assert "learning: ppo vs quintic [%] [interval]" in table.columns
    assert all(r.learning_reference == "quintic" for r in results)
    assert results[0].learning is not None and results[0].learning.mean is not None
