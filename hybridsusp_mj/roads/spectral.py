"""Random roads by spectral synthesis: the periodic spline they are held as, band-limited white
noise, and the Welch PSD of any road.

A generated road is a sum of sinusoids at the lines k / period with random phases (numpy PCG64
generator, reproducible from the seed), sampled by inverse FFT and held as a periodic cubic
spline; its velocity is the spline's derivative, so integrating ``velocity`` reproduces
``displacement``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.signal import welch

from hybridsusp_mj.roads.base import (
    Road,
    check,
    check_nonnegative,
    check_positive,
    check_seed,
    number_text,
)
from hybridsusp_mj.roads.registry import Key, road_kind

__all__ = ["PeriodicRoad", "BandLimitedWhiteNoise", "periodic_spline", "check_spline_size", "MAX_SPLINE_KNOTS",
           "road_psd"]

SAMPLES_PER_PERIOD = 16
"""Spline knots per period of the highest generated frequency: the interpolant's velocity is then
within about 0.3 % of the spectral sum's (assumption, checked in the tests)."""


MAX_SPLINE_KNOTS = 2**24
"""Most knots a generated road's spline may have (a road of hours at 20 m/s; its coefficients
then take about 0.5 GiB): checked before anything is allocated."""


def check_spline_size(f_hi: float, period: float) -> None:
    """ValueError if a periodic spline of ``f_hi`` over ``period`` needs more than
    :data:`MAX_SPLINE_KNOTS` knots."""
    knots = SAMPLES_PER_PERIOD * f_hi * period
    check(knots <= MAX_SPLINE_KNOTS, "duration",
          f"short enough for at most {MAX_SPLINE_KNOTS} spline knots ({SAMPLES_PER_PERIOD} per period of "
          f"{f_hi:g} Hz; this asks for {knots:.3g})", period)


def periodic_spline(amplitudes: np.ndarray, k_lo: int, period: float, f_hi: float,
                    rng: np.random.Generator) -> CubicSpline:
    """Periodic cubic spline through ``sum_k A_k cos(2 pi k t / period + phi_k)`` (random phases),
    sampled by inverse FFT at ``SAMPLES_PER_PERIOD`` knots per period of ``f_hi``."""
    m = 2 * math.ceil(0.5 * SAMPLES_PER_PERIOD * f_hi * period)
    spectrum = np.zeros(m // 2 + 1, dtype=complex)
    phases = rng.uniform(0.0, 2 * np.pi, amplitudes.size)
    spectrum[k_lo:k_lo + amplitudes.size] = 0.5 * m * amplitudes * np.exp(1j * phases)
    samples = np.fft.irfft(spectrum, n=m)
    knots = np.linspace(0.0, period, m + 1)
    return CubicSpline(knots, np.append(samples, samples[0]), bc_type="periodic")


class PeriodicRoad(Road):
    """Road held as a periodic spline ``_spline`` (built in ``__post_init__``, extrapolated
    periodically); velocity is the spline's derivative."""

    _spline: Any

    @property
    def period(self) -> float:
        """Time (s) after which the generated road repeats."""
        return float(self._spline.x[-1])

    def _displacement(self, t):
        return self._spline(t)

    def _velocity(self, t):
        return self._spline(t, 1)


@road_kind(
    "noise", "band-limited white noise",
    Key("rms", "m", required=True, positional=True),
    Key("fmax", "Hz", field_name="f_hi", required=True, positional=True),
    Key("fmin", "Hz", field_name="f_lo"),
    Key("seed", "integer", value_type=int),
    Key("duration", "s, the period"),
)
@dataclass(frozen=True)
class BandLimitedWhiteNoise(PeriodicRoad):
    """Gaussian-like white noise of displacement, flat between ``f_lo`` and ``f_hi`` (Hz), RMS
    exactly ``rms`` (m) over one period, reproducible from ``seed``.

    Sum of equal-amplitude sinusoids at the lines k / duration inside the band, random phases
    (spectral synthesis, numpy PCG64 generator); the signal repeats after ``duration`` s.
    ``f_lo = 0`` starts at the first line 1 / duration.
    """

    rms: float
    f_hi: float
    f_lo: float = 0.0
    seed: int = 0
    duration: float = 60.0
    _spline: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_positive("rms", self.rms)
        check_positive("fmax", self.f_hi)
        check_nonnegative("fmin", self.f_lo)
        check(self.f_lo < self.f_hi, "fmin", f"< fmax ({self.f_hi})", self.f_lo)
        check_positive("duration", self.duration)
        check_seed(self.seed)
        T = self.duration
        check_spline_size(self.f_hi, T)
        k_lo, k_hi = max(1, math.ceil(self.f_lo * T)), math.floor(self.f_hi * T)
        check(k_hi >= k_lo, "duration", ">= 1/(fmax - fmin) to hold one spectral line", T)
        n = k_hi - k_lo + 1
        amplitudes = np.full(n, self.rms * math.sqrt(2.0 / n))
        rng = np.random.default_rng(self.seed)
        object.__setattr__(self, "_spline", periodic_spline(amplitudes, k_lo, T, self.f_hi, rng))

    @property
    def highest_frequency(self) -> float:
        """Highest frequency (Hz) in the road's content."""
        return self.f_hi

    def spec(self) -> str:
        return (f"noise:rms={number_text(self.rms)},fmax={number_text(self.f_hi)},"
                f"fmin={number_text(self.f_lo)},seed={self.seed},duration={number_text(self.duration)}")


def road_psd(road: Road, t_end: float, fs: float, nperseg: int | None = None):
    """One-sided displacement PSD (m^2/Hz) of ``road`` sampled at ``fs`` (Hz) over [0, t_end) s.

    Welch, Hann window, 50 % overlap, ``nperseg`` default: a quarter of the record. Returns
    ``(f, psd)``; for a road at speed v the spatial PSD is ``Gd(n = f / v) = psd * v``.
    """
    check_positive("t_end", t_end)
    check_positive("fs", fs)
    n = int(round(t_end * fs))
    check(n >= 16, "t_end * fs", ">= 16 samples", n)
    seg = max(16, n // 4) if nperseg is None else nperseg
    check(isinstance(seg, int) and 16 <= seg <= n, "nperseg", f"an integer in 16 .. {n}", seg)
    z = np.asarray(road.displacement(np.arange(n) / fs))
    return welch(z, fs=fs, nperseg=seg, detrend="constant")


