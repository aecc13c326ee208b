"""OpenSim .mot files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from trajbench.data.mot import load_mot, write_mot
from trajbench.errors import InputError
from trajbench.types import JointSeries

ROUNDTRIP_ATOL = 1e-9
"""Tolerance [rad] of a write/read round trip (10 significant digits in the file)."""

MOT_TEXT = """drink_trial
version=1
nRows=3
nColumns=6
inDegrees=yes
endheader
time\tpelvis_tilt\tarm_flex_r\tarm_add_r\telbow_flex_r\tpro_sup_r
0.00\t1.0\t10.0\t-20.0\t60.0\t5.0
0.01\t1.0\t11.0\t-19.0\t62.0\t6.0
0.02\t1.0\t12.0\t-18.0\t64.0\t7.0
"""


def test_known_file_maps_coordinates_to_joints(tmp_path: Path) -> None:
    path = tmp_path / "drink_trial.mot"
    path.write_text(MOT_TEXT)
    series = load_mot(path)
    # joint order: shoulder_hadd <- arm_add, shoulder_flex <- arm_flex, elbow, pro_sup
    expected = np.deg2rad([[-20, 10, 60, 5], [-19, 11, 62, 6], [-18, 12, 64, 7]])
    assert_allclose(series.q, expected, atol=1e-12, err_msg="coordinate mapping")
    assert_allclose(series.t, [0.0, 0.01, 0.02], atol=0, err_msg="time column")
    assert (series.side, series.trial, series.frame) == ("R", "drink_trial", "anatomical")


def test_radians_and_the_left_arm(tmp_path: Path) -> None:
    path = tmp_path / "left.mot"
    path.write_text(
        "left\ninDegrees=no\nendheader\n"
        "time arm_flex_l arm_add_l elbow_flex_l pro_sup_l\n"  # whitespace-separated also reads
        "0.00 0.1 -0.2 1.0 0.05\n"
        "0.01 0.1 -0.2 1.1 0.05\n"
        "0.02 0.1 -0.2 1.2 0.05\n"
    )
    series = load_mot(path)
    assert series.side == "L"
    assert_allclose(series.q[:, 2], [1.0, 1.1, 1.2], atol=0, err_msg="radians kept")
    assert_allclose(series.q[0], [-0.2, 0.1, 1.0, 0.05], atol=0, err_msg="joint order")


def test_both_arms_need_a_side(tmp_path: Path) -> None:
    t = np.arange(5) * 0.01
    right = JointSeries(t, np.tile([0.1, 0.2, 1.0, -0.1], (5, 1)), side="R")
    path = write_mot(right, tmp_path / "r.mot")
    lines = path.read_text().splitlines()
    header = lines[6] + "\t" + "\t".join(c.replace("_r", "_l") for c in lines[6].split("\t")[1:])
    rows = [line + "\t" + "\t".join(line.split("\t")[1:]) for line in lines[7:]]
    both = tmp_path / "both.mot"
    both.write_text("\n".join([*lines[:6], header, *rows]) + "\n")
    with pytest.raises(InputError, match="both arms"):
        load_mot(both)
    assert load_mot(both, side="L").side == "L"


@pytest.mark.parametrize("in_degrees", [True, False])
def test_write_then_load_round_trip(tmp_path: Path, in_degrees: bool) -> None:
    t = np.arange(30) * 0.01
    q = np.column_stack([0.2 * np.sin(t), 0.4 * t, 1.2 - 0.3 * t, -0.3 * np.cos(t)])
    series = JointSeries(t, q, side="L")
    back = load_mot(write_mot(series, tmp_path / "x.mot", in_degrees=in_degrees))
    assert_allclose(back.q, q, atol=ROUNDTRIP_ATOL, err_msg=f"in_degrees={in_degrees}")
    assert back.side == "L"


def test_missing_in_degrees_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "nodeg.mot"
    path.write_text(MOT_TEXT.replace("inDegrees=yes\n", ""))
    with pytest.raises(InputError, match="inDegrees=yes or inDegrees=no") as err:
        load_mot(path)
    assert err.value.field == "inDegrees"


def test_missing_endheader_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "plain.mot"
    path.write_text(MOT_TEXT.replace("endheader\n", ""))
    with pytest.raises(InputError, match="no 'endheader' line"):
        load_mot(path)


def test_missing_coordinate_lists_found_and_needed(tmp_path: Path) -> None:
    path = tmp_path / "nopro.mot"
    path.write_text(MOT_TEXT.replace("pro_sup_r", "wrist_flex_r"))
    with pytest.raises(InputError, match=r"missing columns \['pro_sup_r'\]") as err:
        load_mot(path, side="R")
    assert "wrist_flex_r" in str(err.value)
