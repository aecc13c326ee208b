"""SPARC and (log) dimensionless jerk against published values and closed-form facts."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from trajbench.errors import InputError
from trajbench.metrics import dimensionless_jerk, log_dimensionless_jerk, sparc, sparc_details

PUBLISHED_ATOL = 1e-5
"""The authors' doctest values are printed to 5 decimals."""

SPARC_CONTINUUM_ATOL = 5e-3
"""SPARC at fs = 100 Hz, padlevel 4 against the continuous-time value (band-edge resolution)."""

SPARC_SCALE_ATOL = 1e-5
"""SPARC of time-scaled copies of one profile, each sampled at 100 Hz."""

DJ_FINE_RTOL = 2e-3
"""Dimensionless jerk at fs = 10 kHz against its closed form (O(dt / T) discretisation)."""

EXACT_RTOL = 1e-12

FS_FINE = 10_000.0


def gaussian_speed() -> np.ndarray:
    """The authors' doctest movement: exp(-5 t^2), t in [-1, 1) at 100 Hz."""
    t = np.arange(-1, 1, 0.01)
    return np.exp(-5 * t**2)


def midpoint_phase(duration: float, fs: float) -> np.ndarray:
    """Normalised time tau in (0, 1) at sample midpoints, so that N dt equals the duration."""
    return (np.arange(round(duration * fs)) + 0.5) / (duration * fs)


def minimum_jerk_speed(tau: np.ndarray, distance: float, duration: float) -> np.ndarray:
    """Speed [m/s] of the rest-to-rest minimum-jerk movement D (10 tau^3 - 15 tau^4 + 6 tau^5)."""
    return distance / duration * 30 * tau**2 * (1 - tau) ** 2


def test_published_values() -> None:
    move = gaussian_speed()
    assert_allclose(sparc(move, fs=100.0), -1.41403, atol=PUBLISHED_ATOL, err_msg="SPARC")
    assert_allclose(
        dimensionless_jerk(move, fs=100.0),
        -335.74684,
        atol=PUBLISHED_ATOL,
        err_msg="dimensionless jerk",
    )
    assert_allclose(
        log_dimensionless_jerk(move, fs=100.0), -5.81636, atol=PUBLISHED_ATOL, err_msg="LDLJ"
    )


def test_published_value_of_a_vector_movement() -> None:
    """The authors' later code: three equal columns give the one-dimensional value."""
    move = gaussian_speed()
    assert_allclose(
        dimensionless_jerk(np.stack([move] * 3, axis=1), fs=100.0),
        -335.74684,
        atol=PUBLISHED_ATOL,
        err_msg="DJ of a 3-D velocity",
    )


def test_vector_dimensionless_jerk_is_rotation_invariant() -> None:
    speed = gaussian_speed()
    direction = np.array([0.6, -0.8, 0.0, 0.0])
    assert_allclose(
        dimensionless_jerk(speed[:, None] * direction, 100.0),
        dimensionless_jerk(speed, 100.0),
        rtol=EXACT_RTOL,
        err_msg="a straight-line vector velocity scores as its speed",
    )


def continuous_sparc_of_minimum_jerk(amp_th: float = 0.05) -> float:
    """SPARC of the continuous minimum-jerk speed, from its Fourier transform by quadrature.

    Independent of the FFT route: V(f) = integral_0^1 30 tau^2 (1 - tau)^2 exp(-2 pi i f tau) dtau
    by 200-point Gauss-Legendre quadrature (V(0) = 1 is the maximum), on a 1e-4 grid of f in
    units of 1 / T; the band ends at the last f with |V| >= amp_th.
    """
    x, w = np.polynomial.legendre.leggauss(200)
    tau, w = (x + 1) / 2, w / 2
    f = np.linspace(0.0, 2.0, 20_001)
    mag = np.abs(np.exp(-2j * np.pi * np.outer(f, tau)) @ (w * 30 * tau**2 * (1 - tau) ** 2))
    last = np.flatnonzero(mag >= amp_th)[-1]
    return -float(np.hypot(np.diff(f[: last + 1]) / f[last], np.diff(mag[: last + 1])).sum())


