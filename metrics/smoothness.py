"""Movement smoothness: SPARC and (log) dimensionless jerk.

The conventions follow the SPARC authors' reference code (Balasubramanian, Melendez-Calderon,
Roby-Brami and Burdet 2015, "On the analysis of movement smoothness", J NeuroEng Rehabil 12:112;
their public ``smoothness.py``), so that the authors' published values are reproduced:

- SPARC: the magnitude spectrum of the speed, zero-padded to ``2**(ceil(log2 N) + padlevel)``
  points, normalised by its maximum, cut at ``fc``; within that, the band from the first to the
  last frequency whose normalised magnitude is ``>= amp_th``; minus the arc length of the
  normalised spectrum over that band, with frequency normalised by the band's width.
- Dimensionless jerk: ``-(N dt)**p / peak**2 * sum(jerk**2) * dt`` with the duration ``N dt`` (N
  samples, not N - 1 intervals) and the jerk from ``numpy.diff`` of the given movement.

See ``docs/metrics.md`` for the equations and every interpretation made here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from trajbench.errors import InputError
from trajbench.types import FloatArray

DATA_TYPES: dict[str, tuple[int, int]] = {"speed": (2, 3), "accl": (1, 1), "jerk": (0, -1)}
"""For each ``data_type``: (how many times the movement is differenced to get jerk, the power p of
the duration in the dimensionless-jerk scale factor T**p / peak**2)."""


@dataclass(frozen=True)
class SparcResult:
    """SPARC with the spectra it was computed from (for plots and reports).

    Attributes:
        value: the SPARC value (dimensionless, <= 0; closer to 0 is smoother).
        freq: frequencies [Hz] of the one-sided spectrum, 0 to fs/2, shape (nfft // 2 + 1,).
        magnitude: the normalised magnitude spectrum at ``freq``, shape (nfft // 2 + 1,).
        band_freq: frequencies [Hz] of the band the arc length was taken over, shape (B,).
        band_magnitude: the normalised magnitude over that band, shape (B,).
    """

    value: float
    freq: FloatArray
    magnitude: FloatArray
    band_freq: FloatArray
    band_magnitude: FloatArray


def _check_rate(fs: float) -> float:
    if not (np.isfinite(fs) and fs > 0):
        raise InputError(f"fs must be a positive sampling rate in Hz, got {fs!r}", field="fs")
    return float(fs)


def _as_signal(values: ArrayLike, name: str, *, min_samples: int, allow_2d: bool) -> FloatArray:
    arr = np.asarray(values, dtype=float)
    if arr.ndim not in ((1, 2) if allow_2d else (1,)):
        shapes = "(N,) or (N, D)" if allow_2d else "(N,)"
        raise InputError(f"expected shape {shapes}, got {arr.shape}", field=name)
    if arr.shape[0] < min_samples:
        raise InputError(
            f"need at least {min_samples} samples, got {arr.shape[0]}",
            field=name,
            value=arr.shape[0],
        )
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.argwhere(bad)[0][0])
        raise InputError(
            f"non-finite value at sample {i}; every value must be finite", field=name, value=i
        )
    return arr


def sparc_details(
    speed: ArrayLike, fs: float, padlevel: int = 4, fc: float = 10.0, amp_th: float = 0.05
) -> SparcResult:
    """SPARC of a speed profile, with the spectra it was computed from.

    Args:
        speed: movement speed, shape (N,), N >= 2, any unit (SPARC is amplitude-free); not all
            zero.
        fs: sampling rate [Hz].
        padlevel: zero padding: the FFT has ``2**(ceil(log2 N) + padlevel)`` points, >= 0.
        fc: highest frequency considered [Hz], > 0; capped at the Nyquist frequency fs / 2.
        amp_th: normalised-magnitude threshold that sets the band, in (0, 1).

    Returns:
        The value and the spectra (see :class:`SparcResult`).

    Raises:
        InputError: on a bad argument, an all-zero speed, or a band of a single frequency
            (``fc`` below the frequency resolution fs / nfft).
    """
    v = _as_signal(speed, "speed", min_samples=2, allow_2d=False)
    fs = _check_rate(fs)
    if isinstance(padlevel, bool) or int(padlevel) != padlevel or padlevel < 0:
        raise InputError(f"padlevel must be an integer >= 0, got {padlevel!r}", field="padlevel")
    if not (np.isfinite(fc) and fc > 0):
        raise InputError(f"fc must be a positive frequency in Hz, got {fc!r}", field="fc")
    if not (0 < amp_th < 1):
        raise InputError(f"amp_th must lie in (0, 1), got {amp_th!r}", field="amp_th")
    nfft = 2 ** (int(np.ceil(np.log2(v.shape[0]))) + int(padlevel))
    magnitude = np.abs(np.fft.rfft(v, nfft))
    peak = magnitude.max()
    if peak == 0:
        raise InputError("speed is zero everywhere: SPARC is undefined", field="speed")
    magnitude = magnitude / peak
    freq = np.arange(magnitude.shape[0]) * (fs / nfft)
    below_fc = freq <= min(fc, fs / 2)
    above = np.flatnonzero(below_fc & (magnitude >= amp_th))
    if above.size == 0 or above[-1] == above[0]:
        raise InputError(
            f"the band at or above amp_th={amp_th} within fc={fc} Hz holds fewer than 2 "
            f"frequencies (resolution {fs / nfft:.4g} Hz); raise fc or padlevel",
            field="fc",
            value=fc,
        )
    band = slice(above[0], above[-1] + 1)
    band_freq, band_mag = freq[band], magnitude[band]
    width = band_freq[-1] - band_freq[0]
    arc = np.hypot(np.diff(band_freq) / width, np.diff(band_mag)).sum()
    for arr in (freq, magnitude, band_freq, band_mag):
        arr.setflags(write=False)
    return SparcResult(-float(arc), freq, magnitude, band_freq, band_mag)


def sparc(
    speed: ArrayLike, fs: float, padlevel: int = 4, fc: float = 10.0, amp_th: float = 0.05
) -> float:
    """Spectral arc length (SPARC) of a speed profile: <= 0, closer to 0 is smoother.

    Args:
        speed: movement speed, shape (N,), N >= 2, any unit; not all zero.
        fs: sampling rate [Hz].
        padlevel: zero padding: the FFT has ``2**(ceil(log2 N) + padlevel)`` points.
        fc: highest frequency considered [Hz]; capped at fs / 2.
        amp_th: normalised-magnitude threshold that sets the band, in (0, 1).

    Returns:
        The SPARC value (dimensionless).

    Example:
        >>> t = np.arange(-1, 1, 0.01)
        >>> round(sparc(np.exp(-5 * t**2), fs=100.0), 5)
        -1.41403
    """
    return sparc_details(speed, fs, padlevel, fc, amp_th).value


def dimensionless_jerk(movement: ArrayLike, fs: float, data_type: str = "speed") -> float:
    """Dimensionless jerk of a movement's speed, acceleration or jerk profile (<= 0).

    ``DJ = -(N dt)**p / peak**2 * sum(|j_k|**2) * dt``, where ``j_k`` is the jerk: ``numpy.diff``
    of the movement (n = 2 times for speed, 1 for acceleration, 0 for jerk) divided by
    ``dt**n``; ``peak = max |movement|``; and ``p`` = 3, 1, -1 for speed, accl, jerk.

    Args:
        movement: shape (N,) (a speed or a signed one-dimensional velocity) or (N, D) (a vector:
            the jerk and the peak use the Euclidean norm of each row), in consistent units;
            N >= 3 for speed, 2 for accl, 1 for jerk.
        fs: sampling rate [Hz].
        data_type: ``"speed"``, ``"accl"`` or ``"jerk"``: what ``movement`` holds.

    Returns:
        The dimensionless jerk; 0.0 when the jerk is zero everywhere.

    Raises:
        InputError: on an unknown ``data_type``, too few samples, a non-finite value, or a
            movement that is zero everywhere.

    Example:
        >>> t = np.arange(-1, 1, 0.01)
        >>> round(dimensionless_jerk(np.exp(-5 * t**2), fs=100.0), 5)
        -335.74684
    """
    if data_type not in DATA_TYPES:
        raise InputError(
            f"unknown data_type {data_type!r}; valid values are {list(DATA_TYPES)}",
            field="data_type",
            value=data_type,
        )
    n_diff, power = DATA_TYPES[data_type]
    m = _as_signal(movement, "movement", min_samples=n_diff + 1, allow_2d=True)
    dt = 1.0 / _check_rate(fs)
    m2 = m.reshape(m.shape[0], -1)
    peak = np.linalg.norm(m2, axis=1).max()
    if peak == 0:
        raise InputError(
            f"the {data_type} profile is zero everywhere: dimensionless jerk is undefined",
            field="movement",
        )
    jerk = np.diff(m2, n=n_diff, axis=0) / dt**n_diff
    duration = m.shape[0] * dt
    return -float(duration**power / peak**2 * np.sum(jerk**2) * dt)


def log_dimensionless_jerk(movement: ArrayLike, fs: float, data_type: str = "speed") -> float:
    """Log dimensionless jerk (LDLJ): ``-ln |DJ|``; closer to 0 is smoother (less negative).

    Args:
        movement: shape (N,) or (N, D), see :func:`dimensionless_jerk`.
        fs: sampling rate [Hz].
        data_type: ``"speed"``, ``"accl"`` or ``"jerk"``.

    Returns:
        The LDLJ (dimensionless); ``inf`` when the jerk is zero everywhere.

    Example:
        >>> t = np.arange(-1, 1, 0.01)
        >>> round(log_dimensionless_jerk(np.exp(-5 * t**2), fs=100.0), 5)
        -5.81636
    """
    dj = dimensionless_jerk(movement, fs, data_type)
    with np.errstate(divide="ignore"):
        return -float(np.log(abs(dj)))
