"""What makes the report cheap keeps its output: the garbage collector paused while it is
written (and restored after), the explorer built from the report's data equal to one read on its
own."""

from __future__ import annotations

import gc
import sys
from pathlib import Path

import pytest

from tests.report.fakes import build_fake_db
from trajbench.collector import paused_collector
from trajbench.report import write_report
from trajbench.report.data import load_report_data
from trajbench.report.explorer import explorer_data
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
