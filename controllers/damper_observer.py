"""Damper-force observer of the LQ controllers (``active-lqr``, ``slow-active-lq``,
``semi-active-lq``, ``hybrid-lq``, ``hybrid-adaptive``): the CVD element's own law run on what
the controller knows.

The rig's CVD (:class:`~hybridsusp_mj.damper.ContinuouslyVariableDamper`) is the static map
``F_ds(v, i_c, i_r)`` between the valve currents' first-order lag ``T_el`` and the force's
``T_mech``. The observer is a second copy of the element's state (:data:`~hybridsusp_mj.damper.law.STATE`)
advanced by the element's kernels (:func:`~hybridsusp_mj.damper.law.damper_set_command`,
:func:`~hybridsusp_mj.damper.law.damper_commit`) once per control period: each tick it is
committed to now on the *measured* strut velocity under the currents commanded a tick ago, which
gives the damper force now; then the currents the rig commands this tick (the inverse map of
the damper force demand at the measured strut velocity,
:func:`~hybridsusp_mj.controllers.damper_command.blended_currents`, the run loop's conversion;
the passive current for a law that does not command the damper) are held for the next period.
No force sensor is read: the estimate is open loop in the force, closed on the measured
velocity, so its error is the map's and the lags' model error and the velocity's noise.

The LQ design's damper-force state (the CVD's force through its lag over the static wheel load,
:func:`~hybridsusp_mj.linear.plants.quarter_car_plant`, :mod:`hybridsusp_mj.controllers.lqr`)
is set from it each tick, ``F_hat / F_stat``: the measured strut velocity drives that state, so
the controller cannot run it as it runs its other model states. The controller's damper model is the rig's default
map (:class:`~hybridsusp_mj.damper.ParametricDamperMap`), which also gives the commanded
currents, with the lags ``dynamics``; ``map_scale`` scales the force it reads (a model error
study: the force lag is linear in ``F_ds``, so this is the observer on a map of forces times
``map_scale`` under the same currents).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hybridsusp_mj.controllers.damper_command import PARAMETRIC_TABLE, write_damper_law
from hybridsusp_mj.damper import DamperDynamicsParams
from hybridsusp_mj.damper.law import damper_commit, damper_set_command

__all__ = ["hold_observer_currents", "observed_damper_force", "write_damper_observer"]


def write_damper_observer(params: np.ndarray, force_state: int, dynamics: DamperDynamicsParams,
                          map_scale: float = 1.0) -> None:
    """The observer's map (the default CVD map), its lags, the scale of the force it reads and
    the index of the model state it sets (``F_hat / F_stat``) into a ``BUILTIN_PARAMS`` record."""
    if not (math.isfinite(map_scale) and map_scale > 0):
        raise ValueError(f"damper observer map scale must be a finite number > 0, got {map_scale!r}")
    p = params[0]
    write_damper_law(params)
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
    damper_commit(params["damper_law"], PARAMETRIC_TABLE, params["damper_element"], observer,
                  p.control_period, strut_vel)
    return p.observer_map_scale * observer[0]["force"]


@numba.njit(cache=True)
def hold_observer_currents(params, state, i_c, i_r):
    """Hold the currents the rig commands (A) until the next tick; non-finite ones, which stop
    the run, leave the last."""
    if math.isfinite(i_c) and math.isfinite(i_r):
        damper_set_command(params["damper_law"], state["damper"], i_c, i_r)
