"""A damper map from a measured grid (:class:`TabulatedDamperMap`) and its CSV file format."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator

from hybridsusp_mj.atomic_files import atomic_open
from hybridsusp_mj.damper import law as kernels
from hybridsusp_mj.damper.maps import DamperMap, KernelMap
from hybridsusp_mj.safe_read import read_text

__all__ = ["TabulatedDamperMap"]

_CSV_HEADER = ("velocity_mps", "current_A", "force_N")


@dataclass(frozen=True)
class _Grid:
    """One direction's nodes: force magnitudes on a speed x current grid."""

    speeds: NDArray[np.float64]
    """Speed nodes (m/s), starting at 0."""
    currents: NDArray[np.float64]
    """Current nodes (A), starting at 0, strictly increasing."""
    magnitudes: NDArray[np.float64]
    """Force magnitudes (N), shape (speeds, currents), row 0 all zero."""

    def nodes(self) -> NDArray[np.float64]:
        """The grid as the kernels read it: PCHIP pieces in speed per current node."""
        interp = PchipInterpolator(self.speeds, self.magnitudes, axis=0)
        return kernels.pack_direction(self.speeds, self.currents, interp(self.speeds[-1], 1),
                                      np.asarray(interp.c))


class TabulatedDamperMap(KernelMap):
    """Damper map from a measured grid: PCHIP in velocity, linear in current.

    PCHIP keeps each current's curve monotone in velocity and passes exactly through 0 N at
    ``v = 0``; linear interpolation in current keeps the order of the curves at the nodes; the
    constructor also checks the order between velocity nodes. Beyond the last velocity node the
    curves continue linearly with their end slope; currents are clipped to [0, i_max]. The map is
    evaluated by the kernels of :mod:`hybridsusp_mj.damper.law`, from the PCHIP coefficients.

    CSV layout (long format, one file for both directions)::

        # comment lines start with '#'
        velocity_mps,current_A,force_N
        -0.5,0.0,-2503.2
        ...
        0.5,1.6,803.9

    Rows with ``v > 0`` are rebound (current = ``i_r``), ``v < 0`` compression (current = ``i_c``);
    rows may come in any order; per direction the rows must form a full velocity x current grid
    whose currents start at 0 A, with the same largest current in both directions. Rows at
    ``v = 0`` are optional and must have ``force_N = 0``. The table must be finite, passive
    (``F v >= 0``), non-decreasing in velocity and strictly decreasing in current.
    """

    def __init__(
        self,
        velocity: ArrayLike,
        current: ArrayLike,
        force: ArrayLike,
        *,
        row_ids: Sequence[str] | None = None,
        source: str = "table",
    ) -> None:
        """Build from long-format columns; errors name ``source`` and ``row_ids`` (default
        ``"row 1"``, ``"row 2"``, ...)."""
        v, i, f = (np.asarray(a, dtype=float).ravel() for a in (velocity, current, force))
        if not len(v) == len(i) == len(f):
            raise ValueError(f"{source}: velocity, current and force must have equal lengths")
        ids = list(row_ids) if row_ids is not None else [f"row {k + 1}" for k in range(len(v))]
        if len(ids) != len(v):
            raise ValueError(f"{source}: row_ids must name every row")
        self.source = source

        def where(k: int) -> str:
            return f"{ids[k]} (v={float(v[k])!r} m/s, i={float(i[k])!r} A, F={float(f[k])!r} N)"

        for k in range(len(v)):
            if not (np.isfinite(v[k]) and np.isfinite(i[k]) and np.isfinite(f[k])):
                raise ValueError(f"{source} {where(k)}: values must be finite")
            if i[k] < 0:
                raise ValueError(f"{source} {where(k)}: current must be >= 0 A")
            if v[k] == 0 and f[k] != 0:
                raise ValueError(f"{source} {where(k)}: force must be 0 N at v = 0")
            if f[k] * v[k] < 0:
                raise ValueError(f"{source} {where(k)}: not passive, force must have the sign "
                                 f"of v")
        grids = []
        for rebound in (True, False):
            sel = np.flatnonzero(v > 0 if rebound else v < 0)
            name = "rebound (v > 0)" if rebound else "compression (v < 0)"
            if len(sel) == 0:
                raise ValueError(f"{source}: no {name} rows")
            grids.append(_grid(name, np.abs(v[sel]), i[sel], np.abs(f[sel]),
                               [where(k) for k in sel], source))
        self._rebound, self._compression = grids
        if self._rebound.currents[-1] != self._compression.currents[-1]:
            raise ValueError(
                f"{source}: largest current differs between rebound "
                f"({self._rebound.currents[-1]} A) and compression "
                f"({self._compression.currents[-1]} A)"
            )
        self.i_max = float(self._rebound.currents[-1])
        self.law = np.zeros(1, kernels.MAP)
        law = self.law[0]
        law["tabulated"] = True
        law["i_max"] = self.i_max
        parts, start = [], 0
        for name, grid in (("rebound", self._rebound), ("compression", self._compression)):
            direction = law[name]
            direction["speeds"], direction["currents"] = len(grid.speeds), len(grid.currents)
            direction["start"] = start
            parts.append(grid.nodes())
            start += parts[-1].size
        self.table = np.concatenate(parts)
        for rebound, name in ((True, "rebound (v > 0)"), (False, "compression (v < 0)")):
            self._check_order_between_nodes(rebound, name)

    def _check_order_between_nodes(self, rebound: bool, name: str) -> None:
        """Raise unless the interpolated curves of one direction keep decreasing with current
        between the velocity nodes too."""
        grid = self._direction(rebound)
        fine = np.linspace(0.0, grid.speeds[-1], 16 * len(grid.speeds))[1:]
        v = fine if rebound else -fine
        cols = np.abs(self.force(v[:, None], grid.currents, grid.currents))
        bad = np.argwhere(np.diff(cols, axis=-1) >= 0)
        if len(bad):
            s, b = bad[0]
            raise ValueError(f"{self.source}: {name} interpolated curves for "
                             f"i={float(grid.currents[b])!r} A and "
                             f"{float(grid.currents[b + 1])!r} A cross near |v|={fine[s]:.4g} m/s; "
                             f"add velocity nodes there")

    def _direction(self, rebound: bool) -> _Grid:
        return self._rebound if rebound else self._compression

    def rows(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Long-format (velocity, current, force) of the grid nodes, compression first."""
        out = []
        for rebound in (False, True):
            t = self._direction(rebound)
            sign = 1.0 if rebound else -1.0
            order = slice(1, None) if rebound else slice(len(t.speeds) - 1, 0, -1)
            sp, cu = np.meshgrid(t.speeds[order], t.currents, indexing="ij")
            out.append((sign * sp.ravel(), cu.ravel(), sign * t.magnitudes[order].ravel()))
        return tuple(np.concatenate(parts) for parts in zip(*out))  # type: ignore[return-value]

    @classmethod
    def sample(cls, damper_map: DamperMap, velocities: ArrayLike,
               currents: ArrayLike) -> TabulatedDamperMap:
        """Tabulate ``damper_map`` at speeds ``velocities`` (> 0, used for both directions)."""
        sp = np.asarray(velocities, dtype=float).ravel()
        cu = np.asarray(currents, dtype=float).ravel()
        if not np.all(sp > 0):
            raise ValueError("velocities must be speeds > 0 m/s (both directions are sampled)")
        v = np.concatenate([-sp[::-1], sp])
        vv, ii = np.meshgrid(v, cu, indexing="ij")
        return cls(vv.ravel(), ii.ravel(), damper_map.force(vv, ii, ii).ravel(),
                   source=f"sample of {type(damper_map).__name__}")

    def to_csv(self, path: Path | str) -> None:
        """Write the grid in the CSV layout of the class docstring (full float precision)."""
        with atomic_open(path, "w", newline="") as fh:
            fh.write("# hybridsusp_mj damper map: v > 0 rebound (current = i_r), "
                     "v < 0 compression (current = i_c); SI units\n")
            w = csv.writer(fh)
            w.writerow(_CSV_HEADER)
            for row in zip(*self.rows()):
                w.writerow([repr(float(x)) for x in row])

    @classmethod
    def from_csv(cls, path: Path | str) -> TabulatedDamperMap:
        """Read and validate a map in the CSV layout; errors name the file line."""
        cols: list[list[float]] = [[], [], []]
        lines: list[str] = []
        header_seen = False
        text = read_text(path, "damper map")  # a regular file of bounded size only
        for n, row in enumerate(csv.reader(io.StringIO(text, newline="")), start=1):
            if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
                continue
            cells = [c.strip() for c in row]
            if not header_seen:
                if tuple(cells) != _CSV_HEADER:
                    raise ValueError(f"{path} line {n}: header must be "
                                     f"{','.join(_CSV_HEADER)}, got {','.join(cells)}")
                header_seen = True
                continue
            if len(cells) != 3:
                raise ValueError(f"{path} line {n}: expected 3 columns, got {len(cells)}")
            try:
                values = [float(c) for c in cells]
            except ValueError:
                raise ValueError(f"{path} line {n}: not a number in {row}") from None
            for col, x in zip(cols, values):
                col.append(x)
            lines.append(f"line {n}")
        if not header_seen:
            raise ValueError(f"{path}: no header line {','.join(_CSV_HEADER)}")
        return cls(*cols, row_ids=lines, source=str(path))


def _grid(name: str, speed: NDArray, cur: NDArray, mag: NDArray, rows: list[str],
          source: str) -> _Grid:
    """One direction's rows as a full grid (with the 0 m/s row), validated; errors name rows."""
    speeds, currents = np.unique(speed), np.unique(cur)
    if len(currents) < 2 or currents[0] != 0.0:
        raise ValueError(f"{source}: {name} currents must start at 0 A and have at least two "
                         f"values, got {currents.tolist()}")
    grid = np.full((len(speeds), len(currents)), np.nan)
    row_at: dict[tuple[int, int], int] = {}
    for k in range(len(speed)):
        a, b = np.searchsorted(speeds, speed[k]), np.searchsorted(currents, cur[k])
        if (a, b) in row_at:
            raise ValueError(f"{source} {rows[k]}: duplicates {rows[row_at[(a, b)]]}")
        row_at[(a, b)] = k
        grid[a, b] = mag[k]
    missing = np.argwhere(np.isnan(grid))
    if len(missing):
        a, b = missing[0]
        raise ValueError(f"{source}: {name} grid incomplete, no row for "
                         f"|v|={float(speeds[a])!r} m/s at i={float(currents[b])!r} A "
                         f"({len(missing)} missing)")
    for a in range(len(speeds)):
        for b in range(len(currents)):
            here = f"{source} {rows[row_at[(a, b)]]}"
            if a > 0 and grid[a, b] < grid[a - 1, b]:
                raise ValueError(f"{here}: force magnitude decreases with speed, below "
                                 f"{rows[row_at[(a - 1, b)]]}")
            if b > 0 and grid[a, b] >= grid[a, b - 1]:
                raise ValueError(f"{here}: force magnitude must decrease strictly with "
                                 f"current, not below {rows[row_at[(a, b - 1)]]}")
    return _Grid(np.concatenate([[0.0], speeds]), currents,
                 np.vstack([np.zeros(len(currents)), grid]))
