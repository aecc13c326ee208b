"""Marker readers, gaps, filter, rigid fit, the joint-angle convention and the quality checks
on synthetic data (known answers).

The synthetic right arm is built from known joint angles with the bundled UE-ADL marker set's
names: an acromion cluster that turns a little about a point of the trunk, and upper-arm and
forearm clusters that turn about the glenohumeral and elbow centres. The segment rotations are
composed from rotations about the convention's physical axes (vertical, lateral and forward in
the static posture; the epicondylar axis and the forward axis at the elbow), so the test checks
the decomposition against its definition. The static trial is the posture with every joint at
zero and carries the anatomical landmarks, which the dynamic trial lacks.
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from trajbench.data.markers import (
    MarkerTrajectories,
    compute_angles,
    fill_gaps,
    load_markerset,
    read_markers,
)
from trajbench.data.markers.calibration import rigid_fit
from trajbench.data.markers.filtering import butterworth_lowpass
from trajbench.data.markers.gaps import require_complete
from trajbench.data.markers.pipeline import path_length
from trajbench.data.markers.quality import (
    FILLED_WARN_FRACTION,
    MARKER_RESIDUAL_MAX,
    SCAPULA_TURN_MAX_DEG,
    SEGMENT_DRIFT_MAX,
    SEGMENT_DRIFT_WARN,
    STATIC_SPREAD_WARN_DEG,
)
from trajbench.data.markers.spec import parse_markers_spec
from trajbench.errors import InputError

RATE = 100.0
N_FRAMES = 300
N_STATIC = 20
ANGLE_TOL_DEG = 0.05  # filtered rigid motion at 0.5 Hz: angles within 0.05 deg of the truth
FIT_TOL = 1e-9  # rigid fit of exact data [m] / [-]
SPLINE_TOL = 1e-4  # cubic-spline fill of a 0.5 Hz sine over 5 frames [m]
MIRROR_TOL_DEG = 1e-9  # a mirrored left arm reads the right arm's angles
SIGN_STEP_DEG = 30.0  # one joint moved from the static posture in the sign tests
SIGN_MOVE_M = 0.01  # it moves the named point by at least this much [m]

LATERAL, FORWARD, VERTICAL = np.eye(3)  # UE-ADL lab: X right, Y forward, Z up
TRUNK = np.array([0.02, 0.0, 0.40])  # the acromion cluster turns about this point [m]
GH = np.array([0.18, 0.0, 0.42])  # glenohumeral centre in the static posture [m]
HUMERUS_DIR = np.array([0.0, np.cos(np.radians(25)), -np.sin(np.radians(25))])
ELBOW = GH + 0.28 * HUMERUS_DIR
FOREARM_DIR = np.array([0.0, np.cos(np.radians(10)), np.sin(np.radians(10))])
WRIST = ELBOW + 0.25 * FOREARM_DIR
_tilted = np.array([0.8, 0.0, 0.6])  # epicondylar axis tilted as with the thumb up
FLEXION_AXIS = _tilted - (_tilted @ HUMERUS_DIR) * HUMERUS_DIR
FLEXION_AXIS /= np.linalg.norm(FLEXION_AXIS)
FLOATING_AXIS = np.cross(FLEXION_AXIS, FORWARD) / np.linalg.norm(np.cross(FLEXION_AXIS, FORWARD))

SCAPULA_POINTS = {  # static posture, lab [m]
    "RSHO1": (0.15, -0.03, 0.46),
    "RSHO2": (0.21, -0.04, 0.47),
    "RSHO3": (0.22, 0.02, 0.46),
    "RSHO4": (0.16, 0.03, 0.48),
    "RGTH": tuple(GH + 0.025 * FLEXION_AXIS),  # the marker set puts GH 25 mm medial of GT
}
HUMERUS_POINTS = {
    "RUAR1": tuple(GH + 0.10 * HUMERUS_DIR + (0.04, 0.0, 0.03)),
    "RUAR2": tuple(GH + 0.15 * HUMERUS_DIR + (0.06, 0.02, 0.0)),
    "RUAR3": tuple(GH + 0.20 * HUMERUS_DIR + (0.045, -0.03, 0.02)),
    "RUAR4": tuple(GH + 0.13 * HUMERUS_DIR + (0.065, 0.0, -0.03)),
    "RLEP": tuple(ELBOW + 0.03 * FLEXION_AXIS),
    "RMEP": tuple(ELBOW - 0.03 * FLEXION_AXIS),
}
FOREARM_POINTS = {
    "RLAR1": tuple(ELBOW + 0.08 * FOREARM_DIR + (0.03, 0.0, 0.03)),
    "RLAR2": tuple(ELBOW + 0.12 * FOREARM_DIR + (0.045, 0.02, -0.01)),
    "RLAR3": tuple(ELBOW + 0.18 * FOREARM_DIR + (0.035, -0.02, 0.03)),
    "RLAR4": tuple(ELBOW + 0.15 * FOREARM_DIR + (0.05, 0.0, -0.03)),
    "RSPR": tuple(WRIST + 0.025 * VERTICAL),  # radial styloid above the ulnar: thumb up
    "RSPU": tuple(WRIST - 0.025 * VERTICAL),
    "RFTP": tuple(WRIST + 0.18 * FOREARM_DIR),
}
RESTING_POINTS = {  # the other arm's markers the marker set reads: they stay put
    "LSHO1": (-0.15, -0.03, 0.46),
    "LFTP": (-0.2, 0.3, 0.1),
}
LANDMARKS = ("RGTH", "RLEP", "RMEP", "RSPR", "RSPU")


def truth_angles(t: np.ndarray) -> dict[str, np.ndarray]:
    """Known joint motions [deg], each shape (N,): scapula, shoulder (J1, J2, axial), elbow."""
    w = 2 * np.pi * 0.5
    return {
        "scap": 4 * np.sin(w * t + 0.2),
        "j1": 20 * np.sin(w * t),
        "j2": -30 + 25 * np.sin(w * t + 0.5),
        "axial": -10 + 5 * np.sin(w * t + 1.0),
        "j3": 40 + 40 * np.sin(w * t + 0.3),
        "carry": 3 + 0 * t,
        "j4": -20 + 25 * np.sin(w * t + 0.9),
    }


def _turn(axis: np.ndarray, deg: np.ndarray) -> Rotation:
    return Rotation.from_rotvec(np.radians(deg)[:, None] * axis[None, :])


def arm_points(ang: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Lab positions [m], each shape (N, 3), of every marker and landmark for known angles."""
    scap = _turn(VERTICAL, ang["scap"]) * _turn(FORWARD, 0.5 * ang["scap"])
    hum = (
        scap * _turn(VERTICAL, ang["j1"]) * _turn(LATERAL, ang["j2"]) * _turn(FORWARD, ang["axial"])
    )
    fore = hum * _turn(FLEXION_AXIS, ang["j3"]) * _turn(FLOATING_AXIS, ang["carry"])
    fore = fore * _turn(FORWARD, ang["j4"])
    gh = TRUNK + scap.apply(GH - TRUNK)
    elbow = gh + hum.apply(ELBOW - GH)
    out = {k: TRUNK + scap.apply(np.array(p) - TRUNK) for k, p in SCAPULA_POINTS.items()}
    out |= {k: gh + hum.apply(np.array(p) - GH) for k, p in HUMERUS_POINTS.items()}
    out |= {k: elbow + fore.apply(np.array(p) - ELBOW) for k, p in FOREARM_POINTS.items()}
    n = len(ang["j1"])
    for name, p in RESTING_POINTS.items():
        out[name] = np.tile(p, (n, 1))
    return out


