"""The marker pipeline on every UE-ADL task (drinking, comb hair, reaching forward, reaching
across): one raw first trial of each task against its published angles, the published file's
task and trial checked by name, a published file of another motion, an occluded comb-hair
trial refused, and (slow) the agreement table of all 64 first trials as ``docs/markers.md``
states it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from trajbench.cli import main
from trajbench.data.adl import TASKS
from trajbench.data.markers import angles_from_files, read_markers
from trajbench.data.markers.agreement import (
    SPEED_MIN_R,
    TARGET_MAX_RMS_DEG,
    TARGET_MIN_R,
    compare_with_published,
)
from trajbench.data.markers.tasks import TaskTrial, run_trial, task_table, task_trials
from trajbench.errors import InputError

pytestmark = pytest.mark.shared

ONSET_TOL_FRAMES = 10  # lag vs the 3 % finger-speed onset (<= 9 on 63 of the 64; not ADL004CR1)
LONG_GAP = 30  # frames blanked: longer than the 10-frame filling rule
SHORT_GAP = 8  # frames blanked: within it


def ue_adl(shared_data: Path) -> Path:
    return shared_data / "ue_adl"


def one_trial(shared_data: Path, letter: str, subject: str = "ADL001", side: str = "R"):
    (trial,) = [
        t
        for t in task_trials(ue_adl(shared_data))
        if t.task.letter == letter and t.subject == subject and t.side == side
    ]
    return trial


def run_cli(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, list(args), catch_exceptions=False)
    return result.exit_code, result.stdout, result.stderr


@pytest.mark.parametrize("letter", ["D", "C", "F", "A"])
def test_one_first_trial_of_each_task_meets_the_targets(shared_data: Path, letter: str) -> None:
    trial = one_trial(shared_data, letter)
    outcome = run_trial(trial)
    cmp = outcome.comparison
    assert outcome.refused is None and cmp is not None
    assert outcome.side_found == "R" and cmp.task == trial.task.id
    assert cmp.speed_r is not None and cmp.speed_r >= SPEED_MIN_R and cmp.speed_follows
    assert cmp.onset is not None and abs(cmp.lag - cmp.onset) <= ONSET_TOL_FRAMES
    for a in cmp.joints:
        assert a.r >= TARGET_MIN_R and a.rms_deg <= TARGET_MAX_RMS_DEG, (trial.name, a)
    assert not cmp.warnings and outcome.meets_targets


def test_published_file_of_another_task_or_trial_is_refused(
    shared_data: Path, tmp_path: Path
) -> None:
    comb = one_trial(shared_data, "C")
    drinking = one_trial(shared_data, "D")
    result = angles_from_files(comb.raw, "ue_adl", comb.static)
    with pytest.raises(InputError, match=r"ADL001DR1angles\.csv, field task: .*of drinking.*"
                                         r"CR1 of comb-hair"):  # fmt: skip
        compare_with_published(result, drinking.published)
    second = comb.published.with_name("ADL001CR2angles.csv")
    with pytest.raises(InputError, match=r"ADL001CR2angles\.csv, field trial: .*trial 2"):
        compare_with_published(result, second)
    out = tmp_path / "a.csv"
    code, _, stderr = run_cli("data", "angles", str(comb.raw), "--markerset", "ue_adl",
                              "--static", str(comb.static), "--out", str(out),
                              "--compare", str(drinking.published))  # fmt: skip
    assert code == 2 and len(stderr.strip().splitlines()) == 1 and "field task" in stderr
    assert not out.exists()


def test_published_file_of_the_resting_arm_is_told(shared_data: Path) -> None:
    """ADL004CR1angles.csv holds the angles of the left hand resting on the table."""
    trial = one_trial(shared_data, "C", "ADL004", "R")
    outcome = run_trial(trial)
    cmp = outcome.comparison
    assert cmp is not None and outcome.side_found == "R" and not cmp.speed_follows
    assert cmp.warnings[0].startswith("the Finger Velocity of ADL004CR1angles.csv does not")
    assert not outcome.meets_targets
    other = outcome.other_arm
    assert other is not None and other.meets_targets, "the left arm is what the file holds"


def blanked(raw: Path, folder: Path, marker: str, first: int, last: int) -> Path:
    """A copy of a Vicon CSV with ``marker`` unseen (empty cells) in frames first..last."""
    lines = raw.read_text(encoding="utf-8-sig").splitlines(keepends=True)
    names = lines[2].rstrip("\r\n").split(",")
    col = names.index(f"{raw.stem[:6]}:{marker}")
    for i in range(5, len(lines)):
        cells = lines[i].rstrip("\r\n").split(",")
        if len(cells) > col + 2 and cells[0].isdigit() and first <= int(cells[0]) <= last:
            cells[col : col + 3] = ["", "", ""]
            lines[i] = ",".join(cells) + "\n"
    out = folder / raw.name
    out.write_text("".join(lines), encoding="utf-8")
    return out


def overhead_frame(trial: TaskTrial) -> int:
    """The file's frame number at which the fingertip is highest (over the head)."""
    data = read_markers(trial.raw)
    z = data.marker(f"{trial.side}FTP")[:, 2]
    return data.first_frame + int(np.nanargmax(z))


