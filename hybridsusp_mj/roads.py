"""Road-ram inputs: vertical displacement of the ram plate against time (m, s).

Every road is a frozen dataclass with vectorised ``displacement(t)`` and ``velocity(t)``. Closed
forms give exact derivatives; generated and measured profiles are stored as splines and their
velocity is the derivative of the same interpolant, so integrating ``velocity`` reproduces
``displacement``. ``describe()`` returns a JSON-ready dict holding a ``spec`` string that
:func:`parse_road_spec` turns back into an equal road, so a scenario can be stored and replayed.

Spec grammar (command line), ``KIND[:ARGS]``; ARGS are items separated by ``:`` or ``,``,
positional items first, then ``key=value`` items (keywords in brackets are optional)::

    zero[:duration=T]
    step:HEIGHT[:TIME[:RISE]]              step:height=0.05,time=0.5,rise=0.05
    steps:H1@T1,H2@T2,...[,rise=R]          go to height Hi (m) at time Ti (s)
    bump:height=H,length=L,speed=V[,start=S]      or  bump:height=H,duration=D[,start=S]
    pothole:depth=H,width=W,speed=V[,edge=E,start=S]
                                            or  pothole:depth=H,duration=D[,edge=E,start=S]
    sine:AMP:FREQ[:phase=P,duration=T]     sine:amp=0.01,freq=2
    sweep:F0:F1:DURATION[:amp=A,mode=displacement|velocity,law=log|lin,fade=T]
    noise:rms=R,fmax=F[,fmin=F,seed=N,duration=T]
    iso:CLASS:SPEED[:seed=N,duration=T]    iso:class=C,speed=20,seed=3
    csv:PATH[,speed=V]                      (the whole rest is the path; ``,speed=V`` for a
                                             distance_m column)

Times in s, lengths in m, speeds in m/s, frequencies in Hz. The ``edge`` of a pothole is a time
(``duration`` form) or a length (``width`` form).

ISO 8608 roads: one-sided displacement PSD ``Gd(n) = Gd(n0) (n / n0)^-w`` with ``n0 = 0.1``
cycles/m and waviness ``w = 2`` (standard); the class means ``Gd(n0)`` are 16e-6 m^3 (A) times
4 per class up to H (standard). A class spans a factor 2 either side of its mean: the boundaries
sit at the geometric means between neighbouring classes (the standard leaves A open below and H
open above). Profiles are generated over the spatial band 0.011 .. 2.83 cycles/m (the band
ISO 8608 classifies over; wavelengths 90 m .. 0.35 m) and converted to time with
``f = n * speed`` and ``G(f) = Gd(n) / speed``.
"""

from __future__ import annotations

import csv
import math
import numbers
import re
from abc import ABC, abstractmethod
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Callable, ClassVar

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator
from scipy.signal import welch

__all__ = [
    "Road",
    "ZeroRoad",
    "Step",
    "StepSequence",
    "CosineBump",
    "Pothole",
    "Sine",
    "SineSweep",
    "BandLimitedWhiteNoise",
    "IsoRoad",
    "ProfileRoad",
    "ISO8608_N0",
    "ISO8608_WAVINESS",
    "ISO8608_BAND",
    "ISO8608_CLASSES",
    "iso8608_psd",
    "iso8608_class_bounds",
    "parse_road_spec",
    "road_psd",
    "plot_iso_road_psd",
]

ISO8608_N0 = 0.1
"""Reference spatial frequency n0 (cycles/m), ISO 8608."""
ISO8608_WAVINESS = 2.0
"""Waviness w of the fitted PSD Gd(n0) (n / n0)^-w, ISO 8608."""
ISO8608_BAND = (0.011, 2.83)
"""Spatial frequency band (cycles/m) of the generated profiles: the ISO 8608 classification band."""
ISO8608_CLASSES = {c: 16e-6 * 4.0**i for i, c in enumerate("ABCDEFGH")}
"""Geometric mean Gd(n0) (m^3) of each ISO 8608 class: A 16e-6, B 64e-6, ... H 262144e-6."""

_SETTLE_S = 3.0
"""Duration hint after the last event of a discrete road (s): several periods of the ~1 Hz body
mode (assumption)."""
_SAMPLES_PER_PERIOD = 16
"""Spline knots per period of the highest generated frequency: the interpolant's velocity is then
within about 0.3 % of the spectral sum's (assumption, checked in the tests)."""
_MIN_BINS_PER_N0 = 10
"""An ISO profile is at least 10 / n_lo long so its lowest octave holds ten or more lines."""


def _check(ok: bool, name: str, valid: str, value: Any) -> None:
    """Raise the one-line ValueError that names the parameter and its valid range."""
    if not ok:
        raise ValueError(f"{name} must be {valid}, got {value!r}")


def _finite(name: str, value: float) -> None:
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)
    _check(ok, name, "a finite number", value)


def _positive(name: str, value: float) -> None:
    _finite(name, value)
    _check(value > 0, name, "> 0", value)