def test_sparc_of_minimum_jerk_matches_the_continuous_value() -> None:
    reference = continuous_sparc_of_minimum_jerk()
    assert -1.41 < reference < -1.40, "quadrature sanity: about -1.408"
    speed = minimum_jerk_speed(midpoint_phase(1.0, 100.0), 0.3, 1.0)
    assert_allclose(
        sparc(speed, 100.0),
        reference,
        atol=SPARC_CONTINUUM_ATOL,
        err_msg="sampled minimum-jerk SPARC vs continuous",
    )


@pytest.mark.parametrize("amplitude", [1e-3, 0.5, 40.0])
def test_sparc_is_independent_of_amplitude(amplitude: float) -> None:
    tau = midpoint_phase(1.0, 100.0)
    assert_allclose(
        sparc(minimum_jerk_speed(tau, amplitude, 1.0), 100.0),
        sparc(minimum_jerk_speed(tau, 1.0, 1.0), 100.0),
        rtol=EXACT_RTOL,
        err_msg=f"amplitude {amplitude}",
    )


@pytest.mark.parametrize("duration", [0.5, 2.0, 4.0])
def test_sparc_is_independent_of_duration(duration: float) -> None:
    scaled = minimum_jerk_speed(midpoint_phase(duration, 100.0), 1.0, duration)
    unit = minimum_jerk_speed(midpoint_phase(1.0, 100.0), 1.0, 1.0)
    assert_allclose(
        sparc(scaled, 100.0),
        sparc(unit, 100.0),
        atol=SPARC_SCALE_ATOL,
        err_msg=f"duration {duration} s",
    )


@pytest.mark.parametrize(("distance", "duration"), [(1.0, 1.0), (0.4, 2.5), (2.0, 0.6)])
def test_dimensionless_jerk_of_minimum_jerk_closed_forms(distance: float, duration: float) -> None:
    """Speed: -T^3/v_peak^2 * 720 D^2/T^5 with v_peak = 15 D / (8 T), = -204.8.

    Acceleration: -T/a_peak^2 * 720 D^2/T^5 with a_peak = 10 D / (sqrt(3) T^2), = -21.6.
    Jerk: -(1/T)/j_peak^2 * 720 D^2/T^5 with j_peak = 60 D / T^3, = -0.2.
    """
    tau = midpoint_phase(duration, FS_FINE)
    scale = distance / duration**2
    accl = scale * 30 * (2 * tau - 6 * tau**2 + 4 * tau**3)
    jerk = scale / duration * 30 * (2 - 12 * tau + 12 * tau**2)
    speed = minimum_jerk_speed(tau, distance, duration)
    for data, data_type, expected in (
        (speed, "speed", -204.8),
        (accl, "accl", -21.6),
        (jerk, "jerk", -0.2),
    ):
        assert_allclose(
            dimensionless_jerk(data, FS_FINE, data_type),
            expected,
            rtol=DJ_FINE_RTOL,
            err_msg=f"DJ from {data_type}",
        )
        assert_allclose(
            log_dimensionless_jerk(data, FS_FINE, data_type),
            -np.log(-expected),
            atol=DJ_FINE_RTOL,
            err_msg=f"LDLJ from {data_type}",
        )


def test_dimensionless_jerk_is_independent_of_amplitude() -> None:
    speed = minimum_jerk_speed(midpoint_phase(1.0, 100.0), 1.0, 1.0)
    assert_allclose(
        dimensionless_jerk(7.5 * speed, 100.0),
        dimensionless_jerk(speed, 100.0),
        rtol=EXACT_RTOL,
        err_msg="amplitude scaling",
    )


def two_submovements(separation: float, fs: float = 100.0) -> np.ndarray:
    """Speed of two equal minimum-jerk submovements of 1 s, the second delayed by separation [s]."""
    t = np.arange(round((1.0 + separation) * fs)) / fs + 0.5 / fs
    first = np.clip(t, 0, 1)
    second = np.clip(t - separation, 0, 1)
    return minimum_jerk_speed(first, 1.0, 1.0) + minimum_jerk_speed(second, 1.0, 1.0)


