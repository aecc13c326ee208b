"""The task suite: one experiment a task in one results file, resumable, trials the robot cannot
do kept as infeasible outcomes, and a leaderboard with success, paired subject-level intervals,
failures and the mean rank over tasks."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from trajbench.cli import main
from trajbench.store import ResultsStore
from trajbench.suite import leaderboard

pytestmark = pytest.mark.shared

PLANNERS = "quintic,spline,quintic-c4"


def _suite(shared: Path, out: Path, *extra: str) -> str:
    result = CliRunner().invoke(main, ["suite", "--dataset-dir", str(shared / "ue_adl"),
                                       "--subjects", "ADL001,ADL002", "--side", "L",
                                       "--planners", PLANNERS, "--tasks", "drinking,reach-forward",
                                       "--out", str(out), "--no-progress", *extra])  # fmt: skip
    assert result.exit_code == 0, result.output
    return result.output


def _one_task(shared: Path, out: Path, subject: str, side: str, planners: str, task: str,
              *extra: str) -> int:  # fmt: skip
    """Run the suite on one task of one subject's arm; the id of its one experiment."""
    result = CliRunner().invoke(main, ["suite", "--dataset-dir", str(shared / "ue_adl"),
                                       "--subjects", subject, "--side", side, "--planners",
                                       planners, "--tasks", task, *extra, "--out", str(out),
                                       "--no-progress"])  # fmt: skip
    assert result.exit_code == 0, result.output
    with ResultsStore(out / "results.sqlite") as store:
        (eid,) = store.experiments()["id"].astype(int)
    return int(eid)


def test_the_suite_writes_a_leaderboard_and_resumes(shared_data: Path, tmp_path: Path) -> None:
    out = tmp_path / "suite"
    text = _suite(shared_data, out)
    assert "## ue-adl/drinking/v1" in text and "## ue-adl/reach-forward/v1" in text
    assert "Mean rank over tasks" in text
    assert "claims per task" not in text, "no claims without ppo runs"
    with ResultsStore(out / "results.sqlite") as store:
        experiments = store.experiments()
        assert list(experiments["name"]) == ["suite:ue-adl/drinking/v1",
                                             "suite:ue-adl/reach-forward/v1"]  # fmt: skip
        ids = dict(zip(["ue-adl/drinking/v1", "ue-adl/reach-forward/v1"],
                       experiments["id"].astype(int), strict=True))  # fmt: skip
        runs = store.runs(ids["ue-adl/reach-forward/v1"])
    infeasible = runs[runs["status"] == "infeasible"]
    assert len(infeasible) and infeasible["message"].str.contains("range of motion").all()
    per_trial = infeasible.groupby("trial")["planner"].nunique()
    assert (per_trial == 3).all(), "a trial the robot cannot do fails for every planner alike"
    board = leaderboard(out / "results.sqlite", ids)
    forward = board.tasks[1]
    assert forward.runs["quintic"] == 10 and forward.ok["quintic"] == 10 - len(per_trial)
    drink = board.tasks[0]
    assert drink.cells[("quintic", "jerk_score")].mean == pytest.approx(0.0, abs=1e-9)
    assert drink.cells[("quintic-c4", "jerk_score")].mean > 50, "the minimum-jerk interpolant"
    assert set(board.mean_rank) == {"quintic", "spline", "quintic-c4"}
    frame = pd.read_csv(out / "leaderboard.csv")
    assert {"task", "planner", "figure", "mean", "low", "high", "n"} == set(frame.columns)
    _suite(shared_data, out, "--resume")
    with ResultsStore(out / "results.sqlite") as store:
        assert len(store.experiments()) == 2, "complete tasks are reused"


def test_an_unknown_task_is_refused_with_the_known_ids(shared_data: Path, tmp_path: Path) -> None:
    args = ["suite", "--dataset-dir", str(shared_data / "ue_adl"), "--tasks", "comb",
            "--out", str(tmp_path / "o")]  # fmt: skip
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2 and "did you mean 'comb-hair'" in result.stderr
    assert not (tmp_path / "o").exists()


