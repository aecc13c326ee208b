"""Markers on the shared data: every UE-ADL raw trial (8 subjects, both arms) against its
published angles, the quality report and refusals on real files, the pyomeca C3D and TRC, a
truncated C3D, the CLI and the ``markers:`` dataset spec.

The agreement targets are those of the convention (``docs/markers.md``): r >= 0.95 on every
joint and an RMS difference <= 5 deg with the marker set's constant offsets (zero), on each of
the 16 trials, with the arm found from the motion.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from numpy.testing import assert_allclose

from trajbench.cli import main
from trajbench.data.datasets import load_dataset
from trajbench.data.markers import angles_from_files, read_markers
from trajbench.data.markers.agreement import (
    TARGET_MAX_RMS_DEG,
    TARGET_MIN_R,
    compare_with_published,
)
from trajbench.data.table import load_table
from trajbench.errors import InputError

ezc3d = pytest.importorskip("ezc3d")

SUBJECTS = [f"ADL{n:03d}" for n in range(1, 9)]
ONSET_TOL_FRAMES = 6  # cross-correlation lag vs the 3 % finger-speed onset
SAVED_TOL_DEG = 1e-6  # angles written to CSV and read back
RESTING_SD_DEG = 2.0  # the arm that stays on the table barely moves
SHIFT_DEG = 10.0  # a published column shifted by this must warn
PUBLISHED_ELBOW = "elbow flexion-extension"


def trial_files(root: Path, subject: str, side: str) -> tuple[Path, Path, Path]:
    folder = root / "ue_adl" / subject
    return (
        folder / f"{subject}D{side}1.csv",
        folder / f"{subject}_static.csv",
        folder / f"{subject}D{side}1angles.csv",
    )


def run_cli(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, list(args), catch_exceptions=False)
    return result.exit_code, result.stdout, result.stderr


@pytest.mark.parametrize("side", ["R", "L"])
@pytest.mark.parametrize("subject", SUBJECTS)
def test_every_raw_trial_meets_the_agreement_targets(
    shared_data: Path, subject: str, side: str
) -> None:
    markers, static, published = trial_files(shared_data, subject, side)
    result = angles_from_files(markers, "ue_adl", static)  # the arm is found from the motion
    assert result.series.side == side, result.notes
    assert result.series.subject == subject and result.series.trial == f"D{side}1"
    assert not result.warnings, result.warnings
    cmp = compare_with_published(result, published)
    assert cmp.aligned_by == "finger speed"
    assert cmp.onset is not None and abs(cmp.lag - cmp.onset) <= ONSET_TOL_FRAMES
    for a in cmp.joints:
        assert a.r >= TARGET_MIN_R, f"{subject}{side} {a.joint}: r {a.r:.3f}"
        assert a.rms_deg <= TARGET_MAX_RMS_DEG, f"{subject}{side} {a.joint}: RMS {a.rms_deg:.2f}"
    assert not cmp.warnings


def test_resting_arm_stays_near_the_static_posture(shared_data: Path) -> None:
    """ADL001's left hand rests on the table while the right arm drinks."""
    markers, static, _ = trial_files(shared_data, "ADL001", "R")
    left = angles_from_files(markers, "ue_adl", static, side="L")
    spread = np.rad2deg(left.series.q.std(axis=0))
    assert (spread < RESTING_SD_DEG).all(), f"left-arm angle SDs {spread} deg"
    assert any("R fingertip is the one that moves" in w for w in left.warnings), left.warnings


def test_other_arm_in_the_comparison_is_refused(shared_data: Path) -> None:
    markers, static, _ = trial_files(shared_data, "ADL002", "L")
    _, _, right_published = trial_files(shared_data, "ADL002", "R")
    result = angles_from_files(markers, "ue_adl", static)
    with pytest.raises(InputError, match=r"ADL002DR1angles\.csv, field side: .* R arm"):
        compare_with_published(result, right_published)


def test_pyomeca_c3d_matches_header_and_trc(shared_data: Path) -> None:
    path = shared_data / "c3d" / "markers_analogs.c3d"
    data = read_markers(path)
    header = ezc3d.c3d(str(path))["header"]["points"]
    assert data.n_frames == header["last_frame"] - header["first_frame"] + 1 == 580
    assert data.rate == header["frame_rate"] == 100.0
    assert len(data.labels) == header["size"] == 51
    assert any("analog channels ignored" in n for n in data.notes)
    trc = read_markers(shared_data / "c3d" / "markers.trc")
    assert trc.rate == data.rate
    # the TRC writes the subject's markers without the "Daphnee:" prefix and "boite:" as "boite_"
    c3d_names = {label.replace("Daphnee:", "").replace(":", "_") for label in data.labels}
    assert set(trc.labels) == c3d_names, "the same 51 markers"
    assert trc.n_frames == 93 and "NumFrames is 652" in trc.notes[0]
    finite = np.isfinite(data.xyz)
    assert np.nanmax(np.abs(data.xyz[finite])) < 5.0, "positions in metres (mm converted)"