def _seed(value: int) -> None:
    _check(isinstance(value, numbers.Integral) and value >= 0, "seed", "an integer >= 0", value)


def _nonnegative(name: str, value: float) -> None:
    _finite(name, value)
    _check(value >= 0, name, ">= 0", value)


def _num(x: float) -> str:
    """Shortest text that parses back to the same float."""
    return repr(float(x))


def _ramp(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half-cosine ramp 0 -> 1 over s in [0, 1] and its derivative d/ds (finite, zero at both ends)."""
    sc = np.clip(s, 0.0, 1.0)
    inside = (s > 0.0) & (s < 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * sc)), np.where(inside, 0.5 * np.pi * np.sin(np.pi * sc), 0.0)


def _plateau(t: np.ndarray, level: float, start: float, duration: float, edge: float):
    """Half-cosine up over ``edge``, flat at ``level``, half-cosine back down; (z, dz/dt)."""
    up, dup = _ramp((t - start) / edge)
    down, ddown = _ramp((t - (start + duration - edge)) / edge)
    return level * (up - down), level * (dup - ddown) / edge


class Road(ABC):
    """Vertical ram displacement z(t) (m) and velocity dz/dt (m/s), vectorised over t (s)."""

    kind: ClassVar[str]
    """Spec keyword of the road kind (``step``, ``iso`` ...)."""
    duration: float
    """Suggested simulation length (s) that covers the road's content (a field or a property)."""

    def displacement(self, t: float | np.ndarray) -> float | np.ndarray:
        """Ram displacement (m) at time(s) ``t`` (s); a float for a scalar ``t``."""
        return _evaluate(self._displacement, t)

    def velocity(self, t: float | np.ndarray) -> float | np.ndarray:
        """Ram velocity (m/s) at time(s) ``t`` (s): the exact derivative of :meth:`displacement`."""
        return _evaluate(self._velocity, t)

    @abstractmethod
    def spec(self) -> str:
        """Spec string that :func:`parse_road_spec` turns back into an equal road."""

    def describe(self) -> dict[str, Any]:
        """JSON-ready record of the road for a stored scenario (kind, spec, parameters)."""
        names = [f.name for f in fields(self) if f.init and f.repr]  # type: ignore[arg-type]
        params = {name: getattr(self, name) for name in names}
        return {"kind": self.kind, "spec": self.spec(), "duration": self.duration, **params}

    @abstractmethod
    def _displacement(self, t: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def _velocity(self, t: np.ndarray) -> np.ndarray: ...


def _evaluate(fn: Callable[[np.ndarray], np.ndarray], t: float | np.ndarray) -> float | np.ndarray:
    arr = np.asarray(t, dtype=float)
    out = np.asarray(fn(arr), dtype=float)
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class ZeroRoad(Road):
    """Flat road: the ram stays at zero (static equilibrium runs, free decay tests)."""

    duration: float = 10.0
    """Simulation length (s)."""
    kind: ClassVar[str] = "zero"

    def __post_init__(self) -> None:
        _positive("duration", self.duration)

    def spec(self) -> str:
        return f"zero:duration={_num(self.duration)}"

    def _displacement(self, t):
        return np.zeros_like(t)

    def _velocity(self, t):
        return np.zeros_like(t)


@dataclass(frozen=True)
class Step(Road):
    """Step of ``height`` (m) with a half-cosine rise from ``time`` to ``time + rise_time`` (s).

    The smooth rise keeps the ram velocity finite (peak ``pi * height / (2 * rise_time)``), as a
    real ram's would be.
    """

    height: float
    time: float = 0.5
    rise_time: float = 0.05
    kind: ClassVar[str] = "step"

    def __post_init__(self) -> None:
        _finite("height", self.height)
        _nonnegative("time", self.time)
        _positive("rise_time", self.rise_time)

    @property
    def duration(self) -> float:
        return self.time + self.rise_time + _SETTLE_S

    def spec(self) -> str:
        return f"step:height={_num(self.height)},time={_num(self.time)},rise={_num(self.rise_time)}"

    def _displacement(self, t):
        return self.height * _ramp((t - self.time) / self.rise_time)[0]

    def _velocity(self, t):
        return self.height * _ramp((t - self.time) / self.rise_time)[1] / self.rise_time


@dataclass(frozen=True)
class StepSequence(Road):
    """Staircase: at each ``(time, height)`` the ram moves to ``height`` (m) with a half-cosine
    rise of ``rise_time`` (s), starting from zero. Times must be increasing and at least one
    rise time apart, so the rises do not overlap."""

    steps: tuple[tuple[float, float], ...]
    rise_time: float = 0.05
    kind: ClassVar[str] = "steps"

    def __post_init__(self) -> None:
        _check(len(self.steps) > 0, "steps", "a non-empty list of (time, height)", self.steps)
        object.__setattr__(self, "steps", tuple((float(t), float(h)) for t, h in self.steps))
        _positive("rise_time", self.rise_time)
        for t, h in self.steps:
            _nonnegative("step time", t)
            _finite("step height", h)
        times = [t for t, _ in self.steps]
        _check(all(b - a >= self.rise_time for a, b in zip(times, times[1:])),
               "step times", f"increasing and at least rise_time={self.rise_time} s apart", times)

    @property
    def duration(self) -> float:
        return self.steps[-1][0] + self.rise_time + _SETTLE_S

    def spec(self) -> str:
        items = ",".join(f"{_num(h)}@{_num(t)}" for t, h in self.steps)
        return f"steps:{items},rise={_num(self.rise_time)}"

    def _jumps(self):
        previous = 0.0
        for t, h in self.steps:
            yield t, h - previous
            previous = h

    def _displacement(self, t):
        return sum((dh * _ramp((t - ti) / self.rise_time)[0] for ti, dh in self._jumps()),
                   np.zeros_like(t))

    def _velocity(self, t):
        return sum((dh * _ramp((t - ti) / self.rise_time)[1] / self.rise_time
                    for ti, dh in self._jumps()), np.zeros_like(t))


@dataclass(frozen=True)
class CosineBump(Road):
    """One-period cosine bump ``height/2 (1 - cos(2 pi (t - start) / duration))`` (m), zero outside.

    Use :meth:`at_speed` for a bump of a given length (m) driven over at a speed (m/s).
    """

    height: float
    bump_duration: float
    start: float = 0.5
    kind: ClassVar[str] = "bump"

    def __post_init__(self) -> None:
        _positive("height", self.height)
        _positive("duration", self.bump_duration)
        _nonnegative("start", self.start)

    @classmethod
    def at_speed(cls, height: float, length: float, speed: float, start: float = 0.5) -> CosineBump:
        """Bump of ``length`` (m) passed at ``speed`` (m/s): lasts ``length / speed``."""
        _positive("length", length)
        _positive("speed", speed)
        return cls(height, length / speed, start)

    @property
    def duration(self) -> float:
        return self.start + self.bump_duration + _SETTLE_S

    def spec(self) -> str:
        return (f"bump:height={_num(self.height)},duration={_num(self.bump_duration)},"
                f"start={_num(self.start)}")

    def _displacement(self, t):
        return _plateau(t, self.height, self.start, self.bump_duration, 0.5 * self.bump_duration)[0]

    def _velocity(self, t):
        return _plateau(t, self.height, self.start, self.bump_duration, 0.5 * self.bump_duration)[1]


@dataclass(frozen=True)
class Pothole(Road):
    """Pothole of ``depth`` (m, > 0, the ram goes down) lasting ``pothole_duration`` (s): a half-cosine
    edge of ``edge`` s down, a flat bottom, a half-cosine edge back up. ``edge = duration/2``
    is a cosine dip. Use :meth:`at_speed` for a width (m) passed at a speed (m/s)."""

    depth: float
    pothole_duration: float
    edge: float
    start: float = 0.5
    kind: ClassVar[str] = "pothole"

    def __post_init__(self) -> None:
        _positive("depth", self.depth)
        _positive("duration", self.pothole_duration)
        _positive("edge", self.edge)
        half = 0.5 * self.pothole_duration
        _check(self.edge <= half, "edge", f"<= half the pothole ({half})", self.edge)
        _nonnegative("start", self.start)

    @classmethod
    def at_speed(cls, depth: float, width: float, speed: float, edge: float | None = None,
                 start: float = 0.5) -> Pothole:
        """Pothole ``width`` (m) wide with edges ``edge`` (m, default width/4) at ``speed`` (m/s)."""
        _positive("width", width)
        _positive("speed", speed)
        edge_m = 0.25 * width if edge is None else edge
        _positive("edge", edge_m)
        return cls(depth, width / speed, edge_m / speed, start)

    @property
    def duration(self) -> float:
        return self.start + self.pothole_duration + _SETTLE_S

    def spec(self) -> str:
        return (f"pothole:depth={_num(self.depth)},duration={_num(self.pothole_duration)},"
                f"edge={_num(self.edge)},start={_num(self.start)}")

    def _displacement(self, t):
        return _plateau(t, -self.depth, self.start, self.pothole_duration, self.edge)[0]

    def _velocity(self, t):
        return _plateau(t, -self.depth, self.start, self.pothole_duration, self.edge)[1]


@dataclass(frozen=True)
class Sine(Road):
    """Steady sine ``amplitude * sin(2 pi frequency t + phase)`` (m), defined for all t."""

    amplitude: float
    frequency: float
    phase: float = 0.0
    duration: float = 10.0
    kind: ClassVar[str] = "sine"

    def __post_init__(self) -> None:
        _positive("amplitude", self.amplitude)
        _positive("frequency", self.frequency)
        _finite("phase", self.phase)
        _positive("duration", self.duration)

    def spec(self) -> str:
        return (f"sine:amp={_num(self.amplitude)},freq={_num(self.frequency)},"
                f"phase={_num(self.phase)},duration={_num(self.duration)}")

    def _displacement(self, t):
        return self.amplitude * np.sin(2 * np.pi * self.frequency * t + self.phase)

    def _velocity(self, t):
        w = 2 * np.pi * self.frequency
        return self.amplitude * w * np.cos(w * t + self.phase)


@dataclass(frozen=True)
class SineSweep(Road):
    """Sine sweep from ``f0`` to ``f1`` (Hz) over ``duration`` (s), zero outside.

    ``law``: ``"lin"`` (f = f0 + (f1 - f0) t / T) or ``"log"`` (f = f0 (f1/f0)^(t/T), equal time
    per octave). ``mode``: ``"displacement"`` keeps the displacement amplitude at ``amplitude``
    (m); ``"velocity"`` keeps the velocity amplitude near ``amplitude`` (m/s) with a displacement
    amplitude ``amplitude / (2 pi f(t))`` (relative error of the velocity amplitude
    ``|df/dt| / (2 pi f^2)``). Half-cosine fades of ``fade`` s at both ends make the input start
    and end at rest without a jump.
    """

    f0: float
    f1: float
    duration: float
    amplitude: float = 0.005
    mode: str = "displacement"
    law: str = "log"
    fade: float = 0.5
    kind: ClassVar[str] = "sweep"

    def __post_init__(self) -> None:
        _positive("f0", self.f0)
        _positive("f1", self.f1)
        _positive("duration", self.duration)
        _positive("amplitude", self.amplitude)
        _check(self.mode in ("displacement", "velocity"), "mode", "'displacement' or 'velocity'",
               self.mode)
        _check(self.law in ("lin", "log"), "law", "'lin' or 'log'", self.law)
        _check(self.law == "lin" or self.f0 != self.f1, "f1", "different from f0 for a log sweep",
               self.f1)
        _nonnegative("fade", self.fade)
        _check(self.fade <= 0.5 * self.duration, "fade", f"<= duration/2 ({0.5 * self.duration})",
               self.fade)

    def spec(self) -> str:
        return (f"sweep:{_num(self.f0)}:{_num(self.f1)}:{_num(self.duration)}:"
                f"amp={_num(self.amplitude)},mode={self.mode},law={self.law},fade={_num(self.fade)}")

    def instantaneous_frequency(self, t: float | np.ndarray) -> float | np.ndarray:
        """Instantaneous frequency f(t) (Hz) = d(phase)/dt / (2 pi), over 0 <= t <= duration."""
        return _evaluate(lambda s: self._phase(s)[1], t)

    def _phase(self, t):
        """Phase (rad) and instantaneous frequency (Hz), clamped to the sweep interval."""
        T = self.duration
        s = np.clip(t, 0.0, T)
        if self.law == "lin":
            k = (self.f1 - self.f0) / T
            return 2 * np.pi * (self.f0 * s + 0.5 * k * s**2), self.f0 + k * s
        r = math.log(self.f1 / self.f0) / T
        freq = self.f0 * np.exp(r * s)
        return 2 * np.pi * (freq - self.f0) / r, freq

    def _window(self, t):
        if self.fade == 0.0:
            inside = ((t >= 0) & (t <= self.duration)).astype(float)
            return inside, np.zeros_like(t)
        return _plateau(t, 1.0, 0.0, self.duration, self.fade)

    def _raw(self, t):
        """Un-windowed sweep and its exact time derivative."""
        phi, freq = self._phase(t)
        w = 2 * np.pi * freq
        if self.mode == "displacement":
            return self.amplitude * np.sin(phi), self.amplitude * w * np.cos(phi)
        T = self.duration
        if self.law == "lin":
            dfdt = (self.f1 - self.f0) / T
        else:
            dfdt = freq * math.log(self.f1 / self.f0) / T
        amp = self.amplitude / w
        return amp * np.sin(phi), self.amplitude * np.cos(phi) - amp * dfdt / freq * np.sin(phi)

    def _displacement(self, t):
        return self._window(t)[0] * self._raw(t)[0]

    def _velocity(self, t):
        w, dw = self._window(t)
        z, dz = self._raw(t)
        return w * dz + dw * z


def _periodic_spline(amplitudes: np.ndarray, k_lo: int, period: float, f_hi: float,
                     rng: np.random.Generator) -> CubicSpline:
    """Periodic cubic spline through ``sum_k A_k cos(2 pi k t / period + phi_k)`` (random phases),
    sampled by inverse FFT at ``_SAMPLES_PER_PERIOD`` knots per period of ``f_hi``."""
    m = 2 * math.ceil(0.5 * _SAMPLES_PER_PERIOD * f_hi * period)
    spectrum = np.zeros(m // 2 + 1, dtype=complex)
    phases = rng.uniform(0.0, 2 * np.pi, amplitudes.size)
    spectrum[k_lo:k_lo + amplitudes.size] = 0.5 * m * amplitudes * np.exp(1j * phases)
    samples = np.fft.irfft(spectrum, n=m)
    knots = np.linspace(0.0, period, m + 1)
    return CubicSpline(knots, np.append(samples, samples[0]), bc_type="periodic")


class _PeriodicRoad(Road):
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


@dataclass(frozen=True)
class BandLimitedWhiteNoise(_PeriodicRoad):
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
    kind: ClassVar[str] = "noise"
    _spline: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _positive("rms", self.rms)
        _positive("fmax", self.f_hi)
        _nonnegative("fmin", self.f_lo)
        _check(self.f_lo < self.f_hi, "fmin", f"< fmax ({self.f_hi})", self.f_lo)
        _positive("duration", self.duration)
        _seed(self.seed)
        T = self.duration
        k_lo, k_hi = max(1, math.ceil(self.f_lo * T)), math.floor(self.f_hi * T)
        _check(k_hi >= k_lo, "duration", ">= 1/(fmax - fmin) to hold one spectral line", T)
        n = k_hi - k_lo + 1
        amplitudes = np.full(n, self.rms * math.sqrt(2.0 / n))
        rng = np.random.default_rng(self.seed)
        object.__setattr__(self, "_spline", _periodic_spline(amplitudes, k_lo, T, self.f_hi, rng))

    def spec(self) -> str:
        return (f"noise:rms={_num(self.rms)},fmax={_num(self.f_hi)},fmin={_num(self.f_lo)},"
                f"seed={self.seed},duration={_num(self.duration)}")


def iso8608_psd(n: float | np.ndarray, road_class: str) -> float | np.ndarray:
    """ISO 8608 class mean displacement PSD Gd(n) = Gd(n0) (n / n0)^-2 (m^3) at n (cycles/m)."""
    g0 = _class_mean(road_class)
    return g0 * (np.asarray(n, dtype=float) / ISO8608_N0) ** -ISO8608_WAVINESS


def iso8608_class_bounds(road_class: str) -> tuple[float, float]:
    """Lower and upper Gd(n0) (m^3) of an ISO 8608 class: a factor 2 either side of its mean."""
    g0 = _class_mean(road_class)
    return 0.5 * g0, 2.0 * g0


def _class_mean(road_class: str) -> float:
    _check(isinstance(road_class, str) and road_class.upper() in ISO8608_CLASSES, "road class",
           "one of A, B, C, D, E, F, G, H", road_class)
    return ISO8608_CLASSES[road_class.upper()]


@dataclass(frozen=True)
class IsoRoad(_PeriodicRoad):
    """ISO 8608 random road of ``road_class`` (A .. H) driven at ``speed`` (m/s), from ``seed``.

    Sum of sinusoids at the spatial lines k / L inside :data:`ISO8608_BAND` with amplitudes
    ``sqrt(2 Gd(n_k) / L)`` and random phases, L = max(speed * duration, 10 / 0.011 m) so the
    lowest octave holds ten or more lines; the profile repeats after L. Converted to time through
    the speed.
    """

    road_class: str
    speed: float
    seed: int = 0
    duration: float = 60.0
    kind: ClassVar[str] = "iso"
    _spline: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _class_mean(self.road_class)
        object.__setattr__(self, "road_class", self.road_class.upper())
        _positive("speed", self.speed)
        _positive("duration", self.duration)
        _seed(self.seed)
        n_lo, n_hi = ISO8608_BAND
        length = max(self.speed * self.duration, _MIN_BINS_PER_N0 / n_lo)
        k = np.arange(math.ceil(n_lo * length), math.floor(n_hi * length) + 1)
        amplitudes = np.sqrt(2.0 * iso8608_psd(k / length, self.road_class) / length)
        rng = np.random.default_rng(self.seed)
        period = length / self.speed
        spline = _periodic_spline(amplitudes, int(k[0]), period, n_hi * self.speed, rng)
        object.__setattr__(self, "_spline", spline)

    def spec(self) -> str:
        return (f"iso:class={self.road_class},speed={_num(self.speed)},seed={self.seed},"
                f"duration={_num(self.duration)}")


@dataclass(frozen=True, eq=False)
class ProfileRoad(Road):
    """Measured or prescribed profile: samples of displacement (m) at increasing times (s).

    Interpolated by a monotone cubic (PCHIP: no overshoot between samples, continuous velocity);
    before the first sample and after the last the ram holds the end value at rest.
    """

    time: np.ndarray
    values: np.ndarray
    source: str | None = None
    """CSV file the profile came from (for the spec)."""
    speed: float | None = None
    """Speed (m/s) that converted a distance column to time, if any."""
    kind: ClassVar[str] = "csv"
    _spline: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.time, dtype=float)
        z = np.asarray(self.values, dtype=float)
        _check(t.ndim == 1 and t.size >= 2, "profile", "at least 2 samples", t.size)
        _check(z.shape == t.shape, "profile displacement", f"{t.size} samples like time", z.size)
        finite = bool(np.all(np.isfinite(t)) and np.all(np.isfinite(z)))
        _check(finite, "profile", "finite numbers", "NaN/inf")
        _check(bool(np.all(np.diff(t) > 0)), "profile time", "strictly increasing", "a non-increasing row")
        object.__setattr__(self, "time", t)
        object.__setattr__(self, "values", z)
        object.__setattr__(self, "_spline", PchipInterpolator(t, z, extrapolate=True))

    @classmethod
    def from_csv(cls, path: str | Path, speed: float | None = None) -> ProfileRoad:
        """Load ``time_s,displacement_m`` or ``distance_m,displacement_m`` (then ``speed`` m/s)."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ValueError(f"csv profile {str(path)!r} cannot be read: {exc.strerror}") from None
        rows = [r for r in csv.reader(text.splitlines()) if r and any(c.strip() for c in r)]
        header = [c.strip() for c in rows[0]] if rows else []
        forms = "header 'time_s,displacement_m' or 'distance_m,displacement_m'"
        _check(header in (["time_s", "displacement_m"], ["distance_m", "displacement_m"]),
               f"csv profile {str(path)!r}", forms, ",".join(header))
        by_distance = header[0] == "distance_m"
        if by_distance:
            _check(speed is not None, "speed", "given (> 0 m/s) for a distance_m profile", speed)
            _positive("speed", speed)  # type: ignore[arg-type]
        else:
            _check(speed is None, "speed", "omitted for a time_s profile", speed)
        data = []
        for line, row in enumerate(rows[1:], start=2):
            try:
                _check(len(row) == 2, "row", "2 columns", len(row))
                data.append((float(row[0]), float(row[1])))
            except ValueError:
                raise ValueError(f"csv profile {str(path)!r} line {line}: expected 2 numbers, got "
                                 f"{','.join(row)!r}") from None
        arr = np.array(data, dtype=float).reshape(-1, 2)
        x = arr[:, 0] / speed if by_distance else arr[:, 0]  # type: ignore[operator]
        try:
            return cls(x, arr[:, 1], source=str(path), speed=speed)
        except ValueError as exc:
            raise ValueError(f"csv profile {str(path)!r}: {exc}") from None

    @property
    def duration(self) -> float:
        return float(self.time[-1])

    def spec(self) -> str:
        _check(self.source is not None, "profile source", "a csv file to write a spec", None)
        return f"csv:{self.source}" + ("" if self.speed is None else f",speed={_num(self.speed)}")

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind, "spec": self.spec(), "duration": self.duration,
                "source": self.source, "speed": self.speed, "samples": int(self.time.size)}

    def _displacement(self, t):
        return self._spline(np.clip(t, self.time[0], self.time[-1]))

    def _velocity(self, t):
        inside = (t >= self.time[0]) & (t <= self.time[-1])
        return np.where(inside, self._spline(np.clip(t, self.time[0], self.time[-1]), 1), 0.0)


# --- command-line specs ------------------------------------------------------------------------

_FORMS = {
    "zero": "zero[:duration=T]",
    "step": "step:HEIGHT[:TIME[:RISE]] or step:height=H[,time=T,rise=R]",
    "steps": "steps:H1@T1,H2@T2,...[,rise=R]",
    "bump": "bump:height=H,length=L,speed=V[,start=S] or bump:height=H,duration=D[,start=S]",
    "pothole": "pothole:depth=H,width=W,speed=V[,edge=E,start=S] or "
               "pothole:depth=H,duration=D[,edge=E,start=S]",
    "sine": "sine:AMP:FREQ[:phase=P,duration=T] or sine:amp=A,freq=F",
    "sweep": "sweep:F0:F1:DURATION[:amp=A,mode=displacement|velocity,law=log|lin,fade=T]",
    "noise": "noise:rms=R,fmax=F[,fmin=F,seed=N,duration=T]",
    "iso": "iso:CLASS:SPEED[:seed=N,duration=T] or iso:class=C,speed=V[,seed=N,duration=T]",
    "csv": "csv:PATH[,speed=V]",
}
_POSITIONAL = {
    "zero": ("duration",), "step": ("height", "time", "rise"), "bump": ("height", "length", "speed"),
    "pothole": ("depth", "width", "speed"), "sine": ("amp", "freq"), "sweep": ("f0", "f1", "duration"),
    "noise": ("rms", "fmax"), "iso": ("class", "speed"),
}
_ALLOWED = {
    "zero": {"duration"}, "step": {"height", "time", "rise"},
    "bump": {"height", "length", "speed", "duration", "start"},
    "pothole": {"depth", "width", "speed", "duration", "edge", "start"},
    "sine": {"amp", "freq", "phase", "duration"},
    "sweep": {"f0", "f1", "duration", "amp", "mode", "law", "fade"},
    "noise": {"rms", "fmax", "fmin", "seed", "duration"},
    "iso": {"class", "speed", "seed", "duration"},
}
_REQUIRED = {"step": {"height"}, "bump": {"height"}, "pothole": {"depth"}, "sine": {"amp", "freq"},
             "sweep": {"f0", "f1", "duration"}, "noise": {"rms", "fmax"}, "iso": {"class", "speed"}}
_TEXT_KEYS = {"class", "mode", "law"}
_INT_KEYS = {"seed"}


class _SpecProblem(ValueError):
    """What is wrong with a spec; :func:`parse_road_spec` adds the spec and the allowed forms."""



def _spec_items(kind: str, rest: str) -> dict[str, Any]:
    """Split ARGS into keyword values, mapping positional items by :data:`_POSITIONAL`."""
    items = [i.strip() for i in re.split(r"[:,]", rest)] if rest else []
    if not all(items):
        raise _SpecProblem("empty item")
    values: dict[str, Any] = {}
    positional = _POSITIONAL[kind]
    keywords = False
    for i, item in enumerate(items):
        keywords = keywords or "=" in item
        if "=" in item:
            key, text = (s.strip() for s in item.split("=", 1))
        elif keywords:
            raise _SpecProblem(f"positional item {item!r} after keyword items")
        elif i < len(positional):
            key, text = positional[i], item
        else:
            raise _SpecProblem(f"too many positional items for {kind!r}")
        if key not in _ALLOWED[kind]:
            raise _SpecProblem(f"unknown key {key!r} for {kind!r} (allowed: "
                                    f"{', '.join(sorted(_ALLOWED[kind]))})")
        if key in values:
            raise _SpecProblem(f"key {key!r} given twice")
        values[key] = _spec_value(key, text)
    missing = _REQUIRED.get(kind, set()) - values.keys()
    if missing:
        raise _SpecProblem(f"missing {', '.join(sorted(missing))}")
    return values


def _spec_value(key: str, text: str) -> Any:
    if key in _TEXT_KEYS:
        return text
    try:
        return int(text) if key in _INT_KEYS else float(text)
    except ValueError:
        kind = "an integer" if key in _INT_KEYS else "a number"
        raise _SpecProblem(f"{key}={text!r} is not {kind}") from None


def _steps_from_spec(rest: str) -> StepSequence:
    steps, rise = [], {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        if item.startswith("rise="):
            rise = {"rise_time": _spec_value("rise", item[5:])}
            continue
        match = re.fullmatch(r"([^@]+)@([^@]+)", item)
        if not match:
            raise _SpecProblem(f"step {item!r} is not HEIGHT@TIME")
        height, time = (_spec_value("step", g) for g in match.groups())
        steps.append((time, height))
    if not steps:
        raise _SpecProblem("no steps given")
    return StepSequence(tuple(steps), **rise)


def _exclusive(v: dict[str, Any], a: str, b: str) -> bool:
    """True for the ``a`` form, False for the ``b`` form; exactly one must be given."""
    if (a in v) == (b in v):
        raise _SpecProblem(f"give either {a} (with speed) or {b}")
    return a in v


def parse_road_spec(spec: str) -> Road:
    """Road from a command-line spec (grammar in the module docstring), e.g. ``iso:C:20``.

    Raises ValueError naming the spec, the problem and the allowed forms.
    """
    kind, _, rest = str(spec).strip().partition(":")
    kind = kind.strip().lower()
    if kind not in _FORMS:
        why = "empty spec" if not kind else f"unknown kind {kind!r}"
        raise ValueError(f"road spec {spec!r}: {why}; allowed kinds: {', '.join(_FORMS)}; forms: "
                         + "; ".join(_FORMS.values()))
    try:
        return _parse(kind, rest)
    except ValueError as exc:
        raise ValueError(f"road spec {spec!r}: {exc}; allowed: {_FORMS[kind]}") from None


def _parse(kind: str, rest: str) -> Road:
    if kind == "csv":
        match = re.fullmatch(r"(.+?)(?:,speed=([^,]+))?", rest.strip())
        if not match:
            raise _SpecProblem("missing PATH")
        speed = None if match.group(2) is None else _spec_value("speed", match.group(2))
        return ProfileRoad.from_csv(match.group(1), speed=speed)
    if kind == "steps":
        return _steps_from_spec(rest)
    v = _spec_items(kind, rest.strip())
    if kind == "zero":
        return ZeroRoad(v.get("duration", 10.0))
    if kind == "step":
        return Step(v["height"], v.get("time", 0.5), v.get("rise", 0.05))
    if kind == "bump":
        start = v.get("start", 0.5)
        if _exclusive(v, "length", "duration"):
            if "speed" not in v:
                raise _SpecProblem("length needs speed")
            return CosineBump.at_speed(v["height"], v["length"], v["speed"], start)
        return CosineBump(v["height"], v["duration"], start)
    if kind == "pothole":
        start = v.get("start", 0.5)
        if _exclusive(v, "width", "duration"):
            if "speed" not in v:
                raise _SpecProblem("width needs speed")
            return Pothole.at_speed(v["depth"], v["width"], v["speed"], v.get("edge"), start)
        return Pothole(v["depth"], v["duration"], v.get("edge", 0.25 * v["duration"]), start)
    if kind == "sine":
        return Sine(v["amp"], v["freq"], v.get("phase", 0.0), v.get("duration", 10.0))
    if kind == "sweep":
        return SineSweep(v["f0"], v["f1"], v["duration"], v.get("amp", 0.005),
                         v.get("mode", "displacement"), v.get("law", "log"), v.get("fade", 0.5))
    if kind == "noise":
        return BandLimitedWhiteNoise(v["rms"], v["fmax"], v.get("fmin", 0.0), v.get("seed", 0),
                                     v.get("duration", 60.0))
    return IsoRoad(v["class"], v["speed"], v.get("seed", 0), v.get("duration", 60.0))


# --- spectra -----------------------------------------------------------------------------------

def road_psd(road: Road, t_end: float, fs: float, nperseg: int | None = None):
    """One-sided displacement PSD (m^2/Hz) of ``road`` sampled at ``fs`` (Hz) over [0, t_end) s.

    Welch, Hann window, 50 % overlap, ``nperseg`` default: a quarter of the record. Returns
    ``(f, psd)``; for a road at speed v the spatial PSD is ``Gd(n = f / v) = psd * v``.
    """
    _positive("t_end", t_end)
    _positive("fs", fs)
    n = int(round(t_end * fs))
    _check(n >= 16, "t_end * fs", ">= 16 samples", n)
    seg = max(16, n // 4) if nperseg is None else nperseg
    _check(isinstance(seg, int) and 16 <= seg <= n, "nperseg", f"an integer in 16 .. {n}", seg)
    z = np.asarray(road.displacement(np.arange(n) / fs))
    return welch(z, fs=fs, nperseg=seg, detrend="constant")


def plot_iso_road_psd(road: IsoRoad, t_end: float | None = None, fs: float | None = None, ax=None):
    """Plot the generated road's spatial PSD Gd(n) against its ISO 8608 class band; returns the axes.

    Sampling defaults: the road's duration, 8 samples per shortest wavelength. Without ``ax`` a
    new matplotlib Figure is made (no pyplot state).
    """
    from matplotlib.figure import Figure

    n_lo, n_hi = ISO8608_BAND
    fs = 8.0 * n_hi * road.speed if fs is None else fs
    t_end = road.duration if t_end is None else t_end
    nperseg = min(int(t_end * fs), int(8 * fs / (n_lo * road.speed)))  # 8 periods of n_lo
    f, p = road_psd(road, t_end, fs, nperseg=nperseg)
    n, gd = f[1:] / road.speed, p[1:] * road.speed
    if ax is None:
        ax = Figure(figsize=(6.0, 4.0)).add_subplot()
    lower, upper = iso8608_class_bounds(road.road_class)
    band = np.geomspace(n_lo, n_hi, 50)
    shape = (band / ISO8608_N0) ** -ISO8608_WAVINESS
    ax.fill_between(band, lower * shape, upper * shape, alpha=0.25,
                    label=f"class {road.road_class} band")
    ax.loglog(band, iso8608_psd(band, road.road_class), "k--", label="class mean Gd(n0) (n/n0)^-2")
    ax.loglog(n, gd, lw=0.8, label=f"generated, seed {road.seed}")
    ax.set(xlim=(0.5 * n_lo, 2 * n_hi), xlabel="spatial frequency n (cycles/m)",
           ylabel="Gd(n) (m^3)", title=f"ISO 8608 class {road.road_class} at {road.speed:g} m/s")
    ax.legend()
    return ax


@dataclass(frozen=True)
class FadeIn(Road):
    """``road`` faded in from zero over ``fade`` seconds with a half-cosine window, so that a run
    that starts at rest on the ram sees no jump in displacement or velocity."""

    road: Road
    fade: float = 0.5
    kind: ClassVar[str] = "fade"

    def __post_init__(self) -> None:
        _positive("fade", self.fade)

    @property
    def duration(self) -> float:  # type: ignore[override]
        return self.road.duration

    def spec(self) -> str:
        return self.road.spec()

    def _window(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.clip(t / self.fade, 0.0, 1.0)
        w = 0.5 * (1.0 - np.cos(np.pi * s))
        dw = np.where((t > 0) & (t < self.fade), 0.5 * np.pi / self.fade * np.sin(np.pi * s), 0.0)
        return w, dw

    def _displacement(self, t: np.ndarray) -> np.ndarray:
        w, _ = self._window(t)
        return w * self.road.displacement(t)

    def _velocity(self, t: np.ndarray) -> np.ndarray:
        w, dw = self._window(t)
        return w * self.road.velocity(t) + dw * self.road.displacement(t)
