"""The interactive explorer (``explorer.html``): its data are the store's trajectories with the
project's derivatives, thinned within the budget; the page, offline in headless Chromium, draws
what is selected (a planner and a joint: the curves' ids, joint, point counts and ranges, the
keypoints) and poses the stick arm at the slider's time; ``trajbench explore`` and
``trajbench report`` write it.

The database is a real run (``quintic``, ``spline`` and ``ruckig`` on one demo subject).
"""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from tests.report.test_browser import browser  # noqa: F401  (a fixture)
from trajbench.cli import main
from trajbench.derivatives import finite_differences
from trajbench.experiment import ExperimentConfig
from trajbench.report.explorer import (
    EXPLORER_NAME,
    MAX_POINTS,
    MIN_POINTS,
    VALUE_BUDGET,
    explorer_data,
    kept_indices,
    thinning,
    write_explorer,
)
from trajbench.runner import run_experiment
from trajbench.store import ResultsStore

PLANNERS = ("quintic", "spline", "ruckig")


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("explorer") / "results"
    config = ExperimentConfig(planners=PLANNERS, dataset="demo", subjects=("DEMO01",))
    run_experiment(config, out, progress=False)
    return out


@pytest.fixture(scope="module")
def data(results: Path) -> dict:
    with ResultsStore(results / "results.sqlite", readonly=True) as store:
        return explorer_data(store)


def _decode(text: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(text), dtype="<f4").reshape(-1, 4).astype(float)


def test_the_data_are_the_stored_plans_and_their_derivatives(results: Path, data: dict) -> None:
    assert data["labels"] == list(PLANNERS)
    assert len(data["trials"]) == 5 and len(data["runs"]) == 15
    with ResultsStore(results / "results.sqlite", readonly=True) as store:
        runs = store.runs(1)
        run = data["runs"][7]
        row = runs[(runs.trial == run["trial"]) & (runs.planner == run["label"])].iloc[0]
        dt, q = store.trajectory(int(row.id))
    motion = run["motion"]
    assert motion["dt"] == dt and motion["n"] == len(q)
    keep = kept_indices(len(q), motion["stride"])
    d = finite_differences(q, dt)
    for kind, full in (("q", q), ("qd", d.qd), ("qdd", d.qdd)):
        got = _decode(motion["series"][kind])
        np.testing.assert_allclose(got, full[keep], rtol=1e-6, atol=1e-6 * np.abs(full).max())
    jerk = _decode(motion["series"]["jerk"])
    expected = d.qddd[kept_indices(len(q) - 1, motion["stride"])]
    np.testing.assert_allclose(jerk, expected, rtol=1e-6, atol=1e-6 * np.abs(expected).max())
    trial = next(t for t in data["trials"] if t["trial"] == run["trial"])
    assert len(trial["keypoints"]["t"]) == 20 and trial["recorded"]["n"] > 100
    assert data["colors"]["quintic"].startswith("#")


def test_thinning_keeps_the_last_sample_and_the_file_in_its_budget(data: dict) -> None:
    assert list(kept_indices(10, 3)) == [0, 3, 6, 9]
    assert list(kept_indices(11, 3)) == [0, 3, 6, 9, 10]
    assert list(kept_indices(5, 1)) == [0, 1, 2, 3, 4]
    assert thinning(1).cap == MAX_POINTS
    assert thinning(10_000).cap == MIN_POINTS
    mid = thinning(1000)
    assert MIN_POINTS < mid.cap < MAX_POINTS and mid.cap * 1000 * 16 <= VALUE_BUDGET
    values = sum(
        _decode(m["series"][k]).size
        for m in [r["motion"] for r in data["runs"]] + [t["recorded"] for t in data["trials"]]
        for k in ("q", "qd", "qdd", "jerk")
    )
    assert values <= VALUE_BUDGET
    longest = max(r["motion"]["n"] for r in data["runs"])
    assert longest > MAX_POINTS, "the demo's plans are thinned"
    assert max(_decode(r["motion"]["series"]["q"]).shape[0] for r in data["runs"]) <= MAX_POINTS + 1


def test_explore_command_writes_the_page_and_refuses_bad_input(results: Path, tmp_path) -> None:
    out = tmp_path / "page"
    result = CliRunner().invoke(main, ["explore", str(results), "--out", str(out)])
    assert result.exit_code == 0, result.output
    page = (out / EXPLORER_NAME).read_text(encoding="utf-8")
    assert not re.search(r"""(src|href)=["'](https?:)?//""", page), "nothing fetched"
    assert "<script src" not in page
    none = str(tmp_path / "none")
    bad = CliRunner().invoke(main, ["explore", none, "--out", str(tmp_path / "x")])
    assert bad.exit_code == 2 and "not found" in bad.output
    assert not (tmp_path / "x").exists(), "nothing written"
    missing = CliRunner().invoke(main, ["explore", str(results), "--experiment", "9",
                                        "--out", str(tmp_path / "y")])  # fmt: skip
    assert missing.exit_code == 2 and "no experiment 9" in missing.output
    assert not (tmp_path / "y").exists()