def as_trajectories(points: dict[str, np.ndarray], source: str) -> MarkerTrajectories:
    labels = tuple(points)
    return MarkerTrajectories(labels, np.stack([points[k] for k in labels], 1), RATE, source)


def static_trial(n: int = N_STATIC) -> MarkerTrajectories:
    """Every joint at zero: the static posture, with the landmarks."""
    zero = {k: np.zeros(n) for k in truth_angles(np.zeros(1))}
    return as_trajectories(arm_points(zero), "static.csv")


@pytest.fixture(scope="module")
def synthetic() -> tuple[MarkerTrajectories, MarkerTrajectories, dict[str, np.ndarray]]:
    """(dynamic without landmarks, static with them, true angles [deg])."""
    t = np.arange(N_FRAMES) / RATE
    ang = truth_angles(t)
    pts = arm_points(ang)
    dynamic = as_trajectories({k: v for k, v in pts.items() if k not in LANDMARKS}, "dyn.csv")
    return dynamic, static_trial(), ang


def mirrored(data: MarkerTrajectories) -> MarkerTrajectories:
    """The recording mirrored to the other arm: x -> -x, R <-> L in the labels."""
    swap = {"R": "L", "L": "R"}
    labels = tuple(swap[n[0]] + n[1:] if n[0] in swap else n for n in data.labels)
    return MarkerTrajectories(labels, data.xyz * np.array([-1.0, 1.0, 1.0]), RATE, data.source)


