"""Measured records for identification: CSV with named columns in SI units, read and checked.

A record is one uniformly sampled time series (``time`` in s, first column or anywhere) with one
column per signal. The actuator needs ``u`` (valve voltage, V) and ``x_r`` (rod stroke, m) and
uses ``p_c`` (cylinder pressure, Pa) where present; the damper needs ``v`` (strut velocity,
m/s, extension positive), ``F_d`` (damper force, N, resisting extension positive) and the valve
current commands ``i_c_cmd``, ``i_r_cmd`` (A). The project's own ``signals.csv`` names
(``valve_voltage``, ``actuator_pos``, ``cylinder_pressure``) are read as ``u``, ``x_r``, ``p_c``.
The format is documented in docs/identification.md.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hybridsusp_mj.atomic_files import write_text_atomic

__all__ = ["ACTUATOR_COLUMNS", "DAMPER_COLUMNS", "Record", "read_record", "write_record"]

ACTUATOR_COLUMNS = {"required": ("u", "x_r"), "optional": ("p_c",)}
"""Columns of an actuator record (SI units: V, m, Pa)."""
DAMPER_COLUMNS = {"required": ("v", "F_d", "i_c_cmd", "i_r_cmd"), "optional": ()}
"""Columns of a damper record (SI units: m/s, N, A, A)."""
ALIASES = {"valve_voltage": "u", "actuator_pos": "x_r", "cylinder_pressure": "p_c"}
"""The project's ``signals.csv`` names and the record columns they stand for."""
_COLUMNS = {"actuator": ACTUATOR_COLUMNS, "damper": DAMPER_COLUMNS}


@dataclass(frozen=True)
class Record:
    """A uniformly sampled record: ``time`` (s, from 0) and its signals by name (SI units)."""

    time: np.ndarray
    signals: dict[str, np.ndarray]
    source: str = "record"

    @property
    def dt(self) -> float:
        """Sample period (s)."""
        return float(self.time[1] - self.time[0])

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    def __contains__(self, name: str) -> bool:
        return name in self.signals


def read_record(path: Path, kind: str) -> Record:
    """Read and check a record CSV for ``kind`` ("actuator" or "damper"); ValueError in one line
    naming the file and what is wrong (missing column, non-number, uneven sampling, ...)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValueError(f"data file {path} does not exist") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"data file {path} is not UTF-8 text ({exc.reason})") from None
    rows = [row for row in csv.reader(io.StringIO(text)) if row and not row[0].lstrip().startswith("#")]
    if len(rows) < 3:
        raise ValueError(f"data file {path}: needs a header line and at least two rows of numbers")
    header = [ALIASES.get(name.strip(), name.strip()) for name in rows[0]]
    if len(set(header)) != len(header):
        raise ValueError(f"data file {path}: repeated column names in {rows[0]}")
    try:
        table = np.array([[float(x) for x in row] for row in rows[1:]], dtype=float)
    except ValueError as exc:
        raise ValueError(f"data file {path}: {exc} (every cell after the header must be a number)") from None
    except TypeError:
        raise ValueError(f"data file {path}: rows of unequal length") from None
    if table.ndim != 2 or table.shape[1] != len(header):
        raise ValueError(f"data file {path}: every row needs {len(header)} cells, as the header")
    return check_record(Record(time=table[:, header.index("time")] if "time" in header else np.empty(0),
                               signals={h: table[:, i] for i, h in enumerate(header) if h != "time"},
                               source=str(path)), kind)


def check_record(record: Record, kind: str) -> Record:
    """The record with time from 0, if it has the columns of ``kind``, finite values and an even
    sampling; else ValueError."""
    where = f"data {record.source}"
    columns = _COLUMNS[kind]
    if record.time.size == 0:
        raise ValueError(f"{where}: no 'time' column (s)")
    missing = [c for c in columns["required"] if c not in record.signals]
    if missing:
        raise ValueError(f"{where}: missing column(s) {missing} for the {kind}; it needs "
                         f"{list(columns['required'])} and reads {list(columns['optional'])} (SI units)")
    used = {n: v for n, v in record.signals.items() if n in columns["required"] + columns["optional"]}
    for name, values in [("time", record.time), *used.items()]:
        if not np.all(np.isfinite(values)):
            raise ValueError(f"{where}: column {name!r} has a non-finite value at row "
                             f"{int(np.argmin(np.isfinite(values))) + 1}")
    steps = np.diff(record.time)
    dt = float(f"{float(np.median(steps)):.12g}")  # the period as written, not its float difference
    if not dt > 0 or np.max(np.abs(steps - dt)) > 1e-6 * max(dt, 1e-12) + 1e-9:
        raise ValueError(f"{where}: time must rise in even steps (median {dt:g} s, worst "
                         f"{float(np.max(np.abs(steps - dt))):g} s off); resample the record first")
    time = record.time - record.time[0]
    if not math.isfinite(dt) or time.size < 20:
        raise ValueError(f"{where}: needs at least 20 samples, has {time.size}")
    return Record(time=dt * np.arange(time.size), signals=used, source=record.source)


def write_record(path: Path, time: np.ndarray, signals: dict[str, np.ndarray], comment: str = "") -> None:
    """A record CSV: ``# comment`` lines, the header ``time,<names>``, one row per sample."""
    names = list(signals)
    lines = [f"# {line}" for line in comment.splitlines()]
    lines.append(",".join(["time", *names]))
    table = np.column_stack([time] + [np.asarray(signals[n], float) for n in names])
    lines += [",".join(f"{x:.10g}" for x in row) for row in table]
    write_text_atomic(path, "\n".join(lines) + "\n")
