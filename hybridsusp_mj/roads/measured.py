"""Measured or prescribed road profiles: samples of displacement, from arrays or a CSV file."""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import PchipInterpolator

from hybridsusp_mj.roads.base import Road, check, check_positive, number_text
from hybridsusp_mj.roads.registry import Key, road_kind
from hybridsusp_mj.safe_read import MAX_JSON_BYTES, ReadError, read_text

__all__ = ["ProfileRoad", "MAX_CSV_BYTES"]

MAX_CSV_BYTES = MAX_JSON_BYTES
"""Largest road CSV file read (64 MiB, some million rows): checked by size before reading."""


def _read_csv(kind, rest: str) -> dict[str, Any]:
    """The whole rest is the path, but for a trailing ``,speed=V``."""
    match = re.fullmatch(r"(.+?)(?:,speed=([^,]+))?", rest.strip())
    if not match:
        raise ValueError("missing PATH")
    path, speed = match.groups()
    return {"path": path} if speed is None else {"path": path, "speed": kind.key("speed").parse(speed)}


@road_kind(
    "csv", "measured profile from a CSV file",
    Key("speed", "m/s, for a distance_m column"),
    reader=_read_csv, usage="csv:PATH[,speed=V]",
    build=lambda values: ProfileRoad.from_csv(**values),
)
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
    _spline: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.time, dtype=float)
        z = np.asarray(self.values, dtype=float)
        check(t.ndim == 1 and t.size >= 2, "profile", "at least 2 samples", t.size)
        check(z.shape == t.shape, "profile displacement", f"{t.size} samples like time", z.size)
        finite = bool(np.all(np.isfinite(t)) and np.all(np.isfinite(z)))
        check(finite, "profile", "finite numbers", "NaN/inf")
        check(bool(np.all(np.diff(t) > 0)), "profile time", "strictly increasing", "a non-increasing row")
        object.__setattr__(self, "time", t)
        object.__setattr__(self, "values", z)
        object.__setattr__(self, "_spline", PchipInterpolator(t, z, extrapolate=True))

    @classmethod
    def from_csv(cls, path: str | Path, speed: float | None = None) -> ProfileRoad:
        """Load ``time_s,displacement_m`` or ``distance_m,displacement_m`` (then ``speed`` m/s)."""
        path = Path(path)
        try:
            text = read_text(path, "csv profile", MAX_CSV_BYTES)  # a byte-order mark is no part of the header
        except ReadError as exc:
            verb = "" if exc.reason.startswith(("is not UTF-8", "has ")) else "cannot be read: "
            raise ValueError(f"csv profile {str(path)!r} {verb}{exc.reason}") from None
        rows = [r for r in csv.reader(text.splitlines()) if r and any(c.strip() for c in r)]
        header = [c.strip() for c in rows[0]] if rows else []
        forms = "header 'time_s,displacement_m' or 'distance_m,displacement_m'"
        check(header in (["time_s", "displacement_m"], ["distance_m", "displacement_m"]),
               f"csv profile {str(path)!r}", forms, ",".join(header))
        by_distance = header[0] == "distance_m"
        if by_distance:
            check(speed is not None, "speed", "given (> 0 m/s) for a distance_m profile", speed)
            check_positive("speed", speed)  # type: ignore[arg-type]
        else:
            check(speed is None, "speed", "omitted for a time_s profile", speed)
        data = []
        for line, row in enumerate(rows[1:], start=2):
            try:
                check(len(row) == 2, "row", "2 columns", len(row))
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
        check(self.source is not None, "profile source", "a csv file to write a spec", None)
        return f"csv:{self.source}" + ("" if self.speed is None else f",speed={number_text(self.speed)}")

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind, "spec": self.spec(), "duration": self.duration,
                "source": self.source, "speed": self.speed, "samples": int(self.time.size)}

    def _displacement(self, t):
        return self._spline(np.clip(t, self.time[0], self.time[-1]))

    def _velocity(self, t):
        inside = (t >= self.time[0]) & (t <= self.time[-1])
        return np.where(inside, self._spline(np.clip(t, self.time[0], self.time[-1]), 1), 0.0)