def with_xyz(data: MarkerTrajectories, xyz: np.ndarray) -> MarkerTrajectories:
    return data.replace(xyz)


def test_angles_recover_known_motion(synthetic) -> None:
    dynamic, static, ang = synthetic
    result = compute_angles(dynamic, load_markerset("ue_adl"), static)
    q = np.rad2deg(result.series.q)
    expected = np.stack([ang["j1"], ang["j2"], ang["j3"], ang["j4"]], 1)
    assert_allclose(q, expected, atol=ANGLE_TOL_DEG, err_msg="J1..J4 from synthetic markers")
    assert_allclose(
        np.rad2deg(result.raw.elbow[:, 1]), ang["carry"], atol=ANGLE_TOL_DEG, err_msg="carrying"
    )
    assert result.landmark_sources["EL"] == "static trial (RLEP), carried by the humerus cluster"
    assert result.series.side == "R" and "the moving one" in result.notes[0]
    assert not result.warnings, result.warnings


def test_static_posture_is_zero(synthetic) -> None:
    """The static trial read as a movement trial gives zero on every joint."""
    _, static, _ = synthetic
    long_static = static_trial(N_FRAMES)
    q = compute_angles(long_static, load_markerset("ue_adl"), static, side="R").series.q
    assert_allclose(np.rad2deg(q), 0.0, atol=1e-9, err_msg="angles of the static posture")


def test_offsets_are_added(synthetic) -> None:
    dynamic, static, _ = synthetic
    ms = replace(load_markerset("ue_adl"), offsets_deg=np.array([1.0, -2.0, 3.0, -4.0]))
    plain = compute_angles(dynamic, ms, static, apply_offsets=False).series.q
    shifted = compute_angles(dynamic, ms, static).series.q
    assert_allclose(
        np.rad2deg(shifted - plain)[0], ms.offsets_deg, atol=1e-9, err_msg="marker-set offsets"
    )
    assert_allclose(load_markerset("ue_adl").offsets_deg, 0.0, err_msg="UE-ADL: no offsets")


def test_left_arm_mirrors_to_the_same_angles(synthetic) -> None:
    dynamic, static, _ = synthetic
    ms = load_markerset("ue_adl")
    right = compute_angles(dynamic, ms, static).series.q
    left = compute_angles(mirrored(dynamic), ms, mirrored(static))
    assert left.series.side == "L", "the moving fingertip is the left one"
    assert_allclose(
        left.series.q, right, atol=np.radians(MIRROR_TOL_DEG), err_msg="left = mirrored right"
    )


def _one_joint(joint: str, deg: float) -> dict[str, np.ndarray]:
    """Two frames: the static posture, then ``joint`` at ``deg`` (others zero)."""
    ang = {k: np.zeros(2) for k in truth_angles(np.zeros(1))}
    ang[joint] = np.array([0.0, deg])
    return ang


