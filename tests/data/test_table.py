"""Generic CSV/XLSX joint-angle tables."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from trajbench.data.table import load_table, split_column_name, write_table
from trajbench.errors import InputError
from trajbench.types import JointSeries

ROUNDTRIP_ATOL = 1e-9
"""Tolerance [rad] of a write/read round trip (10 significant digits in the file)."""

ANGLES_DEG = [[10.0, -30.0, 60.0, -20.0], [12.0, -28.0, 65.0, -18.0], [15.0, -25.0, 70.0, -15.0]]


def _series() -> JointSeries:
    t = np.arange(50) * 0.01
    q = np.column_stack(
        [
            0.3 * np.sin(t),
            -0.6 + 0.2 * t,
            1.0 + 0.5 * np.sin(2 * t),
            -0.4 + 0.1 * np.cos(t),
        ]
    )
    return JointSeries(t, q, trial="x")


def _csv(path: Path, header: str, rows: list[list[float]], times: list[float]) -> Path:
    lines = [header] + [",".join(str(v) for v in [t, *r]) for t, r in zip(times, rows, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize(
    "header",
    [
        "time,shoulder_hadd [deg],shoulder_flex [deg],elbow_flex [deg],forearm_pronation [deg]",
        "t (s),J1 (deg),J2 (deg),J3 (deg),J4 (deg)",
        "Time,Shoulder horiz abd-adduction [deg],Shoulder flexion-extension [deg],"
        "elbow flexion-extension [deg],forearm pronation-supination [deg]",
        "time_s,j1_deg,j2_deg,j3_deg,j4_deg",
    ],
    ids=["guide-names", "J-names", "ue-adl-names", "suffix-units"],
)
def test_column_names_and_units_are_recognised(tmp_path: Path, header: str) -> None:
    path = _csv(tmp_path / "trial.csv", header, ANGLES_DEG, [0.0, 0.5, 1.0])
    series = load_table(path)
    assert_allclose(series.q, np.deg2rad(ANGLES_DEG), atol=1e-12, err_msg=header)
    assert_allclose(series.t, [0.0, 0.5, 1.0], atol=0, err_msg="time in s")
    assert series.trial == "trial"
    assert series.side == "R"


def test_units_option_milliseconds_and_radians(tmp_path: Path) -> None:
    rad = np.deg2rad(ANGLES_DEG)
    path = _csv(tmp_path / "k.csv", "time [ms],J1,J2,J3,J4", rad.tolist(), [0, 250, 500])
    series = load_table(path, units="rad")
    assert_allclose(series.t, [0.0, 0.25, 0.5], atol=1e-15, err_msg="ms -> s")
    assert_allclose(series.q, rad, atol=0, err_msg="rad kept")


def test_extra_columns_are_ignored_and_order_is_free(tmp_path: Path) -> None:
    path = tmp_path / "mixed.csv"
    path.write_text(
        "label,J4 [deg],J3 [deg],time,J2 [deg],J1 [deg]\na,-20,60,0,-30,10\nb,-18,65,0.1,-28,12\n"
    )
    series = load_table(path)
    assert_allclose(series.q, np.deg2rad(ANGLES_DEG[:2]), atol=1e-12, err_msg="reordered")


def test_conflicting_or_missing_units_are_rejected(tmp_path: Path) -> None:
    path = _csv(tmp_path / "u.csv", "t,J1 [deg],J2 [deg],J3 [deg],J4", ANGLES_DEG, [0, 1, 2])
    with pytest.raises(InputError, match="no angle unit") as err:
        load_table(path)
    assert err.value.field == "J4"
    with pytest.raises(InputError, match="units='rad' was given"):
        load_table(path, units="rad")
    assert load_table(path, units="deg").q.shape == (3, 4)


def test_unknown_unit_is_rejected(tmp_path: Path) -> None:
    path = _csv(tmp_path / "g.csv", "t,J1 [grad],J2 [deg],J3 [deg],J4 [deg]", ANGLES_DEG, [0, 1, 2])
    with pytest.raises(InputError, match="unknown angle unit 'grad'"):
        load_table(path)


@pytest.mark.parametrize("suffix", [".csv", ".xlsx"])
@pytest.mark.parametrize("units", ["deg", "rad"])
def test_write_then_load_round_trip(tmp_path: Path, suffix: str, units: str) -> None:
    series = _series()
    back = load_table(write_table(series, tmp_path / f"trial{suffix}", units=units))
    assert_allclose(back.q, series.q, atol=ROUNDTRIP_ATOL, err_msg=f"{suffix} {units}")
    assert_allclose(back.t, series.t, atol=ROUNDTRIP_ATOL, err_msg="times")


def test_xlsx_sheet_selection(tmp_path: Path) -> None:
    path = tmp_path / "book.xlsx"
    frame = pd.DataFrame(
        np.column_stack([[0.0, 0.1, 0.2], ANGLES_DEG]),
        columns=["time", "J1 [deg]", "J2 [deg]", "J3 [deg]", "J4 [deg]"],
    )
    with pd.ExcelWriter(path, engine="openpyxl") as writer:
        pd.DataFrame({"note": ["cover sheet"]}).to_excel(writer, sheet_name="info", index=False)
        frame.to_excel(writer, sheet_name="keypoints", index=False)
    series = load_table(path, sheet="keypoints")
    assert_allclose(series.q, np.deg2rad(ANGLES_DEG), atol=1e-12, err_msg="sheet keypoints")
    assert series.trial == "book-keypoints"
    assert load_table(path, sheet=1).q.shape == (3, 4)
    with pytest.raises(InputError, match=r"no sheet 'missing'.*\['info', 'keypoints'\]"):
        load_table(path, sheet="missing")


def test_side_option_labels_the_table(tmp_path: Path) -> None:
    path = write_table(_series(), tmp_path / "left.csv")
    assert load_table(path, side="L").side == "L"


def test_split_column_name() -> None:
    known = {"elbow flex", "time"}
    assert split_column_name("Elbow_Flex [Deg]", known).unit == "deg"
    assert split_column_name("time_ms", known).base == "time"
    assert split_column_name("finger velocity (mm/s)", known).base == "finger velocity"
    assert split_column_name("elbow flex", known).unit is None
