"""The report links the explorer page written beside it."""

from __future__ import annotations

import re
from pathlib import Path

from tests.report.fakes import build_fake_db
from trajbench.report import write_report


def test_the_report_links_the_explorer_beside_it(tmp_path: Path) -> None:
    db = build_fake_db(tmp_path / "results", execution=False, render=False)
    html_path = write_report(db, tmp_path / "out")
    links = re.findall(r'<p id="explorer-link">.*?<a href="([^"]+)">', html_path.read_text())
    assert links == ["explorer.html"]
    assert (html_path.parent / links[0]).is_file()