@pytest.mark.parametrize("side", ["R", "L"])
@pytest.mark.parametrize(
    "joint,point,axis,sign,meaning",
    [
        ("j1", "elbow", LATERAL, -1, "horizontal adduction swings the elbow medially"),
        ("j2", "elbow", VERTICAL, +1, "flexion raises the elbow in front"),
        ("j3", "wrist", VERTICAL, +1, "elbow flexion raises the wrist"),
        ("j4", "radial styloid", LATERAL, +1, "supination turns the thumb side laterally"),
    ],
)
def test_sign_conventions_follow_anatomy(
    side: str, joint: str, point: str, axis: np.ndarray, sign: int, meaning: str
) -> None:
    """A positive joint angle moves the arm as its name says, on both arms.

    One joint is ramped from the static posture to +30 deg; the named point must move at least
    1 cm along the named direction (for a left arm, lateral is -x).
    """
    ramp = np.linspace(0.0, SIGN_STEP_DEG, N_FRAMES)
    ang = {k: np.zeros(N_FRAMES) for k in truth_angles(np.zeros(1))}
    ang[joint] = ramp
    pts = arm_points(ang)
    dynamic = as_trajectories({k: v for k, v in pts.items() if k not in LANDMARKS}, "d.csv")
    full, static = as_trajectories(pts, "full.csv"), static_trial()
    direction = axis
    if side == "L":
        dynamic, static, full = mirrored(dynamic), mirrored(static), mirrored(full)
        direction = axis * np.array([-1.0, 1.0, 1.0])
    s = side
    where = {
        "elbow": (full.marker(f"{s}LEP") + full.marker(f"{s}MEP")) / 2,
        "wrist": (full.marker(f"{s}SPR") + full.marker(f"{s}SPU")) / 2,
        "radial styloid": full.marker(f"{s}SPR"),
    }[point]
    q = compute_angles(dynamic, load_markerset("ue_adl"), static, side=side).series.q
    j = ["j1", "j2", "j3", "j4"].index(joint)
    assert np.rad2deg(q[-1, j]) == pytest.approx(SIGN_STEP_DEG, abs=ANGLE_TOL_DEG), meaning
    assert sign * (where[-1] - where[0]) @ direction > SIGN_MOVE_M, meaning


def test_no_static_trial_is_refused(synthetic) -> None:
    dynamic, _, _ = synthetic
    with pytest.raises(InputError, match=r"dyn\.csv, field static: .*static calibration posture"):
        compute_angles(dynamic, load_markerset("ue_adl"), None)


def without(data: MarkerTrajectories, name: str) -> MarkerTrajectories:
    """The recording without marker ``name``."""
    keep = [i for i, n in enumerate(data.labels) if n != name]
    return MarkerTrajectories(
        tuple(data.labels[i] for i in keep), data.xyz[:, keep], RATE, data.source
    )


def test_missing_cluster_marker_names_file_and_marker(synthetic) -> None:
    dynamic, static, _ = synthetic
    with pytest.raises(InputError, match=r"file dyn\.csv, field RLAR3: marker 'RLAR3' is not"):
        compute_angles(without(dynamic, "RLAR3"), load_markerset("ue_adl"), static)


def test_static_trial_lacking_a_landmark_names_it(synthetic) -> None:
    dynamic, static, _ = synthetic
    with pytest.raises(InputError, match=r"file static\.csv, field RLEP: marker 'RLEP' is not"):
        compute_angles(dynamic, load_markerset("ue_adl"), without(static, "RLEP"))


def test_all_nan_frames_name_file_marker_and_frames(synthetic) -> None:
    dynamic, static, _ = synthetic
    xyz = np.array(dynamic.xyz)
    xyz[100:130] = np.nan  # 30 frames without any marker
    with pytest.raises(InputError, match=r"dyn\.csv.*RSHO1.*frames 101-130.*longer than 10"):
        compute_angles(with_xyz(dynamic, xyz), load_markerset("ue_adl"), static)


