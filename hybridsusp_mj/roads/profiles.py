"""Deterministic road kinds: flat, step, staircase, bump, pothole, sine, sine sweep.

Closed forms throughout, so ``velocity`` is the exact derivative of ``displacement``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from hybridsusp_mj.roads.base import (
    SETTLE_TIME,
    Road,
    check,
    check_finite,
    check_nonnegative,
    check_positive,
    evaluate,
    number_text,
    plateau,
    ramp,
)
from hybridsusp_mj.roads.registry import Key, road_kind

__all__ = ["ZeroRoad", "Step", "StepSequence", "CosineBump", "Pothole", "Sine", "SineSweep"]


@road_kind("zero", "flat road", Key("duration", "s", positional=True))
@dataclass(frozen=True)
class ZeroRoad(Road):
    """Flat road: the ram stays at zero (static equilibrium runs, free decay tests)."""

    duration: float = 10.0
    """Simulation length (s)."""

    def __post_init__(self) -> None:
        check_positive("duration", self.duration)

    def spec(self) -> str:
        return f"zero:duration={number_text(self.duration)}"

    def _displacement(self, t):
        return np.zeros_like(t)

    def _velocity(self, t):
        return np.zeros_like(t)


@road_kind(
    "step", "half-cosine step",
    Key("height", "m", required=True, positional=True),
    Key("time", "s", positional=True),
    Key("rise", "s", field_name="rise_time", positional=True),
)
@dataclass(frozen=True)
class Step(Road):
    """Step of ``height`` (m) with a half-cosine rise from ``time`` to ``time + rise_time`` (s).

    The smooth rise keeps the ram velocity finite (peak ``pi * height / (2 * rise_time)``), as a
    real ram's would be.
    """

    transient = True

    height: float
    time: float = 0.5
    rise_time: float = 0.05

    def __post_init__(self) -> None:
        check_finite("height", self.height)
        check_nonnegative("time", self.time)
        check_positive("rise_time", self.rise_time)

    @property
    def duration(self) -> float:
        return self.time + self.rise_time + SETTLE_TIME

    def spec(self) -> str:
        return (f"step:height={number_text(self.height)},time={number_text(self.time)},"
                f"rise={number_text(self.rise_time)}")

    def _displacement(self, t):
        return self.height * ramp((t - self.time) / self.rise_time)[0]

    def _velocity(self, t):
        return self.height * ramp((t - self.time) / self.rise_time)[1] / self.rise_time


def _read_steps(kind, rest: str) -> dict[str, Any]:
    """``H1@T1,H2@T2,...`` with ``rise=R`` anywhere among them; empty items are skipped."""
    steps, values = [], {}
    height_or_time = Key("step", "m or s")
    for item in filter(None, (s.strip() for s in rest.split(","))):
        if item.startswith("rise="):
            values["rise"] = kind.key("rise").parse(item[len("rise="):])
            continue
        match = re.fullmatch(r"([^@]+)@([^@]+)", item)
        if not match:
            raise ValueError(f"step {item!r} is not HEIGHT@TIME")
        height, time = (height_or_time.parse(g) for g in match.groups())
        steps.append((time, height))
    if not steps:
        raise ValueError("no steps given")
    return {"steps": tuple(steps), **values}


@road_kind(
    "steps", "staircase of half-cosine steps to height Hi (m) at time Ti (s)",
    Key("rise", "s", field_name="rise_time"),
    reader=_read_steps, usage="steps:H1@T1,H2@T2,...[,rise=R]",
)
@dataclass(frozen=True)
class StepSequence(Road):
    """Staircase: at each ``(time, height)`` the ram moves to ``height`` (m) with a half-cosine
    rise of ``rise_time`` (s), starting from zero. Times must be increasing and at least one
    rise time apart, so the rises do not overlap."""

    transient = True

    steps: tuple[tuple[float, float], ...]
    rise_time: float = 0.05

    def __post_init__(self) -> None:
        check(len(self.steps) > 0, "steps", "a non-empty list of (time, height)", self.steps)
        object.__setattr__(self, "steps", tuple((float(t), float(h)) for t, h in self.steps))
        check_positive("rise_time", self.rise_time)
        for t, h in self.steps:
            check_nonnegative("step time", t)
            check_finite("step height", h)
        times = [t for t, _ in self.steps]
        check(all(b - a >= self.rise_time for a, b in zip(times, times[1:])),
               "step times", f"increasing and at least rise_time={self.rise_time} s apart", times)

    @property
    def duration(self) -> float:
        return self.steps[-1][0] + self.rise_time + SETTLE_TIME

    def spec(self) -> str:
        items = ",".join(f"{number_text(h)}@{number_text(t)}" for t, h in self.steps)
        return f"steps:{items},rise={number_text(self.rise_time)}"

    def _jumps(self):
        previous = 0.0
        for t, h in self.steps:
            yield t, h - previous
            previous = h

    def _displacement(self, t):
        return sum((dh * ramp((t - ti) / self.rise_time)[0] for ti, dh in self._jumps()),
                   np.zeros_like(t))

    def _velocity(self, t):
        return sum((dh * ramp((t - ti) / self.rise_time)[1] / self.rise_time
                    for ti, dh in self._jumps()), np.zeros_like(t))


@road_kind(
    "bump", "one-period cosine bump",
    Key("height", "m", required=True, positional=True),
    Key("length", "m", positional=True),
    Key("speed", "m/s", positional=True),
    Key("duration", "s", field_name="bump_duration"),
    Key("start", "s"),
    forms=(("length", "speed"), ("duration",)),
    build=lambda values: (CosineBump.at_speed(**values) if "length" in values
                          else CosineBump(**values)),
)
@dataclass(frozen=True)
class CosineBump(Road):
    """One-period cosine bump ``height/2 (1 - cos(2 pi (t - start) / duration))`` (m), zero outside.

    Use :meth:`at_speed` for a bump of a given length (m) driven over at a speed (m/s).
    """

    transient = True

    height: float
    bump_duration: float
    start: float = 0.5

    def __post_init__(self) -> None:
        check_positive("height", self.height)
        check_positive("duration", self.bump_duration)
        check_nonnegative("start", self.start)

    @classmethod
    def at_speed(cls, height: float, length: float, speed: float, **fields: Any) -> CosineBump:
        """Bump of ``length`` (m) passed at ``speed`` (m/s): lasts ``length / speed``; ``fields``:
        the others (``start``)."""
        check_positive("length", length)
        check_positive("speed", speed)
        return cls(height, length / speed, **fields)

    @property
    def duration(self) -> float:
        return self.start + self.bump_duration + SETTLE_TIME

    def spec(self) -> str:
        return (f"bump:height={number_text(self.height)},duration={number_text(self.bump_duration)},"
                f"start={number_text(self.start)}")

    def _displacement(self, t):
        return plateau(t, self.height, self.start, self.bump_duration, 0.5 * self.bump_duration)[0]

    def _velocity(self, t):
        return plateau(t, self.height, self.start, self.bump_duration, 0.5 * self.bump_duration)[1]


@road_kind(
    "pothole", "pothole with half-cosine edges",
    Key("depth", "m", required=True, positional=True),
    Key("width", "m", positional=True),
    Key("speed", "m/s", positional=True),
    Key("duration", "s", field_name="pothole_duration"),
    Key("edge", "s, or m with width; default a quarter of the pothole"),
    Key("start", "s"),
    forms=(("width", "speed"), ("duration",)),
    build=lambda values: Pothole.at_speed(**values) if "width" in values else Pothole(**values),
)
@dataclass(frozen=True)
class Pothole(Road):
    """Pothole of ``depth`` (m, > 0, the ram goes down) lasting ``pothole_duration`` (s): a half-cosine
    edge of ``edge`` s down (default a quarter of the pothole), a flat bottom, a half-cosine edge
    back up. ``edge = duration/2`` is a cosine dip. Use :meth:`at_speed` for a width (m) passed at
    a speed (m/s)."""

    transient = True

    depth: float
    pothole_duration: float
    edge: float | None = None
    start: float = 0.5

    def __post_init__(self) -> None:
        check_positive("depth", self.depth)
        check_positive("duration", self.pothole_duration)
        if self.edge is None:
            object.__setattr__(self, "edge", 0.25 * self.pothole_duration)
        check_positive("edge", self.edge)
        half = 0.5 * self.pothole_duration
        check(self.edge <= half, "edge", f"<= half the pothole ({half})", self.edge)
        check_nonnegative("start", self.start)

    @classmethod
    def at_speed(cls, depth: float, width: float, speed: float, edge: float | None = None,
                 **fields: Any) -> Pothole:
        """Pothole ``width`` (m) wide with edges ``edge`` (m, default width/4) at ``speed`` (m/s);
        ``fields``: the others (``start``)."""
        check_positive("width", width)
        check_positive("speed", speed)
        if edge is not None:
            check_positive("edge", edge)
        return cls(depth, width / speed, None if edge is None else edge / speed, **fields)

    @property
    def duration(self) -> float:
        return self.start + self.pothole_duration + SETTLE_TIME

    def spec(self) -> str:
        return (f"pothole:depth={number_text(self.depth)},"
                f"duration={number_text(self.pothole_duration)},edge={number_text(self.edge)},"
                f"start={number_text(self.start)}")

    def _displacement(self, t):
        return plateau(t, -self.depth, self.start, self.pothole_duration, self.edge)[0]

    def _velocity(self, t):
        return plateau(t, -self.depth, self.start, self.pothole_duration, self.edge)[1]


@road_kind(
    "sine", "steady sine",
    Key("amp", "m", field_name="amplitude", required=True, positional=True),
    Key("freq", "Hz", field_name="frequency", required=True, positional=True),
    Key("phase", "rad"),
    Key("duration", "s"),
)
@dataclass(frozen=True)
class Sine(Road):
    """Steady sine ``amplitude * sin(2 pi frequency t + phase)`` (m), defined for all t."""

    amplitude: float
    frequency: float
    phase: float = 0.0
    duration: float = 10.0

    def __post_init__(self) -> None:
        check_positive("amplitude", self.amplitude)
        check_positive("frequency", self.frequency)
        check_finite("phase", self.phase)
        check_positive("duration", self.duration)

    @property
    def highest_frequency(self) -> float:
        """Highest frequency (Hz) in the road's content."""
        return self.frequency

    def spec(self) -> str:
        return (f"sine:amp={number_text(self.amplitude)},freq={number_text(self.frequency)},"
                f"phase={number_text(self.phase)},duration={number_text(self.duration)}")

    def _displacement(self, t):
        return self.amplitude * np.sin(2 * np.pi * self.frequency * t + self.phase)

    def _velocity(self, t):
        w = 2 * np.pi * self.frequency
        return self.amplitude * w * np.cos(w * t + self.phase)


