"""The actuator bench the identification simulates: the rig's cylinder kernels on a rod with a
linear load spring, record segment by segment.

The valve, tube and cylinder are :class:`~hybridsusp_mj.hydraulics.HydraulicCylinder`'s
kernels (:func:`~hybridsusp_mj.hydraulics.cylinder.cylinder_prepare`, ``cylinder_commit``) on
its own record arrays, the ones the compiled run loop steps. The rod is MuJoCo's Euler step of
the validation bench (:func:`~hybridsusp_mj.analysis.validate_actuator.make_actuator_bench`)
written out for one slide joint: ``(m_r + h (d_r + damping)) v+ = m_r v + h (force - c_c x -
F_c0 + m_r g_axis)``, ``x+ = x + h v+`` (implicit joint damping, the element's affine force),
so that a fit needs no MuJoCo call per step. tests/test_identification.py checks it against the
MuJoCo bench. End stops are not modelled: a record must stay off them.

Open-loop simulation from the measured voltage integrates: a small flow-gain error drifts the
stroke away over seconds. The record is therefore simulated in segments (segment-wise shooting),
each started from the measurement: stroke and velocity from a straight-line fit of the first
``INIT_SAMPLES`` samples, ``p_c = p_v`` from the measured pressure (or the load's force balance),
tube flow ``A v``, spool at rest at ``K_v u``; the first ``SETTLE`` seconds of a segment (the
tube and spool transients of that start) are left out of the residuals. The start stroke's error
does not die out so fast: the fit eliminates it (:mod:`~hybridsusp_mj.identification.actuator_fit`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from hybridsusp_mj.hydraulics import HydraulicCylinder, HydraulicParams
from hybridsusp_mj.hydraulics.cylinder import cylinder_commit, cylinder_prepare, cylinder_set_u, state_finite

__all__ = ["INIT_SAMPLES", "SETTLE", "BenchLoad", "Segments", "segment_record", "simulate_segments"]

INIT_SAMPLES = 10
"""Samples of the straight-line fit that starts a segment."""
SETTLE = 0.02
"""Seconds at a segment's start left out of the residuals (start transients)."""


@dataclass(frozen=True)
class BenchLoad:
    """The rod's load on the bench: spring ``c_c x + F_c0`` pushing the rod in, gravity
    ``g_axis`` along the extension axis (the validation bench's, report Fig. 9 setting)."""

    c_c: float = 7.8e4
    """Load spring stiffness (N/m); assumption of the validation bench."""
    F_c0: float = math.nan
    """Spring force at ``x_r = 0`` (N); NaN: from the record's first samples at rest."""
    g_axis: float = -9.81
    """Gravity along the rod's extension axis (m/s^2): the rod extends upward."""


@dataclass(frozen=True)
class Segments:
    """A record cut into segments: sample ``starts`` and ``stops`` (exclusive) and the residual
    mask (True past each segment's settling)."""

    starts: np.ndarray
    stops: np.ndarray
    mask: np.ndarray

    def select(self, which: np.ndarray) -> "Segments":
        """Only the segments ``which`` (indices); the mask is cleared elsewhere."""
        mask = np.zeros_like(self.mask)
        for s in which:
            mask[self.starts[s]:self.stops[s]] = self.mask[self.starts[s]:self.stops[s]]
        return Segments(self.starts[which], self.stops[which], mask)


