"""Identification of the hydraulic actuator from a bench record: which parameters, their start
values and bounds, the residuals, and the result with its held-out validation.

The model is :mod:`~hybridsusp_mj.identification.actuator_model` (the rig's cylinder kernels on
the bench rod), driven by the measured valve voltage, segment by segment. Each segment's start
stroke is a nuisance parameter eliminated by variable projection: its error does not die out within the settling
(the open loop integrates; through the load spring and the valve's pressure slope it decays over
hundreds of milliseconds where the valve is nearly closed), so a second simulation with every
start shifted gives each segment's response to it, and the least-squares correction of the
stroke residual is added to both channels (linear in the shift). The last ``holdout`` share
of the segments is kept out of the fit and only simulated with its result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from hybridsusp_mj.hydraulics import HydraulicParams
from hybridsusp_mj.identification.actuator_model import BenchLoad, Segments, segment_record, simulate_segments
from hybridsusp_mj.identification.data import Record
from hybridsusp_mj.identification.fit import Identification, Parameter, fit_parameters
from hybridsusp_mj.identification.uncertainty import nrms, whiteness

__all__ = ["ACTUATOR_DEFAULT_FREE", "ACTUATOR_PARAMETERS", "ActuatorIdentification", "identify_actuator"]

_HYDRAULIC = ("K_v", "T_v", "d_v", "k_sv", "beta", "d_r", "l_t", "A_t", "m_r", "V0", "rho")
_LOAD = ("c_c", "F_c0")
ACTUATOR_PARAMETERS = _HYDRAULIC + _LOAD
"""Parameters ``--free`` may name: :class:`~hybridsusp_mj.hydraulics.HydraulicParams` fields
(valve gain and dynamics, orifice coefficient ``k_sv``, bulk modulus, rod friction, tube length and
section, which set ``L_h`` and ``C_h``) and the bench load."""
ACTUATOR_DEFAULT_FREE = ("K_v", "T_v", "d_v", "beta", "d_r", "F_c0")
"""Freed when ``--free`` is not given: what a P-controlled stroke-and-pressure record excites."""
MIN_WHITENESS_RATIO = 3.0
"""Residual autocorrelation this many times the white-noise limit is reported as structure error."""


@dataclass
class ActuatorIdentification(Identification):
    """An actuator fit (:class:`~hybridsusp_mj.identification.fit.Identification`; the simulated
    signals with the segments' offsets taken off) and the parameters it gives."""

    hydraulics: HydraulicParams
    load: BenchLoad


def _bounds(name: str, start: float) -> tuple[float, float]:
    if name == "d_v":
        return 0.05, 4.0
    if name == "F_c0":
        half = max(0.5 * abs(start), 100.0)
        return start - half, start + half
    if name == "d_r" and start == 0:
        return 0.0, 5e4
    return start / 4.0, start * 4.0


def start_load(record: Record, par: HydraulicParams, load: BenchLoad) -> BenchLoad:
    """The load with ``F_c0`` from the record's first samples at rest where it is NaN: the measured
    pressure (else ``p_c0``) holds spring and rod weight there."""
    if not math.isnan(load.F_c0):
        return load
    n = min(10, record.time.size)
    p = float(np.mean(record["p_c"][:n])) if "p_c" in record else par.p_c0
    return replace(load, F_c0=par.A * p + par.m_r * load.g_axis - load.c_c * float(np.mean(record["x_r"][:n])))


def _split(values: dict[str, float], par: HydraulicParams, load: BenchLoad) -> tuple[HydraulicParams, BenchLoad]:
    hyd = {k: v for k, v in values.items() if k in _HYDRAULIC}
    ld = {k: v for k, v in values.items() if k in _LOAD}
    return replace(par, **hyd), replace(load, **ld)


SHIFT = 1e-5
"""Start-stroke step (m) of the sensitivity simulation that eliminates each segment's start error."""


def _start_errors_removed(record: Record, seg: Segments, par: HydraulicParams, load: BenchLoad,
                          h: float) -> dict[str, np.ndarray]:
    """The segments' simulation with each one's start stroke corrected by least squares on the
    stroke: ``sim + d S`` with ``S`` the response to a start shifted by :data:`SHIFT` (one more
    simulation of all segments at once) and ``d = sum(r S) / sum(S S)`` per segment."""
    sim = simulate_segments(record, seg, par, load, h)
    shifted = simulate_segments(record, seg, par, load, h, x_shift=SHIFT)
    sens = {k: (shifted[k] - sim[k]) / SHIFT for k in sim}
    used = seg.mask & np.isfinite(sens["x_r"])
    s_x = np.where(used, sens["x_r"], 0.0)
    r = np.where(used, record["x_r"] - sim["x_r"], 0.0)
    num = np.add.reduceat(r * s_x, seg.starts)
    den = np.add.reduceat(s_x * s_x, seg.starts)
    d = np.zeros(num.size)
    np.divide(num, den, out=d, where=den > 0)
    owner = np.full(r.size, -1)
    for i, (a, b) in enumerate(zip(seg.starts, seg.stops)):
        owner[a:b] = i
    inside = owner >= 0
    out = {k: v.copy() for k, v in sim.items()}
    for k in sim:
        out[k][inside] += d[owner[inside]] * sens[k][inside]
    return out


def identify_actuator(record: Record, hydraulics: HydraulicParams = HydraulicParams(), load: BenchLoad = BenchLoad(),
                      free: tuple[str, ...] = ACTUATOR_DEFAULT_FREE, holdout: float = 0.25,
                      segment: float = 0.5, h: float = 5e-4) -> ActuatorIdentification:
    """Fit ``free`` to ``record`` from the start values ``hydraulics`` and ``load`` (module docstring)."""
    unknown = sorted(set(free) - set(ACTUATOR_PARAMETERS))
    if unknown:
        raise ValueError(f"identify actuator: unknown parameter(s) {unknown}; "
                         f"free can name {list(ACTUATOR_PARAMETERS)}")
    if not 0.0 <= holdout < 1.0:
        raise ValueError(f"holdout must be a fraction in [0, 1), got {holdout!r}")
    lo, hi = 1e-3, hydraulics.stroke - 1e-3
    if record["x_r"].min() < lo or record["x_r"].max() > hi:
        raise ValueError(f"data {record.source}: the stroke reaches {record['x_r'].min() * 1e3:.2f}.."
                         f"{record['x_r'].max() * 1e3:.2f} mm, on an end stop (0..{hydraulics.stroke * 1e3:g} mm); "
                         "the model has no stops: cut the record or excite less")
    load = start_load(record, hydraulics, load)
    channels = ["x_r"] + (["p_c"] if "p_c" in record else [])
    if "p_c" not in record:
        free = tuple(f for f in free if f != "F_c0")
    segments = segment_record(record.time.size, record.dt, segment)
    n_seg = segments.starts.size
    n_hold = int(round(holdout * n_seg))
    if n_seg - n_hold < 1:
        raise ValueError(f"the record has {n_seg} segment(s) of {segment:g} s: "
                         f"none is left to fit with holdout {holdout:g}")
    fit_seg = segments.select(np.arange(n_seg - n_hold))
    hold_seg = segments.select(np.arange(n_seg - n_hold, n_seg))
    values0 = {**{n: getattr(hydraulics, n) for n in _HYDRAULIC}, **{n: getattr(load, n) for n in _LOAD}}
    parameters = [Parameter(n, values0[n], *_bounds(n, values0[n])) for n in free]

    def simulate(values: dict[str, float], seg: Segments) -> dict[str, np.ndarray]:
        par, ld = _split(values, hydraulics, load)
        return _start_errors_removed(record, seg, par, ld, h)

    def residuals(values: dict[str, float]) -> dict[str, np.ndarray]:
        try:
            sim = simulate(values, fit_seg)
        except RuntimeError:
            return {c: np.full(int(fit_seg.mask.sum()), np.nan) for c in channels}
        return {c: (sim[c] - record[c])[fit_seg.mask] for c in channels}

    fit = fit_parameters(residuals, parameters, {c: float(np.std(record[c])) for c in channels},
                         nuisance=n_seg - n_hold)
    par, ld = _split(fit.all_values(), hydraulics, load)
    sim = simulate(fit.all_values(), segments)
    nrms_fit = {c: nrms(sim[c][fit_seg.mask], record[c][fit_seg.mask]) for c in channels}
    nrms_hold = ({c: nrms(sim[c][hold_seg.mask], record[c][hold_seg.mask]) for c in channels} if n_hold else {})
    white = {}
    notes = [f"{name} not identified, kept at {fit.parameters[name].start:.6g}: {why}"
             for name, why in fit.refused.items()]
    for c in channels:
        pieces = [(sim[c] - record[c])[a:b][fit_seg.mask[a:b]] for a, b in zip(fit_seg.starts, fit_seg.stops)]
        white[c] = whiteness([p for p in pieces if p.size > 20])
        w = white[c]
        if w["max_abs_autocorrelation"] > MIN_WHITENESS_RATIO * w["limit_99"]:
            notes.append(f"the {c} residuals are not white (autocorrelation {w['max_abs_autocorrelation']:.2f} at lag "
                         f"{w['at_lag']}, white noise stays under {w['limit_99']:.3f}): the model misses dynamics the "
                         "data hold, and the standard errors understate the uncertainty")
    return ActuatorIdentification(fit=fit, hydraulics=par, load=ld, record=record, simulated=sim,
                                  fit_mask=fit_seg.mask, holdout_mask=hold_seg.mask, nrms_fit=nrms_fit,
                                  nrms_holdout=nrms_hold, whiteness=white, notes=notes)

