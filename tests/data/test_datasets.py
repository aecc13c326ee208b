"""Dataset specs and trial preparation (mirror, fit, keypoints)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from trajbench.data import datasets
from trajbench.data.datasets import load_dataset, prepare_trial, register_prefix
from trajbench.data.mot import write_mot
from trajbench.data.table import write_table
from trajbench.errors import InputError
from trajbench.robot import load_profile
from trajbench.types import JointSeries

LIMITS = load_profile().limits


def _series(side: str = "R", trial: str = "t1") -> JointSeries:
    t = np.arange(100) * 0.01
    q = np.column_stack([-0.3 + 0.1 * t, -0.6 + 0.3 * t, 1.0 + 0.5 * t, -0.2 * t])
    return JointSeries(t, q, side=side, trial=trial, subject="P1")


def test_demo_spec() -> None:
    trials = load_dataset("demo", subjects="DEMO03")
    assert [t.trial_id for t in trials] == [f"DEMO03/DL{k}" for k in range(1, 6)]
    assert len(load_dataset("demo", side="R")) == 10


@pytest.mark.shared
def test_ue_adl_spec_and_auto_detected_paths(shared_data: Path) -> None:
    root = shared_data / "ue_adl"
    assert len(load_dataset(f"ue-adl:{root}")) == 81
    assert len(load_dataset(str(root), subjects=["ADL004"], side="L")) == 5
    one = load_dataset(str(root / "ADL001" / "ADL001DR2angles.csv"))
    assert [t.trial_id for t in one] == ["ADL001/DR2"]


def test_tables_and_mot_files_are_auto_detected(tmp_path: Path) -> None:
    write_table(_series(trial="a"), tmp_path / "a.csv")
    write_table(_series(trial="b"), tmp_path / "b.xlsx")
    write_mot(_series(trial="c"), tmp_path / "c.mot")
    (tmp_path / "notes.txt").write_text("ignored in a folder")
    trials = load_dataset(str(tmp_path))
    assert [t.trial for t in trials] == ["a", "b", "c"]
    for t in trials:
        assert_allclose(t.q, _series().q, atol=1e-9, err_msg=t.trial)
    assert load_dataset(str(tmp_path / "c.mot"))[0].trial == "c"


def test_registered_prefix_is_an_extension_point(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(datasets, "_PREFIXES", dict(datasets._PREFIXES))
    calls = []

    def loader(arg, *, subjects, side, profile):
        calls.append((arg, side))
        return [_series(trial=arg)]

    register_prefix("synthetic", loader)
    assert load_dataset("synthetic:xyz", side="R")[0].trial == "xyz"
    assert calls == [("xyz", "R")]


def test_a_misspelt_prefix_gets_the_nearest() -> None:
    with pytest.raises(InputError, match="did you mean 'ue-adl'"):
        load_dataset("ue-adll:somewhere")


def test_dataset_kinds_are_listed_like_planners() -> None:
    prefixes = [k.prefix for k in datasets.dataset_kinds()]
    assert prefixes[0] == "ue-adl" and "markers" in prefixes
    assert {"ue-adl/drinking/v1", "ue-adl/comb-hair/v1", "ue-adl/reach-forward/v1",
            "ue-adl/reach-across/v1"} <= set(prefixes)  # fmt: skip


def test_prefix_entry_point_whose_module_is_missing(monkeypatch: pytest.MonkeyPatch) -> None:
    """How ``markers:...`` behaves until trajbench.data.markers (issue 9) exists."""
    monkeypatch.setattr(datasets, "_PREFIXES", dict(datasets._PREFIXES))
    assert "markers" in datasets._PREFIXES
    register_prefix("ghost", "trajbench.data.no_such_module:load")
    with pytest.raises(InputError, match=r"needs the module 'trajbench\.data\.no_such_module'"):
        load_dataset("ghost:x")


def test_prepare_trial_mirrors_fits_and_extracts() -> None:
    series = _series(side="L")
    prepared = prepare_trial(series, LIMITS, k=10)
    assert prepared.trial_id == "P1/t1"
    assert prepared.recorded is series
    assert prepared.affected.side == "R" and prepared.affected.frame == "anatomical"
    assert_array_equal(prepared.affected.q, series.q)  # anatomical mirror keeps the angles
    assert prepared.keypoints.count == 10
    assert_array_equal(prepared.keypoints.q[[0, -1]], series.q[[0, -1]])
    assert prepared.fit.mode == "reject" and prepared.fit.clamped == ()


def test_prepare_trial_without_mirroring_and_with_a_speed_scale() -> None:
    series = _series(side="R")
    prepared = prepare_trial(series, LIMITS, mirror_to_affected=False, speed_scale=0.8)
    assert prepared.affected.side == "R"
    assert prepared.keypoints.duration == pytest.approx(series.duration / 0.8)
    assert prepared.fit.speed_scale == 0.8


def test_prepare_trial_clamps_on_request() -> None:
    t = np.arange(50) * 0.01
    q = np.column_stack([np.zeros_like(t), np.zeros_like(t), np.linspace(2.0, 2.7, 50), 0 * t])
    series = JointSeries(t, q, source="hi.csv", trial="hi")  # elbow up to 155 deg
    with pytest.raises(InputError, match="above the upper bound"):
        prepare_trial(series, LIMITS)
    prepared = prepare_trial(series, LIMITS, fit="clamp")
    assert prepared.keypoints.q[:, 2].max() == LIMITS.q_max[2]
    assert prepared.fit.clamped[0].joint == "elbow_flex"