def refused_at(
    dynamic: MarkerTrajectories, static: MarkerTrajectories, xyz: np.ndarray, frame_re: str
) -> tuple[InputError, int]:
    """The error of a refused recording (edited positions ``xyz``) and the frame it names."""
    with pytest.raises(InputError) as err:
        compute_angles(with_xyz(dynamic, xyz), load_markerset("ue_adl"), static)
    found = re.search(frame_re, str(err.value))
    assert found, str(err.value)
    return err.value, int(found[1])


def test_swapped_markers_are_refused_naming_marker_and_frame(synthetic) -> None:
    """Two forearm-cluster markers swap labels from frame 151 on (a labelling error)."""
    dynamic, static, _ = synthetic
    xyz = np.array(dynamic.xyz)
    a, b = dynamic.index("RLAR1"), dynamic.index("RLAR2")
    xyz[150:, [a, b]] = xyz[150:, [b, a]]
    err, frame = refused_at(dynamic, static, xyz, r"look swapped at frame (\d+)")
    assert "field RLAR1: markers 'RLAR1' and 'RLAR2' look swapped" in str(err)
    assert 148 <= frame <= 155, f"near the swap at frame 151 ({err}); the filter smears it"
    assert err.value > 1e3 * MARKER_RESIDUAL_MAX


def test_displaced_marker_is_refused_naming_it(synthetic) -> None:
    """One forearm marker slides 3 cm along the arm from frame 201 on (it came loose)."""
    dynamic, static, _ = synthetic
    xyz = np.array(dynamic.xyz)
    xyz[200:, dynamic.index("RLAR3")] += 0.03 * FORWARD
    err, frame = refused_at(dynamic, static, xyz, r"forearm cluster puts it at frame (\d+)")
    assert "field RLAR3: marker 'RLAR3' is" in str(err)
    assert 195 <= frame <= 205, f"near the step at frame 201 ({err})"


def test_scapula_turned_beyond_the_bound_is_refused(synthetic) -> None:
    """The acromion cluster reads as turned half-way round (e.g. a static trial of another
    session, or two diagonal markers of a symmetric cluster swapped)."""
    dynamic, static, _ = synthetic
    xyz = np.array(dynamic.xyz)
    cols = [dynamic.index(f"RSHO{k}") for k in range(1, 5)]
    turn = Rotation.from_rotvec(np.radians(1.5 * SCAPULA_TURN_MAX_DEG) * VERTICAL)
    xyz[:, cols] = TRUNK + turn.apply((xyz[:, cols] - TRUNK).reshape(-1, 3)).reshape(-1, 4, 3)
    err, frame = refused_at(dynamic, static, xyz, r"from the static posture at frame (\d+)")
    assert "field RSHO1: the scapula cluster is turned 13" in str(err), str(err)
    assert frame == 1 and "a mislabelled cluster" in str(err)


def _forearm_pulled(dynamic: MarkerTrajectories, metres: float) -> MarkerTrajectories:
    """The forearm cluster (and fingertip) slides forward by up to ``metres``, ramped in."""
    xyz = np.array(dynamic.xyz)
    ramp = np.clip((np.arange(dynamic.n_frames) - 100) / 100.0, 0.0, 1.0) * metres
    for name in ("RLAR1", "RLAR2", "RLAR3", "RLAR4", "RFTP"):
        xyz[:, dynamic.index(name)] += ramp[:, None] * FORWARD
    return with_xyz(dynamic, xyz)


def test_segment_length_drift_beyond_the_bound_is_refused(synthetic) -> None:
    dynamic, static, _ = synthetic
    forearm = np.linalg.norm(WRIST - ELBOW)
    pulled = _forearm_pulled(dynamic, 1.5 * SEGMENT_DRIFT_MAX * forearm)
    with pytest.raises(InputError) as err:
        compute_angles(pulled, load_markerset("ue_adl"), static)
    message = str(err.value)
    assert "field RLEP/RMEP-RSPR/RSPU: the forearm" in message, message
    frame = int(re.search(r"mm long at frame (\d+)", message)[1])
    assert 160 <= frame <= 175, f"the ramp crosses the bound two thirds in ({message})"


