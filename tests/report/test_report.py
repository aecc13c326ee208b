"""The report: tables, claims check, ablation, figures and files, from a database with known
numbers (``tests/report/fakes.py``)."""

from __future__ import annotations

import re
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from numpy.testing import assert_allclose

from tests.report.fakes import (
    EXPECTED_CLAIMS,
    EXPECTED_PCT,
    FAILURE_MESSAGE,
    QUINTIC_PER_JOINT,
    REWARD_EPISODES,
    TRIALS,
    build_fake_db,
)
from trajbench import registry
from trajbench.errors import InputError
from trajbench.planner_options import resolve
from trajbench.planners.ppo.config import make_config
from trajbench.plot import FORMATS
from trajbench.report import write_report
from trajbench.report.claims import (
    HELD,
    NOT_HELD,
    NOT_MEASURED,
    UNDECIDED,
    check_claims,
    verdict,
)
from trajbench.report.cli import report_command
from trajbench.report.content import ReportContent, build_content
from trajbench.report.data import ablation_of, load_report_data, run_label
from trajbench.report.figures import AbsentFigure, FigureImage, executed_tracking_error
from trajbench.report.formats import FIGURE_FORMATS, parse_formats
from trajbench.report.html import render_html
from trajbench.report.paper import HEADLINE_CLAIMS
from trajbench.report.runset import build_run_set, paired_comparison
from trajbench.report.tables import fmt
from trajbench.store import ResultsStore

PCT_TOL = 1e-9
"""Tolerance [percentage points] of % changes computed from exact made-up ratios."""


@pytest.fixture(scope="module")
def fake_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_fake_db(tmp_path_factory.mktemp("results"))


@pytest.fixture(scope="module")
def content(fake_db: Path) -> ReportContent:
    with ResultsStore(fake_db) as store:
        return build_content(store)


def test_claims_have_known_verdicts_and_changes(content: ReportContent) -> None:
    by_metric = {r.claim.metric: r for r in content.claims if r.reading.reading.key == "R1"}
    assert {m: r.verdict for m, r in by_metric.items()} == EXPECTED_CLAIMS
    for metric, pct in EXPECTED_PCT.items():
        assert_allclose(
            by_metric[metric].per_joint_pct,
            np.full(4, pct),
            atol=PCT_TOL,
            err_msg=f"per-joint % change of {metric}",
        )
        assert_allclose(by_metric[metric].mean_pct, pct, atol=PCT_TOL, err_msg=metric)


def test_paper_figures_are_the_issue_numbers() -> None:
    assert {c.metric: c.change_pct for c in HEADLINE_CLAIMS} == {
        "std_jerk": -70.65,
        "std_q": -58.1,
        "std_qd": -70.35,
    }


def test_verdict_needs_the_interval_on_the_claims_side() -> None:
    assert verdict((-80.0, -70.65), -70.65) == HELD
    assert verdict((-90.0, -75.0), -70.65) == HELD
    assert verdict((-80.0, -70.64), -70.65) == UNDECIDED, "the interval reaches past the claim"
    assert verdict((-70.64, -60.0), -70.65) == NOT_HELD
    assert verdict((+5.0, +9.0), -70.65) == NOT_HELD
    assert verdict((float("nan"), float("nan")), -70.65) == NOT_MEASURED


def test_no_claims_check_and_no_table4_without_their_runs(tmp_path: Path) -> None:
    """Without ppo runs the API says 'not measured', and the report has no claims check (no
    page of claims not measured) and no Table 4 (no ablation ran)."""
    db = build_fake_db(tmp_path, planners=("quintic", "spline"), ablation=False)
    with ResultsStore(db) as store:
        results = check_claims(build_run_set(load_report_data(store)))
    assert [r.verdict for r in results] == [NOT_MEASURED] * 3 * len(HEADLINE_CLAIMS)
    html_path = write_report(db)
    md = html_path.with_suffix(".md").read_text()
    html = html_path.read_text()
    assert "not measured" not in md and "## Claims check" not in md
    assert 'id="claims"' not in html and 'id="table-table4"' not in html
    assert "Table 4: the paper's reward ablation" not in md


def test_percent_change_uses_the_trials_both_planned(tmp_path: Path) -> None:
    """The spline planner lacks the last trial (the largest values): an unpaired mean is off."""
    db = build_fake_db(tmp_path, skip={"spline": [TRIALS[-1]]}, ablation=False)
    with ResultsStore(db) as store:
        run_set = build_run_set(load_report_data(store))
    assert run_set.trials == TRIALS[:-1]
    c = paired_comparison(run_set, "spline", "std_jerk")
    assert_allclose(
        [s.mean for s in c.joints],
        np.full(4, 50.0),
        atol=PCT_TOL,
        err_msg="spline's std_jerk factor is 1.5 on every trial",
    )
    assert {s.n for s in c.joints} == {len(TRIALS) - 1}
    assert paired_comparison(run_set, "quintic-missing", "std_jerk").joints[0].n == 0