def test_more_submovements_score_less_smooth() -> None:
    separations = [0.4, 0.6, 0.8, 1.2, 1.5]  # below ~0.4 s the sum stays one smooth bump
    sparcs = [sparc(two_submovements(s), 100.0) for s in separations]
    ldljs = [log_dimensionless_jerk(two_submovements(s), 100.0) for s in separations]
    assert np.all(np.diff(sparcs) < 0), f"SPARC must fall as the submovements separate: {sparcs}"
    assert np.all(np.diff(ldljs) < 0), f"LDLJ must fall as the submovements separate: {ldljs}"


def test_tremor_scores_less_smooth() -> None:
    tau = midpoint_phase(2.0, 100.0)
    smooth = minimum_jerk_speed(tau, 1.0, 2.0)
    tremor = smooth * (1 + 0.2 * np.sin(2 * np.pi * 8.0 * tau * 2.0))
    assert sparc(tremor, 100.0) < sparc(smooth, 100.0)
    assert log_dimensionless_jerk(tremor, 100.0) < log_dimensionless_jerk(smooth, 100.0)


def test_sparc_band_of_a_speed_starts_at_zero_and_respects_the_threshold() -> None:
    result = sparc_details(gaussian_speed(), fs=100.0, amp_th=0.05)
    assert result.band_freq[0] == 0.0, "a non-negative speed has its maximum at DC"
    assert result.magnitude.max() == 1.0
    assert result.band_magnitude[0] >= 0.05 and result.band_magnitude[-1] >= 0.05
    beyond = (result.freq > result.band_freq[-1]) & (result.freq <= 10.0)
    assert np.all(result.magnitude[beyond] < 0.05), "the band ends at the last bin >= amp_th"
    assert result.freq.shape == ((2 ** (8 + 4)) // 2 + 1,), "nfft = 2^(ceil(log2 200) + 4)"


def test_sparc_keeps_dips_inside_the_band() -> None:
    """First to last bin at or above amp_th: a dip below the threshold inside stays in the band."""
    speed = two_submovements(1.2)
    result = sparc_details(speed, 100.0, amp_th=0.05)
    inside = result.band_magnitude[1:-1]
    assert np.any(inside < 0.05), "this profile's spectrum dips below amp_th inside the band"
    assert result.band_freq[-1] > result.freq[np.argmax(result.magnitude < 0.05)]


def test_sparc_cuts_at_the_nyquist_frequency() -> None:
    speed = np.abs(np.random.default_rng(7).normal(size=64)) + 0.1
    assert_allclose(
        sparc(speed, fs=20.0, fc=100.0),
        sparc(speed, fs=20.0, fc=10.0),
        rtol=EXACT_RTOL,
        err_msg="fc above fs/2 is capped at fs/2",
    )


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"speed": np.zeros(50)}, "speed"),
        ({"speed": np.array([1.0, np.nan, 1.0])}, "speed"),
        ({"speed": np.ones((5, 2))}, "speed"),
        ({"fs": 0.0}, "fs"),
        ({"fc": -1.0}, "fc"),
        ({"amp_th": 1.5}, "amp_th"),
        ({"padlevel": -1}, "padlevel"),
        ({"fc": 1e-3}, "fc"),
    ],
)
def test_sparc_bad_input(kwargs: dict, field: str) -> None:
    args = {"speed": gaussian_speed(), "fs": 100.0, **kwargs}
    with pytest.raises(InputError) as info:
        sparc(**args)
    assert info.value.field == field


def test_dimensionless_jerk_bad_input() -> None:
    with pytest.raises(InputError, match="'speed', 'accl', 'jerk'") as info:
        dimensionless_jerk(gaussian_speed(), 100.0, data_type="velocity")
    assert info.value.field == "data_type"
    with pytest.raises(InputError, match="zero everywhere"):
        log_dimensionless_jerk(np.zeros(10), 100.0)
    with pytest.raises(InputError, match="at least 3 samples"):
        dimensionless_jerk(np.ones(2), 100.0, "speed")


def test_constant_speed_has_no_jerk() -> None:
    assert dimensionless_jerk(np.full(20, 0.3), 100.0) == 0.0
    assert log_dimensionless_jerk(np.full(20, 0.3), 100.0) == np.inf