@road_kind(
    "sweep", "sine sweep",
    Key("f0", "Hz", required=True, positional=True),
    Key("f1", "Hz", required=True, positional=True),
    Key("duration", "s", required=True, positional=True),
    Key("amp", "m, or m/s in velocity mode", field_name="amplitude"),
    Key("mode", "displacement|velocity", value_type=str),
    Key("law", "log|lin", value_type=str),
    Key("fade", "s"),
)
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

    def __post_init__(self) -> None:
        check_positive("f0", self.f0)
        check_positive("f1", self.f1)
        check_positive("duration", self.duration)
        check_positive("amplitude", self.amplitude)
        check(self.mode in ("displacement", "velocity"), "mode", "'displacement' or 'velocity'",
               self.mode)
        check(self.law in ("lin", "log"), "law", "'lin' or 'log'", self.law)
        check(self.law == "lin" or self.f0 != self.f1, "f1", "different from f0 for a log sweep",
               self.f1)
        check_nonnegative("fade", self.fade)
        check(self.fade <= 0.5 * self.duration, "fade", f"<= duration/2 ({0.5 * self.duration})",
               self.fade)

    @property
    def highest_frequency(self) -> float:
        """Highest frequency (Hz) in the road's content."""
        return max(self.f0, self.f1)

    def spec(self) -> str:
        return (f"sweep:{number_text(self.f0)}:{number_text(self.f1)}:{number_text(self.duration)}:"
                f"amp={number_text(self.amplitude)},mode={self.mode},law={self.law},fade={number_text(self.fade)}")

    def instantaneous_frequency(self, t: float | np.ndarray) -> float | np.ndarray:
        """Instantaneous frequency f(t) (Hz) = d(phase)/dt / (2 pi), over 0 <= t <= duration."""
        return evaluate(lambda s: self._phase(s)[1], t)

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
        return plateau(t, 1.0, 0.0, self.duration, self.fade)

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