def test_sd_table_is_in_degrees_with_the_paper_row(content: ReportContent) -> None:
    table = next(t for t in content.sd_tables if t.id == "table-std_q")
    quintic = next(r for r in table.rows if r[0] == "quintic")
    trial_scales = 1.0 + 0.1 * np.arange(len(TRIALS))
    mean_deg = np.rad2deg(QUINTIC_PER_JOINT["std_q"][0] * trial_scales)
    assert quintic[2] == f"{fmt(mean_deg.mean())} ± {fmt(mean_deg.std(ddof=1))}"
    ppo = next(r for r in table.rows if r[0] == "ppo")
    assert ppo[2].endswith("(-50.0%)") and ppo[-2] == "-50.0%" and ppo[-1] == "[-50.0, -50.0]"
    table2, table3 = table.rows[-2:]
    assert table2[0] == "paper, ppo (Table 2)" and table3[0] == "paper, quintic (Table 3)"
    assert table2[2:6] == tuple(fmt(np.rad2deg(v)) for v in (0.03, 0.04, 0.21, 0.08)), "deg"
    assert table3[2:6] == tuple(fmt(np.rad2deg(v)) for v in (0.08, 0.09, 0.44, 0.21))
    assert table2[-2:] == ("-58.1% (text); -58.1% (Tables 2/3)", "–"), "no % in the interval"
    jerk = next(t for t in content.sd_tables if t.id == "table-std_jerk")
    assert jerk.rows[-2][-2:] == ("-70.65% (text); -72.3% (Tables 2/3)", "–"), "they differ"
    assert "Tables 2 and 3" in jerk.note
    accel = next(t for t in content.sd_tables if t.id == "table-std_qdd")
    assert accel.rows[-2][-2:] == ("not stated (text); -71.8% (Tables 2/3)", "–")


def test_ablation_table(content: ReportContent, tmp_path: Path) -> None:
    assert content.ablation is not None
    assert [r[:2] for r in content.ablation.rows] == [
        ("ppo", "full"),
        ("ppo-ablation-tracking", "tracking"),
    ]
    planners = [r[0] for r in content.sd_tables[0].rows]
    assert "ppo-ablation-tracking" not in planners, "ablation variants stay out of Table 2/3"
    db = build_fake_db(tmp_path, ablation=False)
    with ResultsStore(db) as store:
        without = build_content(store)
    assert without.ablation is None
    assert "No ablation runs" in render_html(without)


def test_ablation_labels() -> None:
    def settings(planner_id: str, **overrides):
        return resolve(registry.spec(planner_id), overrides=overrides)

    assert ablation_of(settings("ppo-ablation-tracking-v1")) == "tracking"
    assert ablation_of(settings("ppo-v1")) == "full"
    assert (
        ablation_of(settings("ppo-v1", ablation="tracking+smooth+jerk")) == "tracking+smooth+jerk"
    )
    assert ablation_of(settings("ppo-v1", config=make_config("test", "tracking"))) == "tracking"
    assert ablation_of(settings("quintic-v1")) is None
    assert run_label("ppo-v1", settings("ppo-v1", ablation="tracking")) == "ppo[tracking]"
    assert run_label("ppo-v1", settings("ppo-v1")) == "ppo"
    tracking = settings("ppo-ablation-tracking-v1")
    assert run_label("ppo-ablation-tracking-v1", tracking) == "ppo-ablation-tracking"
    full = settings("ppo-ablation-full-v1")
    assert run_label("ppo-ablation-full-v1", full) == "ppo", "the method itself"