def test_segment_length_drift_above_the_warning_bound_warns(synthetic) -> None:
    dynamic, static, _ = synthetic
    forearm = np.linalg.norm(WRIST - ELBOW)
    drift = 0.5 * (SEGMENT_DRIFT_WARN + SEGMENT_DRIFT_MAX) * forearm
    result = compute_angles(_forearm_pulled(dynamic, drift), load_markerset("ue_adl"), static)
    (warning,) = result.warnings
    assert warning.startswith("forearm length") and "is above 25%" in warning, warning
    share = int(re.search(r"drift up to \d+ mm \((\d+)%", warning)[1]) / 100
    assert SEGMENT_DRIFT_WARN < share < SEGMENT_DRIFT_MAX, warning


def test_filled_gaps_above_the_bound_warn(synthetic) -> None:
    dynamic, static, _ = synthetic
    xyz = np.array(dynamic.xyz)
    m = dynamic.index("RUAR2")
    holes = np.arange(20, 280, 20)
    for start in holes:
        xyz[start : start + 5, m] = np.nan  # 13 gaps of 5 frames: 65 of 300 frames filled
    result = compute_angles(with_xyz(dynamic, xyz), load_markerset("ue_adl"), static)
    assert len(result.gaps.gaps) == len(holes) and all(g.filled for g in result.gaps.gaps)
    assert 5 * len(holes) > FILLED_WARN_FRACTION * N_FRAMES
    assert result.warnings == (
        f"marker RUAR2: {5 * len(holes)} of {N_FRAMES} frames (21.7%) filled by interpolation "
        "(warning above 5%)",
    )


def test_moving_static_trial_warns(synthetic) -> None:
    dynamic, _, _ = synthetic
    n = 40
    ang = {k: np.zeros(n) for k in truth_angles(np.zeros(1))}
    ang["j2"] = np.linspace(-1.5, 1.5, n) * STATIC_SPREAD_WARN_DEG  # the arm sinks and rises
    static = as_trajectories(arm_points(ang), "static.csv")
    result = compute_angles(dynamic, load_markerset("ue_adl"), static)
    assert any("humerus cluster turns" in w for w in result.warnings), result.warnings


def _two_arms(right: MarkerTrajectories, left: MarkerTrajectories) -> MarkerTrajectories:
    """One recording of a right arm and a left arm (``left`` already mirrored)."""
    names = [n for n in right.labels if n[0] == "R"] + [n for n in left.labels if n[0] == "L"]
    points = {n: (right if n[0] == "R" else left).marker(n) for n in names}
    return as_trajectories(points, "two.csv")


def test_the_moving_arm_is_found_and_a_contrary_side_warns(synthetic) -> None:
    dynamic, static, _ = synthetic
    ms = load_markerset("ue_adl")
    resting_left = mirrored(static_trial(N_FRAMES))
    recording = _two_arms(dynamic, resting_left)
    statics = _two_arms(static, mirrored(static))
    found = compute_angles(recording, ms, statics)
    assert found.series.side == "R" and not found.warnings
    asked = compute_angles(recording, ms, statics, side="L")
    assert asked.series.side == "L"
    travelled = path_length(recording.marker("RFTP"))
    assert asked.warnings == (
        f"arm L asked for, but the R fingertip is the one that moves (paths: L 0.00 m,"
        f" R {travelled:.2f} m): is this an R-arm trial (--side R)?",
    )
    assert_allclose(asked.series.q, 0.0, atol=1e-9, err_msg="the resting arm stays at zero")
    both = _two_arms(dynamic, mirrored(dynamic))
    tied = compute_angles(both, ms, statics)
    assert tied.series.side == ms.side and "the marker set's" in tied.notes[0], tied.notes


