"""ISO 8608 random roads: the class table, the reference PSD, and the road of a class at a speed.

One-sided displacement PSD ``Gd(n) = Gd(n0) (n / n0)^-w`` with ``n0 = 0.1`` cycles/m and
waviness ``w = 2`` (standard); the class means ``Gd(n0)`` are 16e-6 m^3 (A) times 4 per class up
to H (standard). A class spans a factor 2 either side of its mean: the boundaries sit at the
geometric means between neighbouring classes (the standard leaves A open below and H open
above). Profiles are generated over the spatial band 0.011 .. 2.83 cycles/m (the band ISO 8608
classifies over; wavelengths 90 m .. 0.35 m) and converted to time with ``f = n * speed`` and
``G(f) = Gd(n) / speed``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hybridsusp_mj.roads.base import check, check_positive, check_seed, number_text
from hybridsusp_mj.roads.registry import Key, road_kind
from hybridsusp_mj.roads.spectral import PeriodicRoad, check_spline_size, periodic_spline

__all__ = [
    "IsoRoad",
    "ISO8608_N0",
    "ISO8608_WAVINESS",
    "ISO8608_BAND",
    "ISO8608_CLASSES",
    "iso8608_psd",
    "iso8608_class_bounds",
]

ISO8608_N0 = 0.1
"""Reference spatial frequency n0 (cycles/m), ISO 8608."""
ISO8608_WAVINESS = 2.0
"""Waviness w of the fitted PSD Gd(n0) (n / n0)^-w, ISO 8608."""
ISO8608_BAND = (0.011, 2.83)
"""Spatial frequency band (cycles/m) of the generated profiles: the ISO 8608 classification band."""
ISO8608_CLASSES = {c: 16e-6 * 4.0**i for i, c in enumerate("ABCDEFGH")}
"""Geometric mean Gd(n0) (m^3) of each ISO 8608 class: A 16e-6, B 64e-6, ... H 262144e-6."""

MIN_LINES_PER_LOWEST_BAND = 10
"""An ISO profile is at least 10 / n_lo long so its lowest octave holds ten or more lines."""


def iso8608_psd(n: float | np.ndarray, road_class: str) -> float | np.ndarray:
    """ISO 8608 class mean displacement PSD Gd(n) = Gd(n0) (n / n0)^-2 (m^3) at n (cycles/m)."""
    g0 = _class_mean(road_class)
    return g0 * (np.asarray(n, dtype=float) / ISO8608_N0) ** -ISO8608_WAVINESS


def iso8608_class_bounds(road_class: str) -> tuple[float, float]:
    """Lower and upper Gd(n0) (m^3) of an ISO 8608 class: a factor 2 either side of its mean."""
    g0 = _class_mean(road_class)
    return 0.5 * g0, 2.0 * g0


def _class_mean(road_class: str) -> float:
    check(isinstance(road_class, str) and road_class.upper() in ISO8608_CLASSES, "road class",
           "one of A, B, C, D, E, F, G, H", road_class)
    return ISO8608_CLASSES[road_class.upper()]


@road_kind(
    "iso", "ISO 8608 random road",
    Key("class", "A .. H", value_type=str, field_name="road_class", required=True, positional=True),
    Key("speed", "m/s", required=True, positional=True),
    Key("seed", "integer", value_type=int),
    Key("duration", "s"),
)
@dataclass(frozen=True)
class IsoRoad(PeriodicRoad):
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
    _spline: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _class_mean(self.road_class)
        object.__setattr__(self, "road_class", self.road_class.upper())
        check_positive("speed", self.speed)
        check_positive("duration", self.duration)
        check_seed(self.seed)
        n_lo, n_hi = ISO8608_BAND
        length = max(self.speed * self.duration, MIN_LINES_PER_LOWEST_BAND / n_lo)
        check_spline_size(n_hi * self.speed, length / self.speed)
        k = np.arange(math.ceil(n_lo * length), math.floor(n_hi * length) + 1)
        amplitudes = np.sqrt(2.0 * iso8608_psd(k / length, self.road_class) / length)
        rng = np.random.default_rng(self.seed)
        period = length / self.speed
        spline = periodic_spline(amplitudes, int(k[0]), period, n_hi * self.speed, rng)
        object.__setattr__(self, "_spline", spline)

    def spec(self) -> str:
        return (f"iso:class={self.road_class},speed={number_text(self.speed)},seed={self.seed},"
                f"duration={number_text(self.duration)}")