def test_table4_stands_beside_the_ablation(content: ReportContent) -> None:
    """The printed rows, and this run's beside them: the stage's runs, the final reward (mean of
    each curve's last 10 % of episodes, over runs) and the jerk SD of J3, in the report's units
    (degrees), six columns so that it fits a printed page."""
    table = content.table4
    assert table is not None and len(table.columns) == 6
    assert table.columns[3] == "jerk SD J3 [deg/s^3]: paper / ours"
    rows = {r[0]: r for r in table.rows}
    paper = [(r[0], *(c.split(" / ")[0] for c in r[2:5])) for r in table.rows]
    deg = np.rad2deg
    assert paper == [
        ("tracking only", "15.2", fmt(deg(45.8)), fmt(deg(0.008))),
        ("+ smoothness and jerk", "18.5", fmt(deg(19.5)), fmt(deg(0.012))),
        ("+ velocity barrier", "19.1", fmt(deg(18.9)), fmt(deg(0.011))),
        ("full model (+ keypoints)", "19.8", fmt(deg(18.2)), fmt(deg(0.007))),
    ]
    assert rows["tracking only"][1] == "ppo-ablation-tracking"
    assert rows["full model (+ keypoints)"][1] == "ppo", "the full reward is the method"
    assert rows["+ velocity barrier"][1].startswith("no ") and rows["+ velocity barrier"][5] == "–"
    episodes = np.arange(REWARD_EPISODES)
    last = -50 + 45 * (1 - np.exp(-episodes[-REWARD_EPISODES // 10 :] / 10.0))
    finals = np.array([last.mean() + seed for _trial in TRIALS for seed in (0, 1)])
    full = rows["full model (+ keypoints)"]
    assert full[2] == f"19.8 / {fmt(finals.mean())} ± {fmt(finals.std(ddof=1))}"
    jerk_j3 = deg(QUINTIC_PER_JOINT["std_jerk"][2] * 0.25 * (1.0 + 0.1 * np.arange(len(TRIALS))))
    assert full[3].endswith(f" / {fmt(jerk_j3.mean())} ± {fmt(jerk_j3.std(ddof=1))}")


def test_failures_and_runs_tables(content: ReportContent) -> None:
    assert content.failures.rows == (
        ("bspline-pso", "solver_failed", "1", TRIALS[0], FAILURE_MESSAGE),
    )
    runs = {r[0]: r for r in content.runs.rows}
    assert runs["bspline-pso"][1:5] == ("1", "0", "0", "1")
    assert runs["quintic"][1:5] == ("3", "3", "3", "0")
    assert runs["ppo"][1:5] == ("6", "6", "6", "0")
    assert content.run_set.left_out == ("bspline-pso",), "no OK run: left out, and named"
    quality = {t.id: t for t in content.quality}
    assert {"table-tracking", "table-quality"} == set(quality)
    columns = quality["table-quality"].columns
    assert "jerk cost / eq. 14 optimum" in columns and "jerk cost / free-end bound" in columns
    note = quality["table-quality"].note
    assert "eq. 14" in note and "lower bound" in note and "SPARC" in note


def test_every_figure_is_drawn_from_a_full_database(content: ReportContent) -> None:
    drawn = {f.id for f in content.figures if isinstance(f, FigureImage)}
    assert drawn == {
        "fig-sd",
        "fig-change",
        "fig-subject-DEMO01",
        "fig-subject-DEMO02",
        "fig-angles",
        "fig-velocity",
        "fig-acceleration",
        "fig-jerk",
        "fig-reward",
        "fig-tracking-mujoco",
        "fig-render",
    }
    for f in content.figures:
        if f.id == "fig-progress":  # no progress series in this database: test_figure_content
            continue
        assert isinstance(f, FigureImage)
        if f.id == "fig-render":  # a MuJoCo render is embedded as the PNG it is
            assert f.image_format == "png" and f.image[:8] == b"\x89PNG\r\n\x1a\n"
        else:
            assert f.image_format == "svg" and f.image.lstrip().startswith(b"<?xml"), f.id
    velocity = next(f for f in content.figures if f.id == "fig-velocity")
    assert isinstance(velocity, FigureImage)
    assert list(velocity.files()) == ["svg"], "SVG alone by default"
    assert velocity.files()["svg"] is velocity.image, "the embedded SVG is the file: drawn once"
    files = velocity.files(("svg", "pdf", "png"))
    assert files["pdf"][:5] == b"%PDF-" and files["png"][:8] == b"\x89PNG\r\n\x1a\n"


def test_absent_figures_say_why(tmp_path: Path) -> None:
    db = build_fake_db(
        tmp_path, planners=("quintic", "spline"), ablation=False, execution=False, render=False
    )
    with ResultsStore(db) as store:
        sparse = build_content(store)
    absent = {f.id: f.reason for f in sparse.figures if isinstance(f, AbsentFigure)}
    assert set(absent) == {"fig-reward", "fig-progress", "fig-tracking", "fig-render"}
    html = render_html(sparse)
    for fid in absent:
        assert f'id="{fid}-absent"' in html


def test_report_files_are_self_contained(fake_db: Path, tmp_path: Path) -> None:
    html_path = write_report(fake_db, tmp_path / "out")
    assert html_path == tmp_path / "out" / "report.html"
    html = html_path.read_text()
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html), "no external URL"
    assert html.count('src="data:image/svg+xml;base64,') == 10
    assert html.count('src="data:image/png;base64,') == 1, "the MuJoCo render"
    for fig_id in ("fig-angles", "fig-change", "fig-tracking-mujoco", "fig-render"):
        assert (tmp_path / "out" / "figures" / f"{fig_id}.svg").is_file(), fig_id
        assert f'href="figures/{fig_id}.svg"' in html
        for fmt_ in ("pdf", "png"):
            assert not (tmp_path / "out" / "figures" / f"{fig_id}.{fmt_}").exists(), fig_id
            assert f'href="figures/{fig_id}.{fmt_}"' not in html
    assert "0123abc" in html and "testhost" in html, "provenance: commit and host"
    md = (tmp_path / "out" / "report.md").read_text()
    assert (
        "| R1 (plan) | jerk SD | -70.65% | -72.3% | -75.0% ± 0 | [-75.0, -75.0] | 3 (2 subjects) |"
        in md
    )
    assert "held" in md and "Failures by status" in md


def test_pdf_and_png_on_request_and_stale_files_removed(fake_db: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    html = write_report(fake_db, out, formats="svg,pdf,png").read_text()
    for fig_id in ("fig-angles", "fig-sd", "fig-render"):
        svg, pdf, png = (out / "figures" / f"{fig_id}.{ext}" for ext in ("svg", "pdf", "png"))
        assert svg.read_bytes().lstrip().startswith(b"<?xml"), fig_id
        assert pdf.read_bytes()[:5] == b"%PDF-", fig_id
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", fig_id
        for ext in ("svg", "pdf", "png"):
            assert f'href="figures/{fig_id}.{ext}"' in html
    assert html.count('src="data:image/svg+xml;base64,') == 10, "still the SVG in the HTML"
    write_report(fake_db, out, formats=["pdf"])
    assert sorted(p.suffix for p in (out / "figures").glob("fig-angles.*")) == [".pdf"]
    write_report(fake_db, out)
    assert sorted(p.suffix for p in (out / "figures").glob("fig-angles.*")) == [".svg"], (
        "the files of formats not asked for this time are not left beside the new report"
    )


@pytest.mark.parametrize(
    ("formats", "message"),
    [
        ("svg,eps", "unknown figure format 'eps'"),
        ("", "no figure format given"),
        ("svg,", "unknown figure format ''"),
        ("svg,svg", "figure format 'svg' given twice"),
        ("SVG", "unknown figure format 'SVG'"),
    ],
)
def test_bad_formats_are_refused_before_anything_is_written(
    fake_db: Path, tmp_path: Path, formats: str, message: str
) -> None:
    with pytest.raises(InputError, match=re.escape(message)):
        write_report(fake_db, tmp_path / "api", formats=formats)
    assert not (tmp_path / "api").exists()
    out = tmp_path / "cli"
    result = CliRunner().invoke(report_command, [str(fake_db), "--out", str(out),
                                                 "--formats", formats])  # fmt: skip
    assert result.exit_code == 2, result.output
    assert result.output.count("\n") == 1 and "field formats" in result.output, result.output
    assert message in result.output and not out.exists()


def test_formats_are_parsed_in_order() -> None:
    assert parse_formats("svg") == ("svg",)
    assert parse_formats(" pdf , svg,png ") == ("pdf", "svg", "png")
    assert parse_formats(("png",)) == ("png",)
    assert set(FIGURE_FORMATS) == set(FORMATS), "every format a figure can be rendered to"


def test_incomplete_experiment_is_refused(tmp_path: Path) -> None:
    db = build_fake_db(tmp_path)
    conn = sqlite3.connect(db)
    with conn:
        conn.execute("UPDATE experiment SET status = 'running'")
    conn.close()
    with pytest.raises(InputError, match="no complete experiment"):
        write_report(db)
    with ResultsStore(db) as store, pytest.raises(InputError, match="not 'complete'"):
        load_report_data(store, 1)


def test_report_command(fake_db: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(report_command, [str(fake_db.parent), "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "report.html").is_file() and (tmp_path / "report.md").is_file()
    missing = CliRunner().invoke(report_command, [str(tmp_path / "nope")])
    assert missing.exit_code == 2
    assert "results database not found" in missing.output


def testexecuted_tracking_error_from_any_stored_form(tmp_path: Path) -> None:
    """Per-joint series, one (N, 4) series, or executed minus planned: the same error."""
    db = build_fake_db(
        tmp_path,
        planners=("quintic",),
        ablation=False,
        execution=False,
        render=False,
        failure=False,
    )
    with ResultsStore(db) as store:
        run_id = int(store.runs(1)["id"].iloc[0])
        dt, q = store.trajectory(run_id)
        err = np.outer(np.linspace(0.0, 0.01, len(q)), [1.0, 2.0, 3.0, 4.0])
        store.add_execution(run_id, "mujoco", [], q=q + err, dt=dt)
        store.add_execution(run_id, "link", [], series=[("tracking_error", "all", dt, err)])
        for source in ("mujoco", "link"):
            step, got = executed_tracking_error(store, run_id, source)
            assert step == dt
            assert_allclose(got, err, atol=1e-12, err_msg=f"tracking error from {source}")
        assert executed_tracking_error(store, run_id, "nowhere") is None
