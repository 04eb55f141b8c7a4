"""The road interface: vertical ram displacement and velocity against time, vectorised over t.

Also the pieces every kind shares: one-line parameter checks, the half-cosine ramp, and the
fade-in window a scenario puts around every road.
"""

from __future__ import annotations

import math
import numbers
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np

__all__ = ["Road", "FadeIn", "SETTLE_TIME"]

SETTLE_TIME = 3.0
"""Duration hint after the last event of a discrete road (s): several periods of the ~1 Hz body
mode (assumption)."""


def check(ok: bool, name: str, valid: str, value: Any) -> None:
    """Raise the one-line ValueError that names the parameter and its valid range."""
    if not ok:
        raise ValueError(f"{name} must be {valid}, got {value!r}")


def check_finite(name: str, value: float) -> None:
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)
    check(ok, name, "a finite number", value)


def check_positive(name: str, value: float) -> None:
    check_finite(name, value)
    check(value > 0, name, "> 0", value)


def check_nonnegative(name: str, value: float) -> None:
    check_finite(name, value)
    check(value >= 0, name, ">= 0", value)


def check_seed(value: int) -> None:
    check(isinstance(value, numbers.Integral) and value >= 0, "seed", "an integer >= 0", value)


def number_text(x: float) -> str:
    """Shortest text that parses back to the same float."""
    return repr(float(x))


def ramp(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half-cosine ramp 0 -> 1 over s in [0, 1] and its derivative d/ds (finite, zero at both ends)."""
    sc = np.clip(s, 0.0, 1.0)
    inside = (s > 0.0) & (s < 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * sc)), np.where(inside, 0.5 * np.pi * np.sin(np.pi * sc), 0.0)


def plateau(t: np.ndarray, level: float, start: float, duration: float, edge: float):
    """Half-cosine up over ``edge``, flat at ``level``, half-cosine back down; (z, dz/dt)."""
    up, dup = ramp((t - start) / edge)
    down, ddown = ramp((t - (start + duration - edge)) / edge)
    return level * (up - down), level * (dup - ddown) / edge


class Road(ABC):
    """Vertical ram displacement z(t) (m) and velocity dz/dt (m/s), vectorised over t (s)."""

    kind: ClassVar[str]
    """Spec keyword of the road kind (``step``, ``iso`` ...)."""
    duration: float
    """Suggested simulation length (s) that covers the road's content (a field or a property)."""
    transient: ClassVar[bool] = False
    """An event road (step, bump, pothole): its content starts right after the fade-in, so the
    metrics of a run leave out only the fade-in."""

    def displacement(self, t: float | np.ndarray) -> float | np.ndarray:
        """Ram displacement (m) at time(s) ``t`` (s); a float for a scalar ``t``."""
        return evaluate(self._displacement, t)

    def velocity(self, t: float | np.ndarray) -> float | np.ndarray:
        """Ram velocity (m/s) at time(s) ``t`` (s): the exact derivative of :meth:`displacement`."""
        return evaluate(self._velocity, t)

    @abstractmethod
    def spec(self) -> str:
        """Spec string that :func:`~hybridsusp_mj.roads.parse_road_spec` turns back into an equal road."""

    def describe(self) -> dict[str, Any]:
        """JSON-ready record of the road for a stored scenario (kind, spec, parameters)."""
        names = [f.name for f in fields(self) if f.init and f.repr]  # type: ignore[arg-type]
        params = {name: getattr(self, name) for name in names}
        return {"kind": self.kind, "spec": self.spec(), "duration": self.duration, **params}

    @abstractmethod
    def _displacement(self, t: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def _velocity(self, t: np.ndarray) -> np.ndarray: ...


def evaluate(fn: Callable[[np.ndarray], np.ndarray], t: float | np.ndarray) -> float | np.ndarray:
    arr = np.asarray(t, dtype=float)
    out = np.asarray(fn(arr), dtype=float)
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class FadeIn(Road):
    """``road`` faded in from zero over ``fade`` seconds with a half-cosine window, so that a run
    that starts at rest on the ram sees no jump in displacement or velocity."""

    road: Road
    fade: float = 0.5
    kind: ClassVar[str] = "fade"

    def __post_init__(self) -> None:
        check_positive("fade", self.fade)

    @property
    def duration(self) -> float:  # type: ignore[override]
        return self.road.duration

    def spec(self) -> str:
        return self.road.spec()

    def _window(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Window 0 -> 1 over [0, fade] and its time derivative."""
        w, dw_ds = ramp(t / self.fade)
        return w, dw_ds / self.fade

    def _displacement(self, t: np.ndarray) -> np.ndarray:
        w, _ = self._window(t)
        return w * self.road.displacement(t)

    def _velocity(self, t: np.ndarray) -> np.ndarray:
        w, dw = self._window(t)
        return w * self.road.velocity(t) + dw * self.road.displacement(t)
