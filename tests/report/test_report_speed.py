"""What makes the report cheap keeps its output: the garbage collector paused while it is
written (and restored after), the explorer built from the report's data equal to one read on its
own, the figures drawn by worker processes byte for byte those drawn serially (a failed worker's
drawn by the report's process)."""

from __future__ import annotations

import gc
import os
import re
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from tests.report.fakes import build_fake_db
from trajbench.collector import paused_collector
from trajbench.errors import InputError
from trajbench.report import write_report
from trajbench.report.cli import report_command
from trajbench.report.data import load_report_data
from trajbench.report.explorer import explorer_data
from trajbench.report.figures import FigureImage, ReportFigure, load_motions
from trajbench.report.runset import build_run_set, paired_comparison
from trajbench.report.workers import (
    WORKERS_ENV,
    FigureJob,
    FigureWork,
    figure_workers,
    motion_jobs,
    share_out,
)
from trajbench.store import ResultsStore


@pytest.fixture(scope="module")
def fake_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_fake_db(tmp_path_factory.mktemp("speed") / "results", render=False)


def test_the_collector_is_paused_while_a_report_is_written(fake_db: Path, tmp_path: Path) -> None:
    passes: list[int] = []

    def count(phase: str, info: dict[str, int]) -> None:
        """Note a collector pass that starts inside the report's writer."""
        frame = sys._getframe(1)
        while phase == "start" and frame is not None:
            if Path(frame.f_code.co_filename).name == "writer.py":
                passes.append(info["generation"])
                return
            frame = frame.f_back

    assert gc.isenabled()
    gc.callbacks.append(count)
    try:
        write_report(fake_db, tmp_path / "out")
    finally:
        gc.callbacks.remove(count)
    assert passes == [] and gc.isenabled()
    assert (tmp_path / "out" / "report.html").is_file()


def test_a_paused_collector_is_restored_as_it_was() -> None:
    with paused_collector():
        assert not gc.isenabled()
        with paused_collector():
            assert not gc.isenabled()
        assert not gc.isenabled()  # the outer pause still holds
    assert gc.isenabled()
    gc.disable()
    try:
        with paused_collector():
            pass
        assert not gc.isenabled()  # it was off before: it stays off
    finally:
        gc.enable()


def test_the_explorer_from_the_reports_data_equals_one_read_alone(fake_db: Path) -> None:
    with ResultsStore(fake_db, readonly=True) as store:
        alone = explorer_data(store)
        shared = explorer_data(store, data=load_report_data(store))
    assert shared == alone


WRITTEN = re.compile(rb"report written \(UTC\)(.{0,40}?)\d{4}-\d\d-\d\dT[\d:]{8}\+00:00")
"""The one line that differs between two reports of the same data: when each was written."""


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): WRITTEN.sub(rb"report written (UTC)\1", p.read_bytes())
            for p in sorted(folder.rglob("*")) if p.is_file()}  # fmt: skip


def test_figures_drawn_by_workers_are_the_bytes_drawn_serially(
    fake_db: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    outputs = {}
    for workers in ("0", "2"):
        monkeypatch.setenv(WORKERS_ENV, workers)
        write_report(fake_db, tmp_path / workers, formats="svg,pdf,png")
        outputs[workers] = _files(tmp_path / workers)
    serial, parallel = outputs["0"], outputs["2"]
    assert sorted(parallel) == sorted(serial)
    assert {"figures/fig-subject-DEMO02.pdf", "figures/fig-angles.png"} <= set(serial)
    assert [name for name in serial if parallel[name] != serial[name]] == []


def test_a_failed_worker_leaves_its_figures_to_the_reports_process(fake_db: Path) -> None:
    with ResultsStore(fake_db, readonly=True) as store:
        data = load_report_data(store)
        run_set = build_run_set(data)
        motions = load_motions(store, data, run_set)
    jobs = motion_jobs(motions, run_set, "deg", "quintic")
    parent = os.getpid()

    def fails_in_a_worker() -> list[ReportFigure]:  # a fault injected in the worker alone
        if os.getpid() != parent:
            raise RuntimeError("worker fault")
        return list(jobs[0].draw())

    faulty = [FigureJob(jobs[0].cost, fails_in_a_worker), *jobs[1:]]
    with FigureWork(jobs, ["svg"], 0) as serial_work:
        serial = serial_work.results()
    with FigureWork(faulty, ["svg"], 2) as work, pytest.warns(RuntimeWarning, match="worker"):
        drawn = work.results()
    assert len(work.failures) == 1 and "worker fault" in work.failures[0]
    assert [f.id for f in drawn] == [f.id for f in serial]
    assert all(isinstance(f, FigureImage) for f in drawn)
    assert [f.image for f in drawn if isinstance(f, FigureImage)] == [
        f.image for f in serial if isinstance(f, FigureImage)
    ]


def test_jobs_are_shared_out_costliest_first_to_the_least_loaded() -> None:
    # 7s to each in turn (a tie: the first), then the 4s: loads 18 and 19
    assert share_out([4, 4, 4, 4, 7, 7, 7], 2) == [[2, 4, 6], [0, 1, 3, 5]]
    assert share_out([1.0, 2.0], 5) == [[1], [0]]
    assert share_out([], 2) == []


def test_a_bad_worker_count_is_refused_with_its_variable(
    fake_db: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(WORKERS_ENV, "two")
    with pytest.raises(InputError, match=WORKERS_ENV):
        figure_workers()
    out = tmp_path / "out"
    done = CliRunner().invoke(report_command, [str(fake_db), "--out", str(out)])
    assert done.exit_code == 2 and WORKERS_ENV in done.output and not out.exists()
    monkeypatch.setenv(WORKERS_ENV, "0")
    assert figure_workers() == 0


def test_a_paired_comparison_is_made_once_per_run_set(fake_db: Path) -> None:
    with ResultsStore(fake_db, readonly=True) as store:
        data = load_report_data(store)
    run_set = build_run_set(data)
    first = paired_comparison(run_set, "ppo", "std_jerk")
    assert paired_comparison(run_set, "ppo", "std_jerk") is first
    assert paired_comparison(run_set, "ppo", "std_jerk", seed=1) is not first
    again = paired_comparison(build_run_set(data), "ppo", "std_jerk")  # made anew
    assert again is not first
    assert [(s.mean, s.ci, s.p_value, s.p_holm) for s in again.joints] == [
        (s.mean, s.ci, s.p_value, s.p_holm) for s in first.joints
    ]