def test_comb_hair_occluded_overhead_is_refused(shared_data: Path, tmp_path: Path) -> None:
    trial = one_trial(shared_data, "C")
    top = overhead_frame(trial)
    first, last = top - LONG_GAP // 2, top - LONG_GAP // 2 + LONG_GAP - 1
    occluded = blanked(trial.raw, tmp_path, "RUAR2", first, last)
    out = tmp_path / "a.csv"
    code, _, stderr = run_cli("data", "angles", str(occluded), "--markerset", "ue_adl",
                              "--static", str(trial.static), "--out", str(out))  # fmt: skip
    assert code == 2 and not out.exists()
    (line,) = stderr.strip().splitlines()
    assert "field RUAR2" in line and f"frames {first}-{last} (longer than 10 frames)" in line
    # a gap the rule fills leaves the trial within the targets
    (tmp_path / "short").mkdir()
    short = blanked(trial.raw, tmp_path / "short", "RUAR2", top, top + SHORT_GAP - 1)
    outcome = run_trial(TaskTrial(trial.subject, trial.task, "R", short, trial.static,
                                  trial.published))  # fmt: skip
    assert outcome.meets_targets and outcome.comparison is not None
    filled = [g for g in read_gaps(short, trial.static) if g.filled]
    assert [(g.marker, g.length) for g in filled] == [("RUAR2", SHORT_GAP)]


def read_gaps(raw: Path, static: Path):
    return angles_from_files(raw, "ue_adl", static).gaps.gaps


# The table docs/markers.md states ("Every task"): trials meeting both targets on all four
# joints per task, and per task and joint those with r >= 0.95 and with RMS <= 5 deg.
DOCUMENTED_MET = {"D": 16, "C": 15, "F": 10, "A": 15}
DOCUMENTED_JOINTS = {  # task letter -> per joint J1..J4 (r ok, RMS ok)
    "D": [(16, 16)] * 4,
    "C": [(15, 15)] * 4,
    "F": [(16, 16), (16, 16), (16, 16), (10, 16)],
    "A": [(16, 16), (16, 16), (16, 16), (15, 16)],
}


@pytest.mark.slow
def test_every_task_first_trial_table(shared_data: Path) -> None:
    trials = task_trials(ue_adl(shared_data))
    assert len(trials) == 64 and {t.task.id for t in trials} == set(TASKS)
    outcomes = [run_trial(t) for t in trials]
    assert not [o.refused for o in outcomes if o.refused is not None], "no trial is refused"
    met = {
        t.letter: sum(o.meets_targets for o in outcomes if o.trial.task == t)
        for t in TASKS.values()
    }
    assert met == DOCUMENTED_MET
    rows = task_table(outcomes)
    got = {
        t.letter: [(r.passing_r, r.passing_rms) for r in rows if r.task == t]
        for t in TASKS.values()
    }
    assert got == DOCUMENTED_JOINTS
    for o in outcomes:  # every miss but the resting-arm file is J4's r with RMS met
        cmp = o.comparison
        assert cmp is not None and o.side_found == o.trial.side
        if o.meets_targets or not cmp.speed_follows:
            continue
        missed = [a.joint for a in cmp.joints if not a.meets_targets]
        assert missed == ["forearm_pronation"], (o.trial.name, missed)
    resting = [o.trial.name for o in outcomes if o.comparison and not o.comparison.speed_follows]
    assert resting == ["ADL004CR1"]