def test_truncated_c3d_is_an_error(shared_data: Path, tmp_path: Path) -> None:
    whole = (shared_data / "c3d" / "markers_analogs.c3d").read_bytes()
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(whole[: len(whole) // 2])
    with pytest.raises(InputError, match=r"cut\.c3d.*truncated C3D.*580 frames"):
        read_markers(cut)
    stub = tmp_path / "stub.c3d"
    stub.write_bytes(whole[:300])
    with pytest.raises(InputError, match=r"stub\.c3d"):
        read_markers(stub)


def test_static_trial_lacking_a_landmark(shared_data: Path, tmp_path: Path) -> None:
    markers, static, _ = trial_files(shared_data, "ADL001", "R")
    broken = tmp_path / "static.csv"
    text = static.read_text(encoding="utf-8-sig")
    broken.write_text(text.replace("ADL001:RLEP", "ADL001:RLEPX"), encoding="utf-8")
    with pytest.raises(InputError, match=r"static\.csv, field RLEP: marker 'RLEP' is not"):
        angles_from_files(markers, "ue_adl", broken)


def swapped_labels(markers: Path, folder: Path, a: str, b: str) -> Path:
    """A copy of a raw trial with the labels of markers ``a`` and ``b`` exchanged."""
    lines = markers.read_text(encoding="utf-8-sig").splitlines(keepends=True)
    subject = markers.stem[:6]
    lines[2] = (
        lines[2]
        .replace(f"{subject}:{a},", "@@,")
        .replace(f"{subject}:{b},", f"{subject}:{a},")
        .replace("@@,", f"{subject}:{b},")
    )
    out = folder / markers.name
    out.write_text("".join(lines), encoding="utf-8")
    return out


def test_cli_angles_report_agreement_and_table(shared_data: Path, tmp_path: Path) -> None:
    markers, static, published = trial_files(shared_data, "ADL004", "L")
    out = tmp_path / "angles.csv"
    code, stdout, stderr = run_cli(
        "data", "angles", str(markers), "--markerset", "ue_adl", "--static", str(static),
        "--out", str(out), "--compare", str(published),
    )  # fmt: skip
    assert code == 0, stderr
    assert "arm L, the moving one" in stdout and "aligned by finger speed" in stdout
    assert "forearm length" in stdout and "humerus cluster: largest marker residual" in stdout
    assert not stderr, "a good trial gives no warning"
    table = load_table(out)
    result = angles_from_files(markers, "ue_adl", static)
    assert_allclose(table.q, result.series.q, atol=np.deg2rad(SAVED_TOL_DEG), err_msg="CSV")
    missing = tmp_path / "x.csv"
    code, _, stderr = run_cli("data", "angles", str(markers), "--markerset", "ue_adl",
                              "--out", str(missing))  # fmt: skip
    assert code == 2 and "field static" in stderr and not missing.exists()


def test_cli_warns_below_the_agreement_targets(shared_data: Path, tmp_path: Path) -> None:
    markers, static, published = trial_files(shared_data, "ADL004", "L")
    table = pd.read_csv(published)
    table[PUBLISHED_ELBOW] += SHIFT_DEG
    shifted = tmp_path / published.name
    table.to_csv(shifted, index=False)
    code, _, stderr = run_cli(
        "data", "angles", str(markers), "--markerset", "ue_adl", "--static", str(static),
        "--out", str(tmp_path / "a.csv"), "--compare", str(shifted),
    )  # fmt: skip
    assert code == 0
    (line,) = stderr.splitlines()
    assert line.startswith("warning: ") and "elbow_flex agrees with ADL004DL1angles.csv" in line
    rms = float(re.search(r"RMS (\d+\.\d) deg", line)[1])
    assert rms > TARGET_MAX_RMS_DEG


@pytest.mark.parametrize(
    "a,b,expected",
    [
        ("RLAR1", "RLAR3", "the forearm cluster fits its static shape only with them exchanged"),
        ("RSHO2", "RSHO4", "the scapula cluster is turned"),  # diagonal: the shape still fits
    ],
)
def test_cli_refuses_swapped_markers(
    shared_data: Path, tmp_path: Path, a: str, b: str, expected: str
) -> None:
    markers, static, _ = trial_files(shared_data, "ADL001", "R")
    swapped = swapped_labels(markers, tmp_path, a, b)
    out = tmp_path / "angles.csv"
    code, _, stderr = run_cli("data", "angles", str(swapped), "--markerset", "ue_adl",
                              "--static", str(static), "--out", str(out))  # fmt: skip
    assert code == 2 and not out.exists()
    assert f"field {a}: " in stderr and expected in stderr, stderr
    assert f"markers '{a}' and '{b}' look swapped at frame 1" in stderr, stderr
    results = tmp_path / "res"
    code, _, stderr = run_cli("run", "--planners", "quintic", "--dataset",
                              f"markers:{swapped},static={static}", "--out", str(results),
                              "--no-progress", "--no-report")  # fmt: skip
    assert code == 2 and f"field {a}: " in stderr and not results.exists()


def test_run_on_a_marker_trial_reports_quality_and_agreement(
    shared_data: Path, tmp_path: Path
) -> None:
    markers, static, published = trial_files(shared_data, "ADL006", "R")
    spec = f"markers:{markers},static={static},compare={published},trim=3"
    code, stdout, stderr = run_cli("run", "--planners", "quintic", "--dataset", spec,
                                   "--out", str(tmp_path / "res"), "--no-progress",
                                   "--no-report")  # fmt: skip
    assert code == 0, stderr
    assert "upper arm length" in stderr and "aligned by finger speed" in stderr
    assert "trimmed to frames" in stderr and "warning" not in stderr
    assert "quintic" in stdout


def test_markers_dataset_spec(shared_data: Path, tmp_path: Path) -> None:
    markers, static, published = trial_files(shared_data, "ADL001", "R")
    trial = tmp_path / markers.name
    shutil.copy(markers, trial)  # a temporary copy, beside no static trial
    (series,) = load_dataset(f"markers:{trial},static={static},trim=3")
    assert (series.subject, series.trial, series.side) == ("ADL001", "DR1", "R")
    n_published = len(pd.read_csv(published))
    assert abs(len(series.t) - n_published) <= ONSET_TOL_FRAMES, "trimmed near the published"
    with pytest.raises(InputError, match="field static"):
        load_dataset(f"markers:{trial}")