def test_short_gap_is_filled_long_gap_reported() -> None:
    t = np.arange(200) / RATE
    truth = np.stack([np.sin(np.pi * t), np.cos(np.pi * t), 0.1 * t], 1)[:, None, :]
    xyz = np.repeat(truth, 2, axis=1).copy()
    xyz[50:55, 0] = np.nan  # 5 frames: filled
    xyz[100:120, 1] = np.nan  # 20 frames: too long
    xyz[:3, 1] = np.nan  # at the start: no extrapolation
    data = MarkerTrajectories(("A", "B"), xyz, RATE, "gaps.trc", first_frame=1)
    filled, report = fill_gaps(data, max_gap=10)
    assert_allclose(
        filled.xyz[50:55, 0], truth[50:55, 0], atol=SPLINE_TOL, err_msg="spline-filled gap"
    )
    assert [(g.marker, g.start, g.stop, g.filled) for g in report.gaps] == [
        ("A", 51, 55, True),
        ("B", 1, 3, False),
        ("B", 101, 120, False),
    ]
    assert "longer than 10 frames" in report.gaps[2].reason
    assert np.isnan(filled.xyz[100:120, 1]).all()
    with pytest.raises(InputError, match=r"gaps\.trc.*'B'.*frames 1-3 \(at the start"):
        require_complete(filled, ["A", "B"], report)


def test_butterworth_passband_cutoff_and_zero_lag() -> None:
    t = np.arange(2000) / RATE
    mid = slice(500, 1500)
    for freq, gain, tol in ((1.0, 1.0, 1e-3), (10.0, 0.5, 1e-2), (30.0, 0.0, 1e-3)):
        x = np.sin(2 * np.pi * freq * t)
        y = butterworth_lowpass(x, RATE, 10.0, 4)
        amplitude = np.sqrt(2) * np.std(y[mid])
        # filtfilt squares the response: |H(fc)|^2 = 0.5 (-6 dB) at the cutoff
        assert abs(amplitude - gain) < tol, f"{freq} Hz gain {amplitude:.4f}, expected {gain}"
    x = np.sin(2 * np.pi * 1.0 * t)
    y = butterworth_lowpass(x, RATE)
    lag = np.argmax(np.correlate(y[mid], x[mid], "full")) - (mid.stop - mid.start - 1)
    assert lag == 0, "forward-backward filtering has no lag"
    with pytest.raises(InputError, match="Nyquist"):
        butterworth_lowpass(x, RATE, 60.0)


def test_rigid_fit_recovers_a_known_pose(rng: np.random.Generator) -> None:
    ref = rng.normal(size=(4, 3)) * 0.05
    rot = Rotation.random(5, random_state=7).as_matrix()
    shift = rng.normal(size=(5, 3))
    current = np.einsum("nij,mj->nmi", rot, ref) + shift[:, None, :]
    r_fit, t_fit, rms = rigid_fit(ref, current)
    assert_allclose(r_fit, rot, atol=FIT_TOL, err_msg="rotation")
    assert_allclose(t_fit, shift, atol=FIT_TOL, err_msg="translation")
    assert_allclose(rms, 0.0, atol=FIT_TOL, err_msg="residual of an exact fit")
    assert np.allclose(np.linalg.det(r_fit), 1.0), "proper rotations, no reflection"


VICON = """Trajectories
100
,,S01:A,,,S01:B,,
Frame,Sub Frame,X,Y,Z,X,Y,Z
,,mm,mm,mm,mm,mm,mm
1,0,1000,2000,3000,10,20,30
2,0,1001,2001,3001,,,
3,0,1002,2002,3002,0,0,0
"""

TRC = (
    "PathFileType\t4\t(X/Y/Z)\tx.trc\n"
    "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\n"
    "50\t50\t3\t2\tcm\n"
    "Frame#\tTime\tA\t\t\tB\t\t\n"
    "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
    "\n"
    "1\t0.00\t1\t2\t3\t4\t5\t6\n"
    "2\t0.02\t1\t2\t3\t\t\t\n"
    "3\t0.04\t1\t2\t3\t4\t5\t6\n"
)


