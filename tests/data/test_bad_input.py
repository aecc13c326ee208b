"""Every bad input gets one clear InputError naming the file, the field/column and the value."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from trajbench.data.datasets import load_dataset, prepare_trial
from trajbench.data.keypoints import extract_keypoints
from trajbench.data.mot import load_mot
from trajbench.data.table import load_table
from trajbench.data.ue_adl import load_ue_adl_file
from trajbench.errors import InputError
from trajbench.robot import load_profile
from trajbench.types import JointSeries

UE_ADL_HEADER = (
    "Finger Velocity,Shoulder horiz abd-adduction,Shoulder flexion-extension,"
    "elbow flexion-extension,forearm pronation-supination"
)
UE_ADL_ROWS = [
    "1.0,-20.0,-37.0,60.0,-24.0",
    "2.0,-19.5,-36.0,58.0,-22.0",
    "3.0,-19.0,-35.0,56.0,-20.0",
]
TABLE_HEADER = "time,J1 [deg],J2 [deg],J3 [deg],J4 [deg]"
TABLE_ROWS = ["0.00,-20,-37,60,-24", "0.01,-19,-36,58,-22", "0.02,-18,-35,56,-20"]


def _write(path: Path, lines: list[str], end: str = "\n") -> Path:
    path.write_text("\n".join(lines) + end)
    return path


def _ue_adl(tmp_path: Path, rows: list[str], header: str = UE_ADL_HEADER) -> Path:
    return _write(tmp_path / "ADL009DR1angles.csv", [header, *rows])


def _table(tmp_path: Path, rows: list[str], header: str = TABLE_HEADER) -> Path:
    return _write(tmp_path / "trial.csv", [header, *rows])


def test_missing_columns_list_found_and_needed(tmp_path: Path) -> None:
    header = UE_ADL_HEADER.replace(",elbow flexion-extension", "")
    rows = [r.rsplit(",", 2)[0] + "," + r.rsplit(",", 1)[1] for r in UE_ADL_ROWS]
    path = _ue_adl(tmp_path, rows, header)
    with pytest.raises(InputError) as err:
        load_ue_adl_file(path)
    text = str(err.value)
    assert err.value.source == str(path) and err.value.field == "columns"
    assert "missing columns ['elbow flexion-extension']" in text
    assert "found columns ['Finger Velocity', 'Shoulder horiz abd-adduction'" in text


def test_nan_names_row_and_column(tmp_path: Path) -> None:
    rows = [*UE_ADL_ROWS[:2], "3.0,-19.0,nan,56.0,-20.0"]
    with pytest.raises(InputError, match=r"line 4 \(data row 3\)") as err:
        load_ue_adl_file(_ue_adl(tmp_path, rows))
    assert err.value.field == "Shoulder flexion-extension"


def test_empty_cell_counts_as_missing_value(tmp_path: Path) -> None:
    rows = [*TABLE_ROWS[:1], "0.01,-19,,58,-22", TABLE_ROWS[2]]
    with pytest.raises(InputError, match="empty or NaN cell at line 3") as err:
        load_table(_table(tmp_path, rows))
    assert err.value.field == "J2 [deg]"


def test_inf_names_row_and_column(tmp_path: Path) -> None:
    rows = [*TABLE_ROWS[:2], "0.02,-18,-35,inf,-20"]
    with pytest.raises(InputError, match=r"the value inf at line 4") as err:
        load_table(_table(tmp_path, rows))
    assert err.value.field == "J3 [deg]" and err.value.value == math.inf


def test_non_numeric_cell_names_row_column_and_text(tmp_path: Path) -> None:
    rows = [*TABLE_ROWS[:2], "0.02,-18,-35,fifty,-20"]
    with pytest.raises(InputError, match=r"'fifty' at line 4") as err:
        load_table(_table(tmp_path, rows))
    assert err.value.field == "J3 [deg]"


def test_non_monotonic_time(tmp_path: Path) -> None:
    rows = ["0.00,-20,-37,60,-24", "0.02,-19,-36,58,-22", "0.01,-18,-35,56,-20"]
    with pytest.raises(InputError, match=r"decreasing \(non-monotonic\) time 0.01 s at line 4"):
        load_table(_table(tmp_path, rows))


def test_duplicate_time(tmp_path: Path) -> None:
    rows = ["0.00,-20,-37,60,-24", "0.01,-19,-36,58,-22", "0.01,-18,-35,56,-20"]
    with pytest.raises(InputError, match=r"duplicate time 0\.01 s at line 4") as err:
        load_table(_table(tmp_path, rows))
    assert err.value.field == "time"


def test_non_monotonic_time_in_a_mot_file(tmp_path: Path) -> None:
    path = _write(
        tmp_path / "x.mot",
        [
            "inDegrees=yes",
            "endheader",
            "time\tarm_flex_r\tarm_add_r\telbow_flex_r\tpro_sup_r",
            "0.0\t10\t-20\t60\t5",
            "0.1\t11\t-19\t62\t6",
            "0.1\t12\t-18\t64\t7",
        ],
    )
    with pytest.raises(InputError, match=r"duplicate time 0\.1 s at line 6"):
        load_mot(path)


def test_fewer_samples_than_a_recording_needs(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="only 1 data row") as err:
        load_ue_adl_file(_ue_adl(tmp_path, UE_ADL_ROWS[:1]))
    assert err.value.value == 1


def test_fewer_samples_than_keypoints() -> None:
    series = JointSeries(np.arange(10) * 0.01, np.zeros((10, 4)), source="short.csv")
    with pytest.raises(
        InputError, match="20 keypoints requested but the recording has only 10"
    ) as e:
        extract_keypoints(series, 20)
    assert (e.value.source, e.value.field, e.value.value) == ("short.csv", "keypoints", 20)


def test_fewer_than_two_keypoints() -> None:
    series = JointSeries(np.arange(10) * 0.01, np.zeros((10, 4)), source="short.csv")
    with pytest.raises(InputError, match="integer >= 2, got 1"):
        extract_keypoints(series, 1)


def test_angles_outside_the_range_of_motion(tmp_path: Path) -> None:
    rows = [*UE_ADL_ROWS[:2], "3.0,-19.0,-35.0,150.0,-20.0"]  # elbow 150 > 145 deg
    series = load_ue_adl_file(_ue_adl(tmp_path, rows))
    with pytest.raises(InputError, match=r"150\.0 deg.*above the upper bound") as err:
        prepare_trial(series, load_profile().limits, k=3)
    assert err.value.source == series.source and err.value.joint == "elbow_flex"


def test_radians_declared_but_values_look_like_degrees(tmp_path: Path) -> None:
    path = _table(tmp_path, TABLE_ROWS, TABLE_HEADER.replace("[deg]", "[rad]"))
    with pytest.raises(InputError, match="declared radians but reaches 20, beyond 2π") as err:
        load_table(path)
    assert (err.value.field, err.value.joint) == ("J1 [rad]", "shoulder_hadd")


def test_degrees_declared_but_values_look_like_radians(tmp_path: Path) -> None:
    rows = [
        "1.0,-0.35,-0.65,1.05,-0.42",
        "2.0,-0.34,-0.63,1.01,-0.38",
        "3.0,-0.33,-0.61,0.98,-0.35",
    ]
    with pytest.raises(InputError, match="declared degrees but every degree column") as err:
        load_ue_adl_file(_ue_adl(tmp_path, rows))  # UE-ADL files are in degrees
    assert err.value.field == "elbow flexion-extension"


def test_empty_file(tmp_path: Path) -> None:
    path = tmp_path / "ADL009DR1angles.csv"
    path.write_text("")
    with pytest.raises(InputError, match="empty file") as err:
        load_ue_adl_file(path)
    assert err.value.source == str(path)


def test_header_without_data_rows(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no data rows after the header on line 1"):
        load_table(_table(tmp_path, []))


def test_truncated_last_line(tmp_path: Path) -> None:
    rows = [*UE_ADL_ROWS[:2], "3.0,-19.0,-35"]  # cut off mid-line, no newline
    path = _write(tmp_path / "ADL009DR1angles.csv", [UE_ADL_HEADER, *rows], end="")
    with pytest.raises(InputError, match="truncated file: the last line 4 has 3 of the header's 5"):
        load_ue_adl_file(path)


def test_malformed_middle_line(tmp_path: Path) -> None:
    rows = [UE_ADL_ROWS[0], "2.0,-19.5,-36.0,58.0,-22.0,7.0", UE_ADL_ROWS[2]]
    with pytest.raises(InputError, match="line 3 has 6 fields but the header has 5"):
        load_ue_adl_file(_ue_adl(tmp_path, rows))


def test_unknown_file_type(tmp_path: Path) -> None:
    path = tmp_path / "trial.json"
    path.write_text("{}")
    with pytest.raises(InputError, match=r"unknown file type '\.json'") as err:
        load_dataset(str(path))
    assert (err.value.source, err.value.field) == (str(path), "file type")


def test_unknown_dataset_spec() -> None:
    with pytest.raises(InputError, match="unknown dataset 'no-such-thing'"):
        load_dataset("no-such-thing")


def test_no_trial_matches_the_filters() -> None:
    with pytest.raises(InputError, match=r"no trials match.*subjects \['DEMO01', 'DEMO02'"):
        load_dataset("demo", subjects=["ADL001"])


def test_bad_side_option() -> None:
    with pytest.raises(InputError, match="side must be 'L' or 'R', got 'X'"):
        load_dataset("demo", side="X")
