"""The demo drinking-task generator and the bundled demo dataset."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from tests.helpers import REPO
from trajbench.data.datasets import demo_path, load_dataset
from trajbench.data.demo import (
    DEFAULT_SEED,
    DemoModel,
    generate_demo,
    generate_trial,
    minimum_jerk,
    superpose,
    write_demo,
)
from trajbench.derivatives import finite_differences
from trajbench.robot import load_profile

MAX_DEMO_BYTES = 1_500_000


def test_regenerating_with_the_recorded_seed_reproduces_the_committed_files(
    tmp_path: Path,
) -> None:
    committed = REPO / "data" / "demo"
    readme = (committed / "README.md").read_text()
    assert f"--seed {DEFAULT_SEED} --out data/demo" in readme
    written = write_demo(tmp_path, DEFAULT_SEED)
    assert sorted(p.name for p in written) == sorted(p.name for p in committed.iterdir())
    for path in written:
        assert path.read_bytes() == (committed / path.name).read_bytes(), path.name


def test_bundled_demo_is_small_and_loads_as_three_subjects_by_five_trials() -> None:
    total = sum(p.stat().st_size for p in demo_path().iterdir())
    assert total < MAX_DEMO_BYTES
    trials = load_dataset("demo")
    assert len(trials) == 15
    assert sorted({t.subject for t in trials}) == ["DEMO01", "DEMO02", "DEMO03"]
    assert all(sum(t.subject == s for t in trials) == 5 for s in ("DEMO01", "DEMO02", "DEMO03"))
    assert {t.side for t in trials} == {"L", "R"}


def test_same_seed_same_data_other_seed_other_data() -> None:
    a, b, c = generate_demo(7), generate_demo(7), generate_demo(8)
    assert all(np.array_equal(x.q, y.q) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0].q, c[0].q)


def test_demo_resembles_ue_adl_and_fits_the_robot() -> None:
    limits = load_profile().limits
    trials = generate_demo(DEFAULT_SEED)
    durations = [t.duration for t in trials]
    assert min(durations) >= 5.5 and max(durations) <= 7.0
    for t in trials:
        assert np.all(t.q >= limits.q_min) and np.all(t.q <= limits.q_max), t.trial_id
        peak = np.abs(finite_differences(t.q, 0.01).qd).max(axis=0)
        assert np.all(peak < limits.v_max), t.trial_id
        elbow = np.rad2deg(np.ptp(t.q[:, 2]))
        assert 50 < elbow < 95, t.trial_id  # UE-ADL per-trial elbow range: 49.8-93.8 deg
        # flexion rises towards the mouth, as in UE-ADL
        assert t.q[np.argmax(t.q[:, 2]), 1] - t.q[0, 1] > math.radians(5)
    trial_to_trial = np.std([np.rad2deg(t.q[:, 2].max()) for t in trials])
    assert trial_to_trial > 1.0  # trials differ


def test_minimum_jerk_profile_known_answers() -> None:
    u = np.linspace(0, 1, 1001)
    s = minimum_jerk(u)
    assert s[0] == 0 and s[-1] == 1 and s[500] == pytest.approx(0.5)
    v = np.gradient(s, u)
    assert v.max() == pytest.approx(1.875, rel=1e-4)  # peak speed 15/8 D/T at mid-movement
    assert minimum_jerk(np.array([-1.0, 2.0])).tolist() == [0.0, 1.0]


def test_superposed_movements_reach_their_via_postures() -> None:
    t = np.arange(0, 3.0001, 0.01)
    start = np.zeros(4)
    targets = np.array([[10.0, 0, 0, 0], [10.0, 20.0, 0, 0]])
    q = superpose(t, start, targets, np.array([0.0, 1.5]), np.array([1.0, 1.0]))
    assert_allclose(q[100], targets[0], atol=1e-12, err_msg="first via posture at t = 1 s")
    assert_allclose(q[-1], targets[1], atol=1e-12, err_msg="end posture")
    speed = np.gradient(q[:, 0], t)
    assert speed.argmax() == 50  # bell-shaped: peak at mid-movement


def test_tremor_lies_in_the_physiological_band() -> None:
    quiet = DemoModel(noise_sd=0.0, tremor_amplitude=(0.0,) * 4)
    tremor = replace(quiet, tremor_amplitude=(0.5,) * 4)
    postures = {name: np.asarray(p) for name, p in quiet.postures}
    t, q0 = generate_trial(quiet, postures, 1.0, np.random.default_rng(1))
    _, q1 = generate_trial(tremor, postures, 1.0, np.random.default_rng(1))
    residual = q1[:, 2] - q0[:, 2]
    spectrum = np.abs(np.fft.rfft(residual))
    freqs = np.fft.rfftfreq(residual.size, d=t[1] - t[0])
    assert 8.0 <= freqs[spectrum.argmax()] <= 12.0