def test_the_page_draws_the_selected_planner_and_joint_offline(
    browser: object,  # noqa: F811
    results: Path,
    data: dict,
    tmp_path: Path,
) -> None:
    page = write_explorer(results, tmp_path)
    driver = browser
    driver.get_log("browser")
    driver.execute_cdp_cmd("Network.enable", {})
    offline = {"offline": True, "latency": 0, "downloadThroughput": 0, "uploadThroughput": 0}
    driver.execute_cdp_cmd("Network.emulateNetworkConditions", offline)
    try:
        driver.get(page.as_uri())
        assert driver.execute_script("return document.body.dataset.ready") == "1"
        fetched = driver.execute_script(
            "return performance.getEntriesByType('resource').map(e => e.name)"
        )
        assert fetched == [], f"the page fetched {fetched}"
        first = data["trials"][0]["trial"]
        shown = driver.execute_script("return document.body.dataset.planners")
        assert shown == "quintic,spline,ruckig", "the first three planners at first"
        # pick spline alone, joint J3 (elbow flexion), the second trial
        trial = data["trials"][1]
        driver.execute_script(
            """
            for (const box of document.querySelectorAll('#planners input')) {
              box.checked = box.value === 'spline';
            }
            document.getElementById('planners').dispatchEvent(new Event('change'));
            const j = document.getElementById('joint'); j.value = '2';
            j.dispatchEvent(new Event('change'));
            const t = document.getElementById('trial'); t.value = arguments[0];
            t.dispatchEvent(new Event('change'));
            """,
            trial["trial"],
        )
        assert trial["trial"] != first
        drawn = driver.execute_script(
            """return Array.from(document.querySelectorAll('path.curve')).map(p => ({
                 id: p.id, joint: p.dataset.joint, points: Number(p.dataset.points),
                 max: Number(p.dataset.max), min: Number(p.dataset.min)}))"""
        )
        kinds = ("q", "qd", "qdd", "jerk")
        assert sorted(c["id"] for c in drawn) == sorted(
            f"curve-{k}-{who}" for k in kinds for who in ("recorded", "spline")
        )
        assert {c["joint"] for c in drawn} == {"2"}
        (run,) = [r for r in data["runs"] if (r["trial"], r["label"]) == (trial["trial"], "spline")]
        angle = np.rad2deg(_decode(run["motion"]["series"]["q"])[:, 2])
        (spline_q,) = [c for c in drawn if c["id"] == "curve-q-spline"]
        assert spline_q["points"] == len(angle)
        assert spline_q["max"] == pytest.approx(angle.max(), abs=1e-4)
        assert spline_q["min"] == pytest.approx(angle.min(), abs=1e-4)
        count = driver.execute_script("return document.getElementById('keypoints').dataset.count")
        assert count == "20"
        assert driver.execute_script("return document.body.dataset.trial") == trial["trial"]
        # the slider poses the stick arm at the plan's angles at that time
        driver.execute_script(
            "const s = document.getElementById('time'); s.value = '1.5';"
            "s.dispatchEvent(new Event('input'));"
        )
        posed = driver.execute_script("return document.getElementById('arm-spline').dataset.q")
        q = _decode(run["motion"]["series"]["q"])
        t = kept_indices(run["motion"]["n"], run["motion"]["stride"]) * run["motion"]["dt"]
        expected = [np.interp(1.5, t, q[:, j]) for j in range(4)]
        np.testing.assert_allclose([float(v) for v in posed.split(",")], expected, atol=2e-4)
        assert driver.execute_script("return document.querySelectorAll('#arms g.arm').length") == 2
        errors = [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]
        assert errors == [], errors
        driver.save_screenshot(str(tmp_path / "explorer.png"))
    finally:
        online = {**offline, "offline": False, "downloadThroughput": -1, "uploadThroughput": -1}
        driver.execute_cdp_cmd("Network.emulateNetworkConditions", online)


def test_the_report_writes_the_explorer_beside_it(results: Path, tmp_path: Path) -> None:
    from trajbench.report import write_report

    html = write_report(results / "results.sqlite", tmp_path)
    page = html.parent / EXPLORER_NAME
    assert page.is_file()
    payload = page.read_text(encoding="utf-8").split('id="explorer-data">', 1)[1]
    data = json.loads(payload.split("</script>", 1)[0])
    assert data["labels"] == list(PLANNERS)
