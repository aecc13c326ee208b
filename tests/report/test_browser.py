"""The HTML report in headless Chromium: every expected figure present (embedded as SVG, a
MuJoCo render as PNG) with its SVG file, no broken image, no console error, no horizontal
overflow at 1280 px, and a screenshot saved in the test's tmp folder.

The page is served by a real ``http.server`` on 127.0.0.1 and driven with selenium through
``/usr/bin/chromedriver`` (Debian ``chromium`` and ``chromium-driver``, installed by
``scripts/setup.sh --system``). Without them the tests skip, except under ``CI=true`` or
``TRAJBENCH_REQUIRE_BROWSER=1``, where they fail.
"""

from __future__ import annotations

import functools
import http.server
import os
import shutil
import tempfile
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.report.fakes import build_fake_db
from trajbench.report import write_report

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")

CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-quic",
    "--no-first-run",
    "--disable-sync",
    "--disable-dev-shm-usage",
)

WINDOW = (1280, 900)
"""Browser window size [px]; the screenshot grows to the page's height up to MAX_SHOT_HEIGHT."""

MAX_SHOT_HEIGHT = 16000
"""Tallest screenshot taken [px]."""

PAGE_TIMEOUT_S = 60.0
"""Page-load timeout [s] (a report embeds a few MB of SVG images)."""

EXPECTED_FIGURES = (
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
)
"""Figures the fake database (with PPO curves, MuJoCo execution and a render) must produce."""

EXPECTED_TABLES = (
    "table-claims",
    "table-claims-rules",
    "table-claims-r1-plan",
    "table-claims-r2-mujoco",
    "table-claims-r3-mujoco",
    "claims-summary",
    "table-table4",
    "table-runs",
    "table-paired-std_jerk",
    "table-tracking",
    "table-excluded",
    "table-exec-tracking-mujoco",
    "table-std_q",
    "table-std_qd",
    "table-std_qdd",
    "table-std_jerk",
    "table-quality",
    "table-ablation",
    "table-failures",
    "table-provenance",
    "table-versions",
    "table-exec-mujoco",
)

PAGE_PROBE = """
const ids = arguments[0];
return {
  missing: ids.filter(id => document.getElementById(id) === null),
  broken: Array.from(document.images)
    .filter(img => !(img.complete && img.naturalWidth > 0))
    .map(img => (img.closest('figure') || img).id || img.alt || img.src.slice(0, 40)),
  images: document.images.length,
  external: Array.from(document.querySelectorAll('[src],[href]'))
    .map(e => e.getAttribute('src') || e.getAttribute('href'))
    .filter(u => /^(https?:)?\\/\\//.test(u)),
  height: document.documentElement.scrollHeight,
  overflow: [document.documentElement, document.body, ...document.querySelectorAll('*')]
    .filter(e => e.scrollWidth > e.clientWidth + 1 && getComputedStyle(e).overflowX !== 'visible'
                 || e === document.documentElement && e.scrollWidth > window.innerWidth)
    .map(e => e.tagName.toLowerCase() + (e.id ? '#' + e.id : '')),
  links: Array.from(document.querySelectorAll('figure a[href]')).map(a => a.getAttribute('href')),
};
"""


