"""The valve currents of the semi-active laws, with the passive setting inside their family.

A semi-active law's damper force demand becomes valve currents through the CVD's inverse map at
the measured strut velocity (:func:`~hybridsusp_mj.damper.law.inverse_currents`, the run loop's
own conversion), and those move ``passive_share`` of the way to the passive setting's currents
(both valves at the rig's passive current):

    i = i_law + passive_share (i_passive - i_law)

At ``passive_share = 1`` the controller commands exactly the passive configuration's currents,
so a search over a box that holds that corner contains passive; at 0 it is the law alone.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hybridsusp_mj.damper import DamperMapParams, ParametricDamperMap
from hybridsusp_mj.damper.law import inverse_currents

__all__ = ["blended_currents", "write_damper_law"]

PARAMETRIC_TABLE = np.zeros(0)
"""The nodes of a parametric map: none."""


def write_damper_law(params: np.ndarray) -> None:
    """The rig's CVD map (the default parametric one) into a ``BUILTIN_PARAMS`` record."""
    params[0]["damper_law"] = ParametricDamperMap(DamperMapParams()).law[0]


@numba.njit(cache=True)
def blended_currents(params, damper_force, strut_vel):
    """``(i_c, i_r)`` (A) for ``damper_force`` at the measured ``strut_vel`` on the record's
    ``damper_law``, ``passive_share`` of the way to the passive current; NaN for a non-finite
    demand or velocity (which the run loop reports)."""
    if not (math.isfinite(damper_force) and math.isfinite(strut_vel)):
        return math.nan, math.nan
    p = params[0]
    i_c, i_r = inverse_currents(params["damper_law"], PARAMETRIC_TABLE, damper_force, strut_vel)
    share = p.passive_share
    passive = p.passive_current
    return i_c + share * (passive - i_c), i_r + share * (passive - i_r)