def test_vicon_csv_units_rate_subject_and_gaps(tmp_path: Path) -> None:
    path = tmp_path / "trial.csv"
    path.write_text(VICON, encoding="utf-8")
    data = read_markers(path)
    assert (data.labels, data.subject, data.rate, data.n_frames) == (("A", "B"), "S01", 100.0, 3)
    assert_allclose(data.marker("A")[1], [1.001, 2.001, 3.001], err_msg="mm -> m")
    assert np.isnan(data.marker("B")[1:]).all(), "empty cells and 0,0,0 are gaps"


def test_trc_units_rate_and_gaps(tmp_path: Path) -> None:
    path = tmp_path / "x.trc"
    path.write_text(TRC, encoding="utf-8")
    data = read_markers(path)
    assert (data.labels, data.rate, data.n_frames) == (("A", "B"), 50.0, 3)
    assert_allclose(data.marker("B")[0], [0.04, 0.05, 0.06], err_msg="cm -> m")
    assert np.isnan(data.marker("B")[1]).all()
    assert not data.notes


@pytest.mark.parametrize("suffix,text", [(".csv", VICON), (".trc", TRC)])
def test_truncated_text_file_is_an_error(tmp_path: Path, suffix: str, text: str) -> None:
    path = tmp_path / f"cut{suffix}"
    path.write_text(text.rstrip("\n")[:-4], encoding="utf-8")
    with pytest.raises(InputError, match=r"cut\.(csv|trc).*truncated file.*cut off"):
        read_markers(path)


def test_unknown_unit_and_type(tmp_path: Path) -> None:
    path = tmp_path / "trial.csv"
    path.write_text(VICON.replace("mm", "in"), encoding="utf-8")
    with pytest.raises(InputError, match=r"unknown length unit 'in'"):
        read_markers(path)
    other = tmp_path / "trial.xyz"
    other.write_text("1", encoding="utf-8")
    with pytest.raises(InputError, match="unknown marker file type"):
        read_markers(other)


def test_markerset_errors_name_the_key(tmp_path: Path) -> None:
    text = Path(load_markerset("ue_adl").source).read_text(encoding="utf-8")
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("[angles.offset_deg]", '[angles]\nshoulder_sequence = "YZX"\n'
                                "[angles.offset_deg]"))  # fmt: skip
    with pytest.raises(InputError, match=r"bad\.toml, field angles\.shoulder_sequence: unknown"):
        load_markerset(bad)
    bad.write_text(text + '\n[thorax]\nmethod = "isb"\n')
    with pytest.raises(InputError, match=r"bad\.toml, field thorax: unknown key 'thorax'"):
        load_markerset(bad)
    bad.write_text(text.replace('"{S}SPR", cluster = "forearm"', '"{S}SPR", cluster = "radius"'))
    with pytest.raises(InputError, match=r"landmarks\.RS\.cluster"):
        load_markerset(bad)
    bad.write_text(text.replace("scapula = [", "acromion = ["))
    with pytest.raises(InputError, match=r"field clusters: missing cluster 'scapula'"):
        load_markerset(bad)


def test_markers_spec_syntax(tmp_path: Path) -> None:
    (tmp_path / "s.csv").write_text("x")
    spec = parse_markers_spec(f"{tmp_path / 'd.csv'},static=s.csv,side=l,cutoff=6,trim=3")
    assert spec.static == tmp_path / "s.csv", "a static path is looked up beside the trial"
    assert (spec.side, spec.cutoff, spec.max_gap, spec.trim_percent) == ("L", 6.0, 10, 3.0)
    assert spec.markerset == "ue_adl"
    with pytest.raises(InputError, match="bad option 'filter=6'"):
        parse_markers_spec("d.csv,filter=6")