def segment_record(n_samples: int, dt: float, segment: float) -> Segments:
    """Cut ``n_samples`` into segments of about ``segment`` s (the last one takes the rest)."""
    length = max(int(round(segment / dt)), 2 * INIT_SAMPLES + int(round(SETTLE / dt)) + 1)
    count = max(1, n_samples // length)
    starts = np.arange(count) * length
    stops = np.append(starts[1:], n_samples)
    mask = np.ones(n_samples, bool)
    settle = max(INIT_SAMPLES, int(round(SETTLE / dt)))
    for a in starts:
        mask[a:a + settle] = False
    return Segments(starts.astype(np.int64), stops.astype(np.int64), mask)


def _line_starts(y: np.ndarray, starts: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Value and slope at each start of the least-squares line through its first
    :data:`INIT_SAMPLES` samples."""
    t = (np.arange(INIT_SAMPLES) - 0.5 * (INIT_SAMPLES - 1)) * dt
    window = y[starts[:, None] + np.arange(INIT_SAMPLES)[None, :]]
    slope = (window @ t) / (t @ t)
    return window.mean(axis=1) + slope * t[0], slope


def _initial_states(x_r, p_c, u, dt, seg: Segments, par: HydraulicParams, load: BenchLoad) -> np.ndarray:
    """Per segment ``(x, v, p, x_v)`` from the measurement (module docstring)."""
    x0, v0 = _line_starts(x_r, seg.starts, dt)
    if p_c is not None:
        p0 = _line_starts(p_c, seg.starts, dt)[0]
    else:
        p0 = (load.c_c * x0 + load.F_c0 - par.m_r * load.g_axis + par.d_r * v0) / par.A
    return np.column_stack([x0, v0, np.maximum(p0, par.p_cav), par.K_v * u[np.maximum(seg.starts - 1, 0)]])


@numba.njit(cache=True)
def _run(constants, state, u, starts, stops, init, ratio, h, m_r, d_r, c_c, F_c0, g_axis, A, x_out, p_out):
    """Simulate each segment from its initial state; returns the first sample whose state is not
    finite, or -1."""
    st = state[0]
    for s in range(starts.size):
        x = init[s, 0]
        v = init[s, 1]
        st["p_c"] = init[s, 2]
        st["p_v"] = init[s, 2]
        st["q_c"] = A * v
        st["x_v"] = init[s, 3]
        st["dx_v"] = 0.0
        st["x_r"] = x
        st["dx_r"] = v
        st["prepared"] = 0
        for k in range(starts[s], stops[s]):
            x_out[k] = x
            p_out[k] = st["p_c"]
            cylinder_set_u(constants, state, u[k])
            for _ in range(ratio):
                force, damping = cylinder_prepare(constants, state, x, v)
                v = (m_r * v + h * (force - c_c * x - F_c0 + m_r * g_axis)) / (m_r + h * (d_r + damping))
                x += h * v
                cylinder_commit(constants, state, x, v)
            if not (state_finite(state) and math.isfinite(x)):
                return k
    return -1


def simulate_segments(record, seg: Segments, par: HydraulicParams, load: BenchLoad,
                      h: float = 5e-4, x_shift: float = 0.0) -> dict[str, np.ndarray]:
    """Simulated ``x_r`` and ``p_c`` at every sample of the segments (NaN outside them), from the
    measured ``u``, every segment's start stroke moved by ``x_shift``; RuntimeError naming the
    time where the simulation stopped being finite."""
    dt = record.dt
    ratio = int(round(dt / h))
    if ratio < 1 or abs(ratio * h - dt) > 1e-9 * dt:
        raise ValueError(f"the record's sample period {dt:g} s must be a whole multiple of the step {h:g} s")
    cyl = HydraulicCylinder(par)
    cyl.configure(h)
    u = np.ascontiguousarray(record["u"], dtype=float)
    p_meas = record["p_c"] if "p_c" in record else None
    init = _initial_states(record["x_r"], p_meas, u, dt, seg, par, load)
    init[:, 0] += x_shift
    x_out = np.full(u.size, np.nan)
    p_out = np.full(u.size, np.nan)
    failed = _run(cyl.constants, cyl.state, u, seg.starts, seg.stops, init, ratio, h, par.m_r, par.d_r,
                  load.c_c, load.F_c0, load.g_axis, par.A, x_out, p_out)
    if failed >= 0:
        raise RuntimeError(f"the actuator simulation stopped being finite at t = {failed * dt:.4g} s")
    return {"x_r": x_out, "p_c": p_out}