def _require_browser() -> None:
    missing = [str(p) for p in (CHROMIUM, CHROMEDRIVER) if not p.exists()]
    try:
        import selenium  # noqa: F401
    except ImportError:
        missing.append("the selenium package (trajbench[dev])")
    if missing:
        message = f"headless browser test needs {', '.join(missing)} (scripts/setup.sh --system)"
        if os.environ.get("CI") == "true" or os.environ.get("TRAJBENCH_REQUIRE_BROWSER") == "1":
            pytest.fail(message)
        pytest.skip(message)


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    """A headless Chromium with a fresh profile, collecting console messages."""
    _require_browser()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    profile = tempfile.mkdtemp(prefix="trajbench-chromium-")
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={profile}")
    options.add_argument(f"--window-size={WINDOW[0]},{WINDOW[1]}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    driver.set_page_load_timeout(PAGE_TIMEOUT_S)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


@dataclass(frozen=True)
class PageCheck:
    """What the browser saw.

    Attributes:
        missing: expected element ids not in the page.
        broken: images that did not decode (by figure id).
        errors: console messages of level SEVERE.
        external: src/href attributes that point off the page.
        images: number of images.
        overflow: elements wider than their box (the page itself, or a scrolling table).
        links: the hrefs of the figures' file links.
    """

    missing: list[str]
    broken: list[str]
    errors: list[str]
    external: list[str]
    images: int
    overflow: list[str]
    links: list[str]


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:
        pass


@pytest.fixture
def serve() -> Iterator[object]:
    """Serve a folder over http://127.0.0.1:PORT; yields a function folder -> base URL."""
    servers: list[http.server.ThreadingHTTPServer] = []

    def start(folder: Path) -> str:
        handler = functools.partial(_QuietHandler, directory=str(folder))
        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        servers.append(server)
        return f"http://127.0.0.1:{server.server_address[1]}"

    yield start
    for server in servers:
        server.shutdown()
        server.server_close()


def check_page(driver: object, url: str, ids: tuple[str, ...], screenshot: Path) -> PageCheck:
    """Load a page, probe it, save a full-height screenshot."""
    driver.get_log("browser")  # drop messages of earlier pages
    driver.get(url)
    probe = driver.execute_script(PAGE_PROBE, list(ids))
    height = min(int(probe["height"]), MAX_SHOT_HEIGHT)
    driver.set_window_size(WINDOW[0], max(height, WINDOW[1]))
    driver.save_screenshot(str(screenshot))
    driver.set_window_size(*WINDOW)
    errors = [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    return PageCheck(
        list(probe["missing"]),
        list(probe["broken"]),
        errors,
        list(probe["external"]),
        int(probe["images"]),
        list(probe["overflow"]),
        list(probe["links"]),
    )


def test_report_renders_in_chromium(browser: object, serve: object, tmp_path: Path) -> None:
    db = build_fake_db(tmp_path / "results")
    html = write_report(db, tmp_path / "report")
    shot = tmp_path / "report.png"
    seen = check_page(
        browser, f"{serve(html.parent)}/{html.name}", EXPECTED_FIGURES + EXPECTED_TABLES, shot
    )
    assert seen.missing == [], f"figures or tables missing from the report: {seen.missing}"
    assert seen.broken == [], f"images that did not load: {seen.broken}"
    assert seen.errors == [], f"console errors: {seen.errors}"
    assert seen.external == [], f"the report must be self-contained: {seen.external}"
    assert seen.images == len(EXPECTED_FIGURES), "one image a figure"
    assert seen.overflow == [], f"wider than the 1280 px window: {seen.overflow}"
    expected_files = {f"figures/{f}.svg" for f in EXPECTED_FIGURES}
    assert set(seen.links) == expected_files, "every figure links its SVG (the default format)"
    missing_files = sorted(p for p in expected_files if not (html.parent / p).is_file())
    assert missing_files == [], f"figure files not written: {missing_files}"
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", "the screenshot is a PNG"
    print(f"screenshot: {shot}")


def test_page_check_catches_a_missing_figure_a_broken_image_and_a_console_error(
    browser: object, serve: object, tmp_path: Path
) -> None:
    """The probe itself fails on what it must fail on."""
    (tmp_path / "bad.html").write_text(
        "<!DOCTYPE html><html><body>"
        '<figure id="fig-angles"><img alt="broken"'
        ' src="data:image/png;base64,iVBORw0KGgoAAAA"></figure>'
        '<table id="wide" style="display:block;overflow-x:auto;max-width:300px">'
        '<tr><td style="white-space:nowrap">' + "wide " * 200 + "</td></tr></table>"
        "<script>console.error('boom from the page')</script></body></html>",
        encoding="utf-8",
    )
    seen = check_page(
        browser, f"{serve(tmp_path)}/bad.html", ("fig-angles", "fig-sd"), tmp_path / "bad.png"
    )
    assert seen.missing == ["fig-sd"]
    assert seen.broken == ["fig-angles"]
    assert seen.overflow == ["table#wide"], "a table that scrolls sideways is caught"
    assert any("boom from the page" in e for e in seen.errors), seen.errors
