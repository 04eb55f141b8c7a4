"""Damper-force observer of the clipped-optimal hybrid controllers (``hybrid-lq``,
``hybrid-adaptive``): the CVD element's own law run on what the controller knows.

The rig's CVD (:class:`~hybridsusp_mj.damper.ContinuouslyVariableDamper`) is the static map
``F_ds(v, i_c, i_r)`` between the valve currents' first-order lag ``T_el`` and the force's
``T_mech``. The observer is a second copy of the element's state (:data:`~hybridsusp_mj.damper.law.STATE`)
advanced by the element's kernels (:func:`~hybridsusp_mj.damper.law.damper_set_command`,
:func:`~hybridsusp_mj.damper.law.damper_commit`) once per control period: each tick it is
committed to now on the *measured* strut velocity under the currents commanded a tick ago, which
gives the damper force now; then the tick's damper force demand is turned into the currents the
rig will command (the inverse map at the measured strut velocity,
:func:`~hybridsusp_mj.damper.law.inverse_currents`, as the run loop does) and held for the next
period. No force sensor is read: the estimate is open loop in the force, closed on the measured
velocity, so its error is the map's and the lags' model error and the velocity's noise.

The LQ design's damper-lag state (the parallel force ``c v - F_d`` through one first-order lag,
:mod:`hybridsusp_mj.controllers.lqr`) is set from it each tick, ``c v_meas - F_hat``, in place of
the lag run open loop on the demanded force. The controller's damper model is the rig's default
map (:class:`~hybridsusp_mj.damper.ParametricDamperMap`), which also gives the commanded
currents, with the lags ``dynamics``; ``map_scale`` scales the force it reads (a model error
study: the force lag is linear in ``F_ds``, so this is the observer on a map of forces times
``map_scale`` under the same currents).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hybridsusp_mj.damper import DamperDynamicsParams, DamperMapParams, ParametricDamperMap
from hybridsusp_mj.damper.law import damper_commit, damper_set_command, inverse_currents

__all__ = ["command_damper_observer", "observed_damper_force", "write_damper_observer"]

_PARAMETRIC_TABLE = np.zeros(0)
"""The nodes of a parametric map: none."""


def write_damper_observer(params: np.ndarray, force_state: int, dynamics: DamperDynamicsParams,
                          map_scale: float = 1.0) -> None:
    """The observer's map (the default CVD map), its lags, the scale of the force it reads and
    the index of the model state it sets (``c v - F_hat``) into a ``BUILTIN_PARAMS`` record."""
    if not (math.isfinite(map_scale) and map_scale > 0):
        raise ValueError(f"damper observer map scale must be a finite number > 0, got {map_scale!r}")
    p = params[0]
    p["damper_law"] = ParametricDamperMap(DamperMapParams()).law[0]
    p["observer_map_scale"] = map_scale
    element = p["damper_element"]
    element["T_el"], element["T_mech"] = dynamics.T_el, dynamics.T_mech
    element["lag"] = True
    element["h"] = math.nan
    p["damper_observer"] = True
    p["observer_force_state"] = force_state


@numba.njit(cache=True)
def observed_damper_force(params, state, strut_vel):
    """The observer committed over the last control period to now on the measured ``strut_vel``
    under the currents held since the last tick; its damper force now (N, > 0 resists
    extension)."""
    p = params[0]
    observer = state["damper"]
    damper_commit(params["damper_law"], _PARAMETRIC_TABLE, params["damper_element"], observer,
                  p.control_period, strut_vel)
    return p.observer_map_scale * observer[0]["force"]


@numba.njit(cache=True)
def command_damper_observer(params, state, damper_force, strut_vel):
    """Hold the currents the rig commands for ``damper_force`` at the measured ``strut_vel`` (its
    inverse map) until the next tick; a non-finite demand, which stops the run, leaves them."""
    if not (math.isfinite(damper_force) and math.isfinite(strut_vel)):
        return
    law = params["damper_law"]
    i_c, i_r = inverse_currents(law, _PARAMETRIC_TABLE, damper_force, strut_vel)
    damper_set_command(law, state["damper"], i_c, i_r)