def test_a_validated_suite_fills_the_tracking_column(shared_data: Path, tmp_path: Path) -> None:
    out = tmp_path / "v"
    eid = _one_task(shared_data, out, "ADL003", "R", "quintic,spline", "drinking",
                    "--validate", "mujoco")  # fmt: skip
    board = leaderboard(out / "results.sqlite", {"ue-adl/drinking/v1": eid})
    cell = board.tasks[0].cells[("spline", "tracking_rms")]
    assert cell.n == 5 and cell.mean > 0, cell


def test_a_file_that_is_not_what_its_name_says_is_a_recorded_outcome(
    shared_data: Path, tmp_path: Path
) -> None:
    out = tmp_path / "c"
    eid = _one_task(shared_data, out, "ADL004", "R", "quintic,spline", "comb-hair")
    with ResultsStore(out / "results.sqlite") as store:
        runs = store.runs(eid)
    refused = runs[runs["trial"] == "ADL004/CR1"]
    assert sorted(refused["planner"]) == ["quintic", "spline"]
    assert set(refused["status"]) == {"invalid_input"}
    assert all("ADL004CR1angles.csv does not hold the R arm" in m for m in refused["message"])
    assert set(runs[runs["trial"] != "ADL004/CR1"]["status"]) == {"ok"}


def test_the_leaderboard_checks_the_claims_and_the_learning_per_task(
    shared_data: Path, tmp_path: Path
) -> None:
    out = tmp_path / "p"
    eid = _one_task(shared_data, out, "ADL001", "L", "quintic,quintic-c4,ppo", "drinking")
    board = leaderboard(out / "results.sqlite", {"ue-adl/drinking/v1": eid})
    claims = {c.metric: c for c in board.tasks[0].claims if c.reading.run_set is not None}
    assert set(claims) == {"std_jerk", "std_q", "std_qd"}, "R1 only: nothing was replayed"
    jerk = claims["std_jerk"]
    assert jerk.learning_reference == "quintic-c4" and jerk.change is not None
    assert jerk.change.mean is not None and jerk.change.mean.n == 5
    assert jerk.change.mean.mean < 0, "ppo's jerk SD falls against the slope-heuristic quintic"
    md = (out / "leaderboard.md").read_text(encoding="utf-8")
    assert "## The paper's claims per task (ppo vs quintic)" in md
    row = next(line for line in md.splitlines() if "| R1 (plan) | jerk SD |" in line)
    assert row.startswith("| ue-adl/drinking/v1 |") and "(quintic-c4)" in row
    assert jerk.verdict in row
    assert "## Versions" in md and "| casadi |" in md, "the software the suite ran with"
    frame = pd.read_csv(out / "leaderboard.csv")
    learned = frame[frame["figure"] == "learning_change_pct:R1:plan:std_jerk"]
    assert len(learned) == 1 and learned["n"].item() == 5


def test_a_suite_replayed_on_a_plant_family_says_where_tracking_holds(
    shared_data: Path, tmp_path: Path
) -> None:
    out = tmp_path / "f"
    eid = _one_task(shared_data, out, "ADL003", "R", "quintic,quintic-c4,ppo", "drinking",
                    "--validate", "mujoco", "--plants", "2")  # fmt: skip
    board = leaderboard(out / "results.sqlite", {"ue-adl/drinking/v1": eid})
    family = board.tasks[0].family
    assert set(family) == {"quintic-c4", "ppo"}, "quintic is the reference of the comparison"
    counts = re.findall(r"(lower|higher|no clear difference) on (\d)", family["ppo"])
    assert family["ppo"].endswith(" of 2 plants") and sum(int(n) for _, n in counts) == 2
    md = (out / "leaderboard.md").read_text(encoding="utf-8")
    assert "executed tracking vs quintic across the plant family" in md
    executed = [c for c in board.tasks[0].claims if c.reading.reading.executed]
    assert executed and all(len(c.family) == 2 for c in executed), "every executed verdict"
    row = next(line for line in md.splitlines() if "| R2 (mujoco) | jerk SD |" in line)
    assert row.rstrip(" |").split(" | ")[-1].endswith(("of 2 plants", "(as on the preset)"))
    assert "of 2 plants" in row.split(" | ")[-1]
