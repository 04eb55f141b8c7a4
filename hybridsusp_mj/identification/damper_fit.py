"""Identification of the continuously variable damper from a record of strut velocity, valve
current commands and damper force.

The model is the rig's damper element (:mod:`hybridsusp_mj.damper.law`: the parametric map
``F_ds(v, i)`` between the current lag ``G_el`` and the force lag ``G_m``), its kernels stepped
with the measured velocity (linearly interpolated over the physics steps) and the commands held
per sample; it starts at the first sample with the currents at their commands and ``F_d`` at the
measured force. Its states do not drift (both lags are stable), so the record runs as one piece;
the last ``holdout`` share of it is kept out of the fit. Free parameters are the four curves'
``c_low``, ``c_high``, ``v_knee``, the current weight's ``current_shape`` and ``T_el``,
``T_mech``. Bounds are half to twice the start value (``current_shape`` 0..20); a candidate that
is no valid map (a soft curve above its hard one, :class:`~hybridsusp_mj.damper.DamperMapParams`)
counts as a failed simulation, a wall the trust region backs off from.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numba
import numpy as np

from hybridsusp_mj.damper import DamperDynamicsParams, DamperMapParams, ParametricDamperMap
from hybridsusp_mj.damper import law as kernels
from hybridsusp_mj.damper.element import ContinuouslyVariableDamper
from hybridsusp_mj.identification.data import Record
from hybridsusp_mj.identification.fit import Identification, Parameter, fit_parameters
from hybridsusp_mj.identification.uncertainty import nrms, whiteness

__all__ = ["DAMPER_PARAMETERS", "DamperIdentification", "damper_parameters", "damper_tables", "identify_damper",
           "simulate_damper"]

_CURVES = ("rebound_hard", "rebound_soft", "compression_hard", "compression_soft")
_CURVE_FIELDS = ("c_low", "c_high", "v_knee")
DAMPER_PARAMETERS = tuple(f"{c}.{f}" for c in _CURVES for f in _CURVE_FIELDS) + ("current_shape", "T_el", "T_mech")
"""Parameters ``--free`` may name (all freed by default)."""


@dataclass
class DamperIdentification(Identification):
    """A damper fit (:class:`~hybridsusp_mj.identification.fit.Identification`) and the map and
    lags it gives."""

    map_params: DamperMapParams
    dynamics: DamperDynamicsParams


def damper_parameters(values: dict[str, float], base: DamperMapParams,
                      dynamics: DamperDynamicsParams) -> tuple[DamperMapParams, DamperDynamicsParams]:
    """The map and lag parameters with ``values`` (names of :data:`DAMPER_PARAMETERS`) put in."""
    curves = {c: replace(getattr(base, c), **{f: values[f"{c}.{f}"] for f in _CURVE_FIELDS if f"{c}.{f}" in values})
              for c in _CURVES}
    top = {k: values[k] for k in ("current_shape",) if k in values}
    lags = {k: values[k] for k in ("T_el", "T_mech") if k in values}
    return replace(base, **curves, **top), replace(dynamics, **lags)


def _start_values(base: DamperMapParams, dynamics: DamperDynamicsParams) -> dict[str, float]:
    out = {f"{c}.{f}": getattr(getattr(base, c), f) for c in _CURVES for f in _CURVE_FIELDS}
    return {**out, "current_shape": base.current_shape, "T_el": dynamics.T_el, "T_mech": dynamics.T_mech}


def _bounds(start: dict[str, float]) -> dict[str, tuple[float, float]]:
    return {**{k: (0.5 * v, 2.0 * v) for k, v in start.items()}, "current_shape": (0.0, 20.0)}


@numba.njit(cache=True)
def _run(law, table, params, state, v, i_c, i_r, ratio, h, out):
    """Step the element over the record: ``out[k]`` is ``F_d`` at sample ``k``."""
    n = v.size
    for k in range(n):
        out[k] = state[0]["force"]
        kernels.damper_set_command(law, state, i_c[k], i_r[k])
        v_next = v[k + 1] if k + 1 < n else v[k]
        for j in range(ratio):
            kernels.damper_commit(law, table, params, state, h, v[k] + (v_next - v[k]) * (j + 1) / ratio)


def simulate_damper(record: Record, map_params: DamperMapParams, dynamics: DamperDynamicsParams,
                    h: float = 5e-4) -> np.ndarray:
    """Simulated damper force (N) at every sample of ``record``."""
    ratio = max(1, int(round(record.dt / h)))
    element = ContinuouslyVariableDamper(ParametricDamperMap(map_params), dynamics)
    i_c = np.ascontiguousarray(record["i_c_cmd"], float)
    i_r = np.ascontiguousarray(record["i_r_cmd"], float)
    element.set_command(i_c[0], i_r[0])
    law, table, params, state = element.kernel_arrays()
    state[0]["current_c"], state[0]["current_r"] = state[0]["command_c"], state[0]["command_r"]
    state[0]["force"] = float(record["F_d"][0])
    out = np.empty(i_c.size)
    _run(law, table, params, state, np.ascontiguousarray(record["v"], float), i_c, i_r, ratio, record.dt / ratio, out)
    return out


def identify_damper(record: Record, map_params: DamperMapParams = DamperMapParams(),
                    dynamics: DamperDynamicsParams = DamperDynamicsParams(), free: tuple[str, ...] = DAMPER_PARAMETERS,
                    holdout: float = 0.25, h: float = 5e-4) -> DamperIdentification:
    """Fit ``free`` to ``record`` from the start values ``map_params`` and ``dynamics`` (module docstring)."""
    unknown = sorted(set(free) - set(DAMPER_PARAMETERS))
    if unknown:
        raise ValueError(f"identify damper: unknown parameter(s) {unknown}; free can name {list(DAMPER_PARAMETERS)}")
    if not 0.0 <= holdout < 1.0:
        raise ValueError(f"holdout must be a fraction in [0, 1), got {holdout!r}")
    start = _start_values(map_params, dynamics)
    bounds = _bounds(start)
    parameters = [Parameter(n, start[n], *bounds[n]) for n in free]
    n = record.time.size
    split = n - int(round(holdout * n))
    fit_mask = np.zeros(n, bool)
    fit_mask[1:split] = True
    hold_mask = np.zeros(n, bool)
    hold_mask[split:] = True
    measured = record["F_d"]

    def residuals(values: dict[str, float]) -> dict[str, np.ndarray]:
        try:
            mp, dyn = damper_parameters(values, map_params, dynamics)
        except ValueError:  # not a valid map: a soft curve above its hard one
            return {"F_d": np.full(int(fit_mask.sum()), np.nan)}
        return {"F_d": (simulate_damper(record, mp, dyn, h) - measured)[fit_mask]}

    fit = fit_parameters(residuals, parameters, {"F_d": float(np.std(measured))})
    mp, dyn = damper_parameters(fit.all_values(), map_params, dynamics)
    sim = simulate_damper(record, mp, dyn, h)
    notes = [f"{name} not identified, kept at {fit.parameters[name].start:.6g}: {why}"
             for name, why in fit.refused.items()]
    white = {"F_d": whiteness([(sim - measured)[fit_mask]])}
    w = white["F_d"]
    if w["max_abs_autocorrelation"] > 3.0 * w["limit_99"]:
        notes.append(f"the F_d residuals are not white (autocorrelation {w['max_abs_autocorrelation']:.2f} at lag "
                     f"{w['at_lag']}, white noise stays under {w['limit_99']:.3f}): the model misses dynamics the "
                     "data hold, and the standard errors understate the uncertainty")
    return DamperIdentification(
        fit=fit, map_params=mp, dynamics=dyn, record=record, simulated={"F_d": sim}, fit_mask=fit_mask,
        holdout_mask=hold_mask, nrms_fit={"F_d": nrms(sim[fit_mask], measured[fit_mask])},
        nrms_holdout={"F_d": nrms(sim[hold_mask], measured[hold_mask])} if hold_mask.any() else {},
        whiteness=white, notes=notes)


def damper_tables(map_params: DamperMapParams, dynamics: DamperDynamicsParams) -> dict[str, dict[str, float]]:
    """The map and lags as the TOML tables ``[rig.damper]``, ``[rig.damper.<curve>]`` and
    ``[rig.damper_dynamics]`` hold them."""
    top = {"i_max": map_params.i_max, "current_shape": map_params.current_shape}
    tables = {"rig.damper": top}
    for c in _CURVES:
        tables[f"rig.damper.{c}"] = asdict(getattr(map_params, c))
    tables["rig.damper_dynamics"] = asdict(dynamics)
    return tables

