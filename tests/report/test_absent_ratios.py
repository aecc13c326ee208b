"""Why a jerk-cost ratio is absent is shown, not left as a gap: the report's table and the CLI
summary list the runs without a ratio by planner, ratio and status, with the reason stored."""

from __future__ import annotations

from pathlib import Path

import trajbench
from trajbench.report.content import build_content
from trajbench.store import ResultsStore
from trajbench.summary import summarize, text_table


def test_toppra_runs_without_a_ratio_say_why(tmp_path: Path) -> None:
    result = trajbench.compare("demo", planners="quintic,toppra", subjects="DEMO01",
                               out=tmp_path / "o")  # fmt: skip
    summary = summarize(result.db_path, result.experiment_id)
    text = text_table(summary)
    assert "jerk-cost ratios not computed" in text
    assert any(line.startswith("toppra: jerk_cost_ratio infeasible x5") for line in
               summary.absent_ratios), summary.absent_ratios  # fmt: skip
    assert not any(line.startswith("quintic") for line in summary.absent_ratios)
    with ResultsStore(result.db_path) as store:
        table = build_content(store).absent_ratios
    rows = {(r[0], r[1], r[2]): r for r in table.rows}
    row = rows[("toppra", "jerk_cost_ratio", "infeasible")]
    assert row[3] == "5" and "above the limit" in row[4], row
